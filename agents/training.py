"""Training as a library: one training run, from the options to the final table, as
``python train.py`` does it and a sweep trial calls it.

    from agents.training import TrainOptions, train_run
    res = train_run(TrainOptions(algo="ppo", timesteps=100_000, seed=1))

:func:`train_run` is :func:`build` (a new run) or :func:`resume` (``resume=True``), then
:func:`train` and :func:`report`; the run directory's files are :class:`agents.rundir.RunDirectory`'s.
A mistake in the options or their files raises :class:`UserError` before the run directory is
touched (``train.py`` reports it as ``parser.error`` does).  The final table (``evaluation.md``)
scores the agent on the distribution it trained for -- the training env's options (randomization,
...) but the training-only ones (a curriculum) -- on each of :data:`FINAL_DYNAMICS` (the
perturbation model and the nonlinear plant, the training one first; ``final_dynamics`` restricts
it), on ``final_episodes`` held-out episodes (default :data:`FINAL_EPISODES`, from seed
:data:`FINAL_SEED`), with its residual base beside it on the same episodes and, per dynamics, the
paired difference of settling time and a verdict; each dynamics' block is what the ``python
evaluate.py`` command stated above it gives.  The files, the budget and resuming:
``docs/training.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time

from scole_gym.validation import UserError

from .hyperparams import ALGOS
from .residual import BASES
from .rundir import RunDirectory

__all__ = [
    "ALGOS", "CONTROLLER_OPTIONS", "DEFAULT_ALGO", "DEFAULT_ENV", "FINAL_DYNAMICS", "FINAL_EPISODES", "FINAL_SEED", "RESIDUAL_CHOICES",
    "TrainOptions", "TrainingRun", "UserError", "build", "default_algo", "default_out", "final_dynamics", "final_evaluation_plan",
    "paired_lines", "parse_final_dynamics", "report", "resume", "rollout_steps", "steps_to_train", "train", "train_run",
]

#: the algorithm of ``python train.py`` with no arguments: the best learned controller of the
#: study in docs/results.md (a linear residual over TimeOptimal, agents/hyperparams/OrbitSlew-v0_ars.yml)
DEFAULT_ALGO = "ars"
DEFAULT_ENV = "scole_gym/OrbitSlew-v0"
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
#: the columns of ``train_log.csv`` (one row per training session)
TRAIN_FIELDS = ("start_timesteps", "end_timesteps", "wall_s", "steps_per_s", "cpu_s", "steps_per_cpu_s", "interrupted",
                "finished_at")


def _fail(msg):
    raise UserError(msg)


@dataclasses.dataclass
class TrainOptions:
    """The options of one training run: ``python train.py``'s (``docs/training.md``), by name.

    ``hyperparams``: a YAML file (default ``agents/hyperparams/<EnvName>_<algo>.yml``) or a
    hyperparameter set (a dict, as :func:`agents.hyperparams.validate_hyperparams` takes it);
    ``env_kwargs`` are merged over its ``env_kwargs``; ``residual`` is a base name or ``"none"``
    (a pure policy); ``final_dynamics`` the dynamics of the final table (``--final-dynamics``:
    names of :data:`FINAL_DYNAMICS`, a tuple or comma-separated; None: both).  None leaves the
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
    residual: str | None = None
    residual_scale: float | None = None
    hyperparams: str | dict | None = None
    progress: bool = True
    plots: bool = True
    baselines: bool = True
    verbose: int = 1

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
            _fail(str(exc))
        return self


class TrainingRun:
    """What the steps of :func:`train_run` share: the run directory (``run``, a
    :class:`RunDirectory`, and its path ``out``), the algorithm, env, seed, hyperparameters and
    config, the training env and model, and the options."""

    def __init__(self, out, algo, env_id, seed, hp, cfg, venv=None, model=None, resumed=False, options=None):
        self.run = out if isinstance(out, RunDirectory) else RunDirectory(out)
        self.out = self.run.path
        self.algo, self.env_id, self.seed = algo, env_id, seed
        self.hp, self.cfg, self.venv, self.model, self.resumed = hp, cfg, venv, model, resumed
        self.options = options or TrainOptions()
        self.paired = []
        self.final = []


def parse_final_dynamics(value):
    """``--final-dynamics``: a tuple of distinct names of :data:`FINAL_DYNAMICS`, from a tuple or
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
    """The dynamics of the final table, in its order: of ``chosen`` (default :data:`FINAL_DYNAMICS`),
    ``training_dynamics`` first, then the others in :data:`FINAL_DYNAMICS`' order."""
    chosen = FINAL_DYNAMICS if chosen is None else parse_final_dynamics(chosen)
    return tuple(sorted(chosen, key=lambda d: (d != training_dynamics, FINAL_DYNAMICS.index(d))))


def default_algo(hyperparams):
    """The algorithm when none is given: :data:`DEFAULT_ALGO` for the shipped files; for a
    hyperparameter file, the ``_<algo>`` of its name (``OrbitSlew-v0_sac.yml``), else PPO."""
    if hyperparams is None:
        return DEFAULT_ALGO
    if isinstance(hyperparams, dict):
        return "ppo"
    stem = os.path.splitext(os.path.basename(hyperparams))[0]
    suffix = stem.rsplit("_", 1)[-1] if "_" in stem else None
    return suffix if suffix in ALGOS else "ppo"


def default_out(env_id, algo, seed):
    """The default run directory: ``runs/<EnvName>_<algo>_<seed>``."""
    from .hyperparams import env_name

    return os.path.join("runs", f"{env_name(env_id or DEFAULT_ENV)}_{algo or DEFAULT_ALGO}_{seed}")


def rollout_steps(algo, hp):
    """The environment steps of one collection between updates (all envs together): ``learn``
    trains whole ones, so a budget is rounded up to a multiple of this.  None for ARS, whose
    iteration (``2 n_delta x n_eval_episodes`` episodes) has no length known in advance."""
    if algo == "ars":
        return None
    n_envs = int(hp["n_envs"])
    if algo == "ppo":
        return n_envs * int(float(hp.get("n_steps", 2048)))
    freq = hp.get("train_freq", 1)
    if isinstance(freq, (list, tuple)):
        freq = int(freq[0]) if len(freq) == 2 and str(freq[1]) == "step" else 1  # episodes: no fixed length
    return n_envs * int(freq)


def steps_to_train(algo, hp, num_timesteps):
    """The steps this session trains: what the budget ``hp["n_timesteps"]`` leaves after
    ``num_timesteps``, rounded up to whole rollouts (:func:`rollout_steps`); 0 when met.  For
    ARS the steps left themselves: it trains until ``num_timesteps`` reaches the budget and
    ends with the iteration that passes it."""
    remaining = int(hp["n_timesteps"]) - int(num_timesteps)
    if remaining <= 0:
        return 0
    per = rollout_steps(algo, hp)
    if per is None:
        return remaining
    return -(-remaining // per) * per


# ---------------------------------------------------------------------------------------------
# step 1: build or resume
# ---------------------------------------------------------------------------------------------
def _override_residual(hp, opts, resumed):
    from .residual import base_name

    if opts.residual is not None:
        base = base_name(opts.residual)
        if resumed and base != hp["residual"]["base"]:
            _fail(f"--residual cannot change on --resume (the run's base is {hp['residual']['base']})")
        if base != hp["residual"]["base"]:
            hp["residual"] = {"base": base, "scale": hp["residual"]["scale"] if base else 1.0, "base_kwargs": {}}
    if opts.residual_scale is not None:
        if resumed and opts.residual_scale != hp["residual"]["scale"]:
            _fail("--residual-scale cannot change on --resume")
        hp["residual"]["scale"] = float(opts.residual_scale)


def _apply_overrides(hp, opts, algo, resumed):
    """The options' overrides of a hyperparameter set (in place); returns it validated."""
    from .hyperparams import set_eval, validate_hyperparams

    if opts.env_kwargs is not None:
        merged = {**hp["env_kwargs"], **opts.env_kwargs}
        if resumed and merged != hp["env_kwargs"]:
            _fail(f"--env-kwargs cannot change on --resume (the run was trained on {hp['env_kwargs']})")
        hp["env_kwargs"] = merged
    _override_residual(hp, opts, resumed)
    if opts.timesteps is not None:
        hp["n_timesteps"] = int(opts.timesteps)
    if opts.n_envs is not None:
        hp["n_envs"] = int(opts.n_envs)
    set_eval(hp, every=opts.eval_every, episodes=opts.eval_episodes, checkpoint_every=opts.checkpoint_every,
             checkpoints_follow=not resumed)
    try:
        return validate_hyperparams(hp, algo)
    except ValueError as exc:
        _fail(str(exc))


def _load_hyperparams(env_id, algo, hyperparams):
    import copy

    from .hyperparams import load_hyperparams, validate_hyperparams

    try:
        if isinstance(hyperparams, dict):
            return validate_hyperparams(copy.deepcopy(hyperparams), algo)
        return load_hyperparams(env_id, algo, hyperparams)
    except (OSError, ValueError) as exc:
        _fail(f"--hyperparams: {exc}")


def _build_venv(env_id, hp, seed, normalize=True):
    """The training env; invalid env options or an impossible residual base are user errors."""
    from .factory import make_vec_env

    try:
        return make_vec_env(env_id, hp, seed=seed, normalize=normalize)
    except (ValueError, TypeError) as exc:
        _fail(f"the env options {json.dumps(hp['env_kwargs'], sort_keys=True)} (with residual base {hp['residual']['base']!r}) "
              f"are not valid for {env_id}: {exc}")


def _make_model(algo, venv, hp, seed, run, env_id, verbose):
    from .factory import make_agent

    try:
        model = make_agent(algo, venv, hp, seed=seed, tensorboard_log=run.tensorboard_dir, verbose=1 if verbose >= 2 else 0)
    except (ValueError, TypeError, ImportError) as exc:
        venv.close()
        _fail(f"the hyperparameters are not valid for {algo.upper()}: {exc}")
    if hp.get("clone"):
        from .policies import clone_controller

        r2 = clone_controller(model.policy, hp["clone"], env_id, hp["env_kwargs"], seed=10_000 + int(seed))
        if verbose:
            print(f"the policy's linear path starts as {hp['clone']} (least squares on its own rollouts, "
                  f"R^2 per actuator {', '.join(f'{v:.4f}' for v in r2)})")
    return model


def build(opts):
    """Step 1, a new run: load and check the hyperparameters, build the training env and the
    model (every user error is raised before the run directory is touched), then clean the run
    directory and write the run's files.  Returns a :class:`TrainingRun`."""
    algo = opts.algo or default_algo(opts.hyperparams)
    env_id = opts.env or DEFAULT_ENV
    run = RunDirectory(opts.out or default_out(env_id, algo, opts.seed))
    if run.has_run() and not opts.overwrite:
        _fail(f"{run.path} already holds a run; pass --resume to continue it, --overwrite to start over, or another --out")
    hp = _apply_overrides(_load_hyperparams(env_id, algo, opts.hyperparams), opts, algo, resumed=False)
    venv = _build_venv(env_id, hp, opts.seed)
    model = _make_model(algo, venv, hp, opts.seed, run, env_id, opts.verbose)
    run.clean()
    cfg = run.write_run_files(algo, env_id, opts.seed, hp)
    return TrainingRun(run, algo, env_id, opts.seed, hp, cfg, venv, model, resumed=False, options=opts)


def resume(opts):
    """Step 1, ``resume``: the run's config and hyperparameters (with the overrides that may
    change), its latest checkpoint and normalization statistics.  Returns a :class:`TrainingRun`."""
    run = RunDirectory(opts.out or default_out(opts.env, opts.algo, opts.seed))
    cfg = run.read_config()
    if opts.algo is not None and opts.algo != cfg["algo"]:
        _fail(f"--algo {opts.algo} but the run in {run.path} is {cfg['algo']}")
    if opts.env is not None and opts.env != cfg["env_id"]:
        _fail(f"--env {opts.env} but the run in {run.path} is on {cfg['env_id']}")
    algo, env_id, seed = cfg["algo"], cfg["env_id"], int(cfg.get("seed", opts.seed))
    hp = _apply_overrides(run.read_hyperparams(env_id, algo), opts, algo, resumed=True)
    ck = run.latest_checkpoint()  # clear error if missing / corrupt index
    steps = ck["num_timesteps"]
    if hp["normalize"] and ck["vecnormalize"] is None:
        _fail(f"the checkpoint {ck['model']} has no normalization statistics but the run normalizes")
    venv = _build_venv(env_id, hp, seed + steps, normalize=False)
    model, venv = run.load_checkpoint(algo, venv, normalize=bool(hp["normalize"]))
    model.tensorboard_log = run.tensorboard_dir
    model.set_random_seed(seed + steps)
    curriculum = hp["env_kwargs"].get("curriculum")
    if curriculum:  # the fresh envs count from 0: give them the steps each copy has taken
        venv.env_method("set_curriculum_progress", min(1.0, model.num_timesteps / hp["n_envs"] / curriculum["steps"]))
    cfg = run.write_run_files(algo, env_id, seed, hp)
    if opts.verbose:
        print(f"resuming {run.path} from {ck['model']} at {model.num_timesteps} steps")
    return TrainingRun(run, algo, env_id, seed, hp, cfg, venv, model, resumed=True, options=opts)


# ---------------------------------------------------------------------------------------------
# step 2: train
# ---------------------------------------------------------------------------------------------
def _start_message(r, n_train):
    hp, total = r.hp, int(r.hp["n_timesteps"])
    base = hp["residual"]["base"]
    kind = f"residual over {base} (scale {hp['residual']['scale']})" if base else "pure (no base controller)"
    left = max(total - int(r.model.num_timesteps), 0)
    if r.algo == "ars":
        rounded = (f"; whole iterations of {2 * hp['n_delta']} candidates x {hp['n_eval_episodes']} episode(s) "
                   f"until the model has seen {total}")
    else:
        rounded = f", rounded up to {n_train} (whole rollouts of {rollout_steps(r.algo, hp)} steps)" if n_train != left else ""
    return (f"{r.algo.upper()} on {r.env_id} {hp['env_kwargs']}, {kind}; {hp['n_envs']} env(s), "
            f"budget {total} steps ({left} to go{rounded}); run dir {r.out}")


def _callbacks(r, n_train):
    """``(speed, checkpoints, evaluations, [all of them in order])`` of a training session."""
    from .callbacks import CheckpointCallback, CriticWarmup, EvalCallback, SpeedCallback, TimestepsProgressBar

    hp, opts = r.hp, r.options
    speed = SpeedCallback()
    ckpt = CheckpointCallback(r.run, hp["checkpoint_every"], save_replay_buffer=hp["save_replay_buffer"] and r.algo == "sac")
    ev = hp["eval"]
    evalcb = EvalCallback(r.cfg, ev["every"], ev["episodes"], ev["seed"], run_dir=r.run, speed=speed, verbose=1 if opts.verbose else 0)
    cbs = [speed, ckpt, evalcb]
    if hp.get("critic_warmup"):
        cbs.insert(0, CriticWarmup(hp["critic_warmup"]))
    if r.algo == "ars" and opts.progress:  # SB3's bar would count every copy at every batched step
        cbs.append(TimestepsProgressBar(n_train, desc=f"ARS steps (until {int(hp['n_timesteps'])})"))
    return speed, ckpt, evalcb, cbs


def _session_row(speed, model, interrupted):
    sps, spc = speed.steps_per_s, speed.steps_per_cpu_s
    return {
        "start_timesteps": speed.steps0, "end_timesteps": int(model.num_timesteps), "wall_s": round(speed.wall_s, 3),
        "steps_per_s": round(sps, 2) if math.isfinite(sps) else "", "cpu_s": round(speed.cpu_s, 3),
        "steps_per_cpu_s": round(spc, 2) if math.isfinite(spc) else "", "interrupted": interrupted,
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }


def _learn(r, n_train, cbs, ckpt, speed):
    """``model.learn`` of the session; an interrupt (Ctrl-C, SIGTERM) saves a checkpoint and
    ``model.zip`` first, then re-raises."""
    from stable_baselines3.common.callbacks import CallbackList

    from .callbacks import vecnormalize_of

    model = r.model
    try:
        model.learn(total_timesteps=n_train, callback=CallbackList(cbs), tb_log_name=r.algo.upper(),
                    reset_num_timesteps=not r.resumed, progress_bar=r.options.progress and r.algo != "ars")
    except KeyboardInterrupt:
        rec = ckpt.save()
        r.run.save_model(model, vecnormalize_of(model))
        r.run.append_train_log(TRAIN_FIELDS, _session_row(speed, model, True))
        print(f"\ninterrupted at {rec['num_timesteps']} steps: checkpoint saved in {r.run.checkpoint_dir} "
              f"({speed.steps_per_s:.0f} steps/s); continue with: python train.py --resume --out {r.out}", file=sys.stderr)
        raise


def train(r, callbacks=None):
    """Step 2: train the budget's remaining steps (whole rollouts) with the periodic evaluation
    and checkpoints, then save ``model.zip``.  Ctrl-C / SIGTERM saves a checkpoint and re-raises.
    Returns ``(steps_per_s, eval_history)``."""
    from .callbacks import vecnormalize_of

    model, verbose = r.model, r.options.verbose
    n_train = steps_to_train(r.algo, r.hp, model.num_timesteps)
    speed, ckpt, evalcb, cbs = _callbacks(r, n_train)
    if verbose:
        print(_start_message(r, n_train))
    if n_train > 0:
        _learn(r, n_train, cbs + list(callbacks or []), ckpt, speed)
        row = _session_row(speed, model, False)  # (the learning's time: before the last checkpoint and evaluation)
        if ckpt.last != int(model.num_timesteps):
            ckpt.save()
        if evalcb.last != int(model.num_timesteps):
            evalcb.evaluate_now()
        r.run.append_train_log(TRAIN_FIELDS, row)
        if verbose:
            print(f"trained {row['end_timesteps'] - row['start_timesteps']} steps in {row['wall_s']:.1f} s: "
                  f"{row['steps_per_s'] or 'nan'} steps/s, {row['steps_per_cpu_s'] or 'nan'} per CPU second "
                  f"(model at {model.num_timesteps} steps)")
    elif verbose:
        print(f"nothing to train: the model has {model.num_timesteps} steps >= the budget {int(r.hp['n_timesteps'])}")
    r.run.save_model(model, vecnormalize_of(model))
    return speed.steps_per_s, evalcb.history


# ---------------------------------------------------------------------------------------------
# step 3: the final evaluation
# ---------------------------------------------------------------------------------------------
def _final_controllers(r, label):
    """``([(label, agent)], [path])``: the saved agent, and the best-evaluated one when it differs."""
    from .inference import load

    agent = load(r.out)
    controllers, paths = [(label, agent)], [r.out]
    if r.run.best.has_model():
        best = load(r.run.best.path)
        if best.num_timesteps != agent.num_timesteps:
            controllers.append((f"{label} (best evaluation, {best.num_timesteps} steps)", best))
            paths.append(r.run.best.path)
    return controllers, paths


def final_evaluation_plan(r, with_baselines=True, episodes=None, dynamics=None):
    """The final evaluation, as ``python evaluate.py`` runs it on the run directory: a dict with
    the ``controllers`` (``[(label, agent)]``: the saved agent, and the best-evaluated one when it
    differs), the ``baselines`` (the agent's residual base first, beside it), its ``base`` (None
    for a pure agent or without baselines), the common ``env_kwargs`` -- the training env's
    options, so its conditions (randomization, dynamics, ...), less the training-only ones
    (:data:`scole_gym.controller_options.TRAINING_ONLY_OPTIONS`, a curriculum) and the
    :data:`CONTROLLER_OPTIONS` that every controller sets for itself -- the ``dropped`` options,
    ``episodes`` (``episodes``, else :data:`FINAL_EPISODES` or the YAML's ``eval.episodes`` if
    larger), ``seed`` (:data:`FINAL_SEED`, held out), the ``training_dynamics`` and the ``blocks``,
    one per dynamics scored (``dynamics``, default :data:`FINAL_DYNAMICS`; the training one
    first, :func:`final_dynamics`): each a dict of its ``dynamics``, ``trained`` (whether it is
    the training one), its ``env_kwargs`` (the common ones with that ``dynamics``) and the
    equivalent ``command``."""
    import shlex

    from scole_gym.controller_options import split_training_only

    from .report import BASELINE_NAMES

    hp = r.hp
    base = hp["residual"]["base"]
    controllers, paths = _final_controllers(r, r.algo + (f" + {base}" if base else ""))
    baselines = ()
    if with_baselines:
        baselines = tuple(([base] if base else []) + [b for b in BASELINE_NAMES if b != base])
    kept, dropped = split_training_only(hp["env_kwargs"])
    # (every evaluation records to the time limit: terminate_on_settle is its own)
    common = {k: v for k, v in kept.items() if k not in CONTROLLER_OPTIONS and k != "terminate_on_settle"}
    episodes = int(max(FINAL_EPISODES, int(hp["eval"]["episodes"])) if episodes is None else episodes)
    trained_on = common.get("dynamics", FINAL_DYNAMICS[0])
    blocks = []
    for dyn in final_dynamics(trained_on, dynamics):
        kwargs = {**common, "dynamics": dyn}
        cmd = ["python", "evaluate.py", "--env", r.env_id, "--controllers", ",".join(list(baselines) + paths),
               "--episodes", str(episodes), "--seed", str(FINAL_SEED), "--env-kwargs", json.dumps(kwargs, sort_keys=True)]
        blocks.append({"dynamics": dyn, "trained": dyn == trained_on, "env_kwargs": kwargs, "command": shlex.join(cmd)})
    return {"controllers": controllers, "baselines": baselines, "base": base if with_baselines else None,
            "env_kwargs": common, "dropped": dropped, "episodes": episodes, "seed": FINAL_SEED,
            "training_dynamics": trained_on, "blocks": blocks}


def paired_lines(rows, base):
    """``[(agent name, paired_settling result, verdict line)]``: each agent row (those before the
    baselines) against the row of its ``base`` controller, on the same episodes."""
    from scole_gym.reporting import paired_settling, paired_verdict

    by_name = {name: res for name, res, _ in rows}
    base_res = by_name.get(base) if base else None
    if base_res is None:
        return []
    out = []
    for name, res, _ in rows:
        if name == base:
            break
        if res is not None:
            cmp = paired_settling(res.episodes, base_res.episodes)
            out.append((name, cmp, paired_verdict(name, base, cmp)))
    return out


def _dynamics_name(block):
    return f"{block['dynamics']}{' (trained on)' if block['trained'] else ''}"


def _table_header(r, plan):
    n, seed = plan["episodes"], plan["seed"]
    seeds = f"seed {seed}" if n == 1 else f"seeds {seed}..{seed + n - 1}"
    scored = [b["dynamics"] for b in plan["blocks"]]
    if len(scored) > 1:
        on = f"both dynamics ({', '.join(_dynamics_name(b) for b in plan['blocks'])})"
    else:
        on = f"the {scored[0]} dynamics only{' (trained on)' if plan['blocks'][0]['trained'] else ''}"
    title = (f"{r.algo.upper()} agent ({r.model.num_timesteps} steps){'' if not r.options.baselines else ' vs baselines'} on "
             f"{r.env_id}, {on}, {n} episode(s) per controller per dynamics ({seeds})")
    dropped = (f"; the training-only options {json.dumps(plan['dropped'], sort_keys=True)} are left out"
               if plan["dropped"] else "")
    others = {k: v for k, v in plan["env_kwargs"].items() if k != "dynamics"}
    text = (f"Final evaluation on the distribution the agent trained for (trained on the {plan['training_dynamics']} dynamics), "
            f"on each dynamics of {', '.join(scored)}: {n} held-out episode(s) ({seeds}; the periodic evaluations of "
            f"eval_log.csv, which pick best/, use {r.hp['eval']['episodes']} episode(s) from seed {r.hp['eval']['seed']} on, "
            f"on the training dynamics), fixed-length records (terminate_on_settle=False), every controller on the training "
            f"env's options {json.dumps(others, sort_keys=True)} with the dynamics of its block, plus the options it needs{dropped}.")
    return f"**{title}**\n\n{text}"


def _block_text(block, rows):
    lines = [f"### dynamics: {_dynamics_name(block)}", "",
             f"The same as `{block['command']}`. Env options per controller:", ""]
    for name, res, _ in rows:
        if res is not None:
            opts = {k: v for k, v in res.env_kwargs.items() if k != "terminate_on_settle"}
            lines.append(f"- {name}: {json.dumps(opts, sort_keys=True, default=str)}")
    from .report import markdown_table

    return "\n".join(lines) + "\n\n" + markdown_table(rows, dynamics=block["dynamics"])


def _verdict(r, plan, scored):
    """The paired comparison with the base, one line per agent row and dynamics."""
    from scole_gym.reporting import PAIRED_RULE

    res = r.hp["residual"]
    lines = [f"- {_dynamics_name(block)}: {line}" for block, _, pairs in scored for _, _, line in pairs]
    if lines:
        text = ("\n**Against its base, episode by episode, per dynamics:**\n\n" + "\n".join(lines)
                + f"\n\nRule: {PAIRED_RULE}.\n")
        if res.get("base_kwargs"):
            text += (f"\n(The {plan['base']} row is the default {plan['base']}; the agent's base has the base_kwargs "
                     f"{json.dumps(res['base_kwargs'], sort_keys=True)}.)\n")
        return text
    if res["base"] and not r.options.baselines:
        return f"\n(--no-baselines: its base, {res['base']}, is not flown; no paired comparison.)\n"
    return ""


def _plots(r, scored):
    from .report import plot_learning_curve, plot_pointing

    flown = {block["dynamics"] for block, _, _ in scored}
    for dyn in FINAL_DYNAMICS:  # (a resumed run's plot of a dynamics not scored this time would mislead)
        if dyn not in flown and os.path.exists(r.run.pointing_plot_of(dyn)):
            os.unlink(r.run.pointing_plot_of(dyn))
    for block, rows, _ in scored:
        plot_pointing(rows, r.run.pointing_plot_of(block["dynamics"]),
                      title=f"{r.env_id} {r.hp['env_kwargs'].get('maneuver', '')}, dynamics {_dynamics_name(block)}")
    trained = [rows for block, rows, _ in scored if block["trained"]]  # eval_log.csv is on the training dynamics
    refs = {name: res.summary for name, res, _ in (trained[0][1:] if trained else [])
            if res is not None and name in ("tracking-lqr", "lqr")}
    plot_learning_curve(r.run.eval_log, r.run.learning_curve_plot, refs)


def report(r):
    """Step 3: the final evaluation of the saved agent, its base and the other baselines as
    :func:`final_evaluation_plan` describes it, on each of its dynamics (a block each: the
    command and the options above its table), written to ``evaluation.md`` / ``evaluation.csv``
    (its first column the dynamics of the row) with the paired comparison with the base on each
    dynamics (:func:`paired_lines`) below, and the plots (``pointing_error_<dynamics>.png``).
    Sets ``r.final``: ``[{"dynamics", "trained", "command", "rows", "paired"}]`` in the blocks'
    order, and ``r.paired`` the first block's pairs.  Returns ``(rows, table, agent)``: ``rows``
    of the first block (the training dynamics, unless ``final_dynamics`` leaves it out)."""
    from .report import compare, write_csv

    opts = r.options
    plan = final_evaluation_plan(r, with_baselines=opts.baselines, episodes=opts.final_episodes, dynamics=opts.final_dynamics)
    scored = []
    for block in plan["blocks"]:
        try:
            rows = compare(plan["controllers"], r.env_id, block["env_kwargs"], episodes=plan["episodes"], seed=plan["seed"],
                           baselines=plan["baselines"], progress=False)
        except ValueError as exc:
            _fail(f"the final evaluation cannot run on the {block['dynamics']} dynamics: {exc}")
        scored.append((block, rows, paired_lines(rows, plan["base"])))
    r.final = [{"dynamics": b["dynamics"], "trained": b["trained"], "command": b["command"], "rows": rows, "paired": pairs}
               for b, rows, pairs in scored]
    r.paired = scored[0][2]
    table = (_table_header(r, plan) + "\n\n" + "\n".join(_block_text(b, rows) for b, rows, _ in scored)
             + _verdict(r, plan, scored))
    with open(r.run.evaluation_md, "w") as f:
        f.write(table)
    write_csv([row for _, rows, _ in scored for row in rows], r.run.evaluation_csv,
              dynamics=[b["dynamics"] for b, rows, _ in scored for _ in rows])
    if opts.verbose:
        print(table)
    if opts.plots:
        _plots(r, scored)
    return scored[0][1], table, plan["controllers"][0][1]


def train_run(opts, callbacks=None):
    """One whole training run (``python train.py``): :func:`build` or :func:`resume`,
    :func:`train`, :func:`report`; returns a dict (``out``, ``model``, ``agent``,
    ``num_timesteps``, ``steps_per_s``, ``rows``, ``table``, ``paired``, ``final``, ``eval_history``,
    ``hyperparams``, ``config``): ``final`` the final table's blocks, one per dynamics
    (:func:`report`), ``rows`` and ``paired`` those of its first (the training dynamics).
    Raises :class:`UserError` for a mistake in the options."""
    import torch

    torch.set_num_threads(1)
    opts.check()
    r = resume(opts) if opts.resume else build(opts)
    sps, history = train(r, callbacks)
    rows, table, agent = report(r)
    r.venv.close()
    return {
        "out": r.out, "model": r.model, "agent": agent, "num_timesteps": int(r.model.num_timesteps), "steps_per_s": sps,
        "rows": rows, "table": table, "paired": r.paired, "final": r.final, "eval_history": history, "hyperparams": r.hp, "config": r.cfg,
    }
