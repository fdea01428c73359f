"""Real-world challenges (the ``challenge`` option): what a flight controller meets, on top of
the ideal problem (issue 30, part 1).

``challenge=None`` (the default) makes no :class:`Challenge` at all: the task's hooks are
``if task.challenge is not None`` and the envs step as they did, bit for bit.  Otherwise the
option is a tier name (:data:`TIERS`) or a dict of single challenges (:data:`CHALLENGE_KEYS`),
validated by :func:`check_challenge`, and the task holds a :class:`Challenge` of its batch of
copies (arrays with a leading copy axis: the single env is a batch of one, the vector and the
batched envs share the code).

The single challenges, in the order a step applies them:

* the action side, on the scaled command (the feedback with ``reference="bang-bang"``, the whole
  command with ``"none"``), before the task's saturation of the total, which stays as it is:

  - ``action_delay`` (control steps, an integer >= 0): the command applied over step k is the
    action given at step k - d (zero before the episode's first d steps);
  - ``dead_band`` (a fraction of the limit in (0, 1)): a command component smaller than
    ``dead_band * u_max`` gives none (a thruster's minimum impulse); larger ones pass unchanged;
  - ``quantization`` (a fraction of the limit in (0, 1]): the command is rounded to a multiple of
    ``quantization * u_max`` (a DAC's or a thruster valve's resolution);
  - ``lag_hz`` (the bandwidth f, Hz, > 0): a first-order lag ``u' = 2 pi f (c - u)``, exact for
    a command held over the step: ``u_k = u_{k-1} + (1 - exp(-2 pi f dt)) (c_k - u_{k-1})``,
    from rest at the reset; the output over step k is u_k;
  - ``rate_limit`` (a fraction of the limit per second, > 0; a number for both, or a dict
    ``{"torque": r, "force": r}``, either left out: no limit on it): the command changes by at
    most ``r * u_max * dt`` from one step to the next (from zero at the reset): it holds at
    every step, on the command before the saturation;

* ``disturbance`` (``{"torque": a, "noise": s}``, fractions of the shuttle's torque limit): a
  torque on the shuttle, added to what the actuators apply (not saturated, not part of
  ``info["command"]``, not in the effort): a constant per episode of magnitude ``a * M_max``
  about an axis uniform on the sphere, plus white noise of ``s * M_max`` (1 sigma per axis) drawn
  each control step and held over it.  The accelerometers feel it.  Levels: see
  :data:`DISTURBANCE_LEVELS`;

* the sensing, on the 14 sensor readings (``observation="sensors"`` only), after their white
  noise (``sensor_noise``):

  - ``bias`` (a dict with ``gyro`` (rad/s), ``accel`` (m/s^2), ``los`` (rad), 1 sigma): a bias
    per reading, drawn once per episode at its reset (Gaussian), constant within the episode;
  - ``los_quantization`` (rad, > 0): the LOS sensor's two readings rounded to its multiples;
  - ``dropped`` and ``stuck`` (each ``{"probability": p, "steps": n}``): at every observation
    each of the five sensors (shuttle gyro, reflector gyro, root accelerometer, reflector
    accelerometer, LOS sensor) not already in a fault starts one with probability p (a drop
    first, then a stick), which lasts n observations (the first included): a dropped sensor reads
    zero (its nominal value: the readings are deviations from it), a stuck one repeats the
    reading it gave at the observation before the fault began (the first observation of an
    episode cannot stick);

* ``observation_delay`` (control steps, an integer >= 0): the observation's measured entries (the
  state or the sensor readings; not the time and target entries, which the controller knows) at
  step k are those of step max(k - d, 0).

The structural-load cost, ``loads`` (True, or a dict of limits ``{"bending_nm", "torsion_nm",
"accel_ms2"}``, each left out: :data:`LOAD_LIMITS`): at every step (and reset) the
record, and ``info``, get ``cost``, the number of limits exceeded (0 to 3; the Safety-Gymnasium
convention of a cost beside the reward, which stays as it is), and ``structural_loads``, the
mast-root bending moment and torsion (N m) and the reflector's acceleration (m/s^2)
(:meth:`Challenge.loads`); :func:`scole_gym.evaluation.evaluate` totals it per episode
(``total_cost``).

The structure, ``structure``: a dict of ``randomize``'s structural keys, ``stiffness``,
``mass``, ``damping`` (relative spreads in [0, 1), default 0), ``n_variants`` (1 to 64, default
4) and ``variant_seed`` (default 0), and the drift's, ``drift`` (in (-1, 1), default 0),
``drift_steps`` (1 to :data:`MAX_DRIFT_STEPS`, default 8) and ``drift_sign`` (``"fixed"``, the
default, or ``"random"``):

* the per-episode part is ``randomize``'s (:mod:`scole_gym.envs.randomizer`), bit for bit: the
  ``n_variants`` structures built once from ``variant_seed``'s generator, their modes aligned
  to the nominal's, and each reset's one draw (:func:`~scole_gym.envs.randomizer.pick_variant`)
  of the nominal or one of them.  ``randomize`` may not give structural keys beside it (a
  ValueError naming both); its ``initial`` goes with it;
* the drift: the mast's stiffnesses ``EI_x``, ``EI_y`` and ``GJ`` (not its mass, nor the
  damping ratio) change within the episode by the factor ``1 + drift * t / T`` (``T`` the
  record's length, ``max_steps * dt``) on the structure drawn, the same every episode; with
  ``drift_sign="random"`` by ``1 +- drift * t / T``, the sign drawn at each reset (one draw,
  after the structure's; a chain for each sign).  Both dynamics fly it as a chain: each
  structure is ``drift_steps`` structures (at most one per step), one per segment of the record
  (of equal lengths, to a step), each at the factor of its segment's midpoint; a copy flies
  segment j's structure from the segment's first step on, its state carried over as it is
  (``task.variant``: each copy's structure, ``task.drift_factors`` and ``task.drift_signs``).
  The mast is axially rigid, so scaling its three stiffnesses by one factor scales its
  stiffness matrix: a chain's modes are its base's (to the eigensolver's accuracy) and its
  frequencies the base's times the factor's square root, so a modal coordinate means the same
  motion on every structure of the chain and the deflection and its rate are continuous at a
  switch (in the laboratory the coordinates are about each structure's own sag under its
  weight: the sag follows the stiffness at each switch, quasi-statically, and with it the LOS
  at rest, by a fraction of the sag's).  What is approximated: the stiffness is a staircase,
  not a ramp; each switch is a sudden change by about ``drift / drift_steps``, which changes a
  mode's amplitude by up to half that fraction (its phase by up to a quarter), depending on its
  phase at the switch.  Once a segment is short against the modes' periods the staircase
  converges to the ramp (about as the square of the segment's length: the midpoint rule); with
  the default 8 segments over a record much longer than the modes' periods it is a stiffness
  that changes in 8 small steps.  A drift of 0 builds no chain: the flight is the drift-free
  one, bit for bit.  On the perturbation dynamics each structure of a chain holds the maps of
  its segment alone (a ``window`` of :class:`~scole_gym.physics.perturbation.PerturbationModel`:
  the record's maps of those steps), so a chain costs about one structure's maps, plus a model
  (an eigensolve) per segment; a maneuver library's chains hold the whole record's maps for
  every structure (its disk cache's).

Every draw comes from the copy's own episode generator (the env's ``np_random``; the vector env's
per-copy generators), a fixed number of draws per copy whatever its state: the bias and the
disturbance's constant at each reset, and the disturbance's noise and the sensors' fault draws in
blocks of a record's steps (or observations), drawn at the reset and again whenever a block runs
out; so the same seed gives the same draws in the single, the vector and the batched envs, and a
step draws nothing one copy at a time.  With ``observation="state"`` a tier's sensing entries
do not apply (the state observation is an ideal estimator's); a dict that asks for them raises
ValueError.
"""

from __future__ import annotations

import math

import numpy as np

from ..validation import check_int, check_number, fail, is_number

#: the structural loads' limits of the cost (``"loads"``): the mast-root bending moment (N m),
#: its torsion (N m) and the reflector's acceleration (m/s^2): about 1.5 times the peaks of the
#: zero-order bang-bang roll20 flown without feedback (10 modes; orbit:
#: 6.7e3 N m, 890 N m, 0.75 m/s^2; laboratory: 128 N m, of which 74 N m at rest under its own
#: weight at the reflector's offset, 17 N m, 1.1 m/s^2), so that the ideal slew is within them and
#: a harsher one is not; not a strength of the SCOLE mast, which no source at hand gives
LOAD_LIMITS = {
    "orbit": {"bending_nm": 1e4, "torsion_nm": 1.5e3, "accel_ms2": 1.0},
    "lab": {"bending_nm": 200.0, "torsion_nm": 25.0, "accel_ms2": 1.5},
}
_LOAD_KEYS = ("bending_nm", "torsion_nm", "accel_ms2")

#: the sensing challenges (``observation="sensors"`` only)
SENSING_KEYS = ("bias", "dropped", "stuck", "los_quantization")
#: the keys of a dict of single challenges
CHALLENGE_KEYS = ("action_delay", "observation_delay", "rate_limit", "lag_hz", "quantization", "dead_band",
                  "disturbance", *SENSING_KEYS, "loads", "structure")
#: the most control steps of a delay
MAX_DELAY_STEPS = 1000
#: the sensor groups (columns of the 14 readings) that fail together: gyros (shuttle, reflector),
#: accelerometers (root, reflector), the LOS sensor
SENSOR_GROUPS = ((0, 3), (3, 6), (6, 9), (9, 12), (12, 14))
_GROUP_OF_COLUMN = np.repeat(np.arange(len(SENSOR_GROUPS)), [b - a for a, b in SENSOR_GROUPS])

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
#: which assumes the command it gave was applied), and none settles 50 % of hard ones (every
#: baseline's design assumes no delay, and a one-step delay of the action or of the observation
#: alone stops each of them from settling).  Every tier turns on the structural-load cost.  What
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
    (see the module docstring for each key)."""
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
        if key in ("action_delay", "observation_delay"):
            out[key] = check_int(name, val, 0, MAX_DELAY_STEPS, allowed=f"an integer in [0, {MAX_DELAY_STEPS}] (control steps)")
        elif key == "rate_limit":
            if is_number(val):
                r = check_number(name, val, 0, lo_open=True, allowed="a finite number > 0 (fraction of the limit per s) "
                                 "or a dict with keys ['torque', 'force']")
                out[key] = {"torque": r, "force": r}
            else:
                out[key] = _number_dict(name, val, ("torque", "force"), lambda n, k, v: check_number(
                    n, v, 0, lo_open=True, allowed="a finite number > 0 (fraction of the limit per s)"))
        elif key == "lag_hz":
            out[key] = check_number(name, val, 0, lo_open=True, allowed="a finite number > 0 (the lag's bandwidth, Hz)")
        elif key == "quantization":
            out[key] = check_number(name, val, 0, 1, lo_open=True, allowed="a fraction of the limit in (0, 1]")
        elif key == "dead_band":
            out[key] = check_number(name, val, 0, 1, lo_open=True, hi_open=True, allowed="a fraction of the limit in (0, 1)")
        elif key == "disturbance":
            out[key] = _number_dict(name, val, ("torque", "noise"), lambda n, k, v: check_number(
                n, v, 0, 1, allowed="a fraction of the shuttle's torque limit in [0, 1]"))
            out[key].setdefault("torque", 0.0)
            out[key].setdefault("noise", 0.0)
        elif key == "bias":
            out[key] = _number_dict(name, val, _BIAS_KEYS, lambda n, k, v: check_number(n, v, 0))
            for k in _BIAS_KEYS:
                out[key].setdefault(k, 0.0)
        elif key in ("dropped", "stuck"):
            out[key] = _number_dict(name, val, _FAULT_KEYS, lambda n, k, v: (
                check_number(n, v, 0, 1) if k == "probability" else check_int(n, v, 1, allowed="an integer >= 1 (observations)")),
                required=_FAULT_KEYS)
        elif key == "los_quantization":
            out[key] = check_number(name, val, 0, lo_open=True, allowed="a finite number > 0 (rad)")
        elif key == "structure":
            out[key] = _check_structure(name, val)
        elif key == "loads":
            if val is True or val is False:
                if val:
                    out[key] = dict(LOAD_LIMITS[config])
            else:
                if not isinstance(val, dict):
                    fail(name, val, f"True, False or a dict of limits with keys {list(_LOAD_KEYS)}")
                out[key] = dict(LOAD_LIMITS[config])
                out[key].update(_number_dict(name, val, _LOAD_KEYS, lambda n, k, v: check_number(n, v, 0, lo_open=True)))
    return out


class Challenge:
    """The challenges of a batch of ``n_envs`` copies: their state (delay lines, the actuators'
    state, the episode's bias and disturbance, the sensors' faults) and the task's hooks,
    :meth:`reset`, :meth:`act`, :meth:`disturb`, :meth:`applied`, :meth:`sense` and
    :meth:`delay`.  ``spec``: a validated option (:func:`check_challenge`)."""

    def __init__(self, spec, n_envs, dt, u_max, n_measured, block=1):
        self.spec = spec
        n = self.n_envs = int(n_envs)
        #: the draws of a copy's episode made at once, at its reset (and again whenever they run
        #: out): a record's steps (the disturbance noise) or observations (the sensors' faults)
        self.block = max(1, int(block))
        u_max = np.asarray(u_max, dtype=float)
        self._rngs = [None] * n  # each copy's episode generator, taken at its reset
        d = spec.get("action_delay", 0)
        self._abuf = np.zeros((n, d, 5)) if d else None
        self._dead = spec["dead_band"] * u_max if "dead_band" in spec else None
        self._quant = spec["quantization"] * u_max if "quantization" in spec else None
        self._lag = -math.expm1(-2.0 * math.pi * spec["lag_hz"] * dt) if "lag_hz" in spec else None
        self._lag_state = np.zeros((n, 5))
        rl = spec.get("rate_limit")
        if rl is not None:
            r = np.full(5, np.inf)
            if "torque" in rl:
                r[:3] = rl["torque"] * u_max[:3] * dt
            if "force" in rl:
                r[3:] = rl["force"] * u_max[3:] * dt
            self._rate = r
        else:
            self._rate = None
        self._rate_prev = np.zeros((n, 5))
        dist = spec.get("disturbance")
        self._dist = None if dist is None else (dist["torque"] * u_max[:3], dist["noise"] * u_max[:3])
        self._dist_const = np.zeros((n, 3))
        noisy = self._dist is not None and bool(self._dist[1].any())
        self._noise = np.zeros((self.block, n, 3)) if noisy else None  # each copy's block of noise draws (a column)
        self._noise_at = np.zeros(n, dtype=np.int64)  # the next one's index in it
        #: the disturbance of each copy's last step (n_envs, 5: the shuttle's three moments, then zeros)
        self.disturbance = np.zeros((n, 5))
        b = spec.get("bias")
        self._bias_std = None if b is None else np.repeat([b["gyro"], b["accel"], b["los"]], [6, 6, 2])
        #: each copy's sensor bias of its episode (n_envs, 14)
        self.bias = np.zeros((n, 14))
        self._losq = spec.get("los_quantization")
        self._faults = spec.get("dropped"), spec.get("stuck")
        self._fault_left = np.zeros((n, len(SENSOR_GROUPS)), dtype=np.int64)
        self._fault_kind = np.zeros((n, len(SENSOR_GROUPS)), dtype=np.int64)  # 1 dropped, 2 stuck
        self._last_y = np.zeros((n, 14))
        groups = len(SENSOR_GROUPS)
        # each copy's block of fault draws, one row an observation: whether a drop, and a stick,
        # would start in each sensor group (its uniforms against the probabilities)
        self._fault_draws = np.zeros((n, self.block, 2, groups), dtype=bool) if any(self._faults) else None
        self._fault_at = np.zeros(n, dtype=np.int64)
        od = spec.get("observation_delay", 0)
        self._obuf = np.zeros((n, od + 1, n_measured), dtype=np.float32) if od else None
        self._fresh = np.ones(n, dtype=bool)  # the copy's next observation is its reset's
        lim = spec.get("loads")
        #: whether the step's record has the structural-load cost (``"loads"``)
        self.has_loads = lim is not None
        self._limits = None if lim is None else np.array([lim[k] for k in _LOAD_KEYS])
        self._load_rows = None
        self._acc_key = self._acc_tables = None  # the reflector acceleration's tables, and what they are of

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_acc_key"] = state["_acc_tables"] = None  # (tables of the task's models: rebuilt from them)
        return state

    # ---- the hooks ------------------------------------------------------------------------
    def reset(self, i, rng):
        """Start copy ``i``'s episode, drawing its bias and disturbance from ``rng`` (its episode
        generator, kept for the episode's later draws)."""
        self._rngs[i] = rng
        if self._abuf is not None:
            self._abuf[i] = 0.0
        self._lag_state[i] = 0.0
        self._rate_prev[i] = 0.0
        self.disturbance[i] = 0.0
        if self._dist is not None:  # a magnitude about an axis uniform on the sphere
            v = rng.standard_normal(3)
            v /= max(np.linalg.norm(v), 1e-300)
            self._dist_const[i] = v * self._dist[0]
        if self._bias_std is not None:
            self.bias[i] = rng.standard_normal(14) * self._bias_std
        if self._noise is not None:
            self._draw_noise(i)
        if self._fault_draws is not None:
            self._draw_faults(i)
        self._fault_left[i] = 0
        self._fault_kind[i] = 0
        self._fresh[i] = True

    def _draw_noise(self, i):
        """Copy ``i``'s next block of disturbance noise (standard normal, per axis), from its generator."""
        self._noise[:, i] = self._rngs[i].standard_normal((self.block, 3))
        self._noise_at[i] = 0

    def _draw_faults(self, i):
        """Copy ``i``'s next block of fault draws, from its generator: a uniform per sensor group
        and kind at every observation, against the kind's probability."""
        groups = len(SENSOR_GROUPS)
        u = self._rngs[i].random((self.block, 2, groups))
        drop, stick = self._faults
        self._fault_draws[i, :, 0] = u[:, 0] < (drop["probability"] if drop is not None else -1.0)
        self._fault_draws[i, :, 1] = u[:, 1] < (stick["probability"] if stick is not None else -1.0)
        self._fault_at[i] = 0

    def act(self, u):
        """The scaled commands ``u`` (n_envs, 5) as the actuators give them, before the
        saturation: delayed, dead band, quantized, lagged, rate limited (a new array)."""
        if self._abuf is not None:
            buf = self._abuf
            out = buf[:, 0].copy()
            buf[:, :-1] = buf[:, 1:]
            buf[:, -1] = u
            u = out
        else:
            u = u.copy()
        if self._dead is not None:
            np.copyto(u, 0.0, where=np.abs(u) < self._dead)
        if self._quant is not None:
            np.divide(u, self._quant, out=u)
            np.rint(u, out=u)
            u *= self._quant
        if self._lag is not None:
            s = self._lag_state
            u -= s
            u *= self._lag
            s += u
            u = s.copy()
        if self._rate is not None:
            prev = self._rate_prev
            u -= prev
            np.clip(u, -self._rate, self._rate, out=u)
            prev += u
            u = prev.copy()
        return u

    def disturb(self, du, skip=None):
        """The input the structure feels over the step: the saturated command ``du`` plus each
        copy's disturbance torque (the noise drawn from its generator, but for the copies
        ``skip``, which the step resets instead)."""
        if self._dist is None:
            return du
        if self._noise is None:
            self.disturbance[:, :3] = self._dist_const
        else:
            at = self._noise_at
            if skip is not None and len(skip):
                idx = np.setdiff1d(np.arange(self.n_envs), skip)
                noise = np.zeros((self.n_envs, 3))
                noise[idx] = self._noise[at[idx], idx]
                at[idx] += 1
            else:
                a0 = at[0]
                noise = self._noise[a0] if (at == a0).all() else self._noise[at, np.arange(self.n_envs)]
                at += 1
            for i in np.flatnonzero(at >= self.block).tolist():  # (a block used up: the next one)
                self._draw_noise(i)
            self.disturbance[:, :3] = self._dist_const + noise * self._dist[1]
        return du + self.disturbance

    def applied(self, du):
        """The last step's input of every copy from its feedback ``du`` (the accelerometers')."""
        return du if self._dist is None else du + self.disturbance

    def sense(self, y, rows=None):
        """The sensor readings ``y`` (n, 14; of every copy, or of the copies ``rows``) with the
        episode's bias, the LOS quantization and the sensors' faults (a new array)."""
        idx = np.arange(self.n_envs) if rows is None else np.asarray(rows)
        y = y + self.bias[idx]
        if self._losq is not None:
            q = self._losq
            y[:, 12:14] = np.rint(y[:, 12:14] / q) * q
        drop, stick = self._faults
        if drop is not None or stick is not None:  # (one row of draws per copy, whatever its state)
            at = self._fault_at[idx]
            draws = self._fault_draws[idx, at]
            self._fault_at[idx] = at + 1
            for i in idx[at + 1 >= self.block].tolist():  # (a block used up: the next one)
                self._draw_faults(i)
            left, kind = self._fault_left[idx], self._fault_kind[idx]
            free = left == 0
            if drop is not None:
                start = free & draws[:, 0]
                left[start], kind[start] = drop["steps"], 1
                free &= ~start
            if stick is not None:  # (not at an episode's first observation: no reading before it)
                start = free & draws[:, 1] & ~self._fresh[idx, None]
                left[start], kind[start] = stick["steps"], 2
            active = left > 0
            if active.any():
                on, k = active[:, _GROUP_OF_COLUMN], kind[:, _GROUP_OF_COLUMN]
                y[on & (k == 1)] = 0.0
                stuck = on & (k == 2)
                y[stuck] = self._last_y[idx][stuck]
            self._fault_left[idx] = np.maximum(left - 1, 0)
            self._fault_kind[idx] = kind
            self._last_y[idx] = y
        return y

    def delay(self, obs, rows=None, n_measured=None):
        """The observations ``obs`` (n, d; changed in place and returned) with their measured
        entries (the first ``n_measured``) delayed; every call is an observation of its copies
        (the last hook of one)."""
        idx = np.arange(self.n_envs) if rows is None else np.asarray(rows)
        buf = self._obuf
        if buf is not None:
            d = buf.shape[2]
            fresh = self._fresh[idx]
            if fresh.any():
                buf[idx[fresh]] = obs[fresh, None, :d]
            b = buf[idx]
            b[:, :-1] = b[:, 1:]
            b[:, -1] = obs[:, :d]
            buf[idx] = b
            obs[:, :d] = b[:, 0]
        self._fresh[idx] = False
        return obs

    # ---- the structural loads (``"loads"``) ----------------------------------------------
    def loads(self, task, x, t, rows=None):
        """The structural loads of perturbation-coordinate states ``x`` (of every copy, or of the
        copies ``rows``) at times ``t``, each on the structure it flies, and their cost: ``{"cost":
        (n,), the number of limits exceeded (0 to 3), "structural_loads": (n, 3), the mast-root
        bending moment (N m), its torsion (N m) and the reflector's acceleration (m/s^2)}``.

        The root moments are the root element's internal moments, ``EI w''`` and ``GJ theta'``
        at the root (:func:`root_load_rows`, the mode-displacement method) of the deflection
        (the laboratory's includes its sag under its weight); the acceleration is that of the
        reflector's c.m.: the nominal rigid slew's (:meth:`_nominal_acceleration`) plus the
        deviation from it (the reflector accelerometer's noise-free reading, ``observation.sensors``),
        without the orbit's own terms (the orbital rate's, ~1e-3 rad/s).  On the perturbation
        dynamics both are rows of the state and the step's input (:meth:`_load_tables`): one
        product a step."""
        tables = self._load_tables(task)
        if tables is None:
            L, acc = self._loads_of_sensors(task, x, t, rows)
        else:
            La = self._table_product(task, tables, x, rows)
            L, acc = La[:, 3:], La[:, :3]
        out = np.empty((len(x), 3))
        out[:, 0] = np.hypot(L[:, 0], L[:, 1])
        np.abs(L[:, 2], out=out[:, 1])
        out[:, 2] = np.sqrt(np.einsum("ij,ij->i", acc, acc))
        cost = (out > self._limits).sum(axis=1).astype(float)
        return {"cost": cost, "structural_loads": out}


    def _root_rows(self, task):
        """``(G, g0)`` of :func:`root_load_rows`, stacked over the task's structures."""
        key = id(task.models), len(task.models)
        if self._load_rows is None or self._load_rows[0] != key:
            G, g0 = zip(*(root_load_rows(m) for m in task.models))
            self._load_rows = key, np.stack(G), np.stack(g0)
        return self._load_rows[1:]

    def _loads_of_sensors(self, task, x, t, rows=None):
        """The root moments (n, 3) and the reflector c.m.'s acceleration (n, 3) of states ``x``
        (every copy's, or the copies ``rows``) at times ``t``: the root rows of the elastic
        coordinates, and the reflector accelerometer's noise-free reading of the simulators'
        accelerations (``observation.sensors``) plus the nominal slew's.  The nonlinear
        dynamics' path, and the definition that :meth:`_load_tables` gives in rows."""
        from .observation import sensors

        G, g0 = self._root_rows(task)
        eta = x[:, 3 : 3 + task._n]
        if len(G) == 1:
            L = eta @ G[0].T + g0[0]
        else:
            v = task.variant if rows is None else task.variant[rows]
            L = np.einsum("eij,ej->ei", G[v], eta) + g0[v]
        return L, sensors(task, x, t, None, rows)[:, 9:12] + self._nominal_acceleration(task, t, rows)

    def _load_tables(self, task):
        """The loads as rows of the perturbation model, a table per structure (made by
        :meth:`_load_table` when a copy first flies it: a list, None where not yet made); None
        on the nonlinear dynamics (its accelerations are not rows of the state).  Kept while
        the task's structures are."""
        key = id(task.models), len(task.models), id(task.sims), len(task.sims)
        if self._acc_key != key:
            from .simulators import PerturbationSim

            self._acc_key = key
            self._acc_tables = [None] * len(task.sims) if all(isinstance(s, PerturbationSim) for s in task.sims) else None
        return self._acc_tables

    def _load_table(self, task, v):
        """Structure ``v``'s table ``(n_maneuvers, max_steps + 1, 6, n_x + 6)``: at step k of
        maneuver j, the rows that give from ``[x, du, 1]`` the reflector c.m.'s acceleration (3:
        the reflector accelerometer's readings of the model's accelerations,
        ``observation.sensors``, and the nominal rigid slew's, :meth:`_nominal_acceleration`, in
        the last column), then the root moments (3: :func:`root_load_rows`, the sag's in the
        last column)."""
        from .sensors import sensor_readings

        tables = self._acc_tables
        if tables[v] is not None:
            return tables[v]
        sim = task.sims[v]
        G, g0 = self._root_rows(task)
        steps = np.arange(task.max_steps + 1)
        n_x, n_w, n = sim.n_x, sim.n_x - 3 - sim.pm.n_p, task._n
        # the accelerometer's reading is linear in the accelerations, whatever the state: its rows
        R = sensor_readings(task.problems[0], np.zeros((n_w, n_x)), np.eye(n_w), np.zeros(n_w),
                            model=task.models[v])[:, 9:12].T
        T = np.zeros((len(sim.pms), len(steps), 6, n_x + 6))
        for j, pm in enumerate(sim.pms):
            A, B, d = pm.grid_coefficients(keep=False)  # (the table keeps what it needs of them)
            kk = np.minimum(steps, pm.n_steps)
            T[j, :, :3, :n_x] = R @ A[kk][:, n_x - n_w :]
            T[j, :, :3, n_x : n_x + 5] = R @ B[kk][:, n_x - n_w :]
            nominal = nominal_acceleration(task, np.full(len(steps), j), steps * task.dt)
            T[j, :, :3, -1] = d[kk][:, n_x - n_w :] @ R.T + nominal
        T[:, :, 3:, 3 : 3 + n] = G[v]
        T[:, :, 3:, -1] = g0[v]
        tables[v] = T
        return T

    def _table_product(self, task, tables, x, rows=None):
        """The loads' rows of :meth:`_load_tables` times ``[x, du, 1]`` (n, 6) of states ``x``
        (every copy's, or the copies ``rows``), each copy on its maneuver, step and structure:
        one gathered product (one GEMM where the copies are in lockstep on one map)."""
        idx = slice(None) if rows is None else np.asarray(rows)
        k = np.minimum(task._k()[idx], task.max_steps)
        m = task.m_idx[idx]
        du = self.applied(task.last_du)
        du = np.broadcast_to(du, (task.n_envs, 5))[idx]
        aug = np.concatenate([x, du, np.ones((len(x), 1))], axis=1)
        if len(tables) == 1:
            return _rows_times(self._load_table(task, 0), m, k, aug)
        v = task.variant[idx]
        out = np.empty((len(x), 6))
        for j in np.unique(v).tolist():
            sel = v == j
            out[sel] = _rows_times(self._load_table(task, j), m[sel], k[sel], aug[sel])
        return out

    def _nominal_acceleration(self, task, t, rows=None):
        """:func:`nominal_acceleration` of every copy (or of the copies ``rows``) at times ``t``."""
        return nominal_acceleration(task, task.m_idx if rows is None else task.m_idx[rows], t)


def _rows_times(T, m, k, aug):
    """Each copy's rows ``T[m, k]`` times its ``aug``: one GEMM where the copies are in lockstep
    on one maneuver, else a gathered product."""
    if len(k) and k.min() == k.max() and m.min() == m.max():
        return aug @ T[m[0], k[0]].T
    return np.einsum("nij,nj->ni", T[m, k], aug)


def nominal_acceleration(task, m_idx, t):
    """The reflector c.m.'s acceleration (body axes, m/s^2) in the nominal rigid slews of the
    task's maneuvers ``m_idx`` (n,) at times ``t``: ``w' x r + w x (w x r)``, ``r`` from the
    point it turns about (in orbit the c.m., in the laboratory the joint B), of the nominal model."""
    dyn = task.nominal_model.dynamics
    if task.nominal_model.config == "orbit":
        r = dyn.los_base - dyn.S0 / dyn.m
    else:
        r = dyn.los_base - task.nominal_model.joint_position
    m_idx = np.asarray(m_idx)
    t = np.broadcast_to(np.asarray(t, float), m_idx.shape)
    out = np.empty((len(m_idx), 3))
    for j in np.unique(m_idx).tolist():
        sel = m_idx == j
        man = task.problems[j].maneuver
        w, wd = man.omega(t[sel]).reshape(-1, 3), man.omega_dot(t[sel]).reshape(-1, 3)
        out[sel] = np.cross(wd, r) + np.cross(w, np.cross(w, r))
    return out


def root_rows(model):
    """(3, ndof): the mast-root moments about body x, y and z (N m; the moments the shuttle
    applies to the mast's root, which hold it deflected) of the appendage's finite-element
    coordinates q (:func:`~scole_gym.physics.structure.discretize_appendage`): the root element's
    stiffness rows at its root node, which are its internal moments there, ``EI w''(0)`` and
    ``GJ theta'(0)``, exactly, for its cubic and linear shape functions."""
    from ..physics.structure import _bending_stiffness

    p = model.params
    le = p.mast_length / p.n_elements
    R = np.zeros((3, model.mode_shapes.shape[0]))  # node 1's dofs: ux, theta_y, uy, theta_x, theta_z
    kb_y = _bending_stiffness(p.mast_ei_y, le)  # uy, theta_x: the moment about x
    R[0, 2], R[0, 3] = kb_y[1, 2], kb_y[1, 3]
    kb_x = _bending_stiffness(p.mast_ei_x, le)  # ux, theta_y (w' = -theta_y): the moment about y
    R[1, 0], R[1, 1] = -kb_x[1, 2], kb_x[1, 3]
    R[2, 4] = -p.mast_gj / le  # theta_z: the torsion
    return R


def root_load_rows(model):
    """``(G, g0)``: the mast-root moments (:func:`root_rows`) of a structure's elastic
    coordinates, ``G @ eta + g0``: the rows times the mode shapes, and ``g0`` the laboratory's
    sag under its own weight (``model.static_deflection``, about which its modes are; zero in
    orbit)."""
    R = root_rows(model)
    q0 = getattr(model, "static_deflection", None)
    g0 = np.zeros(3) if q0 is None else R @ q0
    return R @ model.mode_shapes, g0
