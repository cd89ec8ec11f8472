"""Smoke tests of the benchmarks (issue 6): the C++ microbenchmarks build and run, every
Python peer reproduces smic's closed loop on a short horizon, the report is written.

No timing thresholds: the machine is shared.  The C++ part builds ``bench/cpp`` standalone in a
temporary directory (about a minute on 2 cores) and skips with the reason when cmake, a
compiler or Eigen is missing.
"""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import smic

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench" / "python"))

from smic_bench import cppbench, suite  # noqa: E402
from smic_bench.fixture import write_fixture  # noqa: E402
from smic_bench.numpy_peer import NumpyClosedLoop  # noqa: E402

HORIZON = 0.05  # s: 250 RK4 steps


@pytest.fixture(scope="module")
def bench_exes(tmp_path_factory):
    why = cppbench.tools_missing()
    if why:
        pytest.skip(f"C++ microbenchmarks not built: {why}")
    bd = tmp_path_factory.mktemp("bench_build")
    try:
        exes = cppbench.build(bd, mujoco="OFF")
    except subprocess.CalledProcessError as exc:
        log = exc.output or ""
        if "Eigen3" in log and "Could not find" in log:
            pytest.skip("C++ microbenchmarks not built: Eigen 3 not found (pip install "
                        "cmeel-eigen or apt-get install libeigen3-dev)")
        raise AssertionError(f"bench/cpp failed to build:\n{log[-4000:]}") from None
    return bd, exes


def _run(exe, fixture, json_out, filt="."):
    return cppbench.run(exe, fixture, json_out=json_out, repetitions=2, min_time=0.002,
                        filter=filt, timeout=300)


def test_cpp_microbenchmarks_run_and_report_numbers(bench_exes, tmp_path):
    bd, exes = bench_exes
    fx = write_fixture(tmp_path / "fixture.txt", "model1-wall")
    names = subprocess.run([str(exes["builtin"]), "--fixture", str(fx), "--list"],
                           capture_output=True, text=True, check=True).stdout.split()
    model = smic.get_model("model1")
    # every generated function, the steps of each integrator and the 1 s runs are registered
    for want in [f"fn/{f}" for f in model.functions] + [
            "step/rk4", "step/heun", "step/semi_implicit_euler", "run/1s", "core/rhs"]:
        assert want in names
    res = _run(exes["builtin"], fx, tmp_path / "builtin.json")
    assert "median ns" in res["stdout"]
    assert "WARNING" not in res["stderr"], res["stderr"]  # Release build, matching fixture
    got = res["benchmarks"]
    assert sorted(got) == sorted(names)
    for name, b in got.items():
        assert len(b["real_ns"]) == 2 and all(math.isfinite(v) and v > 0 for v in b["real_ns"]), name
        assert b["iterations"] >= 1
    assert got["step/rk4"]["steps"] == 1 and got["run/1s"]["steps"] == 5000
    for name in (n for n in names if n.startswith("batch/")):  # the batch runner, if built
        assert got[name]["wall"] and got[name]["steps"] == 8 * 5000
    ctx = res["context"]
    assert ctx["smic_optimized"] == "yes" and ctx["smic_ndebug"] == "yes"
    assert ctx["smic_model_hash"] == model.content_hash
    if exes["gbench"]:
        g = _run(exes["gbench"], fx, tmp_path / "gbench.json", "^(step/rk4|fn/cl_rhs)$")
        assert set(g["benchmarks"]) == {"step/rk4", "fn/cl_rhs"}
        assert g["context"]["smic_backend"] == "google-benchmark"


def test_cpp_microbenchmarks_reject_a_mismatched_fixture(bench_exes, tmp_path):
    _, exes = bench_exes
    fx = write_fixture(tmp_path / "fixture.txt", "model1-wall")
    text = fx.read_text()
    assert "\nrun.pc " in text  # the fixture carries the scenario's RunOptions
    lines = [ln for ln in text.splitlines() if not ln.startswith("run.pc ")]
    bad = tmp_path / "bad.txt"
    bad.write_text("\n".join(lines + ["run.pc 3 1 2 3"]) + "\n")
    p = subprocess.run([str(exes["builtin"]), "--fixture", str(bad), "--filter", "step/rk4",
                        "--repetitions", "1", "--min-time", "0.001"], capture_output=True,
                       text=True)
    assert p.returncode == 2 and "RunOptions.pc has 3 values; model model1 needs npc" in p.stderr


@pytest.mark.skipif("model2-wall" not in smic.list_scenarios(), reason="no model-2 scenario")
def test_cpp_step_benchmark_of_model2(bench_exes, tmp_path):
    _, exes = bench_exes
    fx = write_fixture(tmp_path / "fixture2.txt", "model2-wall")
    res = _run(exes["builtin"], fx, tmp_path / "m2.json", "^step/rk4$")
    assert list(res["benchmarks"]) == ["step/rk4"]


# ---------------------------------------------------------------------------------- peers
@pytest.fixture(scope="module")
def wall():
    cfg = smic.scenario("model1-wall")
    return cfg, smic.prepare(cfg), smic.get_model("model1"), suite.smic_state(cfg, HORIZON)


def test_numpy_peer_reproduces_smic(wall):
    cfg, run, model, x_ref = wall
    x = NumpyClosedLoop(run, model).simulate(int(round(HORIZON / run.dt)))
    assert suite.rel_err(x, x_ref) <= suite.TOL_RK4


def test_numpy_peer_check_detects_a_different_plant(wall):
    cfg, _, model, x_ref = wall
    run = smic.prepare(cfg.replace({"plant.m2": 1.05}))
    x = NumpyClosedLoop(run, model).simulate(int(round(HORIZON / run.dt)))
    assert suite.rel_err(x, x_ref) > 1e3 * suite.TOL_RK4


def test_scipy_peer_reproduces_smic(wall):
    solve_ivp = pytest.importorskip("scipy.integrate").solve_ivp
    cfg, run, model, x_ref = wall
    p = NumpyClosedLoop(run, model)
    n = int(round(HORIZON / run.dt))
    sol = solve_ivp(p.rhs, (0.0, n * run.dt), p.initial_state(), method="RK45", rtol=1e-10,
                    atol=1e-12)
    assert sol.success and suite.rel_err(sol.y[:, -1], x_ref) <= suite.TOL_ADAPTIVE


def test_casadi_peers_reproduce_smic(wall, tmp_path):
    pytest.importorskip("casadi")
    from smic_bench.casadi_peer import CasadiPeer

    cfg, run, model, x_ref = wall
    n = int(round(HORIZON / run.dt))
    cp = CasadiPeer(run, model, n // 5)
    assert cp.variant == ("cl_rhs_nominal" if getattr(run, "nominal", False) else "cl_rhs")
    assert suite.rel_err(cp.simulate(n, compiled=False), x_ref) <= suite.TOL_RK4
    cp.compile(tmp_path)
    assert suite.rel_err(cp.simulate(n, compiled=True), x_ref) <= suite.TOL_RK4


def test_mujoco_passive_peer_reproduces_smic_plant():
    pytest.importorskip("mujoco")
    from smic_bench.mujoco_peer import MujocoPeer

    cfg = smic.scenario("model1-wall").replace({"environment.surface.enabled": False})
    run = smic.prepare(cfg)
    u = np.array([0.5, 1.0, -0.3])  # a constant torque, so the arm does more than fall
    x_ref = suite.smic_state(cfg, HORIZON, u_fixed=u)[:8]
    x = MujocoPeer(run, dict(cfg.plant), u).simulate(int(round(HORIZON / run.dt)))
    assert suite.rel_err(x, x_ref) <= suite.TOL_PASSIVE


def test_mujoco_model_is_checked_against_the_manifest():
    pytest.importorskip("mujoco")
    from smic_bench import mujoco_peer

    m, _ = mujoco_peer.load()
    params = dict(smic.get_model("model1").parameters, I2=0.2)
    with pytest.raises(ValueError, match="I2: MJCF 0.125 vs smic 0.2"):
        mujoco_peer.check_parameters(m, params)


def test_report_from_a_quick_python_run(tmp_path):
    from smic_bench import report

    s = suite.Settings(cpp=False, quick=True, peers=("numpy",), repetitions=2, log=io.StringIO())
    out = suite.run_all(s, "python bench/run.py --quick")
    md = report.markdown(out)
    assert "| NumPy hand loop, RK4" in md and "## Targets of issue 6" in md
    assert out["peers"]["numpy"]["check"]["ok"]
    assert {t["target"].split()[0] for t in out["targets"]} >= {"model-1", "Python"}
    # the sweep's Python share (issue 14): a row, a section, numbers that add up
    tax = out["sweep_tax"]
    assert "## Python work of a sweep per run" in md
    assert any(t["target"].startswith("per-run Python share of a sweep") for t in out["targets"])
    assert tax["compute_per_run_us"] > 0 and math.isfinite(tax["python_per_run_us"])
    assert all(v > 0 for v in tax["breakdown_us"].values())
    assert tax["share_pct"] == pytest.approx(100 * tax["python_per_run_us"]
                                             / tax["compute_per_run_us"])
    suite.dump_json(out, tmp_path / "r.json")
    assert json.loads((tmp_path / "r.json").read_text())["peers"]["numpy"]["timing"]["cpu_median"] > 0
