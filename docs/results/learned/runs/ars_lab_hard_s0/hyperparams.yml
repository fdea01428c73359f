scole_gym/LabSlew-v0:
  policy: LinearPolicy
  n_timesteps: 16000000
  n_delta: 16
  n_top: 8
  learning_rate: 0.01
  delta_std: 0.02
  n_eval_episodes: 8
  zero_policy: true
  alive_bonus_offset: 0
  normalize: false
  env_kwargs:
    maneuver: roll20
    randomize:
      initial: 1.0
    terminate_on_settle: false
    challenge: hard
  n_envs: 256
  env_wrapper:
  - agents.residual.ResidualWrapper:
      base_controller: lqr
      scale: 0.1
      base_kwargs:
        r: 1000.0
train.py:
  vec_env: batched
  eval:
    every: 4000000
    episodes: 10
    seed: 1000
  checkpoint_every: 4000000
  save_replay_buffer: true
  observation_transform: linear
  clone: null
  critic_warmup: 0
  ars_objective: settling_time
  past_actions: 2
  student: null
