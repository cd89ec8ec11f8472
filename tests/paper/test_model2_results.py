"""Model-2 results side: the §3.10 criteria, the summary, the figures and ``smic run model2-*``.

(a) the default scenario ``model2-wall`` (one run, module fixture) passes every HARD criterion
    and computes the SOFT ones;
(b) synthetic, closed-form Model-2 trajectories with known answers: the base drives along a
    circle arc of curvature kappa parameterised by its arc length s(t) (so x_b, y_b, psi_b and
    the wheel angles are exact and satisfy both constraints), the contact force settles
    exponentially after an onset between two samples, and offsets of known size push single
    criteria over their limits: each HARD criterion has a case where it, and only it, fails;
(c) the figures are written as PNGs;
(d) ``smic run model2-wall`` writes its outputs (subprocess, 4 s horizon);
(e) the paper-literal scenario (s_K = 1) runs and its criteria are computed (docs/method.md §3.6: only
    the model properties are asserted there).
"""

from __future__ import annotations

import json
import math
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fake_result import FakeResult  # tests/ is on sys.path (conftest)

import smic
from smic.paper import figures_model2 as p2
from smic.paper import metrics_model2 as m2

HARD_IDS = ("M2-1", "M2-2a", "M2-2b", "M2-2c", "M2-3", "M2-4a", "M2-4b", "M2-5a", "M2-5b",
            "M2-5c", "M2-5d", "M2-6a", "M2-6b", "M2-6c", "M2-9a", "M2-9b")
SOFT_IDS = ("M2-2s", "M2-7a", "M2-7b")
REPORT_IDS = ("M2-8a", "M2-8b", "M2-8c", "M2-8d")  # measured, no verdict
# computable without contact (everything else is NaN and fails then)
CONTACT_FREE = ("M2-4a", "M2-4b", "M2-5c", "M2-5d", "M2-6a", "M2-6b", "M2-9a", "M2-9b")


def _by_id(criteria):
    return {c.id: c for c in criteria}


# ----------------------------------------------------------------------------------------------
# (a) the default scenario


@pytest.fixture(scope="module")
def run():
    r = smic.simulate(smic.scenario("model2-wall"))
    assert r.success, r.message
    return r


@pytest.fixture(scope="module")
def criteria(run):
    return _by_id(m2.model2_metrics(run))


def test_default_ids_and_kinds(criteria):
    assert set(criteria) == set(HARD_IDS) | set(SOFT_IDS) | set(REPORT_IDS)
    assert {i for i, c in criteria.items() if c.hard} == set(HARD_IDS)
    assert {i for i, c in criteria.items() if c.passed is None} == set(REPORT_IDS)
    assert all(criteria[i].limit is None for i in REPORT_IDS)


@pytest.mark.parametrize("cid", HARD_IDS)
def test_default_hard_criterion_passes(criteria, cid):
    c = criteria[cid]
    assert c.passed, f"{cid}: {c.criterion}: measured {c.measured} {c.unit}, limit {c.limit}"


@pytest.mark.parametrize("cid", SOFT_IDS + REPORT_IDS)
def test_default_soft_criterion_computed(criteria, cid):
    assert math.isfinite(criteria[cid].measured), cid


def test_default_summary_consistent(run, criteria):
    s = m2.model2_summary(run)
    t, f = run.time, run["f.contact"]
    assert s["in_contact"] and s["t_contact"] == float(t[np.argmax(f > 0)])
    assert s["F_final"] == pytest.approx(np.mean(f[t >= t[-1] - 2.0 - 1e-9]), rel=1e-12)
    assert criteria["M2-2a"].measured == pytest.approx(abs(s["F_final"] - 2.5), rel=1e-12)
    assert s["base_roll_max"] == pytest.approx(np.max(np.abs(run["q.phi_b"])), rel=1e-12)
    # base speed from the wheel rates equals the speed of the recorded base path
    v_fd = np.hypot(np.gradient(run["q.x_b"], t), np.gradient(run["q.y_b"], t))
    v = m2.base_speed(run)
    assert np.max(np.abs(v - v_fd)[1:-1]) < 1e-3 * np.max(v)
    json.dumps(s)  # serialisable (NaN allowed; there is none here)


# ----------------------------------------------------------------------------------------------
# (b) synthetic trajectories

H = 2e-3  # s, recording interval
T_END = 10.0
R_W, B_W = 0.2, 0.5
KAPPA = 0.2  # 1/m, curvature of the base path
F_D = 2.5
DEG = math.pi / 180.0


def _erf(x):
    return np.vectorize(math.erf)(x)


def _quintic(t, a, b, T):
    s = np.clip(t / T, 0.0, 1.0)
    return a + (b - a) * s**3 * (10 - 15 * s + 6 * s**2)


def _gauss(t, t0, w):
    return np.exp(-(((t - t0) / w) ** 2))


def make(*, t0=2.7501, tau=0.1, f_offset=0.0, f_spike=0.0, f_gap=None, no_contact=False,
         v_peak=1.5, v_late=0.1, ey_late=0.5e-3, bx=0.02, cx=0.5e-3, bz=0.06, cz=1.5e-3,
         head_late=0.0, pitch_late=0.0, th0=0.13, th_amp=0.1, ph0=-0.95, ph_amp=0.5,
         z_step=0.0, psi_drift=0.0, y_slip=0.0, heading_turns=0, h=H):
    """A closed-form Model-2 trajectory (SI units; angles in deg), sampled every ``h`` s."""
    t = np.arange(int(round(T_END / h)) + 1) * h
    # base: speed v(t) = v_late + (v_peak - v_late) exp(-((t-1)/0.4)^2), arc length s(t)
    a, w = v_peak - v_late, 0.4
    v = v_late + a * _gauss(t, 1.0, w)
    s = v_late * t + a * w * math.sqrt(math.pi) / 2 * (_erf((t - 1.0) / w) + math.erf(1.0 / w))
    psi = KAPPA * s
    x_b, y_b = np.sin(psi) / KAPPA, (1.0 - np.cos(psi)) / KAPPA
    th_l, th_r = (1 - B_W * KAPPA) * s / R_W, (1 + B_W * KAPPA) * s / R_W
    thd_l, thd_r = (1 - B_W * KAPPA) * v / R_W, (1 + B_W * KAPPA) * v / R_W
    psi = psi + psi_drift * t  # breaks the yaw relation (M2-9a)
    y_b = y_b + y_slip * t  # lateral slip of the recorded path (M2-9b)
    # suspension
    z_b = -8.4e-3 + 0.3e-3 * np.exp(-t / 0.2) * np.sin(2 * np.pi * 3 * t)
    t_c_exact = t[np.argmax(t > t0)]
    z_b = z_b + z_step * (t >= t_c_exact)
    th_b = (th0 + th_amp * np.sin(2 * np.pi * t)) * DEG
    ph_b = (ph0 + ph_amp * np.sin(2 * np.pi * t)) * DEG
    # references (docs/method.md §3.8) and task errors
    xd0 = _quintic(t, 60 * DEG, 85 * DEG, 2.0)
    xd1 = np.zeros_like(t)
    xd2, xd3, xd4 = 3.0 + 0.1 * t, _quintic(t, 3.55, 4.5, 3.0), 4.0 - 0.25 * t
    early = t < 2.5
    e_head = np.where(early, 2.0 * DEG * np.sin(3 * t), head_late * DEG)
    e_pitch = np.where(early, 1.0 * DEG * np.sin(5 * t), pitch_late * DEG)
    theta1 = xd0 - psi + e_head + 2 * np.pi * heading_turns
    theta2, theta3 = (20 - 3 * t) * DEG, 0.5 * np.sin(t) * DEG
    theta4 = -theta2 - theta3 + e_pitch
    ee_x = xd2 + bx * _gauss(t, 1.0, 0.3) + cx
    ee_z = xd4 + bz * _gauss(t, 1.2, 0.3) + cz
    ee_y = xd3 + np.where(t < 3.5, 5e-3 * np.sin(4 * t), ey_late)
    # contact force
    if no_contact:
        f = np.zeros_like(t)
    else:
        ds = t - t0
        f = np.where(ds > 0, F_D * (1 - np.exp(-np.clip(ds, 0, None) / tau)) + f_offset, 0.0)
        if f_spike:
            f[np.argmin(np.abs(t - 3.5))] = f_spike
        if f_gap is not None:
            f[(t >= f_gap[0] - 1e-9) & (t < f_gap[1] - 1e-9)] = 0.0
    q = {"z_b": z_b, "theta_b": th_b, "phi_b": ph_b, "x_b": x_b, "y_b": y_b, "psi_b": psi,
         "theta_l": th_l, "theta_r": th_r, "theta1": theta1, "theta2": theta2,
         "theta3": theta3, "theta4": theta4}
    data = {f"q.{k}": val for k, val in q.items()}
    for k in ("z_b", "theta_b", "phi_b", "theta1", "theta2", "theta3", "theta4"):
        data[f"qd.{k}"] = np.gradient(q[k], t)
    data["qd.theta_l"], data["qd.theta_r"] = thd_l, thd_r
    data.update({"ee.x": ee_x, "ee.y": ee_y, "ee.z": ee_z, "f.contact": f})
    for row, xd in zip(("heading", "pitch", "x_e", "y_e", "z_e"), (xd0, xd1, xd2, xd3, xd4)):
        data["xd." + row] = xd
    for i, n in enumerate(("theta_l", "theta_r", "theta1", "theta2", "theta3", "theta4")):
        data[f"u.{n}"] = (i + 1) * np.sin(t + i)
    meta = {"model": "model2", "case": "wall", "F_d": F_D, "K_w": 1000.0,
            "wall_position": 4.4975, "dt": 2e-4, "normal": (0.0, 1.0, 0.0)}
    return FakeResult(t, data, meta)


def spec_velocity_map(q, r_w=R_W, b_w=B_W, slip=0.0):
    """S(q) of docs/method.md §3.3 written out in NumPy (``slip`` tilts the base velocity sideways)."""
    S = np.zeros((12, 9))
    S[0, 0] = S[1, 1] = S[2, 2] = 1.0
    psi = q[5] + slip
    S[3, 3] = S[3, 4] = r_w / 2 * math.cos(psi)
    S[4, 3] = S[4, 4] = r_w / 2 * math.sin(psi)
    S[5, 3], S[5, 4] = -r_w / (2 * b_w), r_w / (2 * b_w)
    S[6, 3] = S[7, 4] = 1.0
    for i in range(4):
        S[8 + i, 5 + i] = 1.0
    return S


def test_synthetic_nominal_values():
    """Every measurement equals its closed-form value."""
    c = _by_id(m2.model2_metrics(make()))
    assert c["M2-1"].measured == pytest.approx(2.752, abs=1e-12)  # first sample after 2.7501
    assert c["M2-2a"].measured == pytest.approx(0.0, abs=1e-12)  # exp(-(8 - 2.75)/0.1) ~ 0
    assert c["M2-2b"].measured == 0.0
    assert c["M2-2c"].measured == pytest.approx(F_D, abs=1e-12)
    assert c["M2-3"].measured == pytest.approx(0.5, rel=1e-9)  # mm
    assert c["M2-4a"].measured == pytest.approx(0.0, abs=1e-9)
    assert c["M2-4b"].measured == pytest.approx(0.0, abs=1e-9)
    assert c["M2-5a"].measured == pytest.approx(0.5, rel=1e-6)  # mm
    assert c["M2-5b"].measured == pytest.approx(1.5, rel=1e-6)
    assert c["M2-5c"].measured == pytest.approx(20.5, rel=1e-9)  # bump + offset at t = 1 s
    assert c["M2-5d"].measured == pytest.approx(61.5, rel=1e-9)
    assert c["M2-6a"].measured == pytest.approx(0.23, rel=1e-9)  # deg, sin = 1 at t = 0.25
    assert c["M2-6b"].measured == pytest.approx(1.45, rel=1e-9)
    assert c["M2-6c"].measured == pytest.approx(0.5, rel=1e-9)
    assert c["M2-7a"].measured == pytest.approx(1.5, rel=1e-12)  # v(1 s)
    assert c["M2-7b"].measured == pytest.approx(0.1, rel=1e-9)
    assert c["M2-8b"].measured == pytest.approx(0.0, abs=1e-6)  # mm: oscillation decayed
    assert c["M2-9a"].measured < 1e-13
    # circle sampled at h: the central-difference lateral velocity is O(h^2 v^2 kappa)
    assert 0.0 < c["M2-9b"].measured < 1e-5
    failed = [i for i, x in c.items() if x.passed is False]
    assert failed == [], failed


def test_synthetic_summary_values():
    s = m2.model2_summary(make())
    assert s["t_contact"] == pytest.approx(2.752, abs=1e-12)
    assert s["F_final"] == pytest.approx(F_D, abs=1e-12)
    assert s["F_peak"] == pytest.approx(F_D, abs=1e-12)
    assert s["ee_y_error_final"] == pytest.approx(0.5e-3, rel=1e-9)
    assert s["base_speed_max_before_contact"] == pytest.approx(1.5, rel=1e-12)
    assert s["base_roll_max"] == pytest.approx(1.45 * DEG, rel=1e-9)
    assert s["impact_jumps"]["z_b"] == pytest.approx(0.0, abs=1e-9)


# each HARD criterion, pushed over its limit by a known amount; (kwargs, failing id, value)
HARD_FAILS = [
    ({"t0": 3.2001}, "M2-1", 3.202),
    ({"t0": 2.4001}, "M2-1", 2.402),
    ({"f_offset": 0.3}, "M2-2a", 0.3),
    ({"f_gap": (5.0, 5.1)}, "M2-2b", 0.1),
    ({"f_spike": 8.0}, "M2-2c", 8.0),
    ({"ey_late": -1.5e-3}, "M2-3", 1.5),
    ({"head_late": 0.6}, "M2-4a", 0.6),
    ({"pitch_late": -0.6}, "M2-4b", 0.6),
    ({"cx": 6e-3}, "M2-5a", 6.0),
    ({"cz": -6e-3}, "M2-5b", 6.0),
    ({"bx": 0.11}, "M2-5c", 110.5),
    ({"bz": -0.11}, "M2-5d", 108.5),
    ({"th0": 2.95}, "M2-6a", 3.05),
    ({"ph0": -2.6, "ph_amp": 0.45}, "M2-6b", 3.05),
    ({"ph_amp": 1.2}, "M2-6c", 1.2),
    ({"psi_drift": 1e-7}, "M2-9a", 1e-6),
    # -sin(psi) * 0 + cos(psi) * 1e-3 with psi = kappa s in [0, 0.42] rad: max at psi = 0
    ({"y_slip": 1e-3}, "M2-9b", 1e-3),
]


@pytest.mark.parametrize("kw, cid, value", HARD_FAILS,
                         ids=[f"{c}-{i}" for i, (_, c, _) in enumerate(HARD_FAILS)])
def test_synthetic_hard_failure(kw, cid, value):
    c = _by_id(m2.model2_metrics(make(**kw)))
    tol = {"abs": H / 2} if cid == "M2-2b" else {"rel": 1e-4}  # a duration: one sample
    if cid == "M2-9b":  # the slip plus the O(h^2) difference error of the sampled circle
        tol = {"rel": 1e-3}
    assert c[cid].measured == pytest.approx(value, **tol), cid
    failed = {i for i, x in c.items() if x.hard and not x.passed}
    assert failed == {cid}


def test_synthetic_hard_failure_covers_every_hard_id():
    assert {cid for _, cid, _ in HARD_FAILS} == set(HARD_IDS)


def test_lateral_velocity_from_velocity_map():
    r = make()
    # the generated S(q) (default) and the S of docs/method.md §3.3 written out agree: no lateral velocity
    lat_gen, _ = m2.lateral_velocity(r)
    lat_spec, _ = m2.lateral_velocity(r, spec_velocity_map)
    assert np.max(np.abs(lat_gen)) < 1e-15 and np.max(np.abs(lat_spec)) < 1e-15
    # M2-9b is measured on the recorded path, not on S: a tilted map does not change it
    c = _by_id(m2.model2_metrics(r, velocity_map=lambda q: spec_velocity_map(q, slip=0.01)))
    assert c["M2-9b"].measured == _by_id(m2.model2_metrics(r))["M2-9b"].measured
    assert m2.named_metrics(r, velocity_map=lambda q: spec_velocity_map(q, slip=0.01))[
        "lat_map"] == pytest.approx(1.5 * math.sin(0.01), rel=1e-9)
    with pytest.raises(ValueError, match="velocity_map"):
        m2.model2_metrics(r, velocity_map=lambda q: np.zeros((12, 12)))


class _Shifted:
    """A recorded run with some channels offset (a wrong recorded motion), all else as recorded."""

    def __init__(self, r, **offsets):
        self._r, self._offsets = r, offsets
        self.time, self.channels, self.meta = r.time, r.channels, r.meta
        self.config = r.config

    def __getitem__(self, name):
        return np.asarray(self._r[name]) + self._offsets.get(name.replace(".", "_"), 0.0)


def test_m2_9b_depends_on_the_simulated_motion(run, criteria):
    """A heading 1e-3 rad off the recorded base path fails M2-9b; S(q) v cannot see it.

    The base drives at up to 1.75 m/s, so the path's lateral velocity against the shifted
    heading is up to 1.75 sin(1e-3) = 1.7e-3 m/s, 17 times the limit; the lateral velocity
    from the generated S(q) at the same (shifted) samples stays zero by construction.
    """
    assert criteria["M2-9b"].passed and criteria["M2-9b"].measured > 0.0
    bad = _Shifted(run, q_psi_b=1e-3)
    c = _by_id(m2.model2_metrics(bad))
    assert not c["M2-9b"].passed
    assert c["M2-9b"].measured == pytest.approx(np.max(m2.base_speed(run)) * math.sin(1e-3),
                                                rel=0.05)
    assert m2.named_metrics(bad)["lat_map"] < 1e-12


def test_soft_criteria_fail_when_out_of_band():
    c = _by_id(m2.model2_metrics(make(f_offset=0.1)))
    assert c["M2-2a"].passed and not c["M2-2s"].passed
    c = _by_id(m2.model2_metrics(make(v_peak=2.5, v_late=0.4)))
    assert c["M2-7a"].measured == pytest.approx(2.5, rel=1e-12) and not c["M2-7a"].passed
    assert c["M2-7b"].measured == pytest.approx(0.4, rel=1e-9) and not c["M2-7b"].passed
    assert {i for i, x in c.items() if x.hard and not x.passed} == set()


def test_impact_jump_reported():
    c = _by_id(m2.model2_metrics(make(z_step=2e-4)))
    assert c["M2-8b"].measured == pytest.approx(0.2, abs=1e-5)  # mm, a step at t_c
    assert c["M2-8b"].passed is None and c["M2-8b"].limit is None and not c["M2-8b"].hard
    assert "reported without a verdict" in c["M2-8b"].criterion


def test_heading_error_is_wrapped():
    c = _by_id(m2.model2_metrics(make(head_late=0.2, heading_turns=1)))
    assert c["M2-4a"].measured == pytest.approx(0.2, rel=1e-6)
    assert c["M2-4a"].passed


def test_no_contact_gives_nan_that_fails():
    r = make(no_contact=True)
    c = _by_id(m2.model2_metrics(r))
    for cid, x in c.items():
        if cid in CONTACT_FREE:
            assert math.isfinite(x.measured), cid
        else:
            assert math.isnan(x.measured) and not x.passed, cid
    s = m2.model2_summary(r)
    assert not s["in_contact"] and math.isnan(s["t_contact"]) and math.isnan(s["F_peak"])
    text = m2.format_table(list(c.values()))
    assert "nan" in text
    json.dumps(m2.to_jsonable(list(c.values())), allow_nan=False)


def test_short_result_and_missing_channel_raise():
    r = make()
    with pytest.raises(ValueError, match="two samples"):
        m2.model2_metrics(FakeResult(r.time[:1], {k: r[k][:1] for k in r.channels}, r.meta))
    data = {k: r[k] for k in r.channels if k != "ee.z"}
    with pytest.raises(KeyError, match="ee.z"):
        m2.model2_metrics(FakeResult(r.time, data, r.meta))


def test_base_speed_without_wheel_rates_uses_differences():
    r = make()
    data = {k: r[k] for k in r.channels if k not in ("qd.theta_l", "qd.theta_r")}
    v_fd = m2.base_speed(FakeResult(r.time, data, r.meta))
    v = m2.base_speed(r)
    assert np.max(np.abs(v_fd - v)[1:-1]) < 1e-4  # O(h^2) central differences
    assert np.max(np.abs(v_fd - v)[1:-1]) > 0.0  # really the other path


# ----------------------------------------------------------------------------------------------
# (c) figures


def _png_size(path):
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", head[16:24])


SUFFIXES = ("base", "arm", "ee", "force", "path3d", "torques", "overview")


@pytest.mark.parametrize("overrides, prefix", [({}, None), ({"sim.t_final": 2.0}, "nc")],
                         ids=["contact", "no-contact"])
def test_plot_model2_writes_pngs(tmp_path, overrides, prefix):
    # coarse sampling keeps the drawing fast; the figures do not depend on it
    r = smic.simulate(smic.scenario("model2-wall"), {"sim.record_every": 50, **overrides})
    paths = p2.plot_model2(r, tmp_path / "figs", prefix=prefix, dpi=50)
    assert [p.name for p in paths] == [f"{prefix or 'model2_wall'}_{s}.png" for s in SUFFIXES]
    for p in paths:
        assert p.parent == tmp_path / "figs" and p.stat().st_size > 5_000, p
    assert _png_size(paths[0]) == (500, 500)  # 10 x 10 in at 50 dpi
    assert _png_size(paths[3]) == (320, 200)  # 6.4 x 4 in


def test_plot_model2_needs_no_pyplot(tmp_path):
    """Importing the module loads no matplotlib; plotting never loads pyplot."""
    code = f"""
import sys
sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})
import smic, smic.paper.figures_model2 as p2
assert "matplotlib" not in sys.modules, "matplotlib imported at module import"
r = smic.simulate(smic.scenario("model2-wall"), {{"sim.t_final": 0.5, "sim.record_every": 50}})
p2.plot_model2(r, {str(tmp_path)!r}, dpi=30)
assert "matplotlib.pyplot" not in sys.modules, "pyplot was imported"
print("ok")
"""
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
    assert len(list(tmp_path.glob("*.png"))) == len(SUFFIXES)


# ----------------------------------------------------------------------------------------------
# (d) the command line


def test_cli_run_model2(tmp_path):
    out = tmp_path / "res"
    p = subprocess.run([sys.executable, "-m", "smic.cli", "run", "model2-wall", "--out",
                        str(out), "--set", "sim.t_final=4.0"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "acceptance criteria" in p.stdout and "M2-9a" in p.stdout
    assert "F_final" in p.stdout and "deflection_peak.z_b" in p.stdout
    rep = json.loads((out / "summary.json").read_text())
    assert rep["model"] == "model2" and rep["success"]
    ids = [c["id"] for c in rep["criteria"]]
    assert set(ids) == set(HARD_IDS) | set(SOFT_IDS) | set(REPORT_IDS)
    crit = {c["id"]: c for c in rep["criteria"]}
    assert crit["M2-1"]["passed"]  # contact before 4 s
    assert crit["M2-3"]["measured"] is None and not crit["M2-3"]["passed"]  # t_c + 2 s > T
    assert rep["t_end"] == pytest.approx(4.0)
    assert sorted(rep["figures"]) == sorted(f"model2_wall_{s}.png" for s in SUFFIXES)
    for name in rep["figures"]:
        assert (out / name).stat().st_size > 10_000
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("time [s],") and "q.phi_b [rad]" in header
    assert "f.contact [N]" in header
    assert "t_final = 4.0" in (out / "config.toml").read_text()


# ----------------------------------------------------------------------------------------------
# (e) the paper-literal configuration


def test_paper_literal_runs_and_is_reported():
    r = smic.simulate(smic.scenario("model2-wall-paper-literal"), on_error="return")
    assert r.config.plant["s_K"] == 1.0
    assert r.success, r.message
    c = _by_id(m2.model2_metrics(r))
    assert set(c) == set(HARD_IDS) | set(SOFT_IDS) | set(REPORT_IDS)
    for cid in CONTACT_FREE:
        assert math.isfinite(c[cid].measured), cid
    if math.isfinite(c["M2-1"].measured):
        assert all(math.isfinite(x.measured) or not x.passed for x in c.values())
    # the model properties hold whatever the closed loop does
    assert c["M2-9a"].passed and c["M2-9b"].passed
    s = m2.model2_summary(r)
    assert s["base_roll_max"] == pytest.approx(np.max(np.abs(r["q.phi_b"])), rel=1e-12)
