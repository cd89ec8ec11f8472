"""The paper's figure layouts for model 2 (after Figs. 19-22, §3.10).

Built on the role panels of :mod:`smic.plotting.roles` (task rows heading, pitch, x_e, y_e,
z_e) and the house style of :mod:`smic.plotting.style`; what is specific to the paper is the
layout, the model-2 names below, the wall, the bands of the §3.10 criteria and the 3-D path.
matplotlib is imported inside the functions.
"""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np

from ..plotting import roles
from ..plotting import style as st

__all__ = ["plot_model2"]

_M2_2_BAND = 0.25  # N, the HARD band of M2-2
_DEG = 180.0 / math.pi
_SIM, _SIM2, _SIM3, _SIM4 = (st.series_style(i) for i in range(4))
_DES, _EQ, _WALL = st.DES, st.EQ, st.SURFACE
# the task row of each end-effector axis
_EE_ROW = {"x": "x_e", "y": "y_e", "z": "z_e"}


class _View(roles.RunView):
    """A model-2 run: the role view plus the wall, the plant's wheel radius and s_K."""

    def __init__(self, result: Any, model: Any = None):
        super().__init__(result, model)
        self.meta = dict(getattr(result, "meta", {}) or {})
        self.plant = {**self.model.parameters, **dict(self.config.plant or {})}
        surf = self.config.environment.surface
        n = np.asarray(surf.normal, dtype=float)
        p0 = np.array([self.series("end_effector", a)[0] for a in self.model.ee_axes])
        offset = float(surf.offset) + (float(n @ p0) if surf.origin == "initial" else 0.0)
        self._wall = offset / float(n[1])  # the plane n . p = offset crosses the y axis here

    def q(self, name: str) -> np.ndarray:
        return self.series("coordinate", name)

    def wall(self) -> float:
        """Wall position y_w [m] (the configured contact plane)."""
        return self._wall

    def speed(self) -> np.ndarray:
        """Base speed (r_w/2)|theta_l' + theta_r'| [m/s]."""
        wl, wr = self.series("velocity", "theta_l"), self.series("velocity", "theta_r")
        return 0.5 * self.plant["r_w"] * np.abs(wl + wr)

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


def _panel_xy(ax, d: _View, comp: str) -> None:
    ax.plot(d.t, d.q(f"{comp}_b"), **_SIM, label=f"${comp}_b$")
    st.mark_contact(ax, d.t_c)
    ax.set_ylabel(f"${comp}_b$ [m]")
    ax.set_title(f"Base (rear-axle midpoint) {comp}")


def _panel_heave(ax, d: _View) -> None:
    z = d.q("z_b") * 1e3
    ax.plot(d.t, z, **_SIM, label="$z_b$")
    ax.axhline(z[0], **_EQ, label=f"initial equilibrium {z[0]:.3f} mm")
    st.mark_contact(ax, d.t_c)
    ax.set_ylabel("$z_b$ [mm]")
    ax.set_title("Suspension heave")


def _panel_angle(ax, d: _View, name: str, tex: str, title: str, equilibrium: bool = True,
                 style=_SIM) -> None:
    a = d.q(name) * _DEG
    ax.plot(d.t, a, **style, label=f"${tex}$")
    if equilibrium:
        ax.axhline(a[0], **_EQ, label=f"initial equilibrium {a[0]:.3f}°")
    st.mark_contact(ax, d.t_c)
    ax.set_ylabel(f"${tex}$ [deg]")
    ax.set_title(title)


def _panel_wheels(ax, d: _View) -> None:
    ax.plot(d.t, d.q("theta_l"), **_SIM, label=r"$\theta_l$ (left)")
    ax.plot(d.t, d.q("theta_r"), **_SIM2, label=r"$\theta_r$ (right)")
    st.mark_contact(ax, d.t_c)
    ax.set_ylabel("wheel angle [rad]")
    ax.set_title("Rear wheel angles")


def _panel_speed(ax, d: _View) -> None:
    ax.plot(d.t, d.speed(), **_SIM, label=r"$\sqrt{\dot x_b^2 + \dot y_b^2}$")
    st.mark_contact(ax, d.t_c)
    ax.set_ylabel("base speed [m/s]")
    ax.set_title("Base speed")


def _panel_joint(ax, d: _View, j: int) -> None:
    style = (_SIM, _SIM2, _SIM3, _SIM4)[j - 1]
    ax.plot(d.t, d.q(f"theta{j}") * _DEG, **style, label=rf"$\theta_{j}$")
    st.mark_contact(ax, d.t_c)
    ax.set_ylabel(rf"$\theta_{j}$ [deg]")
    ax.set_title(f"Arm joint {j}" + (" (yaw turntable)" if j == 1 else " (pitch)"))


def _panel_heading(ax, d: _View) -> None:
    # psi_b + theta1 and its reference, in deg
    roles.panel_task_row(ax, d, "heading", symbol=r"$\psi_b + \theta_1$")
    ax.set_title(r"Arm heading $\psi_b + \theta_1$")


def _panel_pitch(ax, d: _View) -> None:
    # theta2 + theta3 + theta4 and its reference, in deg
    roles.panel_task_row(ax, d, "pitch", symbol=r"$\theta_2 + \theta_3 + \theta_4$")
    ax.set_title(r"End-effector pitch $\theta_2 + \theta_3 + \theta_4$")


def _panel_ee(ax, d: _View, comp: str) -> None:
    roles.panel_task_row(ax, d, _EE_ROW[comp], symbol=f"${comp}_e$")
    if comp == "y":
        ax.axhline(d.wall(), **_WALL, label=f"wall $y_w$ = {d.wall():.4f} m")
    ax.set_title(f"End-effector {comp}")


def _panel_ee_error(ax, d: _View, comp: str) -> None:
    e = d.series("error", _EE_ROW[comp]) * 1e3
    ax.plot(d.t, e, **_SIM, label=f"${comp}_e - {comp}_{{e,d}}$")
    ax.axhline(0.0, **_DES, label="0 (desired)")
    st.mark_contact(ax, d.t_c)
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
    ax.fill_between(d.t[m], -band, band, **st.BAND,
                    label=f"±{band:g} mm (t ≥ $t_c$ + {t0 - d.t_c:g} s)")
    m1 = d.t >= d.t_c + 1.0
    top = max(band, float(np.max(np.abs(e[m1]))))
    ax.set_ylim(-1.3 * top, 1.3 * top)


def _panel_force(ax, d: _View) -> None:
    ax.axhspan(d.F_d - _M2_2_BAND, d.F_d + _M2_2_BAND, color="C1", alpha=0.12, lw=0,
               label=f"$F_d \\pm$ {_M2_2_BAND:g} N (M2-2, for the mean)")
    ax.plot(d.t, d.force, **_SIM, label="$F_n$")
    ax.axhline(d.F_d, **_DES, label=f"$F_d$ = {d.F_d:g} N")
    if d.t[-1] - d.t[0] > 2.0:
        tail = d.t >= d.t[-1] - 2.0
        mean = float(np.mean(d.force[tail]))
        ax.plot(d.t[tail][[0, -1]], [mean, mean], color="C1", lw=2.2,
                label=f"mean over the last 2 s = {mean:.3f} N")
    st.mark_contact(ax, d.t_c)
    ax.set_ylabel("$F_n$ [N]")
    ax.set_title("Contact force (normal +y)")


def _panel_torques(ax, d: _View, names) -> None:
    styles = (_SIM, _SIM2, _SIM3, _SIM4)
    tex = {"theta_l": r"\tau_l", "theta_r": r"\tau_r", "theta1": r"\tau_1",
           "theta2": r"\tau_2", "theta3": r"\tau_3", "theta4": r"\tau_4"}
    for i, n in enumerate(names):
        ax.plot(d.t, d.series("input", n), **styles[i % 4], label=f"${tex.get(n, n)}$")
    st.mark_contact(ax, d.t_c)
    ax.set_ylabel("torque [N·m]")


def _path3d(fig, d: _View, rect=111) -> Any:
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the "3d" projection)

    ax = fig.add_subplot(rect, projection="3d")
    x, y, z = (d.series("end_effector", a) for a in "xyz")
    xd, yd, zd = (d.series("reference", _EE_ROW[a]) for a in "xyz")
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
        i = int(np.flatnonzero(d.force > 0.0)[0])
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
    r: Any, outdir: str | pathlib.Path, *, prefix: str | None = None, dpi: int = st.DPI,
    formats=("png",),
) -> list[pathlib.Path]:
    """Write the model-2 figures (after the paper's Figs. 19-22).

    Parameters
    ----------
    r : smic.SimResult
        A model-2 run (its ``config`` gives F_d, the wall and the plant's r_w and s_K).
    outdir : str or path
        Output folder (created if needed).
    prefix : str, optional
        File-name prefix, default ``"model2_<case>"`` (case from ``r.meta``, default "wall").
    dpi : int, optional
        Resolution, default 150.
    formats : sequence of str, optional
        ``"png"`` and/or ``"pdf"``, default PNG.

    Returns
    -------
    list of pathlib.Path
        Per format, in this order: ``<prefix>_base`` (x_b, y_b [m], heave z_b [mm], pitch θ_b,
        roll φ_b, yaw ψ_b [deg], rear wheel angles [rad], base speed [m/s]; the suspension
        DOFs with their initial static equilibrium dashed), ``_arm`` (θ1..θ4 [deg], the
        heading ψ_b + θ1 and pitch θ2 + θ3 + θ4 with their references), ``_ee`` (x_e, y_e,
        z_e with references and the wall y_w, and their errors [mm]), ``_force`` (F_n, F_d,
        the ±0.25 N band of M2-2, zoom at contact), ``_path3d`` (3-D path of p_e with the
        desired path and the wall plane), ``_torques`` (wheel and joint torques [N·m]) and
        ``_overview`` (twelve panels).
    """
    outdir = pathlib.Path(outdir)
    d = _View(r)
    prefix = prefix or f"model2_{d.meta.get('case', 'wall')}"
    paths: list[pathlib.Path] = []
    title = d.title()

    def write(fig, suffix: str) -> None:
        paths.extend(st.save(fig, outdir / f"{prefix}_{suffix}", dpi, formats))

    def grid(fig, ax, panels, fontsize=7.0, labelled=1):
        for i, (draw, a) in enumerate(zip(panels, ax.ravel())):
            draw(a)
            st.legend_outside(a, fontsize=fontsize)
            st.time_axis(a, d.t, label=i >= len(panels) - labelled)

    with st.style():
        # base DOFs (paper Fig. 19)
        fig, ax = st.new_figure(4, 2, figsize=(10.0, 10.0), sharex=True)
        grid(fig, ax, [
            lambda a: _panel_xy(a, d, "x"),
            lambda a: _panel_xy(a, d, "y"),
            lambda a: _panel_heave(a, d),
            lambda a: _panel_angle(a, d, "psi_b", r"\psi_b", "Base yaw", equilibrium=False),
            lambda a: _panel_angle(a, d, "theta_b", r"\theta_b", "Base pitch (> 0: nose down)"),
            lambda a: _panel_angle(a, d, "phi_b", r"\phi_b", "Base roll (> 0: right side down)"),
            lambda a: _panel_wheels(a, d),
            lambda a: _panel_speed(a, d),
        ], labelled=2)
        fig.suptitle(title, fontsize=9)
        write(fig, "base")

        # arm joints and principal angles (paper Fig. 20)
        fig, ax = st.new_figure(3, 2, figsize=(10.0, 8.0), sharex=True)
        panels = [lambda a, j=j: _panel_joint(a, d, j) for j in (1, 2, 3, 4)]
        panels += [lambda a: _panel_heading(a, d), lambda a: _panel_pitch(a, d)]
        grid(fig, ax, panels, labelled=2)
        fig.suptitle(title, fontsize=9)
        write(fig, "arm")

        # end-effector coordinates (paper Fig. 21)
        fig, ax = st.new_figure(3, 2, figsize=(11.0, 8.0), sharex=True)
        for i, comp in enumerate("xyz"):
            _panel_ee(ax[i, 0], d, comp)
            if comp == "y":
                st.zoom_inset(ax[i, 0], d.t, d.t_c,
                              [d.task_value("y_e"), d.series("reference", "y_e")],
                              [_SIM, _DES], extra=d.wall())
            st.legend_outside(ax[i, 0], fontsize=7)
            _panel_ee_error(ax[i, 1], d, comp)
            st.legend_outside(ax[i, 1], fontsize=7)
            for a in ax[i]:
                st.time_axis(a, d.t, label=i == 2)
        fig.suptitle(title, fontsize=9)
        write(fig, "ee")

        # contact force (paper Fig. 21)
        fig, ax = st.new_figure(figsize=(6.4, 4.0))
        a = ax[0, 0]
        _panel_force(a, d)
        st.zoom_inset(a, d.t, d.t_c, [d.force, np.full_like(d.t, d.F_d)], [_SIM, _DES])
        # below the axes: inside, every corner holds part of the approach or the transient
        fig.legend(*a.get_legend_handles_labels(), loc="outside lower center", ncol=2,
                   fontsize=7)
        st.time_axis(a, d.t)
        write(fig, "force")

        # 3-D end-effector path (paper Fig. 22)
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7.0, 6.0), layout="constrained")
        a3 = _path3d(fig, d)
        a3.legend(loc="upper left", fontsize=7)
        fig.suptitle(d.title(time_plot=False), fontsize=8)
        write(fig, "path3d")

        # torques
        fig, ax = st.new_figure(2, 1, figsize=(6.4, 5.0), sharex=True)
        _panel_torques(ax[0, 0], d, ("theta_l", "theta_r"))
        ax[0, 0].set_title("Rear wheel torques")
        st.legend_outside(ax[0, 0])
        _panel_torques(ax[1, 0], d, ("theta1", "theta2", "theta3", "theta4"))
        ax[1, 0].set_title("Arm joint torques")
        st.legend_outside(ax[1, 0])
        st.time_axis(ax[0, 0], d.t, label=False)
        st.time_axis(ax[1, 0], d.t)
        write(fig, "torques")

        # overview
        fig, ax = st.new_figure(4, 3, figsize=(15.0, 11.0), sharex=True)
        grid(fig, ax, [
            lambda a: _panel_xy(a, d, "x"),
            lambda a: _panel_xy(a, d, "y"),
            lambda a: _panel_angle(a, d, "psi_b", r"\psi_b", "Base yaw", equilibrium=False),
            lambda a: _panel_heave(a, d),
            lambda a: _panel_angle(a, d, "theta_b", r"\theta_b", "Base pitch"),
            lambda a: _panel_angle(a, d, "phi_b", r"\phi_b", "Base roll"),
            lambda a: _panel_heading(a, d),
            lambda a: _panel_pitch(a, d),
            lambda a: _panel_force(a, d),
            lambda a: _panel_ee(a, d, "x"),
            lambda a: _panel_ee(a, d, "y"),
            lambda a: _panel_ee(a, d, "z"),
        ], fontsize=6.0, labelled=3)
        fig.suptitle(title, fontsize=10)
        write(fig, "overview")
    return paths
