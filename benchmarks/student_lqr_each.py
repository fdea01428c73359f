"""The LQR baseline built for each of the first 20 maneuvers of the grid library (100, seed 9001), on
76 s records (the student distribution's), reference "none", perturbation dynamics: how far the
student's linear path (LQR fitted across its library) is from the per-maneuver regulator it
approximates (docs/training.md, "The student").  A benchmark script, not a test.

    python benchmarks/student_lqr_each.py
"""
import os, sys
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import math, numpy as np, torch
torch.set_num_threads(1)
import scole_gym
from scole_gym.envs.maneuvers import maneuver_set
from scole_gym.evaluation import evaluate
from baselines import make_baseline
lib = maneuver_set({"axis": "random", "angle_deg": [5.0, 30.0], "n": 100, "seed": 9001})
rows = []
for m in lib.maneuvers[:20]:
    ep = evaluate(lambda env: make_baseline("lqr", env), "orbit", env_kwargs={"maneuver": m, "reference": "none", "dynamics": "perturbation", "n_modes": 10, "max_time_s": 76.0}, progress=False).episodes[0]
    rows.append((float(m[1]), ep["settling_time_s"], ep["final_pointing_error_deg"]))
    print("%.1f %s %.4f" % rows[-1], flush=True)
t = np.array([r[1] for r in rows]); e = np.array([r[2] for r in rows])
print("LQR built for each maneuver, 76 s records: settled %d/20, mean settling %.2f s (settled), final error quartiles %s" % (np.isfinite(t).sum(), t[np.isfinite(t)].mean() if np.isfinite(t).any() else math.inf, np.round(np.quantile(e, [0.25, 0.5, 0.75]), 3)))
