# A pure PPO policy (no base controller) on scole_gym/OrbitSlew-v0, roll20: the whole feedback on
# the env's bang-bang reference at full authority, started from a clone of LQR and fine-tuned.
#
#     python train.py --hyperparams agents/hyperparams/pure/OrbitSlew-v0_ppo.yml --out runs/pure_ppo_0
#
# The policy is agents.policies.LinearMlpPolicy: action mean = a linear path (a state feedback of
# the observation in linear units) + an MLP 64x64 of the env's own observation.  train.py sets
# the linear path to LQR's gain by least squares on 64 of LQR's own episodes (clone: lqr; LQR is
# an affine state feedback, so the clone is exact and flies as LQR does) and trains the critic
# alone on the clone's rollouts for the first 1 M steps (critic_warmup), so that the first policy
# updates use a value estimate of the start policy, not a cold one.  The PPO settings are those
# of the learnability study (docs/results.md, rows bc-lqr-*); the budget stops where the study's
# longer run had started to drift.  rl-zoo3 (which knows neither clone nor critic_warmup) trains
# the same policy from its zero start; it trains on env_kwargs below but builds its evaluation
# env from the command line only, so the command repeats them as --eval-env-kwargs
# (docs/training.md):
#
#     python -m rl_zoo3.train --algo ppo --env scole_gym/OrbitSlew-v0 \
#         --gym-packages scole_gym agents.policies \
#         -conf agents/hyperparams/pure/OrbitSlew-v0_ppo.yml \
#         --eval-env-kwargs maneuver:"'roll20'" randomize:"{'initial': 1.0}" \
#         terminate_on_settle:False
scole_gym/OrbitSlew-v0:
  policy: LinearMlpPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-3.0)"
  n_timesteps: 5000000
  n_envs: 256
  n_steps: 64
  batch_size: 4096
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
  env_kwargs: {maneuver: roll20, randomize: {initial: 1.0}, terminate_on_settle: false}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 1.0}
    - scole_gym.wrappers.AsinhObservation  # what the policy observes (observation_transform: asinh)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  clone: lqr
  critic_warmup: 1000000
  eval: {every: 500000, episodes: 10, seed: 1000}
