"""Figures of smic results, for any model.

* :mod:`smic.plotting.style` — the house style, figure creation, saving PNG (and PDF);
* :mod:`smic.plotting.roles` — figures by role (task rows, contact force, flexible
  coordinates, inputs, sliding variables, overview) and :func:`plot_run`, which writes them;
* :mod:`smic.plotting.channels` — :func:`plot_channels`, any channels against time.

The paper's figure layouts are built on these panels in :mod:`smic.paper`. Importing this
package does not import matplotlib.
"""

from __future__ import annotations

from .channels import plot_channels
from .roles import RunView, plot_run, role_figures

__all__ = ["plot_run", "role_figures", "plot_channels", "plot_generic", "RunView"]


def plot_generic(r, out, *, prefix=None, dpi=150):
    """The figures ``smic run`` writes for any model: :func:`plot_run` as PNGs.

    Kept for callers of the earlier API; parameters and return value as :func:`plot_run`.
    """
    return plot_run(r, out, prefix, dpi=dpi)
