"""``ModelSpec`` and its parts (``smic_codegen/spec.py``, ``spec_parts.py``): normalisation, derived
structure, the built-in descriptions, the tutorial robot and URDF arms expanded and flattened."""

from __future__ import annotations

import numpy as np
import pytest
from codegen_helpers import ARM3_TOML, MODEL1_TOML, URDF, functions, random_inputs, registry
from smic_codegen.spec import JointSpec, ModelSpec, Parameter, SpecError, SpringSpec, TaskRowSpec


def test_normalisation_and_structure():
    s = registry().MODELS["model2"]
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


def test_builtin_descriptions():
    pytest.importorskip("casadi")
    reg = registry()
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


def test_arm3_example_builds_and_is_consistent():
    pytest.importorskip("casadi")
    spec = ModelSpec.from_toml(ARM3_TOML)
    assert spec.coordinates == ("y_b", "phi_b", "x", "theta1", "theta2", "theta3")
    assert spec.nslow == len(spec.task) == 4
    fs, f = functions(spec)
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
    _, fa = functions(spec)
    _, ff = functions(flat)
    rng = np.random.default_rng(5)
    p0 = np.array([p.default for p in spec.parameters])
    for name in ("M", "nle"):
        args = random_inputs(fa[name], rng)
        args[-1] = p0
        assert np.array_equal(np.array(fa[name].call(args)[0]),
                              np.array(ff[name].call(args)[0]))
    with pytest.raises(SpecError, match=r"arms\[0\].parent = 'yy'.*did you mean 'y'"):
        ModelSpec.from_dict(_arm_spec_dict(urdf=URDF.name, parent="yy"), base_dir=URDF.parent)
    with pytest.raises(SpecError, match=r"arms\[0\]"):
        ModelSpec.from_dict(_arm_spec_dict(urdf="missing.urdf"), base_dir=URDF.parent)
