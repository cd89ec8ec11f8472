"""Simulation results: time, named channels, status and provenance (python-control style)."""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from . import _core


def provenance(model, cfg) -> dict:
    """Where the numbers of a run of ``cfg`` on ``model`` come from (``summary.json``, reports).

    Parameters
    ----------
    model : smic.Model
        The model of the run (built in or compiled by :func:`smic.compile_model`).
    cfg : smic.Config
        The run's configuration.

    Returns
    -------
    dict
        ``smic_version``, ``casadi_version`` (the CasADi that generated the model's code),
        ``numpy_version``, ``python_version``, ``platform``; ``model``, ``model_hash`` (the
        manifest's content hash); ``core_compiler`` and ``core_flags`` (the C++ core),
        ``model_compiler`` and ``model_flags`` (the model's generated C: the build's for a
        built-in, the cache entry's for a user model), ``model_isa`` (the instruction-set tier
        its stage functions ran: ``baseline``, ``x86-64-v3`` or ``x86-64-v4``, see
        ``SMIC_ISA``); ``integrator``, ``step_s`` (``sim.dt``,
        the integration step [s]), ``record_every``, ``sample_interval_s`` (the spacing of the
        recorded samples, ``step_s * record_every`` [s]), ``control_period_s`` (0: the control
        law at every stage) and ``t_final_s``.
    """
    import json
    import platform
    from pathlib import Path

    from ._version import __version__
    from .compile import C_FLAGS

    build = _core.BUILD_INFO
    if model.library:  # a user model: its cache entry records the compile
        record = json.loads((Path(model.library).parent / "build.json").read_text())
        model_compiler = record["record"]["compiler"]
        model_flags = " ".join(record["command"][1:])
    else:  # the build's C flags, then the generated files' own (codegen/CMakeLists.txt)
        model_compiler = build["c_compiler"]
        model_flags = " ".join([build["c_flags"], *C_FLAGS]).strip()
    return {
        "smic_version": __version__,
        "casadi_version": model.manifest["versions"]["casadi"],
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "platform": f"{platform.system()} {platform.machine()}",
        "model": model.name,
        "model_hash": model.content_hash,
        "core_compiler": build["cxx_compiler"],
        "core_flags": build["cxx_flags"],
        "model_compiler": model_compiler,
        "model_flags": model_flags,
        # the instruction-set tier its stage functions ran (smic_codegen.sources): the same bits
        # at every tier, but a different speed
        "model_isa": model.isa,
        "integrator": cfg.sim.integrator,
        "step_s": cfg.sim.dt,
        "record_every": cfg.sim.record_every,
        "sample_interval_s": cfg.sim.dt * cfg.sim.record_every,
        "control_period_s": cfg.sim.control_period,
        "t_final_s": cfg.sim.t_final,
    }


#: a smallest singular value of the task Jacobian at most this is a singular pose (the law's
#: least squares divide by sigma^2 + k_m)
_SINGULAR_SIGMA = 1e-6


def _failure_hint(names, out, cfg) -> str:
    """What may help after a non-finite or diverging state: at a singular task Jacobian (the
    recorded ``jac.sigma_min`` of the last good sample) no sim.dt does."""
    sigma = None
    if "jac.sigma_min" in names and len(out["data"]):
        sigma = float(out["data"][-1][names.index("jac.sigma_min")])
    if sigma is None or not sigma <= _SINGULAR_SIGMA:
        return "A smaller sim.dt or softer gains may help."
    k_m = cfg.controller.k_m
    damp = ("set controller.k_m > 0 (damped least squares, e.g. 1e-4)" if k_m == 0 else
            f"raise controller.k_m (now {k_m:g})")
    return (f"The task Jacobian is singular there (jac.sigma_min = {sigma:.3g} at the last good "
            f"sample): the law's least squares divide by sigma^2 + controller.k_m = "
            f"{sigma * sigma + k_m:.3g}, which no sim.dt helps. Start away from the singular "
            f"pose (sim.q0, e.g. a bent elbow; the reference too), or {damp}.")


class SimResult:
    """The result of one run.

    Attributes
    ----------
    time : ndarray (nt,)
        Sample times [s].
    data : ndarray (nt, nchan)
        Recorded channels, one column per name in ``channels``.
    channels : tuple of str
        Channel names: ``q.<coord>``, ``qd.<coord>``, ``zc.<task row>``, ``is.<task row>``, ``ee.x``,
        ``ee.y``, ``f.contact``, ``u.<slow coord>``, ``s.<task row>``, ``e.<task row>``,
        ``xd.<task row>``, ``energy``, ``jac.sigma_min`` (smallest singular value of the task
        Jacobian on the primary rows), ``qs.<flexible coord>`` (quasi-static value);
        ``Model.channel(role, name)`` gives the name of one.
    units : tuple of str
        Unit of each channel.
    success : bool
    status : str
        ``"ok"``, ``"non-finite state"``, ``"state bound exceeded"``, ``"generated function
        error"``, ``"ill-conditioned task Jacobian"`` (``sim.min_dls_ratio``), ``"cancelled"``
        (Ctrl-C, ``smic.simulate(..., on_interrupt="return")``).
    message : str
        Human-readable outcome; on failure it says at which step, time and state component.
    fail : dict or None
        On failure: ``step``, ``time`` [s], ``channel`` (the state or output channel that failed
        first) and its ``value``; for ``"ill-conditioned task Jacobian"`` also ``dls_ratio``,
        ``r = s^2 / (s^2 + k_m)`` of ``s = value`` (channel ``jac.sigma_min``).
    config : Config
        The resolved configuration of the run.
    meta : mapping
        Provenance and derived scenario data: model, content hash, smic version, y_st, ...
    """

    def __init__(self, time, data, channels, units, success, status, message, config, meta,
                 fail=None):
        self.time = time
        self.data = data
        self.channels = tuple(channels)
        self.units = tuple(units)
        self._index = {c: i for i, c in enumerate(self.channels)}
        self.success = bool(success)
        self.status = status
        self.message = message
        self.config = config
        self.meta = MappingProxyType(dict(meta))
        self.fail = fail

    @classmethod
    def from_core(cls, model, cfg, meta, out) -> "SimResult":
        from ._version import __version__

        ok = out["status"] == _core.Status.OK
        names = model.channels
        fail = None
        if ok:
            msg = f"ok: {out['nstep']} steps of {cfg.sim.dt:g} s"
        elif out["status"] == _core.Status.CANCELLED:  # Ctrl-C (smic.simulate on_interrupt)
            last = out["time"][-1] if len(out["time"]) else 0.0
            msg = (f"cancelled (interrupted) after {out['nstep']} steps of {cfg.sim.dt:g} s "
                   f"(t = {out['fail_time']:.6g} of {cfg.sim.t_final:g} s); the trajectory up "
                   f"to t = {last:.6g} s is kept.")
        else:
            idx = out["fail_index"]
            comp = names[idx] if 0 <= idx < len(names) else "?"
            fail = {"step": int(out["fail_step"]), "time": float(out["fail_time"]),
                    "channel": comp,
                    "value": (float(out["fail_value"]) if "fail_value" in out
                              else float(out["fail_state"][idx]) if 0 <= idx < len(out["fail_state"])
                              else None)}
            kept = (f"the trajectory up to the last good sample "
                    f"(t = {out['time'][-1] if len(out['time']) else 0:.6g} s) is kept.")
            where = (f"{out['status_name']} at step {out['fail_step']} "
                     f"(t = {out['fail_time']:.6g} s) in {comp} = {fail['value']!r}")
            if out["status"] == _core.Status.ILL_CONDITIONED:  # r of the recorded sigma_min
                s2, k_m = fail["value"] ** 2, cfg.controller.k_m
                fail["dls_ratio"] = s2 / (s2 + k_m) if s2 + k_m > 0 else 0.0
                msg = (f"{where}: the damped pseudo-inverse delivers only r = s^2 / (s^2 + k_m) "
                       f"= {fail['dls_ratio']:.4g} of the commanded task motion in its worst "
                       f"direction, below sim.min_dls_ratio = {cfg.sim.min_dls_ratio:g} "
                       f"(controller.k_m = {k_m:g}); {kept} Keep the reference away from "
                       "singular configurations (inside the workspace) or lower "
                       "sim.min_dls_ratio.")
            elif out["status"] == _core.Status.LIMIT_EXCEEDED:  # sim.limits = "stop"
                bound = float(out["limit_bound"])
                fail["limit"] = bound
                side = "upper" if fail["value"] > bound else "lower"
                msg = (f"{where}: beyond its {side} limit {bound:.6g} "
                       f"{model.channel_units[idx] if 0 <= idx < len(names) else ''} "
                       f"(sim.limits = 'stop'); {kept} Change the reference or the gains, "
                       "or set sim.limits = 'warn' to let the run go on.")
            else:
                msg = f"{where}; {kept} {_failure_hint(names, out, cfg)}"
        meta = dict(meta, smic_version=__version__)
        return cls(out["time"], out["data"], names, model.channel_units, ok, out["status_name"],
                   msg, cfg, meta, fail)

    @property
    def provenance(self) -> dict:
        """Versions, compilers and flags, the model hash and the step and sample interval of
        this run (see :func:`provenance`)."""
        from .models import get_model

        return provenance(get_model(self.config.model), self.config)

    # -- access -----------------------------------------------------------------------------
    def __getitem__(self, name: str) -> np.ndarray:
        """Channel ``name`` as an array (nt,) (a view into ``data``)."""
        try:
            return self.data[:, self._index[name]]
        except KeyError:
            import difflib

            close = difflib.get_close_matches(name, self.channels, n=3)
            raise KeyError(f"no channel {name!r}" + (f"; did you mean {close}?" if close else "")
                           ) from None

    def __contains__(self, name) -> bool:
        return name in self._index

    def group(self, prefix: str) -> np.ndarray:
        """All channels ``<prefix>.*`` as (nt, k)."""
        cols = [i for c, i in self._index.items() if c.startswith(prefix + ".")]
        return self.data[:, cols]

    @property
    def q(self) -> np.ndarray:
        """Generalized coordinates (nt, nq)."""
        return self.group("q")

    @property
    def qd(self) -> np.ndarray:
        """Generalized velocities (nt, nq)."""
        return self.group("qd")

    @property
    def u(self) -> np.ndarray:
        """Applied forces/torques (nt, nslow)."""
        return self.group("u")

    def __repr__(self):
        return (f"<SimResult {self.meta.get('scenario') or self.meta.get('model')}: "
                f"{len(self.time)} samples, {len(self.channels)} channels, {self.message}>")

    # -- export -----------------------------------------------------------------------------
    def to_pandas(self):
        """Wide DataFrame indexed by time, one column per channel (requires pandas)."""
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - optional dependency
            raise ImportError("SimResult.to_pandas needs pandas: pip install pandas") from exc
        df = pd.DataFrame(self.data, columns=list(self.channels))
        df.insert(0, "time", self.time)
        df.attrs.update({k: v for k, v in self.meta.items()})
        return df.set_index("time")

    def to_csv(self, path) -> None:
        """Write time and all channels as CSV (header: names with units), atomically."""
        from ._fileio import atomic_write

        header = ",".join(["time [s]"] + [f"{c} [{u}]" for c, u in zip(self.channels, self.units)])
        # atomically: a kill while writing leaves the old file or none, never a part
        atomic_write(path, lambda fh: np.savetxt(fh, np.column_stack([self.time, self.data]),
                                                 delimiter=",", header=header, comments="",
                                                 fmt="%.10g"))
