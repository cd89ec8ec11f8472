"""Extension points: named scenarios, metric providers and figure sets contributed by packages.

The library knows roles, never a particular robot; what is specific to one robot or one paper
(its scenarios, its acceptance metrics, its figure layouts) lives in a package that registers it
under an entry-point group in its ``pyproject.toml``::

    [project.entry-points."smic.scenarios"]
    paper = "smic.paper.scenarios:SCENARIOS"      # a sequence of smic.scenarios.Scenario
    [project.entry-points."smic.metrics"]
    paper = "smic.paper.metrics:provide"          # result -> {key: value}; "paper.<key>"
    [project.entry-points."smic.figures"]
    paper.model1 = "smic.paper.figures_model1:plot_model1"   # (result, out) -> [paths]

smic's own paper package is registered this way, so the library imports nothing of it (the
layers in ``pyproject.toml`` are checked by import-linter).  Code may also register at run time
with :func:`register`.
"""

from __future__ import annotations

import functools
from importlib import metadata
from typing import Any, Callable

from .exceptions import ConfigError

#: kind -> entry-point group
GROUPS = {"scenarios": "smic.scenarios", "metrics": "smic.metrics", "figures": "smic.figures"}
_RUNTIME: dict[str, dict[str, Any]] = {kind: {} for kind in GROUPS}


def _group(kind: str) -> str:
    try:
        return GROUPS[kind]
    except KeyError:
        raise ValueError(f"unknown plugin kind {kind!r}; kinds: {', '.join(GROUPS)}") from None


@functools.lru_cache(maxsize=None)
def _entry_points(group: str) -> dict:
    return {ep.name: ep for ep in metadata.entry_points(group=group)}


def names(kind: str) -> list[str]:
    """Names registered for ``kind`` ("scenarios", "metrics" or "figures"), sorted."""
    return sorted(set(_entry_points(_group(kind))) | set(_RUNTIME[kind]))


def register(kind: str, name: str, obj: Any) -> None:
    """Register ``obj`` under ``name`` for this process (wins over an entry point of that name)."""
    _group(kind)
    if not isinstance(name, str) or not name:
        raise ValueError(f"plugin name {name!r}: expected a non-empty string")
    _RUNTIME[kind][name] = obj


@functools.lru_cache(maxsize=None)
def _load_entry(group: str, name: str) -> Any:
    return _entry_points(group)[name].load()


def load(kind: str, name: str, what: str = "") -> Any:
    """The object registered as ``name`` for ``kind``.

    Raises
    ------
    ConfigError
        If nothing has that name; the message names ``what`` (the field that asked) and lists
        the registered names.
    """
    group = _group(kind)
    if name in _RUNTIME[kind]:
        return _RUNTIME[kind][name]
    if name in _entry_points(group):
        return _load_entry(group, name)
    known = names(kind)
    import difflib

    close = difflib.get_close_matches(str(name), known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ConfigError(f"{what or kind} = {name!r}: not registered{hint}; registered "
                      f"{kind}: {', '.join(known) or '(none)'} (entry-point group {group!r})")


def load_all(kind: str) -> dict[str, Callable]:
    """Every registered object of ``kind``, by name."""
    return {n: load(kind, n) for n in names(kind)}
