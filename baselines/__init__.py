"""Classical baseline controllers for the SCOLE slew environments.

Each is built as ``Name.from_env(env)`` from the env's nominal model and discretization, and acts
through the stable-baselines3 ``predict(obs, ...) -> (action, state)`` interface (plus
``reset()``), so :func:`scole_gym.evaluation.evaluate` runs it like a trained agent:
:class:`BangBang` (``"bang-bang"``), :class:`LQR` (``"lqr"``), :class:`TrackingLQR`
(``"tracking-lqr"``), :class:`TimeOptimal` (``"time-optimal"``), :class:`LQG` (``"lqg"``),
:class:`InputShaped` (``"input-shaped"``).  What each is and needs: ``docs/baselines.md``.
"""

from .bang_bang import BangBang, Baseline
from .input_shaping import InputShaped
from .lqg import LQG
from .lqr import LQR, TrackingLQR
from .time_optimal import TimeOptimal

__all__ = [
    "BASELINES", "ENV_OPTIONS", "LQG", "LQR", "STANDARD", "BangBang", "Baseline", "InputShaped", "NamedBaseline", "TimeOptimal",
    "TrackingLQR", "make_baseline",
]

#: the names accepted by :func:`make_baseline`
BASELINES = {
    "bang-bang": BangBang, "lqr": LQR, "tracking-lqr": TrackingLQR, "time-optimal": TimeOptimal,
    "lqg": LQG, "input-shaped": InputShaped,
}

#: the baselines of the standard comparison, in its tables' order, the one list of them:
#: ``evaluate.py``'s default controllers, the baselines a trained agent's final table flies
#: (``agents.report.BASELINE_NAMES``) and the bases a residual agent may stand on
#: (``agents.residual.BASES``); LQG (it reads the sensors) and InputShaped fly where they are named
STANDARD = ("bang-bang", "lqr", "tracking-lqr", "time-optimal")

#: the env options each baseline is evaluated with (names not listed need none): the evaluators
#: that take a baseline by name (``evaluate.py``, ``agents.report.compare``: a :class:`NamedBaseline`)
#: run each with these set; what each class declares (:attr:`Baseline.compared_with` and :attr:`Baseline.env_options`)
ENV_OPTIONS = {name: {**cls.compared_with, **cls.env_options} for name, cls in BASELINES.items()
               if cls.compared_with or cls.env_options}


def make_baseline(name, env, **kwargs):
    """``BASELINES[name].from_env(env, **kwargs)``; an unknown name raises ``ValueError``."""
    if not isinstance(name, str) or name not in BASELINES:
        raise ValueError(f"baseline name={name!r} is not allowed; allowed: {list(BASELINES)}")
    return BASELINES[name].from_env(env, **kwargs)


class NamedBaseline:
    """The baseline ``name`` as the comparisons fly it by name (``evaluate.py --controllers NAME``,
    a training run's final table; :mod:`scole_gym.comparison`): called with an env it builds the
    baseline for it (:func:`make_baseline`), and its ``env_options`` are ``ENV_OPTIONS[name]``,
    the options it needs and is compared on, which the evaluator reads."""

    def __init__(self, name):
        if not isinstance(name, str) or name not in BASELINES:
            raise ValueError(f"baseline name={name!r} is not allowed; allowed: {list(BASELINES)}")
        self.name = name
        self.env_options = dict(ENV_OPTIONS.get(name, {}))

    def __call__(self, env):
        return make_baseline(self.name, env)

    def __repr__(self):
        return f"NamedBaseline({self.name!r})"
