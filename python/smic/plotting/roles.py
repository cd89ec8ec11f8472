"""Figures by role, for any model: task rows, contact force, flexible coordinates, inputs,
sliding variables and an overview.

Nothing here knows a model: the task rows (names, units, which are angles), the flexible and
the actuated coordinates come from the model's manifest through :class:`smic.Model`, the
channel of each role from :meth:`smic.Model.channel`, every unit from the result's channel
units (the manifest's), and the desired force from the run's configuration (``task.F_d``, a
vector over the task rows whose norm F_d the contact force F_n is compared with).

Angles are shown in degrees everywhere (:func:`smic.plotting.style.display_unit`).
"""

from __future__ import annotations

import math
import pathlib
import re
from typing import Any, Sequence

import numpy as np

from . import style as st
from .channels import channel_units

__all__ = ["RunView", "FORCE_BAND", "panel_task_row", "panel_task_error", "panel_force",
           "panel_flexible", "panel_deviation", "panel_input", "panel_sliding", "role_figures",
           "plot_run"]

#: relative half-width of the force band drawn around F_d (the ±5 % of the settling time)
FORCE_BAND = 0.05


class RunView:
    """A result seen by role: arrays of each role's channels, their units, F_d and t_c.

    Parameters
    ----------
    result : smic.SimResult
        A recorded run (``time``, channels, ``units``, ``config``).
    model : smic.Model, optional
        The run's model; default ``smic.get_model(result.config.model)``.

    Attributes
    ----------
    t : ndarray (nt,)
        Sample times [s].
    model : smic.Model
    F_d : float
        Desired contact force magnitude |task.F_d| [N].
    force : ndarray (nt,)
        Contact normal force F_n [N].
    t_c : float
        Contact time (first sample with F_n > 0) [s]; NaN without contact.
    """

    def __init__(self, result: Any, model: Any = None):
        cfg = getattr(result, "config", None)
        if cfg is None:
            raise ValueError("result.config is None: figures by role need the run's "
                             "configuration (model and task.F_d); pass a smic.SimResult")
        if model is None:
            from ..models import get_model

            model = get_model(cfg.model)
        self.result = result
        self.model = model
        self.config = cfg
        self.t = np.asarray(result.time, dtype=float).reshape(-1)
        if self.t.size < 2:
            raise ValueError(f"result.time has {self.t.size} samples: figures need at least 2")
        self.units = channel_units(result)
        self.F_d = float(np.linalg.norm(np.asarray(cfg.task.F_d, dtype=float)))
        self.force = self[model.channel("contact_force")]
        self.t_c = st.contact_time(self.t, self.force)

    def __getitem__(self, channel: str) -> np.ndarray:
        return np.asarray(self.result[channel], dtype=float).reshape(-1)

    def channel(self, role: str, name: str) -> str:
        """The channel of ``role`` for ``name`` (:meth:`smic.Model.channel`)."""
        return self.model.channel(role, name)

    def series(self, role: str, name: str) -> np.ndarray:
        """The recorded values (nt,) of the channel of ``role`` for ``name``, SI units."""
        return self[self.channel(role, name)]

    def unit(self, role: str, name: str) -> str:
        """SI unit of the channel of ``role`` for ``name`` (from the manifest)."""
        return self.units[self.channel(role, name)]

    def angle_row(self, row: str) -> bool:
        return bool(dict(zip(self.model.task_rows, self.model.task_angles))[row])

    def row_unit(self, row: str) -> str:
        return dict(zip(self.model.task_rows, self.model.task_units))[row]

    def task_value(self, row: str) -> np.ndarray:
        """Task row value x_r = x_r,d + e_r (nt,) (e_r is wrapped to (-pi, pi] on angle rows,
        so on those x_r is the value nearest the desired one)."""
        return self.series("reference", row) + self.series("error", row)

    def contact_text(self) -> str:
        return (f"contact at $t_c$ = {self.t_c:.3f} s" if math.isfinite(self.t_c)
                else "no contact")


def _safe(name: str) -> str:
    """A name usable in a file name (task rows are identifiers; anything else becomes _)."""
    return re.sub(r"[^\w.-]", "_", name)


# ----------------------------------------------------------------------------------------------
# panels: each draws one quantity on a given axis (the single figures and the overview share
# them, and so do the paper's layouts)


def panel_task_row(ax, v: RunView, row: str, symbol: str | None = None) -> None:
    """Task row ``row``: value x_r = x_r,d + e_r (solid) and desired x_r,d (dashed), shown as
    ``symbol`` (default the row name) in the legend and the y label."""
    scale, unit = st.display_unit(v.row_unit(row))
    symbol = symbol or row
    ax.plot(v.t, scale * v.task_value(row), **st.SIM, label=symbol)
    ax.plot(v.t, scale * v.series("reference", row), **st.DES, label=f"{symbol} desired")
    st.mark_contact(ax, v.t_c)
    ax.set_ylabel(f"{symbol} [{unit}]")
    ax.set_title(f"task row {row}")


def panel_task_error(ax, v: RunView, row: str) -> None:
    """Task error e_r = x_r - x_r,d of ``row`` (solid), 0 (dashed)."""
    scale, unit = st.display_unit(v.row_unit(row))
    ax.plot(v.t, scale * v.series("error", row), **st.SIM, label=f"error of {row}")
    ax.axhline(0.0, **st.DES, label="0 (desired)")
    st.mark_contact(ax, v.t_c)
    ax.set_ylabel(f"error of {row} [{unit}]")
    ax.set_title(f"task row {row}: error")


def panel_force(ax, v: RunView) -> None:
    """Contact force F_n, the desired F_d (dashed) and the band F_d ± 5 %."""
    unit = st.pretty_unit(v.units[v.model.channel("contact_force")])
    if v.F_d > 0.0:
        ax.axhspan(v.F_d * (1 - FORCE_BAND), v.F_d * (1 + FORCE_BAND), **st.BAND,
                   label=f"$F_d$ ± {100 * FORCE_BAND:g} %")
    ax.plot(v.t, v.force, **st.SIM, label="$F_n$")
    ax.axhline(v.F_d, **st.DES, label=f"$F_d$ = {v.F_d:g} {unit}")
    st.mark_contact(ax, v.t_c)
    ax.set_ylabel(f"$F_n$ [{unit}]")
    ax.set_title("contact force")


def panel_flexible(ax, v: RunView, c: str) -> None:
    """Flexible coordinate ``c`` (solid) and its quasi-static value under gravity and the
    measured contact force (dashed)."""
    scale, unit = st.display_unit(v.unit("coordinate", c))
    ax.plot(v.t, scale * v.series("coordinate", c), **st.SIM, label=f"{c}")
    ax.plot(v.t, scale * v.series("quasi_static", c), **st.EQ, label=f"{c} quasi-static")
    st.mark_contact(ax, v.t_c)
    ax.set_ylabel(f"{c} [{unit}]")
    ax.set_title(f"flexible coordinate {c}")


def panel_deviation(ax, v: RunView, c: str) -> None:
    """Deviation of flexible coordinate ``c`` from its quasi-static value."""
    scale, unit = st.display_unit(v.unit("coordinate", c))
    d = v.series("coordinate", c) - v.series("quasi_static", c)
    ax.plot(v.t, scale * d, **st.SIM, label=f"{c} − quasi-static")
    ax.axhline(0.0, **st.DES, label="0")
    st.mark_contact(ax, v.t_c)
    ax.set_ylabel(f"{c} deviation [{unit}]")
    ax.set_title(f"{c}: deviation from quasi-static")


def panel_input(ax, v: RunView, a: str, symbol: str | None = None, style=None) -> None:
    """Applied input of actuated coordinate ``a`` (force or torque, unit from the manifest),
    shown as ``symbol`` (default ``u <a>``)."""
    scale, unit = st.display_unit(v.unit("input", a))
    symbol = symbol or f"u {a}"
    ax.plot(v.t, scale * v.series("input", a), **(style or st.SIM), label=symbol)
    st.mark_contact(ax, v.t_c)
    ax.set_ylabel(f"{symbol} [{unit}]")
    ax.set_title(f"input on {a}")


def panel_sliding(ax, v: RunView, row: str) -> None:
    """Sliding variable s_r of task row ``row`` and the sliding surface s = 0."""
    scale, unit = st.display_unit(v.unit("sliding", row))
    ax.plot(v.t, scale * v.series("sliding", row), **st.SIM, label=f"s {row}")
    ax.axhline(0.0, **st.DES, label="s = 0")
    st.mark_contact(ax, v.t_c)
    ax.set_ylabel(f"s {row} [{unit}]")
    ax.set_title(f"sliding variable of {row}")


# ----------------------------------------------------------------------------------------------
# figures


def _grid(n: int, ncols: int) -> tuple[int, int]:
    ncols = max(1, min(ncols, n))
    return -(-n // ncols), ncols


def _panels_figure(v: RunView, draws: Sequence, ncols: int, title: str, *,
                   panel_size=(5.2, 2.1), legend_size: float = 7.0):
    """One figure of panels (``draws``: callables on an axis), time axes shared, legends
    outside, the time label on the bottom panel of each column."""
    nrows, ncols = _grid(len(draws), ncols)
    fig, ax = st.new_figure(nrows, ncols, sharex=True,
                            figsize=(panel_size[0] * ncols, 0.7 + panel_size[1] * nrows))
    flat = ax.ravel()
    for i, draw in enumerate(draws):
        draw(flat[i])
        st.legend_outside(flat[i], fontsize=legend_size)
        # bottom panel of its column: the last row, or the row above an empty cell
        bottom = i + ncols >= len(draws)
        st.time_axis(flat[i], v.t, label=bottom)
        if bottom:  # sharex hides tick labels above the last row, also above an empty cell
            flat[i].tick_params(labelbottom=True)
    for a in flat[len(draws):]:
        a.set_visible(False)
    fig.suptitle(title, fontsize=9)
    return fig


def role_figures(result: Any, model: Any = None) -> dict:
    """Build the figures of one run by role, for any model (nothing is written).

    Parameters
    ----------
    result : smic.SimResult
        The run (its ``config`` gives the model and ``task.F_d``).
    model : smic.Model, optional
        The run's model, default ``smic.get_model(result.config.model)``.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        In this order: ``task_<row>`` for each task row (value and desired value, then the
        error), ``force`` (F_n, F_d dashed, the band F_d ± 5 %), ``flexible`` (each flexible
        coordinate with its quasi-static value, and the deviation; only if the model has
        flexible coordinates), ``inputs`` (the input of each actuated coordinate),
        ``sliding`` (the sliding variable of each task row) and ``overview`` (task rows,
        force, deviations). The contact time is marked on every time plot; angles are in
        degrees; legends sit outside the data area.
    """
    v = RunView(result, model)
    head = f"{v.model.name}: {v.contact_text()}"
    rows, flexible, actuated = v.model.task_rows, v.model.flexible, v.model.actuated
    figs = {}
    with st.style():
        for row in rows:
            figs[f"task_{row}"] = _panels_figure(
                v, [lambda a, r=row: panel_task_row(a, v, r),
                    lambda a, r=row: panel_task_error(a, v, r)], 1, head, panel_size=(6.4, 2.0))
        figs["force"] = _panels_figure(v, [lambda a: panel_force(a, v)], 1, head,
                                       panel_size=(6.4, 3.0))
        if flexible:
            draws = []
            for c in flexible:
                draws += [lambda a, c=c: panel_flexible(a, v, c),
                          lambda a, c=c: panel_deviation(a, v, c)]
            figs["flexible"] = _panels_figure(v, draws, 2, head)
        figs["inputs"] = _panels_figure(v, [lambda a, j=j: panel_input(a, v, j)
                                            for j in actuated], 2, head)
        figs["sliding"] = _panels_figure(v, [lambda a, r=r: panel_sliding(a, v, r)
                                             for r in rows], 2, head)
        draws = [lambda a, r=r: panel_task_row(a, v, r) for r in rows]
        draws.append(lambda a: panel_force(a, v))
        draws += [lambda a, c=c: panel_deviation(a, v, c) for c in flexible]
        figs["overview"] = _panels_figure(v, draws, 3, head, panel_size=(4.6, 2.0),
                                          legend_size=6.5)
    return figs


def plot_run(result: Any, out: str | pathlib.Path, prefix: str | None = None,
             formats: Sequence[str] = ("png",), *, dpi: int = st.DPI,
             model: Any = None) -> list[pathlib.Path]:
    """Write the figures of one run by role (:func:`role_figures`), for any model.

    Parameters
    ----------
    result : smic.SimResult
        The run (its ``config`` gives the model and ``task.F_d``).
    out : str or path
        Output folder (created if needed).
    prefix : str, optional
        File-name prefix, default the model name.
    formats : sequence of str, optional
        File formats, any of ``"png"``, ``"pdf"``; default PNG.
    dpi : int, optional
        Raster resolution, default 150.
    model : smic.Model, optional
        The run's model, default ``smic.get_model(result.config.model)``.

    Returns
    -------
    list of pathlib.Path
        ``<out>/<prefix>_<figure>.<format>`` for each figure of :func:`role_figures` (in its
        order), each format in the order given.

    Raises
    ------
    ValueError
        An unknown format, or a result without its configuration.
    """
    st.check_formats(formats)  # before any drawing
    if model is None:
        model = RunView(result).model
    figs = role_figures(result, model)
    prefix = prefix or model.name
    out = pathlib.Path(out)
    files: list[pathlib.Path] = []
    for stem, fig in figs.items():
        files += st.save(fig, out / f"{prefix}_{_safe(stem)}", dpi, formats)
    return files
