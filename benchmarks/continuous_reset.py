"""A continuous maneuver distribution (``"n": "continuous"``, nonlinear dynamics): the reset's cost
per copy, against the library of 32 and one fixed maneuver, and the memory of a copy's slot.

    python benchmarks/continuous_reset.py [--config orbit] [--n-modes 10] [--num-envs 256]
        [--resets 200] [--rounds 5]

* construction: the env made from nothing (the longest slew's search over axes, then the tables);
* single env: ``reset(seed=s)`` with a new seed each time, best of ``--rounds`` rounds of
  ``--resets`` (each continuous reset makes the drawn maneuver's tables and the fast step's rows);
* batch: ``task.reset`` of k copies of a vector env of ``--num-envs`` (k = 1, 16 and all of them),
  the cost per copy reset, best of ``--rounds``;
* memory: the bytes of a slot's per-step tables (the task's, and its problem's own copy).

A benchmark script, not a test; its figures: ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from gymnasium.utils import seeding

import scole_gym  # noqa: F401
from scole_gym.envs import LabSlewEnv, LabSlewVectorEnv, OrbitSlewEnv, OrbitSlewVectorEnv

ENVS = {"orbit": (OrbitSlewEnv, OrbitSlewVectorEnv), "lab": (LabSlewEnv, LabSlewVectorEnv)}
ANGLES = {"orbit": [5.0, 30.0], "lab": [5.0, 20.0]}


def _best(fun, rounds):
    return min(fun() for _ in range(rounds))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default="orbit", choices=sorted(ENVS))
    ap.add_argument("--n-modes", type=int, default=10)
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--resets", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    single_cls, vec_cls = ENVS[a.config]
    lo, hi = ANGLES[a.config]
    kinds = {
        "continuous": {"axis": "random", "angle_deg": [lo, hi], "n": "continuous"},
        "library of 32": {"axis": "random", "angle_deg": [lo, hi]},
        "fixed": ((1.0, 0.0, 0.0), hi),
    }
    kw = dict(dynamics="nonlinear", n_modes=a.n_modes)
    print(f"{a.config}, {a.n_modes} modes, angles {lo:g}-{hi:g} deg, nonlinear dynamics")
    for name, man in kinds.items():
        t0 = time.perf_counter()
        env = single_cls(maneuver=man, **kw)
        built = time.perf_counter() - t0
        env.reset(seed=0)
        seed = [1]

        def single_round():
            t = time.perf_counter()
            for _ in range(a.resets):
                env.reset(seed=seed[0])
                seed[0] += 1
            return (time.perf_counter() - t) / a.resets

        best = _best(single_round, a.rounds)
        task = env.unwrapped.task
        print(f"  {name}: made in {built:.3f} s (record {task.max_time_s:g} s, {task.max_steps} steps); "
              f"single env reset(seed) {best * 1e6:,.0f} us")
    n = a.num_envs
    for name in ("continuous", "library of 32"):
        venv = vec_cls(num_envs=n, maneuver=kinds[name], **kw)
        venv.reset(seed=0)
        task = venv.task
        rngs = [seeding.np_random(1000 + i)[0] for i in range(n)]
        for k in (1, 16, n):
            idx = np.arange(k)

            def batch_round():
                t = time.perf_counter()
                task.reset(idx, rngs)
                return (time.perf_counter() - t) / k

            best = _best(batch_round, max(a.rounds, 3 if k == n else 20))
            print(f"  batch of {n}, {name}: task.reset of {k} copies: {best * 1e6:,.0f} us per copy")
        if name == "continuous":
            tables = ("du_lo", "du_hi", "u0_start", "C0", "om0", "tgt_body", "C0_rel")
            slot = sum(getattr(task.tables, t)[0].nbytes for t in tables)
            p = task.problems[0]
            own = sum(getattr(p, f).nbytes for f in ("du_lo", "du_hi", "u0_start", "C0_table", "om0_table", "tgt_body"))
            print(f"  memory per copy's slot: task tables {slot / 2**20:.2f} MiB, its problem's own {own / 2**20:.2f} MiB "
                  f"({n} copies: {n * (slot + own) / 2**20:.0f} MiB)")


if __name__ == "__main__":
    main()
