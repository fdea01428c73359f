"""Controllers compared on the same episodes: the one path of ``evaluate.py`` and of a training
run's final table (``agents.report.compare``).

Every controller -- a baseline (``baselines.NamedBaseline``), a saved agent (``agents.load``),
anything :func:`scole_gym.evaluation.evaluate` flies -- runs on the common env options plus the
options it needs (its ``env_options``, merged by :func:`scole_gym.controller_options.controller_env_kwargs`:
a contradiction raises ``ValueError`` before anything runs), less the training-only options, on
the same seeds.  The module knows no controller: each states its own options.

    from baselines import NamedBaseline
    from scole_gym.comparison import compare

    rows = compare([("lqr", NamedBaseline("lqr")), ("agent", agent)], "orbit", {"n_modes": 4}, episodes=3, seed=0)
"""

from __future__ import annotations

from dataclasses import dataclass

from .controller_options import controller_env_kwargs, required_env_options

__all__ = ["Entry", "compare", "plan", "run_plan"]


@dataclass
class Entry:
    """One controller of a comparison: its ``label``, the ``controller`` and the ``env_kwargs``
    it runs on (the common options and its own)."""

    label: str
    controller: object
    env_kwargs: dict


def plan(controllers, env_kwargs, source="env_kwargs"):
    """The :class:`Entry` of each ``(label, controller)``: ``env_kwargs`` (named ``source`` in a
    conflict's message) with the options the controller needs.
    Raises ``ValueError`` for the first contradiction, before anything runs."""
    return [Entry(label, ctrl, controller_env_kwargs(label, env_kwargs, required_env_options(ctrl), source=source))
            for label, ctrl in controllers]


def run_plan(entries, env_id, episodes, seed, optional=(), progress=False, wrap=None):
    """Evaluate each :class:`Entry` with :func:`scole_gym.evaluation.evaluate` on episodes
    ``seed .. seed + episodes - 1``: ``[(label, EvaluationResult or None, note)]`` in their order.

    A controller whose label is in ``optional`` and that cannot be flown on its options
    (``ValueError``: it cannot be built for them) gets ``None`` and the reason as its note;
    any other error propagates.  ``wrap(entry)``, if given, is what is flown for an entry (for
    example a builder that counts steps); by default its controller."""
    from .evaluation import evaluate

    rows = []
    for e in entries:
        flown = e.controller if wrap is None else wrap(e)
        try:
            res = evaluate(flown, env_id, episodes=episodes, seed=seed, env_kwargs=e.env_kwargs, progress=progress)
        except ValueError as exc:
            if e.label not in optional:
                raise
            rows.append((e.label, None, str(exc).split(";")[0].split(" (")[0]))
            continue
        rows.append((e.label, res, ""))
    return rows


def compare(controllers, env_id, env_kwargs, episodes, seed, source="env_kwargs", optional=(), progress=False):
    """:func:`run_plan` of :func:`plan`: every ``(label, controller)`` on the common
    ``env_kwargs`` plus what it needs, on the same episodes (a conflict: ``ValueError`` before
    anything runs); ``[(label, EvaluationResult or None, note)]``."""
    return run_plan(plan(controllers, env_kwargs, source), env_id, episodes, seed, optional=optional, progress=progress)
