"""``smic reproduce`` gives the claim rows it gave before the library/paper split.

``data/reproduce_frozen.json`` was written from ``report.json`` of ``smic reproduce`` at the commit
before the split (64dd664): every row's id, limit, HARD/SOFT, verdict and measured value.  The
criteria are data now (``smic/paper/tables/*.toml``); this test checks the data reproduces
the code it replaced: the same ids in the same order, the same limits and kinds bit for bit, the
same verdicts, and the same measured values (to 1e-9 relative: the runs are deterministic, the
tolerance only absorbs a different summation order).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

FROZEN = json.loads((Path(__file__).parent / "data" / "reproduce_frozen.json").read_text())["rows"]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """The report of one full run and the progress lines it reported on the way."""
    from smic.paper.reproduce import run

    lines = []
    return run(tmp_path_factory.mktemp("reproduce"), progress=lines.append), lines


@pytest.fixture(scope="module")
def report(reproduced):
    return reproduced[0]


def test_progress_is_reported_for_every_section(reproduced):
    # `smic reproduce` prints these: one line per section, as it completes, with its count
    report, lines = reproduced
    assert len(lines) == len(report["sections"])
    for line, sec in zip(lines, report["sections"]):
        assert line.startswith(f"{sec['section']}: {len(sec['rows'])} claims")


def _rows(report):
    return [row for sec in report["sections"] for row in sec["rows"]]


# Rows whose measured value is a round-off quantity: the drift of an identity that holds
# exactly (M2-9a, ~1e-14 rad) and a central-difference residual (M2-9b, ~1e-6 m/s, of positions
# differenced over 2 h: a last-bit change of the trajectory moves it by ~1e-14).  A round-off
# change of the trajectories (e.g. smic_codegen.vmath's sin/cos, < 1 ulp from the libm's)
# moves them by up to 6e-14 absolute; compared to 1e-13 absolute, far below their limits.
ROUNDOFF_ATOL = {"M2-9a": 1e-13, "M2-9b": 1e-13}


def _same(a, b, row_id=""):
    if a is None or b is None:
        return a is b
    return a == b or math.isclose(a, b, rel_tol=1e-9,
                                  abs_tol=ROUNDOFF_ATOL.get(row_id, 1e-15))


def test_same_ids_in_the_same_order(report):
    assert [r["id"] for r in _rows(report)] == [r["id"] for r in FROZEN]


@pytest.mark.parametrize("i", range(len(FROZEN)), ids=[r["id"] for r in FROZEN])
def test_same_row(report, i):
    got, want = _rows(report)[i], FROZEN[i]
    assert got["id"] == want["id"]
    assert got["limit"] == want["limit"], (got["limit"], want["limit"])
    assert got["hard"] == want["hard"]
    assert got["passed"] == want["passed"]
    assert _same(got["measured"], want["measured"], want["id"]), (got["measured"],
                                                                   want["measured"])


def test_a_changed_limit_is_caught():
    """The comparison can fail: a table whose limit moved by one ulp is not the frozen one."""
    row = dict(FROZEN[1])
    moved = dict(row, limit=math.nextafter(row["limit"], 1.0))
    assert moved["limit"] != row["limit"]
    assert not _same(row["measured"] * 1.001, row["measured"])
