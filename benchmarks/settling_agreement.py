"""The env's own settled flag against the evaluator's settling time, per controller and maneuver.

For each case, one fixed-length episode (seed 0) of :func:`scole_gym.evaluation.evaluate`: the
settling time (the pointing error stays within 0.02 deg from then on, to the end of the record),
the time the env's ``info["settled"]`` first came on, and their relative difference.  The
laboratory pitch90 takes about a minute per controller on the perturbation dynamics, which is
why it is here and not in tests/envs/test_settling.py (which covers roll20).

    python benchmarks/settling_agreement.py [--config lab] [--maneuvers roll20 pitch90]
        [--dynamics perturbation nonlinear] [--controllers lqr time-optimal]
"""

from __future__ import annotations

import argparse
import math
import time

from baselines import ENV_OPTIONS, make_baseline
from scole_gym.evaluation import evaluate


def agreement(config, maneuver, dynamics, name):
    """(settling time, env settle time, relative difference, wall s) of one episode."""
    kw = {"maneuver": maneuver, "dynamics": dynamics, **ENV_OPTIONS.get(name, {})}
    t0 = time.perf_counter()
    ep = evaluate(lambda env: make_baseline(name, env), config, env_kwargs=kw, progress=False).episodes[0]
    ts, te = ep["settling_time_s"], ep["env_settle_time_s"]
    rel = abs(te - ts) / ts if math.isfinite(ts) and math.isfinite(te) else (0.0 if ts == te else math.inf)
    return ts, te, rel, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", choices=["orbit", "lab"], default="lab")
    ap.add_argument("--maneuvers", nargs="+", default=["roll20", "pitch90"])
    ap.add_argument("--dynamics", nargs="+", default=["perturbation", "nonlinear"])
    ap.add_argument("--controllers", nargs="+", default=["lqr", "time-optimal"])
    args = ap.parse_args()
    print("| config | maneuver | dynamics | controller | settling time (s) | env settled at (s) | difference | wall (s) |")
    print("|---|---|---|---|---:|---:|---:|---:|")
    for man in args.maneuvers:
        for dyn in args.dynamics:
            for name in args.controllers:
                ts, te, rel, wall = agreement(args.config, man, dyn, name)
                print(f"| {args.config} | {man} | {dyn} | {name} | {ts:.2f} | {te:.2f} | {rel:.1%} | {wall:.0f} |", flush=True)


if __name__ == "__main__":
    main()
