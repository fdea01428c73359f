# One linear policy for every slew on a structure known only roughly: the any-slew ARS file
# (agents/hyperparams/any/OrbitSlew-v0_ars.yml) trained with structural randomization at the
# robustness table's +-10 % level (benchmarks/robustness.py, randomize(0.1)): 8 structures whose
# mast stiffnesses (EI_x, EI_y, GJ) and masses (reflector, mast per length) are the nominal's
# times 1 + 0.1 U(-1, 1), each factor drawn on its own, the damping ratio +-50 %; each reset
# flies one of them or the nominal, with the randomized initial state.  variant_seed: 1 draws
# 8 structures other than the benchmark's (variant_seed 0, the default), so that the table's
# structures are held out from training as its episodes (seeds 940000 on) are.
#
#     python train.py --hyperparams agents/hyperparams/robust/OrbitSlew-v0_ars.yml --seed S --out runs/ars_robust_sS
#
# Everything else is the any file's (the policy is the whole feedback on top of the env's
# bang-bang reference for the episode's maneuver, applied = 0.1 a, a = clip(W x, -1, 1), x the
# observation in linear units, the maneuver drawn from the env's library of 32), with 10 M steps
# in place of 25 M.  Results: docs/results.md, "One policy for every slew, trained on +-10 % structure".
#
#     python -m rl_zoo3.train --algo ars --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/robust/OrbitSlew-v0_ars.yml \
#         --eval-env-kwargs maneuver:"{'axis': 'random', 'angle_deg': [5, 30]}" \
#         randomize:"{'initial': 1.0, 'stiffness': 0.1, 'mass': 0.1, 'damping': 0.5, 'n_variants': 8, 'variant_seed': 1}" \
#         terminate_on_settle:False
scole_gym/OrbitSlew-v0:
  policy: LinearPolicy
  n_timesteps: 10000000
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
    randomize: {initial: 1.0, stiffness: 0.1, mass: 0.1, damping: 0.5, n_variants: 8, variant_seed: 1}
    terminate_on_settle: false
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 0.1}
    - scole_gym.wrappers.AsinhRoundTrip  # what the policy observes (observation_transform: linear)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  observation_transform: linear
  eval: {every: 2500000, episodes: 10, seed: 1000}
