"""V-16: halving dt changes every model-1 acceptance metric by < 1 % and t_c by < 2 dt.

Every row of the §2.7 tables (``smic/paper/tables/model1_*.toml``, HARD and SOFT) is compared
between the default step (2e-4 s) and half of it.  A metric whose value is round-off (C1-2's
1e-7 N, C2-4's 1e-10 mm) has no meaningful relative change, so the bound is 1 % of the value
plus 1e-4 of the row's limit (the scale at which the verdict lives).  RK4 at 2 ms still passes
(the metrics are that well converged); the mutation is a first-order integrator at 1 ms on the
wall, which the bound catches.

Cost: two extra 8 s runs at dt = 1e-4 and one at 1 ms (core); about 3 s.
"""

from __future__ import annotations

import math

import pytest

import smic
from smic.paper import metrics_model1 as metrics

T_C_IDS = {"C1-1", "C2-1"}  # contact times: < 2 dt


def _limit_scale(c) -> float:
    if isinstance(c.limit, tuple):
        lo, hi = c.limit
        return abs(hi - lo) if math.isfinite(hi) else abs(lo)
    return abs(c.limit)


def _changes(fine, coarse, dt_coarse):
    """Rows whose change exceeds the V-16 bound: {id: (coarse, fine, bound)}."""
    a = {c.id: c for c in metrics.model1_metrics(coarse)}
    b = {c.id: c for c in metrics.model1_metrics(fine)}
    assert list(a) == list(b) and len(a) >= 9
    bad = {}
    for i, cb in b.items():
        va, vb = a[i].measured, cb.measured
        assert math.isfinite(va) and math.isfinite(vb), i
        bound = 2 * dt_coarse if i in T_C_IDS else 0.01 * abs(vb) + 1e-4 * _limit_scale(cb)
        if abs(va - vb) > bound:
            bad[i] = (va, vb, bound)
    return bad


@pytest.fixture(scope="module")
def half_step_runs():
    return {case: smic.simulate(smic.scenario(case), {"sim.dt": 1e-4, "sim.record_every": 1})
            for case in ("model1-wall", "model1-roof")}


@pytest.mark.parametrize("case, run", [("model1-wall", "wall_run"), ("model1-roof", "roof_run")])
def test_v16_every_acceptance_metric_converges(case, run, half_step_runs, request):
    base = request.getfixturevalue(run)
    assert base.config.sim.dt == 2e-4
    bad = _changes(half_step_runs[case], base, 2e-4)
    assert not bad, bad


def test_a_first_order_integration_is_caught(half_step_runs):
    """The check can fail: semi-implicit Euler (first order) at 1 ms against RK4 at 0.1 ms
    moves the wall's force, transient and position metrics by more than the bound.  (The roof's
    metrics are so well converged that neither this nor RK4 at 5 ms moves them past it.)"""
    coarse = smic.simulate(smic.scenario("model1-wall"), {
        "sim.integrator": "semi_implicit_euler", "sim.dt": 1e-3, "sim.record_every": 1})
    assert {"C1-2", "C1-3", "C1-5"} <= set(_changes(half_step_runs["model1-wall"], coarse, 1e-3))
