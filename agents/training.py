"""Training as a library: one training run, from the options to the final table, as
``python train.py`` does it and a sweep trial calls it.

    from agents.training import TrainOptions, train_run
    res = train_run(TrainOptions(algo="ppo", timesteps=100_000, seed=1))

:func:`train_run` is :func:`build` (a new run) or :func:`resume` (``resume=True``), then
:func:`train` and :func:`report`; the run directory's files are :class:`agents.rundir.RunDirectory`'s.
A mistake in the options or their files raises :class:`UserError` before the run directory is
touched (``train.py`` reports it as ``parser.error`` does).  The final table (``evaluation.md``)
scores the agent on the distribution it trained for -- the training env's options (randomization,
...; a curriculum is a training device, no env option), with ``eval_env_kwargs`` over them where
the run has them (the table's opening then names them) -- on each of
:data:`~agents.training_options.FINAL_DYNAMICS` (the perturbation model and the nonlinear plant,
the training one first; ``final_dynamics`` restricts it), on ``final_episodes`` held-out episodes
(default :data:`~agents.training_options.FINAL_EPISODES`, from seed
:data:`~agents.training_options.FINAL_SEED`), with its residual base beside it on the same
episodes and, per dynamics, the paired difference of settling time and a verdict; each dynamics'
block is what the ``python evaluate.py`` command stated above it gives.  The files, the budget
and resuming: ``docs/training.md``.

The modules of the steps: this one (steps 1 and 2), :mod:`agents.training_options` (the
options, the run's shared state, the defaults and the final table's constants) and
:mod:`agents.final_evaluation` (step 3); every name of ``__all__`` is imported from here.
"""

from __future__ import annotations

import json
import math
import sys
import time

from scole_gym.validation import UserError

from .config import RunConfig, thawed
from .final_evaluation import final_evaluation_plan, paired_lines, report
from .hyperparams import ALGOS
from .rundir import RunDirectory
from .training_options import (
    CONTROLLER_OPTIONS,
    DEFAULT_ALGO,
    DEFAULT_ENV,
    FINAL_DYNAMICS,
    FINAL_EPISODES,
    FINAL_SEED,
    RESIDUAL_CHOICES,
    TrainingRun,
    TrainOptions,
    default_algo,
    default_out,
    final_dynamics,
    parse_final_dynamics,
)

__all__ = [
    "ALGOS", "CONTROLLER_OPTIONS", "DEFAULT_ALGO", "DEFAULT_ENV", "FINAL_DYNAMICS", "FINAL_EPISODES", "FINAL_SEED", "RESIDUAL_CHOICES",
    "TrainOptions", "TrainingRun", "UserError", "build", "default_algo", "default_out", "final_dynamics", "final_evaluation_plan",
    "paired_lines", "parse_final_dynamics", "report", "resume", "rollout_steps", "steps_to_train", "train", "train_run",
]

#: the columns of ``train_log.csv`` (one row per training session)
TRAIN_FIELDS = ("start_timesteps", "end_timesteps", "wall_s", "steps_per_s", "cpu_s", "steps_per_cpu_s", "interrupted",
                "finished_at")


def rollout_steps(algo, config):
    """The environment steps of one collection between updates (all envs together): ``learn``
    trains whole ones, so a budget is rounded up to a multiple of this.  None for ARS, whose
    iteration (``2 n_delta x n_eval_episodes`` episodes) has no length known in advance.
    ``config``: the run's :class:`agents.config.RunConfig` (or a flat set of ``algo``, made one)."""
    if algo == "ars":
        return None
    config = _config_of(config, algo)
    n_envs = int(config.n_envs)
    if algo == "ppo":
        return n_envs * int(float(config.agent.get("n_steps", 2048)))
    freq = config.agent.get("train_freq", 1)
    if isinstance(freq, (list, tuple)):
        freq = int(freq[0]) if len(freq) == 2 and str(freq[1]) == "step" else 1  # episodes: no fixed length
    return n_envs * int(freq)


def steps_to_train(algo, config, num_timesteps):
    """The steps this session trains: what the budget ``config.n_timesteps`` leaves after
    ``num_timesteps``, rounded up to whole rollouts (:func:`rollout_steps`); 0 when met.  For
    ARS the steps left themselves: it trains until ``num_timesteps`` reaches the budget and
    ends with the iteration that passes it.  ``config`` as :func:`rollout_steps` takes it."""
    config = _config_of(config, algo)
    remaining = int(config.n_timesteps) - int(num_timesteps)
    if remaining <= 0:
        return 0
    per = rollout_steps(algo, config)
    if per is None:
        return remaining
    return -(-remaining // per) * per


def _config_of(config, algo):
    """``config`` as a :class:`agents.config.RunConfig` (a flat set of ``algo`` made one)."""
    return config if isinstance(config, RunConfig) else RunConfig.from_hyperparams(config, algo)


# ---------------------------------------------------------------------------------------------
# step 1: build or resume
# ---------------------------------------------------------------------------------------------
def _apply_overrides(config, opts, resumed):
    """The configuration ``config`` with the options' overrides (:meth:`TrainOptions.overrides`,
    :meth:`agents.config.RunConfig.with_overrides`), validated; a bad value is a :class:`UserError`."""
    try:
        return config.with_overrides(**opts.overrides(), resumed=resumed)
    except ValueError as exc:
        raise UserError(str(exc)) from None


def _load_config(env_id, algo, hyperparams):
    """The run's :class:`agents.config.RunConfig`: ``hyperparams`` as :class:`TrainOptions` takes
    it (a file, None for the shipped one, a flat set or a configuration); a bad one is a :class:`UserError`."""
    try:
        if isinstance(hyperparams, RunConfig):
            if hyperparams.algo != algo:
                raise ValueError(f"the configuration is {hyperparams.algo}'s, not {algo}'s")
            return hyperparams
        if isinstance(hyperparams, dict):
            return RunConfig.from_hyperparams(hyperparams, algo)
        return RunConfig.load(env_id, algo, hyperparams)
    except (OSError, ValueError) as exc:
        raise UserError(f"--hyperparams: {exc}") from None


def _build_venv(env_id, config, seed, normalize=True):
    """The training env; invalid env options or an impossible residual base are user errors."""
    from .factory import make_vec_env

    try:
        return make_vec_env(env_id, config, seed=seed, normalize=normalize)
    except (ValueError, TypeError) as exc:
        raise UserError(f"the env options {json.dumps(config.env_kwargs, sort_keys=True)} (with residual base {config.residual.base!r}) "
              f"are not valid for {env_id}: {exc}")


def _student_spec(config, env_id):
    """The teacher's spec of a configuration with a ``student`` (None without one); a mismatch of
    the student and its env is a user error, raised before the run directory is touched."""
    if not config.student:
        return None
    from .student import teacher_spec

    try:
        return teacher_spec(thawed(config.student), env_id, thawed(config.env_kwargs))
    except ValueError as exc:
        raise UserError(f"--hyperparams: {exc}") from None


def _fit_student(model, config, env_id, seed, opts_progress=True, verbose=1):
    """Fit the new model's policy to the teacher's dataset (made first where missing): the
    student's behaviour cloning and DAgger rounds (:func:`agents.student.fit_student`)."""
    from .student import fit_student

    spec, student = _student_spec(config, env_id), config.student
    if verbose:
        print(f"the student: the teacher's dataset {spec.key()} under {student['root']} ({spec.n_maneuvers} maneuvers, "
              f"{spec.dynamics}); behaviour cloning, {student['dagger']['rounds']} DAgger round(s)")
    report = fit_student(model.policy, thawed(student), spec, seed=int(seed), progress=opts_progress, verbose=verbose)
    if verbose:
        print(f"the student's fit: {report.summary()}")
    return report


def _check_eval_env(env_id, config):
    """The evaluations' env options (the training's with ``eval_env_kwargs`` over them) make an
    env; a bad value is a user error naming it, raised before anything is built."""
    if not config.eval_env_kwargs:
        return
    import gymnasium as gym

    import scole_gym  # noqa: F401  (registers the ids)

    from .rundir import evaluation_env_kwargs

    kwargs = evaluation_env_kwargs({"env_kwargs": thawed(config.env_kwargs), "eval_env_kwargs": thawed(config.eval_env_kwargs)})
    try:
        gym.make(env_id, disable_env_checker=True, **kwargs).close()
    except (ValueError, TypeError) as exc:
        raise UserError(f"eval_env_kwargs {json.dumps(thawed(config.eval_env_kwargs), sort_keys=True)} over the training's options "
                        f"are not valid for {env_id}: {exc}") from None


def _check_teachers(env_id, config):
    """The classical controllers that start the policy (``behaviour_cloning.teacher``, ``clone``)
    suit the training env: each is built for it as its fit builds it
    (:func:`agents.policies.controller_teacher`); one that does not (TimeOptimal on the
    bang-bang reference, LQG without ``observation: sensors`` ...) is a user error naming the
    setting, the teacher and why, raised before anything is built."""
    import gymnasium as gym

    import scole_gym  # noqa: F401  (registers the ids)

    from .policies import controller_teacher

    if not (config.behaviour_cloning or config.clone):
        return
    try:
        gym.make(env_id, disable_env_checker=True, **thawed(config.env_kwargs)).close()
    except (ValueError, TypeError):
        return  # (options the env refuses: the training env's build reports them)
    # (one of the two at most: the behaviour_cloning rule refuses clone beside it)
    name = config.behaviour_cloning["teacher"] if config.behaviour_cloning else config.clone
    setting = f"behaviour_cloning.teacher={name!r}" if config.behaviour_cloning else f"clone={name!r}"
    try:
        controller_teacher(name, env_id, thawed(config.env_kwargs))
    except (ValueError, TypeError) as exc:
        raise UserError(f"{setting}: the teacher {name} does not suit the training env {env_id} "
                        f"{json.dumps(thawed(config.env_kwargs), sort_keys=True)}: {exc}") from None


def _make_model(algo, venv, config, seed, run, env_id, verbose, progress=True):
    from .factory import make_agent

    try:
        model = make_agent(algo, venv, config, seed=seed, tensorboard_log=run.tensorboard_dir, verbose=1 if verbose >= 2 else 0)
    except (ValueError, TypeError, ImportError) as exc:
        venv.close()
        raise UserError(f"the hyperparameters are not valid for {algo.upper()}: {exc}")
    if config.student:
        _fit_student(model, config, env_id, seed, opts_progress=progress, verbose=verbose)
    if config.behaviour_cloning:
        from .policies import behaviour_clone

        bc = config.behaviour_cloning
        before, after = behaviour_clone(model.policy, bc["teacher"], env_id, thawed(config.env_kwargs), config.observation_transform,
                                        episodes=bc["episodes"], seed=10_000 + int(seed), epochs=bc["epochs"],
                                        batch_size=bc["batch_size"], learning_rate=bc["learning_rate"], progress=progress)
        if verbose:
            print(f"the policy's actor cloned from {bc['teacher']} by regression ({bc['episodes']} of its episodes, "
                  f"{bc['epochs']} epochs): mean squared error {before:.4g} -> {after:.4g}")
    if config.clone:
        from .policies import clone_controller

        r2 = clone_controller(model.policy, config.clone, env_id, thawed(config.env_kwargs), seed=10_000 + int(seed))
        if verbose:
            print(f"the policy's linear path starts as {config.clone} (least squares on its own rollouts, "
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
        raise UserError(f"{run.path} already holds a run; pass --resume to continue it, --overwrite to start over, or another --out")
    config = _apply_overrides(_load_config(env_id, algo, opts.hyperparams), opts, resumed=False)
    _student_spec(config, env_id)  # (a student that does not fit its env: before anything is built)
    _check_eval_env(env_id, config)
    _check_teachers(env_id, config)
    venv = _build_venv(env_id, config, opts.seed)
    model = _make_model(algo, venv, config, opts.seed, run, env_id, opts.verbose, progress=opts.progress)
    run.clean()
    cfg = run.write_run_files(algo, env_id, opts.seed, config)
    return TrainingRun(run, algo, env_id, opts.seed, config, cfg, venv, model, resumed=False, options=opts)


def _latest_checkpoint(run, recorded):
    """The run's latest checkpoint (:meth:`RunDirectory.latest_checkpoint`: a clear error if it is
    missing or its index corrupt); a run of 0 timesteps (``recorded``, its configuration) has none,
    which the missing one's error says."""
    from .persistence import MissingFileError

    try:
        return run.latest_checkpoint()
    except MissingFileError as exc:
        if int(recorded.n_timesteps) != 0:
            raise
        raise MissingFileError(f"{exc}: a run of 0 timesteps has no checkpoint (it saves model.zip alone) and cannot be resumed; "
                               f"train it afresh with --overwrite and a budget of steps", exc.path) from None


def resume(opts):
    """Step 1, ``resume``: the run's config and hyperparameters (with the overrides that may
    change), its latest checkpoint and normalization statistics.  Returns a :class:`TrainingRun`."""
    run = RunDirectory(opts.out or default_out(opts.env, opts.algo, opts.seed))
    cfg = run.read_config()
    if opts.algo is not None and opts.algo != cfg["algo"]:
        raise UserError(f"--algo {opts.algo} but the run in {run.path} is {cfg['algo']}")
    if opts.env is not None and opts.env != cfg["env_id"]:
        raise UserError(f"--env {opts.env} but the run in {run.path} is on {cfg['env_id']}")
    algo, env_id, seed = cfg["algo"], cfg["env_id"], int(cfg.get("seed", opts.seed))
    recorded = run.read_run_config(env_id, algo)
    config = _apply_overrides(recorded, opts, resumed=True)
    ck = _latest_checkpoint(run, recorded)
    steps = ck["num_timesteps"]
    if config.normalize and ck["vecnormalize"] is None:
        raise UserError(f"the checkpoint {ck['model']} has no normalization statistics but the run normalizes")
    venv = _build_venv(env_id, config, seed + steps, normalize=False)
    model, venv = run.load_checkpoint(algo, venv, normalize=bool(config.normalize))
    model.tensorboard_log = run.tensorboard_dir
    model.set_random_seed(seed + steps)
    cfg = run.write_run_files(algo, env_id, seed, config)
    if opts.verbose:
        print(f"resuming {run.path} from {ck['model']} at {model.num_timesteps} steps")
    return TrainingRun(run, algo, env_id, seed, config, cfg, venv, model, resumed=True, options=opts)


# ---------------------------------------------------------------------------------------------
# step 2: train
# ---------------------------------------------------------------------------------------------
def _start_message(r, n_train):
    config, total = r.config, int(r.config.n_timesteps)
    base = config.residual.base
    kind = f"residual over {base} (scale {config.residual.scale})" if base else "pure (no base controller)"
    left = max(total - int(r.model.num_timesteps), 0)
    if r.algo == "ars":
        rounded = (f"; whole iterations of {2 * config.agent['n_delta']} candidates x {config.agent['n_eval_episodes']} episode(s) "
                   f"until the model has seen {total}")
    else:
        rounded = f", rounded up to {n_train} (whole rollouts of {rollout_steps(r.algo, config)} steps)" if n_train != left else ""
    clock = f", or {config.max_minutes:g} min of wall-clock time, whichever comes first" if config.max_minutes is not None else ""
    return (f"{r.algo.upper()} on {r.env_id} {config.env_kwargs}, {kind}; {config.n_envs} env(s), "
            f"budget {total} steps ({left} to go{rounded}){clock}; run dir {r.out}")


def _callbacks(r, n_train):
    """``(speed, checkpoints, evaluations, [all of them in order])`` of a training session."""
    from .callbacks import (CheckpointCallback, CriticWarmup, CurriculumCallback, EvalCallback, SpeedCallback, TimestepsProgressBar,
                            WallClockStop)

    config, opts = r.config, r.options
    speed = SpeedCallback()
    ckpt = CheckpointCallback(r.run, config.checkpoint_every, save_replay_buffer=config.save_replay_buffer and r.algo == "sac")
    ev = config.eval
    evalcb = EvalCallback(r.cfg, ev.every, ev.episodes, ev.seed, run_dir=r.run, speed=speed, verbose=1 if opts.verbose else 0)
    cbs = [speed, ckpt, evalcb]
    if config.critic_warmup:
        cbs.insert(0, CriticWarmup(config.critic_warmup))
    if config.curriculum:  # the band of every episode from the model's step count (a resumed one's too)
        cbs.insert(0, CurriculumCallback(thawed(config.curriculum), r.model, randomize=thawed(config.env_kwargs.get("randomize"))))
    if config.max_minutes is not None:  # the session's wall-clock budget (r.clock_stop: whether it ended the session),
        r.clock_stop = WallClockStop(config.max_minutes)  # first: its clock starts before the evaluation at the start
        cbs.insert(0, r.clock_stop)
    if r.algo == "ars" and opts.progress:  # SB3's bar would count every copy at every batched step
        cbs.append(TimestepsProgressBar(n_train, desc=f"ARS steps (until {int(config.n_timesteps)})"))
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
    n_train = steps_to_train(r.algo, r.config, model.num_timesteps)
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
        if verbose and r.clock_stop is not None and r.clock_stop.stopped:
            print(f"the wall-clock budget of {r.config.max_minutes:g} min ended the session at {r.clock_stop.stopped_at} steps")
        if verbose:
            print(f"trained {row['end_timesteps'] - row['start_timesteps']} steps in {row['wall_s']:.1f} s: "
                  f"{row['steps_per_s'] or 'nan'} steps/s, {row['steps_per_cpu_s'] or 'nan'} per CPU second "
                  f"(model at {model.num_timesteps} steps)")
    elif verbose:
        print(f"nothing to train: the model has {model.num_timesteps} steps >= the budget {int(r.config.n_timesteps)}")
    r.run.save_model(model, vecnormalize_of(model))
    return speed.steps_per_s, evalcb.history


def train_run(opts, callbacks=None):
    """One whole training run (``python train.py``): :func:`build` or :func:`resume`,
    :func:`train`, :func:`report`; returns a dict (``out``, ``model``, ``agent``,
    ``num_timesteps``, ``steps_per_s``, ``rows``, ``table``, ``paired``, ``final``, ``eval_history``,
    ``hyperparams``, ``config``, ``run_config``, ``stopped_by_clock``): ``run_config`` the run's one
    :class:`agents.config.RunConfig` (loaded, overridden and validated once, in step 1),
    ``hyperparams`` its flat set, ``config`` the run's ``config.json``; ``final`` the final table's blocks, one per dynamics
    (:func:`report`), ``rows`` and ``paired`` those of its first (the training dynamics);
    ``stopped_by_clock`` whether the configuration's ``max_minutes`` ended the training
    (:class:`agents.callbacks.WallClockStop`; the final evaluation runs either way).  Raises :class:`UserError` for a mistake in the options."""
    import torch

    torch.set_num_threads(1)
    opts.check()
    r = resume(opts) if opts.resume else build(opts)
    sps, history = train(r, callbacks)
    rows, table, agent = report(r)
    r.venv.close()
    # "hyperparams": the flat set, a documented key of the returned dict (computed here, once)
    return {
        "out": r.out, "model": r.model, "agent": agent, "num_timesteps": int(r.model.num_timesteps), "steps_per_s": sps,
        "rows": rows, "table": table, "paired": r.paired, "final": r.final, "eval_history": history, "hyperparams": r.config.hyperparams(),
        "config": r.cfg,
        "run_config": r.config,
        "stopped_by_clock": r.clock_stop is not None and r.clock_stop.stopped,
    }
