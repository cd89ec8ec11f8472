"""Designs of a sweep: the points of a grid, an explicit list, or random / Latin-hypercube samples."""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from ..exceptions import ConfigError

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
