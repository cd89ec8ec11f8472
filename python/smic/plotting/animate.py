"""A 3-D view of any model's motion: skeleton, contact surface, force arrow, base deflection.

The skeleton is the description's kinematic tree: the world origin of every joint frame,
evaluated from the model's own description (``Model.spec``) with the generator's tree
(:mod:`smic_codegen.tree`, CasADi, built once per model), so it is the kinematics the
generated dynamics use; the end effector is the generated ``fk_ee``.  ``smic animate DIR``
draws a run folder written by ``smic run``.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from .._fileio import atomic_path, save_figure
from ..models import Model

_FRAMES: dict = {}  # model content hash -> (joint names, parent index, CasADi function)


def joint_frames(model: Model):
    """``(names, parents, f)``: joint names, the parent index of each (-1: world) and
    ``f(q, p) -> (3, njoints)`` world positions of the joint frames."""
    hit = _FRAMES.get(model.content_hash)
    if hit is not None:
        return hit
    import casadi as ca
    from smic_codegen.schema import Layout
    from smic_codegen.spec_model import SpecDescription

    d = SpecDescription(model.spec)
    p, P = Layout("p", d.plant.params).symbols()
    q = ca.SX.sym("q", model.nq)
    tree = d.tree(P)
    _, pos, _, _ = tree.kinematics(q)
    names = [j.name for j in tree.joints]
    parents = [-1 if j.parent is None else names.index(j.parent) for j in tree.joints]
    f = ca.Function("joint_frames", [q, p], [ca.horzcat(*[pos[n] for n in names])])
    _FRAMES[model.content_hash] = out = (names, parents, f)
    return out


def read_run(folder):
    """``(cfg, time (nt,), q (nt, nq), force (nt,))`` of a folder written by ``smic run``."""
    from ..documents import load_config

    folder = Path(folder)
    for need in ("config.toml", "trajectory.csv"):
        if not (folder / need).is_file():
            raise FileNotFoundError(f"smic animate: {folder} has no {need} (a folder written by "
                                    "`smic run CONFIG --out DIR`)")
    cfg = load_config(folder / "config.toml")
    with open(folder / "trajectory.csv") as fh:
        header = [h.split(" [")[0] for h in next(csv.reader(fh))]
    data = np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1, ndmin=2)
    from ..models import get_model

    model = get_model(cfg.model)
    col = {h: i for i, h in enumerate(header)}
    q = data[:, [col[model.channel("coordinate", c)] for c in model.coordinates]]
    f = data[:, col[model.channel("contact_force")]]
    return cfg, data[:, col["time"]], q, f


def skeleton(model: Model, q, params, exaggeration: float = 1.0, q_ref=None):
    """World points of the skeleton at ``q`` (nq,): ``(joints (3, nj), ee (3,))``.

    The flexible coordinates are drawn ``exaggeration`` times their deflection from ``q_ref``
    (the first frame's), so a millimetre of platform motion can be seen.
    """
    names, parents, f = joint_frames(model)
    qd = np.array(q, dtype=float)
    if q_ref is not None and exaggeration != 1.0:
        ny = model.ny
        qd[:ny] = q_ref[:ny] + exaggeration * (qd[:ny] - q_ref[:ny])
    pv = model.parameter_vector(params)
    pts = np.array(f(qd, pv))
    ee = np.asarray(model.end_effector(qd, params), dtype=float).ravel()
    ee3 = np.zeros(3)
    ee3[:ee.size] = ee
    return pts, ee3


def _progress(n: int, enabled: bool):
    """A ``progress_callback(i, n)`` for ``Animation.save``: a tqdm bar (or a counter line) on
    stderr when it is a terminal and ``enabled``, else None."""
    if not enabled or not sys.stderr.isatty():
        return None, lambda: None
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm comes with the sweep extras: a plain counter instead
        def tick(i, total):
            print(f"\rsmic animate: frame {i + 1}/{total}", end="", file=sys.stderr, flush=True)
        return tick, lambda: print(file=sys.stderr)
    bar = tqdm(total=n, desc="smic animate", unit="frame", file=sys.stderr)
    return (lambda i, total: bar.update(i + 1 - bar.n)), bar.close


def animate(folder, out=None, *, exaggeration: float = 20.0, fps: int = 20, frames: int = 80,
            png_frames=(), progress: bool = True):
    """Write a 3-D animation of the run in ``folder`` (GIF by Pillow, or MP4 with ffmpeg).

    Parameters
    ----------
    folder : path       a run folder of ``smic run``
    out : path, optional
        ``.gif`` (default ``folder/animation.gif``) or ``.mp4``.
    exaggeration : float  scale of the flexible deflections in the drawing (1: true)
    fps, frames : int     frame rate and number of frames (evenly spaced in time)
    png_frames : iterable of int
        Frame indices also saved as ``folder/frame_<i>.png`` (to look at them).
    progress : bool
        A progress bar on stderr while the frames are drawn (only when it is a terminal).

    Returns
    -------
    Path

    Raises
    ------
    FileNotFoundError
        ``folder`` is no run folder (no ``config.toml`` or ``trajectory.csv``).
    ValueError
        A bad ``out`` suffix or ``exaggeration``, or ``.mp4`` without ffmpeg on PATH.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    from ..models import get_model

    if not exaggeration > 0:
        raise ValueError(f"smic animate: exaggeration = {exaggeration!r}: must be > 0")
    folder = Path(folder)
    out = Path(out) if out else folder / "animation.gif"
    if out.suffix not in (".gif", ".mp4"):
        raise ValueError(f"smic animate: {out}: the output must end in .gif or .mp4")
    if out.suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ValueError(f"smic animate: {out}: an .mp4 needs ffmpeg on PATH, which is not "
                         "there; write a .gif (the default), or install ffmpeg (Debian: "
                         "apt-get install ffmpeg)")
    cfg, t, q, force = read_run(folder)
    model = get_model(cfg.model)
    idx = np.unique(np.linspace(0, len(t) - 1, max(2, frames)).round().astype(int))
    shots = [skeleton(model, q[k], cfg.plant, exaggeration, q[0]) for k in idx]
    allp = np.concatenate([np.column_stack([j, e]) for j, e in shots], axis=1)
    lo, hi = allp.min(axis=1), allp.max(axis=1)
    span = max(float(np.max(hi - lo)), 1e-3)
    mid = 0.5 * (lo + hi)
    surf = cfg.environment.surface
    names, parents, _ = joint_frames(model)
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    fmax = max(float(np.max(np.abs(force))), 1e-12)

    def draw(i):
        ax.cla()
        joints, ee = shots[i]
        for j, pj in enumerate(parents):
            a = np.zeros(3) if pj < 0 else joints[:, pj]
            b = joints[:, j]
            ax.plot(*zip(a, b), color="C0" if j >= model.ny else "C1", lw=2)
        ax.plot(*zip(joints[:, -1], ee), color="C0", lw=2)
        ax.scatter(*joints, color="k", s=8)
        ax.scatter(*ee, color="C3", s=20)
        if surf.enabled:  # a square of the plane n . p = offset around the end effector
            n = np.zeros(3)
            n[:len(surf.normal)] = surf.normal
            offset = cfg.environment.surface.offset + (
                float(n @ shots[0][1]) if surf.origin == "initial" else 0.0)
            c0 = ee - (n @ ee - offset) * n
            u = np.cross(n, [0, 0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0, 0])
            u /= np.linalg.norm(u)
            w = np.cross(n, u)
            s = 0.25 * span
            corners = np.array([c0 + s * (a * u + b * w) for a, b in
                                ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1))])
            ax.plot(*corners.T, color="0.5")
            F = force[idx[i]]
            if F > 0:  # the force the robot exerts on the surface, along n
                ax.quiver(*ee, *(0.3 * span * F / fmax * n), color="C3")
        for k in range(3):
            getattr(ax, f"set_{'xyz'[k]}lim")(mid[k] - span / 2, mid[k] + span / 2)
        ax.set_box_aspect((1, 1, 1))  # equal spans drawn equal (the default box squashes z)
        ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.set_zlabel("z [m]")
        if len(model.ee_axes) == 2:  # a planar model (x-y plane): look at it face on
            ax.view_init(elev=90, azim=-90)
        ax.set_title(f"{cfg.name or model.name}  t = {t[idx[i]]:.2f} s  F = {force[idx[i]]:.3g} N"
                     f"\nflexible deflection x{exaggeration:g}", fontsize=9)
        return []

    for i in png_frames:
        draw(int(i))
        save_figure(fig, folder / f"frame_{int(i)}.png", dpi=90)
    anim = animation.FuncAnimation(fig, draw, frames=len(shots), blit=False)
    writer = animation.PillowWriter(fps=fps) if out.suffix == ".gif" else animation.FFMpegWriter(
        fps=fps)
    tick, done = _progress(len(shots), progress)
    with atomic_path(out) as tmp:  # the writers want a file name; a kill leaves no half GIF
        anim.save(tmp, writer=writer, progress_callback=tick)
    done()
    plt.close(fig)
    return out
