"""Every baseline settles roll20 on both dynamics, and pitch90 on the perturbation dynamics, within
the environment's time limit (orbit, 4 modes, the env's default record).

"Settles": :func:`scole_gym.evaluation.evaluate` (one episode, seed 0, fixed-length record) gives
a finite ``settling_time_s`` and the run does not diverge.  Each baseline gets the env options it
needs from ``baselines.ENV_OPTIONS``.  The exception is ``bang-bang``, the open-loop rigid slew:
on roll20 nonlinear and pitch90 perturbation its error after the slew grows beyond the tolerance
(the measured records: ``docs/results/README.md``).
"""

import math

import pytest

from baselines import BASELINES, ENV_OPTIONS, make_baseline
from scole_gym.bounds import lower_bounds
from scole_gym.envs import OrbitSlewEnv
from scole_gym.envs.task import TOLERANCE_DEG
from scole_gym.evaluation import evaluate

NAMES = list(BASELINES)
CASES = [("roll20", "perturbation"), ("roll20", "nonlinear"), ("pitch90", "perturbation")]

#: the measured outcome of the open-loop baseline where it does not settle (see the docstring)
OPEN_LOOP_DOES_NOT_SETTLE = {("bang-bang", "roll20", "nonlinear"), ("bang-bang", "pitch90", "perturbation")}


def _kwargs(name, maneuver, dynamics):
    return dict(ENV_OPTIONS.get(name, {}), maneuver=maneuver, dynamics=dynamics, n_modes=4)


def _run(name, maneuver, dynamics):
    kwargs = _kwargs(name, maneuver, dynamics)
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
    ep = _run(name, maneuver, dynamics)
    assert not ep["diverged"], _describe(ep)
    if (name, maneuver, dynamics) in OPEN_LOOP_DOES_NOT_SETTLE:
        # does not settle / residual above the tolerance (docs/results/README.md): the
        # error after the slew exceeds 0.02 deg, and the record either ends above it (inf) or
        # dips below it only in the last 10 % of the record
        assert ep["peak_pointing_error_after_slew_deg"] > TOLERANCE_DEG, _describe(ep)
        assert ep["settling_time_s"] > 0.9 * ep["record_length_s"], _describe(ep)
        return
    assert math.isfinite(ep["settling_time_s"]), f"{name} does not settle {maneuver} on {dynamics}: {_describe(ep)}"
    if maneuver == "roll20":  # (the pitch90 bound takes ~45 s to compute)
        # no controller beats the flexible time-optimal bound of its actuators by more than the
        # tolerance band allows (exact rest is stricter than 0.02 deg: 10 % of margin)
        bound = lower_bounds(OrbitSlewEnv(**_kwargs(name, maneuver, dynamics)))["flexible_min_time_s"]
        assert ep["settling_time_s"] >= 0.9 * bound, _describe(ep)
