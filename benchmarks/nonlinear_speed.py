"""Throughput of the nonlinear dynamics: the single env against the batched env (every copy in
one vectorized Lawson-RK4 call), measured in the same run.

    OMP_NUM_THREADS=1 python benchmarks/nonlinear_speed.py [--rounds 9] [--num-envs 256 1024] [--library]

For each env id (OrbitSlew-v0, LabSlew-v0; ``dynamics="nonlinear"``, 10 modes): the single env
through ``gymnasium.make`` (its default wrappers) and the vector env through ``gymnasium.make_vec(...,
vectorization_mode="vector_entry_point")`` at each ``--num-envs``, a zero action.  Each case runs
in a worker process of its own (one thread; so that no case's arrays sit in the cache of
another's), and the driver asks the workers for one round in turn (``--rounds`` times), so that
a disturbance of a shared machine hits them alike; one case runs at a time.  Each figure is the
best round's environment steps per second (all copies together); the speed-up is given for the
best rounds and as the median over rounds of the per-round ratio.  ``--library`` adds a case of
the batch on a maneuver library with randomized structures (each copy its own maneuver of 8
and its own structure of 4); ``--challenge TIER`` (issue 30's tiers, ``easy``, ``medium``, ``hard``)
a case of the batch at the largest ``--num-envs`` with the env option ``challenge=TIER`` (the
state observation; with ``--observation sensors`` the sensor one, every case), and its ratio to
the plain batch of the same size in the same run; ``--continuous``: every case but ``--library``'s on the continuous
distribution (``{"axis": "random", "angle_deg": [5, 30], "n": "continuous"}``, each copy its own
maneuver, drawn at each reset) instead of ``roll20``.  ``--profile N``: instead, where the batch's time goes: cProfile
over 50 steps of N copies of each env (the functions by their own time, and the integrator's
share of a step).  A benchmark script, not a test (its figures: ``docs/performance.md``).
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

IDS = ("scole_gym/OrbitSlew-v0", "scole_gym/LabSlew-v0")
LIBRARY = {"maneuver": {"axis": "random", "angle_deg": [5, 30], "n": 8, "seed": 0},
           "randomize": {"initial": 1.0, "stiffness": 0.05, "mass": 0.05, "n_variants": 4}}


WORKER = r"""
import json, sys, time
import gymnasium as gym
import numpy as np
import scole_gym  # noqa: F401
env_id, n, kw = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
if n == 0:  # the single env
    env = gym.make(env_id, dynamics="nonlinear", **kw)
    a = np.zeros(env.action_space.shape, env.action_space.dtype)
else:
    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", dynamics="nonlinear", **kw)
    a = np.zeros(env.action_space.shape, np.float32)
env.reset(seed=0)
for _ in range(3):
    env.step(a)
print("ready", flush=True)
for line in sys.stdin:
    steps = int(line)
    t0 = time.perf_counter()
    for _ in range(steps):
        out = env.step(a)
        if n == 0 and (out[2] or out[3]):
            env.reset()
    print(json.dumps(steps * max(n, 1) / (time.perf_counter() - t0)), flush=True)
"""


def _worker(env_id, n, kw):
    """A worker process stepping one case (n copies; 0: the single env), one round per request."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    p = subprocess.Popen([sys.executable, "-c", WORKER, env_id, str(n), json.dumps(kw)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, env=env)
    if p.stdout.readline().strip() != "ready":
        raise SystemExit(f"the worker for {env_id} x{n} did not start")
    return p


def _round(p, steps):
    p.stdin.write(f"{steps}\n")
    p.stdin.flush()
    return json.loads(p.stdout.readline())


def profile(env_id, n, n_modes, steps=50):
    """Print where a step of ``n`` copies goes (cProfile, the functions by their own time)."""
    import cProfile
    import pstats

    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", dynamics="nonlinear", n_modes=n_modes)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, np.float32)
    for _ in range(3):
        env.step(a)
    nb = env.task._nl_batch
    sim = env.task.sim
    du = np.zeros((n, 5))
    whole = integ = np.inf
    for _ in range(5):  # alternating rounds, the best of each: the step, and the integrator alone
        t0 = time.perf_counter()
        for _ in range(steps // 5):
            env.step(a)
        whole = min(whole, (time.perf_counter() - t0) / (steps // 5))
        x, k = sim.x.copy(), sim.k.copy()
        t0 = time.perf_counter()
        for _ in range(steps // 5):
            nb.step(du)
        integ = min(integ, (time.perf_counter() - t0) / (steps // 5))
        sim.x[...], sim.k[...] = x, k
    print(f"{env_id}, {n} copies: {whole * 1e3:.2f} ms per step, of which the integrator "
          f"{integ * 1e3:.2f} ms ({integ / whole:.0%})")
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(steps):
        env.step(a)
    pr.disable()
    pstats.Stats(pr).sort_stats("tottime").print_stats(12)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--num-envs", type=int, nargs="+", default=[256, 1024])
    ap.add_argument("--single-steps", type=int, default=600, help="single-env steps per round")
    ap.add_argument("--batch-steps", type=int, default=24, help="batched steps per round (each of every copy)")
    ap.add_argument("--n-modes", type=int, default=10)
    ap.add_argument("--library", action="store_true", help="add the batch on a maneuver library and randomized structures")
    ap.add_argument("--challenge", nargs="+", default=[], metavar="TIER", help="add the batch with each challenge tier")
    ap.add_argument("--observation", default="state", choices=["state", "sensors"])
    ap.add_argument("--continuous", action="store_true", help="every case on the continuous maneuver distribution")
    ap.add_argument("--ids", nargs="+", default=list(IDS))
    ap.add_argument("--profile", type=int, default=0, metavar="N", help="profile a batch of N copies instead")
    args = ap.parse_args()
    if args.profile:
        for env_id in args.ids:
            profile(env_id, args.profile, args.n_modes)
        return
    print("| environment | steps/s (best round) | / single env (best) | / single env (median round) |")
    print("|---|---:|---:|---:|")
    for env_id in args.ids:
        kw = {"n_modes": args.n_modes, "observation": args.observation}
        if args.continuous:
            kw["maneuver"] = {"axis": "random", "angle_deg": [5, 30], "n": "continuous"}
        cases = {"single": (_worker(env_id, 0, kw), args.single_steps)}
        for n in args.num_envs:
            cases[f"x{n}"] = (_worker(env_id, n, kw), args.batch_steps)
        if args.library:
            n = max(args.num_envs)
            cases[f"x{n}, library"] = (_worker(env_id, n, {**kw, **LIBRARY}), args.batch_steps)
        for tier in args.challenge:
            n = max(args.num_envs)
            cases[f"x{n}, challenge {tier}"] = (_worker(env_id, n, {**kw, "challenge": tier}), args.batch_steps)
        rates = {key: [] for key in cases}
        try:
            for _ in range(args.rounds):
                for key, (p, steps) in cases.items():
                    rates[key].append(_round(p, steps))
        finally:
            for p, _ in cases.values():
                p.stdin.close()
                p.wait()
        single = rates["single"]
        name = env_id.split("/")[-1]
        print(f"| {name}, nonlinear, {args.n_modes} modes, gymnasium.make | {max(single):,.0f} | 1 | 1 |")
        for key, r in rates.items():
            if key == "single":
                continue
            med = statistics.median(x / s for x, s in zip(r, single))
            what = f"vector env {key}" if "library" not in key else (f"vector env {key.split(',')[0]}, 8 maneuvers, "
                                                                     "4 randomized structures")
            if "challenge" in key:
                what = f"vector env {key}"
            rate = max(r)
            print(f"| {name}, nonlinear, {args.n_modes} modes, {what} | {rate:,.0f} | {rate / max(single):.1f} | {med:.1f} |")
        for tier in args.challenge:
            n = max(args.num_envs)
            r, plain = rates[f"x{n}, challenge {tier}"], rates[f"x{n}"]
            print(f"| {name}: challenge {tier} / plain batch x{n} | | {max(r) / max(plain):.2f} (best) | "
                  f"{statistics.median(x / y for x, y in zip(r, plain)):.2f} (median) |")


if __name__ == "__main__":
    main()
