scole_gym/OrbitSlew-v0:
  policy: LinearPolicy
  n_timesteps: 25000000
  n_delta: 16
  n_top: 8
  learning_rate: 0.02
  delta_std: 0.02
  n_eval_episodes: 4
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs:
    maneuver:
      axis: random
      angle_deg:
      - 5
      - 30
    randomize:
      initial: 1.0
    terminate_on_settle: false
    challenge:
      action_delay: 1
      observation_delay: 1
      lag_hz: 10.0
      rate_limit: 10.0
      quantization: 0.01
      dead_band: 0.005
      disturbance:
        torque: 0.001
        noise: 0.0001
  n_envs: 128
  env_wrapper:
  - agents.residual.ResidualWrapper:
      base_controller: null
      scale: 0.1
train.py:
  vec_env: batched
  eval:
    every: 5000000
    episodes: 10
    seed: 1000
  checkpoint_every: 5000000
  save_replay_buffer: true
  observation_transform: linear
  clone: null
  critic_warmup: 0
  past_actions: 2
  student: null
