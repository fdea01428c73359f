"""The simulators of the slew task: they advance a batch of SCOLE structures one control interval.

* :class:`PerturbationSim`: the discrete perturbation model about the nominal maneuver,
  ``x[k+1] = Phi[k] x + Gamma[k] du + c[k]`` (one fused affine map per step; for a single
  environment, maps that also give the task's linear outputs: :mod:`scole_gym.envs.fused`);
* :class:`NonlinearSim`: the nonlinear equations: a single environment one Lawson-RK4 call on one
  state, a batch one vectorized call for every copy (both the fitted equations'
  one definition, ``NonlinearDynamics.parts``) (:class:`NonlinearBatch`,
  :class:`~scole_gym.physics.nonlinear.BatchedLawsonRK4`).

Both hold the state of every environment, step with the feedback ``du`` (n_envs, 5) and report
the state in perturbation coordinates (:meth:`deviation`); the task (:mod:`scole_gym.envs.task`)
measures, rewards and observes it.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..physics.maneuver import bang_bang_rates
from ..physics.nonlinear import BatchedLawsonRK4
from ..physics.rotation import dcm, rotvec_from_dcm, rotvec_to_dcm


class PerturbationSim:
    """Batched discrete perturbation model: x[k+1] = Phi[k] x + Gamma[k] du + c[k].

    ``maneuver``: one :class:`~scole_gym.physics.maneuver.Maneuver` or a list (a maneuver
    library; ``pms`` their perturbation models, if already made); each copy flies the maneuver
    ``m_idx[i]`` (set by the task at a reset, then :meth:`select`), and the copies share each
    maneuver's maps.
    """

    is_linear = True  # its state *is* the deviation

    def __init__(self, model, maneuver, opts, horizon, feedforward, n_envs, pms=None, window=None):
        self.model = model
        maneuvers = list(maneuver) if isinstance(maneuver, (list, tuple)) else [maneuver]
        if pms is None:  # (through the disk cache of scole_gym.envs.library)
            from .library import perturbation_models

            pms = perturbation_models(model, maneuvers, opts.control_dt, horizon, feedforward, progress=False, window=window)
        self.pms = list(pms)
        self.pm = self.pms[0]
        #: the first step the maps cover (``window``'s: a structure of a drift's chain, flown from
        #: that step on; 0: every step), the index of step k's map being ``k - first_step``
        self.first_step = self.pm.__dict__.get("first_step", 0)
        # one fused affine map per step and maneuver, x_next = M[k] @ [1, du, x]: made by maps()
        # where a step needs them (a batch holds its own, PerturbationBatch)
        self._Ms = self._M = None
        self.n_x = self.pm.n_x
        self.k = np.zeros(n_envs, dtype=np.int64)
        #: each copy's maneuver (an index of ``pms``)
        self.m_idx = np.zeros(n_envs, dtype=np.int64)
        #: the one maneuver every copy flies (an index of ``pms``), or None where they differ
        #: (:meth:`select`)
        self.m0 = 0
        self._aug = np.ones((n_envs, self.n_x + 6))  # [1, du, x]: the state lives in here
        self._MT = None
        #: the single environment's fused maps (:class:`~scole_gym.envs.fused.FusedMap`, made by
        #: :func:`~scole_gym.envs.fused.fuse`), which then hold the state; None until then
        self.fused = None

    @property
    def aug(self):
        """``[1, du, x]`` of every copy (n_envs, n_x + 6), where the state lives (fused: the
        fused map's current buffer)."""
        return self._aug if self.fused is None else self.fused.aug

    @property
    def x(self):
        return self.aug[:, 6:]

    @x.setter
    def x(self, value):
        self.aug[:, 6:] = value

    def select(self, m0):
        """Take up the copies' maneuvers (``m_idx``, after a reset changed them); ``m0`` is the
        one every copy flies, or None where they differ (the task's ``m0``): a fused simulator
        (of one env) binds its maps to it."""
        if m0 != self.m0:
            self.m0 = m0
            self._MT = None
            if m0 is not None and self._Ms is not None:
                self._M = self._Ms[m0]
                if self.fused is not None:  # (a batch of one)
                    self.fused.select(m0)

    def reset(self, idx, x_dev):
        self.x[idx] = x_dev
        self.k[idx] = 0

    def maps(self):
        """The per-step maps ``M`` of each maneuver (K, n_x, n_x + 6), made again from the
        perturbation models where a :class:`~scole_gym.envs.perturbation_batch.PerturbationBatch`
        holds them (:meth:`drop_maps`)."""
        if self._Ms is None:
            self._Ms = [np.concatenate([pm.c[:, :, None], pm.Gamma, pm.Phi], axis=2) for pm in self.pms]
            self._M = self._Ms[self.m0 if self.m0 is not None else 0]
        return self._Ms

    def drop_maps(self):
        """Let go of the per-step maps (a batch holds them; :meth:`maps` makes them again)."""
        self._Ms = self._M = self._MT = None

    def share_state(self, aug, k):
        """Keep the state in ``aug`` ([1, du, x], (n_envs, n_x + 6)) and the step counters in
        ``k``, arrays shared with a batch (and the other structures' simulators)."""
        self._aug, self.k = aug, k

    def step(self, du):
        """One control interval of every copy (a simulator of one env fused with its outputs:
        its one map; else by a :class:`~scole_gym.envs.perturbation_batch.PerturbationBatch` of
        this structure alone, made at the first step)."""
        if self.fused is None:
            batch = self.__dict__.get("_batch")
            if batch is None:
                from .perturbation_batch import PerturbationBatch

                batch = self._batch = PerturbationBatch([self], np.zeros(len(self.k), dtype=np.int64), self.m_idx)
            batch.step(du)
            return
        aug = self.aug
        aug[:, 1:6] = du
        kk = np.minimum(self.k, len(self._M) - 1)  # (the single-env map may end where it turns constant)
        if self._MT is None:  # contiguous transposed maps: a plain row-major GEMM
            self._MT = np.ascontiguousarray(np.swapaxes(self._M, 1, 2))
            self._next = np.empty((aug.shape[0], self.n_x))
        np.matmul(aug, self._MT[kk[0]], out=self._next)
        aug[:, 6:] = self._next
        self.k += 1

    def take_fused_maps(self):
        """After :func:`~scole_gym.envs.fused.fuse` (and after a copy or a pickle of a fused
        simulator): the per-step maps become views of the fused ones, and the state lives in the
        fused map's buffers (``aug``)."""
        self._Ms = self.fused.state_maps()
        self._M = self._Ms[self.fused.m]
        self._MT = self._aug = None
        self.__dict__.pop("_next", None)

    def __getstate__(self):
        state = self.__dict__.copy()
        if state.get("fused") is not None:  # the maps' views are made again on the copy's arrays
            for key in ("_M", "_Ms", "_MT", "_next"):
                state.pop(key, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        if self.__dict__.setdefault("fused", None) is not None:
            self.take_fused_maps()

    def deviation(self):
        return self.x

    def accelerations(self, du, rows=None):
        """d w / dt at the current instant (for the accelerometers), each copy on its maneuver;
        ``du`` (n_envs, 5) every copy's feedback; ``rows``: of those copies alone (default all)."""
        idx = np.arange(len(self.k)) if rows is None else np.asarray(rows)
        x, k, m_idx, du = self.x[idx], self.k[idx], self.m_idx[idx], du[idx]
        cols = slice(3 + self.pm.n_p, None)
        out = np.empty((len(idx), self.n_x - 3 - self.pm.n_p))
        for j in np.unique(m_idx):
            sel = m_idx == j
            pm = self.pms[j]
            A, B, d = pm.grid_coefficients()
            kk = np.minimum(k[sel], pm.n_steps)
            out[sel] = (np.einsum("nij,nj->ni", A[kk][:, cols], x[sel]) + np.einsum("nij,nj->ni", B[kk][:, cols], du[sel])
                        + d[kk][:, cols])
        return out


class NonlinearSim:
    """The nonlinear model of one structure: a single environment steps through the Lawson-RK4
    integrator on its one state, a batch (``n_envs > 1``) in one vectorized call for
    every copy (:class:`NonlinearBatch`; the task's makes one call for the copies of all its
    structures).

    ``maneuver``: one :class:`~scole_gym.physics.maneuver.Maneuver` or a list (each copy flies
    ``m_idx[i]``, set by the task at a reset)."""

    is_linear = False

    def __init__(self, model, maneuver, opts, feedforward, n_envs, n_substeps=None):
        self.model = model
        self.dyn = model.dynamics
        self.mans = list(maneuver) if isinstance(maneuver, (list, tuple)) else [maneuver]
        self.man = self.mans[0]
        self.dt = opts.control_dt
        if n_substeps is None:
            n_substeps = self.dyn.lawson_substeps(self.dt)
        self.u0s = [model.reference_command(m) if feedforward else None for m in self.mans]
        self.u0 = self.u0s[0]
        if feedforward:  # the integrator's pieces end at each reference's breakpoints (one per maneuver object)
            made = {}
            self.integs = [made.get(id(m)) or made.setdefault(id(m), self.dyn.integrator(self.dt, n_substeps, m.breakpoints))
                           for m in self.mans]
        else:
            self.integs = [self.dyn.integrator(self.dt, n_substeps, ())] * len(self.mans)
        self.integ = self.integs[0]
        self.n_p = self.dyn.n_p
        self.n_x = 6 + 2 * self.n_p
        self.x = np.tile(self.dyn.rest_state(), (n_envs, 1))
        self.k = np.zeros(n_envs, dtype=np.int64)
        #: each copy's maneuver (an index of ``mans``)
        self.m_idx = np.zeros(n_envs, dtype=np.int64)

    def select(self, m0):
        """Take up the copies' maneuvers (``m_idx``, read at every step: nothing to do)."""

    def set_maneuver(self, j, maneuver):
        """Make ``maneuver`` the maneuver of slot ``j`` (a continuous distribution's draw, at its
        copy's reset): its reference command and the integrator's breakpoints (a shallow copy
        of the slot's integrator, which shares its exponentials)."""
        self.mans[j] = maneuver
        if self.u0s[j] is not None:
            self.u0s[j] = self.model.reference_command(maneuver)
            integ = copy.copy(self.integs[j])
            integ.breakpoints = np.sort(np.asarray(maneuver.breakpoints, float))
            self.integs[j] = integ
        if j == 0:
            self.man, self.u0, self.integ = maneuver, self.u0s[0], self.integs[0]
        ref, batch = self.__dict__.get("_ref"), self.__dict__.get("_batch")
        if ref is not None:
            ref.set(0, j, self.u0s[j])
        if batch is not None:
            batch.set_maneuver(j)

    def reset(self, idx, x_dev):
        """Start from a perturbation-coordinates deviation about the nominal at t = 0."""
        n_p = self.n_p
        for i, xd in zip(np.atleast_1d(np.arange(len(self.k))[idx]), np.atleast_2d(x_dev)):
            man = self.mans[self.m_idx[i]]
            x = self.dyn.rest_state()
            C = rotvec_to_dcm(xd[:3]) @ man.dcm(0.0)
            x[:4] = _quat_from_dcm(C)
            x[4 : 4 + n_p] = xd[3 : 3 + n_p]
            x[4 + n_p :] = xd[3 + n_p :]
            x[4 + n_p : 7 + n_p] += man.omega(0.0)
            self.x[i] = x
            self.k[i] = 0

    def step(self, du):
        if len(self.k) > 1:  # a batch: every copy in one vectorized call
            batch = self.__dict__.get("_batch")
            if batch is None:
                batch = self._batch = NonlinearBatch([self])
            batch.step(du)
            return
        for i in range(len(self.k)):
            t = self.k[i] * self.dt
            m = self.m_idx[i]
            u0 = self.u0s[m]
            if u0 is None:
                u = du[i]
            else:
                dui = du[i]
                u = lambda tt, u0=u0, dui=dui: u0(tt) + dui  # noqa: E731
            self.x[i] = self.integs[m].step(t, self.x[i], u)
        self.k += 1

    def set_tables(self, C0_table, om0_table):
        """Nominal attitude and rate at every control instant (shared with the task): (K, 3, 3)
        and (K, 3) for one maneuver, or (M, K, 3, 3) and (M, K, 3), one row per maneuver."""
        C0, om0 = np.asarray(C0_table), np.asarray(om0_table)
        if C0.ndim == 3:
            C0, om0 = C0[None], om0[None]
        self._C0T = np.swapaxes(C0, -1, -2)
        self._om0 = om0

    def deviation(self):
        """Perturbation coordinates of the nonlinear state about each copy's nominal maneuver."""
        n_p = self.n_p
        kk = np.minimum(self.k, self._om0.shape[1] - 1)
        C = dcm(self.x[:, :4])
        out = np.empty((len(self.k), self.n_x))
        out[:, :3] = -rotvec_from_dcm(C @ self._C0T[self.m_idx, kk])
        out[:, 3 : 3 + n_p] = self.x[:, 4 : 4 + n_p]
        out[:, 3 + n_p :] = self.x[:, 4 + n_p :]
        out[:, 3 + n_p : 6 + n_p] -= self._om0[self.m_idx, kk]
        return out

    def accelerations(self, du, rows=None):
        """d w / dt at the current instant (for the accelerometers), less the nominal
        angular acceleration of each copy's maneuver; ``du`` (n_envs, 5) every copy's feedback;
        ``rows``: of those copies alone (default all)."""
        if len(self.k) > 1:  # a batch: one vectorized evaluation
            idx = slice(None) if rows is None else np.asarray(rows)
            m_idx = self.m_idx[idx]
            t = self.k[idx] * self.dt
            u = du[idx]
            if self.u0 is not None:
                ref = self.__dict__.get("_ref")
                if ref is None:
                    ref = self._ref = _BatchedReference([self.u0s])
                u = ref.select(None, m_idx)(t, None) + u
            x = self.x[idx]
            out = self.dyn.parts(t, x[:, :4], x[:, 4:], u)[1]
            out[:, :3] -= bang_bang_rates(self.mans, m_idx, t)[1]
            return out
        if rows is not None:
            return self.accelerations(du)[np.asarray(rows)]
        out = np.empty((len(self.k), 3 + self.n_p))
        for i in range(len(self.k)):
            t = self.k[i] * self.dt
            m = self.m_idx[i]
            u = du[i] + (self.u0s[m](t) if self.u0s[m] is not None else 0.0)
            out[i] = self.dyn.rhs(t, self.x[i], u)[4 + self.n_p :]
            out[i, :3] -= self.mans[m].omega_dot(t)  # deviation from the nominal, as the linear model's
        return out


class NonlinearBatch:
    """Steps a batch's copies, each on its structure's :class:`NonlinearSim` (``sims[variant[i]]``,
    whose state holds the copy), in one :class:`~scole_gym.physics.nonlinear.BatchedLawsonRK4`
    call: every copy from its own time ``k[i] dt``, on its maneuver ``m_idx[i]`` (its reference
    command and that command's breakpoints) with its feedback.

    Each copy takes the substeps its single environment takes (:meth:`LawsonRK4.step
    <scole_gym.physics.nonlinear.lawson.LawsonRK4.step>`); the copies a structure's simulator holds for
    the other structures are not stepped (nothing reads them; a reset sets them again)."""

    def __init__(self, sims):
        self.sims = list(sims)
        sim = self.sims[0]
        self.integ = BatchedLawsonRK4([s.integs[0] for s in self.sims])
        self.ref = None if sim.u0 is None else _BatchedReference([s.u0s for s in self.sims])
        self.bp = None
        if sim.u0 is not None:  # each maneuver's breakpoints, padded with inf
            bps = [np.sort(np.asarray(m.breakpoints, float)) for m in sim.mans]
            self.bp = np.full((len(bps), max(len(b) for b in bps)), np.inf)
            for j, b in enumerate(bps):
                self.bp[j, : len(b)] = b

    def set_maneuver(self, j):
        """Take up slot ``j``'s new maneuver (after each simulator's :meth:`NonlinearSim.set_maneuver`):
        its reference commands and breakpoints."""
        if self.ref is None:
            return
        for s, sim in enumerate(self.sims):
            self.ref.set(s, j, sim.u0s[j])
        b = np.sort(np.asarray(self.sims[0].mans[j].breakpoints, float))
        if len(b) > self.bp.shape[1]:
            self.bp = np.concatenate([self.bp, np.full((len(self.bp), len(b) - self.bp.shape[1]), np.inf)], axis=1)
        self.bp[j] = np.inf
        self.bp[j, : len(b)] = b

    def step(self, du, variant=None):
        """Advance every copy one control interval with the feedback ``du`` (n_envs, 5);
        ``variant`` (n_envs,): each copy's structure (an index of ``sims``; None: the first)."""
        sims, sim = self.sims, self.sims[0]
        t = sim.k * sim.dt
        m = sim.m_idx
        s_idx = None if (len(sims) == 1 or variant is None) else np.asarray(variant)
        if s_idx is None:
            x = sim.x
        else:
            x = np.empty_like(sim.x)
            sels = [(j, s_idx == j) for j in range(len(sims))]
            for j, sel in sels:
                x[sel] = sims[j].x[sel]
        if self.ref is None:
            u = du
        else:
            ref = self.ref.select(s_idx, m)

            def u(tt, rows):
                return ref(tt, rows) + (du if rows is None else du[rows])[:, None, :]

        xn = self.integ.step(t, x, u, s_idx, None if self.bp is None else self.bp[m])
        if s_idx is None:
            sim.x[...] = xn
        else:
            for j, sel in sels:
                sims[j].x[sel] = xn[sel]
        for s in sims:
            s.k += 1


class _BatchedReference:
    """The reference commands (:class:`~scole_gym.physics.model.ReferenceCommand`) of every
    structure and maneuver, ``u0s[s][m]``, evaluated for many copies at once as the single
    command's scalar path evaluates them."""

    def __init__(self, u0s):
        cmds = [list(row) for row in u0s]
        c0 = cmds[0][0]
        self.lab = c0.gravity_torque is not None
        self.Je = np.array([[c.Je for c in row] for row in cmds])  # (S, M, 3)
        self.gyro = np.array([[c.gyro for c in row] for row in cmds])
        self.T = np.array([[c.T for c in row] for row in cmds])  # (S, M)
        self.alpha = np.array([[c.alpha for c in row] for row in cmds])
        if self.lab:
            self.axis = np.array([[c.e3 for c in row] for row in cmds])
            self.angle = np.array([[c.maneuver.angle for c in row] for row in cmds])
            self.S0 = np.array([[c.S0 for c in row] for row in cmds])
            self.g = np.array(c0.g_I)

    def set(self, s, m, c):
        """Make ``c`` the command of structure ``s`` and maneuver ``m``."""
        self.Je[s, m], self.gyro[s, m], self.T[s, m], self.alpha[s, m] = c.Je, c.gyro, c.T, c.alpha
        if self.lab:
            self.axis[s, m], self.angle[s, m], self.S0[s, m] = c.e3, c.maneuver.angle, c.S0

    def select(self, s_idx, m_idx):
        """The commands of copies on the structures ``s_idx`` (None: the first) and maneuvers ``m_idx``:
        a callable ``(tt, rows) -> (len(rows), 5)`` for times tt (len(rows),), ``(len(rows), k, 5)``
        for tt (len(rows), k) (rows None: every copy)."""
        s = 0 if s_idx is None else s_idx
        P = {key: getattr(self, key)[s, m_idx] for key in ("Je", "gyro", "T", "alpha")}
        if self.lab:
            P.update({key: getattr(self, key)[s, m_idx] for key in ("axis", "angle", "S0")})
        return lambda tt, rows: self._eval(tt, P if rows is None else {k: v[rows] for k, v in P.items()})

    def _eval(self, t, P):
        """u0 (B, 5), or (B, k, 5) for times t (B, k)."""
        two = np.ndim(t) == 2
        t = t if two else t[:, None]
        col = lambda v: v[:, None]  # noqa: E731  (a copy's parameter against its times)
        vec = lambda v: v[:, None, :]  # noqa: E731
        T, alpha = col(P["T"]), col(P["alpha"])
        off = (t < 0.0) | (t >= T)
        first = t < T / 2
        td = np.where(off, 0.0, np.where(first, alpha * t, alpha * (T - t)))
        tdd = np.where(off, 0.0, np.where(first, alpha, -alpha))
        out = np.zeros(t.shape + (5,))
        out[..., :3] = tdd[..., None] * vec(P["Je"]) + (td * td)[..., None] * vec(P["gyro"])
        if self.lab:  # the weight's moment about B at the nominal attitude
            angle = col(P["angle"])
            th = np.where(t <= 0.0, 0.0, np.where(t < T / 2, 0.5 * alpha * t * t,
                                                  np.where(t < T, angle - 0.5 * alpha * (T - t) ** 2, angle)))
            c, s_ = np.cos(th)[..., None], np.sin(th)[..., None]
            g, e = self.g, P["axis"]
            eg = vec((e[:, 0] * g[0] + e[:, 1] * g[1] + e[:, 2] * g[2])[:, None])
            gxe = vec(np.stack([g[1] * e[:, 2] - g[2] * e[:, 1], g[2] * e[:, 0] - g[0] * e[:, 2],
                                g[0] * e[:, 1] - g[1] * e[:, 0]], 1))
            gb = g * c + gxe * s_ + vec(e) * eg * (1 - c)
            S0 = vec(P["S0"])
            out[..., 0] -= S0[..., 1] * gb[..., 2] - S0[..., 2] * gb[..., 1]
            out[..., 1] -= S0[..., 2] * gb[..., 0] - S0[..., 0] * gb[..., 2]
            out[..., 2] -= S0[..., 0] * gb[..., 1] - S0[..., 1] * gb[..., 0]
        return out if two else out[:, 0]


def _cross(a, b):
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _skew_batch(v):
    """skew(v) for each row of v (N, 3) -> (N, 3, 3)."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


def _quat_from_dcm(C):
    """Unit quaternion [w, x, y, z] of the body-to-inertial rotation C' (Shepperd's method)."""
    R = C.T
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)
