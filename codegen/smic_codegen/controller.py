"""The SMIC law (docs/method.md §1.10): slow sliding-mode impedance law, fast law, compensator.

One evaluation of the controller at a measured state, as CasADi expressions: the configuration
the slow law is evaluated at (§1.8, [D-6]), the task error (angle rows wrapped), the sliding
surface (14) with its boundary layer (19)–(20), the sliding law (23) or the classical
impedance law, the damped least-squares inverse (24) with the null-space terms [D-2], [D-3],
the inverse slow model (25') with contact-force compensation [D-1], the fast law (26)/(27)
and the compensator (15).  Every gain and switch is an entry of ``pc``
(:func:`controller_layout`), so variants need no regeneration.
"""

from __future__ import annotations

import casadi as ca

from .conditioning import sigma_min_primary
from .description import ModelDescription
from .mechanics import ldl_solve
from .perturbation import fast_matrices, sqrtm_spd
from .schema import Layout, Param
from .terms import ModelTerms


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
            Param("u_max", (ns,), 1e300, "N or N*m",
                  "saturation |u| <= u_max of the applied input (controller.saturation; off: inf)"),
        ],
    )


def _fast_law(terms: ModelTerms, C, y, vv, road, Mk, nlek, Thdd, Qc1, Pm):
    """The two terms of the fast law (26)/(27), ``Kp_eta eta`` and ``Kp_ydot H12^T (y' - u_r')``,
    each (nslow,), subtracted from the slow law's torque."""
    ny = terms.d.ny
    ur = road[:ny]
    H11k, H12k = fast_matrices(Mk, ny)
    fs_k, K_y, _ = terms.f_fs(y - ur, Pm)
    Z1 = fs_k
    Zbar1 = terms.quasi_static_force(Mk, nlek, Thdd, road, Qc1)
    dyd = vv[:ny] - road[ny:2 * ny]
    Z2 = ca.mtimes(sqrtm_spd(K_y), dyd)  # eps^-1 (y' - u_r') with eps^-1 = K^(1/2)
    eta = ca.vertcat(Z1 - Zbar1, Z2)
    return ca.mtimes(C["Kp_eta"], eta), ca.mtimes(C["Kp_ydot"], ca.mtimes(H12k.T, dyd))


def control_law(terms: ModelTerms, S, qv, vv, Zc, Is, f_env, Qc, nominal: bool) -> dict:
    """The SMIC law, one evaluation (docs/method.md §1.10).

    Parameters
    ----------
    terms : ModelTerms
    S : object
        The shared symbols (:class:`smic_codegen.closed_loop.Symbols`): ``p``, ``pm``, the
        controller entries ``C``, ``ref`` (4 m,), ``road`` (3 ny,).
    qv, vv : SX (nq,), (nv,)
        Measured coordinates and state velocities.
    Zc, Is : SX (m,)
        Compensator state and integral of the sliding variable.
    f_env : SX (dim_ee,)
        Measured contact force on the environment [N].
    Qc : SX (nv,)
        Its generalized force on the robot.
    nominal : bool
        The controller's model is the plant's (pm = p) and y_k is the measured y, so CSE shares
        the dynamics terms of plant and controller (the fast path); SMIC law on every task
        row, no fast law.

    Returns
    -------
    dict
        ``tau`` (nslow,) the commanded generalized force; ``s``, ``e``, ``ed``, ``xd`` (m,);
        ``Zc_dot``, ``Is_dot`` (m,) the compensator rates; ``sigma_min`` () the conditioning
        of the primary task rows (only the recorded twins output it).
    """
    d = terms.d
    ny, ns, m = d.ny, d.nslow, d.m
    force_map = ca.DM(d.force_map)
    angle_mask = [1.0 if i in d.angle_rows else 0.0 for i in range(m)]
    C = S.C
    Pm = S.p if nominal else S.pm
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
        fs_m, K_m_y, _ = terms.f_fs(y - ur, Pm)
        G1 = terms.f_Gv(qv, Pm)[:ny]
        y_qs = y - ldl_solve(K_m_y, fs_m + G1 - Qc[:ny])
        yk = C["w_measured"] * y + C["w_quasi_static"] * y_qs + C["w_rigid"] * ur
    qk = ca.vertcat(yk, Th)
    # task error and sliding surface (14), (19), (20)
    Jk = terms.f_J(qk, Pm)
    e = terms.f_task(qk, Pm) - xd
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
    jd = terms.f_jdqd(qk, vk, Pm)
    # task rows may be demoted to the null space (w_secondary = 1), e.g. model 1's x_b row
    # for the 2x3 end-effector task of docs/method.md §2.5 [D-2]; primary rows use the SMIC law
    w_sec = ca.SX.zeros(m) if nominal else C["w_secondary"]
    w_pri = 1 - w_sec
    Jp = ca.mtimes(ca.diag(w_pri), Jk)
    # damped least squares (24) on the primary rows: J# v = J^T (J J^T + k_m I)^-1 v;
    # demoted rows have zero Jacobian rows and get a unit diagonal so the solve stays SPD
    JJt = ca.mtimes(Jp, Jp.T) + C["k_m"] * ca.SX.eye(m) + ca.diag(w_sec)
    Thdd = -ca.mtimes(Jp.T, ldl_solve(unreachable_rows_unit(JJt), w_pri * (L + jd)))
    # null space of the primary task: P = I - J+ J (exact pseudo-inverse).  It carries the
    # demoted rows' tracking (their own impedance gains) and the damping K_N of the
    # self-motion [D-3]; evaluated only where a null space exists (if_else selects, so a
    # singular J J^T of a square task cannot leak NaN)
    a_sec = w_sec * (xddd - ca.mtimes(C["Mm_inv_Bm"], ed) - ca.mtimes(C["Mm_inv_Km"], e) - jd)
    nu = ca.mtimes(Jk.T, a_sec) - C["K_N"] * Thd
    # (I - J+ J) nu as a vector solve (no projector matrix)
    Pnu = nu - ca.mtimes(Jp.T, ldl_solve(unreachable_rows_unit(ca.mtimes(Jp, Jp.T)
                                                               + ca.diag(w_sec)),
                                           ca.mtimes(Jp, nu)))
    if ns > m:
        Thdd = Thdd + Pnu
    else:
        Thdd = Thdd + ca.if_else(ca.sum1(w_sec) > 0, Pnu, ca.SX.zeros(ns))
    # slow law (25'): inverse slow model, plus contact-force compensation [D-1]
    Mk, Mhat, bias, nlek = terms.slow_terms(qk, Thd, road, Pm)
    tau_slow = ca.mtimes(Mhat, Thdd) + bias + C["w_comp"] * ca.mtimes(Jk.T, F)
    # fast law (26) / (27); the nominal variant has none (K_p = 0 is the default [D-4])
    tau = tau_slow
    if not nominal:
        on_eta, on_ydot = _fast_law(terms, C, y, vv, road, Mk, nlek, Thdd, Qc[:ny], Pm)
        tau = tau - on_eta - on_ydot
    # compensator (15)
    Zc_dot = (ca.mtimes(C["A"], Zc) + ca.mtimes(C["K1"], e) + ca.mtimes(C["K2"], ed)
              + ca.mtimes(C["K3"], ef))
    # conditioning of the primary task rows for the recorder's DLS check (only the *_aux
    # twins output it, so the stage functions do not compute it)
    sigma = sigma_min_primary(Jk, w_sec)
    return dict(tau=tau, s=s, e=e, ed=ed, Zc_dot=Zc_dot, Is_dot=s, xd=xd, sigma_min=sigma)


def unreachable_rows_unit(A: ca.SX) -> ca.SX:
    """``A`` (a positive semi-definite ``J J^T + ...``) with a unit diagonal entry where its
    diagonal is exactly zero.

    A zero diagonal entry of a PSD matrix has a zero row and column: a task row whose Jacobian
    row is zero (a straight arm's radial row, with ``k_m = 0``), a direction no joint motion
    reaches.  The unit entry makes the solve regular there and leaves the other rows' solution
    as it is, and ``J^T x`` gets nothing from the zero row: the law holds that row's pose
    instead of dividing by zero.  Everywhere else the entry gains ``+ 0.0``, bit for bit the
    value it had.
    """
    n = A.shape[0]
    return A + ca.diag(ca.vertcat(*[A[i, i] == 0 for i in range(n)]))


def initial_compensator_state(C, ctl: dict):
    """``Z_c(0) = -F2^-1 (e_dot(0) + F1 e(0))``, so that ``s_c(0) = 0`` (docs/method.md §1.10).

    ``C`` the controller entries, ``ctl`` a :func:`control_law` evaluated with ``Z_c = 0``;
    returns SX (m,).  Shared by ``cl_init`` and the exported controller (one formula).
    """
    return -ca.solve(C["F2"], ctl["ed"] + ca.mtimes(C["F1"], ctl["e"]))


def saturated(C, tau):
    """The controller's torque after the actuator saturation ``|u| <= u_max``
    (controller.saturation; ``u_max = inf``, off, makes both clips exact identities), SX
    (nslow,).  Shared by the closed loop and the exported controller (one formula)."""
    u_max = C["u_max"]
    return ca.fmin(ca.fmax(tau, -u_max), u_max)
