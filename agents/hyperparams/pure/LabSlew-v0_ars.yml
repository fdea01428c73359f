# A pure linear policy on scole_gym/LabSlew-v0, roll20 (the laboratory article hung from its
# cable), found by Augmented Random Search (the contrib extra: pip install -e ".[contrib]"):
#
#     python train.py --env LabSlew-v0 --hyperparams agents/hyperparams/pure/LabSlew-v0_ars.yml
#
# As OrbitSlew-v0_ars.yml here: the whole feedback on the env's bang-bang reference at 10 %
# authority, applied = 0.1 clip(W x, -1, 1) with x the observation in linear units, no base
# controller, training episodes running on after they settle (terminate_on_settle: false).
# Learnability study and results: docs/results.md.
#
# rl-zoo3 (it trains on env_kwargs below but builds its evaluation env from the command line
# only, so the command repeats them as --eval-env-kwargs; docs/training.md):
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/LabSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/pure/LabSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" randomize:"{'initial': 1.0}" \
#         terminate_on_settle:False
scole_gym/LabSlew-v0:
  policy: LinearPolicy
  n_timesteps: 30000000
  n_delta: 16
  n_top: 8
  learning_rate: 0.02
  delta_std: 0.02
  n_eval_episodes: 4
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs: {maneuver: roll20, randomize: {initial: 1.0}, terminate_on_settle: false}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 0.1}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  eval: {every: 5000000, episodes: 10, seed: 1000}
