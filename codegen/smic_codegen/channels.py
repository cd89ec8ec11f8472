"""The recorded channels of a model and the roles they are named by: the one place both are defined.

A channel is named ``<prefix>.<member>``, where the member is a name of the role the channel
group ranges over (a coordinate, a velocity, a task row, an actuated coordinate, an
end-effector axis, a flexible coordinate), or it is one scalar channel with a fixed name
(``f.contact``, ``energy``, ``jac.sigma_min``).  The state is ``x = [q, v, Z_c, I_s]`` and the
auxiliary outputs of the ``cl_rhs*_aux`` functions are stacked in the order of
:data:`AUX_GROUPS` (``closed_loop`` builds them from this list).

The manifest's ``roles`` section (:func:`roles`) carries the role lists and, per channel role,
the map ``member -> channel name``; ``smic.Model.channel(role, name)`` looks names up there, so
no caller formats a channel name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .description import ModelDescription


def _input_unit(velocity_unit: str) -> str:
    """Unit of the generalized force on a velocity: N on a linear one, N*m on an angular one."""
    return "N" if velocity_unit == "m/s" else "N*m"


@dataclass(frozen=True)
class ChannelGroup:
    """Channels of one role.

    Attributes
    ----------
    role : str
        What the channels are (the key of ``smic.Model.channel``).
    prefix : str
        Channel name ``<prefix>.<member>``; for a scalar group (``members is None``) the
        channel's whole name.
    members : callable or None
        ``members(d) -> [(member name, unit), ...]`` for a description ``d``; None for one
        scalar channel of unit ``unit``.
    unit : str
        Unit of a scalar channel ("" for a group with members).
    doc : str
        One line for the manifest and the documentation.
    """

    role: str
    prefix: str
    members: Callable[[ModelDescription], list] | None
    unit: str = ""
    doc: str = ""

    def entries(self, d: ModelDescription) -> list[tuple[str, str, str | None]]:
        """``[(channel name, unit, member or None), ...]`` of this group for ``d``."""
        if self.members is None:
            return [(self.prefix, self.unit, None)]
        return [(f"{self.prefix}.{name}", unit, name) for name, unit in self.members(d)]


def _coordinates(d):
    return [(c.name, c.unit) for c in d.coordinates]


def _velocities(d):
    return list(zip(d.velocities, d.velocity_units))


def _task_rows(d, suffix=""):
    return [(r, u + suffix) for r, u in zip(d.task_rows, d.task_units)]


def _actuated(d):
    return [(v, _input_unit(u)) for v, u in zip(d.velocities[d.ny:], d.velocity_units[d.ny:])]


def _flexible(d):
    return [(c.name, c.unit) for c in d.coordinates[:d.ny]]


#: the state x = [q, v, Z_c, I_s]
STATE_GROUPS = (
    ChannelGroup("coordinate", "q", _coordinates, doc="generalized coordinates q"),
    ChannelGroup("velocity", "qd", _velocities, doc="state velocities v (= q' if holonomic)"),
    ChannelGroup("compensator", "zc", _task_rows, doc="compensator state Z_c (15), per task row"),
    ChannelGroup("sliding_integral", "is", _task_rows,
                 doc="integral of the sliding variable (19), per task row"),
)

#: the auxiliary outputs of the cl_rhs*_aux functions, in their output order
AUX_GROUPS = (
    ChannelGroup("end_effector", "ee", lambda d: [(a, "m") for a in d.ee_axes],
                 doc="end-effector position in the world"),
    ChannelGroup("contact_force", "f.contact", None, "N",
                 doc="normal contact force F_n >= 0 on the environment"),
    ChannelGroup("input", "u", _actuated, doc="applied generalized force on the actuated velocities"),
    ChannelGroup("sliding", "s", lambda d: _task_rows(d, "/s"),
                 doc="sliding variable s_c (14), per task row"),
    ChannelGroup("error", "e", _task_rows,
                 doc="task error x_t - x_d (angle rows wrapped to (-pi, pi]), per task row"),
    ChannelGroup("reference", "xd", _task_rows, doc="desired task coordinates x_d, per task row"),
    ChannelGroup("energy", "energy", None, "J", doc="total energy T + V_g + V_s"),
    # SI values of mixed units (rows in m or rad, per m or rad of the slow coordinates), the
    # numbers k_m is added to: see conditioning.py
    ChannelGroup("sigma_min", "jac.sigma_min", None, "1",
                 doc="smallest singular value of the primary task rows' Jacobian"),
    ChannelGroup("quasi_static", "qs", _flexible,
                 doc="quasi-static value of each flexible coordinate (fast dynamics at rest "
                     "under gravity and the measured contact force)"),
)


def channel_list(groups, d: ModelDescription) -> tuple[list[str], list[str]]:
    """Names and units of the channels of ``groups`` for ``d``, in order."""
    entries = [e for g in groups for e in g.entries(d)]
    return [n for n, _, _ in entries], [u for _, u, _ in entries]


def roles(d: ModelDescription) -> dict:
    """The manifest's ``roles`` section: what the library may know about a model.

    Parameters
    ----------
    d : ModelDescription

    Returns
    -------
    dict
        ``task_rows`` (name, unit, angle), ``flexible`` (coordinate, unit), ``actuated``
        (coordinate, unit of its input, input channel), ``end_effector_axes``,
        ``contact_surfaces``, ``limits`` (coordinate and those of lower, upper, velocity,
        effort that are given) and ``channels``: per channel role, ``{member: channel}`` or, for
        a scalar role, the channel name.
    """
    channels = {}
    for g in STATE_GROUPS + AUX_GROUPS:
        entries = g.entries(d)
        channels[g.role] = (entries[0][0] if g.members is None
                            else {member: name for name, _, member in entries})
    angle = set(d.angle_rows)
    inputs = channels["input"]
    return {
        "task_rows": [{"name": r, "unit": u, "angle": i in angle}
                      for i, (r, u) in enumerate(zip(d.task_rows, d.task_units))],
        "flexible": [{"coordinate": c, "unit": u} for c, u in _flexible(d)],
        "actuated": [{"coordinate": c, "unit": u, "channel": inputs[c]} for c, u in _actuated(d)],
        "end_effector_axes": list(d.ee_axes),
        "contact_surfaces": [dict(c) for c in d.contact_surfaces],
        "limits": [dict(lim) for lim in d.joint_limits],
        "channels": channels,
    }
