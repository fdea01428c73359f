"""Parameters: SI conversion, provenance, validation of bad values and options."""

import numpy as np
import pytest

import scole_gym
from scole_gym.physics.parameters import FT, LBF, SLUG, LabParameters, OrbitParameters, lab_article


def test_orbit_defaults_are_the_scole_values_in_si():
    p = OrbitParameters()
    assert p.shuttle_mass == pytest.approx(6366.46 * 14.593903)
    assert p.mast_length == pytest.approx(130 * 0.3048)
    assert p.shuttle_inertia[0, 2] == pytest.approx(145_393 * 14.593903 * 0.3048**2)
    assert p.shuttle_inertia[0, 1] == 0.0 and p.shuttle_inertia[1, 2] == 0.0
    assert p.reflector_offset == pytest.approx(np.array([18.75, -32.5, 0.0]) * 0.3048)
    assert p.shuttle_moment_max == pytest.approx(np.full(3, 10_000 * LBF * FT))
    assert p.reflector_force_max == pytest.approx(np.full(2, 800 * LBF))
    # the mast weighs what the reflector weighs (docs/scole.md: 12.42 slug each)
    assert p.mast_mass_per_length * p.mast_length == pytest.approx(12.42 * SLUG, rel=1e-3)


def test_lab_article_is_derived_from_geometry():
    art = lab_article()
    # steel plate 2.4 x 1.2 x 0.04 m
    assert art["shuttle_mass"] == pytest.approx(7850 * 2.4 * 1.2 * 0.04)
    assert art["shuttle_inertia"][0, 0] == pytest.approx(art["shuttle_mass"] * (1.2**2 + 0.04**2) / 12)
    lp = LabParameters()
    assert lp.mast_length == pytest.approx(10 * FT)
    # same proportions of the reflector offset as in orbit
    assert lp.reflector_offset[:2] / lp.mast_length == pytest.approx(np.array([18.75, -32.5]) / 130)


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("shuttle_mass", -1.0, "shuttle_mass must be > 0"),
        ("mast_ei_x", 0.0, "mast_ei_x must be > 0"),
        ("mast_gj", float("nan"), "mast_gj must be a finite number"),
        ("damping_ratio", 1.0, r"damping_ratio must be in \[0, 1\)"),
        ("damping_ratio", -0.1, r"damping_ratio must be in \[0, 1\)"),
        ("shuttle_inertia", [[1, 2, 0], [0, 1, 0], [0, 0, 1]], "shuttle_inertia must be symmetric"),
        ("reflector_inertia", np.diag([1.0, 1.0, -1.0]), "reflector_inertia must be positive definite"),
        ("reflector_inertia", np.diag([1.0, 1.0, 5.0]), "triangle inequality"),
        ("shuttle_moment_max", [1.0, 0.0, 1.0], "shuttle_moment_max must be > 0"),
        ("reflector_offset", [1.0, 2.0], "reflector_offset must have shape"),
        ("n_elements", 0, "n_elements must be an integer"),
    ],
)
def test_bad_parameter_names_the_value(field, value, match):
    with pytest.raises(ValueError, match=match):
        OrbitParameters(**{field: value})


def test_bad_lab_parameters():
    with pytest.raises(ValueError, match="joint_offset must be > 0"):
        LabParameters(joint_offset=0.0)
    with pytest.raises(ValueError, match="friction_coulomb must be a finite number >= 0"):
        LabParameters(friction_coulomb=-1.0)
    with pytest.raises(ValueError, match="cable_damping_ratio"):
        LabParameters(cable_damping_ratio=2.0)


def test_make_model_options_are_validated():
    with pytest.raises(ValueError, match=r"config must be one of \['orbit', 'lab'\], got 'moon'"):
        scole_gym.make_model("moon")
    with pytest.raises(ValueError, match="n_modes must be an integer in"):
        scole_gym.make_model("orbit", n_modes=0)
    with pytest.raises(ValueError, match="n_modes must be a positive integer"):
        scole_gym.make_model("orbit", n_modes=2.5)
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['mast_lenght'\]"):
        scole_gym.make_model("orbit", mast_lenght=3.0)
    with pytest.raises(ValueError, match="friction_viscous"):
        scole_gym.make_model("orbit", friction_viscous=1.0)  # a lab-only parameter
    m = scole_gym.make_model("orbit")
    with pytest.raises(ValueError, match="unknown maneuver 'yaw45'"):
        m.maneuver("yaw45")
    with pytest.raises(ValueError, match=r"maneuver angle must be in \[0, 180\]"):
        m.maneuver(([0, 0, 1], 270.0))
    with pytest.raises(ValueError, match="maneuver axis must be a non-zero"):
        m.maneuver(([0, 0, 0], 10.0))


def test_overrides_and_replace():
    p = OrbitParameters().replace(damping_ratio=0.01)
    assert p.damping_ratio == 0.01
    with pytest.raises(ValueError, match="unknown parameter"):
        p.replace(dampingratio=0.01)
    m = scole_gym.make_model("orbit", n_modes=4, mast_gj=2 * OrbitParameters().mast_gj)
    assert m.params.mast_gj == pytest.approx(2 * OrbitParameters().mast_gj)
