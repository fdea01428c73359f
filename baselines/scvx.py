"""Successive convexification of the flexible time-optimal command on the nonlinear plant.

The LP of :func:`scole_gym.bounds.flexible_min_time` plans on one linear model, the perturbation
model about an eigen-axis slew; about most axes the command it returns leaves that model's region
of validity, and flown on the nonlinear equations it misses the target by degrees.
:func:`convexify` plans on the plant it flies instead: it linearizes the nonlinear one-step map
(the env's own Lawson-RK4 integrator over one control interval, in the LP's coordinates about the
linearization slew) about the trajectory the previous command actually flies, solves the LP of
that linear time-varying model for the command nearest the previous one within a trust region,
with a virtual control (a penalized slack) on the terminal condition so that every LP is
feasible, and flies the new command on the nonlinear equations.  The step is kept when the
nonlinear terminal miss falls by at least a tenth of what the linear model predicted (the trust
region grows on a good prediction, shrinks on a poor one), and the loop stops when the flown
trajectory ends within ``tolerance`` (observation-scale units: 1 = 0.02 deg of attitude) of the
target.  Where the target is out of reach at N (the linear model needs slack with the whole range
of the inputs allowed), N grows by a few intervals.

This is single shooting: the dynamics constraint is the nonlinear flight itself, so the virtual
control is needed only at the end.  Jacobians are central differences of the integrator step
(``FD_STEP`` of each state's and input's scale), all states and inputs of one step in one batched
integrator call.
"""

from __future__ import annotations

import math

import numpy as np

from scole_gym.physics.rotation import dcm, rotvec_from_dcm, rotvec_to_dcm

__all__ = ["NonlinearShooting", "convexify"]

#: central-difference step of the Jacobians, a fraction of each state's and input's scale
FD_STEP = 1e-4
#: the trust region (inputs over their limits, max norm): the first radius and its bounds
RADIUS = (0.25, 1e-3, 2.0)
#: the weight of the terminal virtual control (per observation-scale unit of miss) against the
#: 1-norm of the change of the inputs (over their limits): large enough that the slack is zero
#: wherever the linear model can reach the target within the trust region
SLACK_WEIGHT = 1.0e3
#: the horizons tried in turn (added intervals) when the target is out of reach at N
EXTRA_STEPS = (0, 2, 4, 8, 16)


def _quat_rows(C):
    """Unit quaternions [w, x, y, z] of the body-to-inertial rotations C' (rows of C (n, 3, 3)),
    the nonlinear state's convention (Shepperd's method, the largest of four pivots)."""
    R = np.swapaxes(C, -1, -2)
    tr = np.trace(R, axis1=-2, axis2=-1)
    cand = np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    piv = np.argmax(cand, axis=1)
    q = np.empty((len(C), 4))
    for i in range(len(C)):  # a few dozen rows a step: the branch per row is cheap
        Ri, p = R[i], piv[i]
        if p == 0:
            s = 2.0 * math.sqrt(tr[i] + 1.0)
            q[i] = [0.25 * s, (Ri[2, 1] - Ri[1, 2]) / s, (Ri[0, 2] - Ri[2, 0]) / s, (Ri[1, 0] - Ri[0, 1]) / s]
        else:
            a = p - 1
            b, c = (a + 1) % 3, (a + 2) % 3
            s = 2.0 * math.sqrt(1.0 + Ri[a, a] - Ri[b, b] - Ri[c, c])
            q[i, 0] = (Ri[c, b] - Ri[b, c]) / s
            q[i, 1 + a] = 0.25 * s
            q[i, 1 + b] = (Ri[b, a] + Ri[a, b]) / s
            q[i, 1 + c] = (Ri[c, a] + Ri[a, c]) / s
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class NonlinearShooting:
    """The nonlinear plant's one-step map in the LP's coordinates about the slew ``lin``.

    ``x[k+1] = F_k(x[k], u[k])``: the state is the perturbation state about ``lin`` at t_k = k dt
    (``[dphi, zeta, domega, zeta_dot]``, ``C = exp(-skew(dphi)) C0(t_k)``), the input the whole
    command (reference "none", N x 5 in physical units) held over the interval, and the step the
    env's own integrator (``model.dynamics.integrator(dt, model.dynamics.lawson_substeps(dt))``).
    """

    def __init__(self, model, lin, dt, n_substeps=None):
        self.model = model
        self.dyn = model.dynamics
        self.lin = lin
        self.dt = float(dt)
        if n_substeps is None:
            n_substeps = self.dyn.lawson_substeps(self.dt)
        self.integ = self.dyn.integrator(self.dt, n_substeps, ())
        self.n_p = self.dyn.n_p
        self.n_x = 6 + 2 * self.n_p

    def to_full(self, xd, k):
        """Nonlinear states (n, 4 + ...) of perturbation states ``xd`` (n, n_x) at step k."""
        xd = np.atleast_2d(xd)
        t = k * self.dt
        n_p = self.n_p
        C = rotvec_to_dcm(xd[:, :3]) @ self.lin.dcm(t)
        x = np.tile(self.dyn.rest_state(), (len(xd), 1))
        x[:, :4] = _quat_rows(C)
        x[:, 4 : 4 + n_p] = xd[:, 3 : 3 + n_p]
        x[:, 4 + n_p :] = xd[:, 3 + n_p :]
        x[:, 4 + n_p : 7 + n_p] += np.asarray(self.lin.omega(t)).reshape(3)
        return x

    def to_deviation(self, x, k):
        """Perturbation states about ``lin`` at step k of nonlinear states ``x`` (n, ...)."""
        x = np.atleast_2d(x)
        t = k * self.dt
        n_p = self.n_p
        out = np.empty((len(x), self.n_x))
        out[:, :3] = -rotvec_from_dcm(dcm(x[:, :4]) @ self.lin.dcm(t).T)
        out[:, 3 : 3 + n_p] = x[:, 4 : 4 + n_p]
        out[:, 3 + n_p :] = x[:, 4 + n_p :]
        out[:, 3 + n_p : 6 + n_p] -= np.asarray(self.lin.omega(t)).reshape(3)
        return out

    def fly(self, x0, u):
        """The perturbation states (N + 1, n_x) of the command u (N, 5) flown from x0."""
        x = self.to_full(x0, 0)[0]
        xs = [np.asarray(x0, float)]
        for k in range(len(u)):
            x = self.integ.step(k * self.dt, x, np.asarray(u[k], float))
            xs.append(self.to_deviation(x, k + 1)[0])
        return np.array(xs)

    def linearize(self, xs, u, act, x_scale, u_scale):
        """(A (N, n_x, n_x), B (N, n_x, 5), c (N, n_x)) of the affine model
        ``x[k+1] = A_k x + B_k u + c_k`` about the flown trajectory (xs (N + 1, n_x), u (N, 5)):
        central differences of the step in each state and in the inputs ``act``, all of one step
        in one batched integrator call; c makes the model exact on the trajectory itself."""
        N, n_x = len(u), self.n_x
        act = list(act)
        na = len(act)
        ex = FD_STEP * np.asarray(x_scale, float)
        eu = FD_STEP * np.asarray(u_scale, float)
        A = np.empty((N, n_x, n_x))
        B = np.zeros((N, n_x, 5))
        c = np.empty((N, n_x))
        dx = np.zeros((2 * (n_x + na), n_x))
        du = np.zeros((2 * (n_x + na), 5))
        for i in range(n_x):
            dx[2 * i, i], dx[2 * i + 1, i] = ex[i], -ex[i]
        for j, a in enumerate(act):
            r = 2 * (n_x + j)
            du[r, a], du[r + 1, a] = eu[j], -eu[j]
        for k in range(N):
            X = self.to_full(xs[k][None, :] + dx, k)
            U = u[k][None, :] + du
            Y = self.to_deviation(self.integ.step(k * self.dt, X, U), k + 1)
            diff = Y[0::2] - Y[1::2]  # (n_x + na, n_x)
            A[k] = (diff[:n_x] / (2 * ex[:, None])).T
            B[k][:, act] = (diff[n_x:] / (2 * eu[:, None])).T
            c[k] = xs[k + 1] - A[k] @ xs[k] - B[k] @ u[k]
        return A, B, c


def _miss(states, N, target, rows, x_scale):
    """The terminal miss of the flight ``states`` at step ``N``: the max and the sum over ``rows``
    of ``|x_N - target(N)| / x_scale`` (the miss, and the merit the trust region judges)."""
    err = np.abs(states[N] - target(N))[rows] / x_scale[rows]
    return float(err.max()), float(err.sum())


def _trust_update(merit, merit_new, slack, radius):
    """The trust region's verdict on an iterate of merit ``merit_new`` (the LP predicted
    ``slack``): ``(accept, radius, stop)``, the radius doubled (up to ``RADIUS[2]``) where the
    prediction held well, quartered where the iterate is rejected; ``stop`` where it fell below
    ``RADIUS[1]``."""
    predicted = merit - slack
    rho = (merit - merit_new) / predicted if predicted > 0 else -1.0
    if rho >= 0.1:
        return True, (min(2.0 * radius, RADIUS[2]) if rho >= 0.75 else radius), False
    radius *= 0.25
    return False, radius, radius < RADIUS[1]


def convexify(shooting, u0, x0, target, limit, act, rows, x_scale, path=None, tolerance=0.1, max_iterations=30,
              xs0=None, dt=None):
    """Successive convexification of the command ``u0`` (N, 5) (module docstring).

    Args:
        shooting: a :class:`NonlinearShooting` (the plant and the coordinates).
        u0: the first command (N, 5), e.g. the LP's on the perturbation model; ``xs0`` its flight,
            if already flown.
        x0: the initial perturbation state; ``target(N)``: the required state at step N.
        limit: the input limits (5,) the command keeps within; ``act``: the actuators it uses.
        rows: the entries of x_N constrained (``scole_gym.bounds.constrained_states``).
        x_scale: the observation scales of the state (the unit of the miss).
        path: the LP's path constraint (``(E, limit)``) or None.
        tolerance: the terminal miss (max over ``rows`` of ``|x_N - target| / x_scale``) that ends it.
    Returns a dict: ``u`` (N, 5), ``states`` (N + 1, n_x) (its nonlinear flight), ``n_steps``,
    ``terminal_miss`` (per accepted iterate, the first one's included), ``iterations`` (LPs
    solved), ``converged``.
    """
    from scole_gym.bounds import _LinearProblem

    rows = np.asarray(rows, dtype=np.int64)
    x_scale = np.asarray(x_scale, float)
    limit = np.asarray(limit, float)
    u = np.array(u0, float)
    xs = shooting.fly(x0, u) if xs0 is None else np.asarray(xs0, float)
    N = len(u)
    miss, merit = _miss(xs, N, target, rows, x_scale)
    misses, radius, n_lp = [miss], RADIUS[0], 0
    extra = iter(EXTRA_STEPS[1:])
    N0 = N
    while miss >= tolerance and n_lp < max_iterations:
        A, B, c = shooting.linearize(xs, u, act, x_scale, limit[list(act)])
        prob = _LinearProblem(A, B, c, x0, target, limit, act, rows, path)
        prob.dt = dt
        ok, u_new, slack = prob.solve_trust(N, limit, u, radius, SLACK_WEIGHT, x_scale)
        n_lp += 1
        if not ok:
            break
        if slack > 0.5 * tolerance and radius >= 1.0:
            # out of reach at N with (nearly) the whole range of the inputs: a longer horizon
            try:
                N = N0 + next(extra)
            except StopIteration:
                break
            u = np.vstack([u, np.zeros((N - len(u), 5))])
            xs = shooting.fly(x0, u)
            miss, merit = _miss(xs, N, target, rows, x_scale)
            misses.append(miss)
            continue
        xs_new = shooting.fly(x0, u_new)
        miss_new, merit_new = _miss(xs_new, N, target, rows, x_scale)
        accept, radius, stop = _trust_update(merit, merit_new, slack, radius)
        if accept:
            u, xs, miss, merit = u_new, xs_new, miss_new, merit_new
            misses.append(miss)
        elif stop:
            break
    return {"u": u, "states": xs, "n_steps": N, "terminal_miss": misses, "iterations": n_lp, "converged": miss < tolerance}
