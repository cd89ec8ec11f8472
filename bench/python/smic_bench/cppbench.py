"""Build and run the C++ microbenchmarks (``bench/cpp``) and read their JSON."""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

from . import BENCH


class BuildUnavailable(RuntimeError):
    """cmake or a C++ compiler is missing (the smoke test skips on this)."""


def tools_missing() -> str | None:
    """Why the C++ benchmarks cannot be built here, or None."""
    if not shutil.which("cmake"):
        return "cmake not found on PATH"
    if not (shutil.which(os.environ.get("CXX", "c++")) or shutil.which("g++")
            or shutil.which("clang++")):
        return "no C++ compiler (c++, g++ or clang++) on PATH"
    return None


def build(build_dir, *, python=None, build_type="Release", google="AUTO", mujoco="AUTO",
          native=False, jobs=2, quiet=True) -> dict:
    """Configure and build ``bench/cpp`` standalone into ``build_dir``.

    Returns ``{"builtin": path, "gbench": path or None, "profile": path or None}``
    (``smic_profile``: the bare step loop for callgrind).  Raises :class:`BuildUnavailable` if
    cmake or a compiler is missing and ``subprocess.CalledProcessError`` (with the log in its
    ``output``) if the build fails.
    """
    why = tools_missing()
    if why:
        raise BuildUnavailable(why)
    bd = Path(build_dir)
    bd.mkdir(parents=True, exist_ok=True)
    py = python or sys.executable
    cfg = ["cmake", "-S", str(BENCH / "cpp"), "-B", str(bd), f"-DCMAKE_BUILD_TYPE={build_type}",
           f"-DPython_EXECUTABLE={py}", f"-DSMIC_BENCH_GOOGLE={google}",
           f"-DSMIC_BENCH_MUJOCO={mujoco}", f"-DSMIC_NATIVE={'ON' if native else 'OFF'}"]
    if shutil.which("ninja"):
        cfg += ["-G", "Ninja"] if not (bd / "CMakeCache.txt").exists() else []
    out = subprocess.run(cfg, capture_output=True, text=True)
    if out.returncode != 0:
        raise subprocess.CalledProcessError(out.returncode, cfg, output=out.stdout + out.stderr)
    b = ["cmake", "--build", str(bd), "-j", str(jobs)]
    out2 = subprocess.run(b, capture_output=True, text=True)
    if out2.returncode != 0:
        raise subprocess.CalledProcessError(out2.returncode, b, output=out2.stdout + out2.stderr)
    if not quiet:
        print(out.stdout + out2.stdout)
    exes = {"builtin": bd / "smic_bench_builtin", "gbench": bd / "smic_bench_gbench",
            "profile": bd / "smic_profile"}
    return {k: (p if p.exists() else None) for k, p in exes.items()}


def run(exe, fixture, *, json_out, repetitions=5, min_time=0.5, filter=".", mjcf=None,
        timeout=None) -> dict:
    """Run one benchmark executable; return the parsed results (see :func:`parse`)."""
    cmd = [str(exe), "--fixture", str(fixture), "--repetitions", str(repetitions), "--min-time",
           str(min_time), "--filter", filter, "--json", str(json_out)]
    if mjcf:
        cmd += ["--mjcf", str(mjcf)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    res = parse(json.loads(Path(json_out).read_text()))
    res["stdout"], res["stderr"] = p.stdout, p.stderr
    return res


def parse(js: dict) -> dict:
    """``{"context": {...}, "benchmarks": {name: stats}}`` from either back end's JSON.

    ``stats``: ``real_ns`` and ``cpu_ns`` (one value per repetition), their median, min and
    coefficient of variation, ``iterations``, ``steps`` per iteration (0 if none) and ``wall``
    (True when the work runs on other threads, so only the wall-clock time means anything).
    """
    per = {}
    for b in js.get("benchmarks", []):
        if b.get("run_type", "iteration") != "iteration":
            continue
        unit = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}[b.get("time_unit", "ns")]
        name = b.get("run_name", b["name"])
        if name.endswith("/real_time"):  # Google Benchmark's suffix of UseRealTime()
            name = name[: -len("/real_time")]
        e = per.setdefault(name, {"real_ns": [], "cpu_ns": [],
                                                           "iterations": b["iterations"],
                                                           "steps": float(b.get("steps", 0))})
        e["real_ns"].append(b["real_time"] * unit)
        e["cpu_ns"].append(b["cpu_time"] * unit)
    ctx = js.get("context", {})
    for name, e in per.items():
        # work on other threads (batches): wall-clock time is the measure
        e["wall"] = ctx.get(f"smic_wall_time:{name}") == "yes"
        for k in ("real_ns", "cpu_ns"):
            v = e[k]
            e[k.replace("_ns", "_median")] = statistics.median(v)
            e[k.replace("_ns", "_min")] = min(v)
            e[k.replace("_ns", "_cv")] = (statistics.stdev(v) / statistics.mean(v)
                                          if len(v) > 1 and statistics.mean(v) > 0 else 0.0)
    return {"context": js.get("context", {}), "benchmarks": per}
