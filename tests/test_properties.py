"""Property-based tests (hypothesis) over configurations and states.

* valid configurations never crash: they build, prepare and run to a result (success or a
  reported numerical failure, never another exception);
* invalid values always raise ConfigError naming the field;
* TOML -> Config -> TOML round-trips exactly;
* the model API returns finite values for finite inputs.

Example counts are modest so the suite stays fast; the database is off (no files written).
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import smic  # noqa: E402
from smic import ConfigError, SimulationError, StabilityWarning  # noqa: E402

# CI: a fixed set of examples (derandomize), no example database written.  Longer, random runs:
# SMIC_FUZZ_EXAMPLES=2000 python -m pytest tests/test_properties.py
N = int(os.environ.get("SMIC_FUZZ_EXAMPLES", "0")) or None
SETTINGS = dict(deadline=None, database=None, derandomize=N is None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
BASES = {"model1-wall": smic.scenario("model1-wall"), "model2-wall": smic.scenario("model2-wall"),
         # a user model compiled at run time (conftest compiles it; here a cache hit)
         "arm3-wall": smic.load_config(Path(__file__).resolve().parents[1] / "docs" / "examples"
                                       / "arm3_wall.toml")}
STATUSES = {"ok", "non-finite state", "state bound exceeded", "generated function error",
            "ill-conditioned task Jacobian"}


def _entries(cfg):
    return smic.get_model(cfg.model).layouts["p"]["entries"]


def _vec(draw, n, lo, hi):
    return draw(st.lists(st.floats(lo, hi), min_size=n, max_size=n))


@st.composite
def valid_overrides(draw, base):
    """Dotted-path overrides inside the documented ranges, around the scenario's values."""
    model = smic.get_model(base.model)
    m = model.m
    ov = {}
    for e in _entries(base):  # each parameter within a factor 0.7..1.4 of its default
        if draw(st.booleans()):
            d = float(e["default"])
            ov[f"plant.{e['name']}"] = d * draw(st.floats(0.7, 1.4)) if d else draw(
                st.floats(0.0, 1.0))
    if draw(st.booleans()):
        ov["controller.k_s"] = _vec(draw, m, 0.0, 3.0)
        ov["controller.beta"] = _vec(draw, m, 0.0, 900.0)
        ov["controller.phi"] = _vec(draw, m, 0.01, 0.5)
    if draw(st.booleans()):
        ov["controller.K_m"] = _vec(draw, m, 10.0, 300.0)
        ov["controller.B_m"] = _vec(draw, m, 2.0, 60.0)
        ov["controller.M_m"] = _vec(draw, m, 0.5, 2.0)
        ov["controller.K_f"] = _vec(draw, m, 0.0, 0.05)
    ov["controller.law"] = draw(st.sampled_from(["smic", "impedance"]))
    ov["controller.slow_configuration"] = draw(st.sampled_from(["measured", "quasi_static",
                                                                "rigid"]))
    ov["controller.contact_force_compensation"] = draw(st.booleans())
    if draw(st.booleans()):
        ov["controller.fast"] = "ydot"
        ov["controller.K_p"] = draw(st.floats(0.01, 5.0))  # 0 warns (SettingWarning)
    if draw(st.booleans()):  # the controller's model differs from the plant (mismatch)
        e = draw(st.sampled_from(_entries(base)))
        ov[f"controller.model.{e['name']}"] = float(e["default"]) * draw(st.floats(0.8, 1.25))
    ov["environment.surface.stiffness"] = draw(st.floats(0.0, 5000.0))
    ov["environment.surface.damping"] = draw(st.floats(0.0, 50.0))
    ov["environment.surface.enabled"] = draw(st.booleans())
    road = draw(st.sampled_from(["none", "step", "sine"]))
    ov["environment.road.kind"] = road
    if road != "none":
        ov["environment.road.amplitude"] = draw(st.floats(-0.01, 0.01))
        ov["environment.road.frequency"] = draw(st.floats(0.0, 5.0))
        ov["environment.road.t0"] = draw(st.floats(0.0, 0.02))
    dt = draw(st.floats(1e-4, 1e-3))
    ov["sim.dt"] = dt
    ov["sim.t_final"] = dt * draw(st.integers(1, 150))
    ov["sim.integrator"] = draw(st.sampled_from(["rk4", "heun", "semi_implicit_euler"]))
    ov["sim.record_every"] = draw(st.integers(1, 10))
    ov["sim.control_period"] = dt * draw(st.sampled_from([0, 1, 2, 5]))
    ov["sim.plant"] = draw(st.sampled_from(["flexible", "rigid"]))
    return ov


def _run(cfg):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StabilityWarning)
        try:
            return smic.simulate(cfg)
        except SimulationError as exc:
            return exc.result


@pytest.mark.parametrize("name", list(BASES))
def test_valid_configs_never_crash(name):
    base = BASES[name]
    model = smic.get_model(base.model)
    nx = model.nq + model.nv + 2 * model.m

    @settings(max_examples=N or 25, **SETTINGS)
    @given(valid_overrides(base))
    def check(ov):
        cfg = base.replace(ov)  # valid: must not raise
        r = _run(cfg)
        nsteps = int(round(cfg.sim.t_final / cfg.sim.dt))
        assert r.status in STATUSES
        assert r.data.shape == (len(r.time), len(model.channels))
        assert len(r.time) >= 1
        if r.success:
            assert len(r.time) == nsteps // cfg.sim.record_every + 1
            assert np.all(np.isfinite(r.data))
        else:
            assert r.fail["step"] >= 1 and r.time[-1] < r.fail["time"]
            assert np.all(np.isfinite(r.data[:, :nx]))

    check()


# ---------------------------------------------------------------------------- invalid values
_NOT_NUMBERS = st.one_of(st.text(max_size=5), st.none(), st.booleans(),
                         st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))
_NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])


def _below(minimum, strict):
    lo = st.floats(max_value=minimum, exclude_max=not strict, allow_nan=False,
                   allow_infinity=False)
    return st.one_of(lo, _NON_FINITE, _NOT_NUMBERS, st.lists(st.floats(0, 1), min_size=1,
                                                             max_size=3))


def _bad_choice(options):
    return st.one_of(st.text(max_size=8).filter(lambda s: s not in options), st.integers(),
                     st.none(), st.lists(st.sampled_from(options), min_size=1, max_size=2))


def _bad_vector(m, minimum, strict):
    """A length-m list with one entry below the bound or non-finite, or the wrong length."""
    bad_entry = st.one_of(st.floats(max_value=minimum, exclude_max=not strict,
                                    allow_nan=False, allow_infinity=False), _NON_FINITE)

    @st.composite
    def one_bad(draw):
        v = draw(st.lists(st.floats(minimum + 1.0, minimum + 2.0), min_size=m, max_size=m))
        v[draw(st.integers(0, m - 1))] = draw(bad_entry)
        return v

    wrong_len = st.lists(st.floats(1.0, 2.0), min_size=1, max_size=6).filter(lambda v: len(v)
                                                                               != m)
    return st.one_of(one_bad(), wrong_len, st.text(min_size=1, max_size=4), st.none())


def _bad_list(n):
    """Wrong length, a non-finite entry, or not numbers."""
    @st.composite
    def non_finite(draw):
        v = [1.0] * n
        v[draw(st.integers(0, n - 1))] = draw(_NON_FINITE)
        return v

    wrong_len = st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=n + 3).filter(
        lambda v: len(v) != n)
    return st.one_of(wrong_len, non_finite(), st.text(min_size=1, max_size=4))


def _bad_spd(m):
    @st.composite
    def indefinite(draw):
        d = draw(st.lists(st.floats(0.5, 5.0), min_size=m, max_size=m))
        d[draw(st.integers(0, m - 1))] = draw(st.floats(-5.0, 0.0))
        return d

    @st.composite
    def asymmetric(draw):
        a = np.eye(m) * 3.0
        a[0, m - 1] = draw(st.floats(0.1, 1.0))
        return a.tolist()

    return st.one_of(indefinite(), asymmetric(), st.just([[math.nan] * m] * m),
                     st.just([1.0] * (m + 1)), _NOT_NUMBERS.filter(lambda v: v is not None))


def invalid_fields(base):
    model = smic.get_model(base.model)
    m = model.m
    fields = []
    for e in _entries(base):
        if e["minimum"] is None:
            fields.append((f"plant.{e['name']}", st.one_of(_NON_FINITE, _NOT_NUMBERS)))
        else:
            fields.append((f"plant.{e['name']}", _below(float(e["minimum"]), e["strict"])))
    fields += [
        ("sim.dt", _below(0.0, True)),
        ("sim.t_final", _below(0.0, True)),
        ("sim.state_bound", st.one_of(_below(0.0, True), st.floats(1e151, 1e300))),
        ("sim.record_every", st.one_of(st.integers(max_value=0), st.floats(0.1, 0.9),
                                       _NOT_NUMBERS.filter(lambda v: v is not None))),
        ("sim.control_period", _below(0.0, False)),
        ("sim.min_dls_ratio", st.one_of(_below(0.0, False), st.floats(1.0, 1e6), _NON_FINITE)),
        ("environment.surface.name",
         # "" is the default: no named surface (the config places it by normal, or not at all)
         st.text(min_size=1, max_size=6).filter(lambda t: t not in model.contact_surfaces)),
        ("sim.integrator", _bad_choice(["rk4", "heun", "semi_implicit_euler"])),
        ("sim.plant", _bad_choice(["flexible", "rigid"])),
        ("sim.start", _bad_choice(["equilibrium", "given"])),
        ("sim.q0", _bad_list(model.nq)),
        ("sim.qd0", _bad_list(model.nv)),
        ("controller.law", _bad_choice(["smic", "impedance"])),
        ("controller.fast", _bad_choice(["none", "eta", "ydot"])),
        ("controller.slow_configuration", _bad_choice(["measured", "quasi_static", "rigid"])),
        ("controller.phi", _bad_vector(m, 0.0, True)),
        ("controller.k_s", _bad_vector(m, 0.0, False)),
        ("controller.beta", _bad_vector(m, 0.0, False)),
        ("controller.M_m", _bad_spd(m)),
        ("controller.B_m", _bad_spd(m)),
        ("controller.K_m", _bad_spd(m)),
        ("controller.F2", st.just([[0.0] * m] * m)),
        ("controller.k_m", _below(0.0, False)),
        ("controller.contact_force_compensation", st.one_of(st.integers(), st.text(max_size=4),
                                                            st.none())),
        ("environment.surface.stiffness", _below(0.0, False)),
        ("environment.surface.damping", _below(0.0, False)),
        ("environment.surface.normal", st.one_of(st.just([0.0] * len(model.ee_axes)),
                                                 st.just([1.0] * (len(model.ee_axes) + 1)))),
        ("environment.road.kind", _bad_choice(["none", "step", "sine"])),
        ("environment.road.frequency", _below(0.0, False)),
        ("task.F_d", _bad_list(m)),
    ]
    return fields


_IDENT = st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True)


@st.composite
def invalid_override(draw, base):
    if draw(st.integers(0, 9)) == 0:  # an unknown key in a random section
        section = draw(st.sampled_from(["plant", "sim", "controller", "environment.surface",
                                        "environment.road", "task"]))
        known = set(base.to_dict()[section.split(".")[0]]) | {"surface", "road", "model"}
        if "." in section:
            known |= set(base.to_dict()["environment"][section.split(".")[1]])
        key = draw(_IDENT.filter(lambda k: k not in known))
        return f"{section}.{key}", 1.0
    path, strat = draw(st.sampled_from(invalid_fields(base)))
    return path, draw(strat)


@pytest.mark.parametrize("name", list(BASES))
def test_invalid_values_always_raise_config_error(name):
    base = BASES[name]

    @settings(max_examples=N or 150, **SETTINGS)
    @given(invalid_override(base))
    def check(item):
        path, value = item
        with pytest.raises(ConfigError) as exc:
            base.replace({path: value})
        field = path.split(".")[-1]
        assert field in str(exc.value) or path.split(".")[0] in str(exc.value)

    check()


# ---------------------------------------------------------------------------- TOML round trip

@st.composite
def valid_config(draw):
    name = draw(st.sampled_from(list(BASES)))
    base = BASES[name]
    cfg = base.replace(draw(valid_overrides(base)))
    extra = {"name": draw(st.text(max_size=12))}
    m = smic.get_model(cfg.model).m
    row = draw(st.integers(0, m - 1))
    if draw(st.booleans()):
        extra[f"task.reference.{row}.moves"] = [[draw(st.floats(0.0, 5.0)),
                                                 draw(st.floats(-0.1, 0.1)),
                                                 draw(st.floats(0.05, 1.0))]]
    if draw(st.booleans()):
        extra[f"task.reference.{row}.start"] = draw(st.floats(-1.0, 1.0))
    if draw(st.booleans()):
        extra["sim.q0"] = draw(st.lists(st.floats(-1.0, 1.0), min_size=len(cfg.sim.q0),
                                        max_size=len(cfg.sim.q0)))
    if draw(st.booleans()):
        n = draw(st.lists(st.floats(-1.0, 1.0), min_size=len(cfg.environment.surface.normal),
                          max_size=len(cfg.environment.surface.normal)))
        if np.linalg.norm(n) > 1e-3:
            extra["environment.surface.normal"] = n
    return cfg.replace(extra)


@settings(max_examples=N or 60, **SETTINGS)
@given(valid_config())
def test_toml_config_toml_round_trip(cfg):
    text = smic.to_toml(cfg)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "c.toml"
        p.write_text(text, encoding="utf-8")
        back = smic.load_config(p)
    assert back == cfg
    assert smic.to_toml(back) == text


# ---------------------------------------------------------------------------- model API

@st.composite
def model_inputs(draw):
    model = smic.get_model(draw(st.sampled_from(smic.list_models())))
    q = np.array(draw(st.lists(st.floats(-3.0, 3.0), min_size=model.nq, max_size=model.nq)))
    q[:model.ny] *= 0.01  # base deflections of centimetres (the suspension's range)
    v = np.array(draw(st.lists(st.floats(-10.0, 10.0), min_size=model.nv, max_size=model.nv)))
    params = {e["name"]: float(e["default"]) * draw(st.floats(0.5, 2.0))
              for e in model.layouts["p"]["entries"] if draw(st.booleans())}
    return model, q, v, params


@settings(max_examples=N or 80, **SETTINGS)
@given(model_inputs())
def test_model_api_is_finite_for_finite_inputs(inputs):
    model, q, v, params = inputs
    M = model.mass_matrix(q, params)
    assert M.shape == (model.nq, model.nq) and np.all(np.isfinite(M))
    np.testing.assert_allclose(M, M.T, rtol=1e-12, atol=1e-12)
    if model.nq == model.nv:  # holonomic: M itself is the (positive definite) inertia
        assert np.linalg.eigvalsh(M).min() > 0
    qd = v if model.nq == model.nv else model.evaluate(
        "qdot", q, v, model.parameter_vector(params))[0][:, 0]
    outs = [model.nonlinear_effects(q, qd, params), model.gravity(q, params),
            model.end_effector(q, params), model.task(q, params),
            model.task_jacobian(q, params), *model.fast_matrices(q, params),
            np.array(model.energy(q, v, params))]
    for a in outs:
        assert np.all(np.isfinite(a))
    assert model.task_jacobian(q, params).shape == (model.m, model.nslow)
