"""The curriculum's state of a batch of episodes (the ``curriculum`` option,
:func:`~scole_gym.envs.options.check_curriculum`), and :class:`CurriculumAccess`, the envs' view of it.

:class:`Curriculum` counts each copy's steps across its episodes and fixes, at each reset, the
band (deg) of the reward's pointing term and of the settle test, and the fraction of the
randomized initial deviation, that the copy's episode runs with
(:func:`~scole_gym.envs.options.curriculum_band`).  Without a curriculum the band is 0.02 deg and
the fraction 1, and nothing changes.  The step counts are the simulators' (``k``, passed in).
"""

from __future__ import annotations

import numpy as np

from ..validation import check_number
from .options import curriculum_band
from .reward import TOLERANCE_DEG


class Curriculum:
    """The curriculum of ``n`` copies; ``spec`` the validated option (None: none)."""

    def __init__(self, spec, n):
        #: the validated ``curriculum`` option (None: none)
        self.spec = spec
        #: whether there is one
        self.active = spec is not None
        self.steps_before = np.zeros(n)  # steps of each copy before its current episode began
        #: each copy's band of the current episode (deg)
        self.tolerance_deg = np.full(n, TOLERANCE_DEG)
        #: each copy's fraction of the randomized initial deviation, of the current episode
        self.initial_fraction = np.ones(n)
        #: (tolerance_deg / 0.02) ** 2: the settle test's energy and rate thresholds scale by it
        self.spec_scale2 = np.ones(n)

    def steps(self, k):
        """The steps each copy has taken (n,), counted across its episodes (``k``: the steps of
        the current ones)."""
        return self.steps_before + k

    def progress(self, k):
        """The progress in [0, 1] (copy 0's; every copy of a batch steps together):
        ``min(1, steps / spec["steps"])``, before any quantization into stages; 1 without a
        curriculum."""
        if not self.active:
            return 1.0
        return min(1.0, float(self.steps(k)[0]) / self.spec["steps"])

    def set_progress(self, progress, k):
        """Set the progress of every copy to ``progress`` in [0, 1] (its step count to
        ``progress * steps``); the band and initial fraction follow from the next reset of each
        copy on.  Raises ValueError without a curriculum or for a progress outside [0, 1]."""
        if not self.active:
            raise ValueError("set_curriculum_progress needs an env made with a curriculum (curriculum=None)")
        progress = check_number("progress", progress, 0.0, 1.0, allowed="a number in [0, 1]")
        self.steps_before[:] = progress * self.spec["steps"] - k

    def begin_episode(self, i, k_i):
        """Fix copy i's band and initial fraction for the episode it begins (``k_i``: the steps
        of the episode it ends), from its progress."""
        done = self.steps_before[i] + k_i
        self.steps_before[i] = done
        tol, frac = curriculum_band(self.spec, min(1.0, done / self.spec["steps"]))
        self.tolerance_deg[i], self.initial_fraction[i] = tol, frac
        self.spec_scale2[i] = (tol / TOLERANCE_DEG) ** 2

    def band(self):
        """Copy 0's ``(tolerance_deg, spec_scale2)`` as Python floats (the single env's step)."""
        return float(self.tolerance_deg[0]), float(self.spec_scale2[0])


class CurriculumAccess:
    """The curriculum of an env that holds a :class:`~scole_gym.envs.task.SlewTask` as ``task``:
    its progress, set from outside, and the band and initial fraction of the current episodes
    (``_per_copy`` gives the env's form: an array, one entry per copy, unless the env overrides it)."""

    @staticmethod
    def _per_copy(values):
        return values.copy()

    @property
    def curriculum_progress(self):
        """The curriculum's progress in [0, 1] (1 without a curriculum), the same for every copy."""
        return self.task.curriculum_progress

    def set_curriculum_progress(self, progress):
        """Set the curriculum's progress (in [0, 1]); it applies from each copy's next reset on."""
        self.task.set_curriculum_progress(progress)

    @property
    def tolerance_deg(self):
        """The band (deg) of the current episode's reward and settle test (0.02 without a curriculum)."""
        return self._per_copy(self.task.curriculum.tolerance_deg)

    @property
    def initial_fraction(self):
        """The fraction of the randomized initial deviation the current episode started with."""
        return self._per_copy(self.task.curriculum.initial_fraction)
