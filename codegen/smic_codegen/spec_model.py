"""The interpreter of a :class:`~smic_codegen.spec.ModelSpec`: a ``ModelDescription`` from data.

:class:`SpecDescription` turns the plain-data description into the CasADi pieces the generator
(:func:`smic_codegen.function_set.build`) consumes: the kinematic tree with its bodies, the
spring potential and damping function of the flexible coordinates, the end effector, the task and
the velocity map of a differential-drive base.

The expressions are built in exactly the form and order of the hand-written descriptions the
built-ins had (``0.5 * k * d**2``, ``ca.diag(ca.vertcat(0, 0, I1))`` for a diagonal inertia,
numeric vectors as constants, no rotation when none is given, ...), so the generated C of
model 1 and model 2 is byte-identical to theirs (``tests/test_spec.py`` checks the model terms;
the generated files are compared against golden copies in the model-description work).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca

from .description import Coordinate, ModelDescription
from .schema import Layout, Param
from .spec import ModelSpec, SpecError, parse_expression, rpy_to_matrix
from .tree import Body, Joint, Tree

_CA_FUNCS = {"sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "sqrt": ca.sqrt, "exp": ca.exp,
             "abs": ca.fabs}
_NUM_FUNCS = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "sqrt": math.sqrt,
              "exp": math.exp, "abs": abs}


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def evaluate(value, env):
    """Evaluate an expression (number or string) with names from ``env``.

    Parameters
    ----------
    value : int, float or str
        A validated expression (see :func:`smic_codegen.spec.parse_expression`).
    env : mapping
        Name -> SX or number; ``"ee.x"`` etc. for the end-effector components.

    Returns
    -------
    SX or number
        Numbers stay Python numbers (constants of the generated code).
    """
    if _is_num(value):
        return value
    node, _ = parse_expression(value, allow_ee=True)
    return _ev(node, env)


def _ev(node, env):
    import ast

    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        return env[node.id]
    if isinstance(node, ast.Attribute):
        return env["ee." + node.attr]
    if isinstance(node, ast.UnaryOp):
        v = _ev(node.operand, env)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp):
        a, b = _ev(node.left, env), _ev(node.right, env)
        op = type(node.op)
        if op is ast.Add:
            return a + b
        if op is ast.Sub:
            return a - b
        if op is ast.Mult:
            return a * b
        if op is ast.Div:
            return a / b
        return a ** b
    if isinstance(node, ast.Call):
        x = _ev(node.args[0], env)
        fn = _NUM_FUNCS if _is_num(x) else _CA_FUNCS
        return fn[node.func.id](x)
    raise SpecError(f"cannot evaluate {ast.unparse(node)!r}")  # pragma: no cover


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
                                        p.strict) for p in spec.parameters])
        ee = spec.end_effector
        self.ee_axes = tuple(ee.axes)
        self.task_rows = tuple(r.name for r in spec.task)
        self.task_units = tuple(r.unit for r in spec.task)
        self.angle_rows = tuple(i for i, r in enumerate(spec.task) if r.angle)
        self.force_map = tuple(self._force_row(r) for r in spec.task)
        self.emit_coriolis_matrix = spec.emit_coriolis_matrix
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
            joints.append(Joint(j.name, self._coord[j.name], kind, sign,
                                parent=None if j.parent == "world" else j.parent,
                                translation=self._vec(j.origin, P),
                                rotation=self._rotation(j)))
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
        ee = self.spec.end_effector
        return self.tree(P).point(q, ee.joint, self._vec(ee.point, P))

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
        if any("ee." in r.expr for r in self.spec.task):
            pe = self._ee_point(q, P)
            env.update({"ee.x": pe[0], "ee.y": pe[1], "ee.z": pe[2]})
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
