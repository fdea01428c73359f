"""A first student: behaviour cloning of the teacher's dataset into one MLP, flown on held-out
maneuvers of the distribution beside the teacher built for each (no DAgger, no fine-tuning).

    OMP_NUM_THREADS=1 python benchmarks/clone_student.py [--maneuvers 64] [--held-out 10] [--epochs 30]
        [--dagger 0] [--dagger-maneuvers 16] [--dagger-epochs 5]

The dataset is ``agents.teacher``'s (made first if missing: ``python -m agents.teacher``).  The
network (``--net 256 256``, tanh output) maps the student's observation (reference ``"none"``,
the target and the time in it) to the whole command over the limits, trained by mean squared
error with Adam on every step of every episode, one torch thread.  It is then flown, with no
planner, on the first ``--held-out`` maneuvers of the grid's library (seed 9001, which no
training uses: ``docs/results/maneuver_grid/results.csv`` holds TimeOptimal's and TrackingLQR's
settling times there), one nominal episode each on a fixed-length record; a table of settling
times and final errors is printed.  With ``--dagger R``: R rounds of DAgger (Ross et al. 2011)
after the clone, each flying the student on ``--dagger-maneuvers`` maneuvers of the training
library (until it diverges or its record ends), labelling every state it visits with the teacher's
action there (TimeOptimal's plan and feedback, built for the maneuver) and training on the
aggregate for ``--dagger-epochs`` more epochs.  A benchmark script, not a test: what a clone
(and DAgger) alone reaches.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np


def train(obs, act, net, epochs, seed, batch=4096, lr=1e-3, model=None):
    import torch as th

    th.manual_seed(seed)
    if model is None:
        layers, d = [], obs.shape[1]
        for h in net:
            layers += [th.nn.Linear(d, h), th.nn.Tanh()]
            d = h
        layers += [th.nn.Linear(d, act.shape[1]), th.nn.Tanh()]
        model = th.nn.Sequential(*layers).double()
    from agents.student import train_epochs

    X, Y = th.as_tensor(obs, dtype=th.float64), th.as_tensor(act, dtype=th.float64)
    gen = th.Generator().manual_seed(seed)
    losses = train_epochs(model.parameters(), model, lambda m, y: th.mean((m - y) ** 2), X, Y, epochs, batch, lr, gen)
    return model, losses


def dagger_round(model, spec, maneuvers):
    """The states the student visits on ``maneuvers`` (nominal episodes, until it diverges or the
    record ends) and the teacher's actions there: ``(obs, act)``."""
    import torch as th

    from agents.teacher import fixed_env, student_observation
    from baselines import make_baseline

    X, A = [], []
    for m in maneuvers:
        env = fixed_env(spec, m, "none")
        teacher = make_baseline("time-optimal", env)
        obs, _ = env.reset(seed=0)
        if hasattr(teacher, "reset"):
            teacher.reset()
        with th.no_grad():
            for _ in range(env.unwrapped.max_episode_steps):
                label, _ = teacher.predict(obs)  # (the env's own observation, linear units)
                seen = student_observation(obs, env)  # (the student's: asinh)
                X.append(seen)
                A.append(np.clip(label, -1.0, 1.0))
                a = model(th.as_tensor(seen, dtype=th.float64)[None])[0].numpy().astype(np.float32)
                obs, _, terminated, truncated, _ = env.step(a)
                if terminated or truncated:
                    break
    return np.array(X, np.float32), np.array(A, np.float32)


def fly(model, spec, maneuver):
    import torch as th

    from agents.teacher import fixed_env, student_observation

    env = fixed_env(spec, maneuver, "none")
    obs, _ = env.reset(seed=0)
    pe = []
    with th.no_grad():
        for _ in range(env.unwrapped.max_episode_steps):
            a = model(th.as_tensor(student_observation(obs, env), dtype=th.float64)[None])[0].numpy().astype(np.float32)
            obs, _, terminated, truncated, info = env.step(a)
            pe.append(info["pointing_error_deg"])
            if terminated or truncated:  # (on a fixed-length record: diverged, or its end)
                break
    from agents.teacher import record_settling_time

    diverged = bool(info["diverged"])
    return (float("inf") if diverged else record_settling_time(pe, env.unwrapped.control_dt)), float(pe[-1]), diverged


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maneuvers", type=int, default=64)
    ap.add_argument("--held-out", type=int, default=10)
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--net", type=int, nargs="+", default=[256, 256])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dagger", type=int, default=0, help="DAgger rounds after the clone")
    ap.add_argument("--dagger-maneuvers", type=int, default=16)
    ap.add_argument("--dagger-epochs", type=int, default=5)
    ap.add_argument("--grid", default="docs/results/maneuver_grid/results.csv")
    args = ap.parse_args(argv)
    import torch as th

    th.set_num_threads(1)
    from agents.teacher import TeacherSpec, load
    from scole_gym.envs.maneuvers import maneuver_set

    spec = TeacherSpec(n_maneuvers=args.maneuvers)
    data = load(spec)
    t0 = time.process_time()
    model, losses = train(data.obs, data.act, args.net, args.epochs, args.seed)
    print(f"trained on {len(data.obs):,} steps of {len(data.maneuvers)} maneuvers ({data.teacher.count('time-optimal')} "
          f"TimeOptimal, {data.teacher.count('tracking-lqr')} TrackingLQR) in {time.process_time() - t0:.0f} CPU s; "
          f"mse {losses[0]:.4g} -> {losses[-1]:.4g}")
    obs, act = data.obs, data.act
    rng = np.random.default_rng(args.seed)
    for r in range(args.dagger):
        picks = rng.choice(len(data.maneuvers), size=min(args.dagger_maneuvers, len(data.maneuvers)), replace=False)
        X, A = dagger_round(model, spec, [data.maneuvers[j] for j in picks])
        obs, act = np.concatenate([obs, X]), np.concatenate([act, A])
        model, losses = train(obs, act, args.net, args.dagger_epochs, args.seed + 1 + r, model=model)
        print(f"DAgger round {r + 1}: {len(X):,} states visited on {len(picks)} maneuvers (mean {len(X) / len(picks):.0f} "
              f"steps before diverging or the end), aggregate {len(obs):,}; mse {losses[-1]:.4g}")
    grid = {}
    with open(args.grid, newline="") as f:
        for r in csv.DictReader(f):
            if r["config"] == "orbit" and r["dynamics"] == spec.dynamics:
                grid[(r["axis"], f"{float(r['angle_deg']):.9f}")] = r
    held = maneuver_set({"axis": "random", "angle_deg": list(spec.angle_deg), "n": 100, "seed": 9001}).maneuvers
    print("| axis | angle (deg) | clone settling (s) | clone final error (deg) | TimeOptimal (s) | TrackingLQR (s) |")
    print("|---|---:|---:|---:|---:|---:|")
    for axis, angle in held[: args.held_out]:
        s, e, div = fly(model, spec, (axis, angle))
        row = grid.get((" ".join(f"{a:.4f}" for a in axis), f"{angle:.9f}"), {})
        print(f"| {' '.join(f'{a:.3f}' for a in axis)} | {angle:.2f} | {s:.2f}{' (diverged)' if div else ''} | {e:.3g} | "
              f"{row.get('time_optimal_s', '')} | {row.get('tracking_lqr_s', '')} |")


if __name__ == "__main__":
    main()
