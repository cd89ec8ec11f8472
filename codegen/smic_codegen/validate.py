"""Validation of a model description: every rule, with the dotted field in the message.

:func:`validate_spec` checks a :class:`~smic_codegen.spec.ModelSpec` on construction: names
(identifiers, unique, not reserved, parents first), numbers, expressions over the known names,
inertias, springs, the end effector, the task and the contact surfaces, and expands the URDF
arms (:func:`smic_codegen.spec_io.read_arm`).  A bad value raises
:class:`~smic_codegen.errors.SpecError` naming the field (``joints[2].axis``), the value and what
is allowed.  No CasADi.
"""

from __future__ import annotations

import dataclasses
import keyword
import math
import re

from .errors import SpecError, fail, suggest
from .expressions import (EE_NAMES, FUNCTIONS, WORLD_AXES, is_number, numeric_value,
                          parse_expression)
from .spec_io import read_arm
from .spec_parts import (AXES, JOINT_TYPES, ArmSpec, BodySpec, ContactSurfaceSpec, DiffDriveBase,
                         EndEffectorSpec, FlexibleSpec, JointLimits, JointSpec, MimicSpec,
                         Parameter, SpringSpec, SuspensionSpec, Table, TaskRowSpec, set_field)
from .urdf import LIMIT_KEYS

__all__ = ["validate_spec", "RESERVED"]

#: names no parameter or joint may take (frame name, end-effector prefix, functions)
RESERVED = ("world", "ee") + FUNCTIONS
#: an identifier, checked with fullmatch (the "$" of re.match accepts a trailing newline)
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_MODEL_NAME = re.compile(r"[a-z][a-z0-9_]*")
_MAX_MODEL_NAME = 40
#: tolerance of the orthonormality check of a numeric rotation matrix
_ROT_TOL = 1e-9


def validate_spec(spec) -> None:
    """Check every rule of ``spec`` (a ``ModelSpec``) and derive its joint/body structure.

    Raises
    ------
    SpecError
        For the first bad value: dotted field, value and the rule.
    """
    _Validator(spec).run()


def _affine_point(origin, R, point) -> tuple:
    """``origin + R point`` (3 numbers or expression strings; ``R`` numeric 3x3)."""
    out = []
    for a in range(3):
        terms = [] if is_number(origin[a]) and float(origin[a]) == 0.0 else [origin[a]]
        const = 0.0
        for k in range(3):
            c, x = float(R[a][k]), point[k]
            if c == 0.0 or (is_number(x) and float(x) == 0.0):
                continue
            if is_number(x):
                const += c * float(x)
            else:
                terms.append(f"{c!r}*({x})")
        if all(is_number(t) for t in terms):
            out.append(float(sum(float(t) for t in terms)) + const)
        else:
            text = " + ".join(f"({t})" if isinstance(t, str) else repr(float(t)) for t in terms)
            out.append(text if const == 0.0 else f"{text} + {const!r}")
    return tuple(out)


class _Validator:
    """All checks of a ModelSpec, with dotted field paths in the messages.

    The walk also derives the structure the checks need and the spec exposes (every joint and
    body in tree order, the URDF arms expanded), stored on the spec as private fields.
    """

    def __init__(self, spec):
        self.s = spec
        self.params: list = []

    # -- small checks ---------------------------------------------------------------------------
    @staticmethod
    def _type(path, v, types, what):
        if isinstance(v, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
            fail(path, v, f"expected {what}")
        if not isinstance(v, types):
            fail(path, v, f"expected {what}")

    @staticmethod
    def _ident(path, v, what="a name"):
        if not isinstance(v, str) or not _IDENT.fullmatch(v) or keyword.iskeyword(v):
            fail(path, v, f"expected {what}: an identifier [A-Za-z_][A-Za-z0-9_]* that is not a "
                           "Python keyword")
        if v in RESERVED:
            fail(path, v, f"reserved name; not allowed: {', '.join(RESERVED)}")

    def _unique_name(self, path, name, seen, noun, table):
        """``<path>.name`` is an identifier not in ``seen`` (the names of ``table`` so far),
        which it then joins."""
        self._ident(f"{path}.name", name, f"a {noun}")
        if name in seen:
            fail(f"{path}.name", name, f"duplicate {noun} (also {table}[{seen.index(name)}])")
        seen.append(name)

    @staticmethod
    def _number(path, v, *, minimum=None, strict=False):
        if not is_number(v):
            fail(path, v, "expected a number")
        if not math.isfinite(v):
            fail(path, v, "expected a finite number")
        if minimum is not None and (v <= minimum if strict else v < minimum):
            fail(path, v, f"must be {'>' if strict else '>='} {minimum}")

    def _expr(self, path, v, *, names=None, allow_ee=False, what="parameters"):
        """Check an expression (number or string); unknown names name the known ones."""
        if is_number(v):
            self._number(path, v)
            return frozenset()
        if not isinstance(v, str):
            fail(path, v, "expected a number or an expression string over the parameters")
        try:
            used = parse_expression(v, allow_ee=allow_ee)[1]
        except SpecError as exc:
            raise SpecError(f"{path} = {v!r}: {exc}") from None
        known = self.params if names is None else names
        for n in sorted(used):
            if n not in known:
                listed = ", ".join(known) if known else "(none)"
                raise SpecError(f"{path} = {v!r}: unknown name {n!r}{suggest(n, known)}; "
                                f"known {what}: {listed}")
        return used

    def _vector(self, path, v, n, **kw):
        if not isinstance(v, tuple) or len(v) != n:
            fail(path, v, f"expected {n} numbers or expressions")
        for i, x in enumerate(v):
            self._expr(f"{path}[{i}]", x, **kw)

    def _numbers(self, path, v, n):
        if not isinstance(v, tuple) or len(v) != n:
            fail(path, v, f"expected {n} numbers")
        for i, x in enumerate(v):
            self._number(f"{path}[{i}]", x)

    def _name_ref(self, path, v, known, what):
        if not isinstance(v, str) or v not in known:
            listed = ", ".join(known) if known else "(none)"
            fail(path, v, f"not {what}{suggest(v, known)}; known: {listed}")

    def _inst(self, path, v, cls):
        if not isinstance(v, cls):
            fail(path, v, f"expected a {cls.__name__}")

    # -- the walk -------------------------------------------------------------------------------
    def run(self):
        s = self.s
        self._top()
        self._parameters()
        self._type("gravity", s.gravity, tuple, "3 numbers or expressions")
        self._vector("gravity", s.gravity, 3)
        joints, jpaths = self._joints()
        bodies = self._bodies(joints)
        set_field(s, "_all_joints", tuple(joints))
        set_field(s, "_all_bodies", tuple(bodies))
        self._flexible(joints, jpaths)
        self._end_effector(joints)
        self._task()
        self._contact_surfaces()

    def _top(self):
        s = self.s
        if not isinstance(s.name, str) or not _MODEL_NAME.fullmatch(s.name) \
                or len(s.name) > _MAX_MODEL_NAME:
            fail("name", s.name, f"expected [a-z][a-z0-9_]* with at most {_MAX_MODEL_NAME} "
                                  "characters (the C symbol prefix smic_<name>_)")
        self._type("doc", s.doc, str, "a string")
        if s.emit_coriolis_matrix is not None:
            self._type("emit_coriolis_matrix", s.emit_coriolis_matrix, bool,
                       "true or false (or left out: by model size)")
        for k in ("parameters", "joints", "bodies", "arms", "task", "contact_surfaces"):
            if not isinstance(getattr(s, k), tuple):
                fail(k, getattr(s, k), "expected an array (list)")

    def _parameters(self):
        seen = []
        for i, p in enumerate(self.s.parameters):
            self._parameter(f"parameters[{i}]", p, seen)
        self.params = seen

    def _parameter(self, path, p, seen):
        self._inst(path, p, Parameter)
        self._unique_name(path, p.name, seen, "parameter", "parameters")
        self._number(f"{path}.default", p.default)
        self._type(f"{path}.unit", p.unit, str, "a unit string")
        self._type(f"{path}.doc", p.doc, str, "a string")
        self._type(f"{path}.strict", p.strict, bool, "true or false")
        if p.minimum is not None:
            self._number(f"{path}.minimum", p.minimum)
            if p.strict and not p.default > p.minimum:
                fail(f"{path}.default", p.default, f"must be > minimum = {p.minimum}")
            if not p.strict and not p.default >= p.minimum:
                fail(f"{path}.default", p.default, f"must be >= minimum = {p.minimum}")

    def _rotation(self, path, R):
        """A numeric 3x3 rotation matrix (orthonormal, det = +1)."""
        if not (isinstance(R, tuple) and len(R) == 3
                and all(isinstance(r, tuple) and len(r) == 3 for r in R)):
            fail(path, R, "expected a 3x3 nested list of numbers")
        for a in range(3):
            self._numbers(f"{path}[{a}]", R[a], 3)
        for a in range(3):
            for b in range(3):
                dot = sum(R[k][a] * R[k][b] for k in range(3))
                if abs(dot - (1.0 if a == b else 0.0)) > _ROT_TOL:
                    fail(path, R, "not orthonormal (R^T R != I)")
        det = (R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1])
               - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
               + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0]))
        if det < 0:
            fail(path, R, "a reflection (det = -1); expected a rotation")

    def _joint(self, path, j, previous, names):
        self._inst(path, j, JointSpec)
        self._ident(f"{path}.name", j.name, "a joint name")
        if j.name in names:
            fail(f"{path}.name", j.name, f"duplicate joint (also {names[j.name]})")
        if j.name in self.params:
            fail(f"{path}.name", j.name, "a parameter has this name; joint (coordinate) and "
                                          "parameter names must differ")
        if j.type not in JOINT_TYPES:
            fail(f"{path}.type", j.type, f"allowed: {', '.join(JOINT_TYPES)}"
                                          f"{suggest(j.type, JOINT_TYPES)}")
        if j.axis not in AXES:
            fail(f"{path}.axis", j.axis, f"allowed: {', '.join(AXES)}")
        if not isinstance(j.parent, str):
            fail(f"{path}.parent", j.parent, "expected a joint name or 'world'")
        if j.parent != "world" and j.parent not in previous:
            if j.parent == j.name:
                fail(f"{path}.parent", j.parent, "a joint cannot be its own parent")
            if j.parent in self._later:
                fail(f"{path}.parent", j.parent, "must come before this joint (parents first)")
            opts = ["world"] + list(previous)
            fail(f"{path}.parent", j.parent,
                  f"not a previous joint{suggest(j.parent, opts)}; allowed: {', '.join(opts)}")
        self._vector(f"{path}.origin", j.origin, 3)
        if j.rpy is not None and j.rotation is not None:
            fail(f"{path}.rotation", j.rotation, "give rpy or rotation, not both")
        if j.rpy is not None:
            self._numbers(f"{path}.rpy", j.rpy, 3)
        if j.rotation is not None:
            self._rotation(f"{path}.rotation", j.rotation)
        want = "rad" if j.type == "revolute" else "m"
        if j.unit != want:
            fail(f"{path}.unit", j.unit, f"a {j.type} coordinate is in {want!r} (SI)")
        self._type(f"{path}.doc", j.doc, str, "a string")
        if j.mimic is not None:
            m = j.mimic
            self._inst(f"{path}.mimic", m, MimicSpec)
            self._type(f"{path}.mimic.joint", m.joint, str, "a joint name")
            self._number(f"{path}.mimic.multiplier", m.multiplier)
            if m.multiplier == 0:
                fail(f"{path}.mimic.multiplier", m.multiplier, "must not be 0 (a joint that "
                                                               "does not move is a fixed one)")
            self._number(f"{path}.mimic.offset", m.offset)
        if j.limits is not None:
            lim = j.limits
            self._inst(f"{path}.limits", lim, JointLimits)
            for k in LIMIT_KEYS:
                if getattr(lim, k) is not None:
                    self._number(f"{path}.limits.{k}", getattr(lim, k),
                                 minimum=0.0 if k in ("velocity", "effort") else None)
            if lim.lower is not None and lim.upper is not None and lim.lower > lim.upper:
                fail(f"{path}.limits", lim, "lower > upper")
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
        set_field(s, "_arm_joints", tuple(j for _, j in arm_joints))
        self._arm_body_entries = arm_bodies  # (path, BodySpec), checked with the other bodies
        set_field(s, "_arm_bodies", tuple(b for _, b in arm_bodies))
        all_names = [getattr(j, "name", None) for _, j in entries]
        n_own = len(entries) - len(arm_joints)
        mount_frames = ["world"] + all_names[:n_own]
        for i, a in enumerate(s.arms):
            if a.parent not in mount_frames:
                fail(f"arms[{i}].parent", a.parent,
                      f"not a joint of the base or of [[joints]]{suggest(a.parent, mount_frames)}"
                      f"; allowed: {', '.join(str(m) for m in mount_frames)}")
        for k, (path, j) in enumerate(entries):
            self._later = {n for n in all_names[k + 1:] if isinstance(n, str)}  # bad: later
            self._joint(path, j, previous, names)
        self._mimics(entries, names)
        return [j for _, j in entries], {j.name: p for p, j in entries}

    def _mimics(self, entries, names):
        """A follower's leader is a joint of the model that is a coordinate."""
        s = self.s
        followers = {j.name for _, j in entries if j.mimic is not None}
        base = () if s.base is None else tuple(getattr(s.base, r) for r in DiffDriveBase.ROLES)
        flex = tuple(s.flexible.coordinates) if isinstance(s.flexible, FlexibleSpec) and \
            isinstance(s.flexible.coordinates, tuple) else ()
        for path, j in entries:
            if j.mimic is None:
                continue
            lead = j.mimic.joint
            coords = [n for n in names if n not in followers and n != j.name]
            self._name_ref(f"{path}.mimic.joint", lead, coords, "a joint that is a coordinate")
            if lead in flex or lead in base:
                fail(f"{path}.mimic.joint", lead, "a follower of a flexible or base coordinate "
                                                  "is not supported; follow an arm joint")

    def _base(self):
        b = self.s.base
        self._inst("base", b, DiffDriveBase)
        if b.type != "differential_drive":
            fail("base.type", b.type, "allowed: differential_drive")
        for role in DiffDriveBase.ROLES:
            self._ident(f"base.{role}", getattr(b, role), "a coordinate name")
            self._type(f"base.{role}_doc", getattr(b, role + "_doc"), str, "a string")
        self._expr("base.wheel_radius", b.wheel_radius)
        self._expr("base.half_track", b.half_track)
        if b.wheel_inertia is not None:
            self._expr("base.wheel_inertia", b.wheel_inertia)

    def _arms(self):
        s = self.s
        joints, bodies, frames = [], [], {}
        arm_params = []
        for i, a in enumerate(s.arms):
            path = f"arms[{i}]"
            self._inst(path, a, ArmSpec)
            if (a.urdf is None) == (a.urdf_text is None):
                fail(path, a, "give exactly one of urdf (a file path) and urdf_text")
            if a.urdf is not None:
                self._type(f"{path}.urdf", a.urdf, str, "a file path")
            else:
                self._type(f"{path}.urdf_text", a.urdf_text, str, "the URDF XML text")
            if a.package is not None:
                self._type(f"{path}.package", a.package, str, "an installed distribution name")
                if a.urdf is None:
                    fail(f"{path}.package", a.package, "give urdf (a file path of the package) "
                                                       "with it")
            self._type(f"{path}.parent", a.parent, str, "a joint name or 'world'")
            self._vector(f"{path}.origin", a.origin, 3)
            self._numbers(f"{path}.rpy", a.rpy, 3)
            self._type(f"{path}.prefix", a.prefix, str, "a string")
            if a.balance_inertia is not None:
                self._type(f"{path}.balance_inertia", a.balance_inertia, bool, "true or false")
            if a.prefix and not _IDENT.fullmatch(a.prefix):
                fail(f"{path}.prefix", a.prefix, "expected identifier characters")
            if not isinstance(a.lock, Table):
                fail(f"{path}.lock", a.lock, "expected a list of URDF joint names (locked at 0) "
                                             "or a table {<joint> = <value>}")
            if a.chain is not None and not (isinstance(a.chain, tuple) and len(a.chain) == 2
                                            and all(isinstance(x, str) for x in a.chain)):
                fail(f"{path}.chain", a.chain, 'expected ["<base link>", "<tip link>"]')
            if not isinstance(a.hold, Table) or not all(
                    is_number(v) and math.isfinite(float(v)) for _, v in a.hold):
                fail(f"{path}.hold", a.hold, "expected a table {<joint> = <value>} of finite "
                                             "numbers [m or rad]")
            if a.hold and a.chain is None:
                fail(f"{path}.hold", a.hold.as_dict(), "hold goes with chain (the joints off "
                                                       "the chain); without it use lock")
            if not isinstance(a.parameters, Table):
                fail(f"{path}.parameters", a.parameters, 'expected a table {"<link>" = ["mass", '
                                                         '"com", "inertia"]}')
            arm_joints, arm_bodies, params, arm_frames = read_arm(a, path)
            joints += arm_joints
            bodies += arm_bodies
            for ppath, prm in params:
                self._parameter(ppath, prm, self.params)
                arm_params.append(prm)
            for link, fr in arm_frames.items():
                if link in frames:
                    fail(f"{path}.prefix", a.prefix, f"link {link!r} is also a link of an earlier "
                                                     "arm; give the arms different prefixes")
                frames[link] = fr
        set_field(s, "_arm_parameters", tuple(arm_params))
        self._frames = frames
        return joints, bodies

    def _bodies(self, joints):
        s = self.s
        jn = [j.name for j in joints]
        entries = []
        if s.base is not None:
            entries += [(f"base.wheel_inertia ({b.joint})", b) for b in s.base.bodies()]
        entries += [(f"bodies[{i}]", b) for i, b in enumerate(s.bodies)]
        entries += list(self._arm_body_entries)
        names = {}
        for path, b in entries:
            self._inst(path, b, BodySpec)
            self._name_ref(f"{path}.joint", b.joint, jn, "a joint")
            self._expr(f"{path}.mass", b.mass)
            if is_number(b.mass):
                self._number(f"{path}.mass", b.mass, minimum=0.0)
            self._vector(f"{path}.com", b.com, 3)
            self._inertia(f"{path}.inertia", b.inertia)
            self._type(f"{path}.name", b.name, str, "a string")
            if b.name:
                if b.name in names:
                    fail(f"{path}.name", b.name, f"duplicate body name (also {names[b.name]})")
                names[b.name] = path
        return [b for _, b in entries]

    def _inertia(self, path, I):
        rule = ("expected 3 entries (diagonal), 6 entries [ixx, iyy, izz, ixy, ixz, iyz] or a "
                "3x3 nested list")
        if not isinstance(I, tuple):
            fail(path, I, rule)
        if len(I) == 3 and all(isinstance(r, tuple) for r in I):
            if not all(len(r) == 3 for r in I):
                fail(path, I, rule)
            for a in range(3):
                for b in range(3):
                    self._expr(f"{path}[{a}][{b}]", I[a][b])
            for a in range(3):
                for b in range(a + 1, 3):
                    x, y = I[a][b], I[b][a]
                    same = (float(x) == float(y)) if is_number(x) and is_number(y) else (
                        isinstance(x, str) and isinstance(y, str)
                        and x.replace(" ", "") == y.replace(" ", ""))
                    if not same:
                        fail(path, I, f"not symmetric: [{a}][{b}] = {x!r} but [{b}][{a}] = "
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
            fail(path, I, rule)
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
            fail(path, I, "not positive semi-definite (an inertia about the COM is)")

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
            fail("flexible.coordinates", f.coordinates, "expected a non-empty list of joint "
                                                         "names")
        base_coords = () if s.base is None else tuple(getattr(s.base, r)
                                                      for r in DiffDriveBase.ROLES)
        for i, c in enumerate(f.coordinates):
            path = f"flexible.coordinates[{i}]"
            self._name_ref(path, c, jn, "a joint")
            if c in base_coords:
                fail(path, c, "a base pose/wheel coordinate cannot be flexible")
            if any(j.name == c and j.mimic is not None for j in joints):
                fail(path, c, "a mimic joint follows another coordinate; it cannot be flexible")
            if c in f.coordinates[:i]:
                fail(path, c, "listed twice")
        flex = list(f.coordinates)
        covered = set()
        if not isinstance(f.springs, tuple):
            fail("flexible.springs", f.springs, "expected an array of tables")
        for i, sp in enumerate(f.springs):
            path = f"flexible.springs[{i}]"
            self._inst(path, sp, SpringSpec)
            self._name_ref(f"{path}.coordinate", sp.coordinate, flex, "a flexible coordinate")
            if sp.coordinate in covered:
                fail(f"{path}.coordinate", sp.coordinate, "has a spring already")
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
                        fail("flexible.suspension.heave", c, "required")
                    continue
                self._name_ref(f"flexible.suspension.{role}", c, flex, "a flexible coordinate")
                if c in used:
                    fail(f"flexible.suspension.{role}", c, "used twice in the suspension")
                if jtype[c] != kind:
                    fail(f"flexible.suspension.{role}", c, f"must be a {kind} joint "
                                                            f"({jpaths[c]} is {jtype[c]})")
                used.append(c)
                covered.add(c)
            if not isinstance(su.corners, tuple) or not su.corners:
                fail("flexible.suspension.corners", su.corners, "expected a non-empty list of "
                                                                 "[x, y] corner positions")
            for i, cxy in enumerate(su.corners):
                self._vector(f"flexible.suspension.corners[{i}]", cxy, 2)
            self._poly("flexible.suspension.stiffness", su.stiffness)
            self._expr("flexible.suspension.damping", su.damping)
            if su.scale is not None:
                self._expr("flexible.suspension.scale", su.scale)
        for i, c in enumerate(flex):
            if c not in covered:
                fail(f"flexible.coordinates[{i}]", c, "has no spring (its stiffness would be "
                                                       "zero): add a [[flexible.springs]] entry "
                                                       "or make it the suspension's "
                                                       "heave/pitch/roll")

    def _poly(self, path, k):
        if not isinstance(k, tuple) or not k:
            fail(path, k, "expected a non-empty list of polynomial coefficients [k1, k2, ...]")
        for i, x in enumerate(k):
            self._expr(f"{path}[{i}]", x)

    def _end_effector(self, joints):
        e = self.s.end_effector
        tips = [a.prefix + a.chain[1] for a in self.s.arms
                if isinstance(a, ArmSpec) and isinstance(a.chain, tuple) and len(a.chain) == 2]
        if tips and (e is None or (isinstance(e, EndEffectorSpec) and e.joint is None
                                   and e.link is None)):
            # an arm given by its chain: the end effector defaults to the chain's tip link
            e = EndEffectorSpec(link=tips[-1]) if e is None else dataclasses.replace(
                e, link=tips[-1])
            set_field(self.s, "end_effector", e)
        if e is None:
            raise SpecError("end_effector: missing ([end_effector] joint = ..., point = [...], "
                            "or link = ...; an arm given by its chain defaults to its tip link)")
        self._inst("end_effector", e, EndEffectorSpec)
        jn = [j.name for j in joints]
        if (e.joint is None) == (e.link is None):
            fail("end_effector", e, "give exactly one of joint (a joint frame) and link (a link "
                                    "of an imported arm, or a joint name)")
        self._vector("end_effector.point", e.point, 3)
        if e.joint is not None:
            self._name_ref("end_effector.joint", e.joint, jn, "a joint")
            frame = (e.joint, tuple(e.point), None)
            if e.rotation is not None:
                self._rotation("end_effector.rotation", e.rotation)
                frame = (e.joint, tuple(e.point), tuple(tuple(float(x) for x in r)
                                                         for r in e.rotation))
        else:
            if e.rotation is not None:
                fail("end_effector.rotation", e.rotation, "give it with joint only (a link "
                                                          "has its own orientation)")
            frames = self._frames
            if e.link in frames:
                f = frames[e.link]
                frame = (f["joint"], _affine_point(f["origin"], f["rotation"], e.point),
                         tuple(tuple(float(x) for x in r) for r in f["rotation"]))
            elif e.link in jn:
                frame = (e.link, tuple(e.point), None)
            else:
                known = list(frames) + jn
                self._name_ref("end_effector.link", e.link, known,
                               "a link of an imported arm or a joint")
        # (joint, point in the joint frame, rotation of the end-effector frame in it or None)
        set_field(self.s, "_ee_frame", frame)
        ax = e.axes
        if not isinstance(ax, tuple) or not ax:
            fail("end_effector.axes", ax, "expected a non-empty subset of x, y, z")
        for i, a in enumerate(ax):
            if a not in WORLD_AXES:
                fail(f"end_effector.axes[{i}]", a, "allowed: x, y, z")
            if a in ax[:i]:
                fail(f"end_effector.axes[{i}]", a, "listed twice")

    def _task(self):
        s = self.s
        rows = s.task
        if not rows:
            raise SpecError("task: missing; at least one [[task]] row is required")
        ns = s.nslow
        if len(rows) > ns:
            fail("task", tuple(getattr(r, "name", r) for r in rows),
                  f"{len(rows)} rows but only {ns} slow (actuated) velocities "
                  f"({', '.join(s.velocities[s.ny:])}); m <= {ns}")
        coords = list(s.coordinates)
        names = self.params + coords + [f"ee.{a}" for a in EE_NAMES]
        seen = []
        de = len(s.end_effector.axes)
        for i, r in enumerate(rows):
            path = f"task[{i}]"
            self._inst(path, r, TaskRowSpec)
            self._unique_name(path, r.name, seen, "task row name", "task")
            if not isinstance(r.expr, str):
                fail(f"{path}.expr", r.expr, "expected an expression string over coordinates, "
                                              "parameters and ee.x, ee.y, ee.z, ee.roll, "
                                              "ee.pitch, ee.yaw")
            used = self._expr(f"{path}.expr", r.expr, names=names, allow_ee=True,
                              what="names (parameters, coordinates, ee.x|y|z|roll|pitch|yaw)")
            if not any(n in coords or n.startswith("ee.") for n in used):
                fail(f"{path}.expr", r.expr, "does not depend on the coordinates (use a "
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
                fail(f"{path}.normal", c.normal, "must not be zero")
            self._number(f"{path}.offset", c.offset)
            self._number(f"{path}.stiffness", c.stiffness, minimum=0.0)
            self._number(f"{path}.damping", c.damping, minimum=0.0)
