"""The single environment's fast step: :class:`FastStepper`, made from a ready
:class:`~scole_gym.envs.task.SlewTask` where it applies (:meth:`FastStepper.applies`: a batch of
one, the state observation, no structural variants).

It gives what the batched path (``task.step`` + ``task.measure`` + ``task.observe``) gives, the
same numbers (the tests compare the two), in Python scalars and preallocated buffers: a step of
one environment is dominated by per-call overhead, not arithmetic.  The perturbation simulator's
fused maps (:mod:`scole_gym.envs.fused`) give the next state and its linear outputs (LOS vector,
total command) in one product, one more product (the readout) gives the scalars the reward
needs, and what a step reads is bound once, as the closures' own variables
(:meth:`FastStepper._make_step`, :meth:`FastStepper._make_finish`), for the episode's maneuver
and band at each reset.  A non-finite state is measured by the batched
path, which sanitizes it.

What the two paths share, each defined once: the state's maps (the simulator's maps are views
of the fused ones), the tables and the weights the readout is made of
(:class:`~scole_gym.envs.tables.TaskTables`), the action's validation
(:func:`~scole_gym.envs.options.as_action`) and limits
(:func:`~scole_gym.envs.options.feedback_bounds`), the reference command's row of the total
command (:func:`~scole_gym.envs.measure.reference_row`), the reward and the settle and divergence tests
(:meth:`SlewReward.assess <scole_gym.envs.reward.SlewReward.assess>`), the episode's end after a
step (:func:`~scole_gym.envs.reward.step_end`: settled, terminated, truncated), the time
entries (:func:`~scole_gym.envs.observation.time_rows`, of ``time_entries``) and the info
(:func:`~scole_gym.envs.observation.make_info`): each runs on Python scalars here and on arrays
in the batch, by the same operations.

What stays in two forms, here in scalars and in :func:`~scole_gym.envs.measure.measure` and
:func:`~scole_gym.envs.observation.observe` on arrays, and why: the arithmetic that gives the
reward's scalars and the observation's entries from the state.  Here the LOS vector, the total
command and the laboratory's ``eta - eta_s`` are rows of the fused map (premultiplied into the
step's map), the energy, ``|z|^2``, the effort and the rate error one readout product of them and
their squares, the Rodrigues coefficients ``sin t / t`` and ``(1 - cos t) / t^2`` the functions
above ``t^2 = 1e-8``, and reference "none"'s attitude relative to the target
:func:`~scole_gym.physics.rotation.relative_rotvec_one`; the batch computes the same quantities
from the state after the step (``los_phi @ eta``, ``(z * z) @ weights``, a series below
``t^2 = 1e-2``, a product of rotation matrices).  They agree to rounding (~1e-15 relative:
``tests/envs/test_envs.py``'s fast-against-batched tests, which keep them equal), not bit for
bit, and both are pinned bit for bit: the single envs' observations and the vector and batched
envs' by the observation record (``tests/envs/data/observation_record.json``), the shipped
results by ``tests/agents/test_shipped_models.py``.  One arithmetic for both would move one path's
numbers by that rounding; and the batch's arithmetic on a batch of one (numpy calls on arrays of
one row) runs at ~0.16 x Pendulum-v1 against this step's ~1.3 x (docs/performance.md).
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.rotation import relative_rotvec_one
from ..pickling import RebindsViews
from .fused import fuse
from .observation import LINEAR_BOUND, info_of_first, make_info as _make_info, maneuver_entry as _maneuver_entry, time_rows
from .measure import reference_row
from .options import as_action, feedback_bounds
from .reward import step_end
from .simulators import _skew_batch

# the step's scalar functions, bound once
_INF, _isfinite, _sqrt, _sin, _cos = math.inf, math.isfinite, math.sqrt, math.sin, math.cos
_atan2, _log1p = math.atan2, math.log1p
_RAD2DEG = 180.0 / math.pi  # numpy's degrees(): x * (180 / pi)
_float32, _ndarray, _square = np.float32, np.ndarray, np.square
_F32, _F64 = np.dtype(np.float32), np.dtype(np.float64)  # the actions the step takes as they are


def step_rows(table):
    """The rows of a per-step table (K, ...) as nested tuples of Python floats, rows equal bit
    for bit one shared tuple: the step reads one row a step, and after a maneuver most rows
    are the same object, which stays in the cache (a list of lists is K objects to fetch)."""
    table = np.ascontiguousarray(table, dtype=np.float64)
    to_tuple = (lambda r: tuple(map(tuple, r))) if table.ndim == 3 else tuple
    shared = {}
    if len(table) < 2:
        return [shared.setdefault(row.tobytes(), to_tuple(row.tolist())) for row in table]
    # the rows after the last change (after a slew: most of them) are the last row's object, as
    # the row-by-row lookup would find them (equal bit for bit), without a lookup each
    bits = table.reshape(len(table), -1).view(np.int64)
    differs = np.flatnonzero(~(bits == bits[-1]).all(axis=1))
    end = int(differs[-1]) + 1 if len(differs) else 0
    rows = [shared.setdefault(row.tobytes(), to_tuple(row.tolist())) for row in table[:end]]
    last = shared.setdefault(table[-1].tobytes(), to_tuple(table[-1].tolist()))
    return rows + [last] * (len(table) - end)


class FastStepper(RebindsViews):
    """The single env's step on a ready task: :meth:`reset` after each ``task.reset`` gives the
    reset's ``(obs, info)``, :attr:`step` (a closure) the env's ``(obs, reward, terminated,
    truncated, info)``; :meth:`record` the batched record of the state as it is (rendering)."""

    #: the readout's scalars, in this order, then z = x / scale and two zeros
    READ = ("energy", "sq", "effort", "rate2", "th2", "p0", "p1", "p2", "r0", "r1", "r2", "w0", "w1", "w2")
    #: what a copy or a pickle drops (views, memoryviews, closures) and :meth:`_bind` makes again
    _VIEWS = ("step", "_finish", "_views", "_fb_views", "_read_scalars", "_z_ext", "_slots", "_key")

    @staticmethod
    def applies(task):
        """Whether the fast step serves ``task``: a batch of one, the state observation, no
        structural variants (build them first: ``task.ensure_variants()``)."""
        return task.n_envs == 1 and len(task.sims) == 1 and task.opts.observation == "state"

    def __init__(self, task):
        if not self.applies(task):
            raise ValueError("FastStepper needs a task of one env, the state observation and no structural variants")
        self.task = task
        tables = task.tables
        sim, n_x = task.sim, task.sim.n_x
        dyn = task.nominal_model.dynamics
        # outputs after [1, du, x_next]: the body LOS vector (these 3 rows, on [x_next, 1]), the
        # total command (5, per step), (laboratory) eta - eta_s (n, per step)
        rows = np.zeros((3, n_x + 1))
        rows[:, 3 : 3 + tables.n_modes] = dyn.los_phi
        rows[:, n_x] = dyn.los_base
        self._los_rows = rows
        self._o_tot = n_x + 9  # where the total command is in a buffer
        n_out = self._o_tot - 1 + (0 if tables.static_maps is None else tables.n_modes)  # entries from x on
        if sim.is_linear:
            self._fuse(n_out)
            self._bufs = None  # the fused map's
        else:
            self._bufs = np.zeros((1, 6 + 2 * n_out))
        self._readout = self._make_readout(n_out)
        self._read = np.zeros(len(self._readout))
        act = task.act_idx.tolist()
        self._act = (
            (len(act),), list(zip(act, task.u_max[task.act_idx].tolist())),
            task.u_max.tolist() if act == [0, 1, 2, 3, 4] else None,  # all five: the clip unrolled
        )
        self._rows = self._maneuver_rows()
        self._m = int(task.m_idx[0])
        self._bind()

    # ---- setup ----------------------------------------------------------------------------
    def _fuse(self, n_out):
        """The perturbation simulator's fused maps, per maneuver: the LOS rows, the total command
        ``du + u0`` at the interval's start, (laboratory) eta - eta_s after the total; buffers
        ``[1, du (5), x, LOS (3), total (5), (eta - eta_s (n)), then the squares of the entries
        from x on]``, two that the step alternates between (:func:`scole_gym.envs.fused.fuse`)."""
        task = self.task
        tables = task.tables
        sim, n_x = task.sim, task.sim.n_x
        K = sim.pm.n_steps
        steps = np.minimum(np.arange(K) + 1, task.max_steps)
        totals, nexts = [], None if tables.static_maps is None else []
        for j in range(task.n_maneuvers):
            total_rows = np.zeros((K, 5, n_x + 6))
            total_rows[:, np.arange(5), 1 + np.arange(5)] = 1.0
            if task.feedforward:  # total = du + u0 at the interval's start
                total_rows[:, :, 0] = tables.u0_start[j][reference_row(steps)]
            totals.append(total_rows)
            if nexts is not None:  # the laboratory: eta - eta_s after the total
                n = tables.n_modes
                smap = tables.static_maps[0]
                g0 = tables.gravity[j][steps]
                A = smap[:, 1:]
                next_rows = np.zeros((K, n, n_x + 1))
                next_rows[:, :, :3] = -np.einsum("ij,kjl->kil", A, _skew_batch(g0))  # -A skew(C0 g) dphi
                next_rows[:, np.arange(n), 3 + np.arange(n)] = 1.0
                next_rows[:, :, n_x] = -(smap[:, 0] + g0 @ A.T)
                nexts.append(next_rows)
        fuse(sim, self._los_rows, totals, nexts, n_scratch=n_out)

    def _make_readout(self, n_out):
        """The readout: one product of a buffer's entries from x on (``W``: the ``n_out``
        entries, then their squares) gives :data:`READ`: the vibration energy (orbit: of x;
        laboratory: its kinetic part and the strain of eta - eta_s), the squared norm of z (a
        non-finite state makes it non-finite), the effort ``sum((total / u_max)^2)``, the squared
        rate error (of the deviation), |dphi|^2, the attitude error dphi, the body LOS vector and
        the deviation's rates; then z = x / scale (each entry one product, as ``measure``'s) and
        two zeros where the observation's time entries go (then the target's three)."""
        task = self.task
        tables = task.tables
        n_x, n, n_p = task.sim.n_x, tables.n_modes, tables.n_p
        m = len(self.READ)
        R = np.zeros((m + n_x + 2 + tables.n_target, 2 * n_out))
        sq = R[:, n_out:]  # on the squares; the entries' offsets from x on: x 0, LOS n_x, total n_x + 3
        sq[0, :n_x] = tables.qdiag_half
        if tables.static_maps is not None:
            sq[0, 3 : 3 + n] = 0.0
            sq[0, n_x + 8 :] = tables.w2_half
        sq[1, :n_x] = tables.inv_state_scale**2
        sq[2, n_x + 3 : n_x + 8] = tables.inv_umax2
        sq[3, 3 + n_p : 6 + n_p] = 1.0
        sq[4, :3] = 1.0
        R[5:8, :3] = np.eye(3)
        R[8:11, n_x : n_x + 3] = np.eye(3)
        R[11:14, 3 + n_p : 6 + n_p] = np.eye(3)
        R[m + np.arange(n_x), np.arange(n_x)] = tables.inv_state_scale
        return R

    def _maneuver_rows(self):
        """Each maneuver's per-step rows as shared tuples of Python floats (:func:`step_rows`):
        the feedback's limits, the target, the nominal rate and attitude relative to the target;
        each step's time and the observation's time entries; the target's entries and the axis
        and angle of ``info["maneuver"]``."""
        return [self._rows_of(j) for j in range(self.task.n_maneuvers)]

    def _rows_of(self, j):
        """Maneuver ``j``'s rows (:meth:`_maneuver_rows`)."""
        task = self.task
        tables = task.tables
        du_lo, du_hi = feedback_bounds(tables.du_lo[j], tables.du_hi[j], task.u_max)
        k_all = np.arange(task.max_steps + 1)
        return (step_rows(du_lo), step_rows(du_hi), step_rows(tables.tgt_body[j]), step_rows(tables.om0[j]),
                step_rows(tables.C0_rel[j]), time_rows(task, k_all, j), tables.target_obs[j].copy(),
                (tables.axes[j].copy(), float(tables.angles_deg[j])))

    def _bind(self):
        """The views of the buffers and the episode counters, and the step for the episode."""
        task = self.task
        bufs, n_x = (task.sim.fused.bufs if self._bufs is None else self._bufs), task.sim.n_x
        o_tot = self._o_tot
        n_out = (bufs.shape[1] - 6) // 2
        # per buffer: W (from x on, with the squares), its entries to square, where the squares
        # go, x, the total command
        self._views = [(b[6:], b[6 : 6 + n_out], b[6 + n_out :], b[6 : 6 + n_x], b[o_tot : o_tot + 5]) for b in bufs]
        self._fb_views = [b[1:6] for b in bufs]
        m = len(self.READ)
        self._read_scalars, self._z_ext = self._read[:m], self._read[m:]
        # the episode counters, read and written through memoryviews (both updated in place)
        self._slots = (memoryview(task.in_spec_steps), memoryview(task.settled))
        self._key = None
        self._select()

    def _select(self):
        """Bind the step to the episode's maneuver (copy 0's) and band, where they changed (a
        reset)."""
        task = self.task
        key = (int(task.m_idx[0]), task.maneuver_draws, *task.band.band(), bool(task.band.active_rows[0]))
        if key != self._key:
            if task.continuous and (self._key is None or key[1] != self._key[1]):  # a fresh draw: its rows
                self._rows[key[0]] = self._rows_of(key[0])
            self._key, self._m = key, key[0]
            self._finish = self._make_finish(self._rows[self._m], key[2:4])
            self.step = self._make_step(self._rows[self._m], self._finish)

    def _rebind_views(self):
        self._bind()

    # ---- reset and records ------------------------------------------------------------------
    def reset(self, rngs=None):
        """The reset's ``(obs, info)``: the record of the state as it is (no step, no settling),
        after ``task.reset`` (``rngs``: not used, the state observation has no noise)."""
        self._select()
        sim = self.task.sim
        fused = sim.fused if sim.is_linear else None
        k = fused.k_slot[0] if fused is not None else sim.k.item()
        du = np.zeros(5)
        record = self._finish(self._fill_outputs(self._views[fused.cur if fused is not None else 0], du, k), du, k, False)
        return record[0], record[4]

    def record(self):
        """The batched record (``task.measure``) of the state as it is."""
        return self.task.measure(self.task.last_du, update=False)

    def _fill_outputs(self, view, du, k):
        """Write the linear outputs of the state in ``view`` (one buffer's views, its x set) at
        step ``k``: the LOS vector, the total command with feedback ``du`` and (laboratory)
        eta - eta_s, as the fused map writes them; returns ``view``."""
        task = self.task
        tables = task.tables
        w, lin, sqs, x, tot = view
        if not task.sim.is_linear:
            x[:] = task.sim.deviation()[0]
        rows, n_x, kk = self._los_rows, len(x), min(k, task.max_steps)
        lin[n_x : n_x + 3] = rows[:, :-1] @ x + rows[:, -1]
        tot[:] = du + tables.u0_start[self._m][reference_row(kk)] if task.feedforward else du
        if tables.static_maps is not None:  # after x, the LOS and the total
            lin[n_x + 8 :] = task.static_offset(x[None, :], kk)[0]
        return view

    def _measure_nonfinite(self, settle):
        """The step (``settle``) or reset record of a non-finite state, by the batched path,
        which sanitizes it (``task.measure``)."""
        task = self.task
        m = task.measure(task.last_du, update=settle)
        return task.observe(m)[0], float(m["reward"][0]), bool(m["terminated"][0]), bool(m["truncated"][0]), info_of_first(m)

    # ---- the step ---------------------------------------------------------------------------
    def _make_step(self, rows, finish):
        """The step of maneuver rows ``rows``: validate the action, clip it to [-1, 1], scale it
        and saturate the total command in one clip (Python scalars), straight into the
        simulator's du slot (the other actuators' entries stay 0), advance, then ``finish``."""
        task = self.task
        sim = task.sim
        linear, max_steps = sim.is_linear, task.max_steps
        act_shape, act_umax, umax5 = self._act
        du_lo, du_hi = rows[0], rows[1]
        views, fb_views, fill = self._views, self._fb_views, self._fill_outputs
        # the fused map's slots and step, bound once (the nonlinear simulator steps itself); a
        # maneuver change (a reset) binds both the fused step and this one again
        fused = sim.fused if linear else None
        k_slot, du_slots, step_one = (fused.k_slot, fused.du_slots, fused.step_one) if linear else (None, None, None)

        def step(action):
            k0 = k_slot[0] if linear else sim.k.item()
            a = action
            if type(a) is not _ndarray or (a.dtype is not _F32 and a.dtype is not _F64) or a.shape != act_shape:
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
            lo, hi = du_lo[kb], du_hi[kb]
            dul = du_slots[fused.cur] if linear else [0.0] * 5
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
                nxt = step_one(k0)
                # the feedback stays in the input buffer's du slot until the step after next
                fb = fb_views[1 - nxt]
                task.feedback_view = fb  # last_du, without building its (1, 5) view every step
                return finish(views[nxt], fb.copy(), k, True)
            du = np.array(dul)
            task.last_du = du[None, :].copy()  # not a view of info["feedback"]: reset zeroes it
            sim.step(du[None, :])
            return finish(fill(views[0], du, k), du, k, True)

        return step

    def _make_finish(self, rows, band):
        """Measure, reward and observe the state of a buffer's views (``finish(view, du, k,
        settle)``: the feedback ``du`` at step ``k``, ``settle``: a step, not a reset's record)
        for maneuver rows ``rows`` and the episode's band ``(tolerance_deg, spec_scale2)``:
        the env's ``(obs, reward, terminated, truncated, info)``."""
        task = self.task
        _, _, tgt_body, om0, c0_rel, time_table, target_obs, (man_axis, man_angle) = rows
        tol, scale2 = band
        terminate_on_settle, make_info, maneuver_entry = bool(task.opts.terminate_on_settle), _make_info, _maneuver_entry
        band_tol = tol if task.band.active_rows[0] else None  # info["tolerance_deg"]: a band set from outside
        index = -1 if task.continuous else self._m  # info["maneuver"]["index"] (a continuous distribution has no library)
        tables = task.tables
        max_steps, feedforward, n_p, rew, j = task.max_steps, task.feedforward, tables.n_p, task.reward, self._m
        readout, read, read_scalars, z_ext = self._readout, self._read, self._read_scalars, self._z_ext
        isc, (counters, settled), nonfinite = tables.inv_state_scale.tolist(), self._slots, self._measure_nonfinite
        target_obs = target_obs if tables.n_target else None
        ti = task.problem.time_index  # the observation's layout (SlewProblem): t / max_time_s, phase, target

        def finish(view, du, k, settle):
            w, lin, sqs, x, tot = view
            _square(lin, sqs)
            readout.dot(w, read)  # the scalars of READ, then z
            energy, sq, effort, rate2, th2, p0, p1, p2, r0, r1, r2, w0, w1, w2 = read_scalars.tolist()
            if not energy + sq < _INF:  # diverged to a non-finite state: the batched path sanitizes
                return nonfinite(settle)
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
            unsettled = not settled[0]
            count, newly, diverged, reward, terms = rew.assess(
                counters[0], unsettled, pe, energy, rate2, effort, _log1p, tol, scale2, False, settle
            )
            now_settled, terminated, truncated = step_end(unsettled, newly, diverged, k, max_steps, terminate_on_settle)
            if settle:
                counters[0] = count
                settled[0] = now_settled
            r_time, r_point, r_energy, r_effort, r_settle, r_div = terms
            comp = {"time": r_time, "pointing": r_point, "energy": r_energy, "effort": r_effort,
                    "settle_bonus": r_settle, "diverge_penalty": r_div}  # the keys of TERMS (a literal is faster)
            t, t_frac, phase = time_table[k] if k <= max_steps else time_rows(task, np.array([k]), j)[0]
            if not feedforward:  # reference "none": relative to the target (relative_to_target, in scalars)
                e0, e1, e2 = relative_rotvec_one((p0, p1, p2), c0_rel[kk])
                z_ext[0], z_ext[1], z_ext[2] = -e0 * isc[0], -e1 * isc[1], -e2 * isc[2]
                z_ext[3 + n_p] = w0 * isc[3 + n_p]
                z_ext[4 + n_p] = w1 * isc[4 + n_p]
                z_ext[5 + n_p] = w2 * isc[5 + n_p]
            obs = z_ext.astype(_float32)  # float32, as observe(); the last two are time features
            if sq > 1e60:  # |z| beyond 1e30 units somewhere: observed at +-1e30, as observe() does
                np.clip(obs, -LINEAR_BOUND, LINEAR_BOUND, out=obs)
            obs[ti] = t_frac
            obs[ti + 1] = phase
            if target_obs is not None:  # then the episode's target
                obs[ti + 2 :] = target_obs
            info = make_info(pe, energy, now_settled, diverged, t, tot.copy(), du, comp,
                             maneuver_entry(man_axis.copy(), man_angle, index), band_tol)
            return obs, reward, terminated, truncated, info

        return finish
