scole_gym/OrbitSlew-v0:
  policy: LinearMlpPolicy
  policy_kwargs: 'dict(net_arch={''pi'': [64, 64], ''vf'': [64, 64]}, activation_fn=nn.Tanh,
    log_std_init=-3.0)'
  n_timesteps: 5000000
  n_envs: 256
  n_steps: 64
  batch_size: 4096
  n_epochs: 5
  learning_rate: 0.0003
  target_kl: 0.02
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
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
train.py:
  vec_env: batched
  eval:
    every: 500000
    episodes: 10
    seed: 1000
  checkpoint_every: 500000
  save_replay_buffer: true
  observation_transform: asinh
  clone: lqr
  critic_warmup: 1000000
