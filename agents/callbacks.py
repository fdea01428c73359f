"""Training callbacks: periodic evaluation with the shared evaluator, atomic checkpoints, speed."""

from __future__ import annotations

import csv
import math
import os
import time

import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from .persistence import LoadedAgent, save_best, save_checkpoint

__all__ = [
    "EVAL_FIELDS", "CheckpointCallback", "CriticWarmup", "EvalCallback", "SpeedCallback", "TimestepsProgressBar",
    "append_csv",
]

#: columns of ``eval_log.csv`` (the learning curve)
EVAL_FIELDS = (
    "timesteps", "wall_s", "steps_per_s", "return", "settling_time_s", "settling_time_s_median",
    "settled_fraction", "peak_pointing_error_after_slew_deg", "final_pointing_error_deg",
    "residual_elastic_energy_j", "control_effort", "diverged_fraction",
)


def append_csv(path, fields, row):
    """Append ``row`` (a dict) to the CSV ``path``, writing the header if the file is new."""
    new = not os.path.exists(path) or os.path.getsize(path) == 0
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(fields), extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerow(row)
        f.flush()


def _vecnormalize_of(model):
    from stable_baselines3.common.vec_env import VecNormalize

    env = model.get_env()
    while env is not None:
        if isinstance(env, VecNormalize):
            return env
        env = getattr(env, "venv", None)
    return None


class SpeedCallback(BaseCallback):
    """Measures training speed (environment steps per wall-clock second, this session) and logs
    ``time/steps_per_s`` to TensorBoard at every rollout end."""

    def __init__(self):
        super().__init__()
        self.t0 = None
        self.steps0 = 0

    def _on_training_start(self):
        self.t0 = time.perf_counter()
        self.steps0 = int(self.model.num_timesteps)

    @property
    def wall_s(self):
        return 0.0 if self.t0 is None else time.perf_counter() - self.t0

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


class CheckpointCallback(BaseCallback):
    """Atomic checkpoint (model, VecNormalize statistics, replay buffer if asked, step count)
    every ``every`` environment steps, at the first rollout start after that many (see
    :func:`agents.persistence.save_checkpoint`)."""

    def __init__(self, run_dir, every, save_replay_buffer=False, keep=3):
        super().__init__()
        self.run_dir = run_dir
        self.every = max(1, int(every))
        self.save_replay_buffer = bool(save_replay_buffer)
        self.keep = keep
        self.last = None

    def _on_training_start(self):
        self.last = int(self.model.num_timesteps)

    def save(self):
        rec = save_checkpoint(
            self.run_dir, self.model, _vecnormalize_of(self.model), save_replay_buffer=self.save_replay_buffer, keep=self.keep
        )
        self.last = int(self.model.num_timesteps)
        return rec

    # checked at the start of a rollout, i.e. after the previous update, so that the checkpoint holds
    # the parameters that the step count claims (train.py saves once more after learn())
    def _on_rollout_start(self):
        if self.model.num_timesteps - self.last >= self.every:
            self.save()

    def _on_step(self):
        return True


class EvalCallback(BaseCallback):
    """Every ``every`` steps, evaluate the current policy with :func:`scole_gym.evaluation.evaluate`
    (``episodes`` fixed episodes from ``seed``, on ``config["env_kwargs"]``, through a
    :class:`~agents.persistence.LoadedAgent` that applies the current normalization statistics and
    the base controller); log ``eval/*`` to TensorBoard and append a row to ``csv_path``.

    ``at_start``: also evaluate before the first update (the untrained policy: for a residual
    agent, the base controller plus the initial policy's mean).  ``best_dir``: keep there the
    model with the highest evaluation return so far (``model.zip``, ``vecnormalize.pkl``,
    ``config.json``, ``best.json``; loadable with :func:`agents.load`)."""

    def __init__(self, config, every, episodes=3, seed=1000, csv_path=None, at_start=True, speed=None, verbose=0, best_dir=None):
        super().__init__(verbose)
        self.config = dict(config)
        self.every = max(1, int(every))
        self.episodes = int(episodes)
        self.seed = int(seed)
        self.csv_path = csv_path
        self.at_start = at_start
        self.speed = speed
        self.last = None
        self.history = []
        self._agent = None
        self.best_dir = best_dir
        self.best_return = -math.inf
        if best_dir is not None and os.path.exists(os.path.join(best_dir, "best.json")):
            import json

            try:
                with open(os.path.join(best_dir, "best.json")) as f:
                    self.best_return = float(json.load(f)["return"])
            except (OSError, ValueError, KeyError):
                pass

    def _on_training_start(self):
        self.last = int(self.model.num_timesteps)
        if self.at_start:
            self.evaluate_now()

    def agent(self):
        """A :class:`LoadedAgent` view of the model being trained (base built once)."""
        vn = _vecnormalize_of(self.model)  # the training env's own, live statistics
        if self._agent is None or self._agent.vecnormalize is not vn or self._agent.model is not self.model:
            base = self._agent._base if self._agent is not None else None
            self._agent = LoadedAgent(self.model, self.config, vn)
            self._agent._base = base
        return self._agent

    def evaluate_now(self):
        from scole_gym.evaluation import evaluate

        res = evaluate(
            self.agent(), self.config["env_id"], episodes=self.episodes, seed=self.seed,
            env_kwargs=self.config["env_kwargs"], progress=False,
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
        if self.csv_path:
            append_csv(self.csv_path, EVAL_FIELDS, row)
        if self.best_dir is not None and math.isfinite(row["return"]) and row["return"] > self.best_return:
            self.best_return = row["return"]
            save_best(self.best_dir, self.model, _vecnormalize_of(self.model), self.config, row)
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
    """Train only the critic of an on-policy actor-critic (PPO, A2C) for its first ``steps``
    environment steps: the actor's parameters are frozen (``requires_grad=False``) until then.

    A policy that starts good (cloned from a controller) is otherwise moved by advantages
    from a critic that starts cold; warming the critic on the start policy's own transitions
    first is the remedy.  The rollouts collected meanwhile still come from the (unchanging)
    actor.  The first update after ``steps`` steps trains both."""

    def __init__(self, steps):
        super().__init__()
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ValueError(f"steps={steps!r} is not allowed; allowed: an integer >= 0")
        self.steps = steps
        self.frozen = False

    def _actor_parameters(self):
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
