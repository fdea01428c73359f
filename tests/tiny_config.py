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
