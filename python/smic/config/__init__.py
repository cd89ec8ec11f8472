"""Validated, immutable simulation configurations.

A :class:`Config` has the sections ``plant`` (physical parameters by the model's names),
``controller``, ``task``, ``environment`` and ``sim``.  Every field has a dotted path
(``"plant.<parameter>"``, ``"controller.k_s"``, ``"task.reference.0.velocity"``, ``"sim.dt"``) that
:meth:`Config.replace`, :func:`smic.simulate` overrides and sweeps use.  Every bad value raises
:class:`~smic.ConfigError` naming the field, the value and what is allowed.

Modules: :mod:`~smic.config.values` (the value checkers), :mod:`~smic.config.paths` (dotted
paths), :mod:`~smic.config.sections` (the dataclasses), :mod:`~smic.config.toml` (writing TOML).
Reading documents (base scenarios, model files) is :mod:`smic.documents`, one layer up.
"""

from smic_codegen.spec import toml_string

from ..exceptions import ConfigError
from .paths import DOCUMENT_KEYS, SECTIONS, TOP_LEVEL
from .sections import (MAX_RECORD_BYTES, MAX_STATE_BOUND, MAX_STEPS, Config, ControllerConfig,
                       EnvironmentConfig, ReferenceRow, RoadConfig, SimConfig, SurfaceConfig,
                       TaskConfig, check_inertia)
from .toml import to_toml

__all__ = ["Config", "ConfigError", "ControllerConfig", "DOCUMENT_KEYS", "EnvironmentConfig",
           "ReferenceRow", "RoadConfig", "SECTIONS", "SimConfig", "SurfaceConfig", "TaskConfig", "TOP_LEVEL",
           "check_inertia", "to_toml", "toml_string", "MAX_RECORD_BYTES", "MAX_STATE_BOUND",
           "MAX_STEPS"]
