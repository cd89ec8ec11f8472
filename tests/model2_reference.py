"""Independent references for Model 2 (docs/method.md §3.1–§3.5), written from its text alone.

Nothing here imports ``smic`` or ``smic_codegen``; the package under test is checked against

* :func:`lagrangian` -- the textbook Euler–Lagrange equations by automatic differentiation
  (CasADi SX): positions and rotations of every body typed from §3.1, body angular velocities
  from ``R^T dR/dt`` (no joint axes), ``T`` from the centre-of-mass velocities, ``V_g``, and
  ``d/dt dT/dq' - dT/dq + dV/dq``;
* :func:`suspension` -- the four-corner suspension of [A-2.5] (``V_s``, ``f_s``, ``K = d2V_s/dy2``,
  the Rayleigh damper);
* :func:`pinocchio_terms` -- Pinocchio's CRBA / RNEA on the unconstrained tree built from §3.1;
* hand-typed numpy formulas: the constraint rows ``A(q)`` and the velocity map ``S(q)`` of §3.3,
  ``S'(q, p) p``, the corner deflections and their rates.

Coordinates, docs/method.md §3.3 order (12)::

    q = [z_b, theta_b, phi_b, x_b, y_b, psi_b, theta_l, theta_r, theta1, theta2, theta3, theta4]

quasi-velocities (9) ``p = [z_b', theta_b', phi_b', theta_l', theta_r', theta1'..theta4']`` with
``q' = S(q) p``.  Units: m, rad, kg, s.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = [
    "PARAMS_DEFAULT", "COORDINATES", "CORNERS", "Q0", "param_vector", "random_params",
    "lagrangian", "suspension", "constraint_matrix", "velocity_map", "sdot_p",
    "corner_deflections", "corner_rates", "pinocchio_terms",
]

#: docs/method.md §3.2 values (the paper's rounded inertias), assumptions [A-2.2], [A-2.3], [A-2.5].
#: Keys are the symbols of docs/method.md; SI units.
PARAMS_DEFAULT = dict(
    m_b=20.0, a=1.0, b=0.5, I_bx=1.67, I_by=6.67, I_bz=8.3,
    m1=5.0, m2=5.0, m3=3.0, m4=2.0,
    L1=2.0, L2=2.0, L3=1.5, L4=1.0,
    I_L1=1.67, I_L2=1.67, I_L3=0.56, I_L4=0.17, I_ax=0.01,
    r_w=0.2, b_w=0.5, I_w=0.04, h_s=0.4,
    K1=1000.0, K2=1000.0, s_K=10.0, c_d=100.0, g=9.81,
)
PARAM_NAMES = tuple(PARAMS_DEFAULT)

#: Parameters of the rigid-body dynamics (masses, lengths, inertias, g); the rest is suspension.
DYNAMIC_PARAMS = ("m_b", "a", "b", "I_bx", "I_by", "I_bz", "m1", "m2", "m3", "m4", "L1", "L2",
                  "L3", "L4", "I_L1", "I_L2", "I_L3", "I_L4", "I_ax", "r_w", "b_w", "I_w", "h_s",
                  "g")

COORDINATES = ("z_b", "theta_b", "phi_b", "x_b", "y_b", "psi_b", "theta_l", "theta_r",
               "theta1", "theta2", "theta3", "theta4")

#: (s_x, s_y) of the corners FL, FR, RL, RR (front = +x, left = +y), docs/method.md [A-2.5]
CORNERS = ((1, 1), (1, -1), (-1, 1), (-1, -1))

#: Initial pose of §3.5 with no deflection (the §3.3 check-value configuration)
Q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
               math.pi / 3, math.pi / 9, math.pi / 9, -2 * math.pi / 9])


def _params(params):
    p = dict(PARAMS_DEFAULT)
    if params:
        unknown = set(params) - set(PARAMS_DEFAULT)
        if unknown:
            raise KeyError(f"unknown Model 2 parameter(s): {sorted(unknown)}")
        p.update(params)
    return {k: float(v) for k, v in p.items()}


def param_vector(params=None) -> np.ndarray:
    """Parameters in :data:`PARAM_NAMES` order (this module's own order), shape (28,)."""
    p = _params(params)
    return np.array([p[k] for k in PARAM_NAMES])


def random_params(rng, lo=0.7, hi=1.3) -> dict:
    """Masses, lengths, inertias and g scaled by independent factors in [lo, hi]."""
    return {k: PARAMS_DEFAULT[k] * rng.uniform(lo, hi) for k in DYNAMIC_PARAMS}


# --------------------------------------------------------------------------------------------
# Kinematics of §3.1 and the Euler–Lagrange equations (CasADi)
# --------------------------------------------------------------------------------------------

def _rx(ca, t):
    c, s = ca.cos(t), ca.sin(t)
    return ca.blockcat([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(ca, t):
    c, s = ca.cos(t), ca.sin(t)
    return ca.blockcat([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(ca, t):
    c, s = ca.cos(t), ca.sin(t)
    return ca.blockcat([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _bodies(ca, q, P):
    """Every body of §3.1: (name, mass, R (world), COM position (world), inertia about the COM
    in the body frame).  The wheels are massless with spin inertia I_w about their axle [A-2.2]."""
    z, th, ph, x, y, psi, thl, thr, t1, t2, t3, t4 = (q[i] for i in range(12))
    ex = ca.vertcat(1, 0, 0)
    RA = _rz(ca, psi)
    OA = ca.vertcat(x, y, 0)
    OB = OA + ca.mtimes(RA, ca.vertcat(P["a"], 0, P["h_s"] + z))
    RB = ca.mtimes(ca.mtimes(RA, _ry(ca, th)), _rx(ca, ph))
    R1 = ca.mtimes(RB, _rz(ca, t1))
    R2 = ca.mtimes(R1, _ry(ca, -t2))
    R3 = ca.mtimes(R2, _ry(ca, -t3))
    R4 = ca.mtimes(R3, _ry(ca, -t4))
    ps = OB + ca.mtimes(R1, ca.vertcat(0, 0, P["L1"]))
    p2 = ps + P["L2"] * ca.mtimes(R2, ex)
    p3 = p2 + P["L3"] * ca.mtimes(R3, ex)
    pe = p3 + P["L4"] * ca.mtimes(R4, ex)

    def dg(a, b, c):
        return ca.diag(ca.vertcat(a, b, c))

    Iax = P["I_ax"]
    bodies = [
        ("wheel_l", 0, ca.mtimes(RA, _ry(ca, thl)),
         OA + ca.mtimes(RA, ca.vertcat(0, P["b_w"], P["r_w"])), dg(0, P["I_w"], 0)),
        ("wheel_r", 0, ca.mtimes(RA, _ry(ca, thr)),
         OA + ca.mtimes(RA, ca.vertcat(0, -P["b_w"], P["r_w"])), dg(0, P["I_w"], 0)),
        ("plate", P["m_b"], RB, OB, dg(P["I_bx"], P["I_by"], P["I_bz"])),
        ("link1", P["m1"], R1, OB + ca.mtimes(R1, ca.vertcat(0, 0, P["L1"] / 2)),
         dg(P["I_L1"], P["I_L1"], Iax)),
        ("link2", P["m2"], R2, ps + P["L2"] / 2 * ca.mtimes(R2, ex), dg(Iax, P["I_L2"], P["I_L2"])),
        ("link3", P["m3"], R3, p2 + P["L3"] / 2 * ca.mtimes(R3, ex), dg(Iax, P["I_L3"], P["I_L3"])),
        ("link4", P["m4"], R4, p3 + P["L4"] / 2 * ca.mtimes(R4, ex), dg(Iax, P["I_L4"], P["I_L4"])),
    ]
    return bodies, pe


@functools.lru_cache(maxsize=1)
def lagrangian():
    """CasADi functions of the textbook Lagrangian of the unconstrained 12-coordinate tree.

    Returns
    -------
    dict of casadi.Function, every one taking the parameter vector ``p`` (28,) of
    :func:`param_vector` last:

    ``"EL"(q, qd, qdd, p)``
        ``d/dt dT/dq' - dT/dq + dV_g/dq`` (12,) [N or N·m], i.e. ``M q'' + h + G``.
    ``"M"(q, p)``
        ``d2T/dq'2`` (12, 12).
    ``"G"(q, p)``
        ``dV_g/dq`` (12,).
    ``"T"(q, qd, p)``, ``"V_g"(q, p)``
        kinetic energy from the body velocities and the gravity potential [J].
    ``"p_e"(q, p)``, ``"J_e"(q, p)``
        end-effector position (3,) [m] and its Jacobian d p_e / d q (3, 12).
    """
    import casadi as ca

    q = ca.SX.sym("q", 12)
    qd = ca.SX.sym("qd", 12)
    qdd = ca.SX.sym("qdd", 12)
    pv = ca.SX.sym("p", len(PARAM_NAMES))
    P = {k: pv[i] for i, k in enumerate(PARAM_NAMES)}
    bodies, pe = _bodies(ca, q, P)
    T, V = 0, 0
    for _, m, R, c, I in bodies:
        vc = ca.jtimes(c, q, qd)
        Rd = ca.reshape(ca.jtimes(ca.reshape(R, 9, 1), q, qd), 3, 3)
        W = ca.mtimes(R.T, Rd)  # skew(omega) in the body frame
        wb = ca.vertcat(W[2, 1], W[0, 2], W[1, 0])
        T = T + 0.5 * m * ca.dot(vc, vc) + 0.5 * ca.dot(wb, ca.mtimes(I, wb))
        V = V + m * P["g"] * c[2]
    dTdqd = ca.gradient(T, qd)
    el = (ca.jtimes(dTdqd, q, qd) + ca.jtimes(dTdqd, qd, qdd) - ca.gradient(T, q)
          + ca.gradient(V, q))
    return {
        "EL": ca.Function("EL", [q, qd, qdd, pv], [el]),
        "M": ca.Function("M", [q, pv], [ca.hessian(T, qd)[0]]),
        "G": ca.Function("G", [q, pv], [ca.gradient(V, q)]),
        "T": ca.Function("T", [q, qd, pv], [T]),
        "V_g": ca.Function("V_g", [q, pv], [V]),
        "p_e": ca.Function("p_e", [q, pv], [pe]),
        "J_e": ca.Function("J_e", [q, pv], [ca.jacobian(pe, q)]),
    }


@functools.lru_cache(maxsize=1)
def suspension():
    """CasADi functions of the four-corner suspension [A-2.5], on y = [z_b, theta_b, phi_b].

    Returns
    -------
    dict of casadi.Function (``p`` of :func:`param_vector` last):
    ``"V_s"(y, p)`` [J]; ``"f_s"(y, p)`` = dV_s/dy (3,); ``"K"(y, p)`` = d2V_s/dy2 (3, 3);
    ``"damper"(y, yd, p)`` = dD/dy' (3,) with D = c_d/2 sum delta_i'^2.
    """
    import casadi as ca

    y = ca.SX.sym("y", 3)
    yd = ca.SX.sym("yd", 3)
    pv = ca.SX.sym("p", len(PARAM_NAMES))
    P = {k: pv[i] for i, k in enumerate(PARAM_NAMES)}
    z, th, ph = y[0], y[1], y[2]
    V, D = 0, 0
    for sx, sy in CORNERS:
        delta = z - sx * P["a"] * ca.sin(th) + sy * P["b"] * ca.sin(ph) * ca.cos(th)
        c = -delta
        V = V + P["s_K"] * (0.5 * P["K2"] * c**2 + P["K1"] * c**3 / 3)
        D = D + 0.5 * P["c_d"] * ca.jtimes(delta, y, yd) ** 2
    return {
        "V_s": ca.Function("V_s", [y, pv], [V]),
        "f_s": ca.Function("f_s", [y, pv], [ca.gradient(V, y)]),
        "K": ca.Function("K", [y, pv], [ca.hessian(V, y)[0]]),
        "damper": ca.Function("damper", [y, yd, pv], [ca.gradient(D, yd)]),
    }


# --------------------------------------------------------------------------------------------
# Hand-typed formulas of §3.3 and
# --------------------------------------------------------------------------------------------

def constraint_matrix(q, params=None) -> np.ndarray:
    """The three nonholonomic constraint rows A(q) of §3.3, shape (3, 12)."""
    P = _params(params)
    psi = q[5]
    A = np.zeros((3, 12))
    A[0, 3], A[0, 4] = -np.sin(psi), np.cos(psi)
    A[1, 3], A[1, 4], A[1, 5], A[1, 7] = np.cos(psi), np.sin(psi), P["b_w"], -P["r_w"]
    A[2, 3], A[2, 4], A[2, 5], A[2, 6] = np.cos(psi), np.sin(psi), -P["b_w"], -P["r_w"]
    return A


def velocity_map(q, params=None) -> np.ndarray:
    """S(q) of §3.3 (q' = S p), shape (12, 9)."""
    P = _params(params)
    r, bw, psi = P["r_w"], P["b_w"], q[5]
    S = np.zeros((12, 9))
    S[0, 0] = S[1, 1] = S[2, 2] = 1.0
    S[3, 3] = S[3, 4] = r / 2 * np.cos(psi)
    S[4, 3] = S[4, 4] = r / 2 * np.sin(psi)
    S[5, 3], S[5, 4] = -r / (2 * bw), r / (2 * bw)
    S[6, 3] = S[7, 4] = 1.0
    for i in range(4):
        S[8 + i, 5 + i] = 1.0
    return S


def sdot_p(q, p, params=None) -> np.ndarray:
    """``S'(q, p) p`` along ``q' = S p`` (only psi enters S), shape (12,) [m/s^2, rad/s^2]."""
    P = _params(params)
    r, bw, psi = P["r_w"], P["b_w"], q[5]
    psid = r / (2 * bw) * (p[4] - p[3])
    out = np.zeros(12)
    out[3] = -r / 2 * np.sin(psi) * psid * (p[3] + p[4])
    out[4] = r / 2 * np.cos(psi) * psid * (p[3] + p[4])
    return out


def corner_deflections(y, params=None) -> np.ndarray:
    """delta_i (up positive) of FL, FR, RL, RR, shape (4,) [m]; y = [z_b, theta_b, phi_b]."""
    P = _params(params)
    z, th, ph = y[0], y[1], y[2]
    return np.array([z - sx * P["a"] * np.sin(th) + sy * P["b"] * np.sin(ph) * np.cos(th)
                     for sx, sy in CORNERS])


def corner_rates(y, yd, params=None) -> np.ndarray:
    """delta_i' from the time derivative of the corner-deflection formula, shape (..., 4) [m/s].

    ``y``, ``yd`` may be (3,) or (n, 3) arrays.
    """
    P = _params(params)
    y, yd = np.asarray(y, float), np.asarray(yd, float)
    th, ph = y[..., 1], y[..., 2]
    zd, thd, phd = yd[..., 0], yd[..., 1], yd[..., 2]
    return np.stack([zd - sx * P["a"] * np.cos(th) * thd
                     + sy * P["b"] * (np.cos(ph) * np.cos(th) * phd - np.sin(ph) * np.sin(th) * thd)
                     for sx, sy in CORNERS], axis=-1)


# --------------------------------------------------------------------------------------------
# Pinocchio
# --------------------------------------------------------------------------------------------

#: Pinocchio's coordinate order is the order the joints are added:
#: [x_b, y_b, psi_b, theta_l, theta_r, z_b, theta_b, phi_b, theta1..theta4];
#: _PIN_TO_SPEC[i] is the docs/method.md §3.3 index of Pinocchio coordinate i.
_PIN_TO_SPEC = np.array([3, 4, 5, 6, 7, 0, 1, 2, 8, 9, 10, 11])


@functools.lru_cache(maxsize=64)
def _pinocchio_model(param_items):
    """Pinocchio model of the unconstrained tree of §3.1 (cached per parameter set)."""
    import pinocchio as pin

    P = dict(param_items)
    model = pin.Model()
    model.gravity.linear = np.array([0.0, 0.0, -P["g"]])
    I3 = np.eye(3)
    eye = pin.SE3.Identity()

    def at(x, y, z):
        return pin.SE3(I3, np.array([x, y, z], dtype=float))

    def inertia(m, com, d):
        return pin.Inertia(m, np.asarray(com, float), np.diag(d))

    # planar base: the axle frame A at the rear-axle midpoint on the ground
    jx = model.addJoint(0, pin.JointModelPX(), eye, "x_b")
    jy = model.addJoint(jx, pin.JointModelPY(), eye, "y_b")
    jpsi = model.addJoint(jy, pin.JointModelRZ(), eye, "psi_b")
    # rear wheels on their axles (A-frame y) at +-b_w, axle height r_w; massless, spin inertia I_w
    jl = model.addJoint(jpsi, pin.JointModelRY(), at(0, P["b_w"], P["r_w"]), "theta_l")
    model.appendBodyToJoint(jl, inertia(0.0, [0, 0, 0], [0, P["I_w"], 0]), eye)
    jr = model.addJoint(jpsi, pin.JointModelRY(), at(0, -P["b_w"], P["r_w"]), "theta_r")
    model.appendBodyToJoint(jr, inertia(0.0, [0, 0, 0], [0, P["I_w"], 0]), eye)
    # plate: heave, pitch, roll at (a, 0, h_s) in A (R_B = R_z(psi) R_y(theta_b) R_x(phi_b))
    jz = model.addJoint(jpsi, pin.JointModelPZ(), at(P["a"], 0, P["h_s"]), "z_b")
    jth = model.addJoint(jz, pin.JointModelRY(), eye, "theta_b")
    jph = model.addJoint(jth, pin.JointModelRX(), eye, "phi_b")
    model.appendBodyToJoint(
        jph, inertia(P["m_b"], [0, 0, 0], [P["I_bx"], P["I_by"], P["I_bz"]]), eye)
    # arm: yaw turntable at the plate centre, then three pitch joints about -y (theta > 0 raises)
    Iax = P["I_ax"]
    j1 = model.addJoint(jph, pin.JointModelRZ(), eye, "theta1")
    model.appendBodyToJoint(
        j1, inertia(P["m1"], [0, 0, P["L1"] / 2], [P["I_L1"], P["I_L1"], Iax]), eye)
    minus_y = np.array([0.0, -1.0, 0.0])
    j2 = model.addJoint(j1, pin.JointModelRevoluteUnaligned(minus_y), at(0, 0, P["L1"]), "theta2")
    model.appendBodyToJoint(
        j2, inertia(P["m2"], [P["L2"] / 2, 0, 0], [Iax, P["I_L2"], P["I_L2"]]), eye)
    j3 = model.addJoint(j2, pin.JointModelRevoluteUnaligned(minus_y), at(P["L2"], 0, 0), "theta3")
    model.appendBodyToJoint(
        j3, inertia(P["m3"], [P["L3"] / 2, 0, 0], [Iax, P["I_L3"], P["I_L3"]]), eye)
    j4 = model.addJoint(j3, pin.JointModelRevoluteUnaligned(minus_y), at(P["L3"], 0, 0), "theta4")
    model.appendBodyToJoint(
        j4, inertia(P["m4"], [P["L4"] / 2, 0, 0], [Iax, P["I_L4"], P["I_L4"]]), eye)
    model.addFrame(pin.Frame("tool", j4, at(P["L4"], 0, 0), pin.FrameType.OP_FRAME))
    if model.nq != 12 or model.nv != 12:
        raise RuntimeError(f"Pinocchio model has nq = {model.nq}, nv = {model.nv}; expected 12")
    return model


def pinocchio_terms(q, qd, params=None):
    """Model 2's unconstrained dynamics terms from Pinocchio, in the coordinate order of docs/method.md §3.3.

    Parameters
    ----------
    q, qd : array_like (12,)
        Coordinates and (unconstrained) velocities in the order of :data:`COORDINATES`.
    params : dict, optional
        Overrides of :data:`PARAMS_DEFAULT`.

    Returns
    -------
    dict
        ``"M"`` (12, 12) from ``crba`` (symmetrised), ``"nle"`` (12,) = C q' + G from
        ``nonLinearEffects``, ``"G"`` (12,) from ``computeGeneralizedGravity``, ``"p_e"`` (3,)
        the tool point by forward kinematics.
    """
    import pinocchio as pin

    P = _params(params)
    model = _pinocchio_model(tuple(sorted(P.items())))
    data = model.createData()
    idx = _PIN_TO_SPEC
    qp = np.asarray(q, float)[idx]
    vp = np.asarray(qd, float)[idx]
    Mp = np.array(pin.crba(model, data, qp), copy=True)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    nle = np.array(pin.nonLinearEffects(model, data, qp, vp), copy=True)
    G = np.array(pin.computeGeneralizedGravity(model, data, qp), copy=True)
    pin.framesForwardKinematics(model, data, qp)
    pe = np.array(data.oMf[model.getFrameId("tool")].translation, copy=True)
    inv = np.argsort(idx)  # docs/method.md §3.3 index -> Pinocchio index
    return {"M": Mp[np.ix_(inv, inv)], "nle": nle[inv], "G": G[inv], "p_e": pe}
