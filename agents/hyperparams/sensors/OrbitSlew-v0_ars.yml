# An ARS residual over LQG on the sensor observation (observation: sensors, 16 entries: the 14
# readings and the two time entries) on the easy challenge tier (scole_gym.envs.challenge.TIERS
# ["easy"]), scole_gym/OrbitSlew-v0, roll20:
#
#     python train.py --hyperparams agents/hyperparams/sensors/OrbitSlew-v0_ars.yml --seed 0 --out runs/ars_sensors_s0
#
# LQG (baselines.LQG) filters the sensors (its Kalman filter is the memory) and settles the easy
# tier; the residual's linear policy adds clip(W x, -1, 1) * 0.05 of the limits, where x is the
# last 3 observations side by side (frame_stack: 3, SB3's VecFrameStack convention: oldest first,
# zeros before the first) and the policy's last 2 actions (past_actions: 2).  From the zero
# policy it starts at LQG.  The batched env keeps one LQG filter per copy
# (agents.residual.PER_COPY_BASES).  Measured: docs/results.md (the challenge tiers, the
# sensor observation).
#
# rl-zoo3 reads only the first section: it trains sb3-contrib's sequential ARS on the env's own
# observation without the stack and the past actions (train.py's section), its evaluation env
# from the command line only:
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/sensors/OrbitSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" randomize:"{'initial': 1.0}" challenge:"'easy'" observation:"'sensors'"
scole_gym/OrbitSlew-v0:
  policy: LinearPolicy
  n_timesteps: 600000
  n_delta: 8
  n_top: 4
  learning_rate: 0.02
  delta_std: 0.05
  n_eval_episodes: 2
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs: {maneuver: roll20, randomize: {initial: 1.0}, challenge: easy, observation: sensors}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: lqg, scale: 0.05}
    - scole_gym.wrappers.AsinhObservation  # what the policy observes (observation_transform: asinh)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  frame_stack: 3
  past_actions: 2
  eval: {every: 200000, episodes: 10, seed: 1000}
