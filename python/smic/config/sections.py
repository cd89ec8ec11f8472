"""The sections of a config as frozen, validated dataclasses, and :class:`Config` itself.

A :class:`Config` has the sections ``plant`` (physical parameters by the model's names),
``controller``, ``task``, ``environment``, ``sim`` and ``analysis`` (tunables of the run
metrics).  Every field has a dotted path
(``"plant.<parameter>"``, ``"controller.k_s"``, ``"task.reference.0.velocity"``, ``"sim.dt"``) that
:meth:`Config.replace`, :func:`smic.simulate` overrides and sweeps use.  Every bad value raises
:class:`~smic.ConfigError` naming the field, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from ..exceptions import ConfigError
from ..models import get_model
from ..plugins import load as _load_plugin
from .criteria import criteria_from_list
from .paths import SECTIONS, TOP_LEVEL, _set_path
from .values import (_array, _bool, _check_keys, _choice, _integer, _matrix, _number, _rows,
                     _show, _suggest, _vector)

#: the leaf types of a config that ``Config.to_dict`` returns as they are
_PLAIN = frozenset({float, int, str, bool, type(None)})

# --------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class ReferenceRow:
    """Desired trajectory of one task row: ``start + velocity t + velocity blends``.

    Attributes
    ----------
    start : float or None
        Value at t = 0; ``None`` takes the task value of the initial state.
    velocity : float
        Initial reference velocity [row unit / s].
    blends : tuple of (t0, dv, T)
        C^2 velocity changes: ``dv`` over ``T`` seconds starting at ``t0`` (quintic smoothstep).
    moves : tuple of (t0, dx, T)
        Rest-to-rest position changes ``dx * S((t - t0)/T)`` with the quintic ``S``.
    moves_absolute : bool
        The second entry of every move is the absolute value reached at its end (a row made of
        moves only: no velocity, blends or stop).
    stop_at : float or None
        Absolute final value reached by a final stop blend (its start time is computed).
    stop_offset : float or None
        Final value relative to ``start`` (alternative to ``stop_at``).
    stop_duration : float
        Duration of the stop blend [s].
    """

    start: float | None = None
    velocity: float = 0.0
    blends: tuple = ()
    moves: tuple = ()
    moves_absolute: bool = False
    stop_at: float | None = None
    stop_offset: float | None = None
    stop_duration: float = 0.2

    @staticmethod
    def from_dict(path, d) -> "ReferenceRow":
        _check_keys(path, d, [f.name for f in fields(ReferenceRow)])
        start = d.get("start")
        start = None if start is None else _number(f"{path}.start", start)
        blends = []
        for i, b in enumerate(_rows(f"{path}.blends", d.get("blends", ()), "[t0, dv, T]")):
            b = list(b) if not isinstance(b, Mapping) else [b.get("t0"), b.get("dv"), b.get("T")]
            if len(b) != 3:
                raise ConfigError(f"{path}.blends.{i} = {b!r}: expected [t0, dv, T]")
            blends.append((_number(f"{path}.blends.{i}.t0", b[0], 0.0),
                           _number(f"{path}.blends.{i}.dv", b[1]),
                           _number(f"{path}.blends.{i}.T", b[2], 0.0, strict=True, unit="s")))
        moves = []
        for i, b in enumerate(_rows(f"{path}.moves", d.get("moves", ()), "[t0, dx, T]")):
            b = list(b) if not isinstance(b, Mapping) else [b.get("t0"), b.get("dx"), b.get("T")]
            if len(b) != 3:
                raise ConfigError(f"{path}.moves.{i} = {b!r}: expected [t0, dx, T]")
            moves.append((_number(f"{path}.moves.{i}.t0", b[0], 0.0),
                          _number(f"{path}.moves.{i}.dx", b[1]),
                          _number(f"{path}.moves.{i}.T", b[2], 0.0, strict=True, unit="s")))
        stop_at, stop_off = d.get("stop_at"), d.get("stop_offset")
        if stop_at is not None and stop_off is not None:
            raise ConfigError(f"{path}: give stop_at or stop_offset, not both")
        if d.get("moves_absolute", False) and (blends or stop_at is not None or stop_off is not None
                                               or d.get("velocity", 0.0) != 0.0):
            raise ConfigError(f"{path}.moves_absolute = true: the row must consist of moves only "
                              "(velocity 0, no blends, no stop)")
        return ReferenceRow(
            start=start,
            velocity=_number(f"{path}.velocity", d.get("velocity", 0.0)),
            blends=tuple(blends),
            moves=tuple(moves),
            moves_absolute=_bool(f"{path}.moves_absolute", d.get("moves_absolute", False)),
            stop_at=None if stop_at is None else _number(f"{path}.stop_at", stop_at),
            stop_offset=None if stop_off is None else _number(f"{path}.stop_offset", stop_off),
            stop_duration=_number(f"{path}.stop_duration", d.get("stop_duration", 0.2), 0.0,
                                  strict=True, unit="s"),
        )


@dataclass(frozen=True)
class TaskConfig:
    """Desired task trajectory (one row per task coordinate) and desired contact force.

    Attributes
    ----------
    reference : list of tables (m,)
        One :class:`ReferenceRow` per task row, in the model's task-row order.
    F_d : vector (m,)
        Desired contact force in task coordinates [N]; with ``force`` given, derived from it.
        A nonzero number is refused on a task of several rows (it would be copied to every
        row): give the vector, or ``force``.
    secondary : list of str
        Task rows resolved in the null space of the others (at least one stays primary).
    force : float or None
        The contact force to press with [N], along the active surface's normal (positive
        pressing): sets ``F_d = force * force_map @ n`` **and** the stop of the force row's
        reference at the contact set point, ``n . p = offset + force / K_w``, so the force
        settles at ``force``. None (default): ``F_d`` and the reference stops as given.
    """

    reference: tuple
    F_d: tuple
    secondary: tuple = ()
    force: float | None = None

    @staticmethod
    def from_dict(path, d, m, rows=()) -> "TaskConfig":
        _check_keys(path, d, ["reference", "F_d", "secondary", "force"])
        secondary = d.get("secondary", ())
        if (not isinstance(secondary, (list, tuple))
                or not all(isinstance(s, str) for s in secondary)):
            raise ConfigError(f"{path}.secondary = {secondary!r}: expected a list of task row "
                              f"names from {list(rows)}")
        for s in secondary:
            _choice(f"{path}.secondary", s, tuple(rows))
        if len(set(secondary)) == len(rows):
            raise ConfigError(f"{path}.secondary = {list(secondary)}: at least one task row must "
                              "stay primary")
        rows_named = tuple(rows)
        rows = d.get("reference", [{}] * m)
        if isinstance(rows, Mapping):  # {"0": {...}} from dotted overrides
            if not all(str(k).isdigit() for k in rows):
                raise ConfigError(f"{path}.reference: rows are numbered 0..{m - 1}, got keys "
                                  f"{list(rows)}")
            rows = [rows[k] for k in sorted(rows, key=int)]
        if not isinstance(rows, (list, tuple)):
            raise ConfigError(f"{path}.reference = {rows!r}: expected a list of {m} rows "
                              f"(one table per task row)")
        if len(rows) != m:
            raise ConfigError(f"{path}.reference: expected {m} rows (one per task row), "
                              f"got {len(rows)}")
        F_d = d.get("F_d", 0.0)
        if (m > 1 and isinstance(F_d, (int, float, np.integer, np.floating))
                and not isinstance(F_d, bool) and F_d != 0):
            raise ConfigError(
                f"{path}.F_d = {F_d!r}: a number would be copied to every one of the {m} task "
                f"rows ({', '.join(rows_named)}); give the vector (one force per row), or "
                f"{path}.force = {F_d!r} for that force along the contact surface's normal "
                "(it also places the reference's stop at the contact set point)")
        force = d.get("force")
        return TaskConfig(
            reference=tuple(ReferenceRow.from_dict(f"{path}.reference.{i}", r)
                            for i, r in enumerate(rows)),
            F_d=_vector(f"{path}.F_d", F_d, m),
            secondary=tuple(secondary),
            force=None if force is None else _number(f"{path}.force", force, 0.0, strict=True,
                                                     unit="N"),
        )


@dataclass(frozen=True)
class SurfaceConfig:
    """Unilateral, frictionless, compliant contact plane ``n . p = offset``.

    A config has a contact surface only where it places one: by ``name`` (a contact surface of
    the model's description) or by ``normal`` (and ``offset``).  Without either the surface
    is off (``enabled = false``), so a config that names only a model holds its pose in free
    space instead of pressing into a default plane.  A run that would start with the end
    effector inside an enabled surface is a :class:`~smic.ConfigError` (see
    :func:`smic.prepare`) unless ``initial_penetration = true`` asks for it.

    Attributes
    ----------
    normal : vector (end-effector axes,)
        Outward normal of the plane, normalised on load; giving it places the surface.
    offset : float
        Plane offset ``n . p = offset`` [m].
    origin : "absolute" | "initial"
        ``offset`` in the world, or from the end effector's ``n . p_e`` at t = 0.
    stiffness : float
        Contact stiffness of the compliant surface [N/m].
    damping : float
        Contact damping [N*s/m] (acts only while in contact).
    enabled : bool
        Default: true where the surface is placed (``name`` or ``normal``), else false.
    initial_penetration : bool
        Allow a run that starts with the end effector inside the surface.
    name : str
        A contact surface of the model's description; its values fill the keys not given.
    """

    normal: tuple = (1.0, 0.0)
    offset: float = 0.0
    origin: str = "absolute"  # "absolute" | "initial": offset from n . p_e at t = 0
    stiffness: float = 1000.0
    damping: float = 0.0
    enabled: bool = False
    initial_penetration: bool = False
    name: str = ""

    @staticmethod
    def from_dict(path, d, dim, named=None) -> "SurfaceConfig":
        """``named``: the model's contact surfaces ``{name: {normal, offset, stiffness,
        damping}}`` (from its description); ``name = "wall"`` in ``d`` takes that surface's
        values for every key ``d`` does not give.  The config keeps the resolved values (and
        the name, for messages), so it round-trips."""
        _check_keys(path, d, [f.name for f in fields(SurfaceConfig)])
        name = d.get("name", "")
        if name != "":
            named = named or {}
            if not isinstance(name, str) or name not in named:
                raise ConfigError(f"{path}.name = {name!r}: "
                                  + (f"must be one of {', '.join(map(repr, named))}"
                                     f"{_suggest(name, list(named))}" if named else
                                     "this model's description defines no contact_surfaces"))
            d = {**named[name], **{k: v for k, v in d.items() if k != "name"}}
        placed = "normal" in d
        enabled = _bool(f"{path}.enabled", d.get("enabled", placed))
        # a surface described but not placed is a mistake, not a silent "off"
        if not placed and (enabled or ("enabled" not in d and d)):
            given = sorted(k for k in d if k != "enabled")
            raise ConfigError(
                f"{path}: {'enabled = true' if 'enabled' in d else ', '.join(given)} without "
                f"a place for the surface; give {path}.name (one of the model's contact "
                f"surfaces: {', '.join(map(repr, named or {})) or 'none defined'}) or "
                f"{path}.normal (and offset), or set {path}.enabled = false")
        n = np.array(_vector(f"{path}.normal", d.get("normal", [1.0] + [0.0] * (dim - 1)), dim))
        if np.linalg.norm(n) < 1e-12:
            raise ConfigError(f"{path}.normal = {n.tolist()}: must be a nonzero vector")
        if abs(np.linalg.norm(n) - 1.0) > 4e-16:  # TOML round trip: do not renormalise a unit n
            n = n / np.linalg.norm(n)
        return SurfaceConfig(
            normal=tuple(float(x) for x in n),
            offset=_number(f"{path}.offset", d.get("offset", 0.0), unit="m"),
            origin=_choice(f"{path}.origin", d.get("origin", "absolute"), ("absolute", "initial")),
            stiffness=_number(f"{path}.stiffness", d.get("stiffness", 1000.0), 0.0, unit="N/m"),
            damping=_number(f"{path}.damping", d.get("damping", 0.0), 0.0, unit="N*s/m"),
            enabled=enabled,
            initial_penetration=_bool(f"{path}.initial_penetration",
                                      d.get("initial_penetration", False)),
            name=name,
        )


@dataclass(frozen=True)
class RoadConfig:
    """Road input u_r(t) on every flexible coordinate (zero in every paper scenario).

    Attributes
    ----------
    kind : "none" | "step" | "sine"
        Shape of the road displacement.
    amplitude : float
        Step height or sine amplitude [m].
    t0 : float
        Start time of the input [s].
    frequency : float
        Sine frequency [Hz].
    """

    kind: str = "none"  # "none" | "step" | "sine"
    amplitude: float = 0.0
    t0: float = 0.0
    frequency: float = 0.0

    @staticmethod
    def from_dict(path, d) -> "RoadConfig":
        _check_keys(path, d, [f.name for f in fields(RoadConfig)])
        return RoadConfig(
            kind=_choice(f"{path}.kind", d.get("kind", "none"), ("none", "step", "sine")),
            amplitude=_number(f"{path}.amplitude", d.get("amplitude", 0.0), unit="m"),
            t0=_number(f"{path}.t0", d.get("t0", 0.0), 0.0, unit="s"),
            frequency=_number(f"{path}.frequency", d.get("frequency", 0.0), 0.0, unit="Hz"),
        )


@dataclass(frozen=True)
class EnvironmentConfig:
    """The robot's surroundings.

    Attributes
    ----------
    surface : table
        The contact surface (:class:`SurfaceConfig`).
    road : table
        The road input (:class:`RoadConfig`).
    """

    surface: SurfaceConfig
    road: RoadConfig

    @staticmethod
    def from_dict(path, d, dim, named=None) -> "EnvironmentConfig":
        _check_keys(path, d, ["surface", "road"])
        return EnvironmentConfig(SurfaceConfig.from_dict(f"{path}.surface", d.get("surface", {}),
                                                         dim, named),
                                 RoadConfig.from_dict(f"{path}.road", d.get("road", {})))


@dataclass(frozen=True)
class ControllerConfig:
    """Sliding mode impedance controller (docs/method.md §1.6–§1.10) and its baselines.

    Attributes
    ----------
    law : "smic" | "impedance"
        SMIC, or classical computed-torque impedance control (no sliding mode).
    fast : "none" | "eta" | "ydot"
        Fast law: none, (26) on eta = [Z1 - Zbar1; Z2], or (27) on H12^T y_dot.
    K_p : matrix
        Fast gain: (nslow, nslow) for "ydot" (scalar -> times I), (nslow, 2 ny) for "eta".
    contact_force_compensation : bool
        [D-1] add J^T F to the slow law (false = paper-strict).
    slow_configuration : "measured" | "quasi_static" | "rigid"
        Where the slow law evaluates its model (§1.8, [D-6]).
    M_m, B_m, K_m, K_f : matrix (m, m)
        Target impedance (13).
    F1, F2, A : matrix (m, m)
        Sliding surface (14) and compensator (15).
    k_s, beta, phi : vector (m,)
        Sliding gain, integral gain and boundary layer of (19)–(20).
    k_m : float
        Damped least-squares regularisation (24) [m^2].
    K_N : float
        Null-space damping [D-3] [1/s] (redundant tasks only).
    model : mapping
        The controller's own model parameters where they differ from the plant (mismatch).
    saturation : "off" | "effort" | mapping
        Clip the applied input to ``|u_a| <= u_max,a``: off (default), the effort limits of
        the model's description (``"effort"``), or ``{actuated coordinate: u_max}`` [N or N m]
        (coordinates not named are not clipped).  Channel ``u.<a>`` is the clipped input.
    gains : "" | "auto"
        ``"auto"``: :func:`smic.design` chooses every gain this section does not give
        (listed in ``given``); ``""`` (default): the gains are as written.
    given : tuple of str
        With ``gains = "auto"``, the gain fields the document gave explicitly (they win).
    """

    law: str = "smic"
    fast: str = "none"
    K_p: tuple = ()
    contact_force_compensation: bool = True
    slow_configuration: str = "measured"
    M_m: tuple = ()
    B_m: tuple = ()
    K_m: tuple = ()
    K_f: tuple = ()
    F1: tuple = ()
    F2: tuple = ()
    A: tuple = ()
    k_s: tuple = ()
    beta: tuple = ()
    phi: tuple = ()
    k_m: float = 1e-4
    K_N: float = 0.0
    model: Mapping = field(default_factory=lambda: MappingProxyType({}))
    saturation: Any = "off"
    gains: str = ""
    given: tuple = ()

    def inactive_settings(self) -> list[str]:
        """The settings of this section that select something which does nothing (one message
        each; :func:`smic.simulate` warns them with :class:`smic.SettingWarning`)."""
        out = []
        if (self.fast != "none" and self.gains != "auto"
                and not any(float(v) != 0.0 for row in self.K_p for v in
                            (row if isinstance(row, tuple) else (row,)))):
            out.append(f"controller.fast = {self.fast!r} with controller.K_p = 0: the fast law "
                       "adds nothing (the run equals fast = 'none'); give controller.K_p, or "
                       "controller.gains = \"auto\" to design it")
        return out

    @staticmethod
    def from_dict(path, d, model) -> "ControllerConfig":
        _check_keys(path, d, [f.name for f in fields(ControllerConfig)])
        m, ns, ny = model.m, model.nslow, model.ny
        fast = _choice(f"{path}.fast", d.get("fast", "none"), ("none", "eta", "ydot"))
        kp = d.get("K_p", 0.0)
        if fast == "eta":
            K_p = _matrix(f"{path}.K_p", kp, ns, cols=2 * ny)
        else:
            K_p = _matrix(f"{path}.K_p", kp, ns, kind="psd" if fast == "ydot" else None)
        mm = d.get("model", {})
        _check_keys(f"{path}.model", mm, list(model.parameters))
        mm = {k: model.check_parameter(k, v, f"{path}.model") for k, v in mm.items()}
        return ControllerConfig(
            law=_choice(f"{path}.law", d.get("law", "smic"), ("smic", "impedance")),
            fast=fast,
            K_p=K_p,
            contact_force_compensation=_bool(f"{path}.contact_force_compensation",
                                             d.get("contact_force_compensation", True)),
            slow_configuration=_choice(f"{path}.slow_configuration",
                                       d.get("slow_configuration", "measured"),
                                       ("measured", "quasi_static", "rigid")),
            M_m=_matrix(f"{path}.M_m", d.get("M_m", 1.0), m, "spd"),
            B_m=_matrix(f"{path}.B_m", d.get("B_m", 1.0), m, "spd"),
            K_m=_matrix(f"{path}.K_m", d.get("K_m", 1.0), m, "spd"),
            K_f=_matrix(f"{path}.K_f", d.get("K_f", 0.0), m, "psd"),
            F1=_matrix(f"{path}.F1", d.get("F1", 1.0), m),
            F2=_matrix(f"{path}.F2", d.get("F2", 1.0), m, "invertible"),
            A=_matrix(f"{path}.A", d.get("A", -1.0), m),
            k_s=_vector(f"{path}.k_s", d.get("k_s", 0.0), m, 0.0),
            beta=_vector(f"{path}.beta", d.get("beta", 0.0), m, 0.0),
            phi=_vector(f"{path}.phi", d.get("phi", 0.05), m, 0.0, strict=True),
            k_m=_number(f"{path}.k_m", d.get("k_m", 1e-4), 0.0, unit="m^2"),
            K_N=_number(f"{path}.K_N", d.get("K_N", 0.0), 0.0, unit="1/s"),
            model=MappingProxyType(mm),
            saturation=_saturation(f"{path}.saturation", d.get("saturation", "off"), model),
            gains=_choice(f"{path}.gains", d.get("gains", ""), ("", "auto")),
            given=_given(path, d) if d.get("gains", "") == "auto" else (),
        )


#: the fields of [controller] that smic.design chooses when gains = "auto"
DESIGNED_GAINS = ("M_m", "B_m", "K_m", "K_f", "F1", "F2", "A", "k_s", "beta", "phi", "fast",
                  "K_p", "K_N")


def _given(path, d) -> tuple:
    """The designed gain fields a document gives explicitly (``given`` itself if present:
    the round trip of a Config keeps what the user wrote, not the filled-in defaults)."""
    if "given" in d:
        g = d["given"]
        if (not isinstance(g, (list, tuple))
                or any(not isinstance(k, str) or k not in DESIGNED_GAINS for k in g)):
            raise ConfigError(f"{path}.given = {g!r}: expected a list of gain fields from "
                              f"{', '.join(DESIGNED_GAINS)}")
        return tuple(sorted(g))
    return tuple(sorted(k for k in d if k in DESIGNED_GAINS))


def _saturation(path, v, model):
    """``"off"``, ``"effort"`` or a read-only ``{actuated coordinate: u_max > 0}``."""
    if isinstance(v, str):
        return _choice(path, v, ("off", "effort"))
    if not isinstance(v, Mapping):
        raise ConfigError(f"{path} = {v!r}: expected 'off', 'effort' (the description's effort "
                          f"limits) or a table {{actuated coordinate = u_max}} over "
                          f"{', '.join(model.actuated)}")
    for k in v:
        if k not in model.actuated:
            raise ConfigError(f"{path}.{k}: not an actuated coordinate of model {model.name}"
                              f"{_suggest(k, model.actuated)}; actuated: "
                              f"{', '.join(model.actuated)}")
    return MappingProxyType({k: _number(f"{path}.{k}", x, 0.0, strict=True, unit="N or N*m")
                             for k, x in v.items()})


def _limit_table(path, v, names, pair):
    """``{name: [lower, upper]}`` (``pair``) or ``{name: v_max}`` (symmetric, > 0), read-only."""
    if not isinstance(v, Mapping):
        raise ConfigError(f"{path} = {v!r}: expected a table {{name = "
                          f"{'[lower, upper]' if pair else 'v_max'}}} over {', '.join(names)}")
    out = {}
    for k, x in v.items():
        if k not in names:
            raise ConfigError(f"{path}.{k}: not one of the model's names{_suggest(k, names)}; "
                              f"allowed: {', '.join(names)}")
        if pair:
            if not isinstance(x, (list, tuple)) or len(x) != 2:
                raise ConfigError(f"{path}.{k} = {x!r}: expected [lower, upper]")
            lo, hi = _number(f"{path}.{k}.0", x[0]), _number(f"{path}.{k}.1", x[1])
            if not lo < hi:
                raise ConfigError(f"{path}.{k} = [{lo}, {hi}]: lower must be < upper")
            out[k] = (lo, hi)
        else:
            out[k] = _number(f"{path}.{k}", x, 0.0, strict=True)
    return MappingProxyType(out)


MAX_STEPS = 200_000_000
#: largest recording of one run (time and every channel, float64) [bytes]
MAX_RECORD_BYTES = 2 * 1024**3
#: largest sim.state_bound: squares of the state (energy, ...) stay finite in float64
MAX_STATE_BOUND = 1e150


@dataclass(frozen=True)
class SimConfig:
    """Integration and recording.

    Attributes
    ----------
    dt : float            fixed step [s]
    t_final : float       horizon [s]
    integrator : str      "rk4" (default), "heun" or "semi_implicit_euler"
    record_every : int    record every N steps (and the initial state)
    control_period : float  0: controller at every stage; > 0: zero-order hold with this period [s]
    state_bound : float   divergence bound on every state component
    plant : str           "flexible" (full model) or "rigid" (slow model (8), y locked)
    q0, qd0 : tuple       initial coordinates (nq) and velocities (nv), in the model's order
    start : str           "equilibrium": flexible coordinates at static equilibrium; "given": q0
    min_dls_ratio : float
        In [0, 1); 0 (default) = off.  At every recorded sample the run stops with status
        ``"ill-conditioned task Jacobian"`` (code 4) when the damped pseudo-inverse (24) delivers
        less than this fraction of the commanded task motion in its worst direction:
        ``r = s^2 / (s^2 + controller.k_m) < min_dls_ratio`` with ``s`` the smallest singular
        value of the task Jacobian on the primary rows (channel ``jac.sigma_min``).  E.g. 0.5
        stops once ``s < sqrt(k_m)``.  With ``k_m = 0`` the ratio is 1 unless J is singular.
    limits : str
        ``"warn"`` (default): one :class:`smic.LimitWarning` per run that leaves a position or
        velocity limit, naming the coordinate, the worst value, the limit and when; ``"stop"``:
        the run fails with status ``"limit exceeded"`` (``_core.Status.LIMIT_EXCEEDED``) at the
        first step outside, the trajectory kept up to the last good sample; ``"off"``.
    position_limits : mapping
        ``{coordinate: [lower, upper]}`` [m or rad]; overrides the description's limits.
    velocity_limits : mapping
        ``{velocity: v_max}`` (``|v| <= v_max``) [m/s or rad/s]; overrides the description's.
    """

    dt: float = 2e-4
    t_final: float = 8.0
    integrator: str = "rk4"
    record_every: int = 5
    control_period: float = 0.0
    state_bound: float = 1e6
    plant: str = "flexible"
    q0: tuple = ()
    qd0: tuple = ()
    start: str = "equilibrium"
    min_dls_ratio: float = 0.0
    limits: str = "warn"
    position_limits: Mapping = field(default_factory=lambda: MappingProxyType({}))
    velocity_limits: Mapping = field(default_factory=lambda: MappingProxyType({}))

    @staticmethod
    def from_dict(path, d, model) -> "SimConfig":
        _check_keys(path, d, [f.name for f in fields(SimConfig)])
        dt = _number(f"{path}.dt", d.get("dt", 2e-4), 0.0, strict=True, unit="s")
        tf = _number(f"{path}.t_final", d.get("t_final", 8.0), 0.0, strict=True, unit="s")
        if tf / dt > MAX_STEPS:
            raise ConfigError(f"{path}.t_final / {path}.dt = {tf / dt:.3g} steps: at most "
                              f"{MAX_STEPS:.0e} steps per run")
        if tf < dt:
            raise ConfigError(f"{path}.t_final = {tf}: must be >= {path}.dt = {dt} s (at least "
                              "one step)")
        cp = _number(f"{path}.control_period", d.get("control_period", 0.0), 0.0, unit="s")
        if cp / dt > MAX_STEPS:
            raise ConfigError(f"{path}.control_period = {cp}: at most {MAX_STEPS:.0e} steps of "
                              f"{path}.dt = {dt}")
        if cp > 0 and abs(cp / dt - round(cp / dt)) > 1e-9 * max(1.0, cp / dt):
            raise ConfigError(f"{path}.control_period = {cp}: must be a whole multiple of "
                              f"{path}.dt = {dt}")
        nq = model.nq
        cfg = SimConfig(
            dt=dt,
            t_final=tf,
            integrator=_choice(f"{path}.integrator", d.get("integrator", "rk4"),
                               ("rk4", "heun", "semi_implicit_euler")),
            record_every=_integer(f"{path}.record_every", d.get("record_every", 5), 1, MAX_STEPS),
            control_period=cp,
            state_bound=_number(f"{path}.state_bound", d.get("state_bound", 1e6), 0.0, True,
                                MAX_STATE_BOUND),
            plant=_choice(f"{path}.plant", d.get("plant", "flexible"), ("flexible", "rigid")),
            q0=_vector(f"{path}.q0", d.get("q0", 0.0), nq),
            qd0=_vector(f"{path}.qd0", d.get("qd0", 0.0), model.nv),
            start=_choice(f"{path}.start", d.get("start", "equilibrium"), ("equilibrium", "given")),
            min_dls_ratio=_number(f"{path}.min_dls_ratio", d.get("min_dls_ratio", 0.0)),
            limits=_choice(f"{path}.limits", d.get("limits", "warn"), ("off", "warn", "stop")),
            position_limits=_limit_table(f"{path}.position_limits", d.get("position_limits", {}),
                                         model.coordinates, pair=True),
            velocity_limits=_limit_table(f"{path}.velocity_limits", d.get("velocity_limits", {}),
                                         model.velocities, pair=False),
        )
        if not 0.0 <= cfg.min_dls_ratio < 1.0:  # r = s^2 / (s^2 + k_m) < 1: 1 would always fail
            raise ConfigError(f"{path}.min_dls_ratio = {cfg.min_dls_ratio}: must be in [0, 1) "
                              "(0: off; the fraction of the commanded task motion the damped "
                              "pseudo-inverse must deliver)")
        for name in ("q0", "qd0"):
            big = [abs(v) for v in getattr(cfg, name) if abs(v) > cfg.state_bound]
            if big:
                raise ConfigError(f"{path}.{name} = {list(getattr(cfg, name))}: every entry must "
                                  f"be within {path}.state_bound = {cfg.state_bound:g}")
        rows = int(round(tf / dt)) // cfg.record_every + 1
        size = rows * (1 + len(model.channels)) * 8
        if size > MAX_RECORD_BYTES:
            need = math.ceil(int(round(tf / dt)) * (1 + len(model.channels)) * 8
                             / MAX_RECORD_BYTES)
            raise ConfigError(f"{path}.record_every = {cfg.record_every}: the recording would "
                              f"take {size / 1024**3:.3g} GiB (at most "
                              f"{MAX_RECORD_BYTES / 1024**3:g} GiB); use record_every >= {need}")
        return cfg


#: band b_c of deflection_settling_time for a flexible coordinate not named in
#: analysis.deflection_band [m or rad: the coordinate's SI unit]
DEFAULT_DEFLECTION_BAND = 1.5e-4


@dataclass(frozen=True)
class AnalysisConfig:
    """Tunables of the run metrics (``smic.analyze`` and the sweep columns).

    Attributes
    ----------
    tail : float             window of F_final at the end of the run [s], > 0
    force_band : float       relative band of F_settling_time (of F_d), > 0
    contact_grace : float    time after t_contact before a lost contact counts [s], >= 0
    deflection_band : mapping
        ``{flexible coordinate: band}`` of deflection_settling_time [the coordinate's unit],
        each > 0; every flexible coordinate of the model, :data:`DEFAULT_DEFLECTION_BAND`
        unless given.
    """

    tail: float = 1.0
    force_band: float = 0.05
    contact_grace: float = 0.05
    deflection_band: Mapping = field(default_factory=lambda: MappingProxyType({}))

    @staticmethod
    def from_dict(path, d, flexible) -> "AnalysisConfig":
        _check_keys(path, d, [f.name for f in fields(AnalysisConfig)])
        bands = d.get("deflection_band", {})
        if not isinstance(bands, Mapping):
            raise ConfigError(f"{path}.deflection_band = {bands!r}: expected a table "
                              f"{{coordinate = band}} over the flexible coordinates "
                              f"({', '.join(flexible) or 'none'})")
        for c in bands:
            if c not in flexible:
                raise ConfigError(f"{path}.deflection_band.{c}: not a flexible coordinate of the "
                                  f"model{_suggest(c, flexible)}; flexible coordinates: "
                                  f"{', '.join(flexible) or 'none'}")
        return AnalysisConfig(
            tail=_number(f"{path}.tail", d.get("tail", 1.0), 0.0, strict=True, unit="s"),
            force_band=_number(f"{path}.force_band", d.get("force_band", 0.05), 0.0,
                               strict=True),
            contact_grace=_number(f"{path}.contact_grace", d.get("contact_grace", 0.05), 0.0,
                                  unit="s"),
            deflection_band=MappingProxyType({
                c: _number(f"{path}.deflection_band.{c}",
                           bands.get(c, DEFAULT_DEFLECTION_BAND), 0.0, strict=True)
                for c in flexible}),
        )




@dataclass(frozen=True)
class Config:
    """A complete, validated simulation configuration (immutable).

    Build one with :func:`smic.scenario`, :func:`load_config` or :meth:`Config.from_dict`;
    derive variants with :meth:`replace` and dotted paths.
    """

    model: str
    plant: Mapping
    controller: ControllerConfig
    task: TaskConfig
    environment: EnvironmentConfig
    sim: SimConfig
    name: str = ""
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)
    #: declared acceptance criteria (``[[criteria]]``), evaluated on the run's metrics
    criteria: tuple = ()
    #: registered figure set ``smic run`` draws ("": the library's figures by role)
    figures: str = ""

    # -- construction -----------------------------------------------------------------------
    @staticmethod
    def from_dict(d: Mapping) -> "Config":
        """Validate a nested dict (the TOML layout) into a Config."""
        _check_keys("config", d, [*TOP_LEVEL, *SECTIONS])
        if "model" not in d:
            raise ConfigError("config.model: missing (the name of a registered model, see "
                              "smic.list_models(), or model_file = 'robot.toml')")
        if not isinstance(d["model"], str):
            raise ConfigError(f"config.model = {d['model']!r}: expected a model name (a string)")
        if not isinstance(d.get("name", ""), str):
            raise ConfigError(f"config.name = {d['name']!r}: expected a string")
        model = get_model(d["model"])
        cfg = Config(
            model=model.name,
            **{s: build_section(s, d.get(s, {}), model) for s in SECTIONS},
            name=d.get("name", ""),
            criteria=criteria_from_list("criteria", d.get("criteria", ())),
            figures=_figure_set(d.get("figures", "")),
        )
        cross_checks(model, cfg)
        return _with_force(model, cfg)

    def to_dict(self) -> dict:
        """Plain nested dict (lists, floats, strings, bools); ``from_dict`` inverts it."""

        def conv(v):
            if type(v) in _PLAIN:  # the leaves, most values: no dataclass or ABC checks
                return v
            if dataclasses.is_dataclass(v):
                return {f.name: conv(getattr(v, f.name)) for f in fields(v)
                        if getattr(v, f.name) is not None}
            if isinstance(v, Mapping):
                return {k: conv(x) for k, x in v.items()}
            if isinstance(v, tuple):
                return [conv(x) for x in v]
            return v

        out = {"model": self.model, "name": self.name}
        for s in SECTIONS:
            out[s] = conv(getattr(self, s))
        if self.figures:
            out["figures"] = self.figures
        if self.criteria:
            out["criteria"] = [c.to_dict() for c in self.criteria]
        return out

    def replace(self, overrides: Mapping[str, Any] | None = None, **kw) -> "Config":
        """Return a copy with dotted-path overrides applied and validated.

        Examples
        --------
        >>> cfg.replace({"sim.dt": 1e-4, "controller.beta": 400.0})      # doctest: +SKIP
        """
        if overrides is not None and not isinstance(overrides, Mapping):
            raise ConfigError(f"overrides = {overrides!r}: expected a mapping of dotted paths to "
                              "values, e.g. {'sim.dt': 1e-4}")
        items = dict(overrides or {})
        items.update(kw)
        if not items:
            return self
        d = self.to_dict()
        set_paths(d, items)
        ctl = d.get("controller", {})
        if ctl.get("gains") == "auto":  # an overridden gain is given: it wins over the design
            set_here = {str(p).split(".")[1] for p in items
                        if str(p).startswith("controller.") and str(p).count(".") >= 1}
            ctl["given"] = sorted(set(ctl.get("given", ())) | (set_here & set(DESIGNED_GAINS)))
        return Config.from_dict(d)

    def get(self, path: str):
        """Value at a dotted path, e.g. ``cfg.get("controller.k_s")``."""
        return get_path(self.to_dict(), path)


def set_paths(d: dict, items: Mapping) -> None:
    """Set dotted paths in a config document (as :meth:`Config.replace` does): ``task.force``
    derives ``task.F_d``, so setting one of them drops the other."""
    for path, value in items.items():
        _set_path(d, path, value)
    if any(str(p) == "task.force" for p in items):
        d.get("task", {}).pop("F_d", None)
    elif any(str(p).startswith("task.F_d") for p in items):
        d.get("task", {}).pop("force", None)


def _with_force(model, cfg: Config) -> Config:
    """``cfg`` with ``task.F_d`` derived from ``task.force`` (N along the surface normal):
    ``F_d = force * force_map @ n``.  A document that gives both must agree."""
    force = cfg.task.force
    if force is None:
        return cfg
    surf = cfg.environment.surface
    if not surf.enabled or surf.stiffness <= 0:
        raise ConfigError(f"task.force = {force!r} N: no stiff contact surface is enabled to "
                          "press on (environment.surface.name or normal, stiffness > 0)")
    F_d = tuple(float(v) for v in force * (np.array(model.force_map) @ np.array(surf.normal)))
    if not any(F_d):
        raise ConfigError(f"task.force = {force!r} N: no task row takes a force along the "
                          f"surface normal {list(surf.normal)} (the model's force map); give "
                          "task.F_d")
    given = cfg.task.F_d
    if any(given) and not np.allclose(given, F_d, rtol=1e-12, atol=0.0):
        raise ConfigError(f"task.F_d = {list(given)} disagrees with task.force = {force!r} N, "
                          f"which gives F_d = {list(F_d)} on the surface normal "
                          f"{list(surf.normal)}: give one of them")
    return dataclasses.replace(cfg, task=dataclasses.replace(cfg.task, F_d=F_d))


def get_path(d: Mapping, path: str):
    """The value at a dotted path of a config's :meth:`Config.to_dict` (what ``Config.get``
    returns; a caller holding the dict looks up several paths without serialising again)."""
    if not isinstance(path, str):
        raise ConfigError(f"{path!r}: expected a dotted path such as 'sim.dt'")
    cur: Any = d
    for part in path.split("."):
        if isinstance(cur, list):
            if not part.isdigit() or int(part) >= len(cur):
                raise ConfigError(f"{path}: index {part!r} is invalid (length {len(cur)})")
            cur = cur[int(part)]
        elif isinstance(cur, Mapping) and part in cur:
            cur = cur[part]
        else:
            raise ConfigError(f"{path}: no such field")
    return cur


def _plant(d, model) -> Mapping:
    _check_keys("plant", d, list(model.parameters))
    full = dict(model.parameters)
    full.update({k: model.check_parameter(k, v) for k, v in d.items()})
    return MappingProxyType(full)


#: how :meth:`Config.from_dict` validates each section from its table (a section's checks read
#: only that table and the model)
_SECTION_BUILDERS = {
    "plant": _plant,
    "controller": lambda d, model: ControllerConfig.from_dict("controller", d, model),
    "task": lambda d, model: TaskConfig.from_dict("task", d, model.m, model.task_rows),
    "environment": lambda d, model: EnvironmentConfig.from_dict(
        "environment", d, len(model.ee_axes), model.contact_surfaces),
    "sim": lambda d, model: SimConfig.from_dict("sim", d, model),
    "analysis": lambda d, model: AnalysisConfig.from_dict("analysis", d, model.flexible),
}


def build_section(section: str, d, model):
    """Section ``section`` of a config validated from its table ``d`` (as in from_dict)."""
    return _SECTION_BUILDERS[section](d, model)


#: the paths the checks across sections (:func:`cross_checks`) read
CROSS_CHECKED = ("plant", "sim.q0", "controller.model")


def cross_checks(model, cfg) -> None:
    """The checks of :meth:`Config.from_dict` that read more than one section (they read the
    paths :data:`CROSS_CHECKED`): the inertia matrix at ``sim.q0`` is positive definite with
    the plant's parameters and with the controller's model."""
    check_inertia(model, cfg.sim.q0, cfg.plant, "plant")
    if cfg.controller.model:
        check_inertia(model, cfg.sim.q0, {**cfg.plant, **cfg.controller.model},
                      "controller.model")


#: The dependency map of the checks: the fields each validated by its own checker call
#: alone (no other check of its section or across sections reads it).  A sweep validates a new
#: value of one of them by repeating that checker (:func:`smic.config.values.check`, the call
#: recorded while validating the base) instead of the whole config; any other swept path
#: rebuilds its section and re-runs :func:`cross_checks` if it is below :data:`CROSS_CHECKED`.
#: A field that gains a check reading another field must leave this list;
#: tests/test_sweep_tax.py holds each against :meth:`Config.replace` on good and bad values.
INDEPENDENT_FIELDS = (
    *(f"controller.{k}" for k in ("law", "contact_force_compensation", "slow_configuration",
                                  "M_m", "B_m", "K_m", "K_f", "F1", "F2", "A", "k_s", "beta",
                                  "phi", "k_m", "K_N")),
    *(f"environment.surface.{k}" for k in ("offset", "origin", "stiffness", "damping",
                                           "initial_penetration")),
    *(f"environment.road.{k}" for k in ("kind", "amplitude", "t0", "frequency")),
    *(f"sim.{k}" for k in ("integrator", "plant", "start", "limits")),
    *(f"analysis.{k}" for k in ("tail", "force_band", "contact_grace")),
)


def _figure_set(name) -> str:
    """A registered figure set's name ("" = the library's figures by role)."""
    if not isinstance(name, str):
        raise ConfigError(f"figures = {name!r}: expected the name of a registered figure set")
    if name:
        _load_plugin("figures", name, "figures")
    return name


def check_inertia(model, q, params, field="plant") -> None:
    """Raise ConfigError if the inertia matrix (in the state velocities) is not positive
    definite at ``q`` with the parameters ``params`` (masses and inertias are named)."""
    fn = "M_v" if "M_v" in model.functions else "M"
    M = model.evaluate(fn, np.asarray(q, float), model.parameter_vector(params, field))[0]
    try:
        ok = bool(np.all(np.isfinite(M))) and np.linalg.eigvalsh(0.5 * (M + M.T)).min() > 0
    except np.linalg.LinAlgError:
        ok = False
    if not ok:
        inertial = [k for k, u in model.parameter_units.items() if u in ("kg", "kg*m^2")]
        lam = np.linalg.eigvals(M).real.min() if np.all(np.isfinite(M)) else float("nan")
        values = ", ".join(f"{k} = {params[k]:g}" for k in inertial)
        raise ConfigError(f"{field}: the inertia matrix M(q0) is not positive definite (smallest "
                          f"eigenvalue {lam:.3g}) with {values}; masses and inertias must "
                          "describe physical bodies")
