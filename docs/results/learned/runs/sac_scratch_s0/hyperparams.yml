scole_gym/OrbitSlew-v0:
  policy: LinearActorPolicy
  policy_kwargs: 'dict(net_arch={''pi'': [], ''qf'': [256, 256]}, log_std_init=-0.5108,
    linear_scale=30.0)'
  n_timesteps: 450000
  n_envs: 16
  buffer_size: 30000
  learning_starts: 10000
  batch_size: 256
  train_freq: 4
  gradient_steps: 8
  learning_rate: 0.0003
  gamma: 0.96
  tau: 0.005
  ent_coef: 0.0001
  use_sde: true
  use_sde_at_warmup: true
  sde_sample_freq: -1
  normalize:
    norm_obs: false
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
    terminate_on_settle: false
    control_dt: 0.5
    reward_weights:
      time: 0.0
      settle_bonus: 0.0
  env_wrapper:
  - agents.residual.ResidualWrapper:
      base_controller: null
      scale: 0.1
train.py:
  vec_env: batched
  eval:
    every: 50000
    episodes: 10
    seed: 1000
  checkpoint_every: 50000
  save_replay_buffer: true
  observation_transform: asinh
  clone: null
  critic_warmup: 5000
