"""Acceptance metrics of the paper's model 1 (docs/method.md §2.7).

This module turns one closed-loop simulation result into the acceptance criteria of
docs/method.md §2.7 (ids ``C1-*`` for the vertical-wall case, ``C2-*`` for the horizontal-roof case), a
summary dictionary, a plain-text table and a JSON-ready list.

The criteria themselves are data (``smic/paper/tables/model1_wall.toml`` and
``model1_roof.toml``, evaluated by :mod:`smic.analysis.criteria`); this module computes the
named metrics they refer to (:func:`named_metrics`, namespace ``paper``).  It needs NumPy and
the criteria evaluator only, so it can be used (and tested) without the compiled extension.

The result object
-----------------
Any object ``r`` with

``r.time``
    ``(nt,)`` float array, time [s], increasing.
``r[name]``
    ``(nt,)`` float array for a channel name. Channels used here: ``q.y`` (platform vertical
    position [m]), ``q.x`` (base x [m]), ``ee.x``, ``ee.y`` (end-effector world position [m]),
    ``f.contact`` (contact normal force magnitude F_n >= 0 [N]), ``u.x`` (base force F_x [N]),
    ``xd.x_e``, ``xd.y_e`` (desired x_e,d, y_e,d [m]), ``xd.x_b`` (x_b,ref [m], only as fallback).
``r.meta``
    dict with ``case`` (``"wall"`` or ``"roof"``), ``F_d`` [N], ``k`` [N/m], ``y_st`` [m],
    ``normal`` (2-tuple), ``base_velocity`` [m/s], ``x_target`` [m], ``dt`` [s]. Optional:
    ``K_f``, ``K_m`` (impedance gains, scalar, diagonal (3,) or matrix (3, 3); defaults 0.02 and
    100), ``K_w`` [N/m] (default 1000).

Metric definitions (exact)
--------------------------
All "for all t" maxima are over the recorded samples. Windows include their end points
(with a 1e-9 s tolerance).

t_c
    Time of the first sample with F_n > 0 [s]; NaN if there is none (no contact).
F̄
    Arithmetic mean of the F_n samples with t >= t_end - 1 s [N].
T_F
    Force settling time [s]: (last time with |F_n - F_d| > 0.05 F_d) - t_c, searched over
    t >= t_c. The "last time" is the crossing of the 5 % band linearly interpolated between the
    last violating sample and the next one. T_F = 0 if no sample after t_c violates, +inf if
    the last sample still violates (not settled), NaN without contact.
y_eq(t)
    Instantaneous quasi-static base equilibrium, y_eq(t) = y_st - F_n(t) n_y / k [m], with n_y
    the y component of the contact normal (0 for the wall, so y_eq = y_st there; for the roof
    it follows the measured force).
Base vibration
    |y(t) - y_eq(t)| for t >= t_c. Its peak is the max over t >= t_c; its *late* value the max
    over t >= t_c + 0.5 s.
T_y
    Base-vibration settling time [s]: (last time with |y - y_eq| > 0.15 mm) - t_c, over
    t >= t_c, with the same interpolation and the same 0 / +inf / NaN conventions as T_F.
Contact loss (C1-4)
    Duration [s] = (number of samples with t > t_c + 0.05 s and F_n <= 0) x the median sample
    spacing. Must be exactly 0.
Pre-contact lead (C1-10)
    Mean of x_e - x_e,d over the samples with 2 <= t <= 3.5 s; expected K_f F_d / K_m
    (0.45 mm with the default gains).
Mean base force
    Arithmetic mean of F_x over t >= t_end - 1 s [N].

A criterion whose measured value is NaN fails (it never raises). Without contact every
contact-dependent criterion is NaN and fails.
"""

from __future__ import annotations

import json
import math
from typing import Any, Mapping, Sequence

import numpy as np

from ..analysis.criteria import Criterion, evaluate, format_table, make, to_jsonable
from ..analysis.signals import TOL as _TOL
from ..analysis.signals import after_mask as _after_mask
from ..analysis.signals import contact_time
from ..analysis.signals import last_exit_time as _last_exit_time
from ..analysis.signals import masked_max as _masked_max
from ..analysis.signals import masked_mean as _masked_mean
from ..analysis.signals import masked_min as _masked_min
from ..analysis.signals import tail_mask as _tail_mask
from .criteria import load_criteria

__all__ = [
    "Criterion",
    "contact_time",
    "force_settling_time",
    "vibration_settling_time",
    "named_metrics",
    "model1_metrics",
    "cross_case_metrics",
    "summary",
    "format_table",
    "to_jsonable",
]

# defaults from docs/method.md (§2.2, §2.5, §2.6); used only when r.meta lacks a key
_DEFAULT_F_D = 2.25  # N
_DEFAULT_K = 2000.0  # N/m
_DEFAULT_M_T = 4.5  # kg, m_b + m1 + m2
_G = 9.81  # m/s^2
_DEFAULT_K_F = 0.02  # m/N (impedance force gain, rows 1-2)
_DEFAULT_K_M = 100.0  # N/m
_DEFAULT_K_W = 1000.0  # N/m
_DEFAULT_V_B = 0.1  # m/s
_DEFAULT_X_TARGET = 0.7  # m

_BAND = 0.05  # relative force band for T_F
_VIB_BAND = 0.15e-3  # m, base-vibration band (C1-7b)

_WALL_NORMAL = (1.0, 0.0)
_ROOF_NORMAL = (0.0, 1.0)


def _window_mask(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return (t >= t0 - _TOL) & (t <= t1 + _TOL)


def _gain_entry(meta: Mapping[str, Any], key: str, row: int, default: float) -> float:
    """Entry ``row`` of a gain given as scalar, diagonal (3,) or matrix (3, 3)."""
    if key not in meta or meta[key] is None:
        return default
    g = np.asarray(meta[key], dtype=float)
    if g.ndim == 0:
        return float(g)
    if g.ndim == 1:
        return float(g[row])
    return float(g[row, row])


class _ChannelCache:
    """Channels of a result ``self._r`` as 1-D float arrays checked against ``self.t``, cached
    in ``self._cache`` (shared by the metric modules of every model)."""

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._cache:
            try:
                a = self._r[name]
            except KeyError:
                raise KeyError(f"result has no channel {name!r}") from None
            a = np.asarray(a, dtype=float).reshape(-1)
            if a.shape != self.t.shape:
                raise ValueError(f"channel {name!r} has shape {a.shape}, time has {self.t.shape}")
            self._cache[name] = a
        return self._cache[name]


def _from_run(r: Any) -> dict[str, Any]:
    """The model-1 constants of a simulated run, from its config and metadata (a result that
    gives them in ``r.meta`` wins): ``k``, ``y_st`` (the initial, static-equilibrium y),
    ``base_velocity`` (of task row x_b) and ``x_target`` (the stop of task row x_e, as the
    run's reference took it: ``reference_stop.x_e`` of the meta)."""
    out: dict[str, Any] = {}
    meta = dict(getattr(r, "meta", {}) or {})
    cfg = getattr(r, "config", None)
    if cfg is not None and "k" in cfg.plant:
        out["k"] = float(cfg.plant["k"])
    if "reference_stop.x_e" in meta:  # the stop the run's reference took (task.force too)
        out["x_target"] = float(meta["reference_stop.x_e"])
    elif cfg is not None and cfg.task.reference and cfg.task.reference[0].stop_at is not None:
        out["x_target"] = float(cfg.task.reference[0].stop_at)
    if "reference_velocity.x_b" in meta:
        out["base_velocity"] = float(meta["reference_velocity.x_b"])
    if meta.get("q0"):
        out["y_st"] = float(meta["q0"][0])  # y is model 1's first (flexible) coordinate
    return out


class _Signals(_ChannelCache):
    """The arrays and constants the metrics need, pulled out of a result once."""

    def __init__(self, r: Any, case: str | None = None):
        meta: Mapping[str, Any] = {**_from_run(r), **dict(getattr(r, "meta", {}) or {})}
        self.meta = meta
        self.t = np.asarray(r.time, dtype=float).reshape(-1)
        if self.t.size < 2:
            raise ValueError("result must hold at least two samples")
        case = case if case is not None else meta.get("case")
        if case is None and "normal" in meta:
            n = tuple(float(v) for v in meta["normal"])
            case = "wall" if abs(n[0]) >= abs(n[1]) else "roof"
        if case not in ("wall", "roof"):
            raise ValueError(f"case must be 'wall' or 'roof', got {case!r}")
        self.case = case
        default_n = _WALL_NORMAL if case == "wall" else _ROOF_NORMAL
        n = meta.get("normal", default_n)
        self.normal = (float(n[0]), float(n[1]))
        self.F_d = float(meta.get("F_d", _DEFAULT_F_D))
        self.k = float(meta.get("k", _DEFAULT_K))
        self.y_st = float(meta.get("y_st", -_DEFAULT_M_T * _G / self.k))
        self.x_target = float(meta.get("x_target", _DEFAULT_X_TARGET))
        self.K_w = float(meta.get("K_w", _DEFAULT_K_W))
        # the sample spacing (record_every x the integration step), not the step itself
        dt = meta.get("dt")
        self.dt = (float(np.median(np.diff(self.t))) if self.t.size > 1
                   else float(dt) if dt is not None else float("nan"))
        self._r = r
        self._cache: dict[str, np.ndarray] = {}


    def base_ref(self) -> np.ndarray:
        """x_b reference [m], shape (nt,): ``base_velocity * t`` or else channel ``xd.x_b``."""
        if "base_velocity" in self.meta:
            return float(self.meta["base_velocity"]) * self.t
        try:
            return self["xd.x_b"]
        except KeyError:
            return _DEFAULT_V_B * self.t


# ----------------------------------------------------------------------------------------------
# public scalar metrics


def force_settling_time(
    t: np.ndarray, f: np.ndarray, F_d: float, t_c: float | None = None, band: float = _BAND
) -> float:
    """Contact-force settling time T_F.

    Parameters
    ----------
    t : array_like, shape (nt,)
        Time [s].
    f : array_like, shape (nt,)
        Contact normal force F_n [N].
    F_d : float
        Desired force magnitude [N].
    t_c : float, optional
        Contact time [s]; computed with :func:`contact_time` if omitted.
    band : float, optional
        Relative band, default 0.05.

    Returns
    -------
    float
        (last time |F_n - F_d| > band F_d) - t_c [s], interpolated (see module docstring);
        0 if never outside the band after t_c, +inf if outside at the end, NaN without contact.
    """
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    if t_c is None:
        t_c = contact_time(t, f)
    return _last_exit_time(t, np.abs(f - F_d) - band * abs(F_d), float(t_c))


def vibration_settling_time(
    t: np.ndarray, dev: np.ndarray, t_c: float, band: float = _VIB_BAND
) -> float:
    """Base-vibration settling time T_y.

    Parameters
    ----------
    t : array_like, shape (nt,)
        Time [s].
    dev : array_like, shape (nt,)
        Deviation from the quasi-static equilibrium, y - y_eq [m].
    t_c : float
        Contact time [s].
    band : float, optional
        Band [m], default 0.15e-3 (0.15 mm).

    Returns
    -------
    float
        (last time |dev| > band, over t >= t_c) - t_c [s], interpolated; 0 if never outside,
        +inf if outside at the end, NaN if ``t_c`` is NaN.
    """
    t = np.asarray(t, dtype=float)
    dev = np.asarray(dev, dtype=float)
    return _last_exit_time(t, np.abs(dev) - band, float(t_c))


# ----------------------------------------------------------------------------------------------
# shared computations


def _core(s: _Signals) -> dict[str, float]:
    """Every scalar the criteria and the summary need, in SI units."""
    t = s.t
    f = s["f.contact"]
    t_c = contact_time(t, f)
    after = _after_mask(t, t_c)
    tail = _tail_mask(t)
    y = s["q.y"]
    y_eq = s.y_st - f * s.normal[1] / s.k
    dev = y - y_eq
    late = _after_mask(t, t_c + 0.5)  # all False without contact
    x_e, y_e = s["ee.x"], s["ee.y"]
    x_ed, y_ed = s["xd.x_e"], s["xd.y_e"]
    base_err = s["q.x"] - s.base_ref()
    if math.isnan(t_c):
        lost = math.nan
    else:
        n_lost = int(np.count_nonzero((t > t_c + 0.05) & (f <= 0.0)))
        lost = n_lost * s.dt
    pre = _window_mask(t, 2.0, 3.5)
    normal_row = 0 if abs(s.normal[0]) >= abs(s.normal[1]) else 1
    e_normal = (x_e - x_ed) if normal_row == 0 else (y_e - y_ed)
    adev = np.abs(dev)
    if np.any(after):
        i_pk = np.flatnonzero(after)[np.argmax(adev[after])]
        vib_peak, vib_peak_t = float(adev[i_pk]), float(t[i_pk])
    else:
        vib_peak, vib_peak_t = math.nan, math.nan
    return {
        "t_c": t_c,
        "F_bar": _masked_mean(f, tail),
        "F_peak": float(np.max(f)),
        "F_min_after": _masked_min(f, t > t_c + 0.05),
        "T_F": force_settling_time(t, f, s.F_d, t_c),
        "lost": lost,
        "x_e_T": float(x_e[-1]),
        "ex_T": float(x_e[-1] - x_ed[-1]),
        "ey_T": float(y_e[-1] - y_ed[-1]),
        "ex_max": float(np.max(np.abs(x_e - x_ed))),
        "ey_max": float(np.max(np.abs(y_e - y_ed))),
        "base_err_max": float(np.max(np.abs(base_err))),
        "vib_peak": vib_peak,
        "vib_peak_t": vib_peak_t,
        "vib_late": _masked_max(adev, late),
        "T_y": vibration_settling_time(t, dev, t_c),
        "y_shift_T": float(y[-1] - s.y_st),
        "y_excursion": float(np.max(np.abs(y - s.y_st))),
        "Fx_bar": _masked_mean(s["u.x"], tail),
        "lead": _masked_mean(e_normal, pre),
    }


# ----------------------------------------------------------------------------------------------
# the named metrics of the criteria files


def named_metrics(r: Any, *, case: str | None = None) -> dict[str, float]:
    """Every quantity the §2.7 criteria measure, in SI units (namespace ``paper``).

    Parameters
    ----------
    r : result
        Simulation result (see module docstring).
    case : {"wall", "roof"}, optional
        Overrides ``r.meta["case"]``.

    Returns
    -------
    dict
        The scalars of the metric definitions above (``t_c``, ``F_bar``, ``T_F``, ``lost``,
        ``vib_peak``, ``vib_late``, ...), the measured expressions of the criteria
        (``F_bar_error`` = |F_bar - F_d|, ``x_target_error``, ``Fx_error``, ``y_shift_error``,
        ...) and the values their texts quote (``F_d``, ``x_target``, ``lead_expected``, ...).
    """
    s = _Signals(r, case)
    c = _core(s)
    F_d = s.F_d
    contact = not math.isnan(c["t_c"])
    lead_expected = _gain_entry(s.meta, "K_f", 0, _DEFAULT_K_F) * F_d / _gain_entry(
        s.meta, "K_m", 0, _DEFAULT_K_M)
    shift = F_d * s.normal[1] / s.k  # expected -(y(T) - y_st) on the roof
    out = dict(c)
    out.update({
        "case": s.case,
        "F_d": F_d,
        "two_F_d": 2.0 * F_d,
        "x_target": s.x_target,
        "F_bar_error": abs(c["F_bar"] - F_d),
        "F_peak_in_contact": c["F_peak"] if contact else math.nan,
        "x_target_error": abs(c["x_e_T"] - s.x_target),
        "Fx_error": abs(c["Fx_bar"] - F_d),
        "Fx_abs": abs(c["Fx_bar"]),
        "lead_expected": lead_expected,
        "lead_expected_mm": lead_expected * 1e3,
        "y_shift_error": abs(c["y_shift_T"] + shift),
        "y_shift_expected_mm": -shift * 1e3,
        "y_excursion_in_contact": c["y_excursion"] if contact else math.nan,
    })
    return out


def model1_metrics(r: Any, *, case: str | None = None) -> list[Criterion]:
    """Evaluate the model-1 acceptance criteria of §2.7 on one result.

    Parameters
    ----------
    r : result
        Simulation result (see module docstring): ``r.time`` (nt,) [s], ``r[name]`` (nt,)
        per channel, ``r.meta`` dict.
    case : {"wall", "roof"}, optional
        Overrides ``r.meta["case"]`` (else inferred from ``meta["normal"]``).

    Returns
    -------
    list of Criterion
        The rows of ``criteria/model1_wall.toml`` (C1-1 ... C1-10) or ``model1_roof.toml``
        (C2-1 ... C2-7). The cross-case part of C2-3 is in :func:`cross_case_metrics`.

    Raises
    ------
    KeyError
        If a required channel is missing.
    ValueError
        If the case is unknown or channel shapes do not match ``r.time``.

    Notes
    -----
    Without contact (t_c = NaN) nothing raises: the contact-dependent criteria get NaN and
    fail.
    """
    named = named_metrics(r, case=case)
    return evaluate(load_criteria(f"model1_{named['case']}"), {}, {"paper": lambda: named})


def cross_case_metrics(r_wall: Any, r_roof: Any) -> list[Criterion]:
    """Criteria that compare the wall (case 1) and roof (case 2) runs.

    Parameters
    ----------
    r_wall, r_roof : result
        Case-1 and case-2 results.

    Returns
    -------
    list of Criterion
        ``C2-3x`` (SOFT): T_F(case 2) - T_F(case 1) >= 0 [s]. ``C2-5x`` (SOFT): vibration
        peak max_{t>=t_c}|y - y_eq| of case 2 minus that of case 1 <= 0 [mm].
    """
    sw, sr = _Signals(r_wall, "wall"), _Signals(r_roof, "roof")
    cw, cr = _core(sw), _core(sr)
    return [
        make("C2-3x", 'damping "a little longer" than case 1',
             "SOFT: T_F(case 2) - T_F(case 1) >= 0 s",
             cr["T_F"] - cw["T_F"], (0.0, math.inf), False, "longer than case 1", "s"),
        make("C2-5x", '"smaller vibration amplitude than case 1"',
             "SOFT: peak |y - y_eq| (case 2) - peak (case 1) <= 0 mm",
             (cr["vib_peak"] - cw["vib_peak"]) * 1e3, 0.0, False, "smaller than case 1",
             "mm"),
    ]


# ----------------------------------------------------------------------------------------------
# summary and output


def summary(r: Any, *, case: str | None = None) -> dict[str, Any]:
    """Headline numbers of one Model-1 run, in SI units.

    Parameters
    ----------
    r : result
        Simulation result (see module docstring).
    case : {"wall", "roof"}, optional
        Overrides ``r.meta["case"]``.

    Returns
    -------
    dict
        ``case``; ``t_end`` [s]; ``dt`` [s];
        ``t_contact`` t_c [s] (NaN: no contact); ``in_contact`` (bool);
        ``F_final`` mean F_n over the last 1 s [N]; ``F_error`` F_final - F_d [N];
        ``F_peak`` max F_n [N]; ``F_min_after_contact`` min F_n for t > t_c + 0.05 s [N];
        ``F_settling_time`` T_F [s]; ``contact_lost_time`` [s];
        ``pos_error_final`` |(x_e - x_e,d, y_e - y_e,d)| at t_end [m];
        ``ee_x_error_final``, ``ee_y_error_final`` [m]; ``target_error_final``
        x_e(T) - x_target (wall) [m] or NaN (roof);
        ``tangential_error_max`` max |y_e - y_e,d| (wall) or |x_e - x_e,d| (roof) [m];
        ``base_x_error_max`` max |x_b - v_b t| [m];
        ``vibration_peak`` max_{t>=t_c} |y - y_eq| [m] and ``vibration_peak_time`` [s];
        ``vibration_late_max`` max over t >= t_c + 0.5 s [m];
        ``vibration_settling_time`` T_y [s]: the time after t_c after which |y - y_eq| stays
        <= 0.15 mm (last exit from the band, interpolated, minus t_c; 0 if never outside, inf
        if outside at the end, NaN without contact);
        ``base_shift_final`` y(T) - y_st [m]; ``base_excursion_max`` max |y - y_st| [m];
        ``Fx_final`` mean F_x over the last 1 s [N];
        ``pre_contact_lead`` mean normal-direction task error over t in [2, 3.5] s [m].
    """
    s = _Signals(r, case)
    c = _core(s)
    return {
        "case": s.case,
        "t_end": float(s.t[-1]),
        "dt": s.dt,
        "t_contact": c["t_c"],
        "in_contact": not math.isnan(c["t_c"]),
        "F_d": s.F_d,
        "F_final": c["F_bar"],
        "F_error": c["F_bar"] - s.F_d,
        "F_peak": c["F_peak"],
        "F_min_after_contact": c["F_min_after"],
        "F_settling_time": c["T_F"],
        "contact_lost_time": c["lost"],
        "pos_error_final": float(math.hypot(c["ex_T"], c["ey_T"])),
        "ee_x_error_final": c["ex_T"],
        "ee_y_error_final": c["ey_T"],
        "target_error_final": c["x_e_T"] - s.x_target if s.case == "wall" else math.nan,
        "tangential_error_max": c["ey_max"] if s.case == "wall" else c["ex_max"],
        "base_x_error_max": c["base_err_max"],
        "vibration_peak": c["vib_peak"],
        "vibration_peak_time": c["vib_peak_t"],
        "vibration_late_max": c["vib_late"],
        "vibration_settling_time": c["T_y"],
        "base_shift_final": c["y_shift_T"],
        "base_excursion_max": c["y_excursion"],
        "Fx_final": c["Fx_bar"],
        "pre_contact_lead": c["lead"],
    }
