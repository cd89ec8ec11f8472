"""Validation (``smic_codegen/validate.py``): one mutation of a valid description per rule, with
the message fragments (field, value, what is allowed)."""

from __future__ import annotations

import pytest
from codegen_helpers import MODEL1_TOML, registry
from smic_codegen.spec import (BodySpec, EndEffectorSpec, FlexibleSpec, JointSpec, ModelSpec,
                               Parameter, SpecError, SpringSpec, TaskRowSpec)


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
    (_set("name", "tiny\n"), ["name = 'tiny\\n'", "[a-z][a-z0-9_]*"]),  # re.match + $ took it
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
    (_set("joints.2.name", ["x"]), ["joints[2].name = ['x']", "identifier"]),  # TypeError once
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
    # constant parts evaluated at validation (issue 22): refused here, not at run time
    (_set("bodies.2.mass", "m1/0"), ["bodies[2].mass = 'm1/0'", "divides by zero",
                                     "every parameter value"]),
    (_set("bodies.2.mass", "m1*(2 - 2)**-1"), ["bodies[2].mass", "0 to a negative power"]),
    (_set("bodies.2.inertia", ["1e308*10", 1, 1]), ["bodies[2].inertia[0] = '1e308*10'",
                                                    "not a finite number"]),
    (_set("bodies.2.com", ["L1 + sqrt(-1)", 0, 0]), ["bodies[2].com[0]", "sqrt((-1))",
                                                      "not defined"]),
    (_set("bodies.2.mass", "9**9**9"), ["bodies[2].mass = '9**9**9'", "not a finite number"]),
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
    d = registry().MODELS["model2"].to_dict()
    d["flexible"]["coordinates"] = ["z_b", "theta_b", "phi_b", "psi_b"]
    with pytest.raises(SpecError, match=r"flexible.coordinates\[3\] = 'psi_b': a base pose"):
        ModelSpec.from_dict(d)
    d = registry().MODELS["model2"].to_dict()
    d["flexible"]["suspension"]["pitch"] = "z_b"
    with pytest.raises(SpecError, match="used twice"):
        ModelSpec.from_dict(d)
    d = registry().MODELS["model2"].to_dict()
    d["flexible"]["suspension"]["heave"], d["flexible"]["suspension"]["pitch"] = "theta_b", "z_b"
    with pytest.raises(SpecError, match="must be a prismatic joint"):
        ModelSpec.from_dict(d)


@pytest.mark.parametrize("text", [
    "name = 'deep'\ngravity = " + "[" * 600 + "]" * 600,
    "name = 'deep'\ndoc = " + "{a = " * 600 + "1" + "}" * 600,
    "name = 'deep'\ngravity = " + "[" * 40 + "]" * 40,  # parses, but deeper than the checks go
])
def test_deep_toml_is_a_spec_error(text):
    # a RecursionError from tomllib (or from the readers) before issue 22
    with pytest.raises(SpecError, match="nested more than 32 levels"):
        ModelSpec.from_toml(text)


def test_deep_dict_is_a_spec_error():
    d = ModelSpec.from_toml(MODEL1_TOML).to_dict()
    deep = [0.0]
    for _ in range(5000):
        deep = [deep]
    d["gravity"] = deep
    with pytest.raises(SpecError, match="nested more than 32 levels"):
        ModelSpec.from_dict(d)
