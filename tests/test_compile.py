"""User models compiled at run time (issue 8): identity with the built-in, cache behaviour,
concurrency, corruption, missing compiler, CLI."""

from __future__ import annotations

import json
import os
import subprocess
import re
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import smic
from smic import compile as smic_compile
from smic_codegen.sources import DEFAULT_GROUPS

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "examples"

#: the smallest useful FBMM: a spring-mounted slider carrying one link (fast to compile)
TINY = textwrap.dedent("""
    name = "tiny"
    doc = "one link on a spring-mounted vertical slider"
    gravity = [0, "-g", 0]

    [[parameters]]
    name = "m_b"
    default = 2.0
    unit = "kg"
    minimum = 0.0
    strict = true
    [[parameters]]
    name = "m1"
    default = 1.0
    unit = "kg"
    minimum = 0.0
    strict = true
    [[parameters]]
    name = "L1"
    default = 0.5
    unit = "m"
    minimum = 0.0
    strict = true
    [[parameters]]
    name = "k"
    default = 1000.0
    unit = "N/m"
    minimum = 0.0
    strict = true
    [[parameters]]
    name = "c"
    default = 20.0
    unit = "N*s/m"
    minimum = 0.0
    [[parameters]]
    name = "g"
    default = 9.81
    unit = "m/s^2"

    [[joints]]
    name = "y"
    type = "prismatic"
    axis = "y"
    [[joints]]
    name = "theta1"
    type = "revolute"
    axis = "z"
    parent = "y"

    [[bodies]]
    joint = "y"
    mass = "m_b"
    [[bodies]]
    joint = "theta1"
    mass = "m1"
    com = ["L1/2", 0, 0]
    inertia = [0, 0, "m1*L1**2/12"]

    [flexible]
    coordinates = ["y"]
    [[flexible.springs]]
    coordinate = "y"
    stiffness = ["k"]
    damping = "c"

    [end_effector]
    joint = "theta1"
    point = ["L1", 0, 0]
    axes = ["x", "y"]

    [[task]]
    name = "x_e"
    expr = "ee.x"
    unit = "m"
""")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("SMIC_CACHE_DIR", str(d))
    return d


@pytest.fixture
def tiny_file(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


def _builds(cache):
    f = cache / "builds.log"
    return f.read_text().splitlines() if f.exists() else []


# --- identity with the built-in ----------------------------------------------------------------

@pytest.fixture(scope="module")
def model1_user():
    """docs/examples/model1.toml: model 1 re-described by hand as a user spec."""
    return smic.compile_model(EXAMPLES / "model1.toml")


def test_model1_redescribed_has_bitwise_identical_terms(model1_user, model1, rng):
    assert model1_user.name != "model1" and not model1_user.builtin and model1_user.library
    # the default build: the built-in's functions but the variant groups compiled on first use
    groups = model1.manifest["variants"]["groups"]
    lazy = {f for g, fns in groups.items() if g not in DEFAULT_GROUPS for f in fns}
    assert lazy and model1_user.functions == tuple(f for f in model1.functions if f not in lazy)
    assert model1_user.channels == model1.channels
    assert dict(model1_user.parameters) == dict(model1.parameters)
    for _ in range(50):
        q = rng.uniform(-1, 1, 4)
        qd = rng.uniform(-1, 1, 4)
        P = {k: v * rng.uniform(0.7, 1.3) for k, v in model1.parameters.items()}
        for fn in ("mass_matrix", "coriolis_matrix", "nonlinear_effects"):
            args = (q, P) if fn == "mass_matrix" else (q, qd, P)
            a, b = getattr(model1, fn)(*args), getattr(model1_user, fn)(*args)
            assert np.array_equal(a, b), fn


def test_model1_redescribed_runs_bitwise_identically(model1_user):
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 2.0, "sim.record_every": 1})
    user = smic.Config.from_dict({**cfg.to_dict(), "model": model1_user.name})
    a, b = smic.simulate(cfg), smic.simulate(user)
    assert a.success and b.success
    assert a.channels == b.channels
    assert np.array_equal(a.time, b.time) and np.array_equal(a.data, b.data)


def test_builtin_spec_round_trips(model1):
    spec = model1.spec
    assert isinstance(spec, smic.ModelSpec) and spec.name == "model1"
    assert smic.ModelSpec.from_dict(spec.to_dict()) == spec
    assert smic.ModelSpec.from_toml(spec.to_toml()).to_dict() == spec.to_dict()


# --- the cache ---------------------------------------------------------------------------------

def test_cache_hit_miss_and_list(cache, tiny_file):
    m = smic.compile_model(tiny_file)
    assert m.name == "tiny" and m.coordinates == ("y", "theta1")
    assert smic.get_model("tiny") is m and "tiny" in smic.list_models()
    assert len(_builds(cache)) == 1
    # hit: no code generation, no compiler
    m2 = smic.compile_model(tiny_file)
    assert len(_builds(cache)) == 1 and m2.library == m.library
    # miss on any change of the description: a default, a doc string, a joint axis
    d = smic.ModelSpec.from_toml(tiny_file).to_dict()
    d["parameters"][0]["default"] = 2.5
    m3 = smic.compile_model(d)
    assert len(_builds(cache)) == 2 and m3.library != m.library
    assert smic.get_model("tiny").parameters["m_b"] == 2.5  # the newest build of the name
    assert m.parameters["m_b"] == 2.0  # the old model object still works
    assert m.mass_matrix([0.0, 0.3])[0, 0] == pytest.approx(3.0)
    d["doc"] = "changed"
    smic.compile_model(d)
    assert len(_builds(cache)) == 3
    entries = smic.cache_entries()
    assert [e.name for e in entries] == ["tiny"] * 3 and all(e.ok for e in entries)
    assert smic.clear_cache("tiny") == 3 and smic.cache_entries() == []


def test_every_compile_is_announced_on_stderr_and_a_hit_is_silent(cache, tiny_file, capfd):
    smic.compile_model(tiny_file)
    err = capfd.readouterr().err.splitlines()
    assert err[0].startswith("smic: compiling tiny (nominal), first use of this build: a few "
                             "seconds")
    assert err[-1].startswith("smic: compiled tiny (nominal) in ")
    smic.compile_model(tiny_file)  # a hit: no wait, no line
    assert capfd.readouterr().err == ""
    smic.compile_model(tiny_file, force=True)  # the estimate is the last build's time
    assert re.match(r"smic: compiling tiny \(nominal\), first use of this build: ~\d+ s like "
                    r"its last build", capfd.readouterr().err)


def test_cache_key_covers_compiler_and_codegen(cache, tiny_file, monkeypatch):
    spec = smic.ModelSpec.from_toml(tiny_file)
    k1, rec = smic_compile.build_key(spec)
    assert set(rec) >= {"spec", "codegen", "casadi", "compiler", "flags", "abi", "smic"}
    monkeypatch.setattr(smic_compile, "C_FLAGS", ("-O3",))
    assert smic_compile.build_key(spec)[0] != k1


def test_corrupted_entry_is_detected_and_rebuilt(cache, tiny_file):
    m = smic.compile_model(tiny_file)
    lib = Path(m.library)
    # a truncated library; a new inode, because the loaded one is mapped into this process
    tmp = lib.with_suffix(".tmp")
    tmp.write_bytes(lib.read_bytes()[: lib.stat().st_size // 2])
    os.replace(tmp, lib)
    assert [e.ok for e in smic.cache_entries()] == [False]
    m2 = smic.compile_model(tiny_file)
    assert len(_builds(cache)) == 2
    assert [e.ok for e in smic.cache_entries()] == [True]
    assert m2.mass_matrix([0.0, 0.3])[0, 0] == pytest.approx(3.0)
    (Path(m2.library).parent / "build.json").write_text("{not json")
    smic.compile_model(tiny_file)
    assert len(_builds(cache)) == 3


def test_concurrent_compiles_build_once(cache, tiny_file):
    code = ("import smic, sys; m = smic.compile_model(sys.argv[1]); "
            "print(m.name, m.mass_matrix([0.0, 0.1])[0, 0])")
    env = {**os.environ, "SMIC_CACHE_DIR": str(cache)}
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tiny_file)], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(3)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-2000:] for o in outs]
    assert len({o[0] for o in outs}) == 1 and outs[0][0].startswith("tiny 3.0")
    assert len(_builds(cache)) == 1
    assert len(smic.cache_entries()) == 1
    assert not [p for p in (cache / "models").iterdir() if ".tmp-" in p.name]


# --- errors ------------------------------------------------------------------------------------

def test_no_compiler_is_a_clear_error(cache, tiny_file, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-xyz")
    with pytest.raises(smic.CompileError, match="CC = 'no-such-compiler-xyz'"):
        smic.compile_model(tiny_file)
    monkeypatch.delenv("CC")
    monkeypatch.setattr(smic_compile.shutil, "which", lambda name: None)
    smic_compile._compiler.cache_clear()
    try:
        with pytest.raises(smic.CompileError, match="no C compiler found.*apt-get install gcc"):
            smic.compile_model(tiny_file)
    finally:
        smic_compile._compiler.cache_clear()


def test_builtin_name_and_bad_inputs(cache, tiny_file):
    d = smic.ModelSpec.from_toml(tiny_file).to_dict()
    with pytest.raises(smic.ConfigError, match="built-in model"):
        smic.compile_model({**d, "name": "model1"})
    with pytest.raises(smic.ConfigError, match="no such file"):
        smic.compile_model(tiny_file.with_name("missing.toml"))
    with pytest.raises(smic.ConfigError, match="expected a smic.ModelSpec"):
        smic.compile_model(42)
    with pytest.raises(smic.ConfigError, match=r"joints\[1\]\.axis"):
        bad = json.loads(json.dumps(d))
        bad["joints"][1]["axis"] = "w"
        smic.compile_model(bad)
    assert _builds(cache) == []


def test_a_user_model_runs_the_closed_loop_and_the_cli(cache, tiny_file, tmp_path):
    cfg_file = tmp_path / "run.toml"
    cfg_file.write_text(textwrap.dedent(f"""
        model_file = "{tiny_file.name}"
        name = "tiny-wall"
        [sim]
        t_final = 1.0
        q0 = [0.0, 0.4]
        [task]
        F_d = 1.0
        [[task.reference]]
        velocity = 0.05
        [controller]
        K_m = 100.0
        B_m = 20.0
        K_f = 0.02
        k_s = 2.0
        beta = 400.0
        [environment.surface]
        normal = [1.0, 0.0]
        offset = 0.47
        stiffness = 1000.0
    """))
    from smic.cli import main

    out = tmp_path / "out"
    assert main(["run", str(cfg_file), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["model"] == "tiny" and s["success"]
    assert s["summary"]["t_contact"] > 0 and len(s["figures"]) >= 4
    # the output folder re-runs on its own (the description is written next to the config)
    assert (out / "model.toml").exists()
    assert smic.load_config(out / "config.toml").model == "tiny"
    assert main(["compile", str(tiny_file)]) == 0
    assert main(["cache", "list"]) == 0
    assert main(["cache", "clear", "--model", "tiny"]) == 0
    assert smic.cache_entries() == []


def test_sweeps_of_a_user_model_threads_and_dask(tmp_path, monkeypatch):
    """A sweep of a user model: the thread pool, and Dask workers (other processes) that
    compile the model from the shipped description into their own, empty cache."""
    distributed = pytest.importorskip("distributed")
    pd = pytest.importorskip("pandas")
    cfg = smic.load_config(EXAMPLES / "arm3_wall.toml").replace({"sim.t_final": 0.5})
    pts = [{"plant.k_phi": k} for k in (300.0, 400.0, 800.0, 4000.0)]
    local = smic.sweep(cfg, points=pts, threads=2, progress=False)
    assert local.attrs["model"] == "arm3" and local["success"].all()
    worker_cache = tmp_path / "worker-cache"
    monkeypatch.setenv("SMIC_CACHE_DIR", str(worker_cache))  # inherited by the workers
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = smic.sweep(cfg, points=pts, backend="dask", client=client, chunk_size=1,
                            progress=False)
    pd.testing.assert_frame_equal(remote, local, check_exact=True)
    assert len(_builds(worker_cache)) == 1  # two workers, one build (the file lock)


def test_a_failing_compiler_is_reported_with_its_output(cache, tiny_file, tmp_path, monkeypatch):
    fake = tmp_path / "fakecc"
    fake.write_text("#!/bin/sh\nfor a in \"$@\"; do [ \"$a\" = --version ] && echo fakecc 1.0 "
                    "&& exit 0; done\necho 'fakecc: error: out of cheese' >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    with pytest.raises(smic.CompileError, match="out of cheese") as info:
        smic.compile_model(tiny_file)
    assert "full compiler output" in str(info.value)
    assert list((cache / "logs").glob("tiny-*.log"))
    assert smic.cache_entries() == []  # nothing half-built is left as an entry


def test_the_tutorial_runs_as_documented(tmp_path):
    """docs/user-models.md: `smic run docs/examples/arm3_wall.toml` — the 3-link arm on the 2-DOF
    flexible base makes and holds contact with the wall; its numbers are the tutorial's."""
    from smic.cli import main

    out = tmp_path / "arm3"
    assert main(["run", str(EXAMPLES / "arm3_wall.toml"), "--out", str(out)]) == 0
    report = json.loads((out / "summary.json").read_text())
    s = report["summary"]
    assert report["model"] == "arm3" and report["units"]["error_final.pitch_e"] == "rad"
    assert s["t_contact"] == pytest.approx(2.993, abs=2e-3)
    assert abs(s["error_final.y_e"]) < 1e-3 and abs(s["error_final.pitch_e"]) < 1e-5
    assert s["deflection_peak.y_b"] > 0 and s["deflection_peak.phi_b"] > 0
    # the force deficit is what the page derives: the slow law does not see the tool velocity
    # J_y y_dot of the drifting platform, b = J_Theta Theta_dot != 0 at the wall, and the
    # compensator at rest gives F_d - F = K_w (B_m - M_m F1) b / (K_m + K_f K_w)
    cfg = smic.load_config(EXAMPLES / "arm3_wall.toml")
    model, c = smic.get_model(cfg.model), cfg.controller
    r = smic.simulate(cfg)
    late = np.flatnonzero(r.time > r.time[-1] - 1.0)
    b = np.mean([(model.task_jacobian(r.q[k], cfg.plant) @ r.group("qd")[k, model.ny:])[0]
                 for k in late])
    Bm, Mm, Km, Kf, F1 = (np.array(getattr(c, n))[0, 0] for n in ("B_m", "M_m", "K_m", "K_f",
                                                                   "F1"))
    Kw = cfg.environment.surface.stiffness
    assert 2.0 - s["F_final"] == pytest.approx(Kw * (Bm - Mm * F1) * b / (Km + Kf * Kw), rel=0.01)
    # ... and F1 = M_m^-1 B_m removes it where the platform is stiff enough for the gains
    r = smic.simulate(cfg, {"plant.k_phi": 4000.0, "controller.F1": list(np.diag(c.B_m))})
    assert r["f.contact"][late].mean() == pytest.approx(2.0, rel=0.02)
    assert r["f.contact"][-200:].min() > 0  # contact held to the end


def test_jobs_is_validated_and_is_cached_reports_the_cache(cache, tiny_file):
    for bad in (0, -2, 1.5, "2", True):
        with pytest.raises(smic.ConfigError, match=r"jobs = .*whole number >= 1"):
            smic.compile_model(tiny_file, jobs=bad)
    assert not smic_compile.is_cached(tiny_file)
    smic.compile_model(tiny_file, jobs=1)
    assert smic_compile.is_cached(tiny_file) and len(_builds(cache)) == 1


# --- variant groups compiled on first use --------------------------------------------------------

TINY_RUN = dict(sim={"t_final": 0.3, "q0": [0.0, 0.4], "record_every": 1}, task={"F_d": 1.0},
                controller={"K_m": 100.0, "B_m": 20.0, "K_f": 0.02, "k_s": 2.0, "beta": 400.0},
                environment={"surface": {"normal": [1.0, 0.0], "offset": 0.47,
                                         "stiffness": 1000.0}})


def _tiny_config(overrides=None):
    cfg = smic.Config.from_dict({"model": "tiny", "name": "tiny-wall", **TINY_RUN})
    return cfg.replace(overrides) if overrides else cfg


@pytest.mark.parametrize("overrides, group", [
    ({"controller.slow_configuration": "quasi_static"}, "general"),
    ({"sim.plant": "rigid"}, "rigid"),
])
def test_a_missing_variant_compiles_on_first_use_and_runs_bitwise(cache, tiny_file, tmp_path,
                                                                  caplog, overrides, group):
    m = smic.compile_model(tiny_file)
    built = m.manifest["variants"]["built"]
    assert built == list(DEFAULT_GROUPS) and len(_builds(cache)) == 1
    stage = m.manifest["variants"]["groups"][group][0]
    assert stage not in m.functions
    with pytest.raises(KeyError, match=f"without the variant group '{group}'"):
        m.evaluate(stage)
    # the core refuses a run of a missing variant, naming the function (never calls it)
    run = smic.prepare(_tiny_config(overrides))
    with pytest.raises(ValueError, match=f"calls {stage}, which its library"):
        smic._core.simulate(smic._core.get_model("tiny"), run.options)
    with caplog.at_level("INFO", logger="smic.compile"):
        lazy = smic.simulate(_tiny_config(overrides))
    assert f"compiling the variant group(s) {group}" in caplog.text
    assert len(_builds(cache)) == 2 and stage in smic.get_model("tiny").functions
    b = json.loads((Path(smic.get_model("tiny").library).parent / "build.json").read_text())
    assert b["variants"] == [g for g in ("nominal", "general", "rigid") if g in (*built, group)]
    # only the new group was compiled: the others' objects are the first build's
    reused = [f for f, t in b["seconds"]["files_cpu"].items() if t == 0.0]
    assert any("terms" in f for f in reused) and any("cl_nominal" in f for f in reused)
    assert not any(f"cl_{group}" in f for f in reused)
    # a second call finds the superset build; a default run needs no build
    smic.simulate(_tiny_config(overrides))
    smic.simulate(_tiny_config())
    assert len(_builds(cache)) == 2
    # the same run on a library built with every group, in another cache: bit for bit
    full = smic.compile_model(tiny_file, cache=tmp_path / "full", variants="all")
    assert set(full.functions) > set(m.functions)
    ref = smic.simulate(_tiny_config(overrides))
    assert smic.get_model("tiny").library == full.library
    assert lazy.success and np.array_equal(lazy.data, ref.data)
    assert np.array_equal(lazy.time, ref.time)


def test_variant_keys_and_bad_variants(cache, tiny_file):
    spec = smic.ModelSpec.from_toml(tiny_file)
    k_default, rec = smic_compile.build_key(spec)
    k_all, rec_all = smic_compile.build_key(spec, variants="all")
    assert k_default != k_all and rec["variants"] == list(DEFAULT_GROUPS)
    assert rec_all["variants"] == ["nominal", "general", "rigid"]
    # the default groups are always in; order does not matter
    assert smic_compile.build_key(spec, variants=["rigid"])[0] == \
        smic_compile.build_key(spec, variants=["rigid", "nominal"])[0]
    for bad in ("some", ["nominal", "fast"], 3):
        with pytest.raises(smic.ConfigError, match="variants = "):
            smic.compile_model(tiny_file, variants=bad)
    # an all-groups build serves a default request (and is_cached says so)
    smic.compile_model(tiny_file, variants="all")
    assert smic_compile.is_cached(tiny_file)
    assert smic_compile.is_cached(tiny_file, variants=["general"])
    m = smic.compile_model(tiny_file)
    assert len(_builds(cache)) == 1 and "cl_rhs" in m.functions


def test_build_json_records_the_breakdown_and_the_cli_prints_it(cache, tiny_file, capsys):
    from smic.cli import main

    assert main(["compile", str(tiny_file)]) == 0
    text = capsys.readouterr().out
    m = smic.get_model("tiny")
    b = json.loads((Path(m.library).parent / "build.json").read_text())
    sec = b["seconds"]
    names = {p.name for p in (Path(m.library).parent / "src" / "tiny").glob("*.c")}
    assert set(sec["files"]) == set(sec["files_cpu"]) == names
    assert all(t > 0 for t in sec["files_cpu"].values())
    assert sec["codegen"] > 0 and sec["link"] > 0 and sec["total"] >= sec["compile"]
    assert "variant groups: nominal" in text and "codegen" in text
    for name in names:
        assert name in text
    assert b["flags"]["smic_tiny_cl_nominal.c"][0] == smic_compile.C_FLAGS[0]
    # the stage unit carries this machine's instruction-set tier, the rest does not
    tier = b["record"]["isa"]
    assert tier == smic_compile._isa()
    if tier != "baseline":
        assert f"-march={tier}" in b["flags"]["smic_tiny_cl_nominal.c"]
        assert "-ffp-contract=off" in b["flags"]["smic_tiny_cl_nominal.c"]
    assert not any(f.startswith("-march") for f in b["flags"]["smic_tiny_terms1.c"])
    assert b["flags"]["smic_tiny_terms1.c"][0] == smic_compile.RARE_C_FLAGS[0]
