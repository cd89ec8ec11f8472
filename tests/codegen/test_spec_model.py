"""The interpreter (``smic_codegen/spec_model.py``): the hand-written TOML model 1 gives the built-in
model 1 bit for bit; polynomial springs, a partial suspension and the differential-drive map."""

from __future__ import annotations

import numpy as np
import pytest
from codegen_helpers import MODEL1_TOML, functions, random_inputs, registry
from smic_codegen.spec import ModelSpec


def test_model1_toml_equals_builtin_bitwise():
    pytest.importorskip("casadi")
    reg = registry()
    user = ModelSpec.from_toml(MODEL1_TOML)
    fs_b, fb = functions(reg.MODELS["model1"])
    fs_u, fu = functions(user)
    p0 = np.array([p.default for p in user.parameters])
    assert [p.default for p in reg.MODELS["model1"].parameters] == list(p0)
    assert fs_b.state_names == fs_u.state_names and fs_b.aux_names == fs_u.aux_names
    assert fs_b.layouts["p"].to_json() == fs_u.layouts["p"].to_json()
    rng = np.random.default_rng(8)
    for name in ("M", "nle", "cl_rhs", "cl_rhs_nominal", "task_jacobian", "spring", "energy"):
        for _ in range(3):
            args = random_inputs(fb[name], rng)
            # parameters near the defaults (positive masses, lengths, stiffness)
            for i in range(fb[name].n_in()):
                if fb[name].name_in(i) in ("p", "pm"):
                    args[i] = p0 * rng.uniform(0.5, 1.5, p0.size)
            outs_b = fb[name].call(args)
            outs_u = fu[name].call(args)
            for ob, ou in zip(outs_b, outs_u):
                assert np.array_equal(np.array(ob), np.array(ou)), name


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
    _, f = functions(spec)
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

    d = SpecDescription(registry().MODELS["model2"])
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
