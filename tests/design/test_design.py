"""smic.design: fast modes, the separation margin, the fast-law rule, and the force deficit.

Cheap: model evaluations at one configuration, plus three 6 s runs of the tutorial robot
(about 0.1 s each).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import smic
from smic import control
from smic.design import DesignWarning, design, fast_modes

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"


@pytest.fixture(scope="module")
def tutorial():
    return smic.load_config(EXAMPLES / "arm3_wall.toml")


def test_fast_modes_of_model1_are_the_closed_forms():
    """One heave spring k: arm held, w^2 = k / M11; arm free, w^2 = k (M^-1)_11 (numpy's inverse
    of the generated M, not the generated H11)."""
    cfg = smic.scenario("model1-wall")
    model = smic.get_model(cfg.model)
    q = model.static_equilibrium(np.array(cfg.sim.q0), cfg.plant)
    k = cfg.plant["k"]
    M = model.mass_matrix(q, cfg.plant)
    got = {m.case: m.omega for m in fast_modes(model, q, cfg.plant)}
    assert got["arm held"] == pytest.approx(math.sqrt(k / M[0, 0]), rel=1e-12)
    assert got["arm free"] == pytest.approx(math.sqrt(k * np.linalg.inv(M)[0, 0]), rel=1e-12)


def test_the_fast_rule_is_the_closed_form_for_one_coordinate_and_minimal_for_two():
    rng = np.random.default_rng(3)
    H11, H12, K, c = 0.02, rng.normal(size=(1, 3)) * 0.1, 2e4, 30.0
    k_p, z = control.fast_gain_multi([[H11]], H12, [[K]], [[c]], 0.7)
    assert k_p == pytest.approx(control.fast_gain_design(H11, H12, K, c, 0.7), rel=1e-8)
    assert min(z) == pytest.approx(0.7, abs=1e-8)
    # two coupled coordinates: every ratio reaches the target, 1 % less gain does not
    A = rng.normal(size=(2, 2))
    H11 = A @ A.T + 0.5 * np.eye(2)
    H12 = rng.normal(size=(2, 4))
    K, c = np.diag([2e4, 1e4]), np.diag([20.0, 5.0])
    k_p, z = control.fast_gain_multi(H11, H12, K, c, 0.6)
    assert min(z) >= 0.6 - 1e-9
    assert min(control.fast_damping_ratios(H11, H12, K, c, 0.99 * k_p)) < 0.6


def test_design_of_the_tutorial_states_its_margins(tutorial):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # neither a DesignWarning nor a StabilityWarning
        cfg, rep = design(tutorial, margin=5.0)
        r = smic.simulate(cfg)
    assert rep.omega_f == min(m.omega for m in rep.fast_modes)
    assert rep.fast_modes[0].coordinate == "phi_b" and rep.fast_modes[0].case == "arm held"
    assert rep.separation == pytest.approx(5.0) and rep.omega_s == pytest.approx(rep.omega_f / 5)
    assert rep.dt_ratio < 0.25 and "separation" in str(rep) and "phi_b" in str(rep)
    assert cfg.controller.gains == "" and cfg.controller.fast == "none"
    B = np.diag(np.array(cfg.controller.B_m))
    np.testing.assert_allclose(np.diag(np.array(cfg.controller.F1)), B)  # F1 = M_m^-1 B_m
    assert r.success and r["f.contact"][-200:].min() > 0


def test_given_gains_win_and_a_broken_separation_names_the_mode(tutorial):
    auto = tutorial.to_dict()
    ctl = auto["controller"]
    auto["controller"] = {"gains": "auto", "beta": 400.0, "k_m": ctl["k_m"]}  # omega_s = 20
    cfg = smic.Config.from_dict(auto)
    assert cfg.controller.given == ("beta",)
    with pytest.warns(DesignWarning, match=r"20 rad/s .*slowest fast mode \(arm held: 16.5"
                                           r"\d* rad/s .*phi_b"):
        out, rep = design(cfg)
    assert out.controller.beta == (400.0,) * 4 and rep.given == ("beta",)
    assert rep.separation < 1 and any("phi_b" in n for n in rep.notes)
    with pytest.raises(smic.ConfigError, match=r"controller.gains = 'auto'.*smic.design"):
        smic.simulate(cfg)


def test_the_tutorial_deficit_is_the_unmeasured_flexible_velocity(tutorial):
    """docs/user-models.md: in steady contact the compensator (15) at rest and s_c = 0 give
    K_m e + (B_m - M_m F1) b + K_f e_f = 0, b = J_Theta Theta_dot the task velocity the slow
    law sees (it leaves out J_y y_dot, [D-6]) while the tool stands at the wall.  So the
    force falls short by K_w (B_m - M_m F1) b / (K_m + K_f K_w); F1 = M_m^-1 B_m removes it
    where the time scales separate."""
    model = smic.get_model(tutorial.model)
    r = smic.simulate(tutorial)
    late = np.flatnonzero(r.time > r.time[-1] - 1.0)
    ny = model.ny
    b = np.mean([(model.task_jacobian(r.q[k], tutorial.plant) @ r.group("qd")[k, ny:])[0]
                 for k in late])
    c = tutorial.controller
    Bm, Mm, Km, Kf, F1 = (np.array(getattr(c, n))[0, 0] for n in ("B_m", "M_m", "K_m", "K_f",
                                                                   "F1"))
    Kw, Fd = tutorial.environment.surface.stiffness, tutorial.task.F_d[0]
    deficit = Fd - r["f.contact"][late].mean()
    assert deficit > 0.15 * Fd  # the tutorial's 18 %
    assert deficit == pytest.approx(Kw * (Bm - Mm * F1) * b / (Km + Kf * Kw), rel=0.01)
    # F1 = M_m^-1 B_m cancels the bias term: on the stiffer platform the force is F_d
    stiff = smic.simulate(tutorial, {"plant.k_phi": 4000.0,
                                     "controller.F1": list(np.diag(np.array(c.B_m)))})
    assert stiff["f.contact"][late].mean() == pytest.approx(Fd, rel=0.02)
    same_F1 = smic.simulate(tutorial, {"plant.k_phi": 4000.0})  # the mutation: deficit stays
    assert abs(same_F1["f.contact"][late].mean() - Fd) > 0.015 * Fd
