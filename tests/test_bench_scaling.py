"""Smoke test of the scaling benchmark (bench/python/smic_bench/scaling.py, --quick): it
compiles into its own temporary cache, reports the per-file breakdown, and its target rows."""

from __future__ import annotations

import io
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench" / "python"))

from smic_bench import scaling, suite  # noqa: E402


def test_scaling_quick_fills_its_section_and_targets():
    before = os.environ.get("SMIC_CACHE_DIR")
    out: dict = {}
    scaling.run(suite.Settings(quick=True, log=io.StringIO()), out)
    assert os.environ.get("SMIC_CACHE_DIR") == before  # the temporary cache is gone again
    comp = out["scaling"]["compile"]["arm3 (tutorial)"]
    assert comp["nq"] == 6 and comp["variants"] == ["nominal"] and comp["cold_s"] > 0
    assert set(comp["seconds"]["files_cpu"]) == set(comp["size_kB"])
    steps = out["scaling"]["steps"]
    assert {v["nq"] for v in steps.values()} == {4, 6}
    for label, v in steps.items():  # a step time from a difference of two noisy timings
        assert v["success"] and v["ns_median"] > 0, (label, v)
    md = "\n".join(scaling.markdown(out))
    assert "smic_arm3_cl_nominal.c" in md and "| arm3 (tutorial) | 6 |" in md
    # no 12-coordinate case in a quick run: no target rows; with one, both rows and verdicts
    assert scaling.targets(out) == []
    fake = {"scaling": {"compile": {"x (12)": {**comp, "nq": 12, "cold_s": 9.0}},
                        "steps": {"Panda x": {**steps["model1"], "nq": 12, "ns_median": 4000.0}}}}
    rows = scaling.targets(fake)
    assert [r["met"] for r in rows] == [False, True]
