"""House style of every smic figure: rc settings, line styles, figure creation and saving.

Figures are built on :class:`matplotlib.figure.Figure` directly, never :mod:`matplotlib.pyplot`,
so no GUI backend is selected or needed and the global backend is never changed; files are
written by the Agg canvas. matplotlib is imported inside the functions, so importing this module
costs nothing and does not require matplotlib.

Conventions: axes labelled with units, simulated signals solid, desired values dashed, the
contact time t_c (first sample with F_n > 0) a dotted vertical line, every line in a legend,
and legends placed outside the data area so that they never hide data.
"""

from __future__ import annotations

import math
import pathlib
from contextlib import contextmanager
from typing import Iterator, Sequence

import numpy as np

from .._fileio import save_figure

__all__ = ["DPI", "FORMATS", "SIM", "DES", "CONTACT", "SURFACE", "BAND", "EQ", "series_style",
           "style", "new_figure", "check_formats", "save", "contact_time", "mark_contact", "time_axis",
           "legend_outside", "zoom_inset", "display_unit", "pretty_unit"]

DPI = 150
#: file formats :func:`save` writes (matplotlib's Agg and PDF backends)
FORMATS = ("png", "pdf")

_RC = {
    "font.size": 9.0,
    "axes.titlesize": 9.5,
    "axes.labelsize": 9.0,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.framealpha": 0.85,
    "savefig.dpi": DPI,
}

# simulated / desired / contact instant / contact surface / tolerance band / equilibrium
SIM = {"color": "C0", "lw": 1.4}
DES = {"color": "k", "ls": "--", "lw": 1.0}
CONTACT = {"color": "0.35", "ls": ":", "lw": 1.1}
SURFACE = {"color": "C2", "ls": "-.", "lw": 1.0}
BAND = {"color": "C1", "alpha": 0.15, "lw": 0}
EQ = {"color": "0.45", "ls": "--", "lw": 1.0}


def series_style(i: int) -> dict:
    """Solid line style of the ``i``-th simulated series in one axis (C0, C3, C2, C4, ...)."""
    return {"color": ("C0", "C3", "C2", "C4", "C5", "C6", "C8", "C9")[i % 8], "lw": 1.4}


@contextmanager
def style() -> Iterator[None]:
    """Context in which figures get the house rc settings (does not touch the global ones)."""
    import matplotlib

    with matplotlib.rc_context(_RC):
        yield


def new_figure(nrows: int = 1, ncols: int = 1, figsize=(6.4, 3.4), **kw):
    """A constrained-layout figure and its axes grid, shape (nrows, ncols) (never squeezed)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def check_formats(formats: Sequence[str]) -> tuple[str, ...]:
    """``formats`` as a tuple; ValueError naming the value unless each is one of FORMATS."""
    if isinstance(formats, str):
        formats = (formats,)
    formats = tuple(formats)
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise ValueError(f"formats = {list(formats)!r}: each must be one of {list(FORMATS)}, "
                         "at least one")
    return formats


def save(fig, path: str | pathlib.Path, dpi: int = DPI,
         formats: Sequence[str] = ("png",)) -> list[pathlib.Path]:
    """Write ``fig`` once per format; return the paths.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or path
        Output path; its suffix, if any, is replaced by each format's (parent folders created).
    dpi : int, optional
        Raster resolution [dots per inch] (PNG; the PDF is vector graphics).
    formats : sequence of str, optional
        Any of :data:`FORMATS`; default PNG only.

    Raises
    ------
    ValueError
        An unknown format (the message names it and lists the allowed ones).
    """
    formats = check_formats(formats)
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for fmt in formats:
        p = path.with_suffix(f".{fmt}")
        save_figure(fig, p, dpi=dpi, format=fmt)
        out.append(p)
    return out


def contact_time(t: np.ndarray, f: np.ndarray) -> float:
    """First sample time with F_n > 0 [s] (NaN without contact), as in the metrics."""
    idx = np.flatnonzero(np.asarray(f) > 0.0)
    return float(t[idx[0]]) if idx.size else math.nan


def mark_contact(ax, t_c: float, label: bool = True) -> None:
    """Dotted vertical line at the contact time (nothing without contact)."""
    if math.isfinite(t_c):
        ax.axvline(t_c, **CONTACT, label=f"contact $t_c$ = {t_c:.3f} s" if label else None)


def time_axis(ax, t: np.ndarray, label: bool = True) -> None:
    """x range = the run's time span; the time label only where asked (bottom row)."""
    ax.set_xlim(float(t[0]), float(t[-1]))
    if label:
        ax.set_xlabel("time $t$ [s]")


def legend_outside(ax, **kw):
    """Legend to the right of the axes, outside the data area (constrained layout makes room).

    Inside the axes, every corner of a time plot holds data at some point of a run (approach,
    transient, steady state); outside, the legend cannot hide any.
    """
    kw.setdefault("loc", "upper left")
    kw.setdefault("bbox_to_anchor", (1.01, 1.0))
    kw.setdefault("borderaxespad", 0.0)
    return ax.legend(**kw)


# candidate places of an inset, (x0, y0, width, height) in axes fractions
_INSET_RECTS = ((0.56, 0.1, 0.4, 0.42), (0.06, 0.1, 0.4, 0.42), (0.56, 0.44, 0.4, 0.42),
                (0.06, 0.44, 0.4, 0.42), (0.3, 0.25, 0.4, 0.42))


def _free_rect(ax, rects=_INSET_RECTS, title_margin: float = 0.08):
    """The rect (with room for its title above) that hides the fewest points of the lines
    drawn in ``ax``, in axes fractions at the current limits."""
    ax.autoscale_view()
    from_display = ax.transAxes.inverted()
    k = np.linspace(0.0, 1.0, 8)[:-1]
    pts = []
    for line in ax.get_lines():
        xy = np.column_stack(line.get_data()).astype(float)
        if len(xy) < 2:
            continue
        # densify, so a steep segment (a step) between two samples counts where it passes;
        # the line's own transform also covers axhline/axvline (axes fraction on one axis)
        dense = xy[:-1, None, :] * (1 - k)[None, :, None] + xy[1:, None, :] * k[None, :, None]
        dense = np.vstack([dense.reshape(-1, 2), xy[-1:]])
        pts.append(from_display.transform(line.get_transform().transform(dense)))
    pts = np.vstack(pts) if pts else np.zeros((0, 2))

    def hidden(r):
        x0, y0, w, h = r
        inside = ((pts[:, 0] >= x0) & (pts[:, 0] <= x0 + w)
                  & (pts[:, 1] >= y0) & (pts[:, 1] <= y0 + h + title_margin))
        return int(np.count_nonzero(inside))

    return min(rects, key=hidden)


def zoom_inset(ax, t: np.ndarray, t_c: float, y: Sequence[np.ndarray], styles: Sequence[dict],
               extra: float | None = None, rect=None):
    """Inset around the contact transient, t in [t_c - 0.15, t_c + 0.85] s (none without contact).

    ``y`` are the series to draw (each (nt,)) with their ``styles``; ``extra`` a constant drawn
    as the contact surface. The y range is taken from the in-contact part (plus 0.02 s before),
    so the approach does not squash the transient. ``rect`` (axes fractions) defaults to the
    candidate place that hides the fewest points of the lines already drawn in ``ax``, so
    draw the data first.
    """
    if not math.isfinite(t_c):
        return None
    t0, t1 = t_c - 0.15, t_c + 0.85
    m = (t >= t0) & (t <= t1)
    if np.count_nonzero(m) < 3:
        return None
    ins = ax.inset_axes(list(rect if rect is not None else _free_rect(ax)))
    mr = m & (t >= t_c - 0.02)
    lo, hi = np.inf, -np.inf
    for yy, st in zip(y, styles):
        ins.plot(t[m], yy[m], **st)
        lo, hi = min(lo, float(np.min(yy[mr]))), max(hi, float(np.max(yy[mr])))
    if extra is not None:
        ins.axhline(extra, **SURFACE)
        lo, hi = min(lo, extra), max(hi, extra)
    pad = 0.08 * (hi - lo) if hi > lo else 1e-6
    ins.set_ylim(lo - pad, hi + pad)
    ins.set_xlim(t0, t1)
    ins.axvline(t_c, **CONTACT)
    ins.tick_params(labelsize=6.5)
    ins.yaxis.get_offset_text().set_fontsize(6.5)
    ins.set_title("zoom at contact", fontsize=7)
    ins.grid(True, alpha=0.3)
    return ins


# angles are shown in degrees everywhere (task rows, flexible coordinates, inputs' rates)
_TO_DEG = {"rad": "deg", "rad/s": "deg/s", "rad/s^2": "deg/s^2"}


def pretty_unit(unit: str) -> str:
    """A manifest unit as shown on an axis: ``N*m`` -> ``N·m``."""
    return str(unit).replace("*", "·")


def display_unit(unit: str) -> tuple[float, str]:
    """``(scale, shown unit)`` for a quantity in the manifest's SI ``unit``.

    Angles (``rad``, ``rad/s``, ...) are shown in degrees (scale 180/pi), everything else as is
    (scale 1), so every figure shows angles the same way.
    """
    if unit in _TO_DEG:
        return 180.0 / math.pi, _TO_DEG[unit]
    return 1.0, pretty_unit(unit)
