"""Batch sweeps: bitwise equality with single runs for any threads/chunking, designs, failure isolation, interruption, Parquet, CLI and the Dask path."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import warnings

import numpy as np
import pytest

import smic
from smic import ConfigError
from smic.sweep import read_parquet, to_parquet

pd = pytest.importorskip("pandas")

SHORT = {"sim.t_final": 0.4, "sim.record_every": 3}


@pytest.fixture(scope="module")
def short_cfg():
    return smic.scenario("model1-wall").replace(SHORT)


# a heterogeneous batch: every core input that a config can change, a failing run (dt far too
# large for the stiff base spring: diverges at step 18) and an invalid point in the middle
MIXED = [
    {"plant.k": 2000.0, "controller.k_s": 0.8, "sim.integrator": "rk4", "sim.control_period": 0.0,
     "controller.model.m2": 1.0},
    {"plant.k": 5000.0, "controller.k_s": 2.0, "sim.integrator": "heun", "sim.control_period": 0.0,
     "controller.model.m2": 1.0},
    {"plant.k": 2e6, "controller.k_s": 0.8, "sim.integrator": "rk4", "sim.control_period": 0.0,
     "controller.model.m2": 1.0, "sim.dt": 0.005},
    {"plant.k": -1.0, "controller.k_s": 0.8, "sim.integrator": "rk4", "sim.control_period": 0.0,
     "controller.model.m2": 1.0},
    {"plant.k": 3000.0, "controller.k_s": 1.5, "sim.integrator": "semi_implicit_euler",
     "sim.control_period": 0.0, "controller.model.m2": 1.2},
    {"plant.k": 2500.0, "controller.k_s": 1.0, "sim.integrator": "rk4",
     "sim.control_period": 0.0012, "controller.model.m2": 1.0},
]
for _p in MIXED:
    _p.setdefault("sim.dt", 2e-4)


def _metric_frame(df):
    # the online metrics against smic.analyze: tests/analysis/test_analyze.py
    return df[list(df.attrs["metrics"]) + ["status", "steps", "fail_step", "fail_time", "message"]]


def test_batch_run_equals_single_run_bitwise_for_any_threads_and_chunking(short_cfg):
    ref = None
    for threads, chunk in [(1, 1), (2, 2), (3, 50), (2, 1)]:
        df, traj = smic.sweep(short_cfg, points=MIXED, threads=threads, chunk_size=chunk,
                              trajectories=1, progress=False)
        if ref is None:
            ref = df
            for i, point in enumerate(MIXED):
                if df["status"][i] == "config error":
                    assert traj[i] is None
                    continue
                with warnings.catch_warnings():  # the failing run warns about its dt
                    warnings.simplefilter("ignore")
                    r = smic.simulate(short_cfg.replace(point), on_error="return")
                assert traj[i].success == r.success and traj[i].status == r.status
                np.testing.assert_array_equal(traj[i].time, r.time)
                np.testing.assert_array_equal(traj[i].data, r.data)  # bit for bit
                assert traj[i].message.split(";")[0] == r.message.split(";")[0]
        else:
            pd.testing.assert_frame_equal(_metric_frame(df), _metric_frame(ref), check_exact=True)
    assert list(ref["status"]) == ["ok", "ok", "state bound exceeded", "config error", "ok", "ok"]
    assert "plant.k = -1.0" in ref["message"][3]
    assert ref["fail_step"][2] > 0 and "at step" in ref["message"][2]
    # the failing and the invalid runs do not change their neighbours
    alone = smic.sweep(short_cfg, points=[MIXED[1], MIXED[4]], threads=1, progress=False)
    pd.testing.assert_frame_equal(_metric_frame(alone).reset_index(drop=True),
                                  _metric_frame(ref.iloc[[1, 4]]).reset_index(drop=True),
                                  check_exact=True)
    # a metrics-only sweep gives the same metrics as one that records trajectories
    plain = smic.sweep(short_cfg, points=MIXED, threads=2, progress=False)
    pd.testing.assert_frame_equal(_metric_frame(plain), _metric_frame(ref), check_exact=True)


def test_decimated_trajectories_are_every_nth_sample(short_cfg):
    _, traj = smic.sweep(short_cfg, points=[MIXED[0]], trajectories=4, threads=1,
                         progress=False)
    r = smic.simulate(short_cfg.replace(MIXED[0]))
    np.testing.assert_array_equal(traj[0].data, r.data[::4])
    np.testing.assert_array_equal(traj[0].time, r.time[::4])


def test_point_configs_equal_config_replace(short_cfg):
    from smic.config.points import PointBuilder

    b = PointBuilder(short_cfg)
    for p in MIXED:
        if p["plant.k"] > 0:
            assert b.build(p) == short_cfg.replace(p)
    with pytest.raises(ConfigError, match="plant.k = -1.0"):
        b.build(MIXED[3])
    assert b.build({"task.reference.1.velocity": 0.01}) == short_cfg.replace(
        {"task.reference.1.velocity": 0.01})


def test_designs_grid_points_random_lhs():
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 0.002})
    df = smic.sweep(cfg, grid={"plant.k": [1000.0, 2000.0, 3000.0], "controller.phi": [0.01, 0.1]},
                    threads=2, progress=False)
    assert len(df) == 6 and df.attrs["grid_shape"] == [3, 2]
    assert list(df["plant.k"]) == [1000.0, 1000.0, 2000.0, 2000.0, 3000.0, 3000.0]
    assert list(df["controller.phi"]) == [0.01, 0.1] * 3
    assert df.attrs["swept"] == ["plant.k", "controller.phi"] and df.attrs["design"] == "grid"
    assert df.attrs["content_hash"] == smic.get_model("model1").content_hash
    assert "[controller]" in df.attrs["base_config"]
    # explicit points: list of dicts, dict of columns and DataFrame give the same rows
    pts = [{"plant.k": 1500.0, "sim.integrator": "heun"}, {"plant.k": 2500.0,
                                                            "sim.integrator": "rk4"}]
    a = smic.sweep(cfg, points=pts, progress=False)
    b = smic.sweep(cfg, points={"plant.k": [1500.0, 2500.0], "sim.integrator": ["heun", "rk4"]},
                   progress=False)
    c = smic.sweep(cfg, points=pd.DataFrame(pts), progress=False)
    for o in (b, c):
        pd.testing.assert_frame_equal(_metric_frame(o), _metric_frame(a), check_exact=True)
    assert list(a["sim.integrator"]) == ["heun", "rk4"]
    # Monte Carlo: reproducible with the seed, inside the ranges
    rng_spec = {"plant.k": (1000.0, 4000.0), "controller.k_s": (0.1, 10.0, "log")}
    r1 = smic.sweep(cfg, samples=20, ranges=rng_spec, seed=7, progress=False)
    r2 = smic.sweep(cfg, samples=20, ranges=rng_spec, seed=7, progress=False)
    r3 = smic.sweep(cfg, samples=20, ranges=rng_spec, seed=8, progress=False)
    assert r1["plant.k"].tolist() == r2["plant.k"].tolist() != r3["plant.k"].tolist()
    assert r1.attrs["seed"] == 7 and r1.attrs["design"] == "random"
    assert r1["plant.k"].between(1000, 4000).all() and r1["controller.k_s"].between(0.1, 10).all()
    # Latin hypercube: exactly one point in each of the n strata of every variable
    n = 16
    lhs = smic.sweep(cfg, samples=n, ranges={"plant.k": (1000.0, 3000.0), "controller.phi":
                                             (0.01, 0.05)}, sampling="lhs", seed=3,
                     progress=False)
    for col, (lo, hi) in (("plant.k", (1000.0, 3000.0)), ("controller.phi", (0.01, 0.05))):
        strata = np.floor((lhs[col].to_numpy() - lo) / (hi - lo) * n).astype(int)
        assert sorted(strata) == list(range(n))
    # discrete choices and a scipy distribution
    stats = pytest.importorskip("scipy.stats")
    d = smic.sweep(cfg, samples=12, ranges={"sim.integrator": {"choices": ["rk4", "heun"]},
                                            "plant.k": stats.norm(2000.0, 50.0)},
                   seed=1, progress=False)
    assert set(d["sim.integrator"]) <= {"rk4", "heun"} and d["status"].eq("ok").all()
    assert abs(d["plant.k"].mean() - 2000.0) < 100.0
    # a seed is always recorded, also when drawn
    assert isinstance(smic.sweep(cfg, samples=2, ranges=rng_spec, progress=False).attrs["seed"],
                      int)


def test_bad_sweep_input_names_the_field():
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 0.002})
    with pytest.raises(ConfigError, match="exactly one of grid=, points= or samples="):
        smic.sweep(cfg, grid={"plant.k": [1.0]}, samples=3)
    with pytest.raises(ConfigError, match="did you mean 'F_error_rms'"):
        smic.sweep(cfg, grid={"plant.k": [1000.0]}, metrics=["F_eror_rms"])
    with pytest.raises(ConfigError, match="controller.ks"):
        smic.sweep(cfg, grid={"controller.ks": [1.0]})
    with pytest.raises(ConfigError, match="backend = 'mpi'"):
        smic.sweep(cfg, grid={"plant.k": [1000.0]}, backend="mpi")
    with pytest.raises(ConfigError, match="sampling = 'sobol'"):
        smic.sweep(cfg, samples=3, ranges={"plant.k": (1.0, 2.0)}, sampling="sobol")
    with pytest.raises(ConfigError, match="ranges="):
        smic.sweep(cfg, samples=3)
    with pytest.raises(ConfigError, match=r"ranges\['plant.k'\].*low < high"):
        smic.sweep(cfg, samples=3, ranges={"plant.k": (2.0, 1.0)})
    with pytest.raises(ConfigError, match="model: cannot be swept"):
        smic.sweep(cfg, grid={"model": ["model1"]})
    with pytest.raises(ConfigError, match="threads = 0"):
        smic.sweep(cfg, grid={"plant.k": [1000.0]}, threads=0)
    with pytest.raises(ConfigError, match="empty list"):
        smic.sweep(cfg, grid={"plant.k": []})
    with pytest.raises(ConfigError, match=r"points\[1\]: keys"):
        smic.sweep(cfg, points=[{"plant.k": 1.0}, {"plant.m2": 1.0}])


def test_batch_job_takes_the_run_options_of_a_single_run():
    """A batch run takes the very RunOptions of _core.simulate, validated the same way."""
    run = smic.prepare(smic.scenario("model1-wall"))
    job = smic._core.BatchJob(smic._core.get_model("model1"), {"force": 16})
    job.add(run.options, {})
    with pytest.raises(TypeError):
        job.add({"p": run.p}, {})  # no keyword dicts: one typed contract
    with pytest.raises(ValueError, match="RunOptions.p has 3 values; model model1 needs np"):
        job.add(run.replace(p=np.zeros(3)).options, {})
    assert job.size == 1


def _interrupt_after(seconds):
    t = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    t.start()
    return t


@pytest.mark.skipif(threading.current_thread() is not threading.main_thread(),
                    reason="signals reach the main thread only")
def test_ctrl_c_stops_the_batch_cleanly():
    # each run needs 8e6 RK4 steps (seconds); Ctrl-C after 0.5 s must stop them mid-run
    long = smic.scenario("model1-wall").replace({"sim.dt": 1e-6, "sim.record_every": 1000})
    grid = {"controller.k_s": [1.0, 2.0, 3.0]}
    timer = _interrupt_after(0.5)
    try:
        df = smic.sweep(long, grid=grid, threads=2, on_interrupt="return", progress=False)
    finally:
        timer.cancel()
    assert df.attrs["interrupted"]
    assert (df["status"] == "cancelled").all()
    assert (df["steps"] < 8_000_000).all() and df["steps"].max() > 0
    timer = _interrupt_after(0.5)
    try:
        with pytest.raises(KeyboardInterrupt):
            smic.sweep(long, grid=grid, threads=2, progress=False)
    finally:
        timer.cancel()
    # the pool is intact: a new sweep equals the single runs
    cfg = smic.scenario("model1-wall").replace(SHORT)
    df, traj = smic.sweep(cfg, grid=grid, threads=2, trajectories=1, progress=False)
    for i, k in enumerate(grid["controller.k_s"]):
        np.testing.assert_array_equal(traj[i].data,
                                      smic.simulate(cfg, {"controller.k_s": k}).data)


def test_progress_bar_is_off_without_a_terminal(capsys, short_cfg):
    smic.sweep(short_cfg, grid={"plant.k": [2000.0, 3000.0]}, progress=True)
    assert capsys.readouterr().err == ""


def test_parquet_keeps_provenance(tmp_path, short_cfg):
    pytest.importorskip("pyarrow")
    df = smic.sweep(short_cfg, samples=3, ranges={"plant.k": (1500.0, 2500.0)}, seed=11,
                    progress=False)
    path = tmp_path / "s.parquet"
    to_parquet(df, path)
    back = read_parquet(path)
    pd.testing.assert_frame_equal(back, df)
    for key in ("smic_version", "content_hash", "base_config", "seed", "units", "swept"):
        assert back.attrs[key] == df.attrs[key]
    assert back.attrs["ranges"] == {"plant.k": [1500.0, 2500.0]}
    assert back.attrs["seed"] == 11
    # the base config in the metadata repeats the sweep
    base = tmp_path / "base.toml"
    base.write_text(back.attrs["base_config"])
    assert smic.load_config(base) == short_cfg


def test_cli_sweep_writes_parquet_and_plots(tmp_path):
    spec = tmp_path / "sweep.toml"
    spec.write_text('scenario = "model1-wall"\n[sim]\nt_final = 0.05\n'
                    '[sweep]\nthreads = 2\nmetrics = ["error_rms.x_e", "control_effort"]\n'
                    '[sweep.grid]\n"controller.k_s" = [0.5, 1.0]\n'
                    'controller.phi = [0.02, 0.05, 0.1]\n')
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "smic.cli", "sweep", str(spec), "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    df = read_parquet(out / "sweep.parquet")
    assert len(df) == 6 and df["success"].all()
    assert df.attrs["swept"] == ["controller.k_s", "controller.phi"]
    assert sorted(f.name for f in out.glob("*.png")) == ["sweep_control_effort.png",
                                                         "sweep_error_rms.x_e.png"]
    assert "6 runs" in p.stdout
    # a bad spec is a clear error
    spec.write_text('scenario = "model1-wall"\n[sweep]\ngird = {}\n')
    p = subprocess.run([sys.executable, "-m", "smic.cli", "sweep", str(spec), "--out", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "did you mean 'grid'" in p.stderr


def test_dask_backend_equals_local(short_cfg):
    distributed = pytest.importorskip("distributed")
    pts = [{"plant.k": 1500.0 + 250.0 * i, "controller.k_s": 0.5 + 0.2 * i, "sim.dt": 2e-4}
           for i in range(6)]
    pts[2].update({"plant.k": 2e6, "sim.dt": 0.005})  # a failing run travels as a row too
    local = smic.sweep(short_cfg, points=pts, threads=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = smic.sweep(short_cfg, points=pts, backend="dask", client=client, chunk_size=2,
                            progress=False)
    pd.testing.assert_frame_equal(remote, local, check_exact=True)
    assert remote.attrs["backend"] == "dask" and remote["status"][2] == "state bound exceeded"
