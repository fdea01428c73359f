# The ARS residual over TimeOptimal (agents/hyperparams/OrbitSlew-v0_ars.yml) trained on the
# medium challenge tier (scole_gym.envs.challenge.TIERS["medium"]: a 20 Hz actuator lag, a rate
# limit of 20 limits per second, quantization and a dead band, a disturbance torque, the
# structure +-5 % per episode with a +2 % stiffness drift, the load cost; on the state
# observation the tier's sensing entries do not apply): TimeOptimal plans on the nominal, ideal
# model and its settling on roll20 goes from 4.84 s to 6.83 s on this tier
# (docs/results/challenge_tiers/results.md); the residual learns what the tier costs it.
#
#     python train.py --hyperparams agents/hyperparams/medium/OrbitSlew-v0_ars.yml --seed 0 --out runs/ars_medium_s0
#
# rl-zoo3 (its evaluation env from the command line only, so the command repeats the env kwargs):
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/medium/OrbitSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" reference:"'none'" randomize:"{'initial': 1.0}" challenge:"'medium'"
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
  env_kwargs: {maneuver: roll20, reference: none, randomize: {initial: 1.0}, challenge: medium}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: time-optimal, scale: 0.02}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  eval: {every: 2000000, episodes: 10, seed: 1000}
