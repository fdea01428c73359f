scole_gym/OrbitSlew-v0:
  policy: LinearMlpPolicy
  policy_kwargs: 'dict(net_arch={''pi'': [256, 256], ''vf'': [64, 64]}, activation_fn=nn.Tanh,
    log_std_init=-4.0, saturate_linear=True)'
  n_timesteps: 2000000
  n_envs: 64
  n_steps: 64
  batch_size: 4096
  n_epochs: 5
  learning_rate: 0.0003
  target_kl: 0.01
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize:
    norm_obs: false
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  env_kwargs:
    maneuver:
      axis: random
      angle_deg:
      - 5
      - 30
      n: 64
      seed: 29000
    reference: none
    dynamics: perturbation
    randomize:
      initial: 1.0
    terminate_on_settle: false
train.py:
  vec_env: batched
  eval:
    every: 250000
    episodes: 10
    seed: 1000
  checkpoint_every: 250000
  save_replay_buffer: true
  observation_transform: asinh
  clone: null
  critic_warmup: 200000
  student:
    teacher:
      episodes: 4
      initial: 1.0
      teachers:
      - time-optimal
      - tracking-lqr
    root: data/teacher
    workers: 1
    base: lqr
    epochs: 30
    batch_size: 4096
    learning_rate: 0.001
    dagger:
      rounds: 3
      maneuvers: 16
      epochs: 5
