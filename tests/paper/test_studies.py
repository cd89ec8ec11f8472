"""The studies of `smic reproduce` (issue 4): the claims the report makes, asserted with the
tolerances of docs/method.md on short grids (the full scans run in the command)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from smic.paper import studies


def _by_id(crits):
    return {c.id: c for c in crits}


def test_v14_tikhonov_slopes():
    res = studies.tikhonov(stiffness=(2e3, 2e4, 2e5, 2e6))
    for c in res["criteria"]:
        assert c.passed, (c.id, c.measured, c.limit)
    for (case, start), s in res["data"]["series"].items():
        assert s["slope_pos"] <= -0.4 and s["slope_vel"] <= -0.4  # never worse than O(eps)


def test_v15_fast_law_damps_a_stiff_base_and_sfast_at_nominal_k():
    res = studies.fast_law_damping(stiff=(2e5,), kp_nominal=(0.0, 28.7), omega_s=(4.0, 20.0))
    c = _by_id(res["criteria"])
    assert c["V-15 k=2e+05 on"].measured >= 0.6
    assert c["V-15 k=2e+05 off"].measured <= 0.1
    z = {(r["omega_s"], r["K_p"]): r["zeta"] for r in res["sfast"]}
    # docs/method.md §1.9: at the paper's k and omega_s = 20 a positive K_p reduces the damping ...
    assert z[(20.0, 28.7)] < z[(20.0, 0.0)]
    # ... and only helps when the slow bandwidth is 4-5 rad/s
    assert z[(4.0, 28.7)] > z[(4.0, 0.0)]
    assert z[(20.0, 0.0)] == pytest.approx(0.42, abs=0.03)  # prototype value, y_k = measured


def test_mismatch_smic_is_robust_classical_impedance_is_not():
    res = studies.mismatch(errors=(-0.3, 0.0, 0.3))
    c = _by_id(res["criteria"])
    assert c["B-1"].passed and c["B-2"].passed
    imp = [r for r in res["rows"] if r["law"] == "impedance" and r["error"] == 0.3][0]
    assert imp["force_error_final"] > 0.1  # the baseline really degrades (not a vacuous win)


def test_ablation_rigid_configuration_misses_the_roof():
    res = studies.ablation(cases=("model1-roof",))
    assert _by_id(res["criteria"])["A-1"].passed
    rows = {r["variant"]: r for r in res["rows"]}
    assert math.isnan(rows["y_k = rigid"]["t_contact"])
    assert abs(rows["y_k = quasi_static"]["F_final"] - 2.25) < 0.02


def test_impact_scan_settles_at_the_desired_force():
    res = studies.impact(speeds=(0.005, 0.05), stiffness=(1000.0, 1e4))
    c = _by_id(res["criteria"])
    assert c["D-2x"].passed  # faster impact, higher peak
    assert all(r["success"] for r in res["rows"])


@pytest.mark.parametrize("case", ["model1-wall", "model1-roof"])
def test_sliding_surface_realises_the_target_impedance(case):
    res = studies.impedance_fit(case)
    c = _by_id(res["criteria"])
    assert c[f"E-1 {case} rigid"].passed, c[f"E-1 {case} rigid"].measured
    assert c[f"E-2 {case} flexible"].passed


def test_reproduce_quick_writes_report_and_figures(tmp_path):
    from smic.paper.reproduce import run

    rep = run(tmp_path, quick=True)
    md = (tmp_path / "report.md").read_text()
    js = json.loads((tmp_path / "report.json").read_text())
    assert "C1-1" in md and "V-14a pos model1-wall" in md and "irreproducible" in md
    assert js["provenance"]["codegen_hash"]["model1"]
    hard_fail = [r["id"] for s in rep["sections"] for r in s["rows"] if r["hard"] and not r["passed"]]
    assert not hard_fail, hard_fail
    for stem in ("study1_ablation", "study3_tikhonov", "model1_wall_overview"):
        assert (tmp_path / f"{stem}.png").stat().st_size > 10_000
    assert (tmp_path / "study3_tikhonov.pdf").exists()
    assert np.isfinite(rep["provenance"]["wall_time_s"])
    # summary.json, written last, vouches for the report and every figure
    import smic

    files = smic.verify_output(tmp_path)
    assert {"report.json", "report.md", *rep["figures"]} == set(files)
