"""Sweep throughput per core (threads = 1) with lanes against the scalar batch, one process.

``python bench/python/bench_lanes.py [--runs 16] [--t-final 1.0] [--rounds 3]``: the same
points (1-s runs at dt 1e-4 of model 1, shorter for model 2) swept with lanes = 1, 2, 4, 8
alternately; prints runs/s and the ratio to lanes = 1 (median over rounds).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import smic


def sweep_seconds(cfg, grid, lanes):
    t0 = time.perf_counter()
    df = smic.sweep(cfg, grid=grid, threads=1, lanes=lanes, progress=False)
    dt = time.perf_counter() - t0
    assert df["success"].all()
    return dt


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--t-final", type=float, default=1.0)
    a = ap.parse_args(argv)
    for name, t_final in (("model1-wall", a.t_final), ("model2-wall", a.t_final / 5)):
        cfg = smic.scenario(name).replace({"sim.t_final": t_final, "sim.dt": 1e-4})
        grid = {"controller.k_s": list(np.linspace(0.8, 1.2, a.runs))}
        times = {w: [] for w in (1, 2, 4, 8)}
        for _ in range(a.rounds):
            for w in times:
                times[w].append(sweep_seconds(cfg, grid, w))
        base = np.median(times[1])
        print(f"{name}: {a.runs} runs of {t_final} s at dt 1e-4, threads 1")
        for w, ts in times.items():
            med = float(np.median(ts))
            print(f"  lanes {w}: {a.runs / med:8.2f} runs/s  {base / med:5.2f}x lanes 1")


if __name__ == "__main__":
    main()
