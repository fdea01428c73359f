"""Seed and hyperparameter sweeps of ``train.py`` on Ray Tune, on one machine or a Ray cluster.

    python sweep.py sweeps/orbit_ppo_seeds.yaml                   # a local Ray instance on every core
    python sweep.py sweeps/orbit_ppo_seeds.yaml --num-cpus 2      # ... on two of them
    python sweep.py sweeps/orbit_ppo_seeds.yaml --resume          # continue an interrupted sweep
    python sweep.py sweeps/orbit_ppo_seeds.yaml --address HEAD:6379 --storage /mnt/nfs/sweeps

Every trial is one training run (:func:`agents.training.train_run`, what ``python train.py``
does) in its own run directory, with its own seed, the sweep's budget and the trial's
hyperparameters; the sweep ranks the trials by the evaluator's metric the description names.
This script parses the command line; the sweep is the package :mod:`agents.sweeps` (the
description, the Tune driver, the results).  ``sweep.run("sweeps/FILE.yaml", out=...)``
(:func:`agents.sweeps.run`) does what ``python sweep.py`` does.
The description's schema, the ranking, the outputs and ``--resume``: ``docs/training.md``; Ray
clusters and shared storage: README, "Scaling out with Ray".
"""

from __future__ import annotations

import argparse
import sys

from agents.sweeps import run
from scole_gym.validation import UserError

__all__ = ["build_parser", "main", "run"]


def build_parser():
    ap = argparse.ArgumentParser(prog="python sweep.py", description=__doc__.splitlines()[0],
                                 epilog="The description's schema, outputs and resume: docs/training.md.")
    ap.add_argument("sweep", metavar="FILE.yaml", help="the sweep description (e.g. sweeps/orbit_ppo_seeds.yaml)")
    ap.add_argument("--out", default=None, help="sweep directory (default runs/sweeps/<file name>)")
    ap.add_argument("--resume", action="store_true", help="continue the sweep in --out: finished trials are not run again")
    ap.add_argument("--overwrite", action="store_true", help="delete the sweep in --out and start over")
    ap.add_argument("--retry-errored", action="store_true", help="with --resume: run the failed trials again, from scratch")
    ap.add_argument("--address", default=None, help="attach to a running Ray cluster (HOST:PORT, or auto) instead of a local instance")
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray instance (default: every core)")
    ap.add_argument("--storage", default=None,
                    help="Ray storage shared by every node: a path or a URI like s3://bucket/dir (default: the --out directory)")
    ap.add_argument("--verbose", type=int, default=1, choices=(0, 1, 2),
                    help="0: quiet, 1: a line per trial and the table (default), 2: also Ray's tables and the trials' output")
    return ap


def main(argv=None, train_callbacks=()):
    """``python sweep.py``: exit status 0 when every trial ran (failed ones are in the table),
    1 if none succeeded, 130 when the sweep was interrupted (continue it with ``--resume``).
    ``train_callbacks``: SB3 callbacks added to every trial's training (:func:`agents.sweeps.run`).
    A sweep that cannot run (a :class:`scole_gym.validation.UserError`) exits with status 1 and
    ``sweep.py: error: ...`` on stderr."""
    args = build_parser().parse_args(argv)
    try:
        if args.retry_errored and not args.resume:
            raise UserError("--retry-errored needs --resume")
        if args.num_cpus is not None and args.address is not None:
            raise UserError("--num-cpus is for a local Ray instance; a cluster has its own CPUs (drop --address or --num-cpus)")
        res = run(args.sweep, out=args.out, resume=args.resume, overwrite=args.overwrite, retry_errored=args.retry_errored,
                  address=args.address, num_cpus=args.num_cpus, storage=args.storage, verbose=args.verbose, train_callbacks=train_callbacks)
    except UserError as exc:
        raise SystemExit(f"sweep.py: error: {exc}") from None
    except KeyboardInterrupt:
        return 130
    if not res["complete"]:
        return 130
    return 0 if res["best"] is not None else 1


if __name__ == "__main__":
    sys.exit(main())
