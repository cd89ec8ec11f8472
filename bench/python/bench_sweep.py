"""Sweep throughput: the C++ batch runner vs a Python loop over smic.simulate, thread scaling,
Python overhead per run, and the peak RSS of a large metrics-only sweep.

Usage::

    python bench/python/bench_sweep.py [--runs 48] [--t-final 1.0] [--dt 1e-4] [--json out.json]
    python bench/python/bench_sweep.py --rss-runs 100000     # peak RSS of a 100k-run sweep

Model 1, wall scenario, runs of ``--t-final`` seconds at ``--dt`` (the issue's reference: 1 s at
1e-4 s, 10,000 RK4 steps), a grid over ``controller.k_s``.  Every number is the best of
``--repeat`` repetitions measured in this one process, so ratios are comparable; the machine's
load average is printed next to them (the machine is shared: absolute times vary).

What is timed
-------------
loop        ``smic.simulate(cfg.replace(point))`` for every point (records every
            ``sim.record_every`` steps and builds a SimResult, as a user's loop would)
sweep T     ``smic.sweep(cfg, grid=..., threads=T)``: validation + inputs per run in Python
            (pipelined with the C++ batch), metrics online in C++
runner T    the C++ batch alone (``_core.BatchJob`` on pre-built inputs, T threads): the
            compute a run costs in a batch
overhead    per run: the point's validation (PointBuilder) and run inputs (PointPreparer: the
            stages of prepare a swept path changes; a sweep run equals a single run bit for
            bit) and the batch binding (metric constants + add), timed alone in thread CPU
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

import smic
from smic_bench.sweep_tax import point_breakdown, prepared_runs, runner


def _load() -> str:
    a, b, c = os.getloadavg()
    return f"{a:.2f} {b:.2f} {c:.2f}"


def _cpu() -> float:
    """CPU time of this process, all threads [s]."""
    t = os.times()
    return t.user + t.system


def _best(fn, repeat):
    """(best wall, median wall, CPU time of the best repetition) [s]."""
    times = []
    for _ in range(repeat):
        c = _cpu()
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t, _cpu() - c))
    best = min(times)
    return best[0], float(np.median([w for w, _ in times])), best[1]


def rss_only(n, t_final, dt, threads) -> int:
    """A metrics-only sweep of n runs; prints the peak RSS (ru_maxrss) of this process."""
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": t_final, "sim.dt": dt})
    import pandas  # noqa: F401  (count it in the baseline)

    base_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    ks = np.linspace(0.2, 5.0, n)
    t = time.perf_counter()
    df = smic.sweep(cfg, points={"controller.k_s": ks}, threads=threads, progress=False,
                    metrics=None)
    wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"runs": n, "ok": int(df["success"].sum()), "wall_s": wall,
                      "runs_per_s": n / wall, "rss_after_imports_MB": base_rss,
                      "peak_rss_MB": peak, "df_MB": df.memory_usage(deep=True).sum() / 2**20,
                      "load": _load()}))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=48)
    ap.add_argument("--t-final", type=float, default=1.0)
    ap.add_argument("--dt", type=float, default=1e-4)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rss-runs", type=int, default=0,
                    help="instead: run a metrics-only sweep of this many runs in a fresh "
                         "process and report its peak RSS")
    ap.add_argument("--threads", type=int, default=2, help="threads of the RSS sweep")
    ap.add_argument("--_rss_child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", help="also write the numbers to this file")
    a = ap.parse_args(argv)
    if a._rss_child:
        return rss_only(a.rss_runs, a.t_final, a.dt, a.threads)
    if a.rss_runs:
        cmd = [sys.executable, __file__, "--_rss_child", "--rss-runs", str(a.rss_runs),
               "--t-final", str(a.t_final), "--dt", str(a.dt), "--threads", str(a.threads)]
        print(f"load before: {_load()}", flush=True)
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        print(out.strip())
        print(f"load after: {_load()}")
        if a.json:
            with open(a.json, "w") as fh:
                fh.write(out)
        return 0

    cfg = smic.scenario("model1-wall").replace({"sim.t_final": a.t_final, "sim.dt": a.dt})
    ks = [float(k) for k in np.linspace(0.5, 3.0, a.runs)]
    points = [{"controller.k_s": k} for k in ks]
    nsteps = int(round(a.t_final / a.dt))
    print(f"model1-wall, {a.runs} runs of {a.t_final:g} s at dt = {a.dt:g} s ({nsteps} RK4 "
          f"steps each), best of {a.repeat}; CPUs available: {len(os.sched_getaffinity(0))}")
    print(f"load average before: {_load()}")
    res: dict = {"runs": a.runs, "t_final": a.t_final, "dt": a.dt, "steps": nsteps,
                 "load_before": _load()}

    import warnings

    def loop():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for p in points:
                smic.simulate(cfg.replace(p))

    smic.sweep(cfg, points=points[:2], threads=1, progress=False)  # warm up (imports, pool)
    runs = prepared_runs(cfg, points)
    variants = {
        "loop": loop,
        "sweep1": lambda: smic.sweep(cfg, points=points, threads=1, progress=False),
        "sweep2": lambda: smic.sweep(cfg, points=points, threads=2, progress=False),
        "runner1": lambda: runner("model1", runs, 1),
        "runner2": lambda: runner("model1", runs, 2),
    }
    # interleaved repetitions: a load change on the shared machine hits every variant alike
    got = {k: [] for k in variants}
    for _ in range(a.repeat):
        for k, fn in variants.items():
            got[k].append(_best(fn, 1))
    for k in variants:
        w, _, c = min(got[k])
        res[f"{k}_s"], res[f"{k}_cpu_s"] = w, c
    # the Python work per point, timed alone (thread CPU): smic_bench.sweep_tax
    bd = point_breakdown(cfg, points, a.repeat)
    res["load_after"] = _load()
    n = a.runs
    compute = res["runner1_s"] / n
    res.update({
        "compute_per_run_ms": compute * 1e3,
        "ns_per_step": compute / nsteps * 1e9,
        "config_per_run_us": bd["validate"], "prepare_per_run_us": bd["inputs"],
        "add_per_run_us": bd["add"],
        "speedup_sweep1_vs_loop": res["loop_s"] / res["sweep1_s"],
        "speedup_sweep2_vs_loop": res["loop_s"] / res["sweep2_s"],
        "scaling_runner_1_to_2": res["runner1_s"] / res["runner2_s"],
        "scaling_sweep_1_to_2": res["sweep1_s"] / res["sweep2_s"],
        # cores the 2-thread runner actually got, and CPU per run 1 vs 2 threads (parallel
        # efficiency: 1 = no overhead from running in parallel)
        "runner2_cores_obtained": res["runner2_cpu_s"] / res["runner2_s"],
        "runner_cpu_efficiency_2": res["runner1_cpu_s"] / res["runner2_cpu_s"],
        "sweep1_overhead_per_run_us": (res["sweep1_s"] - res["runner1_s"]) / n * 1e6,
    })
    print(f"\n{'':28s} {'wall [s]':>9s} {'runs/s':>9s}")
    for key, label in (("loop_s", "Python loop of simulate"), ("sweep1_s", "smic.sweep, 1 thread"),
                       ("sweep2_s", "smic.sweep, 2 threads"), ("runner1_s", "C++ runner, 1 thread"),
                       ("runner2_s", "C++ runner, 2 threads")):
        print(f"  {label:26s} {res[key]:9.3f} {n / res[key]:9.1f}")
    print(f"\ncompute per run (runner, 1 thread): {res['compute_per_run_ms']:.2f} ms "
          f"({res['ns_per_step']:.0f} ns/step incl. metric samples)")
    print(f"speed-up vs the Python loop: sweep 1 thread {res['speedup_sweep1_vs_loop']:.2f}x, "
          f"2 threads {res['speedup_sweep2_vs_loop']:.2f}x")
    print(f"scaling 1 -> 2 threads: C++ runner {res['scaling_runner_1_to_2']:.2f}x, "
          f"smic.sweep {res['scaling_sweep_1_to_2']:.2f}x")
    print(f"  2-thread runner: {res['runner2_cores_obtained']:.2f} cores obtained on average "
          f"(CPU / wall); CPU per run 1 thread / 2 threads = "
          f"{res['runner_cpu_efficiency_2']:.2f}")
    pc = 100.0 / (compute * 1e6)
    print(f"Python work per run: validation {res['config_per_run_us']:.0f} us "
          f"({res['config_per_run_us'] * pc:.1f} %), inputs {res['prepare_per_run_us']:.0f} us "
          f"({res['prepare_per_run_us'] * pc:.1f} %), metric constants + batch add "
          f"{res['add_per_run_us']:.0f} us ({res['add_per_run_us'] * pc:.2f} %) of the run's "
          "compute (thread CPU; the share of a whole sweep: smic_bench.sweep_tax)")
    print(f"sweep (1 thread) minus runner (1 thread): {res['sweep1_overhead_per_run_us']:.0f} us "
          f"per run ({res['sweep1_overhead_per_run_us'] * pc:.1f} %)")
    print(f"load average after: {res['load_after']}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
