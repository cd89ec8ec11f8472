"""Low-level reductions of sampled signals shared by the metrics (NumPy, no model knowledge).

All times in seconds; ``t`` is the (nt,) sample time of a run.  A window end point is matched
with the tolerance :data:`TOL` so that ``t >= t0`` holds for the sample at ``t0`` despite
rounding of the accumulated time.
"""

from __future__ import annotations

import math

import numpy as np

TOL = 1e-9  # s, window end-point tolerance


def masked_max(a: np.ndarray, mask: np.ndarray) -> float:
    """Max of ``a[mask]``, NaN if the mask selects nothing."""
    return float(np.max(a[mask])) if np.any(mask) else math.nan


def masked_min(a: np.ndarray, mask: np.ndarray) -> float:
    """Min of ``a[mask]``, NaN if the mask selects nothing."""
    return float(np.min(a[mask])) if np.any(mask) else math.nan


def masked_mean(a: np.ndarray, mask: np.ndarray) -> float:
    """Mean of ``a[mask]``, NaN if the mask selects nothing."""
    return float(np.mean(a[mask])) if np.any(mask) else math.nan


def tail_mask(t: np.ndarray, window: float = 1.0) -> np.ndarray:
    """Samples in the last ``window`` seconds, ``t >= t[-1] - window``; shape (nt,)."""
    return t >= t[-1] - window - TOL


def after_mask(t: np.ndarray, t0: float) -> np.ndarray:
    """``t >= t0``, shape (nt,); all False for NaN ``t0``."""
    if math.isnan(t0):
        return np.zeros(t.shape, dtype=bool)
    return t >= t0 - TOL


def contact_time(t: np.ndarray, f: np.ndarray) -> float:
    """Time [s] of the first sample with ``f > 0`` (contact force [N]); NaN if none."""
    t = np.asarray(t, dtype=float)
    idx = np.flatnonzero(np.asarray(f, dtype=float) > 0.0)
    return float(t[idx[0]]) if idx.size else math.nan


def last_exit_time(t: np.ndarray, excess: np.ndarray, t0: float) -> float:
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
    sel = np.flatnonzero(after_mask(t, t0))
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


def peak(t: np.ndarray, a: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """(max of ``a[mask]``, time of its first sample); (NaN, NaN) if the mask is empty."""
    if not np.any(mask):
        return math.nan, math.nan
    i = np.flatnonzero(mask)[np.argmax(a[mask])]
    return float(a[i]), float(t[i])
