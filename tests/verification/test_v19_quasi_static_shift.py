"""V-19: after contact the mean deflection moves by mu times the generalized contact force on y.

Model 1 (closed form, docs/method.md §2.4): y_eq = y_st - F_n n_y / k, y_st = -m_t g / k; the
wall (n = +x) gives no shift, the roof (n = +y) -F_d/k = -1.125 mm.  Model 2: the static balance
f_s(y) + G1(y, Theta) = Q_c1 = (dp_e/dy)^T f_c, f_c = (0, -F_n, 0), solved by Newton's method
at each sample of the last 2 s with the independent references of ``tests/model2_reference.py``
(suspension potential and Euler-Lagrange gravity, none of smic's generated terms).  The
mutations predict the deflection without the contact force on y (the roof, model 2) or with the
wall's force as if it acted on y: each misses the simulation by far more than the tolerance.

Cost: two model-1 runs (session fixtures) and one model-2 run with 21 Newton solves, ~2 s.
"""

from __future__ import annotations

import numpy as np
import pytest

import smic

Y_TOL_M1 = 2e-5  # m (0.02 mm, C2-4): measured 1e-13 m (roof), 2e-7 m (wall) over the last 1 s


def _model1_prediction(r, n_y_scale=1.0):
    """y_eq(t) = y_st - F_n(t) n_y / k from the parameters (``n_y_scale`` mutates n_y)."""
    P = r.config.plant
    m_t = P["m_b"] + P["m1"] + P["m2"]
    n_y = r.meta["normal"][1] * n_y_scale
    return -m_t * P["g"] / P["k"] - np.asarray(r["f.contact"]) * n_y / P["k"]


def _tail_mean_error(r, pred):
    tail = r.time >= r.time[-1] - 1.0
    return float(np.mean(np.asarray(r["q.y"])[tail] - pred[tail]))


@pytest.mark.parametrize("run, shift", [("wall_run", 0.0), ("roof_run", -1.125e-3)])
def test_v19_model1_shift(run, shift, request):
    r = request.getfixturevalue(run)
    F_d = float(np.linalg.norm(r.config.task.F_d))
    assert abs(np.mean(np.asarray(r["f.contact"])[-100:]) - F_d) < 0.02  # settled on F_d
    P = r.config.plant
    y_st = -(P["m_b"] + P["m1"] + P["m2"]) * P["g"] / P["k"]
    tail = r.time >= r.time[-1] - 1.0
    assert np.mean(np.asarray(r["q.y"])[tail]) - y_st == pytest.approx(shift, abs=Y_TOL_M1)
    assert abs(_tail_mean_error(r, _model1_prediction(r))) <= Y_TOL_M1


@pytest.mark.parametrize("run, n_y_scale", [("roof_run", 0.0), ("roof_run", -1.0),
                                             ("wall_run", None)])
def test_v19_model1_a_wrong_force_path_fails(run, n_y_scale, request):
    """The roof without its force on y (or with its sign flipped), the wall's force taken as
    vertical: the predicted shift is off by F_d/k or more."""
    r = request.getfixturevalue(run)
    if n_y_scale is None:  # the wall's normal force counted on y
        P = r.config.plant
        pred = _model1_prediction(r) - np.asarray(r["f.contact"]) / P["k"]
    else:
        pred = _model1_prediction(r, n_y_scale)
    assert abs(_tail_mean_error(r, pred)) > 50 * Y_TOL_M1


# ---------------------------------------------------------------------------------- model 2
R2 = pytest.importorskip("model2_reference")
Y_NAMES = ("z_b", "theta_b", "phi_b")
#: tolerance on the mean of y - y_qs over the last 2 s: measured (-1.8e-7 m, -2.7e-6 rad,
#: 2.0e-5 rad), the arm still sliding on the wall; the contact shift itself is 3.2e-4 rad in roll
Y_TOL_M2 = np.array([2e-6, 1e-5, 4e-5])


def _quasi_static_y(q, F_n, pv, L, S):
    """y solving f_s(y) + G1(y, Theta) = (dp_e/dy)^T (0, -F_n, 0) by Newton's method (3,)."""

    def residual(y):
        qq = np.concatenate([y, q[3:]])
        Je = np.asarray(L["J_e"](qq, pv))[:, :3]
        return (np.asarray(S["f_s"](y, pv)).ravel() + np.asarray(L["G"](qq, pv)).ravel()[:3]
                - Je.T @ np.array([0.0, -F_n, 0.0]))

    y = np.array(q[:3], dtype=float)
    for _ in range(20):
        r0 = residual(y)
        Jac = np.column_stack([(residual(y + h) - r0) / 1e-7 for h in np.eye(3) * 1e-7])
        dy = np.linalg.solve(Jac, -r0)
        y = y + dy
        if np.max(np.abs(dy)) < 1e-12:
            return y
    raise AssertionError(f"Newton did not converge at q = {q}, F_n = {F_n}")


@pytest.fixture(scope="module")
def model2_tail():
    pytest.importorskip("casadi")
    cfg = smic.scenario("model2-wall")
    r = smic.simulate(cfg, {"sim.record_every": 500})  # 0.1 s samples
    assert r.success, r.message
    pv = R2.param_vector({k: v for k, v in cfg.plant.items() if k in R2.PARAM_NAMES})
    L, S = R2.lagrangian(), R2.suspension()
    q = np.column_stack([r[f"q.{c}"] for c in R2.COORDINATES])
    F = np.asarray(r["f.contact"])
    tail = np.flatnonzero(r.time >= r.time[-1] - 2.0 - 1e-9)
    assert np.all(F[tail] > 0)
    y_sim = q[tail, :3]
    with_F = np.array([_quasi_static_y(q[k], F[k], pv, L, S) for k in tail])
    without = np.array([_quasi_static_y(q[k], 0.0, pv, L, S) for k in tail])
    return y_sim, with_F, without


def test_v19_model2_shift(model2_tail):
    y_sim, with_F, without = model2_tail
    shift = np.mean(with_F - without, axis=0)
    assert abs(shift[2]) > 5 * Y_TOL_M2[2]  # the contact moment rolls the base measurably
    err = np.abs(np.mean(y_sim - with_F, axis=0))
    assert np.all(err <= Y_TOL_M2), dict(zip(Y_NAMES, err))


def test_v19_model2_without_the_contact_force_fails(model2_tail):
    """The check can fail: the balance without the contact force on y misses the roll."""
    y_sim, _, without = model2_tail
    err = np.abs(np.mean(y_sim - without, axis=0))
    assert err[2] > 4 * Y_TOL_M2[2], dict(zip(Y_NAMES, err))
