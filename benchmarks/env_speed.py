"""Environment throughput: single env through gymnasium.make (vs Pendulum-v1 in the same run),
the batched env, and the nonlinear dynamics.  Each figure is the best of ``--repeats`` timed
runs (the machine is shared; the best run is the least disturbed one).

    python benchmarks/env_speed.py [--steps 20000] [--num-envs 1024] [--repeats 3]

A benchmark script (its figures go in the closing notes), not a test.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import scole_gym  # noqa: F401


REPEATS = 3


def single(env_id, steps, **kw):
    env = gym.make(env_id, **kw)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, env.action_space.dtype)
    best = 0.0
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, te, tr, _ = env.step(a)
            if te or tr:
                env.reset()
        best = max(best, steps / (time.perf_counter() - t0))
    return best


def batched(env_id, num_envs, steps, **kw):
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, np.float32)
    for _ in range(5):
        env.step(a)
    best = 0.0
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(a)
        best = max(best, steps * num_envs / (time.perf_counter() - t0))
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    global REPEATS
    REPEATS = max(1, args.repeats)
    print("| environment | steps/s |")
    print("|---|---|")
    print(f"| Pendulum-v1 (gymnasium.make, default wrappers) | {single('Pendulum-v1', args.steps):,.0f} |")
    for env_id in ("scole_gym/OrbitSlew-v0", "scole_gym/LabSlew-v0"):
        print(f"| {env_id}, perturbation, 10 modes, gymnasium.make | {single(env_id, args.steps, n_modes=10):,.0f} |")
    for env_id in ("scole_gym/OrbitSlew-v0", "scole_gym/LabSlew-v0"):
        sps = batched(env_id, args.num_envs, max(20, args.steps // 200), n_modes=10)
        print(f"| {env_id}, perturbation, 10 modes, vector env x{args.num_envs} | {sps:,.0f} |")
    for env_id in ("scole_gym/OrbitSlew-v0", "scole_gym/LabSlew-v0"):
        sps = single(env_id, max(200, args.steps // 50), n_modes=10, dynamics="nonlinear")
        print(f"| {env_id}, nonlinear, 10 modes, gymnasium.make | {sps:,.0f} |")


if __name__ == "__main__":
    main()
