"""Instruction-set tiers of the stage functions (issue 14; smic_codegen/sources.py
"Instruction-set tiers"): every tier gives the bits of the baseline code, the core calls the best
one the CPU and ``SMIC_ISA`` allow, a user model's tier is in its cache key, and a library whose
tier cannot run is refused with a clear error.

Each tier runs in its own process: ``SMIC_ISA`` is read when a model is loaded."""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import smic
from smic import _core
from smic import compile as smic_compile
from smic_codegen.sources import ISA_CHOICES, ISA_FLAGS, ISA_TIERS

ROOT = Path(__file__).resolve().parents[1]

#: runs a scenario (optionally on a user model compiled from a spec) and saves q, u and the
#: tier the model ran; argv: out.npz, scenario, seconds, [model spec json]
_RUN = textwrap.dedent("""
    import dataclasses, json, sys
    import numpy as np
    import smic
    from smic import _core
    out, scen, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
    cfg = smic.scenario(scen).replace({"sim.t_final": seconds})
    if len(sys.argv) > 4:
        from smic_codegen.spec import ModelSpec
        spec = ModelSpec.from_dict(json.loads(open(sys.argv[4]).read()))
        cfg = cfg.replace({"model": smic.compile_model(spec).name})
    r = smic.simulate(cfg)
    assert r.success, r.message
    np.savez(out, q=np.asarray(r.q), u=np.asarray(r.u), isa=_core.get_model(cfg.model).isa,
             library=_core.get_model(cfg.model).library)
""")


def _run(tmp_path, tag, scen, seconds, isa=None, spec_json=None, cache=None):
    env = dict(os.environ)
    env.pop("SMIC_ISA", None)
    if isa is not None:
        env["SMIC_ISA"] = isa
    if cache is not None:
        env["SMIC_CACHE_DIR"] = str(cache)
    out = tmp_path / f"{tag}.npz"
    cmd = [sys.executable, "-c", _RUN, str(out), scen, str(seconds)]
    if spec_json is not None:
        cmd.append(str(spec_json))
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return dict(np.load(out))


@functools.lru_cache(maxsize=None)
def _machine_tier() -> str:
    """The CPU's tier (what a process without SMIC_ISA calls), whatever this process's env."""
    env = {k: v for k, v in os.environ.items() if k != "SMIC_ISA"}
    code = "from smic import _core; print(_core.isa_tier())"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True, timeout=120).stdout.strip()


def test_the_tier_names_agree_with_the_core():
    """The core's tiers are smic_codegen's (the names in the function tables)."""
    assert _core.isa_tier() in ISA_CHOICES
    for name in ("model1", "model2"):
        assert _core.get_model(name).isa in ISA_CHOICES
        assert smic.get_model(name).isa == _core.get_model(name).isa
    assert ISA_CHOICES == ("baseline", *ISA_TIERS)
    for t in ISA_TIERS:
        assert ISA_FLAGS[t] == (f"-march={t}", "-ffp-contract=off")


@pytest.mark.parametrize("scen, seconds", [("model1-wall", 4.5), ("model2-wall", 0.5)])
def test_builtin_tiers_run_the_same_bits(tmp_path, scen, seconds):
    """model 1 (through contact at 4.08 s) and model 2 on the baseline code (SMIC_ISA=baseline)
    and on the best tier of this CPU: the same q and u, bit for bit."""
    base = _run(tmp_path, "base", scen, seconds, isa="baseline")
    best = _run(tmp_path, "best", scen, seconds)
    assert str(base["isa"]) == "baseline"
    assert str(best["isa"]) in ("baseline", _machine_tier())  # a build without tiers: baseline
    for k in ("q", "u"):
        assert np.array_equal(base[k], best[k]), k


@pytest.fixture(scope="module")
def model1_spec_json(tmp_path_factory):
    """Model 1's description as a user model (a twin: its own name, the built-in's code)."""
    spec = dataclasses.replace(smic.get_model("model1").spec, name="model1_isa_twin")
    p = tmp_path_factory.mktemp("isa") / "spec.json"
    p.write_text(json.dumps(spec.to_dict()))
    return p


def test_a_user_model_is_compiled_for_the_machine_tier_in_its_key(tmp_path, model1_spec_json):
    """The tier is part of the cache key (two entries), each run gives the same bits, and the
    library says which tier it runs."""
    cache = tmp_path / "cache"
    base = _run(tmp_path, "base", "model1-wall", 4.5, isa="baseline", spec_json=model1_spec_json,
                cache=cache)
    best = _run(tmp_path, "best", "model1-wall", 4.5, spec_json=model1_spec_json, cache=cache)
    tier = _machine_tier()
    assert str(base["isa"]) == "baseline" and str(best["isa"]) == tier
    entries = sorted((cache / "models").glob("model1_isa_twin-*/build.json"))
    isas = sorted(json.loads(p.read_text())["record"]["isa"] for p in entries)
    assert isas == sorted({"baseline", tier}), isas
    for k in ("q", "u"):
        assert np.array_equal(base[k], best[k]), k
    builtin = smic.simulate(smic.scenario("model1-wall").replace({"sim.t_final": 4.5}))
    assert np.array_equal(np.asarray(builtin.q), best["q"])


@pytest.mark.skipif(_machine_tier() == "baseline", reason="no instruction-set tier on this CPU")
def test_contraction_would_change_the_bits(tmp_path, model1_spec_json, monkeypatch):
    """Why each tier is compiled with -ffp-contract=off: the same stage unit compiled for the
    tier with a*b+c contracted into FMA gives other bits (the equality tests above can fail)."""
    tier = _machine_tier()
    monkeypatch.setitem(smic_compile.ISA_FLAGS, tier, (f"-march={tier}",))
    monkeypatch.setenv("SMIC_CACHE_DIR", str(tmp_path / "cache"))
    from smic_codegen.spec import ModelSpec

    spec = ModelSpec.from_dict(json.loads(model1_spec_json.read_text()))
    spec = dataclasses.replace(spec, name="model1_fma_twin")
    m = smic.compile_model(spec)
    cfg = smic.scenario("model1-wall").replace({"sim.t_final": 4.5})
    fused = smic.simulate(cfg.replace({"model": m.name}))
    plain = smic.simulate(cfg)
    assert fused.success and plain.success
    assert not np.array_equal(np.asarray(fused.q), np.asarray(plain.q))
    np.testing.assert_allclose(np.asarray(fused.q), np.asarray(plain.q), rtol=1e-6, atol=1e-9)


@pytest.mark.skipif(_machine_tier() == "baseline", reason="no instruction-set tier on this CPU")
def test_a_library_of_a_tier_that_cannot_run_is_refused(tmp_path, model1_spec_json):
    """A user library compiled for this machine's tier, loaded where only the baseline may run
    (SMIC_ISA=baseline stands for an older CPU): a clear error, not an illegal instruction."""
    cache = tmp_path / "cache"
    best = _run(tmp_path, "best", "model1-wall", 0.01, spec_json=model1_spec_json, cache=cache)
    code = ("import smic, sys\nfrom smic import _core\n"
            "try:\n    _core.load_model_library(sys.argv[1])\n"
            "except RuntimeError as e:\n    print(e)\n    sys.exit(3)\n")
    env = {**os.environ, "SMIC_ISA": "baseline"}
    p = subprocess.run([sys.executable, "-c", code, str(best["library"])], env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 3, (p.stdout, p.stderr[-2000:])
    assert f"compiled for {_machine_tier()}" in p.stdout and "SMIC_ISA" in p.stdout
    assert "force=True" in p.stdout


def test_a_bad_smic_isa_is_named():
    """SMIC_ISA naming no tier: the variable, its value and the allowed ones."""
    code = ("import smic\nfrom smic import _core\n"
            "try:\n    _core.isa_tier()\nexcept ValueError as e:\n    print('core:', e)\n"
            "try:\n    smic.simulate(smic.scenario('model1-wall').replace({'sim.t_final': 0.01}))\n"
            "except Exception as e:\n    print('run:', type(e).__name__, e)\n")
    p = subprocess.run([sys.executable, "-c", code], env={**os.environ, "SMIC_ISA": "avx9"},
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    lines = p.stdout.splitlines()
    assert len(lines) == 2, p.stdout
    for line in lines:
        assert "SMIC_ISA" in line and "'avx9'" in line and "x86-64-v3" in line, line
