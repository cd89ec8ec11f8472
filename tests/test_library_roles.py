"""The library knows roles, never the two built-in models: a scan of its sources.

Everything specific to the seed paper lives in ``smic/paper/`` (scenarios, criteria, figure
layouts, studies).  Outside it, no source of ``python/smic`` may name a built-in model, one of
the paper's scenarios, or a coordinate, channel or parameter path of a built-in model.  The
built-in models themselves stay in codegen's registry (``codegen/smic_codegen``).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import smic

LIB = Path(smic.__file__).resolve().parent
#: channel names of every model that belong to a role, not to a model (ee axes, contact, ...)
GENERIC = re.compile(r"^(ee\.[xyz]|f\.contact|energy|jac\.sigma_min)$")


def _forbidden() -> set[str]:
    names = {n for n in smic.list_models() if smic.get_model(n).builtin}
    names |= set(smic.list_scenarios())
    for n in list(names):
        if n in smic.list_models() and smic.get_model(n).builtin:
            m = smic.get_model(n)
            names |= {c for c in m.channels if not GENERIC.match(c)}
            names |= {f"plant.{p}" for p in m.parameters}
    return names


def _quoted_forbidden() -> set[str]:
    """Task rows, coordinates and plant parameters of the built-in models, which the library may
    not name as string literals ("x_b", 'theta1', "k_phi"...).  Single letters ("k", "x") and
    names that are also controller-layout entries are too generic to be a model's."""
    generic = set()
    out = set()
    for n in smic.list_models():
        m = smic.get_model(n)
        if not m.builtin:
            continue
        generic |= {e["name"] for e in m.layouts["pc"]["entries"]}
        out |= set(m.task_rows) | set(m.coordinates) | set(m.parameters)
    return {x for x in out if len(x) > 1 and x not in generic}


def _quoted_violations(text: str, names: set[str]) -> list[str]:
    out = []
    for name in names:
        for m in re.finditer(r"""(['"])""" + re.escape(name) + r"\1", text):
            out.append(f"{m.group(0)} at line {text.count(chr(10), 0, m.start()) + 1}")
    return out


def _violations(text: str, forbidden: set[str]) -> list[str]:
    # a name counts where it stands as a token: quoted, or followed by a non-name character
    out = []
    for name in forbidden:
        pat = re.compile(r"(?<![\w.])" + re.escape(name) + r"(?![\w])")
        for m in pat.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            out.append(f"{name!r} at line {line}")
    return out


def _library_sources():
    return [p for p in LIB.rglob("*.py") if "paper" not in p.relative_to(LIB).parts]


def test_the_scan_covers_the_library():
    files = {p.relative_to(LIB).as_posix() for p in _library_sources()}
    assert {"simulate.py", "cli.py", "scenarios.py", "config/sections.py"} <= files
    assert not any(f.startswith("paper/") for f in files)


@pytest.mark.parametrize("path", _library_sources(), ids=lambda p: p.relative_to(LIB).as_posix())
def test_no_builtin_model_name_in_the_library(path):
    text = path.read_text()
    bad = _violations(text, _forbidden()) + _quoted_violations(text, _quoted_forbidden())
    assert not bad, f"{path.relative_to(LIB)} names built-in models: {', '.join(sorted(bad))}"


def test_the_scan_finds_a_planted_name():
    forbidden = _forbidden()
    assert "model1" in forbidden and "model1-wall" in forbidden and "plant.k" in forbidden
    assert _violations('cfg = smic.scenario("model1-wall")\n', forbidden)
    assert _violations("if cfg.model == 'model2':\n", forbidden)
    assert _violations('x = r["q.y"]\n', forbidden)
    assert not _violations('x = r[model.channel("error", row)]\n', forbidden)
    quoted = _quoted_forbidden()
    assert {"x_b", "theta1", "heading"} <= quoted and "k" not in quoted
    assert _quoted_violations('if "x_b" in model.task_rows:\n', quoted)
    assert not _quoted_violations('ax.plot(t, f, color="k")\n', quoted)
