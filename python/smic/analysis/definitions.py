"""THE table of run metrics, by role.

Every metric of a run is a *kind* of :data:`METRIC_KINDS`, either about the run as a whole
(role ``"run"``: one value, named like the kind) or about each member of a role (``"task_row"``,
``"flexible"``, ``"actuated"``: one value per task row / flexible coordinate / actuated
coordinate, named ``<kind>.<member>``).  Everything else is derived from this table: the metric
names of a model (:func:`metric_names`), their units from the manifest (:func:`metric_units`),
the columns of a sweep, the table in ``docs/sweeps.md`` (:func:`markdown_table`).  The C++ online
metrics (``cpp/include/smic/online_metrics.hpp``) compute the same kinds in the same order; the
check at import (:func:`check_core_kinds`) makes a mismatch an ImportError.

Symbols of the definitions: ``F_n`` the contact normal force (channel ``f.contact``), ``F_d`` the
desired force magnitude ``|task.F_d|`` (Euclidean norm of the config's vector), ``t_c`` the
contact time, ``t_end`` the time of the last sample, ``e_r`` the task error of row ``r``
(wrapped for angle rows), ``d_c = q_c - qs_c`` the deflection of flexible coordinate ``c`` from
its quasi-static value, ``t0 = t_c`` if the run makes contact and else the first sample, ``u_a``
the input of actuated coordinate ``a``, ``s`` the sliding variables; ``tail``, ``force_band``,
``contact_grace`` and the band ``b_c`` come from the config's ``[analysis]`` section.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

#: roles a kind can be about, with the Model attribute that lists the members of each
ROLE_MEMBERS: Mapping[str, str | None] = {
    "run": None,
    "task_row": "task_rows",
    "flexible": "flexible",
    "actuated": "actuated",
}


@dataclass(frozen=True)
class MetricKind:
    """One metric definition.

    Attributes
    ----------
    name : str
        Kind name; the metric is named ``name`` (role ``"run"``) or ``name.<member>``.
    role : str
        A key of :data:`ROLE_MEMBERS`.
    unit : str
        Unit rule, a key of :data:`UNIT_RULES` (resolved against the model's manifest).
    needs_end : bool
        NaN unless the run reached its last step (a failed or cancelled run).
    definition : str
        One line, in the symbols of the module docstring.
    """

    name: str
    role: str
    unit: str
    needs_end: bool
    definition: str


#: the metric kinds in output order (= the C++ order, checked at import)
METRIC_KINDS: tuple[MetricKind, ...] = (
    MetricKind("error_final", "task_row", "row", True, "e_r at the last sample (signed)"),
    MetricKind("error_rms", "task_row", "row", False, "RMS of e_r over all samples"),
    MetricKind("error_max", "task_row", "row", False, "max of |e_r| over all samples"),
    MetricKind("t_contact", "run", "time", False,
               "time of the first sample with F_n > 0; NaN: no contact"),
    MetricKind("F_final", "run", "force", True, "mean of F_n over t >= t_end - tail"),
    MetricKind("F_error", "run", "force", True, "F_final - F_d"),
    MetricKind("F_error_rms", "run", "force", False,
               "RMS of F_n - F_d over t >= t_c; NaN: no contact"),
    MetricKind("F_peak", "run", "force", False, "max of F_n over all samples"),
    MetricKind("F_settling_time", "run", "time", True,
               "last exit of F_n from |F_n - F_d| <= force_band F_d (interpolated) minus t_c; "
               "0: never outside, inf: outside at the end, NaN: no contact"),
    MetricKind("contact_lost_time", "run", "time", False,
               "number of samples with t > t_c + contact_grace and F_n <= 0, times the sample "
               "spacing dt record_every; NaN: no contact"),
    MetricKind("deflection_peak", "flexible", "coordinate", False,
               "max of |d_c| over t >= t0"),
    MetricKind("deflection_peak_time", "flexible", "time", False,
               "time of deflection_peak (the first sample of the maximum)"),
    MetricKind("deflection_settling_time", "flexible", "time", True,
               "last exit of |d_c| from the band b_c (interpolated) minus t0; 0: never "
               "outside, inf: outside at the end"),
    MetricKind("control_effort", "run", "effort", False,
               "trapezoidal integral over the samples of sum_a u_a^2"),
    MetricKind("control_variation", "run", "inputs", False,
               "sum over samples i and inputs a of |u_a(t_i) - u_a(t_i-1)| (chattering)"),
    MetricKind("u_peak", "actuated", "input", False, "max of |u_a| over all samples"),
    MetricKind("s_max", "run", "sliding", False, "max over samples and rows of |s|"),
)

KINDS: Mapping[str, MetricKind] = {k.name: k for k in METRIC_KINDS}


def _one_or_list(units) -> str:
    """One unit if all agree, else the distinct units in order, comma separated."""
    distinct = list(dict.fromkeys(units))
    return distinct[0] if len(distinct) == 1 else ", ".join(distinct)


def _effort_unit(units) -> str:
    distinct = list(dict.fromkeys(units))
    if len(distinct) == 1:
        return f"{distinct[0]}^2*s"
    return "sum of (" + ", ".join(f"[{u}]" for u in distinct) + ")^2*s"


#: unit rule -> unit(model roles, member) (member is None for role "run")
UNIT_RULES: Mapping[str, Callable[["_Units", str | None], str]] = {
    "row": lambda u, m: u.task_row[m],
    "coordinate": lambda u, m: u.flexible[m],
    "input": lambda u, m: u.actuated[m],
    "time": lambda u, m: "s",
    "force": lambda u, m: u.force,
    "effort": lambda u, m: _effort_unit(u.actuated.values()),
    "inputs": lambda u, m: _one_or_list(u.actuated.values()),
    "sliding": lambda u, m: _one_or_list(u.sliding),
}


@dataclass(frozen=True)
class _Units:
    """Units of a model's role members, from its manifest."""

    task_row: Mapping[str, str]
    flexible: Mapping[str, str]
    actuated: Mapping[str, str]
    force: str
    sliding: tuple

    @staticmethod
    def of(model) -> "_Units":
        from .channels import role_channels

        roles = model.roles
        ch = role_channels(model)
        ch_unit = dict(zip(model.channels, model.channel_units))
        return _Units(
            task_row={r["name"]: r["unit"] for r in roles["task_rows"]},
            flexible={f["coordinate"]: f["unit"] for f in roles["flexible"]},
            actuated={a: ch_unit[c] for a, c in zip(model.actuated, ch.input)},
            force=ch_unit[ch.force] if ch.force else "N",
            sliding=tuple(ch_unit[c] for c in ch.sliding),
        )


def members(model, role: str) -> tuple[str, ...]:
    """Members of ``role`` in ``model`` (``("",)`` for role ``"run"``: one value)."""
    attr = ROLE_MEMBERS[role]
    return ("",) if attr is None else tuple(getattr(model, attr))


def metric_name(kind: MetricKind, member: str) -> str:
    """``kind.name`` for role ``"run"``, else ``<kind>.<member>``."""
    return kind.name if kind.role == "run" else f"{kind.name}.{member}"


def metric_layout(model) -> tuple[tuple[str, MetricKind, str], ...]:
    """(metric name, kind, member) of every metric of ``model``, in output order.

    Parameters
    ----------
    model : smic.Model

    Returns
    -------
    tuple of (str, MetricKind, str)
        The kinds of :data:`METRIC_KINDS` in order, each expanded over its role's members
        (member ``""`` for role ``"run"``); the C++ output row has this order.
    """
    return tuple((metric_name(k, m), k, m) for k in METRIC_KINDS for m in members(model, k.role))


def metric_names(model) -> tuple[str, ...]:
    """Names of the metrics of ``model`` in output order (the sweep's metric columns)."""
    return tuple(name for name, _, _ in metric_layout(model))


def metric_units(model) -> dict[str, str]:
    """``{metric name: unit}`` for ``model``, the units from its manifest."""
    u = _Units.of(model)
    return {name: UNIT_RULES[k.unit](u, m or None) for name, k, m in metric_layout(model)}


def metric_definitions(model) -> dict[str, str]:
    """``{metric name: one-line definition}`` for ``model``."""
    return {name: k.definition for name, k, _ in metric_layout(model)}


def markdown_table() -> str:
    """The metric table as Markdown (``docs/sweeps.md`` carries exactly this text).

    Returns
    -------
    str
        One row per kind: the column name pattern, the unit rule in words and the definition.
    """
    pattern = {"run": "{}", "task_row": "{}.<row>", "flexible": "{}.<coordinate>",
               "actuated": "{}.<actuated>"}
    unit_words = {"row": "the row's unit", "coordinate": "the coordinate's unit",
                  "input": "the input's unit", "time": "s", "force": "N",
                  "effort": "(input unit)^2 s", "inputs": "the inputs' unit",
                  "sliding": "the sliding variables' unit"}
    lines = ["| column | unit | definition |", "|---|---|---|"]
    for k in METRIC_KINDS:
        end = " (NaN if the run did not reach its end)" if k.needs_end else ""
        cell = k.definition.replace("|", "\\|")  # a bare | would end the Markdown cell
        lines.append(f"| `{pattern[k.role].format(k.name)}` | {unit_words[k.unit]} | "
                     f"{cell}{end} |")
    return "\n".join(lines)


def check_core_kinds(core_kinds) -> None:
    """Raise ImportError unless the C++ kinds (name, role, needs_end) equal the table's.

    Parameters
    ----------
    core_kinds : sequence of (str, str, bool)
        ``smic._core.METRIC_KINDS``.
    """
    ours = tuple((k.name, k.role, k.needs_end) for k in METRIC_KINDS)
    theirs = tuple((str(n), str(r), bool(e)) for n, r, e in core_kinds)
    if ours != theirs:
        raise ImportError(f"smic._core metric kinds {theirs} do not match "
                          f"smic.analysis.definitions {ours}; rebuild smic")
