"""A bounded memo by exact key: the value caches of prepare and of a sweep's validation."""

from __future__ import annotations


def memo(cache: dict, key, compute, size: int):
    """``cache[key]``, computed by ``compute()`` on a miss; the cache is cleared when it holds
    ``size`` entries.  An unhashable key (e.g. one holding an array or a mapping) is computed
    every time, not cached."""
    try:
        return cache[key]
    except KeyError:
        pass
    except TypeError:  # unhashable key: no caching
        return compute()
    value = compute()
    if len(cache) >= size:
        cache.clear()
    cache[key] = value
    return value
