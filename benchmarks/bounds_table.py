"""The lower bounds of every configuration and maneuver, with the time each took.

    python benchmarks/bounds_table.py [--n-modes 10] [--shuttle]

Rigid and flexible time-optimal times (``scole_gym.bounds``) for orbit and laboratory, roll20 and
pitch90, all actuators (and, with ``--shuttle``, the shuttle moments alone: the laboratory
pitch90 one searches every horizon up to 4 bang-bang times and takes minutes), at the
environments' default control intervals.  A benchmark script (its figures: ``docs/scole.md`` section 5).
"""

from __future__ import annotations

import argparse
import time

from scole_gym import bounds, make_model


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-modes", type=int, default=10)
    ap.add_argument("--shuttle", action="store_true", help="also the shuttle moments alone")
    args = ap.parse_args()
    acts = ("both", "shuttle") if args.shuttle else ("both",)
    print("| config | maneuver | actuators | rigid (s) | flexible (s) | free modes | time to compute (s) |")
    print("|---|---|---|---:|---:|---|---:|")
    for config in ("orbit", "lab"):
        model = make_model(config, n_modes=args.n_modes)
        dt = bounds.DEFAULT_CONTROL_DT[config]
        for maneuver in ("roll20", "pitch90"):
            for act in acts:
                t0 = time.perf_counter()
                rigid = bounds.rigid_min_time(model, maneuver, act, dt)
                flex = bounds.flexible_min_time(model, maneuver, act, dt)
                took = time.perf_counter() - t0
                print(f"| {config} | {maneuver} | {act} | {rigid:.3f} | {flex['min_time_s']:.3f} | "
                      f"{list(flex['free_modes'])} | {took:.1f} |", flush=True)


if __name__ == "__main__":
    main()
