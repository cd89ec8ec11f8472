"""The interpreter of a :class:`~smic_codegen.spec.ModelSpec`: a ``ModelDescription`` from data.

:class:`SpecDescription` turns the plain-data description into the CasADi pieces the generator
(:func:`smic_codegen.function_set.build`) consumes: the kinematic tree with its bodies, the
spring potential and damping function of the flexible coordinates, the end effector, the task and
the velocity map of a differential-drive base.

The expressions are built in exactly the form and order of the hand-written descriptions the
built-ins had (``0.5 * k * d**2``, ``ca.diag(ca.vertcat(0, 0, I1))`` for a diagonal inertia,
numeric vectors as constants, no rotation when none is given, ...), so the generated C of
model 1 and model 2 is byte-identical to theirs (``tests/codegen/test_spec_model.py`` checks the model terms;
the generated files are compared against golden copies in the model-description work).
"""

from __future__ import annotations

import dataclasses

import casadi as ca

from .description import Coordinate, ModelDescription
from .errors import SpecError
from .expressions import evaluate, parse_expression
from .expressions import is_number as _is_num
from .schema import Layout, Param
from .spec import ModelSpec
from .spec_parts import EE_ORIENTATION, rpy_to_matrix
from .urdf import LIMIT_KEYS
from .tree import Body, Joint, Tree


class SpecDescription(ModelDescription):
    """A model description interpreted from a :class:`ModelSpec` (kept as ``self.spec``).

    Parameters
    ----------
    spec : ModelSpec
        A validated description.
    """

    def __init__(self, spec: ModelSpec):
        if not isinstance(spec, ModelSpec):
            raise SpecError(f"SpecDescription: expected a ModelSpec, got {spec!r}")
        self.spec = spec
        self.name = spec.name
        self.doc = spec.doc
        self._joints = spec.all_joints
        self._bodies = spec.all_bodies
        flex = tuple(spec.flexible.coordinates)
        by_name = {j.name: j for j in self._joints}
        names = spec.coordinates
        self._coord = {n: i for i, n in enumerate(names)}
        self.coordinates = tuple(Coordinate(n, by_name[n].unit, by_name[n].doc) for n in names)
        self.n_flexible = len(flex)
        if spec.base is None:
            self.velocity_coordinates = None
            self._vel = dict(self._coord)
        else:
            vnames = spec.velocities
            self.velocity_coordinates = tuple(Coordinate(n, by_name[n].unit) for n in vnames)
            self._vel = {n: i for i, n in enumerate(vnames)}
        self.plant = Layout("p", [Param(p.name, (), p.default, p.unit, p.doc, p.minimum,
                                        p.strict) for p in spec.all_parameters])
        ee = spec.end_effector
        self.ee_axes = tuple(ee.axes)
        self.task_rows = tuple(r.name for r in spec.task)
        self.task_units = tuple(r.unit for r in spec.task)
        self.angle_rows = tuple(i for i, r in enumerate(spec.task) if r.angle)
        self.force_map = tuple(self._force_row(r) for r in spec.task)
        self.emit_coriolis_matrix = spec.emits_coriolis_matrix
        self.joint_limits = tuple(
            {"coordinate": j.name, **{k: getattr(j.limits, k) for k in LIMIT_KEYS
                                      if getattr(j.limits, k) is not None}}
            for j in self._joints if j.limits is not None and j.name in self._coord)
        self.contact_surfaces = tuple(dataclasses.asdict(c) for c in spec.contact_surfaces)

    def _force_row(self, r) -> tuple:
        if r.force is not None:
            return tuple(float(x) for x in r.force)
        node, names = parse_expression(r.expr, allow_ee=True)
        import ast

        row = [0.0] * len(self.ee_axes)
        if isinstance(node, ast.Attribute) and node.attr in self.ee_axes:
            row[self.ee_axes.index(node.attr)] = 1.0
        return tuple(row)

    # --- helpers -------------------------------------------------------------------------------
    @staticmethod
    def _vec(values, P):
        """A 3-vector: numeric tuple (a constant) if every entry is a number, else SX."""
        v = [evaluate(x, P) for x in values]
        if all(_is_num(x) for x in v):
            return tuple(float(x) for x in v)
        return ca.vertcat(*v)

    @staticmethod
    def _inertia(I, P):
        if len(I) == 3 and isinstance(I[0], tuple):
            rows = [[evaluate(x, P) for x in r] for r in I]
            if all(_is_num(x) for r in rows for x in r):
                return tuple(tuple(float(x) for x in r) for r in rows)
            return ca.vertcat(*[ca.horzcat(*r) for r in rows])
        v = [evaluate(x, P) for x in I]
        if len(v) == 3:
            if all(_is_num(x) for x in v):
                return ((float(v[0]), 0.0, 0.0), (0.0, float(v[1]), 0.0), (0.0, 0.0, float(v[2])))
            return ca.diag(ca.vertcat(*v))
        ixx, iyy, izz, ixy, ixz, iyz = v
        rows = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
        if all(_is_num(x) for x in v):
            return tuple(tuple(float(x) for x in r) for r in rows)
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])

    @staticmethod
    def _rotation(j):
        if j.rotation is not None:
            R = tuple(tuple(float(x) for x in r) for r in j.rotation)
        elif j.rpy is not None:
            R = rpy_to_matrix(j.rpy)
        else:
            return None
        if R == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
            return None  # identity: no fixed rotation (smaller code)
        return R

    # --- ModelDescription ----------------------------------------------------------------------
    def tree(self, P):
        joints = []
        for j in self._joints:
            kind = ("R" if j.type == "revolute" else "P") + j.axis[-1].upper()
            sign = -1.0 if j.axis.startswith("-") else 1.0
            m = j.mimic  # a follower moves with its leader's coordinate
            joints.append(Joint(j.name, self._coord[j.name if m is None else m.joint], kind,
                                sign, parent=None if j.parent == "world" else j.parent,
                                translation=self._vec(j.origin, P),
                                rotation=self._rotation(j),
                                scale=1.0 if m is None else m.multiplier,
                                offset=0.0 if m is None else m.offset))
        bodies = [Body(b.joint, evaluate(b.mass, P), self._vec(b.com, P),
                       self._inertia(b.inertia, P)) for b in self._bodies]
        return Tree(joints, bodies, self._vec(self.spec.gravity, P))

    @staticmethod
    def _poly_potential(k, d, P):
        """k1 d^2/2 + k2 d^3/3 + ... (elementwise for a vector d)."""
        V = None
        for n, kn in enumerate(k, start=1):
            c = evaluate(kn, P)
            term = 0.5 * c * d**2 if n == 1 else c * d ** (n + 1) / (n + 1)
            V = term if V is None else V + term
        return V

    def _flex_index(self, name):
        return self.spec.flexible.coordinates.index(name)

    def corner_deflections(self, dy, P):
        """Suspension corner deflections delta_i (up positive), SX (n_corners,)."""
        su = self.spec.flexible.suspension
        z = dy[self._flex_index(su.heave)]
        th = None if su.pitch is None else dy[self._flex_index(su.pitch)]
        ph = None if su.roll is None else dy[self._flex_index(su.roll)]
        out = []
        for cx, cy in su.corners:
            xi, yi = evaluate(cx, P), evaluate(cy, P)
            d = z
            if th is not None:
                d = d - xi * ca.sin(th)
            if ph is not None:
                d = d + (yi * ca.sin(ph) * ca.cos(th) if th is not None else yi * ca.sin(ph))
            out.append(d)
        return ca.vertcat(*out)

    def spring_potential(self, dy, P):
        f = self.spec.flexible
        V = None
        for sp in f.springs:
            v = self._poly_potential(sp.stiffness, dy[self._flex_index(sp.coordinate)], P)
            if sp.scale is not None:
                v = evaluate(sp.scale, P) * v
            V = v if V is None else V + v
        if f.suspension is not None:
            su = f.suspension
            c = -self.corner_deflections(dy, P)  # compressions
            v = ca.sum1(self._poly_potential(su.stiffness, c, P))
            if su.scale is not None:
                v = evaluate(su.scale, P) * v
            V = v if V is None else V + v
        return V

    def damping_function(self, dy, dyd, P):
        f = self.spec.flexible
        D = None
        for sp in f.springs:
            if _is_num(sp.damping) and sp.damping == 0:
                continue
            v = 0.5 * evaluate(sp.damping, P) * dyd[self._flex_index(sp.coordinate)] ** 2
            D = v if D is None else D + v
        su = f.suspension
        if su is not None and not (_is_num(su.damping) and su.damping == 0):
            dd = ca.mtimes(ca.jacobian(self.corner_deflections(dy, P), dy), dyd)
            v = 0.5 * evaluate(su.damping, P) * ca.sumsqr(dd)
            D = v if D is None else D + v
        return ca.SX(0) if D is None else D

    def _ee_point(self, q, P):
        joint, point, _ = self.spec.end_effector_frame
        return self.tree(P).point(q, joint, self._vec(point, P))

    def _ee_orientation(self, q, P):
        """roll, pitch, yaw of the end-effector frame in the world, ``R = Rz(y) Ry(p) Rx(r)``.

        Each in (-pi, pi] (atan2; pitch in [-pi/2, pi/2]); singular at pitch = +-pi/2, where
        roll and yaw share one axis (docs/model-description.md).
        """
        joint, point, rotation = self.spec.end_effector_frame
        _, R = self.tree(P).frame(q, joint, self._vec(point, P), rotation)
        roll = ca.atan2(R[2, 1], R[2, 2])
        pitch = ca.atan2(-R[2, 0], ca.sqrt(R[0, 0] ** 2 + R[1, 0] ** 2))
        yaw = ca.atan2(R[1, 0], R[0, 0])
        return dict(zip(EE_ORIENTATION, (roll, pitch, yaw)))

    def end_effector(self, q, P):
        pe = self._ee_point(q, P)
        idx = ["xyz".index(a) for a in self.ee_axes]
        if idx == [0, 1, 2]:
            return pe
        if idx == list(range(len(idx))):
            return pe[:len(idx)]
        return ca.vertcat(*[pe[i] for i in idx])

    def task(self, q, P):
        env = dict(P)
        env.update({n: q[i] for n, i in self._coord.items()})
        used = set().union(*(parse_expression(r.expr, allow_ee=True)[1] for r in self.spec.task))
        if used & {"ee.x", "ee.y", "ee.z"}:
            pe = self._ee_point(q, P)
            env.update({"ee.x": pe[0], "ee.y": pe[1], "ee.z": pe[2]})
        if used & {"ee." + a for a in EE_ORIENTATION}:
            env.update({"ee." + a: v for a, v in self._ee_orientation(q, P).items()})
        return ca.vertcat(*[evaluate(r.expr, env) for r in self.spec.task])

    def velocity_map(self, q, P):
        b = self.spec.base
        if b is None:
            return ca.SX.eye(self.nq)
        c, v = self._coord, self._vel
        r, bw, psi = evaluate(b.wheel_radius, P), evaluate(b.half_track, P), q[c[b.heading]]
        S = ca.SX.zeros(self.nq, self.nv)
        for i in range(self.ny):
            S[i, i] = 1  # the flexible rates pass through
        wl, wr = v[b.left_wheel], v[b.right_wheel]
        # rolling without slip, no lateral slip of the wheels
        S[c[b.x], wl] = S[c[b.x], wr] = r / 2 * ca.cos(psi)
        S[c[b.y], wl] = S[c[b.y], wr] = r / 2 * ca.sin(psi)
        S[c[b.heading], wl] = -r / (2 * bw)
        S[c[b.heading], wr] = r / (2 * bw)
        for name, iv in v.items():
            if iv >= self.ny:
                S[c[name], iv] = 1
        return S
