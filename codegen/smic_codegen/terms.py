"""The model terms of a description: dynamics in the coordinate rates and in the state velocities.

From the description's kinematic tree (:mod:`smic_codegen.tree`): ``M`` (CRBA), ``nle = C q' + G``
and ``G`` (RNEA), kinematics (end effector, contact Jacobian, task, task Jacobian, ``J' v``), the
base spring and damper, the energy; the same dynamics in the state velocities ``v`` with
``q' = S(q) v`` (``M_v = S^T M S``, ``nle_v = S^T RNEA(q, S v, S' v)``, Lagrange–d'Alembert,
docs/method.md §3.3); and the singular-perturbation pieces (docs/method.md §1.2–§1.5): fast matrices, compliance,
the slow model (8), the quasi-static force (7') and the quasi-static flexible coordinates.

Each term is a CasADi Function with the input names of the manifest, so the closed loop calls
the same graphs the model API exposes and CSE shares them.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .description import ModelDescription
from .mechanics import christoffel
from .perturbation import blocks, compliance_and_scale, fast_matrices


@dataclass
class GenFunction:
    """One function to emit: the CasADi Function, argument names and a one-line doc."""

    name: str
    fn: ca.Function
    doc: str
    hot: bool = False  # called at every RK stage (a "stage" unit of smic_codegen.sources)
    lanes: bool = False  # also emitted in lane form (W runs per call; smic_codegen.lanes)
    #: variant group (smic_codegen.sources.VARIANT_GROUPS) of a closed-loop variant; None:
    #: always built (the model API, cl_init)
    group: str | None = None


def cse_function(name, ins, outs, in_names, out_names) -> ca.Function:
    """A CasADi Function with common-subexpression elimination (how every emitted one is built)."""
    return ca.Function(name, ins, outs, in_names, out_names, {"cse": True})


class ModelTerms:
    """The model terms of description ``d`` on the shared symbols ``S``.

    Parameters
    ----------
    d : ModelDescription
    S : object
        The shared symbolic inputs (:class:`smic_codegen.closed_loop.Symbols`): ``q`` (nq,),
        ``qd`` (nq,), ``v`` (nv,), ``p`` and its entries ``P``, ``road`` (3 ny,).

    Attributes
    ----------
    f_M, f_nle, f_G, f_S, f_Mv, f_nlev, f_Gv, f_qdot, f_pe, f_Jc, f_Jcv, f_task, f_J, f_jdqd,
    f_spring, f_K, f_E, f_fast, f_mu, f_slow, f_zbar : casadi.Function
        The emitted terms (see :meth:`emitted` for what each is).
    f_fs : casadi.Function
        ``(dy, p) -> (f_s, K, V_s)``: spring force, tangent stiffness and potential at the
        deflection ``dy = y - u_r``.
    f_fd : casadi.Function
        ``(dy, dyd, p) -> f_d``: damper force.
    f_G1y : casadi.Function
        ``(q, p) -> dG1/dy`` (ny, ny): gravity stiffness of the flexible coordinates.
    """

    def __init__(self, d: ModelDescription, S):
        self.d = d
        nq, ny = d.nq, d.ny
        q, qd, v, p = S.q, S.qd, S.v, S.p
        P = S.P
        tree = d.tree(P)
        self._q, self._qd, self._p = q, qd, p

        # --- unconstrained terms in (q, qd): CRBA and RNEA on the tree -----------------------
        zq = ca.SX.zeros(nq)
        M_q = tree.mass_matrix(q, nq)
        self._M_q = M_q
        self.f_M = ca.Function("M", [q, p], [M_q], ["q", "p"], ["M"])
        self.f_nle = ca.Function("nle", [q, qd, p], [tree.rnea(q, qd, zq, nq)], ["q", "qd", "p"],
                                 ["nle"])
        self.f_G = ca.Function("gravity", [q, p], [tree.rnea(q, zq, zq, nq)], ["q", "p"], ["G"])
        Sq = d.velocity_map(q, P)
        self.f_S = ca.Function("velocity_map", [q, p], [Sq], ["q", "p"], ["S"])
        # --- velocity-space terms --------------------------------------------------------------
        qdot_v = ca.mtimes(Sq, v)
        Sdot_v = ca.jtimes(qdot_v, q, qdot_v)  # S'(q, q') v
        M_v = ca.mtimes(ca.mtimes(Sq.T, M_q), Sq)
        nle_v = ca.mtimes(Sq.T, tree.rnea(q, qdot_v, Sdot_v, nq))
        self.f_Mv = ca.Function("M_v", [q, p], [M_v], ["q", "p"], ["M_v"])
        self.f_nlev = ca.Function("nle_v", [q, v, p], [nle_v], ["q", "v", "p"], ["nle_v"])
        self.f_Gv = ca.Function("gravity_v", [q, p], [ca.mtimes(Sq.T, tree.rnea(q, zq, zq, nq))],
                                ["q", "p"], ["G_v"])
        self.f_qdot = ca.Function("qdot", [q, v, p], [qdot_v], ["q", "v", "p"], ["qdot"])
        pe_expr = d.end_effector(q, P)
        Jc_q = ca.jacobian(pe_expr, q)
        self.f_pe = ca.Function("fk_ee", [q, p], [pe_expr], ["q", "p"], ["p_e"])
        self.f_Jc = ca.Function("contact_jacobian", [q, p], [Jc_q], ["q", "p"], ["J_c"])
        self.f_Jcv = ca.Function("contact_jacobian_v", [q, p], [ca.mtimes(Jc_q, Sq)], ["q", "p"],
                                 ["J_c_v"])
        xt = d.task(q, P)
        J = ca.mtimes(ca.jacobian(xt, q), Sq)[:, ny:]  # task Jacobian w.r.t. the slow velocities
        self.f_task = ca.Function("task", [q, p], [xt], ["q", "p"], ["x_t"])
        self.f_J = ca.Function("task_jacobian", [q, p], [J], ["q", "p"], ["J"])
        jdqd = ca.jtimes(ca.mtimes(J, v[ny:]), q, qdot_v)
        self.f_jdqd = ca.Function("task_jdqd", [q, v, p], [jdqd], ["q", "v", "p"], ["Jdot_v"])

        # --- base spring / damper: generalized force on y and tangent stiffness ----------------
        dy = ca.SX.sym("dy", ny)
        dyd = ca.SX.sym("dyd", ny)
        Vs = d.spring_potential(dy, P)
        f_s_expr = ca.gradient(Vs, dy)
        f_d_expr = ca.gradient(d.damping_function(dy, dyd, P), dyd)
        self.f_fs = ca.Function("spring_parts", [dy, p], [f_s_expr, ca.jacobian(f_s_expr, dy), Vs])
        self.f_fd = ca.Function("damper_parts", [dy, dyd, p], [f_d_expr])
        u_r, u_rd = S.road[:ny], S.road[ny:2 * ny]
        fs_q, Ks_q, Vs_q = self.f_fs(q[:ny] - u_r, p)
        fspring = fs_q + self.f_fd(q[:ny] - u_r, v[:ny] - u_rd, p)
        self.f_spring = cse_function("spring", [q, v, S.road, p], [fspring],
                                     ["q", "v", "road", "p"], ["f_spring"])
        self.f_K = ca.Function("stiffness", [q, S.road, p], [Ks_q], ["q", "road", "p"], ["K"])
        energy = tree.kinetic_energy(q, qdot_v) + tree.gravity_potential(q) + Vs_q
        self.f_E = ca.Function("energy", [q, v, S.road, p], [energy], ["q", "v", "road", "p"],
                               ["E"])

        # --- singular perturbation pieces (docs/method.md §1.2-§1.5), at a given q (= q_k) -----
        H11, H12 = fast_matrices(M_v, ny)
        self.f_fast = ca.Function("fast_matrices", [q, p], [H11, H12], ["q", "p"],
                                  ["H11", "H12"])
        mu, eps = compliance_and_scale(Ks_q)
        self.f_mu = ca.Function("compliance", [q, S.road, p], [mu, eps], ["q", "road", "p"],
                                ["mu", "eps"])
        Mk_s, Mhat_s, bias_s, nle_s = self.slow_terms(q, v[d.ny:], S.road, p)
        self.f_slow = ca.Function("slow_model", [q, v, S.road, p], [Mhat_s, bias_s],
                                  ["q", "v", "road", "p"], ["Mhat", "Chat_v_Ghat"])
        Thdd_sym = ca.SX.sym("Thdd", d.nslow)
        Qc1_sym = ca.SX.sym("Qc1", ny)
        self.f_zbar = ca.Function(
            "quasi_static_force", [q, v, Thdd_sym, S.road, Qc1_sym, p],
            [self.quasi_static_force(Mk_s, nle_s, Thdd_sym, S.road, Qc1_sym)],
            ["q", "v", "Thetadd", "road", "Qc1", "p"], ["Zbar1"])
        # gravity stiffness dG1/dy (zero in model 1) for the quasi-static channels
        self.f_G1y = ca.Function("gravity_stiffness", [q, p],
                                 [ca.jacobian(self.f_Gv(q, p)[:ny], q)[:, :ny]])

    # --- terms at a given configuration --------------------------------------------------------
    def slow_terms(self, qk, Thd, road, P_vec):
        """``(M_v, Mhat, Chat Thetad + Ghat, nle_v)`` at q_k with ``y' = u_r'`` (docs/method.md (8))."""
        ny = self.d.ny
        urd, urdd = road[ny:2 * ny], road[2 * ny:]
        vk = ca.vertcat(urd, Thd)
        Mk = self.f_Mv(qk, P_vec)
        _, _, M21, M22 = blocks(Mk, ny)
        nlek = self.f_nlev(qk, vk, P_vec)
        return Mk, M22, nlek[ny:] + ca.mtimes(M21, urdd), nlek

    def quasi_static_force(self, Mk, nlek, Thdd, road, Qc1):
        """(7'): the spring force that keeps y on the slow manifold, (ny,)."""
        ny = self.d.ny
        urdd = road[2 * ny:]
        M11, M12, _, _ = blocks(Mk, ny)
        return Qc1 - ca.mtimes(M11, urdd) - ca.mtimes(M12, Thdd) - nlek[:ny]

    def quasi_static_flexible(self, qv, Qc1, road, P_vec, newton_steps=3):
        """Where the flexible coordinates would sit with the fast dynamics at rest, (ny,).

        The root of ``f_s(y - u_r) + G1(y, Theta) = Q_c1`` with Theta = ``qv[ny:]`` and the
        generalized contact force ``Q_c1`` (ny,) fixed; Newton's method from the measured
        ``y = qv[:ny]``.  A fixed number of steps keeps it branch-free; it is exact after one
        step for a linear spring with constant G1, as in model 1.  Units: the coordinates'.
        """
        ny = self.d.ny
        y, Th, ur = qv[:ny], qv[ny:], road[:ny]
        for _ in range(newton_steps):
            qy = ca.vertcat(y, Th)
            fs_y, K_y, _ = self.f_fs(y - ur, P_vec)
            residual = fs_y + self.f_Gv(qy, P_vec)[:ny] - Qc1
            # a general solve: K + dG1/dy is symmetric in value but not always in sparsity
            y = y - ca.solve(K_y + self.f_G1y(qy, P_vec), residual)
        return y

    # --- what is emitted -----------------------------------------------------------------------
    def emitted(self) -> list[GenFunction]:
        """The terms emitted into ``smic_<model>_terms.c``, in manifest order."""
        terms = [
            (self.f_M, "inertia matrix M(q) of the unconstrained coordinates (CRBA)"),
            (self.f_nle, "C(q, qd) qd + G(q), unconstrained (RNEA)"),
            (self.f_G, "gravity generalized force G(q), unconstrained"),
            (self.f_S, "velocity map S(q): q' = S(q) v"),
            (self.f_qdot, "q' = S(q) v"),
            (self.f_Mv, "inertia matrix in the state velocities, S^T M S"),
            (self.f_nlev, "S^T (M S' v + C q' + G) in the state velocities"),
            (self.f_Gv, "S^T G"),
            (self.f_pe, "end-effector position"),
            (self.f_Jc, "contact Jacobian d p_e / d q"),
            (self.f_Jcv, "contact Jacobian in the state velocities (d p_e / d q) S"),
            (self.f_task, "task coordinates x_t(q)"),
            (self.f_J, "task Jacobian w.r.t. the slow velocities"),
            (self.f_jdqd, "Jdot v_slow (total derivative along q' = S v)"),
            (self.f_spring, "base spring + damper generalized force on y"),
            (self.f_K, "tangent base stiffness K(y - u_r)"),
            (self.f_E, "total energy T + V_g + V_s (T from the body velocities)"),
            (self.f_fast, "H11, H12: fast partitions of M_v^-1"),
            (self.f_mu, "compliance mu = K^-1 and scale eps = mu^(1/2) (symmetric root)"),
            (self.f_slow, "slow model (8): Mhat and Chat v + Ghat at the given q"),
            (self.f_zbar, "quasi-static spring force (7')"),
        ]
        if self.d.emit_coriolis_matrix:
            q, qd, p = self._q, self._qd, self._p
            terms.insert(1, (ca.Function("C", [q, qd, p], [christoffel(self._M_q, q, qd)],
                                         ["q", "qd", "p"], ["C"]),
                             "Christoffel matrix C(q, qd) (damper excluded)"))
        return [GenFunction(f.name(), cse_function(f.name(), f.sx_in(), f.call(f.sx_in()),
                                                   f.name_in(), f.name_out()), doc)
                for f, doc in terms]
