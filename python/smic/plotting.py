"""Figures for Model-1 results, after the paper's Figs. 3-17.

Figures are built on :class:`matplotlib.figure.Figure` directly, without :mod:`matplotlib.pyplot`,
so no GUI backend is selected or needed and the global backend is never changed; PNGs are
written by the Agg canvas. matplotlib is imported lazily, inside the functions, so importing this
module costs nothing and does not require matplotlib.

This module imports nothing else from :mod:`smic`. The result object is the one described in
:mod:`smic.metrics`: ``r.time`` (nt,) [s], ``r[name]`` (nt,), ``r.channels``, ``r.meta``.

Conventions in every figure: axes labelled with units, simulated signals solid, desired or
reference values dashed, the contact time t_c (first sample with F_n > 0) a dotted vertical line,
and a legend.
"""

from __future__ import annotations

import math
import pathlib
from contextlib import contextmanager
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

__all__ = ["plot_model1", "plot_channels", "plot_generic"]

_DPI = 150
_K_W_DEFAULT = 1000.0  # N/m, docs/method.md §2.5
_F_D_DEFAULT = 2.25  # N
_K_DEFAULT = 2000.0  # N/m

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
    "savefig.dpi": _DPI,
}

# simulated / desired / contact / wall / band styles
_SIM = {"color": "C0", "lw": 1.4}
_SIM2 = {"color": "C3", "lw": 1.4}
_DES = {"color": "k", "ls": "--", "lw": 1.0}
_MODEL1_REF = ("xd.x_e", "xd.y_e")  # reference channels of the end-effector rows 0, 1
_CONTACT = {"color": "0.35", "ls": ":", "lw": 1.1}
_WALL = {"color": "C2", "ls": "-.", "lw": 1.0}


@contextmanager
def _style() -> Iterator[None]:
    import matplotlib

    with matplotlib.rc_context(_RC):
        yield


def _new_figure(nrows: int = 1, ncols: int = 1, figsize=(6.4, 3.4), **kw):
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _save(fig, path: pathlib.Path, dpi: int) -> pathlib.Path:
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, format="png")
    return path


def _contact_time(t: np.ndarray, f: np.ndarray) -> float:
    """First sample time with F_n > 0 (same definition as smic.metrics.contact_time)."""
    idx = np.flatnonzero(f > 0.0)
    return float(t[idx[0]]) if idx.size else math.nan


def _mark_contact(ax, t_c: float, label: bool = True) -> None:
    if math.isfinite(t_c):
        ax.axvline(t_c, **_CONTACT, label=f"contact $t_c$ = {t_c:.3f} s" if label else None)


def _unit(name: str, units: Mapping[str, str] | None = None) -> str:
    """Unit of a channel: from ``r.units`` if given, else from the naming convention."""
    if units and name in units:
        return str(units[name])
    group, _, comp = name.partition(".")
    angular = comp.startswith("theta")
    table = {
        "q": "rad" if angular else "m",
        "qd": "rad/s" if angular else "m/s",
        "u": "N·m" if angular else "N",
        "ee": "m",
        "xd": "m",
        "e": "m",
        "s": "m/s",
        "f": "N",
    }
    return table.get(group, "-")


def _get_units(r: Any) -> Mapping[str, str] | None:
    units = getattr(r, "units", None)
    if isinstance(units, Mapping):
        return units
    if isinstance(units, (list, tuple)) and hasattr(r, "channels"):
        if len(units) == len(r.channels):
            return dict(zip(r.channels, units))
    return None


class _Data:
    """Arrays and constants for the Model-1 figures."""

    def __init__(self, r: Any):
        self.r = r
        self.meta: Mapping[str, Any] = dict(getattr(r, "meta", {}) or {})
        self.t = np.asarray(r.time, dtype=float).reshape(-1)
        case = self.meta.get("case")
        n = self.meta.get("normal")
        if case is None and n is not None:
            case = "wall" if abs(float(n[0])) >= abs(float(n[1])) else "roof"
        self.case = case if case in ("wall", "roof") else "wall"
        if n is None:
            n = (1.0, 0.0) if self.case == "wall" else (0.0, 1.0)
        self.normal = (float(n[0]), float(n[1]))
        self.F_d = float(self.meta.get("F_d", _F_D_DEFAULT))
        self.k = float(self.meta.get("k", _K_DEFAULT))
        self.y_st = float(self.meta.get("y_st", -4.5 * 9.81 / self.k))
        self.v_b = float(self.meta.get("base_velocity", 0.1))
        self.K_w = float(self.meta.get("K_w", _K_W_DEFAULT))
        self.f = self["f.contact"]
        self.t_c = _contact_time(self.t, self.f)

    def __getitem__(self, name: str) -> np.ndarray:
        return np.asarray(self.r[name], dtype=float).reshape(-1)

    def surface(self) -> float:
        """Contact surface position along its normal [m] (x_w for the wall, y_w for the roof).

        ``meta["wall_position"]`` if given; otherwise the impedance-equilibrium placement of
        docs/method.md §2.5, (final desired position along the normal) - F_d / K_w.
        """
        if "wall_position" in self.meta:
            return float(self.meta["wall_position"])
        if self.case == "wall":
            x_d = float(self.meta.get("x_target", self["xd.x_e"][-1]))
        else:
            x_d = float(self["xd.y_e"][-1])
        return x_d - self.F_d / self.K_w


def _time_axis(ax, t: np.ndarray, label: bool = True) -> None:
    ax.set_xlim(float(t[0]), float(t[-1]))
    if label:
        ax.set_xlabel("time $t$ [s]")


# ----------------------------------------------------------------------------------------------
# panels: each draws one quantity on a given axis (used by the single figures and the overview)


def _panel_ee(ax, d: _Data, row: int, full: bool = True) -> None:
    comp = "x" if row == 0 else "y"
    ax.plot(d.t, d[f"ee.{comp}"], **_SIM, label=f"$ {comp}_e$")
    ax.plot(d.t, d[_MODEL1_REF[row]], **_DES, label=f"$ {comp}_{{e,d}}$ (desired)")
    normal_row = 0 if d.case == "wall" else 1
    if row == normal_row:
        name = "wall $x_w$" if d.case == "wall" else "roof $y_w$"
        ax.axhline(d.surface(), **_WALL, label=f"{name} = {d.surface():.5f} m")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel(f"${comp}_e$ [m]")
    ax.set_title(f"End-effector {'horizontal' if row == 0 else 'vertical'} position")


def _panel_base_x(ax, d: _Data, full: bool = True) -> None:
    ax.plot(d.t, d["q.x"], **_SIM, label="$x_b$")
    ax.plot(d.t, d.v_b * d.t, **_DES, label=f"$x_{{b,ref}} = {d.v_b:g}\\,t$")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("$x_b$ [m]")
    ax.set_title("Base position in x")


def _panel_force(ax, d: _Data, full: bool = True) -> None:
    band = 0.05 * d.F_d
    if full:
        ax.axhspan(d.F_d - band, d.F_d + band, color="C1", alpha=0.12, lw=0,
                   label="$F_d \\pm 5\\%$")
    ax.plot(d.t, d.f, **_SIM, label="$F_n$")
    ax.axhline(d.F_d, **_DES, label=f"$F_d$ = {d.F_d:g} N")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("$F_n$ [N]")
    ax.set_title("Contact force")


def _panel_vibration(ax, d: _Data, full: bool = True) -> None:
    y = d["q.y"]
    ax.plot(d.t, (y - d.y_st) * 1e3, **_SIM, label="$y - y_{st}$")
    y_eq = -d.f * d.normal[1] / d.k  # y_eq - y_st
    ax.plot(d.t, y_eq * 1e3, **_DES, label="$y_{eq} - y_{st} = -F_{n,y}/k$")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("$y - y_{st}$ [mm]")
    ax.set_title("Base vibration in y")


def _panel_joint(ax, d: _Data, j: int, full: bool = True) -> None:
    ax.plot(d.t, np.degrees(d[f"q.theta{j}"]), **(_SIM if j == 1 else _SIM2),
            label=f"$\\theta_{j}$")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel(f"$\\theta_{j}$ [deg]")
    ax.set_title(f"Joint {j} angle" + (" (relative to link 1)" if j == 2 else ""))


def _panel_fx(ax, d: _Data, full: bool = True) -> None:
    ax.plot(d.t, d["u.x"], **_SIM, label="$F_x$")
    fx_ss = d.F_d * d.normal[0]
    ax.axhline(fx_ss, **_DES, label=f"$F_d n_x$ = {fx_ss:g} N (momentum balance)")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("$F_x$ [N]")
    ax.set_title("Base control force in x")


def _panel_torque(ax, d: _Data, j: int, full: bool = True) -> None:
    ax.plot(d.t, d[f"u.theta{j}"], **(_SIM if j == 1 else _SIM2), label=f"$\\tau_{j}$")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel(f"$\\tau_{j}$ [N·m]")
    ax.set_title(f"Joint {j} torque")


def _error_panel(ax, d: _Data, err_m: np.ndarray, label: str) -> None:
    ax.plot(d.t, err_m * 1e3, **_SIM, label=label)
    ax.axhline(0.0, **_DES, label="0 (desired)")
    _mark_contact(ax, d.t_c, label=False)
    ax.set_ylabel("error [mm]")


def _zoom_inset(ax, d: _Data, y: Sequence[np.ndarray], styles: Sequence[dict], extra=None):
    """Inset around the contact transient, t in [t_c - 0.15, t_c + 0.85] s."""
    if not math.isfinite(d.t_c):
        return
    t0, t1 = d.t_c - 0.15, d.t_c + 0.85
    m = (d.t >= t0) & (d.t <= t1)
    if np.count_nonzero(m) < 3:
        return
    ins = ax.inset_axes([0.56, 0.1, 0.4, 0.42])
    # y range from the in-contact part (plus a little before), so the approach ramp does not
    # squash the contact transient
    mr = m & (d.t >= d.t_c - 0.02)
    lo, hi = np.inf, -np.inf
    for yy, st in zip(y, styles):
        ins.plot(d.t[m], yy[m], **st)
        lo, hi = min(lo, float(np.min(yy[mr]))), max(hi, float(np.max(yy[mr])))
    if extra is not None:
        ins.axhline(extra, **_WALL)
        lo, hi = min(lo, extra), max(hi, extra)
    pad = 0.08 * (hi - lo) if hi > lo else 1e-6
    ins.set_ylim(lo - pad, hi + pad)
    ins.set_xlim(t0, t1)
    ins.axvline(d.t_c, **_CONTACT)
    ins.tick_params(labelsize=6.5)
    ins.yaxis.get_offset_text().set_fontsize(6.5)
    ins.set_title("zoom at contact", fontsize=7)
    ins.grid(True, alpha=0.3)


# ----------------------------------------------------------------------------------------------
# public API


def plot_model1(
    r: Any, outdir: str | pathlib.Path, *, prefix: str | None = None, dpi: int = _DPI
) -> list[pathlib.Path]:
    """Write the Model-1 figures (paper Figs. 3-12 for the wall, 13-17 for the roof) as PNGs.

    Parameters
    ----------
    r : result
        Model-1 result (see :mod:`smic.metrics`). Channels used: ``ee.x``, ``ee.y``, ``xd.x_e``,
        ``xd.y_e``, ``q.x``, ``q.y``, ``q.theta1``, ``q.theta2``, ``f.contact``, ``u.x``,
        ``u.theta1``, ``u.theta2``. Meta used: ``case``, ``F_d`` [N], ``k`` [N/m], ``y_st``
        [m], ``normal``, ``base_velocity`` [m/s], ``x_target`` [m]; optional ``K_w`` [N/m]
        (default 1000) and ``wall_position`` [m].
    outdir : str or path
        Output folder (created if needed).
    prefix : str, optional
        File-name prefix, default ``"model1_<case>"``.
    dpi : int, optional
        Resolution, default 150.

    Returns
    -------
    list of pathlib.Path
        In this order: ``<prefix>_ee_x.png`` (x_e, x_e,d, wall x_w for the wall case, and
        the error x_e - x_e,d in mm), ``_ee_y.png`` (likewise for y, roof y_w for the roof
        case), ``_base_x.png`` (x_b, v_b t, error in mm), ``_force.png`` (F_n, F_d, 5 % band,
        zoom inset), ``_vibration.png`` (y - y_st and y_eq - y_st in mm), ``_joints.png``
        (θ1, θ2 in deg), ``_base_force.png`` (F_x and its momentum-balance value
        F_d n_x), ``_torques.png`` (τ1, τ2 in N·m) and ``_overview.png`` (all ten panels).

    Notes
    -----
    The surface position, when ``wall_position`` is absent, is the placement of docs/method.md §2.5:
    final desired position along the normal minus F_d / K_w.
    """
    outdir = pathlib.Path(outdir)
    d = _Data(r)
    prefix = prefix or f"model1_{d.case}"
    paths: list[pathlib.Path] = []
    case_txt = "case 1: vertical wall" if d.case == "wall" else "case 2: horizontal roof"

    with _style():
        # end-effector x and y, each with an error panel
        for row, comp in ((0, "x"), (1, "y")):
            fig, ax = _new_figure(2, 1, figsize=(6.4, 4.4), sharex=True,
                                  gridspec_kw={"height_ratios": [2.2, 1]})
            _panel_ee(ax[0, 0], d, row)
            normal_row = 0 if d.case == "wall" else 1
            if row == normal_row:
                _zoom_inset(ax[0, 0], d, [d[f"ee.{comp}"], d[_MODEL1_REF[row]]], [_SIM, _DES],
                            extra=d.surface())
            ax[0, 0].legend(loc="upper left")
            _error_panel(ax[1, 0], d, d[f"ee.{comp}"] - d[_MODEL1_REF[row]],
                         f"${comp}_e - {comp}_{{e,d}}$")
            ax[1, 0].legend(loc="best")
            _time_axis(ax[1, 0], d.t)
            fig.suptitle(f"Model 1, {case_txt}", fontsize=8, color="0.3")
            paths.append(_save(fig, outdir / f"{prefix}_ee_{comp}.png", dpi))

        # base x
        fig, ax = _new_figure(2, 1, figsize=(6.4, 4.4), sharex=True,
                              gridspec_kw={"height_ratios": [2.2, 1]})
        _panel_base_x(ax[0, 0], d)
        ax[0, 0].legend(loc="upper left")
        _error_panel(ax[1, 0], d, d["q.x"] - d.v_b * d.t, f"$x_b - {d.v_b:g}\\,t$")
        ax[1, 0].legend(loc="best")
        _time_axis(ax[1, 0], d.t)
        fig.suptitle(f"Model 1, {case_txt}", fontsize=8, color="0.3")
        paths.append(_save(fig, outdir / f"{prefix}_base_x.png", dpi))

        # contact force with zoom
        fig, ax = _new_figure()
        a = ax[0, 0]
        _panel_force(a, d)
        _zoom_inset(a, d, [d.f, np.full_like(d.t, d.F_d)], [_SIM, _DES])
        a.legend(loc="upper left")
        _time_axis(a, d.t)
        paths.append(_save(fig, outdir / f"{prefix}_force.png", dpi))

        # base vibration
        fig, ax = _new_figure()
        _panel_vibration(ax[0, 0], d)
        ax[0, 0].legend(loc="best")
        _time_axis(ax[0, 0], d.t)
        paths.append(_save(fig, outdir / f"{prefix}_vibration.png", dpi))

        # joint angles
        fig, ax = _new_figure(2, 1, figsize=(6.4, 4.4), sharex=True)
        for j in (1, 2):
            _panel_joint(ax[j - 1, 0], d, j, full=(j == 1))
            ax[j - 1, 0].legend(loc="best")
        _time_axis(ax[1, 0], d.t)
        paths.append(_save(fig, outdir / f"{prefix}_joints.png", dpi))

        # base force
        fig, ax = _new_figure()
        _panel_fx(ax[0, 0], d)
        ax[0, 0].legend(loc="best")
        _time_axis(ax[0, 0], d.t)
        paths.append(_save(fig, outdir / f"{prefix}_base_force.png", dpi))

        # joint torques
        fig, ax = _new_figure(2, 1, figsize=(6.4, 4.4), sharex=True)
        for j in (1, 2):
            _panel_torque(ax[j - 1, 0], d, j, full=(j == 1))
            ax[j - 1, 0].legend(loc="best")
        _time_axis(ax[1, 0], d.t)
        paths.append(_save(fig, outdir / f"{prefix}_torques.png", dpi))

        # overview: all ten panels
        fig, ax = _new_figure(5, 2, figsize=(10.0, 12.0), sharex=True)
        panels = [
            lambda a: _panel_ee(a, d, 0, full=False),
            lambda a: _panel_ee(a, d, 1, full=False),
            lambda a: _panel_base_x(a, d, full=False),
            lambda a: _panel_force(a, d, full=False),
            lambda a: _panel_vibration(a, d, full=False),
            lambda a: _panel_fx(a, d, full=False),
            lambda a: _panel_joint(a, d, 1, full=False),
            lambda a: _panel_joint(a, d, 2, full=False),
            lambda a: _panel_torque(a, d, 1, full=False),
            lambda a: _panel_torque(a, d, 2, full=False),
        ]
        for i, (draw, a) in enumerate(zip(panels, ax.ravel())):
            draw(a)
            a.legend(loc="best", fontsize=6.5)
            _time_axis(a, d.t, label=i >= len(panels) - 2)
        tc = f"$t_c$ = {d.t_c:.3f} s (dotted)" if math.isfinite(d.t_c) else "no contact"
        fig.suptitle(f"Model 1, {case_txt} — {tc}; desired values dashed")
        paths.append(_save(fig, outdir / f"{prefix}_overview.png", dpi))
    return paths


def plot_channels(
    r: Any,
    names: Sequence[str],
    path: str | pathlib.Path,
    *,
    title: str | None = None,
    dpi: int = _DPI,
) -> pathlib.Path:
    """Plot any channels against time, one panel per channel, and write a PNG.

    Parameters
    ----------
    r : result
        Any result with ``r.time`` (nt,) [s] and ``r[name]`` (nt,). Units come from
        ``r.units`` when it is a mapping (or a list parallel to ``r.channels``), else from the
        channel-name convention (``q.theta*`` rad, ``q.x``/``q.y`` m, ``u.x`` N, ``u.theta*``
        N·m, ``f.*`` N, ``s.*`` m/s, ``e.*``/``xd.*``/``ee.*`` m).
    names : sequence of str
        Channel names, one panel each (at least one).
    path : str or path
        Output PNG path (parent folders created).
    title : str, optional
        Figure title.
    dpi : int, optional
        Resolution, default 150.

    Returns
    -------
    pathlib.Path
        The written file.

    Notes
    -----
    If the result has a ``f.contact`` channel, the contact time is marked in every panel.
    """
    names = list(names)
    if not names:
        raise ValueError("names must hold at least one channel")
    t = np.asarray(r.time, dtype=float).reshape(-1)
    units = _get_units(r)
    channels = tuple(getattr(r, "channels", ()) or ())
    t_c = math.nan
    if "f.contact" in channels:
        t_c = _contact_time(t, np.asarray(r["f.contact"], dtype=float).reshape(-1))
    with _style():
        fig, ax = _new_figure(len(names), 1, figsize=(6.4, 1.2 + 1.5 * len(names)), sharex=True)
        for i, (name, a) in enumerate(zip(names, ax[:, 0])):
            a.plot(t, np.asarray(r[name], dtype=float).reshape(-1), color=f"C{i % 10}",
                   lw=1.3, label=name)
            if math.isfinite(t_c):
                a.axvline(t_c, **_CONTACT, label=f"contact $t_c$ = {t_c:.3f} s")
            a.set_ylabel(f"{name} [{_unit(name, units)}]")
            a.legend(loc="best")
            _time_axis(a, t, label=(i == len(names) - 1))
        if title:
            fig.suptitle(title)
        return _save(fig, pathlib.Path(path), dpi)


def plot_generic(r: Any, out: str | pathlib.Path, *, prefix: str | None = None,
                 dpi: int = _DPI) -> list[pathlib.Path]:
    """The figures ``smic run`` writes for any model (user models): coordinates, task errors,
    contact force and sliding variables, torques.

    Parameters
    ----------
    r : SimResult
    out : path
        Output directory.
    prefix : str, optional
        File-name prefix, default the model name.

    Returns
    -------
    list of pathlib.Path
        The written PNG files.
    """
    out = pathlib.Path(out)
    model = r.config.model if getattr(r, "config", None) is not None else "model"
    prefix = prefix or model
    groups = [("coordinates", [c for c in r.channels if c.startswith("q.")]),
              ("task_error", [c for c in r.channels if c.startswith("e.")]),
              ("contact_force", ["f.contact"]),
              ("sliding", [c for c in r.channels if c.startswith("s.")]),
              ("torques", [c for c in r.channels if c.startswith("u.")])]
    files = []
    for name, chans in groups:
        if chans:
            files.append(plot_channels(r, chans, out / f"{prefix}_{name}.png",
                                       title=f"{model}: {name.replace('_', ' ')}", dpi=dpi))
    return files
