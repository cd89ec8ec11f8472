"""ns per closed-loop step (SMIC + contact + flexible plant), measured from Python.

Usage: ``python bench/step_timing.py [--steps N] [--repeat R] [--config CONFIG.toml | --scenario NAME]``

Runs the default model-1 wall scenario (or any config, user models included through
``model_file``) for N steps with recording effectively off (one sample at the
start), R times, and reports the best and median time per step for each integrator.  The
per-call Python overhead (config translation, equilibrium solve, result object) is measured
separately with a 1-step run and subtracted from nothing: it is reported next to the step cost.
Absolute numbers depend on the machine and its load; compare ratios measured in one run.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import smic


def _cpu() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40_000,
                    help="steps per run (40000 = the 8 s scenario; longer runs leave the workspace)")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--json", help="also write the numbers to this file")
    ap.add_argument("--scenario", default="model1-wall", help="built-in scenario to time")
    ap.add_argument("--config", help="a TOML config instead (e.g. docs/examples/arm3_wall.toml)")
    a = ap.parse_args(argv)
    base = smic.load_config(a.config) if a.config else smic.scenario(a.scenario)
    dt = base.sim.dt
    out = {"cpu": _cpu(), "python": platform.python_version(), "smic": smic.__version__,
           "steps": a.steps, "repeat": a.repeat, "results": {}}
    out["config"] = a.config or a.scenario
    print(f"{base.name or base.model} closed loop ({base.model}), {a.steps} steps of {dt:g} s, best/median of {a.repeat}; "
          f"CPU: {out['cpu']}")
    for integ in ("rk4", "heun", "semi_implicit_euler"):
        cfg = base.replace({"sim.integrator": integ, "sim.t_final": a.steps * dt,
                            "sim.record_every": a.steps})
        smic.simulate(cfg)  # warm-up
        times = []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            smic.simulate(cfg)
            times.append(time.perf_counter() - t0)
        best, med = min(times) / a.steps * 1e9, statistics.median(times) / a.steps * 1e9
        out["results"][integ] = {"ns_per_step_best": best, "ns_per_step_median": med}
        print(f"  {integ:20s} {best:8.1f} ns/step (median {med:.1f})")
    one = base.replace({"sim.t_final": dt, "sim.record_every": 1})
    smic.simulate(one)
    ts = []
    for _ in range(50):
        t0 = time.perf_counter()
        smic.simulate(one)
        ts.append(time.perf_counter() - t0)
    out["simulate_call_overhead_us"] = min(ts) * 1e6
    print(f"  one simulate() call of 1 step: {min(ts) * 1e6:.0f} us (Python-side overhead)")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
