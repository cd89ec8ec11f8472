"""Acceptance criteria as data: the ``[[criteria]]`` tables of a config or scenario document.

A criterion names a metric, a comparison and a limit::

    [[criteria]]
    id = "F-1"
    metric = "|F_error|"        # a key of smic.analyze(result), or "<namespace>.<key>" of a
                                # registered metric provider (e.g. "paper.vib_late");
                                # |...| takes the absolute value
    op = "<="                   # "<=", ">=" or "in"
    limit = 0.02                # a number, or [lo, hi] for "in"
    kind = "HARD"               # HARD gates (smic run --strict exits 1), SOFT is reported
                                # with a verdict; REPORT is measured and printed without one
                                # (it takes no op and no limit)
    claim = "contact force settles at F_d = {F_d:g} N"
    unit = "N"                  # optional: the unit of limit and of the reported value

Metrics are in SI units (angles in rad); ``unit`` may name a scaled unit of the metric's SI unit
(``mm``, ``um`` of m; ``deg``, ``mrad`` of rad; ``ms`` of s), which converts the measured value
before the comparison.  ``relative_to = "<metric>"`` makes the limit an offset from that metric's
value (converted to ``unit`` too): ``limit = [-0.1, 0.1]`` about an expected value.  ``claim`` and
``criterion`` may quote metric values as ``{name}`` or ``{name:format}``.

This module validates the declarations; :mod:`smic.analysis.criteria` evaluates them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Mapping

from ..exceptions import ConfigError
from .values import _check_keys, _choice, _number

#: scaled units a criterion may report in: unit -> (SI unit of the metric, factor)
UNIT_SCALES = {"mm": ("m", 1e3), "um": ("m", 1e6), "deg": ("rad", 180.0 / math.pi),
               "mrad": ("rad", 1e3), "ms": ("s", 1e3)}
OPS = ("<=", ">=", "in")
KINDS = ("HARD", "SOFT", "REPORT")


@dataclass(frozen=True)
class CriterionSpec:
    """One declared acceptance criterion (not yet evaluated).

    Attributes
    ----------
    id : str
        Unique within the config, e.g. ``"C1-7a"``.
    metric : str
        Key of :func:`smic.analyze`, or ``"<namespace>.<key>"`` of a metric provider
        registered under the entry-point group ``smic.metrics``; ``"|name|"`` for the
        absolute value.
    op : str
        ``"<="`` (limit is an upper bound), ``">="`` (a lower bound) or ``"in"`` (closed
        interval); ``""`` for a REPORT row.
    limit : float or tuple of float or None
        In ``unit``; a pair ``(lo, hi)`` for ``"in"`` (``hi`` may be ``inf``); None for a
        REPORT row.
    kind : str
        ``"HARD"`` (gates), ``"SOFT"`` (a verdict that never gates) or ``"REPORT"`` (the value
        only, for a claim without a measurable limit).
    claim : str
        The claim being checked (may quote metrics as ``{name:fmt}``).
    criterion : str
        The check in words; default ``"<metric> <op> <limit> <unit>"``.
    paper : str
        The source's value, as text (``"-"`` if none).
    unit : str
        Unit of ``limit`` and of the reported value.
    relative_to : str
        A metric whose value (in ``unit``) is added to both ends of ``limit``; ``""``: none.
    """

    id: str
    metric: str
    op: str
    limit: float | tuple | None
    kind: str = "HARD"
    claim: str = ""
    criterion: str = ""
    paper: str = "-"
    unit: str = ""
    relative_to: str = ""

    @property
    def hard(self) -> bool:
        return self.kind == "HARD"

    @property
    def reported(self) -> bool:
        """A REPORT row: measured, never judged."""
        return self.kind == "REPORT"

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self)}  # plain values: no deep copy
        d["limit"] = list(self.limit) if isinstance(self.limit, tuple) else self.limit
        keep = ("id", "metric") if self.reported else ("id", "metric", "op")
        return {k: v for k, v in d.items() if (v != "" and v is not None) or k in keep}

    @staticmethod
    def from_dict(path: str, d: Mapping) -> "CriterionSpec":
        _check_keys(path, d, FIELDS)
        kind = _choice(f"{path}.kind", d.get("kind", "HARD"), KINDS)
        needed = ("id", "metric") if kind == "REPORT" else ("id", "metric", "op", "limit")
        for key in needed:
            if key not in d:
                raise ConfigError(f"{path}.{key}: missing; a criterion needs id, metric, op "
                                  f"({', '.join(OPS)}) and limit (kind 'REPORT': id and "
                                  "metric only)")
        if kind == "REPORT":
            extra = [k for k in ("op", "limit") if k in d]
            if extra:
                raise ConfigError(f"{path}.{extra[0]} = {d[extra[0]]!r}: a kind 'REPORT' row "
                                  "is reported without a verdict and takes no op or limit; "
                                  "use kind 'SOFT' for a limit that never gates")
        texts = {}
        for key in ("id", "metric", "kind", "claim", "criterion", "paper", "unit", "relative_to"):
            v = d.get(key, "")
            if not isinstance(v, str):
                raise ConfigError(f"{path}.{key} = {v!r}: expected a string")
            texts[key] = v
        if not texts["id"]:
            raise ConfigError(f"{path}.id = '': expected a non-empty id, e.g. 'F-1'")
        metric = texts["metric"].strip()
        bare = metric[1:-1] if len(metric) > 2 and metric[0] == metric[-1] == "|" else metric
        if not bare or not all(part.isidentifier() for part in bare.split(".")):
            raise ConfigError(f"{path}.metric = {metric!r}: expected a metric name such as "
                              "'F_error', 'error_rms.x_e', 'paper.vib_late' or '|F_error|'")
        op = "" if kind == "REPORT" else _choice(f"{path}.op", d["op"], OPS)
        raw = d.get("limit")
        if kind == "REPORT":
            limit = None
        elif op == "in":
            if not isinstance(raw, (list, tuple)) or len(raw) != 2:
                raise ConfigError(f"{path}.limit = {raw!r}: op 'in' needs [lo, hi] (hi may be "
                                  "inf)")
            lo = _number(f"{path}.limit.0", raw[0])
            hi = raw[1] if isinstance(raw[1], float) and math.isinf(raw[1]) else \
                _number(f"{path}.limit.1", raw[1])
            if not lo <= hi:
                raise ConfigError(f"{path}.limit = {list(raw)}: needs lo <= hi")
            limit = (float(lo), float(hi))
        else:
            if isinstance(raw, (list, tuple)):
                raise ConfigError(f"{path}.limit = {raw!r}: op {op!r} takes one number; use "
                                  "op = 'in' for an interval")
            limit = float(_number(f"{path}.limit", raw))
        unit = texts["unit"]
        return CriterionSpec(id=texts["id"], metric=metric, op=op, limit=limit, kind=kind,
                             claim=texts["claim"], criterion=texts["criterion"],
                             paper=texts["paper"] or "-", unit=unit,
                             relative_to=texts["relative_to"])


FIELDS = ("id", "metric", "op", "limit", "kind", "claim", "criterion", "paper", "unit",
          "relative_to")


def criteria_from_list(path: str, rows) -> tuple:
    """Validate the ``criteria`` array of a document into a tuple of :class:`CriterionSpec`."""
    if isinstance(rows, Mapping) or not isinstance(rows, (list, tuple)):
        raise ConfigError(f"{path} = {rows!r}: expected an array of tables ([[criteria]])")
    out, seen = [], set()
    for i, row in enumerate(rows):
        if isinstance(row, CriterionSpec):
            spec = row
        elif isinstance(row, Mapping):
            spec = CriterionSpec.from_dict(f"{path}.{i}", row)
        else:
            raise ConfigError(f"{path}.{i} = {row!r}: expected a table (id, metric, op, limit)")
        if spec.id in seen:
            raise ConfigError(f"{path}.{i}.id = {spec.id!r}: duplicate id (ids must be unique)")
        seen.add(spec.id)
        out.append(spec)
    return tuple(out)
