"""Acceptance metrics for Model 2 (docs/method.md §3.10): the wall scenario of §3.8.

This module turns one closed-loop Model-2 result into the acceptance criteria of docs/method.md §3.10
(ids ``M2-*``) and a summary dictionary. The table and JSON helpers, the :class:`Criterion`
record and its conventions (a NaN measurement fails, a float limit is an upper bound, a tuple
``(lo, hi)`` a closed interval) are those of :mod:`smic.metrics`.

It depends on NumPy and :mod:`smic.metrics` only. The diagnostic ``lat_map`` (not a criterion:
it is zero by construction) evaluates the generated velocity map S(q) of
``smic.get_model("model2")``, imported lazily; a caller can pass its own ``velocity_map``
instead (see :func:`model2_metrics`).

The result object
-----------------
Any object ``r`` with

``r.time``
    ``(nt,)`` float array, time [s], increasing.
``r[name]``
    ``(nt,)`` float array for a channel name. Channels used: ``q.<coord>`` for the 12
    coordinates ``z_b, theta_b, phi_b, x_b, y_b, psi_b, theta_l, theta_r, theta1..theta4``
    [m or rad]; ``qd.<velocity>`` for the 9 state velocities ``z_b, theta_b, phi_b, theta_l,
    theta_r, theta1..theta4`` [m/s or rad/s] (base speed, ``lat_map``); ``ee.x``, ``ee.y``,
    ``ee.z`` [m]; ``f.contact`` (F_n >= 0 [N]); ``xd.x_e``, ``xd.z_e`` (desired x_e,d, z_e,d [m]).
``r.meta``
    dict; used: ``F_d`` [N] (default 2.5), ``dt`` [s] (default: median sample spacing).
``r.config`` (optional)
    ``r.config.plant`` mapping with ``r_w`` [m] and ``b_w`` [m] (defaults 0.2 and 0.5, spec
    [A-2.2]) and every other plant parameter, passed to the generated S(q).

Metric definitions (exact)
--------------------------
All "for all t" maxima are over the recorded samples; windows include their end points (with
a 1e-9 s tolerance), ``t >= t0`` means ``t >= t0 - 1e-9``.

t_c
    Time of the first sample with F_n > 0 [s] (:func:`smic.metrics.contact_time`); NaN if
    there is none.
F̄
    Mean of F_n over the samples with t >= T - 2 s [N].
Contact loss (M2-2b)
    (Number of samples with t >= t_c + 1 s and F_n <= 0) x sample spacing [s]; must be 0.
Heading, pitch (M2-4)
    heading = psi_b + theta1, pitch = theta2 + theta3 + theta4 from the ``q.*`` channels; the
    heading error to 85 deg is wrapped to (-180, 180] deg.
Base speed (M2-7, M2-8)
    v_b = sqrt(x_b'^2 + y_b'^2) = (r_w/2)|theta_l' + theta_r'| (exact under the rolling
    constraint) from ``qd.theta_l``, ``qd.theta_r``; without those channels, central
    differences of ``q.x_b``, ``q.y_b`` (:func:`numpy.gradient`).
Jumps (M2-8)
    Peak-to-peak (max - min) of v_b, z_b, theta_b, phi_b over [t_c - 0.1, t_c + 0.5] s. For
    scale, the summary also holds the peak-to-peak over the same-length window
    [t_c - 0.7, t_c - 0.1] s before contact.
Constraints (M2-9)
    (a) max_t |c(t) - c(0)| with c = psi_b - r_w (theta_r - theta_l)/(2 b_w) [rad], from the
    recorded coordinates (psi_b and the wheel angles are integrated independently by the
    simulator, so this checks the integration of the holonomic yaw relation).
    (b) max_t |-sin(psi_b) x_b' + cos(psi_b) y_b'| [m/s] with x_b', y_b' the central
    differences of the recorded x_b, y_b (``lat_fd``; interior samples): the lateral rear-axle
    velocity of the simulated motion against the recorded heading, independent of S.  It
    carries the O(h^2) difference error of the recording interval h (about 2e-6 m/s at
    h = 2 ms in the wall scenario, against the 1e-4 m/s limit); a heading off by 1e-3 rad at
    1 m/s shows as 1e-3 m/s.
    ``lat_map`` (diagnostic, no criterion): the same with (x_b', y_b') rows 3, 4 of
    q' = S(q) v, S the generated velocity map at every recorded (q, v); it is zero by the
    construction of S, whatever the motion, so it cannot fail.

Without contact nothing raises: every contact-dependent criterion is NaN and fails.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import numpy as np

from ..analysis.criteria import Criterion, evaluate, format_table, to_jsonable
from .criteria import load_criteria
from .metrics_model1 import _ChannelCache, contact_time
from .metrics_model1 import _masked_max as _mmax
from .metrics_model1 import _masked_mean as _mmean
from .metrics_model1 import _masked_min as _mmin

__all__ = [
    "Criterion",
    "named_metrics",
    "model2_metrics",
    "model2_summary",
    "base_speed",
    "yaw_invariant",
    "lateral_velocity",
    "format_table",
    "to_jsonable",
]

# docs/method.md §3.8-§3.10 values; F_d and the plant parameters come from the result when it has them
_F_D = 2.5  # N
_Y_D = 4.5  # m, desired y_e on the wall
_HEADING_D = math.radians(85.0)  # rad
_R_W = 0.2  # m
_B_W = 0.5  # m
_TOL = 1e-9  # s, window end-point tolerance
_DEG = 180.0 / math.pi
_MM = 1e3

_JUMP_WINDOW = (-0.1, 0.5)  # s relative to t_c (M2-8)


def _after(t: np.ndarray, t0: float) -> np.ndarray:
    """``t >= t0`` (all False for NaN ``t0``)."""
    if math.isnan(t0):
        return np.zeros(t.shape, dtype=bool)
    return t >= t0 - _TOL


def _window(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    if math.isnan(t0) or math.isnan(t1):
        return np.zeros(t.shape, dtype=bool)
    return (t >= t0 - _TOL) & (t <= t1 + _TOL)


def _ptp(a: np.ndarray, mask: np.ndarray) -> float:
    return float(np.ptp(a[mask])) if np.any(mask) else math.nan


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    w = np.mod(a + math.pi, 2.0 * math.pi) - math.pi
    return np.where(w == -math.pi, math.pi, w)


def _plant(r: Any) -> dict[str, float]:
    """Plant parameters of the run: ``r.config.plant``, else ``r.meta["plant"]``, else {}."""
    cfg = getattr(r, "config", None)
    plant = getattr(cfg, "plant", None) if cfg is not None else None
    if plant is None:
        plant = (getattr(r, "meta", None) or {}).get("plant")
    return {k: float(v) for k, v in dict(plant or {}).items()}


class _Signals(_ChannelCache):
    """Arrays and constants pulled out of a result once (channels cached, shape-checked)."""

    def __init__(self, r: Any):
        self._r = r
        self.meta: Mapping[str, Any] = dict(getattr(r, "meta", {}) or {})
        self.t = np.asarray(r.time, dtype=float).reshape(-1)
        if self.t.size < 2:
            raise ValueError("result must hold at least two samples")
        self.plant = _plant(r)
        self.r_w = self.plant.get("r_w", _R_W)
        self.b_w = self.plant.get("b_w", _B_W)
        self.F_d = float(self.meta.get("F_d", _F_D))
        dt = self.meta.get("dt")
        self.h = float(np.median(np.diff(self.t)))  # recording interval
        self.dt = float(dt) if dt is not None else self.h
        self._cache: dict[str, np.ndarray] = {}

    def has(self, name: str) -> bool:
        chans = getattr(self._r, "channels", None)
        if chans is not None:
            return name in chans
        try:
            self._r[name]
        except KeyError:
            return False
        return True



# ----------------------------------------------------------------------------------------------
# public signal helpers


def base_speed(r: Any) -> np.ndarray:
    """Base (rear-axle midpoint) speed sqrt(x_b'^2 + y_b'^2) along a run.

    Parameters
    ----------
    r : result
        Model-2 result (see module docstring).

    Returns
    -------
    ndarray, shape (nt,)
        Speed [m/s]: (r_w/2)|theta_l' + theta_r'| from the ``qd.theta_l``, ``qd.theta_r``
        channels (exact under the rolling constraint), or, if those are missing, central
        differences of ``q.x_b``, ``q.y_b``.
    """
    return _base_speed(_Signals(r))


def _base_speed(s: _Signals) -> np.ndarray:
    if s.has("qd.theta_l") and s.has("qd.theta_r"):
        return 0.5 * s.r_w * np.abs(s["qd.theta_l"] + s["qd.theta_r"])
    return np.hypot(np.gradient(s["q.x_b"], s.t), np.gradient(s["q.y_b"], s.t))


def yaw_invariant(r: Any) -> np.ndarray:
    """The holonomic yaw relation c(t) = psi_b - r_w (theta_r - theta_l) / (2 b_w).

    Parameters
    ----------
    r : result
        Model-2 result with ``q.psi_b``, ``q.theta_l``, ``q.theta_r``.

    Returns
    -------
    ndarray, shape (nt,)
        c(t) [rad]; constant (= psi_b(0) for wheels starting at 0) under the constraint.
    """
    return _yaw_invariant(_Signals(r))


def _yaw_invariant(s: _Signals) -> np.ndarray:
    return s["q.psi_b"] - s.r_w * (s["q.theta_r"] - s["q.theta_l"]) / (2.0 * s.b_w)


def _generated_velocity_map(plant: Mapping[str, float]) -> Callable[[np.ndarray], np.ndarray]:
    """S(q) of the compiled model 2 with the run's plant parameters (one packing, many calls)."""
    from ..models import get_model  # lazy: needs the compiled extension

    m = get_model("model2")
    p = m.parameter_vector(dict(plant))
    return lambda q: m.evaluate("velocity_map", q, p)[0]


def lateral_velocity(
    r: Any, velocity_map: Callable[[np.ndarray], np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Lateral rear-axle velocity -sin(psi_b) x_b' + cos(psi_b) y_b' along a run.

    Parameters
    ----------
    r : result
        Model-2 result with all ``q.*`` (12) and ``qd.*`` (9) channels.
    velocity_map : callable, optional
        ``q (12,) -> S (12, 9)``; default the generated S(q) of ``smic.get_model("model2")``
        with the run's plant parameters.

    Returns
    -------
    from_map : ndarray, shape (nt,)
        From q' = S(q) v at every recorded sample [m/s] (what the simulator integrates).
    from_differences : ndarray, shape (nt,)
        From central differences of the recorded ``q.x_b``, ``q.y_b`` [m/s] (independent of
        S; carries the O(h^2) difference error of the recording interval).
    """
    return _lateral(_Signals(r), velocity_map)


def _q_v(s: _Signals) -> tuple[np.ndarray, np.ndarray]:
    qn = ("z_b", "theta_b", "phi_b", "x_b", "y_b", "psi_b", "theta_l", "theta_r",
          "theta1", "theta2", "theta3", "theta4")
    vn = ("z_b", "theta_b", "phi_b", "theta_l", "theta_r", "theta1", "theta2", "theta3",
          "theta4")
    q = np.column_stack([s[f"q.{c}"] for c in qn])
    v = np.column_stack([s[f"qd.{c}"] for c in vn])
    return q, v


def _lateral(s: _Signals, velocity_map=None) -> tuple[np.ndarray, np.ndarray]:
    psi = s["q.psi_b"]
    q, v = _q_v(s)
    vm = velocity_map if velocity_map is not None else _generated_velocity_map(s.plant)
    qd = np.empty((q.shape[0], 2))
    for k in range(q.shape[0]):
        S = np.asarray(vm(q[k]), dtype=float)
        if S.shape != (12, 9):
            raise ValueError(f"velocity_map must return shape (12, 9), got {S.shape}")
        qd[k] = S[3:5] @ v[k]
    from_map = -np.sin(psi) * qd[:, 0] + np.cos(psi) * qd[:, 1]
    dx, dy = np.gradient(s["q.x_b"], s.t), np.gradient(s["q.y_b"], s.t)
    from_fd = -np.sin(psi) * dx + np.cos(psi) * dy
    return from_map, from_fd


# ----------------------------------------------------------------------------------------------
# shared computations


def _core(s: _Signals, velocity_map=None) -> dict[str, Any]:
    """Every scalar the criteria and the summary need, in SI units."""
    t = s.t
    f = s["f.contact"]
    t_c = contact_time(t, f)
    contact = not math.isnan(t_c)
    nan = math.nan
    tail = t >= t[-1] - 2.0 - _TOL
    late1, late2 = _after(t, t_c + 1.0), _after(t, t_c + 2.0)

    heading = s["q.psi_b"] + s["q.theta1"]
    pitch = s["q.theta2"] + s["q.theta3"] + s["q.theta4"]
    e_head = np.abs(_wrap(heading - _HEADING_D))
    after_ref = _after(t, 2.5)
    ey = s["ee.y"] - _Y_D
    ex = s["ee.x"] - s["xd.x_e"]
    ez = s["ee.z"] - s["xd.z_e"]
    th, ph = s["q.theta_b"], s["q.phi_b"]
    speed = _base_speed(s)

    if contact and np.any(late1):
        lost = int(np.count_nonzero(late1 & (f <= 0.0))) * s.h
    else:
        lost = nan
    win = _window(t, t_c + _JUMP_WINDOW[0], t_c + _JUMP_WINDOW[1])
    pre = _window(t, t_c + _JUMP_WINDOW[0] - 0.6, t_c + _JUMP_WINDOW[0])
    jumps, jumps_pre = {}, {}
    for key, a in (("speed", speed), ("z_b", s["q.z_b"]), ("theta_b", th), ("phi_b", ph)):
        jumps[key] = _ptp(a, win)
        jumps_pre[key] = _ptp(a, pre)

    c = _yaw_invariant(s)
    lat_map, lat_fd = _lateral(s, velocity_map)
    inner = slice(1, -1)  # np.gradient is one-sided (first order) at the two ends

    return {
        "t_c": t_c,
        "contact": contact,
        "F_bar": _mmean(f, tail) if contact else nan,
        "F_peak": float(np.max(f)) if contact else nan,
        "F_min_late": _mmin(f, late1),
        "F_final": float(f[-1]),
        "lost": lost,
        "ey_late": _mmax(np.abs(ey), late2),
        "ey_final": float(ey[-1]),
        "head_err": _mmax(e_head, after_ref),
        "pitch_err": _mmax(np.abs(pitch), after_ref),
        "ex_late": _mmax(np.abs(ex), late1),
        "ez_late": _mmax(np.abs(ez), late1),
        "ex_max": float(np.max(np.abs(ex))),
        "ez_max": float(np.max(np.abs(ez))),
        "theta_b_max": float(np.max(np.abs(th))),
        "phi_b_max": float(np.max(np.abs(ph))),
        "phi_b_change": _mmax(np.abs(ph - ph[0]), _after(t, t_c)),
        "speed_max_pre": _mmax(speed, t < t_c) if contact else nan,
        "speed_mean_post": _mmean(speed, late1),
        "jumps": jumps,
        "jumps_pre": jumps_pre,
        "yaw_drift": float(np.max(np.abs(c - c[0]))),
        "lat_map": float(np.max(np.abs(lat_map))),
        "lat_fd": float(np.max(np.abs(lat_fd[inner]))) if t.size > 2 else nan,
    }


def named_metrics(
    r: Any, *, velocity_map: Callable[[np.ndarray], np.ndarray] | None = None
) -> dict[str, Any]:
    """Every quantity the §3.10 criteria measure, in SI units and rad (namespace ``paper``).

    The scalars of the metric definitions above (``t_c``, ``F_bar``, ``lost``, ``ey_late``,
    ``head_err``, ...), the measured expressions of the criteria (``F_bar_error`` =
    |F_bar - F_d|, ``jump_<signal>`` for M2-8) and the values their texts quote (``F_d``, ``h``,
    ``pre_jump_<signal>`` in the reported units).
    """
    s = _Signals(r)
    c = _core(s, velocity_map)
    out = {k: v for k, v in c.items() if not isinstance(v, dict)}
    out.update({"F_d": s.F_d, "h": s.h, "F_bar_error": abs(c["F_bar"] - s.F_d)})
    for key, scale, unit in (("speed", 1.0, ""), ("z_b", _MM, "_mm"), ("theta_b", _DEG, "_deg"),
                             ("phi_b", _DEG, "_deg")):
        out[f"jump_{key}"] = c["jumps"][key]
        out[f"pre_jump_{key}{unit}"] = c["jumps_pre"][key] * scale
    return out


def model2_metrics(
    r: Any, *, velocity_map: Callable[[np.ndarray], np.ndarray] | None = None
) -> list[Criterion]:
    """Evaluate the Model-2 acceptance criteria of docs/method.md §3.10 on one result.

    Parameters
    ----------
    r : result
        Model-2 result (see module docstring): ``r.time`` (nt,) [s], ``r[name]`` (nt,) per
        channel, ``r.meta`` dict, optional ``r.config.plant``.
    velocity_map : callable, optional
        ``q (12,) -> S(q) (12, 9)`` for the ``lat_map`` diagnostic; default the generated
        velocity map of
        ``smic.get_model("model2")`` with the run's plant parameters (needs the compiled
        extension).

    Returns
    -------
    list of Criterion
        HARD: M2-1, M2-2a (mean force), M2-2b (contact kept), M2-2c (peak force), M2-3,
        M2-4a/b (heading, pitch), M2-5a-d (x_e, z_e late and for all t), M2-6a-c (pitch,
        roll, roll change), M2-9a/b (yaw relation; lateral velocity from differences of the
        recorded base path against the heading).
        SOFT: M2-2s (mean force within 0.05 N), M2-7a/b (base speed before/after contact).
        REPORT (no verdict, ``passed`` None): M2-8a-d (jumps at the impact).

    Raises
    ------
    KeyError
        If a required channel is missing.
    ValueError
        If channel shapes do not match ``r.time`` or ``velocity_map`` returns a wrong shape.

    Notes
    -----
    Without contact (t_c = NaN) nothing raises: every contact-dependent criterion is NaN and
    fails.
    """
    named = named_metrics(r, velocity_map=velocity_map)
    return evaluate(load_criteria("model2_wall"), {}, {"paper": lambda: named})


def model2_summary(
    r: Any, *, velocity_map: Callable[[np.ndarray], np.ndarray] | None = None
) -> dict[str, Any]:
    """Headline numbers of one Model-2 run, in SI units (angles in rad).

    Parameters
    ----------
    r : result
        Model-2 result (see module docstring).
    velocity_map : callable, optional
        As in :func:`model2_metrics`.

    Returns
    -------
    dict
        ``model`` ("model2"), ``case``, ``t_end`` [s], ``dt`` [s], ``F_d`` [N];
        ``t_contact`` t_c [s] (NaN: no contact), ``in_contact`` (bool);
        ``F_final`` mean F_n over the last 2 s [N], ``F_error`` F_final - F_d [N],
        ``F_last`` F_n at t_end [N], ``F_peak`` max F_n [N], ``F_min_late`` min F_n for
        t >= t_c + 1 s [N], ``contact_lost_time`` [s] (M2-2b);
        ``ee_y_error_late_max`` max |y_e - 4.5| for t >= t_c + 2 s [m],
        ``ee_y_error_final`` y_e(T) - 4.5 [m];
        ``heading_error_max``, ``pitch_error_max`` for t >= 2.5 s [rad];
        ``ee_x_error_late_max``, ``ee_z_error_late_max`` for t >= t_c + 1 s [m],
        ``ee_x_error_max``, ``ee_z_error_max`` over all t [m];
        ``base_pitch_max`` max |theta_b|, ``base_roll_max`` max |phi_b|,
        ``base_roll_change_max`` max_{t>=t_c} |phi_b - phi_b(0)| [rad];
        ``base_speed_max_before_contact``, ``base_speed_mean_after_contact`` [m/s];
        ``impact_jumps`` and ``pre_contact_jumps``: dicts of peak-to-peak ``speed`` [m/s],
        ``z_b`` [m], ``theta_b``, ``phi_b`` [rad] over [t_c - 0.1, t_c + 0.5] s and over
        [t_c - 0.7, t_c - 0.1] s; ``yaw_relation_drift`` [rad],
        ``lateral_velocity_max`` (from S(q) v) and ``lateral_velocity_fd_max`` (from
        differences) [m/s].
    """
    s = _Signals(r)
    c = _core(s, velocity_map)
    return {
        "model": "model2",
        "case": s.meta.get("case", "wall"),
        "t_end": float(s.t[-1]),
        "dt": s.dt,
        "F_d": s.F_d,
        "t_contact": c["t_c"],
        "in_contact": c["contact"],
        "F_final": c["F_bar"],
        "F_error": c["F_bar"] - s.F_d,
        "F_last": c["F_final"],
        "F_peak": c["F_peak"],
        "F_min_late": c["F_min_late"],
        "contact_lost_time": c["lost"],
        "ee_y_error_late_max": c["ey_late"],
        "ee_y_error_final": c["ey_final"],
        "heading_error_max": c["head_err"],
        "pitch_error_max": c["pitch_err"],
        "ee_x_error_late_max": c["ex_late"],
        "ee_z_error_late_max": c["ez_late"],
        "ee_x_error_max": c["ex_max"],
        "ee_z_error_max": c["ez_max"],
        "base_pitch_max": c["theta_b_max"],
        "base_roll_max": c["phi_b_max"],
        "base_roll_change_max": c["phi_b_change"],
        "base_speed_max_before_contact": c["speed_max_pre"],
        "base_speed_mean_after_contact": c["speed_mean_post"],
        "impact_jumps": dict(c["jumps"]),
        "pre_contact_jumps": dict(c["jumps_pre"]),
        "yaw_relation_drift": c["yaw_drift"],
        "lateral_velocity_max": c["lat_map"],
        "lateral_velocity_fd_max": c["lat_fd"],
    }
