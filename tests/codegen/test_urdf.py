"""URDF import (``smic_codegen.urdf``) checked against Pinocchio's own URDF parser.

The smic side is the recursive dynamics of ``smic_codegen.tree`` (CRBA, RNEA) on the joint and
body dicts :func:`load_urdf` returns; the oracle is ``pinocchio.buildModelFromUrdf`` with
``crba`` / ``nonLinearEffects`` / ``computeGeneralizedGravity`` and frame placements.  The test
arms in ``tests/data`` cover principal, negated, non-principal and non-unit axes, prismatic
joints, rotated joint and inertial origins, fixed-joint chains, massless links and a branch.
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "codegen"))

ca = pytest.importorskip("casadi")
from smic_codegen import tree as T
from smic_codegen.urdf import (
    UrdfError,
    _axis_frame,
    link_frames,
    load_urdf,
    rpy_matrix,
)

DATA = Path(__file__).resolve().parents[1] / "data"
ARMS = ["planar3", "spatial4", "gantry"]
GRAVITY = (0.0, 0.0, -9.81)  # Pinocchio's default
MOUNT = {"origin": (0.03, -0.02, 0.15), "rpy": (0.2, -0.1, 0.4)}
BASE = {"name": "y_b", "mass": 4.0, "com": (0.01, 0.02, -0.03), "inertia": (0.1, 0.12, 0.15)}


@pytest.fixture
def rng():
    return np.random.default_rng(20240508)


# --- smic side: the tree built from the dicts ------------------------------------------------

def _tree(joints, bodies):
    """``smic_codegen.tree.Tree`` from joint/body dicts of the description format."""
    tj = []
    for i, d in enumerate(joints):
        axis = d["axis"]
        tj.append(T.Joint(d["name"], i, ("R" if d["type"] == "revolute" else "P")
                          + axis[-1].upper(), -1.0 if axis.startswith("-") else 1.0,
                          None if d.get("parent", "world") == "world" else d["parent"],
                          tuple(d.get("origin", (0, 0, 0))), d.get("rotation")))
    tb = []
    for b in bodies:
        inertia = b["inertia"]
        if len(inertia) == 3 and not isinstance(inertia[0], (list, tuple)):
            inertia = np.diag(inertia).tolist()
        tb.append(T.Body(b["joint"], b["mass"], tuple(b["com"]), inertia))
    return T.Tree(tj, tb, GRAVITY)


def _smic_functions(joints, bodies):
    tree = _tree(joints, bodies)
    n = len(joints)
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    zero = ca.SX.zeros(n)
    return (tree, ca.Function("M", [q], [tree.mass_matrix(q, n)]),
            ca.Function("nle", [q, qd], [tree.rnea(q, qd, zero, n)]),
            ca.Function("G", [q], [tree.rnea(q, zero, zero, n)]), q)


def _base_joint():
    return ({"name": BASE["name"], "type": "prismatic", "axis": "z", "parent": "world",
             "origin": [0.0, 0.0, 0.0]},
            {"joint": BASE["name"], "mass": BASE["mass"], "com": list(BASE["com"]),
             "inertia": list(BASE["inertia"]), "name": "platform"})


def _smic_model(arm, mounted):
    path = DATA / f"{arm}.urdf"
    if not mounted:
        joints, bodies = load_urdf(path, parent="world")
        return joints, bodies
    joints, bodies = load_urdf(path, parent=BASE["name"], **MOUNT)
    bj, bb = _base_joint()
    return [bj] + joints, [bb] + bodies


# --- oracle: Pinocchio's parser --------------------------------------------------------------

def _mounted_xml(path):
    """The URDF with a prismatic (z) base link prepended and the arm on a fixed mount joint."""
    root = ET.parse(path).getroot()
    old_root = {ln.get("name") for ln in root.findall("link")} - {
        j.find("child").get("link") for j in root.findall("joint")}
    (old_root,) = old_root
    ix, iy, iz = BASE["inertia"]
    extra = f"""<robot>
      <link name="ground"/>
      <link name="platform"><inertial><origin xyz="{' '.join(map(str, BASE['com']))}"/>
        <mass value="{BASE['mass']}"/>
        <inertia ixx="{ix}" ixy="0" ixz="0" iyy="{iy}" iyz="0" izz="{iz}"/></inertial></link>
      <joint name="{BASE['name']}" type="prismatic"><parent link="ground"/>
        <child link="platform"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="mount" type="fixed"><parent link="platform"/><child link="{old_root}"/>
        <origin xyz="{' '.join(map(repr, MOUNT['origin']))}"
                rpy="{' '.join(map(repr, MOUNT['rpy']))}"/></joint>
    </robot>"""
    for i, el in enumerate(ET.fromstring(extra)):
        root.insert(i, el)
    return ET.tostring(root, encoding="unicode")


def _pin_model(arm, mounted):
    pin = pytest.importorskip("pinocchio")
    path = DATA / f"{arm}.urdf"
    model = pin.buildModelFromXML(_mounted_xml(path)) if mounted else \
        pin.buildModelFromUrdf(str(path))
    model.gravity.linear = np.array(GRAVITY)
    return pin, model


def _pin_config(model, joints, q, qd):
    """Pinocchio (q, v) for smic (q, qd), and the smic index of every Pinocchio velocity."""
    q_pin, v_pin = np.zeros(model.nq), np.zeros(model.nv)
    perm = np.zeros(model.nv, dtype=int)
    for i, d in enumerate(joints):
        jm = model.joints[model.getJointId(d["name"])]
        if jm.nq == 2:  # continuous joint: (cos, sin) in Pinocchio, one angle in smic
            q_pin[jm.idx_q:jm.idx_q + 2] = np.cos(q[i]), np.sin(q[i])
        else:
            q_pin[jm.idx_q] = q[i]
        v_pin[jm.idx_v] = qd[i]
        perm[jm.idx_v] = i
    return q_pin, v_pin, perm


# --- 1. dynamics vs Pinocchio ------------------------------------------------------------------

@pytest.mark.parametrize("mounted", [False, True], ids=["world", "flexible_base"])
@pytest.mark.parametrize("arm", ARMS)
def test_dynamics_match_pinocchio(arm, mounted, rng):
    joints, bodies = _smic_model(arm, mounted)
    pin, model = _pin_model(arm, mounted)
    assert model.nv == len(joints)
    _, M_f, nle_f, G_f, _ = _smic_functions(joints, bodies)
    data = model.createData()
    for _ in range(6):
        q, qd = rng.uniform(-2.0, 2.0, len(joints)), rng.uniform(-3.0, 3.0, len(joints))
        q_pin, v_pin, perm = _pin_config(model, joints, q, qd)
        M_pin = np.array(pin.crba(model, data, q_pin), copy=True)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T  # crba fills the upper triangle
        nle_pin = np.array(pin.nonLinearEffects(model, data, q_pin, v_pin), copy=True)
        G_pin = np.array(pin.computeGeneralizedGravity(model, data, q_pin), copy=True)
        M = np.array(M_f(q))[np.ix_(perm, perm)]
        nle = np.array(nle_f(q, qd)).ravel()[perm]
        G = np.array(G_f(q)).ravel()[perm]
        np.testing.assert_allclose(M, M_pin, rtol=0, atol=1e-10)
        np.testing.assert_allclose(nle, nle_pin, rtol=0, atol=1e-10)
        np.testing.assert_allclose(G, G_pin, rtol=0, atol=1e-10)
    assert np.abs(M_pin).max() > 1e-3 and np.abs(nle_pin).max() > 1e-2  # not vacuous


# --- 2. frame positions vs Pinocchio -----------------------------------------------------------

@pytest.mark.parametrize("mounted", [False, True], ids=["world", "flexible_base"])
@pytest.mark.parametrize("arm", ARMS)
def test_link_points_match_pinocchio(arm, mounted, rng):
    joints, bodies = _smic_model(arm, mounted)
    pin, model = _pin_model(arm, mounted)
    kw = dict(parent=BASE["name"], **MOUNT) if mounted else {"parent": "world"}
    frames = link_frames(DATA / f"{arm}.urdf", **kw)
    tree, *_, qs = _smic_functions(joints, bodies)
    point = {}
    x = ca.SX.sym("x", 3)
    for link, f in frames.items():
        local = ca.DM(f["origin"]) + ca.mtimes(ca.DM(f["rotation"]), x)
        world = local if f["joint"] == "world" else tree.point(qs, f["joint"], local)
        point[link] = ca.Function("p", [qs, x], [world])
    data = model.createData()
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, len(joints))
        q_pin, _, _ = _pin_config(model, joints, q, q)
        pin.forwardKinematics(model, data, q_pin)
        pin.updateFramePlacements(model, data)
        for link in frames:
            xl = rng.uniform(-0.3, 0.3, 3)  # a point of the link, in its URDF frame
            oMf = data.oMf[model.getFrameId(link)]
            expected = oMf.rotation @ xl + oMf.translation
            np.testing.assert_allclose(np.array(point[link](q, xl)).ravel(), expected,
                                       rtol=0, atol=1e-12, err_msg=link)


def test_end_effector_of_tool_link():
    """The tool (behind two fixed joints) moves with j4: its point depends on every joint."""
    joints, bodies = load_urdf(DATA / "spatial4.urdf", parent="world")
    f = link_frames(DATA / "spatial4.urdf", parent="world")["tool"]
    assert f["joint"] == "j4"
    tree = _tree(joints, bodies)
    q = ca.SX.sym("q", 4)
    p = tree.point(q, f["joint"], ca.DM(f["origin"]) + ca.mtimes(ca.DM(f["rotation"]),
                                                                  ca.DM([0.0, 0.0, 0.05])))
    J = np.array(ca.Function("J", [q], [ca.jacobian(p, q)])([0.3, -0.4, 0.5, 0.6]))
    assert np.all(np.linalg.norm(J, axis=0) > 1e-3)


def _spec_dict(arm, ee_link, ee_point):
    """A ModelSpec dict: the URDF arm on a 1-DOF flexible (z) base, mount height a parameter."""
    frames = link_frames(DATA / f"{arm}.urdf", parent=BASE["name"], **MOUNT)
    f = frames[ee_link]
    point = (np.array(f["origin"]) + np.array(f["rotation"]) @ ee_point).tolist()
    return {
        "name": f"{arm}_on_base",
        "parameters": [{"name": "g", "default": -GRAVITY[2]}, {"name": "k", "default": 1e4},
                       {"name": "m_p", "default": BASE["mass"]},
                       {"name": "h", "default": MOUNT["origin"][2]}],
        "joints": [{"name": BASE["name"], "type": "prismatic", "axis": "z"}],
        "bodies": [{"joint": BASE["name"], "mass": "m_p", "com": list(BASE["com"]),
                    "inertia": list(BASE["inertia"])}],
        "flexible": {"coordinates": [BASE["name"]],
                     "springs": [{"coordinate": BASE["name"], "stiffness": ["k"]}]},
        "arms": [{"urdf": f"{arm}.urdf", "parent": BASE["name"],
                  "origin": [*MOUNT["origin"][:2], "h"], "rpy": list(MOUNT["rpy"])}],
        "end_effector": {"joint": f["joint"], "point": point, "axes": ["x", "y", "z"]},
        "task": [{"name": "x_e", "expr": "ee.x"}, {"name": "z_e", "expr": "ee.z"}],
    }


@pytest.mark.parametrize("arm, ee_link", [("spatial4", "tool"), ("gantry", "arm")])
def test_spec_description_matches_pinocchio(arm, ee_link, rng):
    """Through the description format: ``[[arms]]`` -> SpecDescription.tree -> CRBA/RNEA."""
    spec_mod = pytest.importorskip("smic_codegen.spec")
    spec_model = pytest.importorskip("smic_codegen.spec_model")
    ee_point = np.array([0.02, -0.01, 0.05])
    spec = spec_mod.ModelSpec.from_dict(_spec_dict(arm, ee_link, ee_point), base_dir=DATA)
    desc = spec_model.SpecDescription(spec)
    P = {p.name: p.default for p in spec.parameters}
    tree = desc.tree(P)
    n = desc.nq
    q, qd, zero = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.zeros(n)
    f = ca.Function("f", [q, qd], [tree.mass_matrix(q, n), tree.rnea(q, qd, zero, n),
                                   desc.end_effector(q, P)])
    pin, model = _pin_model(arm, True)
    data = model.createData()
    names = [{"name": c.name} for c in desc.coordinates]
    assert [c["name"] for c in names] == [BASE["name"]] + [
        j["name"] for j in load_urdf(DATA / f"{arm}.urdf", parent="world")[0]]
    for _ in range(4):
        qv, qdv = rng.uniform(-2.0, 2.0, n), rng.uniform(-3.0, 3.0, n)
        q_pin, v_pin, perm = _pin_config(model, names, qv, qdv)
        M, nle, pe = (np.array(x) for x in f(qv, qdv))
        M_pin = np.array(pin.crba(model, data, q_pin), copy=True)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        nle_pin = np.array(pin.nonLinearEffects(model, data, q_pin, v_pin), copy=True)
        np.testing.assert_allclose(M[np.ix_(perm, perm)], M_pin, rtol=0, atol=1e-10)
        np.testing.assert_allclose(nle.ravel()[perm], nle_pin, rtol=0, atol=1e-10)
        pin.framesForwardKinematics(model, data, q_pin)
        oMf = data.oMf[model.getFrameId(ee_link)]
        np.testing.assert_allclose(pe.ravel(), oMf.rotation @ ee_point + oMf.translation,
                                   rtol=0, atol=1e-12)


# --- format of the output ----------------------------------------------------------------------

def test_planar_arm_dicts():
    joints, bodies = load_urdf(DATA / "planar3.urdf", parent="phi_b", origin=(0, 0, 0.1))
    assert [j["name"] for j in joints] == ["theta1", "theta2", "theta3"]
    assert [j["parent"] for j in joints] == ["phi_b", "theta1", "theta2"]
    assert all(j["type"] == "revolute" and j["axis"] == "z" for j in joints)  # continuous too
    assert all("rotation" not in j for j in joints)
    np.testing.assert_allclose(joints[0]["origin"], [0, 0, 0.2])
    np.testing.assert_allclose(joints[1]["origin"], [0.5, 0, 0])
    assert [b["name"] for b in bodies] == ["base", "link1", "link2", "link3"]
    assert bodies[0]["joint"] == "phi_b"
    np.testing.assert_allclose(bodies[0]["com"], [0, 0, 0.15])
    np.testing.assert_allclose(bodies[2]["inertia"], [[0.0008, 0.0001, 0], [0.0001, 0.014, 0],
                                                      [0, 0, 0.0145]])


def test_non_principal_axis_frame():
    joints, _ = load_urdf(DATA / "spatial4.urdf", parent="world")
    j3 = {j["name"]: j for j in joints}["j3"]
    assert j3["axis"] == "z"  # 0 0.6 0.8 is nearest to +z
    R_urdf = rpy_matrix((0.1, 0.2, -0.1))
    # the smic joint axis (z of the smic frame) is the URDF axis in the URDF parent frame
    # (j2's smic frame is the URDF upper_arm frame: -y is principal)
    np.testing.assert_allclose(np.array(j3["rotation"])[:, 2], R_urdf @ [0, 0.6, 0.8],
                               atol=1e-15)
    rng = np.random.default_rng(3)
    for a in [*rng.normal(size=(20, 3)), (0, 0.6, 0.8), (-1, 1e-3, 0), (0, 0, -1)]:
        a = np.asarray(a, float) / np.linalg.norm(a)
        name, C = _axis_frame(a)
        e = np.zeros(3)
        e["xyz".index(name[-1])] = -1.0 if name.startswith("-") else 1.0
        if C is None:
            np.testing.assert_array_equal(e, a)
            continue
        np.testing.assert_allclose(C @ e, a, atol=1e-15)
        np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(C) > 0 and e @ a >= 1 / np.sqrt(3) - 1e-15


def test_prefix_order_and_world_mount():
    joints, bodies = load_urdf(DATA / "gantry.urdf", parent="world", prefix="g_")
    assert [j["name"] for j in joints] == ["g_x_carriage", "g_s_slide", "g_r_arm", "g_r_side"]
    assert [j["parent"] for j in joints] == ["world", "g_x_carriage", "g_s_slide", "world"]
    assert [j["type"] for j in joints] == ["prismatic", "prismatic", "revolute", "revolute"]
    # frame and side_mount are fixed to the world: no bodies
    assert [b["name"] for b in bodies] == ["g_carriage", "g_slider", "g_arm", "g_side_arm"]
    # depth-first in document order even when the document lists children first
    text = """<robot name="r"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
      <joint name="bc" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
      </joint>
      <joint name="ad" type="revolute"><parent link="a"/><child link="d"/></joint>
      <joint name="ab" type="prismatic"><parent link="a"/><child link="b"/></joint></robot>"""
    joints, bodies = load_urdf(text, parent="world")
    assert [j["name"] for j in joints] == ["ad", "ab", "bc"]
    assert joints[0]["axis"] == "x" and bodies == []  # URDF default axis; massless links


def test_source_forms_and_expression_mount(tmp_path):
    path = DATA / "spatial4.urdf"
    ref = load_urdf(path, parent="z_b")
    assert load_urdf(str(path), parent="z_b") == ref
    assert load_urdf(path.read_text(), parent="z_b") == ref
    assert load_urdf(path.read_bytes(), parent="z_b") == ref
    assert load_urdf("spatial4.urdf", parent="z_b", base_dir=DATA) == ref
    joints, bodies = load_urdf(path, parent="z_b", origin=(0, "-a", "h/2"))
    assert joints[0]["origin"] == [0.0, "-a", "(h/2) + 0.12"]
    assert joints[1]["origin"] == [0.0, 0.03, 0.1]  # not on the mount frame: numbers
    assert bodies[0]["com"][1] == "-a" and bodies[0]["com"][2] == "(h/2) + 0.04"
    joints, _ = load_urdf(path, parent="z_b", origin=(0, 0, "h"), rpy=(np.pi, 0, 0))
    assert joints[0]["origin"][2].startswith("(h) - 0.12")


def test_inertias_are_exactly_symmetric():
    for arm in ARMS:
        for b in load_urdf(DATA / f"{arm}.urdf", parent="y_b", **MOUNT)[1]:
            I = np.array(b["inertia"])
            assert np.array_equal(I, I.T), b["name"]
            assert np.linalg.eigvalsh(I)[0] > 0


def test_point_mass_and_massless_links():
    text = """<robot name="r"><link name="a"/>
      <link name="b"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
        <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
      <joint name="ab" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>
      </joint></robot>"""
    _, bodies = load_urdf(text, parent="world")
    assert bodies == [{"joint": "ab", "mass": 0.5, "com": [0.1, 0.0, 0.0],
                       "inertia": [[0.0] * 3] * 3, "name": "b"}]


# --- 3. errors ---------------------------------------------------------------------------------

LINK = """<link name="{n}"><inertial><mass value="1"/>
  <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"""


def _robot(*parts):
    return "<robot name='r'>" + "".join(parts) + "</robot>"


def _joint(name, parent, child, jtype="revolute", inner='<axis xyz="0 0 1"/>'):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/>{inner}</joint>')


def _inertial_link(name, mass="1", inertia=("1", "0", "0", "1", "0", "1")):
    ixx, ixy, ixz, iyy, iyz, izz = inertia
    return (f'<link name="{name}"><inertial><mass value="{mass}"/><inertia ixx="{ixx}" '
            f'ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/></inertial></link>')


A, B, C = (LINK.format(n=n) for n in "abc")
BAD_URDF = {
    "floating": (_robot(A, B, _joint("fb", "a", "b", "floating")), 'joint "fb" type=\'floating\''),
    "planar": (_robot(A, B, _joint("pl", "a", "b", "planar")), "planar joints are not supported"),
    "unknown_type": (_robot(A, B, _joint("s", "a", "b", "spherical")), "allowed types are"),
    "mimic_unknown_leader": (_robot(A, B, C, _joint("ab", "a", "b"), _joint(
        "bc", "a", "c", inner='<mimic joint="xy"/>')), 'joint "bc" <mimic joint="xy">: no joint'),
    "mimic_of_fixed": (_robot(A, B, C, _joint("ab", "a", "b", "fixed"), _joint(
        "bc", "a", "c", inner='<mimic joint="ab"/>')), "that joint is fixed"),
    "mimic_cycle": (_robot(A, B, C, _joint("ab", "a", "b", inner='<mimic joint="bc"/>'), _joint(
        "bc", "a", "c", inner='<mimic joint="ab"/>')), "the mimic joints form a cycle"),
    "mimic_bad_multiplier": (_robot(A, B, C, _joint("ab", "a", "b"), _joint(
        "bc", "a", "c", inner='<mimic joint="ab" multiplier="x"/>')),
        'joint "bc" <mimic multiplier=...>'),
    "limit_reversed": (_robot(A, B, _joint("ab", "a", "b", inner='<limit lower="1" upper="0"/>')),
                       "lower = 1.0 > upper = 0.0"),
    "limit_negative_effort": (_robot(A, B, _joint("ab", "a", "b", inner='<limit effort="-1"/>')),
                              '<limit effort=...>: got -1.0; must be >= 0'),
    "several_roots": (_robot(A, B, C, _joint("ab", "a", "b")), "several root links (a, c)"),
    "two_parents": (_robot(A, B, C, _joint("ab", "a", "b"), _joint("cb", "c", "b")),
                    'joint "cb" <child link="b">: the link already is the child of joint "ab"'),
    "no_root": (_robot(A, B, _joint("ab", "a", "b"), _joint("ba", "b", "a")), "no root link"),
    "detached_loop": (_robot(A, B, C, _joint("bc", "b", "c"), _joint("cb", "c", "b")),
                      "links b, c are not connected to the root link \"a\""),
    "missing_child": (_robot(A, _joint("ab", "a", "b")),
                      'joint "ab" <child link="b">: no <link> of that name'),
    "missing_parent": (_robot(B, _joint("ab", "a", "b")), '<parent link="a">: no <link>'),
    "nan_origin": (_robot(A, B, _joint("ab", "a", "b", inner='<origin xyz="0 nan 0"/>')),
                   'joint "ab" <origin xyz=...>: got \'0 nan 0\'; every number must be finite'),
    "inf_rpy": (_robot(A, B, _joint("ab", "a", "b", inner='<origin rpy="0 0 inf"/>')),
                "<origin rpy=...>: got '0 0 inf'"),
    "short_xyz": (_robot(A, B, _joint("ab", "a", "b", inner='<origin xyz="1 2"/>')),
                  "expected 3 numbers"),
    "text_number": (_robot(A, B, _joint("ab", "a", "b", inner='<axis xyz="0 0 one"/>')),
                    "<axis xyz=...>: got '0 0 one', which is not 3 numbers"),
    "zero_axis": (_robot(A, B, _joint("ab", "a", "b", inner='<axis xyz="0 0 0"/>')),
                  'joint "ab" <axis xyz=...>: got \'0 0 0\', a zero axis'),
    "negative_mass": (_robot(A, _inertial_link("b", mass="-1"), _joint("ab", "a", "b")),
                      'link "b" <inertial> <mass value=...>: got -1.0; the mass must be >= 0'),
    "nan_mass": (_robot(A, _inertial_link("b", mass="nan"), _joint("ab", "a", "b")),
                 "<mass value=...>: got 'nan'"),
    "indefinite_inertia": (_robot(A, _inertial_link("b", inertia=("1", "2", "0", "1", "0", "1")),
                                  _joint("ab", "a", "b")),
                           ('link "b" <inertial> <inertia ixx..izz=...>: the inertia matrix is '
                           "not positive definite")),
    "singular_inertia": (_robot(A, _inertial_link("b", inertia=("0", "0", "0", "1", "0", "1")),
                                _joint("ab", "a", "b")), "not positive definite"),
    "missing_izz": (_robot(A, '<link name="b"><inertial><mass value="1"/><inertia ixx="1" '
                              'ixy="0" ixz="0" iyy="1" iyz="0"/></inertial></link>',
                           _joint("ab", "a", "b")), "<inertia izz=...>: missing attribute"),
    "no_inertia": (_robot(A, '<link name="b"><inertial><mass value="1"/></inertial></link>',
                          _joint("ab", "a", "b")), 'link "b" <inertial>: missing <inertia'),
    "duplicate_link": (_robot(A, A), 'URDF <link name="a">: duplicate link name'),
    "duplicate_joint": (_robot(A, B, C, _joint("j", "a", "b"), _joint("j", "a", "c")),
                        'URDF <joint name="j">: duplicate joint name'),
    "not_robot": ("<model><link name='a'/></model>", "the root element is <model>"),
    "bad_xml": ("<robot><link name='a'></robot>", "not well-formed XML"),
    "no_links": ("<robot name='r'/>", "no <link> elements"),
}


@pytest.mark.parametrize("case", sorted(BAD_URDF))
def test_bad_urdf_is_rejected(case):
    text, fragment = BAD_URDF[case]
    with pytest.raises(UrdfError) as exc:
        load_urdf(text, parent="world")
    assert fragment in str(exc.value)
    assert isinstance(exc.value, ValueError)


@pytest.mark.parametrize("kwargs, fragment", [
    ({"parent": ""}, "arms.parent: got ''"),
    ({"parent": 3}, "arms.parent: got 3"),
    ({"parent": "y_b", "origin": (0, 0)}, "arms.origin: got [0, 0]; expected 3"),
    ({"parent": "y_b", "origin": (0, float("nan"), 0)}, "arms.origin[1]: got nan"),
    ({"parent": "y_b", "origin": (0, True, 0)}, "arms.origin[1]: got True"),
    ({"parent": "y_b", "rpy": (0, 0, float("inf"))}, "arms.rpy: got [0.0, 0.0, inf]"),
    ({"parent": "y_b", "rpy": "abc"}, "arms.rpy: got 'abc'"),
    ({"parent": "y_b", "prefix": None}, "arms.prefix: got None"),
])
def test_bad_mount_is_rejected(kwargs, fragment):
    with pytest.raises(UrdfError) as exc:
        load_urdf(DATA / "planar3.urdf", **kwargs)
    assert fragment in str(exc.value)


def _thin_link(ixx, iyy, izz, rpy="0 0 0"):
    """A link whose inertia (about its COM, rotated by ``rpy``) is diag(ixx, iyy, izz)."""
    return (f'<link name="b"><inertial><origin rpy="{rpy}"/><mass value="1"/><inertia '
            f'ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>')


def test_triangle_inequality_is_checked():
    # positive definite, but no rigid body has 0.01 + 0.01 < 0.05 (imported before issue 22)
    bad = _robot(A, _thin_link(0.01, 0.01, 0.05), _joint("ab", "a", "b"))
    with pytest.raises(UrdfError) as exc:
        load_urdf(bad, parent="y_b")
    msg = str(exc.value)
    assert 'link "b" <inertial>' in msg and "triangle inequality" in msg
    assert "balance_inertia = true" in msg
    # a lamina has A + B = C; printed with 4 digits it may fall short by rounding: accepted
    load_urdf(_robot(A, _thin_link(0.01, 0.02, 0.030002), _joint("ab", "a", "b")), parent="y_b")


def test_balance_inertia_raises_the_two_smaller_moments():
    from smic_codegen.urdf import TRIANGLE_RTOL

    bad = _robot(A, _thin_link(0.01, 0.02, 0.05, rpy="0.3 -0.2 0.7"), _joint("ab", "a", "b"))
    _, bodies = load_urdf(bad, parent="y_b", balance_inertia=True)
    I = np.array(bodies[-1]["inertia"])
    R = rpy_matrix((0.3, -0.2, 0.7))
    # principal axes kept, A and B raised by (0.05 - 0.01 - 0.02) / 2 each
    np.testing.assert_allclose(R.T @ I @ R, np.diag([0.02, 0.03, 0.05]), atol=1e-15)
    good = _robot(A, _thin_link(0.01, 0.02, 0.03 * (1 + TRIANGLE_RTOL / 2)),
                  _joint("ab", "a", "b"))
    assert load_urdf(good, parent="y_b", balance_inertia=True) == load_urdf(good, parent="y_b")


def test_balance_inertia_in_a_description():
    from smic_codegen.spec import ModelSpec, SpecError

    bad = _robot(A, _thin_link(0.01, 0.01, 0.05), _joint("ab", "a", "b"))
    d = {"name": "tri", "joints": [{"name": "y_b", "type": "prismatic", "axis": "z"}],
         "bodies": [{"joint": "y_b", "mass": 1.0, "inertia": [0.1, 0.1, 0.1]}],
         "flexible": {"coordinates": ["y_b"], "springs": [{"coordinate": "y_b",
                                                            "stiffness": [100.0]}]},
         "arms": [{"urdf_text": bad, "parent": "y_b"}],
         "end_effector": {"joint": "ab", "point": [0.1, 0, 0], "axes": ["x"]},
         "task": [{"name": "x_e", "expr": "ee.x"}]}
    with pytest.raises(SpecError, match=r'arms\[0\]: URDF link "b" .*triangle inequality'):
        ModelSpec.from_dict(d)
    d["arms"][0]["balance_inertia"] = "yes"
    with pytest.raises(SpecError, match=r"arms\[0\]\.balance_inertia = 'yes': expected true"):
        ModelSpec.from_dict(d)
    d["arms"][0]["balance_inertia"] = True
    spec = ModelSpec.from_dict(d)
    assert ModelSpec.from_toml(spec.to_toml()) == spec
    assert np.allclose(np.diag(spec.all_bodies[-1].inertia), [0.025, 0.025, 0.05])
    del d["arms"][0]["balance_inertia"]  # left out: the description's dict has no such key
    d["arms"][0]["urdf_text"] = _robot(A, _thin_link(0.02, 0.03, 0.05), _joint("ab", "a", "b"))
    assert "balance_inertia" not in ModelSpec.from_dict(d).to_dict()["arms"][0]


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-8-sig"])
def test_urdf_files_in_other_encodings(tmp_path, encoding):
    # the XML parser reads the byte-order mark / encoding (a UTF-16 file gave "ValueError:
    # embedded null byte" or a UnicodeDecodeError before issue 22)
    text = (DATA / "planar3.urdf").read_text()
    path = tmp_path / "arm.urdf"
    path.write_bytes(text.encode(encoding))
    want = load_urdf(DATA / "planar3.urdf", parent="world")
    assert load_urdf(path, parent="world") == want
    assert load_urdf(path.read_bytes(), parent="world") == want


@pytest.mark.parametrize("data", [
    (DATA / "planar3.urdf").read_text().replace("planar3", "plan\xe9r3").encode("latin-1"),
    b"\x00\x01\x02 not XML at all", b"\x89PNG\r\n\x1a\n\x00\x00",
    b'<?xml version="1.0" encoding="no-such-codec"?><robot/>',
])
def test_undecodable_urdf_file_is_a_clear_error(tmp_path, data):
    path = tmp_path / "arm.urdf"
    path.write_bytes(data)
    for source in (path, data):
        with pytest.raises(UrdfError) as exc:
            load_urdf(source, parent="world")
        where = "arm.urdf" if source is path else "URDF text"
        assert where in str(exc.value) and ("XML" in str(exc.value))


def test_missing_file(tmp_path):
    with pytest.raises(UrdfError, match="cannot read .*nope.urdf"):
        load_urdf("nope.urdf", parent="world", base_dir=tmp_path)


# --- 4. end to end: URDF -> ModelSpec -> generated C -> compiled library vs Pinocchio ----------

def test_compiled_urdf_model_matches_pinocchio(rng, tmp_path, monkeypatch):
    """The spatial arm mounted on the flexible base, compiled at run time by smic.compile_model
    and evaluated through the loaded library, against Pinocchio's parser of the same robot."""
    smic = pytest.importorskip("smic")
    monkeypatch.setenv("SMIC_CACHE_DIR", str(tmp_path / "cache"))
    ix, iy, iz = BASE["inertia"]
    spec = {
        "name": "urdf_e2e", "gravity": [0, 0, "-g"],
        "parameters": [{"name": "g", "default": 9.81, "unit": "m/s^2"},
                       {"name": "k", "default": 1000.0, "unit": "N/m", "minimum": 0.0}],
        "joints": [{"name": BASE["name"], "type": "prismatic", "axis": "z"}],
        "bodies": [{"joint": BASE["name"], "mass": BASE["mass"], "com": list(BASE["com"]),
                    "inertia": [ix, iy, iz], "name": "platform"}],
        "flexible": {"coordinates": [BASE["name"]],
                     "springs": [{"coordinate": BASE["name"], "stiffness": ["k"]}]},
        "arms": [{"urdf": str(DATA / "spatial4.urdf"), "parent": BASE["name"],
                  "origin": list(MOUNT["origin"]), "rpy": list(MOUNT["rpy"])}],
        "end_effector": {"joint": "j4", "point": [0.05, 0, 0], "axes": ["x", "y", "z"]},
        "task": [{"name": "x_e", "expr": "ee.x", "unit": "m"},
                 {"name": "z_e", "expr": "ee.z", "unit": "m"}],
    }
    m = smic.compile_model(spec)
    assert not m.builtin and m.coordinates[0] == BASE["name"]
    joints, _ = _smic_model("spatial4", True)
    assert m.coordinates == tuple(d["name"] for d in joints)
    pin, model = _pin_model("spatial4", True)
    data = model.createData()
    for _ in range(10):
        q, qd = rng.uniform(-2.0, 2.0, m.nq), rng.uniform(-3.0, 3.0, m.nq)
        q_pin, v_pin, perm = _pin_config(model, joints, q, qd)
        M_pin = np.array(pin.crba(model, data, q_pin), copy=True)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        nle_pin = np.array(pin.nonLinearEffects(model, data, q_pin, v_pin), copy=True)
        np.testing.assert_allclose(m.mass_matrix(q)[np.ix_(perm, perm)], M_pin, rtol=0, atol=1e-10)
        np.testing.assert_allclose(m.nonlinear_effects(q, qd)[perm], nle_pin, rtol=0, atol=1e-10)


# --- 4. limits, lock, mimic of the import ------------------------------------------------------

def test_limits_are_read_and_a_continuous_joint_has_no_position_range():
    text = _robot(A, B, C, _joint("ab", "a", "b", inner='<axis xyz="0 0 1"/><limit lower="-1" '
                                                      'upper="2" velocity="3" effort="4"/>'),
                  _joint("bc", "b", "c", "continuous",
                         inner='<limit lower="-1" upper="1" velocity="5"/>'))
    joints, _ = load_urdf(text, parent="world")
    assert joints[0]["limits"] == {"lower": -1.0, "upper": 2.0, "velocity": 3.0, "effort": 4.0}
    assert joints[1]["limits"] == {"velocity": 5.0}  # the URDF spec ignores lower/upper here


@pytest.mark.parametrize("lock, fragment", [
    ({"xx": 0.0}, "arms.lock: 'xx' is not a joint of the URDF"),
    ({"ab": 3.0}, "arms.lock.ab: 3.0 is outside the URDF joint range [-1.0, 2.0]"),
    ({"bc": 0.0}, "arms.lock: 'bc' follows 'ab' (<mimic>); lock 'ab'"),
    ({"ab": 0.5, "bc": 0.1}, "arms.lock.bc: got 0.1, but the joint follows 'ab'"),
])
def test_bad_lock_is_rejected(lock, fragment):
    text = _robot(A, B, C, _joint("ab", "a", "b", inner='<axis xyz="0 0 1"/><limit lower="-1" '
                                                      'upper="2"/>'),
                  _joint("bc", "a", "c", inner='<mimic joint="ab" multiplier="2"/>'))
    with pytest.raises(UrdfError, match=None) as exc:
        load_urdf(text, parent="world", lock=lock)
    assert fragment in str(exc.value)


def test_lock_of_a_leader_locks_its_follower_at_the_mimic_value():
    """A locked revolute joint's motion goes into the origin: the child frame is Rot(z, v)."""
    text = _robot(A, B, C, _joint("ab", "a", "b", inner='<axis xyz="0 0 1"/>'),
                  _joint("bc", "a", "c", inner='<axis xyz="0 0 1"/><mimic joint="ab" '
                                               'multiplier="2" offset="0.1"/>'))
    joints, _ = load_urdf(text, parent="world")
    assert joints[1]["mimic"] == {"joint": "ab", "multiplier": 2.0, "offset": 0.1}
    frames = link_frames(text, parent="world", lock={"ab": 0.3})
    assert load_urdf(text, parent="world", lock={"ab": 0.3})[0] == []  # no coordinate left
    np.testing.assert_allclose(frames["c"]["rotation"], rpy_matrix((0, 0, 2 * 0.3 + 0.1)),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(frames["b"]["rotation"], rpy_matrix((0, 0, 0.3)), rtol=0,
                               atol=1e-15)


# --- tolerant where Pinocchio is: negligible indefinite inertias, <mimic> on a fixed joint -------

def test_a_negligible_indefinite_inertia_is_a_point_mass_with_a_warning():
    from smic_codegen.urdf import UrdfWarning

    dust = ("-3.5e-8", "0", "0", "3.5e-8", "0", "9e-8")  # TIAGo's antennas: +-3.5e-8 kg m^2
    text = _robot(A, B, _inertial_link("c", mass="1e-6", inertia=dust),
                  _joint("ab", "a", "b"), _joint("bc", "b", "c", "fixed"))
    with pytest.warns(UrdfWarning, match=r"URDF link 'c': its inertia .* not positive definite "
                                         r"but negligible .*: taken as a point mass of 1e-06 kg"):
        joints, bodies = load_urdf(text, parent="world")
    point = _robot(A, B, _inertial_link("c", mass="1e-6", inertia=("0",) * 6),
                   _joint("ab", "a", "b"), _joint("bc", "b", "c", "fixed"))
    assert (joints, bodies) == load_urdf(point, parent="world")
    # the same inertia on a robot of the same scale is no dust: still refused
    small = _robot(_inertial_link("a", inertia=("1e-7", "0", "0", "1e-7", "0", "1e-7")),
                   _inertial_link("c", mass="1e-6", inertia=dust), _joint("ac", "a", "c"))
    with pytest.raises(UrdfError, match='link "c" .*not positive definite'):
        load_urdf(small, parent="world")


def test_a_mimic_on_a_fixed_joint_is_ignored_with_a_warning():
    from smic_codegen.urdf import UrdfWarning

    parts = (A, B, C, _joint("ab", "a", "b"))
    tagged = _robot(*parts, _joint("bc", "b", "c", "fixed", inner='<mimic joint="ab"/>'))
    with pytest.warns(UrdfWarning, match=r'URDF joint "bc" <mimic joint="ab">: ignored, a fixed '
                                         "joint has no coordinate"):
        got = load_urdf(tagged, parent="world")
    assert got == load_urdf(_robot(*parts, _joint("bc", "b", "c", "fixed")), parent="world")


@pytest.mark.parametrize("urdf, warned", [
    ("robots/tiago_description/robots/tiago.urdf", {"base_antenna_left_link",
                                                     "base_antenna_right_link"}),
    ("robots/talos_data/robots/talos_left_arm.urdf", {"gripper_left_inner_double_joint"}),
])
def test_published_robots_refused_before_now_import(urdf, warned):
    """TIAGo (two 1 mg antennas with indefinite inertias) and Talos (<mimic> on fixed gripper
    joints) were refused as shipped; Pinocchio loads them, and so does smic, saying what it
    repaired or ignored."""
    from smic_codegen.urdf import UrdfWarning, package_file

    pytest.importorskip("pinocchio")
    path = package_file("example-robot-data", urdf)
    with pytest.warns(UrdfWarning) as record:
        joints, _ = load_urdf(path, parent="world")
    said = " ".join(str(w.message) for w in record)
    assert all(name in said for name in warned) and joints


def test_an_arm_by_chain_holds_the_other_joints():
    """``chain``: the path's joints are the arm's; the branch is held at ``hold`` (else 0
    clipped into its range), exactly as an explicit ``lock``."""
    text = _robot(A, B, C, LINK.format(n="d"),
                  _joint("ab", "a", "b"), _joint("bc", "b", "c"),
                  _joint("bd", "b", "d", inner='<axis xyz="0 0 1"/><limit lower="0.2" '
                                               'upper="1"/>'))
    joints, bodies = load_urdf(text, parent="world", chain=("a", "c"))
    assert [j["name"] for j in joints] == ["ab", "bc"]
    assert (joints, bodies) == load_urdf(text, parent="world", lock={"bd": 0.2})  # clipped
    held = load_urdf(text, parent="world", chain=("a", "c"), hold={"bd": 0.7})
    assert held == load_urdf(text, parent="world", lock={"bd": 0.7})
    for chain, hold, fragment in [
            (("a", "x"), {}, "arms.chain: tip link 'x' is not a link of the URDF"),
            (("c", "a"), {}, "the tip link 'a' is not below the base link 'c'"),
            (("a", "c"), {"bc": 0.1}, "arms.hold.bc: the joint is on the chain"),
            (("a", "c"), {"zz": 0.1}, "arms.hold: 'zz' is not a moving joint")]:
        with pytest.raises(UrdfError, match=None) as exc:
            load_urdf(text, parent="world", chain=chain, hold=hold)
        assert fragment in str(exc.value)
