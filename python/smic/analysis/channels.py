"""The recorded channels the metrics read, by role (names from the model, indices for C++)."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class RoleChannels:
    """Channel names of the signals of the metrics.

    Attributes
    ----------
    force : str or None
        Contact normal force F_n >= 0 (``f.contact``); None if the model records none.
    error : tuple of str
        Task error of each task row, in ``Model.task_rows`` order.
    flexible, quasi_static : tuple of str
        ``q.<c>`` and ``qs.<c>`` of each flexible coordinate, in ``Model.flexible`` order.
    input : tuple of str
        Applied input of each actuated coordinate, in ``Model.actuated`` order.
    sliding : tuple of str
        Sliding variable of each task row.
    """

    force: str | None
    error: tuple
    flexible: tuple
    quasi_static: tuple
    input: tuple
    sliding: tuple


def role_channels(model) -> RoleChannels:
    """The channels of ``model`` the metrics read, looked up by role.

    Parameters
    ----------
    model : smic.Model

    Returns
    -------
    RoleChannels
    """
    rows, flex = model.task_rows, model.flexible
    roles = model.roles["channels"]
    return RoleChannels(
        force=model.channel("contact_force") if "contact_force" in roles else None,
        error=tuple(model.channel("error", r) for r in rows),
        flexible=tuple(model.channel("coordinate", c) for c in flex),
        quasi_static=tuple(model.channel("quasi_static", c) for c in flex),
        input=tuple(model.channel("input", a) for a in model.actuated),
        sliding=tuple(model.channel("sliding", r) for r in rows),
    )


def metric_channel_indices(model) -> dict:
    """``role_channels(model)`` as indices into the sample row [state, aux] (for
    ``smic._core.BatchJob``): ``force`` (-1: none) and one list per role."""
    index = {c: i for i, c in enumerate(model.channels)}
    out = {}
    for key, value in asdict(role_channels(model)).items():
        if isinstance(value, tuple):
            out[key] = [index[c] for c in value]
        else:
            out[key] = -1 if value is None else index[value]
    return out
