"""smic: sliding mode impedance control of flexible-base mobile manipulators.

Quick start::

    import smic
    smic.list_scenarios()                      # the registered scenarios
    r = smic.simulate(smic.scenario(smic.list_scenarios()[0]))
    r["f.contact"], r.success, r.message
"""

from ._version import __version__

from .compile import CompileError, cache_dir, cache_entries, clear_cache, compile_model
from .config import Config, to_toml
from .documents import load_config
from .exceptions import ConfigError, LimitWarning, SettingWarning, SimulationError, SmicError
from .models import Model, get_model, list_models
from .result import SimResult
from .scenarios import list_scenarios, scenario
from .simulate import prepare, simulate
from .stability import StabilityWarning
from .sweep import sweep  # noqa: E402  (needs pandas only when called)
from .design import DesignWarning, design  # smic.design(cfg) -> (cfg, report), as documented
from .linearize import linearize
from .analysis import analyze
from .export import export_controller
from ._fileio import verify_output
from .exceptions import OutputError

def __getattr__(name):
    # the description classes live with the code generator (no CasADi needed to import them)
    if name in ("ModelSpec", "SpecError"):
        from smic_codegen import spec

        return getattr(spec, name)
    raise AttributeError(f"module 'smic' has no attribute {name!r}")


__all__ = [
    "CompileError", "LimitWarning", "ModelSpec", "analyze", "cache_dir", "cache_entries", "clear_cache", "compile_model",
    "Config", "ConfigError", "Model", "SettingWarning", "SimResult", "SimulationError", "SmicError",
    "StabilityWarning", "DesignWarning", "design", "linearize",
    "get_model", "list_models", "list_scenarios", "load_config", "prepare", "scenario",
    "simulate", "sweep", "to_toml", "export_controller", "__version__",
    "OutputError", "verify_output",
]
