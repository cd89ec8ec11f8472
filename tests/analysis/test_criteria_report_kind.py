"""``kind = "REPORT"`` criteria: a measured value without a limit or a verdict (issue 15).

A claim without a measure (the paper's "the impact does not affect base motion") is reported,
not judged: no PASS printed under a limit that cannot fail.
"""

from __future__ import annotations

import json

import pytest

import smic
from smic.analysis.criteria import evaluate, format_table, hard_failures, to_jsonable
from smic.config.criteria import CriterionSpec, criteria_from_list

ROWS = [
    {"id": "R-1", "metric": "jump", "kind": "REPORT", "unit": "mm",
     "criterion": "peak-to-peak over the impact"},
    {"id": "H-1", "metric": "err", "op": "<=", "limit": 1.0, "unit": "mm"},
]


def test_a_report_row_has_no_op_no_limit_and_round_trips():
    specs = criteria_from_list("criteria", ROWS)
    rep = specs[0]
    assert rep.reported and not rep.hard and rep.op == "" and rep.limit is None
    d = rep.to_dict()
    assert "op" not in d and "limit" not in d
    assert CriterionSpec.from_dict("criteria.0", d) == rep


@pytest.mark.parametrize("row, match", [
    (dict(ROWS[0], limit=0.0), r"criteria\.0\.limit = 0\.0: a kind 'REPORT' row is reported "
                               "without a verdict and takes no op or limit"),
    (dict(ROWS[0], op=">="), r"criteria\.0\.op = '>=': a kind 'REPORT' row"),
    ({"id": "H-2", "metric": "err", "limit": 1.0}, r"criteria\.0\.op: missing; a criterion needs"),
    (dict(ROWS[0], kind="REPORTED"), r"criteria\.0\.kind = 'REPORTED': must be one of"),
])
def test_bad_report_rows_are_named(row, match):
    with pytest.raises(smic.ConfigError, match=match):
        criteria_from_list("criteria", [row])


def test_a_report_row_is_measured_without_a_verdict():
    specs = criteria_from_list("criteria", ROWS)
    got = evaluate(specs, {"jump": 2e-3, "err": 2e-3})  # m: 2 mm each
    rep, hard = got
    assert rep.measured == pytest.approx(2.0) and rep.limit is None and rep.passed is None
    assert hard.passed is False  # 2 mm > 1 mm: the judged row still fails
    assert hard_failures(got) == [hard]
    table = format_table(got)
    line = next(ln for ln in table.splitlines() if ln.startswith("R-1"))
    assert line.split()[1:4] == ["REPORT", "2.0000", "-"] and "PASS" not in line
    assert table.splitlines()[-1] == "0/1 criteria met; 1 not met (1 HARD); 1 reported"
    js = to_jsonable(got)
    assert js[0]["limit"] is None and js[0]["passed"] is None
    json.dumps(js, allow_nan=False)
