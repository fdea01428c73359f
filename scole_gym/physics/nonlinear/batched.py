"""The batched Lawson-RK4 integrator (:class:`BatchedLawsonRK4`): one vectorized call steps
many copies of the nonlinear equations, each copy with its own time, command and structure, as
each copy's own :class:`~scole_gym.physics.nonlinear.LawsonRK4` would (the batched nonlinear
envs' integrator, :mod:`scole_gym.envs.simulators`).
"""

from __future__ import annotations

import numpy as np

from .lawson import lawson_substep

__all__ = ["BatchedLawsonRK4"]


class BatchedLawsonRK4:
    """:class:`~scole_gym.physics.nonlinear.LawsonRK4` over a batch of copies in one call, each
    copy with its own time, command and structure.

    ``integrators``: one :class:`~scole_gym.physics.nonlinear.LawsonRK4` per structure (the same
    ``dt``, substep count and state layout; their exponentials are shared with them).
    :meth:`step` advances every copy over one control interval from its own time ``t[i]``, copy
    i on structure ``s_idx[i]``, with the stages evaluated by :meth:`NonlinearDynamics.parts
    <scole_gym.physics.nonlinear.base.NonlinearDynamics.parts>` (one product per structure on
    its copies).  A copy's interval is cut at its own command's breakpoints as
    :meth:`LawsonRK4.step <scole_gym.physics.nonlinear.lawson.LawsonRK4.step>` cuts it: each piece takes
    ``n_substeps`` equal substeps, and the command is evaluated just inside the piece.  The
    copies with no breakpoint in their interval (nearly all) step together, a structure at a
    time, in chunks of :attr:`chunk`; the pieces of the others step in groups of equal length,
    each group one batched call.  Every copy gets the substeps, stage times and exponentials its
    own :meth:`LawsonRK4.step <scole_gym.physics.nonlinear.lawson.LawsonRK4.step>` would use: it agrees
    with that to rounding.
    """

    #: the most copies stepped in one go: a larger batch steps in pieces of this many, whose
    #: working arrays stay in the core's cache (at 1,024 copies in one go, the stages ran at
    #: half the speed per copy of 512)
    chunk = 512

    def __init__(self, integrators):
        self.integs = list(integrators)
        ig = self.integs[0]
        self.dt, self.n_substeps, self._n_p = ig.dt, ig.n_substeps, ig.n_p
        for other in self.integs[1:]:
            if (other.dt, other.n_substeps, other.n_p) != (self.dt, self.n_substeps, self._n_p):
                raise ValueError("the structures' integrators differ in dt, substeps or state layout")
        self.dyns = [ig.dyn for ig in self.integs]
        # per structure and cleared when full, by hand: dropped from the pickle (__getstate__)
        self._exps_cache = [{} for _ in self.integs]

    #: the most substep lengths whose exponentials are kept per structure (a library's pieces
    #: cut at its maneuvers' breakpoints have a few lengths each)
    max_cached_lengths = 512

    def __getstate__(self):  # a copy makes its exponentials again, on first use
        state = self.__dict__.copy()
        state["_exps_cache"] = [{} for _ in self.integs]
        return state

    def _exps(self, s, h):
        """Structure s's :meth:`LawsonRK4.fast_exps` for substeps of h (the same matrices),
        kept here for every maneuver's piece lengths."""
        cache = self._exps_cache[s]
        key = round(h, 15)
        out = cache.get(key)
        if out is None:
            if len(cache) >= self.max_cached_lengths:
                cache.clear()
            out = cache[key] = self.integs[s].fast_exps(h)
        return out

    def step(self, t, x, u, s_idx=None, breakpoints=None):
        """Advance the states x (B, n_x) from the times t (B,) over ``dt``; returns the new states.

        ``u``: (B, 5) held over the interval, or a callable ``u(tt, rows)`` -> (len(rows), k, 5),
        the command of the copies ``rows`` (an index array or a slice; None: every copy) at their
        times ``tt`` (len(rows), k) (all the stages of a piece in one call); ``s_idx`` (B,): each
        copy's structure (None: every copy on the first);
        ``breakpoints`` (B, n_b): each copy's breakpoints (times where its command jumps),
        padded with inf (None: none).
        """
        t = np.asarray(t, float)
        B = len(x)
        a = t
        b = t + self.dt
        ufun = u if callable(u) else None
        held = None if ufun is not None else np.asarray(u, float)
        P, Z = x[:, :4].copy(), x[:, 4:].copy()

        def pieces(rows, lo, hi):
            hu = None if held is None else (held if rows is None else held[rows],) * 3
            self._pieces(rows, lo, hi, P, Z, ufun, s_idx, hu)

        cut = None
        if breakpoints is not None:
            bp = np.asarray(breakpoints, float)
            inside = (bp > a[:, None] + 1e-12) & (bp < b[:, None] - 1e-12)
            if inside.any():
                cut = np.flatnonzero(inside.any(axis=1))
        mixed = s_idx is not None and len(self.integs) > 1 and not bool((s_idx == s_idx[0]).all())
        if cut is None and not mixed:
            if B <= self.chunk:
                pieces(None, a, b)
            else:
                for c0 in range(0, B, self.chunk):
                    rows = slice(c0, min(B, c0 + self.chunk))
                    pieces(rows, a[rows], b[rows])
        else:  # the copies with no breakpoint inside, a structure at a time
            plain = np.arange(B) if cut is None else np.setdiff1d(np.arange(B), cut)
            sets = [plain] if not mixed else [plain[s_idx[plain] == j] for j in range(len(self.integs))]
            for rows_s in sets:
                for c0 in range(0, rows_s.size, self.chunk):
                    rows = rows_s[c0 : c0 + self.chunk]
                    pieces(rows, a[rows], b[rows])
        if cut is not None:
            # the other copies' pieces, in order: [a, bp_1, ..., b]
            cuts = {int(i): [a[i], *bp[i][inside[i]].tolist(), b[i]] for i in cut}
            for r in range(max(len(c) for c in cuts.values()) - 1):
                rows = np.array([i for i, c in cuts.items() if len(c) > r + 1])
                lo = np.array([cuts[i][r] for i in rows])
                hi = np.array([cuts[i][r + 1] for i in rows])
                key = np.round((hi - lo) / self.n_substeps, 15)
                for h in np.unique(key):
                    sel = key == h
                    pieces(rows[sel], lo[sel], hi[sel])
        out = np.empty_like(x)
        out[:, :4] = P
        out[:, 4:] = Z
        return out

    def _pieces(self, rows, lo, hi, P, Z, ufun, s_idx, held=None):
        """``n_substeps`` substeps over [lo, hi] (per copy) of the copies ``rows`` (None: all; a
        slice or an index array) of P and Z (updated in place), their pieces of one length (one
        set of exponentials); ``ufun`` the command's function, or None and ``held`` the held
        commands (u, u, u) of these copies."""
        p, z = (P, Z) if rows is None else (P[rows], Z[rows])
        s = s_idx if (s_idx is None or rows is None) else s_idx[rows]
        groups = None
        if s is not None and len(self.integs) > 1:
            s0 = int(s[0])
            if not bool((s == s0).all()):
                groups = [(int(j), np.flatnonzero(s == j)) for j in np.unique(s)]
            else:
                groups = s0
        ns = self.n_substeps
        h = ((hi - lo) / ns)[:, None]
        # every stage's time of the piece's substeps, (copies, substep, [t, t + h/2, t + h]), and
        # the command there in one call, evaluated just inside the piece (its own side of a breakpoint)
        tj = lo[:, None] + np.arange(ns) * h
        times = np.stack([tj, tj + 0.5 * h, tj + h], axis=2)
        if ufun is None:
            U = None
        else:
            eps = (1e-12 * np.maximum(1.0, np.abs(hi)))[:, None]
            inside = np.minimum(np.maximum(times.reshape(len(lo), 3 * ns), (lo[:, None] + eps)), hi[:, None] - eps)
            U = ufun(inside, rows).reshape(len(lo), ns, 3, 5)
        for j in range(ns):
            uj = held if U is None else (U[:, j, 0], U[:, j, 1], U[:, j, 2])
            p, z = self._substep(times[:, j], p, z, h, float(h[0, 0]), uj, groups)
        if rows is None:
            P[...] = p
            Z[...] = z
        else:
            P[rows] = p
            Z[rows] = z

    def _substep(self, times, p, z, h, h0, commands, groups):
        """:func:`~scole_gym.physics.nonlinear.lawson.lawson_substep` for a batch: ``times`` (B, 3)
        the stage times [t, t + h/2, t + h], p (B, 4), z (B, m), h (B, 1) the copies' substeps (of
        one length h0, which picks the exponentials), ``commands`` the inputs (B, 5) at the three
        times; ``groups`` None or a structure's index (every copy on it), or [(structure, rows)]."""
        n_p = self._n_p
        m = z.shape[1]
        if groups is None or isinstance(groups, int):
            k = 0 if groups is None else groups
            mats = (*self._exps(k, h0), self.integs[k].LwT)
            parts = self.dyns[k].parts
        else:
            per = [(*self._exps(s, h0), self.integs[s].LwT) for s, _ in groups]
            mats = [_PerStructure(groups, [M[k] for M in per]) for k in range(4)]

            def parts(tt, pp, zz, uu):
                d, f = np.empty_like(pp), np.empty((len(zz), m - n_p))
                for s, idx in groups:
                    d[idx], f[idx] = self.dyns[s].parts(tt[idx], pp[idx], zz[idx], uu[idx])
                return d, f

        return lawson_substep(parts, mats, (times[:, 0], times[:, 1], times[:, 2]), p, z, h, commands, n_p)


class _PerStructure:
    """A matrix per structure: ``A @ this`` multiplies the rows ``idx`` of A (copies) by their
    structure's matrix, for the ``groups`` [(structure, idx)] (numpy defers ``@`` to it)."""

    __array_ufunc__ = None

    def __init__(self, groups, mats):
        self.groups, self.mats = groups, mats

    def __rmatmul__(self, A):
        out = None
        for (_, idx), M in zip(self.groups, self.mats):
            r = A[idx] @ M
            if out is None:
                out = np.empty((len(A), r.shape[1]))
            out[idx] = r
        return out
