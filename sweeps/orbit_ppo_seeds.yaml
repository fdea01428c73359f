# Seeds x learning rates of the default agent (train.py's: residual PPO over the time-optimal
# controller on OrbitSlew-v0 roll20, agents/hyperparams/OrbitSlew-v0_ppo.yml): 3 seeds x 2 learning
# rates = 6 trials of 49,152 steps (6 rollouts of 8 x 1024), ranked by the evaluator's settling
# time (3 episodes from seed 1000; lower is better).
#
#     python sweep.py sweeps/orbit_ppo_seeds.yaml     # -> runs/sweeps/orbit_ppo_seeds/results.md, best/
#
# A trial is about 70 s of one core (training ~50 s, the evaluations, start-up; measured on a 2-core
# VM, Dec 2026), so the sweep takes about 4 minutes on 2 free cores and 1.5 on 6 or more (a Ray
# cluster: README, "Scaling out with Ray").  This budget is a smoke test of the pipeline, not a
# study: the shipped budget is 600k steps per run.
algo: ppo
env: scole_gym/OrbitSlew-v0
seeds: [0, 1, 2]
timesteps: 49152
eval: {every: 24576, episodes: 3, seed: 1000}
search:
  learning_rate: [1.0e-4, 3.0e-4]
metric: settling_time_s
mode: min
