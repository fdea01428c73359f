# The learnability study's row nothing (benchmarks/learnability.py; docs/results.md, 'The learnability study'):
#   doing nothing: the bang-bang reference alone
# Written once by benchmarks/make_study_files.py from the row's settings at e1aff98; the study reads this file.
# The learnability section: what the study reads beyond the configuration, and what train_run does not do of the row.
learnability:
  row: nothing
  what: 'doing nothing: the bang-bang reference alone'
  learner: none
  eval_env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
  env: scole_gym/OrbitSlew-v0
  missing:
  - 'training nothing: train_run trains n_timesteps >= 1; the study flies a zero policy'
