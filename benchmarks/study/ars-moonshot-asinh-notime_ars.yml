# The learnability study's row ars-moonshot-asinh-notime (benchmarks/learnability.py; docs/results.md, 'The learnability study'):
#   ars-moonshot-asinh with the weights on the two time entries set to zero after each ARS update (the flown policy a pure state feedback; the candidates still perturb them)
# Written once by benchmarks/make_study_files.py from the row's settings at e1aff98; the study reads this file.
# Trained alone as the study trains it (its budget a wall time: n_timesteps is never reached):
#   python benchmarks/learnability.py ars-moonshot-asinh-notime --minutes 3 --seed 0
#   python train.py --hyperparams benchmarks/study/ars-moonshot-asinh-notime_ars.yml --max-minutes 3 --seed 0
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
    reference: none
  policy: LinearPolicy
  n_envs: 128
  normalize: false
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
  ars_zero_time_weights: true
learnability:
  row: ars-moonshot-asinh-notime
  what: ars-moonshot-asinh with the weights on the two time entries set to zero after each ARS update (the flown policy a
    pure state feedback; the candidates still perturb them)
  learner: ars
  eval_env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
    reference: none
  missing: []
