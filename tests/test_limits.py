"""Run-time position/velocity limits (sim.limits) and input saturation (controller.saturation).

On the tutorial robot (docs/examples/arm3_wall.toml, 3 s of the run: about 0.05 s each).  The
limits are set just inside the range the unchecked run visits, so the unchecked run is the
independent reference: its recorded extremes are what the warning must report, its rows what a
stopped run must keep.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import smic
from smic import _core

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"
SHORT = {"sim.t_final": 3.0, "sim.record_every": 1}


@pytest.fixture(scope="module")
def cfg():
    return smic.load_config(EXAMPLES / "arm3_wall.toml").replace(SHORT)


@pytest.fixture(scope="module")
def free(cfg):
    """The run without any limit (the reference)."""
    return smic.simulate(cfg)


def _upper_inside(free, channel, by=0.05):
    return float(free[channel].max()) - by


def test_warn_names_the_joint_the_worst_value_and_when_and_changes_nothing(cfg, free):
    hi = _upper_inside(free, "q.theta2")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = smic.simulate(cfg, {"sim.position_limits": {"theta2": [-3.0, hi]}})
    lw = [w for w in caught if issubclass(w.category, smic.LimitWarning)]
    assert len(lw) == 1 and r.success
    msg = str(lw[0].message)
    assert "\n" not in msg and "q.theta2" in msg and f"{hi:.6g}" in msg
    # the worst value and its time are those of the unchecked run (checked every step, recorded
    # every step here, so the extremes coincide)
    k = int(np.argmax(free["q.theta2"]))
    assert f"{free['q.theta2'][k]:.6g}" in msg and f"t = {free.time[k]:.4g} s" in msg
    first = free.time[np.flatnonzero(free["q.theta2"] > hi)[0]]
    assert f"first outside a limit at t = {first:.4g} s" in msg
    np.testing.assert_array_equal(r.data, free.data)  # warn never changes the run


def test_stop_fails_at_the_first_step_outside_and_keeps_the_good_samples(cfg, free):
    hi = _upper_inside(free, "q.theta2")
    r = smic.simulate(cfg, {"sim.position_limits": {"theta2": [-3.0, hi]}, "sim.limits": "stop"},
                      on_error="return")
    assert not r.success and r.status == _core.status_text(_core.Status.LIMIT_EXCEEDED)
    first = int(np.flatnonzero(free["q.theta2"] > hi)[0])
    assert r.fail["channel"] == "q.theta2" and r.fail["limit"] == hi and r.fail["value"] > hi
    assert r.fail["step"] == first and len(r.time) == first
    np.testing.assert_array_equal(r.data, free.data[:first])
    assert "upper limit" in r.message and "q.theta2" in r.message
    with pytest.raises(smic.SimulationError, match="limit exceeded"):
        smic.simulate(cfg, {"sim.position_limits": {"theta2": [-3.0, hi]}, "sim.limits": "stop"})


def test_velocity_limit_is_symmetric_and_off_ignores_every_limit(cfg, free):
    vmax = 0.5 * float(np.abs(free["qd.theta1"]).max())
    r = smic.simulate(cfg, {"sim.velocity_limits": {"theta1": vmax}, "sim.limits": "stop"},
                      on_error="return")
    assert r.fail["channel"] == "qd.theta1" and abs(r.fail["value"]) > vmax
    assert abs(r.fail["limit"]) == vmax
    with warnings.catch_warnings():
        warnings.simplefilter("error", smic.LimitWarning)
        off = smic.simulate(cfg, {"sim.velocity_limits": {"theta1": vmax}, "sim.limits": "off"})
    np.testing.assert_array_equal(off.data, free.data)


def test_no_finite_limit_keeps_the_core_check_off(cfg):
    assert cfg.sim.limits == "warn"  # the default
    assert smic.prepare(cfg).limits == _core.LimitMode.OFF  # nothing to check: the fast path
    run = smic.prepare(cfg.replace({"sim.position_limits": {"theta1": [0.0, 2.0]}}))
    assert run.limits == _core.LimitMode.WARN
    lo, hi = np.asarray(run.limit_lower), np.asarray(run.limit_upper)
    i = smic.get_model(cfg.model).coordinates.index("theta1")
    assert (lo[i], hi[i]) == (0.0, 2.0) and np.isinf(np.delete(lo, i)).all()


@pytest.mark.parametrize("over, match", [
    ({"sim.limits": "yes"}, r"sim.limits = 'yes'"),
    ({"sim.position_limits": {"theta9": [0, 1]}}, r"sim.position_limits.theta9: not one"),
    ({"sim.position_limits": {"theta1": [1.0, 0.0]}}, r"lower must be < upper"),
    ({"sim.position_limits": {"theta1": 1.0}}, r"expected \[lower, upper\]"),
    ({"sim.velocity_limits": {"theta1": -1.0}}, r"sim.velocity_limits.theta1"),
    ({"controller.saturation": {"y_b": 1.0}}, r"not an actuated coordinate"),
    ({"controller.saturation": {"theta1": 0.0}}, r"controller.saturation.theta1"),
    ({"controller.saturation": "on"}, r"controller.saturation = 'on'"),
])
def test_bad_limits_name_the_field(cfg, over, match):
    with pytest.raises(smic.ConfigError, match=match):
        cfg.replace(over)


def test_core_rejects_inconsistent_bounds(cfg):
    run = smic.prepare(cfg.replace({"sim.position_limits": {"theta1": [0.0, 2.0]}}))
    model = _core.get_model(cfg.model)
    bad = run.options.copy()
    bad.limit_lower = np.zeros(3)
    with pytest.raises(ValueError, match=r"RunOptions.limit_lower = 3 values: needs nq \+ nv"):
        _core.simulate(model, bad)
    bad = run.options.copy()
    i = smic.get_model(cfg.model).coordinates.index("theta1")
    lo = np.asarray(bad.limit_lower).copy()
    lo[i] = 5.0
    bad.limit_lower = lo
    with pytest.raises(ValueError, match=rf"limit_lower\[{i}\] = 5: must be <= limit_upper"):
        _core.simulate(model, bad)


def test_saturation_clips_the_applied_input_and_is_exact_when_it_does_not_bind(cfg, free):
    peak = float(np.abs(free["u.theta3"]).max())
    u_max = 0.8 * peak
    r = smic.simulate(cfg, {"controller.saturation": {"theta3": u_max}}, on_error="return")
    u = r["u.theta3"]  # the channel is the applied, clipped input
    assert np.abs(u).max() == pytest.approx(u_max, rel=0, abs=1e-12)
    assert np.count_nonzero(np.abs(u) >= u_max * (1 - 1e-12)) > 0
    assert not np.array_equal(r.data[:len(r.time)], free.data[:len(r.time)])
    loose = smic.simulate(cfg, {"controller.saturation": {"theta3": 2.0 * peak}})
    np.testing.assert_array_equal(loose.data, free.data)  # a bound that never binds: bitwise
