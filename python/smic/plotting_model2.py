"""Figures for Model-2 results, after the paper's Figs. 19-22 (docs/method.md §3.10).

Same house style as :mod:`smic.plotting` (whose helpers are reused): figures are built on
:class:`matplotlib.figure.Figure` directly, never :mod:`matplotlib.pyplot`, so no GUI backend
is selected and the global backend is never changed; matplotlib is imported inside the
functions. Axes are labelled with units, simulated signals solid, desired or reference values
dashed, the contact time t_c (first sample with F_n > 0) a dotted vertical line.

The result object is the one described in :mod:`smic.metrics_model2`.
"""

from __future__ import annotations

import math
import pathlib
from typing import Any, Mapping

import numpy as np

from .plotting import (
    _DES,
    _DPI,
    _SIM,
    _SIM2,
    _WALL,
    _contact_time,
    _mark_contact,
    _new_figure,
    _save,
    _style,
    _time_axis,
    _zoom_inset,
)

__all__ = ["plot_model2"]

_F_D = 2.5  # N, docs/method.md §3.8
_Y_D = 4.5  # m
_K_W = 1000.0  # N/m
_R_W = 0.2  # m
_M2_2_BAND = 0.25  # N, the HARD band of M2-2
_DEG = 180.0 / math.pi
_SIM3 = {"color": "C2", "lw": 1.4}
_SIM4 = {"color": "C4", "lw": 1.4}
_EQ = {"color": "0.45", "ls": "--", "lw": 1.0}  # static equilibrium (no reference exists)


class _Data:
    """Arrays and constants for the Model-2 figures."""

    def __init__(self, r: Any):
        self.r = r
        self.meta: Mapping[str, Any] = dict(getattr(r, "meta", {}) or {})
        self.t = np.asarray(r.time, dtype=float).reshape(-1)
        if self.t.size < 2:
            raise ValueError("result must hold at least two samples")
        cfg = getattr(r, "config", None)
        plant = getattr(cfg, "plant", None) if cfg is not None else None
        self.plant = {k: float(v) for k, v in dict(plant or self.meta.get("plant") or {}).items()}
        self.F_d = float(self.meta.get("F_d", _F_D))
        self.K_w = float(self.meta.get("K_w", _K_W))
        self.f = self["f.contact"]
        self.t_c = _contact_time(self.t, self.f)

    def __getitem__(self, name: str) -> np.ndarray:
        return np.asarray(self.r[name], dtype=float).reshape(-1)

    def wall(self) -> float:
        """Wall y_w [m]: ``meta["wall_position"]``, else 4.5 - F_d / K_w (docs/method.md §3.8)."""
        for key in ("wall_position", "surface_position"):
            if key in self.meta:
                return float(self.meta[key])
        return _Y_D - self.F_d / self.K_w

    def speed(self) -> np.ndarray:
        """Base speed (r_w/2)|theta_l' + theta_r'| [m/s] (or differences of x_b, y_b)."""
        try:
            wl, wr = self["qd.theta_l"], self["qd.theta_r"]
        except KeyError:
            return np.hypot(np.gradient(self["q.x_b"], self.t),
                            np.gradient(self["q.y_b"], self.t))
        return 0.5 * self.plant.get("r_w", _R_W) * np.abs(wl + wr)

    def title(self, time_plot: bool = True) -> str:
        s_k = self.plant.get("s_K")
        sk = f", $s_K$ = {s_k:g}" if s_k is not None else ""
        head = f"Model 2, wall at $y_w$ = {self.wall():.4f} m{sk}"
        if not time_plot:
            return head
        tc = f"$t_c$ = {self.t_c:.3f} s (dotted)" if math.isfinite(self.t_c) else "no contact"
        return f"{head} — {tc}; desired dashed"


# ----------------------------------------------------------------------------------------------
# panels (each draws one quantity on a given axis; used by the single figures and the overview)


def _panel_xy(ax, d: _Data, comp: str, full: bool = True) -> None:
    ax.plot(d.t, d[f"q.{comp}_b"], **_SIM, label=f"${comp}_b$")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel(f"${comp}_b$ [m]")
    ax.set_title(f"Base (rear-axle midpoint) {comp}")


def _panel_heave(ax, d: _Data, full: bool = True) -> None:
    z = d["q.z_b"] * 1e3
    ax.plot(d.t, z, **_SIM, label="$z_b$")
    ax.axhline(z[0], **_EQ, label=f"initial equilibrium {z[0]:.3f} mm" if full else None)
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("$z_b$ [mm]")
    ax.set_title("Suspension heave")


def _panel_angle(ax, d: _Data, name: str, tex: str, title: str, full: bool = True,
                 equilibrium: bool = True, style=_SIM) -> None:
    a = d[f"q.{name}"] * _DEG
    ax.plot(d.t, a, **style, label=f"${tex}$")
    if equilibrium:
        ax.axhline(a[0], **_EQ, label=f"initial equilibrium {a[0]:.3f}°" if full else None)
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel(f"${tex}$ [deg]")
    ax.set_title(title)


def _panel_wheels(ax, d: _Data, full: bool = True) -> None:
    ax.plot(d.t, d["q.theta_l"], **_SIM, label=r"$\theta_l$ (left)")
    ax.plot(d.t, d["q.theta_r"], **_SIM2, label=r"$\theta_r$ (right)")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("wheel angle [rad]")
    ax.set_title("Rear wheel angles")


def _panel_speed(ax, d: _Data, full: bool = True) -> None:
    ax.plot(d.t, d.speed(), **_SIM, label=r"$\sqrt{\dot x_b^2 + \dot y_b^2}$")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("base speed [m/s]")
    ax.set_title("Base speed")


def _panel_joint(ax, d: _Data, j: int, full: bool = True) -> None:
    style = (_SIM, _SIM2, _SIM3, _SIM4)[j - 1]
    ax.plot(d.t, d[f"q.theta{j}"] * _DEG, **style, label=rf"$\theta_{j}$")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel(rf"$\theta_{j}$ [deg]")
    ax.set_title(f"Arm joint {j}" + (" (yaw turntable)" if j == 1 else " (pitch)"))


def _panel_heading(ax, d: _Data, full: bool = True) -> None:
    h = (d["q.psi_b"] + d["q.theta1"]) * _DEG
    ax.plot(d.t, h, **_SIM, label=r"$\psi_b + \theta_1$")
    ax.plot(d.t, d["xd.heading"] * _DEG, **_DES, label="desired")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("heading [deg]")
    ax.set_title(r"Arm heading $\psi_b + \theta_1$")


def _panel_pitch(ax, d: _Data, full: bool = True) -> None:
    p = (d["q.theta2"] + d["q.theta3"] + d["q.theta4"]) * _DEG
    ax.plot(d.t, p, **_SIM, label=r"$\theta_2 + \theta_3 + \theta_4$")
    ax.plot(d.t, d["xd.pitch"] * _DEG, **_DES, label="desired")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("pitch [deg]")
    ax.set_title(r"End-effector pitch $\theta_2 + \theta_3 + \theta_4$")


_EE_REF = {"x": "xd.x_e", "y": "xd.y_e", "z": "xd.z_e"}  # reference channel per axis


def _panel_ee(ax, d: _Data, comp: str, full: bool = True) -> None:
    ax.plot(d.t, d[f"ee.{comp}"], **_SIM, label=f"${comp}_e$")
    ax.plot(d.t, d[_EE_REF[comp]], **_DES, label=f"${comp}_{{e,d}}$ (desired)")
    if comp == "y":
        ax.axhline(d.wall(), **_WALL, label=f"wall $y_w$ = {d.wall():.4f} m")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel(f"${comp}_e$ [m]")
    ax.set_title(f"End-effector {comp}")


def _panel_ee_error(ax, d: _Data, comp: str, full: bool = True) -> None:
    e = (d[f"ee.{comp}"] - d[_EE_REF[comp]]) * 1e3
    ax.plot(d.t, e, **_SIM, label=f"${comp}_e - {comp}_{{e,d}}$")
    ax.axhline(0.0, **_DES, label="0 (desired)" if full else None)
    _mark_contact(ax, d.t_c, label=False)
    ax.set_ylabel("error [mm]")
    ax.set_title(f"{comp} error, max |e| = {np.max(np.abs(e)):.3g} mm", fontsize=8)
    if not math.isfinite(d.t_c):
        return
    # the HARD band of M2-5 (x, z: 5 mm from t_c + 1 s) or M2-3 (y: 1 mm from t_c + 2 s);
    # the approach transient is ~10x larger, so the y range is fitted to the band and the
    # in-contact error, and the title gives the clipped maximum
    band, t0 = (1.0, d.t_c + 2.0) if comp == "y" else (5.0, d.t_c + 1.0)
    m = d.t >= t0
    if np.count_nonzero(m) < 2:
        return
    ax.fill_between(d.t[m], -band, band, color="C1", alpha=0.15, lw=0,
                    label=f"±{band:g} mm (t ≥ $t_c$ + {t0 - d.t_c:g} s)" if full else None)
    m1 = d.t >= d.t_c + 1.0
    top = max(band, float(np.max(np.abs(e[m1]))))
    ax.set_ylim(-1.3 * top, 1.3 * top)


def _panel_force(ax, d: _Data, full: bool = True) -> None:
    if full:
        ax.axhspan(d.F_d - _M2_2_BAND, d.F_d + _M2_2_BAND, color="C1", alpha=0.12, lw=0,
                   label=f"$F_d \\pm$ {_M2_2_BAND:g} N (M2-2, for the mean)")
    ax.plot(d.t, d.f, **_SIM, label="$F_n$")
    ax.axhline(d.F_d, **_DES, label=f"$F_d$ = {d.F_d:g} N")
    if full and d.t[-1] - d.t[0] > 2.0:
        tail = d.t >= d.t[-1] - 2.0
        mean = float(np.mean(d.f[tail]))
        ax.plot(d.t[tail][[0, -1]], [mean, mean], color="C1", lw=2.2,
                label=f"mean over the last 2 s = {mean:.3f} N")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("$F_n$ [N]")
    ax.set_title("Contact force (normal +y)")


def _panel_torques(ax, d: _Data, names, full: bool = True) -> None:
    styles = (_SIM, _SIM2, _SIM3, _SIM4)
    tex = {"theta_l": r"\tau_l", "theta_r": r"\tau_r", "theta1": r"\tau_1",
           "theta2": r"\tau_2", "theta3": r"\tau_3", "theta4": r"\tau_4"}
    for i, n in enumerate(names):
        ax.plot(d.t, d[f"u.{n}"], **styles[i % 4], label=f"${tex.get(n, n)}$")
    _mark_contact(ax, d.t_c, label=full)
    ax.set_ylabel("torque [N·m]")


def _legend(ax, **kw) -> None:
    ax.legend(loc=kw.pop("loc", "best"), **kw)


def _path3d(fig, d: _Data, rect=111) -> Any:
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the "3d" projection)

    ax = fig.add_subplot(rect, projection="3d")
    x, y, z = d["ee.x"], d["ee.y"], d["ee.z"]
    xd, yd, zd = d["xd.x_e"], d["xd.y_e"], d["xd.z_e"]
    ax.plot(x, y, z, **_SIM, label="$p_e$")
    ax.plot(xd, yd, zd, **_DES, label="desired $p_{e,d}$")
    # the wall: the plane y = y_w over the x-z extent of the path
    xs = np.linspace(min(x.min(), xd.min()), max(x.max(), xd.max()), 2)
    zs = np.linspace(min(z.min(), zd.min()), max(z.max(), zd.max()), 2)
    X, Z = np.meshgrid(xs, zs)
    ax.plot_surface(X, np.full_like(X, d.wall()), Z, color="C2", alpha=0.18, lw=0)
    ax.plot([], [], color="C2", alpha=0.5, lw=6, label=f"wall $y$ = {d.wall():.4f} m")
    ax.scatter([x[0]], [y[0]], [z[0]], color="k", marker="o", s=18, label="start")
    if math.isfinite(d.t_c):
        i = int(np.flatnonzero(d.f > 0.0)[0])
        ax.scatter([x[i]], [y[i]], [z[i]], color="C3", marker="x", s=30,
                   label=f"contact, t = {d.t_c:.3f} s")
    ax.scatter([x[-1]], [y[-1]], [z[-1]], color="C0", marker="s", s=16,
               label=f"end, t = {d.t[-1]:.2f} s")
    ax.set_xlabel("$x$ [m]")
    ax.set_ylabel("$y$ [m]")
    ax.set_zlabel("$z$ [m]")
    ax.set_title("End-effector path")
    ax.view_init(elev=22, azim=-60)
    return ax


# ----------------------------------------------------------------------------------------------
# public API


def plot_model2(
    r: Any, outdir: str | pathlib.Path, *, prefix: str | None = None, dpi: int = _DPI
) -> list[pathlib.Path]:
    """Write the Model-2 figures (after the paper's Figs. 19-22) as PNGs.

    Parameters
    ----------
    r : result
        Model-2 result (see :mod:`smic.metrics_model2`). Channels used: ``q.*`` (12),
        ``qd.theta_l``, ``qd.theta_r``, ``ee.x``, ``ee.y``, ``ee.z``, ``f.contact``,
        ``xd.heading``, ``xd.pitch``, ``xd.x_e``, ``xd.y_e``, ``xd.z_e``, ``u.*`` (6). Meta used: ``F_d`` [N], ``wall_position`` [m]
        (else 4.5 - F_d/K_w), ``K_w`` [N/m]; ``r.config.plant`` for r_w and s_K if present.
    outdir : str or path
        Output folder (created if needed).
    prefix : str, optional
        File-name prefix, default ``"model2_<case>"`` (case from ``meta``, default "wall").
    dpi : int, optional
        Resolution, default 150.

    Returns
    -------
    list of pathlib.Path
        In this order: ``<prefix>_base.png`` (x_b, y_b [m], heave z_b [mm], pitch θ_b, roll
        φ_b, yaw ψ_b [deg], rear wheel angles [rad], base speed [m/s]; the suspension DOFs
        with their initial static equilibrium dashed), ``_arm.png`` (θ1..θ4 [deg], the
        heading ψ_b + θ1 and pitch θ2 + θ3 + θ4 with their references), ``_ee.png`` (x_e,
        y_e, z_e with references and the wall y_w, and their errors [mm]), ``_force.png``
        (F_n, F_d, the ±0.25 N band of M2-2, zoom at contact), ``_path3d.png`` (3-D path of
        p_e with the desired path and the wall plane), ``_torques.png`` (wheel and joint
        torques [N·m]) and ``_overview.png`` (twelve panels).
    """
    outdir = pathlib.Path(outdir)
    d = _Data(r)
    prefix = prefix or f"model2_{d.meta.get('case', 'wall')}"
    paths: list[pathlib.Path] = []
    title = d.title()

    with _style():
        # base DOFs (paper Fig. 19)
        fig, ax = _new_figure(4, 2, figsize=(10.0, 10.0), sharex=True)
        panels = [
            lambda a: _panel_xy(a, d, "x"),
            lambda a: _panel_xy(a, d, "y"),
            lambda a: _panel_heave(a, d),
            lambda a: _panel_angle(a, d, "psi_b", r"\psi_b", "Base yaw", equilibrium=False),
            lambda a: _panel_angle(a, d, "theta_b", r"\theta_b", "Base pitch (> 0: nose down)"),
            lambda a: _panel_angle(a, d, "phi_b", r"\phi_b", "Base roll (> 0: right side down)"),
            lambda a: _panel_wheels(a, d),
            lambda a: _panel_speed(a, d),
        ]
        for i, (draw, a) in enumerate(zip(panels, ax.ravel())):
            draw(a)
            _legend(a, fontsize=7)
            _time_axis(a, d.t, label=i >= 6)
        fig.suptitle(title, fontsize=9)
        paths.append(_save(fig, outdir / f"{prefix}_base.png", dpi))

        # arm joints and principal angles (paper Fig. 20)
        fig, ax = _new_figure(3, 2, figsize=(10.0, 8.0), sharex=True)
        panels = [lambda a, j=j: _panel_joint(a, d, j) for j in (1, 2, 3, 4)]
        panels += [lambda a: _panel_heading(a, d), lambda a: _panel_pitch(a, d)]
        for i, (draw, a) in enumerate(zip(panels, ax.ravel())):
            draw(a)
            _legend(a, fontsize=7)
            _time_axis(a, d.t, label=i >= 4)
        fig.suptitle(title, fontsize=9)
        paths.append(_save(fig, outdir / f"{prefix}_arm.png", dpi))

        # end-effector coordinates (paper Fig. 21)
        fig, ax = _new_figure(3, 2, figsize=(10.0, 8.0), sharex=True,
                              gridspec_kw={"width_ratios": [1.6, 1]})
        for i, comp in enumerate("xyz"):
            _panel_ee(ax[i, 0], d, comp)
            if comp == "y":
                _zoom_inset(ax[i, 0], d, [d["ee.y"], d["xd.y_e"]], [_SIM, _DES], extra=d.wall())
            _legend(ax[i, 0], fontsize=7,
                    loc={"x": "upper left", "y": "center left", "z": "lower left"}[comp])
            _panel_ee_error(ax[i, 1], d, comp)
            _legend(ax[i, 1], fontsize=7, loc="lower right")
            for a in ax[i]:
                _time_axis(a, d.t, label=i == 2)
        fig.suptitle(title, fontsize=9)
        paths.append(_save(fig, outdir / f"{prefix}_ee.png", dpi))

        # contact force (paper Fig. 21)
        fig, ax = _new_figure(figsize=(6.4, 4.0))
        a = ax[0, 0]
        _panel_force(a, d)
        _zoom_inset(a, d, [d.f, np.full_like(d.t, d.F_d)], [_SIM, _DES])
        # below the axes: inside, every corner holds part of the approach or the transient
        fig.legend(*a.get_legend_handles_labels(), loc="outside lower center", ncol=3,
                   fontsize=7)
        _time_axis(a, d.t)
        paths.append(_save(fig, outdir / f"{prefix}_force.png", dpi))

        # 3-D end-effector path (paper Fig. 22)
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7.0, 6.0), layout="constrained")
        a3 = _path3d(fig, d)
        a3.legend(loc="upper left", fontsize=7)
        fig.suptitle(d.title(time_plot=False), fontsize=8)
        paths.append(_save(fig, outdir / f"{prefix}_path3d.png", dpi))

        # torques
        fig, ax = _new_figure(2, 1, figsize=(6.4, 5.0), sharex=True)
        _panel_torques(ax[0, 0], d, ("theta_l", "theta_r"))
        ax[0, 0].set_title("Rear wheel torques")
        _legend(ax[0, 0])
        _panel_torques(ax[1, 0], d, ("theta1", "theta2", "theta3", "theta4"), full=False)
        ax[1, 0].set_title("Arm joint torques")
        _legend(ax[1, 0], ncol=2)
        _time_axis(ax[0, 0], d.t, label=False)
        _time_axis(ax[1, 0], d.t)
        paths.append(_save(fig, outdir / f"{prefix}_torques.png", dpi))

        # overview
        fig, ax = _new_figure(4, 3, figsize=(13.0, 11.0), sharex=True)
        panels = [
            lambda a: _panel_xy(a, d, "x", full=False),
            lambda a: _panel_xy(a, d, "y", full=False),
            lambda a: _panel_angle(a, d, "psi_b", r"\psi_b", "Base yaw", full=False,
                                   equilibrium=False),
            lambda a: _panel_heave(a, d, full=False),
            lambda a: _panel_angle(a, d, "theta_b", r"\theta_b", "Base pitch", full=False),
            lambda a: _panel_angle(a, d, "phi_b", r"\phi_b", "Base roll", full=False),
            lambda a: _panel_heading(a, d, full=False),
            lambda a: _panel_pitch(a, d, full=False),
            lambda a: _panel_force(a, d, full=False),
            lambda a: _panel_ee(a, d, "x", full=False),
            lambda a: _panel_ee(a, d, "y", full=False),
            lambda a: _panel_ee(a, d, "z", full=False),
        ]
        for i, (draw, a) in enumerate(zip(panels, ax.ravel())):
            draw(a)
            _legend(a, fontsize=6.5)
            _time_axis(a, d.t, label=i >= len(panels) - 3)
        fig.suptitle(title, fontsize=10)
        paths.append(_save(fig, outdir / f"{prefix}_overview.png", dpi))
    return paths
