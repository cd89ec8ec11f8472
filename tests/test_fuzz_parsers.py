"""Fuzz targets (hypothesis) for the model-description parsers: the description TOML and dicts,
the expression grammar and the URDF import (issue 22).

The contract, as for the config loader of ``tests/test_fuzz.py``: whatever the input, parsing
and validation end in a valid result or a ``SpecError`` (a ``ConfigError`` for a config) --
never another exception, a ``RecursionError`` or a hang (each example runs under a time guard).
Nothing is compiled.  Run longer by hand: ``SMIC_FUZZ_EXAMPLES=20000 python -m pytest
tests/test_fuzz_parsers.py``.
"""

from __future__ import annotations

import contextlib
import copy
import html
import math
import os
import signal
import sys
import tempfile
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "codegen"))
import smic  # noqa: E402
from smic_codegen.expressions import evaluate, parse_expression  # noqa: E402
from smic_codegen.spec import ModelSpec, SpecError  # noqa: E402
from smic_codegen.spec_io import dict_to_toml, too_deep  # noqa: E402
from smic_codegen.urdf import load_urdf  # noqa: E402

N = int(os.environ.get("SMIC_FUZZ_EXAMPLES", "0")) or None
# as tests/test_fuzz.py: derandomized in CI, no example database; per-example time guard below
# instead of hypothesis' deadline (a loaded machine must not make a slow example a failure)
SETTINGS = dict(deadline=None, database=None, derandomize=N is None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.data_too_large])
#: an example that takes longer hangs (9**9**9 took > 120 s before issue 22)
GUARD_SECONDS = 10.0


class Hang(Exception):
    """An example ran longer than GUARD_SECONDS."""


@contextlib.contextmanager
def time_guard(seconds: float = GUARD_SECONDS):
    """Raise :class:`Hang` in the main thread if the block runs longer than ``seconds``."""
    if not hasattr(signal, "setitimer"):  # not on Windows: no guard there
        yield
        return

    def on_alarm(signum, frame):
        raise Hang(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# ----------------------------------------------------------------------------- expressions
_NAMES = ["m1", "L1", "x", "ee"]
_atom = st.one_of(
    st.sampled_from(_NAMES + ["0", "1", "2", "9", "0.5", "1e308", "10.0", "-1", "1e-320",
                              "1e999", "ee.x", "ee.w", "True", "'a'", "x.y"]),
    st.integers(-10**30, 10**30).map(str), st.floats(allow_nan=False).map(repr))


def _combine(inner):
    binary = st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**", "//", "%", "<"]),
                       inner).map(lambda t: f"({t[0]}){t[1]}({t[2]})")
    call = st.tuples(st.sampled_from(["sin", "cos", "tan", "sqrt", "exp", "abs", "log", ""]),
                     inner).map(lambda t: f"{t[0]}({t[1]})")
    unary = inner.map(lambda s: f"-{s}")
    return st.one_of(binary, call, unary)


_grammar_expr = st.recursive(_atom, _combine, max_leaves=24)
expressions = st.one_of(
    _grammar_expr,
    st.text(alphabet="0123456789.+-*/()e ,xLm_sqrt", max_size=40),
    st.builds(lambda op, n: op * n + "1", st.sampled_from(["-", "+", "(", "sqrt("]),
              st.integers(0, 3000)),
    st.builds(lambda op, n: op.join(["x"] * n), st.sampled_from(["+", "*", "**"]),
              st.integers(1, 3000)),
    st.builds(lambda n: "9" + "**9" * n, st.integers(1, 6)),
    st.text(max_size=20))


@settings(max_examples=N or 400, **SETTINGS)
@given(expressions, st.floats(-1e3, 1e3, allow_nan=False))
def test_fuzz_expressions(text, value):
    with time_guard():
        try:
            node, names = parse_expression(text, allow_ee=True)
        except SpecError:
            return
        env = {n: value for n in names}
        try:  # names bound to numbers: the float evaluation with its guards
            v = evaluate(text, env)
        except SpecError:
            return
    assert isinstance(v, (int, float)) and math.isfinite(v), (text, v)


# ----------------------------------------------------------------------------- descriptions
MODEL1 = ModelSpec.from_toml(ROOT / "docs" / "examples" / "model1.toml").to_dict()
_scalar = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**70, 2**70),
    st.booleans(), st.text(max_size=8), expressions,
    st.sampled_from(["revolute", "prismatic", "x", "-z", "world", "theta1", "y", "m1", "L1",
                     "ee.x", "tiny\n", "lambda", "sin", ""]))
_value = st.recursive(_scalar, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=10)


def _paths(d, prefix=()):
    """Every (path, value) of a nested description dict."""
    out = []
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for k, v in items:
        out.append((prefix + (k,), v))
        out += _paths(v, prefix + (k,))
    return out


_PATHS = [p for p, _ in _paths(MODEL1)]


def _deep(n: int):
    v = [0.0]
    for _ in range(n):
        v = [v]
    return v


@st.composite
def descriptions(draw):
    d = copy.deepcopy(MODEL1)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(_PATHS))
        cur = d
        try:
            for k in path[:-1]:
                cur = cur[k]
            action = draw(st.integers(0, 5))
            if action == 0:
                del cur[path[-1]]
            elif action == 1:
                cur[path[-1]] = _deep(draw(st.integers(30, 3000)))
            else:
                cur[path[-1]] = draw(_value)
        except (KeyError, IndexError, TypeError):  # an earlier change removed the path
            pass
    if draw(st.booleans()):
        d[draw(st.sampled_from(["parameters", "bodies", "extra", "task", "arms"]))] = draw(_value)
    return d


@settings(max_examples=N or 300, **SETTINGS)
@given(descriptions())
def test_fuzz_description_dicts(d):
    with time_guard():
        try:
            spec = ModelSpec.from_dict(d)
        except SpecError:
            return
    # accepted: a valid description that round-trips through its dict and its TOML
    assert ModelSpec.from_dict(spec.to_dict()) == spec
    assert ModelSpec.from_toml(spec.to_toml()) == spec


def _toml_text(d) -> str:
    """The description as TOML where it can be written (else a deep array: what the writer's
    recursion cannot write, a reader must refuse cleanly)."""
    if too_deep(d, 64):
        return "name = 'deep'\ngravity = " + "[" * 3000 + "]" * 3000
    try:
        return dict_to_toml(d)
    except (TypeError, ValueError):  # a value TOML has no literal for (None)
        return str(d)


@settings(max_examples=N or 150, **SETTINGS)
@given(st.one_of(descriptions().map(_toml_text), st.binary(max_size=200),
                 st.builds(lambda n, c: "name = 'x'\ngravity = " + c[0] * n + c[1] * n,
                           st.integers(1, 3000), st.sampled_from(["[]", "{}"])),
                 st.text(max_size=200)))
def test_fuzz_description_toml_files(data):
    with tempfile.TemporaryDirectory() as tmp, time_guard():
        p = Path(tmp) / "model.toml"
        p.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8", "surrogatepass"))
        try:
            ModelSpec.from_toml(p)
        except SpecError:
            pass


# ----------------------------------------------------------------------------- URDF
_URDF_NUMBERS = ["0", "1", "-1", "0.5", "1e-3", "nan", "inf", "-inf", "1e400", "", "a", "1 2",
                 "0 0 0", "1 0 0", "0 0 1", "0.1 0.2 0.3", "1e308 1e308 1e308", "0x1"]


def _urdf(draw) -> str:
    """A valid three-link arm, its attributes fuzzed at a drawn rate (none, 1/30, 1/8, 1/3),
    elements dropped, duplicated or reordered."""
    text = st.text(st.characters(min_codepoint=32, max_codepoint=0x2FF), max_size=6)
    num = st.one_of(st.sampled_from(_URDF_NUMBERS), st.floats().map(repr), text)
    rate = draw(st.sampled_from([0, 30, 8, 3]))

    def chance() -> bool:  # about 1/rate (the simplest example, False, first: no fuzz)
        return rate > 0 and draw(st.sampled_from([False] * (rate - 1) + [True]))

    def val(default, strategy=num):
        if not chance():
            return default
        v = draw(strategy)
        return html.escape(v, quote=True) if isinstance(v, str) else v  # well-formed XML

    name = st.one_of(st.sampled_from(["a", "b", "c", "j1", "j2", ""]), text)
    body = []
    for ln, inertia in (("a", "0.01 0.02 0.025"), ("b", "0.001 0.03 0.031"),
                        ("c", "0.01 0.01 0.05")):  # c breaks the triangle inequality
        ixx, iyy, izz = inertia.split()
        attrs = {"ixx": ixx, "ixy": "0", "ixz": "0", "iyy": iyy, "iyz": "0", "izz": izz}
        attrs = " ".join(f'{k}="{val(v)}"' for k, v in attrs.items() if not chance())
        inertial = (f'<inertial><origin xyz="{val("0.1 0 0")}" rpy="{val("0 0 0")}"/>'
                    f'<mass value="{val("1.5")}"/><inertia {attrs}/></inertial>')
        body.append(f'<link name="{val(ln, name)}">{inertial if val(True, st.booleans()) else ""}'
                    "</link>")
    types = st.sampled_from(["revolute", "continuous", "prismatic", "fixed", "floating",
                             "planar", "ball", ""])
    for jn, parent, child in (("j1", "a", "b"), ("j2", "b", "c")):
        extra = val('<limit lower="-1" upper="1" effort="1" velocity="1"/>', st.sampled_from([
            "", '<mimic joint="j1" multiplier="2"/>', '<mimic joint="j2"/>',
            f'<limit lower="{draw(num)}" upper="{draw(num)}"/>']))
        body.append(f'<joint name="{val(jn, name)}" type="{val("revolute", types)}">'
                    f'<parent link="{val(parent, name)}"/><child link="{val(child, name)}"/>'
                    f'<origin xyz="{val("0.5 0 0")}" rpy="{val("0 0 0.3")}"/>'
                    f'<axis xyz="{val("0 0 1")}"/>{extra}</joint>')
    kept = [e for e in body if not chance()]
    if chance():
        kept = draw(st.permutations(kept + draw(st.lists(st.sampled_from(body), max_size=2))))
    return "<robot name='r'>" + "".join(kept) + "</robot>"


@st.composite
def urdfs(draw):
    text = _urdf(draw)
    kind = draw(st.integers(0, 5))
    if kind == 0:  # cut anywhere
        return text[:draw(st.integers(0, len(text)))]
    if kind == 1:  # in another encoding, or with stray bytes
        return text.encode(draw(st.sampled_from(["utf-16", "utf-16-le", "latin-1", "utf-8"])),
                           "replace") + draw(st.binary(max_size=4))
    if kind == 2:
        return draw(st.binary(max_size=100))
    return text


@settings(max_examples=N or 300, **SETTINGS)
@given(urdfs(), st.sampled_from(["world", "y"]), st.booleans())
def test_fuzz_urdf(source, parent, balance):
    with time_guard():
        try:
            load_urdf(source, parent=parent, balance_inertia=balance)
        except SpecError:
            pass
        if isinstance(source, str):  # the same text as an arm of a description
            d = copy.deepcopy(MODEL1)
            d["arms"] = [{"urdf_text": source, "parent": "theta2", "prefix": "u_",
                          "balance_inertia": balance}]
            try:
                ModelSpec.from_dict(d)
            except SpecError:
                pass


# ----------------------------------------------------------------------------- deep configs
@pytest.mark.parametrize("text", [
    'scenario = "model1-wall"\n[sim]\nq0 = ' + "[" * 2000 + "]" * 2000,
    'scenario = "model1-wall"\nname = ' + "{a = " * 2000 + "1" + "}" * 2000,
    'scenario = "model1-wall"\n[sim]\nq0 = ' + "[" * 40 + "]" * 40,
])
def test_deep_config_is_a_config_error(tmp_path, text):
    # RecursionError from tomllib before issue 22
    p = tmp_path / "deep.toml"
    p.write_text(text)
    with pytest.raises(smic.ConfigError, match="nested more than 32 levels"):
        smic.load_config(p)


def test_deep_sweep_file_and_set_value(tmp_path):
    from smic.cli import _parse_value
    from smic.sweep.io import load_sweep

    p = tmp_path / "sweep.toml"
    p.write_text('scenario = "model1-wall"\n[sweep.grid]\n"sim.dt" = ' + "[" * 2000 + "]" * 2000)
    with pytest.raises(smic.ConfigError, match="nested more than 32 levels"):
        load_sweep(p)
    # a --set value tomllib cannot parse stays a string (the config check then names it)
    assert _parse_value("[" * 2000) == "[" * 2000
