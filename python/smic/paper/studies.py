"""The studies behind ``smic reproduce``: what the paper asserts, measured.

Each study is a function returning a plain dict of numbers (and the raw arrays its figure needs)
plus a list of :class:`~smic.metrics.Criterion` rows for the report.  The same functions run in
the test suite on shorter grids.

1. :func:`ablation`       fast laws (26)/(27)/none, paper-strict gains, y_k options (docs/method.md §1.8, §1.9)
2. :func:`mismatch`       SMIC vs classical impedance under controller-model errors
3. :func:`tikhonov`       O(eps) of the slow/full difference over decades of base stiffness (V-14)
   :func:`fast_law_damping`  linearized base-mode damping with and without the fast law (V-15, S-FAST)
4. :func:`impact`         approach speed and wall stiffness scans
5. :func:`impedance_fit`  the error dynamics on the sliding surface fitted back to (13)
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.criteria import Criterion
from ..config import Config
from ..control import fast_gain_design
from ..models import get_model
from ..scenarios import scenario
from ..simulate import prepare, simulate


def _crit(id, statement, criterion, measured, limit, hard=True, paper="-", unit=""):
    measured = float(measured)
    if isinstance(limit, tuple):
        ok = bool(limit[0] <= measured <= limit[1])
    else:
        ok = bool(measured <= limit)
    return Criterion(id=id, statement=statement, criterion=criterion, measured=measured,
                     limit=limit, passed=ok and math.isfinite(measured), hard=hard, paper=paper,
                     unit=unit)


def contact_index(r) -> int:
    F = r["f.contact"]
    return int(np.argmax(F > 0)) if np.any(F > 0) else -1


def base_vibration(r, floor=5e-6) -> tuple[float, float]:
    """Peak of |y - y_eq| after contact [m] and its settling time [s].

    ``y_eq = y_st - F_n n_y / k`` follows the measured contact force (quasi-static shift).  The
    settling time is the last time after contact with ``|y - y_eq| > max(0.2 peak, floor)``.
    """
    i = contact_index(r)
    if i < 0:
        return math.nan, math.nan
    n = r.meta["normal"]
    k = r.config.plant["k"]
    y_eq = r.meta["q0"][0] - r["f.contact"] * n[-1] / k  # y_st: y at the static start
    dev = np.abs(r["q.y"] - y_eq)[i:]
    t = r.time[i:]
    peak = float(dev.max())
    out = np.nonzero(dev > max(0.2 * peak, floor))[0]
    settle = float(t[out[-1]] - t[0]) if len(out) else 0.0
    return peak, settle


def force_overshoot(r) -> float:
    """(max F_n - F_d) / F_d after contact."""
    Fd = r.meta["F_d"]
    return float((np.max(r["f.contact"]) - Fd) / Fd)


# --------------------------------------------------------------------------- 1. ablation


def _fast_gains(cfg: Config):
    """Design-rule gains of the fast laws at the initial configuration (docs/method.md §1.9)."""
    model = get_model(cfg.model)
    run = prepare(cfg)
    q0 = np.array(run.x0[:model.nq])
    H11, H12 = model.fast_matrices(q0, cfg.plant)
    k, c = cfg.plant["k"], cfg.plant["c"]
    Kp27 = fast_gain_design(H11, H12, k, c, 0.7)
    # (26) equivalent of (27) at q0: tau = -Kp27 H12^T y' = -[0, Kp27 H12^T eps] [eta1; eta2]
    eps = math.sqrt(1.0 / k)
    Kp26 = np.column_stack([np.zeros(model.nslow), Kp27 * H12[0] * eps])
    return Kp27, Kp26


def ablation(cases=("model1-wall", "model1-roof")) -> dict:
    """Fast law, contact-force compensation and slow-law configuration variants of model 1."""
    rows = []
    for case in cases:
        base = scenario(case)
        Kp27, Kp26 = _fast_gains(base)
        variants = {
            "SMIC, fast = none [D-4]": base,
            "SMIC + fast law (27)": base.replace({"controller.fast": "ydot", "controller.K_p": Kp27}),
            "SMIC + fast law (26)": base.replace({"controller.fast": "eta",
                                                  "controller.K_p": Kp26.tolist()}),
            "paper-strict gains (D-1 off)": scenario(case, gains="paper_strict"),
            "y_k = quasi_static": base.replace({"controller.slow_configuration": "quasi_static"}),
            "y_k = rigid": base.replace({"controller.slow_configuration": "rigid"}),
        }
        for name, cfg in variants.items():
            r = simulate(cfg, {"sim.record_every": 1}, on_error="return")
            i = contact_index(r)
            peak, settle = base_vibration(r)
            rows.append({
                "case": case, "variant": name, "success": r.success,
                "t_contact": float(r.time[i]) if i >= 0 else math.nan,
                "vibration_peak_mm": 1e3 * peak, "vibration_settling_s": settle,
                "force_overshoot": force_overshoot(r) if i >= 0 else math.nan,
                "F_final": float(np.mean(r["f.contact"][r.time > r.time[-1] - 1.0])),
            })
    crit = []
    by = {(r["case"], r["variant"]): r for r in rows}
    if "model1-roof" in cases:
        rr = by[("model1-roof", "y_k = rigid")]
        crit.append(_crit("A-1", "§1.8: y_k = rigid leaves the static sag; the roof is never reached",
                          "no contact in model1-roof with y_k = rigid (1 = contact)",
                          0.0 if math.isnan(rr["t_contact"]) else 1.0, 0.0))
    for case in cases:
        d = by[(case, "SMIC, fast = none [D-4]")]
        f27 = by[(case, "SMIC + fast law (27)")]
        crit.append(_crit(f"A-2 {case}", "paper: the composite law (28) damps the base vibration",
                          "settling time of the base vibration with (27) / without <= 0.9 at the "
                          "paper's k = 2000 N/m (docs/method.md §1.9: not expected, eps is not small there; "
                          "see V-15 for the stiff base)",
                          f27["vibration_settling_s"] / max(d["vibration_settling_s"], 1e-9), 0.9,
                          hard=False))
    return {"rows": rows, "criteria": crit}


# --------------------------------------------------------------------------- 2. mismatch


MISMATCH_PARAMS = ("m_v", "m_b", "m1", "m2", "I1", "I2", "k")


def mismatch(errors=(-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3), case="model1-wall") -> dict:
    """Controller model parameters scaled by (1 + error) against the true plant.

    Masses, inertias and the base stiffness are all off by the same relative error.
    """
    base = scenario(case)
    rows = []
    row_pos = get_model("model1").task_rows[1 if case == "model1-wall" else 0]  # the row not pushed by the contact
    for law in ("smic", "impedance"):
        for err in errors:
            over = {f"controller.model.{k}": base.plant[k] * (1 + err) for k in MISMATCH_PARAMS}
            over["controller.law"] = law
            r = simulate(base, over, on_error="return")
            if not r.success:
                rows.append({"law": law, "error": err, "success": False})
                continue
            Fd = r.meta["F_d"]
            i = contact_index(r)
            late = r.time > r.time[-1] - 1.0
            after = r.time >= (r.time[i] + 0.5 if i >= 0 else np.inf)
            F = r["f.contact"]
            rows.append({
                "law": law, "error": err, "success": True,
                "force_error_final": float(abs(np.mean(F[late]) - Fd)),
                "force_error_rms": float(np.sqrt(np.mean((F[after] - Fd) ** 2))) if after.any() else math.nan,
                "tracking_error_max_mm": 1e3 * float(np.max(np.abs(r[get_model(r.config.model).channel("error", row_pos)]))),
            })
    worst = lambda law: max(r["force_error_final"] for r in rows  # noqa: E731
                            if r["law"] == law and r.get("success"))
    crit = [
        _crit("B-1", "sliding mode is robust to model mismatch (SMIC)",
              f"max final force error of SMIC over +-{max(abs(e) for e in errors):.0%} mismatch <= 0.02 N",
              worst("smic"), 0.02),
        _crit("B-2", "SMIC beats computed-torque impedance control under mismatch",
              "max final force error SMIC - impedance <= 0", worst("smic") - worst("impedance"), 0.0),
    ]
    return {"rows": rows, "criteria": crit}


# --------------------------------------------------------------------------- 3. Tikhonov


def tikhonov(stiffness=(2e3, 2e4, 2e5, 2e6), cases=("model1-wall", "model1-roof"),
             t_final=6.0, dt=1e-4) -> dict:
    """V-14: max |Theta_full - Theta_slow| and its velocity against k (log-log slopes).

    ``(a)`` starts on the slow manifold (y(0) = y_st), ``(b)`` off it (y(0) = 0, unloaded spring).
    The slow run is the same controller on the rigid slow plant (8).  Damping is scaled as
    ``c = 100 sqrt(k / 2000)`` (constant damping ratio); omega_s = 20 (default gains).
    """
    out = {"stiffness": list(stiffness), "series": {}}
    crit = []
    for case in cases:
        base = scenario(case).replace({"sim.t_final": t_final, "sim.dt": dt, "sim.record_every": 10})
        slow = simulate(base, {"sim.plant": "rigid"})
        th_s = np.column_stack([slow["q.x"], slow["q.theta1"], slow["q.theta2"]])
        thd_s = np.column_stack([slow["qd.x"], slow["qd.theta1"], slow["qd.theta2"]])
        for start in ("on", "off"):
            pos, vel = [], []
            for k in stiffness:
                over = {"plant.k": k, "plant.c": 100.0 * math.sqrt(k / 2000.0)}
                if start == "off":
                    q0 = list(base.sim.q0)
                    q0[0] = 0.0
                    over.update({"sim.start": "given", "sim.q0": q0})
                r = simulate(base, over)
                th = np.column_stack([r["q.x"], r["q.theta1"], r["q.theta2"]])
                thd = np.column_stack([r["qd.x"], r["qd.theta1"], r["qd.theta2"]])
                pos.append(float(np.max(np.abs(th - th_s))))
                vel.append(float(np.max(np.abs(thd - thd_s))))
            lk = np.log10(stiffness)
            sp = float(np.polyfit(lk, np.log10(pos), 1)[0])
            sel = np.asarray(stiffness) >= (2e4 if start == "off" else 0)
            sv = float(np.polyfit(lk[sel], np.log10(np.asarray(vel)[sel]), 1)[0])
            out["series"][(case, start)] = {"pos": pos, "vel": vel, "slope_pos": sp, "slope_vel": sv}
            want_v = (-1.2, -0.8) if start == "on" else (-0.7, -0.3)
            crit.append(_crit(f"V-14{'a' if start == 'on' else 'b'} pos {case}",
                              "Tikhonov (29): slow/full difference is O(eps)",
                              "log-log slope of max|Theta_full - Theta_slow| vs k in -1 +- 0.2",
                              sp, (-1.2, -0.8)))
            crit.append(_crit(f"V-14{'a' if start == 'on' else 'b'} vel {case}",
                              "Tikhonov (29): velocities O(eps) off the manifold, O(eps^2) on it",
                              f"slope of max|Thetadot_full - Thetadot_slow| in [{want_v[0]}, {want_v[1]}]"
                              + (" over k >= 2e4" if start == "off" else ""), sv, want_v))
    return {"data": out, "criteria": crit}


def linearize(cfg: Config, x_eq=None, h=1e-7):
    """Jacobian of the closed-loop right-hand side at the initial state of ``cfg`` (central FD).

    The references are frozen at t = 0 (use a hold configuration with constant references).
    Returns (A, x_eq).
    """
    from .. import _core  # noqa: F401  (the evaluation goes through the model API)

    model = get_model(cfg.model)
    run = prepare(cfg)
    m = model.m
    if x_eq is None:
        x_eq = np.concatenate([run.x0, np.zeros(2 * m)])
    ref = np.concatenate([run.ref_x0, run.ref_v0, np.zeros(m), run.F_d])
    road = np.zeros(3 * model.ny)
    hold = np.zeros(1 + model.nslow)

    def f(x):
        return model.evaluate("cl_rhs", x, ref, road, run.p, run.pm, run.pc, run.pe, hold)[0][:, 0]

    n = len(x_eq)
    A = np.zeros((n, n))
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = h * max(1.0, abs(x_eq[j]))
        A[:, j] = (f(x_eq + dx) - f(x_eq - dx)) / (2 * dx[j])
    return A, x_eq


def hold_config(k=2000.0, c=100.0, **over) -> Config:
    """Model 1 holding still: constant references at the initial task value, no wall, y at rest."""
    cfg = scenario("model1-wall").replace({
        "plant.k": k, "plant.c": c, "environment.surface.enabled": False,
        "task.reference.0.velocity": 0.0, "task.reference.0.stop_at": None,
        "task.reference.2.velocity": 0.0, "task.F_d": [0.0, 0.0, 0.0],
        "sim.qd0": [0.0, 0.0, 0.0, 0.0]})
    return cfg.replace(over) if over else cfg


def base_mode_damping(cfg: Config) -> float:
    """Damping ratio of the least-damped closed-loop mode faster than omega_f / 2."""
    model = get_model(cfg.model)
    A, x_eq = linearize(cfg)
    lam = np.linalg.eigvals(A)
    q0 = x_eq[:model.nq]
    H11, _ = model.fast_matrices(q0, cfg.plant)
    w_f = math.sqrt(cfg.plant["k"] * float(H11[0, 0]))
    fast = lam[np.abs(lam) > w_f / 2]
    return float(np.min(-fast.real / np.abs(fast)))


def fast_law_damping(stiff=(2e5, 2e6), kp_nominal=(0.0, 10.0, 28.7),
                     omega_s=(4.0, 10.0, 20.0, 40.0)) -> dict:
    """V-15 (stiff bases, design-rule K_p) and S-FAST (nominal k: K_p x omega_s), linearized."""
    rows, crit = [], []
    for k in stiff:
        cfg = hold_config(k=k, c=100.0)
        model = get_model("model1")
        q0 = np.array(prepare(cfg).x0[:model.nq])
        H11, H12 = model.fast_matrices(q0, cfg.plant)
        Kp = fast_gain_design(H11, H12, k, 100.0, 0.7)
        z_on = base_mode_damping(cfg.replace({"controller.fast": "ydot", "controller.K_p": Kp}))
        z_off = base_mode_damping(cfg)
        rows.append({"k": k, "K_p": Kp, "zeta_fast_law": z_on, "zeta_without": z_off})
        crit.append(_crit(f"V-15 k={k:.0e} on", "fast law (27) damps the base where eps is small",
                          "base-mode damping ratio with the design-rule K_p >= 0.6",
                          z_on, (0.6, math.inf)))
        crit.append(_crit(f"V-15 k={k:.0e} off", "without the fast law the base mode is lightly damped",
                          "damping ratio with K_p = 0 <= 0.1", z_off, 0.1))
    sfast = []
    for ws in omega_s:
        for kp in kp_nominal:
            over = {"controller.k_s": 2 * ws * 0.05, "controller.beta": ws**2}
            if ws == 4.0:  # docs/method.md S-FAST: omega_s = 4 with K_m = 9 (slow bandwidth 3-4 rad/s)
                over.update({"controller.K_m": 9.0, "controller.B_m": 6.0})
            if kp > 0:
                over.update({"controller.fast": "ydot", "controller.K_p": kp})
            z = base_mode_damping(hold_config(**over))
            sfast.append({"omega_s": ws, "K_p": kp, "zeta": z})
    return {"v15": rows, "sfast": sfast, "criteria": crit}


# --------------------------------------------------------------------------- 4. impact


def impact(speeds=(0.005, 0.01, 0.02, 0.05, 0.1), stiffness=(300.0, 1000.0, 3000.0, 1e4)) -> dict:
    """Approach speed (relative to the base) x wall stiffness, model 1 case 1."""
    rows = []
    base = scenario("model1-wall")
    F_d, x_d = 2.25, 0.7
    for K_w in stiffness:
        for va in speeds:
            B = [2 * 0.9 * math.sqrt(100 + 0.02 * K_w)] * 2 + [18.0]
            r = simulate(base, {"task.reference.0.velocity": 0.1 + va,
                                "environment.surface.stiffness": K_w,
                                "environment.surface.offset": x_d - F_d / K_w,
                                "controller.B_m": B, "sim.t_final": 8.0}, on_error="return")
            if not r.success:
                rows.append({"K_w": K_w, "speed": va, "success": False})
                continue
            i = contact_index(r)
            peak, settle = base_vibration(r)
            F = r["f.contact"]
            lost = bool(i >= 0 and np.any(F[r.time > r.time[i] + 0.05] <= 0))
            rows.append({"K_w": K_w, "speed": va, "success": True, "peak_force": float(F.max()),
                         "vibration_peak_mm": 1e3 * peak, "contact_lost": lost,
                         "F_final": float(np.mean(F[r.time > r.time[-1] - 1.0]))})
    ok = [r for r in rows if r.get("success")]
    stable = all(abs(r["F_final"] - F_d) < 0.05 for r in ok) and len(ok) == len(rows)
    crit = [_crit("D-1x", "paper: 'stability with any impact value'",
                  "every scanned impact settles at F_d (+-0.05 N); 1 = some do not",
                  0.0 if stable else 1.0, 0.0, hard=False),
            _crit("D-2x", "peak force grows with impact speed (physics)",
                  "peak force at the fastest approach / slowest, K_w = 1000 (>= 1 expected)",
                  max(r["peak_force"] for r in ok if r["K_w"] == 1000.0 and r["speed"] == max(speeds))
                  / max(r["peak_force"] for r in ok if r["K_w"] == 1000.0 and r["speed"] == min(speeds)),
                  (1.0, math.inf))]
    return {"rows": rows, "criteria": crit}


# --------------------------------------------------------------------------- 5. impedance fit


def impedance_fit(case="model1-wall") -> dict:
    """Fit ``e'' = -(B/M) e' - (K/M) e - (K_f/M) e_f`` on the contact row after contact.

    Done on the rigid slow plant (the model the SMIC law is designed on: HARD, 5 %) and on the
    flexible plant (SOFT: on a row whose task value depends on y — the roof's y_e — the measured
    error carries the base vibration, which the slow law never sees [D-6], so the fit there
    shows the O(eps) base motion, not a failure of the sliding surface).  The 5 % tolerance
    covers the boundary-layer residual ``M_m (s' - F2 A F2^-1 s)`` of (I-imp).
    """
    row = 0 if case == "model1-wall" else 1
    out, crit = {}, []
    for plant in ("rigid", "flexible"):
        r = simulate(scenario(case), {"sim.record_every": 1, "sim.plant": plant})
        model = get_model(r.config.model)
        t, e = r.time, r[model.channel("error", model.task_rows[row])]
        h = t[1] - t[0]
        ed = np.gradient(e, h, edge_order=2)
        edd = np.gradient(ed, h, edge_order=2)
        n = r.meta["normal"]
        ef = r["f.contact"] * n[row] - r.config.task.F_d[row]
        i = contact_index(r)
        # the excited window after first touch (the force has a kink at touch: skip 10 ms)
        sel = (t > t[i] + 0.01) & (t < t[i] + 1.0)
        X = np.column_stack([ed[sel], e[sel], ef[sel]])
        coef, *_ = np.linalg.lstsq(X, -edd[sel], rcond=None)
        c = r.config.controller
        target = np.array([c.B_m[row][row], c.K_m[row][row], c.K_f[row][row]]) / c.M_m[row][row]
        rel = float(np.max(np.abs(coef - target) / np.abs(target)))
        s_max = float(np.max(np.abs(r[model.channel("sliding", model.task_rows[row])][i:])))
        out[plant] = {"fitted": coef.tolist(), "target": target.tolist(), "s_max": s_max,
                      "max_rel_error": rel}
        crit.append(_crit(f"E-1 {case} {plant}",
                          "on the sliding surface the error obeys the target impedance (13)",
                          f"max relative error of the fitted [B_m, K_m, K_f]/M_m on the {plant} "
                          "plant <= 5 %", rel, 0.05, hard=plant == "rigid"))
        crit.append(_crit(f"E-2 {case} {plant}", "s_c stays inside the boundary layer after contact",
                          "max |s_c| after contact / phi <= 1", s_max / c.phi[row], 1.0))
    return {"fit": out, "criteria": crit}
