"""Tests of the independent Model 1 reference (``tests/model1_reference.py``).

These tests check the reference against the numbers printed in docs/method.md
(§2.3 check values, §2.4 fast-mode numbers, §2.5 kinematics), against
Pinocchio, and against structural properties V-1, V-2, V-6 and V-10 of
§4.  The reference is then used to test the generated code elsewhere.
"""

from __future__ import annotations

import numpy as np
import pytest

try:  # works whether or not tests/ is a package
    from . import model1_reference as ref
except ImportError:  # pragma: no cover - depends on the test layout
    import model1_reference as ref


# §2.3 check point.
Q_CHECK = np.array([-0.01, 0.2, 1.0, 0.5])
QD_CHECK = np.array([0.1, -0.2, 0.3, -0.4])

# A deliberately asymmetric parameter set (m1 != m2, L1 != L2, I1 != I2, ...)
# so that swapped symbols cannot hide behind the paper's symmetric values.
PARAMS_ASYM = dict(
    m_v=3.7, m_b=1.9, m1=1.3, m2=0.7, L1=0.6, L2=0.35, I1=0.05, I2=0.02,
    k=3100.0, c=40.0, g=9.7,
)
PARAM_SETS = {"paper": None, "asym": PARAMS_ASYM}


def random_states(n, seed):
    """Random states ``(q, qd)``, shapes (n, 4) and (n, 4).

    y in [-0.05, 0.05] m, x in [-2, 2] m, angles in [-pi, pi] rad, all
    velocities in [-3, 3] (m/s or rad/s).
    """
    rng = np.random.default_rng(seed)
    lo = np.array([-0.05, -2.0, -np.pi, -np.pi])
    q = lo + (-2.0 * lo) * rng.random((n, 4))
    qd = rng.uniform(-3.0, 3.0, size=(n, 4))
    return q, qd


# ---------------------------------------------------------------------------
# §2.3 check values (printed to 6 digits)
# ---------------------------------------------------------------------------

CHECK_VALUES = {
    "M": np.array(
        [
            [4.5, 0.0, 0.422911, 0.017684],
            [0.0, 9.5, -0.880477, -0.249374],
            [0.422911, -0.880477, 0.844396, 0.297198],
            [0.017684, -0.249374, 0.297198, 0.1875],
        ]
    ),
    "Cqd": np.array([-0.059293, -0.036647, 0.004794, 0.005394]),
    "G": np.array([44.145, 0.0, 4.148757, 0.173483]),
    "H11": 0.247103,
    "H12": np.array([-0.015535, -0.281564, 0.402327]),
    "pe": np.array([0.505520, 0.909483]),
}


@pytest.mark.parametrize("key", sorted(CHECK_VALUES))
def test_spec_2_3_check_values(key):
    cf = ref.closed_form(Q_CHECK, QD_CHECK)
    np.testing.assert_allclose(cf[key], CHECK_VALUES[key], rtol=0, atol=1e-6)


def test_spec_2_3_check_values_C_times_qd():
    """The printed C q̇ also follows from the Christoffel *matrix*."""
    cf = ref.closed_form(Q_CHECK, QD_CHECK)
    np.testing.assert_allclose(cf["C"] @ QD_CHECK, CHECK_VALUES["Cqd"], rtol=0, atol=1e-6)


def test_output_shapes():
    cf = ref.closed_form(Q_CHECK, QD_CHECK)
    shapes = {"M": (4, 4), "C": (4, 4), "Cqd": (4,), "G": (4,), "pe": (2,),
              "Jc": (2, 4), "H12": (3,), "J_task": (3, 3), "JdotQd": (3,)}
    for key, shape in shapes.items():
        assert np.shape(cf[key]) == shape, key
    for key in ("H11", "energy"):
        assert isinstance(cf[key], float), key


# ---------------------------------------------------------------------------
# Internal consistency of the hand-typed formulas
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("pset", sorted(PARAM_SETS))
def test_C_matrix_times_qd_equals_vector_formula(pset):
    params = PARAM_SETS[pset]
    for q, qd in zip(*random_states(50, seed=1)):
        cf = ref.closed_form(q, qd, params)
        np.testing.assert_allclose(cf["C"] @ qd, cf["Cqd"], rtol=0, atol=1e-12)


def _M(q, params):
    return ref.closed_form(q, np.zeros(4), params)["M"]


@pytest.mark.parametrize("pset", sorted(PARAM_SETS))
def test_C_is_christoffel_of_M(pset):
    """C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k, dM by FD."""
    params = PARAM_SETS[pset]
    h = 1e-6
    for q, qd in zip(*random_states(20, seed=2)):
        dM = np.empty((4, 4, 4))  # dM[:, :, k] = dM/dq_k
        for kk in range(4):
            e = np.zeros(4)
            e[kk] = h
            dM[:, :, kk] = (_M(q + e, params) - _M(q - e, params)) / (2 * h)
        gamma = 0.5 * (dM + dM.transpose(0, 2, 1) - dM.transpose(2, 0, 1))
        # gamma[i, j, k] = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)
        C_fd = gamma @ qd
        C = ref.closed_form(q, qd, params)["C"]
        np.testing.assert_allclose(C, C_fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("pset", sorted(PARAM_SETS))
def test_kinetic_energy_equals_quadratic_form_of_M(pset):
    """T from body velocities (docs/method.md §2.3) equals qd^T M qd / 2."""
    params = PARAM_SETS[pset]
    for q, qd in zip(*random_states(50, seed=3)):
        cf = ref.closed_form(q, qd, params)
        assert cf["T"] == pytest.approx(0.5 * qd @ cf["M"] @ qd, rel=1e-13, abs=1e-13)
        assert cf["energy"] == pytest.approx(cf["T"] + cf["V_gravity"] + cf["V_spring"],
                                             rel=1e-14, abs=1e-14)


@pytest.mark.parametrize("pset", sorted(PARAM_SETS))
def test_G_is_gradient_of_gravity_potential(pset):
    params = PARAM_SETS[pset]
    k = ref._params(params)["k"]
    h = 1e-6
    for q, _ in zip(*random_states(20, seed=4)):
        grad = np.empty(4)
        grad_s = np.empty(4)
        for j in range(4):
            e = np.zeros(4)
            e[j] = h
            cp = ref.closed_form(q + e, np.zeros(4), params)
            cm = ref.closed_form(q - e, np.zeros(4), params)
            grad[j] = (cp["V_gravity"] - cm["V_gravity"]) / (2 * h)
            grad_s[j] = (cp["V_spring"] - cm["V_spring"]) / (2 * h)
        G = ref.closed_form(q, np.zeros(4), params)["G"]
        np.testing.assert_allclose(G, grad, rtol=0, atol=1e-7)
        np.testing.assert_allclose(grad_s, [k * q[0], 0, 0, 0], rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("pset", sorted(PARAM_SETS))
def test_Jc_is_jacobian_of_pe(pset):
    params = PARAM_SETS[pset]
    h = 1e-6
    for q, _ in zip(*random_states(20, seed=5)):
        J_fd = np.empty((2, 4))
        for j in range(4):
            e = np.zeros(4)
            e[j] = h
            J_fd[:, j] = (ref.closed_form(q + e, np.zeros(4), params)["pe"]
                          - ref.closed_form(q - e, np.zeros(4), params)["pe"]) / (2 * h)
        np.testing.assert_allclose(ref.closed_form(q, np.zeros(4), params)["Jc"], J_fd,
                                   rtol=0, atol=1e-9)


def _task(q, params):
    """Task coordinates [x_e, y_e, x_b] of docs/method.md §2.5, shape (3,)."""
    pe = ref.closed_form(q, np.zeros(4), params)["pe"]
    return np.array([pe[0], pe[1], q[1]])


@pytest.mark.parametrize("pset", sorted(PARAM_SETS))
def test_task_jacobian_and_JdotQd(pset):
    """J_task = d[x_e, y_e, x_b]/d[x, th1, th2] (at fixed y) and J̇ Θ̇ by FD."""
    params = PARAM_SETS[pset]
    p = ref._params(params)
    h = 1e-6
    for q, qd in zip(*random_states(20, seed=6)):
        cf = ref.closed_form(q, qd, params)
        J_fd = np.empty((3, 3))
        for j in range(3):
            e = np.zeros(4)
            e[j + 1] = h
            J_fd[:, j] = (_task(q + e, params) - _task(q - e, params)) / (2 * h)
        np.testing.assert_allclose(cf["J_task"], J_fd, rtol=0, atol=1e-9)
        # d/dt J along the motion q(t) = q + t qd, times Θ̇.
        Jp = ref.closed_form(q + h * qd, qd, params)["J_task"]
        Jm = ref.closed_form(q - h * qd, qd, params)["J_task"]
        np.testing.assert_allclose(cf["JdotQd"], ((Jp - Jm) / (2 * h)) @ qd[1:],
                                   rtol=0, atol=1e-8)
        assert np.linalg.det(cf["J_task"]) == pytest.approx(
            p["L1"] * p["L2"] * np.sin(q[3]), rel=1e-12, abs=1e-14)


def test_initial_end_effector_spec_2_5():
    """x_e0 = 0.25 m, y_e0 = y_st + L1 sin 60° + L2 sin 90° (docs/method.md §2.5).

    docs/method.md prints the formula's value (an earlier printing had 0.910938 m):
    -0.0220725 + 0.4330127 + 0.5 = 0.9109402 m (2.2e-6 m higher).  We test the
    formula's value.
    """
    q0 = ref.static_equilibrium()
    pe = ref.closed_form(q0, np.zeros(4))["pe"]
    np.testing.assert_allclose(pe, [0.25, 0.9109402], rtol=0, atol=1e-7)


# ---------------------------------------------------------------------------
# V-1, V-2
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("pset", sorted(PARAM_SETS))
def test_V1_mass_matrix_symmetric_positive_definite(pset):
    params = PARAM_SETS[pset]
    for q, _ in zip(*random_states(1000, seed=7)):
        M = _M(q, params)
        assert np.max(np.abs(M - M.T)) <= 1e-12
        assert np.linalg.eigvalsh(M).min() > 0.0


def _skew_defect(q, qd, params, C=None, h=1e-4):
    """||N + N^T|| with N = Ṁ - 2C.

    Ṁ by the fourth-order (5-point) central difference along qd; the 3-point
    one has a truncation error of ~1e-9 at |qd| ~ 3, too close to the
    1e-9 tolerance of V-2.
    """
    Mdot = (8.0 * (_M(q + h * qd, params) - _M(q - h * qd, params))
            - (_M(q + 2 * h * qd, params) - _M(q - 2 * h * qd, params))) / (12.0 * h)
    if C is None:
        C = ref.closed_form(q, qd, params)["C"]
    N = Mdot - 2.0 * C
    return np.linalg.norm(N + N.T)


@pytest.mark.parametrize("pset", sorted(PARAM_SETS))
def test_V2_Mdot_minus_2C_skew_symmetric(pset):
    params = PARAM_SETS[pset]
    for q, qd in zip(*random_states(100, seed=8)):
        assert _skew_defect(q, qd, params) <= 1e-9


def test_V2_check_discriminates():
    """The skewness check fails for a C with one Christoffel entry removed."""
    C_bad = ref.closed_form(Q_CHECK, QD_CHECK)["C"].copy()
    C_bad[3, 2] = 0.0
    assert _skew_defect(Q_CHECK, QD_CHECK, None, C=C_bad) > 1e-3


# ---------------------------------------------------------------------------
# Closed form vs Pinocchio (V-3 by independent means)
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("pset", sorted(PARAM_SETS))
def test_closed_form_matches_pinocchio(pset):
    pytest.importorskip("pinocchio")
    params = PARAM_SETS[pset]
    for q, qd in zip(*random_states(50, seed=9)):
        cf = ref.closed_form(q, qd, params)
        pt = ref.pinocchio_terms(q, qd, params)
        np.testing.assert_allclose(pt["M"], cf["M"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(pt["nle"], cf["Cqd"] + cf["G"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(pt["G"], cf["G"], rtol=0, atol=1e-12)


def test_pinocchio_at_check_values():
    pytest.importorskip("pinocchio")
    pt = ref.pinocchio_terms(Q_CHECK, QD_CHECK)
    np.testing.assert_allclose(pt["M"], CHECK_VALUES["M"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(pt["G"], CHECK_VALUES["G"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(pt["nle"] - pt["G"], CHECK_VALUES["Cqd"], rtol=0, atol=1e-6)


# ---------------------------------------------------------------------------
# §2.4 equilibrium and fast-mode numbers, V-6
# ---------------------------------------------------------------------------


def test_spec_2_4_numbers():
    p = ref.PARAMS_DEFAULT
    q0 = ref.static_equilibrium()
    assert q0[0] == pytest.approx(-0.0220725, abs=1e-9)
    np.testing.assert_allclose(q0[2:], np.deg2rad([60.0, 30.0]), rtol=0, atol=1e-15)
    cf = ref.closed_form(q0, np.zeros(4))
    H11, H12 = cf["H11"], cf["H12"]
    assert H11 == pytest.approx(0.244205, abs=1e-6)
    assert 1.0 / H11 == pytest.approx(4.0949, abs=1e-4)
    np.testing.assert_allclose(H12, [-0.0145376, -0.263789, 0.396704], rtol=0, atol=1e-6)
    assert H12 @ H12 == pytest.approx(0.22717, abs=1e-5)
    omega_f = np.sqrt(p["k"] * H11)
    assert omega_f == pytest.approx(22.10, abs=5e-3)
    assert omega_f / (2 * np.pi) == pytest.approx(3.52, abs=5e-3)
    omega_locked = np.sqrt(p["k"] / cf["M"][0, 0])
    assert omega_locked == pytest.approx(21.08, abs=5e-3)
    assert H11 * p["c"] / (2 * omega_f) == pytest.approx(0.552, abs=5e-4)
    assert p["c"] / cf["M"][0, 0] / (2 * omega_locked) == pytest.approx(0.527, abs=5e-4)


@pytest.mark.parametrize("angles", [(np.pi / 3, np.pi / 6), (0.3, -1.2), (2.5, 2.0)])
def test_V6_static_equilibrium(angles):
    """At y_st with tau = G2(q) and qd = 0, qdd = 0 (y_st independent of pose)."""
    p = ref._params(None)
    q0 = ref.static_equilibrium(p, *angles)
    tau = ref.closed_form(q0, np.zeros(4))["G"][1:]
    qdd = ref._qdd_undamped(q0, np.zeros(4), tau, p)
    assert np.max(np.abs(qdd)) <= 1e-12
    # and not at a different deflection
    q1 = q0 + np.array([1e-3, 0, 0, 0])
    assert np.max(np.abs(ref._qdd_undamped(q1, np.zeros(4), tau, p))) > 0.1


# ---------------------------------------------------------------------------
# V-10 linearized top frequency
# ---------------------------------------------------------------------------


def test_V10_default_top_frequency():
    w_top, w_f = ref.linearized_top_frequency(ref.PARAMS_DEFAULT)
    assert w_f == pytest.approx(22.10, abs=5e-3)
    assert w_top == pytest.approx(22.10 * (1 - 1.96e-3), abs=5e-3)


@pytest.mark.parametrize("k, expected", [(2e3, -1.96e-3), (2e4, -2.0e-4)])
def test_V10_ratio(k, expected):
    w_top, w_f = ref.linearized_top_frequency(dict(k=k))
    assert (w_top / w_f - 1.0) == pytest.approx(expected, rel=0.05)


def test_V10_slope():
    ks = np.array([2e3, 2e4, 2e5])
    dev = []
    for k in ks:
        w_top, w_f = ref.linearized_top_frequency(dict(k=k))
        dev.append(abs(w_top / w_f - 1.0))
    slope = np.polyfit(np.log(ks), np.log(dev), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.1)


def test_V10_tau_argument_is_used():
    """A non-equilibrium frozen torque must change the result (no silent ignore)."""
    q0 = ref.static_equilibrium()
    G2 = ref.closed_form(q0, np.zeros(4))["G"][1:]
    w_a, _ = ref.linearized_top_frequency(None, tau=G2)
    w_d, _ = ref.linearized_top_frequency(None)
    assert w_a == pytest.approx(w_d, rel=1e-12)
    # Off equilibrium the state drifts, but the Jacobian at q0 still changes
    # through the M^-1 (tau - ...) dependence on q.
    w_b, _ = ref.linearized_top_frequency(None, tau=G2 + np.array([0.0, 5.0, -3.0]))
    assert abs(w_b - w_d) > 1e-6
