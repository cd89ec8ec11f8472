"""What a model description provides to the code generator.

A flexible-base manipulator is described once, as a subclass of :class:`ModelDescription`:
coordinates (flexible first, ``X = [y; Theta]``), the plant parameter layout with SI units and
defaults, the kinematic tree with its bodies (:mod:`smic_codegen.tree`), the base spring and
damper, the end effector and the task, and, for a nonholonomic base, the map ``q' = S(q) v``
from the state velocities to the coordinate rates.  Everything the generator emits (dynamics,
perturbation split, controller, fused closed loop, manifest) is derived from these methods, so a
new model is a new description and nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .schema import Layout


@dataclass(frozen=True)
class Coordinate:
    """A generalized coordinate or velocity: name and unit (``m`` or ``rad``)."""

    name: str
    unit: str
    doc: str = ""


class ModelDescription:
    """Base class of a model description (one per registered model).

    Subclasses set the class attributes and implement the methods below.  All methods receive
    CasADi SX arguments and a dict ``P`` of parameter symbols keyed by name.

    Requirements the generator relies on: the flexible coordinates are the first ``ny`` entries
    of both ``q`` and ``v`` and ``S(q)`` maps them one to one (``S[:ny, :ny] = I``,
    ``S[:ny, ny:] = 0``, ``S[ny:, :ny] = 0``); the actuators act on the slow velocities
    ``v[ny:]`` one to one.
    """

    #: registry name, also the C symbol prefix ``smic_<name>_``
    name: str = ""
    #: one-line description
    doc: str = ""
    #: coordinates q, flexible (fast) ones first
    coordinates: tuple = ()
    #: state velocities v (None: v = q', same names as the coordinates)
    velocity_coordinates: tuple | None = None
    #: number of flexible coordinates ny
    n_flexible: int = 0
    #: plant parameter layout
    plant: Layout = None
    #: task row names and units (length m)
    task_rows: tuple = ()
    task_units: tuple = ()
    #: task rows that are angles (their error is wrapped to (-pi, pi])
    angle_rows: tuple = ()
    #: names of the world axes of the end-effector position
    ee_axes: tuple = ("x", "y")
    #: numeric (m, dim_ee) matrix mapping the world force on the environment to task force
    force_map: tuple = ()
    #: named contact surfaces, plain dicts {name, normal, offset, stiffness, damping} (defaults
    #: for configs; not in the generated code)
    contact_surfaces: tuple = ()
    #: emit the Christoffel matrix C(q, qd) (differentiates M: only for small models)
    emit_coriolis_matrix: bool = True
    #: limits of coordinates, plain dicts {coordinate, lower, upper, velocity, effort} (a key
    #: not given is absent; from URDF <limit> or [[joints]] limits; not in the generated code)
    joint_limits: tuple = ()

    # --- structure -------------------------------------------------------------------------
    @property
    def nq(self) -> int:
        return len(self.coordinates)

    @property
    def velocities(self) -> tuple:
        """Names of the state velocities v."""
        if self.velocity_coordinates is None:
            return tuple(c.name for c in self.coordinates)
        return tuple(c.name for c in self.velocity_coordinates)

    @property
    def velocity_units(self) -> tuple:
        src = self.coordinates if self.velocity_coordinates is None else self.velocity_coordinates
        return tuple(c.unit + "/s" for c in src)

    @property
    def velocity_is_qdot(self) -> bool:
        return self.velocity_coordinates is None

    @property
    def nv(self) -> int:
        return len(self.velocities)

    @property
    def ny(self) -> int:
        return self.n_flexible

    @property
    def nslow(self) -> int:
        return self.nv - self.n_flexible

    @property
    def m(self) -> int:
        return len(self.task_rows)

    @property
    def dim_ee(self) -> int:
        return len(self.ee_axes)

    # --- to implement ----------------------------------------------------------------------
    def tree(self, P):
        """The kinematic tree with bodies and gravity (:class:`smic_codegen.tree.Tree`)."""
        raise NotImplementedError

    def spring_potential(self, dy, P):
        """Base spring potential V_s(y - u_r) [J]; ``dy`` is the deflection from the road input."""
        raise NotImplementedError

    def damping_function(self, dy, dyd, P):
        """Rayleigh dissipation function D(y - u_r, y' - u_r') [W]; damper force dD/d(y')."""
        raise NotImplementedError

    def end_effector(self, q, P):
        """End-effector (contact point) position in the world, SX (dim_ee,)."""
        raise NotImplementedError

    def task(self, q, P):
        """Task coordinates x_t(q), SX (m,)."""
        raise NotImplementedError

    def velocity_map(self, q, P):
        """``S(q)`` (nq, nv) with ``q' = S(q) v``; identity for holonomic models."""
        return ca.SX.eye(self.nq)
