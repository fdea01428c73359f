"""Throughput of the batched perturbation env over whole episodes: one maneuver, per-copy
maneuvers from a library, and copies that end and reset at different steps (autoreset).

    OMP_NUM_THREADS=1 python benchmarks/batched_speed.py [--config orbit] [--num-envs 1024] [--rounds 3]
    OMP_NUM_THREADS=1 python benchmarks/batched_speed.py --trees BEFORE_TREE AFTER_TREE   # a change's before and after
    OMP_NUM_THREADS=1 python benchmarks/batched_speed.py --challenges medium [--observation sensors]

Each case steps the native vector env (``gymnasium.make_vec(..., vectorization_mode=
"vector_entry_point")``, NEXT_STEP autoreset) for ``--records`` whole records (``max_episode_steps``
of the env, 1,060 steps for the orbit's ``roll20``) after a warm-up, and the cases are timed in
interleaved rounds in one run, so that a disturbance of a shared machine hits them alike; a
figure is the median round, with the best beside it, and each ratio to the one-maneuver case is
the median of the per-round ratios.  The cases:

* ``one maneuver``: ``roll20``, zero actions (every copy in lockstep);
* ``library of 32``: ``{"axis": "random", "angle_deg": [5, 30]}`` (the default library), zero
  actions: each copy on its own maneuver, in lockstep;
* ``resets``: ``roll20`` (and the library), random actions: a push of each copy's own (uniform
  in [-1, 1] on every actuator, drawn once) plus uniform noise of 0.2, which make the copies
  diverge and reset, each after its own time, as copies of a training batch end and reset at
  steps of their own (the warm-up of two records spreads their phases; ``resets/step`` gives
  how many reset);
* with ``--challenges TIER,...``: for each tier, the two one-maneuver cases (zero actions, and
  pushed with resets) with the env option ``challenge=TIER`` (issue 30: a tier's cost beside the
  plain env's, in the same run; ``--observation sensors`` gives every case the sensor
  observation, on which a tier's sensing challenges act).  Not on the library: the medium and
  hard tiers' structural uncertainty needs every structure's maps of every maneuver (medium: 40
  structures, each of the 32 maneuvers), more than this machine's memory.

With ``--trees``, each source tree (a checkout of this repository, for example ``git worktree
add --detach /tmp/before COMMIT``) runs the cases in a worker process of its own with that tree
on ``sys.path``, and the driver asks the workers for one round in turn: both trees in one run,
in alternation, each case's after / before the median of the per-round ratios.

A benchmark script, not a test (its figures: ``docs/performance.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np

import scole_gym  # noqa: F401

ENV_IDS = {"orbit": "scole_gym/OrbitSlew-v0", "lab": "scole_gym/LabSlew-v0"}
LIBRARY = {"axis": "random", "angle_deg": [5, 30]}
LAB_LIBRARY = {"axis": "random", "angle_deg": [5, 20]}


class Case:
    """One timed case: its env, its actions and its record length."""

    def __init__(self, name, env_id, num_envs, random_actions, seed=0, **kw):
        self.name = name
        self.challenge = kw.get("challenge")
        self.env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw)
        self.env.reset(seed=seed)
        self.steps = int(self.env.unwrapped.max_episode_steps)
        self.num_envs = num_envs
        shape = self.env.action_space.shape
        self.rng = np.random.default_rng(seed)
        self.random = random_actions
        self.zero = np.zeros(shape, np.float32)
        #: each copy's own push (the reset cases): the copies diverge, each after its own time
        self.bias = self.rng.uniform(-1.0, 1.0, shape).astype(np.float32)
        self.resets = 0

    def actions(self, n):
        if not self.random:
            return [self.zero] * n
        noise = self.rng.uniform(-0.2, 0.2, (n,) + self.zero.shape).astype(np.float32)
        return list(np.clip(self.bias + noise, -1.0, 1.0))

    def run(self, n):
        """steps/s over ``n`` batch steps (the actions drawn before the clock starts)."""
        acts = self.actions(n)
        step = self.env.step
        done = 0
        t0 = time.perf_counter()
        for a in acts:
            _, _, te, tr, _ = step(a)
            done += int(np.count_nonzero(te | tr))
        dt = time.perf_counter() - t0
        self.resets = done / n
        return n * self.num_envs / dt


def bare_matmul_rows_per_s(num_envs, n_in=32, n_out=26, reps=2000):
    """Rows per second of a bare ``numpy.matmul`` of (num_envs x n_in) by (n_in x n_out), the
    orbit's state map (10 modes): the machine's pace at the step's one product, best of 3."""
    rng = np.random.default_rng(0)
    a, m = rng.standard_normal((num_envs, n_in)), rng.standard_normal((n_in, n_out))
    out = np.empty((num_envs, n_out))
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(reps):
            np.matmul(a, m, out=out)
        best = max(best, reps * num_envs / (time.perf_counter() - t0))
    return best


def make_cases(config, num_envs, n_modes, challenges=(), observation="state"):
    env_id = ENV_IDS[config]
    lib = LIBRARY if config == "orbit" else LAB_LIBRARY
    kw = dict(n_modes=n_modes, observation=observation)
    cases = [
        Case("one maneuver (roll20), zero actions", env_id, num_envs, False, **kw),
        Case("library of 32, zero actions", env_id, num_envs, False, maneuver=lib, **kw),
        Case("one maneuver (roll20), pushed, resets", env_id, num_envs, True, **kw),
        Case("library of 32, pushed, resets", env_id, num_envs, True, maneuver=lib, **kw),
    ]
    for tier in challenges:
        cases += [
            Case(f"one maneuver (roll20), zero actions, challenge {tier}", env_id, num_envs, False, challenge=tier, **kw),
            Case(f"one maneuver (roll20), pushed, resets, challenge {tier}", env_id, num_envs, True, challenge=tier, **kw),
        ]
    return cases


def warm_up(cases):
    for c in cases:  # the zero-action cases a few steps, the reset cases two records, a challenge's
        # zero-action case one record (the structures of its drift, made when first flown, all made)
        c.run(2 * c.steps if c.random else c.steps + 20 if c.challenge else 20)


def one_round(cases, records):
    """``{case name: (steps/s, resets per step, steps)}`` of one round of every case."""
    out = {}
    for c in cases:
        n = max(1, int(round(records * c.steps)))
        out[c.name] = (c.run(n), c.resets, n)
    return out


def _worker(args):
    """The worker of ``--trees``: the cases of this process's tree, one round per input line."""
    import scole_gym as sg

    tree = os.path.abspath(args.worker_tree)
    if not os.path.abspath(sg.__file__).startswith(tree):
        raise SystemExit(f"the worker imported {sg.__file__}, not the tree {tree}")
    cases = make_cases(args.config, args.num_envs, args.n_modes, _challenges(args), args.observation)
    warm_up(cases)
    print("ready", flush=True)
    for _ in sys.stdin:
        print(json.dumps(one_round(cases, args.records)), flush=True)


def _start(tree, args):
    tree = os.path.abspath(tree)
    if not os.path.isfile(os.path.join(tree, "scole_gym", "__init__.py")):
        raise SystemExit(f"{tree} is not a source tree of this repository (no scole_gym/__init__.py)")
    env = {**os.environ, "PYTHONPATH": tree, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, os.path.abspath(__file__), "--worker-tree", tree, "--config", args.config,
           "--num-envs", str(args.num_envs), "--n-modes", str(args.n_modes), "--records", str(args.records),
           "--observation", args.observation] + (["--challenges", args.challenges] if args.challenges else [])
    p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env, cwd=tree)
    if p.stdout.readline().strip() != "ready":
        raise SystemExit(f"the worker for {tree} did not start")
    return p


def _trees(args):
    workers = [_start(t, args) for t in args.trees]
    rounds = [[], []]
    try:
        for _ in range(args.rounds):
            for p, r in zip(workers, rounds):
                p.stdin.write("round\n")
                p.stdin.flush()
                r.append(json.loads(p.stdout.readline()))
    finally:
        for p in workers:
            p.stdin.close()
            p.wait()
    names = list(rounds[0][0])
    print(f"before: {os.path.abspath(args.trees[0])}\nafter: {os.path.abspath(args.trees[1])}\n"
          f"{ENV_IDS[args.config]}, {args.n_modes} modes, {args.num_envs} copies, {args.rounds} interleaved rounds of "
          f"{args.records:g} record(s) per case; a bare numpy.matmul of ({args.num_envs} x 32) by (32 x 26) on this core: "
          f"{bare_matmul_rows_per_s(args.num_envs) / 1e6:.1f} M rows/s\n")
    print("| case | before: steps/s (median round) | after: steps/s (median round) | after / before (median of rounds) "
          "| before / one maneuver | after / one maneuver |")
    print("|---|---:|---:|---:|---:|---:|")
    for name in names:
        b = [r[name][0] for r in rounds[0]]
        a = [r[name][0] for r in rounds[1]]
        b1 = [r[names[0]][0] for r in rounds[0]]
        a1 = [r[names[0]][0] for r in rounds[1]]
        print(f"| {name} | {statistics.median(b):,.0f} | {statistics.median(a):,.0f} | "
              f"{statistics.median(x / y for x, y in zip(a, b)):.2f} | {statistics.median(x / y for x, y in zip(b, b1)):.2f} | "
              f"{statistics.median(x / y for x, y in zip(a, a1)):.2f} |")


def _challenges(args):
    """The tiers of ``--challenges`` (a ValueError naming a bad one)."""
    from scole_gym.envs.challenge import TIERS
    from scole_gym.validation import check_choice

    tiers = [t for t in args.challenges.split(",") if t]
    for t in tiers:
        check_choice("--challenges", t, tuple(TIERS))
    return tiers


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", choices=sorted(ENV_IDS), default="orbit")
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--records", type=float, default=1.0, help="whole records per round")
    ap.add_argument("--n-modes", type=int, default=10)
    ap.add_argument("--observation", choices=["state", "sensors"], default="state", help="every case's observation")
    ap.add_argument("--challenges", default="", help="tiers (comma-separated) whose cases to add: each the one-maneuver "
                    "case and the library's reset case with the env option challenge=TIER")
    ap.add_argument("--trees", nargs=2, metavar="TREE", help="run the before and after source trees in alternation")
    ap.add_argument("--worker-tree", help=argparse.SUPPRESS)
    args = ap.parse_args()
    _challenges(args)
    if args.worker_tree:
        return _worker(args)
    if args.trees:
        return _trees(args)
    cases = make_cases(args.config, args.num_envs, args.n_modes, _challenges(args), args.observation)
    warm_up(cases)
    rounds = [one_round(cases, args.records) for _ in range(args.rounds)]
    names = [c.name for c in cases]
    base = [r[names[0]][0] for r in rounds]
    print(f"{ENV_IDS[args.config]}, observation={args.observation!r}, {args.n_modes} modes, {args.num_envs} copies, {args.rounds} rounds of "
          f"{args.records:g} record(s); a bare numpy.matmul of ({args.num_envs} x 32) by (32 x 26) on this core: "
          f"{bare_matmul_rows_per_s(args.num_envs) / 1e6:.1f} M rows/s")
    print("| case | steps per round | steps/s (median round) | best round | / one maneuver (median of rounds) | resets/step |")
    print("|---|---:|---:|---:|---:|---:|")
    for name in names:
        r = [x[name][0] for x in rounds]
        ratio = statistics.median(x / b for x, b in zip(r, base))
        print(f"| {name} | {rounds[0][name][2]:,} | {statistics.median(r):,.0f} | {max(r):,.0f} | {ratio:.2f} | "
              f"{statistics.median(x[name][1] for x in rounds):.1f} |")


if __name__ == "__main__":
    main()
