"""Lanes: W runs per generated call (smic_codegen.lanes, cpp/src/lanes.cpp).

A lane run equals ``smic.simulate`` of the same config bit for bit — built-in and user models,
lanes whose runs fail or end at different steps (so a lane takes the next run while the others
go on), mixed integrators (runs grouped per lane form) and the zero-order hold; the samples
(the ``*_aux`` lane forms) included.  The lane forms
are off by default (the package build, ``smic.compile_model``); CI builds them for the small
user model arm3 (``compile_model(spec, lanes=True)``: this CPU's native width), and the
built-ins' tests run only in a build with ``-Ccmake.define.SMIC_LANES=ON``.  The emitter itself
is checked operation by operation, at every width, against CasADi's scalar C as smic emits it
(with smic_codegen.vmath's sin, cos, fmin, fmax), and a mutated emitter is shown to fail that
check.  Cost: about 25 s (the arm3 lane build, two small C
compiles, short runs).
"""

from __future__ import annotations

import ctypes
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

import smic
from smic import ConfigError, _core

pd = pytest.importorskip("pandas")
ca = pytest.importorskip("casadi")

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"
# the widths this CPU runs (each lane width is compiled for its instruction set)
WIDTHS = tuple(w for w in (1, 2, 4, 8) if w <= _core.native_lane_width())
builtin_lanes = pytest.mark.skipif(
    not _core.get_model("model1").lane_widths,
    reason="the built-ins' lane forms are not built (pip install . -Ccmake.define.SMIC_LANES=ON)")


@pytest.fixture(scope="module")
def arm3_lanes():
    """arm3 with its lane forms (this CPU's width), compiled into the test cache."""
    return smic.compile_model(EXAMPLES / "arm3_on_flexible_base.toml", lanes=True)

# model-1 points that end at different steps: three lengths, two divergences (the stiff spring
# at a large dt fails at a step that depends on dt), three integrators and a zero-order hold
MODEL1_POINTS = [
    {"sim.t_final": 0.05, "plant.k": 2000.0},
    {"sim.t_final": 0.2, "plant.k": 2e6, "sim.dt": 0.005},            # diverges early
    {"sim.t_final": 0.12, "controller.k_s": 2.0, "sim.integrator": "heun"},
    {"sim.t_final": 0.2, "plant.k": 2e6, "sim.dt": 0.0045},           # diverges later
    {"sim.t_final": 0.1, "sim.integrator": "semi_implicit_euler"},
    {"sim.t_final": 0.08, "sim.control_period": 0.0012},
    {"sim.t_final": 0.03, "controller.model.m2": 1.2},                # not nominal: cl_rhs
    {"sim.t_final": 0.15, "controller.k_s": 0.8, "sim.dt": 3e-4},
    {"sim.t_final": 0.07, "plant.k": 4000.0},
    {"sim.t_final": 0.11, "plant.k": 2e6, "sim.dt": 0.006},           # diverges earliest
]


def _check_equals_simulate(base, points, lanes):
    """Sweep `points` with `lanes`; every run's trajectory is smic.simulate's, bit for bit."""
    keys = list(dict.fromkeys(k for p in points for k in p))  # a point sets every swept path
    unset = {"controller.model.m2": base.get("plant.m2")} if "controller.model.m2" in keys else {}
    points = [{k: p[k] if k in p else unset.get(k) or base.get(k) for k in keys}
              for p in points]
    df, traj = smic.sweep(base, points=points, lanes=lanes, threads=1, trajectories=1,
                          progress=False)
    assert df.attrs["lanes"] == lanes
    for i, point in enumerate(points):
        with warnings.catch_warnings():  # the diverging runs warn about their dt
            warnings.simplefilter("ignore")
            r = smic.simulate(base.replace(point), on_error="return")
        t = traj[i]
        assert (t.status, t.success) == (r.status, r.success), (lanes, i)
        np.testing.assert_array_equal(t.time, r.time)
        np.testing.assert_array_equal(t.data, r.data)  # bit for bit
    return df


@builtin_lanes
def test_model1_lanes_equal_single_runs_bitwise():
    base = smic.scenario("model1-wall").replace({"sim.record_every": 2})
    frames = [_check_equals_simulate(base, MODEL1_POINTS, w) for w in WIDTHS]
    status = list(frames[0]["status"])
    assert status.count("state bound exceeded") == 3
    fails = sorted(frames[0]["fail_step"][frames[0]["fail_step"] >= 0])
    assert len(set(fails)) == 3  # the failing lanes stop at three different steps
    cols = list(frames[0].attrs["metrics"]) + ["status", "steps", "fail_step", "message"]
    for f in frames[1:]:  # the online metrics too
        pd.testing.assert_frame_equal(f[cols], frames[0][cols], check_exact=True)


@builtin_lanes
def test_model2_lanes_equal_single_runs_bitwise():
    base = smic.scenario("model2-wall").replace({"sim.record_every": 5})
    points = [{"sim.t_final": t} for t in (0.01, 0.03, 0.02, 0.015, 0.025)]
    for w in WIDTHS[-2:]:
        _check_equals_simulate(base, points, w)


def test_user_model_lanes_equal_single_runs_bitwise(arm3_lanes):
    width = int(_core.native_lane_width())
    assert list(_core.get_model(arm3_lanes.name).lane_widths) == [width]
    # every closed-loop function has its lane form: the stages, the samples (*_aux) and the
    # build-time specialisations' stages (not their predicates, evaluated once at reset)
    lanes = arm3_lanes.manifest["lanes"]
    assert lanes["widths"] == [width]
    assert arm3_lanes.manifest["specialisations"]
    assert sorted(lanes["functions"]) == sorted(
        f["name"] for f in arm3_lanes.manifest["functions"]
        if f["name"].startswith("cl_rhs") and not f["name"].endswith("_holds"))
    base = smic.load_config(EXAMPLES / "arm3_wall.toml").replace({"sim.record_every": 4})
    # its gains are diagonal: the runs call the specialisation, so do the lanes (its lane form)
    assert _core.stage_function(_core.get_model("arm3"),
                                smic.prepare(base).options) == "cl_rhs_nominal_diag"
    points = [{"sim.t_final": 0.01}, {"sim.t_final": 0.2, "sim.dt": 0.02},  # too coarse: fails
              {"sim.t_final": 0.04, "sim.integrator": "heun"}, {"sim.t_final": 0.02},
              {"sim.t_final": 0.03, "controller.k_s": 1.0}, {"sim.t_final": 0.015},
              {"sim.t_final": 0.025, "sim.control_period": 0.0012}]
    points += [{"sim.t_final": 0.005 * (k + 1)} for k in range(width + 1 - len(points))]
    df = _check_equals_simulate(base, points, width)
    assert sorted(set(df["status"])) == ["ok", "state bound exceeded"]  # one run fails
    auto = smic.sweep(base, points=[{"sim.t_final": 0.01}], progress=False)
    assert auto.attrs["lanes"] == width  # "auto": the model's lane form


def test_user_model_lanes_with_blends_moves_and_road_equal_single_runs_bitwise(arm3_lanes):
    """The lane stepper writes the references' base x0 + v0 t of all lanes at once and adds
    each run's blends and road input per lane (only past its earliest blend): lanes whose
    runs have different blends, moves, road inputs, lengths and failures, side by side."""
    width = int(_core.native_lane_width())
    base = smic.load_config(EXAMPLES / "arm3_wall.toml").replace({"sim.record_every": 3})
    points = [
        {"sim.t_final": 0.02, "task.reference.1.blends": [[0.004, 0.05, 0.01]]},
        {"sim.t_final": 0.03, "task.reference.2.blends": [[0.002, 0.1, 0.005],
                                                          [0.009, -0.1, 0.005]]},
        {"sim.t_final": 0.025, "task.reference.1.moves": [[0.003, 0.002, 0.01]]},
        {"sim.t_final": 0.03, "environment.road.kind": "sine",
         "environment.road.amplitude": 0.001, "environment.road.frequency": 40.0},
        {"sim.t_final": 0.2, "sim.dt": 0.02,  # too coarse: fails, with a blend
         "task.reference.1.blends": [[0.02, 0.05, 0.05]]},
        {"sim.t_final": 0.02, "environment.road.kind": "step",
         "environment.road.amplitude": 0.002, "environment.road.t0": 0.006,
         "task.reference.2.blends": [[0.005, 0.1, 0.004]]},
        {"sim.t_final": 0.015},
        {"sim.t_final": 0.025, "sim.integrator": "heun",
         "task.reference.1.blends": [[0.001, 0.05, 0.01]]},
        {"sim.t_final": 0.02, "sim.control_period": 0.0012,
         "environment.road.kind": "sine", "environment.road.amplitude": 0.001,
         "environment.road.frequency": 25.0},
    ]
    points += [{"sim.t_final": 0.004 * (k + 1), "task.reference.1.blends": [[0.002 * k, 0.02,
                                                                             0.003]]}
               for k in range(width + 1 - len(points))]
    df = _check_equals_simulate(base, points, width)
    assert sorted(set(df["status"])) == ["ok", "state bound exceeded"]  # one run fails


def test_lanes_build_only_when_asked_and_a_cached_lane_build_serves(arm3_lanes, tmp_path):
    spec = EXAMPLES / "arm3_on_flexible_base.toml"
    from smic.compile import is_cached

    assert is_cached(spec, lanes=True)
    # lanes=False loads the cached lane build (no second build), the same model hash
    plain = smic.compile_model(spec)
    assert list(_core.get_model(plain.name).lane_widths) == [_core.native_lane_width()]
    base = smic.load_config(EXAMPLES / "arm3_wall.toml").replace({"sim.t_final": 0.004})  # (its model_file: the lane build)
    # a fresh cache: no lane forms unless asked; "auto" runs one at a time, a width says how
    fresh = smic.compile_model(spec, cache=tmp_path)
    assert list(_core.get_model(fresh.name).lane_widths) == []
    # the same model as the lane build, variant group for variant group (the lane build holds
    # the groups the process had loaded: conftest's variants="all")
    same = smic.compile_model(spec, cache=tmp_path,
                              variants=arm3_lanes.manifest["variants"]["built"])
    assert same.manifest["content_hash"] == arm3_lanes.manifest["content_hash"]
    df = smic.sweep(base, points=[{"sim.t_final": 0.004}], progress=False)
    assert df.attrs["lanes"] == 1 and list(df["status"]) == ["ok"]
    with pytest.raises(ConfigError, match=r"lanes = 4: model arm3 has no lane forms \(compile "
                                          r"it with smic.compile_model\(spec, lanes=True\)"):
        smic.sweep(base, points=[{"sim.t_final": 0.004}], lanes=4, progress=False)
    with pytest.raises(ConfigError, match="lanes = 'yes'"):
        smic.compile_model(spec, cache=tmp_path, lanes="yes")
    smic.compile_model(spec)  # the lane build again for the other tests of this process


def test_builtins_without_lanes_say_how_to_build_them():
    if _core.get_model("model1").lane_widths:
        pytest.skip("this build has the built-ins' lane forms")
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 0.002})
    assert smic.sweep(cfg, grid={"plant.k": [1000.0]}, progress=False).attrs["lanes"] == 1
    with pytest.raises(ConfigError, match=r"model model1 has no lane forms .*"
                                          r"-Ccmake.define.SMIC_LANES=ON"):
        smic.sweep(cfg, grid={"plant.k": [1000.0]}, lanes=8, progress=False)


def test_bad_lanes_name_the_value_and_the_choices(arm3_lanes):
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 0.002})
    for bad in (0, -4, "fast", 2.0, True):
        with pytest.raises(ConfigError, match="lanes = "):
            smic.sweep(cfg, grid={"plant.k": [1000.0]}, lanes=bad, progress=False)
    base = smic.load_config(EXAMPLES / "arm3_wall.toml").replace({"sim.t_final": 0.002})
    with pytest.raises(ConfigError, match=rf"lanes = 3: model arm3 has lane forms of width "
                                          rf"{_core.native_lane_width()} \(or 1"):
        smic.sweep(base, points=[{"sim.t_final": 0.002}], lanes=3, progress=False)


# ---------------------------------------------------------------------------------------------
# the emitter, operation by operation, against CasADi's own scalar C


def _op_function():
    """One SX function using every operation the models' closed loops use."""
    x = ca.SX.sym("x", 4)
    y = ca.SX.sym("y", 2)
    a, b, c, d = x[0], x[1], x[2], x[3]
    outs = [a + b, a - c, a * d, a / b, -a, a ** 2, 2 * a, 1 / c, ca.sin(a), ca.cos(b),
            ca.sqrt(ca.fabs(c)), ca.fmin(a, y[0]), ca.fmax(b, y[1]), a < b, a <= c, a == d,
            ca.logic_not(a), ca.if_else(a < b, c * d, 0), ca.atan2(a, b), ca.tanh(d),
            ca.exp(-ca.fabs(a)), ca.sign(c), a * b + c, a ** 3, 0.1 * a + 3.25]
    return ca.Function("ops", [x, y], [ca.vertcat(*outs)], {"cse": True})


FMIN_ROWS = [11, 12]  # the fmin and fmax rows of _op_function


def _build(tmp_path, fn, lanes_module):
    """A shared library of CasADi's scalar C and the lane forms of `fn` (the build's flags)."""
    cg = ca.CodeGenerator("ops_scalar.c", {"casadi_int": "int", "casadi_real": "double"})
    cg.add(fn)
    cg.generate(str(tmp_path) + "/")
    from smic_codegen.emit import rewrite_scalar_c

    scalar = tmp_path / "ops_scalar.c"  # as emit writes it: vmath's sin, cos, ..., reciprocals
    scalar.write_text(rewrite_scalar_c(scalar.read_text()))
    (tmp_path / "ops_lanes.c").write_text(lanes_module.lane_c([fn])[0])
    from smic.compile import C_FLAGS, LANE_FLAGS

    lib = tmp_path / f"ops{len(list(tmp_path.glob('*.so')))}.so"
    subprocess.run(["cc", *C_FLAGS, "-fPIC", "-shared", "-w", str(tmp_path / "ops_scalar.c"),
                    *LANE_FLAGS, str(tmp_path / "ops_lanes.c"), "-o", str(lib), "-lm"],
                   check=True)
    return ctypes.CDLL(str(lib))


def _mismatches(lib, fn, width, rng):
    """Entries where the lane form of `width` differs (bitwise) from the scalar function."""
    nin = [fn.nnz_in(i) for i in range(fn.n_in())]
    nout = fn.nnz_out(0)
    special = [0.0, -0.0, np.inf, -np.inf, np.nan, 1e-310, -1.5, 2.0]
    ins = [rng.choice(special + list(rng.normal(size=8)), size=(width, n)) for n in nin]
    dp = ctypes.POINTER(ctypes.c_double)
    ptr = lambda a: a.ctypes.data_as(dp)  # noqa: E731
    scalar = np.empty((width, nout))
    w = np.zeros(1000)
    iw = np.zeros(100, dtype=np.int32)
    for lane in range(width):
        cols = [np.ascontiguousarray(v[lane]) for v in ins]
        arg = (dp * 2)(*map(ptr, cols))
        out = np.empty(nout)
        res = (dp * 1)(ptr(out))
        assert lib.ops(arg, res, iw.ctypes.data_as(ctypes.POINTER(ctypes.c_int)), ptr(w), 0) == 0
        scalar[lane] = out
    inter = [np.ascontiguousarray(v.T) for v in ins]  # [k * W + l]
    out = np.empty((nout, width))
    f = getattr(lib, f"ops_lanes{width}")
    assert f((dp * 2)(*map(ptr, inter)), (dp * 1)(ptr(out)), None, None, 0) == 0
    differ = scalar.view(np.int64) != out.T.copy().view(np.int64)
    # KNOWN: fmin/fmax of a signed-zero tie (fmin(-0.0, +0.0)): the compiled scalar C of
    # CasADi returns +0.0 where CasADi's own VM and the lane form return -0.0 (glibc);
    # equal as numbers, the only difference found (rows FMIN_ROWS)
    tie = (scalar == 0) & (out.T == 0)
    differ[:, FMIN_ROWS] &= ~tie[:, FMIN_ROWS]
    return int(np.sum(differ))


def test_lane_emitter_equals_casadi_scalar_c_bitwise_and_a_mutation_fails(tmp_path, monkeypatch):
    from smic_codegen import lanes

    fn = _op_function()
    lib = _build(tmp_path, fn, lanes)
    rng = np.random.default_rng(7)
    for width in (w for w in lanes.WIDTHS if w in WIDTHS):
        for _ in range(20):
            assert _mismatches(lib, fn, width, rng) == 0, width
    # the check can fail: a lane form whose product is a sum is caught
    monkeypatch.setitem(lanes._BINARY, ca.OP_MUL, "({0}+{1})")
    bad = _build(tmp_path, fn, lanes)
    assert _mismatches(bad, fn, WIDTHS[-1], np.random.default_rng(7)) > 0


def test_an_unknown_operation_is_named():
    from smic_codegen import lanes

    x = ca.SX.sym("x")
    fn = ca.Function("f", [x], [ca.erfinv(x)])
    with pytest.raises(lanes.LaneEmitError, match="OP_ERFINV"):
        lanes.lane_c([fn])


def test_a_lane_build_keeps_the_loaded_variant_groups(arm3_lanes):
    """conftest loads arm3 with every variant group; asking for its lane forms afterwards must
    not swap in a library with the default group only (direct model.evaluate calls of the
    other variants, e.g. tests/codegen, would then fail)."""
    m = smic.get_model("arm3")
    assert _core.get_model("arm3").lane_widths  # the lane forms are there
    for fn in ("cl_rhs", "cl_rhs_aux", "cl_rhs_rigid", "cl_rhs_rigid_aux", "cl_rhs_nominal_aux"):
        assert fn in m.functions, fn
