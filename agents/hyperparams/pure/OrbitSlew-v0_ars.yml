# A pure linear policy (no base controller) found by Augmented Random Search on
# scole_gym/OrbitSlew-v0, roll20 (needs the contrib extra: pip install -e ".[contrib]").
#
#     python train.py --algo ars --out runs/pure_ars_0
#     python train.py --algo ars --hyperparams agents/hyperparams/pure/OrbitSlew-v0_ars.yml --out runs/pure_ars_0
#
# The policy is the whole feedback on top of the env's bang-bang reference (the default
# reference: the zero-order maneuver is applied, the action is added to it), with no stabilizing
# controller under it: applied = 0.1 a, a = clip(W x, -1, 1), with x the observation in linear
# units (observation_transform: linear, the asinh undone, one unit = one tolerance), so that the
# policy is a linear state feedback.  agents.ars.BatchedARS flies the 2 n_delta candidates x
# n_eval_episodes episodes in one batched env (n_envs = 2 x 16 x 4 = 128, derived), each pair of
# mirror candidates from the same randomized initial states.  Episodes run on to the end of the
# record after they settle (terminate_on_settle: false): the env's settled flag comes on at the
# first sample inside the band, so an episode that ended there would not pay for a policy that
# drifts out again (measured: 80 % of 20 episodes settled for good when training ended on the
# flag, 100 % when it ran on; docs/results.md, the learnability table).
# rl-zoo3 reads only the first section: it trains sb3-contrib's sequential ARS on the env's own
# (asinh) observation; it trains on env_kwargs below but builds its evaluation env from the
# command line only, so the command repeats them as --eval-env-kwargs (docs/training.md):
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/pure/OrbitSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" randomize:"{'initial': 1.0}" \
#         terminate_on_settle:False
scole_gym/OrbitSlew-v0:
  policy: LinearPolicy
  n_timesteps: 25000000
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
  eval: {every: 2500000, episodes: 10, seed: 1000}
