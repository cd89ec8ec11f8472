"""The closed-loop step against its throughput bound and the same-math CasADi pipeline
(issue 14, item 2): ``out["bound"]``, a section of ``bench/results.md`` and two target rows.

For model 1 and model 2 (``model<k>-wall``):

* **instruction counts** of one RK4 step: the SX instructions of the stage function the run
  calls (``_core.stage_function``: the build-time specialisation when its assumptions hold)
  and of the general one, four calls per step; the machine instructions from callgrind on
  ``smic_profile`` (the difference of 2N and N steps, so start-up cancels), split into the
  generated code, libm and the C++ core;
* **two throughput ceilings measured on this machine** by a small x86-64 kernel (inline asm,
  ``KERNEL_C``): independent scalar double add/mul chains (FP operations per ns: the step's SX
  arithmetic cannot run faster) and an independent mix of loads, FP adds and integer adds
  (instructions per ns: its machine instructions cannot retire faster); the **bound** of a step
  is the larger of the two times, the **distance** the measured step over it;
* **the same-math CasADi pipeline** (:mod:`smic_bench.casadi_peer`: the RK4 step of the general
  ``cl_rhs_nominal``, ``cse``, ``mapaccum``, ``casadi.external``), compiled with every flag set of
  :data:`smic_bench.casadi_peer.FLAG_SETS`, each checked against smic and timed alternately with
  ``smic.simulate`` in this process; its fastest build (by its own time) is the peer of the
  target "step <= 0.5x the pipeline", the ratio the median over the alternated pairs.
"""

from __future__ import annotations

import os
import platform
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import smic
from smic import _core

#: the target of issue 14: smic's step / the same-math CasADi pipeline's step
TARGET_RATIO = 0.5
MODELS = (("model1", "model1-wall"), ("model2", "model2-wall"))

#: the throughput kernels: per iteration FP_OPS independent scalar adds/muls (12 chains of
#: latency 4 at most 2 per cycle: port-bound), or MIX_INSTR loads, FP adds on the loaded values
#: and integer adds (no FP chain); prints "<kind> <iterations> <ns>"
KERNEL_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now_ns(void) {
  struct timespec t; clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e9 + t.tv_nsec;
}
int main(int argc, char** argv) {
  long n = argc > 1 ? atol(argv[1]) : 100000000L;
  double mem[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  for (int rep = 0; rep < 3; ++rep) {
    long k = n; double t0 = now_ns();
    __asm__ volatile(
      // every register 1.0 (no NaN or subnormal operand: those take microcode assists)
      "xorpd %%xmm12, %%xmm12\n movsd (%1), %%xmm13\n"
      " movapd %%xmm13, %%xmm0\n movapd %%xmm13, %%xmm1\n movapd %%xmm13, %%xmm2\n"
      " movapd %%xmm13, %%xmm3\n movapd %%xmm13, %%xmm4\n movapd %%xmm13, %%xmm5\n"
      " movapd %%xmm13, %%xmm6\n movapd %%xmm13, %%xmm7\n movapd %%xmm13, %%xmm8\n"
      " movapd %%xmm13, %%xmm9\n movapd %%xmm13, %%xmm10\n movapd %%xmm13, %%xmm11\n"
      "1:\n"
      " addsd %%xmm12, %%xmm0\n addsd %%xmm12, %%xmm1\n addsd %%xmm12, %%xmm2\n"
      " addsd %%xmm12, %%xmm3\n addsd %%xmm12, %%xmm4\n addsd %%xmm12, %%xmm5\n"
      " mulsd %%xmm13, %%xmm6\n mulsd %%xmm13, %%xmm7\n mulsd %%xmm13, %%xmm8\n"
      " mulsd %%xmm13, %%xmm9\n mulsd %%xmm13, %%xmm10\n mulsd %%xmm13, %%xmm11\n"
      " sub $1, %0\n jnz 1b\n"
      : "+r"(k) : "r"(mem)
      : "xmm0", "xmm1", "xmm2", "xmm3", "xmm4", "xmm5", "xmm6", "xmm7", "xmm8", "xmm9",
        "xmm10", "xmm11", "xmm12", "xmm13", "cc");
    printf("fp %ld %.0f\n", n, now_ns() - t0);
    k = n; t0 = now_ns();
    // each load starts a new value (no loop-carried FP chain): throughput, not latency
    __asm__ volatile(
      "xorpd %%xmm14, %%xmm14\n"
      "1:\n"
      " movsd (%1), %%xmm0\n movsd 8(%1), %%xmm1\n movsd 16(%1), %%xmm2\n movsd 24(%1), %%xmm3\n"
      " addsd %%xmm14, %%xmm0\n addsd %%xmm14, %%xmm1\n addsd %%xmm14, %%xmm2\n"
      " addsd %%xmm14, %%xmm3\n"
      " add $1, %%r8\n add $1, %%r9\n add $1, %%r10\n add $1, %%r11\n"
      " sub $1, %0\n jnz 1b\n"
      : "+r"(k) : "r"(mem)
      : "xmm0", "xmm1", "xmm2", "xmm3", "xmm14", "r8", "r9", "r10", "r11", "cc", "memory");
    printf("mix %ld %.0f\n", n, now_ns() - t0);
  }
  return 0;
}
"""
FP_OPS = 12      # FP operations per iteration of the "fp" loop (+ 2 loop instructions)
MIX_INSTR = 14   # instructions per iteration of the "mix" loop, loop included


def kernels(workdir: Path, iterations: int) -> dict:
    """``{"fp_ops_per_ns", "instr_per_ns", ...}`` of this machine (best of 3), or a reason."""
    if platform.machine() not in ("x86_64", "AMD64"):
        return {"skipped": f"the kernels are x86-64 assembly; this is {platform.machine()}"}
    cc = os.environ.get("CC", "cc")
    if not shutil.which(cc):
        return {"skipped": f"no C compiler ({cc})"}
    src, exe = workdir / "smic_bound_kernel.c", workdir / "smic_bound_kernel"
    src.write_text(KERNEL_C)
    subprocess.run([cc, "-O2", "-o", str(exe), str(src)], check=True, capture_output=True)
    best = {}
    for line in subprocess.run([str(exe), str(iterations)], check=True, capture_output=True,
                               text=True).stdout.splitlines():
        kind, n, ns = line.split()
        best[kind] = min(best.get(kind, float("inf")), float(ns) / int(n))
    return {"fp_ops_per_ns": FP_OPS / best["fp"], "instr_per_ns": MIX_INSTR / best["mix"],
            "fp_ns_per_iteration": best["fp"], "mix_ns_per_iteration": best["mix"],
            "what": f"{FP_OPS} independent scalar addsd/mulsd chains per iteration; "
                    f"{MIX_INSTR} independent loads, addsd and integer adds per iteration "
                    "(x86-64 inline asm, thread CPU time, best of 3)"}


def _callgrind_total(exe, fixture, steps: int, out: Path) -> tuple[int, dict]:
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe),
                    "--fixture", str(fixture), "--steps", str(steps)], check=True,
                   capture_output=True)
    total = int(re.search(r"^summary: (\d+)", out.read_text(), re.M).group(1))
    parts = {"generated": 0, "libm": 0, "core": 0}
    tiers = set()
    ann = subprocess.run(["callgrind_annotate", str(out)], capture_output=True, text=True).stdout
    for line in ann.splitlines():
        m = re.match(r"\s*([\d,]+) \([\s\d.]+%\)\s+(\S+)", line)
        if not m or "PROGRAM TOTALS" in line:
            continue
        n, where = int(m.group(1).replace(",", "")), m.group(2)
        if "smic_model" in where or re.search(r":smic_\w+_(cl_|hot)", where):
            parts["generated"] += n
            if re.search(r"_cl_(rhs|nominal|general|rigid)", where):  # a stage unit's code
                t = re.search(r"_isa_(v\d)", where)  # its tier (emit.isa_symbol)
                tiers.add(f"x86-64-{t.group(1)}" if t else "baseline")
        elif "libm" in line or "ieee754" in where or "/fpu/" in where:
            parts["libm"] += n
        elif "smic::" in where:
            parts["core"] += n
    parts["tiers"] = sorted(tiers)
    return total, parts


def callgrind_step(exe, fixture, steps: int, workdir: Path) -> dict:
    """Machine instructions per RK4 step (2N minus N steps), split by where they run."""
    if not shutil.which("valgrind"):
        return {"skipped": "valgrind not on PATH"}
    t1, p1 = _callgrind_total(exe, fixture, steps, workdir / "cg1.out")
    t2, p2 = _callgrind_total(exe, fixture, 2 * steps, workdir / "cg2.out")
    tiers = p2.pop("tiers")
    p1.pop("tiers")
    per = {k: (p2[k] - p1[k]) / steps for k in p1}
    per["other"] = (t2 - t1) / steps - sum(per.values())
    # valgrind has no AVX-512: under it the core calls at most the x86-64-v3 twin
    return {"instructions": (t2 - t1) / steps, "by_part": per, "steps": [steps, 2 * steps],
            "tiers": tiers}


def _sx_arith(f) -> int:
    from .sxprofile import arithmetic, classify

    s, d = classify(f)
    return arithmetic(s) + arithmetic(d)


def run(s, out: dict) -> None:
    """Fill ``out["bound"]`` (see the module docstring).  The peer part runs when
    ``casadi_compiled`` is among ``s.peers``; model 2 unless ``s.model2`` is off or ``s.quick``."""
    from .casadi_peer import _codegen
    from .fixture import write_fixture

    res = out["bound"] = {"target_ratio": TARGET_RATIO, "models": {}}
    wd = Path(tempfile.mkdtemp(prefix="smic_bench_bound_"))
    res["kernels"] = kernels(wd, 2_000_000 if s.quick else 100_000_000)
    profile = out.get("cpp_profile")
    function_set, registry = _codegen()
    for name, scen in MODELS:
        if name == "model2" and (not s.model2 or s.quick):
            continue
        s.say(f"bound: {name} ({scen}) ...")
        cfg = smic.scenario(scen)
        run_in = smic.prepare(cfg)
        stage = _core.stage_function(_core.get_model(name), run_in.options)
        fns = {g.name: g.fn for g in function_set.build(registry.get(name)).functions}
        general = "cl_rhs_nominal" if run_in.nominal else "cl_rhs"
        r = {"scenario": scen, "stage_function": stage, "isa": _core.get_model(name).isa,
             "sx": {"stage": 4 * fns[stage].n_instructions(),
                    "stage_arith": 4 * _sx_arith(fns[stage]),
                    "general": 4 * fns[general].n_instructions(), "general_name": general}}
        if profile:
            fx = write_fixture(wd / f"fixture_{scen}.txt", scen)
            steps = 200 if s.quick else (2000 if name == "model1" else 1000)
            r["callgrind"] = callgrind_step(profile, fx, steps, wd)
        else:
            r["callgrind"] = {"skipped": "smic_profile not built (C++ microbenchmarks off)"}
        r["peers"] = (_peers(s, cfg, run_in, smic.get_model(name), wd / name)
                      if "casadi_compiled" in s.peers else [])
        timed = [p for p in r["peers"] if p["timing"]]
        if timed:
            # the peer's fastest build (its own time); the ratio is the median over the pairs
            # of that build's alternated timings (robust to load changing between pairs)
            tm = min(timed, key=lambda p: p["timing"]["cpu_median"])
            r["best_peer"] = {"flags": tm["flags"], "peer_ns": tm["timing"]["cpu_median"],
                              "smic_ns": tm["timing"]["ref"]["cpu_median"],
                              "ratio": 1 / tm["timing"]["ratio_per_pair_median"],
                              "ratio_of_medians": 1 / tm["timing"]["ratio"]}
        k, cg = res["kernels"], r["callgrind"]
        if "fp_ops_per_ns" in k:
            r["bound_fp_ns"] = r["sx"]["stage_arith"] / k["fp_ops_per_ns"]
            if "instructions" in cg:
                r["bound_instr_ns"] = cg["instructions"] / k["instr_per_ns"]
            r["bound_ns"] = max(r.get("bound_fp_ns", 0.0), r.get("bound_instr_ns", 0.0))
            if "best_peer" in r:
                r["distance"] = r["best_peer"]["smic_ns"] / r["bound_ns"]
        res["models"][name] = r
    shutil.rmtree(wd, ignore_errors=True)


def _peers(s, cfg, run_in, model, wd: Path) -> list:
    """The CasADi pipeline with each flag set: checked against smic, then timed alternately
    with ``smic.simulate`` (thread CPU time per step)."""
    from .casadi_peer import FLAG_SETS, CasadiPeer
    from .suite import TOL_RK4, rel_err, smic_state
    from .timing import paired

    dt = cfg.sim.dt
    n = 250 if s.quick else (5000 if model.nq < 8 else 2000)
    n_ref = 2000 if s.quick else 20_000
    ref_cfg = cfg.replace({"sim.t_final": n_ref * dt, "sim.record_every": n_ref})
    x_ref = smic_state(cfg, 2 * n * dt)
    cp = CasadiPeer(run_in, model, n)
    peers = []
    for flags in FLAG_SETS[:1] if s.quick else FLAG_SETS:
        t0 = time.perf_counter()
        cp.compile(wd, flags)
        secs = time.perf_counter() - t0
        err = rel_err(cp.simulate(2 * n), x_ref)
        x0 = cp.x0()
        tm = (paired(lambda: cp.run_compiled(x0), n, lambda: smic.simulate(ref_cfg), n_ref,
                     repeat=3 if s.quick else max(15, s.repetitions))
              if err <= TOL_RK4 else None)
        peers.append({"flags": list(flags), "compile_seconds": round(secs, 2),
                      "check": {"max_rel_err": err, "tol": TOL_RK4, "ok": err <= TOL_RK4,
                                "horizon_s": 2 * n * dt},
                      "timing": tm})
        if tm:
            s.say(f"  peer {' '.join(flags)}: {tm['cpu_median']:.0f} ns/step, smic "
                  f"{tm['ref']['cpu_median']:.0f} ns (smic/peer {1 / tm['ratio']:.3f})")
    return peers


def target_rows(out: dict) -> list:
    """The rows "model-k step <= 0.5x the same-math CasADi pipeline" of ``evaluate_targets``."""
    rows = []
    for name, _ in MODELS:
        r = out.get("bound", {}).get("models", {}).get(name)
        what = (f"{name.replace('model', 'model-')} RK4 step <= {TARGET_RATIO:g}x the same-math "
                "CasADi pipeline (best flags)")
        if not r or "best_peer" not in r:
            rows.append({"target": what, "value": "not measured", "met": None,
                         "evidence": "bound.py skipped this model or the peer failed its check"})
            continue
        b = r["best_peer"]
        rows.append({"target": what, "value": f"{b['ratio']:.2f}x", "met": b["ratio"] <= TARGET_RATIO,
                     "evidence": f"smic {b['smic_ns']:.0f} ns / peer {b['peer_ns']:.0f} ns per "
                                 f"step (`{' '.join(b['flags'])}`), timed alternately in one "
                                 f"process; smic runs {r['stage_function']}"})
    return rows


def markdown(out: dict) -> list:
    """The section of ``bench/results.md`` (lines)."""
    res = out.get("bound")
    if not res:
        return []
    k = res["kernels"]
    L = ["", "## Step against its bound and the same-math CasADi pipeline (issue 14)", "",
         "Per RK4 step: SX instructions of the stage function the run calls (four calls; the "
         "general variant's in parentheses), machine instructions from callgrind (generated "
         "code / libm / C++ core), the bound from the machine's ceilings, the step of "
         "`smic.simulate` timed alternately with the CasADi pipeline (RK4 step of the general "
         "`cl_rhs_nominal`, `cse`, `mapaccum`, `casadi.external`) with its fastest flags.  "
         "The stage function runs the instruction-set tier in brackets (`_core.get_model(name)"
         ".isa`, the same bits at every tier); callgrind counts the tier it sees (valgrind has "
         "no AVX-512, so at most x86-64-v3).", ""]
    if "skipped" in k:
        L += [f"Throughput kernels skipped: {k['skipped']}.", ""]
    else:
        L += [f"Ceilings on this machine: **{k['fp_ops_per_ns']:.2f} FP ops/ns** and "
              f"**{k['instr_per_ns']:.2f} instructions/ns** ({k['what']}).", ""]
    L += ["| model | stage function | SX / step | machine instr. / step (gen / libm / core) | "
          "bound ns (FP / instr.) | smic ns | distance | peer ns (flags) | smic / peer |",
          "|---|---|---:|---|---:|---:|---:|---|---:|"]
    for name, r in res["models"].items():
        cg = r["callgrind"]
        if "instructions" in cg:
            p = cg["by_part"]
            mi = (f"{cg['instructions']:,.0f} ({p['generated']:,.0f} / {p['libm']:,.0f} / "
                  f"{p['core']:,.0f}; {', '.join(cg.get('tiers', [])) or '?'})")
        else:
            mi = f"– ({cg.get('skipped', '')})"
        bnd = (f"{r['bound_ns']:,.0f} ({r.get('bound_fp_ns', 0):,.0f} / "
               f"{r.get('bound_instr_ns', 0):,.0f})" if "bound_ns" in r else "–")
        b = r.get("best_peer")
        L.append(f"| {name} | `{r['stage_function']}` ({r.get('isa', '?')}) | "
                 f"{r['sx']['stage']:,} "
                 f"({r['sx']['general']:,}) | {mi} | {bnd} | "
                 f"{_ns(b and b['smic_ns'])} | "
                 + (f"{r['distance']:.2f}x" if "distance" in r else "–") + " | "
                 + (f"{b['peer_ns']:,.0f} (`{' '.join(b['flags'])}`)" if b else "–") + " | "
                 + (f"{b['ratio']:.2f}" if b else "–") + " |")
    L += ["", "Every flag set of the peer (smic / peer, each timed alternately with smic):", ""]
    for name, r in res["models"].items():
        for p in r["peers"]:
            tm = p["timing"]
            L.append(f"* {name}, `{' '.join(p['flags'])}`: "
                     + (f"peer {tm['cpu_median']:,.0f} ns, smic {tm['ref']['cpu_median']:,.0f} "
                        f"ns, smic / peer {1 / tm['ratio_per_pair_median']:.3f} (median of "
                        f"{tm['repeat']} pairs)" if tm else "not timed")
                     + f"; agrees to {p['check']['max_rel_err']:.1e} over "
                       f"{p['check']['horizon_s']:g} s; compiled in {p['compile_seconds']:g} s")
    return L


def _ns(v):
    return "–" if v is None else f"{v:,.0f}"
