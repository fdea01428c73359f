"""The slew task's reward, settle test and divergence test, each defined once.

:class:`SlewReward` holds the per-step factors; its methods take either numpy arrays of shape
``(n_envs,)`` (the batched :meth:`SlewTask.measure <scole_gym.envs.task.SlewTask.measure>`) or
Python scalars (the single-environment fast step, :mod:`scole_gym.envs.fast_step`), and give the same
numbers for both: only ``+``, ``*``, ``&``, ``|`` and comparisons are used, and the logarithm is passed
in (``numpy.log1p`` for arrays, ``math.log1p``, the default, for floats).

:func:`step_end` is the episode's end after a step (settled, terminated, truncated), one
definition for the single env's two steps and the vector env.

The reward of a step is the sum of six terms (time, pointing, energy, effort, a settle bonus and
a divergence penalty, weighted by ``reward_weights``); the episode settles at the
``dwell_steps``-th consecutive step with the pointing error, the vibration energy and the rate
error in specification.  The formulas: ``docs/scole.md`` section 4, "The reward".
The band is 0.02 deg (:data:`TOLERANCE_DEG`); an episode's band set from outside (``set_band``, :mod:`scole_gym.envs.band`; a training
curriculum sets it) passes another ``tolerance_deg``
(and ``spec_scale2``, the energy and squared-rate thresholds' factor): ``docs/scole.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TOLERANCE_DEG = 0.02
TOLERANCE_RAD = math.radians(TOLERANCE_DEG)
LOG_SPAN = math.log1p(1000.0)  # log-scaled costs are 1 at 1000 x their reference

#: the reward's terms, in the order :meth:`SlewReward.assess` returns them
TERMS = ("time", "pointing", "energy", "effort", "settle_bonus", "diverge_penalty")


@dataclass(frozen=True)
class SlewReward:
    """Per-step reward factors and the settle and divergence thresholds of one task.

    Build it with :meth:`from_weights`; the factor attributes are the reward per step of each
    term at unit argument (negative for costs).
    """

    time: float
    pointing: float
    energy: float
    effort: float
    settle_bonus: float
    diverge_penalty: float
    energy_ref_j: float  #: E_ref, the energy term's scale (J)
    energy_in_spec_j: float  #: the settle test's energy threshold (J)
    rate_tol2: float  #: the settle test's threshold on the squared rate error ((rad/s)^2)
    dwell_steps: int  #: consecutive steps in specification that settle the episode
    diverge_deg: float  #: a pointing error above it (deg) ends the episode as diverged

    @classmethod
    def from_weights(cls, weights, dt, t_ref, energy_ref_j, energy_in_spec_j, rate_tol, dwell_steps, diverge_deg):
        """The factors of ``weights`` (a dict with the keys :data:`TERMS`) at control interval
        ``dt`` and reference time ``t_ref`` (s).  The fields are Python floats (exact
        conversions), which keep the scalar path's arithmetic on Python floats, not numpy's."""
        f = dt / t_ref
        return cls(
            time=float(-f * weights["time"]),
            pointing=float(-f * weights["pointing"] / LOG_SPAN),
            energy=float(-f * weights["energy"] / LOG_SPAN),
            effort=float(-f * weights["effort"] / 5.0),
            settle_bonus=float(weights["settle_bonus"]),
            diverge_penalty=float(-weights["diverge_penalty"]),
            energy_ref_j=float(energy_ref_j),
            energy_in_spec_j=float(energy_in_spec_j),
            rate_tol2=float(rate_tol**2),
            dwell_steps=int(dwell_steps),
            diverge_deg=float(diverge_deg),
        )

    def assess(self, count, unsettled, pe, energy, rate2, effort, log1p=math.log1p,
               tolerance_deg=TOLERANCE_DEG, spec_scale2=1.0, nonfinite=False, settle=True):
        """One step's settle test, divergence test and reward, the one definition of each.

        Takes the consecutive steps in specification before this one (``count``), whether the
        episode had not settled before it (``unsettled``), its pointing error ``pe`` (deg),
        vibration energy (J), squared rate error ``rate2`` ((rad/s)^2) and ``effort =
        sum((u / u_max)^2)`` of the total command; the band ``tolerance_deg`` (deg) and
        ``spec_scale2``, the factor of the energy and squared-rate thresholds (the episode band's
        ``(tolerance_deg / 0.02) ** 2``); ``nonfinite``: the state is not finite (diverged);
        ``settle=False``: it may not settle now (a reset's record; the caller keeps its count).
        Returns ``(count, newly, diverged, reward, terms)``: the count after this step, whether
        the episode settles now, whether it diverged, the reward and its six terms (:data:`TERMS`).
        A step is in specification when the pointing error, the energy and the rate error are
        all within their thresholds; the episode settles at the ``dwell_steps``-th such step in
        a row, and diverges above ``diverge_deg``.
        """
        s2 = spec_scale2
        count = (count + 1) * ((pe <= tolerance_deg) & (energy <= self.energy_in_spec_j * s2) & (rate2 <= self.rate_tol2 * s2))
        newly = (count >= self.dwell_steps) & unsettled & settle
        diverged = (pe > self.diverge_deg) | nonfinite
        terms = (
            self.time * unsettled,
            self.pointing * log1p(pe / tolerance_deg),
            self.energy * log1p(energy / self.energy_ref_j),
            self.effort * effort,
            self.settle_bonus * newly,
            self.diverge_penalty * diverged,
        )
        t0, t1, t2, t3, t4, t5 = terms
        return count, newly, diverged, t0 + t1 + t2 + t3 + t4 + t5, terms


def step_end(unsettled, newly, diverged, k, max_steps, terminate_on_settle):
    """The episode's state after a step, the one definition of it: ``(settled, terminated,
    truncated)``.

    Takes what :meth:`SlewReward.assess` took and gave (``unsettled``: the episode had not
    settled before the step; ``newly``: it settles now; ``diverged``), the step index after the
    step ``k``, the episode's length ``max_steps`` and the option ``terminate_on_settle`` (a
    Python bool).  The episode is settled once it settled; it terminates where it settles now
    (with ``terminate_on_settle``) or diverged; it is truncated at ``max_steps`` unless it
    terminated.  Python bools and ints (the single env's fast step: Python bools back) or numpy
    arrays of one entry per copy (the batched record, :func:`~scole_gym.envs.measure.measure`),
    by the same operations (``&``, ``|``, ``^``, ``>=``), so both give the same flags.
    """
    terminated = (newly & terminate_on_settle) | diverged
    return (unsettled ^ True) | newly, terminated, (terminated ^ True) & (k >= max_steps)
