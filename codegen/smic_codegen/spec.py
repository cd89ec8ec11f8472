"""The plain-data model description format: :class:`ModelSpec`, the whole description.

A flexible-base mobile manipulator is described by numbers and *expression strings* over its
parameter names only (no CasADi objects), so the same description exists as a Python object
(:class:`ModelSpec`), a JSON-safe nested dict (:meth:`ModelSpec.to_dict`,
:meth:`ModelSpec.from_dict`) and a TOML file (:meth:`ModelSpec.to_toml`,
:meth:`ModelSpec.from_toml`); the round trips are exact.  The reference of the format is
``docs/model-description.md``.

Every bad value raises :class:`SpecError` (a ``ValueError``) naming the dotted field
(``joints[2].axis``), the value and what is allowed.  Construction validates: a ``ModelSpec``
that exists is consistent (names, parents first, coordinates, expressions, task size).

The pieces live in their own modules, imported in this order (each only from the ones
before): :mod:`~smic_codegen.errors` (``SpecError``), :mod:`~smic_codegen.expressions` (the
grammar), :mod:`~smic_codegen.spec_parts` (the dataclasses of the tables),
:mod:`~smic_codegen.urdf` (URDF arms as plain dicts), :mod:`~smic_codegen.spec_io` (dict and
TOML reading and writing, URDF expansion), :mod:`~smic_codegen.validate` (the rules), then this
one; the names other code uses are re-exported here.  None of them imports CasADi (the Python
package reads descriptions without it); the interpreter that turns a spec into CasADi
expressions is :mod:`smic_codegen.spec_model`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .errors import SpecError
from .expressions import FUNCTIONS, expression_names, numeric_value, parse_expression
from .spec_io import dict_to_toml, model_fields_from_dict, read_toml, to_plain, toml_string
from .spec_parts import (ArmSpec, BodySpec, ContactSurfaceSpec, DiffDriveBase, EndEffectorSpec,
                         FlexibleSpec, JointSpec, Parameter, SpringSpec, SuspensionSpec,
                         TaskRowSpec, normalise, rpy_to_matrix, set_field)
from .validate import validate_spec

__all__ = [
    "SpecError", "Parameter", "JointSpec", "BodySpec", "SpringSpec", "SuspensionSpec",
    "FlexibleSpec", "DiffDriveBase", "ArmSpec", "EndEffectorSpec", "TaskRowSpec",
    "ContactSurfaceSpec", "ModelSpec", "FUNCTIONS", "parse_expression", "expression_names",
    "numeric_value", "rpy_to_matrix", "toml_string",
]


#: ``emit_coriolis_matrix = None`` emits ``C(q, qd)`` up to this many coordinates: its cost
#: grows as nq^3 symbolic derivatives of M (measured: it doubles the cold compile of a
#: 9-12-coordinate arm, bench/user_models.py), and nothing in a run uses it
CORIOLIS_AUTO_MAX_COORDINATES = 6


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
    emit_coriolis_matrix : bool or None
        Emit ``C(q, qd)`` (differentiates M: only for small models).  None (the default): emit
        it for at most :data:`CORIOLIS_AUTO_MAX_COORDINATES` coordinates
        (:attr:`emits_coriolis_matrix`).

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
    emit_coriolis_matrix: bool | None = None

    def __post_init__(self):
        normalise(self, "parameters", "gravity", "joints", "bodies", "arms", "task",
                   "contact_surfaces")
        if self.gravity is None and isinstance(self.parameters, tuple):
            has_g = any(isinstance(p, Parameter) and p.name == "g" for p in self.parameters)
            set_field(self, "gravity", (0, 0, "-g") if has_g else (0, 0, 0))
        validate_spec(self)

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
    def all_parameters(self) -> tuple:
        """Every parameter: ``parameters``, then those the arms make (``arms[].parameters``)."""
        return self.parameters + self._arm_parameters

    @property
    def emits_coriolis_matrix(self) -> bool:
        """Whether ``C(q, qd)`` is generated (``emit_coriolis_matrix``, or by size if None)."""
        if self.emit_coriolis_matrix is None:
            return len(self.coordinates) <= CORIOLIS_AUTO_MAX_COORDINATES
        return self.emit_coriolis_matrix

    @property
    def end_effector_frame(self) -> tuple:
        """``(joint, point, rotation)``: the end effector resolved to a joint frame, the contact
        point in it (3 expressions) and the end-effector frame's orientation in it (3x3 tuple,
        None for the joint frame's own)."""
        return self._ee_frame

    @property
    def coordinates(self) -> tuple:
        """Coordinate names q (flexible first); a mimic follower is none."""
        flex = tuple(self.flexible.coordinates)
        return flex + tuple(j.name for j in self.all_joints
                            if j.name not in flex and j.mimic is None)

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
                     if j.name not in flex and j.name not in pose and j.name not in wheels
                     and j.mimic is None)
        return flex + wheels + rest

    @property
    def ny(self) -> int:
        return len(self.flexible.coordinates)

    @property
    def nslow(self) -> int:
        return len(self.velocities) - self.ny

    def flattened(self) -> "ModelSpec":
        """The same model with the URDF arms expanded into ``parameters``/``joints``/``bodies``
        and the end effector given by joint frame (``point``, ``rotation``), not by link.

        Its :meth:`to_dict` is a content key that covers the URDF files' contents.
        """
        if not self.arms and self.end_effector.link is None:
            return self
        joint, point, rotation = self._ee_frame
        ee = dataclasses.replace(self.end_effector, joint=joint, link=None, point=point,
                                 rotation=rotation)
        return dataclasses.replace(self, parameters=self.all_parameters,
                                   joints=self.joints + self._arm_joints,
                                   bodies=self.bodies + self._arm_bodies, arms=(),
                                   end_effector=ee)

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
        names = [f.name for f in dataclasses.fields(cls)]
        return cls(**model_fields_from_dict(d, names, base_dir=base_dir))

    def to_dict(self) -> dict:
        """JSON-safe nested dict in field order (None fields left out); ``from_dict`` inverts it."""
        return to_plain(self)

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
        data, base_dir = read_toml(source, base_dir)
        return cls.from_dict(data, base_dir=base_dir)

    def to_toml(self) -> str:
        """The spec as TOML text (``from_toml(spec.to_toml()) == spec``)."""
        return dict_to_toml(self.to_dict())
