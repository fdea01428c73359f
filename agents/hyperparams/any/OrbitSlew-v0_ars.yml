# One pure linear policy for every slew: Augmented Random Search on scole_gym/OrbitSlew-v0 with the
# maneuver distribution (an axis uniform on the sphere, an angle uniform in 5-30 deg, drawn at
# every reset from the env's library of 32 maneuvers; needs the contrib extra: pip install -e ".[contrib]").
#
#     python train.py --hyperparams agents/hyperparams/any/OrbitSlew-v0_ars.yml --out runs/any_ars_0
#
# The settings are those of the roll20 pure file (agents/hyperparams/pure/OrbitSlew-v0_ars.yml)
# with the distribution in place of roll20.  The policy is the whole feedback on top of the env's
# bang-bang reference for the episode's maneuver (no classical controller in the loop, no
# re-planning): applied = 0.1 a, a = clip(W x, -1, 1), x the observation in linear units
# (observation_transform: linear: the state relative to the reference in tolerances; the two
# time entries and the target's three, the slew's rotation vector over pi, as they are), so the
# policy is a linear state feedback plus a linear function of the target and the time.  On the
# distribution the observation carries the target (observe_target, on by default), and the record
# is the library's longest slew plus 40 s (77 s).  A policy trained here flies any fixed maneuver
# inside the distribution: env_kwargs={"maneuver": (axis, angle_deg)} (agents.load gives it the
# target entries and the record).  Results: docs/results.md, "One policy for every slew".
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/any/OrbitSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"{'axis': 'random', 'angle_deg': [5, 30]}" randomize:"{'initial': 1.0}" \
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
  env_kwargs: {maneuver: {axis: random, angle_deg: [5, 30]}, randomize: {initial: 1.0}, terminate_on_settle: false}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 0.1}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  eval: {every: 2500000, episodes: 10, seed: 1000}
