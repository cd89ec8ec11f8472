"""User models: compile time (cold and cache hit) and closed-loop step cost against the built-ins.

Usage: ``python bench/user_models.py [--steps N] [--repeat R] [--json FILE] [--skip-model2]``

Compiles, into a fresh temporary cache, model 1 re-described by hand (docs/examples/model1.toml),
the tutorial robot (docs/examples/arm3_on_flexible_base.toml), a URDF arm on a flexible base
(tests/data/spatial4_on_flexible_base.toml) and model 2's own description under another name
(the model-2-sized case); times each cold compile and a second call (cache hit, in a new
process so nothing is memoised); then times N closed-loop RK4 steps of the built-in model 1, its
user twin and the tutorial robot, and reports ns/step and the ratio to the built-in model 1
measured in the same run (the twin's ratio should be 1: same code, other linking).
The compile breakdown per C file and the step cost against nq (12-coordinate cases included)
are ``bench/python/smic_bench/scaling.py`` (part of ``bench/run.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _hit_ms(path_or_expr: str, cache: str) -> float:
    """Cache-hit time of compile_model in a fresh process (import of smic excluded)."""
    code = ("import sys, time, smic\n"
            f"spec = {path_or_expr}\n"
            "t0 = time.perf_counter(); smic.compile_model(spec)\n"
            "print((time.perf_counter() - t0) * 1e3)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "SMIC_CACHE_DIR": cache}, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def _ns_per_step(cfg, steps: int, repeat: int) -> tuple[float, float]:
    import smic

    c = cfg.replace({"sim.t_final": steps * cfg.sim.dt, "sim.record_every": steps})
    smic.simulate(c)
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        smic.simulate(c)
        ts.append(time.perf_counter() - t0)
    return min(ts) / steps * 1e9, statistics.median(ts) / steps * 1e9


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40_000)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--json", help="also write the numbers to this file")
    ap.add_argument("--skip-model2", action="store_true", help="skip the model-2-sized compile")
    a = ap.parse_args(argv)
    cache = tempfile.mkdtemp(prefix="smic-bench-cache-")
    os.environ["SMIC_CACHE_DIR"] = cache
    import smic

    cases = [("model1 (user twin)", f"{str(ROOT / 'docs/examples/model1.toml')!r}"),
             ("arm3 (tutorial)", f"{str(ROOT / 'docs/examples/arm3_on_flexible_base.toml')!r}"),
             ("spatial4 URDF on base",
              f"{str(ROOT / 'tests/data/spatial4_on_flexible_base.toml')!r}")]
    if not a.skip_model2:
        cases.append(("model2 (user twin)",
                      "__import__('dataclasses').replace(smic.get_model('model2').spec, "
                      "name='model2_user')"))
    out = {"cpu_count": os.cpu_count(), "compile": {}, "step": {}}
    print(f"cold compile (fresh cache {cache}) and cache hit (new process), "
          f"{os.cpu_count()} CPUs")
    models = {}
    for label, expr in cases:
        spec = eval(expr, {"smic": smic, "__import__": __import__})  # noqa: S307 (our literals)
        t0 = time.perf_counter()
        m = smic.compile_model(spec)
        cold = time.perf_counter() - t0
        build = json.loads((Path(m.library).parent / "build.json").read_text())["seconds"]
        hit = _hit_ms(expr, cache)
        models[label] = m
        out["compile"][label] = {"cold_s": cold, "hit_ms": hit, **build, "nq": m.nq}
        print(f"  {label:24s} nq = {m.nq:2d}: cold {cold:6.2f} s (codegen {build['codegen']:.2f} s,"
              f" C {build['compile']:.2f} s), hit {hit:5.1f} ms")
    base = smic.scenario("model1-wall")
    twin = smic.Config.from_dict({**base.to_dict(), "model": models[cases[0][0]].name})
    arm3 = smic.load_config(ROOT / "docs/examples/arm3_wall.toml")
    print(f"\nclosed-loop RK4 step, {a.steps} steps, best/median of {a.repeat}")
    ref = None
    for label, cfg in (("model1 (built in)", base), ("model1 (user twin)", twin),
                       ("arm3 (tutorial)", arm3)):
        best, med = _ns_per_step(cfg, a.steps, a.repeat)
        ref = ref or best
        out["step"][label] = {"ns_best": best, "ns_median": med, "ratio_to_builtin": best / ref}
        print(f"  {label:24s} {best:8.1f} ns/step (median {med:.1f}), {best / ref:5.2f}x model 1")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2) + "\n")
    smic.clear_cache(root=cache)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
