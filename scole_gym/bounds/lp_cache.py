"""The bounds' linear programs solved once: :func:`linprog`, ``scipy.optimize.linprog`` behind a disk cache.

The flexible bound, TimeOptimal's plans and successive convexification solve some hundred LPs
(HiGHS) for one maneuver, seconds each at long horizons; the in-process cache of the bounds
(:mod:`scole_gym.bounds.cache`) shares them within a process, this one between processes (the
test suite's xdist workers, the next run of a script).  A file holds what the callers read of a
solution (``status``, ``message``, ``x``) under a hash of every bit of the problem: the cost, the
constraint matrices (dense, or a sparse matrix's format, indices and values), the right-hand
sides, the bounds, the method, this file's format version and the versions of scipy and numpy.
The same problem is the same file; any other problem (one bit of one coefficient, another method)
is another file, so a hit is what HiGHS returns for that very problem.  The files live in the
disk cache of :mod:`scole_gym.envs.library` (``$SCOLE_GYM_CACHE``, ``off``: none), written
atomically (a reader sees a whole file or none); an unreadable file is solved again and rewritten.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from types import SimpleNamespace

import numpy as np

__all__ = ["FORMAT_VERSION", "linprog", "problem_key"]

#: the format of the cached solutions; a change of what is stored must change it
FORMAT_VERSION = 1


def _update(h, name, value):
    """Feed ``value`` (None, a dense array or a scipy sparse matrix) into the hash ``h``."""
    h.update(name.encode() + b"\0")
    if value is None:
        h.update(b"none\0")
        return
    import scipy.sparse as sp

    if sp.issparse(value):
        m = value.tocsr()
        h.update(f"sparse {m.shape} {m.dtype.str} {m.has_canonical_format}\0".encode())
        for part in (m.indptr, m.indices, m.data):
            a = np.ascontiguousarray(part)
            h.update(f"{a.dtype.str} {a.shape}\0".encode())
            h.update(a.tobytes())
        return
    a = np.ascontiguousarray(np.asarray(value, dtype=float))
    h.update(f"dense {a.dtype.str} {a.shape}\0".encode())
    h.update(a.tobytes())


def _bounds_array(bounds):
    """``bounds`` (a ``(lo, hi)`` pair or a list of them, None for unbounded) as an array of
    floats, None as -inf / +inf (linprog's meaning), with the pair's shape kept apart."""
    pairs = np.asarray([bounds] if isinstance(bounds, tuple) else bounds, dtype=object).reshape(-1, 2)
    lo = np.array([-np.inf if v is None else float(v) for v in pairs[:, 0]])
    hi = np.array([np.inf if v is None else float(v) for v in pairs[:, 1]])
    return np.stack([lo, hi], axis=1)


def problem_key(c, A_ub, b_ub, A_eq, b_eq, bounds, method):
    """The hash naming the solution of this LP (module docstring)."""
    import scipy

    h = hashlib.sha256(f"scole_gym.bounds.lp_cache {FORMAT_VERSION} scipy {scipy.__version__} numpy {np.__version__} "
                       f"method {method} pair {isinstance(bounds, tuple)}\0".encode())
    for name, value in (("c", c), ("A_ub", A_ub), ("b_ub", b_ub), ("A_eq", A_eq), ("b_eq", b_eq),
                        ("bounds", _bounds_array(bounds))):
        _update(h, name, value)
    return h.hexdigest()[:32]


def _load(path, n):
    try:
        with np.load(path, allow_pickle=False) as f:
            status, message, x, has_x = int(f["status"]), str(f["message"]), f["x"], bool(f["has_x"])
    except (OSError, KeyError, ValueError, EOFError):  # missing, truncated or corrupt: solve it again
        return None
    if has_x and x.shape != (n,):
        return None
    return SimpleNamespace(status=status, message=message, x=x if has_x else None)


def _save(path, out):
    directory = os.path.dirname(path)
    try:
        os.makedirs(directory, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, suffix=".npz.tmp")
    except OSError:
        return
    try:
        with os.fdopen(fd, "wb") as f:
            x = out.x
            np.savez(f, status=np.int64(out.status), message=np.str_(str(out.message)),
                     x=np.zeros(0) if x is None else np.asarray(x, float), has_x=np.bool_(x is not None))
        os.replace(tmp, path)  # atomic: a reader sees the old file or the whole new one
    except OSError:
        if os.path.exists(tmp):
            os.remove(tmp)


def linprog(c, A_ub=None, b_ub=None, A_eq=None, b_eq=None, bounds=(0, None), method="highs"):
    """``scipy.optimize.linprog(c, A_ub, b_ub, A_eq, b_eq, bounds, method)``'s ``status``,
    ``message`` and ``x`` (a namespace), from the disk cache where it holds this problem, else
    solved and written there."""
    import scipy.optimize as so

    from ..envs.library import cache_dir

    directory = cache_dir()
    path = None
    if directory is not None:
        path = os.path.join(directory, f"lp-{problem_key(c, A_ub, b_ub, A_eq, b_eq, bounds, method)}.npz")
        if os.path.exists(path):
            hit = _load(path, len(c))
            if hit is not None:
                return hit
    res = so.linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method=method)
    out = SimpleNamespace(status=int(res.status), message=str(res.message),
                          x=None if res.x is None else np.asarray(res.x, float))
    if path is not None:
        _save(path, out)
    return out
