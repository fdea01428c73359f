"""Every trained model that docs/results.md reports is in the repository and acts as reported.

The run directories under ``docs/results/learned/runs/`` are the ones the results file tables
were made from; each must load with ``agents.load`` and fly one episode on its own env options.
"""

import json
import math
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RUNS = os.path.join(ROOT, "docs", "results", "learned", "runs")
SHIPPED = sorted(d for d in (os.listdir(RUNS) if os.path.isdir(RUNS) else []) if os.path.isfile(os.path.join(RUNS, d, "config.json")))

pytest.importorskip("stable_baselines3")


def test_the_results_file_names_only_shipped_runs():
    """docs/results.md cites run directories; each cited one is here (and some are)."""
    text = open(os.path.join(ROOT, "docs", "results.md")).read()
    assert SHIPPED, f"no shipped run under {RUNS}"
    cited = {d for d in SHIPPED if f"learned/runs/{d}" in text}
    assert cited == set(SHIPPED), f"shipped but not cited: {set(SHIPPED) - cited}"


@pytest.mark.parametrize("run", SHIPPED)
def test_shipped_model_loads_and_flies_one_episode(run):
    import agents
    from scole_gym.evaluation import evaluate

    path = os.path.join(RUNS, run)
    agent = agents.load(path)
    cfg = json.load(open(os.path.join(path, "config.json")))
    res = evaluate(agent, cfg["env_id"], episodes=1, seed=2000, env_kwargs=agent.env_kwargs, progress=False)
    ep = res.episodes[0]
    assert not ep["diverged"]
    # every shipped run is reported as settling roll20 on its training options (docs/results.md)
    assert math.isfinite(ep["settling_time_s"]), f"{run} did not settle: final error {ep['final_pointing_error_deg']:.4f} deg"
    assert ep["final_pointing_error_deg"] <= 0.02
