# Pure PPO from scratch on scole_gym/OrbitSlew-v0, roll20: no classical controller in the loop and
# no clone; the policy is the whole feedback on top of the env's bang-bang reference at 10 %
# authority (applied = 0.1 a).
#
#     python train.py --hyperparams agents/hyperparams/scratch/OrbitSlew-v0_ppo.yml --out runs/ppo_scratch_0
#
# What it needs (docs/results.md, the learnability rows ppo-gsde-*):
# * the policy agents.policies.LinearActorPolicy: the action mean a linear state feedback
#   a = W x + b of the observation in tolerances, from W = 0, b = 0 (the form ARS finds), and a
#   critic that is an MLP of the env's own asinh observation (inputs within [-1.5, 1.5]);
# * gSDE (use_sde, full_std): the exploration is a perturbation E x of the feedback gain,
#   standard deviation exp(-3.9) = 0.02 per entry (ARS's delta_std), drawn once per rollout,
#   instead of white Gaussian noise, which throws a double integrator far from the band;
# * whole-episode rollouts: 64 copies x 1,060 steps (the 53 s record), gamma 0.999 and GAE lambda
#   0.99, so that the advantages are the episode's own returns, not a bootstrap from a critic
#   that cannot yet explain them (64-step rollouts, gamma 0.995, lambda 0.95 drift away).
# rl-zoo3 (--gym-packages agents.policies registers LinearActorPolicy; it trains on env_kwargs
# below but builds its evaluation env from the command line only, docs/training.md):
#
#     python -m rl_zoo3.train --algo ppo --env scole_gym/OrbitSlew-v0 \
#         --gym-packages scole_gym agents.policies \
#         -conf agents/hyperparams/scratch/OrbitSlew-v0_ppo.yml \
#         --eval-env-kwargs maneuver:"'roll20'" randomize:"{'initial': 1.0}" \
#         terminate_on_settle:False
scole_gym/OrbitSlew-v0:
  policy: LinearActorPolicy
  policy_kwargs: "dict(net_arch=dict(vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-3.9, full_std=True)"
  n_timesteps: 20000000
  n_envs: 64
  n_steps: 1060
  batch_size: 4096
  n_epochs: 5
  learning_rate: 3.0e-4
  target_kl: 0.02
  gamma: 0.999
  gae_lambda: 0.99
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: true
  sde_sample_freq: -1
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  env_kwargs: {maneuver: roll20, randomize: {initial: 1.0}, terminate_on_settle: false}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 0.1}
    - scole_gym.wrappers.AsinhObservation  # what the policy observes (observation_transform: asinh)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  eval: {every: 2000000, episodes: 10, seed: 1000}
