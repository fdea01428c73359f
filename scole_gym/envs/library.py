"""The library of perturbation models of an environment's maneuvers: built once, shared, cached on disk.

The discrete perturbation model of one maneuver (:class:`~scole_gym.physics.perturbation.PerturbationModel`:
``Phi``, ``Gamma``, ``c`` for every control interval) takes about a second to build.  An
environment with a maneuver distribution (:mod:`scole_gym.envs.maneuvers`) needs one for every
maneuver of its library; :func:`perturbation_models` gives them (and :func:`perturbation_model`
the one of a fixed maneuver: the env's, LQR's and TimeOptimal's design models and the flexible
bound's, so that another process, an xdist worker of the test suite or the next run of a script,
reads them instead of building them again), in this order of preference:

1. the model's own in-process store (``SCOLEModel.perturbation``, which every env, baseline and
   bound of the process shares; a library's models are pinned there, not evicted);
2. the disk cache: one ``.npz`` file per model under :func:`cache_dir`, named by a hash of
   everything that defines it (:func:`model_key`: the code's format version, the configuration,
   every physical parameter, the nominal model a variant's modes are aligned to (``aligned_to``),
   the number of modes, the maneuver's axis, angle and acceleration,
   the control interval, the horizon, the Magnus substeps, the feedforward flag and a window's
   intervals (a stiffness drift's chain: each segment's maps alone), written atomically, so that a hit gives bit-identical maps and a changed option misses;
3. built, in parallel worker processes where there are several to build and cores to build them
   on, with a progress bar (tqdm) on the way.

The pool is a spawn :class:`concurrent.futures.ProcessPoolExecutor` beside a tqdm bar, not
``tqdm.contrib.concurrent.process_map``, because tqdm is no dependency of the env (only of the
``learn`` extra), so the pool must run without it, and because where the default start method is
fork (Linux before Python 3.14) process_map's default lock, tqdm's ``mp_lock``, is made in that
context and cannot be sent to spawned workers ("A SemLock created in a fork context is being
shared with a process in a spawn context").

The cache directory is ``$SCOLE_GYM_CACHE`` if set (``off`` or an empty string: no disk cache),
else ``~/.cache/scole_gym``.  The number of build processes is ``$SCOLE_GYM_WORKERS`` if set (1:
in this process; the test suite's choice under pytest-xdist, whose workers already take a core
each), else one per core.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import tempfile

import numpy as np

__all__ = ["CACHE_ENV", "WORKERS_ENV", "build_workers", "cache_dir", "model_key", "perturbation_model", "perturbation_models"]

#: the environment variable naming the cache directory ("off" or "": none)
CACHE_ENV = "SCOLE_GYM_CACHE"
#: the environment variable giving the number of build processes (default: the cores)
WORKERS_ENV = "SCOLE_GYM_WORKERS"
#: the format of the cached files; a change of the discretization must change it
FORMAT_VERSION = 1


def cache_dir():
    """The disk cache's directory (created on first write), or None when it is off."""
    value = os.environ.get(CACHE_ENV)
    if value is None:
        return os.path.join(os.path.expanduser("~"), ".cache", "scole_gym")
    if value.strip() in ("", "off", "0", "none"):
        return None
    return value


def build_workers():
    """The processes that build a library's models by default: ``$SCOLE_GYM_WORKERS`` if set
    (at least 1), else the cores."""
    value = os.environ.get(WORKERS_ENV, "").strip()
    if value:
        try:
            return max(1, int(value))
        except ValueError:
            raise ValueError(f"{WORKERS_ENV}={value!r}: expected a number of processes (1: build in this process)") from None
    return os.cpu_count() or 1


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.floating, float)):
        return float(v).hex()  # every bit of it
    if isinstance(v, (np.integer, int, bool, np.bool_)):
        return int(v)
    return v


def model_key(model, maneuver, dt, horizon, n_substeps, feedforward, window=None):
    """The hash naming a perturbation model: of everything that defines it (module docstring);
    ``window``: ``(k0, k1)`` (:class:`~scole_gym.physics.perturbation.PerturbationModel`'s, k1
    None: the record's end), None: every interval (the key it always had)."""
    import dataclasses

    def fields(params):
        return {f.name: _jsonable(getattr(params, f.name)) for f in dataclasses.fields(params)}

    params = fields(model.params)
    ref = model.aligned_to
    desc = {
        "version": FORMAT_VERSION, "config": model.config, "n_modes": int(model.n_modes), "params": params,
        "axis": _jsonable(np.asarray(maneuver.axis, float)), "angle": _jsonable(float(maneuver.angle)),
        "alpha": _jsonable(float(maneuver.alpha)), "dt": _jsonable(float(dt)), "horizon": _jsonable(float(horizon)),
        "n_substeps": None if n_substeps is None else int(n_substeps), "feedforward": bool(feedforward),
    }
    if ref is not None:  # a structural variant, its modes aligned to the nominal's (an unaligned one misses)
        desc["aligned_to"] = fields(ref.params)
    if window is not None:  # (absent without one: the whole record's keys are unchanged)
        desc["window"] = [int(window[0]), None if window[1] is None else int(window[1])]
    return hashlib.sha256(json.dumps(desc, sort_keys=True).encode()).hexdigest()[:32]


def _path(directory, key):
    return os.path.join(directory, f"perturbation-{key}.npz")


def _load(model, maneuver, dt, horizon, n_substeps, feedforward, path, window=None):
    from ..physics.perturbation import PerturbationModel

    try:
        with np.load(path) as f:
            Phi, Gamma, c = f["Phi"], f["Gamma"], f["c"]
    except (OSError, KeyError, ValueError, EOFError):  # missing, truncated or corrupt: build it again
        return None
    pm = PerturbationModel(model.dynamics, maneuver, model.reference_command(maneuver), dt, horizon, n_substeps,
                           feedforward, discretize=False, window=window)
    n = pm.end_step - pm.first_step  # (n_steps without a window)
    if Phi.shape != (n, pm.n_x, pm.n_x) or Gamma.shape != (n, pm.n_x, pm.n_u) or c.shape != (n, pm.n_x):
        return None
    pm.Phi, pm.Gamma, pm.c = Phi, Gamma, c
    return pm


def _save(pm, path):
    directory = os.path.dirname(path)
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, Phi=pm.Phi, Gamma=pm.Gamma, c=pm.c)
        os.replace(tmp, path)  # atomic: a reader sees the old file or the whole new one
    except OSError:
        if os.path.exists(tmp):
            os.remove(tmp)


def _build(args):
    """Worker: the maps of one maneuver (module-level, so that a process pool can run it)."""
    config, n_modes, overrides, ref_overrides, maneuver, dt, horizon, n_substeps, feedforward = args
    from ..physics import make_model
    from ..physics.perturbation import PerturbationModel

    ref = None if ref_overrides is None else make_model(config, n_modes=n_modes, **ref_overrides)
    model = make_model(config, n_modes=n_modes, align_modes_to=ref, **overrides)
    pm = PerturbationModel(model.dynamics, maneuver, model.reference_command(maneuver), dt, horizon, n_substeps, feedforward)
    return pm.Phi, pm.Gamma, pm.c


def _overrides(model):
    """The parameters of ``model`` that differ from their defaults (None for None)."""
    import dataclasses

    if model is None:
        return None
    default = type(model.params)()
    out = {}
    for f in dataclasses.fields(model.params):
        v, d = getattr(model.params, f.name), getattr(default, f.name)
        if not np.array_equal(np.asarray(v), np.asarray(d)):
            out[f.name] = v
    return out


@contextlib.contextmanager
def _main_not_reimported():
    """While the build's worker processes start: the caller's ``__main__`` hidden from
    ``multiprocessing``'s spawn, so that the workers, which need only :func:`_build`, do not
    re-run the user's script (which, without an ``if __name__ == "__main__":`` guard, would
    build the library again in every worker and fail)."""
    main = sys.modules.get("__main__")
    if main is None:
        yield
        return
    saved = {k: vars(main)[k] for k in ("__spec__", "__file__") if k in vars(main)}
    try:
        main.__spec__ = None
        vars(main).pop("__file__", None)
        yield
    finally:
        vars(main).pop("__spec__", None)
        vars(main).update(saved)


def _progress_bar(model, total):
    """A tqdm bar for building ``total`` perturbation models of ``model``, or None without tqdm."""
    try:
        from tqdm.auto import tqdm

        return tqdm(total=total, desc=f"perturbation models ({model.config}, {model.n_modes} modes)", unit="model")
    except ImportError:
        return None


def _build_all(args, n_workers, bar):
    """:func:`_build` of each of ``args``, in their order: in ``n_workers`` spawned processes where
    more than one (and more than one to build), else in this process; ``bar`` (or None) counts them."""
    results = []
    if n_workers > 1 and len(args) > 1:
        import concurrent.futures as cf
        import multiprocessing as mp

        with _main_not_reimported(), cf.ProcessPoolExecutor(n_workers, mp_context=mp.get_context("spawn")) as pool:
            for res in pool.map(_build, args):
                results.append(res)
                if bar is not None:
                    bar.update(1)
    else:
        for a in args:
            results.append(_build(a))
            if bar is not None:
                bar.update(1)
    return results


def perturbation_model(model, maneuver, dt, horizon, feedforward=True, n_substeps=None):
    """:meth:`SCOLEModel.perturbation <scole_gym.physics.model.SCOLEModel.perturbation>` of one
    maneuver through the disk cache: the in-process store's model, else the cached file's, else
    built (in this process) and written; kept in the in-process store as that method keeps it."""
    return perturbation_models(model, [maneuver], dt, horizon, feedforward, n_substeps, progress=False, workers=1)[0]


def perturbation_models(model, maneuvers, dt, horizon, feedforward=True, n_substeps=None, progress=None, workers=None,
                        window=None):
    """The perturbation models of ``model`` about each of ``maneuvers`` (zero-order
    :class:`~scole_gym.physics.maneuver.Maneuver` objects), as a list in their order (module
    docstring: in-process store, disk cache, or built).

    ``window``: None (every interval), or ``(k0, k1)``, the maps of those intervals alone
    (:class:`~scole_gym.physics.perturbation.PerturbationModel`'s ``window``: a segment of a
    stiffness drift's chain).

    ``progress``: a progress bar while building (default: when more than one is built);
    ``workers``: processes that build in parallel (default: :func:`build_workers`, the cores or
    ``$SCOLE_GYM_WORKERS``, at most one per model to build; 1: in this process).
    """
    from ..physics.perturbation import PerturbationModel

    out = [model.stored_perturbation(m, dt, horizon, n_substeps, feedforward, window=window) for m in maneuvers]
    directory = cache_dir()
    todo = []
    for i, m in enumerate(maneuvers):
        if out[i] is not None:
            continue
        key = model_key(model, m, dt, horizon, n_substeps, feedforward, window)
        path = None if directory is None else _path(directory, key)
        if path is not None and os.path.exists(path):
            out[i] = _load(model, m, dt, horizon, n_substeps, feedforward, path, window)
        if out[i] is None:
            todo.append((i, path))
    if todo:
        n_workers = min(len(todo), build_workers()) if workers is None else max(1, int(workers))
        base = (model.config, int(model.n_modes), _overrides(model), _overrides(model.aligned_to))
        args = [(*base, maneuvers[i], float(dt), float(horizon), n_substeps, bool(feedforward)) for i, _ in todo]
        show = (len(todo) > 1) if progress is None else bool(progress)
        bar = _progress_bar(model, len(todo)) if show else None
        if window is None:
            results = _build_all(args, n_workers, bar)
        else:  # a chain's segment (one maneuver): built here on ``model`` itself, as model.perturbation builds it
            results = []
            for i, _ in todo:
                pm = PerturbationModel(model.dynamics, maneuvers[i], model.reference_command(maneuvers[i]), dt, horizon,
                                       n_substeps, feedforward, window=window)
                results.append((pm.Phi, pm.Gamma, pm.c))
        if bar is not None:
            bar.close()
        for (i, path), (Phi, Gamma, c) in zip(todo, results):
            m = maneuvers[i]
            pm = PerturbationModel(model.dynamics, m, model.reference_command(m), dt, horizon, n_substeps, feedforward,
                                   discretize=False, window=window)
            pm.Phi, pm.Gamma, pm.c = Phi, Gamma, c
            if path is not None:
                _save(pm, path)
            out[i] = pm
    for m, pm in zip(maneuvers, out):
        model.store_perturbation(pm, pin=len(maneuvers) > 1, window=window)
    return out
