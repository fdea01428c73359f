scole_gym/OrbitSlew-v0:
  policy: LinearActorPolicy
  policy_kwargs: 'dict(net_arch={''vf'': [64, 64]}, activation_fn=nn.Tanh, log_std_init=-3.9,
    full_std=True)'
  n_timesteps: 20000000
  n_envs: 64
  n_steps: 1060
  batch_size: 4096
  n_epochs: 5
  learning_rate: 0.0003
  target_kl: 0.02
  gamma: 0.999
  gae_lambda: 0.99
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: true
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
  env_wrapper:
  - agents.residual.ResidualWrapper:
      base_controller: null
      scale: 0.1
train.py:
  vec_env: batched
  eval:
    every: 2000000
    episodes: 10
    seed: 1000
  checkpoint_every: 2000000
  save_replay_buffer: true
  observation_transform: asinh
  clone: null
  critic_warmup: 0
