"""Independent reference implementations of Model 1 (docs/method.md §2.1–2.5).

Model 1 is a 2-link planar arm whose joint 1 sits on a platform (point mass
``m_b``) that rides on a vehicle (mass ``m_v``).  The vehicle moves in x only;
the platform moves with it in x and is attached to it vertically by a spring
``k`` and a damper ``c``.  Gravity acts along -y.

This module exists so that the test suite can check the generated (CasADi /
C++) dynamics by *independent* means.  It provides two evaluations that do not
share any code with the package under test:

* :func:`closed_form` -- the closed-form expressions printed in docs/method.md
  §2.3/§2.5, typed by hand (nothing is obtained by symbolic or automatic
  differentiation);
* :func:`pinocchio_terms` -- a rigid-body-algorithm evaluation with
  Pinocchio, from a kinematic tree built programmatically.

Only numpy is imported at module import time; Pinocchio is imported lazily.

Conventions
-----------
Generalized coordinates, in this order::

    q = [y, x, theta1, theta2]

``y`` [m]
    vertical position of the platform measured from the spring's free length
    (u_r = 0);
``x`` [m]
    horizontal position of the vehicle and platform;
``theta1`` [rad]
    angle of link 1 from the +x axis, counter-clockwise;
``theta2`` [rad]
    angle of link 2 *relative to* link 1 [A-1.2].

Link centres of mass are at mid-link, ``l_i = L_i / 2`` [A-1.3], and ``I_i``
is the link's moment of inertia about its centre of mass.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = [
    "PARAMS_DEFAULT",
    "closed_form",
    "pinocchio_terms",
    "linearized_top_frequency",
    "static_equilibrium",
]

#: Paper parameters of Model 1 (docs/method.md §2.2).  SI units: kg, m, kg·m², N/m,
#: N·s/m, m/s².
PARAMS_DEFAULT = dict(
    m_v=5.0,
    m_b=2.5,
    m1=1.0,
    m2=1.0,
    L1=0.5,
    L2=0.5,
    I1=0.125,
    I2=0.125,
    k=2000.0,
    c=100.0,
    g=9.81,
)

_PARAM_NAMES = tuple(PARAMS_DEFAULT)


def _params(params):
    """Return a complete parameter dict (defaults overridden by ``params``)."""
    p = dict(PARAMS_DEFAULT)
    if params is not None:
        unknown = set(params) - set(PARAMS_DEFAULT)
        if unknown:
            raise KeyError(f"unknown Model 1 parameter(s): {sorted(unknown)}")
        p.update(params)
    return {name: float(val) for name, val in p.items()}


def closed_form(q, qd, params=None):
    """Evaluate the hand-typed closed form of Model 1 (docs/method.md §2.3 and §2.5).

    Every entry is typed directly from the formulas printed in docs/method.md; no
    differentiation of any kind is used, so the result is independent of the
    CasADi code generation.

    Parameters
    ----------
    q : array_like, shape (4,)
        Generalized coordinates ``[y, x, theta1, theta2]`` in [m, m, rad, rad].
    qd : array_like, shape (4,)
        Generalized velocities ``[ydot, xdot, theta1dot, theta2dot]`` in
        [m/s, m/s, rad/s, rad/s].
    params : dict, optional
        Model parameters; missing keys are taken from :data:`PARAMS_DEFAULT`.

    Returns
    -------
    dict
        ``"M"`` : ndarray, shape (4, 4)
            Symmetric positive-definite mass matrix [kg, kg·m, kg·m²].
        ``"C"`` : ndarray, shape (4, 4)
            Christoffel Coriolis/centrifugal matrix (without the damper), such
            that ``C @ qd`` is the velocity-product force vector.
        ``"Cqd"`` : ndarray, shape (4,)
            Velocity-product forces ``C(q, qd) qd`` [N, N, N·m, N·m], typed
            from the printed vector formula (not computed as ``C @ qd``).
        ``"G"`` : ndarray, shape (4,)
            Gravity generalized force ``dV_gravity/dq`` [N, N, N·m, N·m].
        ``"pe"`` : ndarray, shape (2,)
            End-effector position ``(x_e, y_e)`` [m].
        ``"Jc"`` : ndarray, shape (2, 4)
            Contact Jacobian ``d pe / d q`` [1 or m].
        ``"H11"`` : float
            ``(M^-1)[0, 0]``, the y-block of the inverse mass matrix [1/kg].
        ``"H12"`` : ndarray, shape (3,)
            ``(M^-1)[0, 1:]``, the y-row coupling block [1/kg, 1/(kg·m)].
        ``"energy"`` : float
            Total energy ``T + V_gravity + V_spring`` [J] with u_r = 0.  The
            kinetic energy is computed from the centre-of-mass velocities of
            the bodies (not as ``qd^T M qd / 2``); ``V_gravity`` omits the
            vehicle's constant term.
        ``"T"``, ``"V_gravity"``, ``"V_spring"`` : float
            The three energy terms separately [J].
        ``"J_task"`` : ndarray, shape (3, 3)
            Augmented task Jacobian of docs/method.md §2.5 with rows ``[x_e, y_e, x_b]``
            and columns ``[x, theta1, theta2]``.
        ``"JdotQd"`` : ndarray, shape (3,)
            ``dJ_task/dt @ [xdot, theta1dot, theta2dot]`` [m/s²].
    """
    p = _params(params)
    q = np.asarray(q, dtype=float).reshape(4)
    qd = np.asarray(qd, dtype=float).reshape(4)
    y, x, th1, th2 = q
    yd, xd, th1d, th2d = qd

    m_v, m_b, m1, m2 = p["m_v"], p["m_b"], p["m1"], p["m2"]
    L1, L2, I1, I2 = p["L1"], p["L2"], p["I1"], p["I2"]
    k, g = p["k"], p["g"]
    l1 = 0.5 * L1
    l2 = 0.5 * L2

    # Notation of docs/method.md §2.2.
    m_t = m_b + m1 + m2
    s1, c1 = np.sin(th1), np.cos(th1)
    s12, c12 = np.sin(th1 + th2), np.cos(th1 + th2)
    s2, c2 = np.sin(th2), np.cos(th2)
    w12 = th1d + th2d
    a1 = m1 * l1 + m2 * L1
    b2 = m2 * L1 * l2

    # ---- mass matrix, order [y, x, th1, th2] -----------------------------
    M_yy = m_t
    M_yx = 0.0
    M_yt1 = a1 * c1 + m2 * l2 * c12
    M_yt2 = m2 * l2 * c12
    M_xx = m_v + m_t
    M_xt1 = -a1 * s1 - m2 * l2 * s12
    M_xt2 = -m2 * l2 * s12
    M_t1t1 = I1 + I2 + m1 * l1**2 + m2 * (L1**2 + l2**2 + 2.0 * L1 * l2 * c2)
    M_t1t2 = I2 + m2 * (l2**2 + L1 * l2 * c2)
    M_t2t2 = I2 + m2 * l2**2
    M = np.array(
        [
            [M_yy, M_yx, M_yt1, M_yt2],
            [M_yx, M_xx, M_xt1, M_xt2],
            [M_yt1, M_xt1, M_t1t1, M_t1t2],
            [M_yt2, M_xt2, M_t1t2, M_t2t2],
        ]
    )

    # ---- Christoffel matrix (no damper) ---------------------------------
    C = np.zeros((4, 4))
    C[0, 2] = -a1 * s1 * th1d - m2 * l2 * s12 * w12
    C[0, 3] = -m2 * l2 * s12 * w12
    C[1, 2] = -a1 * c1 * th1d - m2 * l2 * c12 * w12
    C[1, 3] = -m2 * l2 * c12 * w12
    C[2, 2] = -b2 * s2 * th2d
    C[2, 3] = -b2 * s2 * w12
    C[3, 2] = b2 * s2 * th1d

    Cqd = np.array(
        [
            -a1 * s1 * th1d**2 - m2 * l2 * s12 * w12**2,
            -a1 * c1 * th1d**2 - m2 * l2 * c12 * w12**2,
            -b2 * s2 * th2d * (2.0 * th1d + th2d),
            b2 * s2 * th1d**2,
        ]
    )

    G = np.array([m_t * g, 0.0, g * (a1 * c1 + m2 * l2 * c12), g * m2 * l2 * c12])

    # ---- end effector and contact Jacobian ------------------------------
    pe = np.array([x + L1 * c1 + L2 * c12, y + L1 * s1 + L2 * s12])
    Jc = np.array(
        [
            [0.0, 1.0, -L1 * s1 - L2 * s12, -L2 * s12],
            [1.0, 0.0, L1 * c1 + L2 * c12, L2 * c12],
        ]
    )

    # ---- inverse mass matrix partitions ---------------------------------
    H = np.linalg.inv(M)
    H11 = float(H[0, 0])
    H12 = H[0, 1:].copy()

    # ---- energy from body velocities (T of docs/method.md §2.3) -------------------
    # Link COM velocities: time derivatives of p_c1, p_c2 of docs/method.md §2.3.
    v_c1 = np.array([xd - l1 * s1 * th1d, yd + l1 * c1 * th1d])
    v_c2 = np.array(
        [
            xd - L1 * s1 * th1d - l2 * s12 * w12,
            yd + L1 * c1 * th1d + l2 * c12 * w12,
        ]
    )
    T = (
        0.5 * m_v * xd**2
        + 0.5 * m_b * (xd**2 + yd**2)
        + 0.5 * m1 * (v_c1 @ v_c1)
        + 0.5 * m2 * (v_c2 @ v_c2)
        + 0.5 * I1 * th1d**2
        + 0.5 * I2 * w12**2
    )
    V_gravity = g * (m_t * y + m1 * l1 * s1 + m2 * (L1 * s1 + l2 * s12))
    V_spring = 0.5 * k * y**2

    # ---- augmented task (docs/method.md §2.5), columns [x, th1, th2] ---------------
    J_task = np.array(
        [
            [1.0, -L1 * s1 - L2 * s12, -L2 * s12],
            [0.0, L1 * c1 + L2 * c12, L2 * c12],
            [1.0, 0.0, 0.0],
        ]
    )
    JdotQd = np.array(
        [
            -L1 * c1 * th1d**2 - L2 * c12 * w12**2,
            -L1 * s1 * th1d**2 - L2 * s12 * w12**2,
            0.0,
        ]
    )

    return {
        "M": M,
        "C": C,
        "Cqd": Cqd,
        "G": G,
        "pe": pe,
        "Jc": Jc,
        "H11": H11,
        "H12": H12,
        "energy": float(T + V_gravity + V_spring),
        "T": float(T),
        "V_gravity": float(V_gravity),
        "V_spring": float(V_spring),
        "J_task": J_task,
        "JdotQd": JdotQd,
    }


# ---------------------------------------------------------------------------
# Pinocchio
# ---------------------------------------------------------------------------

#: ``q_ours[i] == q_pin[_PIN_INDEX[i]]``: ours is [y, x, th1, th2], Pinocchio's
#: tree order is [x, y, th1, th2].
_PIN_INDEX = np.array([1, 0, 2, 3])


@functools.lru_cache(maxsize=16)
def _pinocchio_model(param_items):
    """Build (and cache) the Pinocchio model of Model 1.

    Parameters
    ----------
    param_items : tuple of (str, float)
        Sorted parameter items (hashable form of the parameter dict).

    Returns
    -------
    pinocchio.Model
    """
    import pinocchio as pin

    p = dict(param_items)
    L1, L2 = p["L1"], p["L2"]

    model = pin.Model()
    model.gravity.linear = np.array([0.0, -p["g"], 0.0])

    zero3 = np.zeros(3)
    zero33 = np.zeros((3, 3))

    # Vehicle: prismatic along world x, point mass m_v.
    j_x = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "vehicle_x")
    model.appendBodyToJoint(j_x, pin.Inertia(p["m_v"], zero3, zero33), pin.SE3.Identity())

    # Platform: prismatic along y on the vehicle, point mass m_b.
    j_y = model.addJoint(j_x, pin.JointModelPY(), pin.SE3.Identity(), "platform_y")
    model.appendBodyToJoint(j_y, pin.Inertia(p["m_b"], zero3, zero33), pin.SE3.Identity())

    def link_inertia(m, L, Izz):
        # Inertia about the COM: Izz = I_i (the only one that matters for
        # planar motion about z).  Ixx small, Iyy = Izz: the triangle
        # inequalities of a physical rigid body hold (Ixx + Iyy >= Izz, ...).
        Ic = np.diag([1e-3 * Izz, Izz, Izz])
        return pin.Inertia(m, np.array([0.5 * L, 0.0, 0.0]), Ic)

    # Link 1: revolute about z at the platform reference point.
    j_1 = model.addJoint(j_y, pin.JointModelRZ(), pin.SE3.Identity(), "joint1")
    model.appendBodyToJoint(j_1, link_inertia(p["m1"], L1, p["I1"]), pin.SE3.Identity())

    # Link 2: revolute about z at the tip of link 1 (relative angle).
    placement_2 = pin.SE3(np.eye(3), np.array([L1, 0.0, 0.0]))
    j_2 = model.addJoint(j_1, pin.JointModelRZ(), placement_2, "joint2")
    model.appendBodyToJoint(j_2, link_inertia(p["m2"], L2, p["I2"]), pin.SE3.Identity())

    # Sanity: the tree is [x, y, th1, th2] with one coordinate each.
    assert model.nq == 4 and model.nv == 4
    return model


def pinocchio_terms(q, qd, params=None):
    """Evaluate the Model 1 dynamics terms with Pinocchio.

    The kinematic tree is built programmatically: world -> prismatic X
    (vehicle, point mass ``m_v``) -> prismatic Y (platform, point mass ``m_b``)
    -> revolute Z (link 1, COM at ``(L1/2, 0, 0)``) -> revolute Z at
    ``(L1, 0, 0)`` (link 2, COM at ``(L2/2, 0, 0)``), with gravity
    ``(0, -g, 0)``.  Pinocchio's coordinate order ``[x, y, th1, th2]`` is
    permuted into ours, ``[y, x, th1, th2]``.  Spring and damper forces are
    not part of these terms.

    Parameters
    ----------
    q : array_like, shape (4,)
        Generalized coordinates ``[y, x, theta1, theta2]`` [m, m, rad, rad].
    qd : array_like, shape (4,)
        Generalized velocities [m/s, m/s, rad/s, rad/s].
    params : dict, optional
        Model parameters; missing keys are taken from :data:`PARAMS_DEFAULT`.

    Returns
    -------
    dict
        ``"M"`` : ndarray, shape (4, 4)
            Mass matrix from ``pinocchio.crba`` (upper triangle symmetrised).
        ``"nle"`` : ndarray, shape (4,)
            ``C(q, qd) qd + G(q)`` from ``pinocchio.nonLinearEffects``
            [N, N, N·m, N·m].
        ``"G"`` : ndarray, shape (4,)
            ``G(q)`` from ``pinocchio.computeGeneralizedGravity``.
        ``"Cqd"`` : ndarray, shape (4,)
            ``nle - G``.
    """
    import pinocchio as pin

    p = _params(params)
    model = _pinocchio_model(tuple(sorted(p.items())))
    data = model.createData()

    q = np.asarray(q, dtype=float).reshape(4)
    qd = np.asarray(qd, dtype=float).reshape(4)
    q_pin = np.empty(4)
    v_pin = np.empty(4)
    q_pin[_PIN_INDEX] = q
    v_pin[_PIN_INDEX] = qd

    M_pin = np.array(pin.crba(model, data, q_pin), copy=True)
    M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
    nle_pin = np.array(pin.nonLinearEffects(model, data, q_pin, v_pin), copy=True)
    G_pin = np.array(pin.computeGeneralizedGravity(model, data, q_pin), copy=True)

    idx = _PIN_INDEX
    M = M_pin[np.ix_(idx, idx)]
    nle = nle_pin[idx]
    G = G_pin[idx]
    return {"M": M, "nle": nle, "G": G, "Cqd": nle - G}


# ---------------------------------------------------------------------------
# Linearization (V-10)
# ---------------------------------------------------------------------------


def static_equilibrium(params=None, theta1=np.pi / 3, theta2=np.pi / 6):
    """Return the static equilibrium configuration of docs/method.md §2.4.

    Parameters
    ----------
    params : dict, optional
        Model parameters; missing keys are taken from :data:`PARAMS_DEFAULT`.
    theta1, theta2 : float, optional
        Arm angles [rad]; default 60 deg and 30 deg.

    Returns
    -------
    ndarray, shape (4,)
        ``q0 = [y_st, 0, theta1, theta2]`` with
        ``y_st = -(m_b + m1 + m2) g / k`` [m].
    """
    p = _params(params)
    y_st = -(p["m_b"] + p["m1"] + p["m2"]) * p["g"] / p["k"]
    return np.array([y_st, 0.0, float(theta1), float(theta2)])


def _qdd_undamped(q, qd, tau, p):
    """Accelerations of the full Model 1 with c = 0 and no contact.

    ``qdd = M^-1 ([0; tau] - C qd - G - [k y; 0; 0; 0])`` from the closed form.
    """
    cf = closed_form(q, qd, p)
    rhs = np.concatenate(([0.0], tau)) - cf["Cqd"] - cf["G"]
    rhs[0] -= p["k"] * q[0]
    return np.linalg.solve(cf["M"], rhs)


def linearized_top_frequency(params=None, tau=None, h=1e-6):
    """Highest natural frequency of the linearized full Model 1 (V-10).

    The full model ``qdd = M^-1(tau - C qd - G - [k y; 0])`` with the damper
    removed (c = 0) is linearized about the static equilibrium
    ``q0 = [y_st, 0, 60 deg, 30 deg]``, ``qd0 = 0``, with the slow input frozen
    at ``tau = G2(q0)`` (the torque that holds the arm).  The 8x8 state matrix
    is obtained by central finite differences of the closed form
    (:func:`closed_form`) and its eigenvalues are computed.

    Parameters
    ----------
    params : dict, optional
        Model parameters; missing keys are taken from :data:`PARAMS_DEFAULT`.
        ``c`` is ignored (taken as 0).
    tau : array_like, shape (3,), optional
        Frozen inputs ``[F_x, tau1, tau2]`` [N, N·m, N·m].  Default
        ``G2(q0) = G(q0)[1:]``.
    h : float, optional
        Finite-difference step (state units).

    Returns
    -------
    omega_top : float
        Largest ``|Im(lambda)|`` over the eigenvalues of the linearization
        [rad/s].
    omega_f : float
        ``sqrt(k * H11(q0))`` [rad/s], the fast-model frequency of §1.2/§2.4.
    """
    p = _params(params)
    q0 = static_equilibrium(p)
    cf0 = closed_form(q0, np.zeros(4), p)
    tau = cf0["G"][1:].copy() if tau is None else np.asarray(tau, float).reshape(3)

    def f(z):
        q, qd = z[:4], z[4:]
        return np.concatenate((qd, _qdd_undamped(q, qd, tau, p)))

    z0 = np.concatenate((q0, np.zeros(4)))
    A = np.empty((8, 8))
    for j in range(8):
        dz = np.zeros(8)
        dz[j] = h
        A[:, j] = (f(z0 + dz) - f(z0 - dz)) / (2.0 * h)

    lam = np.linalg.eigvals(A)
    omega_top = float(np.max(np.abs(lam.imag)))
    omega_f = float(np.sqrt(p["k"] * cf0["H11"]))
    return omega_top, omega_f
