"""The parts of a model description: frozen plain-data dataclasses, one per table.

:class:`Parameter`, :class:`JointSpec`, :class:`BodySpec`, the flexible coordinates
(:class:`FlexibleSpec` with :class:`SpringSpec` / :class:`SuspensionSpec`), the differential-drive
:class:`DiffDriveBase`, URDF arms (:class:`ArmSpec`), :class:`EndEffectorSpec`,
:class:`TaskRowSpec` and :class:`ContactSurfaceSpec`.  Lists are stored as tuples and defaults
are filled in; nothing here validates (:mod:`smic_codegen.validate` does, when the
:class:`~smic_codegen.spec.ModelSpec` holding them is built).  No CasADi.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

from .expressions import EE_NAMES, WORLD_AXES, is_expr, is_number

__all__ = ["Parameter", "JointSpec", "BodySpec", "SpringSpec", "SuspensionSpec", "FlexibleSpec",
           "DiffDriveBase", "ArmSpec", "EndEffectorSpec", "TaskRowSpec", "ContactSurfaceSpec",
           "MimicSpec", "JointLimits", "Table", "JOINT_TYPES", "AXES", "EE_ORIENTATION",
           "rpy_to_matrix"]

JOINT_TYPES = ("revolute", "prismatic")
AXES = ("x", "y", "z", "-x", "-y", "-z")
#: orientation components of the end-effector frame a task row may name (``ee.roll`` ...)
EE_ORIENTATION = EE_NAMES[len(WORLD_AXES):]


class Table(tuple):
    """A frozen name -> value table (a tuple of ``(name, value)`` pairs): hashable like the
    other fields, written back as a dict by ``to_dict`` (``spec_io.to_plain``)."""

    __slots__ = ()

    def as_dict(self) -> dict:
        return dict(self)


def _tup(x):
    """Lists (nested) to tuples so the frozen dataclasses are hashable; other values as is."""
    if isinstance(x, (list, tuple)):
        return tuple(_tup(v) for v in x)
    return x


def set_field(obj, name, value):
    """Set a field of a frozen dataclass (normalisation and derived fields, in ``__post_init__``)."""
    object.__setattr__(obj, name, value)


def normalise(obj, *names):
    """Store the (nested) lists of fields ``names`` as tuples: hashable, comparable."""
    for n in names:
        set_field(obj, n, _tup(getattr(obj, n)))


@dataclass(frozen=True)
class Parameter:
    """A plant parameter (one entry of the vector ``p``, in declaration order).

    Parameters
    ----------
    name : str
        Identifier used in expressions, configs (``plant.<name>``) and the manifest.
    default : float
        Default value in SI units.
    unit : str
        SI unit text, e.g. ``"kg"``, ``"N/m"``.
    doc : str
        One-line meaning.
    minimum : float or None
        Validation bound of configs: the value must be ``>= minimum`` (``> minimum`` if
        ``strict``); None for unbounded.
    strict : bool
        Strict lower bound.
    """

    name: str
    default: float = 0.0
    unit: str = "1"
    doc: str = ""
    minimum: float | None = None
    strict: bool = False

    def __post_init__(self):
        # floats in the manifest (5.0, not 5), whatever the TOML literal was
        if is_number(self.default):
            set_field(self, "default", float(self.default))
        if is_number(self.minimum):
            set_field(self, "minimum", float(self.minimum))


@dataclass(frozen=True)
class JointSpec:
    """A one-coordinate joint of the kinematic tree (parents first).

    Parameters
    ----------
    name : str
        Joint and coordinate name.
    type : str
        ``"revolute"`` or ``"prismatic"``.
    axis : str
        ``"x" | "y" | "z" | "-x" | "-y" | "-z"``: principal axis of the joint frame it moves
        along or about.
    parent : str
        A previous joint's name or ``"world"``.
    origin : tuple of 3 expressions
        Joint frame origin in the parent frame [m].
    rpy : tuple of 3 float or None
        Fixed rotation of the joint frame in the parent frame, ``Rz(yaw) Ry(pitch) Rx(roll)``
        [rad]; exclusive with ``rotation``.
    rotation : 3x3 nested tuple of float or None
        Fixed rotation matrix (alternative to ``rpy``).
    unit : str
        ``"rad"`` (revolute) or ``"m"`` (prismatic); filled in from ``type``.
    doc : str
        Meaning of the coordinate.
    mimic : MimicSpec or None
        The joint follows another one (``q = multiplier q_leader + offset``): it has no
        coordinate of its own.
    limits : JointLimits or None
        Position, velocity and effort limits (read from a URDF ``<limit>``; not enforced by the
        generated code).
    """

    name: str
    type: str
    axis: str
    parent: str = "world"
    origin: tuple = (0, 0, 0)
    rpy: tuple | None = None
    rotation: tuple | None = None
    unit: str | None = None
    doc: str = ""
    mimic: "MimicSpec | None" = None
    limits: "JointLimits | None" = None

    def __post_init__(self):
        normalise(self, "origin", "rpy", "rotation")
        if self.unit is None and self.type in JOINT_TYPES:
            set_field(self, "unit", "rad" if self.type == "revolute" else "m")


@dataclass(frozen=True)
class MimicSpec:
    """A joint that follows another: ``q = multiplier * q_leader + offset`` (URDF ``<mimic>``).

    The follower is no coordinate: its position, rate and acceleration are the leader's times
    ``multiplier`` (the holonomic case of a velocity map ``q' = S v`` with constant ``S``), so
    the leader's generalized force collects ``multiplier`` times the follower's.

    Parameters
    ----------
    joint : str
        The leader: a joint that is a coordinate (not a follower, not flexible).
    multiplier : float
        [1], or [m/rad], [rad/m] between joints of different types.
    offset : float
        [m or rad] (the follower's unit).
    """

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0

    def __post_init__(self):
        for n in ("multiplier", "offset"):
            if is_number(getattr(self, n)):
                set_field(self, n, float(getattr(self, n)))


@dataclass(frozen=True)
class JointLimits:
    """Limits of a joint coordinate (None: none given).

    Parameters
    ----------
    lower, upper : float or None
        Position range [m or rad].
    velocity : float or None
        Largest speed [m/s or rad/s].
    effort : float or None
        Largest actuator force or torque [N or N m].
    """

    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None

    def __post_init__(self):
        for n in ("lower", "upper", "velocity", "effort"):
            if is_number(getattr(self, n)):
                set_field(self, n, float(getattr(self, n)))


@dataclass(frozen=True)
class BodySpec:
    """A rigid body fixed to a joint frame.

    Parameters
    ----------
    joint : str
        The joint whose frame carries the body.
    mass : expression
        [kg].
    com : tuple of 3 expressions
        Centre of mass in the joint frame [m].
    inertia : tuple
        About the COM in the joint frame [kg m^2]: 3 entries (diagonal), 6 entries
        ``(ixx, iyy, izz, ixy, ixz, iyz)`` or a 3x3 nested tuple.
    name : str
        Optional label.
    """

    joint: str
    mass: object = 0.0
    com: tuple = (0, 0, 0)
    inertia: tuple = (0, 0, 0)
    name: str = ""

    def __post_init__(self):
        normalise(self, "com", "inertia")


@dataclass(frozen=True)
class SpringSpec:
    """Spring and damper on one flexible coordinate ``d = y - u_r``.

    Potential ``scale * (k1 d^2/2 + k2 d^3/3 + ...)`` (restoring force ``k1 d + k2 d^2 + ...``),
    Rayleigh function ``damping d'^2 / 2``.

    Parameters
    ----------
    coordinate : str
        A flexible coordinate.
    stiffness : tuple of expressions
        Polynomial coefficients ``k1, k2, ...`` (at least one).
    damping : expression
        Linear damper [N s/m or N m s/rad] (0: none).
    scale : expression or None
        Factor on the potential.
    """

    coordinate: str
    stiffness: tuple = ()
    damping: object = 0
    scale: object = None

    def __post_init__(self):
        if is_expr(self.stiffness):
            set_field(self, "stiffness", (self.stiffness,))
        normalise(self, "stiffness")


@dataclass(frozen=True)
class SuspensionSpec:
    """Corner suspension units under a plate (heave, pitch, roll coordinates).

    Corner ``i`` at ``(x_i, y_i)`` in the plate frame deflects by
    ``delta_i = z - x_i sin(pitch) + y_i sin(roll) cos(pitch)`` (terms of a missing pitch/roll
    dropped); compression ``c_i = -delta_i``; potential
    ``scale * sum_i (k1 c_i^2/2 + k2 c_i^3/3 + ...)``; damper ``damping`` on every ``delta_i'``.

    Parameters
    ----------
    heave : str
        Prismatic flexible coordinate.
    pitch, roll : str or None
        Revolute flexible coordinates.
    corners : tuple of (x, y) expressions
        Corner positions in the plate frame [m].
    stiffness : tuple of expressions
        Polynomial coefficients per corner unit.
    scale : expression or None
        Factor on the potential.
    damping : expression
        Damper per corner [N s/m].
    """

    heave: str
    pitch: str | None = None
    roll: str | None = None
    corners: tuple = ()
    stiffness: tuple = ()
    scale: object = None
    damping: object = 0

    def __post_init__(self):
        if is_expr(self.stiffness):
            set_field(self, "stiffness", (self.stiffness,))
        normalise(self, "corners", "stiffness")


@dataclass(frozen=True)
class FlexibleSpec:
    """The fast (flexible) coordinates ``y`` (first in ``q`` and ``v``) and their springs."""

    coordinates: tuple = ()
    springs: tuple = ()
    suspension: SuspensionSpec | None = None

    def __post_init__(self):
        if isinstance(self.coordinates, str):
            set_field(self, "coordinates", (self.coordinates,))
        normalise(self, "coordinates", "springs")


@dataclass(frozen=True)
class DiffDriveBase:
    """A differential-drive nonholonomic base (rolling without slip, no lateral slip).

    Creates the joints ``x`` (prismatic x, on the world), ``y`` (prismatic y), ``heading``
    (revolute z) and the two wheels (revolute y on the heading frame at
    ``(0, +-half_track, wheel_radius)``), before the ``[[joints]]``.  The state velocities are
    ``[flexible, left_wheel, right_wheel, other joints]`` and ``q' = S(q) v``.

    Parameters
    ----------
    x, y, heading, left_wheel, right_wheel : str
        Coordinate names.
    wheel_radius, half_track : expression
        [m].
    wheel_inertia : expression or None
        Spin inertia of each (massless) wheel [kg m^2]; None: no wheel bodies.
    type : str
        ``"differential_drive"`` (the only kind).
    x_doc, y_doc, heading_doc, left_wheel_doc, right_wheel_doc : str
        Meaning of each coordinate (manifest).
    """

    x: str
    y: str
    heading: str
    left_wheel: str
    right_wheel: str
    wheel_radius: object
    half_track: object
    wheel_inertia: object = None
    type: str = "differential_drive"
    x_doc: str = ""
    y_doc: str = ""
    heading_doc: str = ""
    left_wheel_doc: str = ""
    right_wheel_doc: str = ""

    ROLES = ("x", "y", "heading", "left_wheel", "right_wheel")

    def joints(self) -> tuple:
        """The joints this base creates, in tree order (pose, then wheels)."""
        neg = (-self.half_track if is_number(self.half_track)
               else f"-({self.half_track})")
        return (
            JointSpec(self.x, "prismatic", "x", doc=self.x_doc),
            JointSpec(self.y, "prismatic", "y", parent=self.x, doc=self.y_doc),
            JointSpec(self.heading, "revolute", "z", parent=self.y, doc=self.heading_doc),
            JointSpec(self.left_wheel, "revolute", "y", parent=self.heading,
                      origin=(0, self.half_track, self.wheel_radius), doc=self.left_wheel_doc),
            JointSpec(self.right_wheel, "revolute", "y", parent=self.heading,
                      origin=(0, neg, self.wheel_radius), doc=self.right_wheel_doc),
        )

    def bodies(self) -> tuple:
        """Massless wheels with spin inertia (none without ``wheel_inertia``)."""
        if self.wheel_inertia is None:
            return ()
        return tuple(BodySpec(w, 0, inertia=(0, self.wheel_inertia, 0), name=w)
                     for w in (self.left_wheel, self.right_wheel))


@dataclass(frozen=True)
class ArmSpec:
    """A URDF arm mounted on a frame of the description (expanded by ``urdf.load_urdf``).

    Parameters
    ----------
    parent : str
        The joint frame the arm's root link is fixed to (or ``"world"``).
    urdf : str or None
        Path of the URDF file, relative to the TOML file's directory (``base_dir``), or, with
        ``package``, the end of a file path of that installed distribution.
    urdf_text : str or None
        The URDF XML itself (exclusive with ``urdf``).
    origin : tuple of 3 expressions
        Root link origin in the parent frame [m].
    rpy : tuple of 3 float
        Root link orientation (URDF convention) [rad].
    prefix : str
        Prepended to the URDF joint and link names.
    package : str or None
        An installed Python distribution that ships the URDF (e.g. ``"example-robot-data"``):
        ``urdf`` is looked up among its files (``urdf.package_file``), so a description runs on
        any machine with the package installed.
    lock : Table
        URDF joint name -> value [m or rad]: joints fixed at that value (given as a list of
        names, the value is 0).
    parameters : Table
        URDF link name -> tuple of ``"mass"``, ``"com"``, ``"inertia"``: those inertial values
        become model parameters (``urdf.import_urdf``).
    balance_inertia : bool or None
        True: repair link inertias whose principal moments break the triangle inequality
        (``urdf.import_urdf``); left out (None) or false: refuse them.
    chain : tuple of 2 str or None
        ``(base link, tip link)`` of the URDF: the moving joints on the path between them are
        the arm's; every other moving joint is held (``hold``, else 0 clipped into its range).
        None: every moving joint not in ``lock`` is the arm's.
    hold : Table
        URDF joint name -> value [m or rad] of a joint off the ``chain``.
    base_dir : str or None
        Directory ``urdf`` is resolved against (not part of the description's content).
    """

    parent: str
    urdf: str | None = None
    urdf_text: str | None = None
    origin: tuple = (0, 0, 0)
    rpy: tuple = (0, 0, 0)
    prefix: str = ""
    package: str | None = None
    lock: Table = Table()
    parameters: Table = Table()
    balance_inertia: bool | None = None  # None, not False: the content key of older arms stays
    chain: tuple | None = None
    hold: Table = Table()
    base_dir: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        normalise(self, "origin", "rpy")
        # a list of names locks at 0; a table gives the values (bad shapes are left for the
        # validator, which names the field)
        if isinstance(self.lock, (list, tuple)) and not isinstance(self.lock, Table) and all(
                isinstance(n, str) for n in self.lock):
            set_field(self, "lock", Table((n, 0.0) for n in self.lock))
        elif isinstance(self.lock, dict):
            set_field(self, "lock", Table((k, float(v) if is_number(v) else 0.0 if v is None else v)
                                          for k, v in self.lock.items()))
        if isinstance(self.chain, list):
            set_field(self, "chain", tuple(self.chain))
        if isinstance(self.hold, dict):
            set_field(self, "hold", Table((k, float(v) if is_number(v) else v)
                                          for k, v in self.hold.items()))
        if isinstance(self.parameters, dict):
            set_field(self, "parameters", Table(
                (k, tuple(v) if isinstance(v, list) else v) for k, v in self.parameters.items()))
        if isinstance(self.urdf, os.PathLike):
            set_field(self, "urdf", os.fspath(self.urdf))
        if isinstance(self.base_dir, os.PathLike):
            set_field(self, "base_dir", os.fspath(self.base_dir))


@dataclass(frozen=True)
class EndEffectorSpec:
    """The end effector: a frame fixed to a joint frame or a URDF link, its contact point and
    the world axes used.

    Parameters
    ----------
    joint : str or None
        The joint frame the end effector is fixed to (exclusive with ``link``).
    point : tuple of 3 expressions
        The contact point in the ``joint`` (or ``link``) frame [m].
    axes : tuple of str
        World axes of the end-effector position (contact, force map, ``ee.*`` channels).
    link : str or None
        A link of an imported arm (prefixed name) or a joint name of the description: the end
        effector is that link's frame.
    rotation : 3x3 nested tuple of float or None
        Orientation of the end-effector frame in the ``joint`` frame (what ``ee.roll``,
        ``ee.pitch``, ``ee.yaw`` measure); None: the joint frame's.  Filled in when a ``link``
        is resolved (``ModelSpec.flattened``).
    """

    joint: str | None = None
    point: tuple = (0, 0, 0)
    axes: tuple = ("x", "y", "z")
    link: str | None = None
    rotation: tuple | None = None

    def __post_init__(self):
        normalise(self, "point", "axes", "rotation")


@dataclass(frozen=True)
class TaskRowSpec:
    """One task row ``x_t,i(q)``.

    Parameters
    ----------
    name : str
        Row name.
    expr : str
        Expression over parameters, coordinate names and ``ee.x|y|z``.
    unit : str
        Filled in: ``"rad"`` for angle rows, else ``"m"``.
    angle : bool
        The row is an angle: its error is wrapped to (-pi, pi].  Default: true for a bare
        orientation component (``expr = "ee.roll" | "ee.pitch" | "ee.yaw"``), else false.
    force : tuple of float or None
        Row of the force map (world force -> task force), length = number of end-effector axes;
        None: unit row for ``expr = "ee.<axis>"``, zero otherwise.
    """

    name: str
    expr: str
    unit: str | None = None
    angle: bool | None = None
    force: tuple | None = None

    def __post_init__(self):
        normalise(self, "force")
        if self.angle is None:
            bare = isinstance(self.expr, str) and self.expr.strip() in tuple(
                "ee." + a for a in EE_ORIENTATION)
            set_field(self, "angle", bare)
        if self.unit is None and isinstance(self.angle, bool):
            set_field(self, "unit", "rad" if self.angle else "m")


@dataclass(frozen=True)
class ContactSurfaceSpec:
    """A named plane ``normal . p = offset`` (defaults for configs; not in the generated code)."""

    name: str
    normal: tuple
    offset: float = 0.0
    stiffness: float = 0.0
    damping: float = 0.0

    def __post_init__(self):
        normalise(self, "normal")


def rpy_to_matrix(rpy) -> tuple:
    """URDF rotation ``R = Rz(yaw) Ry(pitch) Rx(roll)`` as a nested tuple (3, 3) of floats."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), \
        math.sin(y)
    return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))
