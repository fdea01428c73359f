"""Linear-quadratic regulators on the environment's own discretized perturbation model.

Both are designed from the env's *nominal* model and its own discretization, x[k+1] = Phi[k] x[k]
+ Gamma[k] du[k] + c[k] (the very object the perturbation env steps).  They read the state from
the observation (so ``observation="state"`` is required) and the step index from its time entry.
The cost, in units of the observation scales and the actuator limits (no factor 0.5: P is the
cost-to-go itself), is

    J = sum_k  x_k' Q x_k + u_k' R u_k,     Q = diag(q / state_scale^2),  R = diag(r / u_max^2)

with the default weights :data:`DEFAULT_Q`, :data:`DEFAULT_R`.  :class:`LQR` is a state regulator
that rejects the forcing c as a disturbance; :class:`TrackingLQR` includes c exactly (the
affine time-varying LQ problem).  The design in detail: ``docs/baselines.md``; the measurements
behind the default weights: ``docs/results/README.md``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from scole_gym.envs.library import perturbation_model
from scole_gym.envs.problem import problem_of
from scole_gym.envs.reward import TOLERANCE_RAD

from .bang_bang import Baseline

__all__ = ["DEFAULT_Q", "DEFAULT_R", "LQR", "TrackingLQR", "pointing_equilibrium"]

#: default state weights, per group (units of the observation scales)
DEFAULT_Q = {"attitude": 10.0, "elastic": 1.0, "rate": 10.0, "elastic_rate": 1.0}
#: default input weight (units of the actuator limits)
DEFAULT_R = 1.0


def _state_weights(q, n_p, n_x):
    """q: None, a scalar, an (n_x,) array, or a dict with keys of DEFAULT_Q (missing -> default)."""
    if q is None:
        q = DEFAULT_Q
    if isinstance(q, dict):
        bad = sorted(set(q) - set(DEFAULT_Q))
        if bad:
            raise ValueError(f"unknown q key(s) {bad}; allowed: {list(DEFAULT_Q)}")
        g = {**DEFAULT_Q, **q}
        w = np.concatenate(
            [np.full(3, g["attitude"]), np.full(n_p, g["elastic"]), np.full(3, g["rate"]), np.full(n_p, g["elastic_rate"])]
        ).astype(float)
    else:
        w = np.broadcast_to(np.asarray(q, dtype=float), (n_x,)).copy()
    if w.shape != (n_x,) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"q must give {n_x} finite weights >= 0, got {q!r}")
    return w


def _input_weights(r, n_u):
    w = np.broadcast_to(np.asarray(DEFAULT_R if r is None else r, dtype=float), (n_u,)).copy()
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ValueError(f"r must give {n_u} finite weights > 0, got {r!r}")
    return w


def _gain(A, B, P, Rz):
    """K = (R + B'PB)^-1 B'PA and the factor (R + B'PB) (scaled coordinates)."""
    S = Rz + B.T @ P @ B
    S = 0.5 * (S + S.T)
    cho = sla.cho_factor(S)
    return sla.cho_solve(cho, B.T @ P @ A), cho


def _solve_dare(Az, Bz, Qz, Rz, actuators):
    """Stabilizing solution of the DARE (scaled coordinates), checked; ValueError if none."""
    try:
        Pz = sla.solve_discrete_are(Az, Bz, Qz, Rz)
        Pz = 0.5 * (Pz + Pz.T)
        Kz, _ = _gain(Az, Bz, Pz, Rz)
        res = Az.T @ Pz @ Az - Pz - Az.T @ Pz @ Bz @ Kz + Qz
        rel = float(np.abs(res).max() / max(1.0, np.abs(Pz).max()))
        rho = float(np.max(np.abs(np.linalg.eigvals(Az - Bz @ Kz))))
        psd = float(np.linalg.eigvalsh(Pz).min()) > -1e-9 * max(1.0, np.abs(Pz).max())
    except (np.linalg.LinAlgError, ValueError) as exc:
        rel, rho, psd, err = math.inf, math.inf, False, exc
    else:
        err = None
    if err is not None or not (rel < 1e-6 and rho < 1.0 and psd):
        raise ValueError(
            f"LQR design failed with actuators={actuators!r}: no stabilizing Riccati solution "
            f"(relative residual {rel:.2e}, closed-loop spectral radius {rho:.6f}{', ' + repr(err) if err else ''}); "
            "the post-maneuver model is not (numerically) stabilizable with these actuators. "
            "(The two reflector forces alone give moments in a plane only: one axis of the rigid attitude "
            "is then uncontrollable but for the weak gravity-gradient coupling.)"
        )
    return Pz, Kz


def pointing_equilibrium(model, A, B, c, state_scale, u_max):
    """The equilibrium (x*, u*) of x' = A x + B u + c whose line of sight points at the target
    (G x* = 0, G the linearized LOS error), the least-norm one in (x / (1000 state_scale),
    u / u_max): the setpoint may sit many tolerance units away (a different sag, a tilt that
    re-points the LOS) but must stay within the limits.  ``u_max`` is per column of B."""
    dyn = model.dynamics
    n_x, n_u, n = A.shape[0], B.shape[1], model.n_modes
    r0 = dyn.los_base
    L = float(np.linalg.norm(r0))
    rh = r0 / L
    proj = (np.eye(3) - np.outer(rh, rh)) / L
    G = np.zeros((3, n_x))
    G[:, :3] = -proj @ np.array([[0, -r0[2], r0[1]], [r0[2], 0, -r0[0]], [-r0[1], r0[0], 0]])
    G[:, 3 : 3 + n] = proj @ dyn.los_phi
    sx, su = 1000.0 * np.asarray(state_scale, float), np.asarray(u_max, float)
    top = np.hstack([(np.eye(n_x) - A) * sx[None, :], -B * su[None, :]])
    bottom = np.hstack([G * sx[None, :] / TOLERANCE_RAD, np.zeros((3, n_u))])
    sol = np.linalg.lstsq(np.vstack([top, bottom]), np.concatenate([c, np.zeros(3)]), rcond=None)[0]
    return sol[:n_x] * sx, sol[n_x:] * su


class LQR(Baseline):
    """Discrete infinite-horizon LQR about the target: u = -K x.

    Designed on one control interval after the maneuver (``design_step``), where the model is
    time-invariant.  With ``reference="bang-bang"`` it regulates the deviation from the nominal
    maneuver throughout; with ``reference="none"`` it flies the whole slew (``docs/baselines.md``).

    Args:
        q: state weights (in observation scales): scalar, (n_x,) array or dict of groups.
        r: input weights (in actuator limits), scalar or one per env actuator.
        cancel_bias: add the optimal constant feedforward for the post-maneuver forcing c.
        design_step: the step index whose (Phi, Gamma) are used.
        setpoint: ``"equilibrium"`` (default): the post-maneuver equilibrium (x*, u*) that
            points at the target (the tilted laboratory article sags); ``"zero"``: x = 0.
    Attributes: ``K``, ``P``, ``Q``, ``R`` (physical units), ``u_bias``, ``A``, ``B``.
    """

    name = "lqr"
    #: it runs on either reference; the comparisons fly it on the bang-bang one
    compared_with = {"reference": "bang-bang"}

    def __init__(self, task, q=None, r=None, cancel_bias=False, design_step=None, setpoint="equilibrium"):
        super().__init__(task)
        if setpoint not in ("zero", "equilibrium"):
            raise ValueError(f"setpoint={setpoint!r} is not allowed; allowed: ['zero', 'equilibrium']")
        self.require(task, type(self).__name__, observation="state")
        problem = problem_of(task)
        model = problem.nominal_model
        self.pm = perturbation_model(model, problem.maneuver, problem.dt, problem.max_time_s + problem.dt,
                                     feedforward=problem.feedforward)  # (disk-cached)
        pm = self.pm
        n_p = pm.n_p
        self.q = _state_weights(q, n_p, self.n_x)
        self.r = _input_weights(r, len(self.act_idx))
        if design_step is None:
            design_step = int(math.ceil(self.maneuver_duration / self.dt - 1e-9))
        self.design_step = min(int(design_step), pm.n_steps - 1)
        k = self.design_step
        self.A = pm.Phi[k]
        self.B = pm.Gamma[k][:, self.act_idx]
        self.c_post = pm.c[k]
        self._sx = self.state_scale
        self._su = self.u_max_act
        Az, Bz = self._scaled(self.A, self.B)
        Qz, Rz = np.diag(self.q), np.diag(self.r)
        Pz, Kz = _solve_dare(Az, Bz, Qz, Rz, problem.actuators)
        self._Pz, self._Kz, self._Qz, self._Rz = Pz, Kz, Qz, Rz
        inv_s = 1.0 / self._sx
        self.P = Pz * np.outer(inv_s, inv_s)
        self.K = (self._su[:, None] * Kz) * inv_s[None, :]
        self.Q = np.diag(self.q * inv_s**2)
        self.R = np.diag(self.r / self._su**2)
        # the affine term of the post-maneuver (constant c) problem: V(z) = z'Pz + 2 s'z
        Acl = Az - Bz @ Kz
        cz = self.c_post / self._sx
        self._s_post = np.linalg.solve(np.eye(self.n_x) - Acl.T, Acl.T @ Pz @ cz)
        _, cho = _gain(Az, Bz, Pz, Rz)
        self._fz_post = sla.cho_solve(cho, Bz.T @ (Pz @ cz + self._s_post))
        self.cancel_bias = bool(cancel_bias)
        self.u_bias = -(self._su * self._fz_post) if self.cancel_bias else np.zeros(len(self.act_idx))
        self.setpoint = setpoint
        self.x_star = np.zeros(self.n_x)
        self.u_star = np.zeros(len(self.act_idx))
        if setpoint == "equilibrium":
            self.x_star, self.u_star = self._pointing_equilibrium(model)
            self.u_bias = np.zeros(len(self.act_idx))  # the setpoint already balances c_post

    def _scaled(self, Phi, Gamma):
        """(Phi, Gamma) in z = x / state_scale, v = u / u_max coordinates."""
        sx, su = self._sx, self._su
        return Phi * sx[None, :] / sx[:, None], Gamma * su[None, :] / sx[:, None]

    @property
    def closed_loop_spectral_radius(self):
        return float(np.max(np.abs(np.linalg.eigvals(self.A - self.B @ self.K))))

    def stage_cost(self, x, u):
        """x'Qx + u'Ru (no factor 0.5), u on the env's actuators in physical units."""
        return float(x @ self.Q @ x + u @ self.R @ u)

    def _pointing_equilibrium(self, model):
        """Least-norm (x*, u*) (in scale units) with x* = A x* + B u* + c and G x* = 0."""
        return pointing_equilibrium(model, self.A, self.B, self.c_post, self._sx, self._su)

    def feedback(self, x, k=None):
        """u = u* - K (x - x*) (+ the bias feedforward), physical units on the env's actuators."""
        return self.u_star - self.K @ (x - self.x_star) + self.u_bias

    def feedbacks(self, x, k):
        """:meth:`feedback` of a batch: states ``x`` (n, n_x), step indices ``k`` (n,); the
        gains act through stacked matrix-vector products, so that every row is bit for bit what
        :meth:`feedback` gives it alone."""
        return self.u_star - np.matmul(self.K, (x - self.x_star)[:, :, None])[:, :, 0] + self.u_bias

    def command(self, obs):
        return self.feedback(self.decode_state(obs), self.step_index(obs))

    def commands(self, obs):
        return self.feedbacks(self.decode_states(obs), self.step_indices(obs))


class TrackingLQR(LQR):
    """Time-varying discrete LQR along the maneuver, reference="bang-bang": the approach of
    Meirovitch, Quinn and Norris (1984).

    The Riccati recursion runs backward over the env's whole discretized horizon from the
    steady-state P of :class:`LQR`, giving K_k for every step (the steady-state K beyond it).
    With ``affine=True`` (default) the known forcing c_k is included exactly:
    u_k = -K_k x_k - f_k.  The recursion: ``docs/baselines.md``.

    Attributes (physical units): ``K_t`` (n_steps, n_act, n_x), ``u_ff`` (n_steps, n_act) the
    feedforward -f_k (zeros if ``affine=False``), ``P0`` (the cost-to-go matrix at step 0), and
    those of :class:`LQR` (the terminal / steady-state design).
    """

    name = "tracking-lqr"
    env_options = {"reference": "bang-bang"}

    def __init__(self, task, q=None, r=None, affine=True, design_step=None, setpoint="equilibrium"):
        self.require(task, "TrackingLQR", **self.env_options, why=" (it regulates the deviation from the bang-bang maneuver)")
        super().__init__(task, q=q, r=r, cancel_bias=affine, design_step=design_step, setpoint=setpoint)
        self.affine = bool(affine)
        pm = self.pm
        N = pm.n_steps
        sx, su = self._sx, self._su
        # setpoints: 0 during the slew, the pointing equilibrium (x*, u*) after it; the recursion
        # runs on e = x - x*_k, v = u - u*_k with the forcing c'_k = Phi x*_k + Gamma u*_k + c_k - x*_{k+1}
        after = np.arange(N + 1) >= self.design_step
        self._xs_t = after[:, None] * self.x_star[None, :]
        self._us_t = after[:N, None] * self.u_star[None, :]
        Gam = pm.Gamma[:, :, self.act_idx]
        c_shift = (
            pm.c + np.einsum("kij,kj->ki", pm.Phi, self._xs_t[:N]) + np.einsum("kij,kj->ki", Gam, self._us_t) - self._xs_t[1:]
        )
        Phi_z = pm.Phi * sx[None, None, :] / sx[None, :, None]
        G_z = Gam * su[None, None, :] / sx[None, :, None]
        c_z = c_shift / sx[None, :]
        if setpoint == "equilibrium":  # after the slew c' = 0: no steady affine term
            self._s_post = np.zeros(self.n_x)
        Kz_t = np.empty((N, len(self.act_idx), self.n_x))
        fz_t = np.zeros((N, len(self.act_idx)))
        P = self._Pz.copy()
        s = self._s_post.copy() if self.affine else np.zeros(self.n_x)
        for k in range(N - 1, -1, -1):
            A, B = Phi_z[k], G_z[k]
            Kk, cho = _gain(A, B, P, self._Rz)
            Acl = A - B @ Kk
            if self.affine:
                g = P @ c_z[k] + s
                fz_t[k] = sla.cho_solve(cho, B.T @ g)
                s = Acl.T @ g
            P = self._Qz + A.T @ P @ Acl
            P = 0.5 * (P + P.T)
            Kz_t[k] = Kk
        inv_s = 1.0 / sx
        self.K_t = su[None, :, None] * Kz_t * inv_s[None, None, :]
        self.u_ff = -(su[None, :] * fz_t)
        self.P0 = P * np.outer(inv_s, inv_s)
        self.n_steps = N

    def feedback(self, x, k=None):
        if k is None or k >= self.n_steps or k < 0:
            return self.u_star - self.K @ (x - self.x_star) + self.u_bias
        return self._us_t[k] - self.K_t[k] @ (x - self._xs_t[k]) + self.u_ff[k]

    def feedbacks(self, x, k):
        u = LQR.feedbacks(self, x, k)  # beyond the horizon
        inside = (k >= 0) & (k < self.n_steps)
        if inside.any():
            kk = k[inside]
            e = x[inside] - self._xs_t[kk]
            u[inside] = self._us_t[kk] - np.matmul(self.K_t[kk], e[:, :, None])[:, :, 0] + self.u_ff[kk]
        return u
