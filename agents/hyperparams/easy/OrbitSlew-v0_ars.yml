# The ARS residual over TimeOptimal (agents/hyperparams/OrbitSlew-v0_ars.yml) trained on the
# easy challenge tier (scole_gym.envs.challenge.TIERS["easy"]: a 50 Hz actuator lag, a rate
# limit of 50 limits per second, quantization and a dead band of 0.1 % of the limit, a
# disturbance torque of 1e-4 of the torque limit, the load cost; no structural uncertainty; on
# the state observation the tier's sensing entries do not apply). TimeOptimal plans on the
# nominal, ideal model and settles roll20 on this tier as on the ideal one (4.84 s,
# docs/results/challenge_tiers/results.md); the settings are those of medium/OrbitSlew-v0_ars.yml,
# so that the tiers' learned rows differ by the tier alone.
#
#     python train.py --hyperparams agents/hyperparams/easy/OrbitSlew-v0_ars.yml --seed 0 --out runs/ars_easy_s0
#
# rl-zoo3 (its evaluation env from the command line only, so the command repeats the env kwargs):
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/easy/OrbitSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" reference:"'none'" randomize:"{'initial': 1.0}" challenge:"'easy'"
scole_gym/OrbitSlew-v0:
  policy: LinearPolicy
  n_timesteps: 8000000
  n_delta: 16
  n_top: 8
  learning_rate: 0.01
  delta_std: 0.02
  n_eval_episodes: 8
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs: {maneuver: roll20, reference: none, randomize: {initial: 1.0}, challenge: easy}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: time-optimal, scale: 0.02}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  eval: {every: 2000000, episodes: 10, seed: 1000}
