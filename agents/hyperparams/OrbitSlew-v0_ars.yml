# The default agent of train.py (python train.py): a linear residual over TimeOptimal on
# scole_gym/OrbitSlew-v0, roll20, found by Augmented Random Search (the contrib extra:
# pip install -e ".[contrib]").
#
#     python train.py                      # this file, seed 0, runs/OrbitSlew-v0_ars_0
#
# applied = clip(base + 0.02 a, -1, 1): base the TimeOptimal controller (the flexible
# time-optimal LP command with LQR feedback, reference "none": the action is the whole command),
# a = clip(W x, -1, 1) a linear feedback of the observation in linear units (observation_transform:
# linear), starting from W = 0 (zero_policy: the base itself), so the search begins where the
# base is and cannot start worse.  agents.ars.BatchedARS flies 2 x 16 candidates x 4 episodes in
# one batched env (n_envs 128, derived; the base runs on the whole batch), mirror candidates from
# the same randomized initial states.  Learnability study and results: docs/results.md.
#
# rl-zoo3 (it trains on env_kwargs below but builds its evaluation env from the command line
# only, so the command repeats them as --eval-env-kwargs; docs/training.md):
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/OrbitSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" reference:"'none'" randomize:"{'initial': 1.0}"
scole_gym/OrbitSlew-v0:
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
