"""Every trained model that docs/results.md reports is in the repository and flies as recorded.

The run directories under ``docs/results/learned/runs/`` are the ones the tables of
docs/results.md were made from.  Each must load with ``agents.load`` and, on the first recorded
episode (seed 5000, perturbation dynamics, with the run's own challenge tier where it has one;
the one policy for every slew, trained on the nominal or the +-10 % structure: its first held-out flight), repeat what its ``results.csv`` (``flights.csv``) row holds: the same
verdict (settled or not), the settling time within one control step and the final error within
:data:`FINAL_ERROR_RTOL`.  Not the same bits: the replay is ~1,000 closed-loop steps through
torch's and BLAS's float32 and float64 kernels, which round differently on another CPU (on one,
a final error of 0.0006387984 deg against a recorded 0.0006387817), and a settling time moves by
a step when the error grazes the band.  Each run flies again with the plant perturbed by 1e-12
relative (``tests/sensitivity.py``) and must give the same verdicts: a check that holds only
for one machine's bits fails there on every machine.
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
          "ars_lab_residual": "lab_residual_perturbation", "ppo_scratch": "scratch_perturbation", "sac_scratch": "scratch_perturbation",
          "ars_medium": "medium_perturbation", "ars_lab_settle": "lab_settle_perturbation", "ars_hard": "hard_perturbation",
          "ars_sensors": "sensors_perturbation", "ars_easy": "easy_perturbation", "ars_any_hard": "any_hard_perturbation",
          "ars_lab_hard": "lab_hard_perturbation"}
EVAL_KWARGS = {"maneuver": "roll20", "dynamics": "perturbation", "randomize": {"initial": 1.0}}
#: the runs of the one policy for every slew repeat their first recorded held-out flight instead
#: (docs/results/learned/any_slew/flights.csv: the first maneuver of the library of 100 of seed
#: 9001, perturbation dynamics, nominal initial state): one fixed maneuver's model, where the
#: distribution's episodes need the library of 32 (a minute and a half of the suite, twice)
ANY_SLEW = os.path.join(LEARNED, "any_slew", "flights.csv")
#: the same for the one policy for every slew trained on the +-10 % structure (ars_robust_s*):
#: its flights of the same held-out maneuver (docs/results/learned/robust_slew/flights.csv)
HELD_OUT_FLIGHTS = {"ars_any": ANY_SLEW, "ars_robust": os.path.join(LEARNED, "robust_slew", "flights.csv")}

pytest.importorskip("stable_baselines3")

from tests.sensitivity import PERTURBATIONS, perturbed_kwargs

#: the final error of a replay against the recorded one (relative): 40 times what one CPU
#: against another gave (2.6e-5); the errors are ~1e-3 deg, 20 times inside the 0.02 deg band
FINAL_ERROR_RTOL = 1e-3
#: and absolute (deg), for an error near zero: 5e-5 of the band
FINAL_ERROR_ATOL = 1e-6
#: absolute (deg), by run, where the recorded episode's final error sits on a quantization's
#: levels: the medium tier's command quantization and dead band make the command a discontinuous
#: function of the state, so a change of the plant in its last digits can move a rounding
#: boundary and the hold's phase at the record's end.  ars_medium_s1's final error of seed 5000
#: took the levels 4.0e-5, 5.3e-5, 6.0e-5, 6.4e-5 and 6.7e-5 deg at 15 plant perturbations from
#: 1e-12 to 1e-9 (its settling time 7.15 s at every one): at most 2.4e-5 from the recorded
#: 6.43e-5; 4e-5 is 1.6 times that.  (s0 and s2 gave their recorded error at the 5 of 1e-12 to 1e-10 tried.)
#: The residuals over LQG on the sensors (ars_sensors_s*, easy tier: its quantization and dead band
#: of 1e-3, the filter on the noisy readings) end on no fixed level: seed 5000's final error at the
#: plant perturbations 0, 1e-12, 3e-12, 1e-11, 1e-10, 1e-9 took 0.00061-0.00186 (s0), 0.00033-0.00514
#: (s1) and 0.00023-0.00204 deg (s2), at most 1.25e-3, 3.91e-3 and 1.02e-3 from the recorded one (the
#: settling time the same at every one); 1.6 times those, each well inside the 0.02 deg band.
#: ars_easy_s0-s2 (the easy tier quantizes the command, 0.1 % of the limit, with a 0.1 % dead band):
#: at the perturbations 1e-12, 3e-12, 1e-11, 3e-11, 1e-10, 1e-9 the final error of seed 5000 took
#: 0.00183-0.00194 (s0), 0.00355-0.00372 (s1) and 0.00295-0.00312 deg (s2), at most 8.8e-5, 1.0e-4
#: and 1.26e-4 from the recorded one (the settling time the same at every one); 1.6 times those.
#: ars_lab_hard_s0-s2 (the laboratory's hard tier, 1 % quantization, 0.5 % dead band) need no entry: at
#: the same six perturbations seed 5000's final error moved by at most 9.6e-9 deg (s0, 0.013442 deg),
#: 7.8e-9 (s1, 0.0082685) and 9.9e-9 (s2, 0.016015) from the unperturbed replay, relative < 1e-6, and the
#: settling time not at all (4.08, 3.06 and 4.58 s): the default tolerances hold them.
QUANTIZED_FINAL_ERROR_ATOL = {"ars_medium_s1": 4e-5, "ars_sensors_s0": 2e-3, "ars_sensors_s1": 6.3e-3, "ars_sensors_s2": 1.7e-3,
                              "ars_easy_s0": 1.4e-4, "ars_easy_s1": 1.6e-4, "ars_easy_s2": 2.0e-4}


def _held_out_maneuver():
    from scole_gym.envs.maneuvers import maneuver_set

    axis, angle = maneuver_set({"axis": "random", "angle_deg": [5.0, 30.0], "n": 100, "seed": 9001}).maneuvers[0]
    return tuple(float(a) for a in axis), float(angle)


def _recorded_flight(run, maneuver):
    with open(HELD_OUT_FLIGHTS[run.rsplit("_", 1)[0]], newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["run"] == f"docs/results/learned/runs/{run}" and r["dynamics"] == "perturbation"
                and float(r["angle_deg"]) == maneuver[1]]
    assert len(rows) == 1, (run, maneuver)
    return {"settling_time_s": rows[0]["learned_s"], "final_pointing_error_deg": rows[0]["learned_final_error_deg"]}


def _recorded(run, seed=5000):
    folder = FOLDER[run.rsplit("_", 1)[0]]
    with open(os.path.join(LEARNED, folder, "results.csv"), newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["controller"] == f"docs/results/learned/runs/{run}" and int(r["seed"]) == seed]
    assert len(rows) == 1, (run, folder)
    return rows[0]


def test_the_results_file_cites_every_shipped_run():
    text = open(os.path.join(ROOT, "docs", "results.md")).read()
    assert len(SHIPPED) == 48, SHIPPED
    assert all(f"{d.rsplit('_', 1)[0]}_s" in text for d in SHIPPED)


@pytest.mark.parametrize("rel", PERTURBATIONS, ids=lambda r: f"perturbed{r:g}" if r else "nominal")
@pytest.mark.parametrize("run", SHIPPED)
def test_shipped_model_repeats_its_recorded_episode(run, rel):
    import agents
    from scole_gym.evaluation import evaluate

    agent = agents.load(os.path.join(RUNS, run))
    config = "lab" if "Lab" in agent.env_id else "orbit"
    if run.rsplit("_", 1)[0] in HELD_OUT_FLIGHTS:
        maneuver = _held_out_maneuver()
        kwargs = perturbed_kwargs(config, {"maneuver": maneuver, "dynamics": "perturbation", "n_modes": 10}, rel)
        res = evaluate(agent, agent.env_id, episodes=1, seed=0, env_kwargs=kwargs, progress=False)
        rec = _recorded_flight(run, maneuver)
    else:
        own = {"challenge": agent.env_kwargs["challenge"]} if "challenge" in agent.env_kwargs else {}  # (a tier's run)
        kwargs = perturbed_kwargs(config, {**EVAL_KWARGS, **own}, rel)
        res = evaluate(agent, agent.env_id, episodes=1, seed=5000, env_kwargs=kwargs, progress=False)
        rec = _recorded(run)
    ep, dt = res.episodes[0], _control_dt(res.env_id, res.env_kwargs)
    t, t_rec = ep["settling_time_s"], float(rec["settling_time_s"])
    assert math.isfinite(t) == math.isfinite(t_rec), (t, t_rec)  # the same verdict
    if math.isfinite(t_rec):
        assert abs(t - t_rec) <= dt * (1 + 1e-9), f"settles at {t} s, recorded {t_rec} s (control step {dt} s)"
    atol = QUANTIZED_FINAL_ERROR_ATOL.get(run, FINAL_ERROR_ATOL)
    assert ep["final_pointing_error_deg"] == pytest.approx(float(rec["final_pointing_error_deg"]), rel=FINAL_ERROR_RTOL, abs=atol)


def _control_dt(env_id, kwargs):
    """The control step of the env the episode flew (``kwargs``: the options the evaluation used,
    the agent's own interface included, e.g. sac_scratch's ``control_dt`` of 0.5 s): its
    maneuver's models are those the evaluation built (the in-process cache); not the agent's
    training env, whose library of 32 maneuvers on the hard tier took 40 s of the suite to build
    for one number."""
    import gymnasium as gym

    return gym.make(env_id, **kwargs).unwrapped.task.dt
