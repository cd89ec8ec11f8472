"""The configuration reference, derived from the code that validates a config.

Every field of a section is a dataclass field (:mod:`smic.config.sections`) with its meaning in
the class's ``Attributes`` docstring, and is validated by a checker of
:mod:`smic.config.values` that knows its unit, bounds or choices.  :func:`config_reference`
validates a config that gives nothing but the model under :func:`~smic.config.values.recording`,
so each row's default, unit and bounds are the ones the checkers apply — there is no second
table to keep in step.  The reference site renders it (``docs/reference/config``).
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from dataclasses import dataclass

from .sections import (AnalysisConfig, Config, ControllerConfig, EnvironmentConfig,
                       ReferenceRow, RoadConfig, SimConfig, SurfaceConfig, TaskConfig)
from .values import recording

__all__ = ["FieldDoc", "config_reference", "attribute_docs"]

#: each documented table: its dotted prefix and its dataclass (a list's rows use ``<i>``)
TABLES = (
    ("controller", ControllerConfig),
    ("task", TaskConfig),
    ("task.reference.<i>", ReferenceRow),
    ("environment", EnvironmentConfig),
    ("environment.surface", SurfaceConfig),
    ("environment.road", RoadConfig),
    ("sim", SimConfig),
    ("analysis", AnalysisConfig),
)


@dataclass(frozen=True)
class FieldDoc:
    """One row of the reference.

    Attributes
    ----------
    path : str
        Dotted path (``"sim.dt"``; ``<i>`` stands for a row index).
    type : str
        The docstring's type (``float``, ``vector (m,)``, ``"rk4" | "heun" | ...``).
    default : object
        What a config that does not give the field gets (a number for a vector or matrix is
        every entry or times the identity).
    unit : str
        SI unit ("" where the field has none or the model decides).
    allowed : str
        Bounds or choices as the checker enforces them ("" where any value of the type is).
    meaning : str
        The docstring's description.
    """

    path: str
    type: str
    default: object
    unit: str
    allowed: str
    meaning: str


def attribute_docs(cls) -> dict[str, tuple[str, str]]:
    """``{field: (type, description)}`` from the ``Attributes`` section of ``cls``'s docstring.

    Accepts numpydoc entries (``name : type`` and an indented description, several names
    separated by commas) and the one-line form ``name : type   description`` (two or more
    spaces before the description).
    """
    doc = inspect.getdoc(cls) or ""
    m = re.search(r"^Attributes\n-+\n(.*?)(?=^\S[^\n]*\n-+\n|\Z)", doc, re.M | re.S)
    out: dict[str, tuple[str, str]] = {}
    if not m:
        return out
    names, typ, desc = [], "", []

    def flush():
        for n in names:
            out[n] = (typ, " ".join(desc).strip())

    for line in m.group(1).splitlines():
        head = re.fullmatch(r"^([A-Za-z_][\w, ]*?) : (.*)$", line)
        if head and not line.startswith(" "):
            flush()
            names = [n.strip() for n in head.group(1).split(",")]
            typ, _, rest = head.group(2).partition("  ")  # the one-line form
            typ, desc = typ.strip(), [rest.strip()] if rest.strip() else []
        elif line.strip():
            desc.append(line.strip())
    flush()
    return out


def _allowed(rule: dict) -> str:
    kind = rule["kind"]
    if kind == "choice":
        return " | ".join(f'"{o}"' for o in rule["options"])
    if kind == "bool":
        return "true | false"
    if kind == "matrix":
        return {"spd": "symmetric positive definite", "psd": "symmetric positive semidefinite",
                "invertible": "invertible"}.get(rule.get("matrix"), "")
    parts = []
    if rule.get("minimum") is not None:
        every = "every entry " if kind == "vector" else ""
        parts.append(f"{every}{'>' if rule.get('strict') else '>='} {rule['minimum']:g}")
    if rule.get("maximum") is not None:
        parts.append(f"<= {rule['maximum']:g}")
    return ", ".join(parts)


def _generic(path: str) -> str:
    return re.sub(r"\.reference\.\d+\.", ".reference.<i>.", path)


def config_reference(model: str) -> list[FieldDoc]:
    """The rows of the configuration reference, section by section.

    Parameters
    ----------
    model : str
        A registered model; it decides only the shapes (``m`` task rows, ``nq`` coordinates)
        and the plant parameters, which the model's own page lists.

    Returns
    -------
    list of FieldDoc
        One row per field of every table in :data:`TABLES`, in the dataclasses' order.

    Raises
    ------
    ValueError
        A field without a description in its class's ``Attributes`` docstring (the reference
        must not have blank rows).
    """
    # a surface that is explicitly off: every surface field is checked on its default
    doc = {"model": model, "environment": {"surface": {"enabled": False}}}
    with recording() as rows:
        Config.from_dict(doc)
    checked = {}
    for path, value, rule in rows:
        checked.setdefault(_generic(path), (value, rule))
    out = []
    for prefix, cls in TABLES:
        docs = attribute_docs(cls)
        for f in dataclasses.fields(cls):
            path = f"{prefix}.{f.name}"
            if f.name not in docs or not docs[f.name][1]:
                raise ValueError(f"{cls.__name__}.{f.name}: no description in the class's "
                                 "Attributes docstring")
            typ, meaning = docs[f.name]
            value, rule = checked.get(path, (None, None))
            if rule is None:  # a table or a list the checkers only see when given
                default = f.default if f.default is not dataclasses.MISSING else None
                if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
                    default = dict(f.default_factory())
                value, rule = default, {"kind": "table"}
            out.append(FieldDoc(path, typ, value, rule.get("unit", ""), _allowed(rule), meaning))
    return out

