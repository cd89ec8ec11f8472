"""The memos that cut the Python overhead of ``smic.simulate`` (issue 6) change nothing but time:
results are bit-identical to an unmemoized run, cached inputs are never mutated, warnings repeat,
entries die with their Config."""

from __future__ import annotations

import gc
import importlib

import numpy as np
import pytest

import smic

sim_mod = importlib.import_module("smic.simulate")  # the module (smic.simulate is the function)


@pytest.fixture(scope="module")
def short():
    return smic.scenario("model1-wall").replace({"sim.t_final": 0.05, "sim.record_every": 10})


def _fresh(cfg):
    """An equal Config that is a different object (misses the per-Config memo)."""
    return smic.Config.from_dict(cfg.to_dict())


def test_repeated_runs_are_bitwise_equal_to_fresh_ones(short):
    a = smic.simulate(short)
    b = smic.simulate(short)  # memo hit
    sim_mod._EQUILIBRIA.clear(), sim_mod._CONTROLLERS.clear(), sim_mod._PVECTORS.clear()
    c = smic.simulate(_fresh(short))  # nothing cached
    assert np.array_equal(a.data, b.data) and np.array_equal(a.data, c.data)
    assert dict(a.meta) == dict(c.meta)


def test_open_loop_run_does_not_change_the_cached_closed_loop_inputs(short):
    before = smic.simulate(short)
    u = smic.simulate(short, u_fixed=[0.0, 1.0, 0.0])
    after = smic.simulate(short)
    assert not np.array_equal(u.data, before.data)
    assert np.array_equal(before.data, after.data)


def test_results_do_not_share_meta_lists(short):
    a = smic.simulate(short)
    a.meta["q0"].append(99.0)
    assert smic.simulate(short).meta["q0"] == smic.prepare(short).meta["q0"]


def test_prepare_returns_independent_arrays(short):
    r = smic.prepare(short)
    with pytest.raises(ValueError, match="read-only"):
        r.pc[:] = 0.0  # the options hand out read-only copies: a write cannot reach a memo
    r.options.pc = np.zeros_like(r.pc)  # assigning replaces the options' own vector
    r.options.p = np.ones_like(r.p)
    r.options.x0 = np.zeros_like(r.x0)
    assert not np.any(r.pc) and r.p[0] == 1.0
    r2 = smic.prepare(short)
    assert np.any(r2.pc != 0.0) and r2.p[0] != 1.0 and np.any(r2.x0 != 0.0)
    assert np.array_equal(smic.simulate(_fresh(short)).data, smic.simulate(short).data)


def test_a_parameter_change_is_not_served_from_a_cache(short):
    a = smic.simulate(short)
    b = smic.simulate(short, {"plant.k": 2500.0})
    assert b.meta["q0"][0] != a.meta["q0"][0]  # new static equilibrium of y
    assert not np.array_equal(a.data, b.data)


def test_stability_warning_repeats_for_the_same_config():
    cfg = smic.scenario("model1-wall").replace({"sim.dt": 0.02, "sim.t_final": 0.2})
    for _ in range(2):
        with pytest.warns(smic.StabilityWarning, match="sim.dt = 0.02 s") as rec:
            smic.simulate(cfg)
        assert rec[0].filename == __file__


def test_memo_entries_die_with_their_config(short):
    cfg = _fresh(short)
    key = id(cfg)
    smic.simulate(cfg)
    assert key in sim_mod._PREPARED
    del cfg
    gc.collect()
    assert key not in sim_mod._PREPARED
