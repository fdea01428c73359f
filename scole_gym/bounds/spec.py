"""The specification of a bound problem, :class:`BoundSpec`: everything that defines a bound's
result, validated once, frozen and hashable.  It is the key of the bounds cache
(:mod:`scole_gym.bounds.cache`): equal specifications are the same problem, and a specification
that differs in any field (a format change of the bounds included, :data:`SPEC_FORMAT`) is
another one.

    spec = BoundSpec(make_model("orbit", n_modes=4), "roll20", "both", 0.05, path_limit=0.09)
    flexible_min_time(spec)                        # the same as the keyword arguments
    rigid_min_time(spec.rigid())                   # the rigid bound of the same actuators and grid
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..envs.problem import ACTUATORS, EXTRA_TIME_S
from ..physics.maneuver import Maneuver
from ..physics.model import SCOLEModel
from .lp import PATH_CHECK_INTERVAL_S, PATH_TOLERANCE

__all__ = ["BOUNDS", "LINEARIZATIONS", "SPEC_FORMAT", "BoundSpec"]

#: the format of the bounds' results: part of every :class:`BoundSpec` (and so of every cache
#: key), raised when a change of the code changes what a specification's result is
SPEC_FORMAT = 1
#: the bounds a specification can be of
BOUNDS = ("flexible", "rigid")
#: the models the flexible bound linearizes about: the slew itself, or rest at the target
LINEARIZATIONS = ("slew", "target")
#: the options of the flexible bound only, with their defaults (a rigid specification has these)
_FLEXIBLE_ONLY = {"margin": 1.0, "linearization": "slew", "x0": None, "horizon": None, "max_mode_hz": None,
                  "target_offset": None, "path_limit": None, "path_tolerance": PATH_TOLERANCE,
                  "path_check_interval_s": PATH_CHECK_INTERVAL_S}


def _is_number(x):
    return not isinstance(x, bool) and isinstance(x, (int, float, np.integer, np.floating))


def actuator_indices(actuators):
    """The sorted indices into [Mx, My, Mz, Fx, Fy] of ``actuators`` (a name or indices)."""
    if isinstance(actuators, str):
        if actuators not in ACTUATORS:
            raise ValueError(f"actuators={actuators!r} is not allowed; allowed: {list(ACTUATORS)} or indices into 0..4")
        return ACTUATORS[actuators]
    try:
        idx = tuple(sorted({int(i) for i in actuators}))
    except (TypeError, ValueError):
        raise ValueError(f"actuators must be one of {list(ACTUATORS)} or indices into 0..4, got {actuators!r}") from None
    if not idx or idx[0] < 0 or idx[-1] > 4:
        raise ValueError(f"actuator indices must be in 0..4, got {actuators!r}")
    return idx


def actuator_name(idx):
    """The name of the actuator set ``idx`` (``"both"``, ...), or its indices as a string."""
    for name, val in ACTUATORS.items():
        if tuple(val) == tuple(idx):
            return name
    return str(tuple(idx))


def resolve_maneuver(model, maneuver_spec):
    """A Maneuver as it is, or ``model.maneuver(maneuver_spec)`` (a preset or (axis, angle_deg))."""
    if isinstance(maneuver_spec, Maneuver):
        return maneuver_spec
    return model.maneuver(maneuver_spec)


def with_modes(model, n_modes):
    """``model``, or the model of its configuration and parameters with ``n_modes`` modes."""
    if n_modes is None or int(n_modes) == model.n_modes:
        return model
    from ..physics import make_model

    fields = {f.name: getattr(model.params, f.name) for f in dataclasses.fields(model.params)}
    return make_model(model.config, n_modes=int(n_modes), **fields)


def check_dt(dt):
    """``dt`` as a float, or a ValueError unless it is a number in (0, 1] s."""
    if not _is_number(dt) or not (math.isfinite(dt) and 0 < dt <= 1.0):
        raise ValueError(f"dt must be a number in (0, 1] s, got {dt!r}")
    return float(dt)


def check_path_limit(path_limit):
    """``path_limit`` as a float (or None), or a ValueError unless it is a finite angle > 0."""
    if path_limit is None:
        return None
    if not _is_number(path_limit) or not (math.isfinite(path_limit) and path_limit > 0):
        raise ValueError(f"path_limit must be None or a finite angle > 0 (rad), got {path_limit!r}")
    return float(path_limit)


def steps(time_s, dt):
    """Whole control intervals covering ``time_s`` (a continuous time rounded up)."""
    return math.ceil(time_s / dt - 1e-9)


def slew_horizon(model, maneuver, dt):
    """The environments' default record (and so their cached perturbation model's horizon)."""
    return math.ceil(maneuver.duration + EXTRA_TIME_S[model.config]) + dt


def _number(name, value, allowed, ok, none=False):
    """``value`` as a float if it is a number with ``ok(value)``, else a ValueError naming it."""
    if none and value is None:
        return None
    if not _is_number(value) or not ok(float(value)):
        raise ValueError(f"{name} must be {'None or ' if none else ''}{allowed}, got {value!r}")
    return float(value)


def _state(name, value, n_x):
    """A state-sized option (``x0``, ``target_offset``) as a tuple of floats, None for None or zero."""
    if value is None:
        return None
    try:
        arr = np.asarray(value, float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be None or an array of shape ({n_x},), got {value!r}") from None
    if arr.shape != (n_x,):
        raise ValueError(f"{name} must have shape ({n_x},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return tuple(arr.tolist()) if np.any(arr) else None  # zero: rest at the initial attitude (the default)


@dataclasses.dataclass(frozen=True)
class BoundSpec:
    """One bound problem: the model, the maneuver, the actuators and control interval, and, for the
    flexible bound, its limits, linearization, initial and final states, horizon and tolerances.

    Validated once, here (a ValueError names the value and what is allowed), and normalized, so
    that the specifications of one problem are equal: actuator names become their indices, a
    preset or (axis, angle_deg) maneuver the model's Maneuver, a zero ``x0`` or ``target_offset``
    None, arrays tuples.  Frozen and hashable: the key of the bounds cache.  The model is the
    object given (compared by identity, as the caches of the house do: a perturbed or aligned
    model is another problem); ``config`` and ``n_modes`` are its.  Fields (the options of
    :func:`~scole_gym.bounds.flexible.flexible_min_time`, ``docs/scole.md`` section 5):

    * ``model``: a :class:`~scole_gym.physics.SCOLEModel`; ``maneuver``: a Maneuver, preset or
      (axis, angle_deg) pair; ``actuators``: ``"both"``, ``"shuttle"``, ``"reflector"`` or indices
      into [Mx, My, Mz, Fx, Fy]; ``dt``: the control interval (s), in (0, 1];
    * ``bound``: ``"flexible"`` or ``"rigid"`` (a rigid specification leaves the other fields at
      their defaults: the rigid bound has none of them);
    * ``margin``: the fraction of the input limits used, in (0, 1]; ``linearization``: ``"slew"``
      or ``"target"``; ``x0``, ``target_offset``: None or a state (n_x,); ``horizon``: None (the
      default, :attr:`horizon_s`; a horizon equal to it is stored as None) or the
      discretization's horizon (s); ``max_mode_hz``: None (the Nyquist frequency)
      or the highest mode brought to rest (Hz); ``path_limit``: None or the largest deviation
      from the eigen-axis path (rad); ``path_tolerance``, ``path_check_interval_s``: the path
      constraint generation's accepted excess and the least spacing of its new steps (s).
    """

    model: SCOLEModel
    maneuver: Maneuver | str | tuple = dataclasses.field(default="roll20", compare=False)
    actuators: tuple | str = "both"
    dt: float = 0.05
    _: dataclasses.KW_ONLY
    bound: str = "flexible"
    margin: float = 1.0
    linearization: str = "slew"
    x0: tuple | None = None
    horizon: float | None = None
    max_mode_hz: float | None = None
    target_offset: tuple | None = None
    path_limit: float | None = None
    path_tolerance: float = PATH_TOLERANCE
    path_check_interval_s: float = PATH_CHECK_INTERVAL_S
    #: what defines the maneuver (its name, axis, angle and acceleration): compared for it
    maneuver_key: tuple = dataclasses.field(init=False, repr=False)
    #: :data:`SPEC_FORMAT` when the specification was made
    format: int = dataclasses.field(init=False, default=SPEC_FORMAT, repr=False)

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        if not isinstance(self.model, SCOLEModel):
            raise ValueError(f"model must be a SCOLEModel (scole_gym.make_model), got {type(self.model).__name__}")
        if self.bound not in BOUNDS:
            raise ValueError(f"bound={self.bound!r} is not allowed; allowed: {list(BOUNDS)}")
        man = resolve_maneuver(self.model, self.maneuver)
        put("maneuver", man)
        put("maneuver_key", (man.name, tuple(float(a) for a in man.axis), float(man.angle), float(man.alpha)))
        put("actuators", tuple(int(i) for i in actuator_indices(self.actuators)))
        put("dt", check_dt(self.dt))
        put("margin", _number("margin", self.margin, "a number in (0, 1]", lambda m: 0.0 < m <= 1.0))
        if self.linearization not in LINEARIZATIONS:
            raise ValueError(f"linearization={self.linearization!r} is not allowed; allowed: {list(LINEARIZATIONS)}")
        n_x = 6 + 2 * self.model.dynamics.n_p
        put("x0", _state("x0", self.x0, n_x))
        put("target_offset", _state("target_offset", self.target_offset, n_x))
        put("horizon", _number("horizon", self.horizon, "a finite time > 0 (s)", lambda h: math.isfinite(h) and h > 0,
                               none=True))
        if self.horizon is not None and self.bound == "flexible" and self.horizon == self._default_horizon():
            put("horizon", None)  # the default given: the same problem as None's
        put("max_mode_hz", _number("max_mode_hz", self.max_mode_hz, "a frequency >= 0 (Hz)", lambda f: f >= 0,
                                   none=True))
        put("path_limit", check_path_limit(self.path_limit))
        put("path_tolerance", _number("path_tolerance", self.path_tolerance, "a finite number >= 0",
                                      lambda x: math.isfinite(x) and x >= 0))
        put("path_check_interval_s", _number("path_check_interval_s", self.path_check_interval_s,
                                             "a finite time >= 0 (s)", lambda x: math.isfinite(x) and x >= 0))
        if self.bound == "rigid":
            bad = [k for k, d in _FLEXIBLE_ONLY.items() if getattr(self, k) != d]
            if bad:
                raise ValueError(f"a rigid BoundSpec takes no {', '.join(bad)} (got "
                                 f"{', '.join(f'{k}={getattr(self, k)!r}' for k in bad)}); "
                                 "its fields are model, maneuver, actuators and dt")

    @property
    def config(self):
        """The model's configuration, ``"orbit"`` or ``"lab"``."""
        return self.model.config

    @property
    def n_modes(self):
        """The model's number of elastic modes."""
        return self.model.n_modes

    @property
    def horizon_s(self):
        """The discretization's horizon (s): ``horizon``, or by default the environments' record
        (linearized about the slew) or max(1.5 T, T + 5 s, 10 dt) (about rest at the target)."""
        return self._default_horizon() if self.horizon is None else self.horizon

    def _default_horizon(self):
        if self.linearization == "slew":
            return slew_horizon(self.model, self.maneuver, self.dt)
        man = self.maneuver
        return max(1.5 * man.duration, man.duration + 5.0, 10.0 * self.dt)

    def rigid(self):
        """The rigid bound's specification of the same model, maneuver, actuators and interval."""
        return BoundSpec(self.model, self.maneuver, self.actuators, self.dt, bound="rigid")

    def replace(self, **changes):
        """A copy with ``changes`` (validated again): ``dataclasses.replace``."""
        return dataclasses.replace(self, **changes)


def _is_default(value, default):
    return value is default or (type(value) is type(default) and value == default)


def spec_alone(spec, given):
    """The ``spec`` a bound function was called with, or a ValueError if other problem options
    were given with it (``given``: {name: (value, default)})."""
    if not isinstance(spec, BoundSpec):
        raise ValueError(f"expected a BoundSpec, got {type(spec).__name__}")
    extra = [k for k, (v, d) in given.items() if not _is_default(v, d)]
    if extra:
        raise ValueError(f"with a BoundSpec pass no other problem options (got {', '.join(extra)}); "
                         "make another spec with spec.replace(...)")
    return spec
