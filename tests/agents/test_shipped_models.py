"""Every trained model that docs/results.md reports is in the repository and flies as recorded.

The run directories under ``docs/results/learned/runs/`` are the ones the tables of
docs/results.md were made from.  Each must load with ``agents.load`` and, on the first recorded
episode (seed 5000, perturbation dynamics), repeat the settling time and final error that its
``results.csv`` row holds.
"""

import csv
import math
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
LEARNED = os.path.join(ROOT, "docs", "results", "learned")
RUNS = os.path.join(LEARNED, "runs")
SHIPPED = sorted(d for d in (os.listdir(RUNS) if os.path.isdir(RUNS) else []) if os.path.isfile(os.path.join(RUNS, d, "config.json")))
#: the evaluation folder of each kind of run (its perturbation-dynamics table)
FOLDER = {"ars_pure": "perturbation", "ppo_pure": "perturbation", "ars_residual": "residual_perturbation", "ars_lab": "lab_perturbation",
          "ars_lab_residual": "lab_residual_perturbation"}
EVAL_KWARGS = {"maneuver": "roll20", "dynamics": "perturbation", "randomize": {"initial": 1.0}}

pytest.importorskip("stable_baselines3")


def _recorded(run, seed=5000):
    folder = FOLDER[run.rsplit("_", 1)[0]]
    with open(os.path.join(LEARNED, folder, "results.csv"), newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["controller"] == f"docs/results/learned/runs/{run}" and int(r["seed"]) == seed]
    assert len(rows) == 1, (run, folder)
    return rows[0]


def test_the_results_file_cites_every_shipped_run():
    text = open(os.path.join(ROOT, "docs", "results.md")).read()
    assert len(SHIPPED) == 15, SHIPPED
    assert all(f"{d.rsplit('_', 1)[0]}_s" in text for d in SHIPPED)


@pytest.mark.parametrize("run", SHIPPED)
def test_shipped_model_repeats_its_recorded_episode(run):
    import agents
    from scole_gym.evaluation import evaluate

    agent = agents.load(os.path.join(RUNS, run))
    ep = evaluate(agent, agent.env_id, episodes=1, seed=5000, env_kwargs=EVAL_KWARGS, progress=False).episodes[0]
    rec = _recorded(run)
    t, t_rec = ep["settling_time_s"], float(rec["settling_time_s"])
    assert (t == t_rec) if not math.isfinite(t_rec) else t == pytest.approx(t_rec, abs=1e-9)
    assert ep["final_pointing_error_deg"] == pytest.approx(float(rec["final_pointing_error_deg"]), rel=1e-6, abs=1e-12)
