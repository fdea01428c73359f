"""The maneuver library: build and load times, memory per maneuver, reset time, and the batched env
with a maneuver per copy against the one-maneuver batched env.

    python benchmarks/maneuver_library.py [--config orbit] [--maneuvers 16] [--num-envs 1024]
        [--n-modes 10] [--steps 300] [--rounds 5]

* build: the library's perturbation models built from nothing (the disk cache in a fresh
  temporary directory), in parallel worker processes (one per core) and, for one maneuver, in
  this process; then loaded again from the disk cache (a new process's first use).
* memory: the bytes of one maneuver's perturbation maps (Phi, Gamma, c) and of what a single env
  and a batched env keep per maneuver besides (the fused step maps, the per-step tables).
* reset: the single env's ``reset()`` on the distribution (a draw from the library) against the
  one-maneuver env's, with and without a seed, best of ``--rounds`` rounds of 2,000.
* batched: steps/s of ``num_envs`` copies of the native vector env, every copy on the one
  maneuver (roll20 at the distribution's largest angle about x) against every copy on its own
  maneuver of the library, timed in alternation (``--rounds`` rounds of ``--steps`` steps; the
  best round of each and the median of the per-round ratio).

A benchmark script, not a test; its figures: ``docs/performance.md``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

import gymnasium as gym
import numpy as np

import scole_gym  # noqa: F401
from scole_gym.envs.library import CACHE_ENV, perturbation_models

IDS = {"orbit": "scole_gym/OrbitSlew-v0", "lab": "scole_gym/LabSlew-v0"}
ANGLES = {"orbit": [5.0, 30.0], "lab": [5.0, 20.0]}


def _nbytes(*arrays):
    return sum(a.nbytes for a in arrays if isinstance(a, np.ndarray))


def build_and_load(config, n, n_modes):
    from scole_gym.envs.maneuvers import maneuver_set
    from scole_gym.envs.options import TaskOptions
    from scole_gym.envs.task import _problems
    from scole_gym.physics import make_model

    spec = {"axis": "random", "angle_deg": ANGLES[config], "n": n, "seed": 0}
    opts = TaskOptions(config=config, maneuver=spec, n_modes=n_modes)
    problems = _problems(opts)
    mans = [p.maneuver for p in problems]
    horizon = problems[0].max_time_s + problems[0].dt
    out = {"n": n, "max_time_s": problems[0].max_time_s, "dt": problems[0].dt}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ[CACHE_ENV] = tmp
        model = make_model(config, n_modes=n_modes)
        model.__dict__.pop("_pinned_perturbations", None)
        t0 = time.perf_counter()
        pms = perturbation_models(model, mans, opts.control_dt, horizon, True, progress=True)
        out["build_parallel_s"] = time.perf_counter() - t0
        out["workers"] = min(n, os.cpu_count() or 1)
        out["map_bytes"] = _nbytes(pms[0].Phi, pms[0].Gamma, pms[0].c)
        out["file_bytes"] = sum(os.path.getsize(os.path.join(tmp, f)) for f in os.listdir(tmp)) / n
        model.__dict__.pop("_pinned_perturbations", None)
        model._perturbation_cache.clear()
        t0 = time.perf_counter()
        perturbation_models(model, mans, opts.control_dt, horizon, True, progress=False)
        out["load_s"] = time.perf_counter() - t0
        model.__dict__.pop("_pinned_perturbations", None)
        model._perturbation_cache.clear()
        os.environ[CACHE_ENV] = "off"
        t0 = time.perf_counter()
        perturbation_models(model, mans[:1], opts.control_dt, horizon, True, progress=False, workers=1)
        out["build_one_s"] = time.perf_counter() - t0
    os.environ.pop(CACHE_ENV, None)
    return out, spec


def memory(config, spec, n_modes):
    env = gym.make(IDS[config], maneuver=spec, n_modes=n_modes)
    env.reset(seed=0)  # the fast step (and its fused maps) is made at the first reset
    single = env.unwrapped.task
    sim = single.sim
    fused = _nbytes(*sim.fused.Gs) / len(sim.fused.Gs)
    tb = single.tables
    tables = _nbytes(tb.du_lo, tb.du_hi, tb.u0_start, tb.C0, tb.om0, tb.tgt_body, tb.C0_rel,
                     tb.gravity if tb.gravity is not None else None) / single.n_maneuvers
    venv = gym.make_vec(IDS[config], num_envs=2, vectorization_mode="vector_entry_point", maneuver=spec, n_modes=n_modes)
    venv.reset(seed=0)
    venv.step(np.zeros(venv.action_space.shape, np.float32))  # (the batch and its maps are made at the first step)
    task = venv.unwrapped.task
    bmaps = task.perturbation_batch().MT.nbytes / task.n_maneuvers  # every map once (the simulators hold none)
    return {"single_fused_bytes": fused, "tables_bytes": tables, "batched_maps_bytes": bmaps}


def resets(config, spec, n_modes, rounds):
    """us per ``reset()`` (best of ``rounds`` rounds of 2,000): with a new seed each time (which
    makes the generator: part of the cost) and without (the episode's generator continues)."""
    out = {}
    for name, man in (("distribution", spec), ("one maneuver", "roll20")):
        env = gym.make(IDS[config], maneuver=man, n_modes=n_modes)
        env.reset(seed=0)
        for seeded in (True, False):
            best = float("inf")
            for _ in range(rounds):
                t0 = time.perf_counter()
                for i in range(2000):
                    env.reset(seed=i) if seeded else env.reset()
                best = min(best, (time.perf_counter() - t0) / 2000)
            out[(name, seeded)] = best * 1e6
    return out


def batched(config, spec, n_modes, num_envs, steps, rounds):
    hi = ANGLES[config][1]
    envs = {
        "one maneuver": gym.make_vec(IDS[config], num_envs=num_envs, vectorization_mode="vector_entry_point",
                                     maneuver=((1.0, 0.0, 0.0), hi), n_modes=n_modes, terminate_on_settle=False),
        "per-copy maneuvers": gym.make_vec(IDS[config], num_envs=num_envs, vectorization_mode="vector_entry_point",
                                           maneuver=spec, n_modes=n_modes, terminate_on_settle=False),
    }
    acts = np.zeros((num_envs, 5), np.float32)
    rates = {k: [] for k in envs}
    for env in envs.values():
        env.reset(seed=0)
    distinct = len(set(envs["per-copy maneuvers"].unwrapped.task.m_idx.tolist()))
    for _ in range(rounds):
        for name, env in envs.items():
            env.reset(seed=0)
            env.step(acts)  # (the batch and its maps are made on the first step)
            t0 = time.perf_counter()
            for _ in range(steps):
                env.step(acts)
            rates[name].append(steps * num_envs / (time.perf_counter() - t0))
    ratio = statistics.median(b / a for a, b in zip(rates["one maneuver"], rates["per-copy maneuvers"]))
    return {k: max(v) for k, v in rates.items()}, ratio, distinct


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", choices=list(IDS), default="orbit")
    ap.add_argument("--maneuvers", type=int, default=16)
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--n-modes", type=int, default=10)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    b, spec = build_and_load(args.config, args.maneuvers, args.n_modes)
    print(f"library: {args.config}, {args.n_modes} modes, {b['n']} maneuvers {spec['angle_deg']} deg, record {b['max_time_s']} s "
          f"at {b['dt']} s")
    print(f"  build: {b['build_parallel_s']:.1f} s for {b['n']} in {b['workers']} worker(s) "
          f"({b['build_parallel_s'] / b['n']:.2f} s per maneuver); one in this process {b['build_one_s']:.2f} s")
    print(f"  load from the disk cache: {b['load_s']:.3f} s for {b['n']} ({1e3 * b['load_s'] / b['n']:.1f} ms per maneuver)")
    mem = memory(args.config, spec, args.n_modes)
    mib = 2.0**20
    print(f"  memory per maneuver: maps (Phi, Gamma, c) {b['map_bytes'] / mib:.2f} MiB (file {b['file_bytes'] / mib:.2f} MiB); "
          f"single env's fused maps {mem['single_fused_bytes'] / mib:.2f} MiB and tables {mem['tables_bytes'] / mib:.2f} MiB; "
          f"batched env's step maps {mem['batched_maps_bytes'] / mib:.2f} MiB (each map once: its one copy)")
    r = resets(args.config, spec, args.n_modes, args.rounds)
    print(f"  single env reset() with a seed: distribution {r[('distribution', True)]:.1f} us, one maneuver "
          f"{r[('one maneuver', True)]:.1f} us; without: {r[('distribution', False)]:.1f} us, {r[('one maneuver', False)]:.1f} us")
    rates, ratio, distinct = batched(args.config, spec, args.n_modes, args.num_envs, args.steps, args.rounds)
    print(f"  batched env, {args.num_envs} copies ({distinct} distinct maneuvers): one maneuver {rates['one maneuver']:,.0f} steps/s, "
          f"per-copy maneuvers {rates['per-copy maneuvers']:,.0f} steps/s; ratio {rates['per-copy maneuvers'] / rates['one maneuver']:.3f} "
          f"(best rounds), {ratio:.3f} (median of rounds)")


if __name__ == "__main__":
    main()
