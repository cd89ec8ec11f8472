"""Acceptance criteria as data: declaration checks, evaluation on smic.analyze, smic run --strict."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

import smic
from smic import ConfigError
from smic.analysis.criteria import evaluate, evaluate_on, format_table, hard_failures
from smic.config.criteria import CriterionSpec, criteria_from_list

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "docs" / "examples"


def _spec(**kw):
    d = {"id": "X-1", "metric": "F_error", "op": "<=", "limit": 0.1}
    d.update(kw)
    return CriterionSpec.from_dict("criteria.0", d)


@pytest.mark.parametrize("bad, match", [
    ({"op": "<"}, r"criteria\.0\.op = '<'.*'<=', '>=', 'in'"),
    ({"limit": [0, 1]}, r"op '<=' takes one number"),
    ({"op": "in", "limit": 1.0}, r"op 'in' needs \[lo, hi\]"),
    ({"op": "in", "limit": [2.0, 1.0]}, r"needs lo <= hi"),
    ({"metric": "F error"}, r"expected a metric name"),
    ({"kind": "hard"}, r"criteria\.0\.kind = 'hard'"),
    ({"id": ""}, r"non-empty id"),
    ({"colour": "red"}, r"criteria\.0\.colour: unknown key"),
])
def test_bad_declarations_name_the_field(bad, match):
    with pytest.raises(ConfigError, match=match):
        _spec(**bad)


def test_missing_field_and_duplicate_ids():
    with pytest.raises(ConfigError, match=r"criteria\.0\.limit: missing"):
        CriterionSpec.from_dict("criteria.0", {"id": "a", "metric": "F_peak", "op": "<="})
    row = {"id": "a", "metric": "F_peak", "op": "<=", "limit": 1.0}
    with pytest.raises(ConfigError, match=r"criteria\.1\.id = 'a': duplicate"):
        criteria_from_list("criteria", [row, row])


def test_evaluation_ops_units_absolute_values_and_offsets():
    metrics = {"F_error": -0.03, "error_max.x_e": 4e-4, "t_contact": 2.0, "centre": 1e-3}
    specs = criteria_from_list("criteria", [
        {"id": "a", "metric": "|F_error|", "op": "<=", "limit": 0.05, "unit": "N"},
        {"id": "b", "metric": "F_error", "op": "<=", "limit": -0.05},          # fails
        {"id": "c", "metric": "error_max.x_e", "op": "<=", "limit": 0.5, "unit": "mm"},
        {"id": "d", "metric": "t_contact", "op": ">=", "limit": 2.5, "kind": "SOFT"},
        {"id": "e", "metric": "error_max.x_e", "op": "in", "limit": [-0.7, -0.5],
         "relative_to": "centre", "unit": "mm",
         "claim": "lead {centre:.1e} m", "criterion": "around the centre"},
    ])
    got = {c.id: c for c in evaluate(specs, metrics)}
    assert got["a"].passed and got["a"].measured == 0.03
    assert not got["b"].passed and got["b"].hard
    assert got["c"].measured == pytest.approx(0.4) and got["c"].passed  # m -> mm
    assert not got["d"].passed and got["d"].limit == (2.5, math.inf) and not got["d"].hard
    assert got["e"].limit == pytest.approx((0.3, 0.5)) and got["e"].passed
    assert got["e"].statement == "lead 1.0e-03 m"
    assert [c.id for c in hard_failures(list(got.values()))] == ["b"]
    assert "4/5 criteria met; 1 not met" in format_table(list(got.values())) or \
        "3/5 criteria met" in format_table(list(got.values()))
    nan = evaluate(criteria_from_list("c", [{"id": "n", "metric": "t_contact", "op": "<=",
                                             "limit": 9.0}]), {"t_contact": math.nan})
    assert not nan[0].passed  # a NaN measurement fails, it never raises


def test_unknown_metric_lists_the_known_ones():
    with pytest.raises(ConfigError, match=r"metric 'F_eror' is not a metric.*did you mean 'F_error'"):
        evaluate([_spec(metric="F_eror")], {"F_error": 0.0, "F_peak": 1.0})


def test_criteria_round_trip_through_toml_and_run_on_a_user_model(tmp_path):
    cfg_file = tmp_path / "wall.toml"
    cfg_file.write_text((EXAMPLES / "arm3_wall.toml").read_text().replace(
        'model_file = "arm3_on_flexible_base.toml"',
        f'model_file = "{EXAMPLES / "arm3_on_flexible_base.toml"}"') + """
[[criteria]]
id = "T-1"
claim = "contact is made"
metric = "t_contact"
op = "in"
limit = [2.5, 3.5]
unit = "s"

[[criteria]]
id = "T-2"
claim = "the pitch deflection stays small"
metric = "deflection_peak.phi_b"
op = "<="
limit = 1.0
unit = "deg"
""")
    cfg = smic.load_config(cfg_file)
    assert [c.id for c in cfg.criteria] == ["T-1", "T-2"]
    again = tmp_path / "again.toml"
    again.write_text(f'model_file = "{EXAMPLES / "arm3_on_flexible_base.toml"}"\n'
                     + smic.to_toml(cfg))
    assert smic.load_config(again).criteria == cfg.criteria
    r = smic.simulate(cfg, {"sim.t_final": 3.5})
    rows = {c.id: c for c in evaluate_on(r)}
    a = smic.analyze(r)
    assert rows["T-1"].measured == a["t_contact"] and rows["T-1"].passed
    assert rows["T-2"].measured == pytest.approx(math.degrees(a["deflection_peak.phi_b"]))


def test_smic_run_strict_exits_1_on_a_failed_hard_criterion(tmp_path):
    from smic.cli import main

    doc = tmp_path / "strict.toml"
    doc.write_text(f'model_file = "{EXAMPLES / "arm3_on_flexible_base.toml"}"\n'
                   "[sim]\nt_final = 0.2\n\n"
                   '[[criteria]]\nid = "never"\nmetric = "F_peak"\nop = ">="\nlimit = 1.0\n')
    assert main(["run", str(doc), "--out", str(tmp_path / "a"), "--no-figures"]) == 0
    report = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert report["criteria"][0]["id"] == "never" and not report["criteria"][0]["passed"]
    assert main(["run", str(doc), "--out", str(tmp_path / "b"), "--no-figures",
                 "--strict"]) == 1
    assert not list((tmp_path / "b").glob("*.png"))


def test_a_provider_that_cannot_measure_the_run_gives_nan_rows():
    """A provider that raises ValueError on a run (e.g. too few samples): its criteria fail with
    NaN, nothing raises; a provider that measures is used as is."""
    from smic import plugins

    def failing(result):
        raise ValueError("result must hold at least two samples")

    plugins.register("metrics", "failing_test_ns", failing)
    plugins.register("metrics", "constant_test_ns", lambda result: {"one": 1.0})
    r = smic.simulate(smic.scenario("model1-wall"), {"sim.t_final": 0.01})
    specs = criteria_from_list("criteria", [
        {"id": "a", "metric": "failing_test_ns.anything", "op": "<=", "limit": 1.0},
        {"id": "b", "metric": "constant_test_ns.one", "op": "<=", "limit": 1.0}])
    a, b = evaluate_on(r, specs, metrics={})
    assert math.isnan(a.measured) and not a.passed
    assert b.measured == 1.0 and b.passed
