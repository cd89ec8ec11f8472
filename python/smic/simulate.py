"""From a validated Config to the flat arrays of the C++ core, and the single-run entry point.

:func:`prepare` is the one translation of a configuration into core inputs (parameter vectors,
packed controller gains, references, environment, initial state); single runs, and later
batches, go through it.
"""

from __future__ import annotations

import dataclasses
import warnings
import weakref
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from . import _core
from .compile import ensure_functions
from .config import Config
from .control import compensator_gains
from .exceptions import ConfigError, LimitWarning, SimulationError
from .models import Model, get_model
from .result import SimResult
from .stability import check_dt

# ---- memos of the pure, per-configuration work of a run (Python overhead, issue 6) ----------
# Keys are exact values (parameter bytes, tuples of the frozen config fields); cached arrays are
# never handed out without a copy, so results stay bit-identical to an uncached run.
_MEMO_SIZE = 256
_PVECTORS: dict = {}     # (model, field, parameter items) -> validated parameter vector
_EQUILIBRIA: dict = {}   # (model, p bytes, q0 bytes) -> q0 at static equilibrium
_TASK0: dict = {}        # (model, p bytes, q0 bytes) -> (x_t(q0), p_e(q0))
_CONTROLLERS: dict = {}  # (model, controller fields, secondary rows) -> packed pc


def _memo(cache: dict, key, compute):
    """``cache[key]``, computed by ``compute()`` on a miss (bounded: cleared when full)."""
    try:
        return cache[key]
    except KeyError:
        pass
    except TypeError:  # unhashable key: no caching
        return compute()
    value = compute()
    if len(cache) >= _MEMO_SIZE:
        cache.clear()
    cache[key] = value
    return value


def _packed_controller(model: Model, c, secondary) -> np.ndarray:
    """:func:`pack_controller`, memoized on the (frozen) controller section; returns a copy."""
    def hashable(v):
        return tuple(sorted(v.items())) if isinstance(v, Mapping) else v

    key = (model.name, tuple((f.name, hashable(getattr(c, f.name)))
                             for f in dataclasses.fields(c) if f.name != "model"),
           tuple(sorted(c.model.items())), tuple(secondary))
    return _memo(_CONTROLLERS, key, lambda: pack_controller(model, c, secondary)).copy()


class RunInputs:
    """The inputs of one run: the core's :class:`smic._core.RunOptions` plus Python-only ``meta``.

    Attribute access reads the options (``run.p``, ``run.dt``, ``run.control``: read-only
    float64 arrays, numbers and ``_core`` enums); the field list is the C++ one
    (``_core.RunOptions.fields``), never restated here.

    Parameters
    ----------
    options : smic._core.RunOptions
        Every input of the core (parameter vectors, references, road, x0, dt, nsteps, ...).
    meta : dict
        Provenance and the constants of the metrics (``smic.metrics``), not seen by the core.
    """

    __slots__ = ("options", "meta")

    def __init__(self, options: _core.RunOptions, meta: dict):
        self.options = options
        self.meta = meta

    def __getattr__(self, name: str):
        if name in _core.RunOptions.fields:
            return getattr(self.options, name)
        raise AttributeError(f"RunInputs has no attribute {name!r}; the run's options are "
                             f"{', '.join(_core.RunOptions.fields)}, plus meta")

    def __repr__(self) -> str:
        return f"RunInputs({self.options!r}, meta keys {sorted(self.meta)})"

    def replace(self, **changes) -> "RunInputs":
        """A copy with some option fields changed (``run.replace(control=...)``)."""
        options = self.options.copy()
        for name, value in changes.items():
            if name not in _core.RunOptions.fields:
                raise AttributeError(f"RunInputs.replace: {name!r} is not a RunOptions field; "
                                     f"fields: {', '.join(_core.RunOptions.fields)}")
            setattr(options, name, value)
        return RunInputs(options, self.meta)


def description_limits(model: Model) -> dict:
    """The joint limits of the model's description, ``{coordinate: {"lower", "upper",
    "velocity", "effort"}}`` (any key may be missing; from the manifest's ``roles.limits``,
    e.g. the URDF ``<limit>`` of an imported arm)."""
    return {e["coordinate"]: e for e in model.roles.get("limits", ())}


def limit_bounds(model: Model, sim) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``(lower, upper)`` (nq + nv,) on ``[q, v]``: the description's limits with
    ``sim.position_limits`` / ``sim.velocity_limits`` taking precedence; +-inf where none."""
    nq, nv = model.nq, model.nv
    lower, upper = np.full(nq + nv, -np.inf), np.full(nq + nv, np.inf)
    for name, e in description_limits(model).items():
        if name in model.coordinates:
            i = model.coordinates.index(name)
            lower[i], upper[i] = e.get("lower", -np.inf), e.get("upper", np.inf)
        if name in model.velocities and e.get("velocity") is not None:
            j = nq + model.velocities.index(name)
            lower[j], upper[j] = -e["velocity"], e["velocity"]
    for name, (lo, hi) in sim.position_limits.items():
        i = model.coordinates.index(name)
        lower[i], upper[i] = lo, hi
    for name, vmax in sim.velocity_limits.items():
        j = nq + model.velocities.index(name)
        lower[j], upper[j] = -vmax, vmax
    return lower, upper


def saturation_bounds(model: Model, c) -> np.ndarray:
    """``u_max`` (nslow,) of ``controller.saturation``: inf (no clipping) where none applies."""
    u_max = np.full(model.nslow, np.inf)
    if c.saturation == "off":
        return u_max
    table = c.saturation
    if c.saturation == "effort":
        table = {k: e["effort"] for k, e in description_limits(model).items()
                 if e.get("effort") is not None and k in model.actuated}
        if not table:
            raise ConfigError(f"controller.saturation = 'effort': model {model.name}'s "
                              "description gives no effort limit for any actuated coordinate "
                              f"({', '.join(model.actuated)}); give a table {{coordinate = "
                              "u_max}} or 'off'")
    for name, v in table.items():
        u_max[model.actuated.index(name)] = v
    return u_max


def pack_controller(model: Model, c, secondary=()) -> np.ndarray:
    """Pack a :class:`~smic.config.ControllerConfig` into the generated ``pc`` layout.

    ``secondary`` names the task rows tracked in the null space of the others (``task.secondary``).
    """
    if c.gains == "auto":
        raise ConfigError("controller.gains = 'auto': the gains are not designed yet; run "
                          "cfg, report = smic.design(cfg) first (smic run and smic.sweep do "
                          "it), or give the gains and remove controller.gains")
    mats = {k: np.array(getattr(c, k)) for k in ("M_m", "B_m", "K_m", "K_f", "F1", "F2", "A")}
    K1, K2, K3 = compensator_gains(mats["M_m"], mats["B_m"], mats["K_m"], mats["K_f"],
                                   mats["F1"], mats["F2"], mats["A"])
    Mmi = np.linalg.inv(mats["M_m"])
    ns, ny = model.nslow, model.ny
    Kp = np.array(c.K_p)
    values = {
        "F1": mats["F1"], "F2": mats["F2"], "A": mats["A"], "K1": K1, "K2": K2, "K3": K3,
        "F2A": mats["F2"] @ mats["A"], "F2K1": mats["F2"] @ K1,
        "F1_F2K2": mats["F1"] + mats["F2"] @ K2, "F2K3": mats["F2"] @ K3,
        "Mm_inv_Bm": Mmi @ mats["B_m"], "Mm_inv_Km": Mmi @ mats["K_m"],
        "Mm_inv_Kf": Mmi @ mats["K_f"],
        "k_s": np.array(c.k_s), "beta": np.array(c.beta), "phi": np.array(c.phi),
        "k_m": c.k_m, "K_N": c.K_N,
        "Kp_eta": Kp if c.fast == "eta" else np.zeros((ns, 2 * ny)),
        "Kp_ydot": Kp if c.fast == "ydot" else np.zeros((ns, ns)),
        "w_comp": 1.0 if c.contact_force_compensation else 0.0,
        "w_measured": 1.0 if c.slow_configuration == "measured" else 0.0,
        "w_quasi_static": 1.0 if c.slow_configuration == "quasi_static" else 0.0,
        "w_rigid": 1.0 if c.slow_configuration == "rigid" else 0.0,
        "w_impedance": 1.0 if c.law == "impedance" else 0.0,
        "w_secondary": np.array([1.0 if r in secondary else 0.0 for r in model.task_rows]),
        "u_max": saturation_bounds(model, c),
    }
    return _pack(model.layouts["pc"], values)


def _pack(layout: Mapping, values: Mapping) -> np.ndarray:
    out = np.zeros(layout["size"])
    for e in layout["entries"]:
        v = np.asarray(values[e["name"]], dtype=float)
        shape = tuple(e["shape"])
        if v.shape != shape:
            raise ConfigError(f"{e['name']}: expected shape {shape}, got {v.shape}")
        out[e["offset"]:e["offset"] + v.size] = v.ravel()  # row-major, as the layout says
    return out


def _reference(row, x_init, path) -> tuple[float, float, list]:
    """Start, initial velocity and blends ``[t0, dv, T, kind]`` (kind 0: velocity blend,
    1: position move; the computed stop blend last) of one task row."""
    x0 = x_init if row.start is None else row.start
    blends = [list(b) for b in row.blends]
    moves = [list(b) for b in row.moves]
    if row.moves_absolute:  # targets -> increments, in the order the moves are listed
        cur = x0
        for mv in moves:
            mv[1], cur = mv[1] - cur, mv[1]
    target = row.stop_at if row.stop_at is not None else (
        None if row.stop_offset is None else x0 + row.stop_offset)
    if target is not None:
        v_f = row.velocity + sum(b[1] for b in blends)
        if abs(v_f) < 1e-15:
            raise ConfigError(f"{path}: a stop target needs a nonzero final velocity")
        t_e = max([b[0] + b[2] for b in blends + moves], default=0.0)
        # position at t_e without the stop: x0 + v0 t_e + sum dv T (Si(min(u,1)) + max(u-1,0))
        # + the completed moves
        p_e = (x0 + row.velocity * t_e + sum(b[1] * b[2] * (0.5 + (t_e - b[0] - b[2]) / b[2])
                                             for b in blends) + sum(b[1] for b in moves))
        T = row.stop_duration
        t_s = t_e + (target - p_e - v_f * T / 2) / v_f
        if t_s < t_e - 1e-12:
            raise ConfigError(f"{path}: stop target {target} is reached before the other blends "
                              f"end (stop would start at {t_s:.4g} s < {t_e:.4g} s)")
        blends.append([t_s, -v_f, T])
    return x0, row.velocity, [b + [0] for b in blends] + [b + [1] for b in moves]


def _case_of(n) -> str:
    """Contact geometry: 'wall' (horizontal normal), 'roof' (vertical normal) or 'surface'.

    The vertical axis is the last world axis (y for the planar model 1, z for model 2).
    """
    a = np.abs(np.asarray(n))
    if a[-1] > 0.99:
        return "roof"
    if a[-1] < 0.01:
        return "wall"
    return "surface"


def _check_initial_penetration(surf, n, pe0, offset) -> None:
    """ConfigError if the end effector starts inside an enabled contact surface that the
    config did not ask to start in (``environment.surface.initial_penetration``)."""
    depth = float(n @ pe0) - offset  # > 0: inside (n points into the surface)
    if depth > 0.0 and not surf.initial_penetration and (surf.stiffness > 0 or surf.damping > 0):
        what = f"contact surface {surf.name!r}" if surf.name else "the contact surface"
        raise ConfigError(
            f"environment.surface: the end effector starts {depth:.6g} m inside {what} "
            f"(normal {list(surf.normal)}, n . p_e(0) = {float(n @ pe0):.6g} m > offset "
            f"{offset:.6g} m), so the run would start with a contact force of about "
            f"{surf.stiffness * depth:.4g} N that the config does not ask for; move the surface "
            "(environment.surface.offset, or origin = 'initial'), change sim.q0, disable it "
            "(enabled = false) or allow it (initial_penetration = true)")


def prepare(cfg: Config) -> RunInputs:
    """Translate a validated configuration into the core's inputs."""
    model = get_model(cfg.model)
    p = _memo(_PVECTORS, (model.name, "plant", tuple(cfg.plant.items())),
              lambda: model.parameter_vector(cfg.plant)).copy()
    pm_params = dict(cfg.plant)
    pm_params.update(cfg.controller.model)
    pm = _memo(_PVECTORS, (model.name, "controller.model", tuple(pm_params.items())),
               lambda: model.parameter_vector(pm_params, "controller.model")).copy()
    ny, nq, m = model.ny, model.nq, model.m
    sim = cfg.sim
    q0 = np.array(sim.q0, dtype=float)
    if sim.start == "equilibrium":
        if cfg.sim.plant == "rigid":
            q0[:ny] = 0.0  # rigid plant: y locked to u_r(0) = 0
        else:
            q_start = q0
            q0 = _memo(_EQUILIBRIA, (model.name, p.tobytes(), q_start.tobytes()),
                       lambda: model.static_equilibrium(q_start, cfg.plant)).copy()
    qd0 = np.array(sim.qd0, dtype=float)
    # plant-side initial positions
    x_task0, pe0 = _memo(_TASK0, (model.name, p.tobytes(), q0.tobytes()),
                         lambda: (model.task(q0, cfg.plant), model.end_effector(q0, cfg.plant)))
    ref_x0, ref_v0, blends = np.zeros(m), np.zeros(m), []
    for i, row in enumerate(cfg.task.reference):
        ref_x0[i], ref_v0[i], b = _reference(row, float(x_task0[i]), f"task.reference.{i}")
        blends += [[i, *bb] for bb in b]
    surf = cfg.environment.surface
    n = np.array(surf.normal)
    offset = surf.offset + (float(n @ pe0) if surf.origin == "initial" else 0.0)
    if surf.enabled:
        _check_initial_penetration(surf, n, pe0, offset)
    # a disabled surface exerts nothing: neither its spring nor its damper
    pe_vals = {"normal": n, "position": offset * n,
               "K_w": surf.stiffness if surf.enabled else 0.0,
               "c_w": surf.damping if surf.enabled else 0.0}
    pe = _pack(model.layouts["pe"], pe_vals)
    road = cfg.environment.road
    lim_lo, lim_hi = limit_bounds(model, sim)
    # no finite bound: the check is off in the core (the fast path), whatever sim.limits says
    limited = sim.limits != "off" and bool(np.isfinite(lim_lo).any() or np.isfinite(lim_hi).any())
    nsteps = int(round(sim.t_final / sim.dt))
    hold_every = max(1, int(round(sim.control_period / sim.dt))) if sim.control_period > 0 else 1
    meta = {
        "model": model.name,
        "scenario": cfg.name,
        "content_hash": model.content_hash,
        "dt": sim.dt,
        "t_final": sim.t_final,
        "q0": q0.tolist(),
        "normal": tuple(float(v) for v in n),
        "surface_position": offset,
        "F_d_vector": list(cfg.task.F_d),
        "F_d": float(np.max(np.abs(cfg.task.F_d))),
        "initial_task": x_task0.tolist(),
        "initial_ee": pe0.tolist(),
        "K_w": surf.stiffness if surf.enabled else 0.0,
        "wall_position": offset,
        "K_m": np.diag(np.array(cfg.controller.K_m)).tolist(),
        "K_f": np.diag(np.array(cfg.controller.K_f)).tolist(),
        "case": _case_of(n),
    }
    for i, name in enumerate(model.task_rows):
        meta[f"reference_velocity.{name}"] = float(ref_v0[i])
    options = _core.RunOptions(
        p=p, pm=pm, pc=_packed_controller(model, cfg.controller, cfg.task.secondary), pe=pe,
        ref_x0=ref_x0, ref_v0=ref_v0,
        blends=np.array(blends, dtype=float).reshape(-1, 5), F_d=np.array(cfg.task.F_d),
        # config values are the enum names in lower case ("rk4", "rigid", "sine")
        road_kind=_core.RoadKind[road.kind.upper()], road_amp=np.full(ny, road.amplitude),
        road_t0=road.t0, road_freq=road.frequency, x0=np.concatenate([q0, qd0]), dt=sim.dt,
        nsteps=nsteps, record_every=sim.record_every,
        integrator=_core.Integrator[sim.integrator.upper()],
        plant=_core.PlantVariant[sim.plant.upper()],
        control=_core.ControlMode.ZOH if sim.control_period > 0 else _core.ControlMode.CONTINUOUS,
        hold_every=hold_every, u_fixed=np.zeros(model.nslow), state_bound=sim.state_bound,
        # the fused nominal variant shares the dynamics of plant and controller (fast path)
        nominal=(sim.plant == "flexible" and not cfg.controller.model
                 and cfg.controller.slow_configuration == "measured"
                 and cfg.controller.fast == "none" and cfg.controller.law == "smic"
                 and not cfg.task.secondary),
        min_dls_ratio=sim.min_dls_ratio,
        limits=_core.LimitMode[sim.limits.upper()] if limited else _core.LimitMode.OFF,
        limit_lower=lim_lo if limited else np.zeros(0),
        limit_upper=lim_hi if limited else np.zeros(0),
    )
    return RunInputs(options, meta)


@dataclass
class _Prepared:
    run: RunInputs     # never mutated (simulate copies before changing a field)
    dt_ok: set         # u_fixed keys whose dt check passed without a warning


# id(Config) -> (weak reference, _Prepared).  A Config is immutable, so the same object always
# prepares to the same inputs; entries die with their Config.
_PREPARED: dict = {}


def _prepared(cfg: Config) -> _Prepared:
    hit = _PREPARED.get(id(cfg))
    if hit is not None and hit[0]() is cfg:
        return hit[1]
    entry = _Prepared(prepare(cfg), set())
    try:
        ref = weakref.ref(cfg, lambda _r, k=id(cfg): _PREPARED.pop(k, None))
    except TypeError:
        return entry
    _PREPARED[id(cfg)] = (ref, entry)
    return entry


def simulate(config: Config, overrides: Mapping[str, Any] | None = None, *,
             on_error: str = "raise", u_fixed=None) -> SimResult:
    """Run one closed-loop simulation.

    Parameters
    ----------
    config : Config
        E.g. ``smic.scenario(name)`` or ``smic.load_config(path)``.
    overrides : mapping, optional
        Dotted-path overrides, e.g. ``{"plant.<parameter>": 5000.0, "sim.dt": 1e-4}``.
    on_error : {"raise", "return"}
        On numerical failure raise :class:`SimulationError` (default; the partial result is in
        its ``.result``) or return the result with ``success = False``.
    u_fixed : array (nslow,), optional
        Open loop: apply this constant generalized force instead of the controller (the
        controller states are still integrated).  For passive and static tests.

    Returns
    -------
    SimResult
        Time ``(nt,)``, channels ``(nt, nchan)`` with ``nt = nsteps // record_every + 1`` (fewer
        if the run failed), status and provenance.
    """
    if on_error not in ("raise", "return"):
        raise ConfigError(f"on_error = {on_error!r}: must be 'raise' or 'return'")
    if not isinstance(config, Config):
        raise ConfigError(f"config: expected a smic Config (e.g. smic.scenario(...)), got "
                          f"{type(config).__name__}")
    cfg = config.replace(overrides) if overrides else config
    entry = _prepared(cfg)
    run = entry.run
    model = get_model(cfg.model)
    if u_fixed is not None:
        run = run.replace(u_fixed=model._vec("u_fixed", u_fixed, model.nslow),
                          control=_core.ControlMode.FIXED)
    # before the run: StabilityWarning if dt is near the integrator's limit (smic.stability);
    # a check that passed silently is not repeated for the same Config object
    dt_key = None if u_fixed is None else run.u_fixed.tobytes()
    if dt_key not in entry.dt_ok and not check_dt(cfg, run, stacklevel=3):
        entry.dt_ok.add(dt_key)
    # a variant group of a user model the library lacks is compiled now (first use)
    model = ensure_functions(cfg.model, _core.stage_functions(run.options))
    out = _core.simulate(_core.get_model(cfg.model), run.options)
    # the cached meta is shared between runs of one Config: give each result its own lists
    meta = {k: (list(v) if isinstance(v, list) else v) for k, v in run.meta.items()}
    result = SimResult.from_core(model, cfg, meta, out)
    if run.limits == _core.LimitMode.WARN and out["limit_index"] >= 0:
        warnings.warn(limit_message(model, cfg, out), LimitWarning, stacklevel=2)
    if not result.success and on_error == "raise":
        raise SimulationError(result.message, result)
    return result


def limit_message(model: Model, cfg: Config, out: Mapping) -> str:
    """One line on the worst excess of a position/velocity limit in a run (``out``: the
    core's result with ``limit_index``, ``limit_value``, ``limit_bound``, ``limit_time``,
    ``limit_first_time``, ``limit_steps``)."""
    i = int(out["limit_index"])
    name, unit = model.channels[i], model.channel_units[i]
    value, bound = float(out["limit_value"]), float(out["limit_bound"])
    side = "upper" if value > bound else "lower"
    return (f"{cfg.name or model.name}: {name} reached {value:.6g} {unit} at "
            f"t = {float(out['limit_time']):.4g} s, beyond its {side} limit {bound:.6g} {unit} "
            f"(first outside a limit at t = {float(out['limit_first_time']):.4g} s, "
            f"{int(out['limit_steps'])} steps outside); sim.limits = 'stop' stops the run there")
