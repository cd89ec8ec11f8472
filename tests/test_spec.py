"""The model description format (``ModelSpec``): round trips, validation, expressions, and the
interpreter against the built-ins (a hand-written TOML model 1 gives bitwise the same terms).

Needs only the code generator on the path (CasADi, NumPy); the package is not used.
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "codegen"))

from smic_codegen.spec import (  # noqa: E402
    BodySpec, EndEffectorSpec, FlexibleSpec, JointSpec, ModelSpec, Parameter, SpecError,
    SpringSpec, TaskRowSpec, expression_names, parse_expression)

EXAMPLES = ROOT / "docs" / "examples"
MODEL1_TOML = EXAMPLES / "model1.toml"
ARM3_TOML = EXAMPLES / "arm3_on_flexible_base.toml"


def _registry():
    from smic_codegen import registry

    return registry


def _specs():
    reg = _registry()
    return {**{n: s for n, s in reg.MODELS.items()},
            "model1.toml": ModelSpec.from_toml(MODEL1_TOML),
            "arm3.toml": ModelSpec.from_toml(ARM3_TOML)}


# ------------------------------------------------------------------------------------------
# round trips
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key", ["model1", "model2", "model1.toml", "arm3.toml"])
def test_round_trips(key):
    spec = _specs()[key]
    d = spec.to_dict()
    text = json.dumps(d, sort_keys=True)
    # JSON-safe and exact through dict, JSON and TOML
    assert ModelSpec.from_dict(json.loads(text)) == spec
    assert ModelSpec.from_toml(spec.to_toml()) == spec
    assert json.dumps(ModelSpec.from_toml(spec.to_toml()).to_dict(), sort_keys=True) == text
    # a changed value changes the content key
    d2 = copy.deepcopy(d)
    d2["parameters"][0]["default"] += 1.0
    assert json.dumps(ModelSpec.from_dict(d2).to_dict(), sort_keys=True) != text


def test_normalisation_and_structure():
    s = _registry().MODELS["model2"]
    assert s.coordinates == ("z_b", "theta_b", "phi_b", "x_b", "y_b", "psi_b", "theta_l",
                             "theta_r", "theta1", "theta2", "theta3", "theta4")
    assert s.velocities == ("z_b", "theta_b", "phi_b", "theta_l", "theta_r", "theta1",
                            "theta2", "theta3", "theta4")
    assert (s.ny, s.nslow) == (3, 6)
    # lists become tuples, ints become float defaults, units are filled in
    p = Parameter("m", 5, minimum=0)
    assert isinstance(p.default, float) and p.default == 5.0 and isinstance(p.minimum, float)
    j = JointSpec("q", "prismatic", "x", origin=[1, 2, 3])
    assert j.origin == (1, 2, 3) and j.unit == "m"
    assert TaskRowSpec("a", "q", angle=True).unit == "rad"
    assert SpringSpec("y", "k").stiffness == ("k",)
    # gravity default from a parameter g
    d = ModelSpec.from_toml(MODEL1_TOML).to_dict()
    del d["gravity"]
    assert ModelSpec.from_dict(d).gravity == (0, 0, "-g")


def test_python_construction_is_validated():
    with pytest.raises(SpecError, match=r"joints\[0\]\.axis = 'w'"):
        ModelSpec(name="bad", joints=(JointSpec("q", "revolute", "w"),))
    spec = ModelSpec(
        name="tiny", parameters=(Parameter("k", 10.0),),
        joints=(JointSpec("y", "prismatic", "y"), JointSpec("t", "revolute", "z", parent="y")),
        bodies=(BodySpec("y", 1.0), BodySpec("t", 1.0, com=(0.5, 0, 0), inertia=(0, 0, 0.1))),
        flexible=FlexibleSpec(("y",), springs=(SpringSpec("y", ("k",)),)),
        end_effector=EndEffectorSpec("t", (1, 0, 0), ("x", "y")),
        task=(TaskRowSpec("a", "t"),), gravity=(0, -9.81, 0))
    assert spec.coordinates == ("y", "t") and spec.nslow == 1


def test_from_toml_errors(tmp_path):
    with pytest.raises(SpecError, match="cannot read"):
        ModelSpec.from_toml(tmp_path / "missing.toml")
    with pytest.raises(SpecError, match="not valid TOML"):
        ModelSpec.from_toml("name = \n[[")
    with pytest.raises(SpecError, match=r"^name: missing"):
        ModelSpec.from_toml("doc = 'x'\n")


# ------------------------------------------------------------------------------------------
# validation: one mutation of a valid description per rule, with the message fragments
# ------------------------------------------------------------------------------------------
def _set(path, value):
    def f(d):
        keys = path.split(".")
        cur = d
        for k in keys[:-1]:
            cur = cur[int(k)] if isinstance(cur, list) else cur[k]
        last = keys[-1]
        if isinstance(cur, list):
            cur[int(last)] = value
        else:
            cur[last] = value
    return f


def _delete(path):
    def f(d):
        keys = path.split(".")
        cur = d
        for k in keys[:-1]:
            cur = cur[int(k)] if isinstance(cur, list) else cur[k]
        del cur[keys[-1]]
    return f


def _append(section, value):
    def f(d):
        d.setdefault(section, []).append(value)
    return f


BAD = [
    # top level
    (_set("name", "Model-1"), ["name = 'Model-1'", "[a-z][a-z0-9_]*"]),
    (_set("name", "m" * 41), ["at most 40"]),
    (_set("nmae", "x"), ["nmae: unknown key", "did you mean 'name'"]),
    (_set("emit_coriolis_matrix", "yes"), ["emit_coriolis_matrix = 'yes'", "true or false"]),
    (_set("gravity", [0, "-gg", 0]), ["gravity[1] = '-gg'", "unknown name 'gg'",
                                      "did you mean 'g'", "known parameters: m_v"]),
    # parameters
    (_set("parameters.1.name", "m_v"), ["parameters[1].name = 'm_v'", "duplicate parameter",
                                        "parameters[0]"]),
    (_set("parameters.1.name", "2x"), ["parameters[1].name = '2x'", "identifier"]),
    (_set("parameters.1.name", "lambda"), ["parameters[1].name = 'lambda'", "keyword"]),
    (_set("parameters.1.name", "sin"), ["parameters[1].name = 'sin'", "reserved"]),
    (_set("parameters.0.default", -1.0), ["parameters[0].default = -1.0", "> minimum = 0.0"]),
    (_set("parameters.9.default", -1.0), ["parameters[9].default = -1.0", ">= minimum = 0.0"]),
    (_set("parameters.0.default", "5"), ["parameters[0].default = '5'", "expected a number"]),
    (_set("parameters.0.default", float("nan")), ["parameters[0].default", "finite"]),
    (_set("parameters.0.unitt", "kg"), ["parameters[0].unitt: unknown key",
                                        "did you mean 'unit'"]),
    (_delete("parameters.0.name"), ["parameters[0].name: missing"]),
    (_set("parameters", {"name": "a"}), ["parameters = ", "array of tables"]),
    # joints
    (_set("joints.1.axis", "w"), ["joints[1].axis = 'w'", "allowed: x, y, z, -x, -y, -z"]),
    (_set("joints.1.type", "revolut"), ["joints[1].type = 'revolut'", "revolute, prismatic",
                                        "did you mean 'revolute'"]),
    (_set("joints.1.parent", "xx"), ["joints[1].parent = 'xx'", "not a previous joint",
                                     "did you mean 'x'"]),
    (_set("joints.1.parent", "theta1"), ["joints[1].parent = 'theta1'", "must come before"]),
    (_set("joints.1.parent", "y"), ["joints[1].parent = 'y'", "its own parent"]),
    (_set("joints.1.name", "x"), ["joints[1].name = 'x'", "duplicate joint", "joints[0]"]),
    (_set("joints.1.name", "k"), ["joints[1].name = 'k'", "a parameter has this name"]),
    (_set("joints.1.name", "world"), ["joints[1].name = 'world'", "reserved"]),
    (_set("joints.3.origin", ["L1", 0]), ["joints[3].origin", "expected 3 numbers"]),
    (_set("joints.3.origin", ["L1 +", 0, 0]), ["joints[3].origin[0] = 'L1 +'",
                                               "not an expression"]),
    (_set("joints.3.origin", ["L3", 0, 0]), ["joints[3].origin[0] = 'L3'", "unknown name 'L3'",
                                             "did you mean"]),
    (_set("joints.3.rpy", [0, 0, "a"]), ["joints[3].rpy[2] = 'a'", "expected a number"]),
    (_set("joints.3.rotation", [[1, 0, 0], [0, 1, 0], [0, 0, 2]]), ["joints[3].rotation",
                                                                    "not orthonormal"]),
    (_set("joints.3.rotation", [[1, 0, 0], [0, 1, 0], [0, 0, -1]]), ["joints[3].rotation",
                                                                     "reflection"]),
    (_set("joints.3.rotation", [[1, 0], [0, 1]]), ["joints[3].rotation", "3x3"]),
    (lambda d: d["joints"][3].update(rpy=[0, 0, 0], rotation=[[1, 0, 0], [0, 1, 0], [0, 0, 1]]),
     ["joints[3].rotation", "not both"]),
    (_set("joints.3.unit", "deg"), ["joints[3].unit = 'deg'", "'rad'"]),
    (_set("joints.3.axes", "z"), ["joints[3].axes: unknown key", "did you mean 'axis'"]),
    # bodies
    (_set("bodies.2.joint", "theta3"), ["bodies[2].joint = 'theta3'", "not a joint",
                                        "did you mean 'theta2'"]),
    (_set("bodies.2.mass", -1.0), ["bodies[2].mass = -1.0", ">= 0.0"]),
    (_set("bodies.2.mass", "m1 * mm"), ["bodies[2].mass = 'm1 * mm'", "unknown name 'mm'"]),
    (_set("bodies.2.inertia", [1, 2]), ["bodies[2].inertia", "3 entries (diagonal), 6 entries"]),
    (_set("bodies.2.inertia", [[1, 0, 0], [0.1, 1, 0], [0, 0, 1]]),
     ["bodies[2].inertia", "not symmetric"]),
    (_set("bodies.2.inertia", [1, 1, -1]), ["bodies[2].inertia", "positive semi-definite"]),
    (_set("bodies.2.inertia", [1, 1, 1, 2, 0, 0]), ["bodies[2].inertia",
                                                    "positive semi-definite"]),
    (_set("bodies.3.name", "link1"), ["bodies[3].name = 'link1'", "duplicate body name"]),
    # flexible
    (_delete("flexible"), ["flexible: missing"]),
    (_set("flexible.coordinates", []), ["flexible.coordinates", "non-empty"]),
    (_set("flexible.coordinates", ["yy"]), ["flexible.coordinates[0] = 'yy'", "not a joint",
                                            "did you mean 'y'"]),
    (_set("flexible.coordinates", ["y", "y"]), ["flexible.coordinates[1] = 'y'", "twice"]),
    (_set("flexible.coordinates", ["y", "x"]), ["flexible.coordinates[1] = 'x'", "no spring"]),
    (_set("flexible.springs.0.coordinate", "x"), ["flexible.springs[0].coordinate = 'x'",
                                                  "not a flexible coordinate"]),
    (_set("flexible.springs.0.stiffness", []), ["flexible.springs[0].stiffness",
                                                "polynomial coefficients"]),
    (_set("flexible.springs.0.stiffness", ["kk"]), ["flexible.springs[0].stiffness[0] = 'kk'",
                                                    "unknown name 'kk'", "did you mean 'k'"]),
    (_set("flexible.springs.0.damping", "cc"), ["flexible.springs[0].damping = 'cc'",
                                                "did you mean 'c'"]),
    (_set("flexible.springs.0.damper", "c"), ["flexible.springs[0].damper: unknown key",
                                              "did you mean 'damping'"]),
    (lambda d: d["flexible"]["springs"].append(dict(d["flexible"]["springs"][0])),
     ["flexible.springs[1].coordinate = 'y'", "has a spring already"]),
    (_set("flexible.suspension", {"heave": "theta1", "corners": [[1, 1]], "stiffness": ["k"]}),
     ["flexible.suspension.heave = 'theta1'", "not a flexible coordinate"]),
    (_set("flexible.suspension", {"heave": "y", "corners": [], "stiffness": ["k"]}),
     ["flexible.suspension.corners", "non-empty"]),
    (_set("flexible.suspension", {"heave": "y", "corners": [[1]], "stiffness": ["k"]}),
     ["flexible.suspension.corners[0]", "expected 2"]),
    # base
    (_set("base", {"x": "xb", "y": "yb", "heading": "psi", "left_wheel": "wl",
                   "right_wheel": "wr", "wheel_radius": "r", "half_track": 0.3}),
     ["base.wheel_radius = 'r'", "unknown name 'r'"]),
    (_set("base", {"x": "xb", "y": "yb", "heading": "psi", "left_wheel": "wl",
                   "right_wheel": "wr", "wheel_radius": 0.1, "half_track": 0.3,
                   "type": "ackermann"}),
     ["base.type = 'ackermann'", "differential_drive"]),
    (_set("base", {"x": "x", "y": "yb", "heading": "psi", "left_wheel": "wl",
                   "right_wheel": "wr", "wheel_radius": 0.1, "half_track": 0.3}),
     ["joints[0].name = 'x'", "duplicate joint", "base.x"]),
    (_set("base", {"x": "xb", "y": "yb", "heading": "psi", "left_wheel": "wl",
                   "right_wheel": "wr", "wheel_radius": 0.1}), ["base.half_track: missing"]),
    # arms
    (_append("arms", {"parent": "y"}), ["arms[0]", "exactly one of urdf"]),
    # end effector
    (_delete("end_effector"), ["end_effector: missing"]),
    (_set("end_effector.joint", "theta"), ["end_effector.joint = 'theta'", "not a joint",
                                           "did you mean"]),
    (_set("end_effector.axes", ["x", "x"]), ["end_effector.axes[1] = 'x'", "twice"]),
    (_set("end_effector.axes", ["x", "w"]), ["end_effector.axes[1] = 'w'", "x, y, z"]),
    (_set("end_effector.axes", []), ["end_effector.axes", "non-empty subset"]),
    (_set("end_effector.point", ["L2", 0, "q"]), ["end_effector.point[2] = 'q'",
                                                  "unknown name 'q'"]),
    # task
    (_set("task", []), ["task: missing"]),
    (_append("task", {"name": "t4", "expr": "theta1"}), ["task", "4 rows but only 3 slow",
                                                         "m <= 3"]),
    (_set("task.0.expr", "ee.w"), ["task[0].expr = 'ee.w'", "ee.x, ee.y, ee.z"]),
    (_set("task.0.expr", "theta3"), ["task[0].expr = 'theta3'", "unknown name 'theta3'",
                                     "did you mean 'theta2'"]),
    (_set("task.0.expr", "L1 + 1"), ["task[0].expr = 'L1 + 1'", "does not depend"]),
    (_set("task.0.expr", 1.0), ["task[0].expr = 1.0", "expression string"]),
    (_set("task.1.name", "x_e"), ["task[1].name = 'x_e'", "duplicate task row"]),
    (_set("task.0.force", [1, 0, 0]), ["task[0].force", "expected 2 numbers"]),
    (_set("task.0.angle", 1), ["task[0].angle = 1", "true or false"]),
    # contact surfaces
    (_set("contact_surfaces.0.normal", [0, 0]), ["contact_surfaces[0].normal", "not be zero"]),
    (_set("contact_surfaces.0.normal", [1, 0, 0]), ["contact_surfaces[0].normal",
                                                    "expected 2 numbers"]),
    (_set("contact_surfaces.0.stiffness", -1.0), ["contact_surfaces[0].stiffness = -1.0",
                                                  ">= 0.0"]),
    (_append("contact_surfaces", {"name": "wall", "normal": [0, 1]}),
     ["contact_surfaces[1].name = 'wall'", "duplicate"]),
]


@pytest.mark.parametrize("mutate,fragments", BAD, ids=[f[1][0][:40] for f in BAD])
def test_validation_errors(mutate, fragments):
    d = ModelSpec.from_toml(MODEL1_TOML).to_dict()
    mutate(d)
    with pytest.raises(SpecError) as exc:
        ModelSpec.from_dict(d)
    assert isinstance(exc.value, ValueError)
    msg = str(exc.value)
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"


def test_flexible_base_coordinate_rejected():
    d = _registry().MODELS["model2"].to_dict()
    d["flexible"]["coordinates"] = ["z_b", "theta_b", "phi_b", "psi_b"]
    with pytest.raises(SpecError, match=r"flexible.coordinates\[3\] = 'psi_b': a base pose"):
        ModelSpec.from_dict(d)
    d = _registry().MODELS["model2"].to_dict()
    d["flexible"]["suspension"]["pitch"] = "z_b"
    with pytest.raises(SpecError, match="used twice"):
        ModelSpec.from_dict(d)
    d = _registry().MODELS["model2"].to_dict()
    d["flexible"]["suspension"]["heave"], d["flexible"]["suspension"]["pitch"] = "theta_b", "z_b"
    with pytest.raises(SpecError, match="must be a prismatic joint"):
        ModelSpec.from_dict(d)


# ------------------------------------------------------------------------------------------
# expressions
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text,names", [
    ("L1", {"L1"}), ("L1/2", {"L1"}), ("-b", {"b"}), ("0.5*L2 + 0.1", {"L2"}),
    ("sqrt(I1)", {"I1"}), ("+a ** 2 - (b - c) / 3e-2", {"a", "b", "c"}),
    ("abs(sin(x) * cos(y)) + tan(exp(z))", {"x", "y", "z"}), ("  2.5 ", set()),
])
def test_expression_names(text, names):
    assert expression_names(text) == names


@pytest.mark.parametrize("text,fragment", [
    ("L1 +", "not an expression"), ("", "not an expression"), ("a < b", "not allowed"),
    ("a[0]", "not allowed"), ("'a'", "not a number"), ("lambda: 1", "not allowed"),
    ("__import__('os')", "unknown function '__import__'"), ("sinh(a)", "did you mean 'sin'"),
    ("sin(a, b)", "exactly one argument"), ("sqrt(x=1)", "exactly one argument"),
    ("a.b", "not allowed"), ("ee.x", "not allowed"), ("a // b", "not allowed"),
    ("True", "not a number"), ("1e999", "not finite"), ("a if b else c", "not allowed"),
])
def test_expression_rejects(text, fragment):
    with pytest.raises(SpecError, match=None) as exc:
        parse_expression(text)
    assert fragment in str(exc.value)


def test_task_expressions_may_use_the_end_effector():
    assert parse_expression("ee.x + theta1", allow_ee=True)[1] == {"ee.x", "theta1"}
    with pytest.raises(SpecError, match="ee.x, ee.y, ee.z"):
        parse_expression("ee.w", allow_ee=True)


def test_expression_evaluator_matches_python():
    ca = pytest.importorskip("casadi")
    from smic_codegen.spec_model import evaluate

    env = {"a": 0.7, "b": -1.3, "c": 2.0}
    for text in ("a + b * c", "-(a - b) / c ** 2", "sqrt(c) + abs(b) - exp(a) * sin(b)",
                 "cos(a) / tan(c)", "+a"):
        got = evaluate(text, env)
        want = eval(text, {"sqrt": np.sqrt, "abs": abs, "exp": np.exp, "sin": np.sin,  # noqa: S307
                           "cos": np.cos, "tan": np.tan}, env)
        assert got == pytest.approx(want, rel=1e-15)
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [evaluate("sqrt(x) * abs(-x) + 2", {"x": x})])
    assert float(f(4.0)) == pytest.approx(2 * 4 + 2)


# ------------------------------------------------------------------------------------------
# the interpreter: the hand-written TOML model 1 gives the built-in model 1 bit for bit
# ------------------------------------------------------------------------------------------
def _functions(spec):
    from smic_codegen import function_set
    from smic_codegen.spec_model import SpecDescription

    fs = function_set.build(SpecDescription(spec))
    return fs, {g.name: g.fn for g in fs.functions}


def _random_inputs(fn, rng):
    return [rng.uniform(-1.0, 1.0, fn.size1_in(i) * fn.size2_in(i)) for i in range(fn.n_in())]


def test_model1_toml_equals_builtin_bitwise():
    pytest.importorskip("casadi")
    reg = _registry()
    user = ModelSpec.from_toml(MODEL1_TOML)
    fs_b, fb = _functions(reg.MODELS["model1"])
    fs_u, fu = _functions(user)
    p0 = np.array([p.default for p in user.parameters])
    assert [p.default for p in reg.MODELS["model1"].parameters] == list(p0)
    assert fs_b.state_names == fs_u.state_names and fs_b.aux_names == fs_u.aux_names
    assert fs_b.layouts["p"].to_json() == fs_u.layouts["p"].to_json()
    rng = np.random.default_rng(8)
    for name in ("M", "nle", "cl_rhs", "cl_rhs_nominal", "task_jacobian", "spring", "energy"):
        for _ in range(3):
            args = _random_inputs(fb[name], rng)
            # parameters near the defaults (positive masses, lengths, stiffness)
            for i in range(fb[name].n_in()):
                if fb[name].name_in(i) in ("p", "pm"):
                    args[i] = p0 * rng.uniform(0.5, 1.5, p0.size)
            outs_b = fb[name].call(args)
            outs_u = fu[name].call(args)
            for ob, ou in zip(outs_b, outs_u):
                assert np.array_equal(np.array(ob), np.array(ou)), name


def test_builtin_descriptions():
    pytest.importorskip("casadi")
    reg = _registry()
    d1 = reg.get("model1")
    assert d1.spec is reg.MODELS["model1"]
    assert [c.name for c in d1.coordinates] == ["y", "x", "theta1", "theta2"]
    assert d1.force_map == ((1.0, 0.0), (0.0, 1.0), (0.0, 0.0))
    d2 = reg.get("model2")
    assert d2.velocities == reg.MODELS["model2"].velocities and d2.angle_rows == (0, 1)
    assert d2.force_map[:2] == ((0.0,) * 3,) * 2 and d2.force_map[2:] == (
        (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    with pytest.raises(KeyError, match="registered"):
        reg.get("model3")
    # the thin wrappers other code used
    import casadi as ca
    from smic_codegen.models import model2

    dy = ca.SX.sym("dy", 3)
    P = {"a": 1.0, "b": 0.5}
    f = ca.Function("d", [dy], [model2.Model2.corner_deflections(dy, P)])
    y = np.array([0.01, 0.02, -0.03])
    want = [y[0] - sx * 1.0 * np.sin(y[1]) + sy * 0.5 * np.sin(y[2]) * np.cos(y[1])
            for sx, sy in model2.CORNERS]
    assert np.allclose(np.array(f(y)).ravel(), want, rtol=0, atol=1e-15)
    assert len(model2.INITIAL_SLOW) == d2.nq - d2.ny  # slow coordinates


# ------------------------------------------------------------------------------------------
# the tutorial robot
# ------------------------------------------------------------------------------------------
def test_arm3_example_builds_and_is_consistent():
    pytest.importorskip("casadi")
    spec = ModelSpec.from_toml(ARM3_TOML)
    assert spec.coordinates == ("y_b", "phi_b", "x", "theta1", "theta2", "theta3")
    assert spec.nslow == len(spec.task) == 4
    fs, f = _functions(spec)
    assert fs.desc.angle_rows == (2,) and fs.desc.force_map[2:] == ((0.0, 0.0), (0.0, 0.0))
    P = {p.name: p.default for p in spec.parameters}
    p = [p.default for p in spec.parameters]
    # end effector at q = 0: the stretched arm on the mount
    assert np.allclose(np.array(f["fk_ee"](np.zeros(6), p)).ravel(),
                       [P["L1"] + P["L2"] + P["L3"], P["h_m"]], rtol=0, atol=1e-15)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, 6), rng.uniform(-2, 2, 6)
        M = np.array(f["M"](q, p))
        assert np.array_equal(M, M.T) and np.linalg.eigvalsh(M).min() > 0
        # kinetic energy from the body velocities equals 1/2 qd' M qd
        E = float(f["energy"](q, qd, np.zeros(6), p))
        V = float(f["energy"](q, np.zeros(6), np.zeros(6), p))
        assert E - V == pytest.approx(0.5 * qd @ M @ qd, rel=1e-12)
        x_t = np.array(f["task"](q, p)).ravel()
        assert x_t[2] == pytest.approx(q[3] + q[4] + q[5]) and x_t[3] == q[2]
    # stiffness: diag(k_y, k_phi)
    K = np.array(f["stiffness"](np.zeros(6), np.zeros(6), p))
    assert np.array_equal(K, np.diag([P["k_y"], P["k_phi"]]))


# ------------------------------------------------------------------------------------------
# URDF arms (the importer is smic_codegen.urdf)
# ------------------------------------------------------------------------------------------
URDF = ROOT / "tests" / "data" / "planar3.urdf"


def _arm_spec_dict(**arm):
    d = ModelSpec.from_toml(MODEL1_TOML).to_dict()
    d["name"] = "m1_urdf"
    d["joints"], d["bodies"], d["task"] = d["joints"][:2], d["bodies"][:2], d["task"][:2]
    d["arms"] = [dict({"parent": "y", "origin": [0, 0.1, 0], "prefix": "a_"}, **arm)]
    d["end_effector"] = {"joint": "a_theta3", "point": [0.1, 0, 0], "axes": ["x", "y"]}
    return d


def test_urdf_arm_expansion_and_flattened():
    pytest.importorskip("smic_codegen.urdf")
    pytest.importorskip("casadi")
    if not URDF.exists():
        pytest.skip("no test URDF")
    spec = ModelSpec.from_dict(_arm_spec_dict(urdf=URDF.name), base_dir=URDF.parent)
    assert spec.coordinates == ("y", "x", "a_theta1", "a_theta2", "a_theta3")
    inline = ModelSpec.from_dict(_arm_spec_dict(urdf_text=URDF.read_text()))
    flat = spec.flattened()
    assert flat.arms == () and flat.all_joints == spec.all_joints == inline.all_joints
    assert ModelSpec.from_toml(flat.to_toml()) == flat
    assert ModelSpec.from_toml(spec.to_toml(), base_dir=URDF.parent) == spec
    _, fa = _functions(spec)
    _, ff = _functions(flat)
    rng = np.random.default_rng(5)
    p0 = np.array([p.default for p in spec.parameters])
    for name in ("M", "nle"):
        args = _random_inputs(fa[name], rng)
        args[-1] = p0
        assert np.array_equal(np.array(fa[name].call(args)[0]),
                              np.array(ff[name].call(args)[0]))
    with pytest.raises(SpecError, match=r"arms\[0\].parent = 'yy'.*did you mean 'y'"):
        ModelSpec.from_dict(_arm_spec_dict(urdf=URDF.name, parent="yy"), base_dir=URDF.parent)
    with pytest.raises(SpecError, match=r"arms\[0\]"):
        ModelSpec.from_dict(_arm_spec_dict(urdf="missing.urdf"), base_dir=URDF.parent)


# ------------------------------------------------------------------------------------------
# the spring forms and the differential-drive velocity map
# ------------------------------------------------------------------------------------------
def test_polynomial_spring_and_partial_suspension():
    pytest.importorskip("casadi")
    spec = ModelSpec.from_dict({
        "name": "springs",
        "parameters": [{"name": n, "default": v} for n, v in
                       (("k1", 100.0), ("k2", 30.0), ("k3", 7.0), ("s", 2.0), ("c", 3.0),
                        ("a", 0.4), ("g", 9.81))],
        "joints": [{"name": "u", "type": "prismatic", "axis": "z"},
                   {"name": "z", "type": "prismatic", "axis": "z", "parent": "u"},
                   {"name": "r", "type": "revolute", "axis": "x", "parent": "z"},
                   {"name": "t", "type": "revolute", "axis": "z", "parent": "r"}],
        "bodies": [{"joint": "u", "mass": 1.0}, {"joint": "z", "mass": 1.0},
                   {"joint": "r", "mass": 1.0, "inertia": [1, 1, 1]},
                   {"joint": "t", "mass": 1.0, "com": [0.5, 0, 0], "inertia": [0.1, 0.1, 0.1]}],
        "flexible": {"coordinates": ["u", "z", "r"],
                     "springs": [{"coordinate": "u", "stiffness": ["k1", "k2", "k3"],
                                  "damping": "c", "scale": "s"}],
                     # heave and roll only: delta_i = z + y_i sin(r)
                     "suspension": {"heave": "z", "roll": "r", "corners": [[0, "a"], [0, "-a"]],
                                    "stiffness": ["k1", "k2"], "damping": "c"}},
        "end_effector": {"joint": "t", "point": [1, 0, 0]},
        "task": [{"name": "yaw", "expr": "t", "angle": True}],
    })
    assert spec.gravity == (0, 0, "-g")
    _, f = _functions(spec)
    P = {p.name: p.default for p in spec.parameters}
    p = [p.default for p in spec.parameters]
    u, z, r = 0.03, -0.02, 0.1
    ud, zd, rd = 0.5, -0.2, 0.3
    q, v = [u, z, r, 0.0], [ud, zd, rd, 0.0]
    fs = np.array(f["spring"](q, v, np.zeros(9), p)).ravel()
    # spring on u: s (k1 u + k2 u^2 + k3 u^3) + c u'
    assert fs[0] == pytest.approx(P["s"] * (P["k1"] * u + P["k2"] * u**2 + P["k3"] * u**3)
                                  + P["c"] * ud, rel=1e-13)
    # suspension: compression c_i = -(z + y_i sin r), force on z = -sum(k1 c + k2 c^2) + damper
    ys = np.array([P["a"], -P["a"]])
    comp = -(z + ys * np.sin(r))
    ddot = zd + ys * np.cos(r) * rd
    fz = -np.sum(P["k1"] * comp + P["k2"] * comp**2) + P["c"] * np.sum(ddot)
    fr = (np.sum(-(P["k1"] * comp + P["k2"] * comp**2) * ys * np.cos(r))
          + P["c"] * np.sum(ddot * ys * np.cos(r)))
    assert fs[1] == pytest.approx(fz, rel=1e-13) and fs[2] == pytest.approx(fr, rel=1e-13)


def test_differential_drive_velocity_map():
    pytest.importorskip("casadi")
    from smic_codegen.spec_model import SpecDescription

    import casadi as ca

    d = SpecDescription(_registry().MODELS["model2"])
    q = ca.SX.sym("q", d.nq)
    P = {p.name: p.default for p in d.spec.parameters}
    S = ca.Function("S", [q], [d.velocity_map(q, P)])
    rng = np.random.default_rng(2)
    qv = rng.uniform(-1, 1, d.nq)
    Sv = np.array(S(qv))
    assert Sv.shape == (12, 9)
    r, bw, psi = P["r_w"], P["b_w"], qv[5]
    v = rng.uniform(-1, 1, 9)
    qdot = Sv @ v
    wl, wr = v[3], v[4]
    assert np.allclose(qdot[[3, 4, 5]], [r / 2 * np.cos(psi) * (wl + wr),
                                         r / 2 * np.sin(psi) * (wl + wr),
                                         r / (2 * bw) * (wr - wl)], rtol=0, atol=1e-15)
    assert np.array_equal(qdot[[0, 1, 2, 6, 7, 8, 9, 10, 11]], v[[0, 1, 2, 3, 4, 5, 6, 7, 8]])
