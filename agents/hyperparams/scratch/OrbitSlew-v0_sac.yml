# Pure SAC from scratch on scole_gym/OrbitSlew-v0, roll20: no classical controller in the loop and
# no clone; the policy is the whole feedback on top of the env's bang-bang reference at 10 %
# authority (applied = 0.1 a).
#
#     python train.py --algo sac --hyperparams agents/hyperparams/scratch/OrbitSlew-v0_sac.yml --out runs/sac_scratch_0
#
# What it needs (docs/results.md, the learnability rows sac-*):
# * the policy agents.policies.LinearActorSACPolicy (the name LinearActorPolicy): the actor a
#   linear state feedback of the observation in tolerances, from zero, every parameter in units of
#   1/30 (linear_scale: SB3's SAC has one learning rate, and Adam's steps at 3e-4 in the gain
#   itself throw the attitude off within a thousand updates; 1/100 stalls); critics that are MLPs
#   of the env's own asinh observation;
# * gSDE (use_sde) at the exploration of ARS: a perturbation of the gain, 0.02 per tolerance
#   (log_std_init = log(0.02 x 30)), also in the warm-up steps (use_sde_at_warmup: SAC's uniform
#   random actions there would fill the buffer with diverged states);
# * a control interval of 0.5 s (106 steps a record; gamma 0.96, a 12.5 s horizon) instead of
#   0.05 s: an action's effect on the return is larger against the critics' error;
# * the critics trained alone for the first 5,000 steps (critic_warmup);
# * the reward's Markov terms only (reward_weights time 0, settle_bonus 0): the time term and the
#   settle bonus depend on whether and for how long the episode has been in specification, which
#   the observation does not hold (the evaluation scores the full reward and the settle test);
# * a replay buffer of 30,000 transitions (about 280 episodes, a minute of training): with the
#   whole run's (1,000,000) the critics fit the states of the policies that are gone, and it
#   stalls 0.076-0.27 deg off (sac-dt05-s30, sac-dt05-s30-markov; 0.064-0.075 deg with 100,000).
# It settles 20/20 on both dynamics for 3 seeds, 15.0-16.5 s, in 13 minutes (docs/results.md).
# rl-zoo3 (--gym-packages agents.policies registers LinearActorPolicy; critic_warmup is
# train.py's own):
#
#     python -m rl_zoo3.train --algo sac --env scole_gym/OrbitSlew-v0 \
#         --gym-packages scole_gym agents.policies \
#         -conf agents/hyperparams/scratch/OrbitSlew-v0_sac.yml \
#         --eval-env-kwargs maneuver:"'roll20'" randomize:"{'initial': 1.0}" \
#         terminate_on_settle:False control_dt:0.5 reward_weights:"{'time': 0.0, 'settle_bonus': 0.0}"
scole_gym/OrbitSlew-v0:
  policy: LinearActorPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256]), log_std_init=-0.5108, linear_scale=30.0)"
  n_timesteps: 450000
  n_envs: 16
  buffer_size: 30000
  learning_starts: 10000
  batch_size: 256
  train_freq: 4
  gradient_steps: 8
  learning_rate: 3.0e-4
  gamma: 0.96
  tau: 0.005
  ent_coef: 1.0e-4
  use_sde: true
  use_sde_at_warmup: true
  sde_sample_freq: -1
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  env_kwargs: {maneuver: roll20, randomize: {initial: 1.0}, terminate_on_settle: false, control_dt: 0.5,
               reward_weights: {time: 0.0, settle_bonus: 0.0}}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 0.1}
    - scole_gym.wrappers.AsinhObservation  # what the policy observes (observation_transform: asinh)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  critic_warmup: 5000
  eval: {every: 50000, episodes: 10, seed: 1000}
