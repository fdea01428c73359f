scole_gym/OrbitSlew-v0:
  policy: LinearPolicy
  n_timesteps: 600000
  n_delta: 8
  n_top: 4
  learning_rate: 0.02
  delta_std: 0.05
  n_eval_episodes: 2
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
    challenge: easy
    observation: sensors
  n_envs: 32
  env_wrapper:
  - agents.residual.ResidualWrapper:
      base_controller: lqg
      scale: 0.05
train.py:
  vec_env: batched
  eval:
    every: 200000
    episodes: 10
    seed: 1000
  checkpoint_every: 200000
  save_replay_buffer: true
  observation_transform: asinh
  clone: null
  critic_warmup: 0
  past_actions: 2
  student: null
  frame_stack: 3
