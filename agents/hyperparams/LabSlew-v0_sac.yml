# SAC on scole_gym/LabSlew-v0, residual over LQR.
#
# Not tuned: the settings of OrbitSlew-v0_sac.yml, with base "lqr" and residual scale 0.05 (see
# LabSlew-v0_ppo.yml for why) and gamma 0.998 (0.02 s control interval: a horizon of about
# 500 steps = 10 s).  Budget: SAC is bound by its gradient steps, not by the env, so the orbit
# measurement (175 steps/s on one core) sizes it the same: 180k steps, about 17 minutes.
#
# rl-zoo3 (it trains on env_kwargs below but builds its evaluation env from the command line
# only, so the command repeats them as --eval-env-kwargs; docs/training.md):
#
#     python -m rl_zoo3.train --algo sac --env scole_gym/LabSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/LabSlew-v0_sac.yml \
#         --eval-env-kwargs maneuver:"'roll20'" dynamics:"'perturbation'" n_modes:10 \
#         terminate_on_settle:False
scole_gym/LabSlew-v0:
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128])"
  n_timesteps: 180000
  n_envs: 1
  buffer_size: 180000
  learning_starts: 5000
  batch_size: 256
  train_freq: 2
  gradient_steps: 1
  learning_rate: 3.0e-4
  gamma: 0.998
  tau: 0.005
  ent_coef: auto
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  env_kwargs: {maneuver: roll20, dynamics: perturbation, n_modes: 10, terminate_on_settle: false}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: lqr, scale: 0.05}
    - scole_gym.wrappers.AsinhObservation  # what the policy observes (observation_transform: asinh)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  eval: {every: 20000, episodes: 3, seed: 1000}
  save_replay_buffer: true
