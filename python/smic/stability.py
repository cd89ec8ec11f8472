"""Is ``sim.dt`` near the stability limit of the integrator?  A check before the run.

The stiffest modes of a run are computed from the model at the initial state:

* **base spring** -- the flexible coordinates on their spring and damper,
  ``y'' = -H11 (K y + D y')`` with ``H11`` from the generated ``fast_matrices`` (the y-block of
  M^-1), ``K`` from ``stiffness`` and ``D = d spring / d y'``;
* **contact** -- the environment stiffness ``K_w`` (and damping ``c_w``) through the end
  effector's inverse mass along the surface normal, ``n^T J_c M^-1 J_c^T n`` (not active at
  t = 0 unless in contact, so it is added explicitly);
* **sliding loop** of every task row -- inside the boundary layer
  ``s' = -(k_s / phi) s - beta I_s``, ``I_s' = s``;
* **closed loop at t = 0** -- every eigenvalue of the Jacobian of the fused closed-loop
  right-hand side (``cl_rhs``) at the initial state, by central differences; this also covers
  the compensator, the impedance and any coupling the named modes miss.

For every mode and the chosen integrator the stability limit ``h*`` is the largest step for which
the integrator's amplification does not exceed the exact one by more than a growth factor
``1 + GROWTH`` over the whole run (``t_final``).  For damped modes this is the classical
boundary of the stability region (RK4: ``|lambda dt| <= 2.785`` on the negative real axis and
``2 sqrt 2`` on the imaginary axis; Heun: 2; semi-implicit Euler: ``omega dt < 2`` for an
undamped oscillator, explicit Euler ``|1 + lambda dt| <= 1`` for the controller states).  Heun's
method amplifies undamped modes at every dt (``|R(i y)|^2 = 1 + y^4/4``), so for it the growth
over the run is what limits dt.

:func:`check_dt` warns (:class:`StabilityWarning`) when ``dt > SAFETY_FRACTION * h*`` for any
mode.  The margin is a factor 4 because the limit is computed at one configuration: the inverse
mass and so the contact and base frequencies change along the run, and the sliding law is linear
only inside its boundary layer.  At a quarter of the limit RK4 also keeps the stiffest mode's
amplitude and phase errors per step below about 0.2 %.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from . import _core
from .compile import ensure_functions
from .models import get_model

#: warn when dt exceeds this fraction of the stability limit of a mode
SAFETY_FRACTION = 0.25
#: spurious amplitude growth of a mode over the whole run that still counts as stable
GROWTH = 0.1


class StabilityWarning(UserWarning):
    """``sim.dt`` is near or beyond the integrator's stability limit for a stiff mode."""


@dataclass(frozen=True)
class Mode:
    """A linear mode of the run: ``x' = A x`` with the first ``n_pos`` states positions.

    Attributes
    ----------
    name : str
        What it is, e.g. ``"base spring (y)"``, ``"contact"``, ``"sliding loop of x_e"``.
    A : ndarray (k, k)
        Continuous-time system matrix [1/s].  Semi-implicit Euler updates the other states
        first and the first ``n_pos`` with the new ones (as ``cpp/src/step.cpp`` does).
    n_pos : int
        Number of position states (0 for controller-only modes: explicit Euler).
    states : tuple of str
        Channel names of the states (for the message: which state a mode mostly moves).
    """

    name: str
    A: np.ndarray
    n_pos: int
    states: tuple = ()

    @property
    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    @property
    def frequency(self) -> float:
        """Largest eigenvalue magnitude |lambda| [rad/s]."""
        return float(np.max(np.abs(self.eigenvalues))) if self.A.size else 0.0


@dataclass(frozen=True)
class Limit:
    """Stability limit of one mode for one integrator.

    Attributes
    ----------
    mode : Mode
    integrator : str
    limit : float
        Largest stable step h* [s] (``inf`` if the mode does not limit dt).
    safe : float
        ``SAFETY_FRACTION * limit`` [s]: the largest dt the check does not warn about.
    """

    mode: Mode
    integrator: str
    limit: float
    safe: float


# ----------------------------------------------------------------------- amplification

def _rk_poly(z, stages):
    if stages == 4:
        return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    return 1 + z + z**2 / 2


def _sie_map(A, n_pos, h):
    """Linear map of one semi-implicit Euler step of x' = A x (positions last, as step.cpp)."""
    k = A.shape[0]
    p = slice(0, n_pos)
    z = slice(n_pos, k)
    Azq, Azz = A[z, p], A[z, z]
    Aqq, Aqz = A[p, p], A[p, z]
    Mz = np.hstack([h * Azq, np.eye(k - n_pos) + h * Azz])  # z+ = Mz x
    Mq = np.hstack([np.eye(n_pos) + h * Aqq, np.zeros((n_pos, k - n_pos))]) + h * Aqz @ Mz
    return np.vstack([Mq, Mz])


def _stable(mode, lam, integrator, hs, t_final) -> np.ndarray:
    """For each step in ``hs``: is the numerical amplification within the exact one times
    ``(1 + GROWTH)^(h / t_final)`` (at most 1 + GROWTH over the run)?"""
    hs = np.atleast_1d(np.asarray(hs, dtype=float))
    # at least a few ulps per step: |R| = 1 to rounding on the imaginary axis is not growth
    tol = np.maximum(math.log1p(GROWTH) * hs / t_final, 1e-14)
    if lam.size == 0:
        return np.ones(hs.shape, bool)
    # log of the exact amplification of the fastest-growing mode, at least 0
    log_exact = np.maximum(0.0, hs * float(np.max(lam.real)))
    if integrator == "semi_implicit_euler":
        rho = np.array([np.max(np.abs(np.linalg.eigvals(_sie_map(mode.A, mode.n_pos, h))))
                        for h in hs])
        return np.log(np.maximum(rho, 1e-300)) <= log_exact + tol
    z = hs[:, None] * lam[None, :]
    r = np.abs(_rk_poly(z, 4 if integrator == "rk4" else 2))
    ok = np.log(np.maximum(r, 1e-300)) <= np.maximum(0.0, z.real) + tol[:, None]
    return np.all(ok, axis=1)


def _grid(w, h_max, n):
    return np.geomspace(1e-4 / w, h_max, n)


def stable_up_to(mode: Mode, integrator: str, h: float, t_final: float) -> bool:
    """True if ``mode`` is stable with ``integrator`` for every step up to ``h`` (on a grid)."""
    lam = mode.eigenvalues
    w = float(np.max(np.abs(lam))) if lam.size else 0.0
    if not np.isfinite(w) or w <= 0.0 or h * w <= 1e-4:
        return True
    return bool(np.all(_stable(mode, lam, integrator, _grid(w, h, 24), t_final)))


def stability_limit(mode: Mode, integrator: str, t_final: float) -> float:
    """Largest stable step h* [s] of ``mode`` for ``integrator`` over a run of ``t_final`` s
    (``inf`` if the mode is stable up to ``8 / |lambda|``: it does not limit dt)."""
    lam = mode.eigenvalues
    w = float(np.max(np.abs(lam))) if lam.size else 0.0
    if not np.isfinite(w) or w <= 0.0:
        return math.inf
    grid = _grid(w, 8.0 / w, 64)
    ok = _stable(mode, lam, integrator, grid, t_final)
    if np.all(ok):
        return math.inf
    first_bad = int(np.argmin(ok))
    if first_bad == 0:
        return 0.0
    good, bad = grid[first_bad - 1], grid[first_bad]
    for _ in range(30):
        mid = 0.5 * (good + bad)
        if _stable(mode, lam, integrator, mid, t_final)[0]:
            good = mid
        else:
            bad = mid
    return float(good)


# ----------------------------------------------------------------------- the modes

def _second_order(name, Kmat, Dmat):
    n = Kmat.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Kmat, -Dmat]])
    return Mode(name, A, n)


def _initial_inputs(model, run):
    """Core inputs of the closed-loop functions at t = 0 (as cpp/src/data.cpp evaluates them)."""
    m, ny, nq, nv = model.m, model.ny, model.nq, model.nv
    ref = np.concatenate([run.ref_x0, run.ref_v0, np.zeros(m), run.F_d])
    road = np.zeros(3 * ny)
    if run.road_t0 <= 0.0:
        if run.road_kind == _core.RoadKind.STEP:
            road[:ny] = run.road_amp
        elif run.road_kind == _core.RoadKind.SINE:  # u = 0, u' = A w
            road[ny:2 * ny] = run.road_amp * 2 * math.pi * run.road_freq
    hold = np.zeros(1 + model.nslow)
    if run.control == _core.ControlMode.FIXED:
        hold[0], hold[1:] = 1.0, run.u_fixed
    x = np.concatenate([run.x0, np.zeros(2 * m)])
    args = (ref, road, run.p, run.pm, run.pc, run.pe, hold)
    x[nq + nv:nq + nv + m] = model.evaluate("cl_init", x, *args)[0][:, 0]
    return x, args


def modes(cfg, run) -> list[Mode]:
    """The stiff modes of the run ``cfg`` at its initial state (see the module docstring).

    Parameters
    ----------
    cfg : Config
    run : RunInputs
        ``smic.prepare(cfg)``: the core inputs of the run (this module sits below
        :mod:`smic.simulate` and never prepares a run itself).
    """
    model = get_model(cfg.model)
    nq, nv, ny = model.nq, model.nv, model.ny
    q0, v0 = run.x0[:nq], run.x0[nq:]
    road0 = np.zeros(3 * ny)
    out = []
    if cfg.sim.plant == "flexible":
        H11 = model.evaluate("fast_matrices", q0, run.p)[0]
        K = model.evaluate("stiffness", q0, road0, run.p)[0]
        D = np.zeros((ny, ny))
        for j in range(ny):  # damper: d spring / d y'
            dv = np.zeros(nv)
            dv[j] = 1e-6
            D[:, j] = (model.evaluate("spring", q0, v0 + dv, road0, run.p)[0][:, 0]
                       - model.evaluate("spring", q0, v0 - dv, road0, run.p)[0][:, 0]) / 2e-6
        out.append(_second_order(f"base spring ({', '.join(model.flexible)})", H11 @ K, H11 @ D))
    surf = cfg.environment.surface
    if surf.enabled and surf.stiffness > 0:
        n = np.array(surf.normal)
        # in the state velocities when the model has them (quasi-velocities: M_v = S^T M S)
        vel = "M_v" in model.functions and "contact_jacobian_v" in model.functions
        Mq = model.evaluate("M_v" if vel else "M", q0, run.p)[0]
        J = model.evaluate("contact_jacobian_v" if vel else "contact_jacobian", q0, run.p)[0]
        inv_mass = float(n @ J @ np.linalg.pinv(Mq) @ J.T @ n)
        if np.isfinite(inv_mass) and inv_mass > 0:
            out.append(_second_order("contact (environment.surface.stiffness through the end "
                                     "effector's inverse mass)",
                                     np.array([[surf.stiffness * inv_mass]]),
                                     np.array([[surf.damping * inv_mass]])))
    c = cfg.controller
    if c.law == "smic":
        for i, row in enumerate(model.task_rows):
            a = c.k_s[i] / c.phi[i]
            out.append(Mode(f"sliding loop of task row {row} (controller.k_s / controller.phi, "
                            f"controller.beta)", np.array([[-a, -c.beta[i]], [1.0, 0.0]]), 0))
    # the whole closed loop, linearised at t = 0: the stage function the run calls (the same
    # math whichever variant the run selects; a user model's missing variant compiles now)
    fname = _core.stage_functions(run.options)[0]
    model = ensure_functions(cfg.model, [fname])
    x, args = _initial_inputs(model, run)
    nx = x.size
    A = np.empty((nx, nx))
    for j in range(nx):
        h = 1e-6 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        A[:, j] = (model.evaluate(fname, xp, *args)[0][:, 0]
                   - model.evaluate(fname, xm, *args)[0][:, 0]) / (2 * h)
    if np.all(np.isfinite(A)):
        if cfg.sim.plant == "rigid":  # y is locked: drop its rows and columns
            keep = [i for i in range(nx) if not (i < ny or nq <= i < nq + ny)]
            A = A[np.ix_(keep, keep)]
            npos = nq - ny
        else:
            npos = nq
        names = model.channels[:nx]
        if cfg.sim.plant == "rigid":
            names = tuple(names[i] for i in keep)
        out.append(Mode("closed loop linearised at t = 0", A, npos, tuple(names)))
    return out


def stability_limits(cfg, run) -> list[Limit]:
    """Stability limit of every mode of :func:`modes` for ``cfg.sim.integrator``, smallest first."""
    integ, tf = cfg.sim.integrator, cfg.sim.t_final
    out = []
    for mode in modes(cfg, run):
        h = stability_limit(mode, integ, tf)
        out.append(Limit(mode, integ, h, SAFETY_FRACTION * h))
    return sorted(out, key=lambda lim: lim.limit)


def _describe(mode: Mode) -> str:
    lam, vec = np.linalg.eig(mode.A)
    i = int(np.argmax(np.abs(lam)))
    w = abs(lam[i])
    zeta = -lam[i].real / w + 0.0 if w > 0 else 0.0  # + 0.0: no "-0"
    where = ""
    if mode.states:
        where = f", mostly {mode.states[int(np.argmax(np.abs(vec[:, i])))]}"
    return (f"{mode.name} (|lambda| = {w:.4g} rad/s = {w / (2 * math.pi):.4g} Hz, damping "
            f"ratio {zeta:.3g}{where})")


def check_dt(cfg, run, stacklevel=2) -> list[Limit]:
    """Warn with :class:`StabilityWarning` if ``cfg.sim.dt`` exceeds the safe step of a mode.

    Returns the limits of the modes that make it warn (smallest first; empty when dt is safe).
    Never raises for a valid configuration: if the modes cannot be formed (matrices not finite
    at the initial state) there is no warning.
    """
    dt, integ, tf = cfg.sim.dt, cfg.sim.integrator, cfg.sim.t_final
    try:
        with np.errstate(all="ignore"):
            # fast path: is every mode stable up to dt / SAFETY_FRACTION?
            h_test = dt / SAFETY_FRACTION
            bad = [m for m in modes(cfg, run) if not stable_up_to(m, integ, h_test, tf)]
            limits = sorted((Limit(m, integ, h, SAFETY_FRACTION * h) for m in bad
                             for h in [stability_limit(m, integ, tf)]), key=lambda x: x.limit)
    except (np.linalg.LinAlgError, FloatingPointError, ValueError):
        return []
    if limits:
        lim = limits[0]
        extra = ""
        if integ == "heun" and np.any(np.abs(lim.mode.eigenvalues.real)
                                      < 1e-9 * lim.mode.frequency):
            extra = " (Heun's method amplifies undamped modes at every step; 'rk4' does not)"
        warnings.warn(
            f"sim.dt = {dt:g} s is {dt / lim.limit:.0%} of the {integ} stability limit "
            f"{lim.limit:.3g} s of the {_describe(lim.mode)}{extra}; the largest safe dt is "
            f"{lim.safe:.3g} s ({SAFETY_FRACTION:g} of the limit). Reduce sim.dt.",
            StabilityWarning, stacklevel=stacklevel)
    return limits
