"""Fly a residual agent trained on a short record (``max_time_s`` below the env's default) on
the env's full record, to see an exit from the band after its own record ends.

``evaluate.py`` flies an agent on its own ``max_time_s`` (an interface option: the observation's
time entry is ``t / max_time_s``), so an agent trained on 6-s episodes is scored on 6-s records
where its base is scored on the env's default (19 s in the laboratory).  This script makes the
env with the default record and hands the policy the time entry of its own record
(``t / max_time_s_own``, going past 1 after it ends: the linear policy's continuation), the
base controller being built for the long env.  It prints, per episode (seeds ``--seed`` on),
the settling time on the agent's own record (the first ``max_time_s_own`` seconds of the long
one) and on the whole long record, and the largest error after the own record's end.

    python benchmarks/extended_record.py docs/results/learned/runs/ars_lab_settle_s0 \\
        --env-kwargs '{"maneuver": "roll20", "dynamics": "nonlinear", "randomize": {"initial": 1.0}}'
"""

import argparse
import json
import math

import gymnasium as gym
import numpy as np

import agents
import scole_gym  # noqa: F401  (registers the ids)
from scole_gym.controller_options import record_env_kwargs
from scole_gym.evaluation import settling_time


def fly(agent, env_kwargs, seed):
    own = agent.env_options
    t_own = float(own["max_time_s"])
    kwargs = record_env_kwargs({**env_kwargs, **{k: v for k, v in own.items() if k != "max_time_s"}})
    env = gym.make(agent.env_id, disable_env_checker=True, **kwargs)
    task = env.unwrapped.task
    ti, t_long = task.problem.time_index, float(task.max_time_s)
    a = agent.for_env(env)
    a.reset()
    obs, info = env.reset(seed=seed)
    errors, done, diverged = [info["pointing_error_deg"]], False, False
    while not done:
        seen = np.array(obs, dtype=np.float32)
        seen[ti] = obs[ti] * (t_long / t_own)  # the agent's own time entry t / t_own
        # the agent's residual rule, its base on the long env's own observation
        obs, _, terminated, truncated, info = env.step(a.pipeline.apply(obs, a.policy_action(seen))[1])
        errors.append(info["pointing_error_deg"])
        diverged |= bool(info["diverged"])
        done = terminated or truncated
    env.close()
    t = task.dt * np.arange(len(errors))
    e = np.asarray(errors)
    n_own = int(round(t_own / task.dt)) + 1
    return {
        "seed": seed,
        "own_record_s": t_own,
        "long_record_s": float(t[-1]),
        "settling_own_s": math.inf if diverged else settling_time(t[:n_own], e[:n_own]),
        "settling_long_s": math.inf if diverged else settling_time(t, e),
        # (nan where the flight ended within the agent's own record: diverged, or no longer record)
        "max_error_after_own_deg": float(e[n_own:].max()) if len(e) > n_own else math.nan,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--env-kwargs", default="{}")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=5000)
    args = p.parse_args(argv)
    env_kwargs = json.loads(args.env_kwargs)
    for run in args.runs:
        agent = agents.load(run)
        rows = [fly(agent, env_kwargs, args.seed + i) for i in range(args.episodes)]
        same = sum(r["settling_own_s"] == r["settling_long_s"] for r in rows)
        print(f"{run}: own record {rows[0]['own_record_s']:g} s, long record {rows[0]['long_record_s']:g} s; "
              f"the same settling time on both for {same}/{len(rows)} episodes; mean {np.mean([r['settling_own_s'] for r in rows]):.4f} s "
              f"(own), {np.mean([r['settling_long_s'] for r in rows]):.4f} s (long); largest error after the own record "
              f"{max(r['max_error_after_own_deg'] for r in rows):.3g} deg")
        for r in rows:
            if r["settling_own_s"] != r["settling_long_s"]:
                print("  differs:", r)


if __name__ == "__main__":
    main()
