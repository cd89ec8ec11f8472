"""The Python work of a sweep per run, and its share of the run (issue 14, item 3: <= 2 %).

Model 1 (``model1-wall``), 1-s runs at dt 1e-4 (10,000 RK4 steps), a grid over
``controller.k_s``, threads = 1, in one process with the sides alternated:

python per run
    The **Python work timed directly**: the calling thread's CPU time (``time.thread_time``)
    over ``smic.sweep(...)``.  That thread does all of the sweep's Python work (validating each
    point, preparing its inputs, adding it to the batch, collecting, the DataFrame) while the
    C++ pool's worker thread runs the runs with the GIL released (the calling thread waits in
    ``BatchJob.wait``, which sleeps).  Per run: the slope between a sweep of ``n`` and one of
    ``2 n`` runs, so the per-sweep part (the base's design and validation, its TOML in
    ``df.attrs``, the DataFrame's setup) is reported apart as ``fixed``.  (The wall time of a
    sweep minus the C++ batch alone would hide the Python work: with 2 cores it overlaps the
    batch of the previous chunk.)
compute per run
    The C++ batch alone (``_core.BatchJob``, 1 thread) on the same runs' inputs built
    beforehand: process CPU time / runs.
share
    python per run / compute per run.
breakdown
    The per-point steps timed alone (thread CPU): validation (``PointBuilder.build``), inputs
    (``PointPreparer``), metric constants and ``BatchJob.add``.
"""

from __future__ import annotations

import resource
import statistics
import time

import numpy as np

import smic
from smic import _core
from smic.analysis import MetricParams, metric_channel_indices
from smic.config.points import PointBuilder
from smic.simulate import PointPreparer

#: issue 14's target: per-run Python work of a sweep <= this share of the run [%]
TARGET_SHARE_PCT = 2.0


def case(t_final=1.0, dt=1e-4, runs=48):
    """The base config and the points of the measurement (a grid over controller.k_s)."""
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": t_final, "sim.dt": dt})
    return cfg, [{"controller.k_s": float(k)} for k in np.linspace(0.5, 3.0, runs)]


def prepared_runs(cfg, points):
    """(run inputs, metric constants of the batch runner) of every point, as the sweep makes
    them (PointBuilder, PointPreparer)."""
    b = PointBuilder(cfg)
    pp = PointPreparer(b.start, list(points[0]) if points else [], meta=False)
    model = smic.get_model(cfg.model)
    return [(pp(c), MetricParams.of(c, model).core()) for c in map(b.build, points)]


def runner(model, runs, threads):
    """The C++ batch alone on prepared ``runs`` (:func:`prepared_runs`), ``threads`` threads."""
    job = _core.BatchJob(_core.get_model(model), metric_channel_indices(smic.get_model(model)))
    for r, metric in runs:
        job.add(r.options, metric)
    job.start(threads)
    job.wait()
    return job


def _process_cpu() -> float:
    """CPU time of this process, all threads [s] (getrusage: microseconds, not os.times' ticks)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _thread_cpu(fn) -> float:
    c = time.thread_time()
    fn()
    return time.thread_time() - c


def point_breakdown(cfg, points, repeat=3) -> dict:
    """Thread CPU per point [us] of each step of the sweep's per-point work, best of ``repeat``
    (fresh builders each time: nothing memoised from the previous repetition)."""
    model = smic.get_model(cfg.model)
    chans = metric_channel_indices(model)
    cols = list(points[0])
    best = {"validate": np.inf, "inputs": np.inf, "add": np.inf}
    for _ in range(repeat):
        b = PointBuilder(cfg)
        pp = PointPreparer(b.start, cols, meta=False)
        b.build(points[0])  # the one-off recording of the base's checks: not per point
        cfgs = []
        tv = _thread_cpu(lambda: cfgs.extend(b.build(p) for p in points))
        runs = []
        ti = _thread_cpu(lambda: runs.extend(pp(c) for c in cfgs))
        job = _core.BatchJob(_core.get_model(cfg.model), chans)
        ta = _thread_cpu(lambda: [job.add(r.options, MetricParams.of(c, model).core())
                                  for r, c in zip(runs, cfgs)])
        for k, t in (("validate", tv), ("inputs", ti), ("add", ta)):
            best[k] = min(best[k], t / len(points) * 1e6)
    return best


def measure(cfg, points, rounds=3) -> dict:
    """Per-run Python [us] (slope of the sweep's calling-thread CPU between n and 2n runs),
    fixed per-sweep Python [ms], compute per run [us] (the C++ batch alone), share [%]."""
    n = len(points)
    more = points + [{k: v * 1.01 for k, v in p.items()} for p in points]  # 2n distinct values
    runs = prepared_runs(cfg, points)
    smic.sweep(cfg, points=points[:2], threads=1, progress=False)  # warm up (imports, pool)
    py_n, py_2n, comp = [], [], []
    for _ in range(rounds):  # alternated: a change of load hits every side alike
        py_n.append(_thread_cpu(lambda: smic.sweep(cfg, points=points, threads=1,
                                                   progress=False)))
        py_2n.append(_thread_cpu(lambda: smic.sweep(cfg, points=more, threads=1,
                                                    progress=False)))
        c = _process_cpu()
        runner(cfg.model, runs, 1)
        comp.append(_process_cpu() - c)
    # the slope of each alternated pair, then their median: robust to one noisy sweep
    per_run = statistics.median((b - a) / n for a, b in zip(py_n, py_2n))
    a = statistics.median(py_n)
    compute = statistics.median(comp) / n
    return {"runs": n, "steps": int(round(cfg.sim.t_final / cfg.sim.dt)),
            "python_per_run_us": per_run * 1e6, "python_fixed_ms": (a - per_run * n) * 1e3,
            "compute_per_run_us": compute * 1e6,
            "share_pct": 100.0 * per_run / compute if compute > 0 else float("nan"),
            "sweep_python_cpu_s": {"n": py_n, "2n": py_2n}, "runner_cpu_s": comp}


def run(s, out: dict) -> None:
    """Fill ``out["sweep_tax"]`` (``s``: :class:`smic_bench.suite.Settings`)."""
    t_final, runs, rounds = (0.01, 8, 1) if s.quick else (1.0, 192, 7)
    cfg, points = case(t_final=t_final, runs=runs)
    s.say(f"sweep tax: {runs} and {2 * runs} runs of {t_final:g} s, {rounds} rounds")
    res = measure(cfg, points, rounds)
    res["breakdown_us"] = point_breakdown(cfg, points, repeat=1 if s.quick else 3)
    res["t_final"], res["dt"] = t_final, cfg.sim.dt
    out["sweep_tax"] = res


def markdown(out: dict) -> list:
    """The report's lines of :func:`run`'s numbers (none if it did not run)."""
    r = out.get("sweep_tax")
    if not r:
        return []
    b = r["breakdown_us"]
    return ["", "## Python work of a sweep per run (issue 14)", "",
            f"`model1-wall`, {r['runs']} and {2 * r['runs']} runs of {r['t_final']:g} s at "
            f"dt {r['dt']:g} ({r['steps']:,} RK4 steps), a grid over `controller.k_s`, "
            "threads = 1.  Python per run: the calling thread's CPU time over `smic.sweep` "
            "(all of its Python work; the C++ runs are on the pool's thread), the slope between "
            "the two sizes; compute per run: the C++ batch alone on the same inputs (process "
            "CPU time).  `bench/python/smic_bench/sweep_tax.py`.", "",
            "| per run | µs | share of the run |", "|---|---:|---:|",
            f"| Python work of `smic.sweep` | {r['python_per_run_us']:,.1f} | "
            f"{r['share_pct']:.2f} % |",
            f"| of it: validation (`PointBuilder.build`) | {b['validate']:,.1f} | "
            f"{100 * b['validate'] / r['compute_per_run_us']:.2f} % |",
            f"| of it: run inputs (`PointPreparer`) | {b['inputs']:,.1f} | "
            f"{100 * b['inputs'] / r['compute_per_run_us']:.2f} % |",
            f"| of it: metric constants + `BatchJob.add` | {b['add']:,.1f} | "
            f"{100 * b['add'] / r['compute_per_run_us']:.2f} % |",
            f"| the run itself (C++ batch, 1 thread) | {r['compute_per_run_us']:,.0f} | 100 % |",
            "", f"Per sweep, once: {r['python_fixed_ms']:.1f} ms of Python (the base's "
            "validation and translation, its TOML in `df.attrs`, the DataFrame)."]


def target_rows(out: dict) -> list:
    """The row of ``suite.evaluate_targets``."""
    r = out.get("sweep_tax")
    if not r:
        return []
    return [{"target": f"per-run Python share of a sweep <= {TARGET_SHARE_PCT:g} % "
                       "(1-s model-1 runs, dt 1e-4)",
             "value": f"{r['share_pct']:.2f} %", "met": r["share_pct"] <= TARGET_SHARE_PCT,
             "evidence": f"{r['python_per_run_us']:.1f} us Python (calling-thread CPU of "
                         f"smic.sweep, slope n -> 2n) / {r['compute_per_run_us']:.0f} us per run "
                         "(C++ batch alone), threads = 1"}]
