"""The specification of a bound problem (scole_gym.bounds.spec.BoundSpec): frozen, hashable,
normalized (equal problems, equal specifications), validated with errors that name the value, and
the key of the bounds cache (a changed field misses it, an entry of another format is not read).

Orbit roll20, 2 modes, dt 0.1 s: the cheapest LPs.
"""

import dataclasses
import math

import numpy as np
import pytest

from scole_gym import bounds, make_model
from scole_gym.bounds import BoundSpec
from scole_gym.bounds.cache import cached
from scole_gym.bounds.spec import SPEC_FORMAT

DT = 0.1


@pytest.fixture(scope="module")
def model():
    return make_model("orbit", n_modes=2)


@pytest.fixture()
def spec(model):
    return BoundSpec(model, "roll20", "both", DT)


def _n_x(model):
    return 6 + 2 * model.dynamics.n_p


def test_the_spec_is_frozen_and_hashable(spec):
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.dt = 0.2
    assert isinstance(hash(spec), int) and {spec: 1}[spec] == 1


def test_equal_problems_are_equal_specs_with_equal_hashes(model, spec):
    same = BoundSpec(model, model.maneuver("roll20"), [4, 3, 2, 1, 0, 0], np.float64(DT), x0=np.zeros(_n_x(model)),
                     target_offset=[0.0] * _n_x(model), horizon=spec.horizon_s)
    assert same == spec and hash(same) == hash(spec)
    assert same.actuators == (0, 1, 2, 3, 4) and same.x0 is None and same.horizon is None
    assert spec.config == "orbit" and spec.n_modes == 2 and spec.format == SPEC_FORMAT
    # another model object (a pickled copy, a perturbed one) is another problem
    other = make_model("orbit", n_modes=2, align_modes_to=model)
    assert other is not model and BoundSpec(other, "roll20", "both", DT) != spec


@pytest.mark.parametrize("change", [{"margin": 0.9}, {"dt": 0.2}, {"actuators": "shuttle"}, {"horizon": 60.0},
                                    {"linearization": "target"}, {"max_mode_hz": 0.5}, {"path_limit": 0.2},
                                    {"maneuver": "pitch90"}, {"path_tolerance": 0.01}])
def test_a_changed_field_is_another_spec(spec, change):
    other = spec.replace(**change)
    assert other != spec and hash(other) != hash(spec)


def test_the_spec_is_the_cache_key(model, spec):
    kw = bounds.flexible_min_time(model, "roll20", "both", DT)
    info = bounds.cache_info()
    assert bounds.flexible_min_time(spec) == kw  # the keywords made the same spec: a hit
    assert bounds.cache_info()["hits"] == info["hits"] + 1 and bounds.cache_info()["misses"] == info["misses"]
    changed = bounds.flexible_min_time(spec.replace(margin=0.9))  # a changed option misses
    assert bounds.cache_info()["misses"] > info["misses"]
    assert changed["margin"] == 0.9 and changed["n_steps"] >= kw["n_steps"]
    # an entry made under another format is not read as this one's
    old = spec.replace()
    object.__setattr__(old, "format", SPEC_FORMAT - 1)
    assert old != spec
    bounds.cache_clear()
    cached(old, lambda: {"min_time_s": -1.0})
    assert bounds.flexible_min_time(spec) == kw and bounds.cache_info()["hits"] == 0  # nothing read


def test_the_bound_functions_take_a_spec(model, spec):
    res = bounds.flexible_min_time(spec, return_command=True)
    assert res["command"].shape == (res["n_steps"], 5)
    assert bounds.flexible_feasible(spec, n_steps=res["n_steps"])[0]
    assert not bounds.flexible_feasible(spec, n_steps=res["infeasible_at"])[0]
    assert bounds.flexible_feasible(model, "roll20", "both", DT, res["infeasible_at"]) == (False, None)
    rigid = spec.rigid()
    assert rigid.bound == "rigid" and bounds.rigid_min_time(rigid) == bounds.rigid_min_time(model, "roll20", "both", DT)
    with pytest.raises(ValueError, match="rigid BoundSpec"):
        bounds.rigid_min_time(spec)
    for flexible in (bounds.flexible_min_time, lambda s: bounds.flexible_feasible(s, n_steps=1)):
        with pytest.raises(ValueError, match="flexible BoundSpec, got bound='rigid'"):
            flexible(rigid)
    with pytest.raises(ValueError, match="no other problem options.*margin"):
        bounds.flexible_min_time(spec, margin=0.5)
    with pytest.raises(ValueError, match="no other problem options.*dt"):
        bounds.rigid_min_time(rigid, dt=0.05)


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("dt", 0.0, r"dt must be a number in \(0, 1\] s, got 0.0"),
        ("dt", True, r"dt must be .* got True"),
        ("actuators", "arm", r"actuators='arm' is not allowed; allowed: \['both', 'shuttle', 'reflector'\]"),
        ("actuators", [7], r"actuator indices must be in 0..4, got \[7\]"),
        ("maneuver", "roll21", r"unknown maneuver 'roll21'; allowed"),
        ("bound", "both", r"bound='both' is not allowed; allowed: \['flexible', 'rigid'\]"),
        ("margin", 1.5, r"margin must be a number in \(0, 1\], got 1.5"),
        ("linearization", "exact", r"linearization='exact' is not allowed; allowed: \['slew', 'target'\]"),
        ("x0", np.zeros(3), r"x0 must have shape \(10,\), got \(3,\)"),
        ("target_offset", [math.nan] * 10, r"target_offset must be finite, got \[nan"),
        ("horizon", -1.0, r"horizon must be None or a finite time > 0 \(s\), got -1.0"),
        ("max_mode_hz", -2.0, r"max_mode_hz must be None or a frequency >= 0 \(Hz\), got -2.0"),
        ("path_limit", 0.0, r"path_limit must be None or a finite angle > 0 \(rad\), got 0.0"),
        ("path_tolerance", math.inf, r"path_tolerance must be a finite number >= 0, got inf"),
        ("path_check_interval_s", "1", r"path_check_interval_s must be a finite time >= 0 \(s\), got '1'"),
    ],
)
def test_a_bad_value_raises_naming_it(model, field, value, match):
    assert _n_x(model) == 10
    kw = {"maneuver": "roll20", "actuators": "both", "dt": DT, field: value}
    with pytest.raises(ValueError, match=match):
        BoundSpec(model, **kw)


def test_bad_specs_of_the_model_and_of_the_rigid_bound(model, spec):
    with pytest.raises(ValueError, match="model must be a SCOLEModel .*got str"):
        BoundSpec("orbit", "roll20", "both", DT)
    with pytest.raises(ValueError, match=r"a rigid BoundSpec takes no margin, x0 \(got margin=0.5, x0="):
        BoundSpec(model, "roll20", "both", DT, bound="rigid", margin=0.5, x0=np.ones(_n_x(model)))
    with pytest.raises(ValueError, match=r"dt must be a number in \(0, 1\] s, got 2.0"):
        spec.replace(dt=2.0)  # a copy is validated again
