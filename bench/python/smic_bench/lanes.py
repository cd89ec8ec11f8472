"""Lanes: sweep throughput per core with W runs per generated call against one at a time.

For model 1 (1-s runs at dt 1e-4: 10,000 RK4 steps) and model 2 (0.2-s runs at dt 1e-4), the
same points (a grid over ``controller.k_s``) are swept with ``threads = 1`` and ``lanes =
"auto"`` and ``lanes = 1`` alternately in this one process; the throughput is runs per CPU
second of the process (the Python thread preparing the next chunk and the pool thread running
the batch: the cost per core).  Also the C++ batch alone (``_core.BatchJob`` on inputs prepared
once): what the lanes buy without the Python side of a sweep.

A built-in without lane forms (the default package build, ``SMIC_LANES=OFF``) is measured as its
twin: its description under another name, compiled as a user model with ``lanes=True`` (this
CPU's native width) into a temporary cache; the twin's code is the built-in's (one generator).
The compile times of the twin with and without lanes are reported (the lane files' cost).
"""

from __future__ import annotations

import dataclasses
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import smic
from smic import _core

#: target of issue 14: lanes' sweep throughput per core / the scalar batch's, threads = 1
TARGET = 2.5

#: (scenario, t_final [s], runs) per model; quick: tiny horizons
CASES = {"model1": ("model1-wall", 1.0, 32), "model2": ("model2-wall", 0.2, 32)}


def _cpu(fn) -> float:
    c0 = time.process_time()
    fn()
    return time.process_time() - c0


def _model(name: str, cache: Path, s) -> tuple[str, dict]:
    """The model to sweep (the built-in if it has lane forms, else its lane twin) and notes."""
    if _core.get_model(name).lane_widths:
        return name, {"model": name, "twin": False}
    from smic.compile import compile_model

    spec = dataclasses.replace(smic.get_model(name).spec, name=f"{name}_twin")
    notes = {"model": spec.name, "twin": True}
    for lanes in (False, True):  # cold compiles into their own caches: the lane files' cost
        t0 = time.perf_counter()
        m = compile_model(spec, cache=cache / ("lanes" if lanes else "plain"), lanes=lanes)
        notes["compile_s_lanes" if lanes else "compile_s"] = round(time.perf_counter() - t0, 2)
    build = next((cache / "lanes" / "models").glob(f"{spec.name}-*/build.json"))
    notes["compile_seconds"] = json.loads(build.read_text())["seconds"]
    return m.name, notes


def _batch(model: str, cfgs) -> callable:
    """A function that runs the C++ batch alone on inputs prepared once, at a lane width."""
    from smic.analysis import MetricParams, metric_channel_indices

    pm = smic.get_model(model)
    prepared = [(smic.prepare(c).options, MetricParams.of(c, pm).core()) for c in cfgs]
    core = _core.get_model(model)
    channels = metric_channel_indices(pm)

    def go(lanes):
        job = _core.BatchJob(core, channels, 0)
        for opts, mp in prepared:
            job.add(opts, mp)
        job.start(1, lanes)
        job.wait()
        assert all(int(st) == int(_core.Status.OK) for st in job.results()["status"]), model
    return go


def run(s, out: dict) -> None:
    """Fill ``out["lanes"]``: per model, runs per CPU second with lanes and without (sweep and
    C++ batch alone), their ratios, the lane width, the compile times of a twin."""
    res = {"target": TARGET, "native_width": int(_core.native_lane_width()), "models": {}}
    out["lanes"] = res
    names = ["model1"] + (["model2"] if s.model2 and not s.quick else [])
    rounds = 2 if s.quick else 7
    with tempfile.TemporaryDirectory(prefix="smic-bench-lanes-") as tmp:
        for name in names:
            scen, t_final, runs = CASES[name]
            if s.quick:
                t_final, runs = 0.01, 2 * res["native_width"]
            s.say(f"lanes: {name} ...")
            model, notes = _model(name, Path(tmp), s)
            base = smic.scenario(scen).replace({"model": model, "sim.t_final": t_final,
                                                "sim.dt": 1e-4})
            grid = {"controller.k_s": [float(k) for k in np.linspace(0.8, 1.2, runs)]}
            width = int(_core.auto_lane_width(_core.get_model(model)))

            def sweep(lanes):
                df = smic.sweep(base, grid=grid, threads=1, lanes=lanes, progress=False)
                assert df["success"].all() and df.attrs["lanes"] == (width if lanes == "auto"
                                                                     else lanes)
            batch = _batch(model, [base.replace({"controller.k_s": k})
                                   for k in grid["controller.k_s"]])
            cpu = {"sweep_auto": [], "sweep_1": [], "batch_auto": [], "batch_1": []}
            sweep("auto"), sweep(1), batch(0), batch(1)  # warm-up
            for _ in range(rounds):  # alternating: both sides see the same load
                cpu["sweep_auto"].append(_cpu(lambda: sweep("auto")))
                cpu["sweep_1"].append(_cpu(lambda: sweep(1)))
                cpu["batch_auto"].append(_cpu(lambda: batch(0)))
                cpu["batch_1"].append(_cpu(lambda: batch(1)))
            med = {k: statistics.median(v) for k, v in cpu.items()}
            per_pair = {k: statistics.median(b / a for a, b in zip(cpu[f"{k}_auto"], cpu[f"{k}_1"]))
                        for k in ("sweep", "batch")}
            res["models"][name] = {
                **notes, "scenario": scen, "t_final": t_final, "dt": 1e-4, "runs": runs,
                "steps_per_run": int(round(t_final / 1e-4)), "width": width, "rounds": rounds,
                "cpu_s": cpu, "runs_per_cpu_s": {k: runs / v for k, v in med.items()},
                "ratio_sweep": med["sweep_1"] / med["sweep_auto"],
                "ratio_batch": med["batch_1"] / med["batch_auto"],
                "ratio_per_pair": per_pair}
            s.say(f"  lanes {width}: sweep {res['models'][name]['ratio_sweep']:.2f}x, C++ batch "
                  f"{res['models'][name]['ratio_batch']:.2f}x lanes = 1")


def target_rows(out: dict) -> list:
    """``suite.evaluate_targets`` rows: lanes >= 2.5x scalar sweep throughput per core."""
    rows = []
    for name in ("model1", "model2"):
        r = out.get("lanes", {}).get("models", {}).get(name)
        label = f"lanes >= {TARGET:g}x scalar sweep throughput per core, {name.replace('model', 'model ')}"
        if not r:
            rows.append({"target": label, "value": "not measured", "met": None,
                         "evidence": "bench lanes section skipped"})
            continue
        rows.append({"target": label, "value": f"{r['ratio_sweep']:.2f}x",
                     "met": r["ratio_sweep"] >= TARGET,
                     "evidence": f"smic.sweep threads 1, lanes auto ({r['width']}) vs 1, "
                                 f"{r['runs']} runs of {r['t_final']:g} s, median process CPU "
                                 f"of {r['rounds']} alternating rounds; C++ batch alone "
                                 f"{r['ratio_batch']:.2f}x"
                                 + (f"; model {r['model']} (twin)" if r["twin"] else "")})
    return rows


def markdown(out: dict) -> list:
    """The lanes section of ``bench/results.md``."""
    res = out.get("lanes")
    if not res:
        return []
    L = ["", "## Lanes: W runs per generated call (`smic.sweep(lanes=...)`)", "",
         f"Sweeps with `threads = 1`, `lanes = \"auto\"` (width {res['native_width']} on this "
         "CPU) against `lanes = 1`, the same points (a grid over `controller.k_s`), timed "
         "alternately in one process; throughput = runs per CPU second of the process (the "
         "Python thread and the pool thread: the cost per core).  \"C++ batch\": "
         "`_core.BatchJob` alone on inputs prepared once.  A lane run equals `smic.simulate` "
         "bit for bit (`tests/test_lanes.py`).", "",
         "| model | runs × steps | width | sweep runs/CPU s (lanes / 1) | ratio | "
         "C++ batch runs/CPU s (lanes / 1) | ratio |", "|---|---:|---:|---:|---:|---:|---:|"]
    for name, r in res["models"].items():
        rp = r["runs_per_cpu_s"]
        L.append(f"| {r['model']} | {r['runs']} × {r['steps_per_run']:,} | {r['width']} | "
                 f"{rp['sweep_auto']:,.0f} / {rp['sweep_1']:,.0f} | **{r['ratio_sweep']:.2f}x** | "
                 f"{rp['batch_auto']:,.0f} / {rp['batch_1']:,.0f} | {r['ratio_batch']:.2f}x |")
    twins = [r for r in res["models"].values() if r["twin"]]
    if twins:
        L += ["", "This build has no lane forms of the built-ins (`SMIC_LANES=OFF`, the "
              "default): each model above is its **twin**, the built-in's description under "
              "another name compiled with `smic.compile_model(spec, lanes=True)` (one body at "
              "the native width) into a temporary cache.  Cold compile of the twin: "
              + "; ".join(f"{r['model']} {r['compile_s']:.1f} s without lanes, "
                          f"{r['compile_s_lanes']:.1f} s with" for r in twins) + "."]
    return L
