"""Runs, results, failure reporting, determinism and the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import smic
from smic import SimulationError


def test_public_model_api(model1):
    assert smic.list_models()[0] == "model1"
    assert model1.coordinates == ("y", "x", "theta1", "theta2")
    assert model1.flexible == ("y",) and model1.rigid == ("x", "theta1", "theta2")
    assert model1.parameters["k"] == 2000.0 and model1.parameter_units["k"] == "N/m"
    for ch in ("q.y", "qd.theta2", "ee.x", "ee.y", "f.contact", "u.x", "u.theta1", "s.x_e"):
        assert ch in model1.channels


def test_result_object(wall_run):
    r = wall_run
    assert r.success and r.status == "ok"
    nt = int(round(8.0 / 2e-4)) + 1
    assert r.time.shape == (nt,) and r.data.shape == (nt, len(r.channels))
    np.testing.assert_array_equal(r["q.x"], r.q[:, 1])
    assert r.meta["model"] == "model1" and len(r.meta["content_hash"]) == 64
    with pytest.raises(KeyError, match="did you mean"):
        r["q.xx"]
    df = r.to_pandas()
    assert list(df.columns) == list(r.channels)
    assert df.index.name == "time"


def test_record_every_decimates_the_same_trajectory():
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 1.0})
    a = smic.simulate(cfg, {"sim.record_every": 1})
    b = smic.simulate(cfg, {"sim.record_every": 7})
    assert len(b.time) == 5000 // 7 + 1
    np.testing.assert_array_equal(b.data, a.data[::7])


def test_deterministic_bitwise():
    cfg = smic.scenario("model1-roof").replace({"sim.t_final": 2.0})
    a, b = smic.simulate(cfg), smic.simulate(cfg)
    assert np.array_equal(a.data, b.data)


@pytest.mark.filterwarnings("ignore::smic.StabilityWarning")  # dt = 0.2 diverges on purpose
def test_unstable_dt_reports_divergence():
    cfg = smic.scenario("model1-wall").replace({"sim.dt": 0.2, "sim.record_every": 1})
    with pytest.raises(SimulationError) as exc:
        smic.simulate(cfg)
    r = exc.value.result
    assert not r.success and r.status == "state bound exceeded"
    assert "at step" in r.message and r.fail["channel"] in r.channels
    assert np.all(np.isfinite(r.data))  # the kept trajectory has no garbage
    assert r.time[-1] < r.fail["time"]
    r2 = smic.simulate(cfg, on_error="return")
    assert not r2.success


def test_nan_parameter_in_controller_model_is_rejected():
    with pytest.raises(smic.ConfigError):
        smic.simulate(smic.scenario("model1-wall"), {"controller.model.k": float("nan")})


def test_heun_and_zoh_variants_run():
    cfg = smic.scenario("model1-wall")
    r = smic.simulate(cfg, {"sim.integrator": "heun", "sim.dt": 1e-4})
    assert abs(np.mean(r["f.contact"][-100:]) - 2.25) < 0.02
    r = smic.simulate(cfg, {"sim.control_period": 1e-3})
    u = r["u.x"]
    assert abs(np.mean(r["f.contact"][-100:]) - 2.25) < 0.05
    # held torque is piecewise constant over 5 steps (record_every = 5 => consecutive samples
    # belong to different hold periods; compare with a run recorded every step)
    r1 = smic.simulate(cfg, {"sim.control_period": 1e-3, "sim.record_every": 1, "sim.t_final": 0.1})
    ux = r1["u.x"][1:]
    assert np.all(ux.reshape(-1, 5)[:, 1:] == ux.reshape(-1, 5)[:, :1])
    assert u.shape == r.time.shape


def test_controller_model_mismatch_changes_the_run():
    cfg = smic.scenario("model1-wall")
    a = smic.simulate(cfg)
    b = smic.simulate(cfg, {"controller.model.m2": 1.2})
    assert not np.array_equal(a["u.theta1"], b["u.theta1"])
    assert abs(np.mean(b["f.contact"][-100:]) - 2.25) < 0.05


def test_road_input_sine_moves_the_base():
    cfg = smic.scenario("model1-wall").replace({"environment.road.kind": "sine",
                                                "environment.road.amplitude": 0.005,
                                                "environment.road.frequency": 1.0,
                                                "sim.t_final": 3.0})
    r = smic.simulate(cfg)
    assert np.ptp(r["q.y"]) > 0.008


def test_on_interrupt_is_checked_and_a_thread_run_is_not_polled():
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 0.05})
    with pytest.raises(smic.ConfigError, match="on_interrupt = 'ignore': must be 'raise' or "
                                                "'return'"):
        smic.simulate(cfg, on_interrupt="ignore")
    # off the main thread nothing polls Ctrl-C: the same bits as on it
    import threading

    got = []
    t = threading.Thread(target=lambda: got.append(smic.simulate(cfg, on_interrupt="return")))
    t.start()
    t.join()
    np.testing.assert_array_equal(got[0].data, smic.simulate(cfg).data)


def test_cli_run_writes_outputs(tmp_path):
    out = tmp_path / "res"
    p = subprocess.run([sys.executable, "-m", "smic.cli", "run", "model1-roof", "--out", str(out),
                        "--set", "sim.t_final=6.0"], capture_output=True, text=True, check=True)
    assert "acceptance criteria" in p.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] and s["summary"]["t_contact"] == pytest.approx(4.055, abs=0.01)
    assert (out / "trajectory.csv").stat().st_size > 0
    assert len(list(out.glob("*.png"))) >= 9
    assert smic.load_config(out / "config.toml").sim.t_final == 6.0
    assert set(smic.verify_output(out)) == {"config.toml", "trajectory.csv", *s["figures"]}


def test_cli_errors_are_clear(tmp_path):
    p = subprocess.run([sys.executable, "-m", "smic.cli", "run", "model1-wal", "--out",
                        str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 2 and "did you mean 'model1-wall'" in p.stderr
    p = subprocess.run([sys.executable, "-m", "smic.cli", "run", "model1-wall", "--out",
                        str(tmp_path), "--set", "sim.dt=-1"], capture_output=True, text=True)
    assert p.returncode == 2 and "sim.dt = -1.0: must be > 0.0 s" in p.stderr
    p = subprocess.run([sys.executable, "-m", "smic.cli", "list"], capture_output=True, text=True)
    assert "model1-wall" in p.stdout and "model1" in p.stdout


def test_nominal_fast_path_equals_general_variant():
    """The fused nominal variant (pm = p, y_k = y) and the general one give the same run."""
    cfg = smic.scenario("model1-wall")
    run = smic.prepare(cfg)
    assert run.nominal
    a = smic._core.simulate(smic._core.get_model("model1"), run.options)
    b = smic._core.simulate(smic._core.get_model("model1"), run.replace(nominal=False).options)
    assert a["status"] == b["status"] == smic._core.Status.OK
    np.testing.assert_allclose(a["data"], b["data"], rtol=1e-9, atol=1e-11)
    assert not smic.prepare(cfg.replace({"controller.model.m2": 1.1})).nominal
    assert not smic.prepare(cfg.replace({"controller.law": "impedance"})).nominal
    assert not smic.prepare(cfg.replace({"task.secondary": ["x_b"]})).nominal
    assert not smic.prepare(cfg.replace({"controller.slow_configuration": "quasi_static"})).nominal


def test_non_finite_output_of_a_finite_state_stops_the_run():
    """An output channel can overflow while the state is finite: the recorder checks it too."""
    cfg = smic.scenario("model1-wall").replace({
        "environment.surface.offset": -1.75,          # 2 m of penetration at t = 0
        "environment.surface.stiffness": 1e308,       # K_w * delta overflows to inf
        "environment.surface.initial_penetration": True,  # asked for: the test starts inside
        "sim.t_final": 0.01})
    with pytest.warns(smic.StabilityWarning):
        r = smic.simulate(cfg, on_error="return")
    assert not r.success and r.status == "non-finite state"
    # caught before the first step: the inf force poisons Z_c(0) (zc.*) or the outputs
    assert r.fail["step"] == 0 and r.fail["channel"] in r.channels
    assert len(r.time) == 0  # nothing non-finite is recorded
