"""smic.linearize: the closed loop a config runs, linearised symbolically, checked against the
compiled loop by independent means.

* the symbolic Jacobian equals central differences of the **compiled** stage function that the
  run calls (model 1 in contact, model 2 in free motion), and a loop with another gain does not;
* a small perturbation along the slowest mode, integrated by RK4 on the compiled loop, follows
  the linear prediction ``Re(phi exp(lambda t))`` (eigenvalue and mode shape);
* the in-contact equilibrium presses with F_d, and the base vibration mode is labelled by its
  kinetic energy, not by the largest entry of a mode shape that mixes metres and radians.
"""

from __future__ import annotations

import numpy as np
import pytest

import smic
from smic import ConfigError
from smic.linearize import closed_loop_jacobian, linearize

pytest.importorskip("casadi")

#: model 1's wall scenario with the vehicle stopping at 0.42 m: a true in-contact equilibrium
STANDING = {"task.reference.2.stop_at": 0.42}


@pytest.fixture(scope="module")
def contact1():
    cfg = smic.scenario("model1-wall").replace(STANDING)
    return cfg, linearize(cfg, "contact")


def _fd_jacobian(model, function, x, inputs, h=1e-6):
    A = np.empty((x.size, x.size))
    for j in range(x.size):
        d = h * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += d
        xm[j] -= d
        A[:, j] = (model.evaluate(function, xp, *inputs)[0][:, 0]
                   - model.evaluate(function, xm, *inputs)[0][:, 0]) / (2 * d)
    return A


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_contact_point_is_the_equilibrium_pressing_with_F_d(contact1):
    cfg, L = contact1
    assert L.equilibrium and L.point == "contact" and L.residual < 1e-9
    model = smic.get_model("model1")
    # Z_c and I_s at rest, and the force is the one asked for (K_w * penetration)
    out = model.evaluate(L.function + "_aux", L.x, *L.inputs)[1][:, 0]
    f = out[list(model.channels).index("f.contact") - len(L.x)]
    assert f == pytest.approx(cfg.task.F_d[0], rel=1e-6)
    assert L.stable and 0 < L.min_damping < 1


def test_jacobian_equals_finite_differences_of_the_compiled_loop(contact1):
    cfg, L = contact1
    model = smic.get_model("model1")
    A_fd = _fd_jacobian(model, L.function, L.x, L.inputs)
    assert _rel(L.A, A_fd) < 1e-6
    # a loop with other sliding gains is told apart (the check has teeth)
    pc = np.array(L.inputs[4], dtype=float)
    (k,) = [e for e in model.layouts["pc"]["entries"] if e["name"] == "k_s"]
    pc[k["offset"]:k["offset"] + model.m] *= 1.5
    wrong = list(L.inputs)
    wrong[4] = pc
    A_wrong = np.array(closed_loop_jacobian(model, L.function)(L.x, *wrong)[1])
    assert _rel(A_wrong, A_fd) > 1e-3


def test_model2_free_motion_jacobian_equals_finite_differences():
    cfg = smic.scenario("model2-wall")
    L = linearize(cfg, "free")
    assert not L.equilibrium and L.time == 0.0
    A_fd = _fd_jacobian(smic.get_model("model2"), L.function, L.x, L.inputs)
    assert _rel(L.A, A_fd) < 1e-6
    # the heave mode: the base's z_b carries the largest kinetic-energy share
    heave = [md for md in L.modes if md.shares and max(md.shares, key=md.shares.get) == "z_b"]
    assert heave and 4.0 < heave[0].frequency < 8.0
    # ... where the largest entry of its shape, metres against radians, names an arm joint
    lam, vecs = np.linalg.eig(L.A)
    v = vecs[:, int(np.argmin(np.abs(lam - heave[0].eigenvalue)))]
    nq = smic.get_model("model2").nq
    assert L.state_names[int(np.argmax(np.abs(v[:nq])))] != "q.z_b"


def _rk4(model, function, x, inputs, dt, n):
    out = [x]
    for _ in range(n):
        def f(y):
            return model.evaluate(function, y, *inputs)[0][:, 0]
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return np.array(out)


def test_a_small_perturbation_follows_the_slowest_mode(contact1):
    cfg, L = contact1
    model = smic.get_model("model1")
    lam, vecs = np.linalg.eig(L.A)
    i = int(np.argmax(lam.real))
    assert lam[i] == pytest.approx(L.slowest.eigenvalue.real, abs=1e-9) or \
        lam[i].real == pytest.approx(L.slowest.eigenvalue.real)
    phi = vecs[:, i] / np.max(np.abs(vecs[:, i]))
    eps = 1e-6
    dt, n = cfg.sim.dt, 2000  # 0.4 s: the slowest mode decays by e^-3.3
    traj = _rk4(model, L.function, L.x + eps * np.real(phi), L.inputs, dt, n) - L.x
    t = np.arange(n + 1) * dt
    pred = eps * np.real(np.outer(np.exp(lam[i] * t), phi))
    err = np.max(np.abs(traj - pred), axis=1) / np.max(np.abs(pred), axis=1)
    assert np.max(err) < 1e-3, np.max(err)
    # a 2 % slower or faster eigenvalue would not match the simulated decay
    for wrong in (1.02, 0.98):
        off = eps * np.real(np.outer(np.exp(wrong * lam[i] * t), phi))
        assert np.max(np.max(np.abs(traj - off), axis=1) / np.max(np.abs(off), axis=1)) > 1e-3


def test_moving_reference_gives_a_frozen_time_point_and_bad_points_are_refused():
    cfg = smic.scenario("model1-wall")
    L = linearize(cfg)
    assert not L.equilibrium and "reference still moves" in L.note
    with pytest.raises(ConfigError, match="point = 'equilibrium'"):
        linearize(cfg, "equilibrium")
    free = cfg.replace({"environment.surface.enabled": False})
    with pytest.raises(ConfigError, match="never touches a surface"):
        linearize(free, "contact")
    with pytest.raises(ValueError, match="inside a reference blend"):
        linearize(cfg, 4.1)
    with pytest.raises(ConfigError, match="smic.design"):
        linearize(cfg.replace({"controller.gains": "auto"}))


def test_rigid_plant_drops_the_locked_coordinates():
    cfg = smic.scenario("model1-wall").replace({**STANDING, "sim.plant": "rigid"})
    L = linearize(cfg)
    model = smic.get_model("model1")
    nx = model.nq + model.nv + 2 * model.m
    assert L.A.shape == (nx - 2 * model.ny,) * 2
    assert "q.y" not in L.state_names and L.equilibrium
    assert all("y" not in md.shares for md in L.modes)
