"""``smic reproduce --out DIR``: the paper's results regenerated and checked against its claims.

Runs model 1 case 1 and case 2 and model 2, writes their figures (the analogues of the paper's
Figs. 3–22), runs the studies of :mod:`smic.paper.studies`, writes their figures, and writes a report
(``report.md`` and ``report.json``) with one row per claim: the claim, the measured value, the
tolerance, HARD/SOFT and pass/fail, plus the list (docs/method.md §5) of what the paper leaves irreproducible.
Every file is written atomically; ``summary.json``, written last, vouches for them
(:func:`smic.verify_output`).
"""

from __future__ import annotations

import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from .._fileio import atomic_path, atomic_write, begin_output, save_figure, write_summary
from .._jsonutil import json_default as _json_default
from ..analysis.criteria import verdict_kind, verdict_text

#: docs/method.md §5: what the paper leaves out or states inconsistently (reported verbatim)
IRREPRODUCIBLE = [
    ("no controller gains or approach profiles",
     "The paper gives none of F1, F2, A, k, beta, phi, M_m, B_m, K_m, K_f, K_p, k_m: the gains of "
     "docs/method.md §2.6/§3.9 are designed, so transient numbers (settling times, amplitudes, speeds) match "
     "only loosely and are SOFT or banded."),
    ("model 1 base vibration of 1.5 mm",
     "A frictionless vertical wall has no vertical force; the impact reaches y only through arm "
     "reactions (about 0.04 mm here). 1.5 mm needs an excitation the paper does not describe; C1-7 "
     "is an upper bound."),
    ("base force '2.5 N'", "Momentum balance forces F_x -> F_d = 2.25 N (C1-8, V-18)."),
    ("case 2 'smaller vibration but longer damping'",
     "Depends on how vibration is measured; both readings are reported (C2-3, C2-5a/b)."),
    ("model 1 geometry", "Mounting offset, theta2 convention and COMs are assumptions [A-1.1..A-1.3]."),
    ("model 2 suspension values",
     "K(z) = 1000 z + 1000 cannot carry the 35 kg robot as a total stiffness and gives 11.7 deg "
     "static roll per corner; the default scales it by s_K = 10 [D-5]; s_K = 1 is run and reported."),
    ("model 2 omissions", "Wheel radius and track, suspension layout and damping, ride height, arm "
                          "axes, theta4(0) and the approach profiles are assumptions [A-2.x]."),
    ("timing of model 2", "Contact at 2.88 s and the base speeds follow from the unknown approach "
                          "profile and redundancy resolution (M2-1 is banded, M2-7 SOFT)."),
    ("the eps-smallness claim (E-12)",
     "mu has units; at the paper's stiffness the time-scale separation is weak, so the fast law (27) "
     "does not help there (A-2, S-FAST) and does where the base is stiff (V-15)."),
    ("redundancy", "Without null-space damping the model-2 self-motion drifts [D-3]."),
]


def _figure(nrows=1, ncols=1, figsize=(6.4, 3.6)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _save(fig, out: Path, stem: str) -> list[Path]:
    paths = []
    for ext in ("png", "pdf"):
        p = out / f"{stem}.{ext}"
        save_figure(fig, p, dpi=150)
        paths.append(p)
    return paths


def _plot_ablation(res, out):
    fig, ax = _figure(1, 2, (10, 3.8))
    rows = res["rows"]
    cases = sorted({r["case"] for r in rows})
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    width = 0.8 / len(cases)
    for ci, case in enumerate(cases):
        vals = [next(r for r in rows if r["case"] == case and r["variant"] == v) for v in variants]
        x = np.arange(len(variants)) + ci * width
        ax[0, 0].bar(x, [v["vibration_peak_mm"] for v in vals], width, label=case)
        ax[0, 1].bar(x, [100 * v["force_overshoot"] for v in vals], width, label=case)
    for a, lab in ((ax[0, 0], "peak base vibration |y - y_eq| [mm]"),
                   (ax[0, 1], "contact-force overshoot [%]")):
        a.set_xticks(np.arange(len(variants)) + width / 2, variants, rotation=30, ha="right",
                     fontsize=7)
        a.set_ylabel(lab)
        a.legend(fontsize=7)
        a.grid(alpha=0.3, axis="y")
    fig.suptitle("Ablation: fast law, contact-force compensation, slow-law configuration (model 1)")
    return _save(fig, out, "study1_ablation")


def _plot_mismatch(res, out):
    fig, ax = _figure(1, 2, (10, 3.6))
    for law, style in (("smic", "-o"), ("impedance", "--s")):
        rows = [r for r in res["rows"] if r["law"] == law and r.get("success")]
        e = [100 * r["error"] for r in rows]
        ax[0, 0].semilogy(e, [max(r["force_error_final"], 1e-9) for r in rows], style, label=law)
        ax[0, 1].plot(e, [r["tracking_error_max_mm"] for r in rows], style, label=law)
    ax[0, 0].set_ylabel("|mean F (last 1 s) - F_d| [N]")
    ax[0, 1].set_ylabel("max |y_e - y_e,d| [mm]")
    for a in ax[0]:
        a.set_xlabel("controller model error (masses, inertias, k) [%]")
        a.legend()
        a.grid(alpha=0.3)
    fig.suptitle("Model mismatch: SMIC vs computed-torque impedance control (model 1, wall)")
    return _save(fig, out, "study2_mismatch")


def _plot_tikhonov(res, out):
    d = res["data"]
    k = np.array(d["stiffness"])
    fig, ax = _figure(1, 2, (10, 3.8))
    cases = list(dict.fromkeys(case for case, _ in d["series"]))
    for (case, start), s in d["series"].items():
        lab = f"{case}, {'on' if start == 'on' else 'off'} manifold"
        # curves of different cases can coincide (off the manifold the initial layer
        # dominates): colour and marker by case, line by start, hollow markers, so a curve
        # on top of another leaves it visible
        c = cases.index(case)
        style = dict(color=f"C{2 * c}", marker="os^v"[c % 4], ms=8 - 3 * c, mfc="none",
                     ls="-" if start == "on" else "--", lw=2.2 - 0.8 * c)
        ax[0, 0].loglog(k, s["pos"], label=f"{lab} (slope {s['slope_pos']:.2f})", **style)
        ax[0, 1].loglog(k, s["vel"], label=f"{lab} (slope {s['slope_vel']:.2f})", **style)
    for a, lab in ((ax[0, 0], "max |Theta_full - Theta_slow|"),
                   (ax[0, 1], "max |Thetadot_full - Thetadot_slow|")):
        a.loglog(k, 1e-1 * (k / k[0]) ** -1.0, "k:", lw=0.8, label="slope -1")
        a.loglog(k, 1e-1 * (k / k[0]) ** -0.5, "k--", lw=0.8, label="slope -1/2")
        a.set_xlabel("base stiffness k [N/m]")
        a.set_ylabel(lab)
        a.legend(fontsize=6)
        a.grid(alpha=0.3, which="both")
    fig.suptitle("Tikhonov's O(eps): full vs slow closed loop (V-14)")
    return _save(fig, out, "study3_tikhonov")


def _plot_sfast(res, out):
    fig, ax = _figure(1, 1, (6, 3.6))
    rows = res["sfast"]
    for kp in sorted({r["K_p"] for r in rows}):
        rr = [r for r in rows if r["K_p"] == kp]
        ax[0, 0].plot([r["omega_s"] for r in rr], [r["zeta"] for r in rr], "-o", label=f"K_p = {kp}")
    ax[0, 0].set_xscale("log")
    ax[0, 0].set_xlabel("sliding bandwidth omega_s [rad/s]")
    ax[0, 0].set_ylabel("base-mode damping ratio")
    ax[0, 0].legend()
    ax[0, 0].grid(alpha=0.3)
    ax[0, 0].set_title("S-FAST: fast law (27) at the paper's k = 2000 N/m (linearized)")
    return _save(fig, out, "study3_fast_law")


def _plot_impact(res, out):
    rows = [r for r in res["rows"] if r.get("success")]
    Ks = sorted({r["K_w"] for r in rows})
    vs = sorted({r["speed"] for r in rows})
    fig, ax = _figure(1, 2, (10, 3.8))
    for K in Ks:
        rr = sorted((r for r in rows if r["K_w"] == K), key=lambda r: r["speed"])
        ax[0, 0].plot([r["speed"] for r in rr], [r["peak_force"] for r in rr], "-o", label=f"K_w = {K:g} N/m")
        ax[0, 1].plot([r["speed"] for r in rr], [r["vibration_peak_mm"] for r in rr], "-o",
                      label=f"K_w = {K:g} N/m")
    ax[0, 0].axhline(2.25, color="k", ls="--", lw=0.8, label="F_d")
    ax[0, 0].set_ylabel("peak contact force [N]")
    ax[0, 1].set_ylabel("peak base vibration [mm]")
    for a in ax[0]:
        a.set_xscale("log")
        a.set_xlabel("approach speed relative to the base [m/s]")
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    fig.suptitle(f"Impact severity (model 1, wall; {len(vs)} speeds x {len(Ks)} stiffnesses)")
    return _save(fig, out, "study4_impact")


def _fmt(x):
    if isinstance(x, tuple):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "inf" if x == math.inf else "n/a"
    return f"{x:.4g}"


def run(out, *, quick: bool = False, animate: bool = False, progress=None) -> dict:
    """Run everything and write figures and the report into ``out``; return the report dict.

    ``quick`` shortens the scans (used by the tests); the full scans are the default.
    ``progress``, if given, is called with one line of text after each stage (``smic
    reproduce`` prints them).
    """
    from .._version import __version__
    from ..models import get_model
    from ..scenarios import scenario
    from ..simulate import simulate
    from . import figures_model1, studies
    from . import metrics_model1 as metrics

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    begin_output(out)  # summary.json goes first and comes back last (smic.verify_output)
    t0 = time.perf_counter()
    sections, figures, runs_meta = [], [], {}

    def add(section, crits):
        sections.append((section, crits))
        if progress is not None:  # how many gate: a run with no HARD row is no pass
            hard = [c for c in crits if c.hard]
            soft = [c for c in crits if not c.hard and c.passed is not None]
            progress(f"{section}: {len(crits)} claims; HARD {len(hard)} "
                     f"({sum(1 for c in hard if not c.passed)} not met), SOFT {len(soft)} "
                     f"({sum(1 for c in soft if not c.passed)} not met), reported "
                     f"{len(crits) - len(hard) - len(soft)}")

    # --- the paper's scenarios -------------------------------------------------------------
    results = {}
    for name in ("model1-wall", "model1-roof"):
        r = simulate(scenario(name), {"sim.record_every": 1})
        results[name] = r
        add(f"{name} (docs/method.md §2.7)", metrics.model1_metrics(r))
        figures += figures_model1.plot_model1(r, out)
        runs_meta[name] = dict(r.meta, provenance=r.provenance)
    add("model 1, both cases", metrics.cross_case_metrics(results["model1-wall"],
                                                          results["model1-roof"]))
    try:
        from . import figures_model2, metrics_model2
    except ImportError:  # pragma: no cover - model 2 results module not available
        metrics_model2 = figures_model2 = None
    for name in ("model2-wall", "model2-wall-paper-literal"):
        r = simulate(scenario(name), on_error="return")
        runs_meta[name] = dict(r.meta, success=r.success, message=r.message,
                               provenance=r.provenance)
        if metrics_model2 is not None:
            crit = metrics_model2.model2_metrics(r)
            if name.endswith("paper-literal"):  # only its model properties are asserted (§3.6)
                crit = [dataclass_replace(c, hard=False) for c in crit]
            add(f"{name} (docs/method.md §3.10)", crit)
            figures += figures_model2.plot_model2(r, out, prefix=name.replace("-", "_"))

    # --- the studies -----------------------------------------------------------------------
    abl = studies.ablation()
    add("study 1: ablation", abl["criteria"])
    figures += _plot_ablation(abl, out)
    mis = studies.mismatch(errors=(-0.3, 0.0, 0.3) if quick else (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3))
    add("study 2: model mismatch", mis["criteria"])
    figures += _plot_mismatch(mis, out)
    stiff = (2e3, 2e4, 2e5, 2e6) if quick else (2e3, 2e4, 2e5, 2e6, 2e7)
    tik = studies.tikhonov(stiffness=stiff)
    add("study 3: Tikhonov O(eps) (V-14)", tik["criteria"])
    figures += _plot_tikhonov(tik, out)
    fl = studies.fast_law_damping()
    add("study 3: fast law where the theory holds (V-15)", fl["criteria"])
    figures += _plot_sfast(fl, out)
    imp = studies.impact(**({"speeds": (0.005, 0.05), "stiffness": (1000.0,)} if quick else {}))
    add("study 4: impact", imp["criteria"])
    figures += _plot_impact(imp, out)
    fits = [studies.impedance_fit(c) for c in ("model1-wall", "model1-roof")]
    add("study 5: sliding surface = target impedance", [c for f in fits for c in f["criteria"]])
    if animate:
        figures.append(animate_model1(results["model1-wall"], out / "model1_wall.gif"))
        if progress is not None:
            progress(f"animation: {figures[-1].name}")

    # --- report ----------------------------------------------------------------------------
    m1 = get_model("model1")
    build = results["model1-wall"].provenance  # versions, compilers and flags of every run
    report = {
        "provenance": {
            "smic": __version__,
            "casadi": m1.manifest["versions"]["casadi"],
            "numpy": build["numpy_version"],
            "core_compiler": build["core_compiler"], "core_flags": build["core_flags"],
            "model_compiler": build["model_compiler"], "model_flags": build["model_flags"],
            "codegen_hash": {name: get_model(name).content_hash for name in ("model1", "model2")},
            "python": platform.python_version(),
            "machine": platform.machine(),
            "wall_time_s": None,
            "configs": {name: r.config.to_dict() for name, r in results.items()},
        },
        "sections": [{"section": s, "rows": metrics.to_jsonable(c)} for s, c in sections],
        "irreproducible": [{"item": a, "why": b} for a, b in IRREPRODUCIBLE],
        "studies": {
            "ablation": abl["rows"], "mismatch": mis["rows"],
            "tikhonov": {f"{c}/{s}": v for (c, s), v in tik["data"]["series"].items()},
            "v15": fl["v15"], "sfast": fl["sfast"], "impact": imp["rows"],
            "impedance_fit": [{k: v for k, v in f.items() if k != "criteria"} for f in fits],
        },
        "figures": [str(p.name) for p in figures],
        "runs": runs_meta,
    }
    report["provenance"]["wall_time_s"] = time.perf_counter() - t0
    atomic_write(out / "report.json", json.dumps(report, indent=1, default=_json_default) + "\n")
    atomic_write(out / "report.md", _markdown(report, sections))
    hard = sum(1 for _s, c in sections for x in c if x.hard and not x.passed)
    write_summary(out, {"command": "smic reproduce", "quick": quick, "hard_not_met": hard,
                        "report": "report.json"},
                  ["report.json", "report.md", *report["figures"]])
    return report


def dataclass_replace(c, **kw):
    import dataclasses

    return dataclasses.replace(c, **kw)




def _markdown(report, sections) -> str:
    prov = report["provenance"]
    lines = ["# smic reproduce: the paper's claims, measured", "",
             f"smic {prov['smic']}, CasADi {prov['casadi']}, NumPy {prov['numpy']}, codegen hashes "
             + ", ".join(f"{k} `{v[:12]}`" for k, v in prov["codegen_hash"].items())
             + f"; core {prov['core_compiler']} `{prov['core_flags']}`, generated C "
             f"{prov['model_compiler']} `{prov['model_flags']}`; wall time "
             f"{prov['wall_time_s']:.1f} s. Each run's step (`step_s`) and sample interval "
             "(`sample_interval_s`): `report.json`, runs.<name>.provenance.", "",
             "Each row: the claim (the paper's statement, or a physics check of docs/method.md), the "
             "measured value, the tolerance, HARD (must pass) or SOFT (reported), and the result. "
             "Every parameter and gain of every run is in `report.json` (provenance.configs and "
             "runs).", ""]
    n_hard_fail = 0
    for section, crits in sections:
        lines += [f"## {section}", "", "| id | kind | claim | criterion | measured | limit | result |",
                  "|---|---|---|---|---|---|---|"]
        for c in crits:
            res = verdict_text(c)
            if c.hard and not c.passed:
                n_hard_fail += 1
            lines.append(f"| {c.id} | {verdict_kind(c)} | {c.statement} | "
                         f"{c.criterion} | {_fmt(c.measured)} {c.unit} | "
                         f"{'-' if c.limit is None else _fmt(c.limit)} | {res} |")
        lines.append("")
    lines += ["## What the paper leaves irreproducible (docs/method.md §5)", ""]
    lines += [f"- **{r['item']}**: {r['why']}" for r in report["irreproducible"]]
    lines += ["", f"HARD rows not met: {n_hard_fail}.", ""]
    return "\n".join(lines)


def animate_model1(r, path, fps=25):
    """A GIF of model 1 (vehicle, platform on its spring, the arm, the surface)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, ax = _figure(1, 1, (6, 3.5))
    ax = ax[0, 0]
    P = r.config.plant
    step = max(1, int(round(1.0 / fps / (r.time[1] - r.time[0]))))
    idx = np.arange(0, len(r.time), step)
    x, y, t1, t2 = r["q.x"], r["q.y"], r["q.theta1"], r["q.theta2"]
    ax.set_xlim(-0.3, 1.3)
    ax.set_ylim(-0.3, 1.1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    n = r.meta["normal"]
    wp = r.meta["wall_position"]
    if abs(n[0]) > 0.5:
        ax.axvline(wp, color="k", lw=2)
    else:
        ax.axhline(wp, color="k", lw=2)
    from matplotlib.patches import Rectangle

    # the vehicle rolls at a fixed height; the platform (the arm's base joint, at (x, y))
    # rides on the vertical spring above it, so chassis, spring and platform stay joined
    y_chassis = float(np.min(y)) - 0.12  # top of the chassis, below the lowest platform
    chassis = ax.add_patch(Rectangle((0, y_chassis - 0.08), 0.3, 0.08, color="C1"))
    platform = ax.add_patch(Rectangle((0, 0), 0.16, 0.03, color="C1", alpha=0.8))
    (spring,) = ax.plot([], [], color="0.3", lw=1.2)
    (arm,) = ax.plot([], [], "-o", lw=3)
    txt = ax.text(0.02, 0.92, "", transform=ax.transAxes)
    zig = np.array([0.0, 0.0, 0.04, -0.04, 0.04, -0.04, 0.04, -0.04, 0.0, 0.0])  # spring x

    def frame(k):
        i = idx[k]
        j1 = (x[i], y[i])
        j2 = (x[i] + P["L1"] * np.cos(t1[i]), y[i] + P["L1"] * np.sin(t1[i]))
        e = (j2[0] + P["L2"] * np.cos(t1[i] + t2[i]), j2[1] + P["L2"] * np.sin(t1[i] + t2[i]))
        arm.set_data([j1[0], j2[0], e[0]], [j1[1], j2[1], e[1]])
        chassis.set_x(x[i] - 0.15)
        platform.set_xy((x[i] - 0.08, y[i] - 0.03))
        spring.set_data(x[i] + zig, np.linspace(y_chassis, y[i] - 0.03, len(zig)))
        txt.set_text(f"t = {r.time[i]:.2f} s, F = {r['f.contact'][i]:.2f} N")
        return arm, chassis, platform, spring, txt

    anim = FuncAnimation(fig, frame, frames=len(idx), blit=False)
    with atomic_path(path) as tmp:
        anim.save(tmp, writer=PillowWriter(fps=fps))
    return Path(path)
