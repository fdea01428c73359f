# Pure SAC from scratch on scole_gym/OrbitSlew-v0, roll20: no classical controller in the loop and
# no clone; the policy is the whole feedback on top of the env's bang-bang reference at 10 %
# authority (applied = 0.1 a).
#
#     python train.py --algo sac --hyperparams agents/hyperparams/scratch/OrbitSlew-v0_sac.yml --out runs/sac_scratch_0
#
# What it needs (docs/results.md, the learnability rows sac-gsde-*):
# * the policy agents.policies.LinearActorSACPolicy (the name LinearActorPolicy): the actor a
#   linear state feedback of the observation in tolerances, from zero, every parameter in units of
#   1/100 (linear_scale: SB3's SAC has one learning rate, and Adam's steps at 3e-4 in the gain
#   itself throw the attitude off within a thousand updates); critics that are MLPs of the env's
#   own asinh observation;
# * gSDE (use_sde) at the exploration of ARS: a perturbation of the gain, 0.02 per tolerance
#   (log_std_init = log(0.02 x 100)), also in the warm-up steps (use_sde_at_warmup: SAC's uniform
#   random actions there would fill the buffer with diverged states);
# * the critics trained alone for the first 50,000 steps (critic_warmup).
# It does not settle (docs/results.md: 0.94 deg off after 600,000 steps, 31 minutes); it is the
# best of the SAC rows at the 0.05 s control interval, shipped so that the result can be repeated.
# rl-zoo3 (--gym-packages agents.policies registers LinearActorPolicy; critic_warmup is
# train.py's own):
#
#     python -m rl_zoo3.train --algo sac --env scole_gym/OrbitSlew-v0 \
#         --gym-packages scole_gym agents.policies \
#         -conf agents/hyperparams/scratch/OrbitSlew-v0_sac.yml \
#         --eval-env-kwargs maneuver:"'roll20'" randomize:"{'initial': 1.0}" \
#         terminate_on_settle:False
scole_gym/OrbitSlew-v0:
  policy: LinearActorPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256]), log_std_init=0.705, linear_scale=100.0)"
  n_timesteps: 600000
  n_envs: 16
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  train_freq: 4
  gradient_steps: 8
  learning_rate: 3.0e-4
  gamma: 0.995
  tau: 0.005
  ent_coef: 1.0e-4
  use_sde: true
  use_sde_at_warmup: true
  sde_sample_freq: -1
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  env_kwargs: {maneuver: roll20, randomize: {initial: 1.0}, terminate_on_settle: false}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 0.1}
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  critic_warmup: 50000
  eval: {every: 50000, episodes: 10, seed: 1000}
