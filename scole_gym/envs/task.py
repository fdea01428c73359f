"""The slew-and-point task over a batch of SCOLE structures, shared by the single and vector envs.

The physics (``scole_gym.physics``) knows nothing of this.  The task is made of
:class:`TaskOptions` (the validated options, :mod:`scole_gym.envs.options`);
:class:`~scole_gym.envs.problem.SlewProblem` (``task.problem``), the frozen nominal problem a
controller may know; the simulators (:mod:`scole_gym.envs.simulators`); the randomizer
(:mod:`scole_gym.envs.randomizer`); the reward, settle and divergence tests
(:mod:`scole_gym.envs.reward`); the episodes' band (:mod:`scole_gym.envs.band`); the tables
(:class:`~scole_gym.envs.tables.TaskTables`, ``task.tables``: each maneuver's per-step nominal
tables, the state's layout, the measurement's weights and each structure's geometry); and
:class:`SlewTask`, here: the episode state, reset and the batched step.  The measurement
(:mod:`scole_gym.envs.measure`) and the observation and sensors
(:mod:`scole_gym.envs.observation`) are functions of the task, bound as its methods, that read
its public fields (``task.tables`` and the episode state); the single environment's fast step is
:class:`~scole_gym.envs.fast_step.FastStepper`, made from a ready task.

:class:`SlewTask` works on arrays with a leading batch axis; the single environment is a batch of
one, so that single and batched environments run the same code and return the same numbers.
"""

from __future__ import annotations

import math
from operator import attrgetter

import numpy as np

from . import measure as _measure, observation as _observation
from .band import BandAccess, EpisodeBand  # noqa: F401 (re-exported)
from .fast_step import step_rows  # noqa: F401 (re-exported)
from .observation import info_of_first  # noqa: F401 (re-exported)
from .options import (  # noqa: F401 (re-exported)
    DEFAULT_REWARD_WEIGHTS,
    DEFAULT_SENSOR_NOISE,
    DYNAMICS,
    OBSERVATIONS,
    REFERENCES,
    TaskOptions,
    as_action,
    feedback_bounds,
)
from ..physics.maneuver import Maneuver
from .maneuvers import draw_maneuver, longest_slew, maneuver_pair
from .problem import ACTUATORS, DEFAULT_CONTROL_DT, MAX_STEPS, MAX_TABLE_GIB, SlewProblem  # noqa: F401 (re-exported)
from .randomizer import (  # noqa: F401 (re-exported)
    RANDOMIZE_KEYS,
    drift_models,
    drift_segments,
    pick_variant,
    structural_spec,
    variant_models,
)
from .reward import TERMS, TOLERANCE_DEG, TOLERANCE_RAD, SlewReward  # noqa: F401 (re-exported)
from .simulators import NonlinearBatch, NonlinearSim, PerturbationSim
from .structural_loads import FUSED_LOADS_MIN_COPIES, fused_extra_rows
from .tables import TaskTables

_NonlinearSim, _PerturbationSim = NonlinearSim, PerturbationSim  # the names older code imports

#: the problem's fields the task reads through, of copy 0's maneuver (``task.problem`` holds them)
PROBLEM_FIELDS = (
    "nominal_model", "maneuver", "target_maneuver", "feedforward", "angle_deg", "dt", "max_time_s", "max_steps",
    "state_scale", "energy_ref_j", "sensor_scale", "los_length", "u_max", "act_idx", "du_lo", "du_hi", "u0_start",
    "C0_table", "om0_table", "tgt_body",
)


def _problems(opts, n_envs=1):
    """``(problems, specs)``: the :class:`SlewProblem` of every maneuver of the options' library,
    of one episode length, and the maneuvers; for a continuous distribution one slot per copy,
    each its longest slew's until a reset draws the copy's own (:func:`~scole_gym.envs.maneuvers.longest_slew`,
    which fixes the episode length)."""
    from .problem import default_max_time_s, nominal_model

    ms = opts.maneuver_set
    if ms.continuous:
        model = nominal_model(opts)
        longest = longest_slew(model, ms)
        p = SlewProblem.from_options(opts, longest, default_max_time_s(opts, [model.maneuver(longest)]))
        return [p] * n_envs, [longest] * n_envs
    specs = ms.maneuvers
    if len(specs) == 1:
        return [SlewProblem.from_options(opts)], list(specs)
    model = nominal_model(opts)
    max_time_s = default_max_time_s(opts, [model.maneuver(m) for m in specs])
    return [SlewProblem.from_options(opts, m, max_time_s) for m in specs], list(specs)


# ---------------------------------------------------------------------------------------------
# the task
# ---------------------------------------------------------------------------------------------
class SlewTask:
    """Options, simulator, observation, reward and termination for a batch of ``n_envs``.

    Its parts, each a public field that the other modules read (and none of its private
    attributes): ``opts`` (:class:`~scole_gym.envs.options.TaskOptions`), ``problems`` (the
    nominal :class:`~scole_gym.envs.problem.SlewProblem` of each maneuver; :attr:`problem`,
    copy 0's, and its fields, ``PROBLEM_FIELDS``), ``tables``
    (:class:`~scole_gym.envs.tables.TaskTables`: the maneuvers' per-step tables, the state's
    layout, the measurement's weights and the structures' geometry), ``models`` and ``sims``
    (the structures and their simulators; ``p_batch``, a batch's perturbation step),
    ``reward``, ``band`` and ``challenge``; and the episode state: each copy's maneuver
    ``m_idx`` (``m0``: the one every copy flies, or None), structure ``variant``, step index
    :attr:`k` (:meth:`step_index`), settle counters ``in_spec_steps`` and ``settled``, and
    last feedback :attr:`last_du`.
    """

    def __init__(self, opts: TaskOptions, n_envs: int = 1):
        self.opts = opts
        self.n_envs = int(n_envs)
        #: whether the maneuver is a continuous distribution (``"n": "continuous"``): no library,
        #: a slot of ``problems`` per copy, rewritten with a fresh draw at the copy's reset
        self.continuous = bool(opts.maneuver_set.continuous)
        #: the nominal problem of each maneuver of the library (:class:`~scole_gym.envs.problem.SlewProblem`:
        #: what a controller may know), all of one episode length; a continuous distribution's:
        #: each copy's episode (before its first reset, the distribution's longest slew)
        self.problems, self._specs = _problems(opts, self.n_envs)
        #: each copy's maneuver (an index of ``problems``), drawn at its reset (a continuous
        #: distribution: copy i's slot, i)
        self.m_idx = np.arange(self.n_envs, dtype=np.int64) if self.continuous else np.zeros(self.n_envs, dtype=np.int64)
        #: the maneuver every copy flies (an index of ``problems``), or None where they differ (a
        #: per-maneuver table's rows are then each copy's own: :func:`~scole_gym.envs.measure.select`)
        self.m0 = 0 if (self.n_envs == 1 or not self.continuous) else None
        #: the draws made (a continuous distribution's): the single env's step binds the episode's
        #: tables again when it changes
        self.maneuver_draws = 0
        self._entries = (None, None)  # (key, arrays) of maneuver_entries
        #: each copy's band, set from outside (:class:`~scole_gym.envs.band.EpisodeBand`; the problem's unless set)
        self.band = EpisodeBand(self.n_envs, randomized=bool((opts.randomize or {}).get("initial", 0.0)))
        model = self.nominal_model
        self._setup_settling(model)
        self._setup_tables(model)
        self._variants = None
        self._n_variant_draws = 1
        #: the challenge "structure"'s drift (:meth:`ensure_variants`): each base structure's chain
        #: of ``_n_chain`` structures, the first step of each segment (None without a drift) and
        #: each step's segment
        self._n_chain = self._n_signs = 1
        self._chain_starts = self._segment_of_step = None
        #: the stiffness factor of each segment of a drift's chain (None without a drift), of the
        #: drift as given (``drift_sign="random"``: those of its episodes with a + sign; the others'
        #: are ``2 - drift_factors``)
        self.drift_factors = None
        #: each copy's episode's drift sign (+1, or -1 where ``drift_sign="random"`` drew it)
        self.drift_signs = np.ones(self.n_envs, dtype=np.int64)
        self._build_sims([model])
        # episode bookkeeping
        self.variant = np.zeros(self.n_envs, dtype=np.int64)
        self.in_spec_steps = np.zeros(self.n_envs, dtype=np.int64)
        self.settled = np.zeros(self.n_envs, dtype=bool)
        #: the single env's fast step's feedback of its last step (5,), a view of the fused
        #: map's du slot, which :attr:`last_du` reads (None where :attr:`last_du` holds it; set
        #: by :class:`~scole_gym.envs.fast_step.FastStepper`)
        self.feedback_view = None
        self.last_du = np.zeros((self.n_envs, 5))
        #: the real-world challenges (:class:`~scole_gym.envs.challenge.Challenge`; None without them)
        self.challenge = None
        if opts.challenge is not None:
            from .challenge import Challenge

            self.challenge = Challenge(opts.challenge, self.n_envs, self.dt, self.u_max, self.problem.time_index,
                                       block=self.max_steps + 1)

    @property
    def problem(self):
        """The nominal problem (:class:`~scole_gym.envs.problem.SlewProblem`) of copy 0's
        episode: the single env's (a batch's copies may fly other maneuvers: ``problems``)."""
        return self.problems[int(self.m_idx[0])]

    @property
    def n_maneuvers(self):
        """The maneuvers of the library (1 for a fixed maneuver; a continuous distribution: its
        slots, one per copy)."""
        return len(self.problems)

    @property
    def is_distribution(self):
        """Whether the episodes' maneuver is drawn at each reset (a library of more than one, or
        a continuous distribution), so that a controller planned for one maneuver is planned
        again for each episode's."""
        return self.continuous or len(self.problems) > 1

    def maneuver_key(self, i=0):
        """A key of copy ``i``'s episode maneuver (for a cache of controllers per maneuver): the
        library's index, or a continuous distribution's draw ``((x, y, z), angle_deg)``; what
        :func:`~scole_gym.envs.maneuvers.maneuver_key` gives of the copy's ``info["maneuver"]``."""
        return self.tables.pairs[int(self.m_idx[i])] if self.continuous else int(self.m_idx[i])

    # (and the problem's fields, read-only: PROBLEM_FIELDS, set after the class)

    # ---- setup ----------------------------------------------------------------------------
    def _setup_settling(self, model):
        """The settle test's thresholds, the reward's reference time and the divergence angle
        (of the longest and largest slew of the library: one reward scale for every episode; of
        a continuous distribution, the bounds': its longest slew and its largest angle, which
        the slots hold before any reset)."""
        # the settle test (one sample, no dwell): the pointing error within the tolerance, the
        # vibration energy within E_ref (alone it could move the LOS by at most the tolerance,
        # were it all in the first mode) and the rate below the tolerance per 4 s (a slew
        # passing through the band is not settled; a pendulum swing of a fraction of the band
        # is): the flag comes on where the pointing error enters the band for good, the
        # settling time of scole_gym.evaluation (tests/envs/test_settling.py)
        self.rate_tol = TOLERANCE_RAD / 4.0  # rad/s
        self.dwell_steps = 1
        duration = max(p.maneuver.duration for p in self.problems)
        self.t_ref = max(duration, 5.0 / model.modal_frequencies_hz[0])
        self.diverge_deg = max(p.diverge_deg for p in self.problems)

    def _setup_tables(self, model):
        """Per-step nominal quantities of every maneuver (M, K + 1, ...), so that a step needs
        no trigonometry, and the measurement's weights (:attr:`tables`), then the reward."""
        P = self.problems
        # each maneuver's ((x, y, z), angle_deg), the entries of info["maneuver"]
        if isinstance(self.opts.reference, Maneuver):  # (one maneuver: the reference's target)
            pairs = [maneuver_pair((P[0].target_maneuver.axis, P[0].angle_deg))]
        else:  # as the option gives them (a unit axis, the angle as given)
            pairs = [maneuver_pair(m) for m in self._specs]
        #: the tables (:class:`~scole_gym.envs.tables.TaskTables`) of the maneuvers, the state
        #: and the structures, which the measurement, the observation and the fast step read
        self.tables = TaskTables.build(P, pairs, model)
        #: the reward, the settle test and the divergence test
        self.reward = SlewReward.from_weights(
            self.opts.reward_weights, self.dt, self.t_ref, self.energy_ref_j, energy_in_spec_j=self.energy_ref_j,
            rate_tol=self.rate_tol, dwell_steps=self.dwell_steps, diverge_deg=self.diverge_deg,
        )

    @property
    def target_los(self):
        """The target LOS in inertial axes of copy 0's maneuver."""
        return self.tables.target_los[int(self.m_idx[0])]

    def _build_sims(self, models, windows=None):
        # every variant flies the same zero-order slews, designed on the nominal model (a
        # controller does not know the randomized truth); ``windows``: each structure's steps
        # (a drift's chain: ``(k0, k1)``, the perturbation maps of its segment alone, for one
        # maneuver; a library's are the whole record's); from the disk cache of
        # scole_gym.envs.library (a chain is some hundred segments: the hard tier's 144), as a
        # fixed maneuver's are (PerturbationSim's own)
        horizon = self.max_time_s + self.dt
        self.models = models
        #: the structures a reset picks among (the nominal and the variants); each is its chain's
        #: first where there is a drift (structure ``(b * _n_signs + s) * _n_chain + j``: base b's
        #: segment j, of the drift's sign s: 0 +, 1 -)
        self._n_bases = len(models) // (self._n_chain * self._n_signs)
        maneuvers = [p.maneuver for p in self.problems]
        if self.opts.dynamics == "perturbation":
            self.sims = []
            for s, m in enumerate(models):
                pms = None
                if len(maneuvers) > 1:  # a library: built once, shared, cached on disk
                    from .library import perturbation_models

                    pms = perturbation_models(m, maneuvers, self.dt, horizon, self.feedforward)
                elif windows is not None:  # a chain's segment: likewise
                    from .library import perturbation_models

                    pms = perturbation_models(m, maneuvers, self.dt, horizon, self.feedforward, window=windows[s])
                self.sims.append(PerturbationSim(m, maneuvers, self.opts, horizon, self.feedforward, self.n_envs, pms=pms))
        else:
            self.sims = [NonlinearSim(m, maneuvers, self.opts, self.feedforward, self.n_envs) for m in models]
            for sim in self.sims:
                sim.set_tables(self.tables.C0, self.tables.om0)
        for sim in self.sims:
            sim.m_idx = self.m_idx  # one array: the task draws the copies' maneuvers at their resets
        self.sim = self.sims[0]
        #: a batch on the nonlinear equations: one vectorized step for the copies of every structure
        self._nl_batch = NonlinearBatch(self.sims) if (self.opts.dynamics != "perturbation" and self.n_envs > 1) else None
        #: on the perturbation model, the step of every copy on its own structure, maneuver and step
        #: (:class:`~scole_gym.envs.perturbation_batch.PerturbationBatch`), made at the first
        #: batched step (:meth:`perturbation_batch`; the single env's fused step needs none); None
        #: until then
        self.p_batch = None
        self._fused_cols = None  # (the columns of its extra outputs: _fused_rows)
        self.tables = self.tables.with_structures(models, self.state_scale)

    def __getstate__(self):
        state = self.__dict__.copy()
        fb = self.feedback_view  # a view of one of the fused simulator's buffers (a copy would not keep it one): which
        state["feedback_view"] = None if fb is None else next(i for i, b in enumerate(self.sim.fused.bufs) if np.shares_memory(fb, b))
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        if self.feedback_view is not None:
            self.feedback_view = self.sim.fused.bufs[self.feedback_view, 1:6]

    def ensure_variants(self, rng=None):
        """Build the randomized structures, once per task (:mod:`scole_gym.envs.randomizer`:
        from a generator of their own, so ``rng``, an episode's generator, is not used), of
        ``randomize`` or of the challenge ``"structure"``; with the latter's drift, the chain of
        each (:func:`~scole_gym.envs.randomizer.drift_models`)."""
        rnd = structural_spec(self.opts)
        if not rnd or self._variants is not None:
            return
        self._variants, self._n_variant_draws = variant_models(self.opts, self.nominal_model, rnd)
        bases = [self.nominal_model, *self._variants]
        drift = float(rnd.get("drift", 0.0))  # (randomize has none; a drift of 0 builds no chain)
        if drift:
            starts, mids = drift_segments(self.max_steps, rnd["drift_steps"])
            self._n_chain = len(starts)
            self._chain_starts = starts
            seg = np.zeros(self.max_steps + 1, dtype=np.int64)
            seg[starts[1:]] = 1
            self._segment_of_step = np.cumsum(seg)
            self.drift_factors = 1.0 + drift * mids
            signs = (1.0, -1.0) if rnd["drift_sign"] == "random" else (1.0,)
            self._n_signs = len(signs)
            models = [m for b in bases for sg in signs
                      for m in drift_models(self.opts, self.nominal_model, [b], sg * drift, mids)]
            ends = [*starts[1:].tolist(), None]  # (the last segment's maps to the record's end)
            windows = [(int(k0), k1) for _ in range(len(bases) * len(signs)) for k0, k1 in zip(starts.tolist(), ends)]
            self._build_sims(models, windows)
        elif self._variants:
            self._build_sims(bases)

    def _advance_chain(self):
        """After a step: the copies whose step counter entered the next segment of a drift's
        chain fly its structure from now on, their state carried over as it is (the chain's modes
        are its base's, so a modal coordinate means the same motion on both: the deflection and
        its rate stay continuous; in the laboratory about each structure's own static deflection,
        so the sag follows the stiffness).  Returns the copies moved (an index array)."""
        k = np.minimum(self.k, self.max_steps)
        v = self.variant
        seg = self._segment_of_step[k]
        new = v - v % self._n_chain + seg
        moved = np.flatnonzero(new != v)
        if not len(moved):
            return moved
        if not self.sim.is_linear:  # each structure's simulator holds its own state
            for i in moved.tolist():
                self.sims[int(new[i])].x[i] = self.sims[int(v[i])].x[i]
        v[moved] = new[moved]  # (in place: the batches hold the array)
        if self.p_batch is not None:  # (the perturbation batch's state is every structure's)
            self.p_batch.assign(moved)
            if len(moved) == self.n_envs:  # (every copy moved: they may share one map again)
                self.p_batch.regroup()
        return moved

    @property
    def last_du(self):
        """The feedback of the last step, (n_envs, 5) (zero after a reset)."""
        fb = self.feedback_view
        return self._last_du if fb is None else fb[None, :]

    @last_du.setter
    def last_du(self, value):
        self._last_du, self.feedback_view = value, None

    # ---- episode -----------------------------------------------------------------------
    def initial_deviation(self, rng, fraction=1.0, maneuver=0):
        """The first-order state at t = 0 (perturbation coordinates) of the library's maneuver
        ``maneuver``, drawn from ``rng``, its randomized part times ``fraction``
        (:meth:`SlewProblem.initial_state <scole_gym.envs.problem.SlewProblem.initial_state>`)."""
        return self.problems[maneuver].initial_state(rng, float(fraction))

    def reset(self, idx, rngs):
        """Reset the envs in ``idx`` (an index array), each with its own generator."""
        M = 1 if self.continuous else len(self.problems)
        idx = np.atleast_1d(idx)
        if not len(idx):
            return
        x0s = []
        for i in idx:
            rng = rngs[i]
            if self.continuous:  # a fresh maneuver, its slot's tables made for it
                self._set_slot(int(i), draw_maneuver(self.opts.maneuver_set, rng))
            elif M > 1:  # the episode's maneuver, uniform over the library (a fixed one draws nothing)
                self.m_idx[i] = int(rng.random() * M)
            self.band.begin_episode(i)
            # (with a drift's chain, its first structure; drift_sign "random": the sign drawn next)
            v = pick_variant(rng, self._n_variant_draws, self._n_bases) * self._n_signs
            if self._n_signs > 1:
                s = int(rng.integers(2))
                v += s
                self.drift_signs[i] = 1 - 2 * s
            self.variant[i] = v * self._n_chain
            x0s.append(self.initial_deviation(rng, self.band.initial_fraction[i], int(self.m_idx[i])))  # fraction 1 unless set
            if self.challenge is not None:  # (its draws after the episode's others)
                self.challenge.reset(i, rng, clear=False)
        if self.challenge is not None:
            self.challenge.clear(idx)
        x0 = np.array(x0s)
        # every variant's simulator holds a state for every env (only env i's variant is used);
        # a perturbation batch's is one, every structure's
        for sim in (self.sims[:1] if self.p_batch is not None else self.sims):
            sim.reset(idx, x0)
        self.in_spec_steps[idx] = 0
        self.settled[idx] = False
        self.last_du[idx] = 0.0
        if self.p_batch is not None:
            self.p_batch.assign(idx)
        if M > 1:
            self._select_maneuvers()

    def _set_slot(self, j, spec):
        """Make the fixed maneuver ``spec`` (a pair) the maneuver of slot ``j`` (a continuous
        distribution's): its problem, of the task's episode length, its rows of the per-maneuver
        tables and the simulators' reference command and breakpoints.  The cost of one
        maneuver's tables (docs/performance.md)."""
        p = SlewProblem.from_options(self.opts, spec, self.problems[j].max_time_s)
        self.problems[j] = p
        man = p.maneuver
        tb = self.tables
        tb.du_lo[j], tb.du_hi[j], tb.u0_start[j] = p.du_lo, p.du_hi, p.u0_start
        tb.C0[j], tb.om0[j], tb.tgt_body[j] = p.C0_table, p.om0_table, p.tgt_body
        tb.C0_rel[j] = p.C0_table @ man.dcm(man.duration + 1.0).T
        tb.durations[j] = man.duration
        tb.target_los[j] = p.nominal_model.target_los(p.target_maneuver)
        tb.target_obs[j] = np.asarray(p.target_maneuver.axis) * p.target_maneuver.angle / math.pi
        tb.pairs[j] = pair = maneuver_pair(spec)
        tb.axes[j], tb.angles_deg[j] = pair
        if tb.gravity is not None:
            tb.gravity[j] = p.C0_table @ p.nominal_model.dynamics.g_inertial
        for sim in self.sims:
            sim.set_maneuver(j, man)
        if self._nl_batch is not None:
            self._nl_batch.set_maneuver(j)
        self.maneuver_draws += 1

    def _select_maneuvers(self):
        """Take up the copies' maneuvers after a reset drew them: the tables' one maneuver where
        every copy flies it, and the simulators' (the single env's fast step takes up copy 0's at
        its reset)."""
        m = self.m_idx
        m0 = int(m[0])
        if len(m) == 1:
            if m0 == self.m0:  # the single env on the same maneuver again: nothing to change
                return
            self.m0 = m0
        else:
            self.m0 = m0 if bool((m == m0).all()) else None
        for sim in self.sims:
            sim.select(self.m0)

    def maneuver_entries(self, n):
        """The record's maneuver entries ``(axis (n, 3), angle_deg (n,), index (n,))`` of ``n``
        copies all on the maneuver :attr:`m0` (not None), new arrays: copies of ones made once
        per maneuver and draw for the whole batch (a gather of the tables at every step costs
        more)."""
        key = (self.m0, self.maneuver_draws, self.tables)
        old = self._entries[0]
        if old is None or old[:2] != key[:2] or old[2] is not key[2]:
            tb, m0, n_all = self.tables, self.m0, self.n_envs
            arrays = (np.tile(tb.axes[m0], (n_all, 1)), np.full(n_all, tb.angles_deg[m0]),
                      np.full(n_all, -1 if self.continuous else m0, dtype=np.int64))
            self._entries = (key, arrays)
        return tuple(a[:n].copy() for a in self._entries[1])

    def scale_action(self, action):
        """Validated actions, (n_envs, n_act) in [-1, 1] (clipped) -> (n_envs, 5) commands
        (physical units)."""
        a = as_action(action, (self.n_envs, len(self.act_idx)))
        if a.shape[1] == 5:  # every actuator: no scatter
            u = np.minimum(np.maximum(a, -1.0), 1.0)
            u *= self.u_max
            return u
        u = np.zeros((self.n_envs, 5))
        u[:, self.act_idx] = np.minimum(np.maximum(a, -1.0), 1.0) * self.u_max[self.act_idx]
        return u

    def step_index(self):
        """The control-step index of the batch, clipped to the record: one integer when the envs
        are in lockstep (the common case, which avoids gathering per-step tables), else the
        per-env array."""
        k = np.minimum(self.k, self.max_steps)
        k0 = int(k[0])
        return k0 if (len(k) == 1 or bool((k == k0).all())) else k

    def step(self, action, reset=None, rngs=None):
        """Advance every env one control interval; returns the per-env step quantities (the
        record, :func:`~scole_gym.envs.measure.measure`).  ``reset`` (an index array, with the
        envs' generators ``rngs``): those envs are reset after the step instead (their action
        ignored), and their rows of the record are their reset's (a NEXT_STEP autoreset)."""
        ch = self.challenge
        k = self.step_index()
        tables, m0 = self.tables, self.m0  # (the rows of one maneuver where every copy flies it, else each copy's own)
        mm = m0 if m0 is not None else self.m_idx
        lo, hi = _measure.table_rows(tables.du_lo, k, mm), _measure.table_rows(tables.du_hi, k, mm)
        if ch is None and len(self.act_idx) == 5:
            # every actuator, no challenge: clip(a, -1, 1) * u_max clipped to [lo, hi] in one
            # clip, to [lo, hi] within +-u_max (the same numbers: |a| <= 1 keeps |a u_max| <= u_max)
            u_max = self.u_max
            du = np.multiply(as_action(action, (self.n_envs, 5), cast=False), u_max, dtype=np.float64)
            lo, hi = feedback_bounds(lo, hi, u_max)
            np.maximum(du, lo, out=du)
            np.minimum(du, hi, out=du)
        else:
            u = self.scale_action(action)
            if ch is not None:  # the delays and the actuators, on the scaled command
                u = ch.act(u)
            du = np.maximum(u, lo, out=u)  # the total saturates at the limits
            np.minimum(du, hi, out=du)
        du_in = du if ch is None else ch.disturb(du, reset)  # (with a disturbance torque on the shuttle)
        x = None  # the state after the step, where the batch's product has it contiguous
        fused = None  # the extra outputs of the step's product (:meth:`_fused_rows`), where it has them
        if self._nl_batch is not None:  # (each copy stepped on its own structure only)
            self._nl_batch.step(du_in, self.variant if len(self.sims) > 1 else None)
        elif self.sim.is_linear and self.sim.fused is None:
            pb = self.perturbation_batch()
            pb.step(du_in)
            x = pb.next_state
            fused = pb.extra_out
            cols = self._fused_cols
        elif len(self.sims) == 1:
            self.sim.step(du_in)
        elif self._chain_starts is not None:  # the single env on a drift's chain: its structure's alone
            v = int(self.variant[0])
            for j, sim in enumerate(self.sims):
                if j == v:
                    sim.step(du_in)
                else:
                    sim.k += 1
        else:
            for sim in self.sims:
                sim.step(du_in)
        stale = None  # the copies whose rows of ``fused`` are not theirs (moved to another structure, reset)
        if self._chain_starts is not None:  # (a batch's state is every structure's: its product stays the state)
            stale = self._advance_chain()
        self.last_du = du.copy()
        if reset is None or len(reset) == 0:  # (a batch in lockstep stays in it)
            return self.measure(du, x=x, k=k + 1 if isinstance(k, int) else None,
                                fused=None if fused is None else (fused, cols, stale))
        self.reset(reset, rngs)
        if x is not None:  # the reset copies' rows are their reset's state
            x[reset] = self.sim.x[reset]
        du[reset] = 0.0
        fresh = np.zeros(self.n_envs, dtype=bool)
        fresh[reset] = True
        if fused is not None:
            stale = reset if stale is None or not len(stale) else np.union1d(stale, reset)
        return self.measure(du, fresh=fresh, x=x, fused=None if fused is None else (fused, cols, stale))

    @property
    def k(self):
        """Each copy's control-step index in its episode (n_envs,), int64: the simulators' step
        counters (``sim.k``, not a copy)."""
        return self.sim.k

    def perturbation_batch(self):
        """The batched step of the perturbation simulators (:class:`~scole_gym.envs.perturbation_batch.PerturbationBatch`),
        made at the first call; it then holds every structure's maps and the state."""
        if self.p_batch is None:
            from .perturbation_batch import PerturbationBatch

            self.p_batch = PerturbationBatch(self.sims, self.variant, self.m_idx, self._fused_rows())
        return self.p_batch

    def _fused_rows(self):
        """The ``extra`` rows of a perturbation batch of FUSED_LOADS_MIN_COPIES copies or more
        (:class:`~scole_gym.envs.perturbation_batch.PerturbationBatch`), linear outputs of the state
        after the step that its product gives beside it: with several structures the LOS vector
        of the structure flown (``los_base + los_phi @ eta``, 3 columns, :func:`~scole_gym.envs.measure.measure`'s
        pointing error), then with the challenge "loads" the loads' rows (6 columns, every
        structure's tables made now); None where neither applies (``_fused_cols``: the columns of
        each, or None)."""
        ch = self.challenge
        loads = ch is not None and ch.has_loads
        los = len(self.sims) > 1
        self._fused_cols = None
        if self.n_envs < FUSED_LOADS_MIN_COPIES or not (loads or los):
            return None
        self._fused_cols = {"los": slice(0, 3) if los else None, "loads": slice(3 * los, 3 * los + 6) if loads else None}
        return fused_extra_rows(self, los, loads)

    # ---- the measurement (:mod:`scole_gym.envs.measure`) ---------------------------------------
    current = _measure.current
    pointing_and_energy = _measure.pointing_and_energy
    static_offset = _measure.static_offset
    measure = _measure.measure

    # ---- the observation and the sensors (:mod:`scole_gym.envs.observation`) -----------------
    obs_dim = property(_observation.obs_dim)
    observe = _observation.observe
    relative_to_target = _observation.relative_to_target
    sensors = _observation.sensors


for _name in PROBLEM_FIELDS:
    setattr(SlewTask, _name, property(attrgetter("problem." + _name), doc=f"``problem.{_name}`` (copy 0's)."))
del _name
