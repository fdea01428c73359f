"""The single env's speed in two source trees, in one run: a change's before and after.

    python benchmarks/env_speed_trees.py BEFORE_TREE AFTER_TREE [--chunk 2000] [--rounds 20] [--dynamics nonlinear] [--clock cpu]

Each tree (a checkout of this repository, for example ``git worktree add --detach /tmp/before
COMMIT``) runs in its own worker process with that tree first on ``sys.path``, so each imports
its own ``scole_gym``.  The driver asks the workers for one round in turn, so that a disturbance
of a shared machine hits both alike: a round steps Pendulum-v1 and the single orbit and laboratory
envs (``gymnasium.make``, default options or ``dynamics=`` the ``--dynamics`` given, zero action)
``--chunk`` steps each.  Reported per
tree and env: the best round's steps per second (by the wall clock, or with ``--clock cpu`` by the
worker's own CPU time, ``time.process_time``: on a machine that other jobs hold, the time it ran,
not the time it waited) and the median over rounds of the per-round ratio
to Pendulum-v1 in the same worker; and the after/before ratio of those medians.  A benchmark
script, not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

IDS = ("Pendulum-v1", "scole_gym/OrbitSlew-v0", "scole_gym/LabSlew-v0")

WORKER = r"""
import json, sys, time
import gymnasium as gym
import numpy as np
import scole_gym  # noqa: F401
assert scole_gym.__file__.startswith(sys.argv[1]), (scole_gym.__file__, sys.argv[1])
ids, kwargs = json.loads(sys.argv[2]), json.loads(sys.argv[3])
clock = time.process_time if sys.argv[4] == "cpu" else time.perf_counter
envs = {}
for i in ids:
    env = gym.make(i, **(kwargs if i.startswith("scole_gym/") else {}))
    env.reset(seed=0)
    envs[i] = (env, np.zeros(env.action_space.shape, env.action_space.dtype))
print("ready", flush=True)
for line in sys.stdin:
    steps = int(line)
    out = {}
    for i, (env, a) in envs.items():
        t0 = clock()
        for _ in range(steps):
            _, _, te, tr, _ = env.step(a)
            if te or tr:
                env.reset()
        out[i] = steps / (clock() - t0)
    print(json.dumps(out), flush=True)
"""


def _start(tree, kwargs, clock):
    tree = os.path.abspath(tree)
    if not os.path.isfile(os.path.join(tree, "scole_gym", "__init__.py")):
        raise SystemExit(f"{tree} is not a source tree of this repository (no scole_gym/__init__.py)")
    env = {**os.environ, "PYTHONPATH": tree, "OMP_NUM_THREADS": "1"}
    p = subprocess.Popen([sys.executable, "-c", WORKER, tree, json.dumps(IDS), json.dumps(kwargs), clock], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, env=env, cwd=tree)
    if p.stdout.readline().strip() != "ready":
        raise SystemExit(f"the worker for {tree} did not start")
    return p


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs=2, metavar="TREE", help="the before and after source trees")
    ap.add_argument("--chunk", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--dynamics", choices=("perturbation", "nonlinear"), default=None,
                    help="the scole envs' dynamics (default: the envs' default)")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="time the rounds by the wall clock or the CPU time")
    args = ap.parse_args(argv)
    if args.chunk < 1 or args.rounds < 1:
        ap.error(f"--chunk and --rounds must be >= 1, got {args.chunk} and {args.rounds}")
    kwargs = {} if args.dynamics is None else {"dynamics": args.dynamics}
    workers = [_start(t, kwargs, args.clock) for t in args.trees]
    rates = [{i: [] for i in IDS} for _ in workers]
    try:
        for _ in range(args.rounds):
            for p, r in zip(workers, rates):
                p.stdin.write(f"{args.chunk}\n")
                p.stdin.flush()
                for i, v in json.loads(p.stdout.readline()).items():
                    r[i].append(v)
    finally:
        for p in workers:
            p.stdin.close()
            p.wait()
    ratio = [{i: statistics.median(a / b for a, b in zip(r[i], r["Pendulum-v1"])) for i in IDS[1:]} for r in rates]
    lines = ["| env | before steps/s (best) | after steps/s (best) | before / Pendulum (median) | "
             "after / Pendulum (median) | after / before |", "|---|---:|---:|---:|---:|---:|"]
    for i in IDS:
        rel = (f"{ratio[0][i]:.3f} | {ratio[1][i]:.3f} | {ratio[1][i] / ratio[0][i]:.3f}" if i in ratio[0]
               else f"1 | 1 | {max(rates[1][i]) / max(rates[0][i]):.3f}")
        lines.append(f"| {i} | {max(rates[0][i]):,.0f} | {max(rates[1][i]):,.0f} | {rel} |")
    print(f"before: {os.path.abspath(args.trees[0])}\nafter: {os.path.abspath(args.trees[1])}\n"
          f"{args.rounds} interleaved rounds of {args.chunk} steps per env, options {kwargs}, {args.clock} clock\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
