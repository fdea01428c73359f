"""Lower bounds on the slew time that every result is compared with (``docs/scole.md`` section 5).

Both are for the *same actuators* as the controller being judged:

* :func:`rigid_min_time`: the rigid-body time-optimal rest-to-rest time (the bang-bang eigen-axis
  time with the shuttle moments alone, a linear program on a rigid model otherwise);
* :func:`flexible_min_time`: the shortest horizon of whole control intervals for which bounded
  inputs bring *every* state, rigid and elastic, exactly to rest at the target on the discretized
  perturbation model (a linear-programming feasibility problem, HiGHS).

:func:`lower_bounds` gives both for an environment, cached.  They are exact bounds of their
*linear* models on the control grid, not of the nonlinear equations: :func:`open_loop_error`
flies a bound's command on the nonlinear equations (``python benchmarks/bounds_linearization.py``;
the numbers in ``docs/results/README.md``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.optimize as so

from .caching import fifo_get
from .envs.problem import ACTUATORS, DEFAULT_CONTROL_DT, problem_of
from .physics.maneuver import PRESETS, Maneuver
from .physics.perturbation import PerturbationModel
from .physics.rotation import rotvec_from_dcm, rotvec_to_dcm, skew

__all__ = [
    "ACTUATORS",
    "attitude_controllable",
    "cache_clear",
    "cache_info",
    "constrained_states",
    "flexible_feasible",
    "flexible_min_time",
    "lower_bounds",
    "nominal_initial_state",
    "open_loop_error",
    "rigid_min_time",
    "rotvec_from_dcm",
    "target_state",
]

#: the environments' default record beyond the bang-bang duration (s): the slew model's horizon
_EXTRA_TIME_S = {"orbit": 40.0, "lab": 15.0}
LINEARIZATIONS = ("slew", "target")

_CACHE: dict = {}
_CACHE_SIZE = 64
_STATS = {"hits": 0, "misses": 0}


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------
def cache_info():
    """{"hits", "misses", "size"} of the bounds cache (flexible LPs, rest models, lower_bounds)."""
    return {**_STATS, "size": len(_CACHE)}


def cache_clear():
    _CACHE.clear()
    _STATS["hits"] = _STATS["misses"] = 0


def _cached(key, build):
    # scole_gym.caching's FIFO, not functools.lru_cache: the key is normalized here (actuator
    # names to indices, zero offsets to None), and the value holds the model its id names
    _STATS["hits" if key in _CACHE else "misses"] += 1
    return fifo_get(_CACHE, key, build, _CACHE_SIZE)


def _model_key(model):
    # the model is kept alive by the cache entries (values hold it), so its id is not reused
    return (id(model), model.config, model.n_modes)


def _actuator_indices(actuators):
    if isinstance(actuators, str):
        if actuators not in ACTUATORS:
            raise ValueError(f"actuators={actuators!r} is not allowed; allowed: {list(ACTUATORS)} or indices into 0..4")
        return ACTUATORS[actuators]
    try:
        idx = tuple(sorted({int(i) for i in actuators}))
    except (TypeError, ValueError):
        raise ValueError(f"actuators must be one of {list(ACTUATORS)} or indices into 0..4, got {actuators!r}") from None
    if not idx or idx[0] < 0 or idx[-1] > 4:
        raise ValueError(f"actuator indices must be in 0..4, got {actuators!r}")
    return idx


def _actuator_name(idx):
    for name, val in ACTUATORS.items():
        if tuple(val) == tuple(idx):
            return name
    return str(tuple(idx))


def _resolve(model, maneuver_spec):
    if isinstance(maneuver_spec, Maneuver):
        return maneuver_spec
    return model.maneuver(maneuver_spec)


def _with_modes(model, n_modes):
    if n_modes is None or int(n_modes) == model.n_modes:
        return model
    from .physics import make_model

    fields = {f.name: getattr(model.params, f.name) for f in dataclasses.fields(model.params)}
    return make_model(model.config, n_modes=int(n_modes), **fields)


def _check_dt(dt):
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)) or not (
        math.isfinite(dt) and 0 < dt <= 1.0
    ):
        raise ValueError(f"dt must be a number in (0, 1] s, got {dt!r}")
    return float(dt)


def _steps(time_s, dt):
    """Whole control intervals covering ``time_s`` (a continuous time rounded up)."""
    return math.ceil(time_s / dt - 1e-9)


def target_state(maneuver, t, n_p):
    """The state "at rest at the target" in the perturbation coordinates about ``maneuver`` at t.

    x = [dphi, 0, -omega0(t), 0] with ``exp(-skew(dphi)) C0(t) = C_target`` (so that the attitude
    is the target's and the absolute rate is zero).  After the maneuver (t >= duration) it is 0.
    """
    n_x = 6 + 2 * n_p
    x = np.zeros(n_x)
    C_T = maneuver.dcm(maneuver.duration)
    x[:3] = -rotvec_from_dcm(C_T @ maneuver.dcm(t).T)
    x[3 + n_p : 6 + n_p] = -np.asarray(maneuver.omega(t))
    return x


class _RestAt:
    """A "maneuver" at rest at a fixed attitude C from t = 0 (duck-types Maneuver for the
    perturbation model): the reference for the rest-at-target linearization."""

    def __init__(self, C, name="rest-at-target"):
        self.C = np.asarray(C, float)
        self.name = name
        self.axis = np.array([1.0, 0.0, 0.0])
        self.angle = 0.0
        self.alpha = 1.0
        self.duration = 0.0
        self.breakpoints = np.array([0.0])

    def dcm(self, t):
        t = np.asarray(t, float)
        return np.broadcast_to(self.C, t.shape + (3, 3)).copy()

    def omega(self, t):
        return np.zeros(np.shape(t) + (3,))

    omega_dot = omega


def _zero_command(t):
    return np.zeros(np.shape(t) + (5,))


# ---------------------------------------------------------------------------------------------
# the LP machinery
# ---------------------------------------------------------------------------------------------
class _LinearProblem:
    """x[k+1] = Phi[k] x + Gamma[k] u + c[k] (arrays of length >= N), x0, the target x_N(N)."""

    def __init__(self, Phi, Gamma, c, x0, target, u_max, act, rows=None, path=None):
        self.Phi, self.Gamma, self.c = Phi, Gamma, c
        self.x0 = np.asarray(x0, float)
        self.target = target  # N -> required x_N
        self.u_max = np.asarray(u_max, float)
        self.act = list(act)
        self.n_x = Phi.shape[1]
        #: the constrained entries of x_N (the others are free: modes above the Nyquist frequency)
        self.rows = np.arange(self.n_x) if rows is None else np.asarray(rows, dtype=np.int64)
        #: None, or (E (m, n_x), limit (m,)): |E x_k| <= limit at every step k < N (the path
        #: constraint of :func:`flexible_min_time`'s ``path_limit``)
        self.path = path
        self.dt = None  # for the spacing of the path's constraint rows (set by its builder)
        self._path_cache = {}
        self._path_active = set()  # the steps constrained so far (a good start at another N)

    def _path_rows(self, k):
        """(R, f) with E x_k = f + R @ u[:k] (u raveled row-major), cached per step k."""
        if k not in self._path_cache:
            E = self.path[0]
            na = len(self.act)
            R = np.empty((E.shape[0], k, na))
            L = E
            f = np.zeros(E.shape[0])
            for j in range(k - 1, -1, -1):
                R[:, j, :] = L @ self.Gamma[j][:, self.act]
                f += L @ self.c[j]
                L = L @ self.Phi[j]
            self._path_cache[k] = (R.reshape(E.shape[0], k * na), f + L @ self.x0)
        return self._path_cache[k]

    def _path_system(self, N, lim, ks):
        """The path constraint at the steps ``ks`` (< N) in v = u / limit: (A_ub, b_ub) with
        A_ub v <= b_ub, each row scaled to a unit maximum; (None, None) for no steps."""
        if not ks:
            return None, None
        rows, rhs = [], []
        for k in sorted(ks):
            R, f = self._path_rows(k)
            A = np.zeros((R.shape[0], len(lim)))
            A[:, : R.shape[1]] = R * lim[None, : R.shape[1]]
            rows += [A, -A]
            rhs += [self.path[1] - f, self.path[1] + f]
        A, b = np.vstack(rows), np.concatenate(rhs)
        s = np.abs(A).max(axis=1)
        s = np.where(s > 0, s, 1.0)
        return A / s[:, None], b / s

    def path_excess(self, u):
        """max over the steps k < N of |E x_k| / limit - 1 (<= 0: the path is within its limit)
        and the steps in order of decreasing excess, for the command u (N, 5)."""
        E, limit = self.path
        xs = self.simulate(u)[1:-1]
        exc = (np.abs(xs @ E.T) / limit).max(axis=1) - 1.0
        order = np.argsort(-exc)
        return (float(exc[order[0]]) if len(exc) else -1.0), order + 1, exc[order]

    def _with_path(self, N, lim, lp):
        """Run ``lp(A_ub, b_ub) -> (ok, u, info)`` adding the steps where the path leaves its
        limit as constraints until it stays within it (to ``PATH_TOLERANCE`` of the limit):
        constraint generation, since only a few steps of the path are ever active."""
        if self.path is None or N < 2:
            return lp(None, None)
        ks = {k for k in self._path_active if k < N}
        while True:
            ok, u, info = lp(*self._path_system(N, lim, ks))
            if not ok:
                return ok, u, info
            exc, order, vals = self.path_excess(u)
            if exc <= PATH_TOLERANCE:
                self._path_active |= ks
                return ok, u, info
            # the worst steps, a few per round, at least a quarter second apart
            gap = max(1, int(round(PATH_CHECK_INTERVAL_S / self.dt))) if self.dt else 1
            new = []
            for k, e in zip(order.tolist(), vals.tolist()):
                if e <= PATH_TOLERANCE or len(new) >= 16:
                    break
                if k not in ks and all(abs(k - j) >= gap for j in new):
                    new.append(k)
            if not new:  # (numerically stuck: the violated steps are constrained already)
                return ok, u, info
            ks |= set(new)

    @property
    def max_steps(self):
        return len(self.Phi)

    def reach(self, N):
        """(G, free): x_N = free + G @ u (u the (N, n_act) inputs, raveled row-major)."""
        n_x, na = self.n_x, len(self.act)
        G = np.empty((n_x, N, na))
        P = np.eye(n_x)
        aff = np.zeros(n_x)
        for k in range(N - 1, -1, -1):
            G[:, k, :] = P @ self.Gamma[k][:, self.act]
            aff += P @ self.c[k]
            P = P @ self.Phi[k]
        return G.reshape(n_x, N * na), P @ self.x0 + aff

    def _scaled_system(self, N, limit):
        """The terminal equalities at horizon N >= 1 in v = u / limit (|v| <= 1), each row scaled
        to a unit maximum: (A_s, r_s, lim) with A_s v = r_s, lim the limits per column."""
        G, free = self.reach(N)
        rows = self.rows
        lim = np.tile(np.asarray(limit, float)[self.act], N)
        A = G[rows] * lim[None, :]
        rhs = (self.target(N) - free)[rows]
        s = np.abs(A).max(axis=1)
        s = np.where(s > 0, s, 1.0)
        return A / s[:, None], rhs / s, lim

    def _command(self, v, lim, N):
        u = np.zeros((N, 5))
        u[:, self.act] = (v * lim).reshape(N, len(self.act))
        return u

    def solve(self, N, limit):
        """Feasibility LP at horizon N with |u_i| <= limit_i: (feasible, u (N, 5) or None, info)."""
        N = int(N)
        rows = self.rows
        if N == 0:
            res = self.target(N)[rows] - self.x0[rows]
            ok = bool(np.all(np.abs(res) <= 1e-12 * (1.0 + np.abs(self.x0[rows]))))
            return ok, (np.zeros((0, 5)) if ok else None), {"status": 0 if ok else 2}
        A_s, r_s, lim = self._scaled_system(N, limit)

        def lp(A_ub, b_ub):
            # (dense path rows: the interior-point method is many times faster than the simplex)
            out = so.linprog(np.zeros(A_s.shape[1]), A_ub=A_ub, b_ub=b_ub, A_eq=A_s, b_eq=r_s, bounds=(-1.0, 1.0),
                             method="highs" if A_ub is None else "highs-ipm")
            info = {"status": int(out.status), "message": str(out.message)}
            if out.status != 0:
                return False, None, info
            v = np.clip(out.x, -1.0, 1.0)
            # polish: remove the LP's equality residual (its feasibility tolerance) with a
            # least-squares step on the inputs strictly inside their bounds, if it keeps them
            # inside (and the constrained path steps within their limits)
            inner = np.abs(v) < 1.0 - 1e-9
            if inner.any():
                d = np.linalg.lstsq(A_s[:, inner], r_s - A_s @ v, rcond=None)[0]
                w = v.copy()
                w[inner] += d
                path_ok = A_ub is None or np.all(A_ub @ w <= b_ub + 1e-7)
                if path_ok and np.all(np.abs(w) <= 1.0) and np.linalg.norm(r_s - A_s @ w) <= np.linalg.norm(r_s - A_s @ v):
                    v = w
            return True, self._command(v, lim, N), info

        return self._with_path(N, lim, lp)

    def solve_near(self, N, limit, u_prev):
        """The LP at horizon N >= 1 with the command nearest ``u_prev`` (N, 5) in the 1-norm of
        the inputs over their limits, instead of any feasible one, so that a small change of the
        target changes the command a little: min sum t, A v = r, |v - v_prev| <= t, |v| <= 1.
        Returns (feasible, u (N, 5) or None)."""
        import scipy.sparse as sp

        N = int(N)
        A_s, r_s, lim = self._scaled_system(N, limit)
        n = A_s.shape[1]
        v0 = np.clip(np.asarray(u_prev, float)[:N][:, self.act].ravel() / lim, -1.0, 1.0)
        eye = sp.identity(n, format="csr")
        near = sp.vstack([sp.hstack([eye, -eye]), sp.hstack([-eye, -eye])], format="csr")
        A_eq = sp.hstack([sp.csr_matrix(A_s), sp.csr_matrix((A_s.shape[0], n))], format="csr")

        def lp(P_ub, p_ub):
            A_ub, b_ub = near, np.concatenate([v0, -v0])
            if P_ub is not None:
                A_ub = sp.vstack([A_ub, sp.hstack([sp.csr_matrix(P_ub), sp.csr_matrix((P_ub.shape[0], n))])], format="csr")
                b_ub = np.concatenate([b_ub, p_ub])
            out = so.linprog(np.concatenate([np.zeros(n), np.ones(n)]), A_ub=A_ub, b_ub=b_ub,
                             A_eq=A_eq, b_eq=r_s, bounds=[(-1.0, 1.0)] * n + [(0.0, None)] * n,
                             method="highs" if P_ub is None else "highs-ipm")
            if out.status != 0:
                return False, None, {"status": int(out.status)}
            return True, self._command(np.clip(out.x[:n], -1.0, 1.0), lim, N), {"status": 0}

        ok, u, _ = self._with_path(N, lim, lp)
        return ok, u

    def solve_trust(self, N, limit, u_prev, radius, weight, x_scale):
        """One convex subproblem of successive convexification (``baselines.scvx``): the command
        at horizon N nearest ``u_prev`` (1-norm of the inputs over their limits) within the trust
        region |v - v_prev| <= ``radius`` (max norm), with a virtual control s on the terminal
        condition, ``A v + s = r``, penalized by ``weight`` per observation-scale unit
        (``x_scale``) of the 1-norm of s, so that the LP is always feasible:
        min sum t + weight sum |s|, |v - v_prev| <= t.  Returns (solved, u (N, 5) or None,
        sum |s| in observation-scale units: the terminal miss the linear model predicts)."""
        import scipy.sparse as sp

        N = int(N)
        A_s, r_s, lim = self._scaled_system(N, limit)
        G, _ = self.reach(N)
        row_max = np.abs(G[self.rows] * lim[None, :]).max(axis=1)
        row_max = np.where(row_max > 0, row_max, 1.0)
        # the slack of scaled row i in observation-scale units: A_s v + (x_scale_i / s_i) s = r_s
        sl = np.asarray(x_scale, float)[self.rows] / row_max
        n, m = A_s.shape[1], A_s.shape[0]
        v0 = np.clip(np.asarray(u_prev, float)[:N][:, self.act].ravel() / lim, -1.0, 1.0)
        eye = sp.identity(n, format="csr")
        near = sp.vstack([sp.hstack([eye, -eye]), sp.hstack([-eye, -eye])], format="csr")
        near = sp.hstack([near, sp.csr_matrix((2 * n, 2 * m))], format="csr")
        D = sp.diags(sl)
        A_eq = sp.hstack([sp.csr_matrix(A_s), sp.csr_matrix((m, n)), D, -D], format="csr")
        bounds = ([(max(-1.0, a - radius), min(1.0, a + radius)) for a in v0] + [(0.0, None)] * n + [(0.0, None)] * (2 * m))
        cost = np.concatenate([np.zeros(n), np.ones(n), np.full(2 * m, float(weight))])

        def lp(P_ub, p_ub):
            A_ub, b_ub = near, np.concatenate([v0, -v0])
            if P_ub is not None:
                A_ub = sp.vstack([A_ub, sp.hstack([sp.csr_matrix(P_ub), sp.csr_matrix((P_ub.shape[0], n + 2 * m))])], format="csr")
                b_ub = np.concatenate([b_ub, p_ub])
            out = so.linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=r_s, bounds=bounds, method="highs")
            if out.status != 0:
                return False, None, {"status": int(out.status)}
            s = out.x[2 * n :]
            return True, self._command(np.clip(out.x[:n], -1.0, 1.0), lim, N), {"slack": float(np.sum(s))}

        ok, u, info = self._with_path(N, lim, lp)
        return ok, u, (info.get("slack", math.inf) if ok else math.inf)

    def simulate(self, u):
        x = [self.x0]
        for k in range(len(u)):
            x.append(self.Phi[k] @ x[-1] + self.Gamma[k] @ u[k] + self.c[k])
        return np.array(x)


def _first_feasible(problem, limit, start, fine_until, sol=None):
    """Smallest feasible N in [0, problem.max_steps], searched from ``start`` without assuming
    that feasibility is monotone in N over the whole range.

    Upward from ``start`` (downward first if ``start`` is already feasible) in steps of 1/16 of
    N below ``fine_until`` and doubling beyond it (``fine_until=0``: a plain bisection, doubling
    up or straight down to 0 first), to the first feasible N; then bisected within
    that last bracket, where feasibility is assumed monotone and checked at the answer (feasible
    at N, infeasible at N - 1).  A plain bisection from a guess above the answer can miss it (the
    laboratory pitch90 is feasible at 13.26 s and not at its 27.2 s bang-bang time).  ``sol``
    caches the LPs solved (N -> (feasible, u, info)).  Returns (N or None, u, info at N, info at
    N - 1).
    """
    n_max = problem.max_steps
    sol = {} if sol is None else sol

    def solve(n):
        if n not in sol:
            sol[n] = problem.solve(n, limit)
        return sol[n]

    def step(n):
        return max(1, -(-n // 16)) if n < fine_until else max(1, n)

    cand = min(max(0, int(start)), n_max)
    if solve(cand)[0]:
        lo, hi = -1, cand
        while hi > 0:
            c = max(0, hi - step(hi))
            if solve(c)[0]:
                hi = c
            else:
                lo = c
                break
    else:
        lo = cand
        while True:
            if lo >= n_max:
                info = sol[lo][2]
                return None, None, info, info
            c = min(n_max, lo + step(lo))
            if solve(c)[0]:
                hi = c
                break
            lo = c
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if solve(mid)[0]:
            hi = mid
        else:
            lo = mid
    below = solve(hi - 1) if hi >= 1 else (False, None, {"status": 2})
    return hi, sol[hi][1], sol[hi][2], below[2]


# ---------------------------------------------------------------------------------------------
# rigid bound
# ---------------------------------------------------------------------------------------------
def _lever_arm(model):
    """The reflector c.m. relative to the point the rigid body turns about (c.m. / ball joint)."""
    dyn = model.dynamics
    return dyn.refl_pos - dyn.S0 / dyn.m if model.config == "orbit" else dyn.refl_pos


def attitude_controllable(model, actuators):
    """Whether the actuators give moments about every axis (rank 3 of the rigid moment map
    [I | skew(r)[:, :2]]).  The reflector forces alone give none about the lever arm r (close to
    the LOS): the attitude of the free rigid body is then not controllable at rest, and a finite
    N comes from couplings that are weak or artifacts of the linearization -- in orbit the slew
    linearization's gyroscopic coupling with the (not flown) nominal rate, or the slow
    gravity-gradient variation; in the laboratory the weight's moment.  Treat such a number with
    caution."""
    act = list(_actuator_indices(actuators))
    B_u = np.concatenate([np.eye(3), skew(_lever_arm(model))[:, :2]], axis=1)[:, act]
    sv = np.linalg.svd(B_u / np.abs(B_u).max(), compute_uv=False)
    return bool(len(sv) >= 3 and sv[2] > 1e-9 * sv[0])


def _rigid_problem(model, maneuver, act, dt, n_steps):
    """Rigid rest-to-rest model about rest at the target, exact zero-order-hold discretization.

    State [phi (3), omega (3)]: phi the attitude error relative to the target (body axes), omega
    the body rate.  ``J omega' = M + r x F + tau_g(C)``: J the rigid inertia of the undeformed
    structure (about the system c.m. in orbit, about the ball joint B in the laboratory), r the
    reflector c.m. relative to that point, F = [Fx, Fy, 0]; tau_g the moment of the weight in the
    laboratory, linearized about the target attitude (affine: its value there plus its gradient).
    Linearizations: phi' = omega (exact for a rotation about a fixed axis, such as the eigen-axis
    slew); the gyroscopic term omega x J omega (second order in the rate) is dropped, and so is the
    orbit's gravity-gradient torque (~1e-3 of the shuttle moment limits).
    """
    import scipy.linalg as sla

    dyn = model.dynamics
    J = dyn.rigid_inertia
    r = _lever_arm(model)  # the lab positions are relative to B, the pivot
    B_u = np.concatenate([np.eye(3), skew(r)[:, :2]], axis=1)
    C_T = maneuver.dcm(maneuver.duration)
    tau = np.asarray(dyn.rigid_gravity_torque(C_T), float)
    K_g = np.zeros((3, 3))
    h = 1e-6
    for j in range(3):  # gradient of the weight's moment wrt the attitude error (exp(-skew) convention)
        e = np.zeros(3)
        e[j] = h
        K_g[:, j] = (dyn.rigid_gravity_torque(rotvec_to_dcm(e) @ C_T) - dyn.rigid_gravity_torque(rotvec_to_dcm(-e) @ C_T)) / (2 * h)
    Jinv = np.linalg.inv(J)
    n = 6 + 5 + 1
    Aug = np.zeros((n, n))
    Aug[0:3, 3:6] = np.eye(3)
    Aug[3:6, 0:3] = Jinv @ K_g
    Aug[3:6, 6:11] = Jinv @ B_u
    Aug[3:6, 11] = Jinv @ tau
    E = sla.expm(Aug * dt)
    Phi = np.broadcast_to(E[:6, :6], (n_steps, 6, 6))
    Gamma = np.broadcast_to(E[:6, 6:11], (n_steps, 6, 5))
    c = np.broadcast_to(E[:6, 11], (n_steps, 6))
    x0 = np.zeros(6)
    x0[:3] = -rotvec_from_dcm(maneuver.dcm(0.0) @ C_T.T)
    return _LinearProblem(Phi, Gamma, c, x0, lambda N: np.zeros(6), model.u_max, act)


def rigid_min_time(model, maneuver_spec="roll20", actuators="shuttle", dt=None, method="auto"):
    """Rigid-body time-optimal rest-to-rest time (s) for ``actuators``.

    Args:
        model: a :class:`~scole_gym.physics.SCOLEModel`.
        maneuver_spec: ``"roll20"``, ``"pitch90"``, ``"hold"``, ``(axis, angle_deg)`` or a Maneuver.
        actuators: ``"shuttle"``, ``"both"``, ``"reflector"`` or indices into [Mx, My, Mz, Fx, Fy].
        dt: control interval.  None: continuous time for the bang-bang (the LP then uses the
            config's default control interval); given: whole intervals (the time rounded up).
        method: ``"auto"`` (bang-bang for the shuttle moments alone, LP otherwise),
            ``"bang-bang"`` (the eigen-axis minimum with the full nonlinear rigid dynamics; needs
            the shuttle moments) or ``"lp"`` (the shortest horizon of the rigid linear model of
            :func:`_rigid_problem`, an unconstrained-path minimum bisected from the bang-bang
            time; ``inf`` if the actuators cannot do the maneuver).
    """
    man = _resolve(model, maneuver_spec)
    act = _actuator_indices(actuators)
    if method not in ("auto", "bang-bang", "lp"):
        raise ValueError(f"method={method!r} is not allowed; allowed: ['auto', 'bang-bang', 'lp']")
    if dt is not None:
        dt = _check_dt(dt)
    if man.angle == 0.0:
        return 0.0
    if method == "auto":
        method = "bang-bang" if tuple(act) == ACTUATORS["shuttle"] else "lp"
    if method == "bang-bang":
        if not set(ACTUATORS["shuttle"]) <= set(act):
            raise ValueError(f"the bang-bang rigid time needs the shuttle moments; actuators={actuators!r}")
        T = man.duration
        return T if dt is None else _steps(T, dt) * dt
    dt_lp = DEFAULT_CONTROL_DT[model.config] if dt is None else dt
    key = ("rigid", _model_key(model), man.name, tuple(man.axis), man.angle, man.alpha, tuple(act), dt_lp)

    def build():
        T = model.maneuver((man.axis, math.degrees(man.angle))).duration
        n_max = max(4 * _steps(T, dt_lp), 20)
        prob = _rigid_problem(model, man, act, dt_lp, n_max)
        # feasibility of the rigid LP is monotone in N: a bisection from the bang-bang time
        N, _, _, _ = _first_feasible(prob, model.u_max, _steps(T, dt_lp), fine_until=0)
        return (model, math.inf if N is None else N * dt_lp)

    return _cached(key, build)[1]


# ---------------------------------------------------------------------------------------------
# flexible bound
# ---------------------------------------------------------------------------------------------
def _slew_horizon(model, maneuver, dt):
    """The environments' default record (and so their cached perturbation model's horizon)."""
    return math.ceil(maneuver.duration + _EXTRA_TIME_S[model.config]) + dt


def constrained_states(model, dt, max_mode_hz=None):
    """Indices of the states the flexible bound brings to rest: all but the modal coordinates and
    rates of the elastic modes above ``max_mode_hz`` (default the Nyquist frequency 1 / (2 dt)).

    A zero-order-held command at interval dt cannot steer a mode above the Nyquist frequency
    independently of its alias below it, and one whose period divides dt not at all (the held
    input integrates to zero over whole periods): the laboratory article's 10-mode model has
    such modes at dt = 0.02 s, which made "every state exactly at rest" infeasible at any horizon
    while the LQR settles the slew in 3 s.  Those modes are left free (and reported by the
    bound's ``free_modes``); the orbit models at their default intervals have none.
    """
    n, n_p = model.n_modes, model.dynamics.n_p
    n_x = 6 + 2 * n_p
    f_max = 0.5 / dt if max_mode_hz is None else float(max_mode_hz)
    free = np.flatnonzero(np.asarray(model.modal_frequencies_hz[:n]) > f_max)
    drop = set((3 + free).tolist()) | set((6 + n_p + free).tolist())
    return np.array([i for i in range(n_x) if i not in drop], dtype=np.int64), free


#: the path constraint of :func:`flexible_min_time` (``path_limit``): the least spacing (s) of
#: the steps constrained in one round of its constraint generation, and the excess over the
#: limit (relative) accepted at the other steps
PATH_CHECK_INTERVAL_S = 0.25
PATH_TOLERANCE = 0.02


def _check_path_limit(path_limit):
    if path_limit is None:
        return None
    if isinstance(path_limit, bool) or not isinstance(path_limit, (int, float, np.integer, np.floating)) or not (
        math.isfinite(path_limit) and path_limit > 0
    ):
        raise ValueError(f"path_limit must be None or a finite angle > 0 (rad), got {path_limit!r}")
    return float(path_limit)


def _path_constraint(maneuver, n_x, dt, path_limit):
    """(E, limit) of the LP's path constraint: E takes the state to the two attitude
    components perpendicular to the slew axis (the deviation from the eigen-axis path, in either
    linearization's coordinates: both rotate about that fixed axis)."""
    if path_limit is None:
        return None
    a = np.asarray(maneuver.axis, float)
    a = a / np.linalg.norm(a)
    basis = np.linalg.svd(np.eye(3) - np.outer(a, a))[0][:, :2]  # orthonormal, perpendicular to a
    E = np.zeros((2, n_x))
    E[:, :3] = basis.T
    return E, np.full(2, path_limit)


def _flexible_problem(model, maneuver, act, dt, x0, linearization, horizon, max_mode_hz=None, path_limit=None):
    n_p = model.dynamics.n_p
    n_x = 6 + 2 * n_p
    rows, _ = constrained_states(model, dt, max_mode_hz)
    x0 = np.zeros(n_x) if x0 is None else np.asarray(x0, float)
    if x0.shape != (n_x,):
        raise ValueError(f"x0 must have shape ({n_x},), got {x0.shape}")
    path = _path_constraint(maneuver, n_x, dt, path_limit)
    if linearization == "slew":
        pm = model.perturbation(maneuver, dt, horizon, feedforward=False)
        prob = _LinearProblem(pm.Phi, pm.Gamma, pm.c, x0, lambda N: target_state(maneuver, N * dt, n_p), model.u_max, act, rows,
                              path)
        prob.dt = dt
        return prob, pm
    C_T = maneuver.dcm(maneuver.duration)
    key = ("rest-model", _model_key(model), tuple(np.round(C_T, 15).ravel()), dt, horizon)

    def build():
        rest = _RestAt(C_T)
        # one Magnus substep per interval: at rest the coefficients vary only with the orbit (2 n t)
        return (model, PerturbationModel(model.dynamics, rest, _zero_command, dt, horizon, n_substeps=1, feedforward=False))

    pm = _cached(key, build)[1]
    # the initial state (perturbation coordinates about the maneuver at t = 0) relative to the target
    xr = x0.copy()
    C = rotvec_to_dcm(x0[:3]) @ maneuver.dcm(0.0)
    xr[:3] = -rotvec_from_dcm(C @ C_T.T)
    xr[3 + n_p : 6 + n_p] = x0[3 + n_p : 6 + n_p] + maneuver.omega(0.0)
    prob = _LinearProblem(pm.Phi, pm.Gamma, pm.c, xr, lambda N: np.zeros(n_x), model.u_max, act, rows, path)
    prob.dt = dt
    return prob, pm


def _default_horizon(model, man, dt, linearization, horizon):
    if horizon is not None:
        return float(horizon)
    if linearization == "slew":
        return _slew_horizon(model, man, dt)
    return max(1.5 * man.duration, man.duration + 5.0, 10.0 * dt)


def flexible_feasible(model, maneuver_spec, actuators, dt, n_steps, *, margin=1.0, linearization="slew", x0=None, horizon=None,
                      max_mode_hz=None):
    """The LP of :func:`flexible_min_time` at one horizon: (feasible, command (N, 5) or None).

    For checking a bound (``flexible_feasible(..., result["infeasible_at"])`` is False) or for a
    command of a chosen length.  The discretization's horizon must cover ``n_steps``.
    """
    man = _resolve(model, maneuver_spec)
    act = _actuator_indices(actuators)
    dt = _check_dt(dt)
    if linearization not in LINEARIZATIONS:
        raise ValueError(f"linearization={linearization!r} is not allowed; allowed: {list(LINEARIZATIONS)}")
    horizon = _default_horizon(model, man, dt, linearization, horizon)
    horizon = max(horizon, (int(n_steps) + 1) * dt)
    prob, _ = _flexible_problem(model, man, act, dt, x0, linearization, horizon, max_mode_hz)
    ok, u, _ = prob.solve(int(n_steps), margin * model.u_max)
    return ok, u


def flexible_min_time(
    model,
    maneuver_spec="roll20",
    actuators="both",
    dt=0.05,
    n_modes=None,
    return_command=False,
    *,
    margin=1.0,
    linearization="slew",
    x0=None,
    horizon=None,
    max_mode_hz=None,
    target_offset=None,
    path_limit=None,
):
    """Flexible time-optimal rest-to-rest time of the discretized perturbation model.

    The shortest horizon N (control intervals of ``dt``, zero-order-held inputs with ``|u_i| <=
    margin * u_max_i`` on ``actuators``) that brings every state exactly to rest at the target: an
    LP feasibility problem (HiGHS), checked feasible at N and infeasible at N - 1.  Args: ``model``
    (a :class:`~scole_gym.physics.SCOLEModel`), ``maneuver_spec`` (preset, ``(axis, angle_deg)`` or
    a Maneuver), ``actuators`` (``"both"``, ``"shuttle"``, ``"reflector"`` or indices), ``dt`` (s),
    ``n_modes`` (None: the model's), ``return_command``, ``margin`` (1 for the bound), ``x0``,
    ``target_offset``, ``path_limit`` (rad), ``max_mode_hz``, ``horizon`` (s), ``linearization``
    (``"slew"`` or ``"target"``); what each does: ``docs/scole.md`` section 5.

    Returns a dict: ``min_time_s`` (N dt, or ``inf``), ``n_steps``, ``feasible_at``, ``infeasible_at``,
    the options used, ``attitude_controllable``, ``residual``, ``lp_status`` and, with ``return_command``,
    ``command`` (N, 5; N m / N), ``states`` (N + 1, n_x) and ``target`` (the required x_N).
    """
    model = _with_modes(model, n_modes)
    man = _resolve(model, maneuver_spec)
    act = _actuator_indices(actuators)
    dt = _check_dt(dt)
    if linearization not in LINEARIZATIONS:
        raise ValueError(f"linearization={linearization!r} is not allowed; allowed: {list(LINEARIZATIONS)}")
    if not (isinstance(margin, (int, float, np.floating)) and 0.0 < margin <= 1.0):
        raise ValueError(f"margin must be in (0, 1], got {margin!r}")
    horizon = _default_horizon(model, man, dt, linearization, horizon)
    if x0 is not None and not np.any(x0):
        x0 = None  # rest at the initial attitude: the default (one cache entry)
    x0_key = None if x0 is None else tuple(np.asarray(x0, float).ravel().tolist())
    rows, free_modes = constrained_states(model, dt, max_mode_hz)
    if target_offset is not None and not np.any(target_offset):
        target_offset = None
    off_key = None if target_offset is None else tuple(np.asarray(target_offset, float).ravel().tolist())
    path_limit = _check_path_limit(path_limit)
    key = ("flexible", _model_key(model), man.name, tuple(man.axis), man.angle, man.alpha, tuple(act), dt,
           float(margin), linearization, x0_key, horizon, tuple(rows.tolist()), off_key, path_limit)

    def build():
        return (model, _solve_flexible(model, man, act, dt, margin, linearization, x0, horizon, max_mode_hz,
                                       target_offset, path_limit, rows, free_modes))

    res = dict(_cached(key, build)[1])
    if not return_command:
        for k in ("command", "states", "target"):
            res.pop(k, None)
    else:
        for k in ("command", "states", "target"):
            if k in res:
                res[k] = res[k].copy()
    return res


def _flexible_search_start(model, man, act, dt, margin, linearization, x0, horizon, max_mode_hz, target_offset,
                           path_limit):
    """The first horizon N :func:`flexible_min_time` tries: a little below the rigid bound of the
    same actuators (the flexible one may undercut it by an interval: the discretization), at the
    bang-bang time without one (the reflector forces alone), or, with a path limit, the free LP's
    N (a lower bound of the constrained one)."""
    rigid = rigid_min_time(model, man, act, dt) if attitude_controllable(model, act) else math.inf
    start = int(0.9 * rigid / dt) if math.isfinite(rigid) else max(1, _steps(man.duration, dt))
    if path_limit is not None:
        free = flexible_min_time(model, man, act, dt, margin=margin, linearization=linearization, x0=x0,
                                 horizon=horizon, max_mode_hz=max_mode_hz, target_offset=target_offset)
        if free["n_steps"] is not None:
            start = free["n_steps"]
    return start


def _solve_flexible(model, man, act, dt, margin, linearization, x0, horizon, max_mode_hz, target_offset,
                    path_limit, rows, free_modes):
    """:func:`flexible_min_time`'s result dict (with ``command``, ``states`` and ``target`` where
    feasible), the horizon doubled while the LP is infeasible over it."""
    h = horizon
    start = _flexible_search_start(model, man, act, dt, margin, linearization, x0, horizon, max_mode_hz,
                                   target_offset, path_limit)
    fine_until = 2 * max(start, 1)
    sol = {}
    while True:
        prob, _ = _flexible_problem(model, man, act, dt, x0, linearization, h, max_mode_hz, path_limit)
        if target_offset is not None:
            off = np.asarray(target_offset, float)
            prob.target = lambda M, t0=prob.target, off=off: t0(M) + off
        # (a longer horizon leaves the first steps' model as it was: the LPs solved stay valid)
        N, u, info_n, info_below = _first_feasible(prob, margin * model.u_max, start, fine_until, sol)
        # infeasible over the whole horizon: extend it while it is shorter than 4 bang-bang
        # times (beyond that, the actuators cannot do it: e.g. the reflector forces alone)
        if N is not None or h >= max(4.0 * man.duration, 20.0):
            break
        start = prob.max_steps
        h = 2.0 * h
    out = {
        "min_time_s": math.inf if N is None else N * dt,
        "n_steps": N,
        "feasible_at": N,
        "infeasible_at": None if N is None else N - 1,
        "dt": dt,
        "actuators": tuple(act),
        "margin": float(margin),
        "linearization": linearization,
        "n_modes": model.n_modes,
        "lp_status": (info_n.get("status"), info_below.get("status")),
        "attitude_controllable": attitude_controllable(model, act),
        "free_modes": tuple(int(i) for i in free_modes),
        "path_limit": path_limit,
    }
    if N is not None:
        xs = prob.simulate(u)
        tgt = prob.target(N)
        out["residual"] = float(np.max(np.abs(xs[-1] - tgt)[rows]))
        out["command"] = u
        out["states"] = xs
        out["target"] = tgt
    else:
        out["residual"] = math.nan
    return out


# ---------------------------------------------------------------------------------------------
# environment helper
# ---------------------------------------------------------------------------------------------
def nominal_initial_state(env):
    """The initial state of an env (possibly wrapped), its task or its problem, without
    randomization (0, or the hold's initial ringing): ``SlewProblem.initial_state()``."""
    return problem_of(env).initial_state()


def lower_bounds(env, linearization="slew"):
    """Both lower bounds for an environment (possibly wrapped): its actuators, control interval,
    maneuver, nominal model and nominal initial state.

    Returns a dict (a copy of a cached one):

    * ``rigid_min_time_s``: :func:`rigid_min_time` for the env's actuators on its control grid;
    * ``rigid_min_time_shuttle_s``: the shuttle-only (bang-bang) rigid time on the control grid,
      ``rigid_min_time_shuttle_continuous_s`` the same in continuous time;
    * ``flexible_min_time_s``: :func:`flexible_min_time` for the env's actuators and interval
      (``inf`` when those actuators cannot bring every state to rest), ``flexible_n_steps``;
    * ``attitude_controllable`` (False for ``actuators="reflector"``: see
      :func:`attitude_controllable`; the flexible number is then not a physical bound);
    * ``dt``, ``actuators``, ``n_modes``, ``maneuver``, ``linearization``.
    """
    problem = problem_of(env)
    model = problem.nominal_model
    man = problem.target_maneuver
    spec = man.name if man.name in PRESETS else None
    act = tuple(int(i) for i in problem.act_idx)
    dt = float(problem.dt)
    x0 = problem.initial_state()
    horizon = float(problem.max_time_s) + dt
    key = ("lower_bounds", _model_key(model), man.name, tuple(man.axis), man.angle, act, dt,
           tuple(x0.tolist()), horizon, linearization)

    def build():
        ref = man  # the bang-bang slew to the target (the env's own maneuver unless its reference is custom)
        flex = flexible_min_time(model, ref, act, dt, x0=x0, horizon=horizon if linearization == "slew" else None,
                                 linearization=linearization)
        shuttle_cont = rigid_min_time(model, ref, "shuttle")
        out = {
            "rigid_min_time_s": rigid_min_time(model, ref, act, dt=dt),
            "rigid_min_time_shuttle_s": _steps(shuttle_cont, dt) * dt,
            "rigid_min_time_shuttle_continuous_s": shuttle_cont,
            "flexible_min_time_s": flex["min_time_s"],
            "flexible_n_steps": flex["n_steps"],
            "attitude_controllable": flex["attitude_controllable"],
            "dt": dt,
            "actuators": _actuator_name(act),
            "n_modes": model.n_modes,
            "maneuver": spec if isinstance(spec, str) else (tuple(man.axis.tolist()), math.degrees(man.angle)),
            "linearization": linearization,
        }
        return (model, out)

    return dict(_cached(key, build)[1])


# ---------------------------------------------------------------------------------------------
# linearization error of the bound's command
# ---------------------------------------------------------------------------------------------
def open_loop_error(model, maneuver_spec, result, coast_s=10.0, n_substeps=2):
    """Fly the LP command of a :func:`flexible_min_time` result (``return_command=True``) open
    loop on the *nonlinear* equations, from the same initial state, then coast (zero command)
    for ``coast_s``; returns the pointing error at the end of the command, the largest one during
    the coast, and the attitude-error and rate norms at the end of the command.

    This is the linearization error of the bound: on its own linear model the command ends
    exactly at rest at the target (``result["residual"]``).
    """
    from .physics.rotation import dcm

    if "command" not in result:
        raise ValueError("open_loop_error needs a flexible_min_time result with return_command=True")
    man = _resolve(model, maneuver_spec)
    dyn = model.dynamics
    dt = float(result["dt"])
    u = result["command"]
    n_p = dyn.n_p
    x0 = result["states"][0] if result["linearization"] == "slew" else None
    X = dyn.rest_state()
    if x0 is not None and np.any(x0):
        phi = x0[:3]  # C = exp(-skew(phi)) C0(0), C0(0) = I: body-to-inertial exp(skew(phi))
        th = float(np.linalg.norm(phi))
        X[:4] = [math.cos(th / 2), *(math.sin(th / 2) * phi / th if th > 0 else np.zeros(3))]
        X[4 : 4 + n_p] = x0[3 : 3 + n_p]
        X[4 + n_p :] = x0[3 + n_p :]
        X[4 + n_p : 7 + n_p] += man.omega(0.0)
    integ = dyn.integrator(dt, n_substeps)
    tgt = model.target_los(man)
    C_T = man.dcm(man.duration)

    def measure(X):
        q, z, w = dyn.split(X)
        C = dcm(q)
        return float(model.pointing_error_deg(C, z, tgt)), C, z, w

    for k in range(len(u)):
        X = integ.step(k * dt, X, u[k])
    pe_end, C, z, w = measure(X)
    att = float(np.linalg.norm(rotvec_from_dcm(C @ C_T.T)))
    rate = float(np.linalg.norm(w[:3]))
    peak = pe_end
    zero = np.zeros(5)
    for k in range(len(u), len(u) + _steps(coast_s, dt)):
        X = integ.step(k * dt, X, zero)
        peak = max(peak, measure(X)[0])
    return {
        "pointing_error_end_deg": pe_end,
        "max_pointing_error_coast_deg": peak,
        "attitude_error_end_deg": math.degrees(att),
        "rate_end_deg_s": math.degrees(rate),
        "elastic_energy_end_j": float(model.elastic_energy(z, w[3:])),
    }
