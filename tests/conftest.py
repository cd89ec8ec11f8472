"""Shared fixtures.  The oracle (CasADi functions evaluated in Python) comes from the codegen
package in the source tree (the same code smic installs as ``smic_codegen``).

Every session compiles the user models of :data:`USER_MODEL_FILES` at run time into a fresh
cache (``SMIC_CACHE_DIR`` of this session, unless set), so the generic model tests
(``any_model``) run on them as on the built-ins, and CI exercises a cold compile every time."""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "codegen"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

if "SMIC_CACHE_DIR" not in os.environ:
    _cache = tempfile.mkdtemp(prefix="smic-test-cache-")
    os.environ["SMIC_CACHE_DIR"] = _cache
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)

import smic  # noqa: E402

#: user models of the generic tests: a hand-written TOML robot and a URDF arm on a flexible base
USER_MODEL_FILES = (ROOT / "docs" / "examples" / "arm3_on_flexible_base.toml",
                    ROOT / "tests" / "data" / "spatial4_on_flexible_base.toml")
#: every variant group: the generic tests check every generated function, as on the built-ins
#: (the groups compiled on first use: tests/test_compile.py)
USER_MODELS = [smic.compile_model(f, variants="all").name for f in USER_MODEL_FILES]
MODELS = smic.list_models()


@pytest.fixture(scope="session")
def model1():
    return smic.get_model("model1")


@pytest.fixture(params=MODELS, scope="session")
def any_model(request):
    return smic.get_model(request.param)


@pytest.fixture(scope="session")
def oracle():
    """{model name: {function name: casadi.Function}} built by the same codegen in Python."""
    casadi = pytest.importorskip("casadi")  # noqa: F841
    from smic_codegen import function_set, registry
    from smic_codegen.spec_model import SpecDescription

    def desc(name):
        m = smic.get_model(name)
        return registry.get(name) if m.builtin else SpecDescription(m.spec)

    return {name: {g.name: g.fn for g in function_set.build(desc(name)).functions}
            for name in MODELS}


@pytest.fixture(scope="session")
def wall_run():
    """The default model-1 wall run, recorded at every step."""
    return smic.simulate(smic.scenario("model1-wall"), {"sim.record_every": 1})


@pytest.fixture(scope="session")
def roof_run():
    return smic.simulate(smic.scenario("model1-roof"), {"sim.record_every": 1})


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)
