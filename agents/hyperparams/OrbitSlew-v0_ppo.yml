# PPO on scole_gym/OrbitSlew-v0 (roll20, perturbation dynamics): the default agent of train.py,
# a residual policy over TimeOptimal (the flexible time-optimal LP command with LQR feedback).
#
# Why a residual over time-optimal (reference "none": the action is the whole command):
# * it is the only base that uses the reflector forces during the slew, so the agent starts at
#   1.02-1.07 x the flexible bound (4.35-4.57 s against 4.25 s) instead of TrackingLQR's 12.70 s
#   on the bang-bang reference (2.99 x); a residual of a few per cent of the limits cannot turn
#   the 13 s shuttle-moment slew into a 4 s one, and a pure policy has to discover both the slew
#   and a stabilizing feedback of a double integrator held to 0.02 deg (see the pure files);
# * on the nonlinear dynamics the base plans on the nonlinear plant (TimeOptimal's successive
#   convexification) and settles at 4.35 s (4.41 s mean on 20 randomized episodes), so the
#   gap a correction could close there is small; this file trains on the perturbation model, as
#   the comparison requires.
# * randomize {initial: 1}: a uniform initial deviation of one observation scale unit per state
#   entry (0.02 deg, the matching modal amplitudes and rates), so training and the evaluation
#   episodes differ; without it every episode of the deterministic env is the same one.
# * residual scale 0.02 (2 % of each limit; the LP keeps 5 % for feedback) and log_std_init -2
#   (exploration std 0.27 % of the limits): the settle criterion (0.02 deg, E_ref/4, 0.002 deg/s
#   held 3.6 s) is tight -- white noise added to TrackingLQR delays it by 0.3 s at 0.3 % of the
#   limits and at 1 % no episode settles.
# * terminate_on_settle false: train on the fixed-length records the shared evaluator measures.
# * normalize: the observation is already scaled (asinh of tolerance units), so only the
#   return is normalized (per-step rewards are ~1e-3).
# * small steps (lr 1e-4, clip 0.1, target_kl 0.01, 8192-step rollouts): the base is near the
#   bound, so large noisy updates only random-walk away from it.  best/ keeps the best-evaluated
#   model (the 0-step evaluation is the base itself plus the untrained policy's mean).
#
# Budget: 600k steps.  Its former recorded runs stayed within 1 % of their base and were withdrawn
# (their models were not kept); the default agent is now the ARS residual (OrbitSlew-v0_ars.yml,
# docs/results.md).  Training throughput of this file on both vec envs: docs/performance.md.
#
# rl-zoo3 (it trains on env_kwargs below but builds its evaluation env from the command line
# only, so the command repeats them as --eval-env-kwargs; docs/training.md):
#
#     python -m rl_zoo3.train --algo ppo --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/OrbitSlew-v0_ppo.yml \
#         --eval-env-kwargs maneuver:"'roll20'" dynamics:"'perturbation'" n_modes:10 \
#         reference:"'none'" terminate_on_settle:False randomize:"{'initial': 1.0}"
scole_gym/OrbitSlew-v0:
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-2.0)"
  n_timesteps: 600000
  n_envs: 8
  n_steps: 1024
  batch_size: 512
  n_epochs: 5
  learning_rate: 1.0e-4
  target_kl: 0.01
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  env_kwargs: {maneuver: roll20, dynamics: perturbation, n_modes: 10, reference: none, terminate_on_settle: false, randomize: {initial: 1.0}}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: time-optimal, scale: 0.02}
    - scole_gym.wrappers.AsinhObservation  # what the policy observes (observation_transform: asinh)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched    # every copy in one native batched env (agents.batched): the same episodes, faster
  eval: {every: 100000, episodes: 3, seed: 1000}
