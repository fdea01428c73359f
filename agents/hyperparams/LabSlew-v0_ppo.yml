# PPO on scole_gym/LabSlew-v0 (the laboratory article hung from its cable), residual over LQR.
#
# Not tuned: the settings of OrbitSlew-v0_ppo.yml (see there why), with
# * base "lqr": on the laboratory roll20 (n_modes 10, perturbation dynamics) neither LQR nor
#   TrackingLQR settles on the 19 s record (final pointing error 0.19 deg and 0.29 deg, returns
#   -11.24 and -11.50 with the shared evaluator), LQR being the better of the two;
# * residual scale 0.05: more authority than in orbit, since the base leaves a standing error;
# * gamma 0.998: the control interval is 0.02 s (orbit: 0.05 s), so this keeps a horizon of
#   about 10 s (1 / (1 - gamma) = 500 steps) on the 950-step record.
# Budget: the laboratory env steps about as fast as the orbit one, so the orbit measurement
# (2,100-3,000 steps/s for this PPO on one core) sizes it the same: 2M steps, 11-16 minutes.
#
# rl-zoo3 (it trains on env_kwargs below but builds its evaluation env from the command line
# only, so the command repeats them as --eval-env-kwargs; docs/training.md):
#
#     python -m rl_zoo3.train --algo ppo --env scole_gym/LabSlew-v0 --gym-packages scole_gym \
#         -conf agents/hyperparams/LabSlew-v0_ppo.yml \
#         --eval-env-kwargs maneuver:"'roll20'" dynamics:"'perturbation'" n_modes:10 \
#         terminate_on_settle:False
scole_gym/LabSlew-v0:
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-2.0)"
  n_timesteps: 2000000
  n_envs: 8
  n_steps: 1024
  batch_size: 512
  n_epochs: 5
  learning_rate: 1.0e-4
  target_kl: 0.01
  gamma: 0.998
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  env_kwargs: {maneuver: roll20, dynamics: perturbation, n_modes: 10, terminate_on_settle: false}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: lqr, scale: 0.05}
    - scole_gym.wrappers.AsinhObservation  # what the policy observes (observation_transform: asinh)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched    # every copy in one native batched env (agents.batched): the same episodes, faster
  eval: {every: 50000, episodes: 3, seed: 1000}
