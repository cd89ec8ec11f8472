"""A singular start (issue 22): a 2-link planar arm that starts straight, so the radial row of its
end-effector task Jacobian is exactly zero and, with ``controller.k_m = 0``, ``J J^T`` is singular.

Before, the least-squares law divided by the zero pivot (``u = -inf`` at step 0) and the failure
message suggested a smaller ``sim.dt``.  Now the zero row is an unreachable direction the law holds
(finite torques; without gravity the arm stays put), and where the run cannot go on (gravity
pulls it off the exact singularity into the undamped near-singular region) the message names the
singular task Jacobian and what to do.
"""

from __future__ import annotations

import numpy as np
import pytest

import smic

ARM2 = """
name = "straight2"
doc = "2-link planar arm on a flexible heave coordinate (test of a singular start)"
gravity = [0, "-g", 0]

[[parameters]]
name = "g"
default = 9.81
[[parameters]]
name = "L1"
default = 0.5
[[parameters]]
name = "L2"
default = 0.4

[[joints]]
name = "yb"
type = "prismatic"
axis = "y"
[[joints]]
name = "q1"
type = "revolute"
axis = "z"
parent = "yb"
[[joints]]
name = "q2"
type = "revolute"
axis = "z"
parent = "q1"
origin = ["L1", 0, 0]

[[bodies]]
joint = "yb"
mass = 2.0
inertia = [0.01, 0.01, 0.01]
[[bodies]]
joint = "q1"
mass = 1.0
com = ["L1/2", 0, 0]
inertia = [0.001, 0.02, 0.021]
[[bodies]]
joint = "q2"
mass = 0.8
com = ["L2/2", 0, 0]
inertia = [0.001, 0.01, 0.011]

[flexible]
coordinates = ["yb"]
[[flexible.springs]]
coordinate = "yb"
stiffness = [2000.0]
damping = 20.0

[end_effector]
joint = "q2"
point = ["L2", 0, 0]
axes = ["x", "y"]

[[task]]
name = "x_e"
expr = "ee.x"
[[task]]
name = "y_e"
expr = "ee.y"
"""


@pytest.fixture(scope="module")
def straight2():
    return smic.compile_model(smic.ModelSpec.from_toml(ARM2))


def _config(model, g, k_m=0.0):
    return smic.Config.from_dict({
        "model": model.name, "name": "straight", "controller": {"k_m": k_m},
        "plant": {"g": g}, "sim": {"t_final": 0.1, "start": "given", "q0": [0.0, 0.0, 0.0]}})


def test_straight_start_holds_the_pose(straight2):
    # u = -inf at step 0 before (the zero pivot of J J^T)
    r = smic.simulate(_config(straight2, g=0.0))
    assert r.success and np.isfinite(r.u).all()
    np.testing.assert_array_equal(r.q, 0.0)  # nothing acts on it: it stays straight
    assert r["jac.sigma_min"][0] == 0.0  # and it is singular there


def test_straight_start_that_cannot_go_on_names_the_singular_jacobian(straight2):
    with pytest.raises(smic.SimulationError) as exc:
        smic.simulate(_config(straight2, g=9.81))
    msg = str(exc.value)
    assert "task Jacobian is singular" in msg and "jac.sigma_min = 0" in msg
    assert "controller.k_m > 0" in msg and "sim.q0" in msg
    assert "smaller sim.dt" not in msg
    assert np.isfinite(exc.value.result.u).all()  # no -inf torque at step 0 any more


def test_damped_least_squares_runs_at_the_straight_start(straight2):
    r = smic.simulate(_config(straight2, g=9.81, k_m=1e-4))
    assert r.success and np.isfinite(r.u).all()
