"""Sweep files and results on disk: Parquet with provenance, and SWEEP.toml documents."""

from __future__ import annotations

import difflib
import json
import os
from typing import Mapping

from .._fileio import atomic_write
from .._jsonutil import json_default as _json_default
from ..config import Config
from ..exceptions import ConfigError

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
    # atomically: a kill while writing leaves the old file or none, never a part
    atomic_write(path, lambda fh: pq.write_table(table.replace_schema_metadata(meta), fh))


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
    from .._toml import load_document

    from ..documents import config_from_document, load_config

    raw = load_document(path, "sweep")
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
