# PPO on scole_gym/OrbitSlew-v0 (roll20, perturbation dynamics): the default agent of train.py,
# a residual policy over TrackingLQR on the bang-bang reference.
#
# Why these settings (measured on this task, 3-minute runs of 360k steps):
# * residual over tracking-lqr, scale 0.02 (2 % of each actuator limit), log_std_init -2
#   (exploration std 0.135 of the residual, i.e. 0.27 % of the limits).  The env's settle
#   criterion (0.02 deg, E_ref/4, 0.002 deg/s, held 3.6 s) is very tight: white noise added to
#   TrackingLQR delays it by 0.05 s at 0.1 % of the limits, 0.3 s at 0.3 %, and at 1 % no
#   episode ever settles.  With scale 0.1 and log_std_init -1 (3.7 %) PPO drove the
#   evaluation return from -0.51 to -4.1 in 120k steps (it never saw a settled episode).
# * env_kwargs terminate_on_settle: false: train on the same fixed-length records the shared
#   evaluator measures; with termination at settle the policy never saw the hold after it and
#   left a bias there (final error 2e-3 deg against TrackingLQR's 6e-7 deg).
# * normalize: the observation is already scaled (asinh of tolerance units), so only the
#   return is normalized (per-step rewards are ~1e-3).
# * small steps (lr 1e-4, clip 0.1, target_kl 0.01, 8192-step rollouts): TrackingLQR is close to
#   the limit of this task (it enters the spec at 12.65 s, when the bang-bang nominal LOS enters
#   the 0.02 deg band, 12.67 s), so the policy starts at a near-optimum and large noisy steps
#   only random-walk away from it.  best/ keeps the best-evaluated model.
#
# Budget: measured 2,490-3,060 steps/s for this configuration (8 DummyVecEnv envs, one process,
# torch.set_num_threads(1), evaluation of 3 episodes every 40k steps included; a 2-core VM shared
# with other jobs, Dec 2026), and 2,080 steps/s for n_steps 512 / 10 epochs.  2M steps therefore
# take 11-16 minutes: within the 20-minute limit with margin for a slower or busier core.
scole_gym/OrbitSlew-v0:
  policy: MlpPolicy
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -2.0
  n_timesteps: 2000000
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
  env_kwargs: {maneuver: roll20, dynamics: perturbation, n_modes: 10, terminate_on_settle: false}
  residual: {base: tracking-lqr, scale: 0.02}
  eval: {every: 50000, episodes: 3, seed: 1000}
