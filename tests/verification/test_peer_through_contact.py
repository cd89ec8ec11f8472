"""smic's model-1 closed loop against the independent NumPy closed loop over 5 s, through contact.

The peer (``bench/python/smic_bench/numpy_peer.py``) types the plant of docs/method.md §2.3/§2.5
and the SMIC law of §1.10 by hand; smic runs the generated C.  Both integrate with the same
classical RK4 at the same step, so only round-off may separate them.  The horizon runs past the
first touch (about 4.08 s on the wall, 4.06 s on the roof), so contact detection, the impact
transient and the contact-force compensation [D-1] are all compared, at every recorded sample.

Cost: the peer steps in Python (about 0.5 ms a step), so the runs use dt = 1 ms (5000 steps,
about 2.5 s per case); the comparison does not need the default step, only the same one.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import smic

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench" / "python"))

from smic_bench.numpy_peer import NumpyClosedLoop  # noqa: E402

HORIZON = 5.0  # s: past contact (~4.1 s), the impact and the force transient
DT = 1e-3  # s: the same step for both; only the peer's Python loop sets this choice
RECORD_EVERY = 50  # steps: a sample every 50 ms, 100 samples per run
TOL = 1e-9  # relative, per state entry: same RK4 at the same dt, only round-off differs


def _smic_trajectory(cfg):
    r = smic.simulate(cfg, {"sim.record_every": RECORD_EVERY})
    assert r.success, r.message
    nx = sum(1 for c in r.channels if c.split(".")[0] in ("q", "qd", "zc", "is"))
    return r, np.asarray(r.data)[:, :nx]


def _peer_trajectory(peer, nsamples):
    """Peer states at the same samples as smic's record (state at step k * RECORD_EVERY)."""
    x = peer.initial_state()
    out = [x]
    for i in range(1, nsamples):
        x = peer.simulate(RECORD_EVERY, x, k0=(i - 1) * RECORD_EVERY)
        out.append(x)
    return np.array(out)


def _rel_err(a, b):
    """Per sample: max_i |a_i - b_i| / max(1, |b_i|) -> (nt,)."""
    return np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)), axis=1)


@pytest.fixture(scope="module", params=["model1-wall", "model1-roof"])
def case(request):
    cfg = smic.scenario(request.param).replace({"sim.dt": DT, "sim.t_final": HORIZON})
    r, xs = _smic_trajectory(cfg)
    return request.param, cfg, r, xs


def test_peer_agrees_with_smic_through_contact(case):
    name, cfg, r, xs = case
    F = np.asarray(r["f.contact"])
    t_c = r.time[np.argmax(F > 0)]
    assert np.any(F > 0) and t_c < HORIZON - 0.5, f"{name}: no contact phase in the horizon"
    peer = NumpyClosedLoop(smic.prepare(cfg), smic.get_model(cfg.model))
    xp = _peer_trajectory(peer, len(r.time))
    err = _rel_err(xp, xs)
    worst = int(np.argmax(err))
    assert err[worst] <= TOL, (f"{name}: peer and smic differ by {err[worst]:.3g} at "
                               f"t = {r.time[worst]:.3f} s (contact at {t_c:.3f} s)")


def _restart_index(r):
    """The last recorded sample at least 0.05 s before the first touch."""
    t_c = r.time[np.argmax(np.asarray(r["f.contact"]) > 0)]
    return int(np.flatnonzero(r.time <= t_c - 0.05)[-1])


def test_a_sign_flipped_compensation_is_caught_after_contact(case):
    """The check can fail: flip the sign of the compensation +J^T F [D-1] in the peer.

    Before contact F = 0 and the flip changes nothing, so a horizon that ends before contact
    (the 0.05 s of the benchmark smoke test) cannot see it.  The mutated peer restarts from
    smic's recorded state 0.05 s before the touch (cheap: 1 s of steps) and must part from smic.
    """
    name, cfg, r, xs = case
    peer = NumpyClosedLoop(smic.prepare(cfg), smic.get_model(cfg.model))
    peer.C["w_comp"] = -peer.C["w_comp"]
    assert peer.C["w_comp"] != 0  # the default law compensates
    i0 = _restart_index(r)
    x = xs[i0]
    errs = []
    for i in range(i0 + 1, len(r.time)):
        x = peer.simulate(RECORD_EVERY, x, k0=(i - 1) * RECORD_EVERY)
        errs.append(_rel_err(x[None], xs[i][None])[0])
    assert max(errs) > 1e3 * TOL, f"{name}: the flipped compensation went unnoticed"


def test_a_wrong_plant_parameter_is_caught(case):
    """The check can fail: the peer's plant with m2 5 % heavier than smic's (first 0.5 s)."""
    name, cfg, r, xs = case
    run = smic.prepare(cfg.replace({"plant.m2": 1.05 * cfg.plant["m2"]}))
    n = int(round(0.5 / (DT * RECORD_EVERY))) + 1
    xp = _peer_trajectory(NumpyClosedLoop(run, smic.get_model(cfg.model)), n)
    assert np.max(_rel_err(xp, xs[:n])) > 1e3 * TOL
