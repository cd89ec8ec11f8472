"""The plain-data model description format (``ModelSpec``): dataclasses, dict/TOML I/O, validation.

A flexible-base mobile manipulator is described by numbers and *expression strings* over its
parameter names only (no CasADi objects), so the same description exists as a Python object
(:class:`ModelSpec`), a JSON-safe nested dict (:meth:`ModelSpec.to_dict`,
:meth:`ModelSpec.from_dict`) and a TOML file (:meth:`ModelSpec.to_toml`,
:meth:`ModelSpec.from_toml`); the round trips are exact.  The reference of the format is
``docs/model-description.md``.

Every bad value raises :class:`SpecError` (a ``ValueError``) naming the dotted field
(``joints[2].axis``), the value and what is allowed.  Construction validates: a ``ModelSpec``
that exists is consistent (names, parents first, coordinates, expressions, task size).

This module must not import CasADi (the Python package reads descriptions without it); the
interpreter that turns a spec into CasADi expressions is :mod:`smic_codegen.spec_model`.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import functools
import keyword
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = [
    "SpecError", "Parameter", "JointSpec", "BodySpec", "SpringSpec", "SuspensionSpec",
    "FlexibleSpec", "DiffDriveBase", "ArmSpec", "EndEffectorSpec", "TaskRowSpec",
    "ContactSurfaceSpec", "ModelSpec", "FUNCTIONS", "parse_expression", "expression_names",
    "rpy_to_matrix",
]


class SpecError(ValueError):
    """A model description that is not valid; the message names the field, value and rule."""


#: functions an expression may call
FUNCTIONS = ("sin", "cos", "tan", "sqrt", "exp", "abs")
JOINT_TYPES = ("revolute", "prismatic")
AXES = ("x", "y", "z", "-x", "-y", "-z")
WORLD_AXES = ("x", "y", "z")
#: names no parameter or joint may take (frame name, end-effector prefix, functions)
RESERVED = ("world", "ee") + FUNCTIONS
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_MODEL_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_MAX_MODEL_NAME = 40
#: tolerance of the orthonormality check of a numeric rotation matrix
_ROT_TOL = 1e-9


def _suggest(name, options) -> str:
    # cutoff 0.5: short names (L3 vs L2) still get a suggestion
    close = difflib.get_close_matches(str(name), [str(o) for o in options], n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _fail(path: str, value, rule: str):
    raise SpecError(f"{path} = {value!r}: {rule}")


# ------------------------------------------------------------------------------------------
# expressions
# ------------------------------------------------------------------------------------------
_GRAMMAR = ("numbers, parameter names, + - * / **, unary -/+, parentheses and calls of "
            + " ".join(FUNCTIONS))


@functools.lru_cache(maxsize=4096)
def _parse_cached(text: str) -> ast.AST:
    return ast.parse(text, mode="eval").body


def _walk_names(node, text: str, allow_ee: bool, out: set):
    """Check the node against the grammar and collect the names it uses (``ee.x`` as one)."""
    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise SpecError(f"{v!r} is not a number")
        if not math.isfinite(v):
            raise SpecError(f"{v!r} is not finite")
        return
    if isinstance(node, ast.Name):
        out.add(node.id)
        return
    if isinstance(node, ast.Attribute):
        if (allow_ee and isinstance(node.value, ast.Name) and node.value.id == "ee"
                and node.attr in WORLD_AXES):
            out.add("ee." + node.attr)
            return
        where = "ee.x, ee.y, ee.z" if allow_ee else "no attributes"
        raise SpecError(f"attribute {ast.unparse(node)!r} is not allowed (allowed: {where})")
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        _walk_names(node.operand, text, allow_ee, out)
        return
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult,
                                                           ast.Div, ast.Pow)):
        _walk_names(node.left, text, allow_ee, out)
        _walk_names(node.right, text, allow_ee, out)
        return
    if isinstance(node, ast.Call):
        fname = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
        if fname not in FUNCTIONS:
            raise SpecError(f"unknown function {fname!r}{_suggest(fname, FUNCTIONS)}; "
                            f"allowed: {', '.join(FUNCTIONS)}")
        if len(node.args) != 1 or node.keywords:
            raise SpecError(f"{fname}() takes exactly one argument")
        _walk_names(node.args[0], text, allow_ee, out)
        return
    raise SpecError(f"{ast.unparse(node)!r} is not allowed; expressions use {_GRAMMAR}")


def parse_expression(text: str, *, allow_ee: bool = False) -> tuple[ast.AST, frozenset]:
    """Parse an expression string with :mod:`ast` (never ``eval``) and check its grammar.

    Parameters
    ----------
    text : str
        For example ``"L1/2"``, ``"-b"``, ``"0.5*L2 + 0.1"``, ``"sqrt(I1)"``.
    allow_ee : bool
        Allow ``ee.x``, ``ee.y``, ``ee.z`` (task-row expressions).

    Returns
    -------
    node : ast.AST
        The expression's root node (shared, do not mutate).
    names : frozenset of str
        Every name it uses (``"ee.x"`` for the end-effector components).

    Raises
    ------
    SpecError
        Syntax error or a construct outside the grammar (the message says what is allowed).
    """
    if not isinstance(text, str):
        raise SpecError(f"expected an expression string, got {text!r}")
    try:
        node = _parse_cached(text.strip())
    except SyntaxError as exc:
        raise SpecError(f"not an expression ({exc.msg}); expressions use {_GRAMMAR}") from None
    names: set = set()
    _walk_names(node, text, allow_ee, names)
    return node, frozenset(names)


def expression_names(value, *, allow_ee: bool = False) -> frozenset:
    """Names an expression (a number or an expression string) uses; empty for numbers."""
    if _is_number(value):
        return frozenset()
    return parse_expression(value, allow_ee=allow_ee)[1]


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_expr(v) -> bool:
    return _is_number(v) or isinstance(v, str)


def numeric_value(value) -> float | None:
    """The value of an expression without names (``"0.5*2"``, ``-1``), else None."""
    if _is_number(value):
        return float(value)
    node, names = parse_expression(value)
    if names:
        return None
    return float(_eval_numeric(node))


def _eval_numeric(node):
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp):
        v = _eval_numeric(node.operand)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp):
        a, b = _eval_numeric(node.left), _eval_numeric(node.right)
        op = type(node.op)
        return {ast.Add: lambda: a + b, ast.Sub: lambda: a - b, ast.Mult: lambda: a * b,
                ast.Div: lambda: a / b, ast.Pow: lambda: a ** b}[op]()
    if isinstance(node, ast.Call):
        f = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "sqrt": math.sqrt,
             "exp": math.exp, "abs": abs}[node.func.id]
        return f(_eval_numeric(node.args[0]))
    raise SpecError(f"cannot evaluate {ast.unparse(node)!r}")  # pragma: no cover


def rpy_to_matrix(rpy) -> tuple:
    """URDF rotation ``R = Rz(yaw) Ry(pitch) Rx(roll)`` as a nested tuple (3, 3) of floats."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), \
        math.sin(y)
    return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))


# ------------------------------------------------------------------------------------------
# the dataclasses (plain data; lists are stored as tuples, defaults filled in)
# ------------------------------------------------------------------------------------------
def _tup(x):
    """Lists (nested) to tuples so the frozen dataclasses are hashable; other values as is."""
    if isinstance(x, (list, tuple)):
        return tuple(_tup(v) for v in x)
    return x


def _set(obj, name, value):
    object.__setattr__(obj, name, value)


def _normalise(obj, *names):
    for n in names:
        _set(obj, n, _tup(getattr(obj, n)))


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
        if _is_number(self.default):
            _set(self, "default", float(self.default))
        if _is_number(self.minimum):
            _set(self, "minimum", float(self.minimum))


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

    def __post_init__(self):
        _normalise(self, "origin", "rpy", "rotation")
        if self.unit is None and self.type in JOINT_TYPES:
            _set(self, "unit", "rad" if self.type == "revolute" else "m")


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
        _normalise(self, "com", "inertia")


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
        if _is_expr(self.stiffness):
            _set(self, "stiffness", (self.stiffness,))
        _normalise(self, "stiffness")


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
        if _is_expr(self.stiffness):
            _set(self, "stiffness", (self.stiffness,))
        _normalise(self, "corners", "stiffness")


@dataclass(frozen=True)
class FlexibleSpec:
    """The fast (flexible) coordinates ``y`` (first in ``q`` and ``v``) and their springs."""

    coordinates: tuple = ()
    springs: tuple = ()
    suspension: SuspensionSpec | None = None

    def __post_init__(self):
        if isinstance(self.coordinates, str):
            _set(self, "coordinates", (self.coordinates,))
        _normalise(self, "coordinates", "springs")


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
        neg = (-self.half_track if _is_number(self.half_track)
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
        Path of the URDF file, relative to the TOML file's directory (``base_dir``).
    urdf_text : str or None
        The URDF XML itself (exclusive with ``urdf``).
    origin : tuple of 3 expressions
        Root link origin in the parent frame [m].
    rpy : tuple of 3 float
        Root link orientation (URDF convention) [rad].
    prefix : str
        Prepended to the URDF joint and link names.
    base_dir : str or None
        Directory ``urdf`` is resolved against (not part of the description's content).
    """

    parent: str
    urdf: str | None = None
    urdf_text: str | None = None
    origin: tuple = (0, 0, 0)
    rpy: tuple = (0, 0, 0)
    prefix: str = ""
    base_dir: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        _normalise(self, "origin", "rpy")
        if isinstance(self.urdf, os.PathLike):
            _set(self, "urdf", os.fspath(self.urdf))
        if isinstance(self.base_dir, os.PathLike):
            _set(self, "base_dir", os.fspath(self.base_dir))


@dataclass(frozen=True)
class EndEffectorSpec:
    """The contact point: a point fixed to a joint frame, and the world axes used."""

    joint: str
    point: tuple = (0, 0, 0)
    axes: tuple = ("x", "y", "z")

    def __post_init__(self):
        _normalise(self, "point", "axes")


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
        The row is an angle: its error is wrapped to (-pi, pi].
    force : tuple of float or None
        Row of the force map (world force -> task force), length = number of end-effector axes;
        None: unit row for ``expr = "ee.<axis>"``, zero otherwise.
    """

    name: str
    expr: str
    unit: str | None = None
    angle: bool = False
    force: tuple | None = None

    def __post_init__(self):
        _normalise(self, "force")
        if self.unit is None and isinstance(self.angle, bool):
            _set(self, "unit", "rad" if self.angle else "m")


@dataclass(frozen=True)
class ContactSurfaceSpec:
    """A named plane ``normal . p = offset`` (defaults for configs; not in the generated code)."""

    name: str
    normal: tuple
    offset: float = 0.0
    stiffness: float = 0.0
    damping: float = 0.0

    def __post_init__(self):
        _normalise(self, "normal")


# ------------------------------------------------------------------------------------------
# dict reading (keys checked with "did you mean")
# ------------------------------------------------------------------------------------------
def _fields(cls) -> list:
    return [f for f in dataclasses.fields(cls) if f.name != "base_dir"]


def _required(cls) -> list:
    return [f.name for f in _fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]


def _read_table(cls, d, path: str, nested=None, **extra):
    """Build ``cls`` from a dict: unknown keys and missing required keys raise SpecError."""
    if not isinstance(d, dict):
        _fail(path, d, f"expected a table (dict) with keys {', '.join(f.name for f in _fields(cls))}")
    names = [f.name for f in _fields(cls)]
    for k in d:
        if k not in names:
            raise SpecError(f"{path}.{k}: unknown key{_suggest(k, names)}; "
                            f"allowed: {', '.join(names)}")
    for k in _required(cls):
        if k not in d:
            raise SpecError(f"{path}.{k}: missing (required keys of {path}: "
                            f"{', '.join(_required(cls))})")
    kw = dict(d)
    for k, reader in (nested or {}).items():
        if k in kw and kw[k] is not None:
            kw[k] = reader(kw[k], f"{path}.{k}")
    return cls(**kw, **extra)


def _read_list(cls, v, path: str, **kw):
    if isinstance(v, dict) or not isinstance(v, (list, tuple)):
        _fail(path, v, "expected an array of tables ([[...]] in TOML, a list of dicts)")
    return tuple(_read_table(cls, x, f"{path}[{i}]", **kw) for i, x in enumerate(v))


def _flexible_from(d, path):
    return _read_table(FlexibleSpec, d, path, nested={
        "springs": lambda v, p: _read_list(SpringSpec, v, p),
        "suspension": lambda v, p: _read_table(SuspensionSpec, v, p)})


_TOP = {
    "parameters": lambda v, p, b: _read_list(Parameter, v, p),
    "joints": lambda v, p, b: _read_list(JointSpec, v, p),
    "bodies": lambda v, p, b: _read_list(BodySpec, v, p),
    "flexible": lambda v, p, b: _flexible_from(v, p),
    "base": lambda v, p, b: _read_table(DiffDriveBase, v, p),
    "arms": lambda v, p, b: _read_list(ArmSpec, v, p, base_dir=b),
    "end_effector": lambda v, p, b: _read_table(EndEffectorSpec, v, p),
    "task": lambda v, p, b: _read_list(TaskRowSpec, v, p),
    "contact_surfaces": lambda v, p, b: _read_list(ContactSurfaceSpec, v, p),
}


# ------------------------------------------------------------------------------------------
# the model
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class ModelSpec:
    """A complete model description (validated on construction).

    Coordinates ``q = [flexible.coordinates, every other joint in tree order]``; tree order is
    the base's joints, ``joints``, then the arms' joints.  Velocities ``v = q'`` (holonomic) or,
    with a ``base``, ``[flexible, wheels, the remaining non-base joints]``.  The actuated (slow)
    velocities are ``v[ny:]``.

    Parameters
    ----------
    name : str
        ``[a-z][a-z0-9_]*``, at most 40 characters (C symbol prefix ``smic_<name>_``).
    doc : str
        One-line description.
    parameters : tuple of Parameter
        The plant parameter vector ``p``, in order.
    gravity : tuple of 3 expressions
        World gravity [m/s^2]; default ``(0, 0, "-g")`` if a parameter ``g`` exists, else zero.
    joints, bodies : tuples of JointSpec, BodySpec
    flexible : FlexibleSpec
    base : DiffDriveBase or None
    arms : tuple of ArmSpec
    end_effector : EndEffectorSpec
    task : tuple of TaskRowSpec
    contact_surfaces : tuple of ContactSurfaceSpec
    emit_coriolis_matrix : bool
        Emit ``C(q, qd)`` (differentiates M: only for small models).

    Raises
    ------
    SpecError
        On construction, for any inconsistent or bad value (dotted field, value, rule).
    """

    name: str
    doc: str = ""
    parameters: tuple = ()
    gravity: tuple | None = None
    joints: tuple = ()
    bodies: tuple = ()
    flexible: FlexibleSpec | None = None
    base: DiffDriveBase | None = None
    arms: tuple = ()
    end_effector: EndEffectorSpec | None = None
    task: tuple = ()
    contact_surfaces: tuple = ()
    emit_coriolis_matrix: bool = True

    def __post_init__(self):
        _normalise(self, "parameters", "gravity", "joints", "bodies", "arms", "task",
                   "contact_surfaces")
        if self.gravity is None and isinstance(self.parameters, tuple):
            has_g = any(isinstance(p, Parameter) and p.name == "g" for p in self.parameters)
            _set(self, "gravity", (0, 0, "-g") if has_g else (0, 0, 0))
        _Validator(self).run()

    # --- derived structure -------------------------------------------------------------------
    @property
    def all_joints(self) -> tuple:
        """Every joint in tree order: base joints, ``joints``, then the arms' joints."""
        return self._all_joints

    @property
    def all_bodies(self) -> tuple:
        """Every body: base wheels, ``bodies``, then the arms' bodies."""
        return self._all_bodies

    @property
    def coordinates(self) -> tuple:
        """Coordinate names q (flexible first)."""
        flex = tuple(self.flexible.coordinates)
        return flex + tuple(j.name for j in self.all_joints if j.name not in flex)

    @property
    def velocities(self) -> tuple:
        """State velocity names v."""
        flex = tuple(self.flexible.coordinates)
        if self.base is None:
            return self.coordinates
        b = self.base
        pose = (b.x, b.y, b.heading)
        wheels = (b.left_wheel, b.right_wheel)
        rest = tuple(j.name for j in self.all_joints
                     if j.name not in flex and j.name not in pose and j.name not in wheels)
        return flex + wheels + rest

    @property
    def ny(self) -> int:
        return len(self.flexible.coordinates)

    @property
    def nslow(self) -> int:
        return len(self.velocities) - self.ny

    def flattened(self) -> "ModelSpec":
        """The same model with the URDF arms expanded into ``joints``/``bodies`` (numbers).

        Its :meth:`to_dict` is a content key that covers the URDF files' contents.
        """
        if not self.arms:
            return self
        return dataclasses.replace(self, joints=self.joints + self._arm_joints,
                                   bodies=self.bodies + self._arm_bodies, arms=())

    # --- dict ----------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d, *, base_dir=None) -> "ModelSpec":
        """Build and validate a spec from a nested dict (the TOML structure).

        Parameters
        ----------
        d : dict
            Keys as in ``docs/model-description.md``.
        base_dir : str or os.PathLike, optional
            Directory relative ``arms[].urdf`` paths are resolved against (default: cwd).
        """
        if not isinstance(d, dict):
            _fail("spec", d, "expected a table (dict)")
        names = [f.name for f in dataclasses.fields(cls)]
        for k in d:
            if k not in names:
                raise SpecError(f"{k}: unknown key{_suggest(k, names)}; allowed: "
                                f"{', '.join(names)}")
        if "name" not in d:
            raise SpecError("name: missing (the model name, [a-z][a-z0-9_]*)")
        kw = dict(d)
        bd = None if base_dir is None else os.fspath(base_dir)
        for k, reader in _TOP.items():
            if k in kw and kw[k] is not None:
                kw[k] = reader(kw[k], k, bd)
        return cls(**kw)

    def to_dict(self) -> dict:
        """JSON-safe nested dict in field order (None fields left out); ``from_dict`` inverts it."""
        return _to_plain(self)

    # --- TOML ----------------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, source, *, base_dir=None) -> "ModelSpec":
        """Read a spec from a TOML file path or TOML text.

        Parameters
        ----------
        source : str or os.PathLike
            A path (``Path``, or a string without newline and ``=``) or the TOML text.
        base_dir : str or os.PathLike, optional
            For relative URDF paths; default: the file's directory (text: cwd).
        """
        loads = _toml_loads()
        where = "TOML text"
        if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source
                                               and "=" not in source):
            path = Path(source)
            where = str(path)
            try:
                text = path.read_text(encoding="utf-8")
            except OSError as exc:
                raise SpecError(f"model description {str(path)!r}: cannot read "
                                f"({exc.strerror or exc})") from None
            if base_dir is None:
                base_dir = path.resolve().parent
        elif isinstance(source, str):
            text = source
        else:
            raise SpecError(f"from_toml: expected a path or TOML text, got {source!r}")
        try:
            data = loads(text)
        except ValueError as exc:  # tomllib.TOMLDecodeError is a ValueError
            raise SpecError(f"{where}: not valid TOML: {exc}") from None
        return cls.from_dict(data, base_dir=base_dir)

    def to_toml(self) -> str:
        """The spec as TOML text (``from_toml(spec.to_toml()) == spec``)."""
        return _dict_to_toml(self.to_dict())


def _toml_loads():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        try:
            import tomli as tomllib
        except ModuleNotFoundError:
            raise SpecError("reading TOML needs Python >= 3.11 (tomllib) or `pip install tomli`"
                            ) from None
    return tomllib.loads


def _to_plain(v):
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        out = {}
        for f in dataclasses.fields(v):
            if f.name == "base_dir":
                continue
            x = getattr(v, f.name)
            if x is None:
                continue
            out[f.name] = _to_plain(x)
        return out
    if isinstance(v, (list, tuple)):
        return [_to_plain(x) for x in v]
    return v


# ------------------------------------------------------------------------------------------
# TOML writing
# ------------------------------------------------------------------------------------------
def toml_string(v: str) -> str:
    """``v`` as a TOML basic string: quote, backslash and every control character escaped
    (also used by ``smic.config.to_toml``: one writer for both kinds of TOML file)."""
    out = []
    for ch in v:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(v)
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")  # pragma: no cover


def _is_table_list(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _emit_table(lines: list, header: str, d: dict, array: bool):
    lines.append("")
    lines.append(f"[[{header}]]" if array else f"[{header}]")
    subs = []
    for k, v in d.items():
        if isinstance(v, dict) or _is_table_list(v):
            subs.append((k, v))
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in subs:
        if isinstance(v, dict):
            _emit_table(lines, f"{header}.{k}", v, False)
        else:
            for x in v:
                _emit_table(lines, f"{header}.{k}", x, True)


def _dict_to_toml(d: dict) -> str:
    lines, subs = [], []
    for k, v in d.items():
        if isinstance(v, dict) or _is_table_list(v):
            subs.append((k, v))
        elif isinstance(v, list) and not v and k in _TOP:
            continue  # an empty array of tables is the default
        else:
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in subs:
        if isinstance(v, dict):
            _emit_table(lines, k, v, False)
        else:
            for x in v:
                _emit_table(lines, k, x, True)
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------
# validation
# ------------------------------------------------------------------------------------------
class _Validator:
    """All checks of a ModelSpec, with dotted field paths in the messages."""

    def __init__(self, spec: ModelSpec):
        self.s = spec
        self.params: list = []

    # -- small checks ---------------------------------------------------------------------------
    @staticmethod
    def _type(path, v, types, what):
        if isinstance(v, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
            _fail(path, v, f"expected {what}")
        if not isinstance(v, types):
            _fail(path, v, f"expected {what}")

    @staticmethod
    def _ident(path, v, what="a name"):
        if not isinstance(v, str) or not _IDENT.match(v) or keyword.iskeyword(v):
            _fail(path, v, f"expected {what}: an identifier [A-Za-z_][A-Za-z0-9_]* that is not a "
                           "Python keyword")
        if v in RESERVED:
            _fail(path, v, f"reserved name; not allowed: {', '.join(RESERVED)}")

    def _unique_name(self, path, name, seen, noun, table):
        """``<path>.name`` is an identifier not in ``seen`` (the names of ``table`` so far),
        which it then joins."""
        self._ident(f"{path}.name", name, f"a {noun}")
        if name in seen:
            _fail(f"{path}.name", name, f"duplicate {noun} (also {table}[{seen.index(name)}])")
        seen.append(name)

    @staticmethod
    def _number(path, v, *, minimum=None, strict=False):
        if not _is_number(v):
            _fail(path, v, "expected a number")
        if not math.isfinite(v):
            _fail(path, v, "expected a finite number")
        if minimum is not None and (v <= minimum if strict else v < minimum):
            _fail(path, v, f"must be {'>' if strict else '>='} {minimum}")

    def _expr(self, path, v, *, names=None, allow_ee=False, what="parameters"):
        """Check an expression (number or string); unknown names name the known ones."""
        if _is_number(v):
            self._number(path, v)
            return frozenset()
        if not isinstance(v, str):
            _fail(path, v, "expected a number or an expression string over the parameters")
        try:
            used = parse_expression(v, allow_ee=allow_ee)[1]
        except SpecError as exc:
            raise SpecError(f"{path} = {v!r}: {exc}") from None
        known = self.params if names is None else names
        for n in sorted(used):
            if n not in known:
                listed = ", ".join(known) if known else "(none)"
                raise SpecError(f"{path} = {v!r}: unknown name {n!r}{_suggest(n, known)}; "
                                f"known {what}: {listed}")
        return used

    def _vector(self, path, v, n, **kw):
        if not isinstance(v, tuple) or len(v) != n:
            _fail(path, v, f"expected {n} numbers or expressions")
        for i, x in enumerate(v):
            self._expr(f"{path}[{i}]", x, **kw)

    def _numbers(self, path, v, n):
        if not isinstance(v, tuple) or len(v) != n:
            _fail(path, v, f"expected {n} numbers")
        for i, x in enumerate(v):
            self._number(f"{path}[{i}]", x)

    def _name_ref(self, path, v, known, what):
        if not isinstance(v, str) or v not in known:
            listed = ", ".join(known) if known else "(none)"
            _fail(path, v, f"not {what}{_suggest(v, known)}; known: {listed}")

    def _inst(self, path, v, cls):
        if not isinstance(v, cls):
            _fail(path, v, f"expected a {cls.__name__}")

    # -- the walk -------------------------------------------------------------------------------
    def run(self):
        s = self.s
        self._top()
        self._parameters()
        self._type("gravity", s.gravity, tuple, "3 numbers or expressions")
        self._vector("gravity", s.gravity, 3)
        joints, jpaths = self._joints()
        bodies = self._bodies(joints)
        _set(s, "_all_joints", tuple(joints))
        _set(s, "_all_bodies", tuple(bodies))
        self._flexible(joints, jpaths)
        self._end_effector(joints)
        self._task()
        self._contact_surfaces()

    def _top(self):
        s = self.s
        if not isinstance(s.name, str) or not _MODEL_NAME.match(s.name) \
                or len(s.name) > _MAX_MODEL_NAME:
            _fail("name", s.name, f"expected [a-z][a-z0-9_]* with at most {_MAX_MODEL_NAME} "
                                  "characters (the C symbol prefix smic_<name>_)")
        self._type("doc", s.doc, str, "a string")
        self._type("emit_coriolis_matrix", s.emit_coriolis_matrix, bool, "true or false")
        for k in ("parameters", "joints", "bodies", "arms", "task", "contact_surfaces"):
            if not isinstance(getattr(s, k), tuple):
                _fail(k, getattr(s, k), "expected an array (list)")

    def _parameters(self):
        seen = []
        for i, p in enumerate(self.s.parameters):
            path = f"parameters[{i}]"
            self._inst(path, p, Parameter)
            self._unique_name(path, p.name, seen, "parameter", "parameters")
            self._number(f"{path}.default", p.default)
            self._type(f"{path}.unit", p.unit, str, "a unit string")
            self._type(f"{path}.doc", p.doc, str, "a string")
            self._type(f"{path}.strict", p.strict, bool, "true or false")
            if p.minimum is not None:
                self._number(f"{path}.minimum", p.minimum)
                if p.strict and not p.default > p.minimum:
                    _fail(f"{path}.default", p.default, f"must be > minimum = {p.minimum}")
                if not p.strict and not p.default >= p.minimum:
                    _fail(f"{path}.default", p.default, f"must be >= minimum = {p.minimum}")
        self.params = seen

    def _joint(self, path, j, previous, names):
        self._inst(path, j, JointSpec)
        self._ident(f"{path}.name", j.name, "a joint name")
        if j.name in names:
            _fail(f"{path}.name", j.name, f"duplicate joint (also {names[j.name]})")
        if j.name in self.params:
            _fail(f"{path}.name", j.name, "a parameter has this name; joint (coordinate) and "
                                          "parameter names must differ")
        if j.type not in JOINT_TYPES:
            _fail(f"{path}.type", j.type, f"allowed: {', '.join(JOINT_TYPES)}"
                                          f"{_suggest(j.type, JOINT_TYPES)}")
        if j.axis not in AXES:
            _fail(f"{path}.axis", j.axis, f"allowed: {', '.join(AXES)}")
        if not isinstance(j.parent, str):
            _fail(f"{path}.parent", j.parent, "expected a joint name or 'world'")
        if j.parent != "world" and j.parent not in previous:
            if j.parent == j.name:
                _fail(f"{path}.parent", j.parent, "a joint cannot be its own parent")
            if j.parent in self._later:
                _fail(f"{path}.parent", j.parent, "must come before this joint (parents first)")
            opts = ["world"] + list(previous)
            _fail(f"{path}.parent", j.parent,
                  f"not a previous joint{_suggest(j.parent, opts)}; allowed: {', '.join(opts)}")
        self._vector(f"{path}.origin", j.origin, 3)
        if j.rpy is not None and j.rotation is not None:
            _fail(f"{path}.rotation", j.rotation, "give rpy or rotation, not both")
        if j.rpy is not None:
            self._numbers(f"{path}.rpy", j.rpy, 3)
        if j.rotation is not None:
            R = j.rotation
            if not (isinstance(R, tuple) and len(R) == 3
                    and all(isinstance(r, tuple) and len(r) == 3 for r in R)):
                _fail(f"{path}.rotation", R, "expected a 3x3 nested list of numbers")
            for a in range(3):
                self._numbers(f"{path}.rotation[{a}]", R[a], 3)
            for a in range(3):
                for b in range(3):
                    dot = sum(R[k][a] * R[k][b] for k in range(3))
                    if abs(dot - (1.0 if a == b else 0.0)) > _ROT_TOL:
                        _fail(f"{path}.rotation", R, "not orthonormal (R^T R != I)")
            det = (R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1])
                   - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
                   + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0]))
            if det < 0:
                _fail(f"{path}.rotation", R, "a reflection (det = -1); expected a rotation")
        want = "rad" if j.type == "revolute" else "m"
        if j.unit != want:
            _fail(f"{path}.unit", j.unit, f"a {j.type} coordinate is in {want!r} (SI)")
        self._type(f"{path}.doc", j.doc, str, "a string")
        previous.append(j.name)
        names[j.name] = path

    def _joints(self):
        s = self.s
        previous, names = [], {}
        entries = []  # (path, JointSpec)
        if s.base is not None:
            self._base()
            for role, j in zip(DiffDriveBase.ROLES, s.base.joints()):
                entries.append((f"base.{role}", j))
        for i, j in enumerate(s.joints):
            entries.append((f"joints[{i}]", j))
        arm_joints, arm_bodies = self._arms()
        entries += arm_joints
        _set(s, "_arm_joints", tuple(j for _, j in arm_joints))
        _set(s, "_arm_body_entries", arm_bodies)
        _set(s, "_arm_bodies", tuple(b for _, b in arm_bodies))
        all_names = [getattr(j, "name", None) for _, j in entries]
        n_own = len(entries) - len(arm_joints)
        mount_frames = ["world"] + all_names[:n_own]
        for i, a in enumerate(s.arms):
            if a.parent not in mount_frames:
                _fail(f"arms[{i}].parent", a.parent,
                      f"not a joint of the base or of [[joints]]{_suggest(a.parent, mount_frames)}"
                      f"; allowed: {', '.join(str(m) for m in mount_frames)}")
        for k, (path, j) in enumerate(entries):
            self._later = set(all_names[k + 1:])
            self._joint(path, j, previous, names)
        return [j for _, j in entries], {j.name: p for p, j in entries}

    def _base(self):
        b = self.s.base
        self._inst("base", b, DiffDriveBase)
        if b.type != "differential_drive":
            _fail("base.type", b.type, "allowed: differential_drive")
        for role in DiffDriveBase.ROLES:
            self._ident(f"base.{role}", getattr(b, role), "a coordinate name")
            self._type(f"base.{role}_doc", getattr(b, role + "_doc"), str, "a string")
        self._expr("base.wheel_radius", b.wheel_radius)
        self._expr("base.half_track", b.half_track)
        if b.wheel_inertia is not None:
            self._expr("base.wheel_inertia", b.wheel_inertia)

    def _arms(self):
        s = self.s
        joints, bodies = [], []
        for i, a in enumerate(s.arms):
            path = f"arms[{i}]"
            self._inst(path, a, ArmSpec)
            if (a.urdf is None) == (a.urdf_text is None):
                _fail(path, a, "give exactly one of urdf (a file path) and urdf_text")
            if a.urdf is not None:
                self._type(f"{path}.urdf", a.urdf, str, "a file path")
            else:
                self._type(f"{path}.urdf_text", a.urdf_text, str, "the URDF XML text")
            self._type(f"{path}.parent", a.parent, str, "a joint name or 'world'")
            self._vector(f"{path}.origin", a.origin, 3)
            self._numbers(f"{path}.rpy", a.rpy, 3)
            self._type(f"{path}.prefix", a.prefix, str, "a string")
            if a.prefix and not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", a.prefix):
                _fail(f"{path}.prefix", a.prefix, "expected identifier characters")
            from .urdf import load_urdf  # noqa: PLC0415 - the URDF module imports this one

            source = a.urdf if a.urdf is not None else a.urdf_text
            try:
                jd, bd = load_urdf(source, parent=a.parent, origin=a.origin, rpy=a.rpy,
                                   prefix=a.prefix, base_dir=a.base_dir)
            except SpecError as exc:
                raise SpecError(f"{path}: {exc}") from None
            except (OSError, ValueError) as exc:
                raise SpecError(f"{path}: cannot import the URDF: {exc}") from None
            for k, d in enumerate(jd):
                joints.append((f"{path} (URDF joint {d.get('name')!r})",
                               _read_table(JointSpec, d, f"{path}.joints[{k}]")))
            for k, d in enumerate(bd):
                bodies.append((f"{path} (URDF link {d.get('name')!r})",
                               _read_table(BodySpec, d, f"{path}.bodies[{k}]")))
        return joints, bodies

    def _bodies(self, joints):
        s = self.s
        jn = [j.name for j in joints]
        entries = []
        if s.base is not None:
            entries += [(f"base.wheel_inertia ({b.joint})", b) for b in s.base.bodies()]
        entries += [(f"bodies[{i}]", b) for i, b in enumerate(s.bodies)]
        entries += list(self.s._arm_body_entries)
        names = {}
        for path, b in entries:
            self._inst(path, b, BodySpec)
            self._name_ref(f"{path}.joint", b.joint, jn, "a joint")
            self._expr(f"{path}.mass", b.mass)
            if _is_number(b.mass):
                self._number(f"{path}.mass", b.mass, minimum=0.0)
            self._vector(f"{path}.com", b.com, 3)
            self._inertia(f"{path}.inertia", b.inertia)
            self._type(f"{path}.name", b.name, str, "a string")
            if b.name:
                if b.name in names:
                    _fail(f"{path}.name", b.name, f"duplicate body name (also {names[b.name]})")
                names[b.name] = path
        return [b for _, b in entries]

    def _inertia(self, path, I):
        rule = ("expected 3 entries (diagonal), 6 entries [ixx, iyy, izz, ixy, ixz, iyz] or a "
                "3x3 nested list")
        if not isinstance(I, tuple):
            _fail(path, I, rule)
        if len(I) == 3 and all(isinstance(r, tuple) for r in I):
            if not all(len(r) == 3 for r in I):
                _fail(path, I, rule)
            for a in range(3):
                for b in range(3):
                    self._expr(f"{path}[{a}][{b}]", I[a][b])
            for a in range(3):
                for b in range(a + 1, 3):
                    x, y = I[a][b], I[b][a]
                    same = (float(x) == float(y)) if _is_number(x) and _is_number(y) else (
                        isinstance(x, str) and isinstance(y, str)
                        and x.replace(" ", "") == y.replace(" ", ""))
                    if not same:
                        _fail(path, I, f"not symmetric: [{a}][{b}] = {x!r} but [{b}][{a}] = "
                                       f"{y!r}")
            full = I
        elif len(I) in (3, 6) and not any(isinstance(r, tuple) for r in I):
            for a, x in enumerate(I):
                self._expr(f"{path}[{a}]", x)
            if len(I) == 3:
                full = ((I[0], 0, 0), (0, I[1], 0), (0, 0, I[2]))
            else:
                full = ((I[0], I[3], I[4]), (I[3], I[1], I[5]), (I[4], I[5], I[2]))
        else:
            _fail(path, I, rule)
        vals = [[numeric_value(x) for x in r] for r in full]
        if all(v is not None for r in vals for v in r):
            self._psd(path, I, vals)

    @staticmethod
    def _psd(path, I, A):
        # Sylvester's criterion on all principal minors (positive semi-definite)
        tol = 1e-12 * max(1.0, max(abs(v) for r in A for v in r))
        m1 = [A[k][k] for k in range(3)]
        m2 = [A[a][a] * A[b][b] - A[a][b] ** 2 for a, b in ((0, 1), (0, 2), (1, 2))]
        m3 = (A[0][0] * (A[1][1] * A[2][2] - A[1][2] ** 2)
              - A[0][1] * (A[0][1] * A[2][2] - A[1][2] * A[0][2])
              + A[0][2] * (A[0][1] * A[1][2] - A[1][1] * A[0][2]))
        if min(m1) < -tol or min(m2) < -tol * max(1.0, max(m1)) or m3 < -tol * max(1.0,
                                                                                  max(m1)) ** 2:
            _fail(path, I, "not positive semi-definite (an inertia about the COM is)")

    def _flexible(self, joints, jpaths):
        s = self.s
        f = s.flexible
        jn = [j.name for j in joints]
        jtype = {j.name: j.type for j in joints}
        if f is None:
            raise SpecError("flexible: missing; a flexible-base model needs at least one "
                            "flexible coordinate ([flexible] coordinates = [...])")
        self._inst("flexible", f, FlexibleSpec)
        if not isinstance(f.coordinates, tuple) or not f.coordinates:
            _fail("flexible.coordinates", f.coordinates, "expected a non-empty list of joint "
                                                         "names")
        base_coords = () if s.base is None else tuple(getattr(s.base, r)
                                                      for r in DiffDriveBase.ROLES)
        for i, c in enumerate(f.coordinates):
            path = f"flexible.coordinates[{i}]"
            self._name_ref(path, c, jn, "a joint")
            if c in base_coords:
                _fail(path, c, "a base pose/wheel coordinate cannot be flexible")
            if c in f.coordinates[:i]:
                _fail(path, c, "listed twice")
        flex = list(f.coordinates)
        covered = set()
        if not isinstance(f.springs, tuple):
            _fail("flexible.springs", f.springs, "expected an array of tables")
        for i, sp in enumerate(f.springs):
            path = f"flexible.springs[{i}]"
            self._inst(path, sp, SpringSpec)
            self._name_ref(f"{path}.coordinate", sp.coordinate, flex, "a flexible coordinate")
            if sp.coordinate in covered:
                _fail(f"{path}.coordinate", sp.coordinate, "has a spring already")
            covered.add(sp.coordinate)
            self._poly(f"{path}.stiffness", sp.stiffness)
            self._expr(f"{path}.damping", sp.damping)
            if sp.scale is not None:
                self._expr(f"{path}.scale", sp.scale)
        su = f.suspension
        if su is not None:
            self._inst("flexible.suspension", su, SuspensionSpec)
            roles = [("heave", "prismatic"), ("pitch", "revolute"), ("roll", "revolute")]
            used = []
            for role, kind in roles:
                c = getattr(su, role)
                if c is None:
                    if role == "heave":
                        _fail("flexible.suspension.heave", c, "required")
                    continue
                self._name_ref(f"flexible.suspension.{role}", c, flex, "a flexible coordinate")
                if c in used:
                    _fail(f"flexible.suspension.{role}", c, "used twice in the suspension")
                if jtype[c] != kind:
                    _fail(f"flexible.suspension.{role}", c, f"must be a {kind} joint "
                                                            f"({jpaths[c]} is {jtype[c]})")
                used.append(c)
                covered.add(c)
            if not isinstance(su.corners, tuple) or not su.corners:
                _fail("flexible.suspension.corners", su.corners, "expected a non-empty list of "
                                                                 "[x, y] corner positions")
            for i, cxy in enumerate(su.corners):
                self._vector(f"flexible.suspension.corners[{i}]", cxy, 2)
            self._poly("flexible.suspension.stiffness", su.stiffness)
            self._expr("flexible.suspension.damping", su.damping)
            if su.scale is not None:
                self._expr("flexible.suspension.scale", su.scale)
        for i, c in enumerate(flex):
            if c not in covered:
                _fail(f"flexible.coordinates[{i}]", c, "has no spring (its stiffness would be "
                                                       "zero): add a [[flexible.springs]] entry "
                                                       "or make it the suspension's "
                                                       "heave/pitch/roll")

    def _poly(self, path, k):
        if not isinstance(k, tuple) or not k:
            _fail(path, k, "expected a non-empty list of polynomial coefficients [k1, k2, ...]")
        for i, x in enumerate(k):
            self._expr(f"{path}[{i}]", x)

    def _end_effector(self, joints):
        e = self.s.end_effector
        if e is None:
            raise SpecError("end_effector: missing ([end_effector] joint = ..., point = [...])")
        self._inst("end_effector", e, EndEffectorSpec)
        self._name_ref("end_effector.joint", e.joint, [j.name for j in joints], "a joint")
        self._vector("end_effector.point", e.point, 3)
        ax = e.axes
        if not isinstance(ax, tuple) or not ax:
            _fail("end_effector.axes", ax, "expected a non-empty subset of x, y, z")
        for i, a in enumerate(ax):
            if a not in WORLD_AXES:
                _fail(f"end_effector.axes[{i}]", a, "allowed: x, y, z")
            if a in ax[:i]:
                _fail(f"end_effector.axes[{i}]", a, "listed twice")

    def _task(self):
        s = self.s
        rows = s.task
        if not rows:
            raise SpecError("task: missing; at least one [[task]] row is required")
        ns = s.nslow
        if len(rows) > ns:
            _fail("task", tuple(getattr(r, "name", r) for r in rows),
                  f"{len(rows)} rows but only {ns} slow (actuated) velocities "
                  f"({', '.join(s.velocities[s.ny:])}); m <= {ns}")
        coords = list(s.coordinates)
        names = self.params + coords + [f"ee.{a}" for a in WORLD_AXES]
        seen = []
        de = len(s.end_effector.axes)
        for i, r in enumerate(rows):
            path = f"task[{i}]"
            self._inst(path, r, TaskRowSpec)
            self._unique_name(path, r.name, seen, "task row name", "task")
            if not isinstance(r.expr, str):
                _fail(f"{path}.expr", r.expr, "expected an expression string over coordinates, "
                                              "parameters and ee.x, ee.y, ee.z")
            used = self._expr(f"{path}.expr", r.expr, names=names, allow_ee=True,
                              what="names (parameters, coordinates, ee.x|y|z)")
            if not any(n in coords or n.startswith("ee.") for n in used):
                _fail(f"{path}.expr", r.expr, "does not depend on the coordinates (use a "
                                              "coordinate name or ee.x, ee.y, ee.z)")
            self._type(f"{path}.unit", r.unit, str, "a unit string")
            self._type(f"{path}.angle", r.angle, bool, "true or false")
            if r.force is not None:
                self._numbers(f"{path}.force", r.force, de)

    def _contact_surfaces(self):
        de = len(self.s.end_effector.axes)
        seen = []
        for i, c in enumerate(self.s.contact_surfaces):
            path = f"contact_surfaces[{i}]"
            self._inst(path, c, ContactSurfaceSpec)
            self._unique_name(path, c.name, seen, "surface name", "contact_surfaces")
            self._numbers(f"{path}.normal", c.normal, de)
            if not any(c.normal):
                _fail(f"{path}.normal", c.normal, "must not be zero")
            self._number(f"{path}.offset", c.offset)
            self._number(f"{path}.stiffness", c.stiffness, minimum=0.0)
            self._number(f"{path}.damping", c.damping, minimum=0.0)
