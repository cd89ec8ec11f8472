"""Model terms of the generated code checked by independent means (docs/method.md V-1..V-6, V-8, V-18).

The references are the hand-typed closed form of docs/method.md §2.3 (``model1_reference.closed_form``)
and Pinocchio's CRBA/RNEA on a model built from the text of docs/method.md (``pinocchio_terms``).
"""

from __future__ import annotations

import numpy as np
import pytest

import model1_reference as ref
import smic

Q_CHECK = np.array([-0.01, 0.2, 1.0, 0.5])
QD_CHECK = np.array([0.1, -0.2, 0.3, -0.4])


def _random_state(rng, n=4):
    q = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-2, 2), *rng.uniform(-np.pi, np.pi, 2)])
    return q, rng.uniform(-2, 2, n)


def _random_params(rng):
    return {k: v * rng.uniform(0.5, 1.5) for k, v in ref.PARAMS_DEFAULT.items()}


# --- V-3: generated terms == closed form of §2.3 (and the printed check values) --------------

def test_v3_check_values(model1):
    M = model1.mass_matrix(Q_CHECK)
    np.testing.assert_allclose(M, [[4.5, 0, 0.422911, 0.017684], [0, 9.5, -0.880477, -0.249374],
                                   [0.422911, -0.880477, 0.844396, 0.297198],
                                   [0.017684, -0.249374, 0.297198, 0.1875]], atol=1e-6)
    G = model1.gravity(Q_CHECK)
    np.testing.assert_allclose(G, [44.145, 0, 4.148757, 0.173483], atol=1e-6)
    Cqd = model1.nonlinear_effects(Q_CHECK, QD_CHECK) - G
    np.testing.assert_allclose(Cqd, [-0.059293, -0.036647, 0.004794, 0.005394], atol=1e-6)
    H11, H12 = model1.fast_matrices(Q_CHECK)
    np.testing.assert_allclose(H11[0, 0], 0.247103, atol=1e-6)
    np.testing.assert_allclose(H12[0], [-0.015535, -0.281564, 0.402327], atol=1e-6)
    np.testing.assert_allclose(model1.end_effector(Q_CHECK), [0.505520, 0.909483], atol=1e-6)


def test_v3_closed_form_at_random_states(model1, rng):
    for _ in range(200):
        q, qd = _random_state(rng)
        P = _random_params(rng)
        cf = ref.closed_form(q, qd, P)
        np.testing.assert_allclose(model1.mass_matrix(q, P), cf["M"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(model1.gravity(q, P), cf["G"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(model1.nonlinear_effects(q, qd, P), cf["Cqd"] + cf["G"],
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(model1.coriolis_matrix(q, qd, P), cf["C"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(model1.end_effector(q, P), cf["pe"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(model1.task_jacobian(q, P), cf["J_task"], atol=1e-12)
        H11, H12 = model1.fast_matrices(q, P)
        np.testing.assert_allclose(H11[0, 0], cf["H11"], rtol=1e-11)
        np.testing.assert_allclose(H12[0], cf["H12"], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(model1.energy(q, qd, P), cf["energy"], rtol=1e-12)


def test_v3_pinocchio_second_derivation(model1, rng):
    pytest.importorskip("pinocchio")
    for _ in range(50):
        q, qd = _random_state(rng)
        P = _random_params(rng)
        pin = ref.pinocchio_terms(q, qd, P)
        np.testing.assert_allclose(model1.mass_matrix(q, P), pin["M"], atol=1e-12)
        np.testing.assert_allclose(model1.nonlinear_effects(q, qd, P), pin["nle"], atol=1e-11)
        np.testing.assert_allclose(model1.gravity(q, P), pin["G"], atol=1e-12)


# --- V-1, V-2 ---------------------------------------------------------------------------------

def test_v1_mass_matrix_spd(model1, rng):
    for _ in range(1000):
        q, _ = _random_state(rng)
        M = model1.mass_matrix(q, _random_params(rng))
        assert np.max(np.abs(M - M.T)) <= 1e-12
        assert np.linalg.eigvalsh(M).min() > 0


def test_v2_mdot_minus_2c_is_skew(model1, rng):
    h = 1e-5
    for _ in range(100):
        q, qd = _random_state(rng)
        P = _random_params(rng)
        # 4th-order central difference of M along qd
        Md = (-model1.mass_matrix(q + 2 * h * qd, P) + 8 * model1.mass_matrix(q + h * qd, P)
              - 8 * model1.mass_matrix(q - h * qd, P) + model1.mass_matrix(q - 2 * h * qd, P)) / (12 * h)
        N = Md - 2 * model1.coriolis_matrix(q, qd, P)
        assert np.max(np.abs(N + N.T)) <= 1e-9


# --- V-4, V-5: energy --------------------------------------------------------------------------

def _passive(cfg, **over):
    base = {"controller.law": "smic", "environment.surface.enabled": False, "sim.record_every": 1,
            "sim.t_final": 1.5, "sim.start": "given", "sim.q0": [-0.01, 0.0, 1.0, 0.5],
            "sim.qd0": [0.05, 0.1, 0.5, -0.5]}
    base.update(over)
    return smic.simulate(cfg, base, u_fixed=np.zeros(3))


def test_v4_energy_conserved_and_rk4_order():
    cfg = smic.scenario("model1-wall")
    errs = []
    for dt in (4e-3, 2e-3, 1e-3, 5e-4):
        r = _passive(cfg, **{"plant.c": 0.0, "sim.dt": dt})
        E = r["energy"]
        errs.append(np.max(np.abs(E - E[0])))
    errs = np.array(errs)
    orders = np.log2(errs[:-1] / errs[1:])
    assert np.all((orders >= 3.5) & (orders <= 5.0)), orders
    r = _passive(cfg, **{"plant.c": 0.0, "sim.dt": 1e-3})
    assert np.max(np.abs(r["energy"] - r["energy"][0])) / abs(r["energy"][0]) < 1e-7


def test_v4_semi_implicit_euler_energy_bounded_and_first_order():
    cfg = smic.scenario("model1-wall")
    errs = [np.max(np.abs(_passive(cfg, **{"plant.c": 0.0, "sim.dt": dt,
                                            "sim.integrator": "semi_implicit_euler"})["energy"]
                          - _passive(cfg, **{"plant.c": 0.0, "sim.dt": dt})["energy"][0]))
            for dt in (2e-4, 1e-4)]
    assert 1.5 < errs[0] / errs[1] < 2.5  # first order, errors halve with dt


def test_v5_dissipation_rate_is_damper_power():
    cfg = smic.scenario("model1-wall")
    r = _passive(cfg, **{"sim.dt": 1e-4})
    E, t, yd = r["energy"], r.time, r["qd.y"]
    dE = np.gradient(E, t)
    assert np.all(np.diff(E) <= 1e-9)  # non-increasing
    c = cfg.plant["c"]
    inner = slice(5, -5)
    np.testing.assert_allclose(dE[inner], -c * yd[inner] ** 2, atol=1e-4 * np.max(c * yd**2))


# --- V-6: static equilibrium -----------------------------------------------------------------

def test_v6_static_equilibrium(model1):
    q = model1.static_equilibrium([0.0, 0.3, np.radians(60), np.radians(30)])
    m_t = 2.5 + 1.0 + 1.0
    np.testing.assert_allclose(q[0], -m_t * 9.81 / 2000.0, rtol=1e-12)
    G = model1.gravity(q)
    r = smic.simulate(smic.scenario("model1-wall"),
                      {"sim.start": "given", "sim.q0": q.tolist(), "sim.qd0": [0, 0, 0, 0],
                       "environment.surface.enabled": False, "sim.t_final": 0.5,
                       "sim.record_every": 1}, u_fixed=G[1:])
    # q stays put: qdd = 0 to round-off (velocities stay at 1e-12 over 2500 steps)
    assert np.max(np.abs(r.qd)) < 1e-12
    assert np.max(np.abs(r.q - q)) < 1e-12


# --- V-8: Schur / slow-model identities --------------------------------------------------------

def test_v8_schur_and_slow_model_identities(model1, rng):
    p = model1.parameter_vector()
    zero_road = np.zeros(3)
    for _ in range(50):
        q, qd = _random_state(rng)
        M = model1.mass_matrix(q)
        H = np.linalg.inv(M)
        M11, M12, M21, M22 = M[:1, :1], M[:1, 1:], M[1:, :1], M[1:, 1:]
        H11, H12, H21, H22 = H[:1, :1], H[:1, 1:], H[1:, :1], H[1:, 1:]
        np.testing.assert_allclose(H22 - H21 @ np.linalg.inv(H11) @ H12, np.linalg.inv(M22),
                                   atol=1e-10)  # S1
        np.testing.assert_allclose(H21 @ np.linalg.inv(H11), -np.linalg.inv(M22) @ M21,
                                   atol=1e-10)  # S2
        np.testing.assert_allclose(np.linalg.inv(H11), M11 - M12 @ np.linalg.inv(M22) @ M21,
                                   atol=1e-10)  # S3
        gH11, gH12 = model1.fast_matrices(q)
        np.testing.assert_allclose(gH11, H11, atol=1e-10)
        np.testing.assert_allclose(gH12, H12, atol=1e-10)
        # slow model (8) at y = u_r = 0: Mhat = M22(0, Theta), Chat Thd + Ghat = [C qd + G]_2
        q0 = q.copy()
        q0[0] = 0.0
        qd0 = qd.copy()
        qd0[0] = 0.0
        Mhat, bias = model1.evaluate("slow_model", q0, qd0, zero_road, p)
        np.testing.assert_allclose(Mhat, model1.mass_matrix(q0)[1:, 1:], atol=1e-12)
        np.testing.assert_allclose(bias[:, 0], model1.nonlinear_effects(q0, qd0)[1:], atol=1e-12)
        # (7) from the H blocks equals (7'), with tau_bar and Thdd consistent with (8)
        Thdd = rng.uniform(-1, 1, 3)
        Qc = rng.uniform(-1, 1, 4)
        M0 = model1.mass_matrix(q0)
        C0 = model1.coriolis_matrix(q0, qd0)
        G0 = model1.gravity(q0)
        tau_bar = M0[1:, 1:] @ Thdd + bias[:, 0] - Qc[1:]
        H0 = np.linalg.inv(M0)
        h11, h12 = H0[:1, :1], H0[:1, 1:]
        Thd = qd0[1:]
        z7 = np.linalg.inv(h11) @ (h12 @ tau_bar - h11 @ C0[:1, 1:] @ Thd - h12 @ C0[1:, 1:] @ Thd
                                   - h11 @ G0[:1] - h12 @ G0[1:] + h11 @ Qc[:1] + h12 @ Qc[1:])
        z7p = model1.evaluate("quasi_static_force", q0, qd0, Thdd, zero_road, Qc[:1], p)[0][:, 0]
        np.testing.assert_allclose(z7p, z7, atol=1e-10)
    # at rest Zbar1 = -G1 + Q_c1
    q0 = np.array([0.0, 0.0, 1.0, 0.5])
    z = model1.evaluate("quasi_static_force", q0, np.zeros(4), np.zeros(3), zero_road, [0.3], p)[0]
    np.testing.assert_allclose(z[0, 0], -model1.gravity(q0)[0] + 0.3, atol=1e-12)


def test_compliance_and_scale(model1):
    mu, eps = model1.evaluate("compliance", np.zeros(4), np.zeros(3), model1.parameter_vector())
    np.testing.assert_allclose(mu[0, 0], 1 / 2000.0, rtol=1e-14)
    np.testing.assert_allclose(eps[0, 0] ** 2, mu[0, 0], rtol=1e-14)


# --- V-18: momentum balance in x along the closed loop -----------------------------------------

def test_v18_momentum_balance(model1, wall_run):
    r = wall_run
    t = r.time
    q, qd = r.q, r.qd
    px = np.array([model1.mass_matrix(q[i])[1] @ qd[i] for i in range(len(t))])
    h = t[1] - t[0]
    # 4th-order central difference: the residual then measures physics, not the stencil
    dpx = (-px[4:] + 8 * px[3:-1] - 8 * px[1:-3] + px[:-4]) / (12 * h)
    rhs = (r["u.x"] - r["f.contact"] * r.meta["normal"][0])[2:-2]
    tm = t[2:-2]
    t_c = t[np.argmax(r["f.contact"] > 0)]
    away = np.abs(tm - t_c) > 0.1  # the contact force has a kink at first touch
    # relative to the size of the forces that balance (F_x and F_n are ~2.25 N, their sum ~0)
    err = np.max(np.abs(dpx[away] - rhs[away])) / np.max(np.abs(r["u.x"]))
    assert err <= 1e-6, err
