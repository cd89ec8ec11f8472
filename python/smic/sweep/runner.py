"""The local batch runner of a sweep: configs built per point, the C++ thread pool, results collected."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from .. import _core
from ..analysis import MetricParams, metric_channel_indices, metric_names
from ..compile import ensure_functions
from ..config import Config
from ..config.paths import touches
from ..config.points import PointBuilder
from ..config.sections import get_path
from ..exceptions import ConfigError
from ..models import get_model
from ..simulate import PointPreparer, prepare
from .designs import _Design


# status code -> description: the core's (one source: smic._core.Status) plus the sweep's own
_STATUS = {int(s): _core.status_text(s) for s in _core.Status}
_CONFIG_ERROR = -1  # status code of a point whose configuration is invalid
_PREPARE_ERROR = -2  # status code of a point whose inputs could not be computed (prepare)
_STATUS[_CONFIG_ERROR] = "config error"
_STATUS[_PREPARE_ERROR] = "prepare error"
_MAX_CHUNK = 1024


def _check_paths(base: Config, design: _Design, base_dict=None) -> None:
    """Bad dotted paths fail now, not as one 'config error' row per point (``base_dict``:
    ``base.to_dict()`` if the caller has it)."""
    d = base.to_dict() if base_dict is None else base_dict
    for path in design.columns:
        if path.split(".")[0] in ("model", "name"):
            raise ConfigError(f"{path}: cannot be swept (one model per sweep; run one sweep per "
                              "model)")
        try:
            get_path(d, path)
            continue
        except ConfigError:
            pass
        first = design.point(0)[path]
        try:
            base.replace({path: first})
        except ConfigError as exc:
            raise ConfigError(f"swept path {path!r}: {exc}") from None


# ----------------------------------------------------------------------------------------------
# execution


class _Raw:
    """Per-run outputs of a sweep (columns), filled chunk by chunk."""

    def __init__(self, n, n_metrics, want_traj):
        self.metrics = np.full((n, n_metrics), np.nan)
        self.status = np.full(n, _core.Status.CANCELLED, dtype=np.int64)
        self.nstep = np.zeros(n, dtype=np.int64)
        self.fail_step = np.full(n, -1, dtype=np.int64)
        self.fail_time = np.full(n, np.nan)
        self.message = [""] * n
        self.traj = [None] * n if want_traj else None

    def as_dict(self, sl=slice(None)):
        return {"metrics": self.metrics[sl], "status": self.status[sl], "nstep": self.nstep[sl],
                "fail_step": self.fail_step[sl], "fail_time": self.fail_time[sl],
                "message": self.message[sl], "traj": None if self.traj is None else self.traj[sl]}


def _fail_message(model, status, step, t, index, value) -> str:
    names = model.channels
    comp = names[index] if 0 <= index < len(names) else "?"
    return f"{_STATUS[status]} at step {step} (t = {t:.6g} s) in {comp} = {value!r}"


def _collect(job, entries, raw: _Raw, model, traj_every):
    res = job.results()
    if not entries:
        return
    pos = np.fromiter((e[0] for e in entries), dtype=np.int64, count=len(entries))
    raw.status[pos] = res["status"]
    raw.metrics[pos] = res["metrics"]
    raw.nstep[pos] = res["nstep"]
    ok = (res["status"] == _core.Status.OK) & (raw.traj is None)
    for j in np.flatnonzero(~ok):  # failures, cancellations, trajectories: one by one
        i, cfg, meta = entries[j]
        st = int(res["status"][j])
        if st not in (_core.Status.OK, _core.Status.CANCELLED):
            raw.fail_step[i] = res["fail_step"][j]
            raw.fail_time[i] = res["fail_time"][j]
            raw.message[i] = _fail_message(model, st, int(res["fail_step"][j]),
                                           float(res["fail_time"][j]),
                                           int(res["fail_index"][j]),
                                           float(res["fail_value"][j]))
        elif st == _core.Status.CANCELLED and res["nstep"][j] > 0:
            raw.message[i] = f"cancelled after {int(res['nstep'][j])} steps"
        if raw.traj is not None:
            raw.traj[i] = (cfg, meta, _core_out(model, job.trajectory(j), res, j))


def _core_out(model, tr, res, j) -> dict:
    """The dict of ``_core.simulate`` for run j of a batch (its decimated trajectory)."""
    idx = int(res["fail_index"][j])
    state = np.full(model.nq + model.nv + 2 * model.m, np.nan)
    if 0 <= idx < len(state):  # idx >= nx names an aux channel (non-finite output)
        state[idx] = res["fail_value"][j]
    return {"time": tr["time"], "data": tr["data"],
            "status": _core.Status(int(res["status"][j])),
            "status_name": _STATUS.get(int(res["status"][j]), "?"),
            "fail_step": int(res["fail_step"][j]), "fail_time": float(res["fail_time"][j]),
            "fail_index": idx, "fail_state": state, "fail_value": float(res["fail_value"][j]),
            "nstep": int(res["nstep"][j])}


def _sim_results(model, traj) -> list:
    """(cfg or cfg dict, meta, core out) per run -> SimResult (None where nothing ran)."""
    from ..result import SimResult

    out = []
    for item in traj:
        if item is None:
            out.append(None)
            continue
        cfg, meta, core = item
        cfg = Config.from_dict(cfg) if isinstance(cfg, Mapping) else cfg
        out.append(SimResult.from_core(model, cfg, meta, core))
    return out


def _resolve_lanes(lanes, core_model) -> int:
    """``smic.sweep``'s ``lanes`` for ``core_model`` as a width (1: one run at a time).

    "auto": the widest lane form the model carries that this CPU runs natively, else 1 (a
    model built without lane forms; never an error, never a compile).  A width the model has
    no lane form of is a ConfigError that says how to build them.
    """
    if isinstance(lanes, str) and lanes == "auto":
        return int(_core.auto_lane_width(core_model))
    if isinstance(lanes, bool) or not isinstance(lanes, (int, np.integer)) or lanes < 1:
        raise ConfigError(f"lanes = {lanes!r}: expected 'auto' or a lane width 1, 2, 4 or 8 "
                          "(1: one run at a time)")
    have = list(core_model.lane_widths)
    if lanes == 1 or lanes in have:
        return int(lanes)
    if not have:
        how = ("the built-in models have them when smic is built with "
               "`pip install . -Ccmake.define.SMIC_LANES=ON`" if
               _core.is_builtin_model(core_model.name) else
               f"compile it with smic.compile_model(spec, lanes=True)")
        raise ConfigError(f"lanes = {lanes}: model {core_model.name} has no lane forms ({how}); "
                          "lanes = 'auto' or 1 runs without them")
    raise ConfigError(f"lanes = {lanes}: model {core_model.name} has lane forms of width "
                      f"{', '.join(map(str, have))} (or 1: no lanes; 'auto': the widest this "
                      "CPU runs natively)")


def _run_local(base: Config, design: _Design, indices, *, threads, chunk_size, traj_every,
               bar, on_interrupt, lanes=1) -> tuple[_Raw, bool]:
    """Run the points `indices` of `design` on the C++ pool; returns (raw outputs, interrupted).

    Pipeline: the calling thread prepares chunk k+1 (Python: config, prepare) while the pool
    runs chunk k with the GIL released; at most one chunk runs at a time, so the pool never
    uses more than `threads` threads for this sweep.  `lanes`: :func:`_resolve_lanes`.
    """
    model = get_model(base.model)
    core_model = _core.get_model(base.model)
    held = set(core_model.functions)
    lanes = _resolve_lanes(lanes, core_model)
    channels = metric_channel_indices(model)
    # per point: validate what it changes, recompute the prepare stages that read it
    builder = PointBuilder(base)
    n = len(indices)
    raw = _Raw(n, len(metric_names(model)), traj_every > 0)
    keep_cfg = traj_every > 0
    try:
        point_inputs = PointPreparer(builder.start, design.columns, meta=keep_cfg)
    except Exception:  # noqa: BLE001 - the base itself does not prepare: every point alone
        point_inputs = prepare
    metric = None  # the metric constants, when no swept path changes them
    if not any(touches(p, MetricParams.READS) for p in design.columns):
        metric = MetricParams.of(builder.start, model).core()
    running = None  # (job, entries)
    done_before = [0]

    def tick(k):
        if bar is not None:
            bar.update(done_before[0] + k - bar.n)

    def finish(job_entries):
        job, entries = job_entries
        job.wait(progress=tick if bar is not None else None)
        _collect(job, entries, raw, model, traj_every)
        done_before[0] += len(entries)
        tick(0)

    # small first chunk: the pool starts at once (with lanes: enough runs to fill them)
    chunk = max(1, min(2 * threads * lanes, chunk_size))
    start = 0
    try:
        while start < n:
            stop = min(n, start + chunk)
            job = _core.BatchJob(core_model, channels, traj_every)
            entries = []
            for pos in range(start, stop):
                try:
                    cfg = builder.build(design.point(indices[pos]))
                    run = point_inputs(cfg)
                except ConfigError as exc:
                    raw.status[pos] = _CONFIG_ERROR
                    raw.message[pos] = str(exc)
                    done_before[0] += 1
                    continue
                except Exception as exc:  # noqa: BLE001 - one bad point must not end the sweep
                    raw.status[pos] = _PREPARE_ERROR
                    raw.message[pos] = f"{type(exc).__name__}: {exc}"
                    done_before[0] += 1
                    continue
                stage = _core.stage_functions(run.options)
                if not held.issuperset(stage):  # a user model's variant group, on first use
                    if entries:  # end this chunk here; the next starts on the new library
                        stop = pos
                        break
                    ensure_functions(base.model, stage)
                    core_model = _core.get_model(base.model)
                    held = set(core_model.functions)
                    job = _core.BatchJob(core_model, channels, traj_every)
                job.add(run.options, metric or MetricParams.of(cfg, model).core())
                entries.append((pos, cfg if keep_cfg else None, run.meta if keep_cfg else None))
            if running is not None:
                finish(running)
                running = None
            try:
                job.start(threads, lanes)
            except ValueError as exc:  # a width the model has no lane form of
                raise ConfigError(str(exc)) from None
            running = (job, entries)
            start = stop
            chunk = min(chunk * 2, chunk_size)
        if running is not None:
            finish(running)
            running = None
    except KeyboardInterrupt:
        if running is not None:
            job, entries = running
            job.cancel()
            job.join()
            _collect(job, entries, raw, model, traj_every)
        if on_interrupt == "raise":
            raise
        return raw, True
    except BaseException:
        if running is not None:
            running[0].cancel()
            running[0].join()
        raise
    return raw, False
