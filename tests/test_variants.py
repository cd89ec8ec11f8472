"""Build-time specialisations of the closed loop (codegen/smic_codegen/variants.py).

A run picks the first specialisation of its variant whose assumptions hold for its ``pc``
(``smic::stage_function``, called by ``reset``); it must give the general variant's trajectory
bit for bit, and a run whose ``pc`` breaks an assumption must get the general variant.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import smic
from smic import _core
from smic.documents import load_config

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"


def _run(cfg: smic.Config):
    return smic.prepare(cfg), _core.get_model(cfg.model)


def _trajectory(model, run, **changes):
    out = _core.simulate(model, run.replace(**changes).options)
    assert out["status_name"] == "ok"
    return out["data"]


def _pc_index(model_name: str, entry: str, row: int, col: int) -> int:
    e = {e["name"]: e for e in smic.get_model(model_name).manifest["layouts"]["pc"]["entries"]}
    return e[entry]["offset"] + row * e[entry]["shape"][1] + col


def _assert_same_as_general(cfg: smic.Config, expect: str):
    run, model = _run(cfg)
    assert _core.stage_function(model, run.options) == expect
    assert _core.stage_function(model, run.replace(specialise=False).options) == "cl_rhs_nominal"
    spec = _trajectory(model, run)
    general = _trajectory(model, run, specialise=False)
    assert spec.shape == general.shape and spec.shape[0] > 1
    # bit for bit, every recorded state and channel (the stages ran the specialisation)
    assert np.array_equal(spec, general)


@pytest.mark.parametrize("scenario, seconds", [("model1-wall", 5.0), ("model2-wall", 1.0)])
def test_builtin_default_runs_the_diagonal_specialisation_bitwise(scenario, seconds):
    # model 1 over 5 s includes the contact at ~4.1 s
    cfg = smic.scenario(scenario).replace({"sim.t_final": seconds, "sim.record_every": 1})
    _assert_same_as_general(cfg, "cl_rhs_nominal_diag")


def test_user_model_runs_the_diagonal_specialisation_bitwise():
    cfg = load_config(EXAMPLES / "arm3_wall.toml").replace(
        {"sim.t_final": 1.0, "sim.record_every": 1})
    _assert_same_as_general(cfg, "cl_rhs_nominal_diag")


def test_every_specialisation_is_in_the_manifest_and_the_function_table():
    for name in ("model1", "model2"):
        m = smic.get_model(name)
        specs = m.manifest["specialisations"]
        assert [s["name"] for s in specs] == ["cl_rhs_nominal_diag"]
        for s in specs:
            assert s["parent"] == "cl_rhs_nominal" and s["holds"] == s["name"] + "_holds"
            assert set(s["functions"]) <= set(m.functions)
            # the off-diagonals of the ten square SMIC gains, (m^2 - m) each
            assert len(s["pc_entries"]) == 10 * (m.m * m.m - m.m)
            assert all(v == 0.0 for v in s["pc_entries"].values())


def test_a_broken_assumption_selects_the_general_variant():
    run, model = _run(smic.scenario("model1-wall").replace({"sim.t_final": 0.2}))
    for entry in ("F1", "A", "F2K3"):
        for value in (1e-3, float("nan")):
            pc = np.array(run.pc)
            pc[_pc_index("model1", entry, 0, 2)] = value
            bad = run.replace(pc=pc)
            assert _core.stage_function(model, bad.options) == "cl_rhs_nominal", (entry, value)
    # the diagonal itself is free, a negative zero off the diagonal is still zero
    pc = np.array(run.pc)
    pc[_pc_index("model1", "K2", 1, 1)] = 7.0
    pc[_pc_index("model1", "K2", 1, 0)] = -0.0
    assert _core.stage_function(model, run.replace(pc=pc).options) == "cl_rhs_nominal_diag"


def test_non_diagonal_gains_from_a_config_run_the_general_variant():
    # an SPD K_m with an off-diagonal couples the rows of F1, A, K1, ...
    base = smic.scenario("model1-wall")
    K = np.diag([2000.0, 2000.0, 2000.0])
    K[0, 1] = K[1, 0] = 100.0
    cfg = base.replace({"controller.K_m": K.tolist(), "sim.t_final": 0.5})
    run, model = _run(cfg)
    assert _core.stage_function(model, run.options) == "cl_rhs_nominal"
    assert smic.simulate(cfg).success


def test_other_variants_are_not_specialised():
    base = smic.scenario("model1-wall").replace({"sim.t_final": 0.1})
    for changes, expect in (({"sim.plant": "rigid"}, "cl_rhs_rigid"),
                            ({"controller.law": "impedance"}, "cl_rhs")):
        run, model = _run(base.replace(changes))
        assert _core.stage_function(model, run.options) == expect


def test_specialise_is_a_run_option():
    assert "specialise" in _core.RunOptions.fields
    assert _core.RunOptions().specialise is True
