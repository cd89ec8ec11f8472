"""The generated configuration reference says what the checkers do: its defaults are what a
config gets, its bounds are where validation starts to fail, and no field lacks a meaning.

Cost: well under a second (a few hundred config validations of a built-in model).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

import smic
from smic.config import Config, ConfigError
from smic.config import reference
from smic.config.reference import attribute_docs, config_reference

MODEL = smic.list_models()[0]
BASE = {"model": MODEL, "environment": {"surface": {"enabled": False}}}
ROWS = config_reference(MODEL)
SCALARS = [r for r in ROWS if "<i>" not in r.path and isinstance(r.default, (int, float, str))
           and not isinstance(r.default, bool) and r.path != "environment.surface.enabled"]


def test_every_field_of_every_table_has_a_row_with_a_meaning():
    paths = {r.path for r in ROWS}
    for prefix, cls in reference.TABLES:
        for f in dataclasses.fields(cls):
            assert f"{prefix}.{f.name}" in paths
    assert all(r.meaning for r in ROWS)


def test_an_undocumented_field_is_an_error(monkeypatch):
    @dataclasses.dataclass(frozen=True)
    class Road(smic.config.RoadConfig):
        """Attributes
        ----------
        kind : str
            documented
        """

    monkeypatch.setattr(reference, "TABLES", (("environment.road", Road),))
    with pytest.raises(ValueError, match="Road.amplitude: no description"):
        config_reference(MODEL)


def test_both_docstring_forms_are_read():
    class C:
        """Attributes
        ----------
        a, b : matrix (m, m)
            Two at once,
            over two lines.
        dt : float            fixed step [s]
        """

    assert attribute_docs(C) == {"a": ("matrix (m, m)", "Two at once, over two lines."),
                                 "b": ("matrix (m, m)", "Two at once, over two lines."),
                                 "dt": ("float", "fixed step [s]")}


@pytest.mark.parametrize("row", SCALARS, ids=lambda r: r.path)
def test_the_default_is_what_a_config_gets(row):
    got = Config.from_dict(BASE).get(row.path)
    if row.type.startswith("matrix"):  # a number is that number times the identity
        got = np.asarray(got)
        np.testing.assert_array_equal(got, row.default * np.eye(len(got)))
    elif isinstance(got, list):  # a vector: the number in every entry
        np.testing.assert_array_equal(got, np.full(len(got), row.default))
    else:
        assert got == row.default


_BOUND = re.compile(r"^(>=?) ([^,\s]+)")


@pytest.mark.parametrize("row", [r for r in SCALARS if _BOUND.match(r.allowed)],
                         ids=lambda r: r.path)
def test_the_lower_bound_is_where_validation_fails(row):
    op, bound = _BOUND.match(row.allowed).groups()
    cfg = Config.from_dict(BASE)
    value = int(bound) if isinstance(row.default, int) else float(bound)
    if op == ">":
        with pytest.raises(ConfigError, match=re.escape(row.path)):
            cfg.replace({row.path: value})
    else:
        assert cfg.replace({row.path: value}).get(row.path) == value
    with pytest.raises(ConfigError, match=re.escape(row.path)):
        cfg.replace({row.path: value - 1})


def test_choices_are_the_checkers():
    cfg = Config.from_dict(BASE)
    for row in (r for r in SCALARS if r.allowed.startswith('"')):
        options = re.findall(r'"([^"]*)"', row.allowed)
        assert row.default in options
        for option in options:  # each listed option is accepted ...
            try:
                cfg.replace({row.path: option})
            except ConfigError as exc:  # ... or refused for another field's reason
                assert not str(exc).startswith(f"{row.path} = "), exc
        with pytest.raises(ConfigError, match="must be one of"):
            cfg.replace({row.path: "no-such-option"})
