"""The closed loop that a config runs, linearised exactly, and its modes.

:func:`linearize` takes the closed-loop right-hand side that the run of a config calls -- plant,
contact, SMIC law, fast law, compensator, in the variant the core selects for it
(``_core.stage_functions``) -- as a CasADi expression graph rebuilt from the model's own
description (``Model.spec``, the same graph the generated C was emitted from), and returns its
Jacobian ``A = d xdot / d x`` with respect to the whole state ``x = [q, v, Z_c, I_s]``,
differentiated symbolically (no finite differences), at an operating point of the run:

* ``"contact"`` -- the in-contact operating point at the end of the run (``sim.t_final``), where
  the force has settled.  When the reference and the road input are at rest there, the state is
  refined by Newton's method on ``xdot(x) = 0`` into the in-contact **equilibrium** defined by
  the config's F_d, surface and reference stop; when a task row still moves (a vehicle that
  drives on), it is a frozen-time linearisation on the trajectory and says so.
* ``"free"`` -- the free-motion operating point at ``t = 0``, before contact.
* a time ``t`` [s] of the run (not inside a reference blend).

Inside the boundary layer (``|s| < phi``) the saturation of the sliding law is linear, so ``A`` is
the loop the run performs for small deviations.  The eigenvalues of ``A`` are the closed-loop
modes; each is labelled by the **kinetic-energy share** of every coordinate in its mode shape
(``Re(conj(v_i) (M_v v)_i) / (v^H M_v v)`` for the velocity part ``v``, a sum of joules, so
metres and radians are compared fairly), or as a controller-state mode when it moves no mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _core
from .exceptions import ConfigError, SimulationError
from .models import Model, get_model

#: the operating points :func:`linearize` knows by name
POINTS = ("contact", "free")
#: |Re lambda| below this [1/s] is a neutral mode (a coordinate no force holds, e.g. a drift)
NEUTRAL_RATE = 1e-6
#: Newton's method on xdot(x) = 0: iterations and the relative residual that counts as converged
NEWTON_STEPS, NEWTON_TOL = 30, 1e-11
#: a mode whose kinetic energy is below this fraction of the largest mode's moves no mass
MECHANICAL_FLOOR = 1e-10

_JACOBIANS: dict = {}


@dataclass(frozen=True)
class ClosedLoopMode:
    """One eigenvalue of the linearised closed loop and its mode shape.

    Attributes
    ----------
    eigenvalue : complex
        ``lambda`` [1/s]; one of a complex pair is listed (the one with ``Im >= 0``).
    damping : float
        ``zeta = -Re(lambda) / |lambda|`` (1 for a real decaying mode, < 0 unstable).
    frequency : float
        Natural frequency ``|lambda| / (2 pi)`` [Hz].
    time_constant : float
        ``1 / -Re(lambda)`` [s] (inf for a neutral mode, negative for an unstable one).
    shares : dict
        Velocity coordinate -> share of the mode's kinetic energy (sums to 1; the modal
        kinetic-energy distribution ``Re(conj(v_i) (M_v v)_i) / v^H M_v v``, an entry slightly
        negative or above 1 where the inertia couples coordinates); empty for a mode that
        moves no mass.
    state : str
        For a mode that moves no mass: the state channel it is largest in (a position no
        force holds, e.g. a nonholonomic base's position, or a controller state ``zc.*`` /
        ``is.*``); else empty.
    """

    eigenvalue: complex
    damping: float
    frequency: float
    time_constant: float
    shares: dict = field(default_factory=dict)
    state: str = ""

    @property
    def label(self) -> str:
        """``"mostly y (83 %)"``, ``"y 52 %, theta1 40 %"`` or ``"no mass moves: <state>"``."""
        if not self.shares:
            return f"no mass moves: {self.state}"
        pos = {k: max(v, 0.0) for k, v in self.shares.items()}  # coupling terms clipped
        norm = sum(pos.values()) or 1.0
        top = sorted(((k, v / norm) for k, v in pos.items()), key=lambda kv: -kv[1])
        if top[0][1] >= 0.6:
            return f"mostly {top[0][0]} ({100 * top[0][1]:.0f} %)"
        return ", ".join(f"{k} {100 * v:.0f} %" for k, v in top[:3] if v >= 0.05)

    @property
    def neutral(self) -> bool:
        """A mode neither decaying nor growing (``|Re lambda| < NEUTRAL_RATE``)."""
        return abs(self.eigenvalue.real) < NEUTRAL_RATE


@dataclass(frozen=True)
class Linearization:
    """The closed loop of a run linearised at one operating point: ``dx' = A dx``.

    Attributes
    ----------
    A : ndarray, shape (nx, nx)
        Jacobian of the closed-loop right-hand side with respect to the state.
    x : ndarray, shape (nx,)
        The operating point ``[q, v, Z_c, I_s]``.
    inputs : tuple of ndarray
        The other inputs of the closed-loop function at the point (``ref, road, p, pm, pc, pe,
        hold``, the order of ``smic_codegen.closed_loop.INPUT_NAMES``).
    state_names : tuple of str
        Channel name of every state component.
    point : str
        ``"contact"``, ``"free"`` or ``"t = <time> s"``.
    time : float
        Time of the run at the point [s].
    function : str
        The stage function the run calls (its parent variant is differentiated).
    equilibrium : bool
        True when ``x`` solves ``xdot(x) = 0`` (Newton converged); False for a frozen-time point
        of a trajectory (a moving reference).
    residual : float
        ``|xdot(x)|`` at the point (inf-norm, state units per second).
    note : str
        What kind of point it is, in words.
    modes : tuple of ClosedLoopMode
        Slowest first (largest real part first).
    """

    A: np.ndarray
    x: np.ndarray
    inputs: tuple
    state_names: tuple
    point: str
    time: float
    function: str
    equilibrium: bool
    residual: float
    note: str
    modes: tuple

    @property
    def eigenvalues(self) -> np.ndarray:
        """Every eigenvalue of ``A`` (complex, shape (nx,))."""
        return np.linalg.eigvals(self.A)

    @property
    def stable(self) -> bool:
        """No mode grows (neutral modes allowed: a coordinate no force holds)."""
        return all(md.eigenvalue.real < NEUTRAL_RATE for md in self.modes)

    @property
    def slowest(self) -> ClosedLoopMode:
        """The slowest decaying mode (neutral modes skipped)."""
        decaying = [md for md in self.modes if md.eigenvalue.real <= -NEUTRAL_RATE]
        return decaying[0] if decaying else self.modes[0]

    @property
    def min_damping(self) -> float:
        """The smallest damping ratio of a decaying mode."""
        return min(md.damping for md in self.modes if md.eigenvalue.real <= -NEUTRAL_RATE)

    def to_dict(self) -> dict:
        """A JSON-ready summary (no matrices)."""
        return {"point": self.point, "time": self.time, "function": self.function,
                "equilibrium": self.equilibrium, "residual": self.residual, "note": self.note,
                "stable": self.stable, "min_damping": self.min_damping,
                "modes": [{"eigenvalue": [md.eigenvalue.real, md.eigenvalue.imag],
                           "damping": md.damping, "frequency_hz": md.frequency,
                           "time_constant_s": md.time_constant, "label": md.label,
                           "shares": md.shares} for md in self.modes]}

    def __str__(self) -> str:
        head = (f"closed loop linearised at {self.point} (t = {self.time:.4g} s, {self.function}"
                f"): {self.note}; {'stable' if self.stable else 'UNSTABLE'}, "
                f"min damping {self.min_damping:.3f}")
        rows = [f"  {'Re lambda [1/s]':>16} {'Im [rad/s]':>12} {'f [Hz]':>9} {'zeta':>7}  shape"]
        for md in self.modes:
            lam = md.eigenvalue
            rows.append(f"  {lam.real:16.5g} {lam.imag:12.5g} {md.frequency:9.4g} "
                        f"{md.damping:7.3f}  {md.label}")
        return "\n".join([head, *rows])


# ------------------------------------------------------------------------- the symbolic loop
def _parent_variant(function: str) -> str:
    """The general stage function a (possibly specialised) stage function computes."""
    from smic_codegen.closed_loop import STAGE_NAMES
    from smic_codegen.variants import SPECIALISATIONS

    parents = {sp.name: sp.parent for sp in SPECIALISATIONS}
    name = parents.get(function, function)
    if name not in STAGE_NAMES:
        raise ValueError(f"{function!r} is no closed-loop stage function ({STAGE_NAMES})")
    return name


def closed_loop_jacobian(model: Model, function: str):
    """CasADi function ``(x, ref, road, p, pm, pc, pe, hold) -> (xdot, d xdot / d x)`` of the
    stage function ``function`` of ``model``, from its description (memoised by content)."""
    variant = _parent_variant(function)
    key = (model.name, model.content_hash, variant)
    f = _JACOBIANS.get(key)
    if f is None:
        import casadi as ca
        from smic_codegen.closed_loop import Symbols, closed_loop
        from smic_codegen.spec_model import SpecDescription
        from smic_codegen.terms import ModelTerms

        d = SpecDescription(model.spec)
        S = Symbols(d)
        xdot, _ = closed_loop(ModelTerms(d, S), S, rigid=variant == "cl_rhs_rigid",
                              nominal=variant == "cl_rhs_nominal")
        f = ca.Function(f"{variant}_jacobian", S.inputs, [xdot, ca.jacobian(xdot, S.x)])
        if len(_JACOBIANS) >= 16:
            _JACOBIANS.clear()
        _JACOBIANS[key] = f
    return f


def clear_cache() -> None:
    """Forget the symbolic closed loops built so far."""
    _JACOBIANS.clear()


def _eval(f, x, inputs):
    xdot, A = f(x, *inputs)
    return np.array(xdot).ravel(), np.array(A)


# ------------------------------------------------------------------------- operating points
def _inputs_at(model: Model, run, r, k: int) -> tuple:
    """The closed-loop inputs at recorded sample ``k`` of the run ``r`` (as the core forms them).

    The position reference is the recorded ``xd.<row>`` channel; its rate is the initial rate
    plus every velocity blend finished by then and its acceleration zero, which holds only
    outside the blends (checked).
    """
    m, ny = model.m, model.ny
    t = float(r.time[k])
    blends = np.asarray(run.blends, dtype=float).reshape(-1, 5)
    vd = np.array(run.ref_v0, dtype=float)
    for row, t0, dv, T, kind in blends:
        if t0 < t < t0 + T:
            raise ValueError(f"t = {t:g} s is inside a reference blend of task row "
                             f"{model.task_rows[int(row)]} ({t0:g} .. {t0 + T:g} s): "
                             "choose a time outside it")
        if kind == 0 and t >= t0 + T:
            vd[int(row)] += dv
    xd = np.array([r[model.channel("reference", row)][k] for row in model.task_rows])
    ref = np.concatenate([xd, vd, np.zeros(m), np.asarray(run.F_d, dtype=float)])
    road = np.zeros(3 * ny)
    if t >= run.road_t0 and ny:
        amp = np.asarray(run.road_amp, dtype=float)
        if run.road_kind == _core.RoadKind.STEP:
            road[:ny] = amp
        elif run.road_kind == _core.RoadKind.SINE:
            w = 2 * math.pi * run.road_freq
            ph = w * (t - run.road_t0)
            road = np.concatenate([amp * math.sin(ph), amp * w * math.cos(ph),
                                   -amp * w * w * math.sin(ph)])
    hold = np.zeros(1 + model.nslow)
    if run.control == _core.ControlMode.FIXED:
        hold[0], hold[1:] = 1.0, run.u_fixed
    return (ref, road, run.p, run.pm, run.pc, run.pe, hold), bool(np.any(vd != 0.0)), (
        run.road_kind == _core.RoadKind.SINE and t >= run.road_t0)


def _newton(f, x, inputs, frozen) -> tuple[np.ndarray, bool]:
    """``xdot(x) = 0`` by Newton's method (least-squares steps: neutral directions stay put);
    the components ``frozen`` (a locked plant's y) are not moved."""
    free = np.setdiff1d(np.arange(x.size), frozen)
    scale = max(1.0, float(np.max(np.abs(x))))
    for _ in range(NEWTON_STEPS):
        xdot, A = _eval(f, x, inputs)
        if np.max(np.abs(xdot)) <= NEWTON_TOL * scale:
            return x, True
        dx = np.linalg.lstsq(A[:, free], -xdot, rcond=None)[0]
        if not np.all(np.isfinite(dx)):
            return x, False
        x = x.copy()
        x[free] += dx
    xdot, _ = _eval(f, x, inputs)
    return x, bool(np.max(np.abs(xdot)) <= NEWTON_TOL * scale)


def _kinetic_energies(model: Model, x, inputs, vec) -> np.ndarray:
    """Per velocity coordinate, its part ``Re(conj(v_i) (M_v v)_i) / 2`` of the kinetic energy
    ``v^H M_v v / 2`` of the mode shape's velocity part ``v`` (the modal kinetic-energy
    distribution of structural dynamics) [J per unit amplitude^2]: in joules, so metres and
    radians compare; an entry may be slightly negative where the inertia couples coordinates."""
    nq, nv = model.nq, model.nv
    fn = "M_v" if "M_v" in model.functions else "M"
    Mv = model.evaluate(fn, x[:nq], inputs[2])[0]
    v = vec[nq:nq + nv]
    return 0.5 * np.real(np.conj(v) * (Mv @ v))


def _modes(model: Model, A, x, inputs, keep, names) -> tuple:
    lam, vecs = np.linalg.eig(A)
    full = np.zeros((x.size, vecs.shape[1]), dtype=complex)
    full[keep] = vecs
    listed = [i for i, li in enumerate(lam) if li.imag >= -1e-12 * max(1.0, abs(li))]
    shapes = [full[:, i] / max(np.max(np.abs(full[:, i])), 1e-300) for i in listed]
    energies = [_kinetic_energies(model, x, inputs, v) for v in shapes]
    top = max((float(e.sum()) for e in energies), default=0.0)
    kept = set(int(k) for k in keep)
    modes = []
    for i, vec, e in zip(listed, shapes, energies):
        li = lam[i]
        mag = abs(li)
        total = float(e.sum())
        if total > MECHANICAL_FLOOR * top and total > 0:
            shares = {c: float(ei / total) for k, (c, ei) in enumerate(zip(model.velocities, e))
                      if model.nq + k in kept}  # a locked plant's y is no coordinate here
        else:  # moves no mass: a position no force holds, or the controller's states
            shares = {}
        modes.append(ClosedLoopMode(
            complex(li.real, abs(li.imag)), float(-li.real / mag) if mag > 0 else 0.0,
            float(mag / (2 * math.pi)),
            float(-1.0 / li.real) if abs(li.real) >= NEUTRAL_RATE else math.inf, shares,
            "" if shares else names[int(np.argmax(np.abs(vec[keep])))]))
    modes.sort(key=lambda md: -md.eigenvalue.real)
    return tuple(modes)


def linearize(config, point="contact", *, result=None) -> Linearization:
    """The closed loop of ``config`` linearised at an operating point.

    Parameters
    ----------
    config : Config
        A validated config with its gains (an ``"auto"`` config goes through
        :func:`smic.design` first).
    point : {"contact", "free"} or float
        ``"contact"``: the in-contact point at the end of the run (an equilibrium when the
        reference and road rest there); ``"free"``: ``t = 0``; a float: the recorded sample
        nearest to that time [s].
    result : SimResult, optional
        The run of ``config`` if it is already at hand (else it is simulated here).

    Returns
    -------
    Linearization

    Raises
    ------
    ConfigError
        An unknown point, or ``"contact"`` for a run that never touches a surface.
    SimulationError
        The run fails before the point.
    """
    from .simulate import prepare, simulate

    if config.controller.gains == "auto":  # smic.design sits above this module and calls it
        raise ConfigError("linearize: controller.gains = 'auto' is not designed yet: "
                          "cfg, report = smic.design(cfg), then smic.linearize(cfg)")
    if not (point in POINTS or (isinstance(point, (int, float)) and not isinstance(point, bool)
                                and math.isfinite(point))):
        raise ConfigError(f"linearize: point = {point!r}: expected one of {POINTS} or a time "
                          "[s] of the run")
    model = get_model(config.model)
    run = prepare(config)
    r = result if result is not None else simulate(config, on_error="return")
    if not r.success and point != "free":
        raise SimulationError(f"linearize: the run of {config.name or config.model} failed "
                              f"before the {point} point: {r.message}")
    if point == "free":
        k = 0
    elif point == "contact":
        f = r[model.channel("contact_force")]
        if not np.any(f > 0.0):
            raise ConfigError(f"linearize: the run of {config.name or config.model} never "
                              "touches a surface (f.contact = 0 throughout): no contact point; "
                              "use point='free' or a time")
        k = len(r.time) - 1
    else:
        k = int(np.argmin(np.abs(r.time - float(point))))
    function = _core.stage_functions(run.options)[0]
    jac = closed_loop_jacobian(model, function)
    nx = model.nq + model.nv + 2 * model.m
    x = np.array([r[c][k] for c in model.channels[:nx]])
    inputs, moving, rolling = _inputs_at(model, run, r, k)
    rigid = config.sim.plant == "rigid"
    locked = np.array([i for i in range(nx) if rigid and (i < model.ny or
                                                          model.nq <= i < model.nq + model.ny)],
                      dtype=int)
    equilibrium = False
    if point == "contact" and not moving and not rolling:
        x, equilibrium = _newton(jac, x, inputs, locked)
    xdot, A = _eval(jac, x, inputs)
    keep = np.setdiff1d(np.arange(nx), locked)
    A = A[np.ix_(keep, keep)]
    if equilibrium:
        note = "the in-contact equilibrium (Newton on xdot = 0)"
    elif point == "contact":
        why = "the reference still moves" if moving else (
            "the road input still moves" if rolling else "Newton did not converge")
        note = f"a frozen-time point of the trajectory ({why})"
    else:
        note = "the initial state (free motion)" if point == "free" else \
            "a frozen-time point of the trajectory"
    label = point if point in POINTS else f"t = {float(r.time[k]):g} s"
    return Linearization(
        A=A, x=x, inputs=inputs, state_names=tuple(model.channels[i] for i in keep),
        point=label, time=float(r.time[k]), function=function, equilibrium=equilibrium,
        residual=float(np.max(np.abs(xdot[keep]))), note=note,
        modes=_modes(model, A, x, inputs, keep, tuple(model.channels[i] for i in keep)))
