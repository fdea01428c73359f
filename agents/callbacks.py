"""Training callbacks: periodic evaluation with the shared evaluator, atomic checkpoints, speed,
the critic's warm-up (:class:`CriticWarmup`) and a curriculum's band driven from the model's steps
(:class:`CurriculumCallback`).

:class:`SpeedCallback` stays beside SB3's own counter, ``time/fps`` (an ``int`` of wall-clock steps
per second, recorded only at the logger's dumps inside ``learn``), because ``train_log.csv`` and
``eval_log.csv`` record what SB3 does not measure or does not keep for a caller: the float
``steps_per_s`` and ``wall_s`` of the session at any step, the process's CPU time ``cpu_s`` and
``steps_per_cpu_s``.
"""

from __future__ import annotations

import math
import os
import time
import weakref

import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.callbacks import CheckpointCallback as SB3CheckpointCallback

from .config import EVAL_DEFAULTS
from .inference import LoadedAgent
from .rundir import RunDirectory, evaluation_env_kwargs

__all__ = [
    "EVAL_FIELDS", "CheckpointCallback", "CriticWarmup", "CurriculumCallback", "EvalCallback", "SpeedCallback", "TimestepsProgressBar",
    "WallClockStop", "copy_steps", "vecnormalize_of",
]

#: columns of ``eval_log.csv`` (the learning curve)
EVAL_FIELDS = (
    "timesteps", "wall_s", "steps_per_s", "return", "settling_time_s", "settling_time_s_median",
    "settled_fraction", "peak_pointing_error_after_slew_deg", "final_pointing_error_deg",
    "residual_elastic_energy_j", "control_effort", "diverged_fraction",
)


def vecnormalize_of(model):
    """The ``VecNormalize`` of ``model``'s env (None when it has none): SB3's ``unwrap_vec_normalize``."""
    from stable_baselines3.common.vec_env import unwrap_vec_normalize

    return unwrap_vec_normalize(model.get_env())


class SpeedCallback(BaseCallback):
    """Measures training speed (environment steps per wall-clock second and per CPU second of
    the process, this session) and logs ``time/steps_per_s`` to TensorBoard at every rollout end."""

    def __init__(self):
        super().__init__()
        self.t0 = None
        self.c0 = None
        self.steps0 = 0

    def _on_training_start(self):
        self.t0 = time.perf_counter()
        self.c0 = time.process_time()
        self.steps0 = int(self.model.num_timesteps)

    @property
    def wall_s(self):
        return 0.0 if self.t0 is None else time.perf_counter() - self.t0

    @property
    def cpu_s(self):
        """The process's CPU time (every thread's) this session."""
        return 0.0 if self.c0 is None else time.process_time() - self.c0

    @property
    def steps_per_cpu_s(self):
        c = self.cpu_s
        return self.steps / c if c > 0 else math.nan

    @property
    def steps(self):
        return int(self.model.num_timesteps) - self.steps0 if self.t0 is not None else 0

    @property
    def steps_per_s(self):
        w = self.wall_s
        return self.steps / w if w > 0 else math.nan

    def _on_rollout_end(self):
        self.logger.record("time/steps_per_s", self.steps_per_s)

    def _on_step(self):
        return True


#: the clock of :class:`WallClockStop`, in seconds (a module attribute, so that a test replaces it
#: instead of sleeping)
clock = time.monotonic


class WallClockStop(BaseCallback):
    """Ends a training session once ``minutes`` of wall-clock time have passed since its start
    (the ``max_minutes`` setting of :class:`agents.config.RunConfig`; ``train_run`` adds it).

    PPO and SAC: checked at every step; the step at which the budget is met ends ``learn`` (its
    ``on_step`` returns False), so ``minutes`` 0 ends it at the first step, before any update.
    :class:`agents.ars.BatchedARS`: checked at the training's start and after each iteration's
    episodes (an iteration once begun is flown whole and its update made): the budget met sets
    the model's ``stop_requested``, and its ``learn`` ends before the next iteration (``minutes``
    0: before the first).  The time counts everything in the session, the periodic evaluations
    and checkpoints too.  After the session: ``stopped`` (whether the budget ended it),
    ``stopped_at`` (the model's steps then) and ``elapsed_s``.  The clock is the module's
    :data:`clock` (``time.monotonic``)."""

    def __init__(self, minutes):
        super().__init__()
        from scole_gym.validation import check_number

        self.minutes = check_number("max_minutes", minutes, 0, allowed="a finite number of minutes >= 0")
        self.t0 = None
        self.stopped, self.stopped_at, self.elapsed_s = False, None, None

    def _batched(self):
        return hasattr(self.model, "stop_requested")  # BatchedARS: between iterations

    def _expired(self):
        self.elapsed_s = clock() - self.t0
        return self.elapsed_s >= 60.0 * self.minutes

    def _stop(self):
        self.stopped, self.stopped_at = True, int(self.model.num_timesteps)
        if self._batched():
            self.model.stop_requested = True

    def _on_training_start(self):
        self.t0 = clock()
        self.stopped, self.stopped_at, self.elapsed_s = False, None, 0.0
        if self._batched() and self.minutes == 0:  # (met at the start: no iteration)
            self._stop()

    def _on_rollout_end(self):  # BatchedARS: after an iteration's episodes, before its update
        if self._batched() and not self.stopped and self._expired():
            self._stop()

    def _on_step(self):
        if self._batched():
            return True
        if self._expired():
            self._stop()
            return False
        return True


class CurriculumCallback(BaseCallback):
    """Drives a training curriculum (:mod:`agents.curriculum`) from the model's own step count.

    Each copy of the training env has taken :func:`copy_steps` steps: ``num_timesteps /
    n_envs``, or the model's ``copy_steps`` where it keeps its own (:class:`agents.ars.BatchedARS`,
    whose ``num_timesteps`` counts only the copies still in their episode of the iteration,
    while every copy steps with the batch).  An episode that a copy begins at a reset after its
    ``s``-th step runs with the band of :func:`~agents.curriculum.curriculum_band` at
    ``progress_of(curriculum, s)``, the rule of the env-side curriculum this replaced.  The
    callback sets it on every copy (``env_method("set_band", tolerance_deg, initial_fraction)``:
    a ``DummyVecEnv`` of SCOLE envs, the project's ``BatchedVecEnv``, through a ``VecNormalize``),
    only where it changed, for the resets to come: ``s + 1`` for those a step makes (after each
    step and at a rollout's start), ``s`` for a reset with no step before it (at the training's
    start and a rollout's end: BatchedARS resets every copy when its next iteration begins).  The
    env holds no count of its own, so a resumed run goes on where the model's step count says.

    ``learn`` resets the env before it starts its callbacks: :meth:`prime` (or ``model`` given
    here) sets the band of those first episodes and must come before ``model.learn``::

        cb = CurriculumCallback(config.curriculum, model)  # (config: the run's agents.config.RunConfig)
        model.learn(n, callback=cb, reset_num_timesteps=False)

    ``curriculum`` is validated with :func:`~agents.curriculum.check_curriculum`; its
    ``initial`` against ``randomize`` where given (the env's option), else by the env itself,
    which refuses a fraction other than 1 without a randomized initial state when the band is
    set (:meth:`prime`).  The band last set is remembered per env, and forgotten by
    :meth:`prime` and at the training's start: a new env (``model.set_env``) gets its band.
    Starting ``learn`` unprimed raises RuntimeError.
    """

    def __init__(self, curriculum, model=None, randomize=None):
        super().__init__()
        from .curriculum import check_curriculum

        if curriculum is None:
            raise ValueError("CurriculumCallback(curriculum=None) is not allowed; allowed: a curriculum dict "
                             "(agents.curriculum.check_curriculum)")
        self.curriculum = check_curriculum(curriculum, randomize, initial_needs_randomize=randomize is not None)
        self._set_on = None  # (a weak reference to the env, band): the band last set, and on which env
        self.primed = False
        if model is not None:
            self.prime(model)

    def band_after(self, copy_steps):
        """``(tolerance_deg, initial_fraction)`` of an episode begun after ``copy_steps`` steps of its copy."""
        from .curriculum import curriculum_band, progress_of

        return curriculum_band(self.curriculum, progress_of(self.curriculum, copy_steps))

    def prime(self, model):
        """Set the band of the episodes ``model.learn`` begins with (its env's reset), from the
        model's step count; call it before ``learn``."""
        self._set_on = None  # (whatever env it is now: set its band)
        self._set(model.get_env(), copy_steps(model))
        self.primed = True

    def _set(self, env, steps):
        band = self.band_after(steps)
        if self._set_on is None or self._set_on[0]() is not env or self._set_on[1] != band:
            env.env_method("set_band", *band)
            self._set_on = (weakref.ref(env), band)  # (weak: the callback keeps no env alive)

    def _on_training_start(self):
        if not self.primed:
            raise RuntimeError("CurriculumCallback: call prime(model) (or pass model=) before model.learn: learn resets the env "
                               "before it starts its callbacks, and the first episodes' band must be set before that")
        self._set_on = None
        self._set(self.training_env, copy_steps(self.model))

    def _on_rollout_start(self):  # the resets the rollout's steps make
        self._set(self.training_env, copy_steps(self.model) + 1)

    def _on_step(self):  # (after the step that made the count: the band of the resets the next one makes)
        self._set(self.training_env, copy_steps(self.model) + 1)
        return True

    def _on_rollout_end(self):  # a reset before any further step (BatchedARS's next iteration)
        self._set(self.training_env, copy_steps(self.model))


def copy_steps(model):
    """The steps each copy of ``model``'s training env has taken, over every episode: the model's
    ``copy_steps`` where it keeps one and has counted (:class:`agents.ars.BatchedARS`), else
    ``num_timesteps / n_envs`` (every copy steps at every step of an SB3 algorithm)."""
    steps = getattr(model, "copy_steps", None)
    return model.num_timesteps / model.n_envs if steps is None else steps


class CheckpointCallback(SB3CheckpointCallback):
    """SB3's ``CheckpointCallback`` with the run directory's atomic checkpoints
    (:meth:`agents.rundir.RunDirectory.save_checkpoint`: model, VecNormalize statistics, replay
    buffer if asked, ``latest.json``), every ``every`` environment steps counted from the model's
    step count (SB3's counts calls), at the first rollout start after that many, so that the
    checkpoint holds the parameters that the step count claims.  :meth:`save` also saves at once
    (at the end of training, on an interrupt)."""

    def __init__(self, run_dir, every, save_replay_buffer=False, keep=3):
        run_dir = run_dir if isinstance(run_dir, RunDirectory) else RunDirectory(run_dir)
        super().__init__(max(1, int(every)), run_dir.checkpoint_dir, name_prefix="ckpt", save_replay_buffer=bool(save_replay_buffer),
                         save_vecnormalize=True)
        self.run_dir = run_dir
        self.keep = keep
        self.last = None

    @property
    def every(self):
        return self.save_freq

    def _on_training_start(self):
        self.last = int(self.model.num_timesteps)

    def save(self):
        """Write a checkpoint of the model now; returns its ``latest.json`` record."""
        rec = self.run_dir.save_checkpoint(self.model, vecnormalize_of(self.model), save_replay_buffer=self.save_replay_buffer,
                                           keep=self.keep)
        self.last = int(self.model.num_timesteps)
        return rec

    def _on_rollout_start(self):  # after the previous update
        if self.model.num_timesteps - self.last >= self.every:
            self.save()

    def _on_step(self):
        return True


class EvalCallback(BaseCallback):
    """Every ``every`` steps, evaluate the current policy with :func:`scole_gym.evaluation.evaluate`
    (``episodes`` fixed episodes from ``seed``, on ``config["env_kwargs"]`` with its ``eval_env_kwargs``
    over them, :func:`agents.rundir.evaluation_env_kwargs`, through a
    :class:`~agents.inference.LoadedAgent` that applies the current normalization statistics and
    the base controller); log ``eval/*`` to TensorBoard and, with a ``run_dir``, append a row to
    its ``eval_log.csv`` and keep in its ``best/`` the model with the highest evaluation return so
    far (``model.zip``, ``vecnormalize.pkl``, ``config.json``, ``best.json``; loadable with
    :func:`agents.load`).

    ``at_start``: also evaluate before the first update (the untrained policy: for a residual
    agent, the base controller plus the initial policy's mean); default: when the run has no
    ``eval_log.csv`` yet.  (Not SB3's ``EvalCallback``: that one flies an eval VecEnv with
    ``evaluate_policy``; the project's evaluator flies its own envs, the residual base included,
    and returns its metrics.)"""

    def __init__(self, config, every, episodes=EVAL_DEFAULTS["episodes"], seed=EVAL_DEFAULTS["seed"], run_dir=None, at_start=None,
                 speed=None, verbose=0):
        super().__init__(verbose)
        self.config = dict(config)
        self.every = max(1, int(every))
        self.episodes = int(episodes)
        self.seed = int(seed)
        self.run_dir = run_dir if run_dir is None or isinstance(run_dir, RunDirectory) else RunDirectory(run_dir)
        self.at_start = (self.run_dir is None or not os.path.exists(self.run_dir.eval_log)) if at_start is None else at_start
        self.speed = speed
        self.last = None
        self.history = []
        self._agent = None
        self.best_return = self.run_dir.best_return() if self.run_dir is not None else -math.inf

    def _on_training_start(self):
        self.last = int(self.model.num_timesteps)
        if self.at_start:
            self.evaluate_now()

    def agent(self):
        """A :class:`LoadedAgent` view of the model being trained (base built once) with the
        training env's own, live normalization statistics."""
        if self._agent is None or self._agent.model is not self.model:
            self._agent = LoadedAgent(self.model, self.config)
        self._agent.vecnormalize = vecnormalize_of(self.model)
        return self._agent

    def evaluate_now(self):
        from scole_gym.evaluation import evaluate

        res = evaluate(
            self.agent(), self.config["env_id"], episodes=self.episodes, seed=self.seed,
            env_kwargs=evaluation_env_kwargs(self.config), progress=False,
        )
        s = res.summary
        row = {"timesteps": int(self.model.num_timesteps)}
        row["wall_s"] = self.speed.wall_s if self.speed is not None else math.nan
        row["steps_per_s"] = self.speed.steps_per_s if self.speed is not None else math.nan
        for key in EVAL_FIELDS[3:]:
            row[key] = float(s.get(key, math.nan))
        self.history.append(row)
        for key in EVAL_FIELDS[3:]:
            if math.isfinite(row[key]):  # an infinite settling time (never settled) is left out of TensorBoard
                self.logger.record(f"eval/{key}", row[key])
        self.logger.dump(int(self.model.num_timesteps))
        if self.run_dir is not None:
            self.run_dir.append_eval_log(EVAL_FIELDS, row)
            if math.isfinite(row["return"]) and row["return"] > self.best_return:
                self.best_return = row["return"]
                self.run_dir.save_best(self.model, vecnormalize_of(self.model), self.config, row)
        if self.verbose:
            print(
                f"[eval] {row['timesteps']:>9d} steps  return {row['return']:+.4f}  settling {row['settling_time_s']:.2f} s  "
                f"settled {row['settled_fraction']:.2f}"
            )
        self.last = int(self.model.num_timesteps)
        return res

    def _on_rollout_start(self):  # after the previous update (see CheckpointCallback)
        if self.model.num_timesteps - self.last >= self.every:
            self.evaluate_now()

    def _on_step(self):
        return True


class TimestepsProgressBar(BaseCallback):
    """A tqdm bar of the model's own step count, ``num_timesteps`` from its value at the start
    to that plus ``steps``: for learners whose ``on_step`` is not one step of every env copy
    (:class:`agents.ars.BatchedARS` calls it once per batched step and counts only the copies
    whose episode is still running; SB3's own bar would count them all)."""

    def __init__(self, steps, desc=None):
        super().__init__()
        self.steps = int(steps)
        self.desc = desc
        self.pbar = None
        self._start = 0

    def _on_training_start(self):
        from tqdm.rich import tqdm

        self._start = int(self.model.num_timesteps)
        self.pbar = tqdm(total=self.steps, desc=self.desc)

    def _on_step(self):
        self.pbar.n = int(self.model.num_timesteps) - self._start
        self.pbar.refresh()
        return True

    def _on_training_end(self):
        self.pbar.n = int(self.model.num_timesteps) - self._start
        self.pbar.refresh()
        self.pbar.close()


class CriticWarmup(BaseCallback):
    """Train only the critic of an actor-critic (PPO, A2C, SAC) for its first ``steps``
    environment steps: the actor's parameters are frozen (``requires_grad=False``) until then.

    A policy that starts good (cloned from a controller) is otherwise moved by advantages
    from a critic that starts cold; warming the critic on the start policy's own transitions
    first is the remedy.  The rollouts collected meanwhile still come from the (unchanging)
    actor.  The first update after ``steps`` steps trains both.  A parameter the policy holds
    fixed itself (``requires_grad=False`` at the start, e.g. ``learn_log_std=False``) stays fixed."""

    def __init__(self, steps):
        super().__init__()
        from scole_gym.validation import check_int

        self.steps = check_int("steps", steps, 0)
        self.frozen = False
        self._trainable = None

    def _actor_parameters(self):
        """The actor's trainable parameters, as they were when this callback first saw them."""
        if self._trainable is None:
            self._trainable = [p for p in self._all_actor_parameters() if p.requires_grad]
        return self._trainable

    def _all_actor_parameters(self):
        if hasattr(self.model, "actor"):  # SAC: its actor network (its own features extractor included)
            return list(self.model.actor.parameters())
        pol = self.model.policy
        mods = [pol.action_net, pol.mlp_extractor.policy_net]
        if not pol.share_features_extractor:
            mods.append(pol.pi_features_extractor)
        params = [p for m in mods for p in m.parameters()]
        return params + ([pol.log_std] if isinstance(getattr(pol, "log_std", None), th.nn.Parameter) else [])

    def _set(self, frozen):
        for p in self._actor_parameters():
            p.requires_grad_(not frozen)
        self.frozen = frozen

    def _on_training_start(self):
        self._set(self.model.num_timesteps < self.steps)

    def _on_rollout_end(self):  # before the update that uses this rollout
        if self.frozen and self.model.num_timesteps > self.steps:
            self._set(False)

    def _on_step(self):
        return True

    def _on_training_end(self):
        if self.frozen:
            self._set(False)
