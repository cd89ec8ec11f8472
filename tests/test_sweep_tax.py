"""No Python tax on sweeps (issue 14, item 3): a point is validated by what it changes and
prepared by the stages that read it, and still equals ``smic.simulate(base.replace(point))``
bit for bit.

* the dependency map of prepare (``smic.simulate.STAGES``) is what the stages read: every
  config access of a stage is recorded and must lie below one of its declared paths;
* ``PointPreparer`` gives the very RunOptions of ``prepare`` for swept plant parameters (the
  static equilibrium moves), gains, the surface (stiffness, placement), dt, reference rows,
  the controller's model, several sections at once; a wrong map (the equilibrium not re-solved
  for a plant parameter) is caught;
* ``PointBuilder`` equals ``Config.replace``: the same Config or the same ConfigError, for every
  field of ``INDEPENDENT_FIELDS`` on good and bad values, by its fast path alone;
* sweeps over those paths (and a ``gains = "auto"`` base) equal single runs bit for bit.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import warnings

import numpy as np
import pytest

import smic
from smic import ConfigError
from smic.config.points import PointBuilder
from smic.config.sections import INDEPENDENT_FIELDS

sim_mod = importlib.import_module("smic.simulate")
pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def base():
    return smic.scenario("model1-wall").replace({"sim.t_final": 0.05, "sim.record_every": 5})


# ---------------------------------------------------------------------------------------------
# the dependency map of prepare


class _Recorder:
    """A config (or a section of it) that records the dotted path of every field read."""

    def __init__(self, obj, prefix, seen):
        self._obj, self._prefix, self._seen = obj, prefix, seen

    def __getattr__(self, name):
        value = getattr(self._obj, name)
        if name.startswith("__"):  # dataclasses.fields(), ...: not a config field
            return value
        path = f"{self._prefix}{name}"
        if dataclasses.is_dataclass(value):
            return _Recorder(value, path + ".", self._seen)
        self._seen.add(path)
        return value


def _clear_memos():
    for memo in (sim_mod._PVECTORS, sim_mod._EQUILIBRIA, sim_mod._TASK0, sim_mod._CONTROLLERS):
        memo.clear()


def _covered(path, reads):
    return any(path == r or path.startswith(r + ".") for r in reads)


@pytest.mark.parametrize("name", ["model1-wall", "model2-wall"])
def test_each_stage_reads_only_the_paths_it_declares(name):
    cfg = smic.scenario(name).replace({"sim.t_final": 0.01})
    model = smic.get_model(cfg.model)
    outs = {}
    for st in sim_mod.STAGES:
        _clear_memos()  # a memo hit would hide what a miss reads
        seen: set = set()
        outs[st.name] = st.fn(model, _Recorder(cfg, "", seen), outs)
        assert seen, st.name
        stray = sorted(p for p in seen if not _covered(p, st.reads))
        assert not stray, f"stage {st.name} reads {stray}, not in its reads {st.reads}"


def test_the_recorder_sees_a_stage_that_reads_more_than_it_declares(base):
    """The check above can fail: the initial state's stage reads the plant (the equilibrium)."""
    model = smic.get_model(base.model)
    outs = {"params": sim_mod.STAGES[0].fn(model, base, {})}
    _clear_memos()
    seen: set = set()
    sim_mod._stage_initial(model, _Recorder(base, "", seen), outs)
    assert "plant" in seen and not _covered("plant", ("sim.q0", "sim.qd0", "sim.start"))


POINTS = [
    {"plant.k": 3000.0},                      # moves the static equilibrium
    {"plant.m2": 1.3, "controller.k_s": 1.5},
    {"controller.k_s": [1.0, 2.0, 3.0]},
    {"controller.K_m": 50.0, "controller.beta": 300.0},
    {"controller.model.m2": 1.2},             # the controller's own model (no nominal path)
    {"environment.surface.stiffness": 5e4},
    {"environment.surface.offset": 0.8},      # the placement against the initial pose
    {"sim.dt": 1e-4},
    {"sim.integrator": "heun", "sim.qd0": [0.0, 0.0, 0.01, 0.0]},
    {"task.reference.1.velocity": 0.02, "task.F_d": [5.0, 0.0, 0.0]},
    {"task.force": 3.0},                      # F_d and the reference's stop together
    {"task.secondary": ["x_b"]},
]


def _same_inputs(a, b):
    assert a.options.to_text() == b.options.to_text()  # every field, every bit (%.17g, signs)
    assert a.meta == b.meta


@pytest.mark.parametrize("point", POINTS, ids=lambda p: ",".join(p))
def test_point_inputs_equal_prepare(base, point):
    try:
        cfg = base.replace(point)
    except ConfigError as exc:  # the point must be valid for this test
        pytest.fail(str(exc))
    pp = sim_mod.PointPreparer(base, list(point))
    _same_inputs(pp(cfg), smic.prepare(cfg))


def test_a_map_without_the_plant_in_the_initial_state_gives_wrong_inputs(base, monkeypatch):
    """Skipping the equilibrium re-solve for a swept plant parameter changes x0 (and what
    depends on the initial pose): the test above would fail with such a map."""
    cfg = base.replace({"plant.k": 3000.0})
    wrong = tuple(st._replace(reads=tuple(r for r in st.reads if r != "plant"), uses=())
                  if st.name == "initial" else st for st in sim_mod.STAGES)
    monkeypatch.setattr(sim_mod, "STAGES", wrong)
    got = sim_mod.PointPreparer(base, ["plant.k"])(cfg)
    monkeypatch.undo()
    right = smic.prepare(cfg)
    assert not np.array_equal(got.x0, right.x0)
    assert got.options.to_text() != right.options.to_text()


def test_only_the_stages_that_read_a_path_are_redone():
    redo = sim_mod.stages_to_redo
    assert redo(["controller.k_s"]) == {"controller"}
    assert redo(["controller.fast"]) == {"controller", "nominal"}
    assert redo(["sim.dt"]) == {"run"}
    assert {"params", "initial", "reference", "surface"} <= redo(["plant.k"])
    # the reference places task.force's contact set point on the surface
    assert redo(["environment.surface.offset"]) == {"surface", "reference"}
    assert redo(["task.force"]) == {"reference", "run"}
    assert redo(["sim"]) >= {"initial", "reference", "surface", "limits", "run", "nominal"}


# ---------------------------------------------------------------------------------------------
# PointBuilder == Config.replace

BAD = [-1.0, 0.0, -0.0, float("nan"), math.inf, 1e300, "x", True, None, [1.0], [1.0, 2.0, 3.0],
       [[1.0, 2.0], [2.0, 1.0]], [[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
       [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]], {"a": 1.0}, 3, 1.0, 0.5, "rk4",
       "heun", "stop", "given", "rigid", "sine", "initial", False, [2.0, -1.0, 1.0], 1e-9]


def _outcome(fn):
    try:
        return fn()
    except ConfigError as exc:
        return ("error", str(exc))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # 1e300 overflows a det: both paths
@pytest.mark.parametrize("path", INDEPENDENT_FIELDS + ("plant.k", "plant.m1", "plant.c",
                                                      "controller.model.m2",
                                                      "controller.model.k"))
def test_the_fast_path_of_each_independent_field_equals_replace(base, path):
    b = PointBuilder(base)
    for v in BAD + ([] if path.startswith("controller.model") else [base.get(path)]):
        fast = _outcome(lambda: b._fast({path: v}))   # the fast path alone: no fallback
        ref = _outcome(lambda: base.replace({path: v}))
        if isinstance(ref, tuple):
            assert isinstance(fast, tuple), f"{path} = {v!r}: replace fails ({ref[1]}), the " \
                                            "fast path does not"
            assert fast == ref, f"{path} = {v!r}"
        else:
            assert fast == ref, f"{path} = {v!r}"


def test_builder_equals_replace_for_coupled_and_several_paths(base):
    b = PointBuilder(base)
    for point in POINTS + [{"sim.dt": 0.1}, {"plant.k": -1.0}, {"sim.t_final": 1e-5},
                           {"controller.fast": "ydot", "controller.K_p": 2.0},
                           {"controller.k_s": -1.0, "plant.k": -1.0},
                           {"environment.surface.normal": [1.0, 1.0]},
                           {"environment.road.kind": "sine", "environment.surface.damping": 3.0},
                           {"plant.m1": -5.0}, {"controller.model.m2": -1.0}]:
        assert _outcome(lambda: b.build(point)) == _outcome(lambda: base.replace(point)), point
        assert _outcome(lambda: b.build(point)) == _outcome(lambda: b.build(point))  # memo


def test_validated_once_per_value(base, monkeypatch):
    from smic.config import points

    calls = []
    real = points.check
    monkeypatch.setattr(points, "check", lambda *a: calls.append(a[1]) or real(*a))
    b = PointBuilder(base)
    for _ in range(3):
        for k in (1.0, 2.0):
            b.build({"controller.k_s": k})
    assert calls == [1.0, 2.0]


# ---------------------------------------------------------------------------------------------
# sweeps equal single runs


def _check_sweep(cfg, points, run_cfg=None):
    df, traj = smic.sweep(cfg, points=points, threads=1, trajectories=1, progress=False)
    run_cfg = run_cfg or cfg
    for i, point in enumerate(points):
        try:
            one = run_cfg.replace(point)
        except ConfigError as exc:
            assert df["status"][i] == "config error" and df["message"][i] == str(exc)
            assert traj[i] is None
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = smic.simulate(one, on_error="return")
        assert df["status"][i] == ("ok" if r.success else df["status"][i]) and traj[i] is not None
        np.testing.assert_array_equal(traj[i].time, r.time)
        np.testing.assert_array_equal(traj[i].data, r.data)  # bit for bit
        assert dict(traj[i].meta) == dict(r.meta)
        assert traj[i].config == one
    return df


@pytest.mark.parametrize("column,values", [
    ("plant.k", [1500.0, 3000.0, -1.0, 6000.0]),           # equilibrium moves; a bad value
    ("controller.k_s", [0.5, 1.5, [1.0, 2.0, 3.0], -2.0]),
    ("environment.surface.stiffness", [1e4, 5e4]),
    ("environment.surface.offset", [0.8, 0.3]),             # 0.3: starts inside the wall
    ("sim.dt", [1e-4, 2e-4, 0.1]),                          # 0.1 > t_final: config error
    ("task.reference.1.velocity", [0.0, 0.02]),
])
def test_sweep_rows_equal_single_runs(base, column, values):
    df = _check_sweep(base, [{column: v} for v in values])
    assert df["success"].any()


def test_sweep_bad_value_row_names_the_field(base):
    df = smic.sweep(base, points=[{"plant.k": 3000.0}, {"plant.k": -1.0}], threads=1,
                    progress=False)
    assert list(df["status"]) == ["ok", "config error"]
    with pytest.raises(ConfigError) as exc:
        base.replace({"plant.k": -1.0})
    assert df["message"][1] == str(exc.value) and "plant.k = -1.0" in df["message"][1]


def test_sweep_of_an_auto_gains_config_equals_single_runs_of_the_design():
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 0.05, "controller.gains": "auto"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        designed, _ = smic.design(cfg)
        _check_sweep(cfg, [{"plant.k": 2500.0, "controller.beta": 200.0},
                           {"plant.k": 2000.0, "controller.beta": -1.0}], designed)


def test_cross_section_checks_run_for_the_paths_they_read(base, monkeypatch):
    """No built-in model has valid parameters with an indefinite M(q0): a stand-in check
    that fails for m1 > 10 or a moved q0 (in both the fast and the full path)."""
    from smic.config import points, sections

    calls = []

    def fake(model, cfg):
        calls.append(1)
        if cfg.plant["m1"] > 10.0 or cfg.sim.q0 != base.sim.q0:
            raise ConfigError("plant: the inertia matrix M(q0) is not positive definite")

    monkeypatch.setattr(points, "cross_checks", fake)
    monkeypatch.setattr(sections, "cross_checks", fake)
    b = PointBuilder(base)
    for point in ({"plant.m1": 20.0}, {"sim.q0": [0.0, 0.0, 1.0, 0.5]},
                  {"controller.model.m1": 2.0, "plant.m1": 11.0}):
        with pytest.raises(ConfigError, match="not positive definite"):
            b._fast(point)
    b.build({"controller.k_s": 3.0})  # the first one records the base's checker calls
    del calls[:]
    b.build({"controller.k_s": 2.5})
    b.build({"sim.dt": 1e-4})
    assert not calls  # paths the cross checks do not read do not run them
    b.build({"plant.m1": 2.0})
    assert calls
