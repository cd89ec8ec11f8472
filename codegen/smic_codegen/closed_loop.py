"""The fused closed loop: contact -> SMIC law -> plant in one expression graph per variant.

``cl_rhs`` (flexible plant (1')), ``cl_rhs_rigid`` (the rigid slow plant (8), y locked to the
road input) and ``cl_rhs_nominal`` (controller model = plant, y_k = measured y, SMIC law on
every task row, no fast law: CSE shares every dynamics term between plant and controller) each
return ``xdot``; their ``*_aux`` twins also return the recorded channels in the order of
:data:`smic_codegen.channels.AUX_GROUPS` (called only at recorded steps, so the RK stages do not
pay for the energy, the conditioning and the quasi-static channels).  ``cl_init`` gives
``Z_c(0)`` so that ``s_c(0) = 0``.
"""

from __future__ import annotations

import casadi as ca

from .channels import AUX_GROUPS
from .contact import contact, environment_layout
from .controller import control_law, controller_layout, initial_compensator_state, saturated
from .description import ModelDescription
from .mechanics import ldl_solve
from .schema import Layout
from .terms import GenFunction, ModelTerms, cse_function
from .variants import SPECIALISATIONS, holds_function, specialised_function

#: the inputs of every closed-loop function, in order (the C++ step passes them so)
INPUT_NAMES = ["x", "ref", "road", "p", "pm", "pc", "pe", "hold"]
#: the general stage functions (rigid, nominal), in the core's variant order (model.hpp f_rhs)
STAGE_NAMES = ("cl_rhs", "cl_rhs_rigid", "cl_rhs_nominal")


class Symbols:
    """Named symbolic inputs shared by the functions of one model.

    ``q``, ``qd`` (nq,) coordinates and their rates; ``v`` (nv,) state velocities; ``p``,
    ``pm`` plant and controller-model parameters (entries ``P``, ``Pm``); ``pc`` controller
    (entries ``C``); ``pe`` environment (entries ``E``); ``road`` (3 ny,) ``[u_r, u_r', u_r'']``;
    ``ref`` (4 m,) ``[x_d, x_d', x_d'', F_d]``; ``hold`` (1 + nslow,) ``[w_hold, u_hold]``;
    ``x`` (nq + nv + 2 m,) the state ``[q, v, Z_c, I_s]``.
    """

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

    @property
    def inputs(self) -> list:
        """The closed-loop functions' inputs, in the order of :data:`INPUT_NAMES`."""
        return [self.x, self.ref, self.road, self.p, self.pm, self.pc, self.pe, self.hold]


def _state_parts(d: ModelDescription, x):
    nq, nv, m = d.nq, d.nv, d.m
    return x[:nq], x[nq:nq + nv], x[nq + nv:nq + nv + m], x[nq + nv + m:]


def closed_loop(terms: ModelTerms, S: Symbols, rigid: bool, nominal: bool):
    """``(xdot, aux)`` of one variant: ``xdot`` (nx,), ``aux`` (naux,) in channel order."""
    d = terms.d
    ny = d.ny
    p = S.p
    qx, vx, Zc, Is = _state_parts(d, S.x)
    pe, Fn, f_env, Qc = contact(terms, S.E, qx, vx, p)
    ctl = control_law(terms, S, qx, vx, Zc, Is, f_env, Qc, nominal)
    w_hold, u_hold = S.hold[0], S.hold[1:]
    # actuator saturation (controller.saturation) on the controller's torque, not on an
    # open-loop u_fixed; u_max = inf (off) makes both clips exact identities
    tau_ctl = saturated(S.C, ctl["tau"])
    tau = (1 - w_hold) * tau_ctl + w_hold * u_hold
    road = S.road
    if not rigid:
        Mx = terms.f_Mv(qx, p)
        rhs = (ca.vertcat(-terms.f_spring(qx, vx, road, p), tau) + Qc - terms.f_nlev(qx, vx, p))
        vdot = ldl_solve(Mx, rhs)
    else:
        # rigid slow plant (8): y is locked to the road input
        Mk, Mhat, bias, _ = terms.slow_terms(qx, vx[ny:], road, p)
        Thdd = ldl_solve(Mhat, tau + Qc[ny:] - bias)
        vdot = ca.vertcat(road[2 * ny:], Thdd)
    xdot = ca.vertcat(terms.f_qdot(qx, vx, p), vdot, ctl["Zc_dot"], ctl["Is_dot"])
    E = terms.f_E(qx, vx, road, p)
    by_role = {"end_effector": pe, "contact_force": Fn, "input": tau, "sliding": ctl["s"],
               "error": ctl["e"], "reference": ctl["xd"], "energy": E,
               "sigma_min": ctl["sigma_min"],
               "quasi_static": terms.quasi_static_flexible(qx, Qc[:ny], road, p)}
    aux = ca.vertcat(*[by_role[g.role] for g in AUX_GROUPS])  # the order channels.py defines
    return xdot, aux


def closed_loop_functions(terms: ModelTerms, S: Symbols) -> list[GenFunction]:
    """The hot closed-loop functions (three variants and their ``*_aux`` twins) and ``cl_init``."""
    d = terms.d
    ins = S.inputs
    fns = []
    # the stage function returns only xdot; the *_aux twin adds the recorded channels (called only
    # at recorded steps), so the RK stages do not pay for energy and other outputs.  The nominal
    # variant (controller model = plant, y_k = measured y) lets CSE share the dynamics terms.
    # each variant is a variant group of smic_codegen.sources (a user model's library holds
    # the default group, the others are compiled on first use)
    stages = {}
    for rigid, nominal, nm, group in zip((False, True, False), (False, False, True), STAGE_NAMES,
                                         ("general", "rigid", "nominal")):
        xdot, aux = closed_loop(terms, S, rigid, nominal)
        what = "fused closed-loop right-hand side" + (" on the rigid slow plant (8)" if rigid else "")
        if nominal:
            what += (", controller model = plant, y_k = measured, SMIC law on every task row, "
                     "no fast law (pm, w_measured/quasi_static/rigid, w_impedance, w_secondary "
                     "and K_p unused)")
        stages[nm] = cse_function(nm, ins, [xdot], INPUT_NAMES, ["xdot"])
        fns.append(GenFunction(nm, stages[nm], what, hot=True, lanes=True, group=group))
        # called at recorded steps only: not hot (a unit compiled at the cheaper level)
        fns.append(GenFunction(nm + "_aux", cse_function(nm + "_aux", ins, [xdot, aux],
                                                         INPUT_NAMES, ["xdot", "aux"]),
                               what + "; with the recorded channels", group=group,
                               lanes=True))  # lane form: the samples of W runs per call
    # build-time specialisations of the stage functions (variants.py): a stage function each
    # with its lane form (no *_aux twin: the parent's gives the same values) and its predicate,
    # both in the parent's variant group (held whenever the parent is)
    layout = controller_layout(d)
    group_of = {g.name: g.group for g in fns}
    for sp in SPECIALISATIONS:
        fns.append(GenFunction(sp.name, specialised_function(sp, stages[sp.parent], layout),
                               f"{sp.parent} specialised: {sp.doc}", hot=True, lanes=True,
                               group=group_of[sp.parent]))
        fns.append(GenFunction(sp.holds_name, holds_function(sp, layout),
                               f"1 if pc meets the assumptions of {sp.name}, else 0",
                               group=group_of[sp.parent]))
    # compensator initialisation Z_c(0) = -F2^-1 (e_dot(0) + F1 e(0)) so that s_c(0) = 0
    qx, vx, _, _ = _state_parts(d, S.x)
    pe0, Fn0, f_env0, Qc0 = contact(terms, S.E, qx, vx, S.p)
    ctl0 = control_law(terms, S, qx, vx, ca.SX.zeros(d.m), ca.SX.zeros(d.m), f_env0, Qc0, False)
    zc0 = initial_compensator_state(S.C, ctl0)
    fns.append(GenFunction("cl_init", cse_function("cl_init", ins, [zc0], INPUT_NAMES, ["Zc0"]),
                           "compensator initial state (docs/method.md §1.10)"))
    return fns
