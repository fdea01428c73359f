"""TimeOptimal and TrackingLQR on maneuvers other than the presets.

The flexible time-optimal LP (:func:`scole_gym.bounds.flexible_min_time`) is linearized about the
env's bang-bang slew.  Its terms linear in the deviation include the gyroscopic coupling with the
nominal rate, whose true counterpart is quadratic; a feasibility LP free to choose its path uses
them with tens of degrees off the eigen-axis path (orbit, 10 deg yaw: ~100 deg of roll), where
the env may declare a divergence and the model does not hold; TimeOptimal keeps such an LP within
a few degrees of the path (``path_limit``) where its plan is unusable, and on the nonlinear
dynamics convexifies it on the nonlinear plant (``baselines.scvx``).  Each case on the
perturbation dynamics, and the laboratory yaw on the nonlinear, is flown again with the plant
perturbed by 1e-9 relative (``tests/sensitivity.py``) and must settle at the same time to one
control step: the plan may not hang on the vertex a solver returns (``REPLANNED``).

Judged against independent numbers: the flexible bound of :func:`scole_gym.bounds.lower_bounds`
(the LP without any path limit, at 100 % of the limits) and the settling time of
:func:`scole_gym.evaluation.evaluate` (fixed-length record).  Orbit and laboratory, both
dynamics, 4 modes, axes with and without a yaw component; and a second set of axes the code was
not tuned on: two maneuvers per configuration drawn from the issue's distributions (orbit 5-30
deg, laboratory 5-20 deg, any axis) with a seed chosen for this test and run once, as drawn.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

import scole_gym  # noqa: F401  (registers the ids)
from baselines import TimeOptimal, TrackingLQR
from tests.sensitivity import perturbed_kwargs
from scole_gym import bounds
from scole_gym.envs.maneuvers import maneuver_set
from scole_gym.evaluation import evaluate
from scole_gym.physics import make_model

#: (axis, angle_deg): a pure yaw, and a roll-and-pitch axis without yaw (the issue's two)
MANEUVERS = [((0.0, 0.0, 1.0), 10.0), ((1.0, 1.0, 0.0), 35.0)]
IDS = ["yaw10", "roll-pitch35"]
CONFIGS = {"orbit": "scole_gym/OrbitSlew-v0", "lab": "scole_gym/LabSlew-v0"}
#: TimeOptimal's settling time at most this many flexible bounds
WITHIN = {"perturbation": 1.15, "nonlinear": 1.3}
#: the relative perturbation of the plant (masses, inertias, stiffnesses) under which TimeOptimal
#: must settle at the same time within one control step: its plan must not depend on which vertex
#: of a degenerate LP the solver returns (another CPU's rounding picks another)
PERTURBATION = 1e-9
#: the cases flown again on the perturbed plant: every maneuver and configuration on the
#: perturbation dynamics (the LP), and one on the nonlinear (the convexification on top of it);
#: the re-plan doubles a nonlinear case's time, the costliest in the suite
REPLANNED = {*(("perturbation", c, m) for c in CONFIGS for m in MANEUVERS), ("nonlinear", "lab", MANEUVERS[0])}


def _kwargs(maneuver, dynamics, reference):
    return {"maneuver": maneuver, "dynamics": dynamics, "reference": reference, "n_modes": 4}


@pytest.mark.slow
@pytest.mark.parametrize("dynamics", list(WITHIN))
@pytest.mark.parametrize("config", list(CONFIGS))
@pytest.mark.parametrize("maneuver", MANEUVERS, ids=IDS)
def test_time_optimal_and_tracking_lqr_settle_any_maneuver(maneuver, config, dynamics):
    kw = _kwargs(maneuver, dynamics, "none")
    bound = bounds.lower_bounds(gym.make(CONFIGS[config], **kw))["flexible_min_time_s"]
    assert math.isfinite(bound)
    ep = evaluate(TimeOptimal.from_env, config, env_kwargs=kw, progress=False).episodes[0]
    assert not ep["diverged"], ep["final_pointing_error_deg"]
    assert ep["settling_time_s"] <= WITHIN[dynamics] * bound, (
        f"TimeOptimal {config} {maneuver} {dynamics}: settles at {ep['settling_time_s']} s, bound {bound} s, "
        f"final error {ep['final_pointing_error_deg']:.3g} deg"
    )
    if (dynamics, config, maneuver) in REPLANNED:
        # the same plan, to one control step, for a plant perturbed by PERTURBATION relative
        dt = gym.make(CONFIGS[config], **kw).unwrapped.task.dt
        again = evaluate(TimeOptimal.from_env, config, env_kwargs=perturbed_kwargs(config, kw, PERTURBATION),
                         progress=False).episodes[0]
        assert not again["diverged"] and abs(again["settling_time_s"] - ep["settling_time_s"]) <= dt * (1 + 1e-9), (
            f"perturbed by {PERTURBATION:g}: settles at {again['settling_time_s']} s, nominal {ep['settling_time_s']} s"
        )
    tl = evaluate(TrackingLQR.from_env, config, env_kwargs=_kwargs(maneuver, dynamics, "bang-bang"), progress=False)
    assert tl.summary["settled_fraction"] == 1.0 and tl.summary["diverged_fraction"] == 0.0, tl.episodes[0]["final_pointing_error_deg"]


#: the second set: drawn, not chosen (the seeds are this test's own; no other test or tuning uses
#: them; one per configuration, so the four axes differ)
UNTUNED_SEEDS = {"orbit": 31415, "lab": 27182}
UNTUNED_ANGLES = {"orbit": [5.0, 30.0], "lab": [5.0, 20.0]}
UNTUNED = [(config, m) for config in CONFIGS
           for m in maneuver_set({"axis": "random", "angle_deg": UNTUNED_ANGLES[config], "n": 2,
                                  "seed": UNTUNED_SEEDS[config]}).maneuvers]


@pytest.mark.slow
@pytest.mark.parametrize("dynamics", list(WITHIN))
@pytest.mark.parametrize("config,maneuver", UNTUNED,
                         ids=[f"{c}-{i % 2}" for i, (c, _) in enumerate(UNTUNED)])
def test_time_optimal_and_tracking_lqr_settle_untuned_axes(config, maneuver, dynamics):
    """The grid's tolerances on maneuvers drawn from the distributions, none of which the path
    limits or the convexification were tuned on."""
    kw = _kwargs(maneuver, dynamics, "none")
    bound = bounds.lower_bounds(gym.make(CONFIGS[config], **kw))["flexible_min_time_s"]
    assert math.isfinite(bound)
    ep = evaluate(TimeOptimal.from_env, config, env_kwargs=kw, progress=False).episodes[0]
    assert not ep["diverged"] and ep["settling_time_s"] <= WITHIN[dynamics] * bound, (
        f"TimeOptimal {config} {maneuver} {dynamics}: settles at {ep['settling_time_s']} s, bound {bound} s, "
        f"final error {ep['final_pointing_error_deg']:.3g} deg"
    )
    tl = evaluate(TrackingLQR.from_env, config, env_kwargs=_kwargs(maneuver, dynamics, "bang-bang"), progress=False)
    assert tl.summary["settled_fraction"] == 1.0 and tl.summary["diverged_fraction"] == 0.0, tl.episodes[0]["final_pointing_error_deg"]


def test_path_limit_keeps_the_lp_near_the_eigen_axis_path():
    """The LP of a 10 deg yaw in orbit: without a path limit it swings far off the eigen-axis
    path; with one, every step's attitude stays within it (to the constraint generation's 2 %)
    on the same linear model, and the command still brings that model to rest at the target."""
    model = make_model("orbit", n_modes=4)
    man = model.maneuver(((0.0, 0.0, 1.0), 10.0))
    perp = np.eye(3)[:, :2]  # roll and pitch: perpendicular to the yaw axis
    free = bounds.flexible_min_time(model, man, "both", 0.05, margin=0.95, return_command=True)
    limit = math.radians(5.0)
    held = bounds.flexible_min_time(model, man, "both", 0.05, margin=0.95, return_command=True, path_limit=limit)
    assert np.abs(free["states"][:, :3] @ perp).max() > 4 * limit
    assert np.abs(held["states"][:, :3] @ perp).max() <= 1.02 * limit
    assert held["n_steps"] >= free["n_steps"] and held["residual"] < 1e-6
    with pytest.raises(ValueError, match="path_limit"):
        bounds.flexible_min_time(model, man, "both", 0.05, path_limit=-1.0)
    env = gym.make("scole_gym/OrbitSlew-v0", **_kwargs(((0.0, 0.0, 1.0), 10.0), "perturbation", "none"))
    with pytest.raises(ValueError, match="path_limit_deg"):
        TimeOptimal.from_env(env, path_limit_deg=0.0)
