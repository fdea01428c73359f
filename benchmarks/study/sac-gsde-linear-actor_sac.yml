# The learnability study's row sac-gsde-linear-actor (benchmarks/learnability.py; docs/results.md, 'The learnability study'):
#   SAC, linear actor on the state in tolerances (agents.policies.LinearActorSACPolicy, zero start), critics 256x256 on the env's own (asinh) observation, 10 % authority, gSDE (std 0.02 per gain entry), fixed entropy coefficient 1e-4
# Written once by benchmarks/make_study_files.py from the row's settings at e1aff98; the study reads this file.
# Trained alone as the study trains it (its budget a wall time: n_timesteps is never reached):
#   python benchmarks/learnability.py sac-gsde-linear-actor --minutes 3 --seed 0
#   python train.py --hyperparams benchmarks/study/sac-gsde-linear-actor_sac.yml --max-minutes 3 --seed 0
# The learnability section: what the study reads beyond the configuration, and what train_run does not do of the row.
scole_gym/OrbitSlew-v0:
  n_timesteps: 1000000000000
  n_envs: 16
  normalize:
    norm_obs: false
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 10.0
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  train_freq: 4
  gradient_steps: 8
  n_steps: 1
  learning_rate: 0.0003
  gamma: 0.995
  tau: 0.005
  ent_coef: 0.0001
  target_entropy: auto
  use_sde: true
  sde_sample_freq: -1
  use_sde_at_warmup: false
  policy_kwargs: 'dict(net_arch={''qf'': [256, 256], ''pi'': []}, log_std_init=-3.9, scale_all=False)'
  env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
    terminate_on_settle: false
  policy: LinearActorPolicy
  env_wrapper:
  - agents.residual.ResidualWrapper:
      base_controller: null
      scale: 0.1
  - scole_gym.wrappers.AsinhObservation
train.py:
  vec_env: batched
  eval:
    every: 1000000000000
    episodes: 3
    seed: 1000
  checkpoint_every: 1000000000000
  save_replay_buffer: true
  observation_transform: asinh
  clone: null
  critic_warmup: 0
  student: null
learnability:
  row: sac-gsde-linear-actor
  what: SAC, linear actor on the state in tolerances (agents.policies.LinearActorSACPolicy, zero start), critics 256x256 on
    the env's own (asinh) observation, 10 % authority, gSDE (std 0.02 per gain entry), fixed entropy coefficient 1e-4
  learner: sac
  eval_env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
  missing: []
