"""The maneuvers of an environment: one fixed slew, or a distribution drawn from at every reset.

The ``maneuver`` option (:func:`maneuver_set` validates it) is one of

* a preset name (``"roll20"``, ``"pitch90"``, ``"hold"``) or an ``(axis, angle_deg)`` pair: one
  maneuver, every episode (the one-point case of a distribution);
* ``{"axis": "random", "angle_deg": [lo, hi]}``: an axis uniform on the sphere and an angle
  uniform in [lo, hi] (deg, 0 < lo < hi <= 180);
* ``{"axis": [x, y, z], "angle_deg": [lo, hi]}``: a fixed axis, the angle uniform in [lo, hi]
  (``"angle_deg": a``, a number: one maneuver);
* a list of fixed maneuvers (presets or pairs), drawn with equal probability.

A distribution is represented by a library of ``n`` maneuvers (default
:data:`DEFAULT_LIBRARY_SIZE`; key ``"n"``) drawn once from a generator of its own (key ``"seed"``,
default 0; the stream :data:`MANEUVER_STREAM`, apart from any reset seed's), as the structural
variants of ``randomize`` are: the perturbation model of a maneuver takes about a second to
build, so each library maneuver is built once (and cached on disk,
:mod:`scole_gym.envs.library`) and a reset only picks one, uniformly, from the episode's own
generator.  The same options give the same library everywhere, and a reset seed the same
maneuver.  A list is its own library.

On the nonlinear dynamics (``dynamics="nonlinear"``) a maneuver needs no perturbation model,
only cheap per-maneuver tables, so a dict may instead ask for a continuous distribution,
``"n": "continuous"`` (no library, no ``"seed"``): every reset draws a fresh axis and angle from
the episode's own generator (the same draws as the library's: a normalized Gaussian 3-vector for
a random axis, then ``lo + (hi - lo) u``), and the copy's tables are made for it.  What the
maneuvers of a library share (the episode length, the reward's reference time and the divergence
angle) is then fixed by the distribution's bounds: its longest slew (:func:`longest_slew`), at
the angle ``hi`` about the axis whose bang-bang slew is slowest.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from ..physics.maneuver import PRESETS

__all__ = ["CONTINUOUS", "DEFAULT_LIBRARY_SIZE", "MANEUVER_KEYS", "MANEUVER_STREAM", "ManeuverSet", "draw_maneuver",
           "longest_slew", "maneuver_set"]

#: the keys of a distribution dict
MANEUVER_KEYS = ("axis", "angle_deg", "n", "seed")
#: maneuvers in a distribution's library when ``"n"`` is not given
DEFAULT_LIBRARY_SIZE = 32
#: the most maneuvers a library may hold (each costs a perturbation model: docs/performance.md)
MAX_LIBRARY_SIZE = 1024
#: the library's generator: a stream apart from any reset seed's
MANEUVER_STREAM = 0x5C0AE
#: the value of ``"n"`` that asks for a continuous distribution (a fresh draw at every reset)
CONTINUOUS = "continuous"
#: axes of the search for a random axis's slowest slew (:func:`longest_slew`)
SEARCH_AXES = 2048

_ALLOWED = (str(sorted(PRESETS)) + " (a preset), an (axis, angle_deg) pair, a list of them, or a dict "
            "{'axis': 'random' | [x, y, z], 'angle_deg': [lo, hi] | a, 'n': int | 'continuous', 'seed': int}")


def _fail(value, allowed=_ALLOWED, name="maneuver"):
    raise ValueError(f"{name}={value!r} is not allowed; allowed: {allowed}")


def _is_int(v):
    return not isinstance(v, (bool, np.bool_)) and isinstance(v, (int, np.integer))


def _is_num(v):
    return not isinstance(v, (bool, np.bool_)) and isinstance(v, (int, float, np.integer, np.floating))


def _pair(spec):
    """``(axis tuple, angle_deg)`` of an (axis, angle_deg) pair, or None if ``spec`` is not one."""
    try:
        axis, angle = spec
        if isinstance(axis, str) or not _is_num(angle):
            return None
        axis = np.asarray(axis, dtype=float)
    except (TypeError, ValueError):
        return None
    if axis.shape != (3,):
        return None
    return axis, float(angle)


def _check_axis(axis, value, name="maneuver axis"):
    if not (np.all(np.isfinite(axis)) and np.any(axis)):
        _fail(value, "an axis of non-zero length (a finite 3-vector)" + ("" if name == "maneuver axis" else
              " in an (axis, angle_deg) pair"), name)
    return tuple(axis.tolist())


def _fixed(spec, value):
    """A fixed maneuver, canonical: a preset name or ``(axis tuple, angle_deg)``."""
    if isinstance(spec, str):
        if spec not in PRESETS:
            _fail(value)
        return spec
    pair = _pair(spec)
    if pair is None:
        _fail(value)
    axis, angle = pair
    axis = _check_axis(axis, spec, "maneuver")
    if not (math.isfinite(angle) and 0.0 <= angle <= 180.0):
        _fail(angle, "an angle in [0, 180] (deg)", "maneuver angle_deg")
    return (axis, angle)


@dataclass(frozen=True)
class ManeuverSet:
    """The validated ``maneuver`` option: ``spec`` (as given, canonical), ``maneuvers`` (the
    library: preset names and ``(axis, angle_deg)`` pairs), ``distribution`` (whether the option
    was a distribution or a list, so that the observation carries the target), and for a dict
    the angle range ``angle_range`` (deg) and the axis (``"random"`` or a tuple).  A continuous
    distribution (``continuous``) has no library: ``maneuvers`` is empty, and each reset draws
    one (:func:`draw_maneuver`)."""

    spec: object
    maneuvers: tuple
    distribution: bool
    axis: object = None
    angle_range: tuple | None = None
    continuous: bool = False

    def __len__(self):
        return len(self.maneuvers)

    def contains(self, maneuver):
        """Whether a fixed maneuver (preset or pair) lies inside this set: in the list, or on
        the distribution's axis (any, for a random axis) with its angle in the range."""
        m = resolve(maneuver)
        if self.angle_range is None:
            return any(np.allclose(m[0], resolve(x)[0]) and math.isclose(m[1], resolve(x)[1]) for x in self.maneuvers)
        lo, hi = self.angle_range
        if not lo - 1e-9 <= m[1] <= hi + 1e-9:
            return False
        return self.axis == "random" or bool(np.allclose(m[0], unit(self.axis)))


def unit(axis):
    a = np.asarray(axis, dtype=float)
    return a / np.linalg.norm(a)


def resolve(maneuver):
    """``(unit axis (3,), angle_deg)`` of a fixed maneuver (preset name or pair)."""
    if isinstance(maneuver, str):
        axis, angle = PRESETS[maneuver]
        return unit(axis), float(angle)
    axis, angle = maneuver
    return unit(axis), float(angle)


def maneuver_pair(maneuver):
    """``((x, y, z), angle_deg)`` of a fixed maneuver (preset name or pair), the axis a unit
    vector of Python floats: hashable, a ``maneuver`` option that flies it again, and the form of
    an evaluation's episode record (``scole_gym.evaluation``)."""
    axis, angle = resolve(maneuver)
    return tuple(axis.tolist()), angle


def pair_of_info(entry):
    """The :func:`maneuver_pair` of one env's ``info["maneuver"]`` (``{"axis": (3,) array,
    "angle_deg": float, "index": int}``); raises ValueError naming ``entry`` if it is not one
    env's (a vector env's entry holds a row per copy: pass ``{"axis": axis[i], "angle_deg":
    angle_deg[i]}``)."""
    try:
        axis = np.asarray(entry["axis"], dtype=float)
        angle = float(entry["angle_deg"])
    except (TypeError, KeyError, IndexError, ValueError):
        axis = None
    if axis is None or axis.shape != (3,):
        raise ValueError(f"info['maneuver'] of one env must be a dict with an axis of 3 numbers and a number "
                         f"angle_deg, got {entry!r}")
    return tuple(axis.tolist()), angle


def maneuver_key(entry, continuous):
    """A key of the maneuver of one env's ``info["maneuver"]`` (for a cache of controllers per
    maneuver; :meth:`~scole_gym.envs.task.SlewTask.maneuver_key` gives the same of a copy): the
    library's ``index``, or on a continuous distribution (``continuous``: no library, index -1)
    the draw's :func:`pair_of_info`."""
    return pair_of_info(entry) if continuous else int(entry["index"])


def maneuver_set(spec):
    """The :class:`ManeuverSet` of a ``maneuver`` option; raises ValueError naming the bad value
    and what is allowed (a reversed, empty or out-of-range angle range, an axis of zero length,
    an unknown key, a library size or seed that is not an integer)."""
    if isinstance(spec, ManeuverSet):
        return spec
    if isinstance(spec, dict):
        return _distribution(spec)
    if isinstance(spec, str) or _pair(spec) is not None:
        m = _fixed(spec, spec)
        return ManeuverSet(spec=m, maneuvers=(m,), distribution=False)
    if isinstance(spec, (list, tuple)):
        if len(spec) == 0:
            _fail(spec, "a non-empty list of maneuvers (preset names or (axis, angle_deg) pairs)")
        items = tuple(_fixed(s, s) for s in spec)
        return ManeuverSet(spec=list(items), maneuvers=items, distribution=True)
    _fail(spec)


def _distribution_axis(axis):
    """A distribution's ``axis``: ``"random"``, or a 3-vector (checked, :func:`_check_axis`)."""
    if isinstance(axis, str):
        if axis != "random":
            _fail(axis, "'random' or a 3-vector", "maneuver axis")
        return axis
    try:
        a = np.asarray(axis, dtype=float)
    except (TypeError, ValueError):
        _fail(axis, "'random' or a 3-vector", "maneuver axis")
    if a.shape != (3,):
        _fail(axis, "'random' or a 3-vector", "maneuver axis")
    return _check_axis(a, axis)


def _angle_range(angle):
    """A distribution's ``angle_deg`` as ``(lo, hi)`` (deg): one angle in (0, 180] (``lo == hi``)
    or a range inside it with ``lo < hi``."""
    if _is_num(angle):
        lo = hi = float(angle)
        if not (math.isfinite(lo) and 0.0 < lo <= 180.0):
            _fail(angle, "an angle in (0, 180] (deg) or a range [lo, hi] inside it", "maneuver angle_deg")
        return lo, hi
    try:
        lo, hi = angle
    except (TypeError, ValueError):
        _fail(angle, "a range [lo, hi] (deg) with 0 < lo < hi <= 180, or one angle", "maneuver angle_deg")
    if not (_is_num(lo) and _is_num(hi)):
        _fail(angle, "a range [lo, hi] of numbers (deg)", "maneuver angle_deg")
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        _fail(angle, "a range [lo, hi] with lo < hi (this one is reversed)" if lo > hi else "finite bounds",
              "maneuver angle_deg")
    if lo == hi:
        _fail(angle, "a range [lo, hi] with lo < hi (this one is empty: give one angle as a number)",
              "maneuver angle_deg")
    if not (0.0 < lo and hi <= 180.0):
        _fail(angle, "a range inside (0, 180] (deg)", "maneuver angle_deg")
    return lo, hi


def _draw_library(axis, lo, hi, n, seed):
    """The ``n`` maneuvers ``((axis), angle_deg)`` of a library drawn with ``seed`` (the
    maneuver stream's generator): axes uniform on the sphere where ``axis`` is ``"random"``,
    angles uniform in ``[lo, hi]``."""
    rng = np.random.default_rng([MANEUVER_STREAM, seed])
    if axis == "random":  # uniform on the sphere: a normalized Gaussian vector
        v = rng.standard_normal((n, 3))
        axes = v / np.linalg.norm(v, axis=1, keepdims=True)
    else:
        axes = np.tile(unit(axis), (n, 1))
    angles = lo + (hi - lo) * rng.random(n) if hi > lo else np.full(n, lo)
    return tuple((tuple(a.tolist()), float(t)) for a, t in zip(axes, angles))


def _distribution(spec):
    for key in spec:
        if key not in MANEUVER_KEYS:
            _fail(key, list(MANEUVER_KEYS), "maneuver key")
    if "axis" not in spec or "angle_deg" not in spec:
        _fail(spec, "a dict with 'axis' and 'angle_deg' (and optionally 'n', 'seed', or 'n': 'continuous')")
    axis = _distribution_axis(spec["axis"])
    lo, hi = _angle_range(spec["angle_deg"])
    one = lo == hi and axis != "random"
    n = spec.get("n", 1 if one else DEFAULT_LIBRARY_SIZE)
    if isinstance(n, str) and n == CONTINUOUS:
        if one:
            _fail(spec, "a continuous distribution of more than one maneuver (a random axis or an angle range "
                  "[lo, hi]); one maneuver is a fixed one", "maneuver")
        if "seed" in spec:
            _fail(spec["seed"], "no 'seed' with n='continuous' (each reset draws from the episode's own generator; "
                  "'seed' is a library's)", "maneuver seed")
        canon = {"axis": axis if axis == "random" else list(axis), "angle_deg": lo if lo == hi else [lo, hi], "n": CONTINUOUS}
        return ManeuverSet(spec=canon, maneuvers=(), distribution=True, axis=axis, angle_range=(lo, hi), continuous=True)
    if not _is_int(n) or not 1 <= n <= MAX_LIBRARY_SIZE:
        _fail(n, f"an integer in [1, {MAX_LIBRARY_SIZE}] (the library's size), or {CONTINUOUS!r} (dynamics='nonlinear' "
              "only: a fresh draw at every reset)", "maneuver n")
    seed = spec.get("seed", 0)
    if not _is_int(seed) or seed < 0:
        _fail(seed, "an integer >= 0 (the library's seed)", "maneuver seed")
    n, seed = int(n), int(seed)
    items = _draw_library(axis, lo, hi, n, seed)
    canon = {"axis": axis if axis == "random" else list(axis), "angle_deg": lo if lo == hi else [lo, hi], "n": n, "seed": seed}
    return ManeuverSet(spec=canon, maneuvers=items, distribution=True, axis=axis, angle_range=(lo, hi))


def distribution_interface(config, env_kwargs):
    """The interface options a controller made on ``config``'s env (``"orbit"`` or ``"lab"``) with
    ``env_kwargs`` keeps when it flies a fixed maneuver inside its maneuver distribution:
    ``observe_target`` (its observation's target entries) and ``max_time_s`` (the library's
    record length, the scale of the observation's time entry); ``{}`` for a fixed maneuver."""
    from ..physics import make_model
    from .problem import record_length

    kwargs = dict(env_kwargs or {})
    spec = kwargs.get("maneuver", "roll20")
    if not _is_distribution_spec(spec):
        return {}
    ms = maneuver_set(spec)
    observe = kwargs.get("observe_target")
    out = {"observe_target": ms.distribution if observe is None else bool(observe)}
    if kwargs.get("max_time_s") is not None:
        out["max_time_s"] = float(kwargs["max_time_s"])
    else:
        model = make_model(config, n_modes=int(kwargs.get("n_modes", 10)), **dict(kwargs.get("model_overrides") or {}))
        specs = [longest_slew(model, ms)] if ms.continuous else ms.maneuvers
        out["max_time_s"] = float(record_length(config, [model.maneuver(m) for m in specs]))
    return out


def draw_maneuver(ms, rng):
    """A maneuver ``(axis tuple, angle_deg)`` of the continuous distribution ``ms``, drawn from
    ``rng`` (an episode's generator) as a library draws its maneuvers: for a random axis a
    normalized Gaussian 3-vector (uniform on the sphere), then for an angle range
    ``lo + (hi - lo) u``, u uniform in [0, 1)."""
    lo, hi = ms.angle_range
    if ms.axis == "random":
        v = rng.standard_normal(3)
        axis = v / np.linalg.norm(v)
    else:
        axis = unit(ms.axis)
    angle = lo + (hi - lo) * rng.random() if hi > lo else lo
    return tuple(axis.tolist()), float(angle)


def longest_slew(model, ms):
    """The longest bang-bang slew ``(axis tuple, angle_deg)`` of the continuous distribution
    ``ms`` on ``model`` (``model.maneuver``), which fixes what its episodes share.

    The slew time ``T = 2 sqrt(angle / alpha)`` grows with the angle on any axis (alpha, the
    largest acceleration within the moment limits, shrinks with it), so the longest is at
    ``hi``; for a fixed axis that is exact.  For a random axis it is the slowest of
    :data:`SEARCH_AXES` axes spread evenly over the sphere (a Fibonacci lattice), refined by a
    local search (Nelder-Mead over the axis's two angles) from the best few: the supremum to
    the search's precision (the test draws thousands of maneuvers none of which is longer).
    Raises ValueError when the shuttle cannot fly some maneuver of the distribution (the
    laboratory: the weight's moment beyond the limits)."""
    lo, hi = ms.angle_range
    if ms.axis != "random":
        return tuple(unit(ms.axis).tolist()), hi
    key = (float(hi), model.config)
    found = _LONGEST.setdefault(model, {})
    if key not in found:  # (once per model: the single and the batched env of a process share it)
        found[key] = _search_longest(model, ms, hi)
    return found[key]


#: the longest slews found, per model and (hi, config)
_LONGEST = weakref.WeakKeyDictionary()


def _search_longest(model, ms, hi):
    def duration(axis):
        try:
            return model.maneuver((axis, hi)).duration
        except ValueError as err:
            raise ValueError(f"maneuver={ms.spec!r} is not allowed on {model.config!r}: {err} (about the axis "
                             f"{np.round(unit(axis), 4).tolist()}); allowed: a distribution whose every maneuver the "
                             "shuttle can fly (a smaller angle range)") from None

    n = SEARCH_AXES
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = math.pi * (1.0 + math.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    grid = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    T = np.array([duration(a) for a in grid])

    def axis_of(p):
        th, ph = p
        return np.array([math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)])

    from scipy.optimize import minimize

    best_axis, best_T = grid[int(np.argmax(T))], float(T.max())
    for j in np.argsort(-T)[:4]:
        a = grid[j]
        p0 = np.array([math.acos(max(-1.0, min(1.0, a[2]))), math.atan2(a[1], a[0])])
        res = minimize(lambda p: -duration(axis_of(p)), p0, method="Nelder-Mead",
                       options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 400})
        if -res.fun > best_T:
            best_axis, best_T = axis_of(res.x), float(-res.fun)
    return tuple(unit(best_axis).tolist()), hi


def _is_distribution_spec(spec):
    return isinstance(spec, dict) or (isinstance(spec, (list, tuple)) and not isinstance(spec, str) and _pair(spec) is None)
