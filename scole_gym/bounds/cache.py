"""The in-process cache of the bounds: the flexible and rigid bounds keyed by their
:class:`~scole_gym.bounds.spec.BoundSpec`, the rest-at-target models and :func:`lower_bounds
<scole_gym.bounds.environment.lower_bounds>` (a tag and the flexible bound's specification).

One bounded first-in-first-out cache (:mod:`scole_gym.caching`) with hit and miss counts, not
``functools.lru_cache``: the specification is the key, made and normalized by the caller, and
the counts are the cache's, over every kind of entry.  Nothing is written to disk.  A key holds
the model it is of (a specification holds its model), so the model lives as long as its entries.
"""

from __future__ import annotations

from ..caching import fifo_get

__all__ = ["CACHE_SIZE", "cache_clear", "cache_info", "cached"]

#: the most entries the cache holds (the first inserted goes first)
CACHE_SIZE = 64

_CACHE: dict = {}
_STATS = {"hits": 0, "misses": 0}


def cache_info():
    """{"hits", "misses", "size"} of the bounds cache (flexible LPs, rest models, lower_bounds)."""
    return {**_STATS, "size": len(_CACHE)}


def cache_clear():
    """Empty the bounds cache and zero its counts."""
    _CACHE.clear()
    _STATS["hits"] = _STATS["misses"] = 0


def cached(key, build):
    """The entry under ``key`` (a BoundSpec, or a tuple holding one or a model), or ``build()``
    stored under it; counts a hit or a miss."""
    _STATS["hits" if key in _CACHE else "misses"] += 1
    return fifo_get(_CACHE, key, build, CACHE_SIZE)


def _model_key(model):
    """(id, config, n_modes) of a model, for keys made outside this package that hold the model
    alive in their values (``baselines.time_optimal``'s corrections)."""
    return (id(model), model.config, model.n_modes)
