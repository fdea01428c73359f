"""The slew-and-point task over a batch of SCOLE structures, shared by the single and vector envs.

The physics (``scole_gym.physics``) knows nothing of this.  The task is made of
:class:`TaskOptions` (the validated options, :mod:`scole_gym.envs.options`); :class:`~scole_gym.envs.problem.SlewProblem`
(``task.problem``), the frozen nominal problem a controller may know; the simulators
(:mod:`scole_gym.envs.simulators`); the randomizer (:mod:`scole_gym.envs.randomizer`); the reward,
settle and divergence tests (:mod:`scole_gym.envs.reward`); and :class:`SlewTask`, here: the
episode state, the measurement, the observation, and the single-environment fast path
:meth:`SlewTask.step_one`.

:class:`SlewTask` works on arrays with a leading batch axis; the single environment is a batch of
one, so that single and batched environments run the same code and return the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.rotation import relative_rotvec_one, rotvec_from_dcm, rotvec_to_dcm
from .options import (  # noqa: F401 (re-exported)
    CURRICULUM_KEYS,
    DEFAULT_REWARD_WEIGHTS,
    DEFAULT_SENSOR_NOISE,
    DYNAMICS,
    MAX_CURRICULUM_TOLERANCE_DEG,
    OBSERVATIONS,
    REFERENCES,
    TaskOptions,
    _fail,
    _is_number,
    as_action,
    check_curriculum,
    curriculum_band,
)
from ..physics.maneuver import Maneuver
from .maneuvers import maneuver_info
from .problem import ACTUATORS, DEFAULT_CONTROL_DT, MAX_STEPS, MAX_TABLE_GIB, SlewProblem  # noqa: F401 (re-exported)
from .randomizer import RANDOMIZE_KEYS, pick_variant, variant_models  # noqa: F401 (re-exported)
from .reward import TERMS, TOLERANCE_DEG, TOLERANCE_RAD, SlewReward  # noqa: F401 (re-exported)
from .simulators import NonlinearSim, PerturbationSim, _cross, _skew_batch

_NonlinearSim, _PerturbationSim = NonlinearSim, PerturbationSim  # the names older code imports

# the single-env fast path's scalar functions, bound once
_INF, _isfinite, _sqrt, _sin, _cos = math.inf, math.isfinite, math.sqrt, math.sin, math.cos
_atan2, _log1p = math.atan2, math.log1p
_RAD2DEG = 180.0 / math.pi  # numpy's degrees(): x * (180 / pi)
_float32 = np.float32
_F32, _F64 = np.dtype(np.float32), np.dtype(np.float64)  # the actions the fast path takes as they are


def step_rows(table):
    """The rows of a per-step table (K, ...) as nested tuples of Python floats, rows equal bit
    for bit one shared tuple: the fast path reads one row a step, and after a maneuver most rows
    are the same object, which stays in the cache (a list of lists is K objects to fetch)."""
    table = np.ascontiguousarray(table, dtype=np.float64)
    to_tuple = (lambda r: tuple(map(tuple, r))) if table.ndim == 3 else tuple
    shared = {}
    return [shared.setdefault(row.tobytes(), to_tuple(row.tolist())) for row in table]


def info_of_first(m):
    """The single env's ``info`` of a batch record ``m`` (:meth:`SlewTask.measure`): copy 0's
    entries as Python scalars and its own arrays."""
    info = {
        "pointing_error_deg": float(m["pointing_error_deg"][0]),
        "elastic_energy_j": float(m["elastic_energy_j"][0]),
        "settled": bool(m["settled"][0]),
        "diverged": bool(m["diverged"][0]),
        "time_s": float(m["time_s"][0]),
        "command": m["command"][0].copy(),
        "feedback": m["feedback"][0].copy(),
        "reward_components": {k: float(v[0]) for k, v in m["reward_components"].items()},
        "maneuver": (tuple(m["maneuver_axis"][0].tolist()), float(m["maneuver_angle_deg"][0])),
    }
    if "tolerance_deg" in m:  # a curriculum's band
        info["tolerance_deg"] = float(m["tolerance_deg"][0])
    return info


def _problems(opts):
    """The :class:`SlewProblem` of every maneuver of the options' library, of one episode length."""
    from .problem import default_max_time_s, nominal_model

    specs = opts.maneuver_set.maneuvers
    if len(specs) == 1:
        return [SlewProblem.from_options(opts)]
    model = nominal_model(opts)
    max_time_s = default_max_time_s(opts, [model.maneuver(m) for m in specs])
    return [SlewProblem.from_options(opts, m, max_time_s) for m in specs]


class CurriculumAccess:
    """The curriculum of an env that holds a :class:`SlewTask` as ``task``: its progress, set from
    outside, and the band and initial fraction of the current episodes (``_per_copy`` gives the
    env's form: an array, one entry per copy, unless the env overrides it)."""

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
        return self._per_copy(self.task.tolerance_deg)

    @property
    def initial_fraction(self):
        """The fraction of the randomized initial deviation the current episode started with."""
        return self._per_copy(self.task.initial_fraction)


# ---------------------------------------------------------------------------------------------
# the task
# ---------------------------------------------------------------------------------------------
class SlewTask:
    """Options, simulator, observation, reward and termination for a batch of ``n_envs``."""

    def __init__(self, opts: TaskOptions, n_envs: int = 1):
        self.opts = opts
        self.n_envs = int(n_envs)
        #: the nominal problem of each maneuver of the library (:class:`~scole_gym.envs.problem.SlewProblem`:
        #: what a controller may know), all of one episode length
        self.problems = _problems(opts)
        #: each copy's maneuver (an index of ``problems``), drawn at its reset
        self.m_idx = np.zeros(self.n_envs, dtype=np.int64)
        self._m0 = 0  # the maneuver of every copy, or None where they differ
        self._setup_curriculum()
        model = self.nominal_model
        self._setup_settling(model)
        self._setup_tables(model)
        self._variants = None
        self._n_variant_draws = 1
        self._build_sims([model])
        # episode bookkeeping
        self.variant = np.zeros(self.n_envs, dtype=np.int64)
        self.in_spec_steps = np.zeros(self.n_envs, dtype=np.int64)
        self.settled = np.zeros(self.n_envs, dtype=bool)
        # the single-env step reads and writes them through memoryviews (both updated in place)
        self._episode_slots = (memoryview(self.in_spec_steps), memoryview(self.settled))
        self._last_fb = None
        self.last_du = np.zeros((self.n_envs, 5))

    @property
    def problem(self):
        """The nominal problem (:class:`~scole_gym.envs.problem.SlewProblem`) of copy 0's
        episode: the single env's (a batch's copies may fly other maneuvers: ``problems``)."""
        return self.problems[int(self.m_idx[0])]

    @property
    def n_maneuvers(self):
        """The maneuvers of the library (1 for a fixed maneuver)."""
        return len(self.problems)

    # ---- the problem's fields, read-only (``task.problem`` holds them) ---------------------
    nominal_model = property(lambda self: self.problem.nominal_model)
    maneuver = property(lambda self: self.problem.maneuver)
    target_maneuver = property(lambda self: self.problem.target_maneuver)
    feedforward = property(lambda self: self.problem.feedforward)
    angle_deg = property(lambda self: self.problem.angle_deg)
    dt = property(lambda self: self.problem.dt)
    max_time_s = property(lambda self: self.problem.max_time_s)
    max_steps = property(lambda self: self.problem.max_steps)
    state_scale = property(lambda self: self.problem.state_scale)
    energy_ref_j = property(lambda self: self.problem.energy_ref_j)
    sensor_scale = property(lambda self: self.problem.sensor_scale)
    los_length = property(lambda self: self.problem.los_length)
    u_max = property(lambda self: self.problem.u_max)
    act_idx = property(lambda self: self.problem.act_idx)
    du_lo = property(lambda self: self.problem.du_lo)
    du_hi = property(lambda self: self.problem.du_hi)
    u0_start = property(lambda self: self.problem.u0_start)
    C0_table = property(lambda self: self.problem.C0_table)
    om0_table = property(lambda self: self.problem.om0_table)
    tgt_body = property(lambda self: self.problem.tgt_body)

    # ---- setup ----------------------------------------------------------------------------
    def _setup_settling(self, model):
        """The settle test's thresholds, the reward's reference time and the divergence angle
        (of the longest and largest slew of the library: one reward scale for every episode)."""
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
        self.diverge_deg = min(max(p.angle_deg for p in self.problems) + 30.0, 179.0)

    def _setup_tables(self, model):
        """Per-step nominal quantities of every maneuver (M, K + 1, ...), so that a step needs
        no trigonometry."""
        P = self.problems
        self._du_lo = np.stack([p.du_lo for p in P])
        self._du_hi = np.stack([p.du_hi for p in P])
        self._u0_start = np.stack([p.u0_start for p in P])
        self._C0 = np.stack([p.C0_table for p in P])
        self._om0 = np.stack([p.om0_table for p in P])
        self._tgt = np.stack([p.tgt_body for p in P])
        # reference "none": the nominal attitude relative to the target at every step
        self._C0_rel = np.stack([p.C0_table @ p.maneuver.dcm(p.maneuver.duration + 1.0).T for p in P])
        self._durations = np.array([p.maneuver.duration for p in P])
        #: the target LOS (inertial axes) of each maneuver
        self._target_los = np.stack([model.target_los(p.target_maneuver) for p in P])
        #: the observation's target entries of each maneuver (observe_target): the rotation vector
        #: of the slew (axis times angle, rad) over pi
        self._target_obs = np.stack([np.asarray(p.target_maneuver.axis) * p.target_maneuver.angle / math.pi for p in P]
                                    ).astype(np.float32)
        self._n_target = 3 if self.opts.observe_target else 0
        #: ``info["maneuver"]`` of each: ((x, y, z), angle_deg)
        if isinstance(self.opts.reference, Maneuver):  # (one maneuver: the reference's target)
            self._maneuver_info = [maneuver_info((P[0].target_maneuver.axis, P[0].angle_deg))]
        else:  # as the option gives them (a unit axis, the angle as given)
            self._maneuver_info = [maneuver_info(m) for m in self.opts.maneuver_set.maneuvers]
        self._man_axes = np.array([a for a, _ in self._maneuver_info])
        self._man_angles = np.array([t for _, t in self._maneuver_info])
        dyn = model.dynamics
        n, n_p = model.n_modes, dyn.n_p
        self._n, self._n_p = n, n_p
        # elastic energy = 0.5 sum(qdiag * x^2)
        qdiag = np.zeros(6 + 2 * n_p)
        qdiag[3 : 3 + n] = model.modal_frequencies_rad**2
        qdiag[6 + n_p : 6 + n_p + n] = 1.0
        self._qdiag_half = 0.5 * qdiag
        # the laboratory: the energy is that of the vibration about the static deflection at the
        # current attitude, eta_s = map @ [1, C g] (dynamics.static_deflection); the weight in
        # nominal body axes C0 g per step, rotated by the attitude error at each measurement
        self._gravity = None if dyn.static_deflection_map is None else self._C0 @ dyn.g_inertial
        self._w2_half = 0.5 * model.modal_frequencies_rad**2
        self._inv_state_scale = 1.0 / self.state_scale
        self._qdiag_half_scaled = self._qdiag_half * self.state_scale**2  # energy from z = x / scale
        self._asinh_norm = 1.0 / math.asinh(1000.0)
        # outputs of the single-env fast path, after [1, du, x_next]: the body LOS vector (3,
        # these rows); the total command (5) is appended per step in _setup_fast_path
        n_x = 6 + 2 * n_p
        rows = np.zeros((3, n_x + 1))
        rows[:, 3 : 3 + n] = dyn.los_phi
        rows[:, n_x] = dyn.los_base
        self._fused_rows = rows
        self._o_tot = n_x + 9
        self._obs_norm = np.full(n_x + 2 + self._n_target, self._asinh_norm, dtype=np.float32)
        #: the reward, the settle test and the divergence test
        self.reward = SlewReward.from_weights(
            self.opts.reward_weights, self.dt, self.t_ref, self.energy_ref_j, energy_in_spec_j=self.energy_ref_j,
            rate_tol=self.rate_tol, dwell_steps=self.dwell_steps, diverge_deg=self.diverge_deg,
        )
        self._inv_umax2 = 1.0 / self.u_max**2
        self._act_umax = list(zip(self.act_idx.tolist(), self.u_max[self.act_idx].tolist()))
        # all five actuators (the default): the fast path's clip unrolled, on their limits
        self._umax5 = self.u_max.tolist() if self.act_idx.tolist() == [0, 1, 2, 3, 4] else None
        self._act_shape = (len(self.act_idx),)
        self._inv_scale_list = self._inv_state_scale.tolist()

    def _at(self, table, k):
        """Rows of a per-maneuver table (M, K + 1, ...) at step(s) ``k`` for every copy: one
        maneuver's rows where every copy flies it, else each copy's own."""
        m0 = self._m0
        if m0 is not None:
            return table[m0][k]
        return table[self.m_idx, k]

    @property
    def target_los(self):
        """The target LOS in inertial axes of copy 0's maneuver."""
        return self._target_los[int(self.m_idx[0])]

    def _build_sims(self, models):
        # every variant flies the same zero-order slews, designed on the nominal model (a
        # controller does not know the randomized truth)
        horizon = self.max_time_s + self.dt
        self.models = models
        maneuvers = [p.maneuver for p in self.problems]
        if self.opts.dynamics == "perturbation":
            self.sims = []
            for m in models:
                pms = None
                if len(maneuvers) > 1:  # a library: built once, shared, cached on disk
                    from .library import perturbation_models

                    pms = perturbation_models(m, maneuvers, self.dt, horizon, self.feedforward)
                self.sims.append(PerturbationSim(m, maneuvers, self.opts, horizon, self.feedforward, self.n_envs, pms=pms))
        else:
            self.sims = [NonlinearSim(m, maneuvers, self.opts, self.feedforward, self.n_envs) for m in models]
            for sim in self.sims:
                sim.set_tables(self._C0, self._om0)
        for sim in self.sims:
            sim.m_idx = self.m_idx  # one array: the task draws the copies' maneuvers at their resets
        self.sim = self.sims[0]
        self._static_maps = (
            None if self._gravity is None else np.stack([m.dynamics.static_deflection_map for m in models])
        )
        #: whether :meth:`step_one` serves the single env (a batch of one, the state observation, no
        #: structural variants); set it False to take the batched path instead (the tests compare them)
        self.fast_path = self.n_envs == 1 and len(self.sims) == 1 and self.opts.observation == "state"
        if self.fast_path:
            self._setup_fast_path()

    def _setup_fast_path(self):
        """Buffers of the single-environment step (:meth:`step_one`): ``[1, du (5), x, LOS (3),
        total command (5), (laboratory) eta - eta_s (n), then the squares of the entries from x
        on]``, two that the perturbation simulator alternates between (its fused map writes the
        entries from x to the squares), one for the nonlinear simulator; and the readout
        (:meth:`_setup_readout`); and every maneuver's per-step rows (:meth:`_select_fast`)."""
        sim, n_x = self.sim, self.sim.n_x
        n_out = self._o_tot - 1 + (0 if self._static_maps is None else self._n)  # entries from x on
        if sim.is_linear:
            K = sim.pm.n_steps
            steps = np.minimum(np.arange(K) + 1, self.max_steps)
            totals, nexts = [], None if self._static_maps is None else []
            for j in range(self.n_maneuvers):
                total_rows = np.zeros((K, 5, n_x + 6))
                total_rows[:, np.arange(5), 1 + np.arange(5)] = 1.0
                if self.feedforward:  # total = du + u0 at the interval's start
                    total_rows[:, :, 0] = self._u0_start[j][steps - 1]
                totals.append(total_rows)
                if nexts is not None:  # the laboratory: eta - eta_s after the total
                    n = self._n
                    smap = self._static_maps[0]
                    g0 = self._gravity[j][steps]
                    A = smap[:, 1:]
                    next_rows = np.zeros((K, n, n_x + 1))
                    next_rows[:, :, :3] = -np.einsum("ij,kjl->kil", A, _skew_batch(g0))  # -A skew(C0 g) dphi
                    next_rows[:, np.arange(n), 3 + np.arange(n)] = 1.0
                    next_rows[:, :, n_x] = -(smap[:, 0] + g0 @ A.T)
                    nexts.append(next_rows)
            sim.fuse_outputs(self._fused_rows, totals, nexts, n_scratch=n_out)
            self._fast_bufs = sim.bufs
        else:
            self._fast_bufs = np.zeros((1, 6 + 2 * n_out))
        self._setup_readout(n_out)
        # each maneuver's per-step rows as shared tuples of Python floats (step_rows), and each
        # step's time and the observation's time entries
        du_lo = np.maximum(self._du_lo, -self.u_max)
        du_hi = np.minimum(self._du_hi, self.u_max)
        k_all = np.arange(self.max_steps + 1)
        self._fast_rows = [
            (step_rows(du_lo[j]), step_rows(du_hi[j]), step_rows(self._tgt[j]), step_rows(self._om0[j]),
             step_rows(self._C0_rel[j]), self._time_rows(k_all, j), self._target_obs[j], self._maneuver_info[j])
            for j in range(self.n_maneuvers)
        ]
        self._fast_m = 0
        self._bind_fast_path()

    #: the fast path's readout: its scalars, in this order, then z = x / scale and two zeros
    _READ = ("energy", "sq", "effort", "rate2", "th2", "p0", "p1", "p2", "r0", "r1", "r2", "w0", "w1", "w2")

    def _setup_readout(self, n_out):
        """The readout of the single-env step: one product of a buffer's entries from x on (``W``:
        the ``n_out`` entries, then their squares) gives :data:`_READ`: the vibration energy
        (orbit: of x; laboratory: its kinetic part and the strain of eta - eta_s), the squared
        norm of z (a non-finite state makes it non-finite), the effort
        ``sum((total / u_max)^2)``, the squared rate error (of the deviation), |dphi|^2, the attitude
        error dphi, the body LOS vector and the deviation's rates; then z = x / scale (each
        entry one product, as ``measure``'s) and two zeros where the observation's time entries
        go, into ``_read`` (``_z_ext`` is its tail)."""
        n_x, n, n_p = self.sim.n_x, self._n, self._n_p
        m = len(self._READ)
        R = np.zeros((m + n_x + 2 + self._n_target, 2 * n_out))  # z, two time entries, the target
        sq = R[:, n_out:]  # on the squares; the entries' offsets from x on: x 0, LOS n_x, total n_x + 3
        sq[0, :n_x] = self._qdiag_half
        if self._static_maps is not None:
            sq[0, 3 : 3 + n] = 0.0
            sq[0, n_x + 8 :] = self._w2_half
        sq[1, :n_x] = self._inv_state_scale**2
        sq[2, n_x + 3 : n_x + 8] = self._inv_umax2
        sq[3, 3 + n_p : 6 + n_p] = 1.0
        sq[4, :3] = 1.0
        R[5:8, :3] = np.eye(3)
        R[8:11, n_x : n_x + 3] = np.eye(3)
        R[11:14, 3 + n_p : 6 + n_p] = np.eye(3)
        R[m + np.arange(n_x), np.arange(n_x)] = self._inv_state_scale
        self._readout = R
        self._read = np.zeros(len(R))

    #: views into the task's and its simulator's arrays (the fast path's and the episode
    #: counters' memoryviews): a copy or a pickle drops them and :meth:`__setstate__` makes them
    #: again on the copy's arrays (numpy's copies do not keep one array a view of another)
    _VIEWS = (
        "_episode_slots", "_fast_views", "_fast_du", "_z_ext", "_read_scalars", "_fast_consts", "_last_fb",
    )

    def __getstate__(self):
        state = self.__dict__.copy()
        for key in self._VIEWS:
            state.pop(key, None)
        fb = self._last_fb  # a view of one of the simulator's du slots: keep which one
        state["_last_fb_slot"] = None if fb is None else next(i for i, v in enumerate(self._fast_du) if v is fb)
        return state

    def __setstate__(self, state):
        slot = state.pop("_last_fb_slot")
        self.__dict__.update(state)
        self._episode_slots = (memoryview(self.in_spec_steps), memoryview(self.settled))
        self._last_fb = None
        if self.fast_path:
            self._fast_bufs = self.sim.bufs if self.sim.is_linear else self._fast_bufs
            self._bind_fast_path()
            if slot is not None:
                self._last_fb = self._fast_du[slot]

    def _bind_fast_path(self):
        """The fast path's views of its buffers, and the tuple of what it reads."""
        bufs, n_x = self._fast_bufs, self.sim.n_x
        o_dev = self._o_tot + 5
        n_out = (bufs.shape[1] - 6) // 2
        # per buffer: W (from x on, with the squares), its entries to square, where the squares
        # go, x, the total command
        self._fast_views = [
            (b[6:], b[6 : 6 + n_out], b[6 + n_out :], b[6 : 6 + n_x], b[self._o_tot : o_dev]) for b in bufs
        ]
        self._fast_du = [b[1:6] for b in bufs]
        m = len(self._READ)
        self._read_scalars, self._z_ext = self._read[:m], self._read[m:]
        self._select_fast(self._fast_m)

    def _select_fast(self, j):
        """Bind the fast path to maneuver ``j``'s per-step rows: the tuple of what
        :meth:`step_one` reads, once (it is called ~10^5 times a second; attribute lookups count)."""
        du_lo, du_hi, tgt, om0, c0_rel, time_table, target_obs, man_info = self._fast_rows[j]
        self._fast_m = j
        self._fast_consts = (
            self.max_steps, self._act_shape, self._umax5, self._act_umax, du_lo, du_hi,
            self._fast_views, self._fast_du, tgt, om0, c0_rel,
            self.feedforward, self._n_p, self._readout, self._read, self._read_scalars, self._inv_scale_list,
            self._z_ext, self._obs_norm, self.reward, time_table, self.opts.terminate_on_settle, self._band,
            target_obs if self._n_target else None, man_info,
        )

    def ensure_variants(self, rng=None):
        """Build the randomized structures, once per task (:mod:`scole_gym.envs.randomizer`:
        from a generator of their own, so ``rng``, an episode's generator, is not used)."""
        if not self.opts.randomize or self._variants is not None:
            return
        self._variants, self._n_variant_draws = variant_models(self.opts, self.nominal_model)
        if self._variants:
            self._build_sims([self.nominal_model, *self._variants])

    @property
    def last_du(self):
        """The feedback of the last step, (n_envs, 5) (zero after a reset)."""
        fb = self._last_fb
        return self._last_du if fb is None else fb[None, :]

    @last_du.setter
    def last_du(self, value):
        self._last_du, self._last_fb = value, None

    # ---- episode -----------------------------------------------------------------------
    def initial_deviation(self, rng, fraction=1.0, maneuver=0):
        """The first-order state at t = 0 (perturbation coordinates) of the library's maneuver
        ``maneuver``, drawn from ``rng``, its randomized part times ``fraction``
        (:meth:`SlewProblem.initial_state <scole_gym.envs.problem.SlewProblem.initial_state>`)."""
        return self.problems[maneuver].initial_state(rng, float(fraction))

    # ---- the curriculum ---------------------------------------------------------------------
    def _setup_curriculum(self):
        """The curriculum's state: each copy's steps before its current episode, and the band and
        initial fraction its episode runs with (0.02 deg and 1 without a curriculum)."""
        #: the validated ``curriculum`` option (None: none)
        self.curriculum = self.opts.curriculum
        n = self.n_envs
        self._steps_before = np.zeros(n)  # steps of each copy before its current episode began
        #: each copy's band of the current episode (deg)
        self.tolerance_deg = np.full(n, TOLERANCE_DEG)
        #: each copy's fraction of the randomized initial deviation, of the current episode
        self.initial_fraction = np.ones(n)
        self._spec_scale2 = np.ones(n)  # (tolerance_deg / 0.02) ** 2: the settle test's energy and rate
        # copy 0's (tolerance_deg, spec_scale2) and whether there is a curriculum, for step_one
        self._band = [TOLERANCE_DEG, 1.0, self.curriculum is not None]

    def curriculum_steps(self):
        """The steps each copy has taken (n_envs,), counted across its episodes."""
        return self._steps_before + self._k()

    @property
    def curriculum_progress(self):
        """The curriculum's progress in [0, 1] (copy 0's; every copy of a batch steps together):
        ``min(1, steps / curriculum["steps"])``, before any quantization into stages; 1 without
        a curriculum."""
        if self.curriculum is None:
            return 1.0
        return min(1.0, float(self.curriculum_steps()[0]) / self.curriculum["steps"])

    def set_curriculum_progress(self, progress):
        """Set the progress of every copy to ``progress`` in [0, 1] (its step count to
        ``progress * steps``); the band and initial fraction follow from the next reset of each
        copy on.  Raises ValueError without a curriculum or for a progress outside [0, 1]."""
        if self.curriculum is None:
            raise ValueError("set_curriculum_progress needs an env made with a curriculum (curriculum=None)")
        if not _is_number(progress) or not 0.0 <= progress <= 1.0:
            _fail("progress", progress, "a number in [0, 1]")
        self._steps_before[:] = float(progress) * self.curriculum["steps"] - self._k()

    def _begin_episode(self, i):
        """Fix copy i's band and initial fraction for the episode it begins, from its progress."""
        done = self._steps_before[i] + self._k()[i]
        self._steps_before[i] = done
        tol, frac = curriculum_band(self.curriculum, min(1.0, done / self.curriculum["steps"]))
        scale2 = (tol / TOLERANCE_DEG) ** 2
        self.tolerance_deg[i], self.initial_fraction[i], self._spec_scale2[i] = tol, frac, scale2
        if i == 0:
            self._band[:2] = (tol, scale2)

    def reset(self, idx, rngs):
        """Reset the envs in ``idx`` (an index array), each with its own generator."""
        M = len(self.problems)
        for i in np.atleast_1d(idx):
            rng = rngs[i]
            if M > 1:  # the episode's maneuver, uniform over the library (a fixed one draws nothing)
                self.m_idx[i] = int(rng.random() * M)
            if self.curriculum is not None:
                self._begin_episode(i)
            self.variant[i] = pick_variant(rng, self._n_variant_draws, len(self.sims))
            x0 = self.initial_deviation(rng, self.initial_fraction[i], int(self.m_idx[i]))  # fraction 1 without a curriculum
            for j, sim in enumerate(self.sims):
                # every variant's simulator holds a state for every env (only env i's variant is used)
                sim.reset(np.array([i]), x0[None, :])
            self.in_spec_steps[i] = 0
            self.settled[i] = False
            self.last_du[i] = 0.0
        if M > 1:
            self._select_maneuvers()

    def _select_maneuvers(self):
        """Take up the copies' maneuvers after a reset drew them: the tables' one maneuver where
        every copy flies it, the simulators', and the fast path's rows."""
        m = self.m_idx
        m0 = int(m[0])
        if len(m) == 1:
            if m0 == self._m0:  # the single env on the same maneuver again: nothing to change
                return
            self._m0 = m0
        else:
            self._m0 = m0 if bool((m == m0).all()) else None
        for sim in self.sims:
            sim.select()
        if self.fast_path and m0 != self._fast_m:
            self._select_fast(m0)

    def scale_action(self, action):
        """Validated actions, (n_envs, n_act) in [-1, 1] (clipped) -> (n_envs, 5) commands
        (physical units)."""
        a = as_action(action, (self.n_envs, len(self.act_idx)))
        u = np.zeros((self.n_envs, 5))
        u[:, self.act_idx] = np.minimum(np.maximum(a, -1.0), 1.0) * self.u_max[self.act_idx]
        return u

    def _step_index(self):
        """The control-step index of the batch: one integer when the envs are in lockstep (the
        common case, which avoids gathering per-step tables), else the per-env array."""
        k = np.minimum(self._k(), self.max_steps)
        k0 = int(k[0])
        return k0 if (len(k) == 1 or bool((k == k0).all())) else k

    def step(self, action):
        """Advance every env one control interval; returns the per-env step quantities."""
        u = self.scale_action(action)
        k = self._step_index()
        du = np.minimum(np.maximum(u, self._at(self._du_lo, k)), self._at(self._du_hi, k))  # the total saturates at the limits
        if len(self.sims) == 1:
            self.sim.step(du)
        else:
            for sim in self.sims:
                sim.step(du)
        self.last_du = du.copy()
        return self.measure(du)

    def _k(self):
        return self.sim.k

    def current(self):
        """(deviation x, scaled deviation z = x / state_scale, finite mask) of the batch, for
        the variant each env runs."""
        if len(self.sims) == 1:
            x = self.sim.deviation()
        else:
            x = np.empty((self.n_envs, self.sim.n_x))
            for j, sim in enumerate(self.sims):
                sel = self.variant == j
                if sel.any():
                    x[sel] = sim.deviation()[sel]
        z = x * self._inv_state_scale
        # a NaN or an infinity in a row makes its sum of squares non-finite
        finite = np.isfinite(np.einsum("ij,ij->i", z, z))
        return x, z, finite

    def pointing_and_energy(self, x, k=None, z=None):
        """Pointing error (deg) and vibration energy (J) of perturbation-coordinate states.

        The LOS of the perturbed attitude C = exp(-skew dphi) C0 is compared with the target in
        nominal body axes: C0 l = exp(skew dphi) r (Rodrigues' formula, exact for any dphi).  The
        energy is the elastic modes' kinetic plus strain energy about the static deflection at the
        attitude C (``dynamics.static_deflection``; zero in orbit, so there it is the elastic
        energy): in the laboratory a structure at rest at any attitude has none.
        """
        dyn = self.nominal_model.dynamics
        k = np.minimum(self._k() if k is None else k, self.max_steps)
        r = dyn.los_base + x[:, 3 : 3 + self._n] @ dyn.los_phi.T
        phi = x[:, :3]
        th = np.sqrt(np.einsum("ij,ij->i", phi, phi))
        # sin(t)/t and (1 - cos t)/t^2 = 0.5 (sin(t/2)/(t/2))^2, both exact at t = 0 via sinc
        a = np.sinc(th * (1.0 / math.pi))
        b = 0.5 * np.sinc(th * (0.5 / math.pi)) ** 2
        pr = _cross(phi, r)
        v = r + a[:, None] * pr + b[:, None] * _cross(phi, pr)
        tgt = self._at(self._tgt, k)
        if tgt.ndim == 1:  # lockstep: one target for the whole batch
            tgt = np.broadcast_to(tgt, v.shape)
        cr = _cross(v, tgt)
        pe = np.degrees(np.arctan2(np.sqrt(np.einsum("ij,ij->i", cr, cr)), np.einsum("ij,ij->i", v, tgt)))
        if z is None:
            z = x * self._inv_state_scale
        if self._static_maps is None:
            energy = np.einsum("ij,ij->i", z, z * self._qdiag_half_scaled)
        else:
            dev = self.static_offset(x, k, a, b)
            rates = x[:, 6 + self._n_p : 6 + self._n_p + self._n]
            energy = np.einsum("ij,ij->i", dev, dev * self._w2_half) + 0.5 * np.einsum("ij,ij->i", rates, rates)
        return pe, energy

    def static_offset(self, x, k, a=None, b=None):
        """eta - eta_s (n_envs, n), the laboratory's elastic coordinates less their static
        deflection at the attitude C = exp(-skew dphi) C0[k] of perturbation-coordinate states x
        (``dynamics.static_deflection``, for each env's structure): exact on the nonlinear
        dynamics (C g by Rodrigues' formula; a, b = sin t / t, (1 - cos t) / t^2 of |dphi| if
        known); on the perturbation dynamics to first order in dphi (C g = C0 g - dphi x C0 g),
        as the perturbation model's gravity terms are.  (That model's own rest state differs from
        it by a term of second order in the sag, from linearizing M(q)^-1 f about the sagging
        nominal: ~7e-7 J after roll20, 5e-4 E_ref.)"""
        phi = x[:, :3]
        g0 = self._at(self._gravity, k)
        if g0.ndim == 1:
            g0 = np.broadcast_to(g0, phi.shape)
        pg = _cross(phi, g0)
        if self.sim.is_linear:
            gb = g0 - pg
        else:
            if a is None:
                th = np.sqrt(np.einsum("ij,ij->i", phi, phi))
                a, b = np.sinc(th * (1.0 / math.pi)), 0.5 * np.sinc(th * (0.5 / math.pi)) ** 2
            gb = g0 - a[:, None] * pg + b[:, None] * _cross(phi, pg)
        maps = self._static_maps
        if len(maps) == 1:
            eta_s = maps[0][:, 0] + gb @ maps[0][:, 1:].T
        else:
            m = maps[self.variant]
            eta_s = m[:, :, 0] + np.einsum("eij,ej->ei", m[:, :, 1:], gb)
        return x[:, 3 : 3 + self._n] - eta_s

    def measure(self, du, update=True):
        """Measure the batch; ``update=False`` (at reset) leaves the settling counters alone."""
        x, z, finite = self.current()
        all_finite = bool(finite.all())
        if not all_finite:
            x = np.where(np.isfinite(x), x, 0.0)
            z = x * self._inv_state_scale
        k_now = self._k()
        k = self._step_index()
        pe, energy = self.pointing_and_energy(x, k, z)
        t = k_now * self.dt
        n_p = self._n_p
        om_err = x[:, 3 + n_p : 6 + n_p]
        if not self.feedforward:
            # the agent flies the slew: rate error relative to rest at the target
            om_err = om_err + self._at(self._om0, k)
        rew = self.reward
        unsettled = ~self.settled
        tol, scale2 = self.tolerance_deg, self._spec_scale2  # 0.02 and 1 without a curriculum
        settle, nonfinite = update, False
        ok = finite & np.isfinite(pe) & np.isfinite(energy)
        if not ok.all():  # a non-finite state, error or energy: diverged, not settled
            nonfinite = ~ok
            settle = update & ok
            pe = np.where(np.isfinite(pe), pe, 180.0)
            energy = np.where(np.isfinite(energy), energy, 0.0)
        total = du + self._at(self._u0_start, np.maximum(k - 1, 0)) if self.feedforward else du.copy()
        effort = (total * total) @ self._inv_umax2
        count, newly_settled, diverged, reward, comps = rew.assess(
            self.in_spec_steps, unsettled, pe, energy, np.einsum("ij,ij->i", om_err, om_err), effort, np.log1p,
            tol, scale2, nonfinite, settle,
        )
        if update:
            self.in_spec_steps[:] = count
            self.settled |= newly_settled
        m = {
            "x": x,
            "z": z,
            "pointing_error_deg": pe,
            "elastic_energy_j": energy,
            "settled": self.settled.copy(),
            "newly_settled": newly_settled,
            "diverged": diverged,
            "time_s": t.astype(float),
            "command": total,
            "feedback": du.copy(),
            "reward": reward,
            "reward_components": dict(zip(TERMS, comps)),
            "maneuver_axis": self._man_axes[self.m_idx],
            "maneuver_angle_deg": self._man_angles[self.m_idx],
        }
        if self.curriculum is not None:
            m["tolerance_deg"] = self.tolerance_deg.copy()
        return m

    # ---- the single-environment fast path ---------------------------------------------------
    def step_one(self, action):
        """One step of a batch of one, in Python scalars and preallocated buffers.

        Same quantities as :meth:`step` + :meth:`measure` + :meth:`observe` (the tests compare the
        two paths); it exists because a step of one environment is dominated by per-call
        overhead, not arithmetic: the perturbation simulator's fused map gives the next state
        and its linear outputs (LOS vector, total command) in one product, and the options it
        needs are read once (``_fast_consts``).  ``action=None`` measures the state as it is
        (a reset's record: no step, no settling).  Returns the env's ``(obs, reward, terminated,
        truncated, info)``, or None where the batched path is needed (sensors, structural
        variants).  A non-finite state is measured by the batched path, which sanitizes it.
        """
        if not self.fast_path:
            return None
        (max_steps, act_shape, umax5, act_umax, du_lo, du_hi, views, fb_views, tgt_body, om0, c0_rel,
         feedforward, n_p, readout, read, read_scalars, inv_scale_list, z_ext, obs_norm, rew, time_table,
         terminate_on_settle, band, target_obs, man_info) = self._fast_consts
        sim = self.sim
        linear = sim.is_linear
        k0 = sim.k_slot[0] if linear else sim.k.item()
        settle = action is not None
        if not settle:  # the state as it is, at step k0
            du = np.zeros(5)
            k = k0
            w, lin, sqs, x, tot = self._fill_outputs(views[sim.cur if linear else 0], du, k)
        else:
            a = action
            if type(a) is not np.ndarray or (a.dtype is not _F32 and a.dtype is not _F64) or a.shape != act_shape:
                a = as_action(a, act_shape)
            al = a.tolist()
            if umax5 is not None:
                a0, a1, a2, a3, a4 = al
                s = a0 + a1 + a2 + a3 + a4
            else:
                s = sum(al)
            if not (-_INF < s < _INF) and not all(map(_isfinite, al)):
                raise ValueError(f"action must be finite, got {np.asarray(action).tolist()!r}")
            kb = k0 if k0 < max_steps else max_steps
            # clip to [-1, 1], scale, then saturate the total command, in one clip (Python scalars),
            # straight into the simulator's du slot (the other actuators' entries stay 0)
            lo, hi = du_lo[kb], du_hi[kb]
            dul = sim.du_slots[sim.cur] if linear else [0.0] * 5
            if umax5 is not None:  # the five actuators: the same clip, unrolled
                u0, u1, u2, u3, u4 = umax5
                l0, l1, l2, l3, l4 = lo
                h0, h1, h2, h3, h4 = hi
                v = a0 * u0
                dul[0] = h0 if v > h0 else l0 if v < l0 else v
                v = a1 * u1
                dul[1] = h1 if v > h1 else l1 if v < l1 else v
                v = a2 * u2
                dul[2] = h2 if v > h2 else l2 if v < l2 else v
                v = a3 * u3
                dul[3] = h3 if v > h3 else l3 if v < l3 else v
                v = a4 * u4
                dul[4] = h4 if v > h4 else l4 if v < l4 else v
            else:
                for (j, um), aj in zip(act_umax, al):
                    v = aj * um
                    dul[j] = hi[j] if v > hi[j] else lo[j] if v < lo[j] else v
            k = k0 + 1
            if linear:
                nxt = sim.step_one(k0)
                w, lin, sqs, x, tot = views[nxt]
                # the feedback stays in the input buffer's du slot until the step after next
                fb = fb_views[1 - nxt]
                du = fb.copy()
                self._last_fb = fb  # last_du, without building its (1, 5) view every step
            else:
                du = np.array(dul)
                self.last_du = du[None, :].copy()  # not a view of info["feedback"]: reset zeroes it
                sim.step_one(du)
                w, lin, sqs, x, tot = self._fill_outputs(views[0], du, k)
        np.square(lin, sqs)
        readout.dot(w, read)  # the scalars of _READ, then z
        energy, sq, effort, rate2, th2, p0, p1, p2, r0, r1, r2, w0, w1, w2 = read_scalars.tolist()
        if not energy + sq < _INF:  # diverged to a non-finite state: the batched path sanitizes
            return self._measure_nonfinite(settle)
        kk = k if k < max_steps else max_steps
        # pointing error: the LOS r of C = exp(-skew dphi) C0 against the target (pointing_and_energy)
        if th2 < 1e-8:
            ca, cb = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
        else:
            th = _sqrt(th2)
            ca, cb = _sin(th) / th, (1.0 - _cos(th)) / th2
        q0, q1, q2 = p1 * r2 - p2 * r1, p2 * r0 - p0 * r2, p0 * r1 - p1 * r0
        s0, s1, s2 = p1 * q2 - p2 * q1, p2 * q0 - p0 * q2, p0 * q1 - p1 * q0
        v0, v1, v2 = r0 + ca * q0 + cb * s0, r1 + ca * q1 + cb * s1, r2 + ca * q2 + cb * s2
        t0, t1, t2 = tgt_body[kk]
        c0, c1, c2 = v1 * t2 - v2 * t1, v2 * t0 - v0 * t2, v0 * t1 - v1 * t0
        pe = _atan2(_sqrt(c0 * c0 + c1 * c1 + c2 * c2), v0 * t0 + v1 * t1 + v2 * t2) * _RAD2DEG
        if not feedforward:  # absolute rates: the nominal's added (the product's rate2 is the deviation's)
            o0, o1, o2 = om0[kk]
            w0, w1, w2 = w0 + o0, w1 + o1, w2 + o2
            rate2 = w0 * w0 + w1 * w1 + w2 * w2
        counters, settled = self._episode_slots
        was_settled = settled[0]
        tol, scale2, curriculum = band  # the episode's band (0.02 deg, 1 without a curriculum)
        count, newly, diverged, reward, terms = rew.assess(
            counters[0], not was_settled, pe, energy, rate2, effort, _log1p, tol, scale2, False, settle
        )
        if settle:
            counters[0] = count
            if newly:
                settled[0] = True
        r_time, r_point, r_energy, r_effort, r_settle, r_div = terms
        comp = {"time": r_time, "pointing": r_point, "energy": r_energy, "effort": r_effort,
                "settle_bonus": r_settle, "diverge_penalty": r_div}  # the keys of TERMS (a literal is faster)
        t, t_frac, phase = time_table[k] if k <= max_steps else self._time_rows(np.array([k]), self._fast_m)[0]
        if not feedforward:  # reference "none": relative to the target (relative_to_target, in scalars)
            e0, e1, e2 = relative_rotvec_one((p0, p1, p2), c0_rel[kk])
            isc = inv_scale_list
            z_ext[0], z_ext[1], z_ext[2] = -e0 * isc[0], -e1 * isc[1], -e2 * isc[2]
            z_ext[3 + n_p] = w0 * isc[3 + n_p]
            z_ext[4 + n_p] = w1 * isc[4 + n_p]
            z_ext[5 + n_p] = w2 * isc[5 + n_p]
        obs = z_ext.astype(_float32)  # float32, as observe(); the last two are time features
        np.arcsinh(obs, obs)
        obs *= obs_norm
        if target_obs is None:
            obs[-2] = t_frac
            obs[-1] = phase
        else:  # then the episode's target
            obs[-5] = t_frac
            obs[-4] = phase
            obs[-3:] = target_obs
        # asinh(z)/asinh(1000) exceeds 10 only for |z| > 1e32: the cheap bound decides
        if diverged or sq > 1e60:
            obs = np.clip(obs, -10.0, 10.0)
        info = {
            "pointing_error_deg": pe,
            "elastic_energy_j": energy,
            "settled": was_settled or newly,
            "diverged": diverged,
            "time_s": t,
            "command": tot.copy(),
            "feedback": du,
            "reward_components": comp,
            "maneuver": man_info,
        }
        if curriculum:
            info["tolerance_deg"] = tol
        terminated = (newly and terminate_on_settle) or diverged
        return obs, reward, terminated, (not terminated) and k >= max_steps, info

    def _fill_outputs(self, view, du, k):
        """Write the linear outputs of the state in ``view`` (one buffer's views, its x set) at
        step ``k``: the LOS vector, the total command with feedback ``du`` and (laboratory)
        eta - eta_s, as the fused map writes them; returns ``view``."""
        w, lin, sqs, x, tot = view
        if not self.sim.is_linear:
            x[:] = self.sim.deviation()[0]
        rows, n_x, kk = self._fused_rows, len(x), min(k, self.max_steps)
        lin[n_x : n_x + 3] = rows[:, :-1] @ x + rows[:, -1]
        tot[:] = du + self._u0_start[self._fast_m][max(kk - 1, 0)] if self.feedforward else du
        if self._static_maps is not None:  # after x, the LOS and the total
            lin[n_x + 8 :] = self.static_offset(x[None, :], kk)[0]
        return view

    def _measure_nonfinite(self, settle):
        """The fast path's step (``settle``) or reset record for a non-finite state, by the
        batched path, which sanitizes it (:meth:`measure`)."""
        m = self.measure(self.last_du, update=settle)
        return self.observe(m)[0], float(m["reward"][0]), True, False, info_of_first(m)

    # ---- observation -----------------------------------------------------------------------
    @property
    def obs_dim(self):
        """The observation's size: the state (n_x) or the sensors (14), two time entries and,
        with ``observe_target``, the target's three."""
        base = self.sim.n_x if self.opts.observation == "state" else 14
        return base + 2 + self._n_target

    def observe(self, m, rngs=None):
        x = m["x"]
        t = m["time_s"]
        if self.opts.observation == "state":
            if self.feedforward:
                raw = m["z"]
            else:
                raw = self.relative_to_target(x.copy(), t) * self._inv_state_scale
        else:
            raw = self.sensors(x, t, rngs) / self.sensor_scale
        d = raw.shape[1]
        obs = np.empty((raw.shape[0], d + 2 + self._n_target), dtype=np.float32)
        big = np.abs(raw).max(initial=0.0) > 1e30
        if big:
            raw = np.clip(np.nan_to_num(raw, nan=0.0), -1e30, 1e30)
        np.arcsinh(raw.astype(np.float32), out=obs[:, :d])  # float32: the observation's precision
        obs[:, :d] *= np.float32(self._asinh_norm)
        obs[:, d], obs[:, d + 1] = self._time_entries(t)
        if self._n_target:  # the episode's target: the slew's rotation vector over pi
            obs[:, d + 2 :] = self._target_obs[self.m_idx]
        if big or bool(m["diverged"].any()):
            obs = np.clip(np.nan_to_num(obs, nan=0.0, posinf=10.0, neginf=-10.0), -10.0, 10.0)
        return obs

    def _time_entries(self, t, maneuver=None):
        """The observation's two time entries at times ``t`` (s, an array; of every copy, or of
        the library's maneuver ``maneuver``): ``t / max_time_s`` and the maneuver's phase, from -1
        at its start to 1 at its end and after."""
        if maneuver is not None:
            T = self._durations[maneuver]
        elif self._m0 is not None:
            T = self._durations[self._m0]
        else:
            T = self._durations[self.m_idx]
            safe = np.where(T > 0, T, 1.0)
            return t / self.max_time_s, np.where(T > 0, 2.0 * np.minimum(t / safe, 1.0) - 1.0, 1.0)
        return t / self.max_time_s, ((2.0 * np.minimum(t / T, 1.0) - 1.0) if T > 0 else np.ones_like(t))

    def _time_rows(self, k, maneuver=None):
        """``(t, t / max_time_s, phase)`` of the step indices ``k`` (an array) of maneuver
        ``maneuver`` (default copy 0's), as a list of tuples of Python floats (the single-env
        fast path's table)."""
        t = k * self.dt
        j = int(self.m_idx[0]) if maneuver is None else maneuver
        return list(zip(t.tolist(), *(e.tolist() for e in self._time_entries(t, j))))

    def relative_to_target(self, z, t):
        """Deviations ``z`` (n, n_x; changed in place and returned) as reference "none" observes
        them: the attitude error relative to the target and the absolute rates, at the control
        instants ``t`` (s, (n,); the per-step tables of the nominal attitude and rate)."""
        n_p = self._n_p
        kk = np.clip(np.rint(np.asarray(t) / self.dt).astype(np.int64), 0, self.max_steps)
        z[:, :3] = -rotvec_from_dcm(rotvec_to_dcm(z[:, :3]) @ self._at(self._C0_rel, kk))
        z[:, 3 + n_p : 6 + n_p] += self._at(self._om0, kk)
        return z

    def sensors(self, x, t, rngs):
        """The 14 sensor readings (n_envs, 14) of the batch's current states ``x`` (n_envs, n_x)
        at times ``t`` (s, (n_envs,)): rate gyros (shuttle, reflector), accelerometers (shuttle,
        reflector; from the simulators' accelerations now), LOS sensor (2).

        Readings are deviations from their nominal values along the reference (known to the
        controller), in body axes, unscaled; noise from each env's own generator in ``rngs``
        (None: noise-free).
        """
        from .sensors import sensor_readings

        wdot = np.zeros((self.n_envs, 3 + self.nominal_model.dynamics.n_p))
        for j, sim in enumerate(self.sims):
            sel = self.variant == j
            if sel.any():
                wdot[sel] = sim.accelerations(self.last_du)[sel]
        if self._m0 is not None:
            y = sensor_readings(self.problems[self._m0], x, wdot, t)
        else:  # each copy against its own maneuver's nominal readings
            y = np.empty((len(x), 14))
            for j in np.unique(self.m_idx):
                sel = self.m_idx == j
                y[sel] = sensor_readings(self.problems[j], x[sel], wdot[sel], np.asarray(t)[sel])
        if rngs is not None:
            sig = self.opts.sensor_noise
            std = np.concatenate([np.full(6, sig["gyro"]), np.full(6, sig["accel"]), np.full(2, sig["los"])])
            noise = np.stack([rngs[i].standard_normal(14) for i in range(self.n_envs)]) * std
            y = y + noise
        return y
