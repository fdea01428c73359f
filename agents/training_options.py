"""The options of a training run (:class:`~agents.training_options.TrainOptions`: ``python
train.py``'s, by name) and what the steps of :func:`agents.training.train_run` share
(:class:`~agents.training_options.TrainingRun`); the defaults (the algorithm, the env, the run
directory) and the final table's constants (its seed, episodes and dynamics,
:func:`~agents.training_options.final_dynamics`).  Imported from :mod:`agents.training` too.
"""

from __future__ import annotations

import dataclasses
import os

from scole_gym.evaluation import DEFAULT_ENV as _DEFAULT_ENV
from scole_gym.validation import UserError

from .config import OVERRIDES, RunConfig
from .hyperparams import ALGOS
from .residual import BASES
from .rundir import RunDirectory

#: the algorithm of ``python train.py`` with no arguments: the best learned controller of the
#: study in docs/results.md (a linear residual over TimeOptimal, agents/hyperparams/OrbitSlew-v0_ars.yml)
DEFAULT_ALGO = "ars"
#: the env of ``python train.py`` with no ``--env``: :data:`scole_gym.evaluation.DEFAULT_ENV`, evaluate.py's too
DEFAULT_ENV = _DEFAULT_ENV
#: the ``residual`` option's values (``--residual``): a base of :data:`agents.residual.BASES`, or "none"
RESIDUAL_CHOICES = BASES + ("none",)
#: the env options that each controller sets for itself in the final comparison (the agent its
#: own, a baseline those of ``baselines.ENV_OPTIONS``): its interface, not the problem's; every
#: other option of the training env (the problem and its conditions) applies to every controller
CONTROLLER_OPTIONS = ("reference", "observation")
#: the first seed of the final evaluation (stated in its evaluate.py command).  Held out: the
#: periodic evaluations (which pick ``best/``) fly ``eval.seed`` on (1000 in the shipped files),
#: ARS's training episodes draw 31-bit seeds at random, and the training copies of PPO and SAC
#: start from ``seed + i`` (i < n_envs) and then continue their generators; 5000 is also the
#: first seed of the recorded evaluations in docs/results.md
FINAL_SEED = 5000
#: the final table's episodes per controller when ``final_episodes`` is not given (the YAML's
#: ``eval.episodes`` if larger): enough for a paired standard error of the settling time
FINAL_EPISODES = 20
#: the dynamics the final table scores every controller on (``--final-dynamics``, default both):
#: the design model and the plant, the training one first.  A controller scored only on the
#: model it was designed on has shown nothing about the plant
FINAL_DYNAMICS = ("perturbation", "nonlinear")


@dataclasses.dataclass
class TrainOptions:
    """The options of one training run: ``python train.py``'s (``docs/training.md``), by name.

    ``hyperparams``: a YAML file (default ``agents/hyperparams/<EnvName>_<algo>.yml``), a
    hyperparameter set (a dict, as :func:`agents.hyperparams.validate_hyperparams` takes it) or
    an :class:`agents.config.RunConfig`.  The overrides of it (:meth:`overrides`: ``env_kwargs``,
    ``residual``, ``residual_scale``, ``timesteps``, ``n_envs``, ``eval_every``,
    ``eval_episodes``, ``checkpoint_every``, ``max_minutes``, ``eval_env_kwargs``) are names of :data:`agents.config.OVERRIDES`, and
    go through :meth:`agents.config.RunConfig.with_overrides`; the other fields are the run's
    own (seed, run directory, resuming, the final table, output), not its configuration.
    ``env_kwargs`` are merged over its ``env_kwargs``; ``residual`` is a base name or ``"none"``
    (a pure policy); ``final_dynamics`` the dynamics of the final table (``--final-dynamics``:
    names of :data:`~agents.training_options.FINAL_DYNAMICS`, a tuple or comma-separated; None: both).  None leaves the
    set's value.  ``progress``, ``plots`` and ``baselines`` are the negations of
    ``--no-progress``, ``--no-plots`` and ``--no-baselines``."""

    algo: str | None = None
    env: str | None = None
    env_kwargs: dict | None = None
    timesteps: int | None = None
    seed: int = 0
    n_envs: int | None = None
    out: str | None = None
    resume: bool = False
    overwrite: bool = False
    eval_every: int | None = None
    eval_episodes: int | None = None
    final_episodes: int | None = None
    final_dynamics: tuple | str | None = None
    checkpoint_every: int | None = None
    max_minutes: float | None = None
    eval_env_kwargs: dict | None = None
    residual: str | None = None
    residual_scale: float | None = None
    hyperparams: str | dict | object | None = None
    progress: bool = True
    plots: bool = True
    baselines: bool = True
    verbose: int = 1

    def overrides(self):
        """The overrides of the run's configuration given here (None: not given), by their
        names in :data:`agents.config.OVERRIDES` (:meth:`agents.config.RunConfig.with_overrides`)."""
        return {name: getattr(self, name) for name in OVERRIDE_FIELDS}

    def check(self):
        """The numeric options: whole step counts >= 1, a finite residual scale
        (:mod:`scole_gym.validation`, named by their command-line flags); the env id resolved."""
        from scole_gym.validation import check_number, check_whole

        from .hyperparams import resolve_env_id

        try:
            for flag, val in (("--timesteps", self.timesteps), ("--eval-every", self.eval_every),
                              ("--checkpoint-every", self.checkpoint_every), ("--n-envs", self.n_envs),
                              ("--eval-episodes", self.eval_episodes), ("--final-episodes", self.final_episodes)):
                if val is not None:
                    check_whole(flag, val, 1)
            if self.residual_scale is not None:
                check_number("--residual-scale", self.residual_scale, 0, 2,
                             allowed="a number in [0, 2] (a fraction of the actuator limits)")
            if self.env is not None:
                self.env = resolve_env_id(self.env, where="--env")
            if self.final_dynamics is not None:
                self.final_dynamics = parse_final_dynamics(self.final_dynamics)
        except ValueError as exc:
            raise UserError(str(exc))
        return self


#: the fields of :class:`TrainOptions` that override the run's configuration: the names of
#: :data:`agents.config.OVERRIDES` that have a ``train.py`` flag
OVERRIDE_FIELDS = tuple(name for name, (flag, _) in OVERRIDES.items() if flag)


class TrainingRun:
    """What the steps of :func:`~agents.training.train_run` share: the run directory (``run``, a
    :class:`RunDirectory`, and its path ``out``), the algorithm, env, seed, the run's one
    configuration (``config``, an :class:`agents.config.RunConfig`: what the factory, callbacks,
    start message and final table read; a flat set given here is made one, once) and the run's
    ``config.json`` (``cfg``), the training env and model, and the options.  There is no flat
    set here: ``hp`` is refused (an ``AttributeError``), read ``config``'s fields."""

    def __init__(self, out, algo, env_id, seed, config, cfg, venv=None, model=None, resumed=False, options=None):
        self.run = out if isinstance(out, RunDirectory) else RunDirectory(out)
        self.out = self.run.path
        if not isinstance(config, RunConfig):
            config = RunConfig.from_hyperparams(config, algo)
        self.algo, self.env_id, self.seed, self.config = algo, env_id, seed, config
        self.cfg, self.venv, self.model, self.resumed = cfg, venv, model, resumed
        self.options = options or TrainOptions()
        self.paired = []
        self.final = []
        #: the session's :class:`agents.callbacks.WallClockStop` (None: no ``max_minutes``)
        self.clock_stop = None

    @property
    def hp(self):
        """Refused: the run holds one configuration, :attr:`config` (an ``AttributeError`` saying so)."""
        raise AttributeError("TrainingRun has no flat set hp: read TrainingRun.config (an agents.config.RunConfig; "
                             "config.hyperparams() gives its flat set)")

    @hp.setter
    def hp(self, value):
        """Refused: set :attr:`config` (an ``AttributeError`` saying so)."""
        raise AttributeError("TrainingRun has no flat set hp: set TrainingRun.config (an agents.config.RunConfig, "
                             "config.with_overrides(...) derives a changed one)")


def parse_final_dynamics(value):
    """``--final-dynamics``: a tuple of distinct names of :data:`~agents.training_options.FINAL_DYNAMICS`, from a tuple or
    list or a comma-separated string (``"perturbation"``, ``"nonlinear,perturbation"``; ``"both"``
    for both); else ``ValueError`` naming the bad value and what is allowed."""
    from scole_gym.validation import fail

    allowed = (f"one of {', '.join(FINAL_DYNAMICS)}, or several comma-separated (e.g. {','.join(FINAL_DYNAMICS)}), "
               "or both")
    names = [v.strip() for v in value.split(",")] if isinstance(value, str) else value
    if isinstance(names, (list, tuple)) and list(names) == ["both"]:
        return FINAL_DYNAMICS
    if (not isinstance(names, (list, tuple)) or not names or any(n not in FINAL_DYNAMICS for n in names)
            or len(set(names)) != len(names)):
        fail("--final-dynamics", value, allowed)
    return tuple(names)


def final_dynamics(training_dynamics, chosen=None):
    """The dynamics of the final table, in its order: of ``chosen`` (default :data:`~agents.training_options.FINAL_DYNAMICS`),
    ``training_dynamics`` first, then the others in :data:`~agents.training_options.FINAL_DYNAMICS`' order."""
    chosen = FINAL_DYNAMICS if chosen is None else parse_final_dynamics(chosen)
    return tuple(sorted(chosen, key=lambda d: (d != training_dynamics, FINAL_DYNAMICS.index(d))))


def default_algo(hyperparams):
    """The algorithm when none is given: :data:`~agents.training_options.DEFAULT_ALGO` for the shipped files; for a
    hyperparameter file, the ``_<algo>`` of its name (``OrbitSlew-v0_sac.yml``), else PPO; for
    an :class:`agents.config.RunConfig`, its algorithm; anything else a :class:`UserError`."""
    if hyperparams is None:
        return DEFAULT_ALGO
    if isinstance(hyperparams, dict):
        return "ppo"
    if isinstance(hyperparams, RunConfig):
        return hyperparams.algo
    if not isinstance(hyperparams, (str, os.PathLike)):
        raise UserError(f"--hyperparams: got a value of type {type(hyperparams).__name__}; allowed: a path, a dict "
                        "(a flat set) or an agents.config.RunConfig")
    stem = os.path.splitext(os.path.basename(hyperparams))[0]
    suffix = stem.rsplit("_", 1)[-1] if "_" in stem else None
    return suffix if suffix in ALGOS else "ppo"


def default_out(env_id, algo, seed):
    """The default run directory: ``runs/<EnvName>_<algo>_<seed>``."""
    from .hyperparams import env_name

    return os.path.join("runs", f"{env_name(env_id or DEFAULT_ENV)}_{algo or DEFAULT_ALGO}_{seed}")
