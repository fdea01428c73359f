"""Building the environments and the stable-baselines3 agents from a hyperparameter set."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .hyperparams import resolve_env_id, sb3_kwargs, validate_hyperparams
from .residual import ResidualWrapper, ZeroController, make_base

__all__ = ["ALGO_CLASSES", "algo_class", "make_agent", "make_env", "make_vec_env"]


def algo_class(algo):
    """The SB3 class of ``algo`` ("ppo" or "sac")."""
    from stable_baselines3 import PPO, SAC

    table = {"ppo": PPO, "sac": SAC}
    if algo not in table:
        raise ValueError(f"algo={algo!r} is not allowed; allowed: {list(table)}")
    return table[algo]


ALGO_CLASSES = ("ppo", "sac")


def make_env(env_id, env_kwargs=None, residual=None, monitor=False):
    """One training environment: ``gym.make(env_id, **env_kwargs)``, wrapped in
    :class:`ResidualWrapper` when ``residual["base"]`` names a base controller (built for this
    env), then in SB3's ``Monitor`` if ``monitor``."""
    import scole_gym  # noqa: F401  (registers the ids)

    env = gym.make(resolve_env_id(env_id), **dict(env_kwargs or {}))
    res = residual or {}
    base = make_base(res.get("base"), env, **dict(res.get("base_kwargs") or {}))
    if base is not None:
        env = ResidualWrapper(env, base, res.get("scale", 0.1))
    elif res and not np.all(np.asarray(res.get("scale", 1.0)) == 1.0):
        # a pure agent with a reduced authority: applied = scale * a (a residual over zero)
        env = ResidualWrapper(env, ZeroController(env.action_space.shape), res["scale"])
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env)
    return env


def make_vec_env(env_id, hyperparams, seed=0, n_envs=None, normalize=True):
    """The training vector env of a hyperparameter set: ``n_envs`` (default ``hyperparams
    ["n_envs"]``) monitored envs in a ``DummyVecEnv`` (or, with ``vec_env: batched``, the copies
    of one :class:`agents.batched.BatchedVecEnv`), seeded ``seed, seed + 1, ...``, under a
    ``VecNormalize`` with the set's ``normalize`` options (gamma: the algorithm's) when
    ``normalize`` is true and the set normalizes anything."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    n = int(n_envs or hyperparams.get("n_envs", 1))
    env_kwargs = hyperparams.get("env_kwargs") or {}
    residual = hyperparams.get("residual") or {}
    if hyperparams.get("vec_env", "dummy") == "batched":
        from .batched import BatchedVecEnv

        venv = BatchedVecEnv(env_id, n, env_kwargs, residual)
    else:
        venv = DummyVecEnv([lambda: make_env(env_id, env_kwargs, residual, monitor=True) for _ in range(n)])
    venv.seed(int(seed))
    norm = hyperparams.get("normalize") or False
    if normalize and norm:
        venv = VecNormalize(
            venv,
            norm_obs=bool(norm["norm_obs"]),
            norm_reward=bool(norm["norm_reward"]),
            clip_obs=float(norm["clip_obs"]),
            clip_reward=float(norm["clip_reward"]),
            gamma=float(hyperparams.get("gamma", 0.99)),
        )
    return venv


def make_agent(algo, env, hyperparams, seed=0, tensorboard_log=None, verbose=0, device="cpu"):
    """A new SB3 ``PPO`` or ``SAC`` on ``env`` (a VecEnv, for example :func:`make_vec_env`, or a
    gym env) with the constructor arguments of ``hyperparams`` (a hyperparameter set, see
    :mod:`agents.hyperparams`; the agent keys -- budget, normalization, residual ... -- are not
    constructor arguments and are ignored here)."""
    if not {"n_timesteps", "residual"} <= set(hyperparams):
        hyperparams = validate_hyperparams({"n_timesteps": 1, **hyperparams}, algo)
    cls = algo_class(algo)
    kwargs = sb3_kwargs(hyperparams)
    return cls(
        hyperparams.get("policy", "MlpPolicy"), env, seed=seed, tensorboard_log=tensorboard_log,
        verbose=verbose, device=device, **kwargs,
    )
