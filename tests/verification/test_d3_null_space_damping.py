"""[D-3] null-space damping: it acts on the self-motion only, and it stops the model-2 wind-up.

docs/method.md §1.7: for a redundant task (model 2: 5 rows, 6 slow velocities) smic adds
``-(I - J+ J) K_N nu`` to the commanded acceleration (22), J+ = J^T (J J^T)^-1 the exact
pseudo-inverse.  Checked on ``model2-wall``:

* **Invisible to the task.**  On the rigid plant (which realises the commanded acceleration)
  the recorded nu' minus the range part -J# (L_s + J' nu), both evaluated independently in
  NumPy (``model2_law.py``), is the null-space term: J times it is zero to rounding, and it
  equals -(I - J+ J) K_N nu.  The mutation, a projector without the pseudo-inverse
  (I - J^T J), leaks into the task by O(1).
* **No task-space quantity changes.**  Rigid plant, K_N = 3 against K_N = 0: with the exact
  inverse (k_m = 0) e, s, x_d and the contact force agree to rounding while the joints differ
  by radians; with the damped inverse (24) they differ by O(k_m) (first order: tenfold k_m,
  tenfold difference), the only path from the null space into the task.
* **It does its job.**  Flexible plant, the full 10 s: without damping the null-space velocity
  ``|(I - J+ J) nu|`` (from the recorded nu and the task Jacobian at the recorded q) is an order
  of magnitude larger and theta3, theta4 wind up by turns (about 495 degrees, docs/method.md
  §1.7 reports 490 for the prototype), contact comes late and is lost; the range-space velocity
  (the mutation: the measure taken with J+ J instead of I - J+ J) barely changes.

Cost: nine runs (3.5 s rigid, 10 s flexible at 10 ms samples, ~2 s) and ~2,000 evaluations of
the task Jacobian (~0.5 s).
"""

from __future__ import annotations

import numpy as np
import pytest

import smic
from model2_law import Gains, central, law_at, null_projector, recorded, smooth_samples

SCENARIO = "model2-wall"
K_N_OFF = {"controller.K_N": 0.0}
RIGID = {"sim.plant": "rigid", "sim.t_final": 3.5}
ARM_JOINTS = ("theta1", "theta2", "theta3", "theta4")  # docs/method.md §3.1 (the wheels roll)


def _run(overrides):
    r = smic.simulate(smic.scenario(SCENARIO), overrides)
    assert r.success, r.message
    return r


@pytest.fixture(scope="module")
def model():
    return smic.get_model(smic.scenario(SCENARIO).model)


def test_null_space_term_is_invisible_to_the_task(model):
    r = _run({**RIGID, "sim.record_every": 1})
    g = Gains.of(r.config.controller)
    assert g.K_N > 0, "the scenario's default must damp the null space"
    rec = recorded(r, model)
    k = smooth_samples(rec, r.config, stride=50)
    p = model.parameter_vector(r.config.plant)
    laws = [law_at(model, p, r.config.plant, rec, i, g) for i in k]
    nud = central(rec.nu, k, rec.h)
    null_rec = nud - np.array([law.range_acc for law in laws])  # what the law added on top
    null_pred = np.array([law.null_acc for law in laws])
    scale = np.max(np.abs(null_rec))
    assert scale > 0.05 * np.max(np.abs(nud))  # measured 0.23: a sizeable part, not 0 = 0
    leak = np.array([law.J @ n for law, n in zip(laws, null_rec)])
    # measured 6.3e-7 (the finite-difference error of nu'; the task rows are rad and m)
    assert np.max(np.abs(leak)) <= 2e-5 * scale
    assert np.max(np.abs(null_rec - null_pred)) <= 1e-4 * scale  # measured 3.4e-6
    # mutation: a projector without the pseudo-inverse moves the task
    wrong = np.array([law.J @ ((np.eye(law.J.shape[1]) - law.J.T @ law.J) @ (g.K_N * nu))
                      for law, nu in zip(laws, rec.nu[k])])
    assert np.max(np.abs(wrong)) > 0.1 * scale


TASK_ROLES = ("error", "sliding", "reference")


@pytest.fixture(scope="module")
def rigid_pairs():
    """{k_m: (run with the default K_N, run with K_N = 0)} on the rigid plant."""
    runs = {}
    for k_m in (0.0, 1e-5, 1e-4):
        ov = {**RIGID, "sim.record_every": 10, "controller.k_m": k_m}
        runs[k_m] = (_run(ov), _run({**ov, **K_N_OFF}))
    return runs


def _task_difference(model, a, b):
    """max |a - b| over the task channels and the contact force (rad, m, m/s, N)."""
    chans = [model.channel(role, row) for role in TASK_ROLES for row in model.task_rows]
    chans.append(model.channel("contact_force"))
    return max(float(np.max(np.abs(np.asarray(a[c]) - np.asarray(b[c])))) for c in chans)


def _joint_difference(model, a, b):
    return max(float(np.max(np.abs(np.asarray(a[c]) - np.asarray(b[c]))))
               for c in (model.channel("coordinate", n) for n in model.rigid))


def test_null_space_damping_changes_no_task_quantity(model, rigid_pairs):
    a, b = rigid_pairs[0.0]
    assert np.any(np.asarray(a[model.channel("contact_force")]) > 0)  # through contact
    assert _joint_difference(model, a, b) > 0.5  # measured 5.9 rad: the self-motion differs
    assert _task_difference(model, a, b) <= 1e-9  # measured 6e-12 (the contact force)
    # through the damped inverse (24) only, to first order in k_m
    d1, d2 = (_task_difference(model, *rigid_pairs[k_m]) for k_m in (1e-5, 1e-4))
    assert d1 > 1e3 * _task_difference(model, a, b)
    assert 8.0 < d2 / d1 < 12.0  # measured 9.7


def _velocity_split(model, r):
    """Per sample |(I - J+ J) nu| and |J+ J nu| [rad/s], J at the recorded q (= q_k, §1.8)."""
    rec = recorded(r, model)
    null, rng = [], []
    for q, nu in zip(rec.q, rec.nu):
        P = null_projector(model.task_jacobian(q, r.config.plant))
        null.append(np.linalg.norm(P @ nu))
        rng.append(np.linalg.norm(nu - P @ nu))
    return np.array(null), np.array(rng)


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_without_null_space_damping_the_self_motion_winds_up(model):
    on = _run({"sim.record_every": 50})
    off = _run({"sim.record_every": 50, **K_N_OFF})
    null_on, range_on = _velocity_split(model, on)
    null_off, range_off = _velocity_split(model, off)
    # measured 0.46 against 5.3 rad/s RMS over 10 s
    assert _rms(null_off) > 5 * _rms(null_on)
    # the wind-up: some arm joint turns by more than a full turn without damping
    arm = [model.channel("coordinate", n) for n in ARM_JOINTS]
    def windup(r):
        return max(float(np.max(np.abs(np.asarray(r[c]) - r[c][0]))) for c in arm)

    assert windup(off) > 2 * np.pi > 4 * windup(on)  # measured 8.6 rad against 0.93 rad
    # the mutation, the measure on the range space: K_N leaves the task motion alone
    assert 0.7 < _rms(range_off) / _rms(range_on) < 1.3  # measured 0.92
