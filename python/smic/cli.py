"""Command line: ``smic list``, ``smic run SCENARIO|CONFIG.toml --out DIR``,
``smic sweep SWEEP.toml --out DIR``, ``smic compile MODEL.toml``, ``smic cache list|clear``,
``smic check DIR``."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
import warnings
from pathlib import Path

from ._fileio import atomic_write, begin_output, write_summary
from ._jsonutil import json_default as _json_default

#: exit status of a command stopped by Ctrl-C (128 + SIGINT, as a shell reports it)
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """A command line that cannot run as given: ``smic: error: <message>``, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with one error format for the command and every subcommand: the usage, then
    ``smic: error: <subcommand>: <message>`` (argparse would write ``smic run: error:``)."""

    def error(self, message):
        self.print_usage(sys.stderr)
        sub = self.prog.split(" ", 1)[1] + ": " if " " in self.prog else ""
        self.exit(2, f"smic: error: {sub}{message}\n")


def _output_dir(path: str, option: str = "--out") -> Path:
    """Create the output directory ``path``; a file in the way or an uncreatable path is a
    :class:`UsageError` naming the option, the path and the reason."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{option} {path}: is an existing file, not a directory; give a "
                         "directory (it is created if missing)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot create the directory "
                         f"({exc.strerror or exc}{': ' + exc.filename if exc.filename else ''})"
                         ) from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {path}: the directory is not writable")
    return out


@contextlib.contextmanager
def _one_line_warnings():
    """Show warnings as ``smic: warning: <Category>: <message>`` (no source path or line)."""

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())  # one line, whatever the message's wrapping
        print(f"smic: warning: {category.__name__}: {text}", file=file or sys.stderr)

    saved = warnings.showwarning
    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = saved


def _parse_value(text: str):
    """``--set`` values: TOML-ish literals (numbers, true/false, lists), else strings."""
    from ._toml import tomllib

    if "\n" in text or "\r" in text:
        raise UsageError(f"--set value {text!r}: must be a single line")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):  # deep [[[...]]]: a string, then refused
        return text


def _check_vouched(target: str) -> None:
    """Refuse a TOML file of an output folder that no longer matches the folder's
    ``summary.json`` (a file cut short by a kill or edited): it would load silently as
    another config.  Folders without ``summary.json`` and unvouched files are not checked."""
    from ._fileio import SUMMARY, check_files
    from .exceptions import ConfigError, OutputError

    folder = Path(target).parent
    if not (folder / SUMMARY).is_file():
        return
    try:
        problems = check_files(folder, [Path(target).name, "model.toml"])
    except OutputError as exc:
        if exc.problems == [f"{SUMMARY}: no files record"]:
            return  # written by an smic that did not vouch for its files: nothing to check
        raise ConfigError(f"{target}: {exc}") from None
    if problems:
        raise ConfigError(
            f"{target}: does not match {folder / SUMMARY} of the run that wrote it ("
            + "; ".join(problems) + "): it was cut short or edited. Re-run from the original "
            f"config; to run an edited copy, copy it out of {folder} (or delete {SUMMARY})")


def _load(target: str, gains: str | None):
    from .documents import load_config
    from .exceptions import ConfigError
    from .scenarios import list_scenarios, scenario

    if target.endswith(".toml"):
        if gains:
            raise ConfigError("--gains applies to a scenario name; in a TOML file write "
                              "gains = \"...\" next to scenario = \"...\"")
        _check_vouched(target)
        return load_config(target)
    if target in list_scenarios():
        return scenario(target, **({"gains": gains} if gains else {}))
    return scenario(target)  # raises ConfigError with the list of scenarios


def cmd_list(args) -> int:
    from .models import get_model, list_models
    from .scenarios import get_scenario, list_scenarios

    print("models:")
    for name in list_models():
        m = get_model(name)
        print(f"  {name:10s} X = [{', '.join(m.coordinates)}]  {m.doc}")
    from .compile import cache_dir, cache_entries

    cached = sorted({e.name for e in cache_entries() if e.ok} - set(list_models()))
    if cached:
        print(f"user models in the cache {cache_dir()} (load with smic.compile_model or a "
              f"config's model_file): {', '.join(cached)}")
    print("scenarios:")
    for name in list_scenarios():
        sc = get_scenario(name)
        print(f"  {name:26s} {sc.description} (gains: {', '.join(sc.gain_sets)})")
    return 0


def _headline(model, metrics: dict) -> list[tuple[str, float, str]]:
    """The summary rows ``smic run`` prints: contact, each task row, each flexible coordinate."""
    from .analysis import metric_units

    units = metric_units(model)
    keys = ["t_contact", "F_final", "F_error", "F_peak", "F_settling_time"]
    keys += [f"error_final.{r}" for r in model.task_rows]
    keys += [f"deflection_peak.{c}" for c in model.flexible]
    keys += ["control_variation"]
    return [(k, metrics[k], units.get(k, "")) for k in keys if k in metrics]


def cmd_run(args) -> int:
    from .analysis import analyze, metric_units
    from .analysis.criteria import evaluate_on, format_table, hard_failures, to_jsonable
    from .models import get_model
    from .plotting import plot_run
    from .plugins import load as load_plugin
    from .simulate import simulate

    cfg = _load(args.target, args.gains)
    overrides = {}
    for item in args.set or []:
        if "=" not in item:
            raise UsageError(f"--set {item!r}: expected PATH=VALUE, e.g. controller.k_s=[20, 20]")
        k, v = item.split("=", 1)
        overrides[k.strip()] = _parse_value(v.strip())
    if overrides:
        cfg = cfg.replace(overrides)
    from .design import resolve

    cfg, design_report = resolve(cfg)  # controller.gains = "auto": smic.design
    if design_report is not None:
        print(design_report)
    draw = load_plugin("figures", cfg.figures, "figures") if cfg.figures else plot_run
    out = _output_dir(args.out)
    begin_output(out)  # no summary.json until every file it vouches for is written
    t0 = time.perf_counter()
    r = simulate(cfg, on_error="return", on_interrupt="return")
    wall = time.perf_counter() - t0
    model = get_model(cfg.model)
    files = _write_run_files(out, cfg, model, r)
    report = {"scenario": cfg.name, "model": cfg.model, "success": r.success,
              "status": r.status, "message": r.message, "wall_time_s": wall,
              "t_end": float(r.time[-1]) if len(r.time) else None,
              "provenance": r.provenance,
              "meta": {k: v for k, v in r.meta.items()}}
    if design_report is not None:
        report["design"] = design_report.to_dict()
    crit = []
    if r.success:
        report["summary"] = s = analyze(r)
        report["units"] = metric_units(model)
        if cfg.criteria:
            crit = evaluate_on(r, metrics=s)
            report["criteria"] = to_jsonable(crit)
        if not args.no_figures:
            report["figures"] = [str(p.name) for p in draw(r, out)]
            files += [f for f in report["figures"] if (out / f).is_file()]
    animation = None
    if args.animate and r.status != "cancelled":
        from .plotting.animate import animate

        # not vouched for: `smic animate DIR` may rewrite it with other frames
        animation = animate(out, exaggeration=args.exaggeration)
    write_summary(out, report, files, default=_json_default)  # last: it vouches for the rest
    print(f"smic run {cfg.name or args.target}: {r.message} ({wall:.2f} s wall)")
    if "summary" in report:
        print("\nsummary (smic.analyze; every metric is in summary.json)")
        for label, v, unit in _headline(model, report["summary"]):
            print(f"  {label:34s} {_fmt(v)} {unit}")
    if crit:
        print("\nacceptance criteria (the config's [[criteria]])")
        print(format_table(crit))
    print(f"\nwrote {out}/: config.toml, trajectory.csv, summary.json"
          + (f", {len(report.get('figures', []))} figures" if report.get("figures") else ""))
    if animation is not None:
        print(f"wrote {animation}")
    if r.status == "cancelled":
        print(f"smic run: interrupted (Ctrl-C); {out}/ holds the run up to t = "
              f"{float(r.time[-1]) if len(r.time) else 0.0:.6g} s", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not r.success:
        print(f"smic run: the run failed ({r.status}), so no metrics, criteria or figures were "
              f"written; {out}/ holds the trajectory up to the failure", file=sys.stderr)
        return 2
    if args.strict and hard_failures(crit):
        print(f"smic run --strict: {len(hard_failures(crit))} HARD criteria not met: "
              + ", ".join(c.id for c in hard_failures(crit)), file=sys.stderr)
        return 1
    return 0


def _write_run_files(out: Path, cfg, model, r) -> list[str]:
    """Write config.toml (and model.toml for a user model) and trajectory.csv atomically;
    return their names (summary.json vouches for them)."""
    from .config import to_toml

    if model.builtin or "spec" not in model.manifest:
        atomic_write(out / "config.toml", to_toml(cfg))
        files = ["config.toml"]
    else:  # a user model: keep its description next to the config, so the folder re-runs
        atomic_write(out / "model.toml", model.spec.to_toml())
        atomic_write(out / "config.toml", 'model_file = "model.toml"\n' + to_toml(cfg))
        files = ["model.toml", "config.toml"]
    r.to_csv(out / "trajectory.csv")
    return files + ["trajectory.csv"]


def cmd_animate(args) -> int:
    from .plotting.animate import animate

    try:
        path = animate(args.folder, args.out, exaggeration=args.exaggeration,
                       frames=args.frames, png_frames=args.png, progress=not args.no_progress)
    except (FileNotFoundError, ValueError) as exc:  # their messages say what to do
        raise UsageError(str(exc).removeprefix("smic animate: ")) from None
    print(f"smic animate: wrote {path}")
    return 0


def cmd_sweep(args) -> int:
    try:
        return _sweep(args)
    except ImportError as exc:  # the sweep extras are imported at first use
        missing = exc.name or getattr(exc.__cause__, "name", None)
        if missing is None or missing.split(".")[0] in ("smic", "smic_codegen"):
            raise
        raise UsageError(f"smic sweep needs the sweep extras (module {missing!r} is not "
                         "installed): pip install 'smic[sweep]' (from a clone: "
                         "pip install '.[sweep]')") from None


def _sweep(args) -> int:
    from .sweep import load_sweep, sweep

    if args.target.endswith(".toml"):
        _check_vouched(args.target)  # DIR/sweep.toml of an earlier sweep: unchanged
    cfg, kw = load_sweep(args.target)
    scheduler = kw.pop("scheduler", None) or args.scheduler
    if args.threads is not None:
        kw["threads"] = args.threads
    if args.backend is not None:
        kw["backend"] = args.backend
    if args.no_progress:
        kw["progress"] = False
    kw["on_interrupt"] = "return"  # Ctrl-C: keep and write the finished runs, exit 130
    out = _output_dir(args.out)
    begin_output(out)  # no summary.json until every file it vouches for is written
    client = None
    if kw.get("backend") == "dask":
        try:
            from distributed import Client
        except ImportError:
            raise UsageError("smic sweep: backend 'dask' needs the distributed extras: "
                             "pip install 'smic[distributed]'") from None
        client = Client(scheduler) if scheduler else Client(processes=True)
        kw["client"] = client
    try:
        df = sweep(cfg, **kw)
    finally:
        if client is not None:
            client.close()
    a = df.attrs
    n_cancelled = int((df["status"] == "cancelled").sum())
    if a.get("interrupted"):  # writing the figures takes seconds: say what is going on
        print(f"smic sweep: interrupted (Ctrl-C): {a['n_runs'] - n_cancelled} of {a['n_runs']} "
              f"runs finished; writing them to {out}/ (Ctrl-C again leaves it unfinished, "
              "without summary.json)", file=sys.stderr, flush=True)
    figs = _write_sweep(out, args.target, cfg, df)
    print(f"smic sweep {args.target}: {a['n_runs']} runs ({a['n_failed']} not ok) of "
          f"{a['model']} in {a['wall_time_s']:.2f} s, backend {a['backend']}, "
          f"{a['threads']} thread(s) per batch")
    ok = df["success"]
    if (~ok).any():
        print(df.loc[~ok, ["status", "message"]].head(10).to_string())
    print(f"\n{'metric':26s} {'min':>12s} {'median':>12s} {'max':>12s}  unit   (runs with status ok)")
    for m in a["metrics"]:
        v = df.loc[ok, m]
        print(f"  {m:24s} {_fmt(v.min())[:12]:>12s} {_fmt(v.median())[:12]:>12s} "
              f"{_fmt(v.max())[:12]:>12s}  {a['units'].get(m, '')}")
    print(f"\nwrote {out}/: sweep.parquet, sweep.csv, sweep.toml, base_config.toml, "
          f"{len(figs)} figures, summary.json")
    if a.get("interrupted"):
        print(f"smic sweep: interrupted (Ctrl-C): {a['n_runs'] - n_cancelled} of {a['n_runs']} "
              f"runs finished and written; {n_cancelled} marked status \"cancelled\"",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0


def _write_sweep(out: Path, target: str, cfg, df) -> list:
    """Write the sweep folder (each file atomically, summary.json last); return the figures."""
    from .config import to_toml
    from .sweep import plot_sweep, to_parquet

    to_parquet(df, out / "sweep.parquet")
    atomic_write(out / "sweep.csv", df.to_csv())
    atomic_write(out / "sweep.toml", Path(target).read_bytes())
    atomic_write(out / "base_config.toml", to_toml(cfg))
    figs = plot_sweep(df, out, df.attrs["metrics"])
    a = df.attrs
    report = {"command": "smic sweep", "sweep": Path(target).name, "model": a["model"],
              "n_runs": a["n_runs"], "n_failed": a["n_failed"],
              "n_cancelled": int((df["status"] == "cancelled").sum()),
              "interrupted": bool(a.get("interrupted", False)), "wall_time_s": a["wall_time_s"]}
    files = ["sweep.parquet", "sweep.csv", "sweep.toml", "base_config.toml"]
    write_summary(out, report, files + [f.name for f in figs], default=_json_default)
    return figs


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    try:
        return f"{float(v):.6g}"
    except (TypeError, ValueError):
        return str(v)




def cmd_compile(args) -> int:
    from .compile import cache_dir, compile_model, is_cached

    root = Path(args.cache) if args.cache else cache_dir()
    variants = "all" if args.all else None
    hit = not args.force and is_cached(args.target, root, variants=variants)
    t0 = time.perf_counter()
    m = compile_model(args.target, cache=root, force=args.force, variants=variants)
    dt = time.perf_counter() - t0
    print(f"smic compile {args.target}: model {m.name} ({'cache hit' if hit else 'compiled'} in "
          f"{dt:.2f} s)\n  X = [{', '.join(m.coordinates)}]\n  v = [{', '.join(m.velocities)}]"
          f"\n  task = [{', '.join(m.task_rows)}]\n  parameters: {', '.join(m.parameters)}"
          f"\n  variant groups: {', '.join(m.manifest['variants']['built'])} (the others are "
          f"compiled on first use)\n  library: {m.library}")
    build = json.loads((Path(m.library).parent / "build.json").read_text())
    sec = build.get("seconds", {})
    if not hit and "files" in sec:  # where the time of this build went
        print(f"  build: codegen {sec['codegen']:.2f} s, C compile and link {sec['compile']:.2f} s "
              f"(wall, {len(sec['files'])} files in parallel), total {sec['total']:.2f} s")
        for name, t in sec["files"].items():
            print(f"    {name:48s} {t:6.2f} s" + ("  (reused)" if t == 0 else ""))
        print(f"    {'link':48s} {sec['link']:6.2f} s")
    return 0


def cmd_cache(args) -> int:
    from .compile import cache_dir, cache_entries, clear_cache

    root = Path(args.cache) if args.cache else cache_dir()
    if args.action == "list":
        entries = cache_entries(root)
        print(f"smic model cache {root}: {len(entries)} build(s)")
        for e in entries:
            t = f"{e.compile_seconds:.1f} s" if e.compile_seconds is not None else "?"
            held = ",".join(e.variants) + ("+lanes" if e.lanes else "")  # tells builds apart
            print(f"  {e.name:20s} {e.key[:16]}  {e.size_bytes / 1e6:7.2f} MB  built {e.created} "
                  f"in {t}  {'ok' if e.ok else 'CORRUPTED (rebuilt on next use)'}  "
                  f"[{held or '?'}]")
        return 0
    if args.model is not None:
        cached = sorted({e.name for e in cache_entries(root)})
        if args.model not in cached:
            raise UsageError(f"smic cache clear --model {args.model}: no build of that model in "
                             f"{root}; cached models: {', '.join(cached) or 'none'}")
    n = clear_cache(args.model, root)
    print(f"smic cache clear: removed {n} build(s)"
          + (f" of {args.model}" if args.model else "") + f" from {root}")
    return 0


def cmd_reproduce(args) -> int:
    from .paper.reproduce import run

    out = _output_dir(args.out)
    t0 = time.perf_counter()

    def stage(message: str) -> None:  # one line per stage: the full run takes about a minute
        print(f"smic reproduce [{time.perf_counter() - t0:5.1f} s] {message}", flush=True)

    rep = run(out, quick=args.quick, animate=args.animate, progress=stage)
    hard_fail = [r for s in rep["sections"] for r in s["rows"] if r["hard"] and not r["passed"]]
    n = sum(len(s["rows"]) for s in rep["sections"])
    print(f"smic reproduce: {n} claims checked, {len(hard_fail)} HARD not met; "
          f"{len(rep['figures'])} figures; report in {args.out}/report.md "
          f"({rep['provenance']['wall_time_s']:.0f} s)")
    for r in hard_fail:
        print(f"  HARD not met: {r['id']}: {r['criterion']} (measured {r['measured']})")
    return 0 if not hard_fail else 1


def cmd_check(args) -> int:
    from ._fileio import verify_output
    from .exceptions import OutputError

    try:
        files = verify_output(args.folder)
    except OutputError as exc:
        print(f"smic check {args.folder}: NOT consistent", file=sys.stderr)
        for line in exc.problems:
            print(f"  {line}", file=sys.stderr)
        return 1
    print(f"smic check {args.folder}: ok, summary.json vouches for {len(files)} files "
          "(size, SHA-256, CSV rows): " + ", ".join(files))
    return 0


def cmd_export_controller(args) -> int:
    from .export import export_controller

    cfg = _load(args.target, args.gains)
    overrides = {}
    for item in args.set or []:
        path, sep, value = item.partition("=")
        if not sep:
            raise UsageError(f"--set {item!r}: expected PATH=VALUE, e.g. sim.control_period=1e-3")
        overrides[path.strip()] = _parse_value(value.strip())
    if overrides:
        cfg = cfg.replace(overrides)
    exp = export_controller(cfg, args.out, name=args.name, harness=args.harness)
    print(f"wrote {exp.prefix} ({len(exp.files)} files) to {exp.directory}: "
          f"make -C {exp.directory}" + (" && make -C {0} harness".format(exp.directory)
                                         if exp.harness else "")
          + f"; the I/O contract is {exp.directory / 'README.md'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``smic`` argument parser (the reference site documents the CLI from it)."""
    from ._version import __version__

    ap = _Parser(prog="smic", description="Sliding mode impedance control of "
                                 "flexible-base mobile manipulators")
    ap.add_argument("--version", action="version", version=f"smic {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list models and scenarios",
                   description="List the registered models (coordinates, description) and "
                   "scenarios (what each runs, its gain sets); `smic run NAME --out DIR` runs "
                   "one.").set_defaults(fn=cmd_list)
    pr = sub.add_parser("run", help="run a scenario or a TOML config; write figures and summary")
    pr.add_argument("target", help="scenario name (see `smic list`) or CONFIG.toml")
    pr.add_argument("--out", required=True, help="output directory")
    pr.add_argument("--gains", default=None,
                    help="one of the scenario's gain sets (scenario names only; see smic list)")
    pr.add_argument("--set", action="append", metavar="PATH=VALUE",
                    help="override a config field, e.g. --set sim.dt=1e-4 (repeatable)")
    pr.add_argument("--strict", action="store_true",
                    help="exit 1 if a HARD criterion of the config is not met")
    pr.add_argument("--no-figures", action="store_true", help="write no figures (faster)")
    pr.add_argument("--animate", action="store_true",
                    help="also write animation.gif (smic animate DIR)")
    pr.add_argument("--exaggeration", type=float, default=20.0,
                    help="scale of the flexible deflections in the animation (default 20)")
    pr.set_defaults(fn=cmd_run)
    pa = sub.add_parser("animate", help="3-D animation of a run folder written by smic run")
    pa.add_argument("folder", help="DIR of `smic run ... --out DIR`")
    pa.add_argument("--out", default=None, help="output .gif (default DIR/animation.gif) or .mp4")
    pa.add_argument("--exaggeration", type=float, default=20.0,
                    help="scale of the flexible deflections (default 20; 1: true scale)")
    pa.add_argument("--frames", type=int, default=80, help="number of frames (default 80)")
    pa.add_argument("--png", type=int, action="append", default=[], metavar="I",
                    help="also save frame I as DIR/frame_I.png (repeatable)")
    pa.add_argument("--no-progress", action="store_true",
                    help="no progress bar (there is none either when stderr is no terminal)")
    pa.set_defaults(fn=cmd_animate)
    ps = sub.add_parser("sweep", help="run a parameter sweep (SWEEP.toml: base config + "
                        "[sweep] table); write Parquet and plots")
    ps.add_argument("target", help="SWEEP.toml (see docs/sweeps.md)")
    ps.add_argument("--out", required=True, help="output directory")
    ps.add_argument("--threads", type=int, default=None, help="C++ threads (default: all CPUs)")
    ps.add_argument("--backend", choices=["threads", "dask"], default=None,
                    help="override sweep.backend")
    ps.add_argument("--scheduler", default=None,
                    help="dask scheduler address (default: a local cluster)")
    ps.add_argument("--no-progress", action="store_true", help="no progress bar")
    ps.set_defaults(fn=cmd_sweep)
    pc = sub.add_parser("compile", help="generate and compile a user model (MODEL.toml) into "
                        "the cache; print its coordinates")
    pc.add_argument("target", help="MODEL.toml (see docs/user-models.md)")
    pc.add_argument("--force", action="store_true", help="rebuild even on a cache hit")
    pc.add_argument("--all", action="store_true", help="build every closed-loop variant group "
                    "now (default: the default run's; the others compile on first use)")
    pc.add_argument("--cache", default=None, help="cache directory (default: $SMIC_CACHE_DIR "
                    "or ~/.cache/smic)")
    pc.set_defaults(fn=cmd_compile)
    pk = sub.add_parser("cache", help="list or clear the compiled user models",
                        description="The compiled user models (smic compile, or a first run "
                        "of a model_file config) live in a per-user cache ($SMIC_CACHE_DIR or "
                        "~/.cache/smic; its trust rules: docs/cache.md). `list` shows each "
                        "build (model, variant groups, key, size); `clear` removes them (all, "
                        "or --model NAME's) and stale temporaries of killed compiles.")
    pk.add_argument("action", choices=["list", "clear"],
                    help="list: the builds in the cache; clear: remove them")
    pk.add_argument("--model", default=None, help="clear only this model's builds")
    pk.add_argument("--cache", default=None, help="cache directory (default: $SMIC_CACHE_DIR "
                    "or ~/.cache/smic)")
    pk.set_defaults(fn=cmd_cache)
    px = sub.add_parser("export-controller", help="write the config's SMIC controller as a "
                        "dependency-free C99 library (docs/deploy.md)")
    px.add_argument("target", help="scenario name or CONFIG.toml (needs sim.control_period > 0)")
    px.add_argument("--out", required=True, help="export folder")
    px.add_argument("--name", default=None, help="library name: smic_ctrl_<name> (default: the "
                    "model's name)")
    px.add_argument("--harness", action="store_true", help="also write harness/: the generated "
                    "plant and a C closed loop of the config's scenario")
    px.add_argument("--gains", default=None, help="one of the scenario's gain sets")
    px.add_argument("--set", action="append", metavar="PATH=VALUE",
                    help="override a config field, e.g. --set sim.control_period=1e-3")
    px.set_defaults(fn=cmd_export_controller)
    pp = sub.add_parser("reproduce", help="regenerate the paper's results and check its claims "
                        "(figures + report.md / report.json)")
    pp.add_argument("--out", required=True, help="output directory")
    pp.add_argument("--quick", action="store_true", help="shorter scans (the tests use this)")
    pp.add_argument("--animate", action="store_true", help="also write a GIF of model 1")
    pp.set_defaults(fn=cmd_reproduce)
    _add_check(sub)
    for choice in sub._choices_actions:  # `smic X --help` opens with what X does
        p = sub.choices[choice.dest]
        if p.description is None and choice.help:
            p.description = choice.help[0].upper() + choice.help[1:] + "."
    return ap


def _add_check(sub) -> None:
    """The ``smic check DIR`` subcommand (smic.verify_output)."""
    pv = sub.add_parser("check", help="check an output folder (smic run, sweep, reproduce) "
                        "against its summary.json: exit 1 naming each missing or changed file")
    pv.add_argument("folder", help="DIR of `smic run|sweep|reproduce ... --out DIR`")
    pv.set_defaults(fn=cmd_check)


def main(argv=None) -> int:
    """Run the ``smic`` command line; return the exit status (0 ok, 1 a HARD criterion not
    met or an inconsistent folder (``smic check``), 2 a usage, config or run error, 130
    interrupted by Ctrl-C)."""
    from .exceptions import ConfigError, SmicError

    args = build_parser().parse_args(argv)
    try:
        with _one_line_warnings():
            return args.fn(args)
    except (ConfigError, SmicError, UsageError) as exc:
        print(f"smic: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # no traceback; an unfinished output folder has no summary.json
        print("smic: interrupted (Ctrl-C)", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
