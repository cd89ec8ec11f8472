"""V-11: the slow closed loop on M̂, Ĉ, Ĝ (8) equals the same law on an independent rigid model.

smic's rigid plant (``sim.plant = "rigid"``) integrates the slow model (8) built from the
generated terms with y locked to u_r = 0.  The independent rigid-base model is model 1 without
y, built by Pinocchio: the kinematic tree of ``tests/model1_reference.py`` with the platform
joint locked at y = 0 (``pinocchio.buildReducedModel``), its accelerations from the articulated
body algorithm.  The controller is the NumPy peer's hand-typed SMIC law (§1.10), the contact the
peer's.  Both integrate RK4 at the same step; docs/method.md §4 asks for 1e-9.

Cost: about 2 s (5 s of model 1 at dt = 1 ms in Python, through contact at about 4.1 s).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import smic
from smic import _core

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench" / "python"))

from smic_bench.numpy_peer import NumpyClosedLoop  # noqa: E402

pin = pytest.importorskip("pinocchio")

from model1_reference import _pinocchio_model  # noqa: E402

HORIZON = 5.0  # s: through contact (about 4.1 s) and the force transient
DT = 1e-3  # s, the same step for both integrations (the peer steps in Python)
TOL = 1e-9  # docs/method.md V-11


class RigidPinocchioLoop(NumpyClosedLoop):
    """The peer's SMIC law on model 1 without y: Pinocchio's reduced tree, y locked at u_r = 0.

    Parameters
    ----------
    run : smic.simulate.RunInputs
        Of a config with ``sim.plant = "rigid"`` (y(0) = u_r(0) = 0).
    model : smic.Model
    """

    PLANT = _core.PlantVariant.RIGID

    def __init__(self, run, model):
        super().__init__(run, model)
        if run.road_kind != _core.RoadKind.NONE:
            raise ValueError("RigidPinocchioLoop locks y at 0: it needs u_r = 0 (no road input)")
        self.set_rigid_model(self.plant.P)

    def set_rigid_model(self, params):
        """Build Pinocchio's tree of model 1 for ``params`` and lock its platform joint at y = 0."""
        full = pin.Model(_pinocchio_model(tuple(sorted(params.items()))))
        for j in range(1, full.njoints):  # buildReducedModel walks the frames: one per joint
            full.addJointFrame(j)
        self.rigid = pin.buildReducedModel(full, [full.getJointId("platform_y")],
                                           np.zeros(full.nq))
        self.data = self.rigid.createData()
        # Pinocchio's tree order is [x, y, theta1, theta2]; without y it is our Theta
        assert list(self.rigid.names)[1:] == ["vehicle_x", "joint1", "joint2"]

    def plant_acceleration(self, q, qd, tau, Qc, ur):
        """q'' (4,): y'' = 0 (locked) and Theta'' = ABA(Theta, Theta', tau + Q_c2)."""
        del ur  # u_r = 0 (checked at construction)
        assert q[0] == 0.0 and qd[0] == 0.0  # y stays locked
        Thdd = pin.aba(self.rigid, self.data, q[1:], qd[1:], tau + Qc[1:])
        return np.concatenate([[0.0], Thdd])


def _rigid_case(case, t_final, every=50):
    cfg = smic.scenario(case).replace({"sim.plant": "rigid", "sim.dt": DT,
                                       "sim.t_final": t_final, "sim.record_every": every})
    r = smic.simulate(cfg)
    assert r.success, r.message
    nx = sum(1 for c in r.channels if c.split(".")[0] in ("q", "qd", "zc", "is"))
    return cfg, r, np.asarray(r.data)[:, :nx]


def _peer_errors(peer, r, xs, every=50):
    """Per recorded sample: max_i |x_peer,i - x_smic,i| / max(1, |x_smic,i|) -> (nt,)."""
    x = peer.initial_state()
    xp = [x]
    for i in range(1, len(r.time)):
        x = peer.simulate(every, x, k0=(i - 1) * every)
        xp.append(x)
    return np.max(np.abs(np.array(xp) - xs) / np.maximum(1.0, np.abs(xs)), axis=1)


def test_rigid_slow_closed_loop_equals_pinocchio_rigid_model():
    cfg, r, xs = _rigid_case("model1-wall", HORIZON)
    assert np.any(np.asarray(r["f.contact"]) > 0), "no contact on the rigid plant"
    assert np.all(np.asarray(r["q.y"]) == 0.0)  # y locked at u_r
    err = _peer_errors(RigidPinocchioLoop(smic.prepare(cfg), smic.get_model(cfg.model)), r, xs)
    worst = int(np.argmax(err))
    assert err[worst] <= TOL, f"differ by {err[worst]:.3g} at t = {r.time[worst]:.3f} s"


def test_a_wrong_rigid_model_is_caught():
    """The check can fail: the Pinocchio rigid model with link 1 10 % heavier (first second)."""
    cfg, r, xs = _rigid_case("model1-wall", 1.0)
    peer = RigidPinocchioLoop(smic.prepare(cfg), smic.get_model(cfg.model))
    peer.set_rigid_model(dict(peer.plant.P, m1=1.1 * peer.plant.P["m1"]))
    assert np.max(_peer_errors(peer, r, xs)) > 1e3 * TOL
