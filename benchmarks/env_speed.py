"""Environment throughput: single env through gymnasium.make (vs Pendulum-v1 in the same run),
the batched env, the nonlinear dynamics, the frames per second of ``render()`` and the time of a
single env's ``reset()``.

    python benchmarks/env_speed.py [--steps 20000] [--num-envs 1024] [--repeats 3]

The single environments are timed in interleaved rounds (Pendulum-v1, then each SCOLE env, in
chunks of ``--chunk`` steps, ``--rounds`` times), so that a disturbance of the shared machine
hits them alike; each figure is the best round, and the ratio to Pendulum-v1 is also given as
the median over rounds of the per-round ratio.  The batched and nonlinear figures are the best
of ``--repeats`` timed runs.  A benchmark script, not a test (its figures: ``docs/performance.md``).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import gymnasium as gym
import numpy as np

import scole_gym  # noqa: F401


REPEATS = 3
SINGLE_IDS = ("Pendulum-v1", "scole_gym/OrbitSlew-v0", "scole_gym/LabSlew-v0")


def _run(env, a, steps):
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()
    return steps / (time.perf_counter() - t0)


def single(env_id, steps, **kw):
    env = gym.make(env_id, **kw)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, env.action_space.dtype)
    return max(_run(env, a, steps) for _ in range(REPEATS))


def interleaved(chunk, rounds, **kw):
    """steps/s of each of SINGLE_IDS per round (lists), timed in alternation."""
    envs = {}
    for env_id in SINGLE_IDS:
        env = gym.make(env_id, **({} if env_id.startswith("Pendulum") else kw))
        env.reset(seed=0)
        envs[env_id] = (env, np.zeros(env.action_space.shape, env.action_space.dtype))
    rates = {env_id: [] for env_id in SINGLE_IDS}
    for _ in range(rounds):
        for env_id, (env, a) in envs.items():
            rates[env_id].append(_run(env, a, chunk))
    return rates


def frames(env_id, n=20, **kw):
    """Frames/s of ``render()`` (``render_mode="rgb_array"``), the best of ``n``, mid-slew."""
    env = gym.make(env_id, render_mode="rgb_array", **kw)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, env.action_space.dtype)
    for _ in range(20):
        env.step(a)
    best = math.inf
    for _ in range(n):
        env.step(a)
        t0 = time.perf_counter()
        env.render()
        best = min(best, time.perf_counter() - t0)
    return 1.0 / best


def reset_us(env_id, n=500, **kw):
    """Microseconds per ``reset()`` of the single env (``env.unwrapped``), the best of ``REPEATS``
    loops of ``n`` (``kw``, the SCOLE options, not given to Pendulum-v1)."""
    env = gym.make(env_id, **({} if env_id.startswith("Pendulum") else kw)).unwrapped
    env.reset(seed=0)
    best = math.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(n):
            env.reset()
        best = min(best, (time.perf_counter() - t0) / n)
    return 1e6 * best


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
    ap.add_argument("--steps", type=int, default=20000, help="steps per batched/nonlinear run (scaled down)")
    ap.add_argument("--chunk", type=int, default=2000, help="steps per single-env round")
    ap.add_argument("--rounds", type=int, default=20, help="interleaved single-env rounds")
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    global REPEATS
    REPEATS = max(1, args.repeats)
    rates = interleaved(args.chunk, args.rounds, n_modes=10)
    pend = rates["Pendulum-v1"]
    print("| environment | steps/s (best round) | / Pendulum-v1 (best) | / Pendulum-v1 (median round) |")
    print("|---|---:|---:|---:|")
    print(f"| Pendulum-v1 (gymnasium.make, default wrappers) | {max(pend):,.0f} | 1 | 1 |")
    for env_id in SINGLE_IDS[1:]:
        r = rates[env_id]
        med = statistics.median(x / p for x, p in zip(r, pend))
        print(f"| {env_id}, perturbation, 10 modes, gymnasium.make | {max(r):,.0f} | {max(r) / max(pend):.3f} | {med:.3f} |")
    for env_id in SINGLE_IDS[1:]:
        sps = batched(env_id, args.num_envs, max(20, args.steps // 200), n_modes=10)
        print(f"| {env_id}, perturbation, 10 modes, vector env x{args.num_envs} | {sps:,.0f} | | |")
    for env_id in SINGLE_IDS[1:]:
        sps = single(env_id, max(200, args.steps // 50), n_modes=10, dynamics="nonlinear")
        print(f"| {env_id}, nonlinear, 10 modes, gymnasium.make | {sps:,.0f} | | |")
    for env_id in SINGLE_IDS[1:]:
        print(f"| {env_id}, render() frames/s (rgb_array, 480 x 480) | {frames(env_id, n_modes=10):,.0f} | | |")
    for env_id in SINGLE_IDS:
        print(f"| {env_id}, reset(), us (not steps/s) | {reset_us(env_id, n_modes=10):,.1f} | | |")


if __name__ == "__main__":
    main()
