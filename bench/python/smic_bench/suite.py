"""The benchmark run behind ``python bench/run.py``: C++ microbenchmarks, smic from Python, and
the peers on the same closed loop, each checked against smic before it is timed."""

from __future__ import annotations

import dataclasses
import datetime
import json
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import smic

from . import BENCH, ROOT, bound, cppbench, lanes, machine, scaling, sweep_tax
from .timing import measure, paired

#: issue 6's targets on this machine (ratios from one run; absolute ns as orientation)
TARGETS = {
    "rk4_step_ns": 300.0, "rk4_step_stretch_ns": 200.0,
    "vs_casadi_compiled": 1.25, "vs_casadi_vm": 10.0, "vs_numpy": 500.0, "vs_mujoco": 15.0,
    "model2_step_ns": 2500.0, "model2_step_stretch_ns": 1500.0, "simulate_overhead_us": 50.0,
}

#: agreement tolerances: max_i |x_peer,i - x_smic,i| / max(1, |x_smic,i|) at the check horizon
TOL_RK4 = 1e-9     # same RK4 at the same dt: only round-off may differ
TOL_ADAPTIVE = 1e-6  # solve_ivp RK45 at rtol 1e-10, atol 1e-12 against RK4 at dt = 0.2 ms
TOL_PASSIVE = 1e-9   # MuJoCo RK4 vs smic RK4 on the same passive equations


@dataclass
class Settings:
    """What to run.  ``quick`` shrinks every horizon and repetition (smoke tests)."""

    build_dir: Path = ROOT / "build" / "bench"
    repetitions: int = 15
    min_time: float = 0.1
    check_seconds: float = 5.0   # agreement horizon of the closed-loop peers (contact at ~4.1 s)
    peers: tuple = ("numpy", "scipy", "casadi_vm", "casadi_compiled", "mujoco")
    cpp: bool = True
    model2: bool = True
    quick: bool = False
    log: object = field(default=sys.stderr, repr=False)

    def say(self, msg):
        print(msg, file=self.log, flush=True)


def rel_err(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


def smic_state(cfg, seconds, u_fixed=None):
    """smic's state at ``seconds`` (the reference every peer must reproduce)."""
    n = int(round(seconds / cfg.sim.dt))
    r = smic.simulate(cfg, {"sim.t_final": n * cfg.sim.dt, "sim.record_every": n},
                      u_fixed=u_fixed)
    nx = len([c for c in r.channels if c.split(".")[0] in ("q", "qd", "zc", "is")])
    return np.array(r.data[-1, :nx])


# ------------------------------------------------------------------------------------------ C++
def run_cpp(s: Settings, out: dict) -> None:
    from .fixture import write_fixture

    why = cppbench.tools_missing()
    if why:
        out["cpp_skipped"] = why
        s.say(f"C++ microbenchmarks skipped: {why}")
        return
    s.say(f"building bench/cpp in {s.build_dir} ...")
    t0 = time.perf_counter()
    exes = cppbench.build(s.build_dir)
    out["cpp_build_seconds"] = round(time.perf_counter() - t0, 1)
    exe = exes["gbench"] or exes["builtin"]
    if exes.get("profile"):  # the bare step loop for callgrind (bound.py)
        out["cpp_profile"] = str(exes["profile"])
    out["cpp_backend"] = "google-benchmark" if exes["gbench"] else "builtin"
    out["cpp"] = {}
    scen = [("model1", "model1-wall", ".", BENCH / "mjcf" / "model1_passive.xml")]
    if s.model2 and "model2-wall" in smic.list_scenarios():
        scen.append(("model2", "model2-wall",
                     "^(step/|run/1s$|fn/cl_rhs_nominal$|fn/cl_rhs$|core/)", None))
    for model, sc, filt, mjcf in scen:
        fx = write_fixture(Path(s.build_dir) / f"fixture_{sc}.txt", sc)
        s.say(f"C++ microbenchmarks of {model} ({sc}, {out['cpp_backend']}) ...")
        res = cppbench.run(exe, fx, json_out=Path(s.build_dir) / f"cpp_{model}.json",
                           repetitions=2 if s.quick else s.repetitions,
                           min_time=0.01 if s.quick else s.min_time, filter=filt, mjcf=mjcf)
        for line in res.pop("stderr").splitlines():
            if "WARNING" in line:
                if "Library was built as DEBUG" in line:  # Debian's libbenchmark, not smic
                    line += (" (this is Google Benchmark's own library; smic's flags are in the "
                             "context below)")
                s.say(line)
                if line not in out.get("warnings", []):
                    out.setdefault("warnings", []).append(line)
        res.pop("stdout")
        out["cpp"][model] = res


# --------------------------------------------------------------------------------------- Python
def run_smic_python(s: Settings, out: dict) -> None:
    base = smic.scenario("model1-wall")
    n = 2000 if s.quick else 40_000
    res = {}
    for integ in ("rk4", "heun", "semi_implicit_euler"):
        cfg = base.replace({"sim.integrator": integ, "sim.t_final": n * base.sim.dt,
                            "sim.record_every": n})
        res[integ] = measure(lambda: smic.simulate(cfg), repeat=s.repetitions, per=n)
        res[integ]["steps"] = n
    out["smic_python"] = res
    one = base.replace({"sim.t_final": base.sim.dt, "sim.record_every": 1})
    m = measure(lambda: smic.simulate(one), repeat=30 if s.quick else 300, warmup=3)
    out["simulate_call"] = {k: v / 1e3 for k, v in m.items() if k.endswith(("median", "min"))}
    out["simulate_call"]["unit"] = "us"
    # the same call on a new (equal) Config object each time, and prepare() for new plant
    # parameters: the per-Config memo does not help there (Config creation itself not timed)
    n_new = 10 if s.quick else 60
    d = one.to_dict()
    fresh = iter([smic.Config.from_dict(d) for _ in range(n_new + 1)])
    m = measure(lambda: smic.simulate(next(fresh)), repeat=n_new, warmup=1)
    out["simulate_call_new_config"] = {k: v / 1e3 for k, v in m.items()
                                       if k.endswith(("median", "min"))}
    newk = iter([smic.Config.from_dict({**d, "plant": {"k": 2000.0 + i}})
                 for i in range(n_new + 1)])
    m = measure(lambda: smic.prepare(next(newk)), repeat=n_new, warmup=1)
    out["prepare_new_parameters"] = {k: v / 1e3 for k, v in m.items()
                                     if k.endswith(("median", "min"))}
    s.say(f"smic from Python: RK4 {res['rk4']['cpu_median']:.0f} ns/step; one 1-step "
          f"simulate() call {out['simulate_call']['cpu_median']:.1f} us (median CPU)")


def run_peers(s: Settings, out: dict) -> None:
    cfg = smic.scenario("model1-wall")
    run = smic.prepare(cfg)
    model = smic.get_model("model1")
    dt = cfg.sim.dt
    check_s = 0.2 if s.quick else s.check_seconds
    x_ref = smic_state(cfg, check_s)
    n_check = int(round(check_s / dt))
    peers = out["peers"] = {}
    # smic itself, timed alternately with every peer (the ratio's reference in this run)
    n_ref = 2000 if s.quick else 40_000
    ref_cfg = cfg.replace({"sim.t_final": n_ref * dt, "sim.record_every": n_ref})

    def smic_ref():
        smic.simulate(ref_cfg)

    def timed(fn, per, repeat=3, warmup=1):
        return paired(fn, per, smic_ref, n_ref, repeat=repeat, warmup=warmup)

    def record(name, label, err, tol, horizon, timing, steps, **notes):
        ok = err <= tol
        peers[name] = {"label": label, "check": {"horizon_s": horizon, "max_rel_err": err,
                                                 "tol": tol, "ok": ok},
                       "timing": timing, "steps_timed": steps, **notes}
        s.say(f"  {name:16s} agrees to {err:.2e} (tol {tol:g}) over {horizon:g} s; "
              + (f"{timing['cpu_median']:.0f} ns/step" if timing else "not timed"))

    if "numpy" in s.peers:
        from .numpy_peer import NumpyClosedLoop

        s.say(f"NumPy peer: agreement over {check_s:g} s ({n_check} RK4 steps in Python) ...")
        p = NumpyClosedLoop(run, model)
        err = rel_err(p.simulate(n_check), x_ref)
        n = 50 if s.quick else 500
        tm = timed(lambda: p.simulate(n), n, warmup=0) if err <= TOL_RK4 else None
        record("numpy", "NumPy hand loop, RK4 (same closed loop)", err, TOL_RK4, check_s, tm, n)

    if "scipy" in s.peers:
        from scipy.integrate import solve_ivp

        from .numpy_peer import NumpyClosedLoop

        p = NumpyClosedLoop(run, model)
        opts = dict(method="RK45", rtol=1e-10, atol=1e-12)
        sol = solve_ivp(p.rhs, (0.0, n_check * dt), p.initial_state(), **opts)
        err = rel_err(sol.y[:, -1], x_ref)
        horizon = 0.05 if s.quick else 1.0
        nh = int(round(horizon / dt))
        nfev = []

        def go():
            r = solve_ivp(p.rhs, (0.0, nh * dt), p.initial_state(), **opts)
            nfev.append(r.nfev)

        tm = timed(go, nh, warmup=0) if err <= TOL_ADAPTIVE else None
        record("scipy", "scipy solve_ivp RK45 (rtol 1e-10) on the NumPy RHS; ns per 0.2 ms "
               "of simulated time", err, TOL_ADAPTIVE, check_s, tm, nh,
               nfev=nfev[-1] if nfev else None, check_nfev=int(sol.nfev))

    if "casadi_vm" in s.peers or "casadi_compiled" in s.peers:
        from .casadi_peer import CasadiPeer

        n = 250 if s.quick else 5000
        nc = n * max(1, int(round(n_check / n)))
        x_ref_c = x_ref if nc == n_check else smic_state(cfg, nc * dt)
        t0 = time.perf_counter()
        cp = CasadiPeer(run, model, n)
        build_s = time.perf_counter() - t0
        if "casadi_vm" in s.peers:
            err = rel_err(cp.simulate(nc, compiled=False), x_ref_c)
            x0 = cp.x0()
            tm = timed(lambda: cp.run_vm(x0), n) if err <= TOL_RK4 else None
            record("casadi_vm", f"CasADi only: RK4 step of {cp.variant}, mapaccum, virtual "
                   "machine", err, TOL_RK4, nc * dt, tm, n, build_seconds=round(build_s, 2),
                   step_instructions=int(cp.step.n_instructions()))
        if "casadi_compiled" in s.peers:
            with tempfile.TemporaryDirectory(prefix="smic_bench_casadi_") as wd:
                cp.compile(wd)
                err = rel_err(cp.simulate(nc, compiled=True), x_ref_c)
                x0 = cp.x0()
                tm = (timed(lambda: cp.run_compiled(x0), n, repeat=max(5, s.repetitions))
                      if err <= TOL_RK4 else None)
            record("casadi_compiled", f"CasADi only: RK4 step of {cp.variant}, mapaccum, "
                   f"generated C ({' '.join(cp.flags)}) via casadi.external", err, TOL_RK4,
                   nc * dt, tm, n, compile_seconds=round(cp.compile_seconds, 1))

    if "mujoco" in s.peers:
        try:
            from .mujoco_peer import MujocoPeer
            import mujoco  # noqa: F401
        except ImportError as exc:
            out.setdefault("skipped", {})["mujoco"] = f"mujoco not importable ({exc})"
            s.say("MuJoCo peer skipped: pip install mujoco")
        else:
            pcfg = cfg.replace({"environment.surface.enabled": False})
            prun = smic.prepare(pcfg)
            horizon = 0.2 if s.quick else 1.0
            nm = int(round(horizon / dt))
            u = np.zeros(model.nslow)
            xs = smic_state(pcfg, horizon, u_fixed=u)[:model.nq + model.nv]
            mp = MujocoPeer(prun, dict(pcfg.plant), u)
            err = rel_err(mp.simulate(nm), xs)
            tm = timed(lambda: mp.simulate(nm), nm, warmup=0) if err <= TOL_PASSIVE else None
            record("mujoco_python", "MuJoCo mj_step RK4, PASSIVE mechanism (no controller), "
                   "Python loop", err, TOL_PASSIVE, horizon, tm, nm)
            err_r = rel_err(mp.rollout(nm), xs)
            tm = timed(lambda: mp.rollout(nm), nm, warmup=1) if err_r <= TOL_PASSIVE else None
            record("mujoco_rollout", "MuJoCo mj_step RK4, PASSIVE mechanism (no controller), "
                   "mujoco.rollout (C loop)", err_r, TOL_PASSIVE, horizon, tm, nm)
            # the C++ loop over mj_step (no Python) is in the microbenchmarks; agreement is the
            # same model and integrator, checked here
            mjc = out.get("cpp", {}).get("model1", {}).get("benchmarks", {}).get(
                "mujoco/passive_rk4_step")
            rk4c = out.get("cpp", {}).get("model1", {}).get("benchmarks", {}).get("step/rk4")
            if mjc and rk4c:
                peers["mujoco_cpp"] = {
                    "label": "MuJoCo mj_step RK4, PASSIVE mechanism (no controller), C++ loop",
                    "check": dict(peers["mujoco_python"]["check"]),
                    "timing": {"cpu_median": mjc["cpu_median"], "cpu_min": mjc["cpu_min"],
                               "cpu_cv": mjc["cpu_cv"], "wall_median": mjc["real_median"],
                               "repeat": len(mjc["cpu_ns"]),
                               "ratio": mjc["cpu_median"] / rk4c["cpu_median"],
                               "ref": {"cpu_median": rk4c["cpu_median"],
                                       "what": "C++ step/rk4, same interleaved C++ run"}},
                    "steps_timed": mjc["iterations"]}


# -------------------------------------------------------------------------------------- targets
def smic_reference_step(out) -> tuple:
    """(ns per RK4 step of model 1, where it comes from): the C++ step if measured."""
    b = out.get("cpp", {}).get("model1", {}).get("benchmarks", {}).get("step/rk4")
    if b:
        return b["cpu_median"], (f"C++ microbenchmark step/rk4, median CPU time of "
                                 f"{len(b['cpu_ns'])} repetitions (min {b['cpu_min']:.0f} ns)")
    return out["smic_python"]["rk4"]["cpu_median"], "smic.simulate from Python, 40000 steps"


def evaluate_targets(out) -> list:
    t = TARGETS
    ref, src = smic_reference_step(out)
    refs = [p["timing"]["ref"]["cpu_median"] for p in out.get("peers", {}).values()
            if p.get("timing") and "ref" in p["timing"] and "cpu_ns" in p["timing"]["ref"]]
    if refs:
        src += (f"; smic from Python timed alternately with the peers: median "
                f"{float(np.median(refs)):.0f} ns over {len(refs)} pairings")
    rows = [{"target": f"model-1 RK4 step <= {t['rk4_step_ns']:.0f} ns (stretch "
                       f"{t['rk4_step_stretch_ns']:.0f})", "value": f"{ref:.0f} ns",
             "met": ref <= t["rk4_step_ns"], "evidence": src}]
    peers = out.get("peers", {})
    for key, peer, what in (("vs_casadi_compiled", "casadi_compiled", "CasADi compiled mapaccum"),
                            ("vs_casadi_vm", "casadi_vm", "CasADi VM"),
                            ("vs_numpy", "numpy", "NumPy loop"),
                            ("vs_mujoco", "mujoco_cpp", "MuJoCo passive RK4 step (C++)")):
        pr = peers.get(peer)
        if peer == "mujoco_cpp" and not pr:
            pr = peers.get("mujoco_rollout")
            what = "MuJoCo passive RK4 step (mujoco.rollout)"
        if not pr or not pr.get("timing"):
            rows.append({"target": f">= {t[key]:g}x faster than {what}", "value": "not measured",
                         "met": None, "evidence": "peer skipped or failed its agreement check"})
            continue
        tm = pr["timing"]
        ratio = tm.get("ratio", tm["cpu_median"] / ref)
        rref = tm.get("ref", {}).get("cpu_median", ref)
        rows.append({"target": f">= {t[key]:g}x faster than {what}", "value": f"{ratio:.2f}x",
                     "met": ratio >= t[key],
                     "evidence": f"{tm['cpu_median']:.0f} ns / {rref:.0f} ns per step, timed "
                                 + ("alternately with smic" if "ratio" in tm and peer != "mujoco_cpp"
                                    else "in the same interleaved C++ run")})
    m2 = out.get("cpp", {}).get("model2", {}).get("benchmarks", {}).get("step/rk4")
    if m2:
        rows.append({"target": f"model-2 RK4 step <= {t['model2_step_ns']:.0f} ns (stretch "
                               f"{t['model2_step_stretch_ns']:.0f})",
                     "value": f"{m2['cpu_median']:.0f} ns", "met": m2["cpu_median"] <= t["model2_step_ns"],
                     "evidence": f"C++ microbenchmark step/rk4 on model2-wall, median CPU time "
                                 f"(min {m2['cpu_min']:.0f} ns)"})
    rows += bound.target_rows(out)
    sc = out.get("simulate_call")
    if sc:
        rk4 = out["smic_python"]["rk4"]["cpu_median"] / 1e3
        over = sc["cpu_median"] - rk4
        rows.append({"target": f"Python overhead of one simulate() call < "
                               f"{t['simulate_overhead_us']:.0f} us",
                     "value": f"{over:.1f} us", "met": over < t["simulate_overhead_us"],
                     "evidence": f"1-step simulate() {sc['cpu_median']:.1f} us median CPU minus "
                                 f"one RK4 step"})
    rows += sweep_tax.target_rows(out)
    rows += lanes.target_rows(out)
    return rows + scaling.targets(out)


def run_all(s: Settings, command: str = "") -> dict:
    out = {"command": command, "date": datetime.datetime.now().isoformat(timespec="seconds"),
           "machine": machine.info(), "settings": {f.name: (str(getattr(s, f.name)) if f.name == "build_dir"
                                                    else getattr(s, f.name))
                                             for f in dataclasses.fields(s) if f.name != "log"},
           "tolerances": {"rk4": TOL_RK4, "adaptive": TOL_ADAPTIVE, "passive": TOL_PASSIVE}}
    out["machine"]["load_avg_start"] = out["machine"].pop("load_avg")
    if s.cpp:
        run_cpp(s, out)
    run_smic_python(s, out)
    run_peers(s, out)
    bound.run(s, out)
    sweep_tax.run(s, out)
    scaling.run(s, out)
    lanes.run(s, out)
    out["machine"]["load_avg_end"] = machine.load()
    out["targets"] = evaluate_targets(out)
    return out


def dump_json(out, path) -> None:
    Path(path).write_text(json.dumps(out, indent=1, default=float) + "\n")
