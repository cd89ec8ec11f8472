"""Published robots (example-robot-data URDFs, unmodified) on a flexible base, against Pinocchio.

The descriptions are ``docs/examples/ur5_on_flexible_base.toml`` and
``panda_on_flexible_base.toml``.  The smic side is the description's own kinematic tree
(``SpecDescription.tree``: CRBA, RNEA, frames; what the generator emits) at the parameter
defaults; the oracle is Pinocchio on the same URDF file, with the description's base joints and
bodies written as URDF in front of it (``_pin_model``):

* dynamics ``M``, ``C q' + G``, ``G`` and every link placement, to 1e-10 relative;
* the Panda's fingers: following (``<mimic>``) against Pinocchio's own mimic joints, locked
  (``arms.lock``) against ``pinocchio.buildReducedModel``;
* the orientation rows ``ee.roll/pitch/yaw``: values against ``matrixToRpy`` of the frame
  placement, the Jacobian against ``computeFrameJacobian`` mapped to roll/pitch/yaw rates, and
  ``J' q'`` against a central difference of those rates (positions: against
  ``getFrameClassicalAcceleration``);
* a link's inertial values as parameters (``arms.parameters``) against Pinocchio on the URDF
  with that link's inertial element rewritten.

Cost: no code generation except one compile of the Panda example (cached per session).
"""

from __future__ import annotations

import dataclasses
import re
import warnings
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

ca = pytest.importorskip("casadi")
pin = pytest.importorskip("pinocchio")
try:
    metadata.distribution("example-robot-data")
except metadata.PackageNotFoundError:  # pragma: no cover - a test dependency
    pytest.skip("example-robot-data is not installed", allow_module_level=True)

from smic_codegen.expressions import evaluate  # noqa: E402
from smic_codegen.spec import ModelSpec  # noqa: E402
from smic_codegen.spec_model import SpecDescription  # noqa: E402
from smic_codegen.urdf import link_frames, package_file  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"
UR5 = EXAMPLES / "ur5_on_flexible_base.toml"
PANDA = EXAMPLES / "panda_on_flexible_base.toml"
TOL = 1e-10  # relative to the largest entry


@pytest.fixture
def rng():
    return np.random.default_rng(20250613)


def _spec(path, **arm_changes):
    """The example description, with its arm's fields changed (``lock={}``, ...)."""
    spec = ModelSpec.from_toml(path)
    if not arm_changes:
        return spec
    arm = dataclasses.replace(spec.arms[0], **arm_changes)
    return dataclasses.replace(spec, arms=(arm,))


def _defaults(spec, values=None):
    return {**{p.name: p.default for p in spec.all_parameters}, **(values or {})}


# --- smic side ---------------------------------------------------------------------------------

class _Smic:
    """M, nle, G, frames and the task of a description at numeric parameter values."""

    def __init__(self, spec, values=None):
        self.spec = spec
        P = _defaults(spec, values)
        d = SpecDescription(spec)
        self.tree = d.tree(P)
        n = d.nq
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        z = ca.SX.zeros(n)
        self.q, self.n = q, n
        self.M = ca.Function("M", [q], [self.tree.mass_matrix(q, n)])
        self.nle = ca.Function("nle", [q, qd], [self.tree.rnea(q, qd, z, n)])
        self.G = ca.Function("G", [q], [self.tree.rnea(q, z, z, n)])
        xt = d.task(q, P)
        J = ca.jacobian(xt, q)
        self.task = ca.Function("task", [q], [xt])
        self.J = ca.Function("J", [q], [J])
        self.jdqd = ca.Function("jdqd", [q, qd], [ca.jtimes(ca.mtimes(J, qd), q, qd)])
        joint, point, rotation = spec.end_effector_frame
        p, R = self.tree.frame(q, joint, d._vec(point, P), rotation)
        self.ee = ca.Function("ee", [q], [p, R])


# --- oracle: Pinocchio on the URDF behind the description's base --------------------------------

_AXIS = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1", "-x": "-1 0 0", "-y": "0 -1 0",
         "-z": "0 0 -1"}


def _num(v, P):
    return float(evaluate(v, P))


def _inertial(mass, com, I):
    mass, com, I = float(mass), [float(c) for c in com], np.asarray(I, dtype=float).tolist()
    return (f'<inertial><origin xyz="{" ".join(map(repr, com))}"/><mass value="{mass!r}"/>'
            f'<inertia ixx="{I[0][0]!r}" ixy="{I[0][1]!r}" ixz="{I[0][2]!r}" '
            f'iyy="{I[1][1]!r}" iyz="{I[1][2]!r}" izz="{I[2][2]!r}"/></inertial>')


def _base_xml(spec, P):
    """The description's own joints and bodies (principal axes, no rotation) as URDF parts."""
    parts, link_of = ['<link name="ground"/>'], {"world": "ground"}
    for j in spec.joints:
        assert j.rotation is None and j.rpy is None
        link_of[j.name] = f"L_{j.name}"
        parts.append(f'<link name="L_{j.name}"/>')
        parts.append(
            f'<joint name="{j.name}" type="{j.type}"><parent link="{link_of[j.parent]}"/>'
            f'<child link="L_{j.name}"/><origin xyz="{" ".join(repr(_num(o, P)) for o in j.origin)}"/>'
            f'<axis xyz="{_AXIS[j.axis]}"/><limit lower="-10" upper="10" effort="1" '
            'velocity="1"/></joint>')
    for k, b in enumerate(spec.bodies):
        I = [_num(x, P) for x in b.inertia]
        assert len(I) == 3
        parts.append(f'<link name="B_{k}">'
                     + _inertial(_num(b.mass, P), [_num(c, P) for c in b.com], np.diag(I))
                     + "</link>")
        parts.append(f'<joint name="B_{k}_fix" type="fixed"><parent link="{link_of[b.joint]}"/>'
                     f'<child link="B_{k}"/></joint>')
    return parts, link_of


def _arm_root(root):
    children = {j.find("child").get("link") for j in root.findall("joint")}
    (name,) = [ln.get("name") for ln in root.findall("link") if ln.get("name") not in children]
    return name


def _pin_model(spec, P=None, *, mimic=False, urdf_text=None):
    """Pinocchio model of ``spec``: its base, a fixed mount, the arm's URDF as published."""
    P = _defaults(spec) if P is None else P
    arm = spec.arms[0]
    text = urdf_text if urdf_text is not None else Path(
        package_file(arm.package, arm.urdf)).read_text()
    root = ET.fromstring(text)
    parts, link_of = _base_xml(spec, P)
    mount = (f'<joint name="mount" type="fixed"><parent link="{link_of[arm.parent]}"/>'
             f'<child link="{_arm_root(root)}"/><origin xyz="'
             f'{" ".join(repr(_num(o, P)) for o in arm.origin)}" '
             f'rpy="{" ".join(map(repr, arm.rpy))}"/></joint>')
    for i, el in enumerate(ET.fromstring("<r>" + "".join(parts) + mount + "</r>")):
        root.insert(i, el)
    xml = ET.tostring(root, encoding="unicode")
    if mimic:
        try:
            model = pin.buildModelFromXML(xml, mimic=True)
        except TypeError:  # pragma: no cover - a Pinocchio without mimic joints (< 3.4)
            pytest.skip("this Pinocchio has no mimic joints (buildModelFromXML(mimic=True))")
    else:
        model = pin.buildModelFromXML(xml)
    model.gravity.linear = np.array([_num(g, P) for g in spec.gravity])
    return model


def _pin_state(model, coords, q, qd):
    """Pinocchio (q, v) for smic (q, qd) and the smic index of each Pinocchio velocity."""
    q_pin, v_pin = pin.neutral(model), np.zeros(model.nv)
    perm = np.zeros(model.nv, dtype=int)
    assert model.nv == len(coords)
    for i, name in enumerate(coords):
        jm = model.joints[model.getJointId(name)]
        if jm.nq == 2:  # continuous: (cos, sin)
            q_pin[jm.idx_q:jm.idx_q + 2] = np.cos(q[i]), np.sin(q[i])
        else:
            q_pin[jm.idx_q] = q[i]
        v_pin[jm.idx_v] = qd[i]
        perm[jm.idx_v] = i
    return q_pin, v_pin, perm


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _check_dynamics(smic, model, rng, n_configs=4):
    data = model.createData()
    coords = smic.spec.coordinates
    worst = 0.0
    for _ in range(n_configs):
        q, qd = rng.uniform(-1.2, 1.2, smic.n), rng.uniform(-2.0, 2.0, smic.n)
        q_pin, v_pin, perm = _pin_state(model, coords, q, qd)
        M_pin = pin.crba(model, data, q_pin).copy()
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        nle_pin = pin.nonLinearEffects(model, data, q_pin, v_pin).copy()
        G_pin = pin.computeGeneralizedGravity(model, data, q_pin).copy()
        M = np.array(smic.M(q))[np.ix_(perm, perm)]
        nle = np.array(smic.nle(q, qd)).ravel()[perm]
        G = np.array(smic.G(q)).ravel()[perm]
        worst = max(worst, _rel(M, M_pin), _rel(nle, nle_pin), _rel(G, G_pin))
    return worst


# --- 1. dynamics and placements of the examples --------------------------------------------------

@pytest.mark.parametrize("path", [UR5, PANDA], ids=["ur5", "panda_locked"])
def test_example_dynamics_match_pinocchio(path, rng):
    spec = _spec(path)
    model = _pin_model(spec)
    if spec.arms[0].lock:  # the locked fingers: Pinocchio's reduced model at the same values
        q_ref = pin.neutral(model)
        ids = []
        for name, value in spec.arms[0].lock:
            jid = model.getJointId(name)
            ids.append(jid)
            q_ref[model.joints[jid].idx_q] = value
        follower = model.getJointId("panda_finger_joint2")
        ids.append(follower)
        q_ref[model.joints[follower].idx_q] = 0.02  # <mimic>: multiplier 1, offset 0
        model = pin.buildReducedModel(model, ids, q_ref)
    smic = _Smic(spec)
    assert _check_dynamics(smic, model, rng) < TOL


def test_panda_fingers_following_match_pinocchio_mimic(rng):
    """Without ``lock`` the fingers are one coordinate: Pinocchio's mimic joints agree."""
    spec = _spec(PANDA, lock={})
    assert "panda_finger_joint1" in spec.coordinates
    assert "panda_finger_joint2" not in spec.coordinates  # the follower is no coordinate
    assert _check_dynamics(_Smic(spec), _pin_model(spec, mimic=True), rng) < TOL


def _panda_with_finger_mimic(attributes: str):
    """The published Panda with its finger's ``<mimic>`` given ``attributes``: (URDF text,
    the spec that imports it with the fingers free)."""
    arm = _spec(PANDA).arms[0]
    text = Path(package_file(arm.package, arm.urdf)).read_text()
    changed = text.replace('<mimic joint="panda_finger_joint1"/>',
                           f'<mimic joint="panda_finger_joint1" {attributes}/>')
    assert changed != text
    return changed, dataclasses.replace(_spec(PANDA), arms=(dataclasses.replace(
        arm, urdf=None, package=None, urdf_text=changed, lock={}),))


def test_a_wrong_mimic_map_fails_the_comparison(rng):
    """The oracle sees the mimic map: the follower moving the other way is far off."""
    _, spec = _panda_with_finger_mimic('multiplier="-1"')
    assert _check_dynamics(_Smic(spec), _pin_model(_spec(PANDA, lock={}), mimic=True),
                           rng, 2) > 1e-4


def test_a_mimic_offset_matches_pinocchio(rng):
    """``q_follower = multiplier q_leader + offset`` with an offset (the Panda's fingers have
    none): the finger moved 3 cm moves its COM, in smic as in Pinocchio's mimic joint."""
    shifted, spec = _panda_with_finger_mimic('multiplier="1" offset="0.03"')
    oracle = _pin_model(_spec(PANDA, lock={}), mimic=True, urdf_text=shifted)
    assert _check_dynamics(_Smic(spec), oracle, rng) < TOL
    # the offset is seen: the unshifted model is off against the shifted oracle
    assert _check_dynamics(_Smic(_spec(PANDA, lock={})), oracle, rng, 2) > 100 * TOL


@pytest.mark.parametrize("path", [UR5, PANDA], ids=["ur5", "panda_locked"])
def test_example_link_placements_match_pinocchio(path, rng):
    spec = _spec(path)
    arm = spec.arms[0]
    P = _defaults(spec)
    model = _pin_model(spec, mimic=True)  # locked fingers: placements at q_finger = 0.02
    smic = _Smic(spec)
    frames = link_frames(package_file(arm.package, arm.urdf), parent=arm.parent,
                         origin=[_num(o, P) for o in arm.origin], rpy=arm.rpy,
                         lock=arm.lock.as_dict())
    data = model.createData()
    coords = [c for c in spec.coordinates]
    for _ in range(3):
        q = rng.uniform(-1.2, 1.2, smic.n)
        q_pin, _, _ = _pin_state_with_fingers(model, coords, q, arm.lock.as_dict())
        pin.framesForwardKinematics(model, data, q_pin)
        for link, f in frames.items():
            oMf = data.oMf[model.getFrameId(link)]
            xl = rng.uniform(-0.2, 0.2, 3)
            local = ca.DM(f["origin"]) + ca.mtimes(ca.DM(f["rotation"]), ca.DM(xl))
            p = np.array(ca.evalf(ca.substitute(smic.tree.point(smic.q, f["joint"], local),
                                                smic.q, ca.DM(q)))).ravel()
            np.testing.assert_allclose(p, oMf.rotation @ xl + oMf.translation, rtol=0,
                                       atol=1e-12, err_msg=link)
        p_ee, R_ee = (np.array(x) for x in smic.ee(q))
        oMf = data.oMf[model.getFrameId(spec.end_effector.link)]
        np.testing.assert_allclose(p_ee.ravel(), oMf.translation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(R_ee, oMf.rotation, rtol=0, atol=1e-12)


def _pin_state_with_fingers(model, coords, q, lock):
    """As :func:`_pin_state` on a mimic model, with locked joints at their values."""
    q_pin = pin.neutral(model)
    for i, name in enumerate(coords):
        q_pin[model.joints[model.getJointId(name)].idx_q] = q[i]
    for name, value in lock.items():
        q_pin[model.joints[model.getJointId(name)].idx_q] = value
    return q_pin, None, None


# --- 2. orientation task rows ----------------------------------------------------------------

def _rpy_rate_map(rpy):
    """E with omega_world = E [roll', pitch', yaw'] for R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    Rz = pin.utils.rotate("z", y)
    Ry = pin.utils.rotate("y", p)
    return np.column_stack([Rz @ Ry @ np.array([1.0, 0, 0]), Rz @ np.array([0, 1.0, 0]),
                            np.array([0, 0, 1.0])])


def _pin_task(model, data, fid, q_pin, v_pin):
    """Pinocchio's end-effector [position, roll, pitch, yaw], its rate Jacobian (6, nv) and
    the classical acceleration of the origin at zero joint acceleration."""
    pin.computeJointJacobians(model, data, q_pin)
    pin.framesForwardKinematics(model, data, q_pin)
    oMf = data.oMf[fid]
    rpy = pin.rpy.matrixToRpy(oMf.rotation)
    J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    J = np.vstack([J6[:3], np.linalg.solve(_rpy_rate_map(rpy), J6[3:])])
    pin.forwardKinematics(model, data, q_pin, v_pin, np.zeros(model.nv))
    acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
    return np.concatenate([oMf.translation, rpy]), J, acc


def test_orientation_rows_match_pinocchio(rng):
    """x, y, z, roll, pitch, yaw of tool0: values, Jacobian and J' q' (7th row: x_v)."""
    spec = _spec(UR5)
    smic = _Smic(spec)
    model = _pin_model(spec)
    data = model.createData()
    fid = model.getFrameId("tool0")
    rows = [r.name for r in spec.task]
    assert rows[:6] == ["x_e", "y_e", "z_e", "roll_e", "pitch_e", "yaw_e"]
    assert [r.angle for r in spec.task[3:6]] == [True] * 3  # bare ee.roll ... are angles
    checked = 0
    while checked < 4:
        q, qd = rng.uniform(-1.2, 1.2, smic.n), rng.uniform(-1.5, 1.5, smic.n)
        q_pin, v_pin, perm = _pin_state(model, spec.coordinates, q, qd)
        x_pin, J_pin, acc_pin = _pin_task(model, data, fid, q_pin, v_pin)
        if abs(x_pin[4]) > 1.3:  # near the pitch singularity (+-pi/2): skip the sample
            continue
        x = np.array(smic.task(q)).ravel()
        np.testing.assert_allclose(x[:6], x_pin, rtol=0, atol=1e-12)
        J = np.array(smic.J(q))[:6][:, perm]
        np.testing.assert_allclose(J, J_pin, rtol=0, atol=1e-10 * np.abs(J_pin).max())
        # the rate map E matters: the angular Jacobian alone is not the rpy Jacobian
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        assert np.abs(J6[3:] - J_pin[3:]).max() > 1e-3
        jdqd = np.array(smic.jdqd(q, qd)).ravel()
        np.testing.assert_allclose(jdqd[:3], acc_pin, rtol=0, atol=1e-10 * np.abs(acc_pin).max())
        # orientation rows: central difference of Pinocchio's rpy rate along q' (O(h^2))
        h = 1e-5

        def rate(qq):
            qp, vp, _ = _pin_state(model, spec.coordinates, qq, qd)
            return _pin_task(model, data, fid, qp, vp)[1][3:] @ vp
        fd = (rate(q + h * qd) - rate(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(jdqd[3:6], fd, rtol=0, atol=1e-6 * max(1.0, np.abs(fd).max()))
        checked += 1


# --- 3. link inertial values as parameters --------------------------------------------------

PAYLOAD = {"wrist_3_link_mass": 1.7, "wrist_3_link_com_x": 0.01, "wrist_3_link_com_y": -0.02,
           "wrist_3_link_com_z": 0.03, "wrist_3_link_ixx": 0.011, "wrist_3_link_iyy": 0.02,
           "wrist_3_link_izz": 0.015, "wrist_3_link_ixy": 0.001, "wrist_3_link_ixz": -0.002,
           "wrist_3_link_iyz": 0.0005}


def _rewrite_inertial(text, link, v):
    """The URDF with ``link``'s <inertial> replaced by the values ``v`` (link frame)."""
    I = [[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
         [v["ixz"], v["iyz"], v["izz"]]]
    new = _inertial(v["mass"], [v["com_x"], v["com_y"], v["com_z"]], I)
    pattern = re.compile(rf'(<link name="{link}">.*?)<inertial>.*?</inertial>', re.S)
    out, n = pattern.subn(lambda m: m.group(1) + new, text, count=1)
    assert n == 1
    return out


def test_link_parameters_change_M_as_pinocchio_does(rng):
    spec = _spec(UR5, parameters={"wrist_3_link": ["mass", "com", "inertia"]})
    names = [p.name for p in spec.all_parameters]
    assert set(PAYLOAD) <= set(names)
    arm = spec.arms[0]
    text = Path(package_file(arm.package, arm.urdf)).read_text()
    # the defaults are the URDF's own values: Pinocchio on the published file
    assert _check_dynamics(_Smic(spec), _pin_model(spec), rng, 2) < TOL
    # changed at "run time" (parameter values, the same generated tree) = Pinocchio on the
    # URDF with the link rewritten
    P = _defaults(spec, PAYLOAD)
    smic = _Smic(spec, PAYLOAD)
    changed = _rewrite_inertial(text, "wrist_3_link",
                                {k.removeprefix("wrist_3_link_"): v for k, v in PAYLOAD.items()})
    assert _check_dynamics(smic, _pin_model(spec, P, urdf_text=changed), rng, 3) < TOL
    # and not vacuous: the unchanged Pinocchio model is off
    assert _check_dynamics(smic, _pin_model(spec), rng, 1) > 1e-4


def test_link_parameters_reach_a_mismatch_study():
    """The parameters are ordinary model parameters: in the layout, with units and defaults."""
    spec = _spec(PANDA, parameters={"panda_hand": ["mass", "com"]})
    by_name = {p.name: p for p in spec.all_parameters}
    assert by_name["panda_hand_mass"].unit == "kg" and by_name["panda_hand_mass"].default > 0
    flat = spec.flattened()
    assert "panda_hand_mass" in [p.name for p in flat.parameters]
    assert ModelSpec.from_dict(flat.to_dict()) == flat
    assert ModelSpec.from_toml(spec.to_toml(), base_dir=EXAMPLES) == spec


# --- 4. the Panda compiles unmodified ------------------------------------------------------

def test_panda_example_compiles_and_matches_pinocchio(rng):
    """The compiled library (generated C) of the Panda example: M and C q' + G, limits."""
    import smic as smic_pkg

    spec = _spec(PANDA)
    model = smic_pkg.compile_model(spec)
    assert model.coordinates == spec.coordinates
    pm = _pin_model(spec)
    q_ref = pin.neutral(pm)
    ids = [pm.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    for jid in ids:
        q_ref[pm.joints[jid].idx_q] = 0.02
    pm = pin.buildReducedModel(pm, ids, q_ref)
    data = pm.createData()
    for _ in range(2):
        q, qd = rng.uniform(-1.2, 1.2, model.nq), rng.uniform(-2.0, 2.0, model.nq)
        q_pin, v_pin, perm = _pin_state(pm, spec.coordinates, q, qd)
        M_pin = pin.crba(pm, data, q_pin).copy()
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        nle_pin = pin.nonLinearEffects(pm, data, q_pin, v_pin).copy()
        assert _rel(model.mass_matrix(q)[np.ix_(perm, perm)], M_pin) < TOL
        assert _rel(model.nonlinear_effects(q, qd)[perm], nle_pin) < TOL
    # the URDF limits, by coordinate (the locked fingers have none: they are no coordinates)
    assert model.limits["panda_joint4"]["lower"] == pm.lowerPositionLimit[
        pm.joints[pm.getJointId("panda_joint4")].idx_q]
    assert model.limits["panda_joint1"]["effort"] == 87.0
    assert set(model.limits) == set(spec.coordinates[3:])  # the arm joints; base has none
    assert "C" not in model.functions  # 10 coordinates: no Christoffel matrix by default


# --- 5. errors of the description ------------------------------------------------------------

@pytest.mark.parametrize("change, fragment", [
    ({"end_effector": {"link": "tool1"}}, "end_effector.link = 'tool1': not a link of an "
                                          "imported arm or a joint (did you mean 'tool0'?)"),
    ({"end_effector": {"link": "tool0", "joint": "x_v"}}, "give exactly one of joint"),
    ({"emit_coriolis_matrix": "yes"}, "emit_coriolis_matrix = 'yes'"),
])
def test_bad_end_effector_or_option_names_the_field(change, fragment):
    from smic_codegen.errors import SpecError
    from smic_codegen.spec_io import toml_loads

    d = toml_loads()(UR5.read_text())
    d.update(change)
    with pytest.raises(SpecError) as exc:
        ModelSpec.from_dict(d, base_dir=EXAMPLES)
    assert fragment in str(exc.value)


def test_roles_limits_list_only_the_given_keys():
    spec = _spec(UR5)
    lim = {e["coordinate"]: e for e in SpecDescription(spec).joint_limits}
    assert set(lim) == {c for c in spec.coordinates[3:]}
    assert lim["elbow_joint"] == {"coordinate": "elbow_joint", "lower": -3.14159265359,
                                  "upper": 3.14159265359, "velocity": 3.15, "effort": 150.0}


# --- 5. an arm by its chain: TIAGo and Talos as shipped -------------------------------------------

def _held_values(model, text, coordinates):
    """Pinocchio's joints that are no smic coordinate, at smic's held values: 0 clipped into
    the URDF range, a mimic follower at ``multiplier * leader + offset``."""
    mimic = {j.get("name"): (m.get("joint"), float(m.get("multiplier", 1)),
                             float(m.get("offset", 0)))
             for j in ET.fromstring(text).iter("joint") for m in j.findall("mimic")
             if j.get("type") != "fixed"}
    value = {}
    for jid in range(1, model.njoints):
        name = model.names[jid]
        if name in coordinates or model.joints[jid].nq != 1:
            continue
        i = model.joints[jid].idx_q
        value[name] = min(max(0.0, model.lowerPositionLimit[i]), model.upperPositionLimit[i])
    for name, (leader, a, b) in mimic.items():
        if name in value and leader in value:
            value[name] = a * value[leader] + b
    return value


@pytest.mark.parametrize("urdf, chain, arm_joints", [
    ("robots/tiago_description/robots/tiago.urdf", ("base_footprint", "arm_tool_link"),
     ["torso_lift_joint"] + [f"arm_{k}_joint" for k in range(1, 8)]),
    ("robots/talos_data/robots/talos_reduced.urdf", ("base_link", "arm_left_7_link"),
     ["torso_1_joint", "torso_2_joint"] + [f"arm_left_{k}_joint" for k in range(1, 8)]),
])
def test_an_arm_by_its_chain_matches_pinocchio(urdf, chain, arm_joints, rng):
    """``chain = [base link, tip link]``: the joints on the path are the arm's, the others
    (TIAGo's wheels, head and hand; Talos' legs, head, other arm, grippers) held; M, nle and G
    equal Pinocchio's reduced model at the same held values."""
    from smic_codegen.urdf import UrdfWarning

    base = _spec(UR5)
    arm = dataclasses.replace(base.arms[0], urdf=urdf, chain=chain)
    with pytest.warns(UrdfWarning):  # TIAGo's antennas, Talos' fixed gripper mimics
        spec = dataclasses.replace(base, arms=(arm,), end_effector=dataclasses.replace(
            base.end_effector, link=chain[1]))
    warnings.simplefilter("ignore", UrdfWarning)  # said once above (pytest restores filters)
    smic = _Smic(spec)
    assert list(spec.coordinates[-len(arm_joints):]) == arm_joints
    assert len(spec.coordinates) == len(base.coordinates) - 6 + len(arm_joints)  # UR5: 6
    text = Path(package_file(arm.package, arm.urdf)).read_text()
    model = _pin_model(spec, urdf_text=text)
    held = _held_values(model, text, spec.coordinates)
    q_ref = pin.neutral(model)
    for name, v in held.items():
        q_ref[model.joints[model.getJointId(name)].idx_q] = v
    ids = [model.getJointId(n) for n in held] + [
        jid for jid in range(1, model.njoints) if model.joints[jid].nq != 1
        and model.names[jid] not in spec.coordinates]  # continuous joints off the chain: 0
    reduced = pin.buildReducedModel(model, ids, q_ref)
    # TIAGo's 1 mg antennas are point masses in smic (their +-3.5e-8 kg m^2 are not in M)
    assert _check_dynamics(smic, reduced, rng) < (1e-7 if "tiago" in urdf else TOL)


def test_an_arm_by_its_chain_ends_in_its_tip_link_by_default():
    from smic_codegen.urdf import UrdfWarning

    base = _spec(UR5)
    arm = dataclasses.replace(base.arms[0], urdf="robots/tiago_description/robots/tiago.urdf",
                              chain=("base_footprint", "arm_tool_link"))
    with pytest.warns(UrdfWarning):
        spec = dataclasses.replace(base, arms=(arm,), end_effector=None)
    assert spec.end_effector.link == "arm_tool_link"
    with pytest.warns(UrdfWarning):  # the same frame as naming the link
        named = dataclasses.replace(base, arms=(arm,), end_effector=dataclasses.replace(
            base.end_effector, link="arm_tool_link"))
    assert spec.end_effector_frame == named.end_effector_frame
