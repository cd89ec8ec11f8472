"""Failure status Status.ILL_CONDITIONED (4), "ill-conditioned task Jacobian" (issue 7): the
channel jac.sigma_min, the recorder's DLS check against sim.min_dls_ratio, single runs, batches
and validation.

The driving scenario: model 1 without contact, the end effector asked to rise at 0.1 m/s with
x_e and the base held, i.e. beyond the reach L1 + L2 after about 0.35 s, so the elbow
straightens (theta2 -> 0; model 1's square J has det J = L1 L2 sin theta2) and sigma_min(J)
falls through sqrt(k_m) = 0.01 (r = 1/2) at t = 0.3588 s.  Without the check the damped
pseudo-inverse carries the arm through the singularity (theta2 changes sign) and the run
"succeeds" with a growing error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import smic
from smic import _core
from smic.exceptions import ConfigError, SimulationError

STATUS = "ill-conditioned task Jacobian"
CODE = _core.Status.ILL_CONDITIONED


def dls_ratio(s, k_m):
    s2 = np.asarray(s, dtype=float) ** 2
    return np.where(s2 + k_m > 0, s2 / np.where(s2 + k_m > 0, s2 + k_m, 1.0), 0.0)


@pytest.fixture(scope="module")
def reach_cfg():
    """Model 1 asked to reach beyond L1 + L2 (0.6 s, recorded at every step)."""
    return smic.scenario("model1-wall").replace({
        "environment.surface.enabled": False, "task.F_d": [0.0, 0.0, 0.0],
        "task.reference.0": {"velocity": 0.0}, "task.reference.1": {"velocity": 0.1},
        "task.reference.2": {"velocity": 0.0}, "sim.qd0": [0.0, 0.0, 0.0, 0.0],
        "sim.t_final": 0.6, "sim.record_every": 1})


@pytest.fixture(scope="module")
def unchecked(reach_cfg):
    """The same run with the default sim.min_dls_ratio = 0 (off)."""
    return smic.simulate(reach_cfg)


def test_default_does_not_fail_with_status_4(reach_cfg, unchecked):
    assert reach_cfg.sim.min_dls_ratio == 0.0
    assert unchecked.success and unchecked.status == "ok" and unchecked.fail is None
    # the run really goes through the singularity: r drops far below 1/2 and theta2 changes sign
    r = dls_ratio(unchecked["jac.sigma_min"], reach_cfg.controller.k_m)
    assert r[0] > 0.99 and r.min() < 0.5
    assert unchecked["q.theta2"][0] > 0.5 and unchecked["q.theta2"].min() < 0


def test_singular_reach_stops_with_status_4(reach_cfg, unchecked):
    cfg = reach_cfg.replace({"sim.min_dls_ratio": 0.5})
    with pytest.raises(SimulationError) as exc:
        smic.simulate(cfg)
    r = exc.value.result
    assert isinstance(exc.value, RuntimeError) and r is not None
    assert not r.success and r.status == STATUS
    # the first recorded step of the unchecked run (bitwise the same run) with r < 1/2
    k_m = cfg.controller.k_m
    ratio = dls_ratio(unchecked["jac.sigma_min"], k_m)
    first = int(np.argmax(ratio < 0.5))
    assert first > 0 and ratio[first] < 0.5 <= ratio[:first].min()
    assert r.fail["step"] == first
    assert r.fail["time"] == pytest.approx(first * cfg.sim.dt, rel=1e-15)
    assert r.fail["channel"] == "jac.sigma_min"
    assert r.fail["value"] == unchecked["jac.sigma_min"][first]
    assert r.fail["dls_ratio"] == pytest.approx(ratio[first], rel=1e-14)
    # the trajectory up to the failed step, finite and identical to the unchecked run's
    assert len(r.time) == first and np.all(np.isfinite(r.data))
    np.testing.assert_array_equal(r.data, unchecked.data[:first])
    np.testing.assert_array_equal(r.time, unchecked.time[:first])
    assert np.all(dls_ratio(r["jac.sigma_min"], k_m) >= 0.5)
    # the message says which status, step, time, channel, ratio and threshold
    msg = str(exc.value)
    assert msg == r.message
    for needle in (f"{STATUS} at step {first} ", f"(t = {first * cfg.sim.dt:.6g} s)",
                   "in jac.sigma_min = ", f"= {ratio[first]:.4g} of the commanded task motion",
                   "sim.min_dls_ratio = 0.5", "controller.k_m = 0.0001", "is kept"):
        assert needle in msg, (needle, msg)
    # on_error="return" gives the same result instead of raising
    r2 = smic.simulate(cfg, on_error="return")
    assert r2.status == STATUS and r2.fail == r.fail
    np.testing.assert_array_equal(r2.data, r.data)


def test_record_every_keeps_the_samples_before_the_failed_one(reach_cfg, unchecked):
    n = 7
    cfg = reach_cfg.replace({"sim.min_dls_ratio": 0.5, "sim.record_every": n})
    r = smic.simulate(cfg, on_error="return")
    ratio = dls_ratio(unchecked["jac.sigma_min"][::n], cfg.controller.k_m)
    first = int(np.argmax(ratio < 0.5))  # the check sees the recorded samples only
    assert r.status == STATUS and r.fail["step"] == first * n
    assert len(r.time) == (r.fail["step"] - 1) // n + 1 == first
    np.testing.assert_array_equal(r.data, unchecked.data[::n][:first])


def test_core_status_code_and_initial_sample(reach_cfg):
    """A threshold above r(0) fails at step 0 with nothing recorded (like a NaN initial state)."""
    run = smic.prepare(reach_cfg.replace({"sim.min_dls_ratio": 0.999}))
    out = _core.simulate(_core.get_model("model1"), run.options)
    assert out["status"] == CODE and out["status_name"] == STATUS
    assert out["fail_step"] == 0 and out["fail_time"] == 0.0 and len(out["time"]) == 0
    m = smic.get_model("model1")
    assert m.channels[out["fail_index"]] == "jac.sigma_min"


def test_threshold_is_the_ratio_of_the_channel(reach_cfg, unchecked):
    """r = s^2 / (s^2 + k_m) with the run's k_m: a larger k_m fails earlier for the same ratio."""
    steps = []
    for k_m in (1e-4, 4e-4):
        cfg = reach_cfg.replace({"sim.min_dls_ratio": 0.5, "controller.k_m": k_m})
        r = smic.simulate(cfg, on_error="return")
        ref = smic.simulate(reach_cfg.replace({"controller.k_m": k_m}))
        first = int(np.argmax(dls_ratio(ref["jac.sigma_min"], k_m) < 0.5))
        assert r.status == STATUS and r.fail["step"] == first
        assert r.fail["value"] < math.sqrt(k_m) <= ref["jac.sigma_min"][first - 1]
        steps.append(first)
    assert steps[1] < steps[0]


# --------------------------------------------------------------------------- the channel


def _random_core_inputs(model, cfg, rng, w_secondary):
    """Random closed-loop inputs with the controller packed from a real config."""
    run = smic.prepare(cfg)
    pc = run.pc.copy()
    e = next(e for e in model.layouts["pc"]["entries"] if e["name"] == "w_secondary")
    pc[e["offset"]:e["offset"] + model.m] = w_secondary
    nq, nv, m = model.nq, model.nv, model.m
    x = np.concatenate([rng.uniform(-1.5, 1.5, nq), rng.uniform(-1, 1, nv),
                        rng.uniform(-0.1, 0.1, 2 * m)])
    p = run.p * rng.uniform(0.8, 1.2, run.p.size)
    pm = p * rng.uniform(0.9, 1.1, p.size)
    ref = rng.uniform(-1, 1, 4 * m)
    road = np.zeros(3 * model.ny)
    hold = np.zeros(1 + model.nslow)
    return [x, ref, road, p, pm, pc, run.pe, hold], pm


@pytest.mark.parametrize("name", ["model1", "model2"])
def test_channel_is_sigma_min_of_the_primary_rows(name, rng):
    """jac.sigma_min of every *_aux variant = numpy's smallest singular value of the generated
    task Jacobian (at q, with the controller's parameters pm) over the rows with w_secondary = 0
    (every row for the nominal variant).  Tolerance: |s^2 - s_svd^2| <= 1e-12 ||J_p||^2 (the
    Jacobi sweeps reach ~1e-15; s itself to 1e-6 ||J_p|| at worst where s ~ 0)."""
    model = smic.get_model(name)
    cfg = smic.scenario(f"{name}-wall")
    j = model.channels.index("jac.sigma_min") - (model.nq + model.nv + 2 * model.m)
    assert model.channel_units[model.channels.index("jac.sigma_min")] == "1"
    for k in range(60):
        w = (rng.random(model.m) < 0.4).astype(float)
        w[rng.integers(model.m)] = 0.0  # at least one primary row
        inputs, pm = _random_core_inputs(model, cfg, rng, w)
        q = inputs[0][:model.nq]
        J = model.evaluate("task_jacobian", q, pm)[0]
        for fn, rows in (("cl_rhs_aux", w == 0), ("cl_rhs_rigid_aux", w == 0),
                         ("cl_rhs_nominal_aux", np.ones(model.m, bool))):
            if fn == "cl_rhs_nominal_aux":  # the nominal variant uses p for the controller
                inputs_n = list(inputs)
                inputs_n[4] = inputs[3]
                Jn = model.evaluate("task_jacobian", q, inputs[3])[0]
                s = model.evaluate(fn, *inputs_n)[1][j, 0]
                Jp = Jn[rows]
            else:
                s = model.evaluate(fn, *inputs)[1][j, 0]
                Jp = J[rows]
            sv = np.linalg.svd(Jp, compute_uv=False)
            ref = sv.min() if Jp.shape[0] <= Jp.shape[1] else 0.0
            err = abs(s * s - ref * ref) / np.linalg.norm(Jp, 2) ** 2
            assert err <= 1e-12, (fn, k, s, ref)


def test_channel_near_the_elbow_singularity(model1):
    """Model 1's J is singular exactly at theta2 = 0 (det J = L1 L2 sin theta2): the channel goes
    to 0 with sin(theta2), and it is 0 (not NaN) at the singularity."""
    cfg = smic.scenario("model1-wall")
    run = smic.prepare(cfg)
    j = model1.channels.index("jac.sigma_min") - (model1.nq + model1.nv + 2 * model1.m)
    for th2 in (0.3, 1e-2, 1e-4, 1e-7, 0.0, -1e-3):
        x = np.zeros(model1.nq + model1.nv + 2 * model1.m)
        x[:4] = [0.0, 0.0, 1.0, th2]
        out = model1.evaluate("cl_rhs_nominal_aux", x, np.zeros(12), np.zeros(3), run.p, run.pm,
                              run.pc, run.pe, np.zeros(4))[1]
        s = out[j, 0]
        ref = np.linalg.svd(model1.task_jacobian(x[:4], cfg.plant), compute_uv=False).min()
        assert np.isfinite(s) and abs(s * s - ref * ref) <= 1e-14
        if th2 == 0.0:
            assert s <= 1e-7


@pytest.mark.parametrize("name", ["model1", "model2"])
def test_hot_functions_do_not_compute_the_channel(name, monkeypatch):
    """The stage functions cl_rhs* are bit for bit the functions without jac.sigma_min (the
    channel is only in the *_aux twins, called at recorded samples)."""
    ca = pytest.importorskip("casadi")
    from smic_codegen import controller, function_set, registry

    real = {g.name: g.fn for g in function_set.build(registry.get(name)).functions}
    monkeypatch.setattr(controller, "sigma_min_primary", lambda J, w: ca.SX(0))
    without = {g.name: g.fn for g in function_set.build(registry.get(name)).functions}
    for fn in ("cl_rhs", "cl_rhs_rigid", "cl_rhs_nominal"):
        assert real[fn].serialize() == without[fn].serialize(), fn
        assert real[fn + "_aux"].n_instructions() > without[fn + "_aux"].n_instructions(), fn


@pytest.mark.parametrize("m", [1, 2, 3, 4, 5])
def test_jacobi_sweeps_reach_full_precision(m):
    """The unrolled Jacobi eigenvalue (codegen) on random, near-singular, clustered and scaled
    symmetric matrices: |lambda_min - numpy| <= 1e-13 ||A||."""
    ca = pytest.importorskip("casadi")
    from smic_codegen.conditioning import symmetric_min_eigenvalue

    A = ca.SX.sym("A", m, m)
    f = ca.Function("lmin", [A], [symmetric_min_eigenvalue(A)])
    rng = np.random.default_rng(7 + m)
    for k in range(300):
        U, _, _ = np.linalg.svd(rng.normal(size=(m, m)))
        kind = k % 4
        if kind == 0:
            lam = rng.normal(size=m)
        elif kind == 1:
            lam = 10.0 ** rng.uniform(-12, 1, m)
        elif kind == 2:
            lam = 1.0 + 1e-7 * rng.normal(size=m)
        else:
            lam = rng.normal(size=m) * 10.0 ** rng.uniform(-3, 3)
        M = U @ np.diag(lam) @ U.T
        M = 0.5 * (M + M.T)
        got = float(f(M))
        ref = np.linalg.eigvalsh(M).min()
        assert abs(got - ref) <= 1e-13 * max(np.abs(lam).max(), 1e-300), (k, got, ref)
    assert float(f(np.zeros((m, m)))) == 0.0
    assert float(f(np.diag(np.arange(m, 0, -1.0)))) == 1.0


# --------------------------------------------------------------------------- batches


def test_sweep_reports_status_4_per_run_and_continues(reach_cfg, unchecked):
    pd = pytest.importorskip("pandas")  # noqa: F841
    df, results = smic.sweep(reach_cfg, grid={"sim.min_dls_ratio": [0.5, 0.0, 0.9]},
                             threads=2, progress=False, trajectories=1)
    assert list(df["status"]) == [STATUS, "ok", STATUS]
    assert list(df["success"]) == [False, True, False]
    for i, thr in ((0, 0.5), (2, 0.9)):
        single = smic.simulate(reach_cfg.replace({"sim.min_dls_ratio": thr}), on_error="return")
        assert df["fail_step"][i] == single.fail["step"]
        assert df["fail_time"][i] == single.fail["time"]
        assert df["message"][i].startswith(f"{STATUS} at step {single.fail['step']} ")
        assert "jac.sigma_min" in df["message"][i]
        assert results[i].status == STATUS and results[i].fail == single.fail
        np.testing.assert_array_equal(results[i].data, single.data)
    assert df["fail_step"][2] < df["fail_step"][0]  # 0.9 is reached earlier than 0.5
    np.testing.assert_array_equal(results[1].data, unchecked.data)


def test_batch_binding_knows_the_input(reach_cfg):
    run = smic.prepare(reach_cfg.replace({"sim.min_dls_ratio": 0.5}))
    job = _core.BatchJob(_core.get_model("model1"), {}, 0)
    job.add(run.options, {})
    job.add(run.replace(min_dls_ratio=0.0).options, {})  # 0 = off
    job.start(1)
    job.wait()
    res = job.results()
    assert list(res["status"]) == [CODE, _core.Status.OK]


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize("bad, needle", [
    (-0.1, "sim.min_dls_ratio = -0.1: must be in [0, 1)"),
    (1.0, "sim.min_dls_ratio = 1.0: must be in [0, 1)"),
    (1.5, "sim.min_dls_ratio = 1.5: must be in [0, 1)"),
    (math.nan, "sim.min_dls_ratio = nan: must be a finite number"),
    (math.inf, "sim.min_dls_ratio = inf: must be a finite number"),
    ("a", "sim.min_dls_ratio = 'a': expected a number"),
    (True, "sim.min_dls_ratio = True: expected a number"),
    (None, "sim.min_dls_ratio = None: expected a number"),
])
def test_bad_min_dls_ratio_is_a_config_error(bad, needle):
    with pytest.raises(ConfigError) as exc:
        smic.scenario("model1-wall").replace({"sim.min_dls_ratio": bad})
    assert needle in str(exc.value), str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_min_dls_ratio_round_trips_through_toml(tmp_path):
    cfg = smic.scenario("model1-wall").replace({"sim.min_dls_ratio": 0.25})
    text = smic.config.to_toml(cfg)
    assert "min_dls_ratio = 0.25" in text
    path = tmp_path / "run.toml"
    path.write_text(text)
    back = smic.load_config(path)
    assert back == cfg and back.sim.min_dls_ratio == 0.25
    assert smic.scenario("model1-wall").sim.min_dls_ratio == 0.0


@pytest.mark.parametrize("bad", [-0.1, 1.0, math.nan])
def test_core_rejects_bad_min_dls_ratio(reach_cfg, bad):
    options = smic.prepare(reach_cfg).replace(min_dls_ratio=bad).options
    with pytest.raises(ValueError, match=r"RunOptions.min_dls_ratio = .*: must be in \[0, 1\) "
                                         r"\(0: off\)"):
        _core.simulate(_core.get_model("model1"), options)
