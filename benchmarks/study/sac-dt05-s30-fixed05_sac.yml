# The learnability study's row sac-dt05-s30-fixed05 (benchmarks/learnability.py; docs/results.md, 'The learnability study'):
#   sac-dt05-s30-fixed with the noise held at 0.05 per tolerance
# Written once by benchmarks/make_study_files.py from the row's settings at e1aff98; the study reads this file.
# Trained alone as the study trains it (its budget a wall time: n_timesteps is never reached):
#   python benchmarks/learnability.py sac-dt05-s30-fixed05 --minutes 3 --seed 0
#   python train.py --hyperparams benchmarks/study/sac-dt05-s30-fixed05_sac.yml --max-minutes 3 --seed 0
# The learnability section: what the study reads beyond the configuration, and what train_run does not do of the row.
scole_gym/OrbitSlew-v0:
  n_timesteps: 1000000000000
  n_envs: 16
  normalize:
    norm_obs: false
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  train_freq: 4
  gradient_steps: 8
  n_steps: 1
  learning_rate: 0.0003
  gamma: 0.96
  tau: 0.005
  ent_coef: 0.0001
  target_entropy: auto
  use_sde: true
  sde_sample_freq: -1
  use_sde_at_warmup: true
  policy_kwargs: 'dict(net_arch={''qf'': [256, 256], ''pi'': []}, log_std_init=0.4054651081081644, linear_scale=30.0, learn_log_std=False)'
  env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
    control_dt: 0.5
    terminate_on_settle: false
  policy: LinearActorPolicy
  env_wrapper:
  - agents.residual.ResidualWrapper:
      base_controller: null
      scale: 0.1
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
  critic_warmup: 5000
  student: null
learnability:
  row: sac-dt05-s30-fixed05
  what: sac-dt05-s30-fixed with the noise held at 0.05 per tolerance
  learner: sac
  eval_env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
    control_dt: 0.5
  missing: []
