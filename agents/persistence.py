"""File primitives of the agents' files: atomic writes, the file errors, loading a model or
normalization statistics with an error that names the path.

Every file of a run directory (:class:`agents.rundir.RunDirectory`) is written atomically (a
temporary file in the same directory, fsynced, then ``os.replace``), so that an interrupted
write leaves the previous file.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import tempfile
import zipfile

__all__ = [
    "AgentFileError",
    "CorruptFileError",
    "MissingFileError",
    "atomic_save",
    "atomic_write",
    "deferred_interrupts",
    "load_model",
    "load_vecnormalize",
    "write_text",
]


class AgentFileError(RuntimeError):
    """A model, normalization, checkpoint or config file is missing or unreadable (the message
    names the path)."""

    def __init__(self, message, path):
        super().__init__(message)
        self.path = path


class MissingFileError(AgentFileError, FileNotFoundError):
    """The file does not exist."""


class CorruptFileError(AgentFileError):
    """The file exists but cannot be read (truncated, not a model, not a pickle ...)."""


def _temporary(path):
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    return tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=directory)


def _replace(tmp, path):
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _discard(tmp):
    try:
        os.unlink(tmp)
    except OSError:
        pass


def atomic_write(path, write):
    """Call ``write(f)`` with a binary file object on a temporary file in the directory of
    ``path``, flush and fsync it, then ``os.replace`` it onto ``path``.  On any error the
    temporary file is removed and ``path`` is untouched."""
    path = os.fspath(path)
    fd, tmp = _temporary(path)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        _replace(tmp, path)
    except BaseException:
        _discard(tmp)
        raise
    return path


def atomic_save(path, save):
    """:func:`atomic_write` for a writer that takes a path (``VecNormalize.save``): ``save(tmp)``
    on a temporary path beside ``path``, then fsync and ``os.replace``."""
    path = os.fspath(path)
    fd, tmp = _temporary(path)
    os.close(fd)
    try:
        save(tmp)
        _replace(tmp, path)
    except BaseException:
        _discard(tmp)
        raise
    return path


@contextlib.contextmanager
def deferred_interrupts():
    """Hold SIGINT and SIGTERM while the block runs (in the main thread; elsewhere a no-op), then
    deliver them to the handlers they had: a Ctrl-C or ``kill`` during a save interrupts after
    it.  (``torch.save`` writes through the file object's Python ``write``: a ``KeyboardInterrupt``
    raised in there comes out as a ``RuntimeError`` of its zip writer.)"""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = []
    signals = (signal.SIGINT, signal.SIGTERM)
    old = {s: signal.getsignal(s) for s in signals}
    for s in signals:
        if old[s] is not None:  # None: a handler not installed from Python, left alone
            signal.signal(s, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        for s in signals:
            if old[s] is not None:
                signal.signal(s, old[s])
        for s in dict.fromkeys(held):
            signal.raise_signal(s)


def write_text(path, text):
    """Write ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda f: f.write(text.encode()))


def load_model(path, algo, env=None, device="cpu", **kwargs):
    """``PPO.load`` / ``SAC.load`` / ``BatchedARS.load`` of ``path``, with a clear error for a missing or corrupt file."""
    from .factory import algo_class

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise MissingFileError(f"model file {path} does not exist", path)
    if not zipfile.is_zipfile(path):
        raise CorruptFileError(f"model file {path} is corrupt (not a valid zip archive; truncated?)", path)
    cls = algo_class(algo)  # ImportError naming the extra when the algorithm's package is missing
    try:
        return cls.load(path, env=env, device=device, **kwargs)
    except Exception as exc:
        raise CorruptFileError(f"model file {path} is corrupt or not a {algo.upper()} model: {exc!r}", path) from exc


def load_vecnormalize(path, venv=None):
    """The ``VecNormalize`` saved at ``path`` (``VecNormalize.save``), attached to ``venv`` if
    given (``VecNormalize.load``); without ``venv`` (to act, not to train) the statistics alone."""
    from stable_baselines3.common.vec_env import VecNormalize

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise MissingFileError(f"normalization statistics file {path} does not exist", path)
    try:
        if venv is not None:
            return VecNormalize.load(path, venv)
        with open(path, "rb") as f:
            obj = pickle.load(f)
    except Exception as exc:
        raise CorruptFileError(f"normalization statistics file {path} is corrupt: {exc!r}", path) from exc
    if not isinstance(obj, VecNormalize):
        raise CorruptFileError(f"normalization statistics file {path} does not hold a VecNormalize (got {type(obj).__name__})", path)
    return obj
