"""smic.sweep: run a design over a base config and return a DataFrame of the metrics by role."""

from __future__ import annotations

import dataclasses
import difflib
import os
import time

import numpy as np

from .. import _core
from ..analysis import metric_names, metric_units, role_channels
from ..config import Config
from ..config.toml import toml_of_dict
from ..design import resolve as resolve_gains
from ..exceptions import ConfigError
from ..models import get_model
from .dask import _run_dask
from .designs import _grid_design, _points_design, _sample_design
from .runner import _MAX_CHUNK, _STATUS, _check_paths, _resolve_lanes, _run_local, _sim_results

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
          chunk_size=None, trajectories=None, on_interrupt="raise", lanes="auto"):
    """Run a parameter sweep on the C++ batch runner.

    Exactly one design: ``grid`` (full factorial), ``points`` (explicit list) or ``samples``
    (random / Latin hypercube draws from ``ranges``).

    Parameters
    ----------
    config : Config or str
        Base configuration (or a scenario name); every run is ``config.replace(point)``.
        With ``controller.gains = "auto"`` the gains are designed once, by
        :func:`smic.design` on this base config (the report is ``df.attrs["gains_design"]``);
        every point then runs these gains (a swept plant parameter does not redesign them: a
        robustness sweep of one controller), and a swept gain replaces its designed value.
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
    lanes : {"auto", 1, 2, 4, 8}
        Runs each worker thread advances in lockstep through the model's generated lane form
        (one call evaluates the closed loop of all of them with the CPU's vector units; a lane
        whose run fails or ends takes the next run).  ``"auto"``: the widest lane form the
        model carries that the CPU runs natively (8 with AVX-512, 4 with AVX2, else 2), else 1
        (built without lane forms: the default of the package build and of
        ``smic.compile_model``; never an error, never a compile); ``1``: one run at a time.
        A width the model has no lane form of is a ConfigError saying how to build them
        (``smic.compile_model(spec, lanes=True)``; the built-ins: ``pip install .
        -Ccmake.define.SMIC_LANES=ON``).  Results are bit for bit the same for every choice
        (``smic.simulate`` of the point's config); ``df.attrs["lanes"]`` is the width used.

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
    from .._version import __version__
    from ..scenarios import scenario

    if isinstance(config, str):
        config = scenario(config)
    if not isinstance(config, Config):
        raise ConfigError(f"config: expected a smic Config or a scenario name, got "
                          f"{type(config).__name__}")
    # controller.gains = "auto": design once on the base (DesignWarning if short of the margin)
    config, gains_report = resolve_gains(config)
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
    lanes_used = _resolve_lanes(lanes, _core.get_model(config.model))  # fails before any run
    base_dict = config.to_dict()  # serialised once: the path checks and the TOML of df.attrs
    _check_paths(config, design, base_dict)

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
                                          on_interrupt=on_interrupt, lanes=lanes_used)
        else:
            nthreads = threads or 1
            raw, interrupted = _run_dask(config, design, client=client, threads=threads,
                                         chunk_size=chunk_size, traj_every=traj_every, bar=bar,
                                         on_interrupt=on_interrupt, lanes=lanes)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0

    # every column at once: one DataFrame construction (inserting ~30 columns one by one cost
    # milliseconds per sweep)
    columns = {c: design.column(k) for k, c in enumerate(design.columns)}
    wanted = set(metrics)
    columns.update((name, raw.metrics[:, k]) for k, name in enumerate(names) if name in wanted)
    columns.update({
        "status": [_STATUS.get(int(s), f"status {int(s)}") for s in raw.status],
        "success": raw.status == _core.Status.OK,
        "steps": raw.nstep,
        "fail_step": raw.fail_step,
        "fail_time": raw.fail_time,
        "message": [m or ("cancelled before it started" if s == _core.Status.CANCELLED else "")
                    for m, s in zip(raw.message, raw.status)]})
    df = pd.DataFrame(columns, index=pd.RangeIndex(design.n, name="run"))
    units = metric_units(model)
    df.attrs.update({
        "smic_version": __version__,
        "model": model.name,
        "content_hash": model.content_hash,
        "scenario": config.name,
        "base_config": toml_of_dict(base_dict),
        **({"gains_design": gains_report.to_dict()} if gains_report is not None else {}),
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
        "lanes": lanes_used,
        "n_runs": int(design.n),
        "n_failed": int(np.sum(raw.status != _core.Status.OK)),
        "interrupted": bool(interrupted),
        "wall_time_s": wall,
    })
    if traj_every:
        return df, _sim_results(model, raw.traj)
    return df
