"""The in-process caches of the house: bounded, first in first out, kept in a plain ``dict``.

    value = fifo_get(cache, key, build, maxsize)   # cache[key], or build() stored under key
    fifo_put(cache, key, value, maxsize)           # store, dropping the oldest entry when full

``functools.lru_cache`` keys on a function's arguments; these caches key on a normalized key the
caller makes (a maneuver's axis and angle, a model's parameters), not on the objects passed, and
some live on an object that is pickled with it (a model's perturbation models), which an
``lru_cache`` wrapper does not.  A ``dict`` pickles as it always has.
"""

from __future__ import annotations

__all__ = ["fifo_get", "fifo_put"]


def fifo_put(cache, key, value, maxsize):
    """``cache[key] = value``; a new key in a full cache (``maxsize`` entries) first drops the
    oldest one (the first inserted).  Returns ``value``."""
    if key not in cache and len(cache) >= maxsize:
        cache.pop(next(iter(cache)))
    cache[key] = value
    return value


def fifo_get(cache, key, build, maxsize):
    """``cache[key]``, or on a miss ``build()``, stored with :func:`fifo_put` (after it is built:
    a ``build`` that fills the same cache has its entries in first)."""
    if key in cache:
        return cache[key]
    return fifo_put(cache, key, build(), maxsize)
