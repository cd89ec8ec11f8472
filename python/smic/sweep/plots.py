"""Figures of a sweep: each metric against each swept path."""

from __future__ import annotations

import numpy as np

from .._fileio import save_figure
from .api import sweep

def _log_axis(v) -> bool:
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    return v.size > 1 and np.all(v > 0) and v.max() / v.min() > 50


def _numeric(col) -> bool:
    try:
        np.asarray(col, dtype=float)
        return True
    except (TypeError, ValueError):
        return False


def plot_sweep(df, out, metrics=None) -> list:
    """One PNG per metric: the metric against each swept variable, or a heat map for a 2-D grid.

    Parameters
    ----------
    df : pandas.DataFrame
        From :func:`sweep` (uses ``df.attrs["swept"]``, ``["design"]``, ``["units"]``).
    out : str or Path
        Output directory.
    metrics : list of str, optional
        Default: the metric columns of ``df``.

    Returns
    -------
    list of Path
        The files written (``sweep_<metric>.png``).
    """
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    swept = list(df.attrs.get("swept", []))
    units = df.attrs.get("units", {})
    metrics = [m for m in (metrics or df.attrs.get("metrics", [])) if m in df.columns]
    ok = df["status"] == "ok"
    files = []
    grid2 = (df.attrs.get("design") == "grid" and len(swept) == 2)
    for name in metrics:
        label = f"{name} [{units.get(name, '')}]"
        if grid2:
            a, b = swept
            va = list(dict.fromkeys(df[a].tolist()))
            vb = list(dict.fromkeys(df[b].tolist()))
            z = np.full((len(va), len(vb)), np.nan)
            for (x, y, v, good) in zip(df[a], df[b], df[name], ok):
                if good:
                    z[va.index(x), vb.index(y)] = v
            fig, ax = plt.subplots(figsize=(1.2 + 0.9 * len(vb), 1.0 + 0.7 * len(va)))
            finite = z[np.isfinite(z)]
            use_log = finite.size > 1 and np.all(finite > 0) and finite.max() / finite.min() > 50
            from matplotlib.colors import LogNorm

            im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis",
                           norm=LogNorm() if use_log else None)
            ax.set_xticks(range(len(vb)), [f"{v:g}" if isinstance(v, float) else str(v)
                                           for v in vb])
            ax.set_yticks(range(len(va)), [f"{v:g}" if isinstance(v, float) else str(v)
                                           for v in va])
            ax.set_xlabel(b)
            ax.set_ylabel(a)
            if z.size <= 144:
                for i in range(len(va)):
                    for j in range(len(vb)):
                        txt = "fail" if not np.isfinite(z[i, j]) else f"{z[i, j]:.3g}"
                        # dark text on the bright end of viridis
                        light = np.isfinite(z[i, j]) and im.norm(z[i, j]) > 0.6
                        ax.text(j, i, txt, ha="center", va="center", fontsize=7,
                                color="k" if light else "w")
            fig.colorbar(im, ax=ax, label=label)
            ax.set_title(name)
        else:
            fig, axes = plt.subplots(1, len(swept), figsize=(4.2 * len(swept), 3.4),
                                     squeeze=False)
            for ax, var in zip(axes[0], swept):
                x = df[var]
                if _numeric(x):
                    ax.plot(np.asarray(x[ok], float), df[name][ok], "o", ms=3)
                    if _log_axis(x):
                        ax.set_xscale("log")
                else:
                    cats = list(dict.fromkeys(x.tolist()))
                    ax.plot([cats.index(v) for v in x[ok]], df[name][ok], "o", ms=3)
                    ax.set_xticks(range(len(cats)), [str(c) for c in cats])
                y = np.asarray(df[name][ok], float)
                if _log_axis(y):
                    ax.set_yscale("log")
                ax.set_xlabel(var)
                ax.set_ylabel(label)
                ax.grid(True, alpha=0.3)
            nf = int((~ok).sum())
            fig.suptitle(name + (f" ({nf} failed runs not shown)" if nf else ""))
        fig.tight_layout()
        f = out / f"sweep_{name}.png"
        save_figure(fig, f, dpi=110)
        plt.close(fig)
        files.append(f)
    return files
