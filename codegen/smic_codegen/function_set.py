"""The standard set of generated functions of a model, and the fused closed loop.

Naming contract (see ``codegen/CONVENTIONS.md``): every function is emitted as
``smic_<model>_<name>``.  Model terms take ``(q, qd, p)`` in that order where they need them.
The fused closed-loop right-hand side ``cl_rhs`` (and its rigid-plant twin ``cl_rhs_rigid``)
evaluates contact, the SMIC law (slow + fast), the compensator and the plant in one expression
graph with common subexpressions shared, which is what the C++ step calls at every RK stage.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from .channels import AUX_GROUPS, STATE_GROUPS, channel_list
from .conditioning import sigma_min_primary
from .description import ModelDescription
from .mechanics import christoffel, ldl_solve
from .perturbation import blocks, compliance_and_scale, fast_matrices, sqrtm_spd
from .schema import Layout, Param


@dataclass
class GenFunction:
    """One function to emit: the CasADi Function, argument names and a one-line doc."""

    name: str
    fn: ca.Function
    doc: str
    hot: bool = False  # part of the simulation hot path (compiled with the core's flags)


@dataclass
class FunctionSet:
    """Everything generated for one model: functions, layouts, channel names."""

    desc: ModelDescription
    functions: list = field(default_factory=list)
    layouts: dict = field(default_factory=dict)
    state_names: list = field(default_factory=list)
    aux_names: list = field(default_factory=list)
    aux_units: list = field(default_factory=list)
    state_units: list = field(default_factory=list)


def controller_layout(d: ModelDescription) -> Layout:
    """Packed controller parameters (all derived by the Python layer from the config)."""
    m, ns, ny = d.m, d.nslow, d.ny
    mm = (m, m)
    return Layout(
        "pc",
        [
            Param("F1", mm, 0.0, "1/s", "sliding surface gain on e (14)"),
            Param("F2", mm, 0.0, "1", "sliding surface gain on Z_c (14)"),
            Param("A", mm, 0.0, "1/s", "compensator state matrix (15)"),
            Param("K1", mm, 0.0, "1/s^2", "compensator gain on e, from (18)"),
            Param("K2", mm, 0.0, "1/s", "compensator gain on e_dot, from (18)"),
            Param("K3", mm, 0.0, "m/(N*s^2)", "compensator gain on e_f, from (18)"),
            # products the sliding law (23) needs, packed by the Python layer so the hot path
            # does no matrix-matrix products
            Param("F2A", mm, 0.0, "1/s", "F2 A"),
            Param("F2K1", mm, 0.0, "1/s^2", "F2 K1"),
            Param("F1_F2K2", mm, 0.0, "1/s", "F1 + F2 K2"),
            Param("F2K3", mm, 0.0, "m/(N*s^2)", "F2 K3"),
            Param("Mm_inv_Bm", mm, 0.0, "1/s", "M_m^-1 B_m (classical impedance law)"),
            Param("Mm_inv_Km", mm, 0.0, "1/s^2", "M_m^-1 K_m (classical impedance law)"),
            Param("Mm_inv_Kf", mm, 0.0, "m/(N*s^2)", "M_m^-1 K_f (classical impedance law)"),
            Param("k_s", (m,), 0.0, "m/s^2", "sliding gain k (19)"),
            Param("beta", (m,), 0.0, "1/s^2", "integral sliding gain (19)"),
            Param("phi", (m,), 1.0, "m/s", "boundary layer width (20)"),
            Param("k_m", (), 0.0, "m^2", "damped least-squares regularisation (24)"),
            Param("K_N", (), 0.0, "1/s", "null-space damping [D-3]"),
            Param("Kp_eta", (ns, 2 * ny), 0.0, "mixed", "fast law (26) gain on eta"),
            Param("Kp_ydot", (ns, ns), 0.0, "mixed", "fast law (27) gain on H12^T y_dot"),
            Param("w_comp", (), 1.0, "1", "contact-force compensation on/off [D-1]"),
            Param("w_measured", (), 1.0, "1", "weight of measured y in y_k (§1.8)"),
            Param("w_quasi_static", (), 0.0, "1", "weight of quasi-static y in y_k"),
            Param("w_rigid", (), 0.0, "1", "weight of u_r (rigid) in y_k"),
            Param("w_impedance", (), 0.0, "1", "1: classical impedance law instead of SMIC"),
            Param("w_secondary", (m,), 0.0, "1", "1: task row tracked in the null space [D-2]"),
        ],
    )


def environment_layout(d: ModelDescription) -> Layout:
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


class _Sym:
    """Named symbolic inputs shared by the functions of one model."""

    def __init__(self, d: ModelDescription):
        nq, nv, ny, m = d.nq, d.nv, d.ny, d.m
        self.q = ca.SX.sym("q", nq)
        self.qd = ca.SX.sym("qd", nq)  # coordinate rates (unconstrained terms)
        self.v = ca.SX.sym("v", nv)  # state velocities (= qd for holonomic models)
        self.p, self.P = Layout("p", d.plant.params).symbols()
        self.pm, self.Pm = Layout("pm", d.plant.params).symbols()
        self.pc, self.C = controller_layout(d).symbols()
        self.pe, self.E = environment_layout(d).symbols()
        self.road = ca.SX.sym("road", 3 * ny)  # [u_r, u_r_dot, u_r_ddot]
        self.ref = ca.SX.sym("ref", 4 * m)  # [x_d, x_d_dot, x_d_ddot, F_d]
        self.hold = ca.SX.sym("hold", 1 + d.nslow)  # [w_hold, u_hold]
        self.x = ca.SX.sym("x", nq + nv + 2 * m)  # [q, v, Z_c, I_s]


def _fn(name, ins, outs, in_names, out_names):
    return ca.Function(name, ins, outs, in_names, out_names, {"cse": True})


def build(d: ModelDescription) -> FunctionSet:
    """Build the full function set of a model description.

    Dynamics are formulated in the state velocities ``v`` with ``q' = S(q) v`` (``S = I`` for
    holonomic models): ``M_v = S^T M S`` and ``nle_v = S^T RNEA(q, S v, S' v)`` (Lagrange–
    d'Alembert projection, docs/method.md §3.3), so one controller and one closed loop serve both kinds.
    """
    S = _Sym(d)
    nq, nv, ny, ns, m = d.nq, d.nv, d.ny, d.nslow, d.m
    q, qd, v, p = S.q, S.qd, S.v, S.p
    P = S.P
    tree = d.tree(P)

    # --- unconstrained terms in (q, qd): CRBA and RNEA on the tree ------------------------------
    zq = ca.SX.zeros(nq)
    M_q = tree.mass_matrix(q, nq)
    f_M = ca.Function("M", [q, p], [M_q], ["q", "p"], ["M"])
    f_nle = ca.Function("nle", [q, qd, p], [tree.rnea(q, qd, zq, nq)], ["q", "qd", "p"], ["nle"])
    f_G = ca.Function("gravity", [q, p], [tree.rnea(q, zq, zq, nq)], ["q", "p"], ["G"])
    Sq = d.velocity_map(q, P)
    f_S = ca.Function("velocity_map", [q, p], [Sq], ["q", "p"], ["S"])
    # --- velocity-space terms ---------------------------------------------------------------------
    qdot_v = ca.mtimes(Sq, v)
    Sdot_v = ca.jtimes(qdot_v, q, qdot_v)  # S'(q, q') v
    M_v = ca.mtimes(ca.mtimes(Sq.T, M_q), Sq)
    nle_v = ca.mtimes(Sq.T, tree.rnea(q, qdot_v, Sdot_v, nq))
    f_Mv = ca.Function("M_v", [q, p], [M_v], ["q", "p"], ["M_v"])
    f_nlev = ca.Function("nle_v", [q, v, p], [nle_v], ["q", "v", "p"], ["nle_v"])
    f_Gv = ca.Function("gravity_v", [q, p], [ca.mtimes(Sq.T, tree.rnea(q, zq, zq, nq))],
                       ["q", "p"], ["G_v"])
    f_qdot = ca.Function("qdot", [q, v, p], [qdot_v], ["q", "v", "p"], ["qdot"])
    pe_expr = d.end_effector(q, P)
    Jc_q = ca.jacobian(pe_expr, q)
    f_pe = ca.Function("fk_ee", [q, p], [pe_expr], ["q", "p"], ["p_e"])
    f_Jc = ca.Function("contact_jacobian", [q, p], [Jc_q], ["q", "p"], ["J_c"])
    f_Jcv = ca.Function("contact_jacobian_v", [q, p], [ca.mtimes(Jc_q, Sq)], ["q", "p"], ["J_c_v"])
    xt = d.task(q, P)
    J = ca.mtimes(ca.jacobian(xt, q), Sq)[:, ny:]  # task Jacobian w.r.t. the slow velocities
    f_task = ca.Function("task", [q, p], [xt], ["q", "p"], ["x_t"])
    f_J = ca.Function("task_jacobian", [q, p], [J], ["q", "p"], ["J"])
    jdqd = ca.jtimes(ca.mtimes(J, v[ny:]), q, qdot_v)
    f_jdqd = ca.Function("task_jdqd", [q, v, p], [jdqd], ["q", "v", "p"], ["Jdot_v"])

    # --- base spring / damper: generalized force on y and tangent stiffness ----------------------
    dy = ca.SX.sym("dy", ny)
    dyd = ca.SX.sym("dyd", ny)
    Vs = d.spring_potential(dy, P)
    f_s_expr = ca.gradient(Vs, dy)
    f_d_expr = ca.gradient(d.damping_function(dy, dyd, P), dyd)
    f_fs = ca.Function("spring_parts", [dy, p], [f_s_expr, ca.jacobian(f_s_expr, dy), Vs])
    f_fd = ca.Function("damper_parts", [dy, dyd, p], [f_d_expr])
    u_r, u_rd = S.road[:ny], S.road[ny:2 * ny]
    fs_q, Ks_q, Vs_q = f_fs(q[:ny] - u_r, p)
    fspring = fs_q + f_fd(q[:ny] - u_r, v[:ny] - u_rd, p)
    f_spring = _fn("spring", [q, v, S.road, p], [fspring], ["q", "v", "road", "p"], ["f_spring"])
    f_K = ca.Function("stiffness", [q, S.road, p], [Ks_q], ["q", "road", "p"], ["K"])
    energy = tree.kinetic_energy(q, qdot_v) + tree.gravity_potential(q) + Vs_q
    f_E = ca.Function("energy", [q, v, S.road, p], [energy], ["q", "v", "road", "p"], ["E"])

    # --- singular perturbation pieces (docs/method.md §1.2-§1.5), evaluated at a given q (= q_k) -
    H11, H12 = fast_matrices(M_v, ny)
    f_fast = ca.Function("fast_matrices", [q, p], [H11, H12], ["q", "p"], ["H11", "H12"])
    mu, eps = compliance_and_scale(Ks_q)
    f_mu = ca.Function("compliance", [q, S.road, p], [mu, eps], ["q", "road", "p"], ["mu", "eps"])

    def slow_terms(qk, Thd, road, P_vec):
        """M_v, Mhat, Chat Thetad + Ghat, nle_v at q_k with y' = u_r' (docs/method.md (8))."""
        urd, urdd = road[ny:2 * ny], road[2 * ny:]
        vk = ca.vertcat(urd, Thd)
        Mk = f_Mv(qk, P_vec)
        _, _, M21, M22 = blocks(Mk, ny)
        nlek = f_nlev(qk, vk, P_vec)
        return Mk, M22, nlek[ny:] + ca.mtimes(M21, urdd), nlek

    Mk_s, Mhat_s, bias_s, nle_s = slow_terms(q, v[ny:], S.road, p)
    f_slow = ca.Function("slow_model", [q, v, S.road, p], [Mhat_s, bias_s],
                         ["q", "v", "road", "p"], ["Mhat", "Chat_v_Ghat"])

    def quasi_static_force(Mk, nlek, Thdd, road, Qc1):
        """(7'): spring force that keeps y on the slow manifold."""
        urdd = road[2 * ny:]
        M11, M12, _, _ = blocks(Mk, ny)
        return Qc1 - ca.mtimes(M11, urdd) - ca.mtimes(M12, Thdd) - nlek[:ny]

    Thdd_sym = ca.SX.sym("Thdd", ns)
    Qc1_sym = ca.SX.sym("Qc1", ny)
    f_zbar = ca.Function(
        "quasi_static_force", [q, v, Thdd_sym, S.road, Qc1_sym, p],
        [quasi_static_force(Mk_s, nle_s, Thdd_sym, S.road, Qc1_sym)],
        ["q", "v", "Thetadd", "road", "Qc1", "p"], ["Zbar1"])

    # --- the closed loop ------------------------------------------------------------------------
    force_map = ca.DM(d.force_map)
    angle_mask = [1.0 if i in d.angle_rows else 0.0 for i in range(m)]

    def contact(qv, vv, P_vec):
        """Unilateral, frictionless, compliant contact (docs/method.md §2.5)."""
        n, pw = S.E["normal"], S.E["position"]
        pe = f_pe(qv, P_vec)
        Jcv = f_Jcv(qv, P_vec)
        delta = ca.dot(n, pe - pw)
        delta_d = ca.dot(n, ca.mtimes(Jcv, vv))
        Fn = ca.if_else(delta > 0, ca.fmax(0, S.E["K_w"] * delta + S.E["c_w"] * delta_d), 0)
        f_env = Fn * n  # force the robot exerts on the environment (world)
        Qc = -ca.mtimes(Jcv.T, f_env)  # generalized force of f_c = -f_env on the robot (v-space)
        return pe, Fn, f_env, Qc

    def controller(qv, vv, Zc, Is, f_env, Qc, nominal: bool):
        """SMIC law, one evaluation (docs/method.md §1.10).

        ``nominal``: the controller's model is the plant's (pm = p) and y_k is the measured y, so
        CSE shares the dynamics terms of plant and controller (the fast path).
        """
        C = S.C
        Pm = p if nominal else S.pm
        ref, road = S.ref, S.road
        xd, xdd, xddd, Fd = ref[:m], ref[m:2 * m], ref[2 * m:3 * m], ref[3 * m:]
        ur = road[:ny]
        y, Th, Thd = qv[:ny], qv[ny:], vv[ny:]
        F = ca.mtimes(force_map, f_env)  # measured force in task coordinates
        # configuration at which the slow law is evaluated (§1.8, [D-6])
        if nominal:
            yk = y
        else:
            # quasi-static y: one Newton step on f_s(y) + G1(y, Theta) = Q_c1 from the measured
            # y (exact for a linear spring with constant G1, as in model 1; gravity stiffness
            # neglected in the step)
            fs_m, K_m_y, _ = f_fs(y - ur, Pm)
            G1 = f_Gv(qv, Pm)[:ny]
            y_qs = y - ldl_solve(K_m_y, fs_m + G1 - Qc[:ny])
            yk = C["w_measured"] * y + C["w_quasi_static"] * y_qs + C["w_rigid"] * ur
        qk = ca.vertcat(yk, Th)
        # task error and sliding surface (14), (19), (20)
        Jk = f_J(qk, Pm)
        e = f_task(qk, Pm) - xd
        if any(angle_mask):
            am = ca.DM(angle_mask)
            # wrap angle errors to (-pi, pi]: e - 2 pi ceil((e - pi) / (2 pi)), no trig calls
            e = e - am * (2 * ca.pi) * ca.ceil((e - ca.pi) / (2 * ca.pi))
        ed = ca.mtimes(Jk, Thd) - xdd
        ef = F - Fd
        s = ed + ca.mtimes(C["F1"], e) + ca.mtimes(C["F2"], Zc)
        sat = ca.fmin(ca.fmax(s / C["phi"], -1), 1)
        Fs = C["k_s"] * sat + C["beta"] * Is
        Ls = (ca.mtimes(C["F2A"], Zc) + ca.mtimes(C["F2K1"], e) + ca.mtimes(C["F1_F2K2"], ed)
              + ca.mtimes(C["F2K3"], ef) - xddd + Fs)
        Lcl = (-xddd + ca.mtimes(C["Mm_inv_Bm"], ed) + ca.mtimes(C["Mm_inv_Km"], e)
               + ca.mtimes(C["Mm_inv_Kf"], ef))
        # the nominal variant is the SMIC law on all task rows (w_impedance = 0, no demoted rows)
        L = Ls if nominal else (1 - C["w_impedance"]) * Ls + C["w_impedance"] * Lcl
        vk = ca.vertcat(road[ny:2 * ny], Thd)
        jd = f_jdqd(qk, vk, Pm)
        # task rows may be demoted to the null space (w_secondary = 1), e.g. model 1's x_b row
        # for the 2x3 end-effector task of docs/method.md §2.5 [D-2]; primary rows use the SMIC law
        w_sec = ca.SX.zeros(m) if nominal else C["w_secondary"]
        w_pri = 1 - w_sec
        Jp = ca.mtimes(ca.diag(w_pri), Jk)
        # damped least squares (24) on the primary rows: J# v = J^T (J J^T + k_m I)^-1 v;
        # demoted rows have zero Jacobian rows and get a unit diagonal so the solve stays SPD
        JJt = ca.mtimes(Jp, Jp.T) + C["k_m"] * ca.SX.eye(m) + ca.diag(w_sec)
        Thdd = -ca.mtimes(Jp.T, ldl_solve(JJt, w_pri * (L + jd)))
        # null space of the primary task: P = I - J+ J (exact pseudo-inverse).  It carries the
        # demoted rows' tracking (their own impedance gains) and the damping K_N of the
        # self-motion [D-3]; evaluated only where a null space exists (if_else selects, so a
        # singular J J^T of a square task cannot leak NaN)
        a_sec = w_sec * (xddd - ca.mtimes(C["Mm_inv_Bm"], ed) - ca.mtimes(C["Mm_inv_Km"], e) - jd)
        nu = ca.mtimes(Jk.T, a_sec) - C["K_N"] * Thd
        # (I - J+ J) nu as a vector solve (no projector matrix)
        Pnu = nu - ca.mtimes(Jp.T, ldl_solve(ca.mtimes(Jp, Jp.T) + ca.diag(w_sec),
                                               ca.mtimes(Jp, nu)))
        if ns > m:
            Thdd = Thdd + Pnu
        else:
            Thdd = Thdd + ca.if_else(ca.sum1(w_sec) > 0, Pnu, ca.SX.zeros(ns))
        # slow law (25'): inverse slow model, plus contact-force compensation [D-1]
        Mk, Mhat, bias, nlek = slow_terms(qk, Thd, road, Pm)
        tau_slow = ca.mtimes(Mhat, Thdd) + bias + C["w_comp"] * ca.mtimes(Jk.T, F)
        # fast law (26) / (27); the nominal variant has none (K_p = 0 is the default [D-4])
        tau = tau_slow
        if not nominal:
            H11k, H12k = fast_matrices(Mk, ny)
            fs_k, K_y, _ = f_fs(y - ur, Pm)
            Z1 = fs_k
            Zbar1 = quasi_static_force(Mk, nlek, Thdd, road, Qc[:ny])
            dyd = vv[:ny] - road[ny:2 * ny]
            Z2 = ca.mtimes(sqrtm_spd(K_y), dyd)  # eps^-1 (y' - u_r') with eps^-1 = K^(1/2)
            eta = ca.vertcat(Z1 - Zbar1, Z2)
            tau = tau - ca.mtimes(C["Kp_eta"], eta) - ca.mtimes(C["Kp_ydot"],
                                                              ca.mtimes(H12k.T, dyd))
        Zc_dot = (ca.mtimes(C["A"], Zc) + ca.mtimes(C["K1"], e) + ca.mtimes(C["K2"], ed)
                  + ca.mtimes(C["K3"], ef))
        # conditioning of the primary task rows for the recorder's DLS check (only the *_aux
        # twins output it, so the stage functions do not compute it)
        sigma = sigma_min_primary(Jk, w_sec)
        return dict(tau=tau, s=s, e=e, ed=ed, Zc_dot=Zc_dot, Is_dot=s, xd=xd, sigma_min=sigma)

    # gravity stiffness dG1/dy (zero in model 1) for the quasi-static channels
    f_G1y = ca.Function("gravity_stiffness", [q, p], [ca.jacobian(f_Gv(q, p)[:ny], q)[:, :ny]])

    def quasi_static_flexible(qv, Qc1, road, P_vec, newton_steps=3):
        """Where the flexible coordinates would sit with the fast dynamics at rest: the root of
        f_s(y - u_r) + G1(y, Theta) = Q_c1 with Theta measured and the contact force Q_c1 of the
        measured state; Newton's method from the measured y (a fixed number of steps keeps it
        branch-free; exact after one step for a linear spring with constant G1, as in model 1).
        """
        y, Th, ur = qv[:ny], qv[ny:], road[:ny]
        for _ in range(newton_steps):
            qy = ca.vertcat(y, Th)
            fs_y, K_y, _ = f_fs(y - ur, P_vec)
            residual = fs_y + f_Gv(qy, P_vec)[:ny] - Qc1
            # a general solve: K + dG1/dy is symmetric in value but not always in sparsity
            y = y - ca.solve(K_y + f_G1y(qy, P_vec), residual)
        return y

    x = S.x
    qx, vx = x[:nq], x[nq:nq + nv]
    Zc, Is = x[nq + nv:nq + nv + m], x[nq + nv + m:]

    def closed_loop(rigid: bool, nominal: bool):
        pe, Fn, f_env, Qc = contact(qx, vx, p)
        ctl = controller(qx, vx, Zc, Is, f_env, Qc, nominal)
        w_hold, u_hold = S.hold[0], S.hold[1:]
        tau = (1 - w_hold) * ctl["tau"] + w_hold * u_hold
        road = S.road
        if not rigid:
            Mx = f_Mv(qx, p)
            rhs = (ca.vertcat(-f_spring(qx, vx, road, p), tau) + Qc - f_nlev(qx, vx, p))
            vdot = ldl_solve(Mx, rhs)
        else:
            # rigid slow plant (8): y is locked to the road input
            Mk, Mhat, bias, _ = slow_terms(qx, vx[ny:], road, p)
            Thdd = ldl_solve(Mhat, tau + Qc[ny:] - bias)
            vdot = ca.vertcat(road[2 * ny:], Thdd)
        xdot = ca.vertcat(f_qdot(qx, vx, p), vdot, ctl["Zc_dot"], ctl["Is_dot"])
        E = f_E(qx, vx, road, p)
        by_role = {"end_effector": pe, "contact_force": Fn, "input": tau, "sliding": ctl["s"],
                   "error": ctl["e"], "reference": ctl["xd"], "energy": E,
                   "sigma_min": ctl["sigma_min"],
                   "quasi_static": quasi_static_flexible(qx, Qc[:ny], road, p)}
        aux = ca.vertcat(*[by_role[g.role] for g in AUX_GROUPS])  # the order channels.py defines
        return xdot, aux

    ins = [x, S.ref, S.road, p, S.pm, S.pc, S.pe, S.hold]
    in_names = ["x", "ref", "road", "p", "pm", "pc", "pe", "hold"]
    fns = []
    # the stage function returns only xdot; the *_aux twin adds the recorded channels (called only
    # at recorded steps), so the RK stages do not pay for energy and other outputs.  The nominal
    # variant (controller model = plant, y_k = measured y) lets CSE share the dynamics terms.
    for rigid, nominal, nm in ((False, False, "cl_rhs"), (True, False, "cl_rhs_rigid"),
                               (False, True, "cl_rhs_nominal")):
        xdot, aux = closed_loop(rigid, nominal)
        what = "fused closed-loop right-hand side" + (" on the rigid slow plant (8)" if rigid else "")
        if nominal:
            what += (", controller model = plant, y_k = measured, SMIC law on every task row, "
                     "no fast law (pm, w_measured/quasi_static/rigid, w_impedance, w_secondary "
                     "and K_p unused)")
        fns.append(GenFunction(nm, _fn(nm, ins, [xdot], in_names, ["xdot"]), what, hot=True))
        fns.append(GenFunction(nm + "_aux", _fn(nm + "_aux", ins, [xdot, aux], in_names,
                                                ["xdot", "aux"]),
                               what + "; with the recorded channels", hot=True))
    # compensator initialisation Z_c(0) = -F2^-1 (e_dot(0) + F1 e(0)) so that s_c(0) = 0
    pe0, Fn0, f_env0, Qc0 = contact(qx, vx, p)
    ctl0 = controller(qx, vx, ca.SX.zeros(m), ca.SX.zeros(m), f_env0, Qc0, False)
    zc0 = -ca.solve(S.C["F2"], ctl0["ed"] + ca.mtimes(S.C["F1"], ctl0["e"]))
    fns.append(GenFunction("cl_init", _fn("cl_init", ins, [zc0], in_names, ["Zc0"]),
                           "compensator initial state (docs/method.md §1.10)"))

    terms = [
        (f_M, "inertia matrix M(q) of the unconstrained coordinates (CRBA)"),
        (f_nle, "C(q, qd) qd + G(q), unconstrained (RNEA)"),
        (f_G, "gravity generalized force G(q), unconstrained"),
        (f_S, "velocity map S(q): q' = S(q) v"),
        (f_qdot, "q' = S(q) v"),
        (f_Mv, "inertia matrix in the state velocities, S^T M S"),
        (f_nlev, "S^T (M S' v + C q' + G) in the state velocities"),
        (f_Gv, "S^T G"),
        (f_pe, "end-effector position"),
        (f_Jc, "contact Jacobian d p_e / d q"),
        (f_Jcv, "contact Jacobian in the state velocities (d p_e / d q) S"),
        (f_task, "task coordinates x_t(q)"),
        (f_J, "task Jacobian w.r.t. the slow velocities"),
        (f_jdqd, "Jdot v_slow (total derivative along q' = S v)"),
        (f_spring, "base spring + damper generalized force on y"),
        (f_K, "tangent base stiffness K(y - u_r)"),
        (f_E, "total energy T + V_g + V_s (T from the body velocities)"),
        (f_fast, "H11, H12: fast partitions of M_v^-1"),
        (f_mu, "compliance mu = K^-1 and scale eps = mu^(1/2) (symmetric root)"),
        (f_slow, "slow model (8): Mhat and Chat v + Ghat at the given q"),
        (f_zbar, "quasi-static spring force (7')"),
    ]
    if d.emit_coriolis_matrix:
        terms.insert(1, (ca.Function("C", [q, qd, p], [christoffel(M_q, q, qd)],
                                     ["q", "qd", "p"], ["C"]),
                         "Christoffel matrix C(q, qd) (damper excluded)"))
    for f, doc in terms:
        fns.append(GenFunction(f.name(), _fn(f.name(), f.sx_in(), f.call(f.sx_in()),
                                             f.name_in(), f.name_out()), doc))

    fs = FunctionSet(desc=d, functions=fns)
    fs.layouts = {
        "p": d.plant,
        "pc": controller_layout(d),
        "pe": environment_layout(d),
    }
    fs.state_names, fs.state_units = channel_list(STATE_GROUPS, d)
    fs.aux_names, fs.aux_units = channel_list(AUX_GROUPS, d)
    return fs
