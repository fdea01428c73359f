# A pure linear ARS policy on the sensor observation (observation: sensors, 16 entries: the 14
# readings and the two time entries) on the easy challenge tier (scole_gym.envs.challenge.TIERS
# ["easy"]), scole_gym/OrbitSlew-v0, roll20:
#
#     python train.py --hyperparams agents/hyperparams/sensors_pure/OrbitSlew-v0_ars.yml --seed 0 --out runs/ars_sensors_pure_s0
#
# The settings of hard/OrbitSlew-v0_ars.yml (the env's bang-bang reference does the slew, the
# feedback applied = 0.1 a, a = clip(W x, -1, 1), from the zero policy, on the linear
# observation) with memory: x is the last 4 observations side by side (frame_stack: 4, SB3's
# VecFrameStack convention: oldest first, zeros before the first) and the policy's last 2
# actions (past_actions: 2).  Measured: docs/results.md (the challenge tiers, the sensor
# observation).
#
# rl-zoo3 reads only the first section: it trains sb3-contrib's sequential ARS on the env's own
# observation without the stack and the past actions (train.py's section), its evaluation env
# from the command line only:
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/sensors_pure/OrbitSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" randomize:"{'initial': 1.0}" terminate_on_settle:False \
#         challenge:"'easy'" observation:"'sensors'"
scole_gym/OrbitSlew-v0:
  policy: LinearPolicy
  n_timesteps: 8000000
  n_delta: 16
  n_top: 8
  learning_rate: 0.02
  delta_std: 0.02
  n_eval_episodes: 4
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs: {maneuver: roll20, randomize: {initial: 1.0}, terminate_on_settle: false, challenge: easy, observation: sensors}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 0.1}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  frame_stack: 4
  past_actions: 2
  eval: {every: 2000000, episodes: 10, seed: 1000}
