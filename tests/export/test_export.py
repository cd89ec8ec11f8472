"""smic.export_controller: the exported C controller reproduces smic's zero-order-hold runs.

* the C harness (exported controller + the generated plant, zero-order hold) gives the
  trajectory of ``smic.simulate`` bit for bit over the whole wall scenario of model 1, model 2
  and the user model ``docs/examples/arm3_wall.toml``;
* the library, built with ``make`` and with CMake from a copy of the folder alone, driven by
  ctypes with the measurements of a smic run, gives its held torques and controller states bit
  for bit; a changed gain or the continuous-time controller does not (the checks can fail);
* bad configs and bad measurements are reported with the field and the value.

Cost: about 10 s per harness model (code generation + cc of one closed-loop variant, the run
itself well under a second), a few seconds for the library tests.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import smic
from smic.cli import main as cli_main
from smic.export import controller_parameters, read_harness

ROOT = Path(__file__).resolve().parents[2]
PERIOD = {"sim.control_period": 1e-3}
WALLS = ["model1-wall", "model2-wall", str(ROOT / "docs" / "examples" / "arm3_wall.toml")]


def _config(target: str, extra=None):
    cfg = smic.load_config(target) if target.endswith(".toml") else smic.scenario(target)
    return cfg.replace({**PERIOD, **(extra or {})})


def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def _inputs(model, result):
    return [result.channels.index(a["channel"]) for a in model.roles["actuated"]]


# model 1 once more with the actuator saturation binding (about 1 % of the samples at the limit)
SATURATED = {"controller.saturation": {"theta1": 3.9}}


@pytest.mark.parametrize("target, extra", [(WALLS[0], None), (WALLS[1], None), (WALLS[2], None),
                                           (WALLS[0], SATURATED)],
                         ids=["model1", "model2", "arm3", "model1-saturated"])
def test_harness_reproduces_simulate_bit_for_bit(tmp_path, target, extra):
    cfg = _config(target, extra)
    exp = smic.export_controller(cfg, tmp_path / "ctrl", harness=True)
    subprocess.run(["make", "-s", "-C", str(exp.directory), "harness"], check=True)
    out = tmp_path / "run.bin"
    subprocess.run([str(exp.directory / "harness" / "harness"), str(out)], check=True)
    r = smic.simulate(cfg)
    model = smic.get_model(cfg.model)
    t, x, u = read_harness(out, model)
    nx = model.manifest["dims"]["nx"]
    assert len(t) == len(r.time) and r.time[-1] == pytest.approx(cfg.sim.t_final)
    np.testing.assert_array_equal(_bits(t), _bits(r.time))
    np.testing.assert_array_equal(_bits(x), _bits(r.data[:, :nx]))   # q, qd, Z_c, I_s
    np.testing.assert_array_equal(_bits(u), _bits(r.data[:, _inputs(model, r)]))
    # the wall is reached: the comparison covers the contact phase, not only free motion
    assert np.max(r["f.contact"]) > 0.5 * float(np.max(np.abs(cfg.task.F_d)))
    if extra:  # and the saturation acts
        assert np.any(np.abs(r["u.theta1"]) == SATURATED["controller.saturation"]["theta1"])


@pytest.fixture(scope="module")
def model1_library(tmp_path_factory):
    """model 1's export built with make (shared library) from a copy of the folder alone."""
    tmp = tmp_path_factory.mktemp("export")
    cfg = _config("model1-wall")
    exp = smic.export_controller(cfg, tmp / "written")
    alone = tmp / "copied"
    shutil.copytree(exp.directory, alone)
    subprocess.run(["make", "-s", "-C", str(alone)], check=True)
    lib = ctypes.CDLL(str(alone / f"lib{exp.prefix}.so"))
    return cfg, exp, alone, lib


def test_cmake_builds_the_folder_alone(model1_library, tmp_path):
    _, exp, alone, _ = model1_library
    src = tmp_path / "src"
    shutil.copytree(alone, src, ignore=shutil.ignore_patterns("*.o", "*.a", "*.so"))
    build = tmp_path / "build"
    subprocess.run(["cmake", "-S", str(src), "-B", str(build), "-G", "Ninja"], check=True,
                   capture_output=True)
    subprocess.run(["cmake", "--build", str(build)], check=True, capture_output=True)
    assert (build / f"lib{exp.prefix}.a").exists()


class _Controller:
    """ctypes view of one exported controller (sizes from the model, the state opaque)."""

    def __init__(self, lib, prefix, model):
        self.lib, self.p, self.model = lib, prefix, model
        size = getattr(lib, f"{prefix}_state_size")
        size.restype = ctypes.c_ulong
        self.state = ctypes.create_string_buffer(size())
        for fn in ("init", "start", "step"):
            getattr(lib, f"{prefix}_{fn}").restype = ctypes.c_int

    @staticmethod
    def _arr(v):
        a = np.ascontiguousarray(v, dtype=np.float64)
        return a, a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def init(self, params=None):
        arg = None if params is None else self._arr(params)[1]
        return getattr(self.lib, f"{self.p}_init")(self.state, arg)

    def step(self, t, q, qd, f):
        u = np.zeros(self.model.nslow)
        args = [self._arr(v) for v in (q, qd, f)]
        status = getattr(self.lib, f"{self.p}_step")(
            ctypes.c_double(t), *[a[1] for a in args], self.state,
            u.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        return status, u


def _drive(ctrl, cfg, r, params=None):
    """Feed the exported controller the samples of run ``r`` (recorded at the control instants);
    return the torques it commands, (len(r.time) - 1, nu)."""
    model = smic.get_model(cfg.model)
    run = smic.prepare(cfg)
    nq, nv = model.nq, model.manifest["dims"]["nv"]
    pe = {e["name"]: e for e in model.layouts["pe"]["entries"]}["normal"]
    normal = run.pe[pe["offset"]:pe["offset"] + model.manifest["dims"]["dim_ee"]]
    assert ctrl.init(params) == 0
    us = []
    for k in range(len(r.time) - 1):
        row = r.data[k]
        f_env = r["f.contact"][k] * normal  # the contact model's f_env = F_n n
        status, u = ctrl.step(r.time[k], row[:nq], row[nq:nq + nv], f_env)
        assert status == 0
        us.append(u)
    return np.array(us)


def test_ctypes_controller_reproduces_the_held_torques(model1_library):
    cfg, exp, _, lib = model1_library
    model = smic.get_model(cfg.model)
    # record at every control instant: row k is t_k = k T; the torque held over [t_k, t_k+1)
    # is recorded at row k + 1
    hold_every = int(round(cfg.sim.control_period / cfg.sim.dt))
    cfg = cfg.replace({"sim.record_every": hold_every, "sim.t_final": 2.0})
    r = smic.simulate(cfg)
    held = r.data[:, _inputs(model, r)]
    ctrl = _Controller(lib, exp.prefix, model)
    u = _drive(ctrl, cfg, r)
    np.testing.assert_array_equal(_bits(u), _bits(held[1:]))
    # the checks can fail: a gain changed in the 12th digit, or the continuous-time controller
    params = controller_parameters(cfg)
    k_s = getattr(lib, f"{exp.prefix}_param_offset")
    k_s.restype = ctypes.c_int
    off = k_s(b"pc.k_s")
    assert off >= 0 and getattr(lib, f"{exp.prefix}_param_offset")(b"pc.no_such") == -1
    params[off] *= 1 + 1e-12
    assert not np.array_equal(_drive(ctrl, cfg, r, params), u)
    rc = smic.simulate(cfg.replace({"sim.control_period": 0.0}))
    assert not np.array_equal(_drive(ctrl, cfg, rc), rc.data[1:, _inputs(model, rc)])


def test_exported_parameters_are_the_runs(model1_library):
    cfg, exp, alone, lib = model1_library
    run = smic.prepare(cfg)
    n = len(run.pm) + len(run.pc)
    defaults = (ctypes.c_double * n).in_dll(lib, f"{exp.prefix}_default_params")
    np.testing.assert_array_equal(np.array(defaults), np.concatenate([run.pm, run.pc]))
    header = (alone / f"{exp.prefix}.h").read_text()
    assert f"#define {exp.prefix.upper()}_NPARAM {n}" in header
    readme = (alone / "README.md").read_text()
    for e in smic.get_model(cfg.model).layouts["pc"]["entries"]:
        assert f"`pc.{e['name']}`" in readme


def test_bad_measurement_is_reported_with_its_index(model1_library):
    cfg, exp, _, lib = model1_library
    model = smic.get_model(cfg.model)
    ctrl = _Controller(lib, exp.prefix, model)
    assert ctrl.init() == 0
    q = np.zeros(model.nq)
    q[2] = np.nan
    status, u = ctrl.step(0.0, q, np.zeros(model.manifest["dims"]["nv"]), np.zeros(2))
    assert status == 2 and not u.any()  # ERR_INPUT, nothing written


def test_export_needs_a_control_period(tmp_path):
    with pytest.raises(smic.ConfigError, match=r"sim.control_period = 0.0: the exported"):
        smic.export_controller(smic.scenario("model1-wall"), tmp_path)
    with pytest.raises(smic.ConfigError, match=r"sim.integrator = 'heun'"):
        smic.export_controller(_config("model1-wall", {"sim.integrator": "heun"}), tmp_path,
                               harness=True)
    with pytest.raises(smic.ConfigError, match=r"export name = 'my-arm': must be a C identifier"):
        smic.export_controller(_config("model1-wall"), tmp_path, name="my-arm")


def test_cli_export_controller(tmp_path, capsys):
    rc = cli_main(["export-controller", "model1-wall", "--set", "sim.control_period=1e-3",
                   "--out", str(tmp_path / "c"), "--name", "m1"])
    assert rc == 0
    assert (tmp_path / "c" / "smic_ctrl_m1.h").exists()
    assert "wrote smic_ctrl_m1" in capsys.readouterr().out
    assert cli_main(["export-controller", "model1-wall", "--out", str(tmp_path / "d")]) == 2
    assert "sim.control_period" in capsys.readouterr().err
