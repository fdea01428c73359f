# The learnability study's row ars-horizon30 (benchmarks/learnability.py; docs/results.md, 'The learnability study'):
#   ARS as ars-linear, training episodes cut at 30 s (evaluated on the full 53 s)
# Written once by benchmarks/make_study_files.py from the row's settings at e1aff98; the study reads this file.
# Trained alone as the study trains it (its budget a wall time: n_timesteps is never reached):
#   python benchmarks/learnability.py ars-horizon30 --minutes 3 --seed 0
#   python train.py --hyperparams benchmarks/study/ars-horizon30_ars.yml --max-minutes 3 --seed 0
# The learnability section: what the study reads beyond the configuration, and what train_run does not do of the row.
scole_gym/OrbitSlew-v0:
  n_timesteps: 1000000000000
  n_delta: 16
  n_eval_episodes: 4
  n_top: 8
  learning_rate: 0.02
  delta_std: 0.02
  env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
    max_time_s: 30.0
  policy: LinearPolicy
  n_envs: 128
  normalize: false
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
  eval_env_kwargs:
    max_time_s: null
learnability:
  row: ars-horizon30
  what: ARS as ars-linear, training episodes cut at 30 s (evaluated on the full 53 s)
  learner: ars
  eval_env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
  missing: []
