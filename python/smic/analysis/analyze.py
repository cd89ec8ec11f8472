"""``smic.analyze``: the run metrics of :mod:`smic.analysis.definitions` from a recorded run.

The NumPy reference of what the C++ batch runner computes online for every run of a sweep;
with the same samples (``sim.record_every``), ``smic.analyze(smic.simulate(cfg))`` equals the
sweep's row of ``cfg`` (exactly for maxima, times and last values; sums to rounding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import signals as sig
from .channels import role_channels
from .definitions import metric_layout


@dataclass(frozen=True)
class MetricParams:
    """Per-run constants of the metrics (the same for ``analyze`` and the C++ batch runner).

    Attributes
    ----------
    F_d : float
        Desired contact force magnitude ``|task.F_d|`` (Euclidean norm) [N].
    tail : float
        Window of F_final [s] (``analysis.tail``).
    force_band : float
        Relative band of F_settling_time (``analysis.force_band``).
    contact_grace : float
        Time after t_c before a lost contact counts [s] (``analysis.contact_grace``).
    sample_spacing : float
        Time between samples, ``sim.dt * sim.record_every`` [s].
    deflection_band : tuple of float
        Band b_c of each flexible coordinate, in ``Model.flexible`` order [its unit].
    tol : float
        Window end-point tolerance [s].
    """

    F_d: float
    tail: float
    force_band: float
    contact_grace: float
    sample_spacing: float
    deflection_band: tuple
    tol: float = sig.TOL

    #: the config paths :meth:`of` reads (a sweep computes them once unless a point changes one)
    READS = ("task.F_d", "task.force", "environment.surface.normal", "analysis", "sim.dt",
             "sim.record_every")  # task.force and the normal derive task.F_d

    @staticmethod
    def of(cfg, model) -> "MetricParams":
        """The constants of a run of ``cfg`` (a :class:`smic.Config`) on ``model``."""
        a = cfg.analysis
        return MetricParams(
            F_d=float(np.linalg.norm(cfg.task.F_d)),
            tail=a.tail,
            force_band=a.force_band,
            contact_grace=a.contact_grace,
            sample_spacing=cfg.sim.dt * cfg.sim.record_every,
            deflection_band=tuple(a.deflection_band[c] for c in model.flexible),
        )

    def core(self) -> dict:
        """As the ``metric`` argument of ``smic._core.BatchJob.add``."""
        return {"F_d": self.F_d, "tail": self.tail, "force_band": self.force_band,
                "contact_grace": self.contact_grace, "sample_spacing": self.sample_spacing,
                "deflection_band": list(self.deflection_band), "tol": self.tol}


def _stack(result, names, nt) -> np.ndarray:
    """Channels ``names`` of ``result`` as (len(names), nt)."""
    if not names:
        return np.zeros((0, nt))
    return np.stack([np.asarray(result[c], dtype=float) for c in names])


def analyze(result, *, complete: bool | None = None) -> dict[str, float]:
    """Every run metric of :data:`smic.analysis.definitions.METRIC_KINDS` for a recorded run.

    Parameters
    ----------
    result : SimResult
        A run of :func:`smic.simulate` (``time`` (nt,) [s], its channels, ``config``); any
        model.
    complete : bool, optional
        Whether the run reached its end (default ``result.success``).  If not, the metrics
        whose kind ``needs_end`` (final values, F_final, settling times) are NaN and the others
        cover the samples taken, as in a sweep.

    Returns
    -------
    dict
        ``{metric name: value}`` in the order of
        :func:`smic.analysis.definitions.metric_names` (e.g. ``error_final.x_e``, ``F_final``,
        ``deflection_peak.y``, ``u_peak.x``), SI units (:func:`~smic.analysis.metric_units`).
    """
    from ..models import get_model

    cfg = result.config
    model = get_model(cfg.model)
    p = MetricParams.of(cfg, model)
    ch = role_channels(model)
    complete = bool(result.success) if complete is None else bool(complete)
    t = np.asarray(result.time, dtype=float)
    layout = metric_layout(model)
    if t.size == 0:
        return {name: math.nan for name, _, _ in layout}
    nt = t.size
    nan = math.nan
    f = np.asarray(result[ch.force], dtype=float) if ch.force else np.zeros(nt)
    t_c = sig.contact_time(t, f)
    contact = not math.isnan(t_c)
    after = sig.after_mask(t, t_c)
    v: dict[tuple[str, str], float] = {}  # (kind, member) -> value

    e = _stack(result, ch.error, nt)
    for row, er in zip(model.task_rows, e):
        v["error_final", row] = float(er[-1])
        v["error_rms", row] = float(np.sqrt(np.mean(er ** 2)))
        v["error_max", row] = float(np.max(np.abs(er)))

    fe = f - p.F_d
    F_final = sig.masked_mean(f, sig.tail_mask(t, p.tail))
    v["t_contact", ""] = t_c
    v["F_final", ""] = F_final
    v["F_error", ""] = F_final - p.F_d
    v["F_error_rms", ""] = float(np.sqrt(np.mean(fe[after] ** 2))) if contact else nan
    v["F_peak", ""] = float(np.max(f))
    v["F_settling_time", ""] = sig.last_exit_time(
        t, np.abs(f - p.F_d) - p.force_band * abs(p.F_d), t_c)
    v["contact_lost_time", ""] = (
        int(np.count_nonzero((t > t_c + p.contact_grace) & (f <= 0.0))) * p.sample_spacing
        if contact else nan)

    t0 = t_c if contact else float(t[0])  # deflections: from contact on, or the whole run
    from_t0 = sig.after_mask(t, t0)
    q, qs = _stack(result, ch.flexible, nt), _stack(result, ch.quasi_static, nt)
    for c, qc, qsc, band in zip(model.flexible, q, qs, p.deflection_band):
        adev = np.abs(qc - qsc)
        v["deflection_peak", c], v["deflection_peak_time", c] = sig.peak(t, adev, from_t0)
        v["deflection_settling_time", c] = sig.last_exit_time(t, adev - band, t0)

    u = _stack(result, ch.input, nt)
    v["control_effort", ""] = float(np.trapezoid(np.sum(u ** 2, axis=0), t))
    v["control_variation", ""] = float(np.sum(np.abs(np.diff(u, axis=1))))
    for a, ua in zip(model.actuated, u):
        v["u_peak", a] = float(np.max(np.abs(ua)))
    s = _stack(result, ch.sliding, nt)
    v["s_max", ""] = float(np.max(np.abs(s))) if s.size else nan

    return {name: (nan if kind.needs_end and not complete else v[kind.name, member])
            for name, kind, member in layout}
