# SAC on scole_gym/OrbitSlew-v0 (roll20, perturbation dynamics), residual over TrackingLQR.
#
# Same task design as OrbitSlew-v0_ppo.yml (residual scale 0.02, fixed-length training records,
# return normalization only).  Not tuned beyond that; SAC's initial exploration (uniform actions
# for learning_starts steps, then a policy std near 1) is much wider than PPO's, so expect the
# first evaluations to be worse than the base; best/ keeps the best-evaluated model.
#
# Budget: SAC is bound by its gradient steps, not by the env.  Measured on one core
# (torch.set_num_threads(1), 2-core VM shared with other jobs, Dec 2026): 53 steps/s for
# [256, 256] with one gradient step per env step, 108 for [64, 64], 198 for [256, 256] with
# train_freq 4; this configuration ([128, 128], one gradient step every 2 env steps) 175 steps/s.
# 180k steps therefore take about 17 minutes (evaluations included): within the 20-minute limit.
scole_gym/OrbitSlew-v0:
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [128, 128]
  n_timesteps: 180000
  n_envs: 1
  buffer_size: 180000
  learning_starts: 5000
  batch_size: 256
  train_freq: 2
  gradient_steps: 1
  learning_rate: 3.0e-4
  gamma: 0.995
  tau: 0.005
  ent_coef: auto
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  env_kwargs: {maneuver: roll20, dynamics: perturbation, n_modes: 10, terminate_on_settle: false}
  residual: {base: tracking-lqr, scale: 0.02}
  eval: {every: 20000, episodes: 3, seed: 1000}
  save_replay_buffer: true
