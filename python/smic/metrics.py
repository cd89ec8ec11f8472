"""Acceptance metrics for Model 1 (model spec §2.7).

This module turns one closed-loop simulation result into the acceptance criteria of the model
spec, §2.7 (ids ``C1-*`` for the vertical-wall case, ``C2-*`` for the horizontal-roof case), a
summary dictionary, a plain-text table and a JSON-ready list.

It depends on NumPy only and imports nothing else from :mod:`smic`, so it can be used (and
tested) without the compiled extension.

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
from dataclasses import asdict, dataclass
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = [
    "Criterion",
    "contact_time",
    "force_settling_time",
    "vibration_settling_time",
    "model1_metrics",
    "cross_case_metrics",
    "summary",
    "generic_summary",
    "format_table",
    "to_jsonable",
]

# defaults from the model spec (§2.2, §2.5, §2.6); used only when r.meta lacks a key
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
_TOL = 1e-9  # s, window end-point tolerance

_WALL_NORMAL = (1.0, 0.0)
_ROOF_NORMAL = (0.0, 1.0)


@dataclass(frozen=True)
class Criterion:
    """One acceptance criterion, evaluated.

    Attributes
    ----------
    id : str
        Spec id, e.g. ``"C1-7a"``. Sub-parts of a row carry a letter; ``"s"`` marks the SOFT
        part of a row whose main part is HARD (``"C1-3s"``).
    statement : str
        The paper's claim.
    criterion : str
        The check, in words.
    measured : float
        Measured value in ``unit``; NaN if it cannot be computed (e.g. no contact).
    limit : float or tuple of float
        A float is an upper bound (pass iff ``measured <= limit``); a tuple ``(lo, hi)`` is a
        closed interval (pass iff ``lo <= measured <= hi``, ``hi`` may be ``inf``).
    passed : bool
        Whether the check holds. Always False for a NaN measurement.
    hard : bool
        True for HARD (gating) criteria, False for SOFT (reported) ones.
    paper : str
        The paper's value, as text.
    unit : str
        Unit of ``measured`` and ``limit``.
    """

    id: str
    statement: str
    criterion: str
    measured: float
    limit: float | tuple[float, float]
    passed: bool
    hard: bool
    paper: str
    unit: str


# ----------------------------------------------------------------------------------------------
# low-level helpers (all vectorised)


def _check(measured: float, limit: float | tuple[float, float]) -> bool:
    """Return whether ``measured`` satisfies ``limit`` (NaN never does)."""
    m = float(measured)
    if math.isnan(m):
        return False
    if isinstance(limit, tuple):
        lo, hi = limit
        return bool(lo <= m <= hi)
    return bool(m <= limit)


def _crit(
    id: str,
    statement: str,
    criterion: str,
    measured: float,
    limit: float | tuple[float, float],
    hard: bool,
    paper: str,
    unit: str,
) -> Criterion:
    measured = float(measured)
    if isinstance(limit, tuple):
        limit = (float(limit[0]), float(limit[1]))
    else:
        limit = float(limit)
    return Criterion(
        id, statement, criterion, measured, limit, _check(measured, limit), hard, paper, unit
    )


def _masked_max(a: np.ndarray, mask: np.ndarray) -> float:
    """Max of ``a[mask]``, NaN if the mask selects nothing."""
    return float(np.max(a[mask])) if np.any(mask) else math.nan


def _masked_min(a: np.ndarray, mask: np.ndarray) -> float:
    """Min of ``a[mask]``, NaN if the mask selects nothing."""
    return float(np.min(a[mask])) if np.any(mask) else math.nan


def _masked_mean(a: np.ndarray, mask: np.ndarray) -> float:
    """Mean of ``a[mask]``, NaN if the mask selects nothing."""
    return float(np.mean(a[mask])) if np.any(mask) else math.nan


def _tail_mask(t: np.ndarray, window: float = 1.0) -> np.ndarray:
    """Samples in the last ``window`` seconds, ``t >= t_end - window``."""
    return t >= t[-1] - window - _TOL


def _window_mask(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    return (t >= t0 - _TOL) & (t <= t1 + _TOL)


def _after_mask(t: np.ndarray, t0: float) -> np.ndarray:
    """``t >= t0``; all False for NaN ``t0``."""
    if math.isnan(t0):
        return np.zeros(t.shape, dtype=bool)
    return t >= t0 - _TOL


def _last_exit_time(t: np.ndarray, excess: np.ndarray, t0: float) -> float:
    """Time after ``t0`` after which ``excess <= 0`` for good.

    Parameters
    ----------
    t : ndarray, shape (nt,)
        Time [s].
    excess : ndarray, shape (nt,)
        Band violation, ``|deviation| - band``; > 0 means outside the band.
    t0 : float
        Start time [s] (NaN gives NaN).

    Returns
    -------
    float
        ``t* - t0`` [s], where ``t*`` is the exit crossing after the last violating sample,
        interpolated linearly between that sample and the next. 0 if no sample at or after
        ``t0`` violates, +inf if the last sample violates.
    """
    if math.isnan(t0):
        return math.nan
    sel = np.flatnonzero(_after_mask(t, t0))
    if sel.size == 0:
        return math.nan
    viol = np.flatnonzero(excess[sel] > 0.0)
    if viol.size == 0:
        return 0.0
    i = sel[viol[-1]]
    if i == t.size - 1:
        return math.inf
    g0, g1 = excess[i], excess[i + 1]  # g0 > 0 >= g1
    t_star = t[i] + (t[i + 1] - t[i]) * g0 / (g0 - g1)
    return float(max(t_star - t0, 0.0))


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


class _Signals(_ChannelCache):
    """The arrays and constants the metrics need, pulled out of a result once."""

    def __init__(self, r: Any, case: str | None = None):
        meta: Mapping[str, Any] = dict(getattr(r, "meta", {}) or {})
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


def contact_time(t: np.ndarray, f: np.ndarray) -> float:
    """First time the contact force is positive.

    Parameters
    ----------
    t : array_like, shape (nt,)
        Time [s].
    f : array_like, shape (nt,)
        Contact normal force F_n [N].

    Returns
    -------
    float
        t_c [s], the time of the first sample with ``f > 0``; NaN if there is none.
    """
    t = np.asarray(t, dtype=float)
    idx = np.flatnonzero(np.asarray(f, dtype=float) > 0.0)
    return float(t[idx[0]]) if idx.size else math.nan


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
# criteria


def _wall_criteria(s: _Signals, c: Mapping[str, float]) -> list[Criterion]:
    F_d = s.F_d
    lead_expected = _gain_entry(s.meta, "K_f", 0, _DEFAULT_K_F) * F_d / _gain_entry(
        s.meta, "K_m", 0, _DEFAULT_K_M
    )
    mm = 1e3
    lead_mm = lead_expected * mm
    return [
        _crit("C1-1", 'contact "about 4 s"', "t_c in [3.95, 4.25] s",
              c["t_c"], (3.95, 4.25), True, "about 4 s", "s"),
        _crit("C1-2", f"contact force settles at F_d = {F_d:g} N",
              "|F_bar - F_d| <= 0.02 N (F_bar = mean F_n over the last 1 s)",
              abs(c["F_bar"] - F_d), 0.02, True, f"{F_d:g} N", "N"),
        _crit("C1-3", 'force transient damped "4.1-4.4 s"', "T_F <= 0.5 s",
              c["T_F"], 0.5, True, "4.1-4.4 s (~0.3 s)", "s"),
        _crit("C1-3s", 'force transient damped "4.1-4.4 s"', "SOFT target T_F <= 0.35 s",
              c["T_F"], 0.35, False, "4.1-4.4 s (~0.3 s)", "s"),
        _crit("C1-4a", "stable contact",
              "F_n > 0 for all t > t_c + 0.05 s (measured: contact-loss time, must be 0)",
              c["lost"], 0.0, True, "stable", "s"),
        _crit("C1-4b", "stable contact", f"max F_n <= 2 F_d = {2 * F_d:g} N",
              c["F_peak"] if not math.isnan(c["t_c"]) else math.nan, 2.0 * F_d, True,
              "stable", "N"),
        _crit("C1-5", f"x_d = {s.x_target:g} m reached",
              f"|x_e(T) - {s.x_target:g}| <= 0.1 mm",
              abs(c["x_e_T"] - s.x_target) * mm, 0.1, True, f"{s.x_target:g} m", "mm"),
        _crit("C1-6", "vertical ee position unchanged", "max_t |y_e - y_e,d| <= 0.5 mm",
              c["ey_max"] * mm, 0.5, True, "unchanged", "mm"),
        _crit("C1-7a", "base vibration max 1.5 mm", "max_{t>=t_c} |y - y_eq| <= 1.5 mm",
              c["vib_peak"] * mm, 1.5, True, "1.5 mm", "mm"),
        _crit("C1-7b", 'base vibration damped in "about 0.5 s"',
              "max_{t>=t_c+0.5 s} |y - y_eq| <= 0.15 mm",
              c["vib_late"] * mm, 0.15, True, "~0.5 s", "mm"),
        _crit("C1-8", 'base force "fixed on 2.5 N", equal and opposite to contact force',
              "|mean F_x over the last 1 s - F_d| <= 0.1 N",
              abs(c["Fx_bar"] - F_d), 0.1, True, "2.5 N", "N"),
        _crit("C1-9", "x motion unaffected by contact", "max_t |x_b - v_b t| <= 1 mm",
              c["base_err_max"] * mm, 1.0, True, "unaffected", "mm"),
        _crit("C1-10", "(physics) pre-contact lead",
              f"mean(x_e - x_e,d) over t in [2, 3.5] s = K_f F_d/K_m = {lead_mm:.3f} mm"
              " +- 0.1 mm",
              c["lead"] * mm, (lead_mm - 0.1, lead_mm + 0.1), True, "-", "mm"),
    ]


def _roof_criteria(s: _Signals, c: Mapping[str, float]) -> list[Criterion]:
    F_d = s.F_d
    mm = 1e3
    shift = F_d * s.normal[1] / s.k  # expected -(y(T) - y_st)
    return [
        _crit("C2-1", "contact with the roof", "t_c in [3.95, 4.20] s",
              c["t_c"], (3.95, 4.20), True, "about 4 s", "s"),
        _crit("C2-2", f"F -> F_d = {F_d:g} N",
              "|F_bar - F_d| <= 0.02 N (F_bar = mean F_n over the last 1 s)",
              abs(c["F_bar"] - F_d), 0.02, True, f"{F_d:g} N", "N"),
        _crit("C2-3", 'damping "a little longer" than case 1', "T_F <= 0.6 s",
              c["T_F"], 0.6, True, "longer than case 1", "s"),
        _crit("C2-4", "(physics) quasi-static base shift",
              f"|(y(T) - y_st) + F_d/k| <= 0.02 mm (expected {-shift * mm:.4f} mm)",
              abs(c["y_shift_T"] + shift) * mm, 0.02, True, "-", "mm"),
        _crit("C2-5a", '"smaller vibration amplitude than case 1"',
              "SOFT: max_{t>=t_c} |y - y_eq| <= 1.5 mm (case 1 paper value)",
              c["vib_peak"] * mm, 1.5, False, "< 1.5 mm", "mm"),
        _crit("C2-5b", '"smaller vibration amplitude than case 1"',
              "SOFT: total excursion max_t |y - y_st| <= 1.5 mm",
              c["y_excursion"] * mm if not math.isnan(c["t_c"]) else math.nan, 1.5, False,
              "< 1.5 mm", "mm"),
        _crit("C2-6a", "x motion unaffected", "max_t |x_e - x_e,d| <= 0.5 mm",
              c["ex_max"] * mm, 0.5, True, "unaffected", "mm"),
        _crit("C2-6b", "x motion unaffected", "max_t |x_b - v_b t| <= 1 mm",
              c["base_err_max"] * mm, 1.0, True, "unaffected", "mm"),
        _crit("C2-7", "(physics) frictionless roof", "|mean F_x over the last 1 s| <= 0.05 N",
              abs(c["Fx_bar"]), 0.05, True, "-", "N"),
    ]


def model1_metrics(r: Any, *, case: str | None = None) -> list[Criterion]:
    """Evaluate the Model-1 acceptance criteria of spec §2.7 on one result.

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
        Wall: C1-1, C1-2, C1-3, C1-3s (SOFT), C1-4a, C1-4b, C1-5, C1-6, C1-7a, C1-7b, C1-8,
        C1-9, C1-10. Roof: C2-1, C2-2, C2-3, C2-4, C2-5a/b (SOFT), C2-6a, C2-6b, C2-7.
        The cross-case part of C2-3 is in :func:`cross_case_metrics`.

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
    s = _Signals(r, case)
    c = _core(s)
    return _wall_criteria(s, c) if s.case == "wall" else _roof_criteria(s, c)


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
        _crit("C2-3x", 'damping "a little longer" than case 1',
              "SOFT: T_F(case 2) - T_F(case 1) >= 0 s",
              cr["T_F"] - cw["T_F"], (0.0, math.inf), False, "longer than case 1", "s"),
        _crit("C2-5x", '"smaller vibration amplitude than case 1"',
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


def _fmt_num(x: float) -> str:
    if isinstance(x, float) and math.isnan(x):
        return "nan"
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    ax = abs(x)
    if ax != 0 and (ax < 1e-3 or ax >= 1e4):
        return f"{x:.3e}"
    return f"{x:.4f}"


def _fmt_limit(c: Criterion) -> str:
    if isinstance(c.limit, tuple):
        return f"[{_fmt_num(c.limit[0])}, {_fmt_num(c.limit[1])}]"
    return f"<= {_fmt_num(c.limit)}"


def format_table(criteria: Sequence[Criterion]) -> str:
    """Plain-text table of evaluated criteria.

    Parameters
    ----------
    criteria : sequence of Criterion
        As returned by :func:`model1_metrics` / :func:`cross_case_metrics`.

    Returns
    -------
    str
        One header line, a rule, one line per criterion (id, HARD/SOFT, measured, limit, unit,
        paper value, PASS/FAIL, criterion text) and a closing count line
        ``"P/N criteria met; F not met (H HARD)"``.
    """
    head = ("id", "kind", "measured", "limit", "unit", "paper", "result", "criterion")
    rows = [
        (
            c.id,
            "HARD" if c.hard else "SOFT",
            _fmt_num(c.measured),
            _fmt_limit(c),
            c.unit,
            c.paper,
            "PASS" if c.passed else "FAIL",
            c.criterion,
        )
        for c in criteria
    ]
    widths = [max([len(h)] + [len(row[i]) for row in rows]) for i, h in enumerate(head)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(cell.ljust(w) for cell, w in zip(cells, widths)).rstrip()

    out = [line(head), line(["-" * w for w in widths])]
    out += [line(row) for row in rows]
    n_pass = sum(c.passed for c in criteria)
    n_hard_fail = sum((not c.passed) and c.hard for c in criteria)
    # worded so that it cannot be mistaken for a test runner's "N passed, N failed" line
    out.append(
        f"{n_pass}/{len(criteria)} criteria met; {len(criteria) - n_pass} not met"
        f" ({n_hard_fail} HARD)"
    )
    return "\n".join(out)


def _json_float(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def to_jsonable(criteria: Sequence[Criterion]) -> list[dict[str, Any]]:
    """Criteria as a list of plain dicts that :func:`json.dumps` accepts (strict JSON).

    Parameters
    ----------
    criteria : sequence of Criterion

    Returns
    -------
    list of dict
        One dict per criterion with the dataclass fields. ``limit`` is a float or a 2-list.
        Non-finite floats (NaN, +-inf) become ``None``, so ``json.dumps(...,
        allow_nan=False)`` works; ``passed`` still tells the verdict.
    """
    out = []
    for c in criteria:
        d = asdict(c)
        d["measured"] = _json_float(c.measured)
        if isinstance(c.limit, tuple):
            d["limit"] = [_json_float(v) for v in c.limit]
        else:
            d["limit"] = _json_float(c.limit)
        d["passed"] = bool(c.passed)
        d["hard"] = bool(c.hard)
        out.append(d)
    json.dumps(out, allow_nan=False)  # guard: must serialise
    return out


def generic_summary(r: Any, *, window: float = 1.0) -> dict[str, Any]:
    """Model-independent summary of a run (what ``smic run`` reports for a user model).

    Parameters
    ----------
    r : SimResult
        Any model's result (channels ``f.contact``, ``e.<task row>``, ``q.<name>``).
    window : float
        Length of the final window [s] for the settled values.

    Returns
    -------
    dict
        ``t_contact`` [s] (NaN: no contact), ``F_final`` mean contact force in the window [N],
        ``F_peak`` [N], ``F_d`` the norm of the desired task force [N],
        ``task_error_final_max`` max |e_i| over the task rows in the window (task units),
        ``task_error_final`` per row, ``flexible_peak`` max |y_i - y_i(T)| over the flexible
        coordinates (m or rad).
    """
    t = np.asarray(r.time, dtype=float)
    f = np.asarray(r["f.contact"], dtype=float)
    tail = _tail_mask(t, window)
    e = [np.asarray(r[c], dtype=float) for c in r.channels if c.startswith("e.")]
    cfg = getattr(r, "config", None)
    from .models import get_model

    flex = get_model(cfg.model).flexible if cfg is not None else ()
    ys = [np.asarray(r[f"q.{n}"], dtype=float) for n in flex]
    per_row = [float(np.max(np.abs(x[tail]))) for x in e]
    return {
        "model": cfg.model if cfg is not None else None,
        "t_end": float(t[-1]),
        "t_contact": contact_time(t, f),
        "F_final": _masked_mean(f, tail),
        "F_peak": float(np.max(f)),
        "F_d": float(np.linalg.norm(cfg.task.F_d)) if cfg is not None else math.nan,
        "task_error_final": per_row,
        "task_error_final_max": max(per_row) if per_row else math.nan,
        "flexible_peak": max((float(np.max(np.abs(y - y[-1]))) for y in ys), default=math.nan),
    }
