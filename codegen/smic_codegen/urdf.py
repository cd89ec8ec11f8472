"""URDF import: the arm of a robot as smic ``[[joints]]`` / ``[[bodies]]`` tables.

:func:`load_urdf` reads the dynamics-relevant subset of a URDF file and returns the joint and
body dicts of the smic model description format (``ModelSpec``), mounted on a frame of the
description.  The URDF numbers become numeric constants of the generated code; only the mount
origin may be an expression over the model's parameters.

What is read
------------
* ``<joint type="revolute|continuous|prismatic|fixed">`` with ``<origin xyz rpy>``,
  ``<axis xyz>``, ``<parent link>``, ``<child link>`` (``<limit>``, ``<dynamics>``,
  ``<safety_controller>``, ``<calibration>`` are ignored: they are not part of M, C, G).
  ``continuous`` is a revolute joint (one angle coordinate, not Pinocchio's (cos, sin) pair).
* ``<link>`` with ``<inertial>``: ``<origin xyz rpy>``, ``<mass value>``, ``<inertia ixx ...
  izz>`` (about the COM, in the rotated inertial frame).  ``<visual>``/``<collision>``, materials,
  ``<transmission>``, ``<gazebo>`` and meshes are ignored.
* Rejected with :class:`UrdfError` (a ``SpecError``, so a ``ValueError``):
  ``floating`` and ``planar`` joints (the base of a smic model is the description's flexible
  coordinates / ``[base]``), several root links, kinematic loops, references to missing links,
  non-finite or malformed numbers, a zero axis, a negative mass, an inertia that is not
  positive definite (an all-zero inertia, i.e. a point mass or a massless link, is allowed)
  and one whose principal moments break the triangle inequality (``balance_inertia`` repairs
  those), a file that is not XML in a known encoding.
* Accepted as Pinocchio accepts them, with a :class:`UrdfWarning` naming the link or joint: an
  inertia that is not positive definite but negligible against the robot's links (below
  :data:`NEGLIGIBLE_INERTIA_RTOL` of the largest principal moment: a point mass), a ``<mimic>``
  on a fixed joint (ignored).

How URDF frames become smic joint frames
----------------------------------------
URDF: ``child link = parent link * T(xyz, Rz Ry Rx(rpy)) * Rot(axis, q)``; smic joints move
about a principal axis of their own frame.  For an axis ``a`` that is not ``+-x/y/z`` the smic
joint frame is the URDF child frame times a constant rotation ``C`` (the smallest rotation that
maps the principal axis nearest to ``a`` onto ``a``): ``child * C = parent * T * C * Rot(e, q)``
since ``Rot(a, q) C = C Rot(C^T a, q)`` and ``C^T a = e``.  Inertial data and the origins of the
child's own child joints are then expressed in that frame (``I' = R I R^T``).  A ``fixed`` joint
adds no coordinate: its child link's inertia becomes one more body on the parent's smic joint
frame (with the composed transform), and so on for a chain of fixed joints.

Why ElementTree, not yourdfpy or Pinocchio at run time
------------------------------------------------------
The subset a dynamics model needs is a few elements and attributes; the standard library parses
it with no new run-time dependency (Pinocchio is a large compiled wheel, yourdfpy pulls trimesh
and lxml for meshes smic never uses), and the import gives smic's own error messages naming the
URDF element and attribute.  Pinocchio stays the test oracle (``tests/codegen/test_urdf.py``), which
keeps the two implementations independent.
"""

from __future__ import annotations

import math
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from .errors import SpecError, suggest

__all__ = ["UrdfError", "UrdfImport", "UrdfWarning", "import_urdf", "link_frames", "load_urdf",
           "rpy_matrix", "LIMIT_KEYS", "NEGLIGIBLE_INERTIA_RTOL", "PARAMETER_FIELDS",
           "TRIANGLE_RTOL", "package_file"]


class UrdfError(SpecError):
    """A URDF the importer cannot turn into a smic description (a ``SpecError``, so a
    ``ValueError``)."""


class UrdfWarning(UserWarning):
    """A URDF value the importer repaired or ignored where Pinocchio accepts it as published
    (one line naming the link or joint): a negligible inertia that is not positive definite,
    a ``<mimic>`` on a fixed joint."""


_AXIS_NAMES = ("x", "y", "z")
_SUPPORTED = ("revolute", "continuous", "prismatic", "fixed")
#: components of a normalised axis smaller than this are treated as zero (principal axis)
_AXIS_SNAP = 1e-12
#: an inertia that is not positive definite but whose principal moments are all below this
#: fraction of the largest principal moment of the URDF's links is taken as a point mass (with a
#: UrdfWarning): numerical dust, e.g. TIAGo's 1 mg antennas with moments of +-3.5e-8 kg m^2
NEGLIGIBLE_INERTIA_RTOL = 1e-6
#: principal moments A <= B <= C of a rigid body satisfy A + B >= C; a shortfall up to this
#: fraction of C is accepted as the rounding of printed values (a rod or a lamina has equality)
TRIANGLE_RTOL = 1e-4


def rpy_matrix(rpy) -> np.ndarray:
    """URDF rotation ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Parameters
    ----------
    rpy : sequence of 3 float
        Roll, pitch, yaw [rad].

    Returns
    -------
    ndarray (3, 3)
    """
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), \
        math.sin(y)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    R = Rz @ Ry @ Rx
    R[np.abs(R) < 1e-15] = 0.0
    return R


# --- parsed URDF ---------------------------------------------------------------------------------

@dataclass
class _Link:
    name: str
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # link frame, at COM
    #: (eigenvalues, description) of an inertia that is not positive definite (_negligible)
    not_definite: object = None


@dataclass
class _Joint:
    name: str
    type: str  # revolute | prismatic | fixed
    parent: str
    child: str
    xyz: np.ndarray
    R: np.ndarray
    axis: np.ndarray  # unit vector in the child (= joint) frame
    #: ``<limit>``: lower, upper [m or rad], velocity [m/s or rad/s], effort [N or N m] (absent
    #: attributes left out; position limits of a continuous joint are ignored, as in the spec)
    limits: dict = field(default_factory=dict)
    #: ``<mimic>``: (leader joint, multiplier, offset), q = multiplier * q_leader + offset
    mimic: tuple | None = None


def _where(elem_desc: str, tag: str, attr: str) -> str:
    return f"URDF {elem_desc} <{tag} {attr}=...>"


def _numbers(text, n: int, where: str) -> np.ndarray:
    """``n`` finite floats from a whitespace-separated attribute value."""
    if text is None:
        raise UrdfError(f"{where}: missing attribute (expected {n} numbers)")
    parts = text.split()
    if len(parts) != n:
        raise UrdfError(f"{where}: got {text!r}, expected {n} numbers separated by spaces")
    try:
        vals = np.array([float(s) for s in parts])
    except ValueError:
        raise UrdfError(f"{where}: got {text!r}, which is not {n} numbers") from None
    if not np.all(np.isfinite(vals)):
        raise UrdfError(f"{where}: got {text!r}; every number must be finite")
    return vals


def _origin(parent_elem, desc: str):
    """Translation and rotation of an ``<origin xyz rpy>`` child (identity if absent)."""
    o = parent_elem.find("origin")
    if o is None:
        return np.zeros(3), np.eye(3)
    xyz = _numbers(o.get("xyz", "0 0 0"), 3, _where(desc, "origin", "xyz"))
    rpy = _numbers(o.get("rpy", "0 0 0"), 3, _where(desc, "origin", "rpy"))
    return xyz, rpy_matrix(rpy)


def _triangle(I: np.ndarray, desc: str, balance: bool) -> np.ndarray:
    """``I`` (positive definite) if its principal moments satisfy the triangle inequality,
    else, with ``balance``, ``I`` with its two smaller moments raised equally until they do
    (the least change; the principal axes stay), else a UrdfError."""
    ev, V = np.linalg.eigh(I)
    short = ev[2] - ev[0] - ev[1]
    if short <= TRIANGLE_RTOL * ev[2]:
        return I
    if not balance:
        raise UrdfError(
            f"{_where(desc, 'inertia', 'ixx..izz')}: the principal moments {ev.tolist()} break "
            f"the triangle inequality ({ev[0]:.6g} + {ev[1]:.6g} < {ev[2]:.6g}; a rigid body has "
            "A + B >= C); correct the inertia, or set balance_inertia = true on the arm to raise "
            "the two smaller moments until it holds")
    ev = ev + np.array([short / 2, short / 2, 0.0])
    return (V * ev) @ V.T


def _parse_link(el, balance: bool = False) -> _Link:
    name = el.get("name")
    if not name:
        raise UrdfError("URDF <link>: missing attribute name")
    link = _Link(name)
    inertials = el.findall("inertial")
    if len(inertials) > 1:
        raise UrdfError(f'URDF link "{name}": {len(inertials)} <inertial> elements; at most one')
    if not inertials:
        return link  # massless (a frame only)
    ine = inertials[0]
    desc = f'link "{name}" <inertial>'
    xyz, R = _origin(ine, desc)
    m_el = ine.find("mass")
    if m_el is None:
        raise UrdfError(f"URDF {desc}: missing <mass value=...>")
    mass = float(_numbers(m_el.get("value"), 1, _where(desc, "mass", "value"))[0])
    if mass < 0:
        raise UrdfError(f"{_where(desc, 'mass', 'value')}: got {mass!r}; the mass must be >= 0")
    i_el = ine.find("inertia")
    if i_el is None:
        raise UrdfError(f"URDF {desc}: missing <inertia ixx=... ixy=... ixz=... iyy=... iyz=... "
                        "izz=...>")
    v = {k: float(_numbers(i_el.get(k), 1, _where(desc, "inertia", k))[0])
         for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    I = np.array([[v["ixx"], v["ixy"], v["ixz"]],
                  [v["ixy"], v["iyy"], v["iyz"]],
                  [v["ixz"], v["iyz"], v["izz"]]])
    if np.any(I != 0.0):
        ev = np.linalg.eigvalsh(I)
        if ev[0] <= 1e-12 * max(ev[-1], 0.0) or ev[-1] <= 0.0:
            link.not_definite = (ev, desc)  # judged against the whole robot (_negligible)
        else:
            I = _triangle(I, desc, balance)
    link.mass = float(mass)
    link.com = xyz
    link.inertia = R @ I @ R.T
    return link


def _negligible(links: dict) -> None:
    """Every link inertia that is not positive definite: a point mass (with a UrdfWarning) if
    all its principal moments are below :data:`NEGLIGIBLE_INERTIA_RTOL` of the largest moment
    of the robot's links, else a UrdfError."""
    scale = max((float(np.linalg.eigvalsh(k.inertia)[-1]) for k in links.values()
                 if k.not_definite is None), default=0.0)
    for link in links.values():
        if link.not_definite is None:
            continue
        ev, desc = link.not_definite
        if scale > 0 and float(np.max(np.abs(ev))) <= NEGLIGIBLE_INERTIA_RTOL * scale:
            warnings.warn(f"URDF link {link.name!r}: its inertia (principal moments "
                          f"{[float(f'{e:.3g}') for e in ev]} kg m^2) is not positive definite "
                          f"but negligible (below {NEGLIGIBLE_INERTIA_RTOL:g} of the robot's "
                          f"largest, {scale:.3g} kg m^2): taken as a point mass of "
                          f"{link.mass:g} kg", UrdfWarning, stacklevel=2)
            link.inertia = np.zeros((3, 3))
            link.not_definite = None
            continue
        raise UrdfError(
            f"{_where(desc, 'inertia', 'ixx..izz')}: the inertia matrix is not positive "
            f"definite (eigenvalues {ev.tolist()}); give a positive definite inertia about "
            "the COM, or all zeros for a point mass / massless link")


def _parse_joint(el, links) -> _Joint:
    name = el.get("name")
    if not name:
        raise UrdfError("URDF <joint>: missing attribute name")
    desc = f'joint "{name}"'
    jtype = el.get("type")
    if jtype in ("floating", "planar"):
        raise UrdfError(
            f"URDF {desc} type={jtype!r}: {jtype} joints are not supported; import the arm "
            "only and describe the (flexible or mobile) base in the model description "
            f"(allowed types: {', '.join(_SUPPORTED)})")
    if jtype not in _SUPPORTED:
        raise UrdfError(f"URDF {desc} type={jtype!r}: allowed types are {', '.join(_SUPPORTED)}")
    ends = {}
    for tag in ("parent", "child"):
        e = el.find(tag)
        if e is None or not e.get("link"):
            raise UrdfError(f"URDF {desc} <{tag} link=...>: missing")
        if e.get("link") not in links:
            raise UrdfError(f'URDF {desc} <{tag} link="{e.get("link")}">: no <link> of that '
                            f"name (links: {', '.join(sorted(links))})")
        ends[tag] = e.get("link")
    if ends["parent"] == ends["child"]:
        raise UrdfError(f'URDF {desc}: parent and child are the same link "{ends["parent"]}"')
    xyz, R = _origin(el, desc)
    axis = np.array([1.0, 0.0, 0.0])  # URDF default
    limits = _parse_limit(el, desc, continuous=jtype == "continuous")
    mimic = _parse_mimic(el, desc)
    if mimic is not None and jtype == "fixed":  # Pinocchio ignores it too (Talos' grippers)
        warnings.warn(f"URDF {desc} <mimic joint=\"{mimic[0]}\">: ignored, a fixed joint has "
                      "no coordinate to follow it", UrdfWarning, stacklevel=2)
        mimic = None
    if jtype == "continuous":
        jtype = "revolute"
    if jtype != "fixed":
        a_el = el.find("axis")
        if a_el is not None:
            axis = _numbers(a_el.get("xyz"), 3, _where(desc, "axis", "xyz"))
            n = float(np.linalg.norm(axis))
            if n < 1e-12:
                raise UrdfError(f"{_where(desc, 'axis', 'xyz')}: got {a_el.get('xyz')!r}, a "
                                "zero axis; give a non-zero direction")
            axis = axis / n
    return _Joint(name, jtype, ends["parent"], ends["child"], xyz, R, axis,
                  limits if jtype != "fixed" else {}, mimic)


#: the attributes of ``<limit>`` smic reads, in the order of the description's ``limits`` table
LIMIT_KEYS = ("lower", "upper", "velocity", "effort")


def _parse_limit(el, desc: str, *, continuous: bool) -> dict:
    """``<limit lower upper velocity effort>`` as a dict of the attributes present.

    A continuous joint has no position limits (the URDF spec ignores ``lower``/``upper`` there).
    """
    lim = el.find("limit")
    if lim is None:
        return {}
    out = {}
    for key in LIMIT_KEYS:
        text = lim.get(key)
        if text is None or (continuous and key in ("lower", "upper")):
            continue
        out[key] = float(_numbers(text, 1, _where(desc, "limit", key))[0])
    for key in ("velocity", "effort"):
        if key in out and out[key] < 0:
            raise UrdfError(f"{_where(desc, 'limit', key)}: got {out[key]!r}; must be >= 0")
    if "lower" in out and "upper" in out and out["lower"] > out["upper"]:
        raise UrdfError(f"URDF {desc} <limit lower=... upper=...>: lower = {out['lower']!r} > "
                        f"upper = {out['upper']!r}")
    return out


def _parse_mimic(el, desc: str):
    """``<mimic joint multiplier offset>`` as ``(leader, multiplier, offset)`` or None."""
    m = el.find("mimic")
    if m is None:
        return None
    leader = m.get("joint")
    if not leader:
        raise UrdfError(f"URDF {desc} <mimic joint=...>: missing (the joint it follows)")
    a = float(_numbers(m.get("multiplier", "1"), 1, _where(desc, "mimic", "multiplier"))[0])
    b = float(_numbers(m.get("offset", "0"), 1, _where(desc, "mimic", "offset"))[0])
    return leader, a, b


def package_file(package: str, path: str) -> str:
    """The absolute path of file ``path`` of the installed Python distribution ``package``.

    ``path`` is matched against the end of the distribution's recorded file paths (so
    ``"robots/ur_description/urdf/ur5_robot.urdf"`` finds it under whatever prefix the wheel
    installs to, e.g. ``cmeel.prefix/share/example-robot-data/``); it must match one file.

    Raises
    ------
    UrdfError
        The distribution is not installed, or ``path`` matches no file or several.
    """
    from importlib import metadata

    try:
        dist = metadata.distribution(package)
    except metadata.PackageNotFoundError:
        raise UrdfError(f"arms.package: {package!r} is not an installed Python distribution "
                        f"(pip install {package})") from None
    want = "/" + path.replace(os.sep, "/").lstrip("/")
    hits = [f for f in (dist.files or ()) if ("/" + str(f).replace(os.sep, "/")).endswith(want)]
    if len(hits) != 1:
        found = "no file" if not hits else f"{len(hits)} files ({', '.join(map(str, hits[:4]))})"
        raise UrdfError(f"arms.urdf: {path!r} matches {found} of the distribution {package!r} "
                        f"{dist.version}; give a path that ends one file's path")
    return str(dist.locate_file(hits[0]))


def _read(source, base_dir):
    """The XML root of ``source`` (path, XML text, or XML bytes).

    Files and bytes go to the XML parser undecoded: it reads their byte-order mark and
    ``encoding`` declaration (UTF-8 without either), so a UTF-16 file is read as such and
    bytes that are not in the declared encoding are a "not well-formed" error naming the file.
    """
    if isinstance(source, bytes) and (b"\x00" in source or source.lstrip()[:1] in (
            b"<", b"\xef", b"\xfe", b"\xff")):
        data, where = source, "URDF text"  # XML bytes (UTF-16, or behind a byte-order mark)
    elif isinstance(source, str) and source.lstrip().startswith("<"):
        data, where = source, "URDF text"
    else:
        path = os.fsdecode(source) if isinstance(source, bytes) else os.fspath(source)
        if base_dir is not None and not os.path.isabs(path):
            path = os.path.join(os.fspath(base_dir), path)
        try:
            with open(path, "rb") as fh:
                data = fh.read()
        except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
            raise UrdfError(f"urdf: cannot read {path!r} ({getattr(exc, 'strerror', None) or exc})"
                            "; give a URDF file path or the URDF XML text") from None
        where = f"URDF file {path!r}"
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise UrdfError(f"{where}: not well-formed XML in its declared encoding (UTF-8 unless "
                        f"a byte-order mark or <?xml encoding=...?> says otherwise): {exc}"
                        ) from None
    except (LookupError, ValueError) as exc:  # an unknown encoding declaration
        raise UrdfError(f"{where}: cannot decode the XML ({exc})") from None
    if root.tag != "robot":
        raise UrdfError(f"{where}: the root element is <{root.tag}>, expected <robot>")
    return root


def _chain_lock(joints: list, parent_of: dict, chain, hold, lock) -> dict:
    """``lock`` extended by ``chain = (base link, tip link)``: every moving joint off the path
    from the base link to the tip link is held, at ``hold[joint]`` where given, else at 0
    clipped into its URDF range; a mimic follower is left to follow its leader."""
    by_child = {j.child: j for j in joints}
    base, tip = chain
    links = set(parent_of) | {j.parent for j in joints}
    for what, link in (("base", base), ("tip", tip)):
        if link not in links:
            raise UrdfError(f"arms.chain: {what} link {link!r} is not a link of the URDF"
                            f"{suggest(link, sorted(links))}")
    path, cur = [], tip
    while cur != base:
        if cur not in by_child:
            raise UrdfError(f"arms.chain: the tip link {tip!r} is not below the base link "
                            f"{base!r} (its root path: {' <- '.join(_root_path(by_child, tip))})")
        path.append(by_child[cur].name)
        cur = by_child[cur].parent
    on_chain = set(path)
    moving = {j.name: j for j in joints if j.type != "fixed"}
    for name in hold:
        if name not in moving:
            raise UrdfError(f"arms.hold: {name!r} is not a moving joint of the URDF"
                            f"{suggest(name, sorted(moving))}")
        if name in on_chain:
            raise UrdfError(f"arms.hold.{name}: the joint is on the chain {base!r} -> {tip!r} "
                            "(a coordinate of the arm); lock it with arms.lock instead")
    out = dict(lock)
    for name, j in moving.items():
        if name in on_chain or name in out or j.mimic is not None:
            continue
        lo, hi = j.limits.get("lower", -math.inf), j.limits.get("upper", math.inf)
        out[name] = float(hold[name]) if name in hold else min(max(0.0, lo), hi)
    return out


def _root_path(by_child: dict, link: str) -> list:
    path = [link]
    while path[-1] in by_child:
        path.append(by_child[path[-1]].parent)
    return path


def _parse(source, base_dir, lock=None, balance=False, chain=None, hold=None):
    """Links (by name, document order), joints (document order) and the root link.

    ``lock`` (URDF joint name -> value or None for 0) turns those joints into fixed ones at the
    value; the mimic joints are resolved to their (unlocked) leaders (:func:`_resolve`).
    ``balance`` repairs inertias that break the triangle inequality (:func:`_triangle`).
    """
    root = _read(source, base_dir)
    links = {}
    for el in root.findall("link"):
        link = _parse_link(el, balance)
        if link.name in links:
            raise UrdfError(f'URDF <link name="{link.name}">: duplicate link name')
        links[link.name] = link
    if not links:
        raise UrdfError("URDF <robot>: no <link> elements")
    _negligible(links)
    joints, names, parent_of = [], set(), {}
    for el in root.findall("joint"):
        j = _parse_joint(el, links)
        if j.name in names:
            raise UrdfError(f'URDF <joint name="{j.name}">: duplicate joint name')
        if j.child in parent_of:
            raise UrdfError(f'URDF joint "{j.name}" <child link="{j.child}">: the link already '
                            f'is the child of joint "{parent_of[j.child]}" (a kinematic loop; '
                            "only trees are supported)")
        names.add(j.name)
        parent_of[j.child] = j.name
        joints.append(j)
    roots = [n for n in links if n not in parent_of]
    if len(roots) > 1:
        raise UrdfError(f"URDF <robot>: several root links ({', '.join(roots)}); the arm must "
                        "be one tree with one root link")
    if not roots:
        raise UrdfError("URDF <robot>: no root link (every link is a child: a kinematic loop)")
    lock = dict(lock or {})
    if chain is not None:
        lock = _chain_lock(joints, parent_of, chain, dict(hold or {}), lock)
    _resolve(joints, lock)
    return links, joints, roots[0]


def _axis_rotation(a: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit vector ``a`` (Rodrigues)."""
    ax = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * ax + (1.0 - math.cos(angle)) * ax @ ax


def _lock_joint(j: _Joint, value: float) -> None:
    """Make ``j`` a fixed joint at coordinate ``value``: its motion goes into the origin."""
    if j.type == "revolute":
        j.R = j.R @ _axis_rotation(j.axis, value)
    else:
        j.xyz = j.xyz + j.R @ j.axis * value
    j.type, j.mimic, j.limits = "fixed", None, {}


def _resolve(joints: list, lock: dict) -> None:
    """Apply ``lock`` and resolve every ``<mimic>`` to an unlocked, non-mimic leader (in place).

    A chain (a follower of a follower) composes to ``a2 a1 q + a2 b1 + b2``; a follower whose
    leader is locked is locked at ``a v + b``.  A follower may be listed in ``lock`` only with
    its leader (and then at that value).
    """
    by_name = {j.name: j for j in joints}
    moving = [j.name for j in joints if j.type != "fixed"]
    for name, value in lock.items():
        if name not in by_name:
            raise UrdfError(f"arms.lock: {name!r} is not a joint of the URDF{suggest(name, moving)}"
                            f"; moving joints: {', '.join(moving)}")
        j = by_name[name]
        if j.type == "fixed":
            raise UrdfError(f"arms.lock: URDF joint {name!r} is fixed already (lock a moving "
                            f"joint: {', '.join(moving)})")
        if value is not None and not (isinstance(value, (int, float)) and not isinstance(
                value, bool) and math.isfinite(value)):
            raise UrdfError(f"arms.lock.{name}: got {value!r}; expected a finite number [m or "
                            "rad] (or no value: 0)")
    # mimic chains to their first leader
    for j in joints:
        if j.mimic is None:
            continue
        leader, a, b = j.mimic
        seen = [j.name]
        while True:
            if leader not in by_name:
                raise UrdfError(f'URDF joint "{j.name}" <mimic joint="{leader}">: no joint of '
                                f"that name{suggest(leader, moving)}")
            lj = by_name[leader]
            if lj.type == "fixed":
                raise UrdfError(f'URDF joint "{j.name}" <mimic joint="{leader}">: that joint '
                                "is fixed; a mimic joint follows a moving joint")
            if lj.mimic is None:
                break
            if leader in seen:
                raise UrdfError(f'URDF joint "{j.name}" <mimic>: the mimic joints form a cycle '
                                f"({' -> '.join(seen + [leader])})")
            seen.append(leader)
            leader, a2, b2 = lj.mimic[0], lj.mimic[1], lj.mimic[2]
            a, b = a * a2, a * b2 + b
        j.mimic = (leader, a, b)
    values = {n: (0.0 if v is None else float(v)) for n, v in lock.items()}
    for j in joints:
        if j.mimic is None:
            continue
        leader, a, b = j.mimic
        if j.name in values and leader not in values:
            raise UrdfError(f"arms.lock: {j.name!r} follows {leader!r} (<mimic>); lock "
                            f"{leader!r} and the follower follows")
        if leader in values:
            follow = a * values[leader] + b
            if j.name in values and lock[j.name] is not None and \
                    abs(values[j.name] - follow) > 1e-12 * max(1.0, abs(follow)):
                raise UrdfError(f"arms.lock.{j.name}: got {values[j.name]!r}, but the joint "
                                f"follows {leader!r} (<mimic>) at {follow!r}; give no value")
            values[j.name] = follow
    for name, v in values.items():
        j = by_name[name]
        lo, hi = j.limits.get("lower"), j.limits.get("upper")
        tol = 1e-12 * max(1.0, abs(v))
        if (lo is not None and v < lo - tol) or (hi is not None and v > hi + tol):
            raise UrdfError(f"arms.lock.{name}: {v!r} is outside the URDF joint range "
                            f"[{lo}, {hi}]; give a value inside it")
    for name, v in values.items():
        _lock_joint(by_name[name], v)


# --- frames ----------------------------------------------------------------------------------

def _axis_frame(a: np.ndarray):
    """Principal axis name and the rotation ``C`` with ``C e = a`` (identity if ``a`` is one).

    ``e`` is the signed principal axis nearest to ``a``; ``C`` the smallest rotation mapping
    ``e`` onto ``a`` (Rodrigues), well conditioned since ``e . a >= 1/sqrt(3)``.
    """
    k = int(np.argmax(np.abs(a)))
    sign = 1.0 if a[k] > 0 else -1.0
    name = ("" if sign > 0 else "-") + _AXIS_NAMES[k]
    others = np.delete(a, k)
    if np.all(np.abs(others) < _AXIS_SNAP):
        return name, None
    e = np.zeros(3)
    e[k] = sign
    v = np.cross(e, a)
    c = float(e @ a)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    C = np.eye(3) + vx + vx @ vx / (1.0 + c)
    # re-orthonormalise (the formula is exact up to round-off; keep det = 1 to ~1e-16)
    u, _, vt = np.linalg.svd(C)
    return name, u @ vt


@dataclass
class _Frame:
    """A link frame relative to a smic frame: ``x_smic = p + R x_link``."""

    joint: str
    R: np.ndarray
    p: np.ndarray
    root_level: bool  # on the mount frame: the mount origin is added at output


def _walk(links, joints, root, parent, Rm):
    """Depth-first (document order) traversal: smic joints (numeric) and link frames."""
    children = {n: [] for n in links}
    for j in joints:
        children[j.parent].append(j)
    frames = {root: _Frame(parent, Rm, np.zeros(3), True)}
    out = []  # (joint, axis name, origin (numeric, rel. to the mount origin if root level),
    #          rotation, parent smic frame, root level)
    stack = list(reversed(children[root]))
    while stack:
        j = stack.pop()
        f = frames[j.parent]
        origin = f.p + f.R @ j.xyz
        Rj = f.R @ j.R
        if j.type == "fixed":
            frames[j.child] = _Frame(f.joint, Rj, origin, f.root_level)
        else:
            name, C = _axis_frame(j.axis)
            rotation = Rj if C is None else Rj @ C
            out.append((j, name, origin, rotation, f.joint, f.root_level))
            # the child link frame seen from its smic joint frame: x_smic = C^T x_link
            frames[j.child] = _Frame(j.name, np.eye(3) if C is None else C.T, np.zeros(3),
                                     False)
        stack.extend(reversed(children[j.child]))
    missing = [n for n in links if n not in frames]
    if missing:  # every link has one parent, so unreachable links form a loop
        raise UrdfError(f"URDF <robot>: links {', '.join(missing)} are not connected to the "
                        f'root link "{root}" (a kinematic loop)')
    return out, frames


def _check_mount(parent, origin, rpy, prefix):
    if not isinstance(parent, str) or not parent:
        raise UrdfError(f"arms.parent: got {parent!r}; give the name of a joint frame of the "
                        'description, or "world"')
    if not isinstance(prefix, str):
        raise UrdfError(f"arms.prefix: got {prefix!r}; expected a string")
    try:
        origin = list(origin)
    except TypeError:
        raise UrdfError(f"arms.origin: got {origin!r}; expected 3 numbers or expressions") \
            from None
    if len(origin) != 3:
        raise UrdfError(f"arms.origin: got {origin!r}; expected 3 numbers or expressions")
    for i, o in enumerate(origin):
        ok = (isinstance(o, str) and o.strip()) or (
            isinstance(o, (int, float, np.floating, np.integer)) and not isinstance(o, bool)
            and math.isfinite(o))
        if not ok:
            raise UrdfError(f"arms.origin[{i}]: got {o!r}; expected a finite number or an "
                            "expression string")
    try:
        rpy = [float(v) for v in rpy]
    except (TypeError, ValueError):
        raise UrdfError(f"arms.rpy: got {rpy!r}; expected 3 finite numbers [rad]") from None
    if len(rpy) != 3 or not all(math.isfinite(v) for v in rpy):
        raise UrdfError(f"arms.rpy: got {rpy!r}; expected 3 finite numbers [rad]")
    return origin, rpy


def _offset(o, v: float):
    """Mount origin component ``o`` (number or expression) plus the constant ``v``."""
    if isinstance(o, str):
        if v == 0.0:
            return o.strip()
        return f"({o.strip()}) {'+' if v > 0 else '-'} {abs(v)!r}"
    return float(o) + v


def _vec(p, mount, root_level):
    if root_level:
        return [_offset(o, float(v)) for o, v in zip(mount, p)]
    return [float(v) for v in p]


def _symmetric(I) -> list:
    """``(I + I^T)/2`` as nested lists: exactly symmetric (R I R^T is only up to round-off)."""
    return (0.5 * (I + I.T)).tolist()


def _is_identity(R) -> bool:
    return bool(np.array_equal(R, np.eye(3)))


def _prepare(source, parent, origin, rpy, prefix, base_dir, lock=None, balance=False,
             chain=None, hold=None):
    origin, rpy = _check_mount(parent, origin, rpy, prefix)
    links, joints, root = _parse(source, base_dir, lock, balance, chain, hold)
    moving, frames = _walk(links, joints, root, parent, rpy_matrix(rpy))
    return origin, links, moving, frames


#: inertial values of a link that ``parameters`` can make model parameters
PARAMETER_FIELDS = ("mass", "com", "inertia")
_COM = ("x", "y", "z")
#: inertia parameters (about the COM, link frame) and their (row, column) entries
_INERTIA = (("ixx", 0, 0), ("iyy", 1, 1), ("izz", 2, 2), ("ixy", 0, 1), ("ixz", 0, 2),
            ("iyz", 1, 2))


def _term(c: float, name: str) -> str:
    return name if c == 1.0 else f"-{name}" if c == -1.0 else f"{c!r}*{name}"


def _affine(const: float, terms) -> object:
    """``const + sum c_k name_k`` as a number (no terms) or an expression string."""
    parts = [_term(c, n) for c, n in terms if c != 0.0]
    if not parts:
        return float(const)
    text = " + ".join(parts).replace("+ -", "- ")
    return text if const == 0.0 else f"{const!r} + {text}"


def _add(o, v):
    """Mount origin component ``o`` (number or expression) plus ``v`` (number or expression)."""
    if not isinstance(v, str):
        return _offset(o, float(v))
    if isinstance(o, str):
        return f"({o.strip()}) + ({v})"
    return v if float(o) == 0.0 else f"{float(o)!r} + ({v})"


def _check_parameters(parameters, links, prefix) -> dict:
    """``{link: fields}`` checked against the URDF's links and :data:`PARAMETER_FIELDS`."""
    if parameters is None:
        return {}
    if not isinstance(parameters, dict):
        raise UrdfError(f"arms.parameters: got {parameters!r}; expected a table "
                        f'{{"<link>" = ["mass", "com", "inertia"]}}')
    out = {}
    for link, fields in parameters.items():
        if link not in links:
            raise UrdfError(f"arms.parameters: {link!r} is not a link of the URDF"
                            f"{suggest(link, list(links))}; links: {', '.join(links)}")
        if isinstance(fields, str) or not isinstance(fields, (list, tuple)) or not fields:
            raise UrdfError(f"arms.parameters.{link}: got {fields!r}; expected a non-empty list "
                            f"of {', '.join(PARAMETER_FIELDS)}")
        for f in fields:
            if f not in PARAMETER_FIELDS:
                raise UrdfError(f"arms.parameters.{link}: {f!r}{suggest(f, PARAMETER_FIELDS)} "
                                f"is not one of {', '.join(PARAMETER_FIELDS)}")
        if len(set(fields)) != len(fields):
            raise UrdfError(f"arms.parameters.{link}: got {list(fields)!r}; a field is listed "
                            "twice")
        out[link] = tuple(fields)
    return out


@dataclass
class UrdfImport:
    """What :func:`import_urdf` makes of a URDF: plain dicts of the description format.

    Attributes
    ----------
    joints : list of dict
        ``[[joints]]`` tables (see :func:`load_urdf`), with ``mimic`` for a follower and
        ``limits`` for a joint with a URDF ``<limit>``.
    bodies : list of dict
        ``[[bodies]]`` tables.
    parameters : list of dict
        ``[[parameters]]`` tables of the link values made parameters (``arms.parameters``).
    frames : dict
        ``{prefix + link: {"joint", "origin", "rotation"}}`` (see :func:`link_frames`).
    """

    joints: list
    bodies: list
    parameters: list
    frames: dict


def import_urdf(source, *, parent, origin=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), prefix="",
                base_dir=None, lock=None, parameters=None, balance_inertia=False, chain=None,
                hold=None) -> UrdfImport:
    """Import a URDF arm: joints, bodies, the link parameters and the link frames.

    Parameters
    ----------
    source, parent, origin, rpy, prefix, base_dir
        As for :func:`load_urdf`.
    lock : dict, optional
        URDF joint name -> value [m or rad] (None: 0): the joint becomes a fixed joint at that
        value (checked against its URDF range).  A mimic follower of a locked joint is locked
        with it.
    parameters : dict, optional
        URDF link name -> subset of ``("mass", "com", "inertia")``: those inertial values of the
        link become model parameters named ``<prefix><link>_mass`` [kg],
        ``<prefix><link>_com_x|y|z`` [m] (the COM in the URDF link frame) and
        ``<prefix><link>_ixx|iyy|izz|ixy|ixz|iyz`` [kg m^2] (about the COM, URDF link frame
        axes), with the URDF values as defaults; a link without ``<inertial>`` (a payload on a
        tool frame) defaults to zero.
    balance_inertia : bool, optional
        Repair a link inertia whose principal moments ``A <= B <= C`` break the triangle
        inequality ``A + B >= C`` (beyond :data:`TRIANGLE_RTOL`): raise ``A`` and ``B``
        equally until ``A + B = C``, principal axes kept.  Default: refuse it.
    chain : (str, str), optional
        ``(base link, tip link)``: the moving joints on the path between them are the arm's;
        every other moving joint is held (added to ``lock``) at ``hold[joint]`` where given,
        else at 0 clipped into its URDF range.  A mimic follower follows its leader.
    hold : dict, optional
        URDF joint name -> value [m or rad] of a joint off the chain.

    Returns
    -------
    UrdfImport

    Raises
    ------
    UrdfError
        As :func:`load_urdf`; also for a bad ``lock`` (unknown or fixed joint, a value outside
        the URDF range, a follower locked without its leader) or ``parameters`` entry.
    """
    origin, links, moving, frames = _prepare(source, parent, origin, rpy, prefix, base_dir, lock,
                                             balance_inertia, chain, hold)
    param_fields = _check_parameters(parameters, links, prefix)
    joints = []
    for (j, axis, p, R, jparent, root_level) in moving:
        d = {"name": prefix + j.name, "type": j.type, "axis": axis,
             "parent": jparent if root_level else prefix + jparent,
             "origin": _vec(p, origin, root_level)}
        if not _is_identity(R):
            d["rotation"] = R.tolist()
        if j.mimic is not None:
            d["mimic"] = {"joint": prefix + j.mimic[0], "multiplier": j.mimic[1],
                          "offset": j.mimic[2]}
        if j.limits:
            d["limits"] = dict(j.limits)
        joints.append(d)
    bodies, params = [], []
    for name, link in links.items():
        f = frames[name]
        fields = param_fields.get(name, ())
        if link.mass == 0.0 and not np.any(link.inertia) and not fields:
            continue
        if f.root_level and parent == "world":
            if fields:
                raise UrdfError(f"arms.parameters.{name}: the link is fixed to the world "
                                "(parent = \"world\"); its inertia has no effect on the dynamics")
            continue  # fixed to the world: no contribution to the dynamics
        stem = f"{prefix}{name}_"
        mass = float(link.mass)
        if "mass" in fields:
            params.append({"name": stem + "mass", "default": mass, "unit": "kg",
                           "doc": f"mass of URDF link {name!r}", "minimum": 0.0})
            mass = stem + "mass"
        com_local = f.p + f.R @ link.com
        if "com" in fields:
            for k, ax in enumerate(_COM):
                params.append({"name": f"{stem}com_{ax}", "default": float(link.com[k]),
                               "unit": "m", "doc": f"COM {ax} of URDF link {name!r} in its "
                                                  "frame"})
            com = [_affine(float(f.p[a]), [(float(f.R[a, k]), f"{stem}com_{_COM[k]}")
                                           for k in range(3)]) for a in range(3)]
        else:
            com = [float(v) for v in com_local]
        com = [_add(o, c) for o, c in zip(origin, com)] if f.root_level else com
        I_joint = _symmetric(f.R @ link.inertia @ f.R.T)
        if "inertia" in fields:
            for key, a, b in _INERTIA:
                params.append({"name": stem + key, "default": float(link.inertia[a, b]),
                               "unit": "kg*m^2", "doc": f"inertia {key} about the COM of URDF "
                                                        f"link {name!r}, link axes"})
            # I' = R I R^T: entry (a, b) = sum_kl R_ak R_bl I_kl, I_kl a parameter
            I_joint = [[_affine(0.0, _inertia_terms(f.R, a, b, stem)) for b in range(3)]
                       for a in range(3)]
        bodies.append({"joint": f.joint if f.root_level else prefix + f.joint,
                       "mass": mass, "com": com, "inertia": I_joint, "name": prefix + name})
    out_frames = {}
    for name in links:
        f = frames[name]
        out_frames[prefix + name] = {"joint": f.joint if f.root_level else prefix + f.joint,
                                     "origin": _vec(f.p, origin, f.root_level),
                                     "rotation": f.R.tolist()}
    return UrdfImport(joints, bodies, params, out_frames)


def _inertia_terms(R, a: int, b: int, stem: str) -> list:
    """Coefficients of the six inertia parameters in entry (a, b) of ``R I R^T``."""
    terms = []
    for key, k, l in _INERTIA:
        c = R[a, k] * R[b, l] + (R[a, l] * R[b, k] if k != l else 0.0)
        # snap round-off of a rotation's zeros, so an axis-aligned link gives short expressions
        terms.append((0.0 if abs(c) < 1e-15 else float(c), stem + key))
    return terms


def load_urdf(source, *, parent, origin=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), prefix="",
              base_dir=None, lock=None, balance_inertia=False, chain=None, hold=None):
    """Import a URDF arm as smic joint and body dicts, mounted on a frame of the description.

    Parameters
    ----------
    source : str or os.PathLike or bytes
        A URDF file path, or the URDF XML text itself (recognised by its first non-blank
        character ``<``).
    parent : str
        The smic joint frame the arm's root link is fixed to (``"world"`` for a fixed arm).
    origin : sequence of 3 (float or str), optional
        Root link origin in the ``parent`` frame [m]; numbers or expression strings over the
        model parameters (e.g. ``"h_b/2"``).
    rpy : sequence of 3 float, optional
        Root link orientation in the ``parent`` frame, URDF convention ``Rz Ry Rx`` [rad].
    prefix : str, optional
        Prepended to every URDF joint name (the coordinate names) and link name (body names).
    base_dir : str or os.PathLike, optional
        Directory a relative ``source`` path is resolved against (the TOML file's directory).
    lock : dict, optional
        Joints to fix, as for :func:`import_urdf`.
    balance_inertia : bool, optional
        Repair inertias that break the triangle inequality, as for :func:`import_urdf`.
    chain, hold : optional
        The arm as the path between two links, the other joints held, as for
        :func:`import_urdf`.

    Returns
    -------
    joints : list of dict
        One per revolute/continuous/prismatic URDF joint, parents first (depth-first in
        document order): ``name``, ``type`` (``"revolute"`` | ``"prismatic"``), ``axis``
        (``"x"`` ... ``"-z"``), ``parent``, ``origin`` (3, [m]) and, when it is not the
        identity, ``rotation`` (3x3 nested list): the smic joint frame in its parent frame;
        ``mimic`` (``{"joint", "multiplier", "offset"}``) for a ``<mimic>`` follower, ``limits``
        (``lower``, ``upper``, ``velocity``, ``effort``, those the URDF gives) for a ``<limit>``.
    bodies : list of dict
        One per link with mass or inertia: ``joint``, ``mass`` [kg], ``com`` (3, [m], joint
        frame), ``inertia`` (3x3 [kg m^2] about the COM, joint frame), ``name``.  Links behind
        fixed joints are bodies of the nearest moving ancestor joint (or of ``parent``).  With
        ``parent="world"`` the root link's (and its fixed children's) inertia is dropped: it is
        fixed to the world and adds nothing to the dynamics.

    Raises
    ------
    UrdfError
        (a ``ValueError``) for a URDF outside the supported subset or bad mount arguments; the
        message names the URDF element and attribute (or the ``arms.`` field) and the value.
    """
    imp = import_urdf(source, parent=parent, origin=origin, rpy=rpy, prefix=prefix,
                      base_dir=base_dir, lock=lock, balance_inertia=balance_inertia,
                      chain=chain, hold=hold)
    return imp.joints, imp.bodies


def link_frames(source, *, parent, origin=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), prefix="",
                base_dir=None, lock=None, balance_inertia=False, chain=None, hold=None):
    """Where every URDF link frame sits in the smic joint frames of :func:`load_urdf`.

    A point ``x`` given in link ``L``'s URDF frame is ``origin + rotation @ x`` in the smic
    frame ``joint`` (what ``[end_effector] link = ...`` does for you).

    Parameters
    ----------
    source, parent, origin, rpy, prefix, base_dir, lock, balance_inertia, chain, hold
        As for :func:`import_urdf` (the same mount gives the same frames).

    Returns
    -------
    dict
        ``{prefix + link name: {"joint": str, "origin": [3] (m; expressions for links on the
        mount frame if the mount origin has them), "rotation": 3x3 nested list}}``.
    """
    return import_urdf(source, parent=parent, origin=origin, rpy=rpy, prefix=prefix,
                       base_dir=base_dir, lock=lock, balance_inertia=balance_inertia,
                       chain=chain, hold=hold).frames
