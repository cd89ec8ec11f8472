"""Automatic SMIC design for any model: the time scales from the model, the gains from them.

``smic.design(config) -> (config, report)`` (and ``controller.gains = "auto"`` in a config, which
``smic run`` and ``smic.sweep`` resolve with it) chooses every gain of the ``[controller]``
section that the config does not give, from the model at the initial configuration:

1. **Fast modes** (docs/method.md §1.5, §1.9).  The flexible block at the static equilibrium of
   ``sim.q0``: the generalised eigenproblem ``K_eff phi = omega^2 M_f phi`` with
   ``K_eff = K + dG1/dy`` (spring and gravity stiffness, generated ``stiffness`` and
   ``gravity_stiffness``) and two inertias, ``M_f = H11^-1`` (arm free, the fast model (12)) and
   ``M_f = M11`` (arm held by the slow loop), each also in contact, where the surface adds
   ``J_cy^T n K_w n^T J_cy``.  ``omega_f`` is the slowest of them.
2. **Slow loop below the fast modes by a stated margin**: the sliding bandwidth
   ``omega_s = omega_f / margin`` (capped by the integrator: the boundary-layer modes stay at
   ``SAFETY_FRACTION`` of the stability limit at ``sim.dt``, :mod:`smic.stability`); the
   impedance at half of it, ``omega_m = omega_s / 2`` on free rows and
   ``omega_c = sqrt((K_m + K_f K_w) / M_m) = omega_s / 2`` on the force rows (``F_d != 0``), where
   the force term dominates, ``K_f K_w = FORCE_DOMINANCE K_m``, so a reference offset delta
   costs only ``K_w delta / (1 + FORCE_DOMINANCE)`` of force; ``B_m`` critically damped;
   ``F1 = omega_s / 4``, ``F2 = I``, ``A = -I`` (they drop out on the surface, (I-imp));
   ``beta = omega_s^2``, ``k_s = 2 zeta_s omega_s phi`` (§1.7).
3. **Fast law** (27): :func:`smic.control.fast_gain_multi` gives ``K_p = k_p I``, the smallest
   k_p that gives every fast mode of the design model a damping ratio of at least ``zeta_f``
   (for any number of flexible coordinates, capped so that no fast eigenvalue outruns the
   integrator at ``sim.dt``).  The report states it, but the design leaves the fast law off
   (``fast = "none"``) unless ``fast_law=True`` is asked for: on the tutorial robot the rule's
   gain (k_p = 2.1, fast damping 0.41 -> at least 0.41) makes the closed loop diverge at
   t = 1.45 s at every margin tried (5, 8), while the same design without it runs; the frozen
   design model (12) leaves out the coupling of the fast torque into the slow loop, which at a
   separation of 5-8 is not small.

Gains the config gives (``controller.given``) are kept; the report then states the margins they
leave, and a :class:`DesignWarning` names the mode and the frequencies where they break the
separation.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .config import Config
from .config.sections import DESIGNED_GAINS
from .control import fast_gain_multi, sliding_gains
from .exceptions import ConfigError
from .models import Model, get_model
from .simulate import prepare
from .stability import SAFETY_FRACTION, stability_limits

#: slow sliding bandwidth omega_s = omega_f / DEFAULT_MARGIN (time-scale separation)
DEFAULT_MARGIN = 5.0
#: force rows: K_f K_w = FORCE_DOMINANCE K_m (the force term of the impedance dominates)
FORCE_DOMINANCE = 4.0
#: damping ratio of the fast modes the fast-law rule aims at (§1.9, V-15 uses 0.7)
FAST_DAMPING = 0.7
#: RK4's real-axis stability bound |lambda dt| (the boundary layer's modes are real)
_RK4_REAL_BOUND = 2.785


class DesignWarning(UserWarning):
    """The time-scale separation of a design is short of its margin (the message names the
    mode and the frequencies)."""


@dataclass(frozen=True)
class FastMode:
    """One flexible mode of the design model.

    Attributes
    ----------
    case : str        ``"arm free"`` (inertia H11^-1) or ``"arm held"`` (M11), ``", in contact"``
    omega : float     natural frequency [rad/s]
    zeta : float      passive damping ratio (base dampers) [1]
    coordinate : str  the flexible coordinate it mostly moves
    """

    case: str
    omega: float
    zeta: float
    coordinate: str

    def __str__(self) -> str:
        return (f"{self.case}: {self.omega:.4g} rad/s ({self.omega / (2 * math.pi):.3g} Hz), "
                f"mostly {self.coordinate}, passive damping ratio {self.zeta:.3g}")


@dataclass(frozen=True)
class DesignReport:
    """What :func:`design` chose and why.

    Attributes
    ----------
    fast_modes : tuple of FastMode     every mode of every case, slowest first
    omega_f : float                    the slowest fast mode [rad/s]
    margin : float                     the separation asked for, omega_f / omega_s
    omega_s : float                    sliding bandwidth [rad/s]
    omega_slow : float                 the fastest slow rate (sliding, impedance) [rad/s]
    separation : float                 omega_f / omega_slow achieved
    dt_limit : float                   the smallest stability limit of the designed run [s]
    dt_limit_mode : str                its mode
    dt_ratio : float                   sim.dt / dt_limit
    fast_gain : float                  k_p of the fast-law rule (applied only if fast_law)
    fast_damping : tuple of float      damping ratios of the fast design model with it
    fast_applied : bool                the designed config uses the fast law
    gains : dict                       the designed fields of [controller] (given ones included)
    given : tuple of str               the fields the config gave
    notes : tuple of str               warnings and the choices that were capped
    """

    fast_modes: tuple
    omega_f: float
    margin: float
    omega_s: float
    omega_slow: float
    separation: float
    dt_limit: float
    dt_limit_mode: str
    dt_ratio: float
    fast_gain: float
    fast_damping: tuple
    fast_applied: bool = False
    gains: dict = field(default_factory=dict)
    given: tuple = ()
    notes: tuple = ()

    def to_dict(self) -> dict:
        """Plain numbers and strings (summary.json)."""
        return {"omega_f": self.omega_f, "margin": self.margin, "omega_s": self.omega_s,
                "omega_slow": self.omega_slow, "separation": self.separation,
                "dt_limit": self.dt_limit, "dt_limit_mode": self.dt_limit_mode,
                "dt_ratio": self.dt_ratio, "fast_gain": self.fast_gain,
                "fast_damping": list(self.fast_damping), "fast_applied": self.fast_applied,
                "fast_modes": [{"case": m.case, "omega": m.omega, "zeta": m.zeta,
                                "coordinate": m.coordinate} for m in self.fast_modes],
                "given": list(self.given), "notes": list(self.notes)}

    def __str__(self) -> str:
        lines = ["SMIC design (smic.design)", "  fast modes (slowest first):"]
        lines += [f"    {m}" for m in self.fast_modes]
        lines += [
            f"  slowest fast mode omega_f       {self.omega_f:.4g} rad/s",
            f"  sliding bandwidth omega_s       {self.omega_s:.4g} rad/s "
            f"(omega_f / {self.margin:g} asked)",
            f"  fastest slow rate               {self.omega_slow:.4g} rad/s",
            f"  separation omega_f / slow       {self.separation:.3g} (margin {self.margin:g})",
            f"  dt / stability limit            {self.dt_ratio:.3g} (limit {self.dt_limit:.3g} s,"
            f" {self.dt_limit_mode}; safe below {SAFETY_FRACTION:g})",
            f"  fast law (27) rule k_p          {self.fast_gain:.4g} (fast damping ratios "
            f"{', '.join(f'{z:.2f}' for z in self.fast_damping)}; "
            + ("applied)" if self.fast_applied else "not applied: fast = 'none')"),
        ]
        if self.given:
            lines.append(f"  kept from the config            {', '.join(self.given)}")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _gravity_stiffness(model: Model, q, p) -> np.ndarray:
    if "gravity_stiffness" in model.functions:
        return model.evaluate("gravity_stiffness", q, p)[0]
    return np.zeros((model.ny, model.ny))


def fast_modes(model: Model, q, params, K_w: float = 0.0, normal=None) -> list[FastMode]:
    """The flexible modes at ``q`` (see the module docstring), slowest first.

    Parameters
    ----------
    model : Model
    q : array (nq,)             configuration (the static equilibrium)
    params : mapping            plant parameters
    K_w : float                 contact stiffness [N/m] (0: free space only)
    normal : array (dim_ee,)    surface normal (with K_w > 0)

    Returns
    -------
    list of FastMode
    """
    ny = model.ny
    q = np.asarray(q, dtype=float)
    p = model.parameter_vector(params)
    K = _stiffness_for(model, q, params)
    C = _damping_for(model, q, params)
    Mv = model.reduced_mass_matrix(q, params)
    H11 = model.fast_matrices(q, params)[0]
    inertias = {"arm free": np.linalg.inv(H11), "arm held": Mv[:ny, :ny]}
    stiffnesses = {"": K}
    if K_w > 0 and normal is not None:
        Jc = model.evaluate("contact_jacobian", q, p)[0]
        n = np.asarray(normal, dtype=float)
        Jn = n @ Jc[:, :ny]  # the flexible columns (coordinates = velocities for y)
        stiffnesses[", in contact"] = K + K_w * np.outer(Jn, Jn)
    out = []
    for case, Mf in inertias.items():
        for where, Kc in stiffnesses.items():
            # generalised symmetric eigenproblem K phi = w^2 M phi via M^-1/2 K M^-1/2
            L = np.linalg.cholesky(0.5 * (Mf + Mf.T))
            Li = np.linalg.inv(L)
            lam, V = np.linalg.eigh(Li @ Kc @ Li.T)
            Phi = Li.T @ V  # mass-normalised mode shapes
            for i, l2 in enumerate(lam):
                if not l2 > 0:
                    raise ConfigError(
                        f"design: the flexible block of model {model.name} is not stable at "
                        f"sim.q0 ({case}{where}: stiffness eigenvalue {l2:.4g}, mostly "
                        f"{model.flexible[int(np.argmax(np.abs(Phi[:, i])))]}); spring plus "
                        "gravity stiffness must be positive definite")
                w = math.sqrt(l2)
                zeta = float(Phi[:, i] @ C @ Phi[:, i]) / (2 * w)
                out.append(FastMode(case + where, w, zeta,
                                    model.flexible[int(np.argmax(np.abs(Phi[:, i])))]))
    return sorted(out, key=lambda m: m.omega)


def _diag(v) -> list:
    return np.diag(np.asarray(v, dtype=float)).tolist()


def design(config: Config, *, margin: float = DEFAULT_MARGIN, zeta_s: float = 1.0,
           zeta_m: float = 1.0, zeta_f: float = FAST_DAMPING, phi: float | None = None,
           fast_law: bool = False):
    """Choose the SMIC gains of ``config`` from its model (see the module docstring).

    Parameters
    ----------
    config : Config
        Any config; with ``controller.gains = "auto"`` the fields in ``controller.given`` are
        kept, otherwise every designed field is chosen.
    margin : float
        Time-scale separation asked for, ``omega_f / omega_s`` (> 1).
    zeta_s, zeta_m, zeta_f : float
        Damping ratios of the boundary layer, the target impedance and the fast modes.
    phi : float, optional
        Boundary layer width [row unit / s]; default: the config's ``controller.phi``.
    fast_law : bool
        Switch the fast law (27) on with the rule's gain (where the passive damping is below
        ``zeta_f`` and the gain is allowed at ``sim.dt``); default off (see the module docs).

    Returns
    -------
    config : Config
        With the designed gains and ``controller.gains = ""``.
    report : DesignReport

    Raises
    ------
    ConfigError
        For a margin <= 1 or a flexible block that is not stable at the initial configuration.
    """
    if not isinstance(config, Config):
        raise ConfigError(f"design: expected a smic Config, got {type(config).__name__}")
    if not (isinstance(margin, (int, float)) and margin > 1.0):
        raise ConfigError(f"design: margin = {margin!r}: must be a number > 1 (omega_f / "
                          "omega_s, the time-scale separation asked for)")
    model = get_model(config.model)
    c, sim, surf = config.controller, config.sim, config.environment.surface
    given = set(c.given) if c.gains == "auto" else set()
    m = model.m
    q0 = np.array(sim.q0, dtype=float)
    if sim.start == "equilibrium":
        q0 = model.static_equilibrium(q0, config.plant)
    K_w = surf.stiffness if surf.enabled else 0.0
    modes = fast_modes(model, q0, config.plant, K_w, surf.normal)
    notes = []
    omega_f = modes[0].omega if modes else math.inf
    # the boundary layer s'' + (k/phi) s' + beta s = 0 is critically damped at omega_s: its
    # eigenvalues are real, -omega_s (zeta_s = 1); keep them at SAFETY_FRACTION of RK4's bound
    omega_dt = SAFETY_FRACTION * _RK4_REAL_BOUND / sim.dt / max(1.0, 2 * zeta_s)
    omega_s = omega_f / margin
    if omega_s > omega_dt:
        notes.append(f"omega_s capped at {omega_dt:.4g} rad/s by sim.dt = {sim.dt:g} s "
                     f"(the fast modes would allow {omega_s:.4g} rad/s)")
        omega_s = omega_dt
    omega_imp = omega_s / 2.0
    force_rows = [i for i, f in enumerate(config.task.F_d) if f != 0.0]
    if force_rows and K_w <= 0:
        raise ConfigError("design: task.F_d asks for a force on rows "
                          f"{[model.task_rows[i] for i in force_rows]} but no contact surface is "
                          "enabled (environment.surface.name or normal)")
    M_m = np.ones(m)
    K_m = M_m * omega_imp**2
    K_f = np.zeros(m)
    for i in force_rows:
        # omega_c^2 M_m = K_m + K_f K_w with K_f K_w = FORCE_DOMINANCE K_m
        K_m[i] = M_m[i] * omega_imp**2 / (1.0 + FORCE_DOMINANCE)
        K_f[i] = FORCE_DOMINANCE * K_m[i] / K_w
    B_m = 2.0 * zeta_m * np.sqrt(M_m * (K_m + K_f * K_w))
    phi_v = np.array(c.phi if phi is None else np.full(m, phi), dtype=float)
    k_s, beta = sliding_gains(np.full(m, omega_s), np.full(m, zeta_s), phi_v)
    gains = {"M_m": _diag(M_m), "K_m": _diag(K_m), "K_f": _diag(K_f), "B_m": _diag(B_m),
             "F1": _diag(B_m / M_m), "F2": _diag(np.ones(m)),
             "A": _diag(-np.ones(m)), "k_s": list(k_s), "beta": list(beta), "phi": list(phi_v),
             "K_N": omega_imp if model.nslow > m else 0.0}
    # the fast law (27), K_p = k_p I: on only with the separation and too little passive damping
    H11, H12 = model.fast_matrices(q0, config.plant)
    free = [md for md in modes if md.case == "arm free"]
    k_p, zetas = fast_gain_multi(H11, H12, _stiffness_for(model, q0, config.plant),
                                 _damping_for(model, q0, config.plant), zeta_f,
                                 rate_max=omega_dt)
    if fast_law and model.ny and min(md.zeta for md in free) < zeta_f:
        gains["fast"], gains["K_p"] = "ydot", k_p
    else:
        gains["fast"], gains["K_p"] = "none", 0.0
    d = config.to_dict()
    ctl = d["controller"]
    for k in DESIGNED_GAINS:
        if k not in given:
            ctl[k] = gains[k]
    ctl["gains"], ctl["given"] = "", []
    if ctl.get("fast") == "none":
        ctl["K_p"] = 0.0
    out = Config.from_dict(d)
    oc = out.controller
    # the margins of what will run (given gains included)
    Mm, Km, Kf = (np.diag(np.array(getattr(oc, k))) for k in ("M_m", "K_m", "K_f"))
    rates = [float(np.max(np.sqrt(np.array(oc.beta)))),
             float(np.max(np.sqrt((Km + Kf * K_w) / Mm)))]
    omega_slow = max(rates)
    separation = omega_f / omega_slow if omega_slow > 0 else math.inf
    if separation < margin:
        msg = (f"design: the slow closed loop reaches {omega_slow:.4g} rad/s "
               f"({omega_slow / (2 * math.pi):.3g} Hz), only {separation:.3g} times below the "
               f"slowest fast mode ({modes[0]}); the margin asked for is {margin:g}"
               + (f" (the config gives {', '.join(sorted(given))})" if given else ""))
        notes.append(msg)
        warnings.warn(msg, DesignWarning, stacklevel=2)
    lims = stability_limits(out, prepare(out))
    lim = lims[0]
    report = DesignReport(
        fast_modes=tuple(modes), omega_f=omega_f, margin=float(margin), omega_s=omega_s,
        omega_slow=omega_slow, separation=separation, dt_limit=lim.limit,
        dt_limit_mode=lim.mode.name, dt_ratio=sim.dt / lim.limit, fast_gain=float(k_p),
        fast_damping=tuple(float(z) for z in zetas),
        fast_applied=gains["fast"] != "none", gains=gains,
        given=tuple(sorted(given)), notes=tuple(notes))
    return out, report


def _stiffness_for(model: Model, q, params) -> np.ndarray:
    """K_eff = K + dG1/dy (ny, ny), symmetrised: spring plus gravity stiffness at q."""
    p = model.parameter_vector(params)
    K = model.evaluate("stiffness", q, np.zeros(3 * model.ny), p)[0] + _gravity_stiffness(
        model, q, p)
    return 0.5 * (K + K.T)


def _damping_for(model: Model, q, params) -> np.ndarray:
    """Base damping d f_spring / d ydot (ny, ny) at q, by central differences (the generated
    spring force includes the dampers; exact for linear dampers)."""
    p, ny, h = model.parameter_vector(params), model.ny, 1e-6
    road = np.zeros(3 * ny)
    C = np.zeros((ny, ny))
    for j in range(ny):
        dv = np.zeros(model.nv)
        dv[j] = h
        C[:, j] = (model.evaluate("spring", q, dv, road, p)[0].ravel()
                   - model.evaluate("spring", q, -dv, road, p)[0].ravel()) / (2 * h)
    return C


def resolve(config: Config) -> tuple[Config, DesignReport | None]:
    """``design(config)`` if ``controller.gains = "auto"``, else ``(config, None)``."""
    if config.controller.gains != "auto":
        return config, None
    return design(config)
