# The learnability study's row nothing (benchmarks/learnability.py; docs/results.md, 'The learnability study'):
#   doing nothing: the bang-bang reference alone
# Written once by benchmarks/make_study_files.py from the row's settings at e1aff98; the study reads this file.
# Trains nothing (n_timesteps 0: ARS's zero policy, flown untrained):
#   python benchmarks/learnability.py nothing --seed 0
#   python train.py --hyperparams benchmarks/study/nothing_ars.yml --seed 0
# The learnability section: what the study reads beyond the configuration, and what train_run does not do of the row.
scole_gym/OrbitSlew-v0:
  n_timesteps: 0
  policy: LinearPolicy
  n_delta: 1
  n_eval_episodes: 1
  zero_policy: true
  env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
  n_envs: 2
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
learnability:
  row: nothing
  what: 'doing nothing: the bang-bang reference alone'
  learner: none
  eval_env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
  missing: []
