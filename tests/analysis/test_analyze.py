"""smic.analyze and the sweep's online metrics: one table, the same numbers, for any model.

(a) sweep columns == smic.analyze of smic.simulate of the same config (model 1, model 2, a user
model with flexible coordinates z_b/th_b on springs k_z/k_th pressing on a wall); (b) model 1's
deflection metrics == smic.paper.metrics_model1.summary's vibration metrics; (c) every metric against a
closed form on a synthetic run, with mutated inputs that must change the answer; (d) NaN where
documented for incomplete and contact-free runs; (e) bad [analysis] values."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import smic
from smic.paper import metrics_model1
from smic import ConfigError
from smic.analysis import METRIC_KINDS, metric_layout, metric_names, metric_units
from smic.analysis.definitions import KINDS, check_core_kinds
from smic.result import SimResult

pd = pytest.importorskip("pandas")

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "docs" / "examples"

#: kinds computed with a sum over samples (NumPy pairwise, C++ sequential): equal to rounding;
#: every other kind is a max, a time, a last value or an interpolated crossing: exact
SUMS = {"error_rms", "F_final", "F_error", "F_error_rms", "control_effort", "control_variation"}


def _same(a, b, kind, rtol=1e-12):
    if kind in SUMS:
        # atol: F_error = F_final - F_d cancels digits (a few 1e-15 N of rounding in F_final)
        np.testing.assert_allclose(a, b, rtol=rtol, atol=1e-14)
    else:
        assert a == b or (math.isnan(a) and math.isnan(b)), (a, b)


def _compare_sweep_with_analyze(cfg, points):
    df = smic.sweep(cfg, points=points, threads=2, progress=False)
    names = metric_names(smic.get_model(cfg.model))
    assert [c for c in df.columns if c in names] == list(names)
    out = []
    for i, p in enumerate(points):
        r = smic.simulate(cfg.replace(p), on_error="return")
        py = smic.analyze(r)
        assert list(py) == list(names)
        for name, kind, _ in metric_layout(smic.get_model(cfg.model)):
            _same(df[name][i], py[name], kind.name)
        out.append(py)
    return df, out


@pytest.fixture(scope="module")
def zth_config(tmp_path_factory):
    """The tutorial robot with its flexible coordinates renamed z_b / th_b (springs k_z, k_th),
    compiled at run time, on its wall scenario."""
    d = tmp_path_factory.mktemp("zth")
    spec = (EXAMPLES / "arm3_on_flexible_base.toml").read_text()
    for old, new in (("k_phi", "k_th"), ("k_y", "k_z"), ("phi_b", "th_b"), ("y_b", "z_b"),
                     ('name = "arm3"', 'name = "arm3_zth"')):
        spec = spec.replace(old, new)
    (d / "robot.toml").write_text(spec)
    wall = (EXAMPLES / "arm3_wall.toml").read_text().replace("arm3_on_flexible_base.toml",
                                                             "robot.toml")
    (d / "wall.toml").write_text(wall)
    cfg = smic.load_config(d / "wall.toml")
    model = smic.get_model(cfg.model)
    assert model.flexible == ("z_b", "th_b") and {"k_z", "k_th"} <= set(model.parameters)
    return cfg.replace({"sim.t_final": 4.0})


# ---------------------------------------------------------------------------------------- (a)


@pytest.mark.parametrize("name", ["model1-wall", "model1-roof"])
def test_sweep_equals_analyze_model1(name):
    cfg = smic.scenario(name).replace({"sim.t_final": 6.0})
    _, (py, _) = _compare_sweep_with_analyze(cfg, [{"controller.phi": 0.05},
                                                   {"controller.phi": 0.01}])
    assert 3.9 < py["t_contact"] < 4.2 and py["F_settling_time"] > 0
    assert py["deflection_peak.y"] > 0 and py["control_effort"] > 0


def test_sweep_of_the_desired_force_equals_analyze():
    """A swept ``task.F_d`` is the F_d each point's force metrics are measured against (the
    analysis reads it from the point's config, not the base's)."""
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 5.0})
    with pytest.warns(smic.SettingWarning, match="the force will settle near"):
        _, (lo, hi) = _compare_sweep_with_analyze(cfg, [{"task.F_d": [1.5, 0.0, 0.0]},
                                                        {"task.F_d": [3.0, 0.0, 0.0]}])
    # the reference stops 2.25 N deep either way: the force errors differ by ~ the F_d change
    assert hi["F_error"] - lo["F_error"] == pytest.approx(-1.5, abs=0.5)


def test_sweep_equals_analyze_model2():
    cfg = smic.scenario("model2-wall")
    model = smic.get_model(cfg.model)
    _, (py,) = _compare_sweep_with_analyze(cfg, [{"controller.phi": 0.05}])
    assert math.isfinite(py["t_contact"]) and math.isfinite(py["F_final"])
    for c in model.flexible:
        assert math.isfinite(py[f"deflection_peak.{c}"]) and py[f"deflection_peak.{c}"] > 0
    for row in model.task_rows:
        assert math.isfinite(py[f"error_rms.{row}"])


def test_sweep_equals_analyze_user_model_z_th(zth_config):
    df, (py,) = _compare_sweep_with_analyze(zth_config, [{"controller.k_s": 2.0}])
    for c in ("z_b", "th_b"):
        assert math.isfinite(py[f"deflection_peak.{c}"]) and py[f"deflection_peak.{c}"] > 0
        assert not math.isnan(py[f"deflection_settling_time.{c}"])  # defined: contact made
    for row in ("x_e", "y_e", "pitch_e", "x_b"):
        assert math.isfinite(py[f"error_final.{row}"]) and math.isfinite(py[f"error_max.{row}"])
    assert 2.5 < py["t_contact"] < 3.5 and py["F_final"] > 1.0
    # the tutorial's pitch-drift force deficit (docs/user-models.md): still outside at the end
    assert not math.isnan(py["F_settling_time"]) and py["contact_lost_time"] >= 0.0
    units = df.attrs["units"]
    assert units["deflection_peak.z_b"] == "m" and units["deflection_peak.th_b"] == "rad"
    assert units["error_final.pitch_e"] == "rad" and units["u_peak.theta1"] == "N*m"
    assert units["u_peak.x"] == "N" and units["F_final"] == "N"


def test_failed_run_sweep_equals_analyze():
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 1.0, "sim.dt": 0.005,
                                                "sim.record_every": 1})
    with warnings.catch_warnings():  # the run warns about its dt
        warnings.simplefilter("ignore")
        df, (py,) = _compare_sweep_with_analyze(cfg, [{"plant.k": 2e6}])
    assert df["status"][0] == "state bound exceeded"
    for name, kind, _ in metric_layout(smic.get_model("model1")):
        assert math.isnan(py[name]) == (kind.needs_end or name in (
            "t_contact", "F_error_rms", "F_settling_time", "contact_lost_time")), name


# ---------------------------------------------------------------------------------------- (b)


@pytest.mark.parametrize("name", ["model1-wall", "model1-roof"])
def test_model1_deflection_equals_the_paper_vibration(name):
    r = smic.simulate(smic.scenario(name))
    a, s = smic.analyze(r), metrics_model1.summary(r)
    np.testing.assert_allclose(a["deflection_peak.y"], s["vibration_peak"], rtol=1e-9)
    np.testing.assert_allclose(a["deflection_peak_time.y"], s["vibration_peak_time"], rtol=1e-9)
    np.testing.assert_allclose(a["deflection_settling_time.y"], s["vibration_settling_time"],
                               rtol=1e-9)
    for k in ("t_contact", "F_final", "F_error", "F_peak", "F_settling_time",
              "contact_lost_time"):
        np.testing.assert_allclose(a[k], s[k], rtol=1e-12, err_msg=k)
    # the paper's position error is the norm of the end-effector rows' errors
    np.testing.assert_allclose(math.hypot(a["error_final.x_e"], a["error_final.y_e"]),
                               s["pos_error_final"], rtol=1e-9)


# ---------------------------------------------------------------------------------------- (c)

H = 1e-3            # sample spacing: dt 2e-4 s x record_every 5
T = 3.0             # s
T_C = 1.0           # contact
A = 1e-3            # m, deflection amplitude after contact (band 1.5e-4 m)
L = 1.0             # s, its linear decay
F_LOW = 0.99        # the settled force / F_d


#: the signals of _synthetic by (prefix.member) -> channel role of Model.channel
ROLE_OF_PREFIX = {"q": "coordinate", "qs": "quasi_static", "e": "error", "u": "input",
                  "s": "sliding"}


def _channel(model, key):
    """The model's channel of a signal key such as "qs.y" or "f.contact" (looked up by role)."""
    if key == "f.contact":
        return model.channel("contact_force")
    prefix, member = key.split(".", 1)
    return model.channel(ROLE_OF_PREFIX[prefix], member)


def _synthetic(mutate=None):
    """A model-1 SimResult with designed signals and its closed-form metrics."""
    cfg = smic.scenario("model1-wall").replace({"sim.dt": 2e-4, "sim.record_every": 5,
                                                "sim.t_final": T})
    model = smic.get_model("model1")
    t = np.arange(round(T / H) + 1) * H
    data = np.zeros((t.size, len(model.channels)))
    col = {c: i for i, c in enumerate(model.channels)}
    F_d = float(np.linalg.norm(cfg.task.F_d))
    # force: none before T_C; 1.5 F_d falling linearly to F_d at 1.5 s; a dip to 0 on
    # [1.7, 1.9), before the tail window of F_final (the last second)
    f = np.where(t < T_C - 1e-12, 0.0, np.where(t < 1.5, F_d * (1.5 - (t - T_C)), F_d))
    dip = (t >= 1.7 - 1e-12) & (t < 1.9 - 1e-12)
    f[dip] = 0.0
    # settled 1 % short of F_d (inside the 2 % band) over the whole tail: F_error < 0, a sign
    f[t >= 1.95 - 1e-12] = F_LOW * F_d
    # deflection: 2A sin before contact (ignored: t0 = t_c), -A (1 - (t - t_c) / L) after
    d = np.where(t < T_C - 1e-12, 2 * A * np.sin(7 * t),
                 -A * np.clip(1 - (t - T_C) / L, 0.0, None))
    qs = -0.02 + 1e-3 * np.cos(3 * t)  # moving: a metric of q alone would differ
    e_x = np.full(t.size, 0.01)
    e_x[-1] = -0.002
    u_x = np.full(t.size, 3.0)
    j = np.flatnonzero(t >= 1.2 - 1e-12)[0]
    u_1 = np.where(np.arange(t.size) >= j, -2.0, 0.0)
    s = np.zeros(t.size)
    s[500] = -0.7
    sig = {"f.contact": f, "q.y": qs + d, "qs.y": qs, "e.x_e": e_x, "u.x": u_x,
           "u.theta1": u_1, "s.y_e": s}
    if mutate:
        mutate(sig, t)
    for key, v in sig.items():
        data[:, col[_channel(model, key)]] = v
    r = SimResult(t, data, model.channels, model.channel_units, True, "ok", "synthetic", cfg,
                  {"model": "model1"})
    n = t.size
    b = cfg.analysis.deflection_band["y"]
    expected = {
        "t_contact": T_C,
        "F_final": F_LOW * F_d, "F_error": (F_LOW - 1) * F_d, "F_peak": 1.5 * F_d,
        # the dip ends between its last sample (g = 0.95 F_d) and 1.9 s (g = -0.05 F_d)
        "F_settling_time": (1.9 - H + H * 0.95) - T_C,
        "contact_lost_time": int(np.count_nonzero(dip)) * H,
        "deflection_peak.y": A, "deflection_peak_time.y": T_C,
        "deflection_settling_time.y": L * (1 - b / A),
        "error_final.x_e": -0.002, "error_max.x_e": 0.01,
        "error_rms.x_e": math.sqrt(((n - 1) * 0.01 ** 2 + 0.002 ** 2) / n),
        "error_final.y_e": 0.0,
        # u.x = 3 N for all T; u.theta1 = -2 N m from sample j on (trapezoid: half a step more)
        "control_effort": 9.0 * T + 4.0 * (T - t[j]) + 4.0 * H / 2,
        "control_variation": 2.0,
        "u_peak.x": 3.0, "u_peak.theta1": 2.0, "u_peak.theta2": 0.0,
        "s_max": 0.7,
    }
    return r, expected


def test_every_metric_has_a_closed_form_check():
    _, expected = _synthetic()
    kinds = {n.split(".")[0] for n in expected}
    assert kinds >= {k.name for k in METRIC_KINDS} - {"F_error_rms"}  # F_error_rms below


def test_metrics_of_a_synthetic_run_match_closed_forms():
    r, expected = _synthetic()
    got = smic.analyze(r)
    for k, v in expected.items():
        np.testing.assert_allclose(got[k], v, rtol=1e-9, atol=1e-12, err_msg=k)
    # F_error_rms: RMS of F_n - F_d from contact on, summed independently
    t, f = r.time, r["f.contact"]
    F_d = float(np.linalg.norm(r.config.task.F_d))
    sel = [fi - F_d for ti, fi in zip(t, f) if ti >= T_C - 1e-9]
    np.testing.assert_allclose(got["F_error_rms"],
                               math.sqrt(math.fsum(x * x for x in sel) / len(sel)), rtol=1e-12)


def _shift(name, delta):
    def mutate(sig, t):
        sig[name] = sig[name] + delta
    return mutate


@pytest.mark.parametrize("mutate, changed", [
    # the deflection is measured from qs, not from a constant: moving qs alone changes it
    (lambda s, t: s.__setitem__("qs.y", s["qs.y"] + 5e-4 * (t > 1.3)), "deflection_peak.y"),
    # t0 = t_c: a larger deflection before contact must not count, one after it must
    (lambda s, t: s.__setitem__("q.y", s["q.y"] + 3 * A * (np.abs(t - 2.5) < 1e-9)),
     "deflection_peak.y"),
    (lambda s, t: s.__setitem__("q.y", s["q.y"] + 3 * A * (np.abs(t - 2.5) < 1e-9)),
     "deflection_settling_time.y"),
    # the sign of the last error is kept
    (lambda s, t: s.__setitem__("e.x_e", np.abs(s["e.x_e"])), "error_final.x_e"),
    # a later force dip moves the force settling time and the lost-contact time
    (lambda s, t: s.__setitem__("f.contact", np.where(np.abs(t - 2.7) < 0.05, 0.0,
                                                      s["f.contact"])), "F_settling_time"),
    (lambda s, t: s.__setitem__("f.contact", np.where(np.abs(t - 2.7) < 0.05, 0.0,
                                                      s["f.contact"])), "contact_lost_time"),
    (lambda s, t: s.__setitem__("u.theta2", np.sin(t)), "control_variation"),
    (lambda s, t: s.__setitem__("u.theta2", np.sin(t)), "u_peak.theta2"),
    (lambda s, t: s.__setitem__("s.x_b", np.full(t.size, 0.9)), "s_max"),
])
def test_a_mutated_input_changes_the_metric(mutate, changed):
    base = smic.analyze(_synthetic()[0])[changed]
    assert smic.analyze(_synthetic(mutate)[0])[changed] != pytest.approx(base, rel=1e-6)


def test_the_pre_contact_deflection_does_not_count():
    r, _ = _synthetic(lambda s, t: s.__setitem__("q.y", s["q.y"] + 0.1 * (t < 0.5)))
    assert smic.analyze(r)["deflection_peak.y"] == pytest.approx(A, rel=1e-9)


# ---------------------------------------------------------------------------------------- (d)


def test_an_incomplete_run_gives_nan_exactly_for_the_kinds_that_need_the_end():
    r, _ = _synthetic()
    full, cut = smic.analyze(r), smic.analyze(r, complete=False)
    for name, kind, _ in metric_layout(smic.get_model("model1")):
        if kind.needs_end:
            assert math.isnan(cut[name]) and math.isfinite(full[name]), name
        else:
            assert cut[name] == full[name], name


def test_a_run_without_contact():
    r, _ = _synthetic(lambda s, t: s.__setitem__("f.contact", np.zeros(t.size)))
    m = smic.analyze(r)
    for k in ("t_contact", "F_error_rms", "F_settling_time", "contact_lost_time"):
        assert math.isnan(m[k]), k
    assert m["F_final"] == 0.0 and m["F_peak"] == 0.0
    # t0 = the first sample: the whole run counts, the 2A sine before 1 s included
    assert m["deflection_peak.y"] == pytest.approx(2 * A, rel=1e-3)


def test_an_empty_run_gives_nan():
    r, _ = _synthetic()
    empty = SimResult(r.time[:0], r.data[:0], r.channels, r.units, False, "non-finite state",
                      "", r.config, r.meta)
    assert all(math.isnan(v) for v in smic.analyze(empty).values())


# ---------------------------------------------------------------------------------------- (e)


@pytest.mark.parametrize("over, match", [
    ({"analysis.tail": 0.0}, r"analysis.tail = 0.0: must be > 0"),
    ({"analysis.force_band": -0.1}, r"analysis.force_band = -0.1: must be > 0"),
    ({"analysis.contact_grace": -1.0}, r"analysis.contact_grace = -1.0: must be >= 0"),
    ({"analysis.deflection_band.y": 0.0}, r"analysis.deflection_band.y = 0.0: must be > 0"),
    ({"analysis.deflection_band.z": 1e-3},
     r"analysis.deflection_band.z: not a flexible coordinate.*flexible coordinates: y"),
    ({"analysis.tail": "long"}, r"analysis.tail = 'long': expected a number"),
    ({"analysis.window": 1.0}, r"analysis.window: unknown key"),
])
def test_bad_analysis_values(over, match):
    with pytest.raises(ConfigError, match=match):
        smic.scenario("model1-wall").replace(over)


def test_analysis_section_round_trips_and_changes_the_metrics(tmp_path):
    cfg = smic.scenario("model1-wall").replace({"analysis.deflection_band.y": 3e-4,
                                                "analysis.tail": 0.5})
    assert cfg.analysis.deflection_band == {"y": 3e-4}
    p = tmp_path / "c.toml"
    p.write_text(smic.to_toml(cfg))
    assert smic.load_config(p) == cfg
    r, _ = _synthetic()
    wide = SimResult(r.time, r.data, r.channels, r.units, True, "ok", "", r.config.replace(
        {"analysis.deflection_band.y": 3e-4}), r.meta)
    assert smic.analyze(wide)["deflection_settling_time.y"] == pytest.approx(L * (1 - 0.3),
                                                                             rel=1e-9)


# ---------------------------------------------------------------------------------------- table


def test_units_come_from_the_manifest():
    u = metric_units(smic.get_model("model1"))
    assert u["error_final.x_e"] == "m" and u["deflection_peak.y"] == "m"
    assert u["u_peak.x"] == "N" and u["u_peak.theta1"] == "N*m"
    assert u["F_settling_time"] == "s" and u["control_effort"] == "sum of ([N], [N*m])^2*s"


def test_core_kinds_must_match_the_table():
    from smic import _core

    check_core_kinds(_core.METRIC_KINDS)
    swapped = list(_core.METRIC_KINDS)
    swapped[0], swapped[1] = swapped[1], swapped[0]
    with pytest.raises(ImportError, match="rebuild smic"):
        check_core_kinds(swapped)
    flipped = [(n, r, not e) if n == "F_final" else (n, r, e) for n, r, e in _core.METRIC_KINDS]
    with pytest.raises(ImportError):
        check_core_kinds(flipped)
    assert set(KINDS) == {k.name for k in METRIC_KINDS}
