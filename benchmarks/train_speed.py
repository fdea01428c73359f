"""Training throughput: PPO and SAC on SB3's DummyVecEnv and on the batched path, in one run.

    python benchmarks/train_speed.py                       # the default cases (about 2-3 minutes)
    python benchmarks/train_speed.py --cases ppo:batched:1024:400000 ppo:dummy:8:30000
    python benchmarks/train_speed.py --set residual        # the residual files (over TimeOptimal)
    python benchmarks/train_speed.py --cases ppo:batched:256:200000 --override n_epochs=2 batch_size=4096
    python benchmarks/train_speed.py --cases sac:batched:16:4000 sac:reference:1:4000   # SAC beside SB3 on Pendulum-v1
    python benchmarks/train_speed.py --set residual --cases ars:batched:0:2000000   # ARS (its file's copies: 0)

Every case ``ALGO:VEC_ENV:N_ENVS:STEPS`` trains a fresh agent for STEPS environment steps on the
shipped hyperparameter files of ``--set`` and prints one row of a Markdown table: environment
steps per second of wall time and of CPU time, the environment's share of each, and for SAC its
gradient steps per second of the learner's own CPU time (the process's less the environment's).  The
vec env ``reference`` is SB3's SAC on gymnasium's ``Pendulum-v1`` (one ``DummyVecEnv`` copy)
with the case's network, batch and update settings: SB3's own speed for that network size.  How the
cases are built, and the figures with their commands: ``docs/performance.md``.  A benchmark
script, not a test.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

DEFAULT_CASES = (
    "ppo:dummy:8:30000",
    "ppo:batched:256:200000",
    "ppo:batched:1024:200000",
    "sac:dummy:1:2000",
    "sac:batched:16:2000",
)
SETS = ("pure", "residual")
#: ``reference``: SB3's SAC on gymnasium's Pendulum-v1 with the case's settings (the learner's reference speed)
VEC_ENVS = ("dummy", "batched", "reference")
REFERENCE_ENV = "Pendulum-v1"


class TimedVecEnv(VecEnvWrapper):
    """A pass-through VecEnv wrapper that adds up the wall time (``env_s``) and the CPU time of
    the calling thread (``env_cpu_s``) of ``step_wait`` and ``reset`` of the env it wraps, and
    counts its steps."""

    def __init__(self, venv):
        super().__init__(venv)
        self.clear()

    def clear(self):
        self.env_s = self.env_cpu_s = 0.0
        self.steps = 0

    def _timed(self, fn, *args):
        t0, c0 = time.perf_counter(), time.thread_time()
        out = fn(*args)
        self.env_s += time.perf_counter() - t0
        self.env_cpu_s += time.thread_time() - c0
        return out

    def reset(self):
        return self._timed(self.venv.reset)

    def step_async(self, actions):
        self.venv.step_async(actions)

    def step_wait(self):
        self.steps += self.num_envs
        return self._timed(self.venv.step_wait)


def parse_case(text):
    """``"ALGO:VEC_ENV:N_ENVS:STEPS"`` -> (algo, vec_env, n_envs, steps); ValueError if malformed."""
    parts = text.split(":")
    if len(parts) != 4:
        raise ValueError(f"case {text!r} is not ALGO:VEC_ENV:N_ENVS:STEPS (for example ppo:batched:256:200000)")
    algo, vec_env, n, steps = parts
    if algo not in ("ppo", "sac", "ars"):
        raise ValueError(f"case {text!r}: algo={algo!r} is not allowed; allowed: ['ppo', 'sac', 'ars']")
    if vec_env not in VEC_ENVS:
        raise ValueError(f"case {text!r}: vec_env={vec_env!r} is not allowed; allowed: {list(VEC_ENVS)}")
    if vec_env == "reference" and algo != "sac":
        raise ValueError(f"case {text!r}: the reference vec env (SB3 on Pendulum-v1) is for sac only")
    try:
        n, steps = int(n), int(float(steps))
    except ValueError:
        raise ValueError(f"case {text!r}: N_ENVS and STEPS must be integers") from None
    if (n < 1 and algo != "ars") or n < 0 or steps < n:
        raise ValueError(f"case {text!r}: N_ENVS must be >= 1 (ARS: 0, the file's 2 n_delta n_eval_episodes) and STEPS >= N_ENVS")
    return algo, vec_env, n, steps


def parse_overrides(items):
    """``["n_epochs=2", "batch_size=4096"]`` -> ``{"n_epochs": 2, "batch_size": 4096}`` (values
    parsed as YAML); ValueError for an item without ``=``."""
    import yaml

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--override {item!r} is not KEY=VALUE")
        out[key] = yaml.safe_load(value)
    return out


def case_hyperparams(hp, algo, vec_env, n_envs, steps):
    """The file's set ``hp`` adapted to a case (``docs/performance.md``, how a case is built); a new dict."""
    hp = dict(hp)
    if algo == "ars":  # the file's copies (2 n_delta n_eval_episodes) unless given
        hp.update(vec_env=vec_env, n_timesteps=int(steps), **({"n_envs": int(n_envs)} if n_envs else {}))
        return hp
    rollout = int(hp["n_envs"]) * int(hp.get("n_steps", 2048))
    hp.update(n_envs=int(n_envs), vec_env=vec_env, n_timesteps=int(steps))
    if algo == "ppo":
        hp["n_steps"] = max(8, rollout // n_envs)
        hp["batch_size"] = min(int(hp.get("batch_size", 64)), hp["n_steps"] * n_envs)
    else:
        hp["gradient_steps"] = int(hp.get("gradient_steps", 1)) * n_envs
        hp["learning_starts"] = max(1, steps // 10)
        hp["buffer_size"] = max(int(hp.get("buffer_size", 1_000_000)), steps)
    return hp


def _reference_venv(seed):
    from stable_baselines3.common.env_util import make_vec_env

    return make_vec_env(REFERENCE_ENV, n_envs=1, seed=seed)


def run_case(env_id, hp, algo, seed=0):
    """Train one case; returns a dict of the measured quantities.  ``hp["vec_env"] ==
    "reference"``: SB3's SAC, built by this project's :func:`agents.make_agent` from the same
    settings, on gymnasium's Pendulum-v1 instead of the SCOLE env."""
    import agents
    from agents.hyperparams import validate_hyperparams

    reference = hp.get("vec_env") == "reference"
    hp = validate_hyperparams({**hp, "vec_env": "dummy"} if reference else hp, algo)
    venv = _reference_venv(seed) if reference else agents.make_vec_env(env_id, hp, seed=seed, normalize=False)
    timed = TimedVecEnv(venv)
    env = venv if algo == "ars" else timed  # (ARS steps its batched env itself, unwrapped: its env share is not measured)
    norm = False if reference else (hp.get("normalize") or False)
    if norm:
        env = VecNormalize(timed, norm_obs=bool(norm["norm_obs"]), norm_reward=bool(norm["norm_reward"]),
                           clip_obs=float(norm["clip_obs"]), clip_reward=float(norm["clip_reward"]),
                           gamma=float(hp.get("gamma", 0.99)))
    model = agents.make_agent(algo, env, hp, seed=seed)
    timed.clear()
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=int(hp["n_timesteps"]))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    env.close()
    steps = int(model.num_timesteps)
    # SB3's own count of gradient steps (what its logger reports as train/n_updates)
    updates = int(getattr(model, "_n_updates", 0))
    learner_cpu_s = cpu - timed.env_cpu_s  # one torch thread: the learner's CPU time is the process's less the env's
    return {
        "gradient_steps": updates, "gradient_steps_per_cpu_s": updates / learner_cpu_s if updates else float("nan"),
        "steps": steps, "wall_s": wall, "cpu_s": cpu, "steps_per_s": steps / wall, "steps_per_cpu_s": steps / cpu,
        "env_share": timed.env_s / wall if algo != "ars" else float("nan"),
        "env_cpu_share": timed.env_cpu_s / cpu if algo != "ars" else float("nan"),
        "env_steps_per_cpu_s": timed.steps / timed.env_cpu_s if timed.env_cpu_s > 0 else float("nan"),
    }


def _describe(algo, hp):
    if algo == "ars":
        return f"n_delta {hp['n_delta']}, n_eval_episodes {hp.get('n_eval_episodes', 1)}, {hp['n_envs']} copies"
    if algo == "ppo":
        return f"n_steps {hp['n_steps']}, batch {hp['batch_size']}, epochs {hp.get('n_epochs', 10)}"
    net = (hp.get("policy_kwargs") or {}).get("net_arch", "default")
    return (f"train_freq {hp.get('train_freq', 1)}, gradient_steps {hp['gradient_steps']}, batch {hp.get('batch_size', 256)}, "
            f"net {net}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES), metavar="ALGO:VEC_ENV:N_ENVS:STEPS")
    ap.add_argument("--set", choices=SETS, default="pure", help="pure (agents/hyperparams/pure) or residual (agents/hyperparams)")
    ap.add_argument("--env", default="scole_gym/OrbitSlew-v0")
    ap.add_argument("--maneuver", default=None, help="env maneuver (default: the file's)")
    ap.add_argument("--n-modes", type=int, default=None, help="env n_modes (default: the file's)")
    ap.add_argument("--override", nargs="+", default=[], metavar="KEY=VALUE", help="hyperparameters set in every case")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    try:
        cases = [parse_case(c) for c in args.cases]
        overrides = parse_overrides(args.override)
    except ValueError as exc:
        ap.error(str(exc))

    import torch

    torch.set_num_threads(1)
    import scole_gym  # noqa: F401
    from agents.hyperparams import DEFAULT_HYPERPARAMS_DIR, env_name, load_hyperparams, resolve_env_id

    env_id = resolve_env_id(args.env)
    folder = os.path.join(DEFAULT_HYPERPARAMS_DIR, "pure") if args.set == "pure" else DEFAULT_HYPERPARAMS_DIR
    import stable_baselines3

    print(f"Training throughput on {env_id}, hyperparameters {os.path.relpath(folder, os.getcwd())}/{env_name(env_id)}_<algo>.yml "
          f"(Python {platform.python_version()}, numpy {np.__version__}, torch {torch.__version__}, "
          f"stable-baselines3 {stable_baselines3.__version__}, torch threads 1)\n")
    rows = []
    for algo, vec_env, n, steps in cases:
        hp = load_hyperparams(env_id, algo, os.path.join(folder, f"{env_name(env_id)}_{algo}.yml"))
        kw = dict(hp["env_kwargs"])
        if args.maneuver is not None:
            kw["maneuver"] = args.maneuver
        if args.n_modes is not None:
            kw["n_modes"] = args.n_modes
        hp["env_kwargs"] = kw
        chp = {**case_hyperparams(hp, algo, vec_env, n, steps), **overrides}
        res = run_case(env_id, chp, algo, seed=args.seed)
        rows.append((algo, vec_env, n, chp, res))
        where = REFERENCE_ENV if vec_env == "reference" else env_id
        print(f"  {algo} {vec_env} x{n} on {where}: {res['steps']} steps in {res['wall_s']:.1f} s ({res['cpu_s']:.1f} s CPU), "
              f"{res['steps_per_s']:,.0f} steps/s, env {100 * res['env_share']:.0f} %", file=sys.stderr, flush=True)
    base = rows[0][3]["residual"]["base"] if rows else None
    print(f"env_kwargs {rows[0][3]['env_kwargs'] if rows else {}}; residual base {base or 'none'} "
          f"(scale {rows[0][3]['residual']['scale'] if rows else ''})\n")
    if overrides:
        print(f"overrides in every case: {overrides}\n")
    print("| algo | vec env | copies | settings | steps | wall s | CPU s | steps/s (wall) | steps per CPU s "
          "| env share (wall) | env share (CPU) | env alone, steps per CPU s | gradient steps | gradient steps per learner CPU s |")
    print("|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for algo, vec_env, n, chp, r in rows:
        name = f"reference ({REFERENCE_ENV})" if vec_env == "reference" else vec_env
        print(f"| {algo.upper()} | {name} | {chp.get('n_envs', n)} | {_describe(algo, chp)} | {r['steps']:,} | {r['wall_s']:.1f} | "
              f"{r['cpu_s']:.1f} | {r['steps_per_s']:,.0f} | {r['steps_per_cpu_s']:,.0f} | {100 * r['env_share']:.0f} % | "
              f"{100 * r['env_cpu_share']:.0f} % | {r['env_steps_per_cpu_s']:,.0f} | {r['gradient_steps']:,} | "
              f"{r['gradient_steps_per_cpu_s']:,.1f} |")
    return rows


if __name__ == "__main__":
    main()
