"""Batch parameter sweeps: full grids, explicit points, Monte Carlo and Latin hypercube designs.

:func:`sweep` runs one simulation per point of a design on the C++ batch runner
(``smic._core.BatchJob``: a persistent thread pool, one ``Data`` per worker, the GIL released
for the whole batch) and returns a :class:`pandas.DataFrame` with one row per run: the swept
values, the metrics computed online in C++ (memory O(runs), not O(runs x steps)), and the
status.  Every run goes through :func:`smic.simulate.prepare`, the one translation of a config
into core inputs, so run ``i`` of a sweep equals ``smic.simulate(cfg_i)`` bit for bit, for any
thread count, chunking or backend.

The metric columns are the table of :mod:`smic.analysis.definitions` expanded over the model's
roles (``docs/sweeps.md`` lists it); :func:`smic.analyze` computes the same numbers in NumPy from
a recorded run.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import os
import time
from typing import Mapping, Sequence

import numpy as np

from ._jsonutil import json_default as _json_default

from . import _core
from .analysis import (MetricParams, metric_channel_indices, metric_names, metric_units,
                       role_channels)
from .config import Config, to_toml
from .exceptions import ConfigError
from .models import get_model
from .simulate import prepare

__all__ = ["sweep", "to_parquet", "read_parquet", "load_sweep", "plot_sweep"]

# status code -> description: the core's (one source: smic._core.Status) plus the sweep's own
_STATUS = {int(s): _core.status_text(s) for s in _core.Status}
_CONFIG_ERROR = -1  # status code of a point whose configuration is invalid
_PREPARE_ERROR = -2  # status code of a point whose inputs could not be computed (prepare)
_STATUS[_CONFIG_ERROR] = "config error"
_STATUS[_PREPARE_ERROR] = "prepare error"
_MAX_CHUNK = 1024


# ----------------------------------------------------------------------------------------------
# designs: a list of points, each {path: value}


def _plain(v):
    """NumPy scalars/arrays -> Python values (TOML/JSON/pickle friendly)."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def _values(path, vals) -> list:
    if isinstance(vals, (str, bytes)) or not isinstance(vals, (Sequence, np.ndarray)):
        raise ConfigError(f"grid[{path!r}] = {vals!r}: expected a non-empty list of values")
    vals = [_plain(v) for v in (vals.tolist() if isinstance(vals, np.ndarray) else vals)]
    if not vals:
        raise ConfigError(f"grid[{path!r}]: empty list of values")
    return vals


class _Design:
    """Points of a sweep: ``columns`` (swept paths) and ``point(i)`` -> {path: value}."""

    def __init__(self, kind, columns, values, info):
        self.kind = kind            # "grid" | "points" | "random" | "lhs"
        self.columns = columns      # swept paths in order
        self._values = values       # grid: per-path value lists; else per-path columns
        self.info = info            # provenance (JSON-friendly)
        if kind == "grid":
            self.shape = tuple(len(v) for v in values)
            self.n = int(np.prod(self.shape)) if values else 0
        else:
            self.n = len(values[0]) if values else 0

    def point(self, i: int) -> dict:
        if self.kind == "grid":
            idx = np.unravel_index(i, self.shape)  # C order: the last path varies fastest
            return {c: self._values[k][j] for k, (c, j) in enumerate(zip(self.columns, idx))}
        return {c: self._values[k][i] for k, c in enumerate(self.columns)}

    def column(self, k: int) -> list:
        if self.kind == "grid":
            reps = int(np.prod(self.shape[k + 1:]))
            tiles = int(np.prod(self.shape[:k]))
            col = [v for v in self._values[k] for _ in range(reps)]
            return col * tiles
        return list(self._values[k])


def _grid_design(grid) -> _Design:
    if not isinstance(grid, Mapping) or not grid:
        raise ConfigError(f"grid = {grid!r}: expected a non-empty mapping "
                          "{dotted path: list of values}, e.g. {'controller.beta': [100, 400]}")
    cols = [str(k) for k in grid]
    vals = [_values(k, v) for k, v in grid.items()]
    return _Design("grid", cols, vals, {"grid": {c: v for c, v in zip(cols, vals)}})


def _points_design(points) -> _Design:
    try:
        import pandas as pd

        if isinstance(points, pd.DataFrame):
            points = points.to_dict("records")
    except ImportError:  # pragma: no cover - pandas is required by sweep anyway
        pass
    if isinstance(points, Mapping):  # {path: column}
        cols = [str(k) for k in points]
        vals = [_values(k, v) for k, v in points.items()]
        if len({len(v) for v in vals}) > 1:
            raise ConfigError("points: every column must have the same length, got "
                              + ", ".join(f"{c}: {len(v)}" for c, v in zip(cols, vals)))
        return _Design("points", cols, vals, {})
    if isinstance(points, (str, bytes)) or not isinstance(points, Sequence) or not points:
        raise ConfigError(f"points = {points!r}: expected a non-empty list of "
                          "{dotted path: value} dicts")
    cols = []
    for i, p in enumerate(points):
        if not isinstance(p, Mapping) or not p:
            raise ConfigError(f"points[{i}] = {p!r}: expected a non-empty {{path: value}} dict")
        if i == 0:
            cols = [str(k) for k in p]
        elif set(map(str, p)) != set(cols):
            raise ConfigError(f"points[{i}]: keys {sorted(map(str, p))} differ from those of "
                              f"points[0] {sorted(cols)}")
    vals = [[_plain(p[c]) for p in points] for c in cols]
    return _Design("points", cols, vals, {})


def _ppf(path, spec):
    """Map u in [0, 1) to a value of the range spec of `path`."""
    if hasattr(spec, "ppf"):
        return lambda u: np.asarray(spec.ppf(u), dtype=float), repr(spec)
    if isinstance(spec, Mapping) and set(spec) == {"choices"}:
        ch = [_plain(v) for v in spec["choices"]]
        if not ch:
            raise ConfigError(f"ranges[{path!r}].choices: empty")
        return (lambda u: [ch[min(int(x * len(ch)), len(ch) - 1)] for x in u]), {"choices": ch}
    if (isinstance(spec, (Sequence, np.ndarray)) and not isinstance(spec, str)
            and len(spec) in (2, 3)):
        lo, hi = spec[0], spec[1]
        scale = spec[2] if len(spec) == 3 else "linear"
        try:
            lo, hi = float(lo), float(hi)
        except (TypeError, ValueError):
            lo = hi = math.nan
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ConfigError(f"ranges[{path!r}] = {spec!r}: expected finite (low, high) with "
                              "low < high")
        if scale == "linear":
            return (lambda u: lo + (hi - lo) * u), [lo, hi]
        if scale == "log":
            if lo <= 0:
                raise ConfigError(f"ranges[{path!r}] = {spec!r}: a log range needs low > 0")
            return (lambda u: np.exp(np.log(lo) + (np.log(hi) - np.log(lo)) * u)), [lo, hi, "log"]
        raise ConfigError(f"ranges[{path!r}] = {spec!r}: scale {scale!r} must be 'linear' "
                          "or 'log'")
    raise ConfigError(f"ranges[{path!r}] = {spec!r}: expected (low, high), (low, high, 'log'), "
                      "{'choices': [...]} or a scipy.stats distribution (with .ppf)")


def _sample_design(ranges, samples, sampling, seed) -> _Design:
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise ConfigError(f"samples = {samples!r}: expected an integer >= 1")
    if sampling not in ("random", "lhs"):
        raise ConfigError(f"sampling = {sampling!r}: must be 'random' (Monte Carlo) or 'lhs' "
                          "(Latin hypercube)")
    if not isinstance(ranges, Mapping) or not ranges:
        raise ConfigError("samples: give the sampled space as ranges={path: (low, high), ...}")
    cols = [str(k) for k in ranges]
    maps = [_ppf(k, v) for k, v in ranges.items()]
    rng = np.random.default_rng(seed)
    d = len(cols)
    if sampling == "random":
        u = rng.random((int(samples), d))
    else:
        import inspect

        from scipy.stats import qmc

        kw = ("rng" if "rng" in inspect.signature(qmc.LatinHypercube).parameters else "seed")
        u = qmc.LatinHypercube(d, **{kw: rng}).random(int(samples))
    vals = []
    for k, (fn, _) in enumerate(maps):
        col = fn(u[:, k])
        vals.append([_plain(v) for v in col])
    info = {"ranges": {c: m[1] for c, m in zip(cols, maps)}, "samples": int(samples)}
    return _Design(sampling, cols, vals, info)


# ----------------------------------------------------------------------------------------------
# configs of the points: exactly Config.replace, without re-serialising the base every time


class _Builder:
    """``base.replace(point)`` for many points.

    ``Config.replace`` is ``to_dict`` + ``_set_path`` + ``Config.from_dict`` (all validation,
    cross-section checks included); here the base's dict is serialised once and each point
    starts from a fresh unpickled copy of it (several times cheaper than ``to_dict``).
    """

    def __init__(self, base: Config):
        import pickle

        self.base = base
        self._blob = pickle.dumps(base.to_dict(), protocol=pickle.HIGHEST_PROTOCOL)
        self._loads = pickle.loads

    def build(self, point) -> Config:
        from .config.paths import _set_path

        if not point:
            return self.base
        d = self._loads(self._blob)
        for path, value in point.items():
            _set_path(d, path, value)
        return Config.from_dict(d)


def _check_paths(base: Config, design: _Design) -> None:
    """Bad dotted paths fail now, not as one 'config error' row per point."""
    for path in design.columns:
        if path.split(".")[0] in ("model", "name"):
            raise ConfigError(f"{path}: cannot be swept (one model per sweep; run one sweep per "
                              "model)")
        try:
            base.get(path)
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
    for j, (i, cfg, meta) in enumerate(entries):
        st = int(res["status"][j])
        raw.status[i] = st
        raw.metrics[i] = res["metrics"][j]
        raw.nstep[i] = res["nstep"][j]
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
    from .result import SimResult

    out = []
    for item in traj:
        if item is None:
            out.append(None)
            continue
        cfg, meta, core = item
        cfg = Config.from_dict(cfg) if isinstance(cfg, Mapping) else cfg
        out.append(SimResult.from_core(model, cfg, meta, core))
    return out


def _run_local(base: Config, design: _Design, indices, *, threads, chunk_size, traj_every,
               bar, on_interrupt) -> tuple[_Raw, bool]:
    """Run the points `indices` of `design` on the C++ pool; returns (raw outputs, interrupted).

    Pipeline: the calling thread prepares chunk k+1 (Python: config, prepare) while the pool
    runs chunk k with the GIL released; at most one chunk runs at a time, so the pool never
    uses more than `threads` threads for this sweep.
    """
    model = get_model(base.model)
    core_model = _core.get_model(base.model)
    channels = metric_channel_indices(model)
    builder = _Builder(base)
    n = len(indices)
    raw = _Raw(n, len(metric_names(model)), traj_every > 0)
    keep_cfg = traj_every > 0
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

    chunk = max(1, min(2 * threads, chunk_size))  # small first chunk: the pool starts at once
    start = 0
    try:
        while start < n:
            stop = min(n, start + chunk)
            job = _core.BatchJob(core_model, channels, traj_every)
            entries = []
            for pos in range(start, stop):
                try:
                    cfg = builder.build(design.point(indices[pos]))
                    run = prepare(cfg)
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
                job.add(run.options, MetricParams.of(cfg, model).core())
                entries.append((pos, cfg if keep_cfg else None, run.meta if keep_cfg else None))
            if running is not None:
                finish(running)
                running = None
            job.start(threads)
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


def _dask_task(base_dict, points, columns, options):
    """One chunk on a Dask worker: plain inputs in, plain outputs (NumPy arrays, lists) out."""
    if options.get("model_spec") is not None:
        # a user model: the worker compiles it, or (same machine/cache) loads the cached build
        from .compile import compile_model

        compile_model(options["model_spec"])
    base = Config.from_dict(base_dict)
    design = _Design("points", list(columns), [list(c) for c in zip(*points)] if points
                     else [[] for _ in columns], {})
    raw, _ = _run_local(base, design, range(len(points)), threads=options["threads"],
                        chunk_size=options["chunk_size"], traj_every=options["traj_every"],
                        bar=None, on_interrupt="raise")
    if raw.traj is not None:  # Config holds mapping proxies (not picklable): ship dicts
        raw.traj = [None if t is None else (t[0].to_dict(), dict(t[1]), t[2])
                    for t in raw.traj]
    return raw.as_dict()


def _run_dask(base: Config, design: _Design, *, client, threads, chunk_size, traj_every, bar,
              on_interrupt):
    try:
        import distributed
    except ImportError as exc:
        raise ImportError("backend='dask' needs dask.distributed: pip install "
                          "'smic[distributed]'") from exc
    if client is None:
        try:
            client = distributed.get_client()
        except ValueError:
            raise ConfigError("backend = 'dask': no dask.distributed Client; pass client=... "
                              "or create one first (distributed.Client(...))") from None
    n = design.n
    slots = max(1, sum(client.nthreads().values()))
    size = chunk_size or max(1, min(_MAX_CHUNK, math.ceil(n / (4 * slots))))
    base_dict = base.to_dict()
    opts = {"threads": threads or 1, "chunk_size": min(size, _MAX_CHUNK),
            "traj_every": traj_every}
    from .models import get_model

    m = get_model(base.model)
    if not m.builtin:  # workers are other processes: ship the description, not the name
        opts["model_spec"] = m.manifest.get("spec")
    bounds = [(a, min(n, a + size)) for a in range(0, n, size)]
    futures = {}
    for a, b in bounds:
        pts = [[p[c] for c in design.columns] for p in map(design.point, range(a, b))]
        fut = client.submit(_dask_task, base_dict, pts, list(design.columns), opts, pure=False)
        futures[fut.key] = (fut, a, b)
    raw = _Raw(n, len(metric_names(m)), traj_every > 0)
    try:
        for fut, part in distributed.as_completed([f for f, _, _ in futures.values()],
                                                   with_results=True):
            _, a, b = futures[fut.key]
            raw.metrics[a:b] = part["metrics"]
            raw.status[a:b] = part["status"]
            raw.nstep[a:b] = part["nstep"]
            raw.fail_step[a:b] = part["fail_step"]
            raw.fail_time[a:b] = part["fail_time"]
            raw.message[a:b] = part["message"]
            if raw.traj is not None:
                raw.traj[a:b] = part["traj"]
            if bar is not None:
                bar.update(b - a)
    except KeyboardInterrupt:
        client.cancel([f for f, _, _ in futures.values()])
        if on_interrupt == "raise":
            raise
        return raw, True
    except BaseException:
        client.cancel([f for f, _, _ in futures.values()])
        raise
    return raw, False


# ----------------------------------------------------------------------------------------------
# the public entry point


def _default_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _positive_int(name, v, allow_none=True):
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ConfigError(f"{name} = {v!r}: expected an integer >= 1"
                          + (" or None" if allow_none else ""))
    return int(v)


def sweep(config, grid=None, *, points=None, samples=None, ranges=None, sampling="random",
          seed=None, metrics=None, threads=None, progress=True, backend="threads", client=None,
          chunk_size=None, trajectories=None, on_interrupt="raise"):
    """Run a parameter sweep on the C++ batch runner.

    Exactly one design: ``grid`` (full factorial), ``points`` (explicit list) or ``samples``
    (random / Latin hypercube draws from ``ranges``).

    Parameters
    ----------
    config : Config or str
        Base configuration (or a scenario name); every run is ``config.replace(point)``.
    grid : mapping {path: list}, optional
        Full grid over dotted config paths (``"plant.<parameter>"``, ``"controller.k_s"``,
        ``"task.F_d"``, ``"controller.k_s.0"`` for one entry, ...); the last path varies
        fastest.  ``len(grid[p1]) * len(grid[p2]) * ...`` runs.
    points : list of {path: value}, {path: list} or DataFrame, optional
        Explicit points (every point must set the same paths).
    samples : int, optional
        Number of random points drawn from ``ranges`` with ``sampling``.
    ranges : mapping {path: spec}, optional
        With ``samples``: ``(low, high)`` uniform, ``(low, high, "log")`` log-uniform,
        ``{"choices": [...]}`` discrete uniform, or a frozen ``scipy.stats`` distribution.
    sampling : {"random", "lhs"}
        Monte Carlo (``numpy.random.default_rng(seed)``) or Latin hypercube
        (``scipy.stats.qmc.LatinHypercube``).
    seed : int, optional
        Seed of the draws; ``None`` draws a fresh one.  Always recorded in ``df.attrs["seed"]``.
    metrics : list of str, optional
        Metric columns to return (default: all of :func:`smic.analysis.metric_names` of the
        model, e.g. ``error_rms.x_e``, ``F_final``, ``deflection_peak.y``; all are computed,
        online).
    threads : int, optional
        C++ worker threads (default: the CPUs available).  With ``backend="dask"``: threads per
        chunk on a worker (default 1: Dask's worker threads provide the parallelism).
    progress : bool
        Show a tqdm progress bar (only when stderr is a terminal and tqdm is installed).
    backend : {"threads", "dask"}
        Local thread pool, or chunks on a ``dask.distributed`` cluster (``client`` or the
        default client).  The results are identical.
    client : distributed.Client, optional
    chunk_size : int, optional
        Runs per C++ batch (threads backend: the largest chunk, default 1024; dask: runs per
        task, default about n / (4 x worker threads)).  Results do not depend on it.
    trajectories : int, optional
        Also return the trajectories, keeping every n-th recorded sample (``1``: exactly the
        samples of ``smic.simulate``).  Memory grows with runs x samples.
    on_interrupt : {"raise", "return"}
        On Ctrl-C (KeyboardInterrupt) the workers stop within 64 steps; then raise, or return
        the DataFrame with the finished runs and ``status = "cancelled"`` for the others.

    Returns
    -------
    pandas.DataFrame
        One row per run (index ``run``): the swept paths, the metric columns (SI units,
        ``df.attrs["units"]``), ``status`` (``"ok"``, ``"non-finite state"``, ``"state bound
        exceeded"``, ``"generated function error"``, ``"ill-conditioned task Jacobian"``
        (``sim.min_dls_ratio``), ``"config error"``, ``"cancelled"``),
        ``success``, ``steps``, ``fail_step`` (-1 if none), ``fail_time`` [s] and ``message``
        (``"prepare error"``: computing the run's inputs raised, e.g. no static equilibrium).
        ``df.attrs`` holds the provenance (smic version, model, codegen content hash, base
        config as TOML, design, seed, backend).  With ``trajectories``: ``(df, results)`` with
        ``results[i]`` the :class:`~smic.SimResult` of row ``i`` (None for config errors).

    Raises
    ------
    ConfigError
        Bad design, path, metric name or option (the message names the field and the value).
    KeyboardInterrupt
        On Ctrl-C with ``on_interrupt="raise"``, after the workers have stopped.
    """
    try:
        import pandas as pd
    except ImportError as exc:  # pragma: no cover - optional dependency
        raise ImportError("smic.sweep needs pandas: pip install 'smic[sweep]'") from exc
    from ._version import __version__
    from .scenarios import scenario

    if isinstance(config, str):
        config = scenario(config)
    if not isinstance(config, Config):
        raise ConfigError(f"config: expected a smic Config or a scenario name, got "
                          f"{type(config).__name__}")
    given = [k for k, v in (("grid", grid), ("points", points), ("samples", samples))
             if v is not None]
    if len(given) != 1:
        raise ConfigError("sweep: give exactly one of grid=, points= or samples= (got "
                          f"{', '.join(given) or 'none'})")
    if ranges is not None and samples is None:
        raise ConfigError("ranges: only with samples=N (for a grid use grid={path: values})")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                             or seed < 0):
        raise ConfigError(f"seed = {seed!r}: expected an integer >= 0 or None")
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**63))
    seed = int(seed)
    if grid is not None:
        design = _grid_design(grid)
    elif points is not None:
        design = _points_design(points)
    else:
        design = _sample_design(ranges, samples, sampling, seed)
    model = get_model(config.model)
    names = metric_names(model)
    if metrics is None:
        metrics = list(names)
    else:
        if isinstance(metrics, str):
            metrics = [metrics]
        for name in metrics:
            if name not in names:
                close = difflib.get_close_matches(str(name), names, n=1)
                raise ConfigError(f"metrics: unknown metric {name!r} of model {model.name!r}"
                                  + (f"; did you mean {close[0]!r}?" if close else "")
                                  + f"; available: {', '.join(names)}")
        metrics = list(dict.fromkeys(metrics))
    if backend not in ("threads", "dask"):
        raise ConfigError(f"backend = {backend!r}: must be 'threads' or 'dask'")
    if on_interrupt not in ("raise", "return"):
        raise ConfigError(f"on_interrupt = {on_interrupt!r}: must be 'raise' or 'return'")
    threads = _positive_int("threads", threads)
    chunk_size = _positive_int("chunk_size", chunk_size)
    traj_every = _positive_int("trajectories", trajectories) or 0
    _check_paths(config, design)

    bar = None
    if progress:
        try:
            from tqdm.auto import tqdm

            bar = tqdm(total=design.n, desc="smic sweep", unit="run", disable=None)
            if bar.disable:  # not a terminal
                bar = None
        except ImportError:  # progress bar is optional
            bar = None
    t0 = time.perf_counter()
    interrupted = False
    try:
        if backend == "threads":
            nthreads = threads or _default_threads()
            raw, interrupted = _run_local(config, design, range(design.n), threads=nthreads,
                                          chunk_size=min(chunk_size or _MAX_CHUNK, _MAX_CHUNK),
                                          traj_every=traj_every, bar=bar,
                                          on_interrupt=on_interrupt)
        else:
            nthreads = threads or 1
            raw, interrupted = _run_dask(config, design, client=client, threads=threads,
                                         chunk_size=chunk_size, traj_every=traj_every, bar=bar,
                                         on_interrupt=on_interrupt)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0

    df = pd.DataFrame({c: design.column(k) for k, c in enumerate(design.columns)})
    for k, name in enumerate(names):
        if name in metrics:
            df[name] = raw.metrics[:, k]
    df["status"] = [_STATUS.get(int(s), f"status {int(s)}") for s in raw.status]
    df["success"] = raw.status == _core.Status.OK
    df["steps"] = raw.nstep
    df["fail_step"] = raw.fail_step
    df["fail_time"] = raw.fail_time
    df["message"] = [m or ("cancelled before it started" if s == _core.Status.CANCELLED else "")
                     for m, s in zip(raw.message, raw.status)]
    df.index.name = "run"
    units = metric_units(model)
    df.attrs.update({
        "smic_version": __version__,
        "model": model.name,
        "content_hash": model.content_hash,
        "scenario": config.name,
        "base_config": to_toml(config),
        "design": design.kind,
        "swept": list(design.columns),
        **({"grid_shape": list(design.shape)} if design.kind == "grid" else {}),
        **{k: v for k, v in design.info.items()},
        "seed": seed,
        "metrics": list(metrics),
        "units": {m: units[m] for m in metrics},
        "channels": {k: (list(v) if isinstance(v, tuple) else v)
                     for k, v in dataclasses.asdict(role_channels(model)).items()},
        "backend": backend,
        "threads": nthreads,
        "n_runs": int(design.n),
        "n_failed": int(np.sum(raw.status != _core.Status.OK)),
        "interrupted": bool(interrupted),
        "wall_time_s": wall,
    })
    if traj_every:
        return df, _sim_results(model, raw.traj)
    return df


# ----------------------------------------------------------------------------------------------
# files: Parquet with provenance, sweep specs, plots


def to_parquet(df, path) -> None:
    """Write a sweep DataFrame as Parquet with ``df.attrs`` in the file metadata (key ``smic``).

    Parameters
    ----------
    df : pandas.DataFrame
        As returned by :func:`sweep`.
    path : str or Path
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df)
    meta = dict(table.schema.metadata or {})
    meta[b"smic"] = json.dumps(df.attrs, default=_json_default).encode()
    pq.write_table(table.replace_schema_metadata(meta), str(path))


def read_parquet(path):
    """Read a sweep written by :func:`to_parquet`; ``df.attrs`` restored from the metadata."""
    import pandas as pd
    import pyarrow.parquet as pq

    df = pd.read_parquet(str(path))
    meta = pq.read_schema(str(path)).metadata or {}
    if b"smic" in meta:
        df.attrs = json.loads(meta[b"smic"].decode())
    return df




def _flatten(prefix, d) -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and not (set(v) == {"choices"}):
            out.update(_flatten(key + ".", v))
        else:
            out[key] = v
    return out


_SPEC_KEYS = ("grid", "points", "samples", "ranges", "sampling", "seed", "metrics", "threads",
              "backend", "chunk_size", "scheduler", "progress")


def load_sweep(path) -> tuple[Config, dict]:
    """Read a sweep file: a config TOML (``scenario = ...`` plus sections, as for ``smic run``)
    with a ``[sweep]`` table.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    (Config, dict)
        The base configuration and the keyword arguments of :func:`sweep` (``grid``/``points``
        with dotted paths, ``samples``, ``ranges``, ``sampling``, ``seed``, ``metrics``,
        ``threads``, ``backend``, ``chunk_size``; ``scheduler`` is the Dask address for the
        CLI).

    Examples
    --------
    .. code-block:: toml

        scenario = "<a scenario of smic list>"
        [sim]
        t_final = 6.0
        [sweep.grid]
        "controller.k_s" = [0.5, 1.0, 2.0]
        "controller.phi" = [0.01, 0.05]
    """
    from ._toml import tomllib

    from .documents import config_from_document, load_config

    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the sweep file ({exc.strerror or exc})") from None
    spec = raw.pop("sweep", None)
    if not isinstance(spec, Mapping):
        raise ConfigError(f"{path}: missing [sweep] table (with grid, points or samples + "
                          "ranges)")
    for k in spec:
        if k not in _SPEC_KEYS:
            close = difflib.get_close_matches(k, _SPEC_KEYS, n=1)
            raise ConfigError(f"sweep.{k}: unknown key" + (f"; did you mean {close[0]!r}?"
                                                           if close else "")
                              + f"; allowed: {', '.join(_SPEC_KEYS)}")
    # the base: like load_config (scenario + gains + sections), or config = "CONFIG.toml"
    base_file = raw.pop("config", None)
    if base_file is not None:
        base = load_config(os.path.join(os.path.dirname(os.fspath(path)), base_file))
        if raw:
            over = _flatten("", raw)
            base = base.replace(over)
    else:
        base = config_from_document(raw, path, base_dir=os.path.dirname(os.fspath(path)))
    kw = dict(spec)
    if "grid" in kw:
        kw["grid"] = _flatten("", kw["grid"])
    if "ranges" in kw:
        kw["ranges"] = _flatten("", kw["ranges"])
    if "points" in kw:
        kw["points"] = [_flatten("", p) for p in kw["points"]]
    return base, kw


def _log_axis(v) -> bool:
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    return v.size > 1 and np.all(v > 0) and v.max() / v.min() > 50


def _numeric(col) -> bool:
    try:
        np.asarray(col, dtype=float)
        return True
    except (TypeError, ValueError):
        return False


def plot_sweep(df, out, metrics=None) -> list:
    """One PNG per metric: the metric against each swept variable, or a heat map for a 2-D grid.

    Parameters
    ----------
    df : pandas.DataFrame
        From :func:`sweep` (uses ``df.attrs["swept"]``, ``["design"]``, ``["units"]``).
    out : str or Path
        Output directory.
    metrics : list of str, optional
        Default: the metric columns of ``df``.

    Returns
    -------
    list of Path
        The files written (``sweep_<metric>.png``).
    """
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    swept = list(df.attrs.get("swept", []))
    units = df.attrs.get("units", {})
    metrics = [m for m in (metrics or df.attrs.get("metrics", [])) if m in df.columns]
    ok = df["status"] == "ok"
    files = []
    grid2 = (df.attrs.get("design") == "grid" and len(swept) == 2)
    for name in metrics:
        label = f"{name} [{units.get(name, '')}]"
        if grid2:
            a, b = swept
            va = list(dict.fromkeys(df[a].tolist()))
            vb = list(dict.fromkeys(df[b].tolist()))
            z = np.full((len(va), len(vb)), np.nan)
            for (x, y, v, good) in zip(df[a], df[b], df[name], ok):
                if good:
                    z[va.index(x), vb.index(y)] = v
            fig, ax = plt.subplots(figsize=(1.2 + 0.9 * len(vb), 1.0 + 0.7 * len(va)))
            finite = z[np.isfinite(z)]
            use_log = finite.size > 1 and np.all(finite > 0) and finite.max() / finite.min() > 50
            from matplotlib.colors import LogNorm

            im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis",
                           norm=LogNorm() if use_log else None)
            ax.set_xticks(range(len(vb)), [f"{v:g}" if isinstance(v, float) else str(v)
                                           for v in vb])
            ax.set_yticks(range(len(va)), [f"{v:g}" if isinstance(v, float) else str(v)
                                           for v in va])
            ax.set_xlabel(b)
            ax.set_ylabel(a)
            if z.size <= 144:
                for i in range(len(va)):
                    for j in range(len(vb)):
                        txt = "fail" if not np.isfinite(z[i, j]) else f"{z[i, j]:.3g}"
                        # dark text on the bright end of viridis
                        light = np.isfinite(z[i, j]) and im.norm(z[i, j]) > 0.6
                        ax.text(j, i, txt, ha="center", va="center", fontsize=7,
                                color="k" if light else "w")
            fig.colorbar(im, ax=ax, label=label)
            ax.set_title(name)
        else:
            fig, axes = plt.subplots(1, len(swept), figsize=(4.2 * len(swept), 3.4),
                                     squeeze=False)
            for ax, var in zip(axes[0], swept):
                x = df[var]
                if _numeric(x):
                    ax.plot(np.asarray(x[ok], float), df[name][ok], "o", ms=3)
                    if _log_axis(x):
                        ax.set_xscale("log")
                else:
                    cats = list(dict.fromkeys(x.tolist()))
                    ax.plot([cats.index(v) for v in x[ok]], df[name][ok], "o", ms=3)
                    ax.set_xticks(range(len(cats)), [str(c) for c in cats])
                y = np.asarray(df[name][ok], float)
                if _log_axis(y):
                    ax.set_yscale("log")
                ax.set_xlabel(var)
                ax.set_ylabel(label)
                ax.grid(True, alpha=0.3)
            nf = int((~ok).sum())
            fig.suptitle(name + (f" ({nf} failed runs not shown)" if nf else ""))
        fig.tight_layout()
        f = out / f"sweep_{name}.png"
        fig.savefig(f, dpi=110)
        plt.close(fig)
        files.append(f)
    return files


# convenience: smic.sweep is this function; its helpers are reachable from it as well
sweep.to_parquet = to_parquet
sweep.read_parquet = read_parquet
sweep.load_sweep = load_sweep
sweep.plot_sweep = plot_sweep
