"""Fuzz targets (hypothesis) for the TOML config loader and the command-line arguments.

The contract: whatever the bytes of a config file or the words of a command line, smic either
accepts them or answers with its own error (ConfigError / exit status 2 with a message, or
argparse's usage error) -- never another exception, a hang or a crash.  No simulation runs:
``smic run`` stops at the point where it would start simulating.

Run longer by hand: ``SMIC_FUZZ_EXAMPLES=20000 python -m pytest tests/test_fuzz.py``.
"""

from __future__ import annotations

import contextlib
import datetime
import io
import math
import os
import sys
import tempfile
from pathlib import Path
from unittest import mock

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import smic  # noqa: E402
from smic import ConfigError  # noqa: E402

N = int(os.environ.get("SMIC_FUZZ_EXAMPLES", "0")) or None
# CI: a fixed set of examples (derandomize), no example database written; long local runs
# (SMIC_FUZZ_EXAMPLES) are random
SETTINGS = dict(deadline=None, database=None, derandomize=N is None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

# ----------------------------------------------------------------------------- TOML documents
BASE = smic.scenario("model1-wall").to_dict()
# keys smic knows, so that structured documents reach deep into validation
KEYS = sorted({"scenario", "gains", "model", "name", *BASE, *BASE["plant"], *BASE["sim"],
               *BASE["controller"], *BASE["task"], *BASE["environment"],
               *BASE["environment"]["surface"], *BASE["environment"]["road"], "reference",
               "blends", "moves", "start", "velocity", "stop_at", "stop_offset", "t0", "dv", "T"})
_key = st.one_of(st.sampled_from(KEYS), st.text(min_size=1, max_size=6))

_scalar = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**70, 2**70),
    st.integers(10**300, 10**301), st.booleans(), st.text(max_size=8),
    st.sampled_from(["rk4", "heun", "model1", "model2", "model1-wall", "model2-wall",
                     "paper_strict", "flexible", "rigid", "smic", "none", "ydot", "sine"]),
    st.dates(), st.datetimes(), st.times())
_value = st.recursive(_scalar, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(_key, inner, max_size=4)), max_leaves=12)


def _toml_key(k: str) -> str:
    return smic.config.toml_string(k)  # quoted keys: any text is a valid key


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return smic.config.toml_string(v)
    if isinstance(v, (datetime.date, datetime.time)):  # datetime is a date
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def _document(d: dict) -> str:
    return "\n".join(f"{_toml_key(k)} = {_toml(v)}" for k, v in d.items()) + "\n"


@st.composite
def toml_documents(draw):
    kind = draw(st.integers(0, 3))
    if kind == 0:  # raw bytes: mostly not TOML, not UTF-8
        return draw(st.binary(max_size=200))
    d = draw(st.dictionaries(_key, _value, max_size=6))
    if kind >= 2:  # on a base scenario, so the sections are validated field by field
        d = {"scenario": draw(st.sampled_from(smic.list_scenarios() + ["nope"])), **d}
    if kind == 3:  # one valid section with one field fuzzed
        section = draw(st.sampled_from(["plant", "sim", "controller", "task"]))
        d[section] = {draw(st.sampled_from(sorted(BASE[section]))): draw(_value)}
    return _document(d).encode("utf-8", "surrogatepass")


@settings(max_examples=N or 300, **SETTINGS)
@given(toml_documents())
def test_fuzz_toml_loader(data):
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "fuzz.toml"
        p.write_bytes(data)
        try:
            cfg = smic.load_config(p)
        except ConfigError:
            return
        # accepted: it is a complete, valid config that serialises and reloads to itself
        assert isinstance(cfg, smic.Config)
        p.write_text(smic.to_toml(cfg), encoding="utf-8")
        assert smic.load_config(p) == cfg


# ----------------------------------------------------------------------------- command lines
class _Reached(Exception):
    """smic run got as far as starting the simulation: the arguments were all accepted."""


def _no_simulate(cfg, *a, **kw):
    assert isinstance(cfg, smic.Config)
    raise _Reached


_SET_PATHS = ["plant.k", "plant.m1", "sim.dt", "sim.t_final", "sim.record_every",
              "sim.integrator", "controller.k_s", "controller.K_m", "controller.fast", "task.F_d",
              "name", "model", "environment.surface.normal", "sim", "simm.dt", "sim.dt.x",
              "task.reference.0.velocity"]
_SET_VALUES = ["5000", "-1", "0", "1e400", "nan", "inf", "true", "\"rk4\"", "heun", "[1, 2, 3]",
               "[[1, 0, 0], [0, 1, 0], [0, 0, 1]]", "{a = 1}", "1979-05-27", "\"", "[", "",
               "1\nx = 2", "model2", "0x10", "1_000"]


@st.composite
def command_lines(draw, tmp):
    toml = [str(Path(tmp) / "valid.toml"), str(Path(tmp) / "broken.toml"),
            str(Path(tmp) / "missing.toml"), str(Path(tmp) / "dir.toml")]
    word = st.one_of(st.text(max_size=10), st.sampled_from(["run", "list", "sweep", "reproduce",
                                                            "--out", "--set", "--gains",
                                                            "--help", "-h", "--threads"]))
    kind = draw(st.integers(0, 3))
    if kind == 3:  # well-formed, so the harness provably reaches the simulation
        argv = ["run", draw(st.sampled_from(smic.list_scenarios() + toml[:1])),
                "--out", str(Path(tmp) / "out" / "ok")]
        for _ in range(draw(st.integers(0, 2))):
            argv += ["--set", draw(st.sampled_from(["plant.m_b=3.0", "sim.t_final=1.5",
                                                    "sim.integrator=heun", "name=fuzz"]))]
        return argv
    if kind == 0:  # anything
        return draw(st.lists(word, max_size=6))
    if kind == 1:  # sweep / reproduce / list: their argument parsing only (no runs)
        cmd = draw(st.sampled_from(["sweep", "reproduce", "list"]))
        return [cmd, *draw(st.lists(st.one_of(word, st.sampled_from(toml)), max_size=5))]
    argv = ["run", draw(st.one_of(st.sampled_from(smic.list_scenarios() + toml), st.text(
        max_size=10)))]
    if draw(st.booleans()):
        argv += ["--out", str(Path(tmp) / "out" / draw(st.sampled_from(["a", "b", "c d"])))]
    if draw(st.booleans()):
        argv += ["--gains", draw(st.sampled_from(["default", "paper_strict", "wild", ""]))]
    for _ in range(draw(st.integers(0, 3))):
        path = draw(st.one_of(st.sampled_from(_SET_PATHS), st.text(max_size=8)))
        value = draw(st.one_of(st.sampled_from(_SET_VALUES), st.text(max_size=8)))
        argv += ["--set", draw(st.sampled_from([f"{path}={value}", path, f"{path} = {value}"]))]
    return argv


def test_fuzz_cli_arguments():
    import smic.cli as cli

    with tempfile.TemporaryDirectory() as tmp:
        Path(tmp, "valid.toml").write_text('scenario = "model1-roof"\n[sim]\nt_final = 1.0\n')
        Path(tmp, "broken.toml").write_text('scenario = "model1-roof"\n[sim\n')
        Path(tmp, "dir.toml").mkdir()
        reached = []

        @settings(max_examples=N or 300, **SETTINGS)
        @given(command_lines(tmp))
        def check(argv):
            out, err = io.StringIO(), io.StringIO()
            # the package attribute smic.simulate is the function; patch the module's
            with mock.patch.object(sys.modules["smic.simulate"], "simulate", _no_simulate), \
                    mock.patch.object(cli, "cmd_sweep", lambda args: 0), \
                    mock.patch.object(cli, "cmd_reproduce", lambda args: 0), \
                    contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    rc = cli.main(argv)
                except SystemExit as exc:  # argparse usage errors, --help, bad --set syntax
                    assert exc.code in (0, 2) or isinstance(exc.code, str), exc.code
                    return
                except _Reached:
                    reached.append(argv)
                    return
            assert rc in (0, 2)
            if rc == 2:
                assert err.getvalue().startswith("smic: error: ")

        check()
    # the generator does reach the simulation with valid arguments, so the rejections above are
    # the fuzzed parts, not a broken harness
    assert reached
