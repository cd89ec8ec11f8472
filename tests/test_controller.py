"""The SMIC law (docs/method.md §1.6–§1.10) checked by its identities: V-9, V-12, V-13.

V-16 and V-17 are in ``tests/verification/``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import smic
from smic.control import compensator_gains, error_dynamics_17, fast_gain_design, sliding_gains


def test_v9_gain_formulas_match_target_impedance(rng):
    m = 3
    for _ in range(50):
        F1, F2, A, B_m, K_m, K_f = (rng.normal(size=(m, m)) for _ in range(6))
        M_m = rng.normal(size=(m, m)) + 3 * np.eye(m)
        K1, K2, K3 = compensator_gains(M_m, B_m, K_m, K_f, F1, F2, A)
        D1, D0, Df = error_dynamics_17(K1, K2, K3, F1, F2, A)
        Mi = np.linalg.inv(M_m)
        np.testing.assert_allclose(D1, Mi @ B_m, atol=1e-10)
        np.testing.assert_allclose(D0, Mi @ K_m, atol=1e-10)
        np.testing.assert_allclose(Df, Mi @ K_f, atol=1e-10)
    # the default numbers of docs/method.md §2.6: K1 = 95, K2 = 13.72 / 12.0, K3 = 0.02
    c = smic.scenario("model1-wall").controller
    K1, K2, K3 = compensator_gains(*(np.array(getattr(c, k)) for k in
                                     ("M_m", "B_m", "K_m", "K_f", "F1", "F2", "A")))
    np.testing.assert_allclose(np.diag(K1), [95, 95, 95])
    np.testing.assert_allclose(np.diag(K2), [13.72, 13.72, 12.0], atol=5e-3)
    np.testing.assert_allclose(np.diag(K3), [0.02, 0.02, 0.0])


def test_sliding_and_fast_gain_design_numbers(model1):
    k, beta = sliding_gains(20.0, 1.0, 0.05)
    assert (k, beta) == (pytest.approx(2.0), pytest.approx(400.0))
    q0 = model1.static_equilibrium([0, 0, np.radians(60), np.radians(30)])
    H11, H12 = model1.fast_matrices(q0)
    # docs/method.md §1.9/§2.6: the design rule gives 28.7 for zeta_f* = 0.7 at k = 2000
    assert fast_gain_design(H11, H12, 2000.0, 100.0, 0.7) == pytest.approx(28.7, abs=0.05)


def _central(x, t):
    dt = (t[2:] - t[:-2])
    return (x[2:] - x[:-2]) / (dt[:, None] if x.ndim == 2 else dt)


def _impedance_residuals(r, rows):
    c = r.config.controller
    M_m, B_m, K_m, K_f, F2, A = (np.array(getattr(c, k)) for k in ("M_m", "B_m", "K_m", "K_f", "F2", "A"))
    t = r.time
    m = smic.get_model(r.config.model)
    e = np.column_stack([r[m.channel("error", row)] for row in m.task_rows])
    s = np.column_stack([r[m.channel("sliding", row)] for row in m.task_rows])
    n = np.array(r.meta["normal"])
    F = np.column_stack([r["f.contact"] * n[0], r["f.contact"] * n[1], 0 * t])
    ef = F - np.array(r.config.task.F_d)
    ed = _central(e, t)
    edd = (e[2:] - 2 * e[1:-1] + e[:-2]) / (t[1] - t[0]) ** 2
    sd = _central(s, t)
    lhs = edd @ M_m.T + ed @ B_m.T + e[1:-1] @ K_m.T + ef[1:-1] @ K_f.T
    rhs = (sd - s[1:-1] @ (F2 @ A @ np.linalg.inv(F2)).T) @ M_m.T
    return t[1:-1], lhs[:, rows], rhs[:, rows]


@pytest.mark.parametrize("plant,rows", [("rigid", [0, 1, 2]), ("flexible", [0, 2])])
def test_v12_impedance_identity_along_trajectory(plant, rows):
    """(I-imp): M_m e'' + B_m e' + K_m e + K_f e_f = M_m (s' - F2 A F2^-1 s), on or off s = 0.

    On the flexible plant only the rows whose task value does not depend on y are used: the
    controller's e_dot = J Thetadot - x_d_dot never includes y_dot [D-6], so for the y_e row the
    logged e is not the integral of the controller's e_dot.
    """
    # off the surface on purpose: a start with a velocity error and paper-strict gains
    cfg = smic.scenario("model1-wall", gains="paper_strict")
    r = smic.simulate(cfg, {"sim.plant": plant, "sim.record_every": 1, "sim.dt": 1e-4,
                            "sim.t_final": 6.0, "sim.qd0": [0, 0.1, 0.2, -0.1]})
    t, lhs, rhs = _impedance_residuals(r, rows)
    t_c = r.time[np.argmax(r["f.contact"] > 0)]
    away = np.abs(t - t_c) > 0.01  # the contact force has a kink at first touch
    scale = np.max(np.abs(lhs[away]))
    assert scale > 1e-3  # the identity is exercised off the surface, not 0 = 0
    assert np.max(np.abs(lhs[away] - rhs[away])) <= 1e-4 * scale


@pytest.mark.parametrize("case", ["model1-wall", "model1-roof"])
def test_v13_sliding_surface_invariance_on_rigid_plant(case):
    """Exact slow plant, k_m = 0, compensation on, s(0) = 0: s stays 0 and e follows (13)."""
    r = smic.simulate(smic.scenario(case), {"sim.plant": "rigid", "controller.k_m": 0.0,
                                            "sim.record_every": 1})
    m = smic.get_model(r.config.model)
    s = np.column_stack([r[m.channel("sliding", row)] for row in m.task_rows])
    assert np.max(np.abs(s)) <= 1e-7
    # direct integration of (13) driven by the logged force: exact for a piecewise-linear
    # force (first-order hold, matrix exponential), independent of smic's integrator
    from scipy.signal import lsim

    c = r.config.controller
    Mi = np.linalg.inv(np.array(c.M_m))
    B, K, Kf = (np.array(getattr(c, k)) for k in ("B_m", "K_m", "K_f"))
    n = np.array(r.meta["normal"])
    Fd = np.array(r.config.task.F_d)
    t = r.time
    ef = np.column_stack([r["f.contact"] * n[0], r["f.contact"] * n[1], 0 * t]) - Fd
    As = np.block([[np.zeros((3, 3)), np.eye(3)], [-Mi @ K, -Mi @ B]])
    Bs = np.vstack([np.zeros((3, 3)), -Mi @ Kf])
    e0 = np.array([r[m.channel("error", row)][0] for row in m.task_rows])
    zc0 = np.array([r[m.channel("compensator", row)][0] for row in m.task_rows])
    ed0 = -np.array(c.F1) @ e0 - np.array(c.F2) @ zc0  # s(0) = 0
    _, _, z = lsim((As, Bs, np.eye(6), np.zeros((6, 3))), ef, t, X0=np.concatenate([e0, ed0]))
    e = np.column_stack([r[m.channel("error", row)] for row in m.task_rows])
    err = np.max(np.abs(z[:, :3] - e))
    assert err <= 1e-6, err


def test_v13_contrast_without_compensation_the_surface_moves():
    """Paper-strict (no contact-force compensation): the contact force disturbs s (can fail)."""
    r = smic.simulate(smic.scenario("model1-wall", gains="paper_strict"),
                      {"sim.plant": "rigid", "controller.k_m": 0.0, "sim.record_every": 1})
    assert np.max(np.abs(r["s.x_e"])) > 1e-4


def test_classical_impedance_baseline_reaches_the_force():
    r = smic.simulate(smic.scenario("model1-wall"), {"controller.law": "impedance"})
    assert abs(np.mean(r["f.contact"][-200:]) - 2.25) < 0.02
    # no sliding integral action: I_s is integrated but unused, the law differs from SMIC
    r2 = smic.simulate(smic.scenario("model1-wall"))
    assert np.max(np.abs(r["u.x"] - r2["u.x"])) > 1e-6


@pytest.mark.parametrize("yk", ["quasi_static", "rigid"])
def test_slow_configuration_options(yk):
    r = smic.simulate(smic.scenario("model1-roof"), {"controller.slow_configuration": yk})
    F = r["f.contact"]
    if yk == "rigid":
        # §1.8: the 22 mm sag is not corrected, the end effector never reaches the roof
        assert np.max(F) == 0.0
    else:
        assert abs(np.mean(F[-200:]) - 2.25) < 0.02


def test_fast_laws_run_and_damp_a_stiff_base(model1):
    """(27) with the design rule at k = 2e5 damps an initial base kick faster than K_p = 0."""
    k = 2e5
    cfg = smic.scenario("model1-wall").replace({
        "plant.k": k, "environment.surface.enabled": False,
        "task.reference.0.stop_at": None, "task.reference.0.velocity": 0.1,
        "sim.t_final": 1.0, "sim.dt": 5e-5, "sim.record_every": 1,
        "sim.qd0": [0.02 * np.sqrt(2000 / k), 0.1, 0.0, 0.0]})
    q0 = model1.static_equilibrium([0, 0, np.radians(60), np.radians(30)], {"k": k})
    H11, H12 = model1.fast_matrices(q0, {"k": k})
    Kp = fast_gain_design(H11, H12, k, 100.0, 0.7)
    y_free = smic.simulate(cfg)["q.y"]
    y_fast = smic.simulate(cfg, {"controller.fast": "ydot", "controller.K_p": Kp})["q.y"]
    late = slice(len(y_free) // 5, None)
    amp_free = np.max(np.abs(y_free[late] - y_free[-1]))
    amp_fast = np.max(np.abs(y_fast[late] - y_fast[-1]))
    assert amp_fast < 0.3 * amp_free
    with pytest.warns(smic.SettingWarning, match="the fast law adds nothing"):
        r_eta = smic.simulate(cfg, {"controller.fast": "eta",
                                    "controller.K_p": [[0.0, 0.0]] * 3})
    np.testing.assert_allclose(r_eta["q.y"], y_free, atol=1e-12)  # zero gain == no fast law


def test_a_fast_law_with_zero_gain_warns_once_and_a_real_one_does_not():
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 0.05, "controller.fast": "ydot"})
    assert cfg.controller.inactive_settings()
    with pytest.warns(smic.SettingWarning, match=r"controller.fast = 'ydot' with controller.K_p"):
        smic.simulate(cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        smic.simulate(cfg)  # the same Config: said once
        smic.simulate(cfg.replace({"controller.K_p": 0.5}))
        smic.simulate(cfg.replace({"controller.fast": "none"}))


def test_d2_end_effector_task_with_base_in_the_null_space():
    """[D-2]: the paper's 2x3 end-effector task, x_b tracked in the null space.

    The force task still works, but the base cannot be held on 0.1 t as tightly as with the
    augmented square task (docs/method.md §2.5: the minimum-norm solution spreads motion over all DOFs).
    """
    from smic.paper import metrics_model1 as metrics

    aug = smic.simulate(smic.scenario("model1-wall"))
    ee = smic.simulate(smic.scenario("model1-wall"), {"task.secondary": ["x_b"]})
    assert abs(np.mean(ee["f.contact"][-200:]) - 2.25) < 0.02
    err = lambda r: np.max(np.abs(r["q.x"] - 0.1 * r.time))  # noqa: E731
    assert err(aug) < 1e-3 < err(ee)
    assert err(ee) < 0.05  # but the null-space term does track it
    assert metrics.summary(ee)["t_contact"] == pytest.approx(4.076, abs=0.01)
    with pytest.raises(smic.ConfigError, match="task.secondary = 'x_c': must be one of"):
        smic.scenario("model1-wall").replace({"task.secondary": ["x_c"]})
