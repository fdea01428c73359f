# A pure PPO policy (no base controller) on scole_gym/OrbitSlew-v0, roll20, perturbation dynamics.
#
#     python train.py --hyperparams agents/hyperparams/pure/OrbitSlew-v0_ppo.yml --out runs/pure_ppo_0
#
# The policy is the whole feedback on top of the bang-bang reference (reference "bang-bang": the
# zero-order maneuver is applied, the action is added to it), with no stabilizing controller
# under it.  Its authority is 5 % of each limit (ResidualWrapper base_controller null, scale 0.05: applied =
# 0.05 a): ample for the 0.02 deg errors after the slew (5 % of the reflector forces is 178 N at
# 40 m), and small enough that exploration noise (log_std_init -1: std 0.37 of that, 1.8 % of the
# limits) does not throw the attitude far from the target.  With the initial deviations
# randomized the bang-bang command alone drifts off (the rigid attitude is a double integrator),
# so the policy must learn a stabilizing feedback; the rest as in ../OrbitSlew-v0_ppo.yml.
scole_gym/OrbitSlew-v0:
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-1.0)"
  n_timesteps: 600000
  n_envs: 8
  n_steps: 1024
  batch_size: 512
  n_epochs: 5
  learning_rate: 3.0e-4
  target_kl: 0.02
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  env_kwargs: {maneuver: roll20, dynamics: perturbation, n_modes: 10, reference: bang-bang, terminate_on_settle: false, randomize: {initial: 1.0}}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 0.05}
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched    # every copy in one native batched env (agents.batched): the same episodes, faster
  eval: {every: 100000, episodes: 3, seed: 1000}
