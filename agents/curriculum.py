"""A training curriculum: a schedule of the band the episodes run with, tightened as training goes.

The env holds no count across episodes: it runs each episode with the band set on it from
outside (:mod:`scole_gym.envs.band`: the tolerance of the reward's pointing term and of the
settle test, and the fraction of the randomized initial deviation).  A curriculum is the
schedule of that band, ``{"tolerance_deg": start, "initial": start, "steps": N, "stages": k}``
(:func:`check_curriculum`), evaluated at a progress in [0, 1] (:func:`curriculum_band`):

* in training, ``curriculum`` in the ``train.py`` section of a hyperparameter file;
  :class:`agents.callbacks.CurriculumCallback` computes each copy's progress from the model's
  own step count (``num_timesteps / n_envs / N``, or BatchedARS's ``copy_steps / N``: the
  batch's step calls, every copy's own steps) and sets the band of each copy's next episode,
  so a resumed run goes on where it left off and an evaluation flies the problem's 0.02 deg;
* on a single env outside training, :class:`CurriculumWrapper` counts the env's steps itself.

The progress of an episode is that of the reset that begins it: the steps the copy had taken
(over every episode, the one that ends included) over ``N``.
"""

from __future__ import annotations

import math

import gymnasium as gym

from scole_gym.envs.band import MAX_BAND_DEG
from scole_gym.envs.reward import TOLERANCE_DEG
from scole_gym.validation import check_int, check_number, fail

__all__ = ["CURRICULUM_KEYS", "MAX_CURRICULUM_TOLERANCE_DEG", "CurriculumWrapper", "check_curriculum", "curriculum_band",
           "progress_of"]

#: the keys of a curriculum (:func:`check_curriculum`)
CURRICULUM_KEYS = ("tolerance_deg", "initial", "steps", "stages")
#: the loosest starting band of a curriculum (deg): the loosest band an env runs with
MAX_CURRICULUM_TOLERANCE_DEG = MAX_BAND_DEG


def check_curriculum(curriculum, randomize=None, where=None, initial_needs_randomize=True):
    """The validated curriculum: None, or a dict of the given keys of :data:`CURRICULUM_KEYS`
    as Python numbers (``stages`` None where not given).

    * ``tolerance_deg``: the starting band (deg), a finite number in (0.02, 10];
    * ``initial``: the starting fraction of the randomized initial deviation, in [0, 1] (needs
      ``randomize["initial"] > 0``, the env option ``randomize`` given here; not checked with
      ``initial_needs_randomize=False``, where the env checks the fraction it is given);
    * ``steps``: the steps of each copy over which the progress goes from 0 to 1, an integer >= 1;
    * ``stages``: None (continuous progress) or an integer >= 1 (the progress in as many equal steps).

    At least one of ``tolerance_deg`` and ``initial``, and ``steps``, are required.  Raises
    ValueError naming the bad key or value and what is allowed (after ``where`` and a colon, if given).
    """
    if curriculum is None:
        return None
    allowed = f"None or a dict with keys {list(CURRICULUM_KEYS)} (steps and one of tolerance_deg, initial required)"
    if not isinstance(curriculum, dict):
        fail("curriculum", curriculum, allowed, where)
    for key in curriculum:
        if key not in CURRICULUM_KEYS:
            fail("curriculum key", key, list(CURRICULUM_KEYS), where)
    if "tolerance_deg" not in curriculum and "initial" not in curriculum:
        fail("curriculum", curriculum, "a dict with at least one of 'tolerance_deg', 'initial' (and 'steps')", where)
    out = {"stages": None}
    if "tolerance_deg" in curriculum:
        out["tolerance_deg"] = check_number(
            "curriculum['tolerance_deg']", curriculum["tolerance_deg"], TOLERANCE_DEG, MAX_CURRICULUM_TOLERANCE_DEG, lo_open=True,
            allowed=f"a finite number in ({TOLERANCE_DEG}, {MAX_CURRICULUM_TOLERANCE_DEG}] (deg)", where=where)
    if "initial" in curriculum:
        frac = check_number("curriculum['initial']", curriculum["initial"], 0.0, 1.0,
                            allowed="a fraction in [0, 1] of the randomized initial deviation", where=where)
        if initial_needs_randomize and not (randomize or {}).get("initial", 0.0):
            fail("curriculum['initial']", curriculum["initial"], "only with randomize['initial'] > 0 (it scales that deviation), "
                  f"but randomize={randomize!r}", where)
        out["initial"] = float(frac)
    if "steps" not in curriculum:
        fail("curriculum", curriculum, "a dict with 'steps' (an integer >= 1: the steps of each copy over which the band tightens)",
             where)
    out["steps"] = check_int("curriculum['steps']", curriculum["steps"], 1, where=where)
    stages = curriculum.get("stages")
    if stages is not None:
        out["stages"] = check_int("curriculum['stages']", stages, 1, allowed="None (continuous) or an integer >= 1", where=where)
    return out


def progress_of(curriculum, copy_steps):
    """The progress in [0, 1] of a validated curriculum after ``copy_steps`` steps of a copy:
    ``min(1, copy_steps / curriculum["steps"])`` (before any quantization into stages)."""
    return min(1.0, copy_steps / curriculum["steps"])


def curriculum_band(curriculum, progress):
    """``(tolerance_deg, initial_fraction)`` of a validated curriculum at ``progress`` in [0, 1]
    (before quantization): the band ``start * (0.02 / start) ** p`` (exactly 0.02 at p = 1) and
    the fraction ``start + (1 - start) p`` (exactly 1 at p = 1), with p the progress quantized
    down to ``k / stages`` where ``stages`` is given; 0.02 and 1 for a key not given."""
    p = min(max(float(progress), 0.0), 1.0)
    stages = curriculum["stages"]
    if stages is not None:
        p = math.floor(p * stages + 1e-9) / stages
    tol, frac = TOLERANCE_DEG, 1.0
    if p < 1.0:
        start = curriculum.get("tolerance_deg")
        if start is not None:
            tol = start * (TOLERANCE_DEG / start) ** p
        start = curriculum.get("initial")
        if start is not None:
            frac = start + (1.0 - start) * p
    return tol, frac


class CurriculumWrapper(gym.Wrapper):
    """A curriculum on one SCOLE slew env outside training: the wrapper counts the env's steps
    across its episodes (``steps_taken``, from ``steps_taken`` given) and begins each episode
    with the band of its progress, ``progress_of(curriculum, steps_taken)``, passed to the env's
    ``reset(options=...)`` (:mod:`scole_gym.envs.band`).  ``curriculum`` is validated with
    :func:`check_curriculum` (against the env's ``randomize``).  In training the model's step
    count drives it instead (:class:`agents.callbacks.CurriculumCallback`)."""

    def __init__(self, env, curriculum, steps_taken=0):
        super().__init__(env)
        randomize = getattr(getattr(env.unwrapped, "task", None), "opts", None)
        self.curriculum = check_curriculum(curriculum, getattr(randomize, "randomize", None))
        #: the steps the env has taken under this wrapper, over every episode
        self.steps_taken = check_int("steps_taken", steps_taken, 0)

    @property
    def progress(self):
        """The progress the next reset begins its episode at."""
        return progress_of(self.curriculum, self.steps_taken)

    def reset(self, *, seed=None, options=None):
        tol, frac = curriculum_band(self.curriculum, self.progress)
        return self.env.reset(seed=seed, options={**dict(options or {}), "tolerance_deg": tol, "initial_fraction": frac})

    def step(self, action):
        out = self.env.step(action)
        self.steps_taken += 1
        return out
