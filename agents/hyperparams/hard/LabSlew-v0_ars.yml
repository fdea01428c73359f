# A linear ARS residual over a detuned LQR on the hard challenge tier in the laboratory
# (scole_gym.envs.challenge.TIERS["hard"]: a one-step action delay and a one-step observation
# delay, a 10 Hz actuator lag, a rate limit of 10 limits per second, quantization and a dead
# band, a disturbance torque, the structure +-10 % per episode with a +-5 % stiffness drift of
# random sign, the load cost; on the state observation the tier's sensing entries do not apply),
# scole_gym/LabSlew-v0, roll20 (the laboratory article hung from its cable), where none of the
# classical controllers at their default tuning settles an episode (docs/results/challenge_tiers/
# results.md).  The result: the base alone (LQR, r = 1000) settles 16 of 20 held-out hard
# episodes, and the residual's 3 seeds 16, 15 and 15 (docs/results.md, "The laboratory's hard
# tier"): it does not beat its base, and a retuned classical controller meets this tier.
#
#     python train.py --env LabSlew-v0 --hyperparams agents/hyperparams/hard/LabSlew-v0_ars.yml --seed 0 --out runs/ars_lab_hard_s0
#
# The base: LQR on the env's bang-bang reference with the input weight r = 1000 (the default is
# 1): the default gain oscillates with the tier's two steps of delay, r = 300 and 500 still do,
# r = 1000 and 2000 settle the held-out episodes the structure lets a state feedback settle.  The
# residual, applied = base + 0.1 a, a = clip(W x, -1, 1), from W = 0 (the base itself), on the
# linear observation with the policy's own last two actions (past_actions: 2), is scored by the
# settling time (ars_objective: settling_time) with 8 episodes per candidate and a step of 0.01.
# Tried first, on seed 0 (docs/results.md, the challenge tiers): the orbit's hard file as it is
# (a pure policy on the bang-bang reference, residual scale 0.1, 16 M steps) and at scale 0.3
# with 32 M steps; this residual scored by the return, and by the settling time with 4
# episodes per candidate and a step of 0.02.
# rl-zoo3 reads only the first section: it trains sb3-contrib's sequential ARS on the env's own
# (asinh) observation by the return, without the past actions; its evaluation env from the
# command line only, so the command repeats the env kwargs:
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/LabSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/hard/LabSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"'roll20'" randomize:"{'initial': 1.0}" \
#         terminate_on_settle:False challenge:"'hard'"
scole_gym/LabSlew-v0:
  policy: LinearPolicy
  n_timesteps: 16000000
  n_delta: 16
  n_top: 8
  learning_rate: 0.01
  delta_std: 0.02
  n_eval_episodes: 8
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs: {maneuver: roll20, randomize: {initial: 1.0}, terminate_on_settle: false, challenge: hard}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: lqr, scale: 0.1, base_kwargs: {r: 1000.0}}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  past_actions: 2
  ars_objective: settling_time
  eval: {every: 4000000, episodes: 10, seed: 1000}
