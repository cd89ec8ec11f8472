"""Reliability (issue 7): bad input at every boundary, numerical failure, the dt stability
warning, determinism across calls, threads and processes, memory, and the C++ tests under
AddressSanitizer and UndefinedBehaviorSanitizer.

Batch runs are not covered here (smic.sweep is being built; its failures per run are its own
tests' business).
"""

from __future__ import annotations

import concurrent.futures as cf
import gc
import hashlib
import math
import os
import shutil
import subprocess
import sys
import sysconfig
import warnings
from pathlib import Path

import numpy as np
import pytest

import smic
from smic import ConfigError, SimulationError, StabilityWarning, _core, stability
from smic.config import check_inertia
from smic.result import SimResult

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wall():
    return smic.scenario("model1-wall")


def short(cfg, t_final=0.5, **kw):
    return cfg.replace({"sim.t_final": t_final, **kw})


# =========================================================================== bad input
# (dotted path, value, text the message must contain).  The message names the field and the
# value and says what is allowed; the list doubles as the record of the bad inputs tried.
BAD_VALUES = [
    # plant: non-positive masses, lengths, inertias; negative stiffness/damping; non-numbers
    ("plant.m_b", 0.0, "plant.m_b = 0.0: must be > 0.0 kg"),
    ("plant.L1", -0.5, "plant.L1 = -0.5: must be > 0.0 m"),
    ("plant.I2", 0.0, "plant.I2 = 0.0: must be > 0.0 kg*m^2"),
    ("plant.k", -2000.0, "plant.k = -2000.0: must be > 0.0 N/m"),
    ("plant.c", -1.0, "plant.c = -1.0: must be >= 0.0 N*s/m"),
    ("plant.k", math.inf, "plant.k = inf: must be finite"),
    ("plant.m1", "1.5", "plant.m1 = '1.5': expected a number [kg]"),
    ("plant.m1", True, "plant.m1 = True: expected a number [kg]"),
    ("plant.m1", [1.0], "plant.m1 = [1.0]: expected a number [kg]"),
    ("plant.mass", 1.0, "plant.mass: unknown key"),
    # controller: impedance matrices, sliding gains, boundary layer
    ("controller.M_m", [[1, 0, 0], [0, -1, 0], [0, 0, 1]], "must be positive definite"),
    ("controller.B_m", [1.0, 1.0, -1.0], "controller.B_m = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], "
                                         "[0.0, 0.0, -1.0]]: must be positive definite"),
    ("controller.K_m", [[1, 2, 0], [0, 1, 0], [0, 0, 1]], "must be symmetric"),
    ("controller.K_f", -0.1, "must be positive semidefinite"),
    ("controller.F2", 0.0, "controller.F2 = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]"
                           ": must be invertible"),
    ("controller.M_m", [1.0, 2.0], "controller.M_m: expected a number, a list of 3 (diagonal) or "
                                   "a 3x3 matrix, got shape (2,)"),
    ("controller.K_m", [[1, "a", 0], [0, 1, 0], [0, 0, 1]], "expected real numbers"),
    ("controller.K_m", [[1, 0], [0, 1, 0]], "expected numbers"),
    ("controller.phi", -0.05, "controller.phi = [-0.05, -0.05, -0.05]: every entry must be > 0.0"),
    ("controller.phi", [0.05, 0.0, 0.05], "every entry must be > 0.0"),
    ("controller.k_s", -1.0, "controller.k_s = [-1.0, -1.0, -1.0]: every entry must be >= 0.0"),
    ("controller.beta", math.nan, "controller.beta = nan: values must be finite"),
    ("controller.k_m", -1e-4, "controller.k_m = -0.0001: must be >= 0.0 m^2"),
    ("controller.law", "pid", "controller.law = 'pid': must be one of 'smic', 'impedance'"),
    ("controller.law", 1, "controller.law = 1: must be one of"),
    ("controller.slow_configuration", "measure",
     "must be one of 'measured', 'quasi_static', 'rigid'; did you mean 'measured'?"),
    ("controller.contact_force_compensation", "yes", "expected true or false"),
    ("controller.model.k", 0.0, "controller.model.k = 0.0: must be > 0.0 N/m"),
    ("controller.model.kk", 1.0, "controller.model.kk: unknown key; did you mean 'k'?"),
    # task
    ("task.F_d", [1.0, math.nan, 0.0], "task.F_d = [1.0, nan, 0.0]: values must be finite"),
    ("task.reference", 5, "task.reference = 5: expected a list of 3 rows"),
    ("task.reference.0.blends", 3, "task.reference.0.blends = 3: expected a list of [t0, dv, T]"),
    ("task.reference.0.blends", [0.0, 1.0, 1.0], "task.reference.0.blends.0 = 0.0: expected"),
    ("task.reference.0.blends", [[0.0, 1.0]], "task.reference.0.blends.0 = [0.0, 1.0]: expected "
                                              "[t0, dv, T]"),
    ("task.reference.0.blends", [[-1.0, 0.1, 1.0]], "task.reference.0.blends.0.t0 = -1.0: must "
                                                    "be >= 0.0"),
    ("task.reference.0.blends", [[0.0, 0.1, 0.0]], "task.reference.0.blends.0.T = 0.0: must be "
                                                   "> 0.0 s"),
    ("task.reference.0.moves", "up", "task.reference.0.moves = 'up': expected a list"),
    ("task.reference.0.stop_duration", 0.0, "task.reference.0.stop_duration = 0.0: must be > 0.0"),
    ("task.reference.0.velocity", None, "task.reference.0.velocity = None: expected a number"),
    ("task.secondary", "x_b", "task.secondary = 'x_b': expected a list of task row names"),
    ("task.secondary", ["x_q"], "task.secondary = 'x_q': must be one of 'x_e', 'y_e', 'x_b'"),
    ("task.secondary", ["x_e", "y_e", "x_b"], "at least one task row must stay primary"),
    # environment
    ("environment.surface.normal", [0.0, 0.0], "must be a nonzero vector"),
    ("environment.surface.normal", [1.0, 0.0, 0.0], "expected a number or a list of 2 numbers"),
    ("environment.surface.stiffness", -1000.0, "must be >= 0.0 N/m"),
    ("environment.surface.damping", -1.0, "environment.surface.damping = -1.0: must be >= 0.0"),
    ("environment.surface.origin", "relative", "must be one of 'absolute', 'initial'"),
    ("environment.surface.enabled", 1, "environment.surface.enabled = 1: expected true or false"),
    ("environment.surface.stifness", 1.0, "did you mean 'stiffness'?"),
    ("environment.road.kind", "bump", "environment.road.kind = 'bump': must be one of"),
    ("environment.road.frequency", -1.0, "must be >= 0.0 Hz"),
    # sim
    ("sim.dt", 0.0, "sim.dt = 0.0: must be > 0.0 s"),
    ("sim.dt", math.nan, "sim.dt = nan: must be a finite number"),
    ("sim.t_final", 0.0, "sim.t_final = 0.0: must be > 0.0 s"),
    ("sim.t_final", -1.0, "sim.t_final = -1.0: must be > 0.0 s"),
    ("sim.t_final", 1e-5, "sim.t_final = 1e-05: must be >= sim.dt = 0.0002 s"),
    ("sim.t_final", 1e5, "steps: at most"),
    ("sim.t_final", 2e4, "the recording would take"),
    ("sim.record_every", 0, "sim.record_every = 0: must be >= 1"),
    ("sim.record_every", 2.5, "sim.record_every = 2.5: expected an integer"),
    ("sim.record_every", 10**12, "sim.record_every = 1000000000000: must be <="),
    ("sim.control_period", 3e-4, "must be a whole multiple of sim.dt"),
    ("sim.control_period", 1e10, "sim.control_period = 10000000000.0: at most"),
    ("sim.state_bound", 0.0, "sim.state_bound = 0.0: must be > 0.0"),
    ("sim.state_bound", 1e200, "sim.state_bound = 1e+200: must be <= 1e+150"),
    ("sim.q0", [0.0, 0.0, 1.0], "sim.q0 = [0.0, 0.0, 1.0]: expected a number or a list of 4"),
    ("sim.q0", [0.0, 0.0, 1e7, 0.0], "every entry must be within sim.state_bound = 1e+06"),
    ("sim.qd0", [0.0, math.inf, 0.0, 0.0], "sim.qd0 = [0.0, inf, 0.0, 0.0]: values must be"),
    ("sim.integrator", "rk45", "sim.integrator = 'rk45': must be one of 'rk4', 'heun', "
                               "'semi_implicit_euler'"),
    ("sim.integrator", ["rk4"], "sim.integrator = ['rk4']: must be one of"),
    ("sim.plant", "stiff", "sim.plant = 'stiff': must be one of 'flexible', 'rigid'"),
    ("sim.start", 1, "sim.start = 1: must be one of"),
    ("sim.dtt", 1e-4, "sim.dtt: unknown key; did you mean 'dt'?"),
    # whole config
    ("name", 5, "config.name = 5: expected a string"),
    ("model", "model9", "unknown model 'model9'"),
    ("model", ["model1"], "config.model = ['model1']: expected a model name"),
    ("simm.dt", 1.0, "unknown section 'simm'; did you mean 'sim'?"),
    ("sim.dt.x", 1.0, "sim.dt.x: sim.dt = 0.0002 is a value, not a table"),
    ("task.reference.7.velocity", 1.0, "task.reference has 3 rows; index '7' is invalid"),
]


@pytest.mark.parametrize("path,value,needle", BAD_VALUES,
                         ids=[f"{p}={v!r}"[:60] for p, v, _ in BAD_VALUES])
def test_bad_value_raises_config_error_naming_it(wall, path, value, needle):
    with pytest.raises(ConfigError) as exc:
        wall.replace({path: value})
    msg = str(exc.value)
    assert needle in msg
    assert isinstance(exc.value, ValueError)
    # the message names the field (first path component at least)
    assert path.split(".")[0] in msg or "config." in msg


def test_bad_calls_of_the_config_api(wall):
    with pytest.raises(ConfigError, match="expected a mapping of dotted paths"):
        wall.replace([("plant.k", 1.0)])
    with pytest.raises(ConfigError, match="expected a dotted path"):
        wall.replace({"": 1.0})
    with pytest.raises(ConfigError, match=r"task.reference.x: index 'x' is invalid"):
        wall.get("task.reference.x")
    with pytest.raises(ConfigError, match="no such field"):
        wall.get("plant.kk")
    with pytest.raises(ConfigError, match="config.model: missing"):
        smic.Config.from_dict({"plant": {}})
    with pytest.raises(ConfigError, match="expected a table/dict, got list"):
        smic.Config.from_dict({"model": "model1", "sim": [1, 2]})
    with pytest.raises(ConfigError, match="available: model1-wall"):
        smic.scenario("wall")
    with pytest.raises(ConfigError, match="gains = 'fast': not a gain set of scenario 'model1-wall'; allowed: default, paper_strict"):
        smic.scenario("model1-wall", gains="fast")
    with pytest.raises(ConfigError, match="model = 3: expected a model name; registered models: "
                                          "model1"):
        smic.get_model(3)


def test_bad_calls_of_simulate(wall):
    with pytest.raises(ConfigError, match="on_error = 'ignore': must be 'raise' or 'return'"):
        smic.simulate(wall, on_error="ignore")
    with pytest.raises(ConfigError, match="config: expected a smic Config"):
        smic.simulate(wall.to_dict())
    with pytest.raises(ConfigError, match=r"u_fixed: expected shape \(3,\), got \(2,\)"):
        smic.simulate(short(wall, 0.01), u_fixed=[0.0, 0.0])
    with pytest.raises(ConfigError, match="plant.k = -1.0"):
        smic.simulate(wall, {"plant.k": -1.0})


def test_bad_toml_files(tmp_path):
    p = tmp_path / "c.toml"
    with pytest.raises(ConfigError, match="cannot read the config file"):
        smic.load_config(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="cannot read the config file"):
        smic.load_config(tmp_path)  # a directory
    p.write_bytes(b'scenario = "model1-wall"\nname = "\xff\xfe"\n')
    with pytest.raises(ConfigError, match="not valid TOML"):
        smic.load_config(p)
    p.write_text("scenario = 5\n")
    with pytest.raises(ConfigError, match="scenario = 5: expected a name"):
        smic.load_config(p)
    p.write_text('gains = "paper_strict"\nmodel = "model1"\n')
    with pytest.raises(ConfigError, match="'gains' needs a 'scenario'"):
        smic.load_config(p)
    p.write_text('scenario = "model1-wall"\nplant = 3\n')
    with pytest.raises(ConfigError, match="plant: expected a table/dict, got int"):
        smic.load_config(p)
    p.write_text('scenario = "model1-wall"\n[sim]\ndt = "fast"\n')
    with pytest.raises(ConfigError, match="sim.dt = 'fast': expected a number"):
        smic.load_config(p)


def test_toml_strings_with_control_characters_round_trip(wall, tmp_path):
    c = wall.replace({"name": 'line 1\nline "2"\t\\ \x01 é'})
    p = tmp_path / "c.toml"
    p.write_text(smic.to_toml(c), encoding="utf-8")
    assert smic.load_config(p) == c


@pytest.mark.parametrize("call,needle", [
    (lambda m: m.mass_matrix(np.zeros(3)), r"q: expected shape \(4,\), got \(3,\)"),
    (lambda m: m.mass_matrix(np.zeros((2, 2))), r"q: expected shape \(4,\), got \(2, 2\)"),
    (lambda m: m.mass_matrix(["a", "b", "c", "d"]), "q: expected real numbers, got dtype <U1"),
    (lambda m: m.mass_matrix(np.zeros(4, complex)), "q: expected real numbers, got dtype complex"),
    (lambda m: m.mass_matrix(np.zeros(4, bool)), "q: expected real numbers, got dtype bool"),
    (lambda m: m.mass_matrix([0, 0, None, 0]), "q: expected real numbers, got dtype object"),
    (lambda m: m.mass_matrix([0, 0, math.inf, 0]), "q: values must be finite"),
    (lambda m: m.nonlinear_effects(np.zeros(4), np.zeros(5)), r"qd: expected shape \(4,\)"),
    (lambda m: m.mass_matrix(np.zeros(4), [1.0] * 11), "plant: expected a mapping"),
    (lambda m: m.mass_matrix(np.zeros(4), {"m1": "2"}), "plant.m1 = '2': expected a number"),
    (lambda m: m.mass_matrix(np.zeros(4), {"m1": -2.0}), "plant.m1 = -2.0: must be > 0.0 kg"),
    (lambda m: m.energy(np.zeros(4), np.zeros(4), road=np.zeros(2)),
     r"road: expected shape \(3,\)"),
    (lambda m: m.static_equilibrium(np.zeros(4), contact_force=[1.0, 2.0]),
     r"contact_force: expected shape \(1,\)"),
    (lambda m: m.evaluate("M", np.zeros(4)), "M: expected 2 inputs"),
    (lambda m: m.evaluate("M", np.zeros((4, 4)), np.zeros(11)), r"input q must have 4 values"),
    (lambda m: m.evaluate("M", np.zeros(4), np.zeros(11, complex)), "M.p: expected real numbers"),
])
def test_model_api_bad_arrays(model1, call, needle):
    with pytest.raises(ConfigError) as exc:
        call(model1)
    assert exc.match(needle)


def test_model_api_accepts_columns_and_integers(model1):
    q = np.array([0.0, 0.1, 1.0, 0.5])
    p = model1.parameter_vector()
    a = model1.evaluate("M", q, p)[0]
    np.testing.assert_array_equal(model1.evaluate("M", q[:, None], p[:, None])[0], a)
    np.testing.assert_array_equal(model1.mass_matrix([0, 0, 1, 0]),
                                  model1.mass_matrix([0.0, 0.0, 1.0, 0.0]))


class _IndefiniteModel:
    """Stands in for a model whose parameters give an indefinite inertia matrix (no physical
    parameter set of the built-in models does: the check guards future models)."""

    functions = ("M",)
    parameter_units = {"m": "kg", "I": "kg*m^2", "k": "N/m"}

    def parameter_vector(self, params, field):
        return np.zeros(3)

    def evaluate(self, fn, q, p):
        return [np.array([[1.0, 2.0], [2.0, 1.0]])]


def test_inertia_that_makes_M_indefinite_is_rejected(model1, wall):
    with pytest.raises(ConfigError, match=r"plant: the inertia matrix M\(q0\) is not positive "
                                          r"definite \(smallest eigenvalue -1\) with m = 1, I = 2"):
        check_inertia(_IndefiniteModel(), np.zeros(2), {"m": 1.0, "I": 2.0, "k": 3.0})
    check_inertia(model1, wall.sim.q0, dict(wall.plant))  # the real model passes


def _with(options, **changes):
    """A copy of ``options`` with some fields changed."""
    out = options.copy()
    for name, value in changes.items():
        setattr(out, name, value)
    return out


def _with_record(options, name, value):
    """A copy with one record of the text serialisation replaced (values the typed setters
    refuse, e.g. an integrator code 7, can still reach the core this way)."""
    lines = [f"{name} 1 {value}" if ln.split()[0] == name else ln
             for ln in options.to_text().splitlines()]
    return _core.RunOptions.from_text("\n".join(lines))


def test_core_shape_errors_are_exceptions_not_aborts(wall):
    """RunOptions and simulate check every array and index; bad input raises naming the
    field, the value and what is allowed; the process lives on."""
    run = smic.prepare(short(wall, 0.01))
    cm = _core.get_model("model1")
    good = run.options
    cases = [
        (lambda: _with(good, p=good.p[:-1]), ValueError,
         "RunOptions.p has 10 values; model model1 needs np = 11"),
        (lambda: _with(good, pc=good.pc.reshape(1, -1)), ValueError,
         "RunOptions.pc: expected a 1-D array, got 2 dimension(s)"),
        (lambda: _with(good, x0=good.x0[:-1]), ValueError,
         "RunOptions.x0 has 7 values; model model1 needs nq + nv = 8"),
        (lambda: _with(good, blends=np.zeros((1, 3))), ValueError, "RunOptions.blends: expected shape"),
        (lambda: _with(good, blends=np.array([[0.5, 0, 1, 1, 0.0]])), ValueError,
         "RunOptions.blends[0].row = 0.5: must be an integer"),
        (lambda: _with(good, blends=np.array([[9, 0, 1, 1, 0.0]])), ValueError,
         "RunOptions.blends[0].row = 9: must be a task row in [0, 3)"),
        (lambda: _with(good, blends=np.array([[0, 0, 1, 0, 0.0]])), ValueError,
         "RunOptions.blends[0].T = 0: must be > 0"),
        (lambda: _with(good, blends=np.array([[0, 0, 1, 1, 3.0]])), ValueError,
         "RunOptions.blends[0].kind = 3: must be 0 (velocity blend) or 1"),
        (lambda: _with_record(good, "integrator", 7), ValueError,
         "RunOptions.integrator = 7: must be one of Integrator.RK4 (0)"),
        (lambda: _with_record(good, "plant", 3), ValueError,
         "RunOptions.plant = 3: must be one of PlantVariant.FLEXIBLE (0), RIGID (1)"),
        (lambda: _with_record(good, "control", -1), ValueError,
         "RunOptions.control = -1: must be one of ControlMode.CONTINUOUS (0)"),
        (lambda: _with_record(good, "road_kind", 5), ValueError,
         "RunOptions.road_kind = 5: must be one of RoadKind.NONE (0)"),
        (lambda: _core.RunOptions.from_text("dt 2 1e-4"), ValueError,
         "RunOptions:1: record 'dt' announces 2 values, has 1"),
        (lambda: _core.RunOptions.from_text("dtt 1 1e-4"), ValueError,
         "record 'dtt': not a RunOptions field"),
        (lambda: _with(good, nsteps=-1), ValueError, "RunOptions.nsteps = -1: must be >= 0"),
        (lambda: _with(good, record_every=0), ValueError,
         "RunOptions.record_every = 0: must be >= 1"),
        (lambda: _with(good, dt=0.0), ValueError, "RunOptions.dt = 0: must be finite and > 0"),
        (lambda: _with(good, dt=math.nan), ValueError,
         "RunOptions.dt = nan: must be finite and > 0"),
        (lambda: _with(good, hold_every=0), ValueError, "RunOptions.hold_every = 0: must be >= 1"),
        (lambda: _with(good, state_bound=math.nan), ValueError,
         "RunOptions.state_bound = nan: must be > 0"),
        (lambda: _with(good, integrator=2), TypeError, "incompatible function arguments"),
        (lambda: _with(good, p=np.array(["a"] * 11)), (TypeError, ValueError), ""),
        (lambda: _with(good, record_every=2**40), TypeError, "incompatible function arguments"),
        (lambda: _with(good, nsteps=2**62, record_every=1), (ValueError, MemoryError), ""),
        (lambda: _core.RunOptions(nstep=1), TypeError, "RunOptions: unknown field 'nstep'"),
    ]
    for make, err, needle in cases:
        with pytest.raises(err) as exc:
            _core.simulate(cm, make())
        assert needle in str(exc.value), (needle, str(exc.value))
    with pytest.raises(KeyError, match="registered models: model1"):
        _core.get_model("nope")
    with pytest.raises(ValueError, match="M: input 0 must have 4 values, got 3"):
        cm.eval("M", [np.zeros(3), np.zeros(11)])
    with pytest.raises(ValueError, match="M: expected 2 inputs, got 1"):
        cm.eval("M", [np.zeros(4)])
    with pytest.raises(KeyError, match="has no function 'MM'"):
        cm.eval("MM", [])
    out = _core.simulate(cm, good)  # still alive and right
    assert out["status"] == _core.Status.OK and out["data"].shape[0] == run.nsteps // run.record_every + 1


# =========================================================================== numerical failure

def _first_bad(row, bound):
    for i, v in enumerate(row):
        if not math.isfinite(v) or abs(v) > bound:
            return i
    return None


@pytest.mark.filterwarnings("ignore::smic.StabilityWarning")  # dt = 0.2 diverges on purpose
@pytest.mark.parametrize("record_every", [1, 3])
def test_divergence_keeps_the_trajectory_and_says_where(wall, record_every):
    dt, bound = 0.2, 1e6
    cfg = wall.replace({"sim.dt": dt, "sim.record_every": record_every, "sim.state_bound": bound})
    with pytest.raises(SimulationError) as exc:
        smic.simulate(cfg)
    assert isinstance(exc.value, RuntimeError)
    r = exc.value.result
    assert isinstance(r, SimResult) and not r.success
    assert r.status == "state bound exceeded"
    step, t_fail = r.fail["step"], r.fail["time"]
    assert step >= 1 and t_fail == step * dt
    # every sample before the failed step is kept: the initial one and each record_every-th
    assert len(r.time) == (step - 1) // record_every + 1
    np.testing.assert_array_equal(r.time, np.arange(len(r.time)) * record_every * dt)
    assert np.all(np.isfinite(r.data))
    nx = len(r.config.sim.q0) + len(r.config.sim.qd0) + 2 * 3
    assert np.all(np.abs(r.data[:, :nx]) <= bound)
    assert f"at step {step} (t = {t_fail:.6g} s) in {r.fail['channel']}" in r.message
    # the failed state itself, recomputed by a run that stops exactly there with a looser bound
    again = smic.simulate(cfg.replace({"sim.t_final": step * dt, "sim.record_every": 1,
                                       "sim.state_bound": 1e150}), on_error="return")
    assert again.time[-1] == t_fail
    failed_state = again.data[-1, :nx]
    idx = _first_bad(failed_state, bound)
    assert idx is not None and r.channels[idx] == r.fail["channel"]
    assert failed_state[idx] == r.fail["value"]
    np.testing.assert_array_equal(again.data[:-1:record_every], r.data)  # same run up to there
    # on_error="return" gives the same result without raising
    r2 = smic.simulate(cfg, on_error="return")
    assert not r2.success and r2.fail == r.fail and np.array_equal(r2.data, r.data)


def test_non_finite_state_status(wall):
    """A NaN reaching the state (here injected below the validated API) stops the run before
    the first step with status 'non-finite state' and the first NaN component; nothing
    non-finite is recorded."""
    cfg = short(wall, 0.01, **{"sim.record_every": 1})
    run = smic.prepare(cfg)
    model = smic.get_model("model1")
    x0 = run.x0.copy()
    x0[model.nq + 1] = math.nan  # qd.x
    out = _core.simulate(_core.get_model("model1"), run.replace(x0=x0).options)
    r = SimResult.from_core(model, cfg, run.meta, out)
    assert not r.success and r.status == "non-finite state"
    assert r.fail["step"] == 0 and r.fail["time"] == 0.0
    assert len(r.time) == 0  # the non-finite initial state is not recorded
    assert math.isnan(r.fail["value"])
    i = r.channels.index(r.fail["channel"])
    assert np.all(np.isfinite(out["fail_state"][:i]))  # it is the first non-finite one
    assert "non-finite state at step 0" in r.message


# =========================================================================== stability warning

@pytest.mark.parametrize("name", smic.list_scenarios())
@pytest.mark.parametrize("integrator", ["rk4", "heun", "semi_implicit_euler"])
def test_default_scenarios_do_not_warn(name, integrator):
    cfg = smic.scenario(name).replace({"sim.integrator": integrator})
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        assert stability.check_dt(cfg, smic.prepare(cfg)) == []


@pytest.mark.parametrize("name", smic.list_scenarios())
def test_dt_of_20_ms_warns_naming_mode_frequency_and_safe_dt(name):
    cfg = smic.scenario(name).replace({"sim.dt": 0.02})
    with pytest.warns(StabilityWarning) as rec:
        limits = stability.check_dt(cfg, smic.prepare(cfg))
    msg = str(rec[0].message)
    assert issubclass(StabilityWarning, UserWarning)
    assert msg.startswith("sim.dt = 0.02 s is ") and "rk4 stability limit" in msg
    assert limits[0].mode.name in msg and "rad/s" in msg
    assert f"the largest safe dt is {limits[0].safe:.3g} s" in msg
    assert all(0.02 > lim.safe for lim in limits)


def test_simulate_warns_before_the_run(wall):
    with pytest.warns(StabilityWarning, match="sim.dt = 0.02 s") as rec:
        r = smic.simulate(short(wall, 1.0), {"sim.dt": 0.02})
    assert r.success  # a warning, not an error: the run still happens
    assert rec[0].filename == __file__  # points at the caller


def test_warning_threshold_is_the_stated_fraction_of_the_limit(wall):
    cfg = short(wall, 1.0)
    lim = stability.stability_limits(cfg, smic.prepare(cfg))[0]
    assert lim.safe == stability.SAFETY_FRACTION * lim.limit
    below = cfg.replace({"sim.dt": 0.97 * lim.safe})
    above = cfg.replace({"sim.dt": 1.03 * lim.safe})
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        assert stability.check_dt(below, smic.prepare(below)) == []
    with pytest.warns(StabilityWarning):
        assert stability.check_dt(above, smic.prepare(above))[0].mode.name == lim.mode.name


def _osc(w, zeta=0.0):
    return stability._second_order("oscillator", np.array([[w * w]]), np.array([[2 * zeta * w]]))


@pytest.mark.parametrize("w", [1.0, 37.0, 1e4])
def test_stability_limits_match_the_closed_forms(w):
    T = 1e9  # long run: no growth allowance
    lim = stability.stability_limit
    assert lim(_osc(w), "rk4", T) == pytest.approx(2 * math.sqrt(2) / w, rel=1e-6)
    assert lim(_osc(w), "semi_implicit_euler", T) == pytest.approx(2 / w, rel=1e-6)
    real = stability.Mode("decay", np.array([[-w]]), 0)
    assert lim(real, "rk4", T) == pytest.approx(2.785293563405282 / w, rel=1e-6)
    assert lim(real, "heun", T) == pytest.approx(2 / w, rel=1e-6)
    assert lim(real, "semi_implicit_euler", T) == pytest.approx(2 / w, rel=1e-6)  # explicit Euler
    # Heun amplifies an undamped mode by (1 + (w h)^4 / 4)^(1/2) per step: the growth over the
    # run, (1 + GROWTH), limits h to (8 ln(1 + GROWTH) / (w^4 T))^(1/3)
    T = 8.0
    want = (8 * math.log1p(stability.GROWTH) / (w**4 * T)) ** (1 / 3)
    assert lim(_osc(w), "heun", T) == pytest.approx(want, rel=0.02)
    # a damped oscillator is limited by the boundary of Heun's region along its eigenvalue's
    # ray (here at 120 degrees), not by the growth rule
    ray = np.exp(2j * np.pi / 3)
    lo, hi = 0.1, 3.0  # |1 + z + z^2/2| = 1 on the ray, by bisection
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if abs(1 + mid * ray + (mid * ray) ** 2 / 2) <= 1 else (lo, mid)
    assert lim(_osc(w, 0.5), "heun", 1e9) == pytest.approx(lo / w, rel=1e-6)


def test_modes_are_the_models(wall, model1):
    run = smic.prepare(wall)
    ms = {m.name.split(" (")[0]: m for m in stability.modes(wall, run)}
    q0 = run.x0[:4]
    H11 = model1.fast_matrices(q0, wall.plant)[0][0, 0]
    assert ms["base spring"].frequency == pytest.approx(math.sqrt(wall.plant["k"] * H11), rel=1e-9)
    J = model1.evaluate("contact_jacobian", q0, run.p)[0]
    inv_mass = J[0] @ np.linalg.solve(model1.mass_matrix(q0, wall.plant), J[0])
    assert ms["contact"].frequency == pytest.approx(math.sqrt(1000.0 * inv_mass), rel=1e-9)
    # sliding loop: s'' + (k_s / phi) s' + beta s = 0 -> double root at omega_s = 20 rad/s
    assert ms["sliding loop of task row x_e"].frequency == pytest.approx(20.0, rel=1e-6)
    lin = ms["closed loop linearised at t = 0"]
    assert lin.A.shape == (14, 14) and np.all(np.isfinite(lin.A))
    assert np.max(np.linalg.eigvals(lin.A).real) < 1e-6  # the closed loop is stable at t = 0


# =========================================================================== determinism

def _digest(r) -> str:
    h = hashlib.sha256()
    for a in (r.time, r.data):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(r.status.encode())
    return h.hexdigest()


def _reference_configs():
    return [short(smic.scenario(n), 0.5) for n in smic.list_scenarios()]


def test_bitwise_identical_across_repeated_calls():
    for cfg in _reference_configs():
        a, b, c = (smic.simulate(cfg) for _ in range(3))
        assert np.array_equal(a.data, b.data) and np.array_equal(a.data, c.data)
        assert np.array_equal(a.time, c.time)


def test_bitwise_identical_across_threads_stress():
    """8 Python threads x 3 runs each, all scenarios interleaved (the GIL is released in the
    C++ loop, so the runs overlap), against the serial reference."""
    cfgs = _reference_configs()
    ref = {i: _digest(smic.simulate(c)) for i, c in enumerate(cfgs)}
    jobs = [i % len(cfgs) for i in range(8 * 3)]
    with cf.ThreadPoolExecutor(max_workers=8) as pool:
        got = list(pool.map(lambda i: (i, _digest(smic.simulate(cfgs[i]))), jobs))
    assert all(d == ref[i] for i, d in got)


def test_results_and_models_are_safe_to_share_between_threads(model1):
    r = smic.simulate(short(smic.scenario("model1-wall"), 0.5))
    qs = np.random.default_rng(7).uniform(-1, 1, (64, 4))
    want_M = [model1.mass_matrix(q) for q in qs]
    want_f = r["f.contact"].copy()

    def work(k):
        for i in range(len(qs)):
            if not np.array_equal(model1.mass_matrix(qs[i]), want_M[i]):
                return False
            if not np.array_equal(r["f.contact"], want_f) or r.to_pandas().shape != r.data.shape:
                return False
        return True

    with cf.ThreadPoolExecutor(max_workers=8) as pool:
        assert all(pool.map(work, range(8)))


_CHILD = """
import hashlib, sys, numpy as np, smic
cfg = smic.scenario(sys.argv[1]).replace({"sim.t_final": 0.5})
r = smic.simulate(cfg)
h = hashlib.sha256()
for a in (r.time, r.data):
    h.update(np.ascontiguousarray(a).tobytes())
h.update(r.status.encode())
print(h.hexdigest())
"""


@pytest.mark.parametrize("name", ["model1-roof", smic.list_scenarios()[-1]])
def test_bitwise_identical_across_processes(name):
    want = _digest(smic.simulate(short(smic.scenario(name), 0.5)))
    for env in ({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}, {"PYTHONHASHSEED": "123"}):
        p = subprocess.run([sys.executable, "-c", _CHILD, name], capture_output=True, text=True,
                           env={**os.environ, **env}, check=True)
        assert p.stdout.strip() == want


# =========================================================================== memory

def test_rss_flat_over_1000_runs():
    psutil = pytest.importorskip("psutil")
    proc = psutil.Process()
    # 0.1 s recorded at every step: 500 rows x all channels (~130 kB) per result, so 1000
    # leaked results (or their buffers) would add > 100 MB
    cfg = short(smic.scenario("model1-wall"), 0.1, **{"sim.record_every": 1})
    for _ in range(100):  # warm-up: caches, allocator pools
        smic.simulate(cfg)
    gc.collect()
    rss0 = proc.memory_info().rss
    last = None
    for _ in range(1000):
        last = smic.simulate(cfg)
    gc.collect()
    growth = proc.memory_info().rss - rss0
    assert last.success and last.data.nbytes > 100_000
    assert growth < 20e6, f"RSS grew by {growth / 1e6:.1f} MB over 1000 runs"


@pytest.mark.filterwarnings("ignore::smic.StabilityWarning")
def test_rss_flat_over_failing_runs_new_configs_and_model_calls(model1):
    psutil = pytest.importorskip("psutil")
    proc = psutil.Process()
    bad = short(smic.scenario("model1-wall"), 5.0, **{"sim.dt": 0.2})
    q = np.array([0.0, 0.1, 1.0, 0.5])

    def burst():
        for i in range(100):
            try:  # a new Config each time: validation, prepare and the dt check every call
                smic.simulate(bad, {"plant.k": 2000.0 + i})
            except SimulationError:
                pass
            model1.mass_matrix(q)
            model1.nonlinear_effects(q, q)
            try:
                model1.mass_matrix(q[:3])
            except ConfigError:
                pass

    burst()
    gc.collect()
    rss0 = proc.memory_info().rss
    for _ in range(3):
        burst()
    gc.collect()
    assert proc.memory_info().rss - rss0 < 20e6


# =========================================================================== C++ under sanitizers

def _tool(name):
    local = Path(sysconfig.get_path("scripts")) / name  # the test venv's cmake/ninja wheels
    return str(local) if local.exists() else shutil.which(name)


def _compilers():
    cxx = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++") or shutil.which(
        "clang++")
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    return cc, cxx


SANITIZER_ENV = {"ASAN_OPTIONS": "halt_on_error=1:detect_leaks=1:exitcode=90",
                 "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}


@pytest.fixture(scope="module")
def asan_build(tmp_path_factory):
    """A separate CMake build of the tree with SMIC_BUILD_TESTS=ON,
    SMIC_SANITIZE=address,undefined (-O1 -g; the generated code at -O0, see
    cmake/Sanitizers.cmake) and the lane forms at width 2, configured with this Python
    (casadi, pybind11, cmeel-eigen)."""
    cmake = _tool("cmake")
    cc, cxx = _compilers()
    if not cmake:
        pytest.skip("cmake not found (pip install cmake, or the [test] extra)")
    if not (cxx and cc):
        pytest.skip("no C/C++ compiler found (cc/c++, gcc/g++ or clang/clang++)")
    pybind11 = pytest.importorskip("pybind11")
    pytest.importorskip("casadi")
    build = tmp_path_factory.mktemp("asan-build")
    ninja = _tool("ninja")
    args = [cmake, "-S", str(ROOT), "-B", str(build),
            f"-DPython_EXECUTABLE={sys.executable}", f"-Dpybind11_DIR={pybind11.get_cmake_dir()}",
            "-DSKBUILD_PROJECT_NAME=smic", f"-DSKBUILD_PROJECT_VERSION={smic.__version__}",
            "-DCMAKE_BUILD_TYPE=Debug", "-DCMAKE_C_FLAGS_DEBUG=-O1 -g",
            "-DCMAKE_CXX_FLAGS_DEBUG=-O1 -g", "-DSMIC_BUILD_TESTS=ON",
            # the lane stepper too: the built-ins' lane forms at width 2 (one body, no clones)
            "-DSMIC_LANES=ON", "-DSMIC_LANE_WIDTHS=2",
            "-DSMIC_SANITIZE=address,undefined", f"-DCMAKE_C_COMPILER={cc}",
            f"-DCMAKE_CXX_COMPILER={cxx}"]
    if ninja:
        args += ["-G", "Ninja", f"-DCMAKE_MAKE_PROGRAM={ninja}"]
    p = subprocess.run(args, capture_output=True, text=True)
    if p.returncode != 0 and "sanitize" in (p.stdout + p.stderr).lower():
        pytest.skip(f"the compiler cannot build with sanitizers:\n{p.stderr[-2000:]}")
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]

    def build_target(target):
        b = subprocess.run([cmake, "--build", str(build), "--target", target, "-j2"],
                           capture_output=True, text=True)
        assert b.returncode == 0, b.stdout[-4000:] + b.stderr[-4000:]

    return build, build_target, cc


@pytest.mark.sanitizers
def test_cpp_tests_clean_under_asan_and_ubsan(asan_build):
    """Build only the C++ test executable and run it on the scenarios' core inputs: every
    check passes and ASan/UBSan/LSan report nothing (any report is fatal: halt_on_error)."""
    build, build_target, _ = asan_build
    build_target("smic_cpp_tests")
    exe = build / "cpp" / "tests" / "smic_cpp_tests"
    sys.path.insert(0, str(ROOT / "cpp" / "tests"))
    try:
        import make_case
    finally:
        sys.path.pop(0)
    cases = make_case.write_cases(build / "cases", t_final=1.0)
    p = subprocess.run([str(exe), *map(str, cases)], capture_output=True, text=True,
                       env={**os.environ, **SANITIZER_ENV})
    out = p.stdout + p.stderr
    assert p.returncode == 0, out[-6000:]
    assert "AddressSanitizer on" in p.stdout  # the malloc hook counted every allocation
    assert "ERROR: AddressSanitizer" not in out and "runtime error:" not in out
    assert "ERROR: LeakSanitizer" not in out
    assert ", 0 failed" in p.stdout
    for c in cases:
        assert f"ok   {c} step_allocates_nothing" in p.stdout
        assert f"ok   {c} simulate_allocates_nothing" in p.stdout
        assert f"ok   {c} lanes_allocate_nothing_and_equal_step" in p.stdout
    assert "no lane forms in this build" not in p.stdout  # the lanes were exercised


_ASAN_PY = """
import concurrent.futures as cf, warnings, numpy as np, smic
assert smic._core.__file__.startswith(%r), smic._core.__file__
for name in smic.list_scenarios():
    r = smic.simulate(smic.scenario(name).replace({"sim.t_final": 0.3}))
    assert r.success and np.all(np.isfinite(r.data)), name
run = smic.prepare(smic.scenario("model1-wall").replace({"sim.t_final": 0.01}))
for change in (dict(p=run.p[:-1]), dict(blends=np.zeros((1, 3))), dict(dt=0.0)):
    try:
        smic._core.simulate(smic._core.get_model("model1"), run.replace(**change).options)
        raise SystemExit("accepted bad input")
    except ValueError:
        pass
cfg = smic.scenario("model1-roof").replace({"sim.t_final": 0.2})
with cf.ThreadPoolExecutor(4) as pool:
    sums = set(pool.map(lambda i: smic.simulate(cfg).data.tobytes(), range(8)))
assert len(sums) == 1
warnings.simplefilter("ignore", smic.StabilityWarning)
bad = cfg.replace({"sim.dt": 0.2, "sim.t_final": 5.0})
assert smic.simulate(bad, on_error="return").status == "state bound exceeded"
print("python under sanitizers: clean")
"""


@pytest.mark.sanitizers
@pytest.mark.skipif(not os.environ.get("SMIC_SANITIZE_PYTHON"),
                    reason="set SMIC_SANITIZE_PYTHON=1 to also build _core with ASan/UBSan and "
                           "run Python on it (about 1 min more of build)")
def test_python_run_clean_under_asan_and_ubsan(asan_build, tmp_path):
    """smic itself, with the sanitized _core, runs every scenario, bad sizes, threads and a
    divergence clean.  The sanitizer runtimes are preloaded into the (unsanitized) Python."""
    build, build_target, cc = asan_build
    build_target("_core")
    pkg = tmp_path / "smic"
    shutil.copytree(ROOT / "python" / "smic", pkg)
    for so in (build / "cpp").glob("_core*.so"):
        shutil.copy(so, pkg)
    libs = [subprocess.run([cc, f"-print-file-name={lib}"], capture_output=True,
                           text=True).stdout.strip() for lib in ("libasan.so", "libubsan.so")]
    if not all(os.path.isabs(x) for x in libs):
        pytest.skip(f"cannot locate the sanitizer runtimes with {cc}: {libs}")
    env = {**os.environ, **SANITIZER_ENV, "LD_PRELOAD": " ".join(libs), "PYTHONPATH": str(tmp_path),
           # CPython's own allocations are not ours to leak-check
           "ASAN_OPTIONS": "halt_on_error=1:detect_leaks=0:exitcode=90"}
    p = subprocess.run([sys.executable, "-c", _ASAN_PY % str(pkg)], capture_output=True,
                       text=True, env=env)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out[-6000:]
    assert "python under sanitizers: clean" in p.stdout
    assert "ERROR: AddressSanitizer" not in out and "runtime error:" not in out
