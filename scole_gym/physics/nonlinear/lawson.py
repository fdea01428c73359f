"""The integrating-factor (Lawson) RK4 integrator of the nonlinear equations
(:class:`LawsonRK4`): the stiff linear part exactly, RK4 on the rest, substeps cut at a
command's breakpoints; one state through the fitted equations (:func:`lawson_substep`, the
step a batch takes too), or states with a leading batch axis, all at one time, through the
reference formulas (``rhs``).  A batch of copies each on its
own time, command and structure: :mod:`scole_gym.physics.nonlinear.batched`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

__all__ = ["LawsonRK4", "lawson_substep"]


class LawsonRK4:
    """Integrating-factor (Lawson) RK4 for x' = L x + N(x, t).

    The stiff, constant linear part L (elastic and cable stiffness and damping at rest) is
    integrated exactly through exp(L h); RK4 is applied to the slow remainder (gyroscopic,
    centrifugal, gravity and attitude terms), so the step is not limited by the highest retained
    mode.  Substeps never straddle a ``breakpoint`` (a jump of a continuous reference command,
    such as the bang-bang switch), which keeps the scheme fourth order.  The quaternion is
    renormalized after each step.
    """

    def __init__(self, dyn, dt, n_substeps=1, breakpoints=()):
        self.dyn = dyn
        self.dt = float(dt)
        self.n_substeps = int(n_substeps)
        self.breakpoints = np.sort(np.asarray(breakpoints, float))
        self._L = dyn.linear_part()
        # per instance and cleared when full, by hand: the integrator is copied and pickled with
        # its simulator (its env's), which a per-instance functools.lru_cache wrapper is not
        self._expm_cache = {}
        # the fitted path (lawson_substep): N's zeta rows vanish (L's top rows are [0, I]), so
        # only the w rows of N are formed, N_w = wdot - L_w x[4:]
        #: the dynamics' elastic coordinates (``dyn.n_p``): x[4:] is ``[zeta (n_p), w (3 + n_p)]``
        self.n_p = dyn.n_p
        #: the w rows of the linear part L, transposed (2 n_p + 3, 3 + n_p): ``x[4:] @ LwT = L_w x[4:]``
        self.LwT = np.ascontiguousarray(self._L[dyn.n_p :].T)
        self._fast_cache = {}

    def _exps(self, h):
        key = round(h, 15)
        if key not in self._expm_cache:
            if len(self._expm_cache) > 64:
                self._expm_cache.clear()
            E_half = sla.expm(self._L * (h / 2))
            self._expm_cache[key] = (E_half.T.copy(), (E_half @ E_half).T.copy())
        return self._expm_cache[key]

    def fast_exps(self, h):
        """The exponentials of a substep of ``h`` for the fitted path (:func:`lawson_substep`, one
        state or a batch), as products on the right: (x[4:] -> [E_h x, E_f x, L_w x], N_w -> [E_h N, E_f N] (rows of the w part), E_h's
        w rows), with E_h = exp(L h / 2), E_f = exp(L h); kept per ``h``."""
        key = round(h, 15)
        if key not in self._fast_cache:
            if len(self._fast_cache) > 64:
                self._fast_cache.clear()
            EhT, EfT = self._exps(h)
            n_p = self.n_p
            self._fast_cache[key] = (
                np.ascontiguousarray(np.concatenate([EhT, EfT, self.LwT], axis=1)),
                np.ascontiguousarray(np.concatenate([EhT[n_p:], EfT[n_p:]], axis=1)),
                np.ascontiguousarray(EhT[n_p:]),
            )
        return self._fast_cache[key]

    def _N(self, t, x, u):
        f = self.dyn.rhs(t, x, u)
        f[..., 4:] -= x[..., 4:] @ self._L.T
        return f

    def _substep(self, t, x, h, ufun):
        EhT, EfT = self._exps(h)

        def ap(ET, y):
            out = y.copy()
            out[..., 4:] = y[..., 4:] @ ET
            return out

        k1 = self._N(t, x, ufun(t))
        k2 = self._N(t + h / 2, ap(EhT, x + 0.5 * h * k1), ufun(t + h / 2))
        k3 = self._N(t + h / 2, ap(EhT, x) + 0.5 * h * k2, ufun(t + h / 2))
        k4 = self._N(t + h, ap(EfT, x) + h * ap(EhT, k3), ufun(t + h))
        x = ap(EfT, x) + (h / 6) * (ap(EfT, k1) + 2 * ap(EhT, k2 + k3) + k4)
        x[..., :4] /= np.sqrt(np.sum(x[..., :4] ** 2, axis=-1, keepdims=True))
        return x

    def step(self, t, x, u):
        """Advance x (batched allowed) from t over dt with u held constant (zero-order hold).

        ``u`` may also be a callable ``u(t)`` (a continuous reference command plus a held
        feedback); it is evaluated at the RK stages, just inside each piece between breakpoints.
        """
        t = float(t)
        if callable(u):
            ufun = u
        else:
            ufun = lambda _t: u  # noqa: E731
        fast = isinstance(x, np.ndarray) and x.ndim == 1 and x.dtype == np.float64
        a, b = t, t + self.dt
        bp = self.breakpoints
        inside = bp[(bp > a + 1e-12) & (bp < b - 1e-12)] if bp.size else bp
        cuts = [a, *inside.tolist(), b]
        if fast:
            p, z = x[:4].tolist(), x[4:]
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            h = (hi - lo) / self.n_substeps
            eps = 1e-12 * max(1.0, abs(hi))
            # evaluate a piecewise command on the piece's own side of a breakpoint
            pf = (lambda _t, lo=lo, hi=hi, eps=eps: ufun(min(max(_t, lo + eps), hi - eps))) if callable(u) else ufun
            if not fast:
                for j in range(self.n_substeps):
                    x = self._substep(lo + j * h, x, h, pf)
                continue
            if callable(u):
                pf = _last_value_cache(pf)
            mats = (*self.fast_exps(h), self.LwT)
            for j in range(self.n_substeps):
                tj = lo + j * h
                times = (tj, tj + h / 2, tj + h)
                p, z = lawson_substep(self.dyn.parts, mats, times, p, z, h, [pf(tt) for tt in times], self.n_p)
        if fast:
            x = np.empty_like(x)
            x[:4] = p
            x[4:] = z
        return x


def _last_value_cache(fun):
    """fun, re-using its last value when called again at the same time (two RK stages share
    t + h/2, and a substep's last stage time is usually the next one's first)."""
    last_t, last_v = None, None

    def cached(t):
        nonlocal last_t, last_v
        if t != last_t:
            last_t, last_v = t, fun(t)
        return last_v

    return cached


def lawson_substep(parts, mats, times, p, z, h, commands, n_p):
    """One Lawson-RK4 substep of h of the fitted equations ``parts`` (:meth:`NonlinearDynamics.parts
    <scole_gym.physics.nonlinear.base.NonlinearDynamics.parts>`): the one definition of the step
    that :class:`LawsonRK4` takes for one state and
    :class:`~scole_gym.physics.nonlinear.BatchedLawsonRK4` for a batch.

    ``p`` the quaternion (a list of 4 floats) and ``z = x[4:]`` (m,) of one state, ``h`` and the stage ``times``
    [t, t + h/2, t + h] floats, ``commands`` the inputs (5,) at those times; or a batch: p (B, 4),
    z (B, m), h (B, 1), the times (B,) each, the commands (B, 5).  ``mats`` are the products on the
    right (:meth:`LawsonRK4.fast_exps`'s three and ``LwT``), each an array or an object whose
    ``A @ M`` multiplies each copy by its own structure's (a batch on several structures).  Returns the new (p, z); z is not modified.
    """
    EzT, EkT, EhwT, LwT = mats
    m = z.shape[-1]
    h2, h6 = 0.5 * h, h / 6
    t, t2, t4 = times
    u1, u2, u4 = commands
    y = z @ EzT  # [E_h z, E_f z, L_w z]
    Ez, Efz = y[..., :m], y[..., m : 2 * m]
    d1, f = parts(t, p, z, u1)
    k1 = f - y[..., 2 * m :]
    e1 = k1 @ EkT  # [E_h k1, E_f k1]
    z2 = Ez + h2 * e1[..., :m]
    d2, f = parts(t2, _along(p, h2, d1), z2, u2)
    k2 = f - z2 @ LwT
    z3 = Ez.copy()
    z3[..., n_p:] += h2 * k2
    d3, f = parts(t2, _along(p, h2, d2), z3, u2)
    k3 = f - z3 @ LwT
    z4 = Efz + (h * k3) @ EhwT
    d4, f = parts(t4, _along(p, h, d3), z4, u4)
    k4 = f - z4 @ LwT
    acc = e1[..., m:] + (2.0 * (k2 + k3)) @ EhwT
    acc[..., n_p:] += k4
    zn = Efz + h6 * acc
    if isinstance(p, list):  # one state's quaternion in Python floats
        pn = [pi + h6 * (a + 2 * (b + c) + e) for pi, a, b, c, e in zip(p, d1, d2, d3, d4)]
        r = math.sqrt(pn[0] * pn[0] + pn[1] * pn[1] + pn[2] * pn[2] + pn[3] * pn[3])
        return [pi / r for pi in pn], zn
    pn = p + h6 * (d1 + 2 * (d2 + d3) + d4)
    pn /= np.sqrt((pn * pn).sum(axis=-1, keepdims=True))
    return pn, zn


def _along(p, h, d):
    """p + h d of a quaternion (4 floats, a list) or quaternions (B, 4)."""
    if isinstance(p, list):
        return [pi + h * di for pi, di in zip(p, d)]
    return p + h * d
