# The learnability study's row ppo-gsde-linear (benchmarks/learnability.py; docs/results.md, 'The learnability study'):
#   PPO, linear policy on the linear observation, 10 % authority, gSDE: the exploration is a perturbation of the policy's weights (std 0.02 each, ARS's delta_std), held for each 64-step rollout
# Written once by benchmarks/make_study_files.py from the row's settings at e1aff98; the study reads this file.
# Trained alone as the study trains it (its budget a wall time: n_timesteps is never reached):
#   python benchmarks/learnability.py ppo-gsde-linear --minutes 3 --seed 0
#   python train.py --hyperparams benchmarks/study/ppo-gsde-linear_ppo.yml --max-minutes 3 --seed 0
# The learnability section: what the study reads beyond the configuration, and what train_run does not do of the row.
scole_gym/OrbitSlew-v0:
  n_timesteps: 1000000000000
  n_envs: 256
  normalize:
    norm_obs: false
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  n_steps: 64
  batch_size: 4096
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  target_kl: 0.02
  use_sde: true
  sde_sample_freq: -1
  policy_kwargs: 'dict(net_arch={''vf'': [64, 64], ''pi'': []}, activation_fn=nn.Tanh, log_std_init=-3.9, full_std=True)'
  env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
    terminate_on_settle: false
  policy: MlpPolicy
  env_wrapper:
  - agents.residual.ResidualWrapper:
      base_controller: null
      scale: 0.1
  - scole_gym.wrappers.AsinhRoundTrip
train.py:
  vec_env: batched
  eval:
    every: 1000000000000
    episodes: 3
    seed: 1000
  checkpoint_every: 1000000000000
  save_replay_buffer: true
  observation_transform: linear
  clone: null
  critic_warmup: 0
  student: null
learnability:
  row: ppo-gsde-linear
  what: 'PPO, linear policy on the linear observation, 10 % authority, gSDE: the exploration is a perturbation of the policy''s
    weights (std 0.02 each, ARS''s delta_std), held for each 64-step rollout'
  learner: ppo
  eval_env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
  missing: []
