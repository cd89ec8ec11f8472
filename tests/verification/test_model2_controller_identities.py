"""Model-2 controller identities: the V-12 analogue for the 5-D task, (24) and the quasi-velocities.

Along simulated ``model2-wall`` runs (3.5 s, through first touch at about 2.75 s), every relation
that defines the controller states is re-evaluated in NumPy (``model2_law.py``) from the
recorded channels and the generated model terms, never by calling the law:

* the task error is ``wrap(x_t(q) - x_d)`` on the angle rows, and a heading reference shifted by
  2 pi gives the same run;
* (14) ``s = e' + F1 e + F2 Z_c`` with ``e' = J(q) nu - x_d'`` (no y', [D-6]);
* (15) ``Z_c' = A Z_c + K1 e + K2 e' + K3 e_f`` with (18) typed here, and ``I_s' = s``;
* on the rigid plant (the controller's own slow model, so the plant realises the command):
  the commanded acceleration ``nu' = -J# (L_s + J' nu) - (I - J+ J) K_N nu`` of (22)–(24) and
  [D-3], and the sliding dynamics it produces, ``s' = -k sat(s/phi) - beta I_s + k_m (J J^T +
  k_m I)^-1 (L_s + J' nu)`` — (19) exactly when k_m = 0, its O(k_m / sigma_min^2) departure
  under the damped inverse otherwise;
* (I-imp) of §1.6, M_m e'' + B_m e' + K_m e + K_f e_f = M_m (s' - F2 A F2^-1 s): all five rows
  on the rigid plant, the two angle rows (independent of y) on the flexible one.

Each check has a mutation that fails it: no angle wrapping, -F2 in (14), e' from de/dt (with
y'), the paper's misprint K1 e' for K2 e' (E-2), the contact term K3 dropped, J+ for J#, J' nu
with the wrong sign, no null-space term, k_s or beta off by 20 %, no F2 A F2^-1 s term.

Cost: four 3.5 s runs at the default step, each sample recorded (~1 s), and a few hundred
evaluations of the model terms (~1 s).
"""

from __future__ import annotations

import numpy as np
import pytest

import smic
from model2_law import Gains, central, law_at, recorded, second, smooth_samples, wrap

SCENARIO = "model2-wall"
RUN = {"sim.t_final": 3.5, "sim.record_every": 1}
STRIDE = 50  # check every 50th sample (10 ms): about 340 samples per run

#: relative tolerances (max residual / max of the checked quantity); measured values in brackets
S_TOL = 1e-6  # (14): [4.9e-8] x_d' by central differences, O(h^2)
ZC_TOL = 2e-5  # (15): [4.4e-6] Z_c' by central differences through contact
ACC_TOL = 1e-5  # (22)-(24): [7.6e-7, 2.8e-7] nu' by central differences of the recorded nu
SDOT_TOL = 1e-5  # (19): [4.3e-7, 9.1e-7] s' by central differences
IMP_TOL = 1e-4  # (I-imp): [6.7e-6, 1.0e-6 rigid; 1.0e-5 flexible] e'' by second differences


def _run(overrides=None):
    cfg = smic.scenario(SCENARIO)
    r = smic.simulate(cfg, {**RUN, **(overrides or {})})
    assert r.success, r.message
    return r


@pytest.fixture(scope="module")
def model():
    return smic.get_model(smic.scenario(SCENARIO).model)


@pytest.fixture(scope="module")
def flexible_run():
    return _run()


@pytest.fixture(scope="module", params=[None, 1e-2], ids=["k_m-default", "k_m-1e-2"])
def rigid_run(request):
    """The rigid plant: y = u_r, the controller's slow model is the plant (compensation on).

    k_m = 1e-2 (a hundred times the default) drives s well off the surface through the damped
    inverse, so (19)'s departure term and J# against J+ are exercised at O(1)."""
    ov = {"sim.plant": "rigid"}
    if request.param is not None:
        ov["controller.k_m"] = request.param
    return _run(ov)


def _rel(residual, scale):
    return float(np.max(np.abs(residual)) / np.max(np.abs(scale)))


def _law(model, r, rec, samples, gains=None):
    g = gains or Gains.of(r.config.controller)
    p = model.parameter_vector(r.config.plant)
    return [law_at(model, p, r.config.plant, rec, k, g) for k in samples]


# ------------------------------------------------------------------------------ task error
def test_task_error_is_the_wrapped_task_minus_reference(model, flexible_run):
    r = flexible_run
    rec = recorded(r, model)
    ang = np.array(model.task_angles)
    assert ang.any() and not ang.all()
    k = np.arange(0, rec.t.size, STRIDE)
    raw = np.array([model.task(rec.q[i], r.config.plant) for i in k]) - rec.xd[k]
    raw[:, ang] = wrap(raw[:, ang])
    assert np.max(np.abs(raw - rec.e[k])) <= 1e-12


def test_heading_reference_shifted_by_two_pi_gives_the_same_run(model, flexible_run):
    """The wrapped angle rows: x_d + 2 pi on the heading row is the same task.  Without the
    wrap the error would be -2 pi (the mutation below) and the arm would spin a full turn."""
    r0 = flexible_run
    cfg = r0.config
    row = next(i for i, a in enumerate(model.task_angles) if a)
    x0 = r0.meta["initial_task"][row]
    moves = [[t0, target + 2 * np.pi, T] for t0, target, T in cfg.task.reference[row].moves]
    r1 = _run({f"task.reference.{row}.start": x0 + 2 * np.pi,
               f"task.reference.{row}.moves": moves})
    rec0, rec1 = recorded(r0, model), recorded(r1, model)
    assert np.max(np.abs(rec1.xd[:, row] - rec0.xd[:, row] - 2 * np.pi)) <= 1e-12
    assert np.max(np.abs(rec1.e - rec0.e)) <= 1e-9
    assert np.max(np.abs(rec1.q - rec0.q)) <= 1e-9
    k = np.arange(0, rec1.t.size, STRIDE)
    unwrapped = np.array([model.task(rec1.q[i], cfg.plant)[row] for i in k]) - rec1.xd[k, row]
    assert np.min(np.abs(unwrapped - rec1.e[k, row])) > 6.0  # mutation: no wrap, off by 2 pi


# --------------------------------------------------------------------- (14), (15), I_s' = s
def _sliding_residual(model, r, rec, samples, F2_sign=1.0, ed_from_de_dt=False):
    g = Gains.of(r.config.controller)
    res = []
    for k, law in zip(samples, _law(model, r, rec, samples)):
        ed = central(rec.e, np.array([k]), rec.h)[0] if ed_from_de_dt else law.ed
        res.append(ed + g.F1 @ rec.e[k] + F2_sign * g.F2 @ rec.zc[k] - rec.s[k])
    return np.array(res)


def test_sliding_variable_is_14(model, flexible_run):
    r = flexible_run
    rec = recorded(r, model)
    k = smooth_samples(rec, r.config, STRIDE)
    assert np.max(np.abs(rec.s)) > 0.1  # the flexible base keeps s off the surface
    assert _rel(_sliding_residual(model, r, rec, k), rec.s) <= S_TOL
    # mutations: -F2; e' as de/dt, which includes y' on the end-effector rows [D-6]
    assert _rel(_sliding_residual(model, r, rec, k, F2_sign=-1.0), rec.s) > 100 * S_TOL
    assert _rel(_sliding_residual(model, r, rec, k, ed_from_de_dt=True), rec.s) > 100 * S_TOL


def _compensator_residual(model, r, rec, samples, K2_as_K1=False, drop_K3=False):
    g = Gains.of(r.config.controller)
    K1, K2, K3 = g.compensator
    K2 = K1 if K2_as_K1 else K2  # the paper's (15) prints K1 e' (E-2)
    K3 = 0 * K3 if drop_K3 else K3
    zc_dot = central(rec.zc, samples, rec.h)
    rhs = np.array([g.A @ rec.zc[k] + K1 @ rec.e[k] + K2 @ law.ed + K3 @ (rec.F[k] - rec.F_d)
                    for k, law in zip(samples, _law(model, r, rec, samples))])
    return zc_dot - rhs, zc_dot


def test_compensator_integrates_15(model, flexible_run):
    r = flexible_run
    rec = recorded(r, model)
    k = smooth_samples(rec, r.config, STRIDE)
    assert np.count_nonzero(np.any(rec.F[k] != 0, axis=1)) > 10  # through contact: e_f != -F_d
    res, zc_dot = _compensator_residual(model, r, rec, k)
    assert _rel(res, zc_dot) <= ZC_TOL
    assert _rel(_compensator_residual(model, r, rec, k, K2_as_K1=True)[0], zc_dot) > 100 * ZC_TOL
    # the contact term K3 e_f is small (K_f = 0.01 on one row): it must still be resolved
    assert _rel(_compensator_residual(model, r, rec, k, drop_K3=True)[0], zc_dot) > 10 * ZC_TOL


def test_sliding_integral_integrates_s(model, flexible_run):
    rec = recorded(flexible_run, model)
    # trapezoid of s at the full step against the integrated I_s (RK4 inside the core)
    Is = np.concatenate([np.zeros((1, rec.s.shape[1])),
                         np.cumsum(0.5 * (rec.s[1:] + rec.s[:-1]) * rec.h, axis=0)])
    scale = np.max(np.abs(rec.Is))
    assert scale > 1e-3
    assert np.max(np.abs(Is - rec.Is)) <= 1e-5 * scale
    assert np.max(np.abs(-Is - rec.Is)) > 0.5 * scale  # mutation: I_s' = -s


# ------------------------------------------- rigid plant: commanded acceleration and (19)
def _acceleration_residual(model, r, rec, samples, gains=None, mutation=None):
    g = gains or Gains.of(r.config.controller)
    nud = central(rec.nu, samples, rec.h)
    pred = []
    for k, law in zip(samples, _law(model, r, rec, samples, g)):
        J = law.J
        if mutation == "pinv":  # J+ for J# in (22): the damping of (24) left out
            acc = -np.linalg.pinv(J) @ (law.L_s + law.jd) + law.null_acc
        elif mutation == "jd_sign":
            acc = -J.T @ np.linalg.solve(J @ J.T + g.k_m * np.eye(J.shape[0]),
                                         law.L_s - law.jd) + law.null_acc
        elif mutation == "no_null":
            acc = law.range_acc
        else:
            acc = law.range_acc + law.null_acc
        pred.append(acc)
    return nud - np.array(pred), nud


def test_commanded_acceleration_22_24(model, rigid_run):
    r = rigid_run
    rec = recorded(r, model)
    k = smooth_samples(rec, r.config, STRIDE)
    res, nud = _acceleration_residual(model, r, rec, k)
    assert _rel(res, nud) <= ACC_TOL
    # J+ for J# fails even at the default k_m = 1e-4: sigma_min(J) is about 0.03 here (rad and
    # m rows mixed), so k_m / sigma_min^2 is about 0.1
    for mutation in ("pinv", "jd_sign", "no_null"):
        assert _rel(_acceleration_residual(model, r, rec, k, mutation=mutation)[0], nud) \
            > 1000 * ACC_TOL, mutation


def _sdot_residual(model, r, rec, samples, gains):
    sdot = central(rec.s, samples, rec.h)
    pred = []
    for law in _law(model, r, rec, samples, gains):
        m = law.J.shape[0]
        departure = gains.k_m * np.linalg.solve(law.J @ law.J.T + gains.k_m * np.eye(m),
                                                law.L_s + law.jd)
        pred.append(-law.F_s + departure)
    return sdot - np.array(pred), sdot


def test_sliding_dynamics_19(model, rigid_run):
    """s' = -k sat(s/phi) - beta I_s up to the damped inverse's departure k_m (J J^T + k_m I)^-1
    (L_s + J' nu); a k_s or beta 20 % off (the run's gains perturbed in the check) fails."""
    r = rigid_run
    rec = recorded(r, model)
    k = smooth_samples(rec, r.config, STRIDE)
    g = Gains.of(r.config.controller)
    res, sdot = _sdot_residual(model, r, rec, k, g)
    assert np.max(np.abs(rec.s)) > 1e-4  # the damped inverse pushes s off the surface
    assert _rel(res, sdot) <= SDOT_TOL
    for field in ("k_s", "beta"):
        bad = Gains.of(r.config.controller)
        setattr(bad, field, 1.2 * getattr(bad, field))
        assert _rel(_sdot_residual(model, r, rec, k, bad)[0], sdot) > 100 * SDOT_TOL, field
    # (19) without the departure term fails at both k_m: with sigma_min(J) about 0.03 the damped
    # inverse, not the sliding law, dominates s' on this task
    undamped = Gains.of(r.config.controller)
    undamped.k_m = 0.0
    assert _rel(_sdot_residual(model, r, rec, k, undamped)[0], sdot) > 0.5


# --------------------------------------------------------------------------- (I-imp), V-12
def _impedance_residual(r, rec, samples, rows, drop_F2AF2i=False):
    g = Gains.of(r.config.controller)
    ed = central(rec.e, samples, rec.h)  # de/dt: equals J nu - x_d' on the rows used
    edd = second(rec.e, samples, rec.h)
    ef = rec.F[samples] - rec.F_d
    lhs = edd @ g.M_m.T + ed @ g.B_m.T + rec.e[samples] @ g.K_m.T + ef @ g.K_f.T
    W = 0 * g.A if drop_F2AF2i else g.F2 @ g.A @ np.linalg.inv(g.F2)
    rhs = (central(rec.s, samples, rec.h) - rec.s[samples] @ W.T) @ g.M_m.T
    return lhs[:, rows], rhs[:, rows]


def _check_impedance(r, rec, rows):
    k = smooth_samples(rec, r.config, STRIDE)
    lhs, rhs = _impedance_residual(r, rec, k, rows)
    scale = np.max(np.abs(lhs))
    assert scale > 1e-3  # exercised off the surface, not 0 = 0
    assert np.max(np.abs(lhs - rhs)) <= IMP_TOL * scale
    lhs, rhs = _impedance_residual(r, rec, k, rows, drop_F2AF2i=True)
    assert np.max(np.abs(lhs - rhs)) > 10 * IMP_TOL * scale


def test_impedance_identity_rigid_plant_all_rows(model, rigid_run):
    """V-12 for model 2 on every task row (y = u_r, so de/dt = J nu - x_d')."""
    _check_impedance(rigid_run, recorded(rigid_run, model), list(range(model.m)))


def test_impedance_identity_flexible_plant_angle_rows(model, flexible_run):
    """V-12 for model 2 on the flexible plant: the angle rows, whose task value does not depend
    on y (e' never includes y', [D-6], so the end-effector rows' de/dt is not e')."""
    rows = [i for i, a in enumerate(model.task_angles) if a]
    _check_impedance(flexible_run, recorded(flexible_run, model), rows)
