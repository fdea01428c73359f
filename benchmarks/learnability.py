"""The learnability study: what makes a pure learned controller settle ``roll20``.

Each row is a hyperparameter file, ``benchmarks/study/<row>_<algo>.yml`` (:data:`STUDY_DIR`,
written once by ``benchmarks/make_study_files.py`` from the rows' former shorthand; the files are
the study's source): its configuration (an :class:`agents.config.RunConfig`, loadable by
``train.py --hyperparams`` and validated by its rules) and a ``learnability:`` section of what the
study reads beside it (the row's ``what``, its learner, the study's evaluation's env options, the
bc rows' ``clone_env_kwargs`` for ``--study-trainers``, and ``missing``: what ``train_run`` does
not do of the row, empty for every row since its settings ``behaviour_cloning``,
``ars_zero_time_weights``, ``eval_env_kwargs`` and a budget of 0 steps).  Each row trains one
learner for a wall-time budget on the batched environment (:class:`agents.batched.BatchedVecEnv`),
then scores it with the shared evaluator on 20 randomized episodes (seeds 2000-2019) and appends
a line to ``--csv``::

    python benchmarks/learnability.py --list                       # the rows
    python benchmarks/learnability.py ars-linear --minutes 5 --seed 0
    python benchmarks/learnability.py ars-linear --minutes 5 --dynamics nonlinear   # evaluated there too

Every row is a pure policy on the bang-bang reference (no classical controller in the loop)
unless it says otherwise; the recorded table and its commands are in ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

ENV_ID = "scole_gym/OrbitSlew-v0"
#: the rows' files: one hyperparameter file per row (benchmarks/make_study_files.py wrote them once)
STUDY_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "study")
#: the files' section of the study's own keys (rl-zoo3 and train.py ignore it)
SECTION = "learnability"
#: the sections of a file that are not its env's
_NOT_ENV = ("train.py", SECTION)
#: the learners of the rows and the algorithm of each one's file ("none": ARS's zero policy, 0 steps)
LEARNER_ALGOS = {"none": "ars", "ars": "ars", "ppo": "ppo", "bc-ppo": "ppo", "sac": "sac"}
#: the keys of a file's ``learnability:`` section
SECTION_KEYS = ("row", "what", "learner", "eval_env_kwargs", "clone_env_kwargs", "missing")


class Row:
    """One row of the study, read from its file ``path`` (``<row>_<algo>.yml`` in :data:`STUDY_DIR`):
    ``name``, ``what``, ``learner``, ``algo`` (the file's algorithm; a row that trains nothing,
    ``learner: none``, is ARS's zero policy at ``n_timesteps`` 0), ``env_id`` (the file's env
    section), ``study`` (its ``learnability:`` section: the study's evaluation's env options, the
    bc rows' ``clone_env_kwargs`` for ``--study-trainers``, ``missing``: what ``train_run`` does
    not do of it) and ``doc`` (the parsed file); :meth:`config` is its :class:`agents.config.RunConfig`."""

    def __init__(self, path):
        import yaml

        from scole_gym.validation import check_choice

        self.path = path
        with open(path) as f:
            self.doc = yaml.safe_load(f)
        study = self.doc.get(SECTION) if isinstance(self.doc, dict) else None
        if not isinstance(study, dict):
            raise ValueError(f"{path}: no {SECTION!r} section (the study's row)")
        bad = sorted(set(study) - set(SECTION_KEYS))
        if bad:
            raise ValueError(f"{path}: unknown key(s) {bad} in the {SECTION!r} section; allowed: {list(SECTION_KEYS)}")
        self.study, self.name, self.what = study, study["row"], study["what"]
        self.learner = check_choice("learner", study["learner"], LEARNER_ALGOS, where=path)
        self.algo = LEARNER_ALGOS[self.learner]
        stem = os.path.splitext(os.path.basename(path))[0]
        if stem != f"{self.name}_{self.algo}":
            raise ValueError(f"{path}: the file of row {self.name!r} ({self.learner}) is named {self.name}_{self.algo}.yml")
        envs = [k for k in self.doc if k not in _NOT_ENV]
        if len(envs) != 1:
            raise ValueError(f"{path}: one env section expected, found {envs}")
        self.env_id = envs[0]

    def config(self):
        """The row's :class:`agents.config.RunConfig` (validated by ``train.py``'s rules)."""
        from agents.config import RunConfig

        config = RunConfig.from_document(self.doc, self.env_id, self.algo, source=self.path)
        if self.learner == "none" and config.n_timesteps != 0:
            raise ValueError(f"{self.path}: row {self.name!r} trains nothing (learner none) but its n_timesteps is {config.n_timesteps}")
        return config


def read_rows(directory=STUDY_DIR):
    """The rows of the files in ``directory``: ``{name: Row}``, by name."""
    rows = [Row(os.path.join(directory, f)) for f in sorted(os.listdir(directory)) if f.endswith(".yml")]
    return {r.name: r for r in sorted(rows, key=lambda r: r.name)}


#: name -> :class:`Row` (read from :data:`STUDY_DIR`)
ROWS = read_rows()

FIELDS = ["row", "what", "learner", "seed", "minutes", "steps", "wall_s", "eval_dynamics", "episodes",
          "settled_fraction", "settling_time_s", "settling_time_s_std", "final_pointing_error_deg",
          "final_pointing_error_deg_max", "return"]


class _Policy:
    """The trained policy as a controller of the single env: transform, policy, and the residual
    rule (:class:`agents.residual.ResidualPipeline`: the authority and the base, built for the
    evaluation env by ``for_env``)."""

    def __init__(self, predict, scale, transform, base=None):
        from agents.wrappers import transform_observation

        # (the transform of an env without target entries until ``for_env`` builds the env's)
        self._predict, self.scale, self.transform, self._t = predict, scale, transform, transform_observation(transform)
        self.base_name, self.pipeline = base, None

    def for_env(self, env):
        from agents.residual import ResidualPipeline, make_base
        from agents.wrappers import transform_observation, unscaled_entries

        self._t = transform_observation(self.transform, unscaled_entries(env))  # (5 trailing entries with observe_target)
        base = make_base(self.base_name, env) if self.base_name is not None else None
        self.pipeline = ResidualPipeline(base, self.scale, env.action_space.shape[0])
        return self

    @property
    def base(self):
        return None if self.pipeline is None else self.pipeline.base

    def reset(self):
        if self.pipeline is not None:
            self.pipeline.reset()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o = self._t(observation)
        a = np.asarray(self._predict(o), dtype=np.float32)
        if self.pipeline is None:  # (no env given: a pure policy of the action's actuators)
            from agents.residual import ResidualPipeline

            self.pipeline = ResidualPipeline(None, self.scale, a.shape[-1])
        return self.pipeline.apply(observation, a)[1], state


def row_config(name):
    """Row ``name``'s :class:`agents.config.RunConfig`, read from its file (:meth:`Row.config`;
    None for a row that trains nothing)."""
    return ROWS[name].config()


def _controller(predict, config):
    """A row's trained policy as a controller: the authority, observation transform and base of
    its configuration ``config`` (None, a row that trains nothing: a pure policy's on the env's
    own observation, :class:`agents.config.ResidualConfig`'s and :class:`agents.config.RunConfig`'s defaults)."""
    from agents.config import ResidualConfig
    from agents.wrappers import DEFAULT_OBSERVATION_TRANSFORM

    res = config.residual if config is not None else ResidualConfig()
    transform = config.observation_transform if config is not None else DEFAULT_OBSERVATION_TRANSFORM
    return _Policy(predict, res.scale, transform, res.base)


def _batched_env(env_id, config):
    """The training env of a row: the batched env of its configuration's copies, options,
    residual and observation transform."""
    from agents.batched import BatchedVecEnv

    return BatchedVecEnv(env_id, config.n_envs, config.env_kwargs, residual={"base": config.residual.base, "scale": config.residual.scale},
                         observation_transform=config.observation_transform)


def _train_ars(row, config, seed, minutes, progress, curve=None):
    import torch

    from agents.ars import BatchedARS

    venv = _batched_env(row.env_id, config)
    model = BatchedARS(config.agent["policy"], venv, seed=seed, device="cpu", **config.sb3_kwargs())
    if config.ars_common_random_numbers is False:
        model.common_random_numbers = False
    callback = _curriculum(config, model)
    t0, next_eval = time.time(), 0.0
    while time.time() - t0 < 60 * minutes:
        if curve is not None and time.time() - t0 >= next_eval:
            curve(lambda o: model.predict(o, deterministic=True)[0], model.num_timesteps, time.time() - t0)
            next_eval += 30.0
        model.learn(1, reset_num_timesteps=False, callback=callback)
        # the flown policy's weights on the two time entries zeroed, and so ARS's own: after load_from_vector
        # the policy's weight is a view of ARS's weights (the next iteration's candidates perturb them again)
        if config.ars_zero_time_weights:
            with torch.no_grad():
                model.policy.action_net[0].weight[:, -2:] = 0.0
        progress(model.num_timesteps, time.time() - t0)
    return (lambda o: model.predict(o, deterministic=True)[0]), model.num_timesteps, time.time() - t0


def _curriculum(config, model):
    """The row's ``curriculum`` setting driven from ``model``'s steps
    (:class:`agents.callbacks.CurriculumCallback`, primed), or None."""
    if not config.curriculum:
        return None
    from agents.callbacks import CurriculumCallback

    return CurriculumCallback(config.curriculum, model, randomize=config.env_kwargs.get("randomize"))


def _learn_for(model, minutes, progress, curve, config):
    """Train an SB3 model for ``minutes`` of wall time (its critic alone for the first
    ``config.critic_warmup`` steps, the band of ``config.curriculum`` where it has one), recording
    the curve every 30 s between rollouts; returns the deterministic policy, the steps and the wall time."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    from agents.callbacks import CriticWarmup

    t0, next_eval = time.time(), [0.0]
    predict = lambda o: model.predict(o, deterministic=True)[0]  # noqa: E731

    class Stop(BaseCallback):
        def _on_rollout_start(self):  # between updates
            if curve is not None and time.time() - t0 >= next_eval[0]:
                curve(predict, self.num_timesteps, time.time() - t0)
                next_eval[0] += 30.0

        def _on_step(self):
            progress(self.num_timesteps, time.time() - t0)
            return time.time() - t0 < 60 * minutes  # minutes 0: stops before the first update

    callbacks = [CriticWarmup(config.critic_warmup), Stop()]
    curriculum = _curriculum(config, model)
    model.learn(config.n_timesteps, callback=CallbackList(callbacks + ([curriculum] if curriculum else [])))
    return predict, model.num_timesteps, time.time() - t0


def _normalized_env(row, config, seed):
    """PPO's and SAC's training env: the batched env (seeded), the potential shaping where the
    row asks for it, the return normalization of the configuration."""
    from stable_baselines3.common.vec_env import VecNormalize

    venv = _batched_env(row.env_id, config)
    venv.seed(seed)
    gamma = config.agent["gamma"]
    if config.shaping:
        from agents.shaping import PotentialShaping

        venv = PotentialShaping(venv, gamma=gamma)
    return VecNormalize(venv, norm_obs=config.normalize["norm_obs"], norm_reward=config.normalize["norm_reward"], gamma=gamma)


def _train_ppo(row, config, seed, minutes, progress, clone_from=None, kw=None, curve=None):
    from stable_baselines3 import PPO

    from agents.factory import policy_class

    venv = _normalized_env(row, config, seed)
    model = PPO(policy_class("ppo", config.agent["policy"]), venv, seed=seed, device="cpu", **config.sb3_kwargs())
    if clone_from is not None:
        _behaviour_clone(model, clone_from, kw, config.observation_transform)
    return _learn_for(model, minutes, progress, curve, config)


def _train_sac(row, config, seed, minutes, progress, curve=None):
    from stable_baselines3 import SAC

    from agents.factory import policy_class

    venv = _normalized_env(row, config, seed)
    model = SAC(policy_class("sac", config.agent["policy"]), venv, seed=seed, device="cpu", **config.sb3_kwargs())
    return _learn_for(model, minutes, progress, curve, config)


def _behaviour_clone(model, teacher_name, kw, transform, epochs=300):
    """Fit the PPO actor's mean to a classical controller's actions on its own rollouts: the
    linear path of a :class:`agents.policies.LinearMlpPolicy` by least squares, an MLP by
    regression on the observation of the row's ``transform`` (applied once, by
    :func:`agents.policies.controller_rollouts`; :func:`agents.policies.behaviour_clone`, the
    ``behaviour_cloning`` setting of train_run)."""
    from agents.policies import LinearMlpPolicy, behaviour_clone, clone_controller

    pol = model.policy
    if isinstance(pol, LinearMlpPolicy):
        r2 = clone_controller(pol, teacher_name, ENV_ID, kw)
        print(f"cloned {teacher_name} into the linear path: R^2 per actuator {np.round(r2, 4).tolist()}")
        return
    behaviour_clone(pol, teacher_name, ENV_ID, kw, transform, epochs=epochs)


def _curve_writer(path, name, seed, row, config):
    """A learning-curve recorder (5 evaluation episodes, seeds 1000-1004) appending to ``path``."""
    if path is None:
        return None
    from scole_gym.evaluation import evaluate

    def record(predict, steps, wall):
        controller = _controller(predict, config)
        s = evaluate(controller, row.env_id, episodes=5, seed=1000, env_kwargs=row.study["eval_env_kwargs"],
                     progress=False).summary
        new = not os.path.exists(path)
        with open(path, "a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(["row", "seed", "steps", "wall_s", "settled_fraction", "settling_time_s", "final_pointing_error_deg", "return"])
            w.writerow([name, seed, steps, round(wall, 1), s["settled_fraction"], s["settling_time_s"],
                        s["final_pointing_error_deg"], s["return"]])

    return record


def run_row(name, seed, minutes, eval_dynamics, episodes=20, progress=True, curve_csv=None):
    """Train row ``name`` with the study's own trainers for ``minutes`` of wall time (the row's
    ``max_minutes`` where its file has one) and evaluate it on the file's ``eval_env_kwargs``
    (seeds 2000 on); returns one dict per evaluation dynamics."""
    from scole_gym.evaluation import evaluate

    row = ROWS[name]
    config = row.config()
    if config is not None and config.max_minutes is not None:
        minutes = config.max_minutes
    bar, curve = _bar(progress, minutes), _curve_writer(curve_csv, name, seed, row, config)
    if row.learner == "none":
        predict, steps, wall = (lambda o: np.zeros(o.shape[:-1] + (5,), np.float32)), 0, 0.0
    elif row.learner == "ars":
        predict, steps, wall = _train_ars(row, config, seed, minutes, bar, curve=curve)
    elif row.learner == "sac":
        predict, steps, wall = _train_sac(row, config, seed, minutes, bar, curve=curve)
    elif row.learner == "ppo":
        predict, steps, wall = _train_ppo(row, config, seed, minutes, bar, curve=curve)
    else:  # bc-ppo: cloned on the row's own env options (the file's clone_env_kwargs)
        teacher = config.clone or config.behaviour_cloning["teacher"]
        predict, steps, wall = _train_ppo(row, config, seed, minutes, bar, clone_from=teacher,
                                          kw=row.study["clone_env_kwargs"], curve=curve)
    controller = _controller(predict, config)
    rows = []
    for dyn in eval_dynamics:
        res = evaluate(controller, row.env_id, episodes=episodes, seed=2000, env_kwargs={**row.study["eval_env_kwargs"], "dynamics": dyn},
                       progress=False)
        eps = res.episodes
        settle = np.array([e["settling_time_s"] for e in eps], dtype=float)
        fin = np.array([e["final_pointing_error_deg"] for e in eps], dtype=float)
        rows.append({"row": name, "what": row.what, "learner": row.learner, "seed": seed, "minutes": minutes, "steps": steps,
                     "wall_s": round(wall, 1), "eval_dynamics": dyn, "episodes": episodes, **_summary(settle, fin),
                     "return": float(res.summary["return"])})
    return rows


def _summary(settle, fin):
    """The table's columns of the episodes' settling times ``settle`` and final errors ``fin``."""
    ok = np.isfinite(settle)
    return {"settled_fraction": float(ok.mean()),
            "settling_time_s": float(settle[ok].mean()) if ok.any() else math.inf,
            "settling_time_s_std": float(settle[ok].std(ddof=1)) if ok.sum() > 1 else math.nan,
            "final_pointing_error_deg": float(fin.mean()), "final_pointing_error_deg_max": float(fin.max())}


def _bar(progress, minutes):
    if not progress:
        return lambda steps, wall: None
    from tqdm import tqdm

    bar = tqdm(total=int(60 * minutes), unit="s", desc="training (wall s)")

    def update(steps, wall):
        bar.n = min(int(wall), bar.total)
        bar.set_postfix(steps=f"{steps:,}", refresh=False)
        bar.refresh()

    return update


# ---------------------------------------------------------------------------------------------
# a row through train_run: its file, the wall-clock stop, a run directory
# ---------------------------------------------------------------------------------------------
#: the file a study run adds to its run directory: the row, its file, the seed and the final episodes
ROW_FILE = "learnability.json"


def train_config(name, minutes, curve_every=None):
    """Row ``name``'s configuration as the study trains it through ``train_run``: its file's, with
    ``max_minutes`` = ``minutes`` where the file has none and the row trains (the study's budget
    is a wall time; ``nothing``, 0 steps, has none), and
    with ``curve_every`` a periodic evaluation every so many steps (the learning curve; the
    checkpoints stay as the file has them: a SAC checkpoint pickles its whole replay buffer)."""
    row = ROWS[name]
    config = row.config()
    if config.max_minutes is None and config.n_timesteps > 0:  # (a row that trains nothing has no budget to give)
        config = config.with_overrides(max_minutes=minutes, source=row.path)
    if curve_every is not None:
        config = config.with_overrides(eval_every=int(curve_every), checkpoints_follow=False, source=row.path)
    return config


def run_directory(runs, name, seed):
    """The run directory of row ``name`` and ``seed`` under ``runs``: ``<runs>/<row>_s<seed>``."""
    return os.path.join(runs, f"{name}_s{seed}")


def run_row_train_run(name, seed, minutes, runs, eval_dynamics=("perturbation", "nonlinear"), episodes=20, progress=True,
                      overwrite=False, curve_every=None):
    """Train row ``name`` with :func:`agents.training.train_run` from its file (the wall-clock stop
    ``max_minutes``, :func:`train_config`) into :func:`run_directory`, whose final table scores the
    agent alone on ``episodes`` held-out episodes (seeds 5000 on) of each of ``eval_dynamics``, on
    its training options; returns the table's rows read back from the run directory
    (:func:`run_directory_rows`).  ``curve_every``: a periodic evaluation every so many steps
    (``eval_log.csv``, the learning curve; default none).  A row whose file states what
    ``train_run`` does not do of it (``missing``; none does now) is a ``ValueError`` naming it and
    what is missing, before anything is trained."""
    from agents.training import TrainOptions, train_run

    row = ROWS[name]
    if row.study["missing"]:
        raise ValueError(f"row {name!r}: train_run does not do {row.study['missing']}; run it with --study-trainers")
    config = train_config(name, minutes, curve_every)
    out = run_directory(runs, name, seed)
    opts = TrainOptions(algo=row.algo, env=row.env_id, hyperparams=config, seed=int(seed), out=out, overwrite=overwrite,
                        final_episodes=int(episodes), final_dynamics=tuple(eval_dynamics), baselines=False, plots=False,
                        progress=progress, verbose=1 if progress else 0)
    train_run(opts)
    with open(os.path.join(out, ROW_FILE), "w") as f:
        json.dump({"row": name, "file": os.path.relpath(row.path, os.path.dirname(STUDY_DIR)), "seed": int(seed),
                   "episodes": int(episodes)}, f, indent=1)
    return run_directory_rows(out)


#: the columns of a row of the run directories' table (:func:`run_directory_rows`)
RUN_FIELDS = ["row", "what", "learner", "seed", "max_minutes", "steps", "wall_s", "eval_dynamics", "episodes", "settled_fraction",
              "settling_time_s", "settling_time_s_median", "final_pointing_error_deg", "return"]


def run_directory_rows(path):
    """The study's rows of the run directory ``path``, read from its files: the row and seed
    (``learnability.json``), the wall-clock budget (``config.json``'s ``max_minutes``), the
    steps and wall time trained (``train_log.csv``: the last session's end, the sessions' wall
    time; none, 0 and 0, where nothing was trained) and, for each dynamics of the final table (``evaluation.csv``), the agent's row (the
    first of its dynamics): settled fraction, mean and median settling time (the mean infinite
    where an episode did not settle), mean final error and return."""
    with open(os.path.join(path, ROW_FILE)) as f:
        meta = json.load(f)
    with open(os.path.join(path, "config.json")) as f:
        cfg = json.load(f)
    log = os.path.join(path, "train_log.csv")  # (none where nothing was trained: n_timesteps 0)
    sessions = []
    if os.path.exists(log):
        with open(log, newline="") as f:
            sessions = list(csv.DictReader(f))
    with open(os.path.join(path, "evaluation.csv"), newline="") as f:
        final = list(csv.DictReader(f))
    row = ROWS.get(meta["row"])
    # the final table flies the training's options (with the run's eval_env_kwargs over them): its
    # return is under the training's reward weights, which for some rows are not the study's
    # evaluation's (the settling columns are not affected)
    weights = {**cfg.get("env_kwargs", {}), **(cfg.get("eval_env_kwargs") or {})}.get("reward_weights")
    own_weights = row is not None and weights != row.study["eval_env_kwargs"].get("reward_weights")
    steps = int(sessions[-1]["end_timesteps"]) if sessions else 0
    wall = sum(float(s["wall_s"]) for s in sessions)
    out, seen = [], set()
    for r in final:
        if r["dynamics"] in seen:  # (best/ after the agent, where it differs)
            continue
        seen.add(r["dynamics"])
        out.append({"row": meta["row"], "what": row.what if row else "", "learner": row.learner if row else cfg["algo"], "seed": meta["seed"],
                    "max_minutes": cfg.get("max_minutes"), "steps": steps, "wall_s": round(wall, 1), "eval_dynamics": r["dynamics"],
                    "episodes": meta["episodes"], **{k: float(r[k]) for k in RUN_FIELDS[9:]},
                    "return_reward_weights": weights if own_weights else None})
    return out


def run_directories_table(runs):
    """The Markdown table of every study run directory under ``runs`` (those with a
    ``learnability.json``), by row and seed, read from their files (:func:`run_directory_rows`)."""
    from scole_gym.reporting import format_number as fmt

    lines = ["| row | what changed | seed | steps | wall time (s) | dynamics | settled | settling time (s), mean / median | "
             "final error (deg), mean | return |", "|---|---|---:|---:|---:|---|---:|---:|---:|---:|"]
    dirs = sorted(d for d in os.listdir(runs) if os.path.isfile(os.path.join(runs, d, ROW_FILE)))
    marked = False
    for d in dirs:
        for r in run_directory_rows(os.path.join(runs, d)):
            mark = " (a)" if r["return_reward_weights"] is not None else ""
            marked = marked or bool(mark)
            lines.append(f"| {r['row']} | {r['what']} | {r['seed']} | {r['steps']:,} | {r['wall_s']:.0f} | {r['eval_dynamics']} | "
                         f"{r['settled_fraction'] * r['episodes']:.0f}/{r['episodes']} | {fmt(r['settling_time_s'])} / "
                         f"{fmt(r['settling_time_s_median'])} | {fmt(r['final_pointing_error_deg'])} | {r['return']:.2f}{mark} |")
    if marked:
        lines += ["", "(a) the return under the row's training reward weights (the final table flies the training's "
                      "options), not the study evaluation's: not comparable with the other rows' returns."]
    return "\n".join(lines)


def markdown_table(path):
    """The rows of a study CSV (``--study-trainers``' ``--csv``) as the Markdown ablation table of docs/results.md."""
    from scole_gym.reporting import format_number as fmt

    lines = ["| row | what changed | seed | steps | wall time (s) | dynamics | settled | mean settling time (s) +- std | "
             "final error (deg), mean / max | return |", "|---|---|---:|---:|---:|---|---:|---:|---:|---:|"]
    with open(path) as f:
        for r in csv.DictReader(f):
            t, sd = float(r["settling_time_s"]), float(r["settling_time_s_std"])
            settle = "inf" if not math.isfinite(t) else (f"{t:.2f}" + (f" +- {sd:.2f}" if math.isfinite(sd) else ""))
            lines.append(
                f"| {r['row']} | {r['what']} | {r['seed']} | {int(float(r['steps'])):,} | {float(r['wall_s']):.0f} | "
                f"{r['eval_dynamics']} | {float(r['settled_fraction']) * int(r['episodes']):.0f}/{r['episodes']} | {settle} | "
                f"{fmt(float(r['final_pointing_error_deg']))} / {fmt(float(r['final_pointing_error_deg_max']))} | {float(r['return']):.2f} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python benchmarks/learnability.py", description=__doc__.splitlines()[0])
    ap.add_argument("rows", nargs="*", help="row names (see --list)")
    ap.add_argument("--list", action="store_true", help="list the rows and exit (* : train_run does not do all of the row)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--minutes", type=float, default=5.0, help="training wall time per row (the file's max_minutes where it has one)")
    ap.add_argument("--dynamics", default="perturbation,nonlinear", help="evaluation dynamics, comma-separated")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--runs", default="runs/learnability", help="the run directories (<runs>/<row>_s<seed>), through train_run")
    ap.add_argument("--overwrite", action="store_true", help="start over in a run directory that holds a run")
    ap.add_argument("--curve-every", type=int, default=None, metavar="STEPS",
                    help="a periodic evaluation every STEPS steps (the run directory's eval_log.csv: a learning curve)")
    ap.add_argument("--study-trainers", action="store_true",
                    help="train with the study's own trainers (no run directory; the rows' CSV --csv): the table "
                         "recorded in docs/results.md was made so")
    ap.add_argument("--csv", default="runs/learnability.csv", help="--study-trainers: the rows' CSV")
    ap.add_argument("--curve-csv", default=None, help="--study-trainers: a learning curve (every 30 s of training) appended here")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--table", metavar="PATH", help="print the Markdown table of a directory of run directories, or of a study CSV, "
                                                    "and exit")
    args = ap.parse_args(argv)
    if args.table:
        print(run_directories_table(args.table) if os.path.isdir(args.table) else markdown_table(args.table))
        return 0
    if args.list or not args.rows:
        for k, row in ROWS.items():
            print(f"{k:28s}{'*' if row.study['missing'] else ' '} {row.what}")
        return 0
    bad = [r for r in args.rows if r not in ROWS]
    if bad:
        ap.error(f"unknown row(s) {bad}; allowed: {list(ROWS)}")
    cannot = {r: ROWS[r].study["missing"] for r in args.rows if ROWS[r].study["missing"]}
    if cannot and not args.study_trainers:
        ap.error(f"train_run does not do all of row(s) {cannot}; pass --study-trainers")
    dyn = [d for d in args.dynamics.split(",") if d]
    import torch

    torch.set_num_threads(1)
    if not args.study_trainers:
        for name in args.rows:
            for r in run_row_train_run(name, args.seed, args.minutes, args.runs, dyn, args.episodes, progress=not args.no_progress,
                                       overwrite=args.overwrite, curve_every=args.curve_every):
                print(json.dumps(r))
        return 0
    os.makedirs(os.path.dirname(os.path.abspath(args.csv)), exist_ok=True)
    for name in args.rows:
        for r in run_row(name, args.seed, args.minutes, dyn, args.episodes, progress=not args.no_progress, curve_csv=args.curve_csv):
            new = not os.path.exists(args.csv)
            with open(args.csv, "a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=FIELDS)
                if new:
                    w.writeheader()
                w.writerow(r)
            print(json.dumps(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
