"""Real arms with automatic gains, end to end: the UR5 and the Panda of docs/examples (the
example-robot-data URDFs, unmodified) on a vehicle with a flexible heave (20 000 N/m) and pitch
(10 000 N m/rad), pressing with F_d = 10 N on a 5 000 N/m wall with ``controller.gains = "auto"``.

Cost: one cold compile of each example (UR5 about 40 s, Panda about 25 s here; the Panda's is
shared with tests/test_urdf_robots.py through the session cache), then runs of 6 s simulated
time at dt = 1 ms (about 0.1 s each).
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import numpy as np
import pytest

import smic
from smic.design import DesignWarning, design
from smic.stability import SAFETY_FRACTION, StabilityWarning

try:  # a test dependency ([test] extras); ships the URDFs the examples name
    from importlib import metadata

    metadata.distribution("example-robot-data")
except metadata.PackageNotFoundError:  # pragma: no cover
    pytest.skip("example-robot-data is not installed", allow_module_level=True)

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"
FORCE_TOL = 0.02  # the acceptance: mean force over the last second within 2 % of F_d
#: bound on the UR5's tool orientation errors after contact [rad] (0.0086 deg); the platform
#: tilts by 2.3e-4 rad over the contact, so a law that held the arm relative to the platform
#: instead of the tool in the world would leave more than this
ORIENTATION_BOUND = 1.5e-4


def _designed(name):
    """The wall config, designed, with no DesignWarning or StabilityWarning on the way."""
    cfg = smic.load_config(EXAMPLES / f"{name}_wall.toml")
    assert cfg.controller.gains == "auto"
    with warnings.catch_warnings():
        warnings.simplefilter("error", DesignWarning)
        warnings.simplefilter("error", StabilityWarning)
        return cfg, *design(cfg)


def _run(cfg):
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        return smic.simulate(cfg, on_error="return")


def _mean_tail_force(r, tail=1.0):
    return float(np.mean(r["f.contact"][r.time >= r.time[-1] - tail]))


@functools.lru_cache(maxsize=None)
def _arm(name):
    cfg, designed, report = _designed(name)
    return name, cfg, designed, report, _run(designed)


@pytest.fixture(params=["ur5", "panda"])
def arm(request):
    return _arm(request.param)


def test_auto_gains_press_with_the_desired_force(arm):
    name, cfg, designed, report, r = arm
    assert r.success, r.message
    F_d = cfg.task.F_d[0]
    assert F_d == 10.0 and cfg.environment.surface.stiffness == 5000.0
    assert abs(_mean_tail_force(r) - F_d) < FORCE_TOL * F_d
    assert smic.analyze(r)["t_contact"] < r.time[-1] - 2.0  # a settled second, not an approach


def test_the_design_report_states_the_margins(arm):
    name, cfg, designed, report, r = arm
    assert report.separation >= report.margin > 1.0  # slow loop a margin below the fast modes
    assert report.omega_slow * report.separation == pytest.approx(report.omega_f)
    assert report.dt_ratio < SAFETY_FRACTION  # the boundary layer inside RK4's limit at dt
    assert {m.coordinate for m in report.fast_modes} == {"z_b", "th_b"}
    text = str(report)
    for label in ("slowest fast mode", "separation omega_f / slow", "dt / stability limit"):
        assert label in text
    assert designed.controller.gains == ""  # designed: simulate runs it as given


def test_a_reference_that_stops_short_misses_the_force():
    """The 2 % check can fail: stopping the reference 1 mm instead of F_d / K_w = 2 mm inside
    the wall costs K_w * 1 mm / (1 + FORCE_DOMINANCE) = 1 N of the 10 N (smic.design)."""
    cfg = smic.load_config(EXAMPLES / "panda_wall.toml")
    ref = [dict(vars(row)) for row in cfg.task.reference]
    ref[0]["stop_offset"] = 0.031
    _, designed, _ = _designed("panda")
    with pytest.warns(smic.SettingWarning, match="settle near 9 N, not 10 N"):  # said first
        r = _run(designed.replace({"task.reference": ref}))
    assert r.success
    assert abs(_mean_tail_force(r) - 10.0) > FORCE_TOL * 10.0


def test_gains_far_beyond_the_separation_are_reported():
    """The warning checks can fail: a given sliding gain 100x the design's (explicit gains win
    over "auto") breaks the separation, and smic.design says so with a DesignWarning."""
    cfg = smic.load_config(EXAMPLES / "panda_wall.toml")
    beta = [1.0e4] * len(cfg.task.F_d)
    with pytest.warns(DesignWarning, match=r"slowest fast mode .*mostly z_b"):
        _, report = design(cfg.replace({"controller.beta": beta}))
    assert "beta" in report.given and report.separation < report.margin


def test_the_ur5_holds_its_tool_orientation_during_contact():
    name, cfg, designed, report, r = _arm("ur5")
    after = r.time >= smic.analyze(r)["t_contact"]
    for row in ("roll_e", "pitch_e", "yaw_e"):
        assert np.max(np.abs(r[f"e.{row}"][after])) < ORIENTATION_BOUND, row
    # the bound is tighter than what the base and the arm do to the tool: the platform's pitch
    # and the shoulder and elbow (which carry the tool to the wall) move more
    assert np.ptp(r["q.th_b"][after]) > ORIENTATION_BOUND
    assert np.ptp((r["q.shoulder_lift_joint"] + r["q.elbow_joint"])[after]) > 10 * ORIENTATION_BOUND
    # independent closed form: with the pan and wrist 2 still, the tool's world tilt about y
    # (ee.roll at yaw = pi/2) is th_b + shoulder_lift + elbow + wrist_1 plus a constant
    assert np.ptp(r["q.shoulder_pan_joint"]) < 1e-4 and np.ptp(r["q.wrist_2_joint"]) < 1e-4
    tilt = sum(r[f"q.{c}"] for c in ("th_b", "shoulder_lift_joint", "elbow_joint",
                                     "wrist_1_joint"))
    roll = r["e.roll_e"] + r["xd.roll_e"]  # e = x - x_d
    assert np.ptp(roll - tilt) < 1e-9


def _panda_past_joint1(limits):
    """The Panda without the wall, its tool swung round so that panda_joint1 passes its URDF
    upper limit 2.8973 rad (from 2.6 rad)."""
    cfg = smic.load_config(EXAMPLES / "panda_wall.toml")
    q0 = list(cfg.sim.q0)
    q0[3] = 2.6
    cfg = cfg.replace({"environment.surface.enabled": False, "task.F_d": [0.0] * 4,
                       "sim.q0": q0, "sim.t_final": 2.5, "sim.limits": limits,
                       "task.reference": [{"moves": [[0.2, -0.1, 2.0]]},
                                          {"moves": [[0.2, -0.5, 2.0]]}, {}, {}]})
    return design(cfg)[0]


def test_leaving_a_urdf_joint_range_warns_or_stops_naming_the_joint():
    model = smic.get_model(_panda_past_joint1("off").model)
    upper = model.limits["panda_joint1"]["upper"]
    assert upper == 2.8973  # the URDF's, through roles.limits
    off = _run(_panda_past_joint1("off"))
    assert off.success and off["q.panda_joint1"].max() > upper  # the run does leave the range
    with pytest.warns(smic.LimitWarning, match=r"q\.panda_joint1 reached .* upper limit 2\.8973"):
        warned = _run(_panda_past_joint1("warn"))
    assert warned.success
    stopped = _run(_panda_past_joint1("stop"))
    assert not stopped.success and stopped.status == "limit exceeded"
    assert "q.panda_joint1" in stopped.message and "2.8973" in stopped.message
    assert stopped["q.panda_joint1"].max() <= upper  # kept to the last good sample


def test_sweep_designs_auto_gains_once_on_the_base():
    pytest.importorskip("pandas")
    cfg = smic.load_config(EXAMPLES / "panda_wall.toml")
    _, designed, report = _designed("panda")
    df = smic.sweep(cfg, grid={"plant.k_th": [10000.0, 5000.0]}, metrics=["F_final"],
                    progress=False, threads=1)
    assert df["success"].all()
    assert df.attrs["gains_design"]["separation"] == pytest.approx(report.separation)
    # the base point is the designed run (same gains), the other runs the same gains
    assert df["F_final"].iloc[0] == pytest.approx(smic.analyze(_run(designed))["F_final"],
                                                  rel=1e-9)
    assert df["F_final"].iloc[1] != df["F_final"].iloc[0]


def test_the_ur5_run_animates(tmp_path):
    """`smic run --animate`'s path on a user model: the GIF and a PNG frame are written."""
    from smic.cli import main
    from smic.plotting.animate import animate

    out = tmp_path / "ur5"
    assert main(["run", str(EXAMPLES / "ur5_wall.toml"), "--out", str(out), "--no-figures",
                 "--set", "sim.t_final=2.0"]) == 0
    gif = animate(out, frames=4, png_frames=(3,))
    assert gif.stat().st_size > 0 and (out / "frame_3.png").stat().st_size > 0
