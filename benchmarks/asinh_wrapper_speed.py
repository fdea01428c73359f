"""The single orbit env's speed through gymnasium.make, plain (linear units) and under
scole_gym.wrappers.AsinhObservation (the learners' default observation), beside Pendulum-v1:
interleaved rounds of 2,000 zero-action steps each, the best round of each and its ratio to
Pendulum-v1's best (docs/performance.md).

    OMP_NUM_THREADS=1 python benchmarks/asinh_wrapper_speed.py [--rounds 15]
"""

import argparse
import time

import gymnasium as gym
import numpy as np

import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.wrappers import AsinhObservation


def best_rates(rounds, steps=2000):
    """The best round's steps/s of each env (a dict)."""
    envs = {"OrbitSlew-v0 (linear units)": gym.make("scole_gym/OrbitSlew-v0"),
            "AsinhObservation(OrbitSlew-v0)": AsinhObservation(gym.make("scole_gym/OrbitSlew-v0")),
            "Pendulum-v1": gym.make("Pendulum-v1")}
    best = dict.fromkeys(envs, 0.0)
    for _ in range(rounds):
        for name, env in envs.items():
            env.reset(seed=0)
            a = np.zeros(env.action_space.shape, np.float32)
            t = time.perf_counter()
            for _ in range(steps):
                _, _, terminated, truncated, _ = env.step(a)
                if terminated or truncated:
                    env.reset()
            best[name] = max(best[name], steps / (time.perf_counter() - t))
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=15)
    best = best_rates(ap.parse_args(argv).rounds)
    print("| env | steps/s (best round) | / Pendulum-v1 |\n|---|---:|---:|")
    for name, rate in best.items():
        print(f"| {name} | {rate:,.0f} | {rate / best['Pendulum-v1']:.2f} |")


if __name__ == "__main__":
    main()
