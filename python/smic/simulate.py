"""From a validated Config to the flat arrays of the C++ core, and the single-run entry point.

:func:`prepare` is the one translation of a configuration into core inputs (parameter vectors,
packed controller gains, references, environment, initial state); single runs, and later
batches, go through it.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
import weakref
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple

import numpy as np

from . import _core
from ._memo import memo
from .compile import ensure_functions
from .config import Config, ControllerConfig
from .config.paths import touches
from .control import compensator_gains
from .exceptions import ConfigError, LimitWarning, SettingWarning, SimulationError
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
_CONTROLLERS: dict = {}  # (model, controller fields but the sliding gains) -> pc part


def _memo(cache: dict, key, compute):
    """``cache[key]``, computed by ``compute()`` on a miss (bounded: cleared when full)."""
    return memo(cache, key, compute, _MEMO_SIZE)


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
    layout = model.layouts["pc"]
    # every entry but the sliding gains' is memoised on the fields it is computed from (a
    # sweep over the sliding gains computes them once); a mapping (saturation table) is no key
    key = (model.name, model.content_hash, tuple(getattr(c, k) for k in _SHARED_FIELDS),
           tuple(secondary))
    names, packed = _memo(_CONTROLLERS, key, lambda: _shared_terms(model, c, secondary))
    values = {"k_s": np.array(c.k_s), "beta": np.array(c.beta), "phi": np.array(c.phi),
              "k_m": c.k_m, "K_N": c.K_N}
    return _pack(layout, values, base=packed, skip=names)


#: the fields of [controller] packed per call: the sliding gains of (19)-(20) and (24), [D-3]
_SLIDING_FIELDS = ("k_s", "beta", "phi", "k_m", "K_N")
#: the fields every other entry of ``pc`` is computed from (``model`` is the plant side's)
_SHARED_FIELDS = tuple(f.name for f in dataclasses.fields(ControllerConfig)
                       if f.name not in _SLIDING_FIELDS + ("model",))


def _shared_terms(model: Model, c, secondary) -> tuple[frozenset, np.ndarray]:
    """The entries of ``pc`` that are not sliding gains: the impedance (13), the surface (14)
    and the compensator (15), the fast law, the variant weights, the saturation; their names
    and ``pc`` with only them written (never handed out: ``_pack`` copies it)."""
    M_m, B_m, K_m, K_f, F1, F2, A = (np.array(getattr(c, k))
                                     for k in ("M_m", "B_m", "K_m", "K_f", "F1", "F2", "A"))
    K1, K2, K3 = compensator_gains(M_m, B_m, K_m, K_f, F1, F2, A)
    Mmi = np.linalg.inv(M_m)
    ns, ny = model.nslow, model.ny
    Kp = np.array(c.K_p)
    terms = {
        "F1": F1, "F2": F2, "A": A, "K1": K1, "K2": K2, "K3": K3,
        "F2A": F2 @ A, "F2K1": F2 @ K1, "F1_F2K2": F1 + F2 @ K2, "F2K3": F2 @ K3,
        "Mm_inv_Bm": Mmi @ B_m, "Mm_inv_Km": Mmi @ K_m, "Mm_inv_Kf": Mmi @ K_f,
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
    layout = model.layouts["pc"]
    names = frozenset(terms)
    return names, _pack(layout, terms, skip=frozenset(_layout_entries(layout)) - names)


_LAYOUTS: dict = {}  # id(layout) -> (layout, {name: (start, end, shape)})


def _layout_entries(layout: Mapping) -> dict:
    """``{name: (start, end, shape)}`` of a layout's entries (cached per layout object)."""
    hit = _LAYOUTS.get(id(layout))
    if hit is None or hit[0] is not layout:
        hit = _LAYOUTS[id(layout)] = (layout, {
            e["name"]: (e["offset"], e["offset"] + int(np.prod(e["shape"], dtype=int)),
                        tuple(e["shape"])) for e in layout["entries"]})
    return hit[1]


_TODO: dict = {}  # (id(layout), skip) -> (layout, [(name, start, end, shape)] not skipped)


def _pack(layout: Mapping, values: Mapping, base=None, skip=frozenset()) -> np.ndarray:
    """The vector of ``layout`` with every entry from ``values``; ``skip``: entries already
    in ``base`` (a packed vector, copied)."""
    out = np.zeros(layout["size"]) if base is None else base.copy()
    hit = _TODO.get((id(layout), skip))
    if hit is None or hit[0] is not layout:  # a sweep point packs 5 of pc's ~27 entries
        hit = _TODO[(id(layout), skip)] = (layout, [
            (name, *span) for name, span in _layout_entries(layout).items() if name not in skip])
    for name, start, end, shape in hit[1]:
        v = values[name]
        if type(v) is not np.ndarray or v.dtype != np.float64:
            v = np.asarray(v, dtype=float)
        if v.shape != shape:
            raise ConfigError(f"{name}: expected shape {shape}, got {v.shape}")
        out[start:end] = v.ravel()  # row-major, as the layout says
    return out


def _reference(row, x_init, path, target=None) -> tuple[float, float, list, float | None]:
    """Start, initial velocity, blends ``[t0, dv, T, kind]`` (kind 0: velocity blend,
    1: position move; the computed stop blend last) and stop target (None: no stop) of one
    task row; ``target`` (the contact set point of ``task.force``) replaces the row's own
    stop."""
    x0 = x_init if row.start is None else row.start
    blends = [list(b) for b in row.blends]
    moves = [list(b) for b in row.moves]
    if row.moves_absolute:  # targets -> increments, in the order the moves are listed
        cur = x0
        for mv in moves:
            mv[1], cur = mv[1] - cur, mv[1]
    forced = target is not None
    if not forced:
        target = row.stop_at if row.stop_at is not None else (
            None if row.stop_offset is None else x0 + row.stop_offset)
    if target is not None:
        v_f = row.velocity + sum(b[1] for b in blends)
        if abs(v_f) < 1e-15:
            if forced:
                raise ConfigError(
                    f"task.force: {path} ends at rest (velocity 0), so no stop can place the "
                    f"contact set point {target:.6g}; give the row a velocity toward the "
                    "surface")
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
    return x0, row.velocity, [b + [0] for b in blends] + [b + [1] for b in moves], target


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


# ---- prepare in stages: each reads some config paths and the outputs of earlier stages ------
# The table below is the dependency map of the one translation: a sweep (PointPreparer) takes
# every stage whose paths a point does not change from its base run and recomputes the others.
# tests/test_sweep_tax.py records what each stage reads and checks it against ``reads``.


class _Out(NamedTuple):
    """What a stage produces: RunOptions fields, meta entries, values later stages use."""

    options: dict
    meta: dict
    inner: dict


def _stage_params(model: Model, cfg: Config, _outs) -> _Out:
    p = _memo(_PVECTORS, (model.name, "plant", tuple(cfg.plant.items())),
              lambda: model.parameter_vector(cfg.plant)).copy()
    pm_params = dict(cfg.plant)
    pm_params.update(cfg.controller.model)
    pm = _memo(_PVECTORS, (model.name, "controller.model", tuple(pm_params.items())),
               lambda: model.parameter_vector(pm_params, "controller.model")).copy()
    return _Out({"p": p, "pm": pm}, {}, {"p": p})


def _stage_initial(model: Model, cfg: Config, outs) -> _Out:
    p = outs["params"].inner["p"]
    sim = cfg.sim
    q0 = np.array(sim.q0, dtype=float)
    if sim.start == "equilibrium":
        if sim.plant == "rigid":
            q0[:model.ny] = 0.0  # rigid plant: y locked to u_r(0) = 0
        else:
            q_start = q0
            q0 = _memo(_EQUILIBRIA, (model.name, p.tobytes(), q_start.tobytes()),
                       lambda: model.static_equilibrium(q_start, cfg.plant)).copy()
    qd0 = np.array(sim.qd0, dtype=float)
    # plant-side initial positions
    x_task0, pe0 = _memo(_TASK0, (model.name, p.tobytes(), q0.tobytes()),
                         lambda: (model.task(q0, cfg.plant), model.end_effector(q0, cfg.plant)))
    return _Out({"x0": np.concatenate([q0, qd0])},
                {"q0": q0.tolist(), "initial_task": x_task0.tolist(),
                 "initial_ee": pe0.tolist()},
                {"x_task0": x_task0, "pe0": pe0})


def surface_offset(cfg: Config, pe0) -> float:
    """The surface's plane offset ``n . p = offset`` in the world [m] (``origin = "initial"``:
    from the end effector's initial ``n . p_e(0)``)."""
    surf = cfg.environment.surface
    return surf.offset + (float(np.array(surf.normal) @ pe0) if surf.origin == "initial" else 0.0)


def _normal_row(model: Model, n) -> tuple[int, int] | None:
    """``(row, axis)`` when the surface normal ``n`` lies along one end-effector axis and
    exactly one task row takes a force along it, that row being the axis itself (its force
    map row a unit vector); else None (an oblique surface, or several rows)."""
    fmap = np.array(model.force_map)
    rows = [i for i in range(model.m) if fmap[i] @ n != 0.0]
    axes = np.flatnonzero(n)
    if len(rows) != 1 or len(axes) != 1 or not np.array_equal(
            np.abs(fmap[rows[0]]), np.eye(len(n))[axes[0]]):
        return None
    return rows[0], int(axes[0])


def force_set_point(model: Model, cfg: Config, pe0) -> tuple[int, float]:
    """``(row, target)``: the task row that takes ``task.force`` and the stop of its reference
    at the contact set point ``n . p = offset + force / K_w`` (an axis-aligned surface)."""
    surf = cfg.environment.surface
    n = np.array(surf.normal)
    fmap = np.array(model.force_map)
    found = _normal_row(model, n)
    if found is None:
        rows = [i for i in range(model.m) if fmap[i] @ n != 0.0]
        raise ConfigError(
            f"task.force: the surface normal {list(surf.normal)} is not along the axis of one "
            f"task row (rows taking a force: {[model.task_rows[i] for i in rows]}); give "
            "task.F_d and each row's reference stop instead")
    k, a = found
    depth = cfg.task.force / surf.stiffness
    # the row's value is fmap[k, a] * p_a, and n_a p_a = offset + depth on the set point
    return k, float(fmap[k, a] * (surface_offset(cfg, pe0) + depth) / n[a])


def force_mismatch(model: Model, cfg: Config, meta: Mapping) -> str | None:
    """A message when the reference's stop does not produce the desired force (``task.F_d``
    given without ``task.force``): at rest the target impedance gives ``K_m e = -K_f e_f``, so
    the force settles at ``(K_m F_set + K_f K_w F) / (K_m + K_f K_w)`` with ``F_set = K_w`` times
    the stop's depth behind the surface -- ``F`` only when the stop is the contact set point."""
    surf, c = cfg.environment.surface, cfg.controller
    if cfg.task.force is not None or not surf.enabled or surf.stiffness <= 0:
        return None
    n, fmap = np.array(surf.normal), np.array(model.force_map)
    found = _normal_row(model, n)
    rows = [i for i in range(model.m) if cfg.task.F_d[i] != 0.0]
    if found is None or rows != [found[0]]:
        return None  # an oblique surface or several force rows: no one-row prediction
    k, a = found
    stop = meta.get(f"reference_stop.{model.task_rows[k]}")
    K_m, K_f = np.array(c.K_m, dtype=float), np.array(c.K_f, dtype=float)
    if stop is None or K_m.ndim != 2:
        return None
    K_w, offset = float(surf.stiffness), float(meta["surface_position"])
    force = cfg.task.F_d[k] / float(fmap[k] @ n)  # along the normal, positive pressing
    with np.errstate(all="ignore"):  # an absurd stiffness: no prediction, no warning
        F_set = K_w * (float(n[a]) * stop / float(fmap[k, a]) - offset)
        km, kf = float(K_m[k, k]), float(K_f[k, k]) * K_w
        F_ss = (km * F_set + kf * force) / (km + kf) if km + kf > 0 else F_set
    if not math.isfinite(F_ss) or abs(F_ss - force) <= 0.02 * abs(force):
        return None
    row = model.task_rows[k]
    return (f"task.F_d = {cfg.task.F_d[k]:g} N on row {row}, but its reference stops at "
            f"{stop:.6g} (the surface is at {offset:.6g}, {K_w:g} N/m): the force will settle "
            f"near {F_ss:.4g} N, not {force:g} N; task.force = {force:g} places the stop at "
            "the contact set point")


def _stage_reference(model: Model, cfg: Config, outs) -> _Out:
    x_task0 = outs["initial"].inner["x_task0"]
    m = model.m
    forced = (None if cfg.task.force is None
              else force_set_point(model, cfg, outs["initial"].inner["pe0"]))
    ref_x0, ref_v0, blends, stops = np.zeros(m), np.zeros(m), [], {}
    for i, row in enumerate(cfg.task.reference):
        target = forced[1] if forced is not None and forced[0] == i else None
        ref_x0[i], ref_v0[i], b, stop = _reference(row, float(x_task0[i]),
                                                   f"task.reference.{i}", target)
        blends += [[i, *bb] for bb in b]
        if stop is not None:
            stops[f"reference_stop.{model.task_rows[i]}"] = float(stop)
    return _Out({"ref_x0": ref_x0, "ref_v0": ref_v0,
                 "blends": np.array(blends, dtype=float).reshape(-1, 5)},
                {**{f"reference_velocity.{name}": float(ref_v0[i])
                    for i, name in enumerate(model.task_rows)}, **stops}, {})


def _stage_surface(model: Model, cfg: Config, outs) -> _Out:
    pe0 = outs["initial"].inner["pe0"]
    surf = cfg.environment.surface
    n = np.array(surf.normal)
    offset = surface_offset(cfg, pe0)
    if surf.enabled:
        _check_initial_penetration(surf, n, pe0, offset)
    # a disabled surface exerts nothing: neither its spring nor its damper
    K_w = surf.stiffness if surf.enabled else 0.0
    pe_vals = {"normal": n, "position": offset * n, "K_w": K_w,
               "c_w": surf.damping if surf.enabled else 0.0}
    return _Out({"pe": _pack(model.layouts["pe"], pe_vals)},
                {"normal": tuple(float(v) for v in n), "surface_position": offset,
                 "K_w": K_w, "wall_position": offset, "case": _case_of(n)}, {})


def _stage_controller(model: Model, cfg: Config, _outs) -> _Out:
    return _Out({"pc": pack_controller(model, cfg.controller, cfg.task.secondary)}, {}, {})


def _stage_impedance(model: Model, cfg: Config, _outs) -> _Out:
    c = cfg.controller
    return _Out({}, {"K_m": np.diag(np.array(c.K_m)).tolist(),
                     "K_f": np.diag(np.array(c.K_f)).tolist()}, {})


def _stage_nominal(model: Model, cfg: Config, _outs) -> _Out:
    c = cfg.controller
    # the fused nominal variant shares the dynamics of plant and controller (fast path)
    return _Out({"nominal": (cfg.sim.plant == "flexible" and not c.model
                             and c.slow_configuration == "measured" and c.fast == "none"
                             and c.law == "smic" and not cfg.task.secondary)}, {}, {})


def _stage_limits(model: Model, cfg: Config, _outs) -> _Out:
    sim = cfg.sim
    lim_lo, lim_hi = limit_bounds(model, sim)
    # no finite bound: the check is off in the core (the fast path), whatever sim.limits says
    limited = sim.limits != "off" and bool(np.isfinite(lim_lo).any() or np.isfinite(lim_hi).any())
    return _Out({"limits": _core.LimitMode[sim.limits.upper()] if limited
                 else _core.LimitMode.OFF,
                 "limit_lower": lim_lo if limited else np.zeros(0),
                 "limit_upper": lim_hi if limited else np.zeros(0)}, {}, {})


def _stage_run(model: Model, cfg: Config, _outs) -> _Out:
    sim, road, ny = cfg.sim, cfg.environment.road, model.ny
    nsteps = int(round(sim.t_final / sim.dt))
    hold_every = max(1, int(round(sim.control_period / sim.dt))) if sim.control_period > 0 else 1
    return _Out({
        "F_d": np.array(cfg.task.F_d),
        # config values are the enum names in lower case ("rk4", "rigid", "sine")
        "road_kind": _core.RoadKind[road.kind.upper()], "road_amp": np.full(ny, road.amplitude),
        "road_t0": road.t0, "road_freq": road.frequency, "dt": sim.dt, "nsteps": nsteps,
        "record_every": sim.record_every, "integrator": _core.Integrator[sim.integrator.upper()],
        "plant": _core.PlantVariant[sim.plant.upper()],
        "control": _core.ControlMode.ZOH if sim.control_period > 0
        else _core.ControlMode.CONTINUOUS,
        "hold_every": hold_every, "u_fixed": np.zeros(model.nslow),
        "state_bound": sim.state_bound, "min_dls_ratio": sim.min_dls_ratio,
    }, {
        "model": model.name, "scenario": cfg.name, "content_hash": model.content_hash,
        "dt": sim.dt, "t_final": sim.t_final, "F_d_vector": list(cfg.task.F_d),
        "F_d": float(np.max(np.abs(cfg.task.F_d))),
    }, {})


class _Stage(NamedTuple):
    name: str
    reads: tuple   # the config paths it reads (a path covers everything below it)
    uses: tuple    # the stages whose outputs it takes
    fn: Any


#: the stages of :func:`prepare`, in order (a stage uses only stages above it)
STAGES = (
    _Stage("params", ("plant", "controller.model"), (), _stage_params),
    _Stage("initial", ("plant", "sim.q0", "sim.qd0", "sim.start", "sim.plant"), ("params",),
           _stage_initial),
    _Stage("reference", ("task.reference", "task.force", "environment.surface"), ("initial",),
           _stage_reference),
    _Stage("surface", ("environment.surface",), ("initial",), _stage_surface),
    _Stage("controller", ("controller", "task.secondary"), (), _stage_controller),
    _Stage("impedance", ("controller.K_m", "controller.K_f"), (), _stage_impedance),
    _Stage("nominal", ("sim.plant", "controller.model", "controller.slow_configuration",
                       "controller.fast", "controller.law", "task.secondary"), (),
           _stage_nominal),
    _Stage("limits", ("sim.limits", "sim.position_limits", "sim.velocity_limits"), (),
           _stage_limits),
    # task.force and the surface's normal derive task.F_d (config.sections._with_force)
    _Stage("run", ("sim", "environment.road", "task.F_d", "task.force",
                   "environment.surface.normal", "name"), (), _stage_run),
)


def stages_to_redo(changed) -> frozenset:
    """The names of the stages that read one of the dotted paths ``changed`` or use such a
    stage: what a config that differs from another only at ``changed`` must recompute."""
    redo: set = set()
    for st in STAGES:
        if any(u in redo for u in st.uses) or any(touches(p, st.reads) for p in changed):
            redo.add(st.name)
    return frozenset(redo)


def _translate(model: Model, cfg: Config, reuse: dict | None = None,
               redo: frozenset = frozenset()) -> dict:
    """Every stage's output for ``cfg``; with ``reuse`` (the outputs of a config that differs
    from ``cfg`` only at paths whose :func:`stages_to_redo` is ``redo``) only the stages in
    ``redo`` are computed, the others are taken from ``reuse``."""
    if reuse is None:
        outs: dict = {}
        for st in STAGES:
            outs[st.name] = st.fn(model, cfg, outs)
        return outs
    outs = dict(reuse)
    for st in STAGES:  # in order: a redone stage uses the redone outputs of those above
        if st.name in redo:
            outs[st.name] = st.fn(model, cfg, outs)
    return outs


def _run_inputs(outs: dict) -> RunInputs:
    options: dict = {}
    meta: dict = {}
    for st in STAGES:
        options.update(outs[st.name].options)
        meta.update(outs[st.name].meta)
    return RunInputs(_core.RunOptions(**options), meta)


def prepare(cfg: Config) -> RunInputs:
    """Translate a validated configuration into the core's inputs."""
    model = get_model(cfg.model)
    return _run_inputs(_translate(model, cfg))


class PointPreparer:
    """:func:`prepare` for many configs that differ from one base config only at some paths.

    The stages of :data:`STAGES` that read none of the ``changed`` paths are computed once,
    for the base; per config only the others (e.g. for a swept gain: the packed controller; for
    a swept plant parameter: the parameter vectors, the static equilibrium and everything that
    depends on the initial pose).  ``PointPreparer(base, changed)(cfg)`` gives the very inputs
    of ``prepare(cfg)`` (bit for bit, tests/test_sweep_tax.py) when ``cfg`` equals ``base``
    outside ``changed`` (``base.replace(point)`` with the point's paths in ``changed``).

    Parameters
    ----------
    base : Config
    changed : sequence of str
        Dotted paths (``"controller.k_s"``, ``"plant.<parameter>"``, ``"sim"``, ...).
    meta : bool
        Also build each run's ``meta`` (False: an empty dict; the batch runner needs it only
        for trajectories).
    """

    def __init__(self, base: Config, changed, meta: bool = True):
        self.model = get_model(base.model)
        self.changed = tuple(changed)
        self.redo = stages_to_redo(self.changed)
        self._base = _translate(self.model, base)
        self._options = _run_inputs(self._base).options
        self._meta = meta

    def __call__(self, cfg: Config) -> RunInputs:
        outs = _translate(self.model, cfg, self._base, self.redo)
        options = self._options.copy()
        for name in self.redo:
            for field, value in outs[name].options.items():
                setattr(options, field, value)
        meta: dict = {}
        if self._meta:  # each run its own lists (the base's are shared)
            for st in STAGES:
                meta.update({k: (list(v) if isinstance(v, list) else v)
                             for k, v in outs[st.name].meta.items()})
        return RunInputs(options, meta)


@dataclass
class _Prepared:
    run: RunInputs     # never mutated (simulate copies before changing a field)
    dt_ok: set         # u_fixed keys whose dt check passed without a warning
    settings_warned: bool = False  # the config's inactive settings were warned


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
             on_error: str = "raise", u_fixed=None, on_interrupt: str = "raise") -> SimResult:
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
    on_interrupt : {"raise", "return"}
        On Ctrl-C (polled every 20 ms, on the main thread) the run stops; then re-raise the
        ``KeyboardInterrupt`` (default) with the trajectory so far in its ``.result``, or
        return that result with ``status = "cancelled"`` (``success = False``), as
        :func:`smic.sweep` does.

    Returns
    -------
    SimResult
        Time ``(nt,)``, channels ``(nt, nchan)`` with ``nt = nsteps // record_every + 1`` (fewer
        if the run failed or was interrupted), status and provenance.

    Raises
    ------
    SimulationError
        On numerical failure with ``on_error="raise"``.
    KeyboardInterrupt
        On Ctrl-C with ``on_interrupt="raise"`` (``.result``: the partial run).
    """
    if on_error not in ("raise", "return"):
        raise ConfigError(f"on_error = {on_error!r}: must be 'raise' or 'return'")
    if on_interrupt not in ("raise", "return"):
        raise ConfigError(f"on_interrupt = {on_interrupt!r}: must be 'raise' or 'return'")
    if not isinstance(config, Config):
        raise ConfigError(f"config: expected a smic Config (e.g. smic.scenario(...)), got "
                          f"{type(config).__name__}")
    cfg = config.replace(overrides) if overrides else config
    entry = _prepared(cfg)
    if not entry.settings_warned:  # once per Config object, as the dt check
        entry.settings_warned = True
        mismatch = force_mismatch(get_model(cfg.model), cfg, entry.run.meta)
        for msg in cfg.controller.inactive_settings() + ([mismatch] if mismatch else []):
            warnings.warn(msg, SettingWarning, stacklevel=2)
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
    interrupt = out.get("interrupt")  # a signal handler's exception (Ctrl-C) stopped the run
    if interrupt is not None:
        if on_interrupt == "return" and isinstance(interrupt, KeyboardInterrupt):
            return result
        interrupt.result = result
        raise interrupt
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
