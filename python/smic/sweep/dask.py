"""The Dask backend of a sweep: chunks of points run on the workers, each with its own C++ runner."""

from __future__ import annotations

import math

from .. import _core
from ..analysis import metric_names
from ..config import Config
from ..exceptions import ConfigError
from ..models import get_model
from .designs import _Design
from .runner import _MAX_CHUNK, _Raw, _run_local

def _dask_task(base_dict, points, columns, options):
    """One chunk on a Dask worker: plain inputs in, plain outputs (NumPy arrays, lists) out."""
    if options.get("model_spec") is not None:
        # a user model: the worker compiles it, or (same machine/cache) loads the cached build
        from ..compile import compile_model

        compile_model(options["model_spec"], lanes=options["model_lanes"])
    base = Config.from_dict(base_dict)
    design = _Design("points", list(columns), [list(c) for c in zip(*points)] if points
                     else [[] for _ in columns], {})
    raw, _ = _run_local(base, design, range(len(points)), threads=options["threads"],
                        chunk_size=options["chunk_size"], traj_every=options["traj_every"],
                        bar=None, on_interrupt="raise", lanes=options.get("lanes", "auto"))
    if raw.traj is not None:  # Config holds mapping proxies (not picklable): ship dicts
        raw.traj = [None if t is None else (t[0].to_dict(), dict(t[1]), t[2])
                    for t in raw.traj]
    return raw.as_dict()


def _run_dask(base: Config, design: _Design, *, client, threads, chunk_size, traj_every, bar,
              on_interrupt, lanes="auto"):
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
            "traj_every": traj_every, "lanes": lanes}
    from ..models import get_model

    m = get_model(base.model)
    if not m.builtin:  # workers are other processes: ship the description, not the name
        opts["model_spec"] = m.manifest.get("spec")
        # with lane forms if the driver's build has them (the worker's CPU picks their width)
        opts["model_lanes"] = bool(_core.get_model(m.name).lane_widths)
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
