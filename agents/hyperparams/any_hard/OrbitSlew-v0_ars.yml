# The one policy for every slew (any/OrbitSlew-v0_ars.yml: a pure linear ARS policy on the env's
# bang-bang reference, observing the target; the library of 32 maneuvers, any axis, 5-30 deg)
# trained on the hard challenge tier's delays, actuators and disturbance
# (scole_gym.envs.challenge.TIERS["hard"] without its structural uncertainty: one-step action
# and observation delays, a 10 Hz actuator lag, a rate limit of 10 limits per second, a
# quantization of 1 % and a dead band of 0.5 % of the limit, a disturbance torque of 1e-3 of the
# torque limit plus noise; on the state observation the tier's sensing entries do not apply),
# with the policy's own last two actions in its observation (past_actions: 2, as
# hard/OrbitSlew-v0_ars.yml). The structure is left nominal in training: the hard tier's 9
# structures (the nominal and 8 variants) x 8 drift segments x 2 signs of the library's 32
# maneuvers are more perturbation models than this machine holds (docs/scole.md), and its
# nonlinear batched env runs at 0.08x of the plain nonlinear batch with 128 copies
# (docs/performance.md, "A challenge tier on the nonlinear batch"). It is scored on the whole hard tier, structure
# and drift included, on the nonlinear dynamics (docs/results/challenge_tiers/distribution).
#
#     python train.py --hyperparams agents/hyperparams/any_hard/OrbitSlew-v0_ars.yml --seed 0 --out runs/ars_any_hard_s0 --no-baselines
#
# rl-zoo3 reads only the first section: it trains sb3-contrib's sequential ARS on the env's own
# (asinh) observation, without the past actions; its evaluation env from the command line only,
# so the command repeats the env kwargs:
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/any_hard/OrbitSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"{'axis': 'random', 'angle_deg': [5, 30]}" randomize:"{'initial': 1.0}" \
#         terminate_on_settle:False challenge:"{'action_delay': 1, 'observation_delay': 1, 'lag_hz': 10.0, 'rate_limit': 10.0, 'quantization': 0.01, 'dead_band': 0.005, 'disturbance': {'torque': 0.001, 'noise': 0.0001}}"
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
  env_kwargs:
    maneuver: {axis: random, angle_deg: [5, 30]}
    randomize: {initial: 1.0}
    terminate_on_settle: false
    challenge: {action_delay: 1, observation_delay: 1, lag_hz: 10.0, rate_limit: 10.0, quantization: 0.01, dead_band: 0.005,
                disturbance: {torque: 0.001, noise: 0.0001}}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 0.1}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  past_actions: 2
  eval: {every: 5000000, episodes: 10, seed: 1000}
