# The laboratory residual scored by the settling time it is judged by: as ../LabSlew-v0_ars.yml
# (a linear residual over TimeOptimal on scole_gym/LabSlew-v0, roll20, reference "none", scale
# 0.02, from W = 0), but BatchedARS scores each candidate by minus the mean settling time of its
# episodes as the evaluation measures it (ars_objective: settling_time, agents/ars.py: the first
# sample of the record's final run in the 0.02 deg band), not by the return.  The return's time
# term stops at the env's own settle test (the error, the vibration energy and the rate in
# specification for a dwell), which in the laboratory comes 0.5 s after the error has entered the
# band for good on most episodes and misses an error that leaves the band after it; so the
# episodes fly on to max_time_s (terminate_on_settle: false), 6 s, past every last exit of
# TimeOptimal's (at most 4.5 s on the 20 held-out episodes).  Results: docs/results.md.
#
#     python train.py --env LabSlew-v0 --hyperparams agents/hyperparams/settle/LabSlew-v0_ars.yml --seed 0
#
# rl-zoo3 knows no ars_objective (a key of the train.py section): it trains the same residual on
# the return of these 6-s episodes (docs/training.md):
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/LabSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/settle/LabSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" reference:"'none'" randomize:"{'initial': 1.0}" terminate_on_settle:False max_time_s:6.0
scole_gym/LabSlew-v0:
  policy: LinearPolicy
  n_timesteps: 12000000
  n_delta: 16
  n_top: 8
  learning_rate: 0.02
  delta_std: 0.02
  n_eval_episodes: 4
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs: {maneuver: roll20, reference: none, randomize: {initial: 1.0}, terminate_on_settle: false, max_time_s: 6.0}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: time-optimal, scale: 0.02}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  ars_objective: settling_time
  eval: {every: 2000000, episodes: 10, seed: 1000}
