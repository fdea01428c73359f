"""Every baseline settles roll20 on both dynamics, and pitch90 on the perturbation dynamics, within
the environment's time limit (orbit configuration, 4 modes, the env's default record length).

"Settles": :func:`scole_gym.evaluation.evaluate` (one episode, seed 0, fixed-length record,
``terminate_on_settle=False``) gives a finite ``settling_time_s`` (the pointing error stays at or
below 0.02 deg from some time on, to the end of the record) and the run does not diverge.
Each baseline gets the env options it needs from ``CONTROLLER_ENV_OPTIONS`` of ``evaluate.py``
(e.g. ``reference="none"`` for time-optimal).  Baselines that are not registered in
``baselines.BASELINES`` yet (``lqg``, ``input-shaped`` while they are being written) are skipped.

The exception is ``bang-bang``, the open-loop rigid-body slew with no feedback: the elastic
motion it excites and the drift it leaves are never corrected, and where it does not settle the
test asserts that, with the measured numbers (orbit, 4 modes, seed 0):

* roll20, perturbation: it *does* settle, at 12.40 s of the 53 s record (largest error after the
  slew 0.0145 deg, final 0.0009 deg, residual elastic energy 0.040 J).
* roll20, nonlinear: it does not settle.  The error after the slew grows (5 s maxima 0.012 deg at
  13-18 s, 0.016 at 43-48 s, 0.0205 at 48-53 s; on a 120 s record 0.085 deg at the end and no
  settling time): the residual exceeds the tolerance near the end of the record, and the
  settling time the definition gives (52.35 s of 53 s) is only the last dip below 0.02 deg of
  that growing error.
* pitch90, perturbation: it does not settle: the residual error rises to 0.272 deg by the end
  of the 107 s record (settling time inf).

Measured for the closed-loop baselines (settling time s; orbit, 4 modes):
roll20 perturbation lqr 13.25, tracking-lqr 12.70, time-optimal 4.35; roll20 nonlinear lqr 13.25,
tracking-lqr 12.70, time-optimal 4.35 (6.70 before the shooting correction); pitch90 perturbation lqr 65.90, tracking-lqr 66.00,
time-optimal 25.10.
"""

import importlib.util
import math
from pathlib import Path

import pytest

from baselines import BASELINES, make_baseline
from scole_gym.envs.task import TOLERANCE_DEG
from scole_gym.evaluation import evaluate

ROOT = Path(__file__).resolve().parents[2]


def _env_options_table():
    spec = importlib.util.spec_from_file_location("scole_evaluate_script", ROOT / "evaluate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.CONTROLLER_ENV_OPTIONS


ENV_OPTIONS = _env_options_table()

#: every baseline of the issue, registered yet or not (unregistered ones are skipped)
NAMES = list(BASELINES) + [n for n in ("lqg", "input-shaped") if n not in BASELINES]
CASES = [("roll20", "perturbation"), ("roll20", "nonlinear"), ("pitch90", "perturbation")]

#: the measured outcome of the open-loop baseline where it does not settle (see the docstring)
OPEN_LOOP_DOES_NOT_SETTLE = {("bang-bang", "roll20", "nonlinear"), ("bang-bang", "pitch90", "perturbation")}


def _run(name, maneuver, dynamics):
    kwargs = dict(ENV_OPTIONS.get(name, {}), maneuver=maneuver, dynamics=dynamics, n_modes=4)
    res = evaluate(lambda env: make_baseline(name, env), "orbit", episodes=1, seed=0, env_kwargs=kwargs, progress=False)
    return res.episodes[0]


def _describe(ep):
    return (f"settling_time_s={ep['settling_time_s']}, record_length_s={ep['record_length_s']}, "
            f"peak_pointing_error_after_slew_deg={ep['peak_pointing_error_after_slew_deg']:.4g}, "
            f"final_pointing_error_deg={ep['final_pointing_error_deg']:.4g}, "
            f"residual_elastic_energy_j={ep['residual_elastic_energy_j']:.3g}, diverged={ep['diverged']}")


@pytest.mark.slow
@pytest.mark.parametrize("maneuver, dynamics", CASES, ids=[f"{m}-{d}" for m, d in CASES])
@pytest.mark.parametrize("name", NAMES)
def test_baseline_settles_within_time_limit(name, maneuver, dynamics):
    if name not in BASELINES:
        pytest.skip(f"baseline {name!r} is not registered in baselines.BASELINES yet")
    ep = _run(name, maneuver, dynamics)
    assert not ep["diverged"], _describe(ep)
    if (name, maneuver, dynamics) in OPEN_LOOP_DOES_NOT_SETTLE:
        # does not settle / residual above the tolerance (numbers in the module docstring): the
        # error after the slew exceeds 0.02 deg, and the record either ends above it (inf) or
        # dips below it only in the last 10 % of the record
        assert ep["peak_pointing_error_after_slew_deg"] > TOLERANCE_DEG, _describe(ep)
        assert ep["settling_time_s"] > 0.9 * ep["record_length_s"], _describe(ep)
        return
    assert math.isfinite(ep["settling_time_s"]), f"{name} does not settle {maneuver} on {dynamics}: {_describe(ep)}"
    assert ep["settling_time_s"] <= ep["record_length_s"]
    assert ep["final_pointing_error_deg"] <= TOLERANCE_DEG
