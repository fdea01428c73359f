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
...) -- on both dynamics, the perturbation model and the
nonlinear plant (a block each, the training one first; ``--final-dynamics`` restricts it), on
``--final-episodes`` held-out episodes (default 20, from seed 5000), with its residual base beside
it on the same episodes, and per dynamics the paired difference of settling time (agent - base),
its standard error and a one-line verdict (it wins if mean + 2 SE < 0 and it settles every
episode its base settles); each block is what the ``python evaluate.py`` command stated above it
gives.  ``train.run(argv)`` does what
``python train.py`` does: it parses the arguments into :class:`agents.training.TrainOptions` and
calls :func:`agents.training.train_run` (the library function a sweep trial calls too).
The run directory's files, the budget and resuming: ``docs/training.md``.
"""

from __future__ import annotations

import argparse
import sys

from agents.config import OVERRIDES
from agents.training import (
    ALGOS, DEFAULT_ENV, FINAL_DYNAMICS, FINAL_EPISODES, FINAL_SEED, RESIDUAL_CHOICES, TrainOptions, UserError, train_run,
)
from agents.training_options import OVERRIDE_FIELDS

__all__ = ["FINAL_DYNAMICS", "FINAL_EPISODES", "FINAL_SEED", "UsageExit", "build_parser", "main", "options", "run"]


def number(text):
    """A step count of the command line (``--timesteps``, ...): a number, ``1e6`` too, as an int
    where it is whole (the check of :class:`agents.training.TrainOptions` names what is allowed)."""
    value = float(text)
    return int(value) if value.is_integer() else value


def build_parser():
    ap = argparse.ArgumentParser(prog="python train.py", description=__doc__.splitlines()[0])
    ap.add_argument("--algo", choices=ALGOS, default=None,
                    help="algorithm (default ars; with --hyperparams the _<algo> of the file's name, else ppo; "
                         "with --resume the run's own); ars needs the contrib extra")
    ap.add_argument("--env", default=None, help=f"environment id (default {DEFAULT_ENV}; OrbitSlew-v0, LabSlew-v0, orbit, lab)")
    ap.add_argument("--env-kwargs", default=None, metavar="JSON", help=OVERRIDES["env_kwargs"][1])
    ap.add_argument("--timesteps", type=number, default=None, help=OVERRIDES["timesteps"][1])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-envs", type=int, default=None,
                    help=OVERRIDES["n_envs"][1])
    ap.add_argument("--out", default=None, help="run directory (default runs/<EnvName>_<algo>_<seed>)")
    ap.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    ap.add_argument("--overwrite", action="store_true", help="start a new run in an --out that already holds one")
    ap.add_argument("--eval-every", type=number, default=None, help=OVERRIDES["eval_every"][1])
    ap.add_argument("--eval-episodes", type=int, default=None,
                    help=OVERRIDES["eval_episodes"][1])
    ap.add_argument("--final-episodes", type=int, default=None,
                    help=f"episodes of the final table, per controller, from seed {FINAL_SEED} (default {FINAL_EPISODES}, "
                         "or the YAML's eval.episodes if larger)")
    ap.add_argument("--final-dynamics", default=None, metavar="DYNAMICS",
                    help=f"dynamics of the final table, every controller on each: {', '.join(FINAL_DYNAMICS)}, or both "
                         f"comma-separated (default both: {','.join(FINAL_DYNAMICS)}, the training one first). The nonlinear "
                         "block takes about 5 times as long as the perturbation one: for the default agent, 20 episodes, "
                         "every baseline, 49 s against 9 s on one core)")
    ap.add_argument("--checkpoint-every", type=number, default=None, help=OVERRIDES["checkpoint_every"][1])
    ap.add_argument("--max-minutes", type=float, default=None, help=OVERRIDES["max_minutes"][1])
    ap.add_argument("--eval-env-kwargs", default=None, metavar="JSON", help=OVERRIDES["eval_env_kwargs"][1])
    ap.add_argument("--residual", choices=RESIDUAL_CHOICES, default=None, help=OVERRIDES["residual"][1])
    ap.add_argument("--residual-scale", type=float, default=None, help=OVERRIDES["residual_scale"][1])
    ap.add_argument("--hyperparams", default=None, metavar="YAML", help="hyperparameter file (default agents/hyperparams/<EnvName>_<algo>.yml)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    ap.add_argument("--no-plots", action="store_true", help="do not write the plots")
    ap.add_argument("--no-baselines", action="store_true",
                    help="final evaluation of the agent only, without the baselines (so without its base and the paired comparison)")
    ap.add_argument("--verbose", type=int, default=1, help="0: quiet, 1: evaluations and summary (default), 2: SB3 logs too")
    return ap


class UsageExit(SystemExit):
    """The ``SystemExit`` of a user error: exit status 2 (``code``), as ``parser.error`` gives;
    ``str()`` is the message, which :func:`run` has printed to stderr after the usage line."""

    def __init__(self, message):
        super().__init__(2)
        self.message = message

    def __str__(self):
        return f"python train.py: error: {self.message}"


def options(args):
    """The :class:`agents.training.TrainOptions` of parsed arguments (``--env-kwargs`` and
    ``--eval-env-kwargs`` parsed); a malformed one is a :class:`agents.training.UserError`."""
    from agents.hyperparams import parse_env_kwargs

    parsed = {}
    for name, flag in (("env_kwargs", "--env-kwargs"), ("eval_env_kwargs", "--eval-env-kwargs")):
        text = getattr(args, name)
        try:
            parsed[name] = None if text is None else parse_env_kwargs(text, flag)
        except ValueError as exc:
            raise UserError(str(exc)) from None
    overrides = {name: getattr(args, name) for name in OVERRIDE_FIELDS}  # (agents.config.OVERRIDES: their flags)
    return TrainOptions(
        **{**overrides, **parsed}, algo=args.algo, env=args.env, seed=args.seed, out=args.out, resume=args.resume,
        overwrite=args.overwrite, final_episodes=args.final_episodes, final_dynamics=args.final_dynamics,
        hyperparams=args.hyperparams, progress=not args.no_progress, plots=not args.no_plots, baselines=not args.no_baselines,
        verbose=int(args.verbose),
    )


def run(argv=None, callbacks=None):
    """Everything ``python train.py ARGS`` does (see the module docstring): returns
    :func:`agents.training.train_run`'s dict.  A user error prints the usage and the message, as
    ``parser.error`` does, and raises :class:`UsageExit` (status 2)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return train_run(options(args), callbacks)
    except UserError as exc:
        parser.print_usage(sys.stderr)
        err = UsageExit(str(exc))
        print(err, file=sys.stderr)
        raise err from None


def _terminate_as_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv=None):
    # SIGTERM (a scheduler, `kill`, a container stop) interrupts like Ctrl-C: the run saves a
    # checkpoint and model.zip before it exits (a background job ignores SIGINT)
    import signal
    import threading

    from agents.persistence import AgentFileError

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        run(argv)
    except KeyboardInterrupt:
        sys.exit(130)
    except AgentFileError as exc:
        sys.exit(f"train.py: error: {exc}")


if __name__ == "__main__":
    main()
