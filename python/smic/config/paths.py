"""Dotted paths into the nested-dict form of a config (``"sim.dt"``, ``"task.reference.0.velocity"``)."""

from __future__ import annotations

from typing import Any

from ..exceptions import ConfigError
from .values import _suggest

#: the sections of a config, in document order
SECTIONS = ("plant", "controller", "task", "environment", "sim", "analysis")
#: the top-level keys a config document may hold besides the sections
TOP_LEVEL = ("model", "name", "figures", "criteria")
#: the keys of a config document that :mod:`smic.documents` resolves before validation (a base
#: scenario and its gain set, a user model's description)
DOCUMENT_KEYS = ("scenario", "gains", "model_file")


def _set_path(d: dict, path: str, value) -> None:
    if not isinstance(path, str) or not path:
        raise ConfigError(f"{path!r}: expected a dotted path such as 'sim.dt'")
    parts = path.split(".")
    if parts[0] not in (*TOP_LEVEL, *SECTIONS):
        raise ConfigError(f"{path}: unknown section {parts[0]!r}{_suggest(parts[0], SECTIONS)}; "
                          f"sections: {', '.join(SECTIONS)}")
    cur: Any = d
    for i, part in enumerate(parts[:-1]):
        if isinstance(cur, list):
            if not part.isdigit() or int(part) >= len(cur):
                raise ConfigError(f"{path}: {'.'.join(parts[:i])} has {len(cur)} rows; index "
                                  f"{part!r} is invalid")
            cur = cur[int(part)]
        elif isinstance(cur, dict):
            if part not in cur:
                cur[part] = {}
            cur = cur[part]
        else:
            raise ConfigError(f"{path}: {'.'.join(parts[:i])} = {cur!r} is a value, not a table")
    last = parts[-1]
    if isinstance(cur, list):
        if not last.isdigit() or int(last) >= len(cur):
            raise ConfigError(f"{path}: index {last!r} is invalid (length {len(cur)})")
        cur[int(last)] = value
    elif isinstance(cur, dict):
        cur[last] = value  # unknown keys are reported by from_dict with a suggestion
    else:
        raise ConfigError(f"{path}: {'.'.join(parts[:-1])} = {cur!r} is a value, not a table")


def touches(path: str, reads) -> bool:
    """Can a change at dotted ``path`` change something one of the dotted paths ``reads``
    covers?  (``"plant.<parameter>"`` touches ``"plant"``; ``"controller"`` touches
    ``"controller.model"``; ``"sim.dt"`` does not touch ``"sim.q0"``.)"""
    return any(path == r or path.startswith(r + ".") or r.startswith(path + ".") for r in reads)
