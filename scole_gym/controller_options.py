"""The env options a controller is evaluated on: what it needs, merged into the evaluation's own.

A controller states the env options it needs in its ``env_options`` attribute (a dict): a
baseline class declares them (``baselines.Baseline.env_options``), a saved agent of
``agents.load`` exposes the options of its training env that define its observation and action
(:data:`AGENT_INTERFACE_OPTIONS`).  Every evaluator (:func:`scole_gym.evaluation.evaluate`,
``evaluate.py``, ``agents.report.compare``, ``train.py``'s final table) reads that attribute
(:func:`required_env_options`) and merges it into its own options by the one policy of
:func:`controller_env_kwargs`; none of them needs to know the controllers.

    from scole_gym.controller_options import controller_env_kwargs, required_env_options

    controller_env_kwargs("time-optimal", {"n_modes": 4}, required_env_options(TimeOptimal))
"""

from __future__ import annotations

import json

__all__ = ["AGENT_INTERFACE_OPTIONS", "controller_env_kwargs", "record_env_kwargs", "required_env_options"]

#: the env options of a saved agent that define its observation and action (the others it was
#: trained with -- dynamics, randomize, terminate_on_settle, ... -- are evaluation conditions)
AGENT_INTERFACE_OPTIONS = ("maneuver", "reference", "observation", "actuators", "n_modes", "control_dt", "max_time_s",
                           "observe_target")
def record_env_kwargs(env_kwargs):
    """The options an evaluation makes its env with: ``env_kwargs`` with ``terminate_on_settle=False``:
    a fixed-length record, which the settling time is measured on (``scole_gym.evaluation``).  (A
    training curriculum is no env option, so there is nothing to leave out: the env flies the
    problem's 0.02 deg band unless a band is set on it.)"""
    kwargs = dict(env_kwargs or {})
    kwargs["terminate_on_settle"] = False
    return kwargs


def required_env_options(controller):
    """The env options ``controller`` needs: a copy of its ``env_options`` dict, or of the class's
    behind a factory such as ``TimeOptimal.from_env`` (a bound classmethod); ``{}`` for one that
    states none (a function, a lambda, an object without the attribute)."""
    opts = getattr(controller, "env_options", None)
    if opts is None and isinstance(getattr(controller, "__self__", None), type):
        opts = getattr(controller.__self__, "env_options", None)
    return dict(opts) if isinstance(opts, dict) else {}


def controller_env_kwargs(label, env_kwargs, required, source="--env-kwargs"):
    """The env options controller ``label`` is evaluated on: ``env_kwargs`` with the options it
    needs (``required``) added.

    The one policy of every evaluator (:func:`scole_gym.evaluation.evaluate`, ``evaluate.py``,
    ``agents.report.compare``, ``train.py``'s final table) for a conflict: an option that
    ``env_kwargs`` (named ``source`` in the message) sets to another value than the controller
    needs raises ``ValueError`` naming the controller, the key and both values; nothing is
    replaced silently.
    """
    merged = dict(env_kwargs or {})
    for key, val in dict(required or {}).items():
        if key == "maneuver" and key in merged and _is_distribution(val):
            # a controller made for a distribution flies any maneuver inside it (the one-point
            # case of the distribution); one outside it is an error
            _check_inside(label, val, merged[key], source)
            continue
        if key in merged and not _same_option(merged[key], val):
            raise ValueError(
                f"controller {label!r} needs the env option {key}={val!r}, but {source} sets {key}={merged[key]!r}; "
                f"drop {key!r} from {source} (each controller gets the options it needs) or evaluate {label!r} on its own"
            )
        merged[key] = val
    return merged


def _is_distribution(maneuver):
    return isinstance(maneuver, (dict, list)) and not _is_pair(maneuver)


def _is_pair(maneuver):
    from .envs.maneuvers import _pair

    return _pair(maneuver) is not None


def _check_inside(label, trained, given, source):
    """``given`` (a maneuver option) lies inside the distribution ``trained``: each of its
    maneuvers (a fixed one, a list's, a distribution's angle range and axis) is one
    ``trained`` contains; else ValueError naming both."""
    from .envs.maneuvers import maneuver_set

    dist, want = maneuver_set(trained), maneuver_set(given)
    if want.angle_range is not None and dist.angle_range is not None:
        lo, hi = want.angle_range
        inside = (dist.angle_range[0] - 1e-9 <= lo and hi <= dist.angle_range[1] + 1e-9
                  and (dist.axis == "random" or want.axis == dist.axis))
    else:
        inside = all(dist.contains(m) for m in want.maneuvers)
    if not inside:
        raise ValueError(
            f"controller {label!r} was made for maneuver={trained!r}, but {source} sets maneuver={given!r}, which lies "
            f"outside it; allowed: a maneuver inside that distribution (a fixed one, or a narrower distribution)"
        )


def _same_option(a, b):
    """Equal values, or equal once written as JSON (a maneuver tuple and the list it reads back as)."""
    if a == b:
        return True
    try:
        return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    except TypeError:
        return False
