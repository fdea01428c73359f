"""The training loop on a standard task: SAC and PPO built by this project's path reach rl-zoo3's
published return on Pendulum-v1.

    python benchmarks/loop_check.py [--algos sac,ppo] [--seeds 0,1,2] [--episodes 50]
        [--out docs/results/loop_check]

Before a SCOLE row of a learner is read, the loop itself must work: this script takes rl-zoo3's
own Pendulum-v1 hyperparameters (the ``hyperparams/<algo>.yml`` files of the installed rl_zoo3:
SAC 20k steps at learning rate 1e-3; PPO 100k steps on 4 copies with gSDE), checks them with
``agents.hyperparams.validate_hyperparams`` and builds the agent with ``agents.make_agent`` (the
construction ``train.py`` uses), on SB3's ``make_vec_env("Pendulum-v1")``, trains it, and scores
its deterministic policy with SB3's ``evaluate_policy`` on ``--episodes`` episodes of a fresh
env (the project's env-side keys -- the SCOLE observation transform, the residual -- have no
meaning on Pendulum and are not applied).  Reference: rl-zoo3's benchmark table (``benchmark.md`` of DLR-RM/rl-baselines3-zoo, 750
episodes of one trained agent): SAC -156.995 +- 88.714, PPO -172.225 +- 104.159.  A seed
passes when its mean return is within one of the reference's standard deviations below the
reference mean, or above it.  Writes ``results.csv`` and ``results.md`` to ``--out``, one row
per algorithm and seed, as they come (a rerun skips the rows there).  A benchmark script, not a
test.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

ENV = "Pendulum-v1"
#: rl-zoo3's benchmark.md: (mean, std) of the trained agent's episode return, and its n_timesteps
REFERENCE = {"sac": (-156.995, 88.714, 20_000), "ppo": (-172.225, 104.159, 100_000)}
FIELDS = ["algo", "seed", "timesteps", "wall_s", "cpu_s", "mean_return", "std_return", "episodes",
          "reference_mean", "reference_std", "passes"]


def zoo_hyperparams(algo):
    """rl-zoo3's Pendulum-v1 entry of its installed ``hyperparams/<algo>.yml``."""
    import rl_zoo3
    import yaml

    path = os.path.join(os.path.dirname(rl_zoo3.__file__), "hyperparams", f"{algo}.yml")
    with open(path) as f:
        return dict(yaml.safe_load(f)[ENV]), path


def run(algo, seed, episodes):
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    import agents
    from agents.hyperparams import validate_hyperparams

    torch.set_num_threads(1)
    raw, _ = zoo_hyperparams(algo)
    hp = validate_hyperparams({**raw, "n_timesteps": int(float(raw["n_timesteps"])), "vec_env": "dummy"}, algo)
    venv = make_vec_env(ENV, n_envs=int(hp.get("n_envs", 1)), seed=seed)
    model = agents.make_agent(algo, venv, hp, seed=seed)
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=int(hp["n_timesteps"]), progress_bar=True)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    eval_env = make_vec_env(ENV, n_envs=1, seed=10_000 + seed)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=episodes, deterministic=True)
    ref_mean, ref_std, _ = REFERENCE[algo]
    return {"algo": algo, "seed": seed, "timesteps": int(model.num_timesteps), "wall_s": round(wall, 1),
            "cpu_s": round(cpu, 1), "mean_return": round(float(mean), 3), "std_return": round(float(std), 3),
            "episodes": episodes, "reference_mean": ref_mean, "reference_std": ref_std,
            "passes": bool(mean >= ref_mean - ref_std)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algos", default="sac,ppo")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--out", default="docs/results/loop_check")
    args = ap.parse_args(argv)
    algos = args.algos.split(",")
    for a in algos:
        if a not in REFERENCE:
            ap.error(f"--algos {a!r} is not allowed; allowed: {', '.join(REFERENCE)}")
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        ap.error(f"--seeds {args.seeds!r} is not allowed; allowed: comma-separated whole numbers")
    if args.episodes < 1:
        ap.error(f"--episodes {args.episodes} is not allowed; allowed: >= 1")
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "results.csv")
    rows = []
    if os.path.exists(path):
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    done = {(r["algo"], int(r["seed"])) for r in rows}
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        if not rows:
            w.writeheader()
        for algo in algos:
            for seed in seeds:
                if (algo, seed) in done:
                    continue
                r = run(algo, seed, args.episodes)
                print(r, flush=True)
                w.writerow(r)
                f.flush()
                rows.append({k: str(v) for k, v in r.items()})
    cmd = f"python benchmarks/loop_check.py --algos ALGO --seeds SEED --episodes {args.episodes} --out {args.out}"
    lines = [f"The training loop on {ENV} (`{cmd}`; each row is the run of its algorithm and seed, the rows of "
             "results.csv accumulate over runs with the same --out): rl-zoo3's hyperparameters, this project's "
             "`validate_hyperparams` and `make_agent`, SB3's `evaluate_policy` (deterministic).  The wall time "
             "counts the other jobs on a shared machine; the CPU time is the run's own:", "",
             "| algo | seed | steps | wall s | CPU s | mean return +- std | rl-zoo3 reference | passes |",
             "|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in sorted(rows, key=lambda r: (r["algo"], int(r["seed"]))):
        lines.append(f"| {r['algo']} | {r['seed']} | {int(r['timesteps']):,} | {r['wall_s']} | {r['cpu_s']} | "
                     f"{float(r['mean_return']):.1f} +- {float(r['std_return']):.1f} ({r['episodes']} episodes) | "
                     f"{float(r['reference_mean']):.1f} +- {float(r['reference_std']):.1f} | {r['passes']} |")
    text = "\n".join(lines) + "\n"
    with open(os.path.join(args.out, "results.md"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
