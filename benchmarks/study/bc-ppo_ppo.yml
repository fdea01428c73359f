# The learnability study's row bc-ppo (benchmarks/learnability.py; docs/results.md, 'The learnability study'):
#   PPO from a policy cloned from TrackingLQR (MLP 64x64, full authority)
# Written once by benchmarks/make_study_files.py from the row's settings at e1aff98; the study reads this file.
# Trained alone as the study trains it (its budget a wall time: n_timesteps is never reached):
#   python benchmarks/learnability.py bc-ppo --minutes 3 --seed 0
#   python train.py --hyperparams benchmarks/study/bc-ppo_ppo.yml --max-minutes 3 --seed 0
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
  use_sde: false
  sde_sample_freq: -1
  policy_kwargs: 'dict(net_arch={''vf'': [64, 64], ''pi'': [64, 64]}, activation_fn=nn.Tanh, log_std_init=-3.0)'
  env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
    terminate_on_settle: false
  policy: MlpPolicy
  env_wrapper:
  - scole_gym.wrappers.AsinhObservation
train.py:
  vec_env: batched
  eval:
    every: 1000000000000
    episodes: 3
    seed: 1000
  checkpoint_every: 1000000000000
  save_replay_buffer: true
  observation_transform: asinh
  clone: null
  critic_warmup: 0
  student: null
  behaviour_cloning:
    teacher: tracking-lqr
    episodes: 64
    epochs: 300
    batch_size: 4096
    learning_rate: 0.001
learnability:
  row: bc-ppo
  what: PPO from a policy cloned from TrackingLQR (MLP 64x64, full authority)
  learner: bc-ppo
  eval_env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
  clone_env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
  missing: []
