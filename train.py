"""Train a PPO or SAC agent on a SCOLE slew environment, then compare it with the baselines.

    python train.py                                    # residual PPO over TimeOptimal, OrbitSlew-v0
    python train.py --algo sac --timesteps 100000 --seed 1
    python train.py --env LabSlew-v0 --env-kwargs '{"maneuver": "roll20", "n_modes": 6}'
    python train.py --hyperparams agents/hyperparams/pure/OrbitSlew-v0_ppo.yml   # a pure policy, no base
    python train.py --resume                           # continue runs/OrbitSlew-v0_ppo_0

The hyperparameters come from ``agents/hyperparams/<EnvName>_<algo>.yml`` (or ``--hyperparams``),
with the command-line overrides applied; the resolved set is saved in the run directory.  The
default agent is residual: its action is a correction, ``residual.scale`` (a fraction of the
actuator limits) at most, added to a stabilizing base controller (``--residual``).

``--out DIR`` (default ``runs/<EnvName>_<algo>_<seed>``) receives ``model.zip``,
``vecnormalize.pkl`` (observation/return normalization statistics), ``config.json`` (algorithm,
env id, env kwargs, residual base: what ``agents.load`` needs), ``hyperparams.yml``, ``tb/``
(TensorBoard), ``checkpoints/`` (atomic; ``latest.json`` names the last one and its step count),
``eval_log.csv`` (the periodic evaluations: the learning curve), ``train_log.csv`` (one row per
training session: steps, wall time, steps per second), ``evaluation.md`` / ``evaluation.csv``
(the final comparison with the baselines), ``best/`` (the model of the highest periodic
evaluation return so far, a loadable run directory; also in the table when it is not the final
one) and the plots ``pointing_error.png`` and ``learning_curve.png``.

``--no-baselines`` evaluates only the agent at the end (``evaluation.md`` / ``.csv`` then hold the
agent's rows alone): what ``sweep.py`` uses, since the baselines score the same in every trial.

``--timesteps`` is the total budget of the run: ``--resume`` trains until the model has seen that
many steps (so an interrupted run resumed with the same arguments completes its budget; pass a
larger ``--timesteps`` to train further).  Ctrl-C or SIGTERM saves a checkpoint (and ``model.zip``) first.

Programmatic use: ``train.run(argv)`` does everything ``python train.py`` does and returns a dict
(``out``, ``model``, ``num_timesteps``, ``steps_per_s``, ``rows``, ``table``); ``callbacks`` adds SB3
callbacks to the training.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

__all__ = ["build_parser", "main", "run"]

RESIDUAL_CHOICES = ("tracking-lqr", "time-optimal", "lqr", "bang-bang", "none")


def build_parser():
    ap = argparse.ArgumentParser(prog="python train.py", description=__doc__.splitlines()[0])
    ap.add_argument("--algo", choices=["ppo", "sac"], default=None, help="algorithm (default ppo, or the run's own with --resume)")
    ap.add_argument("--env", default=None, help="environment id (default scole_gym/OrbitSlew-v0; OrbitSlew-v0, LabSlew-v0, orbit, lab)")
    ap.add_argument("--env-kwargs", default=None, metavar="JSON", help="env keyword arguments, merged over the YAML's env_kwargs")
    ap.add_argument("--timesteps", type=float, default=None, help="total training budget in env steps (default: the YAML's n_timesteps)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: the YAML's n_envs)")
    ap.add_argument("--out", default=None, help="run directory (default runs/<EnvName>_<algo>_<seed>)")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    ap.add_argument("--overwrite", action="store_true", help="start a new run in an --out that already holds one")
    ap.add_argument("--eval-every", type=float, default=None, help="steps between evaluations (default: the YAML's eval.every)")
    ap.add_argument("--eval-episodes", type=int, default=None, help="episodes per evaluation (default: the YAML's eval.episodes)")
    ap.add_argument("--checkpoint-every", type=float, default=None, help="steps between checkpoints (default: the eval interval)")
    ap.add_argument("--residual", choices=RESIDUAL_CHOICES, default=None, help="base controller under the policy (none: a pure policy)")
    ap.add_argument("--residual-scale", type=float, default=None, help="residual authority, a fraction of the actuator limits")
    ap.add_argument("--hyperparams", default=None, metavar="YAML", help="hyperparameter file (default agents/hyperparams/<EnvName>_<algo>.yml)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    ap.add_argument("--no-plots", action="store_true", help="do not write the plots")
    ap.add_argument("--no-baselines", action="store_true", help="final evaluation of the agent only, without the baselines")
    ap.add_argument("--verbose", type=int, default=1, help="0: quiet, 1: evaluations and summary (default), 2: SB3 logs too")
    return ap


def _fail(msg):
    raise SystemExit(f"train.py: error: {msg}")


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


def _apply_overrides(hp, args, resumed, cfg=None):
    """Command-line overrides of a hyperparameter set (in place)."""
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
    return validate_hyperparams(hp, cfg["algo"] if cfg else args.algo)


def _write_run_files(out, algo, env_id, seed, hp):
    import yaml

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
        "note": (
            "agents.load(run_dir) acts on gym.make(env_id, **env_kwargs) (any terminate_on_settle); "
            "a residual agent rebuilds its base controller for those kwargs"
        ),
    }
    _write_text(os.path.join(out, CONFIG_FILE), json.dumps(cfg, indent=2) + "\n")
    _write_text(os.path.join(out, HYPERPARAMS_FILE), yaml.safe_dump({env_id: hp}, sort_keys=False))
    return cfg


def _read_run_hyperparams(out, cfg):
    import yaml

    from agents.hyperparams import validate_hyperparams
    from agents.persistence import HYPERPARAMS_FILE, CorruptFileError, MissingFileError

    path = os.path.join(out, HYPERPARAMS_FILE)
    if not os.path.isfile(path):
        raise MissingFileError(f"cannot resume: {path} does not exist", path)
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
        return validate_hyperparams(doc[cfg["env_id"]], cfg["algo"], source=path)
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise CorruptFileError(f"cannot resume: {path} is corrupt: {exc!r}", path) from exc


def run(argv=None, callbacks=None):
    """Everything ``python train.py ARGS`` does (see the module docstring); returns a dict."""
    args = build_parser().parse_args(argv)
    import torch

    torch.set_num_threads(1)

    from stable_baselines3.common.callbacks import CallbackList

    import agents
    from agents.callbacks import (
        CheckpointCallback,
        EvalCallback,
        SpeedCallback,
        append_csv,
    )
    from agents.hyperparams import env_name, load_hyperparams, resolve_env_id
    from agents.persistence import (
        MODEL_FILE,
        VECNORM_FILE,
        latest_checkpoint,
        load_model,
        load_vecnormalize,
        read_config,
        save_checkpoint,
        save_model_files,
    )
    from agents.report import (
        BASELINE_NAMES,
        compare,
        markdown_table,
        plot_learning_curve,
        plot_pointing,
        write_csv,
    )

    try:
        env_arg = resolve_env_id(args.env) if args.env is not None else None
    except ValueError as exc:
        _fail(str(exc))
    out = args.out or os.path.join("runs", f"{env_name(env_arg or 'scole_gym/OrbitSlew-v0')}_{args.algo or 'ppo'}_{args.seed}")
    verbose = int(args.verbose)

    if args.resume:
        cfg = read_config(out)
        if args.algo is not None and args.algo != cfg["algo"]:
            _fail(f"--algo {args.algo} but the run in {out} is {cfg['algo']}")
        if env_arg is not None and env_arg != cfg["env_id"]:
            _fail(f"--env {env_arg} but the run in {out} is on {cfg['env_id']}")
        algo, env_id, seed = cfg["algo"], cfg["env_id"], int(cfg.get("seed", args.seed))
        hp = _apply_overrides(_read_run_hyperparams(out, cfg), args, resumed=True, cfg=cfg)
        ck = latest_checkpoint(out)  # clear error if missing / corrupt index
        cfg = _write_run_files(out, algo, env_id, seed, hp)
        venv = agents.make_vec_env(env_id, hp, seed=seed + ck["num_timesteps"], normalize=False)
        if hp["normalize"]:
            if ck["vecnormalize"] is None:
                _fail(f"the checkpoint {ck['model']} has no normalization statistics but the run normalizes")
            venv = load_vecnormalize(ck["vecnormalize"], venv)
            venv.training = True
        model = load_model(ck["model"], algo, env=venv)
        if ck.get("replay_buffer") and hasattr(model, "load_replay_buffer"):
            from agents.persistence import CorruptFileError

            try:
                model.load_replay_buffer(ck["replay_buffer"])
            except Exception as exc:
                raise CorruptFileError(f"replay buffer {ck['replay_buffer']} is corrupt: {exc!r}", ck["replay_buffer"]) from exc
        model.tensorboard_log = os.path.join(out, "tb")
        model.set_random_seed(seed + ck["num_timesteps"])
        if verbose:
            print(f"resuming {out} from {ck['model']} at {model.num_timesteps} steps")
    else:
        algo = args.algo or "ppo"
        env_id = env_arg or "scole_gym/OrbitSlew-v0"
        seed = args.seed
        if _has_run(out) and not args.overwrite:
            _fail(f"{out} already holds a run; pass --resume to continue it, --overwrite to start over, or another --out")
        hp = load_hyperparams(env_id, algo, args.hyperparams)
        args.algo = algo
        hp = _apply_overrides(hp, args, resumed=False)
        os.makedirs(out, exist_ok=True)
        _clean_run_dir(out)
        cfg = _write_run_files(out, algo, env_id, seed, hp)
        venv = agents.make_vec_env(env_id, hp, seed=seed)
        model = agents.make_agent(algo, venv, hp, seed=seed, tensorboard_log=os.path.join(out, "tb"), verbose=1 if verbose >= 2 else 0)

    from agents.callbacks import _vecnormalize_of

    vecnorm = _vecnormalize_of(model)
    total = int(hp["n_timesteps"])
    remaining = total - int(model.num_timesteps)
    speed = SpeedCallback()
    ckpt = CheckpointCallback(out, hp["checkpoint_every"], save_replay_buffer=hp["save_replay_buffer"] and algo == "sac")
    eval_csv = os.path.join(out, "eval_log.csv")
    ev = hp["eval"]
    evalcb = EvalCallback(
        cfg, ev["every"], ev["episodes"], ev["seed"], csv_path=eval_csv,
        at_start=not os.path.exists(eval_csv), speed=speed, verbose=1 if verbose else 0, best_dir=os.path.join(out, "best"),
    )
    cbs = CallbackList([speed, ckpt, evalcb] + list(callbacks or []))
    if verbose:
        base = hp["residual"]["base"]
        kind = f"residual over {base} (scale {hp['residual']['scale']})" if base else "pure (no base controller)"
        print(
            f"{algo.upper()} on {env_id} {hp['env_kwargs']}, {kind}; {hp['n_envs']} env(s), "
            f"budget {total} steps ({max(remaining, 0)} to go); run dir {out}"
        )

    def _session_row(interrupted):
        return {
            "start_timesteps": speed.steps0, "end_timesteps": int(model.num_timesteps), "wall_s": round(speed.wall_s, 3),
            "steps_per_s": round(speed.steps_per_s, 2) if math.isfinite(speed.steps_per_s) else "", "interrupted": interrupted,
            "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
        }

    train_fields = ("start_timesteps", "end_timesteps", "wall_s", "steps_per_s", "interrupted", "finished_at")
    if remaining > 0:
        try:
            model.learn(
                total_timesteps=remaining, callback=cbs, tb_log_name=algo.upper(), reset_num_timesteps=not args.resume,
                progress_bar=not args.no_progress,
            )
        except KeyboardInterrupt:
            rec = save_checkpoint(out, model, vecnorm, save_replay_buffer=ckpt.save_replay_buffer)
            save_model_files(model, vecnorm, os.path.join(out, MODEL_FILE), os.path.join(out, VECNORM_FILE))
            append_csv(os.path.join(out, "train_log.csv"), train_fields, _session_row(True))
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
        append_csv(os.path.join(out, "train_log.csv"), train_fields, _session_row(False))
    elif verbose:
        print(f"nothing to train: the model has {model.num_timesteps} steps >= the budget {total}")
    save_model_files(model, vecnorm, os.path.join(out, MODEL_FILE), os.path.join(out, VECNORM_FILE) if vecnorm is not None else None)
    sps = speed.steps_per_s
    if verbose and remaining > 0:
        print(f"trained {speed.steps} steps in {speed.wall_s:.1f} s: {sps:.0f} steps/s (model at {model.num_timesteps} steps)")

    # ---- final evaluation of the saved agent against the baselines -------------------------
    agent = agents.load(out)
    label = f"{algo}" + (f" + {hp['residual']['base']}" if hp["residual"]["base"] else "")
    controllers = [(label, agent)]
    best_dir = os.path.join(out, "best")
    if os.path.exists(os.path.join(best_dir, MODEL_FILE)):
        best = agents.load(best_dir)
        if best.num_timesteps != agent.num_timesteps:
            controllers.append((f"{label} (best evaluation, {best.num_timesteps} steps)", best))
    rows = compare(controllers, env_id, hp["env_kwargs"], episodes=ev["episodes"], seed=ev["seed"],
                   baselines=() if args.no_baselines else BASELINE_NAMES, progress=False)
    title = f"{algo.upper()} agent ({model.num_timesteps} steps){'' if args.no_baselines else ' vs baselines'} on {env_id} {hp['env_kwargs']}, {ev['episodes']} episode(s) from seed {ev['seed']}"
    table = markdown_table(rows, title)
    with open(os.path.join(out, "evaluation.md"), "w") as f:
        f.write(table)
    write_csv(rows, os.path.join(out, "evaluation.csv"))
    if verbose:
        print(table)
    if not args.no_plots:
        plot_pointing(rows, os.path.join(out, "pointing_error.png"), title=f"{env_id} {hp['env_kwargs'].get('maneuver', '')}")
        refs = {name: res.summary for name, res, _ in rows[1:] if res is not None and name in ("tracking-lqr", "lqr")}
        plot_learning_curve(eval_csv, os.path.join(out, "learning_curve.png"), refs)
    venv.close()
    return {
        "out": out, "model": model, "agent": agent, "num_timesteps": int(model.num_timesteps), "steps_per_s": sps,
        "rows": rows, "table": table, "eval_history": evalcb.history, "hyperparams": hp, "config": cfg,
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
