"""Copying and pickling of objects that hold views of their own arrays.

numpy's copies (``copy.deepcopy``, ``pickle``) do not keep one array a view of another, and a
closure bound to an object's arrays does not pickle.  :class:`RebindsViews` drops the attributes
named in ``_VIEWS`` from the state, and makes them again on the copy with ``_rebind_views()``.
"""

from __future__ import annotations

__all__ = ["RebindsViews"]


class RebindsViews:
    """Mixin: ``_VIEWS`` (attribute names) are left out of a copy or a pickle, and the copy's
    ``_rebind_views()`` makes them again from the arrays that were copied."""

    _VIEWS: tuple = ()

    def _rebind_views(self):  # pragma: no cover - every user overrides it
        raise NotImplementedError

    def __getstate__(self):
        state = self.__dict__.copy()
        for key in self._VIEWS:
            state.pop(key, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._rebind_views()
