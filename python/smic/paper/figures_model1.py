"""The paper's figure layouts for model 1 (Figs. 3-12 for the wall, 13-17 for the roof).

Built on the role panels of :mod:`smic.plotting.roles` (task rows, contact force, inputs) and
the house style of :mod:`smic.plotting.style`; what is specific to the paper is the layout, the
model-1 names below, the surface line and the base-vibration figure in the paper's y - y_st.
matplotlib is imported inside the functions.
"""

from __future__ import annotations

import math
import pathlib
from typing import Any

import numpy as np

from ..plotting import roles
from ..plotting import style as st

__all__ = ["plot_model1"]

# model 1's task rows (end effector x_e, y_e; base x_b), flexible coordinate and arm joints
_EE_ROWS = ("x_e", "y_e")
_BASE_ROW = "x_b"
_FLEX = "y"
_BASE = "x"
_JOINTS = ("theta1", "theta2")
_SIM2 = st.series_style(1)


class _View(roles.RunView):
    """A model-1 run: the role view plus the contact surface and the case (wall or roof)."""

    def __init__(self, result: Any, model: Any = None):
        super().__init__(result, model)
        surf = self.config.environment.surface
        self.normal = tuple(float(c) for c in surf.normal)
        self.case = "wall" if abs(self.normal[0]) >= abs(self.normal[1]) else "roof"
        self.normal_row = 0 if self.case == "wall" else 1
        # the plane n . p = offset (offset from n . p_e(0) when the config says "initial")
        p0 = np.array([self.task_value(r)[0] for r in _EE_ROWS])
        offset = float(surf.offset) + (float(np.dot(self.normal, p0))
                                       if surf.origin == "initial" else 0.0)
        # position along the normal row's axis where the plane crosses it
        self.surface = offset / self.normal[self.normal_row]

    def y_static(self) -> float:
        """Static deflection y_st [m]: the quasi-static y without contact force."""
        free = np.flatnonzero(self.force <= 0.0)
        if not free.size:
            raise ValueError("every sample is in contact: y_st (the contact-free quasi-static "
                             "value of y) is not in the record")
        return float(self.series("quasi_static", _FLEX)[free[0]])


def _panel_ee(ax, v: _View, row: int) -> None:
    comp = "xy"[row]
    roles.panel_task_row(ax, v, _EE_ROWS[row], symbol=f"${comp}_e$")
    if row == v.normal_row:
        name = "wall $x_w$" if v.case == "wall" else "roof $y_w$"
        ax.axhline(v.surface, **st.SURFACE, label=f"{name} = {v.surface:.5f} m")
    ax.set_title(f"End-effector {'horizontal' if row == 0 else 'vertical'} position")


def _panel_base_x(ax, v: _View) -> None:
    roles.panel_task_row(ax, v, _BASE_ROW, symbol="$x_b$")
    ax.set_title("Base position in x")


def _panel_force(ax, v: _View) -> None:
    roles.panel_force(ax, v)
    ax.set_title("Contact force")


def _panel_vibration(ax, v: _View) -> None:
    y_st = v.y_static()
    ax.plot(v.t, (v.series("coordinate", _FLEX) - y_st) * 1e3, **st.SIM, label="$y - y_{st}$")
    # y_eq = y_st - F_n n_y / k: the quasi-static y under the measured contact force
    ax.plot(v.t, (v.series("quasi_static", _FLEX) - y_st) * 1e3, **st.DES,
            label="$y_{eq} - y_{st}$")
    st.mark_contact(ax, v.t_c)
    ax.set_ylabel("$y - y_{st}$ [mm]")
    ax.set_title("Base vibration in y")


def _panel_joint(ax, v: _View, j: int) -> None:
    name = _JOINTS[j]
    ax.plot(v.t, np.degrees(v.series("coordinate", name)), **(st.SIM if j == 0 else _SIM2),
            label=f"$\\theta_{j + 1}$")
    st.mark_contact(ax, v.t_c)
    ax.set_ylabel(f"$\\theta_{j + 1}$ [deg]")
    ax.set_title(f"Joint {j + 1} angle" + (" (relative to link 1)" if j == 1 else ""))


def _panel_fx(ax, v: _View) -> None:
    roles.panel_input(ax, v, _BASE, symbol="$F_x$")
    fx_ss = v.F_d * v.normal[0]
    ax.axhline(fx_ss, **st.DES, label=f"$F_d n_x$ = {fx_ss:g} N (momentum balance)")
    ax.set_title("Base control force in x")


def _panel_torque(ax, v: _View, j: int) -> None:
    roles.panel_input(ax, v, _JOINTS[j], symbol=f"$\\tau_{j + 1}$",
                      style=st.SIM if j == 0 else _SIM2)
    ax.set_title(f"Joint {j + 1} torque")


def _error_panel(ax, v: _View, row: str) -> None:
    ax.plot(v.t, v.series("error", row) * 1e3, **st.SIM, label=f"error of ${row}$")
    ax.axhline(0.0, **st.DES, label="0 (desired)")
    st.mark_contact(ax, v.t_c)
    ax.set_ylabel("error [mm]")


def plot_model1(
    r: Any, outdir: str | pathlib.Path, *, prefix: str | None = None, dpi: int = st.DPI,
    formats=("png",),
) -> list[pathlib.Path]:
    """Write the model-1 figures (paper Figs. 3-12 for the wall, 13-17 for the roof).

    Parameters
    ----------
    r : smic.SimResult
        A model-1 run (its ``config`` gives F_d and the contact surface).
    outdir : str or path
        Output folder (created if needed).
    prefix : str, optional
        File-name prefix, default ``"model1_<case>"`` (case ``wall`` if the surface normal is
        mostly along x, else ``roof``).
    dpi : int, optional
        Resolution, default 150.
    formats : sequence of str, optional
        ``"png"`` and/or ``"pdf"``, default PNG.

    Returns
    -------
    list of pathlib.Path
        Per format, in this order: ``<prefix>_ee_x`` (x_e, x_e,d, the wall x_w for the wall
        case, and the error in mm), ``_ee_y`` (likewise for y, the roof y_w for the roof
        case), ``_base_x`` (x_b, its reference, error in mm), ``_force`` (F_n, F_d, ±5 % band,
        zoom inset), ``_vibration`` (y - y_st and y_eq - y_st in mm), ``_joints`` (θ1, θ2 in
        deg), ``_base_force`` (F_x and its momentum-balance value F_d n_x), ``_torques`` (τ1,
        τ2 in N·m) and ``_overview`` (all ten panels).
    """
    outdir = pathlib.Path(outdir)
    v = _View(r)
    prefix = prefix or f"model1_{v.case}"
    paths: list[pathlib.Path] = []
    case_txt = "case 1: vertical wall" if v.case == "wall" else "case 2: horizontal roof"

    def write(fig, suffix: str) -> None:
        paths.extend(st.save(fig, outdir / f"{prefix}_{suffix}", dpi, formats))

    def tall(n=2, **kw):
        return st.new_figure(n, 1, figsize=(6.4, 4.4), sharex=True, **kw)

    with st.style():
        # end-effector x and y, each with an error panel
        for row, comp in ((0, "x"), (1, "y")):
            fig, ax = tall(gridspec_kw={"height_ratios": [2.2, 1]})
            _panel_ee(ax[0, 0], v, row)
            if row == v.normal_row:
                rname = _EE_ROWS[row]
                st.zoom_inset(ax[0, 0], v.t, v.t_c,
                              [v.task_value(rname), v.series("reference", rname)],
                              [st.SIM, st.DES], extra=v.surface)
            st.legend_outside(ax[0, 0])
            _error_panel(ax[1, 0], v, _EE_ROWS[row])
            st.legend_outside(ax[1, 0])
            st.time_axis(ax[1, 0], v.t)
            fig.suptitle(f"Model 1, {case_txt}", fontsize=8, color="0.3")
            write(fig, f"ee_{comp}")

        # base x
        fig, ax = tall(gridspec_kw={"height_ratios": [2.2, 1]})
        _panel_base_x(ax[0, 0], v)
        st.legend_outside(ax[0, 0])
        _error_panel(ax[1, 0], v, _BASE_ROW)
        st.legend_outside(ax[1, 0])
        st.time_axis(ax[1, 0], v.t)
        fig.suptitle(f"Model 1, {case_txt}", fontsize=8, color="0.3")
        write(fig, "base_x")

        # contact force with zoom
        fig, ax = st.new_figure()
        a = ax[0, 0]
        _panel_force(a, v)
        st.zoom_inset(a, v.t, v.t_c, [v.force, np.full_like(v.t, v.F_d)], [st.SIM, st.DES])
        st.legend_outside(a)
        st.time_axis(a, v.t)
        write(fig, "force")

        # base vibration
        fig, ax = st.new_figure()
        _panel_vibration(ax[0, 0], v)
        st.legend_outside(ax[0, 0])
        st.time_axis(ax[0, 0], v.t)
        write(fig, "vibration")

        # joint angles
        fig, ax = tall()
        for j in (0, 1):
            _panel_joint(ax[j, 0], v, j)
            st.legend_outside(ax[j, 0])
        st.time_axis(ax[1, 0], v.t)
        write(fig, "joints")

        # base force
        fig, ax = st.new_figure()
        _panel_fx(ax[0, 0], v)
        st.legend_outside(ax[0, 0])
        st.time_axis(ax[0, 0], v.t)
        write(fig, "base_force")

        # joint torques
        fig, ax = tall()
        for j in (0, 1):
            _panel_torque(ax[j, 0], v, j)
            st.legend_outside(ax[j, 0])
        st.time_axis(ax[1, 0], v.t)
        write(fig, "torques")

        # overview: all ten panels
        fig, ax = st.new_figure(5, 2, figsize=(10.0, 12.0), sharex=True)
        panels = [
            lambda a: _panel_ee(a, v, 0),
            lambda a: _panel_ee(a, v, 1),
            lambda a: _panel_base_x(a, v),
            lambda a: _panel_force(a, v),
            lambda a: _panel_vibration(a, v),
            lambda a: _panel_fx(a, v),
            lambda a: _panel_joint(a, v, 0),
            lambda a: _panel_joint(a, v, 1),
            lambda a: _panel_torque(a, v, 0),
            lambda a: _panel_torque(a, v, 1),
        ]
        for i, (draw, a) in enumerate(zip(panels, ax.ravel())):
            draw(a)
            st.legend_outside(a, fontsize=6.0)
            st.time_axis(a, v.t, label=i >= len(panels) - 2)
        tc = f"$t_c$ = {v.t_c:.3f} s (dotted)" if math.isfinite(v.t_c) else "no contact"
        fig.suptitle(f"Model 1, {case_txt} — {tc}; desired values dashed")
        write(fig, "overview")
    return paths
