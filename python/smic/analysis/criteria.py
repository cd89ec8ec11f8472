"""Evaluating declared acceptance criteria on a run's metrics; the table and JSON forms.

A criterion (:class:`smic.config.criteria.CriterionSpec`, the ``[[criteria]]`` of a config)
names a metric: a key of :func:`smic.analyze`, or ``"<namespace>.<key>"`` of a metric provider
registered under the entry-point group ``smic.metrics`` (``smic.plugins``).  :func:`evaluate`
compares each with its limit and returns :class:`Criterion` rows; a NaN measurement fails, it
never raises.  A ``kind = "REPORT"`` row is measured and shown without a limit or a verdict.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass
from typing import Any, Callable, Mapping, Sequence

from ..config.criteria import UNIT_SCALES, CriterionSpec
from ..exceptions import ConfigError
from ..plugins import load as _load_plugin
from ..plugins import names as _plugin_names

__all__ = ["Criterion", "evaluate", "evaluate_on", "resolve_metric", "format_table",
           "to_jsonable", "hard_failures", "verdict_kind", "verdict_text"]


@dataclass(frozen=True)
class Criterion:
    """One acceptance criterion, evaluated.

    Attributes
    ----------
    id : str
        E.g. ``"C1-7a"``. Sub-parts of a row carry a letter; ``"s"`` marks the SOFT part of a
        row whose main part is HARD (``"C1-3s"``).
    statement : str
        The claim.
    criterion : str
        The check, in words.
    measured : float
        Measured value in ``unit``; NaN if it cannot be computed (e.g. no contact).
    limit : float or tuple of float or None
        A float is an upper bound (pass iff ``measured <= limit``); a tuple ``(lo, hi)`` is a
        closed interval (pass iff ``lo <= measured <= hi``, ``hi`` may be ``inf``); None for a
        row reported without a verdict (kind REPORT).
    passed : bool or None
        Whether the check holds. Always False for a NaN measurement; None without a limit.
    hard : bool
        True for HARD (gating) criteria, False for SOFT (reported) ones.
    paper : str
        The source's value, as text.
    unit : str
        Unit of ``measured`` and ``limit``.
    """

    id: str
    statement: str
    criterion: str
    measured: float
    limit: float | tuple[float, float] | None
    passed: bool | None
    hard: bool
    paper: str
    unit: str


def check(measured: float, limit: float | tuple[float, float]) -> bool:
    """Whether ``measured`` satisfies ``limit`` (an upper bound or a closed interval); NaN never does."""
    m = float(measured)
    if math.isnan(m):
        return False
    if isinstance(limit, tuple):
        lo, hi = limit
        return bool(lo <= m <= hi)
    return bool(m <= limit)


def make(id: str, statement: str, criterion: str, measured: float,
         limit: float | tuple[float, float] | None, hard: bool, paper: str,
         unit: str) -> Criterion:
    """An evaluated :class:`Criterion` (the verdict computed here; none for ``limit=None``)."""
    measured = float(measured)
    if limit is None:
        if hard:
            raise ValueError(f"criterion {id}: a HARD criterion needs a limit")
        return Criterion(id, statement, criterion, measured, None, None, False, paper, unit)
    limit = (float(limit[0]), float(limit[1])) if isinstance(limit, tuple) else float(limit)
    return Criterion(id, statement, criterion, measured, limit, check(measured, limit), hard,
                     paper, unit)


# ----------------------------------------------------------------------------------------------
# metric names


def resolve_metric(name: str, metrics: Mapping[str, Any],
                   providers: Mapping[str, Callable[[], Mapping]] | None = None) -> float:
    """The value of a criterion's metric.

    Parameters
    ----------
    name : str
        ``"key"`` (of ``metrics``), ``"namespace.key"`` (of a provider's dict) or ``"|...|"``.
    metrics : mapping
        The run's metrics (:func:`smic.analyze`).
    providers : mapping, optional
        ``namespace -> zero-argument callable`` returning that namespace's metrics (called at
        most once, by :func:`evaluate_on`).

    Raises
    ------
    ConfigError
        Unknown metric: the message lists the known names (close matches first).
    """
    absolute = len(name) > 2 and name[0] == name[-1] == "|"
    key = name[1:-1] if absolute else name
    if key in metrics:
        value = metrics[key]
    else:
        ns, _, rest = key.partition(".")
        table = None
        if providers is not None and ns in providers and rest:
            table = providers[ns]()
        if table is None or rest not in table:
            import difflib

            known = list(metrics) + ([f"{ns}.{k}" for k in table] if table is not None else [])
            close = difflib.get_close_matches(key, known, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"criteria: metric {name!r} is not a metric of this run{hint}; "
                              f"known: {', '.join(sorted(known))}; namespaces of registered "
                              f"metric providers: {', '.join(_plugin_names('metrics')) or '-'}")
        value = table[rest]
    value = float(value) if value is not None else math.nan
    return abs(value) if absolute else value


def _scale(unit: str) -> float:
    return UNIT_SCALES[unit][1] if unit in UNIT_SCALES else 1.0


_FIELD = re.compile(r"\{([A-Za-z_][\w.]*)(:[^{}]*)?\}")


def _fill(text: str, lookup: Callable[[str], float]) -> str:
    """``text`` with ``{name}`` / ``{name:fmt}`` replaced by metric values."""

    def sub(m):
        v = lookup(m.group(1))
        return format(v, m.group(2)[1:] if m.group(2) else "g")

    return _FIELD.sub(sub, text)


def _default_text(spec: CriterionSpec) -> str:
    if spec.reported:
        return f"{spec.metric} {spec.unit} (reported, no verdict)".rstrip()
    if spec.op == "in":
        lo, hi = spec.limit
        return f"{spec.metric} in [{lo:g}, {hi:g}] {spec.unit}".rstrip()
    return f"{spec.metric} {spec.op} {spec.limit:g} {spec.unit}".rstrip()


def evaluate(specs: Sequence[CriterionSpec], metrics: Mapping[str, Any],
             providers: Mapping[str, Callable[[], Mapping]] | None = None) -> list[Criterion]:
    """Evaluate declared criteria on a run's metrics.

    Parameters
    ----------
    specs : sequence of CriterionSpec
    metrics : mapping
        ``{name: value}`` in SI units (:func:`smic.analyze`).
    providers : mapping, optional
        Namespaced metric providers, see :func:`resolve_metric`.

    Returns
    -------
    list of Criterion
        In the order of ``specs``; ``measured`` and ``limit`` in each spec's ``unit``.
    """
    out = []
    for spec in specs:
        k = _scale(spec.unit)

        def lookup(name, _k=k):
            return resolve_metric(name, metrics, providers)

        measured = lookup(spec.metric) * k
        if spec.reported:
            limit = None
        elif spec.op == "in":
            limit = spec.limit
        elif spec.op == "<=":
            limit = spec.limit
        else:  # ">=": the closed interval [limit, inf]
            limit = (spec.limit, math.inf)
        if spec.relative_to and limit is not None:
            center = lookup(spec.relative_to) * k
            limit = ((center + limit[0], center + limit[1]) if isinstance(limit, tuple)
                     else center + limit)
        out.append(make(spec.id, _fill(spec.claim, lookup),
                        _fill(spec.criterion, lookup) or _default_text(spec), measured, limit,
                        spec.hard, _fill(spec.paper, lookup), spec.unit))
    return out


class _Unmeasurable(dict):
    """A provider's metrics where the provider could not measure the run: every key is NaN
    (so its criteria fail, as a NaN measurement does), ``reason`` says why."""

    def __init__(self, reason: str):
        super().__init__()
        self.reason = reason

    def __contains__(self, key) -> bool:
        return True

    def __getitem__(self, key) -> float:
        return math.nan


def evaluate_on(result, specs: Sequence[CriterionSpec] | None = None,
                metrics: Mapping[str, Any] | None = None) -> list[Criterion]:
    """Evaluate criteria (default: the run's own ``result.config.criteria``) on a result.

    ``metrics`` defaults to :func:`smic.analyze` of the result; namespaced metrics come from
    the registered providers, each called at most once.
    """
    from .analyze import analyze

    specs = tuple(result.config.criteria if specs is None else specs)
    if metrics is None:
        metrics = analyze(result)
    cache: dict[str, Mapping] = {}

    def provider(ns):
        def get():
            if ns not in cache:
                fn = _load_plugin("metrics", ns, "criteria.metric")
                try:
                    cache[ns] = fn(result)
                except ValueError as exc:  # e.g. too few samples: its criteria measure NaN
                    cache[ns] = _Unmeasurable(f"{ns}: {exc}")
            return cache[ns]
        return get

    providers = {ns: provider(ns) for ns in _plugin_names("metrics")}
    return evaluate(specs, metrics, providers)


def verdict_kind(c: Criterion) -> str:
    """``"HARD"``, ``"SOFT"`` or ``"REPORT"`` (no verdict) of an evaluated criterion."""
    return "HARD" if c.hard else "REPORT" if c.passed is None else "SOFT"


def verdict_text(c: Criterion) -> str:
    """``"PASS"``, ``"FAIL"`` or ``"-"`` (a row reported without a verdict)."""
    return "-" if c.passed is None else "PASS" if c.passed else "FAIL"


def hard_failures(criteria: Sequence[Criterion]) -> list[Criterion]:
    """The HARD criteria that did not pass."""
    return [c for c in criteria if c.hard and not c.passed]


# ----------------------------------------------------------------------------------------------
# output


def _fmt_num(x: float) -> str:
    if isinstance(x, float) and math.isnan(x):
        return "nan"
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    ax = abs(x)
    if ax != 0 and (ax < 1e-3 or ax >= 1e4):
        return f"{x:.3e}"
    return f"{x:.4f}"


def _fmt_limit(c: Criterion) -> str:
    if c.limit is None:
        return "-"
    if isinstance(c.limit, tuple):
        return f"[{_fmt_num(c.limit[0])}, {_fmt_num(c.limit[1])}]"
    return f"<= {_fmt_num(c.limit)}"


def format_table(criteria: Sequence[Criterion]) -> str:
    """Plain-text table of evaluated criteria.

    Returns
    -------
    str
        One header line, a rule, one line per criterion (id, HARD/SOFT/REPORT, measured, limit,
        unit, source value, PASS/FAIL, or "-" for a REPORT row, criterion text) and a closing
        count line ``"P/N criteria met; F not met (H HARD)"`` (N counts the judged rows; ``"; R
        reported"`` follows when some rows have no verdict).
    """
    head = ("id", "kind", "measured", "limit", "unit", "paper", "result", "criterion")
    rows = [(c.id, verdict_kind(c), _fmt_num(c.measured), _fmt_limit(c), c.unit, c.paper,
             verdict_text(c), c.criterion) for c in criteria]
    widths = [max([len(h)] + [len(row[i]) for row in rows]) for i, h in enumerate(head)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(cell.ljust(w) for cell, w in zip(cells, widths)).rstrip()

    out = [line(head), line(["-" * w for w in widths])]
    out += [line(row) for row in rows]
    judged = [c for c in criteria if c.passed is not None]
    n_pass = sum(bool(c.passed) for c in judged)
    n_hard_fail = len(hard_failures(criteria))
    n_reported = len(criteria) - len(judged)
    # worded so that it cannot be mistaken for a test runner's "N passed, N failed" line
    out.append(f"{n_pass}/{len(judged)} criteria met; {len(judged) - n_pass} not met"
               f" ({n_hard_fail} HARD)" + (f"; {n_reported} reported" if n_reported else ""))
    return "\n".join(out)


def _json_float(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def to_jsonable(criteria: Sequence[Criterion]) -> list[dict[str, Any]]:
    """Criteria as plain dicts that :func:`json.dumps` accepts (strict JSON).

    Non-finite floats (NaN, +-inf) become ``None``; ``passed`` still tells the verdict.
    """
    out = []
    for c in criteria:
        d = asdict(c)
        d["measured"] = _json_float(c.measured)
        d["limit"] = (None if c.limit is None else [_json_float(v) for v in c.limit]
                      if isinstance(c.limit, tuple) else _json_float(c.limit))
        d["passed"] = None if c.passed is None else bool(c.passed)
        d["hard"] = bool(c.hard)
        out.append(d)
    json.dumps(out, allow_nan=False)  # guard: must serialise
    return out
