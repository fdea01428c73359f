# The student (issue 29): one goal-conditioned network that flies any slew of the orbit's
# distribution itself (reference "none": no planner, no base controller, no re-planning in
# flight), cloned from the planner's demonstrations, corrected by DAgger, then fine-tuned by PPO.
#
#     python -m agents.teacher --maneuvers 64 --dynamics perturbation --workers 1   # (train.py makes it if missing)
#     python train.py --hyperparams agents/hyperparams/student/OrbitSlew-v0_ppo.yml --out runs/student_ppo_0
#
# The env is the teacher's (agents/teacher.py): its library of 64 maneuvers (any axis, 5-30 deg,
# library seed 29000, which no evaluation uses), the observation with the target and the time.
# The policy is agents.policies.LinearMlpPolicy with saturate_linear: the action mean is
# clip(W f(obs) + b, -1, 1) + W_mlp mlp(obs): a linear path clipped at the limits beside an MLP
# 256 x 256.  train.py (the student key, agents/student.py) sets the linear path to LQR (built for
# each maneuver of the library, fitted by least squares on the teacher's states), fits the MLP by
# behaviour cloning to the rest of the teacher's command (TimeOptimal, or TrackingLQR where it
# settles first; a loss that asks only "beyond the limit" where the teacher is saturated), runs
# the DAgger rounds (the student flies 16 maneuvers a round, TimeOptimal labels the states it
# visits), then fine-tunes with PPO from that start (the critic alone first: critic_warmup).
# Results and what is missing: docs/training.md, "The student" (seed 0, 2026-12-25: the clone settles
# 1 of 20 held-out slews, at the record's last step, and diverges on 2; PPO's 1 M steps, as shipped,
# change nothing measurable: 0 of 20).  rl-zoo3 (which knows no student) trains the same policy from
# its zero start:
#
#     python -m rl_zoo3.train --algo ppo --env scole_gym/OrbitSlew-v0 \
#         --gym-packages scole_gym agents.policies \
#         -conf agents/hyperparams/student/OrbitSlew-v0_ppo.yml \
#         --eval-env-kwargs maneuver:"{'axis': 'random', 'angle_deg': [5, 30], 'n': 64, 'seed': 29000}" \
#         reference:"'none'" dynamics:"'perturbation'" randomize:"{'initial': 1.0}" terminate_on_settle:False
scole_gym/OrbitSlew-v0:
  policy: LinearMlpPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-4.0, saturate_linear=True)"
  n_timesteps: 1000000
  n_envs: 64
  n_steps: 64
  batch_size: 4096
  n_epochs: 5
  learning_rate: 3.0e-5
  target_kl: 0.01
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0}
  env_kwargs: {maneuver: {axis: random, angle_deg: [5, 30], n: 64, seed: 29000}, reference: none, dynamics: perturbation,
    randomize: {initial: 1.0}, terminate_on_settle: false}
  env_wrapper:
    - agents.residual.ResidualWrapper: {base_controller: null, scale: 1.0}
    - scole_gym.wrappers.AsinhObservation  # what the policy observes (observation_transform: asinh)
# read by train.py (agents/hyperparams.py), ignored by rl-zoo3
train.py:
  vec_env: batched
  critic_warmup: 200000
  student:
    teacher: {episodes: 4, initial: 1.0, teachers: [time-optimal, tracking-lqr]}
    root: data/teacher
    workers: 1
    base: lqr
    epochs: 30
    batch_size: 4096
    learning_rate: 1.0e-3
    dagger: {rounds: 3, maneuvers: 16, epochs: 5}
  eval: {every: 250000, episodes: 10, seed: 1000}
