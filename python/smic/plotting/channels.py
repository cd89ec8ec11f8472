"""Any channels of a result against time, one panel each.

No roles here; the contact time is marked when the result names its model (its config).
"""

from __future__ import annotations

import math
import pathlib
from typing import Any, Mapping, Sequence

import numpy as np

from . import style as st

__all__ = ["plot_channels", "channel_units"]


def _force_channel(r: Any) -> str | None:
    """The contact-force channel of the run's model, if the result names its model."""
    cfg = getattr(r, "config", None)
    if cfg is None:
        return None
    from ..models import get_model

    return get_model(cfg.model).channel("contact_force")


def channel_units(r: Any) -> Mapping[str, str]:
    """``{channel: unit}`` of a result: ``r.units`` as a mapping, or as a sequence parallel to
    ``r.channels`` (a :class:`smic.SimResult`); empty when the result carries no units."""
    units = getattr(r, "units", None)
    if isinstance(units, Mapping):
        return dict(units)
    channels = tuple(getattr(r, "channels", ()) or ())
    if isinstance(units, (list, tuple)) and len(units) == len(channels):
        return dict(zip(channels, units))
    return {}


def plot_channels(
    r: Any,
    names: Sequence[str],
    path: str | pathlib.Path,
    *,
    title: str | None = None,
    dpi: int = st.DPI,
    formats: Sequence[str] = ("png",),
) -> pathlib.Path:
    """Plot any channels against time, one panel per channel, and write the figure.

    Parameters
    ----------
    r : result
        Any result with ``r.time`` (nt,) [s] and ``r[name]`` (nt,); units from ``r.units``
        (a mapping, or a sequence parallel to ``r.channels``, as in :class:`smic.SimResult`).
        A channel without a known unit is labelled by its name alone.
    names : sequence of str
        Channel names, one panel each (at least one).
    path : str or path
        Output path (parent folders created); the suffix is the first format's.
    title : str, optional
        Figure title.
    dpi : int, optional
        Raster resolution, default 150.
    formats : sequence of str, optional
        File formats (``"png"``, ``"pdf"``), default PNG.

    Returns
    -------
    pathlib.Path
        The first written file.

    Raises
    ------
    ValueError
        ``names`` is empty.
    KeyError
        A name is not a channel of ``r``.

    Notes
    -----
    If the result carries its configuration (a :class:`smic.SimResult`), the contact time is
    marked in every panel.
    """
    names = list(names)
    if not names:
        raise ValueError("names = []: give at least one channel name")
    t = np.asarray(r.time, dtype=float).reshape(-1)
    units = channel_units(r)
    force = _force_channel(r)
    t_c = math.nan
    if force is not None:
        t_c = st.contact_time(t, np.asarray(r[force], dtype=float).reshape(-1))
    with st.style():
        fig, ax = st.new_figure(len(names), 1, figsize=(6.4, 1.2 + 1.5 * len(names)),
                                sharex=True)
        for i, (name, a) in enumerate(zip(names, ax[:, 0])):
            a.plot(t, np.asarray(r[name], dtype=float).reshape(-1), **st.series_style(i),
                   label=name)
            st.mark_contact(a, t_c)
            a.set_ylabel(f"{name} [{st.pretty_unit(units[name])}]" if name in units else name)
            st.legend_outside(a)
            st.time_axis(a, t, label=(i == len(names) - 1))
        if title:
            fig.suptitle(title)
        return st.save(fig, pathlib.Path(path), dpi, formats)[0]
