# A linear residual over TimeOptimal on scole_gym/LabSlew-v0, roll20 (the laboratory article hung
# from its cable), found by Augmented Random Search (the contrib extra: pip install -e ".[contrib]"):
#
#     python train.py --env LabSlew-v0 --algo ars
#
# As ../OrbitSlew-v0_ars.yml: applied = clip(base + 0.02 a, -1, 1), base the TimeOptimal
# controller (reference "none"), a = clip(W x, -1, 1) a linear feedback of the observation in
# linear units, starting from W = 0 (the base itself).  The pure linear policy for the laboratory:
# pure/LabSlew-v0_ars.yml.  Learnability study and results: docs/results.md.
#
# rl-zoo3 (it trains on env_kwargs below but builds its evaluation env from the command line
# only, so the command repeats them as --eval-env-kwargs; docs/training.md):
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/LabSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/LabSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" reference:"'none'" randomize:"{'initial': 1.0}"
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
  env_kwargs: {maneuver: roll20, reference: none, randomize: {initial: 1.0}}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: time-optimal, scale: 0.02}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  eval: {every: 2000000, episodes: 10, seed: 1000}
