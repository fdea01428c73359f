"""The ``challenge`` option's values (:mod:`scole_gym.envs.challenge`, whose docstring says what
each challenge does): the keys of a dict of single challenges
(:data:`~scole_gym.envs.challenge_spec.CHALLENGE_KEYS`), the tiers
(:data:`~scole_gym.envs.challenge_spec.TIERS`) and the levels and bounds they are chosen from,
and the validation (:func:`~scole_gym.envs.challenge_spec.check_challenge`), which raises
ValueError naming the bad key or value and what is allowed.
"""

from __future__ import annotations

from ..validation import check_int, check_number, fail, is_number
from .structural_loads import _LOAD_KEYS, LOAD_LIMITS

#: the sensing challenges (``observation="sensors"`` only)
SENSING_KEYS = ("bias", "dropped", "stuck", "los_quantization")
#: the keys of a dict of single challenges
CHALLENGE_KEYS = ("action_delay", "observation_delay", "rate_limit", "lag_hz", "quantization", "dead_band",
                  "disturbance", *SENSING_KEYS, "loads", "structure")
#: the most control steps of a delay
MAX_DELAY_STEPS = 1000

#: The disturbance torques in orbit (300 km, the Shuttle with the SCOLE mast and reflector), in
#: order of magnitude, and what they are as a fraction of the 13,558 N m torque limit.
#: Aerodynamic: dynamic pressure 0.5 rho v^2 with rho ~ 1e-11 to 5e-11 kg/m^3 (solar minimum to
#: maximum) and v = 7.7 km/s is ~3e-4 to 1.5e-3 Pa; on ~100 to 400 m^2 of projected area (drag
#: coefficient ~2.2) a force of ~0.1 to 1 N, ~1 to 10 m from the centre of mass (the reflector at
#: the end of the 40 m mast moves the centre of pressure further): ~0.1 to 10 N m, about 1 N m
#: typical, nearly constant over an episode (its period is the 90 min orbit's).  Solar pressure:
#: 4.6e-6 N/m^2 on ~300 m^2, ~5 m off: ~1e-2 N m.  Residual magnetic dipole: ~10 A m^2 in
#: 3e-5 T: ~3e-4 N m.  Gravity gradient: modelled by the env itself.  Crew motion, venting and
#: thermal snaps: transients of ~0.1 to 10 N m.  So the constant part ~1 N m, a fraction ~1e-4 of
#: the limit, and the noise ~0.1 N m, ~1e-5; on the roll inertia (~1.6e6 kg m^2 with the mast and
#: reflector) 1 N m unopposed turns the shuttle by T t^2 / (2 I) ~ 5e-4 rad = 0.03 deg in 40 s:
#: about the 0.02 deg band, so this size matters.  (In the laboratory, a fraction 1e-4 of its
#: 50 N m limit is 5e-3 N m: a draft of air or the cable's torsion.)
DISTURBANCE_LEVELS = {"torque": 1e-4, "noise": 1e-5}

#: The tiers, chosen by measurement (``benchmarks/challenge_tiers.py``; the table and its
#: command in docs/results/challenge_tiers/results.md): LQG on the sensors settles at least
#: 90 % of easy episodes, at least one classical controller settles at least 50 % of medium ones
#: (LQG does not on the orbit: the 20 Hz lag and the rate limit together break its filter,
#: which assumes the command it gave was applied), and none at its default tuning settles 50 % of
#: hard ones (every baseline's design assumes no delay, and a one-step delay of the action or of
#: the observation alone stops each of them from settling).  A retuned LQR meets hard on both
#: configurations: input weight r = 1000 settles 16 of 20 laboratory episodes, r = 3e5 18-19 of
#: 20 orbit ones (docs/results/challenge_tiers/detuned_lqr/results.md).  Every tier turns on the
#: structural-load cost.  What
#: each value stands for:
#:
#: * ``lag_hz``, ``rate_limit``: the actuators' bandwidth and slew rate (50, 20, 10 Hz; 50, 20,
#:   10 times the limit per second: a full swing in 20, 50, 100 ms);
#: * ``quantization``, ``dead_band``: a valve's or a DAC's resolution and a thruster's minimum
#:   impulse (0.1 to 1 % and 0.1 to 0.5 % of the limit);
#: * ``disturbance``: 1, 5 and 10 times :data:`DISTURBANCE_LEVELS` (the aerodynamic torque's
#:   typical size, then a high solar activity's and a venting's);
#: * ``bias``, ``los_quantization``: a gyro's bias of 1e-6 to 5e-5 rad/s (0.2 to 10 deg/h, a
#:   tactical to an industrial gyro), an accelerometer's of 1e-5 to 5e-4 m/s^2 (1 to 50 ug), the
#:   LOS sensor's of 1e-6 to 5e-5 rad (0.2 to 10 arcsec) and its resolution 1e-5 to 5e-5 rad
#:   (2 to 10 arcsec, against the 0.02 deg = 3.5e-4 rad band);
#: * ``dropped``, ``stuck``: a sensor's frame lost or frozen (0.2 % of the observations for
#:   3 steps; 1 % for 10 steps);
#: * ``action_delay``, ``observation_delay`` (hard only): one control step each way.
TIERS = {
    "easy": {
        "lag_hz": 50.0,
        "rate_limit": 50.0,
        "quantization": 1e-3,
        "dead_band": 1e-3,
        "disturbance": dict(DISTURBANCE_LEVELS),
        "bias": {"gyro": 1e-6, "accel": 1e-5, "los": 1e-6},
        "los_quantization": 1e-5,
        "loads": True,
    },
    "medium": {
        "lag_hz": 20.0,
        "rate_limit": 20.0,
        "quantization": 5e-3,
        "dead_band": 2e-3,
        "disturbance": {"torque": 5e-4, "noise": 5e-5},
        "bias": {"gyro": 1e-5, "accel": 1e-4, "los": 1e-5},
        "los_quantization": 2e-5,
        "dropped": {"probability": 0.002, "steps": 3},
        "structure": {"stiffness": 0.05, "mass": 0.05, "damping": 0.2, "n_variants": 4, "drift": 0.02},
        "loads": True,
    },
    "hard": {
        "action_delay": 1,
        "observation_delay": 1,
        "lag_hz": 10.0,
        "rate_limit": 10.0,
        "quantization": 1e-2,
        "dead_band": 5e-3,
        "disturbance": {"torque": 1e-3, "noise": 1e-4},
        "bias": {"gyro": 5e-5, "accel": 5e-4, "los": 5e-5},
        "los_quantization": 5e-5,
        "dropped": {"probability": 0.01, "steps": 10},
        "stuck": {"probability": 0.01, "steps": 10},
        "structure": {"stiffness": 0.1, "mass": 0.1, "damping": 0.5, "n_variants": 8, "drift": 0.05,
                      "drift_sign": "random"},
        "loads": True,
    },
}

_BIAS_KEYS = ("gyro", "accel", "los")
#: the keys of the challenge ``"structure"``: ``randomize``'s structural keys (the per-episode
#: draw, :mod:`scole_gym.envs.randomizer`) and the drift's
STRUCTURE_KEYS = ("stiffness", "mass", "damping", "n_variants", "variant_seed", "drift", "drift_steps", "drift_sign")
#: the defaults of the challenge ``"structure"``'s keys (``n_variants`` and ``variant_seed`` as
#: ``randomize``'s)
STRUCTURE_DEFAULTS = {"stiffness": 0.0, "mass": 0.0, "damping": 0.0, "n_variants": 4, "variant_seed": 0, "drift": 0.0,
                      "drift_steps": 8, "drift_sign": "fixed"}
#: the ``drift_sign`` of the challenge ``"structure"``: the drift as given in every episode, or
#: its sign drawn per episode
DRIFT_SIGNS = ("fixed", "random")
#: the most structures of a drift's chain (``drift_steps``)
MAX_DRIFT_STEPS = 64
_FAULT_KEYS = ("probability", "steps")


def _number_dict(name, value, keys, check, required=()):
    allowed = f"a dict with keys {list(keys)}"
    if not isinstance(value, dict):
        fail(name, value, allowed)
    out = {}
    for key, val in value.items():
        if key not in keys:
            fail(f"{name} key", key, list(keys))
        out[key] = check(f"{name}[{key!r}]", key, val)
    for key in required:
        if key not in out:
            fail(name, value, f"{allowed}, {key!r} required")
    return out


def _check_structure(name, value):
    """The validated ``"structure"`` challenge: a dict of :data:`STRUCTURE_KEYS`, the defaults
    (:data:`STRUCTURE_DEFAULTS`) filled in."""
    def check(n, key, v):
        if key == "n_variants":
            return check_int(n, v, 1, 64)
        if key == "variant_seed":
            return check_int(n, v, 0)
        if key == "drift_steps":
            return check_int(n, v, 1, MAX_DRIFT_STEPS, allowed=f"an integer in [1, {MAX_DRIFT_STEPS}] (the structures of "
                             "the drift's chain)")
        if key == "drift_sign":
            if not isinstance(v, str) or v not in DRIFT_SIGNS:
                fail(n, v, list(DRIFT_SIGNS))
            return v
        if key == "drift":
            return check_number(n, v, -1.0, 1.0, lo_open=True, hi_open=True, allowed="a finite number in (-1, 1) (the "
                                "relative change of the mast's stiffnesses over the record)")
        return check_number(n, v, 0, 1.0, hi_open=True, allowed="a relative spread in [0, 1)")

    out = dict(STRUCTURE_DEFAULTS)
    out.update(_number_dict(name, value, STRUCTURE_KEYS, check))
    if out["drift_sign"] == "random" and not out["drift"]:
        fail(name, value, "drift_sign='random' only with a drift other than 0 (its sign is drawn)")
    return out

def check_challenge(challenge, observation="state", config="orbit"):
    """The validated ``challenge`` option: None, or a dict of single challenges (a copy, numbers
    as Python numbers; a tier's values, :data:`TIERS`, less its sensing entries where
    ``observation="state"``).  Raises ValueError naming the bad key or value and what is allowed
    (see :mod:`scole_gym.envs.challenge` for each key)."""
    if challenge is None:
        return None
    if isinstance(challenge, str):
        if challenge not in TIERS:
            fail("challenge", challenge, f"None, one of {list(TIERS)} or a dict with keys {list(CHALLENGE_KEYS)}")
        spec = check_challenge(TIERS[challenge], "sensors", config)
        if observation != "sensors":
            spec = {k: v for k, v in spec.items() if k not in SENSING_KEYS}
        return spec
    if not isinstance(challenge, dict):
        fail("challenge", challenge, f"None, one of {list(TIERS)} or a dict with keys {list(CHALLENGE_KEYS)}")
    out = {}
    for key, val in challenge.items():
        if key not in CHALLENGE_KEYS:
            fail("challenge key", key, list(CHALLENGE_KEYS))
        name = f"challenge[{key!r}]"
        if key in SENSING_KEYS and observation != "sensors":
            fail(name, val, f"only with observation='sensors' (a sensing challenge), but observation={observation!r}")
        if key in _ACTUATOR_KEYS:
            out[key] = _check_actuator(key, name, val)
        elif key == "disturbance":
            out[key] = _check_disturbance(name, val)
        elif key in SENSING_KEYS:
            out[key] = _check_sensing(key, name, val)
        elif key == "structure":
            out[key] = _check_structure(name, val)
        elif key == "loads":
            limits = _check_loads(name, val, config)
            if limits is not None:
                out[key] = limits
    return out


#: the challenges of the actuators and the delay lines (:func:`_check_actuator`)
_ACTUATOR_KEYS = ("action_delay", "observation_delay", "rate_limit", "lag_hz", "quantization", "dead_band")


def _check_actuator(key, name, val):
    """The validated value of a delay or an actuator challenge (``key`` of :data:`_ACTUATOR_KEYS`)."""
    if key in ("action_delay", "observation_delay"):
        return check_int(name, val, 0, MAX_DELAY_STEPS, allowed=f"an integer in [0, {MAX_DELAY_STEPS}] (control steps)")
    if key == "rate_limit":
        if is_number(val):
            r = check_number(name, val, 0, lo_open=True, allowed="a finite number > 0 (fraction of the limit per s) "
                             "or a dict with keys ['torque', 'force']")
            return {"torque": r, "force": r}
        return _number_dict(name, val, ("torque", "force"), lambda n, k, v: check_number(
            n, v, 0, lo_open=True, allowed="a finite number > 0 (fraction of the limit per s)"))
    if key == "lag_hz":
        return check_number(name, val, 0, lo_open=True, allowed="a finite number > 0 (the lag's bandwidth, Hz)")
    if key == "quantization":
        return check_number(name, val, 0, 1, lo_open=True, allowed="a fraction of the limit in (0, 1]")
    return check_number(name, val, 0, 1, lo_open=True, hi_open=True, allowed="a fraction of the limit in (0, 1)")


def _check_disturbance(name, val):
    """The validated ``"disturbance"``: both levels, a level left out 0."""
    out = _number_dict(name, val, ("torque", "noise"), lambda n, k, v: check_number(
        n, v, 0, 1, allowed="a fraction of the shuttle's torque limit in [0, 1]"))
    out.setdefault("torque", 0.0)
    out.setdefault("noise", 0.0)
    return out


def _check_sensing(key, name, val):
    """The validated value of a sensing challenge (``key`` of :data:`SENSING_KEYS`)."""
    if key == "bias":
        out = _number_dict(name, val, _BIAS_KEYS, lambda n, k, v: check_number(n, v, 0))
        for k in _BIAS_KEYS:
            out.setdefault(k, 0.0)
        return out
    if key in ("dropped", "stuck"):
        return _number_dict(name, val, _FAULT_KEYS, lambda n, k, v: (
            check_number(n, v, 0, 1) if k == "probability" else check_int(n, v, 1, allowed="an integer >= 1 (observations)")),
            required=_FAULT_KEYS)
    return check_number(name, val, 0, lo_open=True, allowed="a finite number > 0 (rad)")


def _check_loads(name, val, config):
    """The validated ``"loads"``: the limits (:data:`LOAD_LIMITS` of ``config``, those given
    replacing them), or None for False (no cost)."""
    if val is True or val is False:
        return dict(LOAD_LIMITS[config]) if val else None
    if not isinstance(val, dict):
        fail(name, val, f"True, False or a dict of limits with keys {list(_LOAD_KEYS)}")
    out = dict(LOAD_LIMITS[config])
    out.update(_number_dict(name, val, _LOAD_KEYS, lambda n, k, v: check_number(n, v, 0, lo_open=True)))
    return out
