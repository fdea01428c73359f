"""The flexible time-optimal slew (the LP of :func:`scole_gym.bounds.flexible_min_time`) with LQR
feedback on the deviation from its predicted trajectory.

Zero order: the open-loop command of the flexible time-optimal LP on the env's own discretized
perturbation model, using only ``margin`` (default 95 %) of each limit so that the feedback keeps
the rest, ending at the pointing equilibrium of :class:`~baselines.LQR`.  Where that plan is not
usable (its predicted path nears the maneuver's divergence limit, or its convexification misses),
the LP is solved again with a bound on the path (``path_limit_deg``).  First order:
``u = u_lp[k] - K (x - x_lp[k])`` while the LP command runs, then LQR about the target.  On
``dynamics="perturbation"`` the plan is exact on the plant (the LP's model is the env's); on
``dynamics="nonlinear"`` (``correct=True``) the LP command is convexified on the nonlinear plant
(:mod:`baselines.scvx`: the env's own integrator linearized about the trajectory the command
flies, the LP solved again within a trust region, repeated until the flown trajectory ends at
the target), and the feedback tracks that flight.

Requirements: ``reference="none"`` (the action is the whole command) and ``observation="state"``.
Design: ``docs/baselines.md``; measured settling times: ``docs/results/README.md``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from scole_gym.bounds import flexible_min_time, nominal_initial_state
from scole_gym.envs.library import perturbation_model
from scole_gym.physics.maneuver import Maneuver
from scole_gym.physics.rotation import relative_rotvec_one, rotvec_to_dcm

from .bang_bang import Baseline
from .lqr import pointing_equilibrium

__all__ = ["TimeOptimal"]

#: the path limits (deg) tried in turn where the LP without one is unusable (see TimeOptimal):
#: with the convexification on the nonlinear plant (its first linearization must hold along the
#: path), and without one (the path need only stay clear of the divergence limit: the loosest
#: usable limit gives the shortest command; orbit, (0, 1, 1) 25 deg: 25.90 s at 30 deg against
#: 27.00 s at 15, the flexible bound 23.20 s)
DEFAULT_PATH_LIMIT_DEG = {"shooting": (5.0,), "linear": (30.0, 15.0, 5.0)}

#: the terminal miss (observation-scale units) of a usable plan's nonlinear flight: what the
#: feedback removes without a second slew
USABLE_MISS = 1.0

#: corrected commands, per configuration (the correction costs a few LPs and nonlinear runs)
_CORRECTIONS = {}


class TimeOptimal(Baseline):
    """Flexible time-optimal open-loop slew plus LQR tracking (``docs/baselines.md``).

    Args (of :meth:`from_env`):

    * margin: fraction of each actuator limit the LP command may use (0 < margin <= 1).
    * q, r: state and input weights (observation scales, actuator limits), as for LQR.
    * correct: on ``dynamics="nonlinear"``, convexify the LP command on the nonlinear plant
      (:meth:`_correct_for_nonlinear`); False: the linear LP command as is.
    * max_iterations, tolerance: the convexification's LPs at most, and the terminal miss
      (observation-scale units) that ends it.
    * relinearize: with ``correct``, solve the LP about an eigen-axis bang-bang slew of its own
      duration (:meth:`_relinearize`); False: about the env's bang-bang slew.
    * path_limit_deg: path limits (deg from the eigen-axis path) tried in turn where the free LP
      is not usable: an angle, a sequence, None, or ``"auto"`` (:data:`DEFAULT_PATH_LIMIT_DEG`).

    Attributes: ``path``, ``path_limits``, ``bound`` (the LP result), ``n_lp``, ``u_lp``, ``x_lp``,
    ``K``, ``A``, ``B``, ``closed_loop_spectral_radius``.
    """

    name = "time-optimal"
    env_options = {"reference": "none"}

    def __init__(self, task, margin=0.95, q=1.0, r=1.0, correct=True, max_iterations=30, relinearize=True, tolerance=0.1,
                 path_limit_deg="auto"):
        self.require(task, "TimeOptimal", **self.env_options, observation="state", why=" (its action is the whole command)")
        super().__init__(task)
        shoot = task.opts.dynamics == "nonlinear" and correct
        #: the path limits (rad) tried, in order, where the LP without one is unusable
        self.path_limits = self._path_limits(path_limit_deg, shoot)
        model = task.nominal_model
        self.maneuver = task.maneuver
        self.n_p = model.dynamics.n_p
        #: the divergence angle of the maneuver flown alone (deg; ``SlewProblem.diverge_deg``): the plan is
        #: the maneuver's, whether its env is the maneuver's alone or a library's (which diverges later)
        self.diverge_deg = float(task.problem.diverge_deg)
        horizon = self.max_time_s + self.dt
        self._design_model(model, horizon)
        if not (isinstance(max_iterations, (int, np.integer)) and max_iterations >= 1):
            raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
        self._max_iterations = int(max_iterations)
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or not (math.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be a finite number > 0, got {tolerance!r}")
        self._tolerance = float(tolerance)
        self._choose_plan(task, margin, horizon, shoot, relinearize)
        self._C_T = self.maneuver.dcm(self.maneuver.duration)
        # nominal attitude and rate along the LP horizon (for the coordinate change)
        t = self.dt * np.arange(self.n_lp + 1)
        self._C0 = self.linearization.dcm(t)
        self._om0 = np.asarray(self.linearization.omega(t)).reshape(len(t), 3)
        # C_T C0[k]' per step, as nested lists for the scalar log map (relative_rotvec_one)
        self._rel_list = (self._C_T[None] @ np.swapaxes(self._C0, -1, -2)).tolist()
        self._design_lqr(q, r)

    @staticmethod
    def _path_limits(path_limit_deg, shoot):
        """The path limits (rad) of ``path_limit_deg`` (see the class), checked."""
        if isinstance(path_limit_deg, str) and path_limit_deg == "auto":
            path_limit_deg = DEFAULT_PATH_LIMIT_DEG["shooting" if shoot else "linear"]
        limits = () if path_limit_deg is None else np.atleast_1d(np.asarray(path_limit_deg, dtype=object)).tolist()
        if not all(not isinstance(d, bool) and isinstance(d, (int, float)) and math.isfinite(d) and d > 0 for d in limits):
            raise ValueError(f"path_limit_deg must be None, an angle > 0 (degrees) or a sequence of them, got {path_limit_deg!r}")
        return tuple(math.radians(d) for d in limits)

    def _design_model(self, model, horizon):
        """The LQR design model (``A``, ``B``, at ``design_step``) and the pointing equilibrium
        ``(x_star, u_star)`` it holds."""
        # the LQR design model at rest at the target: the first interval after the bang-bang
        pm = perturbation_model(model, self.maneuver, self.dt, horizon, feedforward=False)  # (disk-cached)
        k = min(math.ceil(self.maneuver_duration / self.dt - 1e-9), pm.n_steps - 1)
        self.design_step = k
        self.A = pm.Phi[k]
        self.B = pm.Gamma[k][:, self.act_idx]
        # the pointing equilibrium (x*, u*) that holds the target (LQR's default setpoint): ~0
        # in orbit; in the laboratory the tilted article sags differently and gravity needs a
        # holding command, so the LP ends there and the feedback holds it
        self.x_star, self.u_star = pointing_equilibrium(model, self.A, self.B, pm.c[k], self.state_scale, self.u_max_act)

    def _choose_plan(self, task, margin, horizon, shoot, relinearize):
        """Plan without a path constraint first, then with each of ``path_limits`` while the plan
        is unusable; keeps the first usable one, else the best by :meth:`_score`."""
        best = None
        for limit in (None,) + self.path_limits:
            if self._plan(task, margin, horizon, limit, shoot, relinearize):
                snap = self._snapshot()
                if best is None or self._score(task, shoot, snap) < self._score(task, shoot, best):
                    best = snap
                if self._usable(task, shoot, snap):
                    break
        if best is not None:
            self._restore(best)
        if self.bound["n_steps"] is None:
            raise ValueError(
                f"no command within {margin:.0%} of the limits of actuators={task.opts.actuators!r} brings the "
                f"structure to rest at the target within {horizon:.1f} s"
            )

    def _design_lqr(self, q, r):
        """The feedback gain ``K`` (and ``Q``, ``R``) of LQR on the design model (``A``, ``B``)."""
        sx, su = self.state_scale, self.u_max_act
        qw = np.broadcast_to(np.asarray(q, float), (self.n_x,))
        rw = np.broadcast_to(np.asarray(r, float), (len(su),))
        if not (np.all(np.isfinite(qw)) and np.all(qw >= 0) and np.all(np.isfinite(rw)) and np.all(rw > 0)):
            raise ValueError(f"q must be >= 0 and r > 0 (finite), got q={q!r}, r={r!r}")
        Az = self.A * sx[None, :] / sx[:, None]
        Bz = self.B * su[None, :] / sx[:, None]
        Qz, Rz = np.diag(qw), np.diag(rw)
        Pz = sla.solve_discrete_are(Az, Bz, Qz, Rz)
        Pz = 0.5 * (Pz + Pz.T)
        Kz = np.linalg.solve(Rz + Bz.T @ Pz @ Bz, Bz.T @ Pz @ Az)
        self.K = su[:, None] * Kz / sx[None, :]
        self.Q = np.diag(qw / sx**2)
        self.R = np.diag(rw / su**2)

    _PLAN = ("bound", "n_lp", "u_lp", "x_lp", "correction", "linearization", "relinearization", "_first_shot", "path")

    def _plan(self, task, margin, horizon, path_limit, shoot, relinearize):
        """The LP command (with ``path_limit``, or none) and, on the nonlinear dynamics, its
        relinearization and convexification: sets the attributes of ``_PLAN``; False if the
        LP is infeasible within the horizon."""
        self.path = path_limit
        self.bound = flexible_min_time(
            task.nominal_model, self.maneuver, tuple(int(i) for i in self.act_idx), self.dt, margin=margin,
            x0=nominal_initial_state(task), horizon=horizon, return_command=True, target_offset=self.x_star,
            path_limit=path_limit,
        )
        #: the slew the LP model is linearized about (its coordinates are the feedback's while
        #: the LP command runs): the env's bang-bang maneuver, or on the nonlinear dynamics with
        #: ``relinearize`` an eigen-axis bang-bang slew as fast as the LP's own
        self.linearization = self.maneuver
        self.relinearization = None
        #: the convexification on the nonlinear plant (dynamics "nonlinear" with ``correct=True``): its
        #: iterations' terminal misses (max |x_N - target| in observation-scale units)
        self.correction = None
        self._first_shot = None  # the states of the LP command flown on the nonlinear model
        if self.bound["n_steps"] is None:
            return False
        self.n_lp = int(self.bound["n_steps"])
        self.u_lp = self.bound["command"][:, self.act_idx]
        self.x_lp = self.bound["states"]
        if shoot and self.predicted_peak_error_deg(task) > self.diverge_deg - 10.0:
            # its path is unusable before any nonlinear flight: no relinearization or convexification
            self.correction = {"terminal_miss": [math.inf], "n_steps": self.n_lp}
        elif shoot:
            if relinearize:
                self._relinearize(task, margin, horizon)
            self._correct_for_nonlinear(task, margin, horizon)
        return True

    def _snapshot(self):
        return {name: getattr(self, name) for name in self._PLAN}

    def _restore(self, snap):
        for name, value in snap.items():
            setattr(self, name, value)

    def predicted_peak_error_deg(self, task, snap=None):
        """The largest pointing error (deg) of the predicted trajectory ``x_lp`` (the LP's, or
        the nonlinear flight of the corrected command)."""
        snap = self._snapshot() if snap is None else snap
        lin, xs = snap["linearization"], snap["x_lp"]
        model = task.nominal_model
        C0 = lin.dcm(self.dt * np.arange(len(xs)))
        C = np.array([rotvec_to_dcm(x[:3]) for x in xs]) @ C0
        return float(np.max(model.pointing_error_deg(C, xs[:, 3 : 3 + self.n_p], task.target_los)))

    def _usable(self, task, shoot, snap=None):
        """The plan keeps its predicted pointing error 10 deg inside the maneuver's divergence limit
        and, on the nonlinear dynamics, its convexification has brought the terminal miss below
        :data:`USABLE_MISS`."""
        snap = self._snapshot() if snap is None else snap
        if self.predicted_peak_error_deg(task, snap) > self.diverge_deg - 10.0:
            return False
        return not shoot or min(snap["correction"]["terminal_miss"]) < USABLE_MISS

    def _score(self, task, shoot, snap=None):
        """Order of preference between two plans (smaller is better): usable, then the terminal
        miss of the nonlinear flight, then the length of the command."""
        snap = self._snapshot() if snap is None else snap
        miss = min(snap["correction"]["terminal_miss"]) if shoot else 0.0
        return (not self._usable(task, shoot, snap), miss, snap["n_lp"])

    def _relinearize(self, task, margin, horizon):
        """Re-solve the LP on the model linearized about an eigen-axis bang-bang slew of the LP's
        own duration N dt instead of the env's slower one, repeated while the LP comes out
        shorter than the slew it is linearized about (at most 4 times), so that the
        linearization error on the nonlinear plant is that of the path's shape, not of its
        speed.  Of these LP commands the one whose open-loop nonlinear terminal miss is
        smallest is kept, if it is less than half the env linearization's (a faster slew can be
        a worse model: gravity on the tilting laboratory article); the convexification follows.
        ``relinearization``: (slew duration, LP N, miss) per candidate."""
        man = self.maneuver
        miss, xs_nl = self._nonlinear_miss(task, man, self.u_lp)
        best = (miss, man, self.n_lp, self.u_lp, self.x_lp, xs_nl)
        self.relinearization = [(man.duration, self.n_lp, miss)]
        lin_T, N = man.duration, self.n_lp
        for _ in range(4):  # until the LP takes about as long as the slew it is linearized about
            T = N * self.dt
            if not (man.angle > 0 and 0 < T < 0.9 * lin_T):
                break
            fast = Maneuver(axis=np.asarray(man.axis, float), angle=man.angle, alpha=4.0 * man.angle / T**2,
                            name=f"{man.name}-in-{T:.2f}s")
            bound = flexible_min_time(
                task.nominal_model, fast, tuple(int(i) for i in self.act_idx), self.dt, margin=margin,
                x0=nominal_initial_state(task), horizon=horizon, return_command=True, target_offset=self.x_star,
                path_limit=self.path,
            )
            if bound["n_steps"] is None:
                break
            lin_T, N = fast.duration, int(bound["n_steps"])
            u = bound["command"][:, self.act_idx]
            miss, xs_nl = self._nonlinear_miss(task, fast, u)
            self.relinearization.append((fast.duration, N, miss))
            if miss < best[0] and miss < 0.5 * self.relinearization[0][2]:
                best = (miss, fast, N, u, bound["states"], xs_nl)
        _, self.linearization, self.n_lp, self.u_lp, self.x_lp, self._first_shot = best

    def _nonlinear_miss(self, task, lin, u_act):
        """(miss, states) of the command u_act (N, n_act) flown open loop on the nominal
        nonlinear model, in the coordinates about ``lin``: :meth:`_terminal_miss` of its end."""
        from scole_gym.bounds import target_state

        N = len(u_act)
        u = np.zeros((N, 5))
        u[:, self.act_idx] = u_act
        xs = self._simulate_nonlinear(task, u, lin)
        return self._terminal_miss(task, xs[N], target_state(lin, N * self.dt, self.n_p) + self.x_star), xs

    def _terminal_miss(self, task, x_N, target):
        """max |x_N - target| / state_scale over the states the LP constrains."""
        from scole_gym.bounds import constrained_states

        rows, _ = constrained_states(task.nominal_model, self.dt)
        return float(np.max(np.abs((x_N - target) / self.state_scale)[rows]))

    def _simulate_nonlinear(self, task, u, lin=None):
        """The nominal nonlinear model (the env's integrator) under the command u (N, 5) from the
        nominal initial state: the states (N + 1, n_x) in the LP's coordinates (about ``lin``,
        default ``self.linearization``)."""
        from scole_gym.envs.simulators import NonlinearSim as _NonlinearSim

        lin = self.linearization if lin is None else lin
        sim = _NonlinearSim(task.nominal_model, lin, task.opts, False, 1)
        t = task.dt * np.arange(len(task.C0_table))
        sim.set_tables(lin.dcm(t), np.asarray(lin.omega(t)).reshape(len(t), 3))
        sim.reset(0, nominal_initial_state(task)[None, :])
        xs = [sim.deviation()[0]]
        for k in range(len(u)):
            sim.step(u[k][None, :])
            xs.append(sim.deviation()[0])
        return np.array(xs)

    def _correct_for_nonlinear(self, task, margin, horizon):
        """Successive convexification of the LP command on the nonlinear plant
        (:func:`baselines.scvx.convexify`): linearize the env's own integrator about the
        trajectory the command flies, solve the LP of that model for the nearest command within
        a trust region (with a virtual control on the terminal condition), fly it, and repeat
        until the flight ends within ``tolerance`` of the target.  The best command is kept
        either way, and ``x_lp`` becomes its nonlinear flight, which the feedback tracks.
        ``correction``: the terminal misses of the accepted iterates, the LPs solved and
        whether it converged.
        """
        from scole_gym.bounds import _model_key, _path_constraint, constrained_states, target_state

        from .scvx import NonlinearShooting, convexify

        model = task.nominal_model
        x0 = nominal_initial_state(task)
        lin = self.linearization
        key = (_model_key(model), self.maneuver.name, tuple(self.maneuver.axis), self.maneuver.angle, lin.alpha,
               tuple(self.act_idx), self.dt, float(margin), float(horizon), tuple(np.round(x0, 15)), self._max_iterations,
               self._tolerance, self.path)
        if key in _CORRECTIONS:
            self.correction, self.n_lp, self.u_lp, self.x_lp = _CORRECTIONS[key]
            return
        act = [int(i) for i in self.act_idx]
        rows, _ = constrained_states(model, self.dt)
        n_p, n_x = self.n_p, self.n_x
        target = lambda M: target_state(lin, M * self.dt, n_p) + self.x_star  # noqa: E731
        u = np.zeros((self.n_lp, 5))
        u[:, act] = self.u_lp
        res = convexify(NonlinearShooting(model, lin, self.dt), u, x0, target, margin * model.u_max, act, rows,
                        self.state_scale, path=_path_constraint(self.maneuver, n_x, self.dt, self.path),
                        tolerance=self._tolerance, max_iterations=self._max_iterations, xs0=self._first_shot, dt=self.dt)
        self.correction = {"terminal_miss": res["terminal_miss"], "n_steps": res["n_steps"], "iterations": res["iterations"],
                           "converged": res["converged"]}
        self.n_lp = int(res["n_steps"])
        self.u_lp = res["u"][:, self.act_idx]
        self.x_lp = res["states"]
        _CORRECTIONS[key] = (self.correction, self.n_lp, self.u_lp, self.x_lp)

    def reset(self):
        """Nothing to reset: the step index is read from the observation's time entry."""

    @property
    def closed_loop_spectral_radius(self):
        return float(np.max(np.abs(np.linalg.eigvals(self.A - self.B @ self.K))))

    # ---- observation decoding (the observation's attitude and rates are relative to the target)
    def to_model_coordinates(self, x_target, k):
        """The perturbation state about the bang-bang nominal at step k (the LP's coordinates)
        of a state relative to the target (the observation's), as the env converts it."""
        n_p = self.n_p
        x = np.array(x_target, dtype=float)
        # -rotvec_from_dcm(rotvec_to_dcm(x[:3]) @ C_T @ C0[k]'), in scalars
        e0, e1, e2 = relative_rotvec_one(x[:3].tolist(), self._rel_list[k])
        x[0], x[1], x[2] = -e0, -e1, -e2
        x[3 + n_p : 6 + n_p] -= self._om0[k]
        return x

    # ---- control ----------------------------------------------------------------------------
    def command(self, obs):
        """The whole command on the env's actuators (physical units) for one observation."""
        x_tgt = self.decode_state(obs)
        k = max(self.step_index(obs), 0)
        if k < self.n_lp:
            e = self.to_model_coordinates(x_tgt, k) - self.x_lp[k]
            return self.u_lp[k] - self.K @ e
        return self.u_star - self.K @ (x_tgt - self.x_star)

    def commands(self, obs):
        """:meth:`command` of every row of a batch ``(n, obs_dim)``, in array operations."""
        from scole_gym.physics.rotation import relative_rotvec_rows

        x = self.decode_states(obs)
        k = np.maximum(self.step_indices(obs), 0)
        # K @ e row by row (stacked matrix-vector products): what command() computes for each row
        u = self.u_star - np.matmul(self.K, (x - self.x_star)[:, :, None])[:, :, 0]
        lp = k < self.n_lp
        if lp.any():  # to_model_coordinates, batched
            kk, xm, n_p = k[lp], x[lp], self.n_p
            xm[:, :3] = -relative_rotvec_rows(xm[:, :3], np.asarray(self._rel_list)[kk])
            xm[:, 3 + n_p : 6 + n_p] -= self._om0[kk]
            u[lp] = self.u_lp[kk] - np.matmul(self.K, (xm - self.x_lp[kk])[:, :, None])[:, :, 0]
        return u
