"""The paper's acceptance tables as data: ``tables/<name>.toml`` (``[[criteria]]`` arrays)."""

from __future__ import annotations

import functools
from pathlib import Path

from .._toml import tomllib
from ..config.criteria import criteria_from_list

TABLES = Path(__file__).with_name("tables")


@functools.lru_cache(maxsize=None)
def load_criteria(name: str) -> tuple:
    """The validated criteria of table ``name`` (``"model1_wall"``, ``"model1_roof"``,
    ``"model2_wall"``) as a tuple of :class:`smic.config.criteria.CriterionSpec`."""
    path = TABLES / f"{name}.toml"
    with open(path, "rb") as fh:
        return criteria_from_list(f"{path.name}: criteria", tomllib.load(fh)["criteria"])


def criteria_rows(name: str, kind: str | None = None) -> list[dict]:
    """Table ``name`` as the ``criteria`` list of a config document (``kind`` overrides
    every judged row's HARD/SOFT; REPORT rows, which have no limit, stay REPORT)."""
    rows = [c.to_dict() for c in load_criteria(name)]
    if kind is not None:
        for r in rows:
            if r.get("kind") != "REPORT":
                r["kind"] = kind
    return rows
