"""Train a PPO, SAC or ARS agent on a SCOLE slew environment, then compare it with the baselines.

    python train.py                                    # the default: a linear ARS residual over TimeOptimal, OrbitSlew-v0
    python train.py --algo sac --timesteps 100000 --seed 1
    python train.py --env LabSlew-v0 --env-kwargs '{"maneuver": "roll20", "n_modes": 6}'
    python train.py --hyperparams agents/hyperparams/pure/OrbitSlew-v0_ppo.yml   # a pure PPO policy, started as LQR
    python train.py --resume                           # continue runs/OrbitSlew-v0_ars_0

The hyperparameters come from ``agents/hyperparams/<EnvName>_<algo>.yml`` (or ``--hyperparams``)
with the command-line overrides; the run directory (``--out``) receives the model, checkpoints,
logs, the final comparison with the baselines and the plots.  The final table (``evaluation.md``)
scores the agent on the distribution it trained for -- the training env's options (randomization,
dynamics, ...) but the training-only ones (a curriculum) -- on ``--final-episodes`` held-out
episodes (default 20, from seed 5000), with its residual base beside it on the same episodes, the
paired difference of settling time (agent - base) and its standard error, and a one-line verdict
(it wins if mean + 2 SE < 0 and it settles every episode its base settles); it is what the
``python evaluate.py`` command stated above it gives.  ``train.run(argv)`` does what
``python train.py`` does (:func:`build` or :func:`resume`, :func:`train`, :func:`report`).
The run directory's files, the budget and resuming: ``docs/training.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

__all__ = ["build", "build_parser", "final_evaluation_plan", "main", "paired_lines", "report", "resume", "rollout_steps", "run", "steps_to_train", "train"]

#: the algorithm of ``python train.py`` with no arguments: the best learned controller of the
#: study in docs/results.md (a linear residual over TimeOptimal, agents/hyperparams/OrbitSlew-v0_ars.yml)
DEFAULT_ALGO = "ars"
RESIDUAL_CHOICES = ("tracking-lqr", "time-optimal", "lqr", "bang-bang", "none")


def build_parser():
    ap = argparse.ArgumentParser(prog="python train.py", description=__doc__.splitlines()[0])
    ap.add_argument("--algo", choices=["ppo", "sac", "ars"], default=None,
                    help="algorithm (default ars; with --hyperparams the _<algo> of the file's name, else ppo; "
                         "with --resume the run's own); ars needs the contrib extra")
    ap.add_argument("--env", default=None, help="environment id (default scole_gym/OrbitSlew-v0; OrbitSlew-v0, LabSlew-v0, orbit, lab)")
    ap.add_argument("--env-kwargs", default=None, metavar="JSON", help="env keyword arguments, merged over the YAML's env_kwargs")
    ap.add_argument("--timesteps", type=float, default=None,
                    help="total training budget in env steps (default: the YAML's n_timesteps), rounded up to whole "
                         "rollouts: PPO collects n_envs x n_steps steps per update, SAC n_envs x train_freq; the start "
                         "message and the progress bar show the steps that will be trained. ARS trains whole iterations "
                         "(2 n_delta x n_eval_episodes episodes, of lengths not known in advance) until the model has "
                         "seen at least the budget")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-envs", type=int, default=None,
                    help="parallel envs (default: the YAML's n_envs; ARS: 2 n_delta n_eval_episodes, derived)")
    ap.add_argument("--out", default=None, help="run directory (default runs/<EnvName>_<algo>_<seed>)")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    ap.add_argument("--overwrite", action="store_true", help="start a new run in an --out that already holds one")
    ap.add_argument("--eval-every", type=float, default=None, help="steps between evaluations (default: the YAML's eval.every)")
    ap.add_argument("--eval-episodes", type=int, default=None,
                    help="episodes per periodic evaluation (default: the YAML's eval.episodes)")
    ap.add_argument("--final-episodes", type=int, default=None,
                    help=f"episodes of the final table, per controller, from seed {FINAL_SEED} (default {FINAL_EPISODES}, "
                         "or the YAML's eval.episodes if larger)")
    ap.add_argument("--checkpoint-every", type=float, default=None, help="steps between checkpoints (default: the eval interval)")
    ap.add_argument("--residual", choices=RESIDUAL_CHOICES, default=None, help="base controller under the policy (none: a pure policy)")
    ap.add_argument("--residual-scale", type=float, default=None, help="residual authority, a fraction of the actuator limits")
    ap.add_argument("--hyperparams", default=None, metavar="YAML", help="hyperparameter file (default agents/hyperparams/<EnvName>_<algo>.yml)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    ap.add_argument("--no-plots", action="store_true", help="do not write the plots")
    ap.add_argument("--no-baselines", action="store_true",
                    help="final evaluation of the agent only, without the baselines (so without its base and the paired comparison)")
    ap.add_argument("--verbose", type=int, default=1, help="0: quiet, 1: evaluations and summary (default), 2: SB3 logs too")
    return ap


class UserError(Exception):
    """A mistake in the command line or its files; :func:`run` reports it as ``parser.error``
    does (``python train.py: error: ...``, exit status 2: :class:`UsageExit`)."""


class UsageExit(SystemExit):
    """The ``SystemExit`` of a user error: exit status 2 (``code``), as ``parser.error`` gives;
    ``str()`` is the message, which :func:`run` has printed to stderr after the usage line."""

    def __init__(self, message):
        super().__init__(2)
        self.message = message

    def __str__(self):
        return f"python train.py: error: {self.message}"


def _fail(msg):
    raise UserError(msg)


#: the env options that each controller sets for itself in the final comparison (the agent its
#: own, a baseline those of ``baselines.ENV_OPTIONS``): its interface, not the problem's; every
#: other option of the training env (the problem and its conditions) applies to every controller
CONTROLLER_OPTIONS = ("reference", "observation")
#: the first seed of the final evaluation (stated in its evaluate.py command).  Held out: the
#: periodic evaluations (which pick ``best/``) fly ``eval.seed`` on (1000 in the shipped files),
#: ARS's training episodes draw 31-bit seeds at random, and the training copies of PPO and SAC
#: start from ``--seed + i`` (i < n_envs) and then continue their generators; 5000 is also the
#: first seed of the recorded evaluations in docs/results.md
FINAL_SEED = 5000
#: the final table's episodes per controller when ``--final-episodes`` is not given (the YAML's
#: ``eval.episodes`` if larger): enough for a paired standard error of the settling time
FINAL_EPISODES = 20


def _has_run(out):
    from agents.persistence import CHECKPOINT_DIR, LATEST_FILE, MODEL_FILE

    return os.path.exists(os.path.join(out, MODEL_FILE)) or os.path.exists(os.path.join(out, CHECKPOINT_DIR, LATEST_FILE))


def _clean_run_dir(out):
    """Remove what a previous run left in ``out`` (one being overwritten, or one that never
    reached a checkpoint), so that nothing of it mixes with a new run."""
    import shutil

    for name in ("checkpoints", "best", "tb"):
        shutil.rmtree(os.path.join(out, name), ignore_errors=True)
    for name in ("eval_log.csv", "train_log.csv", "model.zip", "vecnormalize.pkl", "evaluation.md", "evaluation.csv",
                 "pointing_error.png", "learning_curve.png"):
        if os.path.exists(os.path.join(out, name)):
            os.unlink(os.path.join(out, name))


def _check_numbers(args):
    """The numeric options: whole step counts >= 1, a finite residual scale."""
    for flag, val in (("--timesteps", args.timesteps), ("--eval-every", args.eval_every), ("--checkpoint-every", args.checkpoint_every),
                      ("--n-envs", args.n_envs), ("--eval-episodes", args.eval_episodes),
                      ("--final-episodes", args.final_episodes)):
        if val is not None and not (math.isfinite(val) and val >= 1 and float(val) == int(val)):
            _fail(f"{flag} must be a whole number >= 1, got {val:g}")
    if args.residual_scale is not None and not (math.isfinite(args.residual_scale) and 0 <= args.residual_scale <= 2):
        _fail(f"--residual-scale must be in [0, 2] (a fraction of the actuator limits), got {args.residual_scale:g}")


def _apply_overrides(hp, args, resumed, cfg=None):
    """Command-line overrides of a hyperparameter set (in place); returns it validated."""
    from agents.hyperparams import validate_hyperparams

    if args.env_kwargs is not None:
        try:
            extra = json.loads(args.env_kwargs)
        except json.JSONDecodeError as exc:
            _fail(f"--env-kwargs is not valid JSON: {exc}")
        if not isinstance(extra, dict):
            _fail(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
        merged = {**hp["env_kwargs"], **extra}
        if resumed and merged != hp["env_kwargs"]:
            _fail(f"--env-kwargs cannot change on --resume (the run was trained on {hp['env_kwargs']})")
        hp["env_kwargs"] = merged
    if args.residual is not None:
        base = None if args.residual == "none" else args.residual
        if resumed and base != hp["residual"]["base"]:
            _fail(f"--residual cannot change on --resume (the run's base is {hp['residual']['base']})")
        if base != hp["residual"]["base"]:
            hp["residual"] = {"base": base, "scale": hp["residual"]["scale"] if base else 1.0, "base_kwargs": {}}
    if args.residual_scale is not None:
        if resumed and args.residual_scale != hp["residual"]["scale"]:
            _fail("--residual-scale cannot change on --resume")
        hp["residual"]["scale"] = float(args.residual_scale)
    if args.timesteps is not None:
        hp["n_timesteps"] = int(args.timesteps)
    if args.n_envs is not None:
        hp["n_envs"] = int(args.n_envs)
    if args.eval_every is not None:
        hp["eval"]["every"] = int(args.eval_every)
        if args.checkpoint_every is None and not resumed:
            hp["checkpoint_every"] = int(args.eval_every)
    if args.eval_episodes is not None:
        hp["eval"]["episodes"] = int(args.eval_episodes)
    if args.checkpoint_every is not None:
        hp["checkpoint_every"] = int(args.checkpoint_every)
    try:
        return validate_hyperparams(hp, cfg["algo"] if cfg else args.algo)
    except ValueError as exc:
        _fail(str(exc))


def _write_run_files(out, algo, env_id, seed, hp):
    import yaml

    from agents.hyperparams import to_file_document
    from agents.persistence import CONFIG_FILE, HYPERPARAMS_FILE, _write_text

    cfg = {
        "format": 1,
        "algo": algo,
        "env_id": env_id,
        "seed": int(seed),
        "env_kwargs": hp["env_kwargs"],
        "residual": hp["residual"],
        "normalize": hp["normalize"],
        "policy": hp.get("policy", "MlpPolicy"),
        "observation_transform": hp.get("observation_transform", "asinh"),
        "note": (
            "agents.load(run_dir) acts on gym.make(env_id, **env_kwargs) (any terminate_on_settle); "
            "a residual agent rebuilds its base controller for those kwargs"
        ),
    }
    _write_text(os.path.join(out, CONFIG_FILE), json.dumps(cfg, indent=2) + "\n")
    _write_text(os.path.join(out, HYPERPARAMS_FILE), yaml.safe_dump(to_file_document(env_id, hp), sort_keys=False))
    return cfg


def _read_run_hyperparams(out, cfg):
    import yaml

    from agents.hyperparams import from_file_document
    from agents.persistence import HYPERPARAMS_FILE, CorruptFileError, MissingFileError

    path = os.path.join(out, HYPERPARAMS_FILE)
    if not os.path.isfile(path):
        raise MissingFileError(f"cannot resume: {path} does not exist", path)
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
        return from_file_document(doc, cfg["env_id"], cfg["algo"], source=path)
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise CorruptFileError(f"cannot resume: {path} is corrupt: {exc!r}", path) from exc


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


class _Session:
    """What the steps of :func:`run` share: the run directory, its algorithm, env, seed,
    hyperparameters and config, and the training env and model."""

    def __init__(self, out, algo, env_id, seed, hp, cfg, venv, model, resumed):
        self.out, self.algo, self.env_id, self.seed = out, algo, env_id, seed
        self.hp, self.cfg, self.venv, self.model, self.resumed = hp, cfg, venv, model, resumed


def _out_dir(args, env_arg):
    from agents.hyperparams import env_name

    return args.out or os.path.join("runs", f"{env_name(env_arg or 'scole_gym/OrbitSlew-v0')}_{args.algo or DEFAULT_ALGO}_{args.seed}")


def _build_venv(env_id, hp, seed, normalize=True):
    """The training env; invalid env options or an impossible residual base are user errors."""
    import agents

    try:
        return agents.make_vec_env(env_id, hp, seed=seed, normalize=normalize)
    except (ValueError, TypeError) as exc:
        _fail(f"the env options {json.dumps(hp['env_kwargs'], sort_keys=True)} (with residual base {hp['residual']['base']!r}) "
              f"are not valid for {env_id}: {exc}")


def _default_algo(hyperparams):
    """The algorithm when ``--algo`` is not given: :data:`DEFAULT_ALGO` for the shipped files;
    for a ``--hyperparams`` file, the ``_<algo>`` of its name (``OrbitSlew-v0_sac.yml``), else PPO."""
    if hyperparams is None:
        return DEFAULT_ALGO
    stem = os.path.splitext(os.path.basename(hyperparams))[0]
    suffix = stem.rsplit("_", 1)[-1] if "_" in stem else None
    return suffix if suffix in ("ppo", "sac", "ars") else "ppo"


def build(args, verbose):
    """Step 1, a new run: load and check the hyperparameters, build the training env and the
    model (every user error is raised before the run directory is touched), then write the
    run's files.  Returns a :class:`_Session`."""
    import agents
    from agents.hyperparams import load_hyperparams

    algo = args.algo or _default_algo(args.hyperparams)
    env_id = args.env or "scole_gym/OrbitSlew-v0"
    args.algo = algo
    out = _out_dir(args, env_id)
    if _has_run(out) and not args.overwrite:
        _fail(f"{out} already holds a run; pass --resume to continue it, --overwrite to start over, or another --out")
    try:
        hp = load_hyperparams(env_id, algo, args.hyperparams)
    except (OSError, ValueError) as exc:
        _fail(f"--hyperparams: {exc}")
    args.algo = algo
    hp = _apply_overrides(hp, args, resumed=False)
    venv = _build_venv(env_id, hp, args.seed)
    try:
        model = agents.make_agent(algo, venv, hp, seed=args.seed, tensorboard_log=os.path.join(out, "tb"),
                                  verbose=1 if verbose >= 2 else 0)
    except (ValueError, TypeError, ImportError) as exc:
        venv.close()
        _fail(f"the hyperparameters are not valid for {algo.upper()}: {exc}")
    if hp.get("clone"):
        from agents.policies import clone_controller

        r2 = clone_controller(model.policy, hp["clone"], env_id, hp["env_kwargs"], seed=10_000 + int(args.seed))
        if verbose:
            print(f"the policy's linear path starts as {hp['clone']} (least squares on its own rollouts, "
                  f"R^2 per actuator {', '.join(f'{v:.4f}' for v in r2)})")
    os.makedirs(out, exist_ok=True)
    _clean_run_dir(out)
    cfg = _write_run_files(out, algo, env_id, args.seed, hp)
    return _Session(out, algo, env_id, args.seed, hp, cfg, venv, model, resumed=False)


def resume(args, verbose):
    """Step 1, ``--resume``: the run's config and hyperparameters (with the overrides that may
    change), its latest checkpoint and normalization statistics.  Returns a :class:`_Session`."""
    from agents.persistence import CorruptFileError, latest_checkpoint, load_model, load_vecnormalize, read_config

    out = _out_dir(args, args.env)
    cfg = read_config(out)
    if args.algo is not None and args.algo != cfg["algo"]:
        _fail(f"--algo {args.algo} but the run in {out} is {cfg['algo']}")
    if args.env is not None and args.env != cfg["env_id"]:
        _fail(f"--env {args.env} but the run in {out} is on {cfg['env_id']}")
    algo, env_id, seed = cfg["algo"], cfg["env_id"], int(cfg.get("seed", args.seed))
    hp = _apply_overrides(_read_run_hyperparams(out, cfg), args, resumed=True, cfg=cfg)
    ck = latest_checkpoint(out)  # clear error if missing / corrupt index
    venv = _build_venv(env_id, hp, seed + ck["num_timesteps"], normalize=False)
    if hp["normalize"]:
        if ck["vecnormalize"] is None:
            _fail(f"the checkpoint {ck['model']} has no normalization statistics but the run normalizes")
        venv = load_vecnormalize(ck["vecnormalize"], venv)
        venv.training = True
    model = load_model(ck["model"], algo, env=venv)
    if ck.get("replay_buffer") and hasattr(model, "load_replay_buffer"):
        try:
            model.load_replay_buffer(ck["replay_buffer"])
        except Exception as exc:
            raise CorruptFileError(f"replay buffer {ck['replay_buffer']} is corrupt: {exc!r}", ck["replay_buffer"]) from exc
    model.tensorboard_log = os.path.join(out, "tb")
    model.set_random_seed(seed + ck["num_timesteps"])
    curriculum = hp["env_kwargs"].get("curriculum")
    if curriculum:  # the fresh envs count from 0: give them the steps each copy has taken
        venv.env_method("set_curriculum_progress", min(1.0, model.num_timesteps / hp["n_envs"] / curriculum["steps"]))
    cfg = _write_run_files(out, algo, env_id, seed, hp)
    if verbose:
        print(f"resuming {out} from {ck['model']} at {model.num_timesteps} steps")
    return _Session(out, algo, env_id, seed, hp, cfg, venv, model, resumed=True)


_TRAIN_FIELDS = ("start_timesteps", "end_timesteps", "wall_s", "steps_per_s", "interrupted", "finished_at")


def train(s, args, callbacks=None, verbose=1):
    """Step 2: train the budget's remaining steps (whole rollouts) with the periodic evaluation
    and checkpoints, then save ``model.zip``.  Ctrl-C / SIGTERM saves a checkpoint and re-raises.
    Returns ``(steps_per_s, eval_history)``."""
    from stable_baselines3.common.callbacks import CallbackList

    from agents.callbacks import CheckpointCallback, EvalCallback, SpeedCallback, TimestepsProgressBar, _vecnormalize_of, append_csv
    from agents.persistence import MODEL_FILE, VECNORM_FILE, save_checkpoint, save_model_files

    model, hp, out = s.model, s.hp, s.out
    vecnorm = _vecnormalize_of(model)
    total = int(hp["n_timesteps"])
    n_train = steps_to_train(s.algo, hp, model.num_timesteps)
    speed = SpeedCallback()
    ckpt = CheckpointCallback(out, hp["checkpoint_every"], save_replay_buffer=hp["save_replay_buffer"] and s.algo == "sac")
    eval_csv = os.path.join(out, "eval_log.csv")
    ev = hp["eval"]
    evalcb = EvalCallback(
        s.cfg, ev["every"], ev["episodes"], ev["seed"], csv_path=eval_csv,
        at_start=not os.path.exists(eval_csv), speed=speed, verbose=1 if verbose else 0, best_dir=os.path.join(out, "best"),
    )
    if verbose:
        base = hp["residual"]["base"]
        kind = f"residual over {base} (scale {hp['residual']['scale']})" if base else "pure (no base controller)"
        left = max(total - int(model.num_timesteps), 0)
        if s.algo == "ars":
            rounded = (f"; whole iterations of {2 * hp['n_delta']} candidates x {hp['n_eval_episodes']} episode(s) "
                       f"until the model has seen {total}")
        else:
            rounded = f", rounded up to {n_train} (whole rollouts of {rollout_steps(s.algo, hp)} steps)" if n_train != left else ""
        print(f"{s.algo.upper()} on {s.env_id} {hp['env_kwargs']}, {kind}; {hp['n_envs']} env(s), "
              f"budget {total} steps ({left} to go{rounded}); run dir {out}")

    def session_row(interrupted):
        return {
            "start_timesteps": speed.steps0, "end_timesteps": int(model.num_timesteps), "wall_s": round(speed.wall_s, 3),
            "steps_per_s": round(speed.steps_per_s, 2) if math.isfinite(speed.steps_per_s) else "", "interrupted": interrupted,
            "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
        }

    cbs = [speed, ckpt, evalcb]
    if hp.get("critic_warmup"):
        from agents.callbacks import CriticWarmup

        cbs.insert(0, CriticWarmup(hp["critic_warmup"]))
    sb3_bar = not args.no_progress
    if s.algo == "ars" and sb3_bar:  # SB3's bar would count every copy at every batched step
        cbs.append(TimestepsProgressBar(n_train, desc=f"ARS steps (until {total})"))
        sb3_bar = False
    if n_train > 0:
        try:
            model.learn(
                total_timesteps=n_train, callback=CallbackList(cbs + list(callbacks or [])),
                tb_log_name=s.algo.upper(), reset_num_timesteps=not s.resumed, progress_bar=sb3_bar,
            )
        except KeyboardInterrupt:
            rec = save_checkpoint(out, model, vecnorm, save_replay_buffer=ckpt.save_replay_buffer)
            save_model_files(model, vecnorm, os.path.join(out, MODEL_FILE), os.path.join(out, VECNORM_FILE))
            append_csv(os.path.join(out, "train_log.csv"), _TRAIN_FIELDS, session_row(True))
            print(
                f"\ninterrupted at {rec['num_timesteps']} steps: checkpoint saved in {os.path.join(out, 'checkpoints')} "
                f"({speed.steps_per_s:.0f} steps/s); continue with: python train.py --resume --out {out}",
                file=sys.stderr,
            )
            raise
        if ckpt.last != int(model.num_timesteps):
            ckpt.save()
        if evalcb.last != int(model.num_timesteps):
            evalcb.evaluate_now()
        append_csv(os.path.join(out, "train_log.csv"), _TRAIN_FIELDS, session_row(False))
        if verbose:
            print(f"trained {speed.steps} steps in {speed.wall_s:.1f} s: {speed.steps_per_s:.0f} steps/s "
                  f"(model at {model.num_timesteps} steps)")
    elif verbose:
        print(f"nothing to train: the model has {model.num_timesteps} steps >= the budget {total}")
    save_model_files(model, vecnorm, os.path.join(out, MODEL_FILE), os.path.join(out, VECNORM_FILE) if vecnorm is not None else None)
    return speed.steps_per_s, evalcb.history


def final_evaluation_plan(s, with_baselines=True, episodes=None):
    """The final evaluation, as ``python evaluate.py`` runs it on the run directory: a dict with
    the ``controllers`` (``[(label, agent)]``: the saved agent, and the best-evaluated one when it
    differs), the ``baselines`` (the agent's residual base first, beside it), its ``base`` (None
    for a pure agent or without baselines), the common ``env_kwargs`` -- the training env's
    options, so its conditions (randomization, dynamics, ...), less the training-only ones
    (:data:`scole_gym.controller_options.TRAINING_ONLY_OPTIONS`, a curriculum) and the
    :data:`CONTROLLER_OPTIONS` that every controller sets for itself -- the ``dropped`` options,
    ``episodes`` (``episodes``, else :data:`FINAL_EPISODES` or the YAML's ``eval.episodes`` if
    larger), ``seed`` (:data:`FINAL_SEED`, held out) and the equivalent ``command``."""
    import shlex

    import agents
    from agents.persistence import MODEL_FILE
    from agents.report import BASELINE_NAMES
    from scole_gym.controller_options import TRAINING_ONLY_OPTIONS

    hp = s.hp
    base = hp["residual"]["base"]
    label = s.algo + (f" + {base}" if base else "")
    agent = agents.load(s.out)
    controllers, paths = [(label, agent)], [s.out]
    best_dir = os.path.join(s.out, "best")
    if os.path.exists(os.path.join(best_dir, MODEL_FILE)):
        best = agents.load(best_dir)
        if best.num_timesteps != agent.num_timesteps:
            controllers.append((f"{label} (best evaluation, {best.num_timesteps} steps)", best))
            paths.append(best_dir)
    baselines = ()
    if with_baselines:
        baselines = tuple(([base] if base else []) + [b for b in BASELINE_NAMES if b != base])
    dropped = {k: v for k, v in hp["env_kwargs"].items() if k in TRAINING_ONLY_OPTIONS}
    common = {k: v for k, v in hp["env_kwargs"].items()
              if k not in CONTROLLER_OPTIONS + TRAINING_ONLY_OPTIONS and k != "terminate_on_settle"}
    if episodes is None:
        episodes = max(FINAL_EPISODES, int(hp["eval"]["episodes"]))
    episodes = int(episodes)
    cmd = ["python", "evaluate.py", "--env", s.env_id, "--controllers", ",".join(list(baselines) + paths),
           "--episodes", str(episodes), "--seed", str(FINAL_SEED)]
    if common:
        cmd += ["--env-kwargs", json.dumps(common, sort_keys=True)]
    return {"controllers": controllers, "baselines": baselines, "base": base if with_baselines else None,
            "env_kwargs": common, "dropped": dropped, "episodes": episodes, "seed": FINAL_SEED, "command": shlex.join(cmd)}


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


def report(s, args, verbose=1):
    """Step 3: the final evaluation of the saved agent, its base and the other baselines as
    :func:`final_evaluation_plan` describes it, written to ``evaluation.md`` / ``evaluation.csv``
    with the seeds, the options and the command stated above the table and the paired
    comparison with the base (:func:`paired_lines`) below it, and the plots.  Returns ``(rows,
    table, agent)``."""
    from agents.report import compare, markdown_table, plot_learning_curve, plot_pointing, write_csv
    from scole_gym.reporting import PAIRED_RULE

    plan = final_evaluation_plan(s, with_baselines=not args.no_baselines, episodes=getattr(args, "final_episodes", None))
    try:
        rows = compare(plan["controllers"], s.env_id, plan["env_kwargs"], episodes=plan["episodes"], seed=plan["seed"],
                       baselines=plan["baselines"], progress=False)
    except ValueError as exc:
        _fail(f"the final evaluation cannot run: {exc}")
    n, seed = plan["episodes"], plan["seed"]
    seeds = f"seed {seed}" if n == 1 else f"seeds {seed}..{seed + n - 1}"
    title = (f"{s.algo.upper()} agent ({s.model.num_timesteps} steps){'' if args.no_baselines else ' vs baselines'} on {s.env_id}, "
             f"{n} episode(s) per controller ({seeds})")
    dropped = (f"; the training-only options {json.dumps(plan['dropped'], sort_keys=True)} are left out"
               if plan["dropped"] else "")
    lines = [
        f"Final evaluation on the distribution the agent trained for: {n} held-out episode(s) ({seeds}; the periodic "
        f"evaluations of eval_log.csv, which pick best/, use {s.hp['eval']['episodes']} episode(s) from seed {s.hp['eval']['seed']} on), "
        f"fixed-length records (terminate_on_settle=False), every controller on the training env's options "
        f"{json.dumps(plan['env_kwargs'], sort_keys=True)} plus the options it needs{dropped}; "
        f"the same as `{plan['command']}`. Env options per controller:",
        "",
    ]
    for name, res, _ in rows:
        if res is not None:
            opts = {k: v for k, v in res.env_kwargs.items() if k != "terminate_on_settle"}
            lines.append(f"- {name}: {json.dumps(opts, sort_keys=True, default=str)}")
    pairs = paired_lines(rows, plan["base"])
    verdict = ""
    if pairs:
        verdict = ("\n**Against its base, episode by episode:**\n\n" + "\n".join(f"- {line}" for _, _, line in pairs)
                   + f"\n\nRule: {PAIRED_RULE}.\n")
        if s.hp["residual"].get("base_kwargs"):
            verdict += (f"\n(The {plan['base']} row is the default {plan['base']}; the agent's base has the base_kwargs "
                        f"{json.dumps(s.hp['residual']['base_kwargs'], sort_keys=True)}.)\n")
    elif s.hp["residual"]["base"] and args.no_baselines:
        verdict = f"\n(--no-baselines: its base, {s.hp['residual']['base']}, is not flown; no paired comparison.)\n"
    table = f"**{title}**\n\n" + "\n".join(lines) + "\n\n" + markdown_table(rows) + verdict
    with open(os.path.join(s.out, "evaluation.md"), "w") as f:
        f.write(table)
    write_csv(rows, os.path.join(s.out, "evaluation.csv"))
    if verbose:
        print(table)
    if not args.no_plots:
        plot_pointing(rows, os.path.join(s.out, "pointing_error.png"), title=f"{s.env_id} {s.hp['env_kwargs'].get('maneuver', '')}")
        refs = {name: res.summary for name, res, _ in rows[1:] if res is not None and name in ("tracking-lqr", "lqr")}
        plot_learning_curve(os.path.join(s.out, "eval_log.csv"), os.path.join(s.out, "learning_curve.png"), refs)
    s.paired = pairs
    return rows, table, plan["controllers"][0][1]


def run(argv=None, callbacks=None):
    """Everything ``python train.py ARGS`` does (see the module docstring): build or resume,
    train, report; returns a dict.  A user error prints the usage and the message, as
    ``parser.error`` does, and raises :class:`UsageExit` (status 2)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    verbose = int(args.verbose)
    import torch

    torch.set_num_threads(1)
    from agents.hyperparams import resolve_env_id

    try:
        _check_numbers(args)
        if args.env is not None:
            try:
                args.env = resolve_env_id(args.env)
            except ValueError as exc:
                _fail(f"--env: {exc}")
        s = resume(args, verbose) if args.resume else build(args, verbose)
        sps, history = train(s, args, callbacks, verbose)
        rows, table, agent = report(s, args, verbose)
    except UserError as exc:
        parser.print_usage(sys.stderr)
        err = UsageExit(str(exc))
        print(err, file=sys.stderr)
        raise err from None
    s.venv.close()
    return {
        "out": s.out, "model": s.model, "agent": agent, "num_timesteps": int(s.model.num_timesteps), "steps_per_s": sps,
        "rows": rows, "table": table, "paired": getattr(s, "paired", []), "eval_history": history, "hyperparams": s.hp,
        "config": s.cfg,
    }


def _terminate_as_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv=None):
    # SIGTERM (a scheduler, `kill`, a container stop) interrupts like Ctrl-C: the run saves a
    # checkpoint and model.zip before it exits (a background job ignores SIGINT)
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        run(argv)
    except KeyboardInterrupt:
        sys.exit(130)
    except Exception as exc:
        from agents.persistence import AgentFileError

        if isinstance(exc, AgentFileError):
            sys.exit(f"train.py: error: {exc}")
        raise


if __name__ == "__main__":
    main()
