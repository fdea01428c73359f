"""Classical baseline controllers for the SCOLE slew environments.

Every controller is built as ``Name.from_env(env)`` from the env's nominal model and its own
discretization, and acts through the stable-baselines3 interface ``predict(obs, state=None,
episode_start=None, deterministic=True) -> (action, state)`` (plus ``reset()``), so that
:func:`scole_gym.evaluation.evaluate` runs it like a trained agent.

* :class:`BangBang` (``"bang-bang"``): the open-loop rigid-body minimum-time slew;
* :class:`LQR` (``"lqr"``): discrete infinite-horizon LQR about the target, u = -K x;
* :class:`TrackingLQR` (``"tracking-lqr"``): time-varying LQR along the maneuver (the
  approach of Meirovitch, Quinn and Norris 1984), reference="bang-bang" only;
* :class:`TimeOptimal` (``"time-optimal"``): the flexible time-optimal open-loop command (LP over
  the discretized model, all of the env's actuators) plus LQR feedback; reference="none" only;
* :class:`LQG` (``"lqg"``): a Kalman filter on the sensors (observation="sensors" only) with the
  tracking-LQR (reference="bang-bang") or LQR gains;
* :class:`InputShaped` (``"input-shaped"``): the bang-bang slew convolved with a ZV / ZVD shaper
  tuned to the dominant modes, plus LQR on the deviation from it; reference="none" only.
"""

from .bang_bang import BangBang, Baseline
from .input_shaping import InputShaped
from .lqg import LQG
from .lqr import LQR, TrackingLQR
from .time_optimal import TimeOptimal

__all__ = [
    "BASELINES", "ENV_OPTIONS", "LQG", "LQR", "BangBang", "Baseline", "InputShaped", "TimeOptimal", "TrackingLQR", "make_baseline",
]

#: the names accepted by :func:`make_baseline`
BASELINES = {
    "bang-bang": BangBang, "lqr": LQR, "tracking-lqr": TrackingLQR, "time-optimal": TimeOptimal,
    "lqg": LQG, "input-shaped": InputShaped,
}

#: the env options each baseline needs (names not listed need none): the evaluators
#: (``evaluate.py``, ``agents.report.compare``) run each baseline with these set
ENV_OPTIONS = {
    "bang-bang": {"reference": "bang-bang"},
    "lqr": {"reference": "bang-bang"},
    "tracking-lqr": {"reference": "bang-bang"},
    "time-optimal": {"reference": "none"},
    "lqg": {"observation": "sensors"},
    "input-shaped": {"reference": "none"},
}


def make_baseline(name, env, **kwargs):
    """``BASELINES[name].from_env(env, **kwargs)``; an unknown name raises ``ValueError``."""
    if not isinstance(name, str) or name not in BASELINES:
        raise ValueError(f"baseline name={name!r} is not allowed; allowed: {list(BASELINES)}")
    return BASELINES[name].from_env(env, **kwargs)
