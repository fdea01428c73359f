"""Seed and hyperparameter sweeps of the training on Ray Tune (``python sweep.py``).

* :mod:`agents.sweeps.description`: the YAML description, loaded and validated (:func:`load_sweep`);
* :mod:`agents.sweeps.driver`: the Tune trainable (one :func:`agents.training.train_run` per
  trial), Ray's start and the ``Tuner`` (:func:`run`: a whole sweep);
* :mod:`agents.sweeps.results`: the rows, the ranking, ``results.csv`` / ``results.md`` and ``best/``.

Importing the package does not import Ray.  Schema, ranking, outputs and ``--resume``:
``docs/training.md``; Ray clusters and shared storage: README, "Scaling out with Ray".
"""

from .description import DEFAULT_MODES, SEARCH_TYPES, SWEEP_KEYS, SWEEP_METRICS, load_sweep
from .driver import RAY_MISSING, init_ray, param_space, run, trial
from .results import STATE_FILE, TRIAL_FILE, rank_rows

__all__ = [
    "DEFAULT_MODES", "RAY_MISSING", "SEARCH_TYPES", "STATE_FILE", "SWEEP_KEYS", "SWEEP_METRICS", "TRIAL_FILE",
    "init_ray", "load_sweep", "param_space", "rank_rows", "run", "trial",
]
