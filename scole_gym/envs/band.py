"""The band an episode runs with, set from outside: :class:`EpisodeBand`, and :class:`BandAccess`,
the envs' view of it.

The band is the tolerance (deg) of the reward's pointing term and of the settle test (the settle
test's energy and rate thresholds scale with it, by ``(tol / 0.02)^2`` and ``tol / 0.02``),
with the fraction of the randomized initial deviation that a reset draws.  Without a band set
they are the problem's, 0.02 deg and 1, and nothing changes.  An env holds no count across
episodes: whoever trains with a schedule (a curriculum, :mod:`agents.curriculum`) sets each
copy's band for its next episodes, with ``set_band`` or ``reset(options={"tolerance_deg": ...,
"initial_fraction": ...})``; each reset fixes the episode's band.
"""

from __future__ import annotations

import numpy as np

from ..validation import check_number, fail
from .reward import TOLERANCE_DEG

#: the loosest band an episode may run with (deg)
MAX_BAND_DEG = 10.0
#: the keys of a reset's ``options`` (the band of the episode it begins and of those after it)
BAND_OPTIONS = ("tolerance_deg", "initial_fraction")
#: the ``info`` entries that only the copies whose episode runs with a set band carry
BAND_INFO_KEYS = ("tolerance_deg",)


class EpisodeBand:
    """The band of ``n`` copies: the next episodes' (set with :meth:`set`) and the current
    ones' (fixed by :meth:`begin_episode` at each copy's reset).  ``randomized`` says whether
    the env randomizes the initial state (``randomize["initial"] > 0``), which a fraction
    other than 1 needs."""

    def __init__(self, n, randomized=False):
        self.randomized = bool(randomized)
        self.n = int(n)
        #: each copy's flag for its next episodes: a value was set for it (:meth:`set`)
        self.next_active = np.zeros(n, dtype=bool)
        #: each copy's flag of the current episode, fixed at its reset (:meth:`begin_episode`):
        #: a band was set before the episode began (then its ``info`` carries ``tolerance_deg``)
        self.active_rows = np.zeros(n, dtype=bool)
        #: whether any copy's current episode runs with a set band (then the reward and settle
        #: test read the per-copy arrays, the record carries ``tolerance_deg`` and ``band_active``)
        self.active = False
        #: each copy's band for its next episodes (deg) and fraction of the initial deviation
        self.next_tolerance_deg = np.full(n, TOLERANCE_DEG)
        self.next_initial_fraction = np.ones(n)
        #: each copy's band of the current episode (deg)
        self.tolerance_deg = np.full(n, TOLERANCE_DEG)
        #: each copy's fraction of the randomized initial deviation, of the current episode
        self.initial_fraction = np.ones(n)
        #: (tolerance_deg / 0.02) ** 2: the settle test's energy and rate thresholds scale by it
        self.spec_scale2 = np.ones(n)

    def set(self, tolerance_deg=None, initial_fraction=None, indices=None):
        """Set the band of the copies ``indices`` (None: every copy) from their next reset on:
        ``tolerance_deg`` a finite number in [0.02, 10] (deg), ``initial_fraction`` one in
        [0, 1] (other than 1 only where the initial state is randomized); None leaves it as it
        is (neither given: nothing changes, the band stays off where it was).  ``indices``: whole
        numbers in [0, n).  Raises ValueError naming the bad value and what is allowed."""
        idx = self._indices(indices)
        tolerance_deg, initial_fraction = self.check(tolerance_deg, initial_fraction)
        if tolerance_deg is not None:
            self.next_tolerance_deg[idx] = tolerance_deg
        if initial_fraction is not None:
            self.next_initial_fraction[idx] = initial_fraction
        if tolerance_deg is not None or initial_fraction is not None:
            self.next_active[idx] = True

    def check(self, tolerance_deg=None, initial_fraction=None):
        """The band's values as :meth:`set` takes them, checked (None stays None), changing
        nothing: ``(tolerance_deg, initial_fraction)`` as floats; ValueError naming a bad one."""
        if tolerance_deg is not None:
            tolerance_deg = check_number("tolerance_deg", tolerance_deg, TOLERANCE_DEG, MAX_BAND_DEG,
                                         allowed=f"a finite number in [{TOLERANCE_DEG}, {MAX_BAND_DEG}] (deg)")
        if initial_fraction is not None:
            initial_fraction = check_number("initial_fraction", initial_fraction, 0.0, 1.0,
                                            allowed="a fraction in [0, 1] of the randomized initial deviation")
            if initial_fraction != 1.0 and not self.randomized:
                fail("initial_fraction", initial_fraction, "1 only, without randomize['initial'] > 0 (it scales that deviation)")
        return tolerance_deg, initial_fraction

    def _indices(self, indices):
        """``indices`` as an index of the per-copy arrays (None: every copy); ValueError unless
        each is a whole number (a bool is not) in [0, n)."""
        if indices is None:
            return slice(None)
        allowed = f"None or whole numbers in [0, {self.n}) (the copies)"
        try:
            items = list(indices)
        except TypeError:
            fail("indices", indices, allowed)
        for j in items:
            if isinstance(j, (bool, np.bool_)) or not isinstance(j, (int, np.integer)) or not 0 <= j < self.n:
                fail("indices", indices, allowed)
        return np.asarray(items, dtype=np.int64)

    def begin_episode(self, i):
        """Fix copy i's band, fraction and flag for the episode it begins: its next ones."""
        tol = float(self.next_tolerance_deg[i])
        self.tolerance_deg[i], self.initial_fraction[i] = tol, self.next_initial_fraction[i]
        self.spec_scale2[i] = (tol / TOLERANCE_DEG) ** 2
        self.active_rows[i] = self.next_active[i]
        self.active = bool(self.active_rows.any())

    def band(self):
        """Copy 0's ``(tolerance_deg, spec_scale2)`` of its episode as Python floats (the single env's step)."""
        return float(self.tolerance_deg[0]), float(self.spec_scale2[0])


def split_band_options(options):
    """The band of a reset's ``options`` (a dict of :data:`BAND_OPTIONS`, or None / empty):
    ``{key: value}``; ValueError naming any other key or a non-dict."""
    if not options:
        return {}
    if not isinstance(options, dict):
        fail("options", options, f"None or a dict with keys {list(BAND_OPTIONS)}")
    for key in options:
        if key not in BAND_OPTIONS:
            fail("reset option", key, f"{list(BAND_OPTIONS)} (the episode's band; the env's other options are its "
                                      "constructor's arguments)")
    return dict(options)


class BandAccess:
    """The band of an env that holds a :class:`~scole_gym.envs.task.SlewTask` as ``task``: set
    from outside for the next episodes, and read for the current ones (``_per_copy`` gives the
    env's form: an array, one entry per copy, unless the env overrides it)."""

    @staticmethod
    def _per_copy(values):
        return values.copy()

    def set_band(self, tolerance_deg=None, initial_fraction=None, indices=None):
        """Set the band of the episodes from each copy's next reset on (``indices``: those
        copies, None every one): ``tolerance_deg`` (deg, in [0.02, 10]) the reward's pointing
        band and the settle test's tolerance, ``initial_fraction`` (in [0, 1]) the fraction of
        the randomized initial deviation; None keeps a value.  What a curriculum's callback
        calls (:class:`agents.callbacks.CurriculumCallback`)."""
        self.task.band.set(tolerance_deg, initial_fraction, indices)

    @property
    def tolerance_deg(self):
        """The band (deg) of the current episode's reward and settle test (0.02 unless set)."""
        return self._per_copy(self.task.band.tolerance_deg)

    @property
    def initial_fraction(self):
        """The fraction of the randomized initial deviation the current episode started with."""
        return self._per_copy(self.task.band.initial_fraction)
