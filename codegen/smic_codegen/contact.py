"""The contact model: a unilateral, frictionless, compliant plane (docs/method.md §2.5).

The environment parameters ``pe`` (:func:`environment_layout`) give the plane's unit normal
(pointing into it), a point of it, its stiffness and damper; :func:`contact` turns the
end-effector state into the normal force and its generalized force on the robot.
"""

from __future__ import annotations

import casadi as ca

from .description import ModelDescription
from .schema import Layout, Param
from .terms import ModelTerms


def environment_layout(d: ModelDescription) -> Layout:
    """The environment parameter vector ``pe`` of ``d`` (dim_ee = number of end-effector axes)."""
    de = d.dim_ee
    return Layout(
        "pe",
        [
            Param("normal", (de,), 0.0, "1", "unit normal of the contact surface (into it)"),
            Param("position", (de,), 0.0, "m", "a point of the surface (world)"),
            Param("K_w", (), 0.0, "N/m", "surface stiffness (0: no contact)"),
            Param("c_w", (), 0.0, "N*s/m", "surface damper (only while penetrating)"),
        ],
    )


def contact(terms: ModelTerms, E, qv, vv, P_vec):
    """Contact at coordinates ``qv`` (nq,) and state velocities ``vv`` (nv,).

    Parameters
    ----------
    terms : ModelTerms
    E : mapping
        The entries of ``pe`` (:func:`environment_layout`) as SX.
    qv, vv : SX
    P_vec : SX
        Plant parameters ``p``.

    Returns
    -------
    pe : SX (dim_ee,)
        End-effector position [m].
    Fn : SX ()
        Normal force on the environment, ``>= 0`` [N]: ``K_w delta + c_w delta'`` while the
        penetration ``delta > 0`` (clipped at 0: the surface only pushes).
    f_env : SX (dim_ee,)
        Force the robot exerts on the environment (world) [N].
    Qc : SX (nv,)
        Generalized force of ``f_c = -f_env`` on the robot, in the state velocities.
    """
    n, pw = E["normal"], E["position"]
    pe = terms.f_pe(qv, P_vec)
    Jcv = terms.f_Jcv(qv, P_vec)
    delta = ca.dot(n, pe - pw)
    delta_d = ca.dot(n, ca.mtimes(Jcv, vv))
    Fn = ca.if_else(delta > 0, ca.fmax(0, E["K_w"] * delta + E["c_w"] * delta_d), 0)
    f_env = Fn * n  # force the robot exerts on the environment (world)
    return pe, Fn, f_env, generalized_contact_force(Jcv, f_env)


def generalized_contact_force(Jcv, f_env):
    """``Q_c = -J_cv^T f_env`` (nv,): the generalized force of ``f_c = -f_env`` on the robot in
    the state velocities, from the contact Jacobian ``J_cv`` (dim_ee, nv) and the force
    ``f_env`` (dim_ee,) [N] the robot exerts on the environment.  Shared by :func:`contact` and
    the exported controller, which gets ``f_env`` as a measurement."""
    return -ca.mtimes(Jcv.T, f_env)
