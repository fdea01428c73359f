scole_gym/OrbitSlew-v0:
  policy: LinearPolicy
  n_timesteps: 8000000
  n_delta: 16
  n_top: 8
  learning_rate: 0.01
  delta_std: 0.02
  n_eval_episodes: 8
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs:
    maneuver: roll20
    reference: none
    randomize:
      initial: 1.0
    challenge: easy
  n_envs: 256
  env_wrapper:
  - agents.residual.ResidualWrapper:
      base_controller: time-optimal
      scale: 0.02
train.py:
  vec_env: batched
  eval:
    every: 2000000
    episodes: 10
    seed: 1000
  checkpoint_every: 2000000
  save_replay_buffer: true
  observation_transform: linear
  clone: null
  critic_warmup: 0
  student: null
