"""Recursive rigid-body dynamics of a kinematic tree on CasADi SX.

The algorithms Pinocchio implements, written in the world frame with 3-D vectors so the
expression graphs stay small:

* forward kinematics: joint frame rotations ``R_i`` and origins ``p_i``;
* CRBA: composite inertias of every subtree, ``M_ji = s_j . (force of subtree i moving with
  unit joint-i velocity)`` — O(n^2) dot products, no differentiation;
* RNEA: velocities and bias accelerations forward, forces backward; with ``qdd = 0`` and the
  base accelerating at ``-g`` it returns ``C(q, qd) qd + G(q)``.

Joints have one coordinate and a principal axis (``"PX" | "PY" | "PZ" | "RX" | "RY" | "RZ"``,
optionally negated), a parent joint (or ``None`` for the world) and a fixed placement in the
parent frame (translation, optional rotation).  Bodies are rigidly attached to a joint frame:
mass, centre of mass and inertia about the COM, both in that frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def rot(axis: str, angle, sign: float = 1.0) -> ca.SX:
    """Rotation matrix about a principal axis ``"X" | "Y" | "Z"`` by ``sign * angle``.

    The sign is applied to sin(angle) rather than to the argument, so a joint about a negated
    axis shares sin/cos of its coordinate with every other use (CSE) instead of adding
    sin(-q) and cos(-q) calls.
    """
    c, s = ca.cos(angle), sign * ca.sin(angle)
    if axis == "X":
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == "Y":
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    if axis == "Z":
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    raise ValueError(f"axis must be X, Y or Z, got {axis!r}")


@dataclass
class Joint:
    """A 1-DOF joint.

    Attributes
    ----------
    name : str
    coord : int
        Index of its coordinate in q.
    kind : str
        ``"P"`` (prismatic) or ``"R"`` (revolute) followed by the axis letter, e.g. ``"RZ"``.
    sign : float
        +1 or -1: the joint moves along/about ``sign * axis``.
    parent : str or None
        Parent joint name; ``None`` attaches to the world.
    translation : SX (3,) or tuple
        Origin of the joint frame in the parent frame (before the joint motion).
    rotation : SX (3, 3) or None
        Fixed rotation of the joint frame in the parent frame (before the joint motion).
    scale, offset : float
        A mimic joint: its position is ``scale * q[coord] + offset``, its rate and acceleration
        ``scale`` times its leader's, and it adds ``scale`` times its generalized force to the
        leader's (``M = S^T M_tree S`` for the constant map ``S``).  1 and 0 for a joint that is
        its own coordinate.
    """

    name: str
    coord: int
    kind: str
    sign: float = 1.0
    parent: str | None = None
    translation: object = (0.0, 0.0, 0.0)
    rotation: object = None
    scale: float = 1.0
    offset: float = 0.0

    @property
    def follows(self) -> bool:
        """A mimic joint (its coordinate is another joint's)."""
        return self.scale != 1.0 or self.offset != 0.0

    def position(self, q):
        """The joint's own position from the coordinates q."""
        qi = q[self.coord]
        if self.scale != 1.0:
            qi = self.scale * qi
        return qi + self.offset if self.offset != 0.0 else qi

    def rate(self, qd):
        """The joint's own rate (or acceleration) from the coordinate rates."""
        return qd[self.coord] if self.scale == 1.0 else self.scale * qd[self.coord]


@dataclass
class Body:
    """A rigid body fixed to a joint frame: mass, COM and inertia about the COM (joint frame)."""

    joint: str
    mass: object
    com: object = (0.0, 0.0, 0.0)
    inertia: object = field(default_factory=lambda: ((0, 0, 0), (0, 0, 0), (0, 0, 0)))


def _v(x) -> ca.SX:
    return x if isinstance(x, (ca.SX, ca.MX)) else ca.SX(ca.DM(x))


def _m(x) -> ca.SX:
    if isinstance(x, (ca.SX, ca.MX)):
        return x
    return ca.SX(ca.DM(x))


class Tree:
    """A kinematic tree with its bodies; joints must be listed parents first."""

    def __init__(self, joints, bodies, gravity):
        self.joints = list(joints)
        self.bodies = list(bodies)
        self.gravity = _v(gravity)
        self.index = {j.name: i for i, j in enumerate(self.joints)}
        for j in self.joints:
            if j.parent is not None and self.index[j.parent] >= self.index[j.name]:
                raise ValueError(f"joint {j.name}: parent {j.parent} must come first")
        coords = [j.coord for j in self.joints]
        # a coordinate moved by several joints (mimic): M and tau entries are sums, not one value
        self._shared = len(set(coords)) != len(coords) or any(j.follows for j in self.joints)
        self.children = {j.name: [] for j in self.joints}
        for j in self.joints:
            if j.parent is not None:
                self.children[j.parent].append(j.name)

    # -- kinematics ---------------------------------------------------------------------------
    def kinematics(self, q):
        """World rotation, origin, world axis and origin relative to the parent of every joint.

        ``rel[j] = p_j - p_parent(j)`` is built without absolute positions, so the dynamics below
        never subtract two absolute positions: they are structurally independent of where the
        robot is (no x_b, y_b in M or C q' and no cancellation far from the origin).
        """
        R, p, axis, rel = {}, {}, {}, {}
        for j in self.joints:
            Rp = ca.SX.eye(3) if j.parent is None else R[j.parent]
            pp = ca.SX.zeros(3) if j.parent is None else p[j.parent]
            R0 = Rp if j.rotation is None else ca.mtimes(Rp, _m(j.rotation))
            r = ca.mtimes(Rp, _v(j.translation))
            a_loc = j.sign * _v(_AXES[j.kind[1]])
            a = ca.mtimes(R0, a_loc)  # the joint axis does not move with its own coordinate
            qi = j.position(q)
            if j.kind[0] == "R":
                R[j.name] = ca.mtimes(R0, rot(j.kind[1], qi, j.sign))
            else:
                R[j.name] = R0
                r = r + a * qi
            rel[j.name] = r
            p[j.name] = pp + r
            axis[j.name] = a
        return R, p, axis, rel

    def point(self, q, joint: str, local):
        """World position of a point given in a joint frame."""
        R, p, _, _ = self.kinematics(q)
        return p[joint] + ca.mtimes(R[joint], _v(local))

    def frame(self, q, joint: str, local, rotation=None):
        """World position of a point in a joint frame and the world rotation of a frame fixed
        there (``rotation``: its orientation in the joint frame, None for the joint frame's)."""
        R, p, _, _ = self.kinematics(q)
        Rw = R[joint] if rotation is None else ca.mtimes(R[joint], _m(rotation))
        return p[joint] + ca.mtimes(R[joint], _v(local)), Rw

    def _local_bodies(self, R):
        """Per body: joint, mass, COM relative to the joint origin (world axes), world inertia."""
        out = []
        for b in self.bodies:
            Rj = R[b.joint]
            rc = ca.mtimes(Rj, _v(b.com))
            Iw = ca.mtimes(ca.mtimes(Rj, _m(b.inertia)), Rj.T)
            out.append((b.joint, b.mass, rc, Iw))
        return out

    # -- local-frame quantities ---------------------------------------------------------------
    def _local(self, q):
        """Per joint: rotation child<-parent ``E`` (3x3), origin offset ``r`` in the parent frame,
        unit axis ``s`` in the joint's own frame, and whether it is revolute.

        Dynamics run in body frames (Featherstone): joint transforms are single-axis rotations,
        bodies' COMs and inertias are constants, so the expression graphs stay small.
        """
        out = {}
        for j in self.joints:
            e = _v(_AXES[j.kind[1]])
            s = j.sign * e
            Rf = None if j.rotation is None else _m(j.rotation)
            qi = j.position(q)
            if j.kind[0] == "R":
                Rrel = rot(j.kind[1], qi, j.sign)
                if Rf is not None:
                    Rrel = ca.mtimes(Rf, Rrel)
                r = _v(j.translation)
            else:
                Rrel = ca.SX.eye(3) if Rf is None else Rf
                r = _v(j.translation) + ca.mtimes(Rrel, s) * qi
            out[j.name] = (Rrel.T, r, s, j.kind[0] == "R")
        return out

    @staticmethod
    def _composite(bodies):
        """Mass, first moment ``h = sum m c`` and inertia about the joint origin (parallel-axis
        theorem) of bodies on one joint frame (joint-frame axes)."""
        eye = ca.SX.eye(3)
        m, h, Io = 0, ca.SX.zeros(3), ca.SX.zeros(3, 3)
        for b in bodies:
            c = _v(b.com)
            m = m + b.mass
            h = h + b.mass * c
            Io = Io + _m(b.inertia) + b.mass * (ca.dot(c, c) * eye - ca.mtimes(c, c.T))
        return m, h, Io

    # -- CRBA -----------------------------------------------------------------------------------
    def mass_matrix(self, q, nq: int) -> ca.SX:
        """Joint-space inertia matrix M(q) (nq x nq) by the composite-rigid-body algorithm.

        Composite inertias (mass m, first moment h, inertia I about the joint origin, in the
        joint frame) are rotated and shifted (generalized parallel-axis theorem) to the parent;
        the unit-motion momentum of each subtree is carried up to every ancestor, whose M entry
        is one component of it.
        """
        L = self._local(q)
        eye = ca.SX.eye(3)
        comp = {}
        for j in reversed(self.joints):
            m, h, Io = self._composite([b for b in self.bodies if b.joint == j.name])
            for ch in self.children[j.name]:
                mc, hc, Ic = comp[ch]
                E, d, _, _ = L[ch]
                hc = ca.mtimes(E.T, hc)  # child's quantities in this frame, about the child origin
                Ic = ca.mtimes(ca.mtimes(E.T, Ic), E)
                hd = ca.mtimes(hc, d.T)
                Io = Io + Ic + (2 * ca.dot(hc, d) + mc * ca.dot(d, d)) * eye - (
                    hd + hd.T + mc * ca.mtimes(d, d.T))
                h = h + hc + mc * d
                m = m + mc
            comp[j.name] = (m, h, Io)
        M = ca.SX.zeros(nq, nq)
        for ji in self.joints:
            mc, hc, Ioc = comp[ji.name]
            _, _, s, rev = L[ji.name]
            if rev:
                f, n = ca.cross(s, hc), ca.mtimes(Ioc, s)
            else:
                f, n = mc * s, ca.cross(hc, s)
            j = ji.name
            while j is not None:
                jj = self.joints[self.index[j]]
                E, r, sj, revj = L[j]
                val = ca.dot(sj, n) if revj else ca.dot(sj, f)
                if self._shared:  # M = S^T M_tree S: each tree entry adds s_a s_b into (a, b)
                    w = val * (ji.scale * jj.scale)
                    M[jj.coord, ji.coord] = M[jj.coord, ji.coord] + w
                    if ji.name != jj.name:
                        M[ji.coord, jj.coord] = M[ji.coord, jj.coord] + w
                else:
                    M[jj.coord, ji.coord] = val
                    M[ji.coord, jj.coord] = val
                f = ca.mtimes(E.T, f)  # to the parent frame, moment about the parent origin
                n = ca.mtimes(E.T, n) + ca.cross(r, f)
                j = jj.parent
        return M

    # -- RNEA -----------------------------------------------------------------------------------
    def rnea(self, q, qd, qdd, nq: int, gravity: bool = True) -> ca.SX:
        """Inverse dynamics ``M qdd + C qd + G`` (``G`` only if ``gravity``), body-frame RNEA."""
        L = self._local(q)
        z3 = ca.SX.zeros(3)
        g0 = -self.gravity if gravity else z3  # the base accelerates "up" against gravity
        w, dw, acc = {}, {}, {}
        for j in self.joints:
            E, r, s, rev = L[j.name]
            if j.parent is None:
                wp, dwp, ap = z3, z3, g0
            else:
                wp, dwp, ap = w[j.parent], dw[j.parent], acc[j.parent]
            wpi = ca.mtimes(E, wp)  # parent's angular velocity in this frame
            base = ca.mtimes(E, ap + ca.cross(dwp, r) + ca.cross(wp, ca.cross(wp, r)))
            qdi, qddi = j.rate(qd), j.rate(qdd)
            if rev:
                w[j.name] = wpi + s * qdi
                dw[j.name] = ca.mtimes(E, dwp) + s * qddi + ca.cross(wpi, s * qdi)
                acc[j.name] = base
            else:
                w[j.name] = wpi
                dw[j.name] = ca.mtimes(E, dwp)
                acc[j.name] = base + 2 * ca.cross(wpi, s * qdi) + s * qddi
        F, N = {}, {}
        for j in reversed(self.joints):
            Fj, Nj = ca.SX.zeros(3), ca.SX.zeros(3)
            wj, dwj, aj = w[j.name], dw[j.name], acc[j.name]
            bodies = [b for b in self.bodies if b.joint == j.name]
            if len(bodies) > 1:
                # several bodies on one joint frame (URDF links joined by fixed joints): one
                # composite rigid body — mass m, first moment h, inertia Io about the joint
                # origin — so the velocity-dependent terms are formed once, not per body
                m, h, Io = self._composite(bodies)
                Fj = m * aj + ca.cross(dwj, h) + ca.cross(wj, ca.cross(wj, h))
                Nj = ca.mtimes(Io, dwj) + ca.cross(wj, ca.mtimes(Io, wj)) + ca.cross(h, aj)
                bodies = []
            for b in bodies:
                c, Ib = _v(b.com), _m(b.inertia)
                f = b.mass * (aj + ca.cross(dwj, c) + ca.cross(wj, ca.cross(wj, c)))
                Fj = Fj + f
                Nj = Nj + ca.mtimes(Ib, dwj) + ca.cross(wj, ca.mtimes(Ib, wj)) + ca.cross(c, f)
            for ch in self.children[j.name]:
                E, r, _, _ = L[ch]
                Fc = ca.mtimes(E.T, F[ch])
                Fj = Fj + Fc
                Nj = Nj + ca.mtimes(E.T, N[ch]) + ca.cross(r, Fc)
            F[j.name], N[j.name] = Fj, Nj
        tau = ca.SX.zeros(nq)
        for j in self.joints:
            _, _, s, rev = L[j.name]
            t = ca.dot(s, N[j.name]) if rev else ca.dot(s, F[j.name])
            if self._shared:  # S^T tau_tree
                tau[j.coord] = tau[j.coord] + (t if j.scale == 1.0 else j.scale * t)
            else:
                tau[j.coord] = t
        return tau

    def gravity_potential(self, q) -> ca.SX:
        """V_g = -sum m g . c [J]."""
        R, p, _, _ = self.kinematics(q)
        V = 0
        for (bj, mb, rc, _) in self._local_bodies(R):
            V = V - mb * ca.dot(self.gravity, p[bj] + rc)
        return V

    def kinetic_energy(self, q, qd) -> ca.SX:
        """T from body velocities (independent of M; used by tests and the energy channel)."""
        R, p, axis, rel = self.kinematics(q)
        w, v = {}, {}
        for j in self.joints:
            if j.parent is None:
                wp, vp = ca.SX.zeros(3), ca.SX.zeros(3)
            else:
                wp, vp = w[j.parent], v[j.parent]
            a, qdi = axis[j.name], j.rate(qd)
            r = rel[j.name]
            w[j.name] = wp + (a * qdi if j.kind[0] == "R" else 0)
            v[j.name] = vp + ca.cross(wp, r) + (a * qdi if j.kind[0] == "P" else 0)
        T = 0
        for (bj, mb, rc, Iw) in self._local_bodies(R):
            vc = v[bj] + ca.cross(w[bj], rc)
            T = T + 0.5 * mb * ca.dot(vc, vc) + 0.5 * ca.dot(w[bj], ca.mtimes(Iw, w[bj]))
        return T
