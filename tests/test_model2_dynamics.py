"""Model 2's generated terms checked by independent means (docs/method.md §3.3–§3.6, V-1…V-8).

The references (``model2_reference``) are written from docs/method.md alone: a textbook
Euler–Lagrange evaluation by automatic differentiation, the suspension potential, the hand-typed
A(q), S(q) of §3.3, and Pinocchio's CRBA / RNEA on the tree of §3.1.  What is compared:

* unconstrained coordinates q (12): ``mass_matrix`` = M, ``nonlinear_effects`` = C q' + G,
  ``gravity`` = G, against Pinocchio and the Lagrangian;
* state velocities v = p (9): ``reduced_mass_matrix`` = S^T M S,
  ``reduced_nonlinear_effects`` = S^T (M S' p + C q' + G), against S^T (Lagrangian).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import model2_reference as ref
import smic

NY = 3
ROAD0 = np.zeros(9)


@pytest.fixture(scope="module")
def m2():
    return smic.get_model("model2")


@pytest.fixture(scope="module")
def lag():
    pytest.importorskip("casadi")
    return ref.lagrangian()


@pytest.fixture(scope="module")
def susp():
    pytest.importorskip("casadi")
    return ref.suspension()


@pytest.fixture(scope="module")
def m2_wall_run():
    """The default model2-wall run (s_K = 10, §3.9 gains), 10 s."""
    return smic.simulate(smic.scenario("model2-wall"))


def _random_q(rng, dmax=0.1, amax=0.3):
    """Random coordinates: deflections within +-dmax m / +-amax rad, the rest anywhere."""
    return np.r_[rng.uniform(-dmax, dmax), rng.uniform(-amax, amax, 2), rng.uniform(-3, 3, 2),
                 rng.uniform(-np.pi, np.pi, 7)]


def _pv(m2, P=None):
    return m2.parameter_vector(P)


def _f(m2, name, *inputs):
    return m2.evaluate(name, *inputs)


def _printed(value, printed, decimals):
    """True if ``value`` rounds to ``printed`` at ``decimals`` digits.

    A value exactly on a rounding boundary after one extra digit (double rounding, e.g.
    -0.8486 -> -0.85 -> -0.9) is accepted as well: the tables of docs/method.md are printed that way.
    """
    half = 0.5 * 10.0 ** (-decimals) * (1 + 1e-9)
    if abs(value - printed) <= half:
        return True
    v1 = round(value, decimals + 1)
    return abs(v1 - printed) <= half


# --- §3.3 check values ---------------------------------------------------------------------------

def test_check_values_at_q0_without_deflection(m2):
    q0 = ref.Q0
    M = m2.mass_matrix(q0)
    np.testing.assert_allclose([M[3, 3], M[4, 4]], [35.0, 35.0], rtol=1e-14)
    Mt = m2.reduced_mass_matrix(q0)
    wheels = slice(3, 5)  # theta_l', theta_r' in v
    np.testing.assert_allclose(Mt[wheels, wheels].sum(), 1.48, rtol=1e-12)
    # printed to 4 decimals (the last entry, I_ax + I_L4 + ... = 0.67, exactly)
    np.testing.assert_allclose(np.diag(Mt), [35.0, 110.2411, 129.9055, 5.5237, 4.1992, 49.3688,
                                             59.8779, 9.7156, 0.67], rtol=0, atol=5e-5)
    np.testing.assert_allclose(m2.end_effector(q0), [3.014226, 3.488742, 4.048222], rtol=0,
                               atol=5e-7)


# --- Pinocchio cross-check (unconstrained tree) --------------------------------------------------

def test_pinocchio_crba_rnea_random_states_and_parameters(m2, rng):
    pytest.importorskip("pinocchio")
    for k in range(60):
        q = _random_q(rng)
        qd = rng.uniform(-2, 2, 12)
        P = ref.random_params(rng) if k else {}
        pin = ref.pinocchio_terms(q, qd, P)
        M = m2.mass_matrix(q, P)
        scale = max(1.0, np.max(np.abs(pin["M"])))
        np.testing.assert_allclose(M, pin["M"], rtol=0, atol=1e-10 * scale)
        nle = m2.nonlinear_effects(q, qd, P)
        np.testing.assert_allclose(nle, pin["nle"], rtol=0,
                                   atol=1e-10 * max(1.0, np.max(np.abs(pin["nle"]))))
        np.testing.assert_allclose(m2.gravity(q, P), pin["G"], rtol=0,
                                   atol=1e-10 * max(1.0, np.max(np.abs(pin["G"]))))
        np.testing.assert_allclose(m2.end_effector(q, P), pin["p_e"], rtol=0, atol=1e-12)


# --- V-1: M and M~ = S^T M S SPD -----------------------------------------------------------------

def test_v1_mass_matrices_symmetric_positive_definite(m2, rng):
    for k in range(1000):
        q = _random_q(rng)
        P = ref.random_params(rng) if k % 2 else None
        for M in (m2.mass_matrix(q, P), m2.reduced_mass_matrix(q, P)):
            assert np.max(np.abs(M - M.T)) <= 1e-12 * np.max(np.abs(M))
            assert np.linalg.eigvalsh(M).min() > 0
        # M~ really is S^T M S with the S of docs/method.md §3.3
        S = ref.velocity_map(q, P)
        np.testing.assert_allclose(m2.reduced_mass_matrix(q, P), S.T @ m2.mass_matrix(q, P) @ S,
                                   rtol=0, atol=1e-12 * np.max(np.abs(M)))


# --- V-2: power form of passivity ----------------------------------------------------------------

def test_v2_power_form(m2, rng):
    h = 1e-4
    for k in range(100):
        q = _random_q(rng)
        p = rng.uniform(-2, 2, 9)
        P = ref.random_params(rng) if k % 2 else None
        qd = m2.velocity_map(q, P) @ p
        Mt = [m2.reduced_mass_matrix(q + s * h * qd, P) for s in (-2, -1, 1, 2)]
        dMt = (Mt[0] - 8 * Mt[1] + 8 * Mt[2] - Mt[3]) / (12 * h)  # 4th-order central difference
        lhs = p @ dMt @ p
        # S^T (M S' p + h) = reduced nle minus S^T G
        bias = m2.reduced_nonlinear_effects(q, p, P) - _f(m2, "gravity_v", q, _pv(m2, P))[0][:, 0]
        rhs = 2 * p @ bias
        assert abs(lhs - rhs) <= 1e-8 * max(abs(lhs), abs(rhs), 1e-3), (lhs, rhs)


# --- V-3: independent Euler-Lagrange evaluation --------------------------------------------------

def test_v3_euler_lagrange_unconstrained(m2, lag, rng):
    for k in range(200):
        q = _random_q(rng)
        qd, qdd = rng.uniform(-2, 2, 12), rng.uniform(-3, 3, 12)
        P = ref.random_params(rng) if k % 2 else {}
        pv = ref.param_vector(P)
        want = np.array(lag["EL"](q, qd, qdd, pv)).ravel()
        got = m2.mass_matrix(q, P) @ qdd + m2.nonlinear_effects(q, qd, P)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(want))))
        np.testing.assert_allclose(m2.gravity(q, P), np.array(lag["G"](q, pv)).ravel(), rtol=0,
                                   atol=1e-11 * max(1.0, np.max(np.abs(want))))


def test_v3_euler_lagrange_reduced(m2, lag, rng):
    """M~ p' + S^T(M S' p + h + G) = S^T (EL at q' = S p, q'' = S p' + S' p)."""
    for k in range(200):
        q = _random_q(rng)
        p, pd = rng.uniform(-2, 2, 9), rng.uniform(-3, 3, 9)
        P = ref.random_params(rng) if k % 2 else {}
        pv = ref.param_vector(P)
        S = ref.velocity_map(q, P)
        qd, qdd = S @ p, S @ pd + ref.sdot_p(q, p, P)
        want = S.T @ np.array(lag["EL"](q, qd, qdd, pv)).ravel()
        got = m2.reduced_mass_matrix(q, P) @ pd + m2.reduced_nonlinear_effects(q, p, P)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(want))))
        np.testing.assert_allclose(_f(m2, "qdot", q, p, _pv(m2, P))[0][:, 0], qd, rtol=0,
                                   atol=1e-14)


def test_energy_function_matches_reference(m2, lag, susp, rng):
    """energy(q, v) = T(q, S v) + V_g + V_s with T from the body velocities of §3.1."""
    for k in range(50):
        q = _random_q(rng, 0.05, 0.1)
        v = rng.uniform(-2, 2, 9)
        P = ref.random_params(rng) if k % 2 else {}
        pv = ref.param_vector(P)
        E = _f(m2, "energy", q, v, ROAD0, _pv(m2, P))[0][0, 0]
        qd = ref.velocity_map(q, P) @ v
        want = float(lag["T"](q, qd, pv) + lag["V_g"](q, pv) + susp["V_s"](q[:3], pv))
        assert abs(E - want) <= 1e-11 * max(1.0, abs(want)), (E, want)


# --- §3.7 task Jacobian --------------------------------------------------------------------------

def test_task_jacobian_and_jdot(m2, lag, rng):
    """Task (34) with J w.r.t. nu (docs/method.md §3.7) and J' nu along q' = S v with y' = 0."""
    h = 1e-5
    for k in range(50):
        q = _random_q(rng, 0.05, 0.1)
        P = ref.random_params(rng) if k % 2 else {}
        pv, rpv = _pv(m2, P), ref.param_vector(P)
        S = ref.velocity_map(q, P)
        J = m2.task_jacobian(q, P)
        rw = P.get("r_w", ref.PARAMS_DEFAULT["r_w"]) / (2 * P.get("b_w", ref.PARAMS_DEFAULT["b_w"]))
        np.testing.assert_allclose(J[:2], [[-rw, rw, 1, 0, 0, 0], [0, 0, 0, 1, 1, 1]], atol=1e-15)
        Je = np.array(lag["J_e"](q, rpv))
        np.testing.assert_allclose(J[2:], Je @ S[:, NY:], rtol=0, atol=1e-12)
        x = m2.task(q, P)
        np.testing.assert_allclose(x, [q[5] + q[8], q[9] + q[10] + q[11],
                                       *np.array(lag["p_e"](q, rpv)).ravel()], atol=1e-13)
        v = np.r_[np.zeros(NY), rng.uniform(-1, 1, 6)]
        qd = S @ v
        Jn = [np.array(lag["J_e"](q + s * h * qd, rpv))
              @ ref.velocity_map(q + s * h * qd, P)[:, NY:] @ v[NY:] for s in (-2, -1, 1, 2)]
        fd = (Jn[0] - 8 * Jn[1] + 8 * Jn[2] - Jn[3]) / (12 * h)
        jd = _f(m2, "task_jdqd", q, v, pv)[0][:, 0]
        np.testing.assert_allclose(jd[:2], 0.0, atol=1e-15)
        np.testing.assert_allclose(jd[2:], fd, rtol=0, atol=1e-8 * max(1.0, np.max(np.abs(fd))))


# --- V-4: energy conservation, RK4 order; constraint forces do no work ---------------------------

def _passive_run(m2, dt, c_d, t_final):
    cfg = smic.scenario("model2-wall")
    qe = m2.static_equilibrium(ref.Q0)
    q0 = qe + np.r_[0.01, 0.01, -0.02, np.zeros(9)]  # off equilibrium: the suspension rings
    v0 = [0.05, 0.1, -0.1, 2.0, 1.0, 0.5, -0.3, 0.4, 0.6]  # wheels roll, base turns, arm swings
    return smic.simulate(cfg, {"plant.c_d": c_d, "environment.surface.enabled": False,
                               "sim.start": "given", "sim.q0": q0.tolist(), "sim.qd0": v0,
                               "sim.t_final": t_final, "sim.dt": dt, "sim.record_every": 1},
                         u_fixed=np.zeros(6))


def test_v4_energy_conserved_rk4_fourth_order(m2):
    errs = []
    for dt in (2e-3, 1e-3, 5e-4):
        r = _passive_run(m2, dt, 0.0, 1.5)
        E = r["energy"]
        errs.append(np.max(np.abs(E - E[0])))
    assert np.ptp(r["q.x_b"]) > 0.3 and np.ptp(r["q.psi_b"]) > 0.1  # something moves
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders >= 3.5) & (orders <= 5.0)), (errs, orders)
    assert errs[-1] / abs(E[0]) < 1e-8


def test_v4_constraint_forces_do_no_work(m2, susp, rng):
    """Q_l = M q'' + C q' + G + f_s (tau = 0, c_d = 0) with q'' from the reduced dynamics lies in
    range(A^T): S^T Q_l = 0 and q'^T Q_l = 0."""
    P = {"c_d": 0.0}
    pv, rpv = _pv(m2, P), ref.param_vector(P)
    for _ in range(50):
        q = _random_q(rng, 0.05, 0.1)
        p = rng.uniform(-2, 2, 9)
        fs = np.r_[np.array(susp["f_s"](q[:3], rpv)).ravel(), np.zeros(9)]
        S = m2.velocity_map(q)
        pd = np.linalg.solve(m2.reduced_mass_matrix(q),
                             -m2.reduced_nonlinear_effects(q, p) - S.T @ fs)
        qd = S @ p
        qdd = S @ pd + ref.sdot_p(q, p)
        Ql = m2.mass_matrix(q) @ qdd + m2.nonlinear_effects(q, qd) + fs
        A = ref.constraint_matrix(q)
        lam, *_ = np.linalg.lstsq(A.T, Ql, rcond=None)
        scale = np.max(np.abs(m2.mass_matrix(q) @ qdd)) + 1.0
        assert np.max(np.abs(A.T @ lam - Ql)) <= 1e-10 * scale
        assert np.max(np.abs(S.T @ Ql)) <= 1e-10 * scale
        assert abs(qd @ Ql) <= 1e-10 * scale * np.max(np.abs(qd))
        # the spring term of the model is the reference f_s
        np.testing.assert_allclose(_f(m2, "spring", q, np.zeros(9), ROAD0, pv)[0][:, 0], fs[:3],
                                   rtol=1e-12, atol=1e-9)


# --- V-5: dissipation ----------------------------------------------------------------------------

def test_v5_dissipation_rate_is_damper_power(m2):
    r = _passive_run(m2, 2e-4, 100.0, 1.0)
    E, t = r["energy"], r.time
    y = np.column_stack([r["q.z_b"], r["q.theta_b"], r["q.phi_b"]])
    yd = np.column_stack([r["qd.z_b"], r["qd.theta_b"], r["qd.phi_b"]])
    power = 100.0 * np.sum(ref.corner_rates(y, yd) ** 2, axis=1)
    assert np.max(power) > 1.0  # the dampers work
    assert np.all(np.diff(E) <= 1e-9 * abs(E[0]))  # non-increasing
    h = t[1] - t[0]
    dE = (-E[4:] + 8 * E[3:-1] - 8 * E[1:-3] + E[:-4]) / (12 * h)
    np.testing.assert_allclose(dE, -power[2:-2], rtol=0, atol=1e-6 * np.max(power))
    # the generated damper force is c_d sum delta_i' w_i
    y0, yd0 = y[100], yd[100]
    dd = ref.corner_rates(y0, yd0)
    a, b = ref.PARAMS_DEFAULT["a"], ref.PARAMS_DEFAULT["b"]
    w = np.array([[1, -sx * a * np.cos(y0[1]) - sy * b * np.sin(y0[2]) * np.sin(y0[1]),
                   sy * b * np.cos(y0[2]) * np.cos(y0[1])] for sx, sy in ref.CORNERS])  # §3.4
    q0, v0 = r.q[100], np.r_[yd0, np.zeros(6)]
    damper = (_f(m2, "spring", q0, v0, ROAD0, _pv(m2))[0][:, 0]
              - _f(m2, "spring", q0, np.zeros(9), ROAD0, _pv(m2))[0][:, 0])
    np.testing.assert_allclose(damper, 100.0 * w.T @ dd, rtol=1e-12, atol=1e-12)


# --- V-6: Newton static equilibrium and the §3.5 table -------------------------------------------

# s_K: z_b [cm], theta_b [deg], phi_b [deg], compressions FL, FR, RL, RR [cm], p_e [m], decimals
TABLE_3_5 = {
    1.0: ((-7.02, 1.27, -11.65), 2, (19.3, -0.9, 14.9, -5.3), 1, (3.077, 4.153, 3.153), 3),
    10.0: ((-0.84, 0.13, -0.95), 2, (1.90, 0.25, 1.44, -0.21), 2, (3.0226, 3.5485, 3.9770), 4),
}


@pytest.mark.parametrize("s_K", [10.0, 1.0])
def test_v6_static_equilibrium_matches_table(m2, lag, susp, s_K):
    P = {"s_K": s_K}
    pv, rpv = _pv(m2, P), ref.param_vector(P)
    start = ref.Q0 + np.r_[0.05, -0.02, 0.03, np.zeros(9)]  # Newton from elsewhere, too
    q = m2.static_equilibrium(start, P)
    np.testing.assert_array_equal(q[3:], ref.Q0[3:])  # slow coordinates kept
    res = (_f(m2, "spring", q, np.zeros(9), ROAD0, pv)[0][:, 0]
           + m2.gravity(q, P)[:3])
    assert np.max(np.abs(res)) <= 1e-10, res
    # residual of the independent model: f_s (potential of §3.2) + dV_g/dy (kinematics of §3.1)
    res_ref = np.array(susp["f_s"](q[:3], rpv)).ravel() + np.array(lag["G"](q, rpv)).ravel()[:3]
    assert np.max(np.abs(res_ref)) <= 1e-10, res_ref
    (zthph, d1, comp, d2, pe, d3) = TABLE_3_5[s_K]
    got = (100 * q[0], math.degrees(q[1]), math.degrees(q[2]))
    comps = -100 * ref.corner_deflections(q[:3], P)
    pe_got = m2.end_effector(q, P)
    for g, w, d in [*zip(got, zthph, [d1] * 3), *zip(comps, comp, [d2] * 4),
                    *zip(pe_got, pe, [d3] * 3)]:
        assert _printed(g, w, d), (s_K, g, w, d)
    # and the tool point agrees with the kinematics of docs/method.md §3.1
    np.testing.assert_allclose(pe_got, np.array(lag["p_e"](q, rpv)).ravel(), atol=1e-13)


# --- V-7: constraints ----------------------------------------------------------------------------

def test_v7_constraint_rows_annihilate_s(m2, rng):
    for k in range(200):
        q = _random_q(rng)
        P = ref.random_params(rng) if k % 2 else None
        S = m2.velocity_map(q, P)
        A = ref.constraint_matrix(q, P)
        assert np.max(np.abs(A @ S)) <= 1e-15
        np.testing.assert_allclose(S, ref.velocity_map(q, P), rtol=0, atol=1e-16)
        assert np.linalg.matrix_rank(np.hstack([S, A.T])) == 12  # S spans the whole null space


def test_v7_constraints_along_the_wall_run(m2, m2_wall_run):
    r = m2_wall_run
    q = r.q
    v = r.group("qd")
    assert q.shape[1] == 12 and v.shape[1] == 9
    qd = np.array([m2.velocity_map(q[i]) @ v[i] for i in range(len(q))])
    psi = q[:, 5]
    lateral = -np.sin(psi) * qd[:, 3] + np.cos(psi) * qd[:, 4]
    assert np.max(np.abs(lateral)) <= 1e-12
    P = ref.PARAMS_DEFAULT
    fwd = np.cos(psi) * qd[:, 3] + np.sin(psi) * qd[:, 4]
    roll_r = fwd + P["b_w"] * qd[:, 5] - P["r_w"] * v[:, 4]  # rows 2, 3 of A(q) q' = 0
    roll_l = fwd - P["b_w"] * qd[:, 5] - P["r_w"] * v[:, 3]
    assert np.max(np.abs(roll_r)) <= 1e-12 and np.max(np.abs(roll_l)) <= 1e-12
    hol = psi - P["r_w"] * (q[:, 7] - q[:, 6]) / (2 * P["b_w"])
    assert np.max(np.abs(hol - hol[0])) <= 1e-9
    assert np.ptp(psi) > 0.01  # the base does turn
    # the integrated x_b, y_b obey the constraint: their finite-difference rates are S v
    h = r.time[1] - r.time[0]
    for j in (3, 4):
        x = q[:, j]
        dx = (-x[4:] + 8 * x[3:-1] - 8 * x[1:-3] + x[:-4]) / (12 * h)
        assert np.max(np.abs(dx - qd[2:-2, j])) <= 1e-5 * np.max(np.abs(qd[:, j]))


# --- V-8: Schur / slow-model identities on M~ ----------------------------------------------------

def test_v8_schur_slow_model_quasi_static(m2, rng):
    pv = _pv(m2)
    for _ in range(50):
        q = _random_q(rng)
        Mt = m2.reduced_mass_matrix(q)
        H = np.linalg.inv(Mt)
        M11, M12, M21, M22 = Mt[:NY, :NY], Mt[:NY, NY:], Mt[NY:, :NY], Mt[NY:, NY:]
        H11, H12, H21, H22 = H[:NY, :NY], H[:NY, NY:], H[NY:, :NY], H[NY:, NY:]
        iH11, iM22 = np.linalg.inv(H11), np.linalg.inv(M22)
        tol = 1e-10 * max(1.0, np.max(np.abs(H)))
        np.testing.assert_allclose(H22 - H21 @ iH11 @ H12, iM22, atol=tol)  # S1
        np.testing.assert_allclose(H21 @ iH11, -iM22 @ M21, atol=1e-10)  # S2
        np.testing.assert_allclose(H12, -H11 @ M12 @ iM22, atol=tol)  # S2'
        np.testing.assert_allclose(iH11, M11 - M12 @ iM22 @ M21,
                                   atol=1e-10 * np.max(np.abs(Mt)))  # S3
        gH11, gH12 = m2.fast_matrices(q)
        np.testing.assert_allclose(gH11, H11, atol=tol)
        np.testing.assert_allclose(gH12, H12, atol=tol)

        # slow model (8) at y = u_r = 0 with y' = 0
        q0 = q.copy()
        q0[:NY] = 0.0
        v0 = np.r_[np.zeros(NY), rng.uniform(-2, 2, 6)]
        Mhat, bias = (a for a in _f(m2, "slow_model", q0, v0, ROAD0, pv))
        Mt0 = m2.reduced_mass_matrix(q0)
        nv0 = m2.reduced_nonlinear_effects(q0, v0)
        G0 = _f(m2, "gravity_v", q0, pv)[0][:, 0]
        np.testing.assert_allclose(Mhat, Mt0[NY:, NY:], atol=1e-12 * np.max(np.abs(Mt0)))
        np.testing.assert_allclose(bias[:, 0], nv0[NY:], atol=1e-10 * max(1, np.max(np.abs(nv0))))

        # (7) from the H blocks equals (7'), with tau_bar, nu' consistent with (8).  The "C nu"
        # terms are the velocity parts of the reduced bias, S^T (M S' p + h) = nle_v - S^T G.
        Cv = nv0 - G0
        C1nu, C2nu = Cv[:NY], Cv[NY:]
        G1, G2 = G0[:NY], G0[NY:]
        nudd = rng.uniform(-1, 1, 6)
        Qc = rng.uniform(-5, 5, 9)
        tau = Mhat @ nudd + bias[:, 0] - Qc[NY:]
        H0 = np.linalg.inv(Mt0)
        h11, h12, h21, h22 = H0[:NY, :NY], H0[:NY, NY:], H0[NY:, :NY], H0[NY:, NY:]
        z7 = np.linalg.solve(h11, h12 @ tau - h11 @ C1nu - h12 @ C2nu - h11 @ G1 - h12 @ G2
                             + h11 @ Qc[:NY] + h12 @ Qc[NY:])
        z7p = _f(m2, "quasi_static_force", q0, v0, nudd, ROAD0, Qc[:NY], pv)[0][:, 0]
        np.testing.assert_allclose(z7p, z7, atol=1e-10 * max(1.0, np.max(np.abs(z7))))
        # (5) with Zbar1 reproduces nu'' of (8)
        nudd5 = (h22 @ tau - h21 @ C1nu - h22 @ C2nu - h21 @ z7 - h21 @ G1 - h22 @ G2
                 + h21 @ Qc[:NY] + h22 @ Qc[NY:])
        np.testing.assert_allclose(nudd5, nudd, atol=1e-10)

    # at rest Zbar1 = -G1 + Q_c1
    q0 = ref.Q0.copy()
    Qc1 = np.array([3.0, -1.0, 0.5])
    z = _f(m2, "quasi_static_force", q0, np.zeros(9), np.zeros(6), ROAD0, Qc1, pv)[0][:, 0]
    np.testing.assert_allclose(z, -m2.gravity(q0)[:NY] + Qc1, atol=1e-12)
    z = _f(m2, "quasi_static_force", q0, np.zeros(9), np.zeros(6), ROAD0, np.zeros(3), pv)[0][:, 0]
    np.testing.assert_allclose(z, -m2.gravity(q0)[:NY], atol=1e-12)


# --- §3.4: stiffness, compliance and the symmetric root ------------------------------------------

def test_stiffness_is_the_spring_hessian(m2, susp, rng):
    for _ in range(100):
        q = _random_q(rng, 0.1, 0.2)
        P = {"s_K": rng.uniform(0.5, 20), "K1": rng.uniform(0, 3000), "K2": rng.uniform(300, 3000),
             "a": rng.uniform(0.7, 1.3), "b": rng.uniform(0.35, 0.65)}
        rpv = ref.param_vector(P)
        K = _f(m2, "stiffness", q, ROAD0, _pv(m2, P))[0]
        Kr = np.array(susp["K"](q[:3], rpv))
        np.testing.assert_allclose(K, Kr, rtol=0, atol=1e-10 * np.max(np.abs(Kr)))
        fs = _f(m2, "spring", q, np.zeros(9), ROAD0, _pv(m2, P))[0][:, 0]
        fr = np.array(susp["f_s"](q[:3], rpv)).ravel()
        np.testing.assert_allclose(fs, fr, rtol=0, atol=1e-11 * max(1.0, np.max(np.abs(fr))))


def test_stiffness_example_and_modes_at_initial_equilibrium(m2):
    pv = _pv(m2)
    q = m2.static_equilibrium(ref.Q0)
    K = _f(m2, "stiffness", q, ROAD0, pv)[0]
    printed = [[40675, -186, 330], [-186, 40672, 0.8], [330, 0.8, 10163]]
    decimals = [[0, 0, 0], [0, 0, 1], [0, 1, 0]]
    for i in range(3):
        for j in range(3):
            assert _printed(K[i, j], printed[i][j], decimals[i][j]), (i, j, K[i, j])
    # gravity stiffness dG1/dy ~ diag(0, -326, -326) N*m/rad (central differences)
    hh = 1e-6
    Kg = np.column_stack([(m2.gravity(q + hh * e)[:3] - m2.gravity(q - hh * e)[:3]) / (2 * hh)
                          for e in np.eye(12)[:3]])
    for i, w in enumerate([0, -326, -326]):
        assert _printed(Kg[i, i], w, 0), Kg
    # §3.6 fast modes with K_eff = K + dG1/dy: arm locked (M~11) and free (H11)
    Mt = m2.reduced_mass_matrix(q)
    Keff = K + Kg
    locked = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(Mt[:3, :3], Keff)).real))
    free = np.sort(np.sqrt(np.linalg.eigvals(m2.fast_matrices(q)[0] @ Keff).real))
    for g, w in zip([*locked, *free], [8.7, 19.7, 35.6, 19.5, 39.1, 43.8]):
        assert _printed(g, w, 1), (locked, free)


def _check_root(mu, eps, K):
    n = np.linalg.norm(mu)
    np.testing.assert_allclose(mu @ K, np.eye(3), rtol=0, atol=1e-12 * np.linalg.cond(K))
    assert np.max(np.abs(eps - eps.T)) <= 1e-12 * np.linalg.norm(eps)
    assert np.linalg.norm(eps @ eps - mu) <= 1e-12 * n
    assert np.linalg.eigvalsh(0.5 * (eps + eps.T)).min() > 0  # the principal (SPD) root


def test_compliance_symmetric_root(m2, rng):
    pv = _pv(m2)
    q = m2.static_equilibrium(ref.Q0)
    K = _f(m2, "stiffness", q, ROAD0, pv)[0]
    mu, eps = _f(m2, "compliance", q, ROAD0, pv)
    _check_root(mu, eps, K)
    coupled = 0
    for _ in range(30):
        # asymmetric loads: arm swung sideways and bent, base at its static equilibrium
        qs = np.r_[np.zeros(3), 0, 0, 0, 0, 0, rng.uniform(-np.pi, np.pi),
                   rng.uniform(-0.5, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)]
        q = m2.static_equilibrium(qs)
        K = _f(m2, "stiffness", q, ROAD0, pv)[0]
        mu, eps = _f(m2, "compliance", q, ROAD0, pv)
        _check_root(mu, eps, K)
        off = np.max(np.abs(K - np.diag(np.diag(K)))) / np.min(np.diag(K))
        coupled += off > 1e-3
    assert coupled >= 10  # the matrix (non-diagonal) case was exercised
    # with the paper-literal springs (two corners in tension, strongly coupled K)
    P = {"s_K": 1.0}
    q = m2.static_equilibrium(ref.Q0, P)
    K = _f(m2, "stiffness", q, ROAD0, _pv(m2, P))[0]
    mu, eps = _f(m2, "compliance", q, ROAD0, _pv(m2, P))
    _check_root(mu, eps, K)
