"""``task.force``: the force a user asks for is one setting (F_d and the reference's contact set
point), and a reference whose stop cannot give the asked ``task.F_d`` is said before the run."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import smic
from smic import ConfigError, SettingWarning
from smic.analysis.criteria import evaluate_on, hard_failures

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "docs" / "examples"


def _quiet_run(cfg):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # task.force never warns of a mismatch
        return smic.simulate(cfg)


@pytest.mark.parametrize("scenario, force", [("model1-wall", 3.0), ("model1-wall", 1.0),
                                             ("model1-roof", 3.0)])
def test_the_force_asked_for_is_the_force_that_settles(scenario, force):
    cfg = smic.scenario(scenario).replace({"task.force": force})
    normal_row = 0 if scenario == "model1-wall" else 1
    assert cfg.task.F_d[normal_row] == force and sum(map(abs, cfg.task.F_d)) == force
    r = _quiet_run(cfg)
    m = smic.analyze(r)
    assert m["F_final"] == pytest.approx(force, rel=0.02)
    crit = evaluate_on(r, metrics=m)
    assert not hard_failures(crit)  # the paper's table still holds
    if scenario == "model1-wall":  # "max F_n <= 2 F_d": the run's F_d, not the paper's
        (c4b,) = [c for c in crit if c.id == "C1-4b"]
        assert c4b.limit == pytest.approx(2 * force) and f"{2 * force:g} N" in c4b.criterion
    # the reference stopped at the contact set point: force / K_w behind the surface
    surf = cfg.environment.surface
    row = ("x_e", "y_e")[normal_row]
    depth = r.meta[f"reference_stop.{row}"] - r.meta["surface_position"]
    assert depth == pytest.approx(force / surf.stiffness, rel=1e-12)


def test_the_default_force_run_is_unchanged_bit_for_bit():
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 4.5})
    a, b = smic.simulate(cfg), _quiet_run(cfg.replace({"task.force": 2.25}))
    np.testing.assert_array_equal(a.data, b.data)


def test_a_user_model_gets_the_contact_set_point_of_its_named_surface():
    """The tutorial robot (its vehicle drives on, so its force lags: docs/user-models.md):
    F_d on the row along the wall's normal, the stop 3 N / K_w behind the wall."""
    base = smic.load_config(EXAMPLES / "arm3_wall.toml")
    cfg = base.replace({"task.force": 3.0, "sim.t_final": 3.5})
    assert cfg.task.F_d == (3.0, 0.0, 0.0, 0.0)
    r = _quiet_run(cfg)
    depth = r.meta["reference_stop.x_e"] - r.meta["surface_position"]
    assert depth == pytest.approx(3.0 / cfg.environment.surface.stiffness, rel=1e-12)
    assert r.meta["reference_stop.x_e"] != base.task.reference[0].stop_at


def test_a_stop_that_cannot_give_F_d_warns_with_the_predicted_force():
    cfg = smic.scenario("model1-wall").replace({"task.F_d": [3.0, 0.0, 0.0]})
    with pytest.warns(SettingWarning, match=r"settle near 2.375 N, not 3 N; task.force = 3"):
        r = smic.simulate(cfg)
    assert smic.analyze(r)["F_final"] == pytest.approx(2.375, rel=1e-6)  # as predicted


def test_bad_force_settings_are_clear_errors():
    cfg = smic.scenario("model1-wall")
    with pytest.raises(ConfigError, match=r"task.F_d = 3.0: a number would be copied to every "
                                          r"one of the 3 task rows \(x_e, y_e, x_b\)"):
        cfg.replace({"task.F_d": 3.0})
    with pytest.raises(ConfigError, match="task.force = -1.0: .*> 0"):
        cfg.replace({"task.force": -1.0})
    with pytest.raises(ConfigError, match="no stiff contact surface is enabled"):
        cfg.replace({"task.force": 2.0, "environment.surface.enabled": False})
    d = cfg.to_dict()
    d["task"]["force"] = 3.0  # and F_d = [2.25, 0, 0] in the same document
    with pytest.raises(ConfigError, match=r"disagrees with task.force = 3.0 N"):
        smic.Config.from_dict(d)
    # setting one drops the other, and the document round-trips
    forced = cfg.replace({"task.force": 3.0})
    assert forced.replace({"task.F_d": [2.0, 0.0, 0.0]}).task.force is None
    assert smic.Config.from_dict(forced.to_dict()) == forced


def test_a_force_sweep_equals_the_runs():
    pytest.importorskip("pandas")
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 6.0})
    df = smic.sweep(cfg, grid={"task.force": [1.5, 3.0]}, threads=2, progress=False)
    for i, f in enumerate((1.5, 3.0)):
        assert df["F_final"][i] == pytest.approx(f, rel=0.02)
        one = smic.analyze(_quiet_run(cfg.replace({"task.force": f})))
        assert df["F_final"][i] == pytest.approx(one["F_final"], rel=1e-12)  # online mean
