"""Bad input raises ConfigError naming the field, the value and what is allowed."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import smic
from smic import ConfigError


@pytest.fixture
def cfg():
    return smic.scenario("model1-wall")


@pytest.mark.parametrize("path,value,needle", [
    ("plant.m1", -1.0, "plant.m1 = -1.0: must be > 0.0 kg"),
    ("plant.L2", 0.0, "plant.L2 = 0.0: must be > 0.0 m"),
    ("plant.k", math.nan, "plant.k = nan: must be finite"),
    ("plant.c", -5.0, "plant.c = -5.0: must be >= 0.0"),
    ("sim.dt", 0.0, "sim.dt = 0.0: must be > 0.0 s"),
    ("sim.dt", -1e-3, "sim.dt = -0.001: must be > 0.0 s"),
    ("sim.t_final", math.inf, "sim.t_final = inf: must be a finite number"),
    ("sim.record_every", 0, "sim.record_every = 0: must be >= 1"),
    ("sim.integrator", "rk5", "sim.integrator = 'rk5': must be one of"),
    ("controller.phi", 0.0, "controller.phi = [0.0, 0.0, 0.0]: every entry must be > 0.0"),
    ("controller.K_m", [[1, 2, 0], [2, 1, 0], [0, 0, 1]], "controller.K_m"),
    ("controller.M_m", -1.0, "must be positive definite"),
    ("controller.fast", "fastest", "controller.fast = 'fastest': must be one of"),
    ("controller.model.m_b", -2.0, "controller.model.m_b = -2.0: must be > 0.0 kg"),
    ("environment.surface.stiffness", -1.0, "environment.surface.stiffness = -1.0: must be >= 0.0"),
    ("task.F_d", [1.0, 2.0], "task.F_d = [1.0, 2.0]: expected a number or a list of 3 numbers"),
])
def test_bad_values(cfg, path, value, needle):
    with pytest.raises(ConfigError) as exc:
        cfg.replace({path: value})
    assert needle in str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_unknown_keys_suggest(cfg):
    with pytest.raises(ConfigError, match=r"plant.m_bb: unknown key; did you mean 'm_b'"):
        cfg.replace({"plant.m_bb": 1.0})
    with pytest.raises(ConfigError, match=r"did you mean 'k_s'"):
        cfg.replace({"controller.ks": 1.0})
    with pytest.raises(ConfigError, match=r"unknown section 'simm'; did you mean 'sim'"):
        cfg.replace({"simm.dt": 1.0})
    # a section name spelled out in full ([simulation]) is an abbreviation's long form
    d = cfg.to_dict()
    d["simulation"] = d.pop("sim")
    with pytest.raises(ConfigError, match=r"config.simulation: unknown key; did you mean 'sim'"):
        smic.Config.from_dict(d)


def test_unknown_names(cfg):
    with pytest.raises(ConfigError, match="unknown scenario 'model1-wal'; did you mean 'model1-wall'"):
        smic.scenario("model1-wal")
    with pytest.raises(ConfigError, match="registered models: model1"):
        smic.get_model("model7")
    with pytest.raises(ConfigError, match="gains"):
        smic.scenario("model1-wall", gains="aggressive")


def test_too_many_steps(cfg):
    with pytest.raises(ConfigError, match="at most"):
        cfg.replace({"sim.dt": 1e-9, "sim.t_final": 1e3})


def test_model_api_shape_errors(model1):
    with pytest.raises(ConfigError, match=r"q: expected shape \(4,\)"):
        model1.mass_matrix(np.zeros(3))
    with pytest.raises(ConfigError, match="must be finite"):
        model1.mass_matrix([0, 0, np.nan, 0])
    with pytest.raises(ConfigError, match="plant.mass: unknown parameter"):
        model1.mass_matrix(np.zeros(4), {"mass": 1.0})


def test_config_is_immutable_and_replace_is_pure(cfg):
    c2 = cfg.replace({"plant.k": 5000.0})
    assert cfg.plant["k"] == 2000.0 and c2.plant["k"] == 5000.0
    with pytest.raises(Exception):
        cfg.sim.dt = 1.0
    with pytest.raises(TypeError):
        cfg.plant["k"] = 1.0
    assert c2.get("plant.k") == 5000.0


def test_toml_round_trip(cfg, tmp_path):
    for c in (cfg, smic.scenario("model1-roof", gains="paper_strict"),
              cfg.replace({"controller.model.m_b": 3.0, "sim.dt": 1e-4})):
        p = tmp_path / "c.toml"
        p.write_text(smic.to_toml(c))
        assert smic.load_config(p) == c


def test_toml_with_base_scenario(tmp_path):
    p = tmp_path / "run.toml"
    p.write_text('scenario = "model1-roof"\ngains = "paper_strict"\n[plant]\nk = 4000.0\n'
                 '[sim]\nt_final = 5.0\n')
    c = smic.load_config(p)
    assert c.plant["k"] == 4000.0 and c.sim.t_final == 5.0
    assert c.controller.contact_force_compensation is False
    p.write_text('scenario = "model1-roof"\n[plant]\nkk = 4000.0\n')
    with pytest.raises(ConfigError, match="plant.kk: unknown key; did you mean 'k'"):
        smic.load_config(p)
    p.write_text('scenario = "model1-roof"\n[plant\n')
    with pytest.raises(ConfigError, match="not valid TOML"):
        smic.load_config(p)


def test_documented_user_model_defaults(tmp_path):
    """docs/user-models.md's table of defaults is what a config naming only a model gets."""
    import re

    from smic._toml import tomllib

    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "user-models.md").read_text()
    table = text.split("<!-- defaults:begin -->")[1].split("<!-- defaults:end -->")[0]
    rows = re.findall(r"^\| `([\w.]+)` \| `([^`]*)` \|", table, flags=re.M)
    assert len(rows) >= 20
    doc = tmp_path / "run.toml"
    doc.write_text(f'model_file = "{root / "docs" / "examples" / "arm3_on_flexible_base.toml"}"\n')
    cfg = smic.load_config(doc)
    for path, literal in rows:
        want = tomllib.loads(f"v = {literal}")["v"]
        assert cfg.get(path) == want, (path, cfg.get(path), want)
    # the check can fail: a documented value that differs from the code is caught
    assert cfg.get("sim.dt") != tomllib.loads("v = 0.0001")["v"]
    r = smic.simulate(cfg, {"sim.t_final": 1.0})
    a = smic.analyze(r)
    assert r.success and a["F_peak"] == 0.0  # no surface: no contact force
    assert max(abs(a[f"error_max.{row}"]) for row in smic.get_model(cfg.model).task_rows) < 1e-12


def _user_doc(tmp_path, body: str = ""):
    root = Path(__file__).resolve().parents[1]
    doc = tmp_path / "run.toml"
    doc.write_text(f'model_file = "{root / "docs" / "examples" / "arm3_on_flexible_base.toml"}"\n'
                   + body)
    return doc


def test_initial_penetration_is_an_error_naming_surface_and_depth(tmp_path):
    """A run that would start inside an enabled surface is refused unless the config asks."""
    cfg = smic.load_config(_user_doc(tmp_path, '[environment.surface]\nname = "wall"\n'))
    x_e0 = smic.prepare(cfg).meta["initial_ee"][0]  # the wall of the description is ahead
    assert cfg.environment.surface.offset > x_e0
    inside = cfg.replace({"environment.surface.offset": x_e0 - 0.25})
    with pytest.raises(ConfigError, match=r"starts 0\.25 m inside contact surface 'wall'.*"
                                          r"initial_penetration = true"):
        smic.prepare(inside)
    allowed = inside.replace({"environment.surface.initial_penetration": True})
    assert smic.prepare(allowed).meta["K_w"] > 0  # asked for: the run may start in contact
    # a disabled surface never presses, even where it would overlap
    assert smic.prepare(inside.replace({"environment.surface.enabled": False})).meta["K_w"] == 0


def test_a_surface_must_be_placed_to_exist(tmp_path):
    with pytest.raises(ConfigError, match=r"environment\.surface: stiffness without a place"):
        smic.load_config(_user_doc(tmp_path, "[environment.surface]\nstiffness = 5000.0\n"))
    with pytest.raises(ConfigError, match=r"enabled = true without a place"):
        smic.load_config(_user_doc(tmp_path, "[environment.surface]\nenabled = true\n"))
    placed = smic.load_config(_user_doc(tmp_path, "[environment.surface]\nnormal = [1.0, 0.0]\n"
                                                  "offset = 2.0\n"))
    assert placed.environment.surface.enabled and placed.environment.surface.offset == 2.0
