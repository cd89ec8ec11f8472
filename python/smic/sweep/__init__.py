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

Modules: :mod:`~smic.sweep.designs` (grid, points, samples), :mod:`~smic.sweep.runner` (the
local C++ batch runner), :mod:`~smic.sweep.dask` (the Dask backend), :mod:`~smic.sweep.api`
(:func:`sweep`), :mod:`~smic.sweep.io` (Parquet, SWEEP.toml), :mod:`~smic.sweep.plots`.
"""

from .api import sweep
from .io import load_sweep, read_parquet, to_parquet
from .plots import plot_sweep

__all__ = ["sweep", "to_parquet", "read_parquet", "load_sweep", "plot_sweep"]

# convenience: smic.sweep is this function; its helpers are reachable from it as well
sweep.to_parquet = to_parquet
sweep.read_parquet = read_parquet
sweep.load_sweep = load_sweep
sweep.plot_sweep = plot_sweep
