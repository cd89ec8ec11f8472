"""Shared data of the code generator's tests: the example descriptions and small helpers."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "codegen"))

from smic_codegen.spec import ModelSpec  # noqa: E402

EXAMPLES = ROOT / "docs" / "examples"
MODEL1_TOML = EXAMPLES / "model1.toml"
ARM3_TOML = EXAMPLES / "arm3_on_flexible_base.toml"
URDF = ROOT / "tests" / "data" / "planar3.urdf"


def registry():
    from smic_codegen import registry

    return registry


def specs():
    reg = registry()
    return {**{n: s for n, s in reg.MODELS.items()},
            "model1.toml": ModelSpec.from_toml(MODEL1_TOML),
            "arm3.toml": ModelSpec.from_toml(ARM3_TOML)}


def functions(spec):
    from smic_codegen import function_set
    from smic_codegen.spec_model import SpecDescription

    fs = function_set.build(SpecDescription(spec))
    return fs, {g.name: g.fn for g in fs.functions}


def random_inputs(fn, rng):
    """Uniform inputs in [-1, 1] of every input of CasADi function ``fn``."""
    return [rng.uniform(-1.0, 1.0, fn.size1_in(i) * fn.size2_in(i)) for i in range(fn.n_in())]
