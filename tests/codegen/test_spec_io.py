"""Reading and writing descriptions (``smic_codegen/spec_io.py``): exact round trips through dict,
JSON and TOML, and the reading errors."""

from __future__ import annotations

import copy
import json

import pytest
from codegen_helpers import specs
from smic_codegen.spec import ModelSpec, SpecError


@pytest.mark.parametrize("key", ["model1", "model2", "model1.toml", "arm3.toml"])
def test_round_trips(key):
    spec = specs()[key]
    d = spec.to_dict()
    text = json.dumps(d, sort_keys=True)
    # JSON-safe and exact through dict, JSON and TOML
    assert ModelSpec.from_dict(json.loads(text)) == spec
    assert ModelSpec.from_toml(spec.to_toml()) == spec
    assert json.dumps(ModelSpec.from_toml(spec.to_toml()).to_dict(), sort_keys=True) == text
    # a changed value changes the content key
    d2 = copy.deepcopy(d)
    d2["parameters"][0]["default"] += 1.0
    assert json.dumps(ModelSpec.from_dict(d2).to_dict(), sort_keys=True) != text


def test_from_toml_errors(tmp_path):
    with pytest.raises(SpecError, match="cannot read"):
        ModelSpec.from_toml(tmp_path / "missing.toml")
    with pytest.raises(SpecError, match="not valid TOML"):
        ModelSpec.from_toml("name = \n[[")
    with pytest.raises(SpecError, match=r"^name: missing"):
        ModelSpec.from_toml("doc = 'x'\n")
