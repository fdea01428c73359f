# A pure linear policy found by Augmented Random Search on the hard challenge tier
# (scole_gym.envs.challenge.TIERS["hard"]: a one-step action delay and a one-step observation
# delay, a 10 Hz actuator lag, a rate limit of 10 limits per second, quantization and a dead
# band, a disturbance torque, the structure +-10 % per episode with a +-5 % stiffness drift, the
# load cost; on the state observation the tier's sensing entries do not apply), scole_gym/
# OrbitSlew-v0, roll20, where no classical controller settles an episode (LQR, TrackingLQR,
# TimeOptimal and InputShaped oscillate, LQG diverges: docs/results/challenge_tiers/results.md).
#
#     python train.py --hyperparams agents/hyperparams/hard/OrbitSlew-v0_ars.yml --seed 0 --out runs/ars_hard_s0
#
# The settings of pure/OrbitSlew-v0_ars.yml (the env's bang-bang reference does the slew, the
# tier's actuator challenges act on the feedback only; applied = 0.1 a, a = clip(W x, -1, 1),
# from the zero policy, on the linear observation) with the policy's own last two actions in
# its observation (past_actions: 2, agents.wrappers.PastActions: one for the action delay, one
# for the observation delay): the delayed plant is Markov on the observation and those, so W is
# a state feedback of the delayed plant.  3 seeds: 20/20, 19/20 and 20/20 of 20 held-out hard
# episodes on both dynamics, where LQR, TrackingLQR, TimeOptimal and InputShaped settle none.
# Without them (past_actions: 0) the same search settled 9/20, 20/20 and 20/20 on the
# perturbation model: they are not needed for every seed (docs/results.md, the challenge tiers).
# rl-zoo3 reads only the first section: it trains sb3-contrib's sequential ARS on the env's own
# (asinh) observation, without the past actions; its evaluation env from the command line only,
# so the command repeats the env kwargs:
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/hard/OrbitSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" randomize:"{'initial': 1.0}" \
#         terminate_on_settle:False challenge:"'hard'"
scole_gym/OrbitSlew-v0:
  policy: LinearPolicy
  n_timesteps: 16000000
  n_delta: 16
  n_top: 8
  learning_rate: 0.02
  delta_std: 0.02
  n_eval_episodes: 4
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs: {maneuver: roll20, randomize: {initial: 1.0}, terminate_on_settle: false, challenge: hard}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 0.1}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  past_actions: 2
  eval: {every: 4000000, episodes: 10, seed: 1000}
