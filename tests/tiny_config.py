"""The small environment and PPO hyperparameters that the training and sweep tests share
(a few seconds of training on 2 cores)."""

ENV_ID = "scole_gym/OrbitSlew-v0"
SMALL = {"maneuver": "roll20", "n_modes": 4, "max_time_s": 15.0}
PPO_HP = {
    "policy": "MlpPolicy",
    "policy_kwargs": {"net_arch": {"pi": [16, 16], "vf": [16, 16]}, "log_std_init": -1.0},
    "n_timesteps": 256,
    "n_envs": 2,
    "n_steps": 64,
    "batch_size": 64,
    "n_epochs": 2,
    "learning_rate": 1.0e-3,
    "gamma": 0.99,
    "normalize": {"norm_obs": True, "norm_reward": True},
    "env_kwargs": SMALL,
    "residual": {"base": "tracking-lqr", "scale": 0.1},
    "eval": {"every": 128, "episodes": 1, "seed": 7},
}


def asinh_observations(env_kwargs, n=40, seed=3, env_id=ENV_ID):
    """:func:`plain_observations` of the rollout as the asinh observation (the default
    ``observation_transform``, what a policy of it observes; ``scole_gym.wrappers.AsinhObservation``)."""
    return plain_observations(env_kwargs, n, seed, env_id, asinh=True)


def plain_observations(env_kwargs, n=40, seed=3, env_id=ENV_ID, asinh=False):
    """Observations of the plain env (linear units) along a rollout with small random actions
    (resets included); ``asinh``: through :class:`scole_gym.wrappers.AsinhObservation`."""
    import gymnasium as gym
    import numpy as np

    from scole_gym.wrappers import AsinhObservation

    env = gym.make(env_id, **env_kwargs)
    if asinh:
        env = AsinhObservation(env)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    for _ in range(n - 1):
        obs, _, te, tr, _ = env.step(rng.uniform(-0.05, 0.05, env.action_space.shape).astype(np.float32))
        out.append(obs)
        if te or tr:
            obs, _ = env.reset()
    return np.array(out, dtype=np.float32)
