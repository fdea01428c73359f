"""The options of a SCOLE slew environment, validated: :class:`TaskOptions`.

Every bad value raises ValueError naming the option, the value and what is allowed
(``name=value is not allowed; allowed: ...``, :mod:`scole_gym.validation`).  :func:`as_action`
checks an action the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..physics.maneuver import Maneuver
from ..validation import check_int, check_number, check_positive, fail
from .challenge import check_challenge
from .maneuvers import maneuver_set
from .problem import ACTUATORS, DEFAULT_CONTROL_DT
from .randomizer import RANDOMIZE_KEYS

DYNAMICS = ("perturbation", "nonlinear")
REFERENCES = ("bang-bang", "none")
OBSERVATIONS = ("state", "sensors")
DEFAULT_REWARD_WEIGHTS = {
    "time": 1.0,  # per unit of (time / T_ref) while not settled: the slew-time term
    "pointing": 1.0,  # log-scaled pointing error (see reward docs)
    "energy": 0.5,  # log-scaled elastic energy relative to E_ref
    "effort": 0.05,  # mean squared command fraction
    "settle_bonus": 1.0,  # once, when the episode settles
    "diverge_penalty": 10.0,  # once, when it diverges
}
DEFAULT_SENSOR_NOISE = {"gyro": 1e-6, "accel": 1e-5, "los": 1e-6}  # rad/s, m/s^2, rad (1 sigma)


def as_action(action, shape, cast=True):
    """``action`` as a float64 array of ``shape`` (``cast=False``: as an array of its own real
    dtype, not copied); raises ValueError, naming the value and what is allowed, for another
    shape, a complex or non-numeric value, a NaN or an infinity."""
    try:
        a = np.asarray(action)
    except (TypeError, ValueError):  # ragged nesting
        fail("action", action, f"a real array of shape {shape}")
    if a.dtype.kind not in "fiu":
        fail("action", action, f"a real (float or integer) array of shape {shape}, not dtype {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"action has shape {a.shape}; expected {shape}")
    if cast:
        a = a.astype(np.float64, copy=False)
    if not math.isfinite(float(a.sum(dtype=np.float64))):  # a NaN or an infinity anywhere makes the sum one
        raise ValueError(f"action must be finite, got {a.tolist()!r}")
    return a


def feedback_bounds(lo, hi, u_max):
    """The feedback's limits of a step, the one definition for the single env's step and the
    batch's: the maneuver's per-step bounds ``lo``, ``hi`` (``du_lo``, ``du_hi``: the total command
    within the actuators' limits) within the action's own range ``+-u_max``; rows or whole tables
    (numpy's maximum and minimum, exact)."""
    return np.maximum(lo, -u_max), np.minimum(hi, u_max)


def parse_env_kwargs(text, flag="--env-kwargs"):
    """The env options of a command-line JSON object ``text`` (``train.py``'s and ``evaluate.py``'s
    ``--env-kwargs``); ``ValueError`` naming ``flag`` and the text."""
    import json

    try:
        kwargs = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{flag} is not valid JSON ({exc}): {text!r}") from None
    if not isinstance(kwargs, dict):
        raise ValueError(f"{flag} must be a JSON object (a dict of env options), got {text!r}")
    return kwargs


def _nonnegative_dict(name, given, defaults):
    """``defaults`` updated with ``given`` (a dict of the same keys, each a finite number >= 0)."""
    out = dict(defaults)
    for key, val in (given or {}).items():
        if key not in defaults:
            fail(f"{name} key", key, list(defaults))
        out[key] = check_number(f"{name}[{key!r}]", val, 0)
    return out


@dataclass
class TaskOptions:
    """Validated options of a SCOLE slew environment (see the environment docstrings)."""

    config: str
    maneuver: object = "roll20"
    dynamics: str = "perturbation"
    n_modes: int = 10
    control_dt: float | None = None
    max_time_s: float | None = None
    reference: object = "bang-bang"
    actuators: str = "both"
    observation: str = "state"
    sensor_noise: dict | None = None
    randomize: dict | None = None
    reward_weights: dict | None = None
    terminate_on_settle: bool = True
    model_overrides: dict | None = None
    curriculum: object = None  # refused (see __post_init__): a training device, not an env option
    observe_target: bool | None = None
    challenge: object = None

    def __post_init__(self):
        if self.dynamics not in DYNAMICS:
            fail("dynamics", self.dynamics, list(DYNAMICS))
        check_int("n_modes", self.n_modes, 1, 40)
        self.control_dt = DEFAULT_CONTROL_DT[self.config] if self.control_dt is None else check_positive("control_dt", self.control_dt)
        if self.control_dt > 1.0:
            fail("control_dt", self.control_dt, "at most 1.0 s")
        if self.max_time_s is not None:
            self.max_time_s = check_positive("max_time_s", self.max_time_s)
        #: the validated maneuver option (:mod:`scole_gym.envs.maneuvers`): the library drawn from
        self.maneuver_set = maneuver_set(self.maneuver)
        self.maneuver = self.maneuver_set.spec
        if self.observe_target is None:
            self.observe_target = self.maneuver_set.distribution
        elif not isinstance(self.observe_target, (bool, np.bool_)):
            fail("observe_target", self.observe_target, [None, True, False])
        self.observe_target = bool(self.observe_target)
        if self.maneuver_set.continuous and self.dynamics != "nonlinear":
            fail("maneuver", self.maneuver, "n='continuous' with dynamics='nonlinear' only (on "
                 f"dynamics={self.dynamics!r} each maneuver needs a perturbation model, built once per maneuver: "
                 "a library, 'n': an integer)")
        if isinstance(self.reference, Maneuver) and (len(self.maneuver_set) > 1 or self.maneuver_set.continuous):
            fail("reference", self.reference, "'bang-bang' or 'none' with a maneuver distribution (a Maneuver reference "
                  "flies one maneuver)")
        if not (isinstance(self.reference, str) and self.reference in REFERENCES) and not isinstance(self.reference, Maneuver):
            fail("reference", self.reference, list(REFERENCES) + ["a scole_gym.physics.Maneuver"])
        if self.actuators not in ACTUATORS:
            fail("actuators", self.actuators, list(ACTUATORS))
        if self.observation not in OBSERVATIONS:
            fail("observation", self.observation, list(OBSERVATIONS))
        self.sensor_noise = _nonnegative_dict("sensor_noise", self.sensor_noise, DEFAULT_SENSOR_NOISE)
        self.reward_weights = _nonnegative_dict("reward_weights", self.reward_weights, DEFAULT_REWARD_WEIGHTS)
        if self.randomize is not None:
            if not isinstance(self.randomize, dict):
                fail("randomize", self.randomize, f"None or a dict with keys {list(RANDOMIZE_KEYS)}")
            for key, val in self.randomize.items():
                if key not in RANDOMIZE_KEYS:
                    fail("randomize key", key, list(RANDOMIZE_KEYS))
                if key == "n_variants":
                    check_int("randomize['n_variants']", val, 1, 64)
                elif key == "variant_seed":
                    check_int("randomize['variant_seed']", val, 0)
                else:
                    check_number(f"randomize[{key!r}]", val, 0, 10.0 if key == "initial" else 1.0, hi_open=True,
                                 allowed="a relative spread in [0, 1)" if key != "initial" else "a scale in [0, 10)")
        if not isinstance(self.terminate_on_settle, (bool, np.bool_)):
            fail("terminate_on_settle", self.terminate_on_settle, [True, False])
        if self.curriculum is not None:  # (no longer an env option: the env holds no count across episodes)
            fail("curriculum", self.curriculum, "None only: the curriculum is a training device now, the 'curriculum' key of "
                 "a hyperparameter set's 'train.py' section (agents.callbacks.CurriculumCallback drives it from the model's "
                 "steps; agents.curriculum.CurriculumWrapper for a single env); an episode's band is set with "
                 "env.unwrapped.set_band(tolerance_deg=..., initial_fraction=...) or reset(options={...})")
        #: the validated challenges (:mod:`scole_gym.envs.challenge`): None, or a dict of single challenges
        self.challenge = check_challenge(self.challenge, self.observation, self.config)
        if self.challenge is not None and "structure" in self.challenge:
            given = sorted(set(self.randomize or {}) - {"initial"})
            if given:  # one source of the structures (randomize's "initial" is the initial state's)
                fail("challenge['structure']", self.challenge["structure"], "only without randomize's structural keys "
                     f"{[k for k in RANDOMIZE_KEYS if k != 'initial']} (the challenge builds and draws the structures "
                     f"itself; randomize={{'initial': s}} goes with it), but randomize={self.randomize!r} gives {given}")
