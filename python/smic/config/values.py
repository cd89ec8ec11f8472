"""Value checkers of the config sections: each names the field (its dotted path), the value and
what is allowed in the :class:`~smic.ConfigError` it raises."""

from __future__ import annotations

import contextlib
import contextvars
import difflib
import math
from typing import Mapping

import numpy as np

from ..exceptions import ConfigError


#: while :func:`recording` is active: the list every checker appends ``(path, value, rule)`` to,
#: so the configuration reference is derived from the checks themselves (smic.config.reference)
_RECORD: contextvars.ContextVar = contextvars.ContextVar("smic_config_record", default=None)


@contextlib.contextmanager
def recording():
    """Collect ``(path, value, rule)`` of every field the checkers validate in this context.

    ``value`` is what the checker received (a section's default when the key is absent);
    ``rule`` is a dict: ``kind`` ("number", "integer", "choice", "bool", "vector", "matrix")
    and the checker's ``minimum``, ``strict``, ``maximum``, ``unit``, ``options``, ``matrix``,
    ``n``, ``cols``: every argument of the call, so :func:`check` can repeat it.
    """
    rows: list = []
    token = _RECORD.set(rows)
    try:
        yield rows
    finally:
        _RECORD.reset(token)


def _note(path, value, kind, **rule) -> None:
    rows = _RECORD.get()
    if rows is not None:
        rows.append((path, value, {"kind": kind, **rule}))


def _suggest(key, options) -> str:
    options = [str(o) for o in options]
    close = difflib.get_close_matches(str(key), options, n=1)
    if not close:  # an abbreviation spelled out ("simulation" for "sim") or the reverse
        k = str(key).lower()
        close = [o for o in options if min(len(o), len(k)) >= 3
                 and (k.startswith(o.lower()) or o.lower().startswith(k))][:1]
    return f"; did you mean {close[0]!r}?" if close else ""


def _show(v, n=60) -> str:
    """repr of a value for a message, shortened (huge integers, long lists)."""
    try:
        text = repr(v)
    except ValueError:  # int beyond sys.get_int_max_str_digits()
        return f"<integer of about {v.bit_length() * 0.30103:.0f} digits>"
    return text if len(text) <= n else text[:n] + "..."


def _number(path, v, minimum=None, strict=False, maximum=None, unit=""):
    _note(path, v, "number", minimum=minimum, strict=strict, maximum=maximum, unit=unit)
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{path} = {v!r}: expected a number{' [' + unit + ']' if unit else ''}")
    try:
        v = float(v)
    except OverflowError:  # an integer beyond float range (TOML integers have no limit)
        raise ConfigError(f"{path} = {_show(v)}: must be a finite number") from None
    if not math.isfinite(v):
        raise ConfigError(f"{path} = {v}: must be a finite number")
    if minimum is not None and (v <= minimum if strict else v < minimum):
        raise ConfigError(f"{path} = {v}: must be {'>' if strict else '>='} {minimum}"
                          f"{' ' + unit if unit else ''}")
    if maximum is not None and v > maximum:
        raise ConfigError(f"{path} = {v}: must be <= {maximum}{' ' + unit if unit else ''}")
    return v


def _integer(path, v, minimum=None, maximum=None):
    _note(path, v, "integer", minimum=minimum, maximum=maximum)
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        else:
            raise ConfigError(f"{path} = {_show(v)}: expected an integer")
    v = int(v)
    if minimum is not None and v < minimum:
        raise ConfigError(f"{path} = {_show(v)}: must be >= {minimum}")
    if maximum is not None and v > maximum:
        raise ConfigError(f"{path} = {_show(v)}: must be <= {maximum}")
    return v


def _choice(path, v, options):
    _note(path, v, "choice", options=tuple(options))
    if not isinstance(v, str) or v not in options:
        raise ConfigError(f"{path} = {v!r}: must be one of {', '.join(map(repr, options))}"
                          f"{_suggest(v, options)}")
    return v


def _bool(path, v):
    _note(path, v, "bool")
    if not isinstance(v, (bool, np.bool_)):
        raise ConfigError(f"{path} = {v!r}: expected true or false")
    return bool(v)


def _array(path, v):
    try:
        raw = np.asarray(v)
    except (TypeError, ValueError):  # ragged nesting
        raise ConfigError(f"{path} = {v!r}: expected numbers") from None
    if raw.dtype.kind not in "iuf":  # no strings, bools, complex numbers, None or tables
        raise ConfigError(f"{path} = {v!r}: expected real numbers")
    a = raw.astype(float)
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{path} = {v!r}: values must be finite")
    return a


def _vector(path, v, n, minimum=None, strict=False):
    """Scalar (repeated) or length-n list -> tuple of n floats."""
    _note(path, v, "vector", n=n, minimum=minimum, strict=strict)
    a = _array(path, v)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ConfigError(f"{path} = {v!r}: expected a number or a list of {n} numbers")
    if minimum is not None:
        bad = a <= minimum if strict else a < minimum
        if np.any(bad):
            raise ConfigError(f"{path} = {a.tolist()}: every entry must be "
                              f"{'>' if strict else '>='} {minimum}")
    return tuple(float(x) for x in a)


def _matrix(path, v, n, kind=None, cols=None):
    """Scalar (times I), length-n list (diagonal) or n x n nested list -> tuple of tuples.

    kind: None, "spd" (symmetric positive definite), "psd" (symmetric positive semidefinite),
    "invertible".
    """
    _note(path, v, "matrix", n=n, matrix=kind, cols=cols)
    cols = n if cols is None else cols
    a = _array(path, v)
    if a.ndim == 0 and cols == n:
        a = float(a) * np.eye(n)
    elif a.ndim == 0:
        a = np.full((n, cols), float(a))
    elif a.ndim == 1 and a.shape == (n,) and cols == n:
        a = np.diag(a)
    if a.shape != (n, cols):
        raise ConfigError(f"{path}: expected a number, a list of {n} (diagonal) or a "
                          f"{n}x{cols} matrix, got shape {a.shape}")
    if kind in ("spd", "psd"):
        if not np.allclose(a, a.T, rtol=1e-12, atol=1e-12):
            raise ConfigError(f"{path} = {a.tolist()}: must be symmetric")
        lam = np.linalg.eigvalsh(a)
        if kind == "spd" and lam.min() <= 0:
            raise ConfigError(f"{path} = {a.tolist()}: must be positive definite "
                              f"(smallest eigenvalue {lam.min():.3g})")
        if kind == "psd" and lam.min() < -1e-12 * max(1.0, abs(lam.max())):
            raise ConfigError(f"{path} = {a.tolist()}: must be positive semidefinite "
                              f"(smallest eigenvalue {lam.min():.3g})")
    if kind == "invertible" and abs(np.linalg.det(a)) < 1e-12:
        raise ConfigError(f"{path} = {a.tolist()}: must be invertible")
    return tuple(tuple(float(x) for x in row) for row in a)


def _rows(path, v, what):
    """A list of rows, each a list or a table (e.g. blends: [[t0, dv, T], ...])."""
    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, (list, tuple, np.ndarray)):
        raise ConfigError(f"{path} = {v!r}: expected a list of {what} rows")
    for i, b in enumerate(v):
        if isinstance(b, (str, bytes)) or not isinstance(b, (list, tuple, np.ndarray, Mapping)):
            raise ConfigError(f"{path}.{i} = {b!r}: expected {what}")
    return v


def _check_keys(path, d, allowed):
    if not isinstance(d, Mapping):
        raise ConfigError(f"{path}: expected a table/dict, got {type(d).__name__}")
    for k in d:
        if k not in allowed:
            raise ConfigError(f"{path}.{k}: unknown key{_suggest(k, allowed)}; "
                              f"allowed: {', '.join(allowed)}")


def check(path, v, rule):
    """Validate ``v`` at ``path`` by the checker call recorded as ``rule`` (:func:`recording`):
    the same checker with the same arguments, so the same value and the same error."""
    kind = rule["kind"]
    if kind == "number":
        return _number(path, v, rule["minimum"], rule["strict"], rule["maximum"], rule["unit"])
    if kind == "integer":
        return _integer(path, v, rule["minimum"], rule["maximum"])
    if kind == "choice":
        return _choice(path, v, rule["options"])
    if kind == "bool":
        return _bool(path, v)
    if kind == "vector":
        return _vector(path, v, rule["n"], rule["minimum"], rule["strict"])
    if kind == "matrix":
        return _matrix(path, v, rule["n"], rule["matrix"], rule["cols"])
    raise ValueError(f"{path}: no checker of kind {kind!r}")  # pragma: no cover - internal
