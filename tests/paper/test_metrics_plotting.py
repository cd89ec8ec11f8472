"""Tests for smic.metrics and smic.plotting on synthetic results with known answers.

The fake results are built from closed-form signals: a contact force that starts between two
samples at t0 and settles exponentially, F = F_d (1 - exp(-(t - t0)/tau)), so that
T_F = t0 + tau ln 20 - t_c; a base deflection with a known jump-and-decay or damped-sine
overshoot; and offsets that push single criteria over their limits. Every criterion is checked
once where it must pass and once where it must fail.

metrics/plotting are imported as ``smic.metrics``/``smic.plotting`` when the package imports,
else straight from ``python/smic/*.py`` (e.g. when the compiled extension is not built).
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import os
import struct
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from fake_result import FakeResult  # tests/ is on sys.path (conftest)

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "python" / "smic"


def _load(name: str):
    try:
        return importlib.import_module(f"smic.{name}")
    except (ImportError, OSError):  # e.g. smic/__init__ imports an unbuilt extension
        path = SRC / f"{name}.py"
        spec = importlib.util.spec_from_file_location(f"_smic_{name}_standalone", path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod  # dataclasses need the module registered
        spec.loader.exec_module(mod)
        return mod


metrics = importlib.import_module("smic.paper.metrics_model1")
plotting = _load("plotting")

# ----------------------------------------------------------------------------------------------
# synthetic results

F_D = 2.25
K = 2000.0
K_W = 1000.0
Y_ST = -4.5 * 9.81 / K
Y_E0 = 0.910938
DT = 1e-3
T_END = 8.0
LN20 = math.log(20.0)


def _time(dt=DT, t_end=T_END):
    return np.arange(int(round(t_end / dt)) + 1) * dt


def _force(t, t0, tau, offset=0.0):
    s = t - t0
    return np.where(s > 0.0, F_D * (1.0 - np.exp(-np.clip(s, 0.0, None) / tau)) + offset, 0.0)


def _common(t, data, case, k=K):
    data.setdefault("q.theta1", np.radians(60.0 + 2.0 * t))
    data.setdefault("q.theta2", np.radians(30.0 + 1.25 * t))
    for c in ("y", "x", "theta1", "theta2"):
        data[f"qd.{c}"] = np.gradient(data[f"q.{c}"], t)
    data.setdefault("u.theta1", 3.0 + 0.2 * np.sin(t))
    data.setdefault("u.theta2", 0.3 + 0.1 * np.cos(t))
    data["xd.x_b"] = 0.1 * t
    data["e.x_e"] = data["ee.x"] - data["xd.x_e"]
    data["e.y_e"] = data["ee.y"] - data["xd.y_e"]
    data["e.x_b"] = data["q.x"] - data["xd.x_b"]
    for row in ("x_e", "y_e", "x_b"):
        data["s." + row] = 1e-4 * np.tanh(data["e." + row])
    normal = (1.0, 0.0) if case == "wall" else (0.0, 1.0)
    meta = {
        "case": case,
        "F_d": F_D,
        "k": k,
        "y_st": -4.5 * 9.81 / k,
        "normal": normal,
        "base_velocity": 0.1,
        "x_target": 0.7,
        "dt": float(t[1] - t[0]),
    }
    return FakeResult(t, data, meta)


def make_wall(
    *,
    t0=4.0805,  # onset between samples -> t_c = 4.081 (first sample with F > 0)
    tau_f=0.08,
    f_offset=0.0,
    f_spike=0.0,
    f_gap=None,
    lead=0.45e-3,
    x_final_err=0.0,
    ey_amp=0.0,
    vib_a=1.0e-3,
    vib_tau=0.1,
    base_bump=0.0,
    fx_offset=0.0,
    meta_extra=None,
):
    t = _time()
    f = _force(t, t0, tau_f, f_offset)
    if f_spike:
        f = f + f_spike * np.exp(-(((t - 4.2) / 0.005) ** 2))
    if f_gap is not None:
        f = np.where((t >= f_gap[0]) & (t <= f_gap[1]), 0.0, f)
    t_c = t[np.flatnonzero(f > 0)[0]] if np.any(f > 0) else np.inf
    after = t >= t_c
    xd0 = np.minimum(0.25 + 0.11 * t, 0.7)
    s = np.clip(t - t_c, 0.0, None)
    ee_x = xd0 + np.where(after, lead * np.exp(-s / 0.05), lead) + x_final_err * (t > 7.5)
    xd1 = np.full_like(t, Y_E0)
    ee_y = xd1 + ey_amp * np.sin(2.0 * np.pi * t)
    q_y = Y_ST + np.where(after, vib_a * np.exp(-s / vib_tau), 0.0)
    data = {
        "q.y": q_y,
        "q.x": 0.1 * t + base_bump * (t > 5.0),
        "ee.x": ee_x,
        "ee.y": ee_y,
        "f.contact": f,
        "u.x": f + fx_offset,
        "xd.x_e": xd0,
        "xd.y_e": xd1,
    }
    r = _common(t, data, "wall")
    r.meta.update(meta_extra or {})
    return r


def make_roof(
    *,
    t0=4.0555,  # -> t_c = 4.056
    tau_f=0.15,
    vib_b=0.2e-3,
    sigma=8.0,
    omega_d=20.0,
    y_final_offset=0.0,
    ex_bump=0.0,
    base_bump=0.0,
    fx=0.0,
    k=K,
):
    t = _time()
    f = _force(t, t0, tau_f)
    t_c = t[np.flatnonzero(f > 0)[0]] if np.any(f > 0) else np.inf
    after = t >= t_c
    s = np.clip(t - t_c, 0.0, None)
    y_w = Y_E0 + 0.010
    xd1 = Y_E0 + np.clip(0.01 * (t - 3.0), 0.0, 0.01225)
    ee_y = np.where(after, y_w + f / K_W, xd1 + 0.45e-3)
    osc = np.where(after, vib_b * np.exp(-sigma * s) * np.sin(omega_d * s), 0.0)
    y_st = -4.5 * 9.81 / k
    q_y = y_st - f / k + osc + y_final_offset * (t > 6.0)
    xd0 = 0.25 + 0.1 * t
    data = {
        "q.y": q_y,
        "q.x": 0.1 * t + base_bump * (t > 5.0),
        "ee.x": xd0 + ex_bump * (t > 5.0),
        "ee.y": ee_y,
        "f.contact": f,
        "u.x": np.full_like(t, fx),
        "xd.x_e": xd0,
        "xd.y_e": xd1,
    }
    return _common(t, data, "roof", k=k)


def crit(criteria, cid):
    (c,) = [c for c in criteria if c.id == cid]
    return c


def damped_sine_peak(b, sigma, omega_d):
    s_star = math.atan(omega_d / sigma) / omega_d
    return b * math.exp(-sigma * s_star) * math.sin(omega_d * s_star)


# ----------------------------------------------------------------------------------------------
# scalar metrics, known answers


def test_contact_time_first_positive_sample():
    r = make_wall()
    assert metrics.contact_time(r.time, r["f.contact"]) == pytest.approx(4.081, abs=1e-12)
    assert math.isnan(metrics.contact_time(r.time, np.zeros_like(r.time)))


@pytest.mark.parametrize("tau", [0.05, 0.08, 0.14, 0.25])
def test_force_settling_time_matches_exponential(tau):
    r = make_wall(tau_f=tau)
    expected = 4.0805 + tau * LN20 - 4.081
    got = metrics.force_settling_time(r.time, r["f.contact"], F_D)
    assert got == pytest.approx(expected, abs=2e-5)


def test_force_settling_time_edge_cases():
    t = _time()
    # never settles: still outside the band at the end
    f = np.where(t > 4.0, 1.0, 0.0)
    assert metrics.force_settling_time(t, f, F_D) == math.inf
    # contact from the first sample at exactly F_d: settled at once
    assert metrics.force_settling_time(t, np.full_like(t, F_D), F_D) == 0.0
    # no contact
    assert math.isnan(metrics.force_settling_time(t, np.zeros_like(t), F_D))


def test_vibration_settling_time_matches_exponential():
    a, tau = 1.0e-3, 0.1
    r = make_wall(vib_a=a, vib_tau=tau)
    t_c = 4.081
    dev = r["q.y"] - Y_ST
    got = metrics.vibration_settling_time(r.time, dev, t_c)
    assert got == pytest.approx(tau * math.log(a / 0.15e-3), abs=2e-5)
    # a deviation that never leaves the band
    assert metrics.vibration_settling_time(r.time, 0.1e-3 * np.ones_like(dev), t_c) == 0.0


def test_summary_known_values_wall():
    a, tau = 1.0e-3, 0.1
    r = make_wall(vib_a=a, vib_tau=tau, fx_offset=0.05, lead=0.45e-3)
    s = metrics.summary(r)
    assert s["case"] == "wall" and s["in_contact"]
    assert s["t_contact"] == pytest.approx(4.081, abs=1e-12)
    assert s["F_final"] == pytest.approx(F_D, abs=1e-9)
    assert s["F_error"] == pytest.approx(0.0, abs=1e-9)
    assert s["F_settling_time"] == pytest.approx(0.08 * LN20 - 0.0005, abs=2e-5)
    assert s["vibration_peak"] == pytest.approx(a, rel=1e-12)
    assert s["vibration_peak_time"] == pytest.approx(4.081, abs=1e-12)
    assert s["vibration_late_max"] == pytest.approx(a * math.exp(-0.5 / tau), rel=1e-6)
    assert s["vibration_settling_time"] == pytest.approx(tau * math.log(a / 0.15e-3), abs=2e-5)
    assert s["Fx_final"] == pytest.approx(F_D + 0.05, abs=1e-9)
    assert s["pre_contact_lead"] == pytest.approx(0.45e-3, abs=1e-12)
    assert s["pos_error_final"] == pytest.approx(0.0, abs=1e-12)
    assert s["contact_lost_time"] == 0.0
    assert s["F_peak"] == pytest.approx(F_D, abs=1e-9)  # monotone rise, no overshoot


def test_summary_known_values_roof_damped_sine():
    b, sigma, wd = 0.2e-3, 8.0, 20.0
    r = make_roof(vib_b=b, sigma=sigma, omega_d=wd)
    s = metrics.summary(r)
    assert s["case"] == "roof"
    assert s["t_contact"] == pytest.approx(4.056, abs=1e-12)
    assert s["vibration_peak"] == pytest.approx(damped_sine_peak(b, sigma, wd), rel=1e-3)
    assert s["base_shift_final"] == pytest.approx(-F_D / K, abs=1e-12)
    assert s["F_settling_time"] == pytest.approx(4.0555 + 0.15 * LN20 - 4.056, abs=2e-5)
    assert s["vibration_settling_time"] == 0.0  # peak 0.115 mm < 0.15 mm band


# ----------------------------------------------------------------------------------------------
# every criterion passes on the nominal signal and fails on a violating one


def test_nominal_wall_all_pass():
    cs = metrics.model1_metrics(make_wall())
    ids = [c.id for c in cs]
    assert ids == ["C1-1", "C1-2", "C1-3", "C1-3s", "C1-4a", "C1-4b", "C1-5", "C1-6",
                   "C1-7a", "C1-7b", "C1-8", "C1-9", "C1-10"]
    failed = [c.id for c in cs if not c.passed]
    assert failed == []
    assert not crit(cs, "C1-3s").hard and crit(cs, "C1-3").hard


def test_nominal_roof_all_pass():
    cs = metrics.model1_metrics(make_roof())
    ids = [c.id for c in cs]
    assert ids == ["C2-1", "C2-2", "C2-3", "C2-4", "C2-5a", "C2-5b", "C2-6a", "C2-6b", "C2-7"]
    assert [c.id for c in cs if not c.passed] == []
    assert not crit(cs, "C2-5a").hard and not crit(cs, "C2-5b").hard


WALL_CASES = [
    # (id, builder kwargs, expected measured (or None), passed); the failing cases sit just
    # outside the limit so that a loosened limit is caught too
    ("C1-1", dict(t0=4.0805), 4.081, True),
    ("C1-1", dict(t0=4.2605), 4.261, False),
    ("C1-1", dict(t0=3.9405), 3.941, False),
    ("C1-2", dict(f_offset=0.019), 0.019, True),
    ("C1-2", dict(f_offset=-0.021), 0.021, False),
    ("C1-3", dict(tau_f=0.16), 0.16 * LN20 - 0.0005, True),
    ("C1-3", dict(tau_f=0.17), 0.17 * LN20 - 0.0005, False),
    ("C1-3s", dict(tau_f=0.11), 0.11 * LN20 - 0.0005, True),
    ("C1-3s", dict(tau_f=0.12), 0.12 * LN20 - 0.0005, False),
    ("C1-4a", dict(f_gap=(4.10, 4.12)), 0.0, True),  # bounce inside the 0.05 s grace
    ("C1-4a", dict(f_gap=(5.0, 5.0095)), 0.010, False),  # 10 samples lost
    ("C1-4a", dict(f_gap=(5.0, 5.0005)), 0.001, False),  # a single lost sample
    ("C1-4b", dict(f_spike=2.7), None, True),
    ("C1-4b", dict(f_spike=2.85), None, False),
    ("C1-5", dict(x_final_err=0.09e-3), 0.09, True),
    ("C1-5", dict(x_final_err=-0.11e-3), 0.11, False),
    ("C1-6", dict(ey_amp=0.48e-3), 0.48, True),
    ("C1-6", dict(ey_amp=0.52e-3), 0.52, False),
    ("C1-7a", dict(vib_a=1.45e-3, vib_tau=0.05), 1.45, True),
    ("C1-7a", dict(vib_a=1.55e-3, vib_tau=0.05), 1.55, False),
    ("C1-7b", dict(vib_a=1.0e-3, vib_tau=0.26), 1.0 * math.exp(-0.5 / 0.26), True),
    ("C1-7b", dict(vib_a=1.2e-3, vib_tau=0.256), 1.2 * math.exp(-0.5 / 0.256), False),
    ("C1-8", dict(fx_offset=0.09), 0.09, True),
    ("C1-8", dict(fx_offset=-0.11), 0.11, False),
    ("C1-9", dict(base_bump=0.95e-3), 0.95, True),
    ("C1-9", dict(base_bump=-1.05e-3), 1.05, False),
    ("C1-10", dict(lead=0.54e-3), 0.54, True),
    ("C1-10", dict(lead=0.56e-3), 0.56, False),
    ("C1-10", dict(lead=0.34e-3), 0.34, False),
    ("C1-10", dict(lead=0.9e-3, meta_extra={"K_m": [50.0, 50.0, 50.0]}), 0.9, True),
    ("C1-10", dict(lead=0.45e-3, meta_extra={"K_m": np.diag([50.0, 50.0, 50.0])}), 0.45, False),
]


@pytest.mark.parametrize("cid,kw,expected,passed", WALL_CASES)
def test_wall_criterion(cid, kw, expected, passed):
    c = crit(metrics.model1_metrics(make_wall(**kw)), cid)
    assert c.passed is passed, c
    if expected is not None:
        assert c.measured == pytest.approx(expected, rel=1e-4, abs=1e-9)


def test_c1_7b_window_starts_half_a_second_after_contact():
    # jump-and-decay: late max = A exp(-0.5/tau) exactly at t_c + 0.5 s
    a, tau = 1.0e-3, 0.25
    c = crit(metrics.model1_metrics(make_wall(vib_a=a, vib_tau=tau)), "C1-7b")
    assert c.measured == pytest.approx(1e3 * a * math.exp(-0.5 / tau), rel=1e-6)
    assert c.passed is (1e3 * a * math.exp(-0.5 / tau) <= 0.15)


ROOF_CASES = [
    ("C2-1", dict(t0=4.0555), 4.056, True),
    ("C2-1", dict(t0=4.2105), 4.211, False),
    ("C2-1", dict(t0=3.9405), 3.941, False),
    ("C2-2", dict(), 0.0, True),
    ("C2-3", dict(tau_f=0.20), 0.20 * LN20 - 0.0005, True),
    ("C2-3", dict(tau_f=0.21), 0.21 * LN20 - 0.0005, False),
    ("C2-4", dict(y_final_offset=0.019e-3), 0.019, True),
    ("C2-4", dict(y_final_offset=-0.021e-3), 0.021, False),
    ("C2-5a", dict(vib_b=2.5e-3), 1e3 * damped_sine_peak(2.5e-3, 8.0, 20.0), True),
    ("C2-5a", dict(vib_b=2.69e-3), 1e3 * damped_sine_peak(2.69e-3, 8.0, 20.0), False),
    ("C2-5b", dict(vib_b=0.0), 1e3 * F_D / K * (1 - math.exp(-(8.0 - 4.0555) / 0.15)), True),
    ("C2-5b", dict(vib_b=0.0, k=1550.0), 1e3 * F_D / 1550.0, True),
    ("C2-5b", dict(vib_b=0.0, k=1400.0), 1e3 * F_D / 1400.0, False),
    ("C2-6a", dict(ex_bump=0.48e-3), 0.48, True),
    ("C2-6a", dict(ex_bump=-0.52e-3), 0.52, False),
    ("C2-6b", dict(base_bump=0.95e-3), 0.95, True),
    ("C2-6b", dict(base_bump=1.05e-3), 1.05, False),
    ("C2-7", dict(fx=0.048), 0.048, True),
    ("C2-7", dict(fx=-0.052), 0.052, False),
]


@pytest.mark.parametrize("cid,kw,expected,passed", ROOF_CASES)
def test_roof_criterion(cid, kw, expected, passed):
    c = crit(metrics.model1_metrics(make_roof(**kw)), cid)
    assert c.passed is passed, c
    assert c.measured == pytest.approx(expected, rel=1e-3, abs=1e-7)


def test_c2_2_force_error_fails():
    r = make_roof()
    r._data["f.contact"] = np.where(r["f.contact"] > 0, r["f.contact"] + 0.05, 0.0)
    c = crit(metrics.model1_metrics(r), "C2-2")
    assert not c.passed and c.measured == pytest.approx(0.05, rel=1e-6)


def test_cross_case():
    ok = metrics.cross_case_metrics(make_wall(tau_f=0.08), make_roof(tau_f=0.15))
    c3, c5 = crit(ok, "C2-3x"), crit(ok, "C2-5x")
    assert c3.passed and not c3.hard
    assert c3.measured == pytest.approx(0.15 * LN20 - 0.08 * LN20, abs=3e-5)
    assert c5.passed  # roof peak 0.115 mm < wall peak 1.0 mm
    bad = metrics.cross_case_metrics(make_wall(tau_f=0.08, vib_a=0.05e-3),
                                     make_roof(tau_f=0.05))
    assert not crit(bad, "C2-3x").passed
    assert not crit(bad, "C2-5x").passed


def test_no_contact_is_graceful():
    r = make_wall(t0=100.0)  # force never positive
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cs = metrics.model1_metrics(r)
        s = metrics.summary(r)
        table = metrics.format_table(cs)
        js = metrics.to_jsonable(cs)
        rr = make_roof(t0=100.0)
        cr = metrics.model1_metrics(rr)
        cx = metrics.cross_case_metrics(r, rr)
    assert math.isnan(s["t_contact"]) and not s["in_contact"]
    for cid in ("C1-1", "C1-2", "C1-3", "C1-3s", "C1-4a", "C1-4b", "C1-7a", "C1-7b", "C1-8"):
        assert not crit(cs, cid).passed, cid
    for cid in ("C2-1", "C2-2", "C2-3", "C2-5a", "C2-5b", "C2-4"):
        assert not crit(cr, cid).passed, cid
    assert not any(c.passed for c in cx)
    assert "nan" in table
    json.dumps(js, allow_nan=False)
    assert crit(cs, "C1-1").measured != crit(cs, "C1-1").measured  # NaN


def test_case_inference_and_errors():
    r = make_roof()
    del r.meta["case"]
    assert metrics.model1_metrics(r)[0].id == "C2-1"  # inferred from the normal
    r.meta["case"] = "floor"
    with pytest.raises(ValueError):
        metrics.model1_metrics(r)
    r2 = make_wall()
    del r2._data["u.x"]
    with pytest.raises(KeyError, match="u.x"):
        metrics.model1_metrics(r2)


def test_format_table_and_json():
    cs = metrics.model1_metrics(make_wall(tau_f=0.25))
    table = metrics.format_table(cs)
    lines = table.splitlines()
    assert lines[0].split()[:3] == ["id", "kind", "measured"]
    assert len(lines) == len(cs) + 3
    row = [ln for ln in lines if ln.startswith("C1-3 ")][0]
    assert "FAIL" in row and "HARD" in row
    assert lines[-1] == f"{len(cs) - 2}/{len(cs)} criteria met; 2 not met (1 HARD)"
    js = metrics.to_jsonable(cs)
    text = json.dumps(js, allow_nan=False)
    back = json.loads(text)
    assert [d["id"] for d in back] == [c.id for c in cs]
    c1 = [d for d in back if d["id"] == "C1-1"][0]
    assert c1["limit"] == [3.95, 4.25] and c1["passed"] is True and c1["unit"] == "s"


def test_criterion_is_frozen():
    c = metrics.model1_metrics(make_wall())[0]
    with pytest.raises(AttributeError):
        c.passed = False  # type: ignore[misc]


# ----------------------------------------------------------------------------------------------
# plotting


def _png_size(path: Path):
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", head[16:24])


@pytest.mark.parametrize("scenario, overrides", [("model1-wall", {}), ("model1-roof", {}),
                                                ("model1-wall", {"sim.t_final": 2.0})],
                         ids=["wall", "roof", "no-contact"])
def test_plot_model1_writes_pngs(tmp_path, scenario, overrides):
    import smic
    from smic.paper.figures_model1 import plot_model1

    r = smic.simulate(smic.scenario(scenario), overrides)
    paths = plot_model1(r, tmp_path / "figs")
    assert len(paths) == 9 and len(set(paths)) == 9
    suffixes = ["ee_x", "ee_y", "base_x", "force", "vibration", "joints", "base_force",
                "torques", "overview"]
    for p, suf in zip(paths, suffixes):
        assert p.exists() and p.stat().st_size > 10_000, p
        assert p.name == f"{scenario.replace('-', '_')}_{suf}.png"
    assert _png_size(paths[3]) == (960, 510)  # 6.4 x 3.4 in at 150 dpi
    assert _png_size(paths[-1]) == (1500, 1800)  # 10 x 12 in at 150 dpi


def test_plot_channels(tmp_path):
    r = make_wall()
    p = plotting.plot_channels(r, ["q.theta1", "u.x", "s.x_e"], tmp_path / "sub" / "ch.png",
                               title="channels")
    assert p.exists() and p.stat().st_size > 5_000
    w, h = _png_size(p)
    assert (w, h) == (960, int(round((1.2 + 1.5 * 3) * 150)))
    with pytest.raises(ValueError):
        plotting.plot_channels(r, [], tmp_path / "empty.png")
    with pytest.raises(KeyError):
        plotting.plot_channels(r, ["nope"], tmp_path / "nope.png")


def test_channel_units():
    units = plotting.channels.channel_units
    r = make_wall()
    assert units(r) == {}  # no units: labels carry the channel name alone
    r.units = tuple(f"unit of {c}" for c in r.channels)  # parallel to r.channels
    assert units(r)["q.theta1"] == "unit of q.theta1"
    r.units = {"q.y": "mm"}
    assert units(r) == {"q.y": "mm"}


def test_plotting_needs_no_pyplot(tmp_path):
    """Importing plotting loads no matplotlib; plotting never loads pyplot."""
    code = f"""
import importlib.util, sys
import smic.plotting as m
assert "matplotlib" not in sys.modules, "matplotlib imported at module import"
import numpy as np
class R:
    time = np.linspace(0, 1, 101)
    channels = ("a",)
    meta = {{}}
    def __getitem__(self, k): return np.sin(self.time)
m.plot_channels(R(), ["a"], {str(tmp_path / "a.png")!r})
assert "matplotlib.pyplot" not in sys.modules, "pyplot was imported"
print("ok")
"""
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
    assert (tmp_path / "a.png").stat().st_size > 0
