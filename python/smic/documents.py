"""Reading config documents: TOML files and parsed dicts that may name a base scenario
(``scenario = "..."``, ``gains = "..."``) or a user model's description (``model_file = "..."``).

This module sits above :mod:`smic.config` (the sections), :mod:`smic.scenarios` (the registry
of named scenarios) and :mod:`smic.compile` (user models are compiled on load), so none of them
needs to know the others.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

from ._toml import load_document
from .compile import compile_model
from .config import DOCUMENT_KEYS, SECTIONS, TOP_LEVEL, Config
from .config.values import _check_keys
from .exceptions import ConfigError
from .scenarios import scenario

__all__ = ["load_config", "config_from_document"]


def load_config(path) -> Config:
    """Load a TOML file.

    The file may name a base scenario (``scenario = "<name>"`` of :func:`smic.list_scenarios`, optionally
    ``gains = "paper_strict"``) and override any of its fields in the sections; without
    ``scenario`` it must give ``model`` and is validated on the defaults.
    """
    raw = load_document(path, "config")
    described = _model_description_keys(raw)
    if described:  # a model description handed over as a config: say so instead of "unknown key"
        keys = ", ".join(described[:3]) + (", ..." if len(described) > 3 else "")
        raise ConfigError(f"{path}: this is a model description ({keys}), not a run config; use "
                          f"`smic compile {path}` (smic.compile_model) or name it in a config: "
                          f'model_file = "{Path(path).name}"')
    return config_from_document(raw, path, base_dir=Path(path).parent)


def _model_description_keys(raw: Mapping) -> list[str]:
    """The keys of ``raw`` that only a model description has, if it has no config-only key."""
    import dataclasses

    from smic_codegen.spec import ModelSpec

    config_keys = {*DOCUMENT_KEYS, *TOP_LEVEL, *SECTIONS}
    description_keys = {f.name for f in dataclasses.fields(ModelSpec)}
    if any(k in config_keys - description_keys for k in raw):
        return []
    return [k for k in raw if k in description_keys - config_keys]


def config_from_document(raw: dict, where="config", base_dir=None) -> Config:
    """A Config from a parsed TOML document: an optional base ``scenario`` (with ``gains``)
    overridden by the document's sections, or a complete config with ``model``.

    A document may also name a user model's description, ``model_file = "robot.toml"``
    (relative to ``base_dir``, the document's folder): it is compiled (or fetched from the
    cache) with :func:`smic.compile_model` and becomes the config's ``model``.

    ``raw`` loses its ``scenario``, ``gains`` and ``model_file`` keys; ``where`` names the
    source in errors.
    """
    # the document keys are resolved here, so they join the did-you-mean list here
    _check_keys("config", raw,
                [*DOCUMENT_KEYS, *TOP_LEVEL, *SECTIONS])
    model_file = raw.pop("model_file", None)
    if model_file is not None:
        if not isinstance(model_file, str):
            raise ConfigError(f"{where}: model_file = {model_file!r}: expected the path of a "
                              "TOML model description (a string)")
        mf = Path(model_file).expanduser()
        if not mf.is_absolute() and base_dir is not None:
            mf = Path(base_dir) / mf
        if not mf.is_file():
            raise ConfigError(f"{where}: model_file = {model_file!r}: no such file ({mf})")
        name = compile_model(mf).name
        if raw.get("model", name) != name:
            raise ConfigError(f"{where}: model = {raw['model']!r} but model_file {model_file!r} "
                              f"describes model {name!r}; give one of them")
        raw["model"] = name

    base_name = raw.pop("scenario", None)
    gains = raw.pop("gains", None)
    for key, v in (("scenario", base_name), ("gains", gains)):
        if v is not None and not isinstance(v, str):
            raise ConfigError(f"{where}: {key} = {v!r}: expected a name (a string)")
    if base_name is None:
        if gains is not None:
            raise ConfigError(f"{where}: 'gains' needs a 'scenario' to apply to")
        return Config.from_dict(raw)
    base = scenario(base_name, **({"gains": gains} if gains else {})).to_dict()
    _deep_merge("", base, raw)
    return Config.from_dict(base)


def _deep_merge(path, base: dict, over: Mapping) -> None:
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(base.get(k), Mapping):
            _deep_merge(f"{path}{k}.", base[k], v)
        else:
            base[k] = v
