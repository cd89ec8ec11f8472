"""docs/method.md §2.7: every HARD criterion of model 1 with the default gains of §2.6."""

from __future__ import annotations

import pytest

from smic.paper import metrics_model1 as metrics

HARD_WALL = {"C1-1", "C1-2", "C1-3", "C1-4a", "C1-4b", "C1-5", "C1-6", "C1-7a", "C1-7b",
             "C1-8", "C1-9", "C1-10"}
HARD_ROOF = {"C2-1", "C2-2", "C2-3", "C2-4", "C2-6a", "C2-6b", "C2-7"}


@pytest.mark.parametrize("run,ids", [("wall_run", HARD_WALL), ("roof_run", HARD_ROOF)])
def test_hard_criteria(run, ids, request):
    r = request.getfixturevalue(run)
    crit = {c.id: c for c in metrics.model1_metrics(r)}
    hard = {i for i, c in crit.items() if c.hard}
    assert hard == ids  # every HARD row of the table is computed
    failed = [f"{c.id}: {c.criterion} (measured {c.measured:.6g})" for c in crit.values()
              if c.hard and not c.passed]
    assert not failed, "\n".join(failed)


def test_soft_criteria_are_reported_not_asserted(wall_run, roof_run):
    soft = [c for c in metrics.model1_metrics(wall_run) + metrics.model1_metrics(roof_run)
            + metrics.cross_case_metrics(wall_run, roof_run) if not c.hard]
    assert {c.id for c in soft} >= {"C1-3s", "C2-5a", "C2-5b", "C2-3x"}
    for c in soft:
        assert c.measured == c.measured  # computed (not NaN)
