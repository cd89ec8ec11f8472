"""User-model compile time and step cost against the number of coordinates (issues 13 and 14).

``run(s, out)`` fills ``out["scaling"]``:

* ``compile``: cold compiles into a fresh temporary cache of the 12-coordinate cases (a Panda
  with a free finger on a base with x, heave, pitch and roll; model 2's own description as a
  user model) and the 9/10-coordinate arms: wall time, and from ``build.json`` the codegen time
  and each C file's wall and CPU time (``smic.compile``);
* ``steps``: ns per closed-loop RK4 step (thread CPU time, the cases timed alternately in one
  process, median of the repetitions) of model 1, the tutorial robot, UR5, Panda, the
  12-coordinate Panda and model 2, with their nq.

``python -m smic_bench.scaling`` prints the table (``--quick``: tiny horizons, two cases).
"""

from __future__ import annotations

import copy
import dataclasses
import os
import statistics
import tempfile
import time
from pathlib import Path

from . import ROOT

EXAMPLES = ROOT / "docs" / "examples"
#: issue 14's baseline (when it was filed): the 12-coordinate Panda's RK4 step [ns]
BASELINE_12_NS = 8300.0
#: issue 14 item 4 / issue 13 item 7: cold compile of a 12-coordinate user model [s]
COMPILE_TARGET_S = 8.0


def panda12_spec():
    """The 12-coordinate URDF arm: docs/examples/panda_on_flexible_base.toml with the finger
    free (finger 2 follows it by ``<mimic>``) and a roll mode of the platform: coordinates
    z_b, th_b, ph_b (flexible), x_v, the seven arm joints and the finger."""
    from smic_codegen.spec import ModelSpec
    from smic_codegen.spec_io import read_toml

    d = copy.deepcopy(read_toml(EXAMPLES / "panda_on_flexible_base.toml")[0])
    d["name"] = "panda12_flexible_base"
    d["parameters"] += [
        {"name": "k_ph", "default": 8000.0, "unit": "N*m/rad", "minimum": 0.0, "strict": True,
         "doc": "suspension roll stiffness"},
        {"name": "c_ph", "default": 30.0, "unit": "N*m*s/rad", "minimum": 0.0,
         "doc": "suspension roll damping"}]
    d["joints"].append({"name": "ph_b", "type": "revolute", "axis": "x", "parent": "th_b",
                        "doc": "platform roll"})
    for b in d["bodies"]:  # the platform rides on the roll joint, the last one of the base
        if b["joint"] == "th_b":
            b["joint"] = "ph_b"
    d["flexible"]["coordinates"].append("ph_b")
    d["flexible"]["springs"].append({"coordinate": "ph_b", "stiffness": ["k_ph"],
                                     "damping": "c_ph"})
    for arm in d["arms"]:
        arm["parent"] = "ph_b"
        arm.pop("lock", None)
    return ModelSpec.from_dict(d)


def model2_user_spec():
    """Model 2's own description compiled as a user model (the other 12-coordinate case)."""
    import smic

    return dataclasses.replace(smic.get_model("model2").spec, name="model2_user")


def _cases(quick: bool):
    """(label, spec or None for a built-in, config factory(model name) -> Config)."""
    import smic

    def from_file(path, q0_extra=()):
        def make(name):
            cfg = smic.load_config(path) if name is None else smic.Config.from_dict(
                {**_doc(path), "model": name,
                 **({"sim": {**_doc(path)["sim"], "q0": _q0(path, q0_extra)}} if q0_extra else {})})
            if cfg.controller.gains == "auto":
                cfg = smic.design(cfg)[0]
            return cfg
        return make

    cases = [("model1", None, lambda _n: smic.scenario("model1-wall")),
             ("arm3 (tutorial)", None, from_file(EXAMPLES / "arm3_wall.toml"))]
    if quick:
        return cases
    return cases + [
        ("UR5 on flexible base", None, from_file(EXAMPLES / "ur5_wall.toml")),
        ("Panda on flexible base", None, from_file(EXAMPLES / "panda_wall.toml")),
        ("Panda, free finger, 3 flexible", panda12_spec(),
         from_file(EXAMPLES / "panda_wall.toml", q0_extra=(2, 0.02))),
        ("model2", None, lambda _n: smic.scenario("model2-wall"))]


def _doc(path: Path) -> dict:
    """A run config document without its model_file (the caller sets the model's name)."""
    import tomllib

    d = tomllib.loads(Path(path).read_text())
    d.pop("model_file", None)
    return d


def _q0(path: Path, extra) -> list:
    """The config's q0 with the extra coordinates: ``extra = (index of ph_b among the flexible
    coordinates, finger opening)`` -> [z_b, th_b, ph_b = 0, x_v, arm..., finger]."""
    q0 = list(_doc(path)["sim"]["q0"])
    k, finger = extra
    return q0[:k] + [0.0] + q0[k:] + [finger]


def _compile_cases(quick: bool):
    import smic

    if quick:
        return [("arm3 (tutorial)", EXAMPLES / "arm3_on_flexible_base.toml")]
    return [("Panda, free finger, 3 flexible (12)", panda12_spec()),
            ("model2 as a user model (12)", model2_user_spec()),
            ("UR5 on flexible base (9)", EXAMPLES / "ur5_on_flexible_base.toml"),
            ("Panda on flexible base (10)", EXAMPLES / "panda_on_flexible_base.toml")]


def compile_breakdown(quick: bool = False) -> dict:
    """Cold compiles in a fresh temporary cache: ``{label: {nq, cold_s, seconds}}``."""
    import json

    import smic

    old = os.environ.get("SMIC_CACHE_DIR")
    res = {}
    with tempfile.TemporaryDirectory(prefix="smic-bench-scaling-") as cache:
        os.environ["SMIC_CACHE_DIR"] = cache
        try:
            for label, spec in _compile_cases(quick):
                t0 = time.perf_counter()
                m = smic.compile_model(spec)
                cold = time.perf_counter() - t0
                b = json.loads((Path(m.library).parent / "build.json").read_text())
                res[label] = {"nq": m.nq, "cold_s": cold, "variants": b["variants"],
                              "seconds": b["seconds"],
                              "size_kB": {f.name: f.stat().st_size / 1e3 for f in
                                          sorted((Path(m.library).parent / "src").rglob("*.c"))}}
        finally:
            if old is None:
                os.environ.pop("SMIC_CACHE_DIR", None)
            else:
                os.environ["SMIC_CACHE_DIR"] = old
    return res


def step_table(quick: bool = False, repeat: int = 7) -> dict:
    """ns per RK4 step of each case: the cases alternated ``repeat`` times in this process.

    Each case runs ``n`` and ``2 n`` steps (recording only the ends); ns/step is the difference
    of the two times over ``n``, so the per-call work (the dt check, which is repeated on every
    call of a config that warns; the result) cancels."""
    import smic

    runs = {}
    for label, spec, make in _cases(quick):
        name = smic.compile_model(spec).name if spec is not None else None
        cfg = make(name)
        # the per-call work cancels in the difference (the dt check: eigenvalues of the model)
        # but its noise does not (tens of us per call, more on a loaded machine): n steps must
        # take milliseconds, or the difference is noise (200 steps gave model 1 anything from
        # 107 to 247 ns against 300 and, on a loaded CI machine, a negative step time)
        n = 5_000 if quick else max(10_000, int(round(1.0 / cfg.sim.dt)))
        pair = [cfg.replace({"sim.t_final": k * n * cfg.sim.dt, "sim.record_every": n})
                for k in (1, 2)]
        ok = all(smic.simulate(c, on_error="return").success for c in pair)
        runs[label] = (pair, n, smic.get_model(cfg.model).nq, ok)
    cpu = {k: [] for k in runs}
    for _ in range(3 if quick else repeat):
        for label, (pair, n, _, _) in runs.items():
            t = []
            for c in pair:
                t0 = time.thread_time()
                smic.simulate(c, on_error="return")
                t.append(time.thread_time() - t0)
            cpu[label].append((t[1] - t[0]) / n * 1e9)
    return {label: {"nq": nq, "steps": n, "success": ok, "ns_median": statistics.median(cpu[label]),
                    "ns_min": min(cpu[label])}
            for label, (pair, n, nq, ok) in runs.items()}


def run(s, out: dict) -> None:
    """Fill ``out["scaling"]`` (``s``: smic_bench.suite.Settings)."""
    s.say("scaling: cold compiles (fresh cache), then ns per RK4 step against nq")
    out["scaling"] = {"compile": compile_breakdown(s.quick), "steps": step_table(s.quick)}


def targets(out: dict) -> list:
    """Target rows of issue 13 item 7 / issue 14 item 4."""
    sc = out.get("scaling")
    if not sc:
        return []
    rows = []
    twelve = {k: v for k, v in sc["compile"].items() if v["nq"] == 12}
    for label, v in twelve.items():
        rows.append({"target": f"12-coordinate user model compiles cold <= {COMPILE_TARGET_S:g} s "
                               f"({label})",
                     "value": f"{v['cold_s']:.2f} s", "met": v["cold_s"] <= COMPILE_TARGET_S,
                     "evidence": f"codegen {v['seconds']['codegen']:.2f} s + C "
                                 f"{v['seconds']['compile']:.2f} s wall (CPU per file "
                                 + ", ".join(f"{t:.1f}" for t in v["seconds"]["files_cpu"].values())
                                 + " s), fresh cache"})
    for label, v in sc["steps"].items():
        if v["nq"] == 12 and "Panda" in label:
            lim = 0.5 * BASELINE_12_NS
            rows.append({"target": f"12-coordinate step <= 0.5x {BASELINE_12_NS / 1e3:.1f} us "
                                   f"({label})",
                         "value": f"{v['ns_median']:.0f} ns", "met": v["ns_median"] <= lim,
                         "evidence": f"thread CPU of {2 * v['steps']} minus {v['steps']} "
                                     f"steps, median of the alternated repetitions; limit "
                                     f"{lim:.0f} ns"})
    return rows


def markdown(out: dict) -> list:
    """The report's section (lines)."""
    sc = out.get("scaling")
    if not sc:
        return []
    L = ["", "## User models: compile time and step cost against nq", "",
         "Cold `smic.compile_model` in a fresh cache (default variant groups; the others compile "
         "on first use): wall time, codegen, and each C file's compiler CPU time (`build.json`).",
         "", "| model | nq | cold (s) | codegen (s) | C wall (s) | per file: CPU s (kB) |",
         "|---|---:|---:|---:|---:|---|"]
    for label, v in sc["compile"].items():
        sec = v["seconds"]
        files = ", ".join(f"{f}: {sec['files_cpu'][f]:.2f} "
                          f"({v['size_kB'].get(f, 0):.0f})" for f in sec["files_cpu"])
        L.append(f"| {label} | {v['nq']} | {v['cold_s']:.2f} | {sec['codegen']:.2f} | "
                 f"{sec['compile']:.2f} | {files} |")
    L += ["", "Closed-loop RK4 step (thread CPU time of 2n minus n steps, the cases alternated "
          "in one process, median):", "", "| model | nq | ns / step | min |", "|---|---:|---:|---:|"]
    for label, v in sorted(sc["steps"].items(), key=lambda kv: kv[1]["nq"]):
        L.append(f"| {label} | {v['nq']} | {v['ns_median']:.0f} | {v['ns_min']:.0f} |"
                 + ("" if v["success"] else " (run failed early)"))
    return L


def main(argv=None) -> int:
    import argparse
    import json

    from .suite import Settings

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    out: dict = {}
    run(Settings(quick=a.quick), out)
    print("\n".join(markdown(out)))
    for r in targets(out):
        print(f"{r['target']}: {r['value']} ({'met' if r['met'] else 'NOT met'}) — {r['evidence']}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
