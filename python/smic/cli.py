"""Command line: ``smic list``, ``smic run SCENARIO|CONFIG.toml --out DIR``,
``smic sweep SWEEP.toml --out DIR``, ``smic compile MODEL.toml``, ``smic cache list|clear``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ._jsonutil import json_default as _json_default


def _parse_value(text: str):
    """``--set`` values: TOML-ish literals (numbers, true/false, lists), else strings."""
    from ._toml import tomllib

    if "\n" in text or "\r" in text:
        raise SystemExit(f"--set value {text!r}: must be a single line")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _load(target: str, gains: str | None):
    from .config import load_config
    from .exceptions import ConfigError
    from .scenarios import list_scenarios, scenario

    if target.endswith(".toml"):
        if gains:
            raise ConfigError("--gains applies to a scenario name; in a TOML file write "
                              "gains = \"...\" next to scenario = \"...\"")
        return load_config(target)
    if target in list_scenarios():
        return scenario(target, **({"gains": gains} if gains else {}))
    return scenario(target)  # raises ConfigError with the list of scenarios


def cmd_list(args) -> int:
    from .models import get_model, list_models
    from .scenarios import list_scenarios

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
    for s in list_scenarios():
        print(f"  {s}")
    return 0


def cmd_run(args) -> int:
    from . import metrics, plotting
    from .config import to_toml
    from .paper import figures_model1
    from .simulate import simulate

    cfg = _load(args.target, args.gains)
    overrides = {}
    for item in args.set or []:
        if "=" not in item:
            raise SystemExit(f"--set {item!r}: expected PATH=VALUE, e.g. plant.k=5000")
        k, v = item.split("=", 1)
        overrides[k.strip()] = _parse_value(v.strip())
    if overrides:
        cfg = cfg.replace(overrides)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    r = simulate(cfg, on_error="return")
    wall = time.perf_counter() - t0
    from .models import get_model

    model = get_model(cfg.model)
    if model.builtin or "spec" not in model.manifest:
        (out / "config.toml").write_text(to_toml(cfg))
    else:  # a user model: keep its description next to the config, so the folder re-runs
        (out / "model.toml").write_text(model.spec.to_toml())
        (out / "config.toml").write_text('model_file = "model.toml"\n' + to_toml(cfg))
    r.to_csv(out / "trajectory.csv")
    report = {"scenario": cfg.name, "model": cfg.model, "success": r.success,
              "status": r.status, "message": r.message, "wall_time_s": wall,
              "meta": {k: v for k, v in r.meta.items()}}
    table, rows, spec_ref = "", [], ""
    if r.success and cfg.model == "model1":
        crit = metrics.model1_metrics(r)
        report["summary"] = s = metrics.summary(r)
        report["criteria"] = metrics.to_jsonable(crit)
        table, spec_ref = metrics.format_table(crit), "§2.7"
        figs = figures_model1.plot_model1(r, out)
        report["figures"] = [str(p.name) for p in figs]
        rows = [("contact time t_c", s.get("t_contact"), "s"),
                ("final contact force", s.get("F_final"), "N"),
                ("final force error", s.get("F_error"), "N"),
                ("force settling time T_F", s.get("F_settling_time"), "s"),
                ("final position error", s.get("pos_error_final"), "m"),
                ("peak base vibration |y - y_eq|", s.get("vibration_peak"), "m"),
                ("base vibration settling time", s.get("vibration_settling_time"), "s")]
    elif r.success and cfg.model == "model2":
        from math import degrees

        from . import metrics_model2
        from .paper import figures_model2

        crit = metrics_model2.model2_metrics(r)
        report["summary"] = s = metrics_model2.model2_summary(r)
        report["criteria"] = metrics.to_jsonable(crit)
        table, spec_ref = metrics.format_table(crit), "§3.10"
        figs = figures_model2.plot_model2(r, out)
        report["figures"] = [str(p.name) for p in figs]
        rows = [("contact time t_c", s["t_contact"], "s"),
                ("mean contact force, last 2 s", s["F_final"], "N"),
                ("mean force error, last 2 s", s["F_error"], "N"),
                ("peak contact force", s["F_peak"], "N"),
                ("max |y_e - 4.5|, t >= t_c + 2 s", s["ee_y_error_late_max"], "m"),
                ("max |x_e - x_e,d|, t >= t_c + 1 s", s["ee_x_error_late_max"], "m"),
                ("max |z_e - z_e,d|, t >= t_c + 1 s", s["ee_z_error_late_max"], "m"),
                ("max heading error, t >= 2.5 s", degrees(s["heading_error_max"]), "deg"),
                ("max pitch error, t >= 2.5 s", degrees(s["pitch_error_max"]), "deg"),
                ("max |roll phi_b|", degrees(s["base_roll_max"]), "deg"),
                ("max |pitch theta_b|", degrees(s["base_pitch_max"]), "deg"),
                ("max base speed before t_c", s["base_speed_max_before_contact"], "m/s"),
                ("mean base speed after t_c + 1 s", s["base_speed_mean_after_contact"], "m/s")]
    elif r.success:  # a user model: the generic summary and channel figures
        report["summary"] = s = metrics.generic_summary(r)
        figs = plotting.plot_run(r, out)
        report["figures"] = [str(p.name) for p in figs]
        rows = [("contact time t_c", s.get("t_contact"), "s"),
                ("mean contact force, last 1 s", s.get("F_final"), "N"),
                ("desired contact force", s.get("F_d"), "N"),
                ("peak contact force", s.get("F_peak"), "N"),
                ("max |task error|, last 1 s", s.get("task_error_final_max"), "task units"),
                ("max |flexible deflection - final|", s.get("flexible_peak"), "m or rad")]
    (out / "summary.json").write_text(json.dumps(report, indent=2, default=_json_default) + "\n")
    print(f"smic run {cfg.name or args.target}: {r.message} ({wall:.2f} s wall)")
    if "summary" in report:
        print("\nsummary")
        for label, v, unit in rows:
            print(f"  {label:34s} {_fmt(v)} {unit}")
        if table:
            print(f"\nacceptance criteria (spec {spec_ref})")
            print(table)
    print(f"\nwrote {out}/: config.toml, trajectory.csv, summary.json"
          + (f", {len(report.get('figures', []))} figures" if report.get("figures") else ""))
    return 0 if r.success else 2


def cmd_sweep(args) -> int:
    import shutil

    from .config import to_toml
    from .sweep import load_sweep, plot_sweep, sweep, to_parquet

    cfg, kw = load_sweep(args.target)
    scheduler = kw.pop("scheduler", None) or args.scheduler
    if args.threads is not None:
        kw["threads"] = args.threads
    if args.backend is not None:
        kw["backend"] = args.backend
    if args.no_progress:
        kw["progress"] = False
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    client = None
    if kw.get("backend") == "dask":
        try:
            from distributed import Client
        except ImportError:
            raise SystemExit("smic sweep: backend 'dask' needs pip install 'smic[distributed]'")
        client = Client(scheduler) if scheduler else Client(processes=True)
        kw["client"] = client
    try:
        df = sweep(cfg, **kw)
    finally:
        if client is not None:
            client.close()
    to_parquet(df, out / "sweep.parquet")
    df.to_csv(out / "sweep.csv")
    shutil.copyfile(args.target, out / "sweep.toml")
    (out / "base_config.toml").write_text(to_toml(cfg))
    figs = plot_sweep(df, out, df.attrs["metrics"])
    a = df.attrs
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
          f"{len(figs)} figures")
    return 0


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
    hit = not args.force and is_cached(args.target, root)
    t0 = time.perf_counter()
    m = compile_model(args.target, cache=root, force=args.force)
    dt = time.perf_counter() - t0
    print(f"smic compile {args.target}: model {m.name} ({'cache hit' if hit else 'compiled'} in "
          f"{dt:.2f} s)\n  X = [{', '.join(m.coordinates)}]\n  v = [{', '.join(m.velocities)}]"
          f"\n  task = [{', '.join(m.task_rows)}]\n  parameters: {', '.join(m.parameters)}"
          f"\n  library: {m.library}")
    return 0


def cmd_cache(args) -> int:
    from .compile import cache_dir, cache_entries, clear_cache

    root = Path(args.cache) if args.cache else cache_dir()
    if args.action == "list":
        entries = cache_entries(root)
        print(f"smic model cache {root}: {len(entries)} build(s)")
        for e in entries:
            t = f"{e.compile_seconds:.1f} s" if e.compile_seconds is not None else "?"
            print(f"  {e.name:20s} {e.key[:16]}  {e.size_bytes / 1e6:7.2f} MB  built {e.created} "
                  f"in {t}  {'ok' if e.ok else 'CORRUPTED (rebuilt on next use)'}")
        return 0
    n = clear_cache(args.model, root)
    print(f"smic cache clear: removed {n} build(s)"
          + (f" of {args.model}" if args.model else "") + f" from {root}")
    return 0


def cmd_reproduce(args) -> int:
    from .reproduce import run

    rep = run(args.out, quick=args.quick, animate=args.animate)
    hard_fail = [r for s in rep["sections"] for r in s["rows"] if r["hard"] and not r["passed"]]
    n = sum(len(s["rows"]) for s in rep["sections"])
    print(f"smic reproduce: {n} claims checked, {len(hard_fail)} HARD not met; "
          f"{len(rep['figures'])} figures; report in {args.out}/report.md "
          f"({rep['provenance']['wall_time_s']:.0f} s)")
    for r in hard_fail:
        print(f"  HARD not met: {r['id']}: {r['criterion']} (measured {r['measured']})")
    return 0 if not hard_fail else 1


def main(argv=None) -> int:
    from .exceptions import ConfigError, SmicError

    ap = argparse.ArgumentParser(prog="smic", description="Sliding mode impedance control of "
                                 "flexible-base mobile manipulators")
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list models and scenarios").set_defaults(fn=cmd_list)
    pr = sub.add_parser("run", help="run a scenario or a TOML config; write figures and summary")
    pr.add_argument("target", help="scenario name (see `smic list`) or CONFIG.toml")
    pr.add_argument("--out", required=True, help="output directory")
    pr.add_argument("--gains", choices=["default", "paper_strict"], default=None,
                    help="gain set of spec §2.6 (scenario names only)")
    pr.add_argument("--set", action="append", metavar="PATH=VALUE",
                    help="override a config field, e.g. --set plant.k=5000 (repeatable)")
    pr.set_defaults(fn=cmd_run)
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
    pc.add_argument("--cache", default=None, help="cache directory (default: $SMIC_CACHE_DIR "
                    "or ~/.cache/smic)")
    pc.set_defaults(fn=cmd_compile)
    pk = sub.add_parser("cache", help="list or clear the compiled user models")
    pk.add_argument("action", choices=["list", "clear"])
    pk.add_argument("--model", default=None, help="clear only this model's builds")
    pk.add_argument("--cache", default=None, help="cache directory (default: $SMIC_CACHE_DIR "
                    "or ~/.cache/smic)")
    pk.set_defaults(fn=cmd_cache)
    pp = sub.add_parser("reproduce", help="regenerate the paper's results and check its claims "
                        "(figures + report.md / report.json)")
    pp.add_argument("--out", required=True, help="output directory")
    pp.add_argument("--quick", action="store_true", help="shorter scans (the tests use this)")
    pp.add_argument("--animate", action="store_true", help="also write a GIF of model 1")
    pp.set_defaults(fn=cmd_reproduce)
    args = ap.parse_args(argv)
    try:
        return args.fn(args)
    except (ConfigError, SmicError) as exc:
        print(f"smic: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
