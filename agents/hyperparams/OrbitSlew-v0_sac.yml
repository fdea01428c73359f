# SAC on scole_gym/OrbitSlew-v0 (roll20, perturbation dynamics), residual over TimeOptimal.
#
# Same task design as OrbitSlew-v0_ppo.yml (residual over time-optimal, scale 0.02, reference
# "none", initial deviations randomized, fixed-length training records, return normalization
# only).  Not tuned beyond that.  SAC's initial exploration (uniform actions for learning_starts
# steps, then a policy std near 1) is much wider than PPO's: at scale 0.02 that is 2 % of the
# limits, inside the 5 % the base keeps for feedback.  best/ keeps the best-evaluated model.
#
# Budget: SAC is bound by its gradient steps, not by the env (175 steps/s measured for [128,
# 128] with one gradient step every 2 env steps, one core, Dec 2026), so 100k steps take about
# 10 minutes (docs/performance.md: SAC on both vec envs).
#
# rl-zoo3 (it trains on env_kwargs below but builds its evaluation env from the command line
# only, so the command repeats them as --eval-env-kwargs; docs/training.md):
#
#     python -m rl_zoo3.train --algo sac --env scole_gym/OrbitSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/OrbitSlew-v0_sac.yml \
#         --eval-env-kwargs maneuver:"'roll20'" dynamics:"'perturbation'" n_modes:10 \
#         reference:"'none'" terminate_on_settle:False randomize:"{'initial': 1.0}"
scole_gym/OrbitSlew-v0:
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128])"
  n_timesteps: 100000
  n_envs: 1
  buffer_size: 100000
  learning_starts: 5000
  batch_size: 256
  train_freq: 2
  gradient_steps: 1
  learning_rate: 3.0e-4
  gamma: 0.995
  tau: 0.005
  ent_coef: auto
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  env_kwargs: {maneuver: roll20, dynamics: perturbation, n_modes: 10, reference: none, terminate_on_settle: false, randomize: {initial: 1.0}}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: time-optimal, scale: 0.02}
    - scole_gym.wrappers.AsinhObservation  # what the policy observes (observation_transform: asinh)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  eval: {every: 20000, episodes: 3, seed: 1000}
  save_replay_buffer: true
