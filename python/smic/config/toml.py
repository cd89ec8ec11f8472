"""Writing a config as TOML (:func:`smic.load_config` reads it back to an equal config)."""

from __future__ import annotations

from typing import Mapping

from smic_codegen.spec import toml_string

from .paths import SECTIONS


def to_toml(cfg) -> str:
    """Serialise a Config as TOML (``load_config`` reads it back to an equal Config)."""
    return toml_of_dict(cfg.to_dict())


def toml_of_dict(d: Mapping) -> str:
    """``to_toml`` of the config whose :meth:`~smic.Config.to_dict` is ``d``."""
    lines = [f"model = {_toml_value(d['model'])}", f"name = {_toml_value(d['name'])}"]
    if d.get("figures"):
        lines.append(f"figures = {_toml_value(d['figures'])}")

    def table(prefix, t):
        scalars = {k: v for k, v in t.items() if not isinstance(v, Mapping)}
        subs = {k: v for k, v in t.items() if isinstance(v, Mapping)}
        lines.append("")
        lines.append(f"[{prefix}]")
        for k, v in scalars.items():
            if isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
                lines.append(f"{k} = [")
                for row in v:
                    inner = ", ".join(f"{rk} = {_toml_value(rv)}" for rk, rv in row.items())
                    lines.append(f"  {{ {inner} }},")
                lines.append("]")
            else:
                lines.append(f"{k} = {_toml_value(v)}")
        for k, v in subs.items():
            table(f"{prefix}.{k}", v)

    for s in SECTIONS:
        table(s, d[s])
    for row in d.get("criteria", ()):
        lines += ["", "[[criteria]]"] + [f"{k} = {_toml_value(v)}" for k, v in row.items()]
    return "\n".join(lines) + "\n"


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} to TOML")
