"""The linear program of the bounds: :class:`_LinearProblem`, a discrete linear model
x[k+1] = Phi[k] x + Gamma[k] u + c[k] with bounded inputs and a required final state, its
feasibility LP at a horizon (HiGHS, ``scipy.optimize.linprog``, solved once across processes by the
disk cache of :mod:`scole_gym.bounds.lp_cache`), the LP of the command nearest a
given one, the trust-region subproblem of successive convexification (``baselines.scvx``) and the
path constraint's constraint generation.
"""

from __future__ import annotations

import math

import numpy as np

from .lp_cache import linprog

__all__ = ["PATH_CHECK_INTERVAL_S", "PATH_TOLERANCE"]

#: the path constraint of :func:`~scole_gym.bounds.flexible.flexible_min_time` (``path_limit``):
#: the least spacing (s) of the steps constrained in one round of its constraint generation (the
#: default of ``BoundSpec.path_check_interval_s``)
PATH_CHECK_INTERVAL_S = 0.25
#: the excess of the path over its limit (relative) accepted at the steps not constrained (the
#: default of ``BoundSpec.path_tolerance``)
PATH_TOLERANCE = 0.02


class _LinearProblem:
    """x[k+1] = Phi[k] x + Gamma[k] u + c[k] (arrays of length >= N), x0, the target x_N(N)."""

    def __init__(self, Phi, Gamma, c, x0, target, u_max, act, rows=None, path=None, *,
                 path_tolerance=PATH_TOLERANCE, path_check_interval_s=PATH_CHECK_INTERVAL_S):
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
        #: the path's excess over its limit (relative) accepted, and the least spacing (s) of the
        #: steps constrained in one round (:data:`PATH_TOLERANCE`, :data:`PATH_CHECK_INTERVAL_S`)
        self.path_tolerance = path_tolerance
        self.path_check_interval_s = path_check_interval_s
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
        limit as constraints until it stays within it (to ``path_tolerance`` of the limit):
        constraint generation, since only a few steps of the path are ever active."""
        if self.path is None or N < 2:
            return lp(None, None)
        ks = {k for k in self._path_active if k < N}
        while True:
            ok, u, info = lp(*self._path_system(N, lim, ks))
            if not ok:
                return ok, u, info
            exc, order, vals = self.path_excess(u)
            if exc <= self.path_tolerance:
                self._path_active |= ks
                return ok, u, info
            # the worst steps, a few per round, at least a quarter second apart
            gap = max(1, int(round(self.path_check_interval_s / self.dt))) if self.dt else 1
            new = []
            for k, e in zip(order.tolist(), vals.tolist()):
                if e <= self.path_tolerance or len(new) >= 16:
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
            out = linprog(np.zeros(A_s.shape[1]), A_ub=A_ub, b_ub=b_ub, A_eq=A_s, b_eq=r_s, bounds=(-1.0, 1.0),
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
            out = linprog(np.concatenate([np.zeros(n), np.ones(n)]), A_ub=A_ub, b_ub=b_ub,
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
            out = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=r_s, bounds=bounds, method="highs")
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

