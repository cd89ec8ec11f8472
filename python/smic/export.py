"""Deploy what you tuned: the SMIC controller of a config as dependency-free C (docs/deploy.md).

:func:`export_controller` writes, for the config's model and controller, a C99 library with no
dependency beyond libm (``smic_ctrl_<name>.c/.h`` and the CasADi-generated law, a Makefile, a
CMakeLists.txt, a README with the I/O contract); with ``harness=True`` also ``harness/``: the
generated plant of the same model and a C main that runs the config's scenario with the exported
controller in the loop, which reproduces :func:`smic.simulate` bit for bit.

The exported controller is a sampled-data one: it runs at the config's ``sim.control_period``
and advances its states as smic's zero-order hold does (``cpp/src/step.cpp``).  Every number
comes from :func:`smic.simulate.prepare`, the translation every run goes through.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _core
from .compile import C_FLAGS
from .config import Config
from .exceptions import ConfigError
from .models import get_model
from .simulate import prepare

__all__ = ["ExportedController", "controller_parameters", "export_controller"]


@dataclass(frozen=True)
class ExportedController:
    """What :func:`export_controller` wrote.

    Attributes
    ----------
    directory : Path
        The export folder.
    name : str
        The C prefix is ``smic_ctrl_<name>``.
    files : tuple of Path
        Every file written.
    harness : bool
        Whether ``harness/`` was written.
    """

    directory: Path
    name: str
    files: tuple
    harness: bool

    @property
    def prefix(self) -> str:
        """``smic_ctrl_<name>``: the prefix of every C symbol and file."""
        return f"smic_ctrl_{self.name}"


def _check_config(config) -> Config:
    if not isinstance(config, Config):
        raise ConfigError(f"config: expected a smic Config (e.g. smic.load_config(path)), got "
                          f"{type(config).__name__}")
    if not config.sim.control_period > 0:
        raise ConfigError(
            f"sim.control_period = {config.sim.control_period}: the exported controller runs at "
            "a fixed control period; set sim.control_period > 0 (a whole multiple of sim.dt, "
            "e.g. 1e-3 s) and check the design in smic with it first")
    return config


def controller_parameters(config: Config) -> np.ndarray:
    """The exported controller's parameter vector ``[pm, pc]`` for ``config`` (its model's
    layouts; the README of an export lists the entries).  Write it into ``params`` of
    ``smic_ctrl_<name>_init`` to change gains without re-exporting.

    Returns
    -------
    ndarray (np + npc,)
    """
    run = prepare(config)
    return np.concatenate([run.pm, run.pc])


def export_controller(config: Config, out, *, name: str | None = None,
                      harness: bool = False) -> ExportedController:
    """Write the SMIC controller of ``config`` as a C99 library into ``out``.

    Parameters
    ----------
    config : Config
        A validated config with ``sim.control_period > 0``; its model, controller (gains,
        variant, ``controller.model``), references, F_d and road input are exported.
    out : path
        The export folder (created; files of an earlier export are overwritten).
    name : str, optional
        The library name (``smic_ctrl_<name>``); default the model's name.
    harness : bool
        Also write ``harness/`` (plant + closed loop for the config's scenario; needs
        ``sim.integrator = "rk4"``).

    Returns
    -------
    ExportedController

    Raises
    ------
    ConfigError
        ``sim.control_period`` is 0, a harness is asked for another integrator, ``name`` is not
        a C identifier, or a doc or unit of the model is longer than C99's string literals.
    """
    cfg = _check_config(config)
    model = get_model(cfg.model)
    run = prepare(cfg)
    lib = name if name is not None else model.name
    from smic_codegen.cstrings import CTextError, c_identifier
    from smic_codegen.export import write_export
    from smic_codegen.spec_model import SpecDescription

    try:  # the name reaches C symbols, file names and the Makefile: an identifier, nothing else
        c_identifier(lib, "export name")
    except CTextError as e:
        raise ConfigError(str(e)) from None
    values = {
        "pm": run.pm, "pc": run.pc,
        # the core's period: hold_every dt (the same IEEE product as cpp/src/step.cpp)
        "period": run.hold_every * run.dt,
        # step's default bound on |x_i|: the run's (smic stops a run there, the export refuses)
        "state_bound": cfg.sim.state_bound,
        "ref_x0": run.ref_x0, "ref_v0": run.ref_v0, "F_d": run.F_d,
        "blends": [list(b) for b in np.asarray(run.blends).reshape(-1, 5)],
        "road_kind": int(run.road_kind), "road_amp": run.road_amp, "road_t0": run.road_t0,
        "road_freq": run.road_freq,
        # the variant smic simulates for this config (its nominal fast path or the general law)
        "nominal": run.nominal,
    }
    plant_run = None
    if harness:
        if run.integrator != _core.Integrator.RK4:
            raise ConfigError(f"sim.integrator = {cfg.sim.integrator!r}: the harness integrates "
                              "the plant with RK4 as smic does; export with "
                              "sim.integrator = 'rk4' (or harness=False)")
        plant_run = {"p": run.p, "pe": run.pe, "x0": run.x0, "dt": run.dt,
                     "nsteps": run.nsteps, "hold_every": run.hold_every,
                     "record_every": run.record_every,
                     "rigid": run.plant == _core.PlantVariant.RIGID, "nominal": run.nominal}
    try:
        files = write_export(SpecDescription(model.spec), model.manifest, out, name=lib,
                             values=values, cflags=C_FLAGS, harness=plant_run,
                             source=f"config {cfg.name!r} (model {model.name})")
    except CTextError as e:  # a doc or unit longer than a C99 string literal may be
        raise ConfigError(f"model {model.name}: {e}") from None
    return ExportedController(Path(out), lib, tuple(files), harness)


def read_harness(path: str | os.PathLike, model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a harness output: ``(time (nt,), x (nt, nx), u (nt, nu))``."""
    m = get_model(model) if isinstance(model, str) else model
    raw = np.fromfile(path, dtype=np.float64)
    nx = m.manifest["dims"]["nx"]
    width = 1 + nx + m.nslow
    if raw.size % width:
        raise ValueError(f"{path}: {raw.size} doubles is not a whole number of rows of "
                         f"{width} (t, x ({nx}), u ({m.nslow})) for model {m.name}")
    rows = raw.reshape(-1, width)
    return rows[:, 0], rows[:, 1:1 + nx], rows[:, 1 + nx:]
