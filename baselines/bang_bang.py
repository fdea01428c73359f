"""The open-loop rigid-body bang-bang slew, and the base class of the baselines.

Every baseline is built with ``Name.from_env(env)`` (``env`` may be wrapped) from the
environment's *nominal* model and its own discretization only (never from a randomized truth),
and acts through the stable-baselines3 interface
``predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)``,
reading nothing but the observation.  ``reset()`` is a no-op for these memoryless controllers.

``predict`` takes one observation (1-D) or a batch (``(n, obs_dim)``, one row per copy of a
batched env, :class:`agents.batched.BatchedVecEnv`); a batch goes through :meth:`Baseline.commands`,
which :class:`BangBang`, :class:`~baselines.LQR`, :class:`~baselines.TrackingLQR` and
:class:`~baselines.TimeOptimal` compute in array operations that give every row, bit for bit,
what :meth:`Baseline.command` gives it alone (``tests/baselines/test_batch_predict.py``).
"""

from __future__ import annotations

import numpy as np

from scole_gym.envs.problem import problem_of
from scole_gym.wrappers import asinh_round_trip64

__all__ = ["BangBang", "Baseline"]

def task_of(env):
    """The :class:`~scole_gym.envs.task.SlewTask` of a (possibly wrapped) single SCOLE env."""
    task = getattr(getattr(env, "unwrapped", env), "task", None)
    if task is None or getattr(task, "n_envs", 1) != 1:
        raise ValueError(f"expected a single scole_gym slew environment (OrbitSlew-v0 / LabSlew-v0), got {env!r}")
    return task


def _interval_means(u0, dt, n, breakpoints, order=4):
    """Mean of u0 over [k dt, (k+1) dt] for k < n, exact for piecewise polynomials of degree
    < 2 order between the breakpoints."""
    x, w = np.polynomial.legendre.leggauss(order)
    out = np.zeros((n, 5))
    bps = np.asarray(breakpoints, dtype=float)
    for k in range(n):
        a, b = k * dt, (k + 1) * dt
        cuts = [a] + [p for p in bps if a + 1e-12 < p < b - 1e-12] + [b]
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            h = 0.5 * (hi - lo)
            out[k] += (h * w) @ np.asarray(u0(lo + h * (x + 1.0)), dtype=float)
        out[k] /= dt
    return out


class Baseline:
    """Common decoding of the observation; subclasses implement :meth:`command`.

    A baseline states the env options it needs in two class attributes, which every evaluator
    reads (none of them lists the baselines):

    * :attr:`env_options`: the options it cannot run without.  ``__init__`` raises ``ValueError``
      on an env made otherwise (:meth:`require` reads them from here), and
      :func:`scole_gym.evaluation.evaluate` makes its env with them set when it is given the
      controller, its class or its ``from_env`` (an option of ``env_kwargs`` that says otherwise
      is a ``ValueError`` naming both values, :func:`scole_gym.controller_options.controller_env_kwargs`).
    * :attr:`compared_with`: the options it is flown with in the comparisons where it runs on
      either value (``bang-bang`` and ``lqr`` on ``reference="bang-bang"``).

    ``baselines.ENV_OPTIONS[name]`` is the two together: what ``evaluate.py --controllers NAME``
    and ``agents.report.compare`` set for a baseline named on their command line.
    """

    name = "baseline"
    #: the env options this controller needs (``{}``: it runs on any env)
    env_options = {}
    #: the env options it is compared on besides :attr:`env_options`, where it runs on either value
    compared_with = {}

    def __init__(self, task):
        """``task``: the env's task or its :class:`~scole_gym.envs.problem.SlewProblem` (the
        controller reads the problem only)."""
        problem = problem_of(task)
        self.dt = float(problem.dt)
        self.max_time_s = float(problem.max_time_s)
        self.act_idx = np.asarray(problem.act_idx)
        self.u_max = np.asarray(problem.u_max, dtype=float)
        self.u_max_act = self.u_max[self.act_idx]
        self.state_scale = np.asarray(problem.state_scale, dtype=float)
        self.n_x = len(self.state_scale)
        self.feedforward = bool(problem.feedforward)
        self.observation_kind = problem.observation
        self.reference = "bang-bang" if problem.feedforward else "none"
        self.max_steps = int(problem.max_steps)
        self.maneuver_duration = float(problem.maneuver.duration)
        #: the observation's layout (the problem's): its size and where its ``t / max_time_s`` entry lies
        self.obs_dim = int(problem.obs_dim)
        self.time_index = int(problem.time_index)

    @staticmethod
    def require(task, who, reference=None, observation=None, why=""):
        """Raise ValueError unless the env (its task or problem) was made with this ``reference``
        / ``observation``."""
        problem = problem_of(task)
        ref = "bang-bang" if problem.feedforward else "none"
        if reference is not None and ref != reference:
            raise ValueError(f"{who} needs the env created with reference={reference!r}{why}; got reference={problem.reference!r}")
        if observation is not None and problem.observation != observation:
            raise ValueError(f"{who} needs observation={observation!r}, got observation={problem.observation!r}")

    @classmethod
    def from_env(cls, env, **kwargs):
        """Build the controller for ``env`` (its nominal model and discretization)."""
        return cls(task_of(env), **kwargs)

    def reset(self):
        """Nothing to reset (the baselines are memoryless)."""

    # ---- observation decoding ---------------------------------------------------------------
    def step_index(self, obs):
        """k with t = k dt, from the observation's ``t / max_time_s`` entry (at :attr:`time_index`,
        the env's layout: :attr:`SlewProblem.time_index <scole_gym.envs.problem.SlewProblem.time_index>`)."""
        return int(round(float(obs[self.time_index]) * self.max_time_s / self.dt))

    def decode_state(self, obs):
        """The perturbation state x (physical units) of a ``observation="state"`` observation
        (linear units): its entries times the state scales, each entry as
        :func:`scole_gym.wrappers.asinh_round_trip64` gives it (the units to 1e-7 relative; the
        numbers the recorded results were made on)."""
        return asinh_round_trip64(obs, self.n_x) * self.state_scale

    def step_indices(self, obs):
        """:meth:`step_index` of every row of a batch ``(n, obs_dim)``: an ``(n,)`` int array."""
        return np.rint(np.asarray(obs, dtype=float)[:, self.time_index] * self.max_time_s / self.dt).astype(np.int64)

    def decode_states(self, obs):
        """:meth:`decode_state` of every row of a batch: ``(n, n_x)``."""
        return asinh_round_trip64(obs, self.n_x) * self.state_scale

    # ---- SB3 interface ----------------------------------------------------------------------
    def command(self, obs):
        """Feedback (reference "bang-bang") or whole command (reference "none") on the env's
        actuators, physical units, for one observation."""
        raise NotImplementedError

    def commands(self, obs):
        """:meth:`command` of every row of a batch ``(n, obs_dim)``: ``(n, n_act)``, physical
        units (here row by row; the memoryless baselines override it with array operations)."""
        return np.stack([self.command(o) for o in obs]).reshape(len(obs), len(self.act_idx))

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """The action (in [-1, 1], float32) for one observation (1-D) or a batch (2-D, through
        :meth:`commands`)."""
        obs = self.check_observation(observation)
        u = self.command(obs)[None, :] if obs.ndim == 1 else self.commands(obs)
        act = np.clip(u / self.u_max_act, -1.0, 1.0).astype(np.float32)
        return (act[0] if obs.ndim == 1 else act), state

    def check_observation(self, observation):
        """``observation`` as a float array, 1-D or a batch (2-D), of the env's :attr:`obs_dim`
        entries per row; ValueError naming its shape and what is allowed."""
        obs = np.asarray(observation, dtype=float)
        if obs.ndim not in (1, 2):
            raise ValueError(f"observation must be 1-D or a batch (2-D), got shape {obs.shape}")
        if obs.shape[-1] != self.obs_dim:
            raise ValueError(f"observation has shape {obs.shape}; allowed: {self.obs_dim} entries per row (the layout of the "
                             f"env this {type(self).__name__} was built for: observation={self.observation_kind!r}, "
                             f"{'with' if self.obs_dim > self.time_index + 2 else 'without'} the target's entries)")
        return obs

    def __call__(self, observation):
        return self.predict(observation)[0]


class BangBang(Baseline):
    """Open-loop rigid-body minimum-time slew (the zero-order maneuver of the env).

    * ``reference="bang-bang"``: the env already applies the bang-bang command, so the action
      is zero feedback.
    * ``reference="none"``: the action is the zero-order command u0(t) of
      ``model.reference_command(problem.maneuver)`` held over each control interval, scaled to the
      action.  It needs the shuttle moments.  ``hold="average"`` (the default) holds the mean
      of u0 over the interval (Gauss-Legendre on the pieces between the switching times), so
      every interval delivers the reference's impulse and the rigid body ends at rest;
      ``hold="midpoint"`` holds u0 at the interval midpoint, which gives an interval that
      straddles a switching time the value of one side only (on orbit roll20 at dt = 0.05 s
      that leaves a residual rate and about 1 deg of pointing error at the end of the record).

    Works with either observation, since it only reads the time entry.
    """

    name = "bang-bang"
    #: it runs on either reference; the comparisons fly it on the env's bang-bang
    compared_with = {"reference": "bang-bang"}
    HOLDS = ("average", "midpoint")

    def __init__(self, task, hold="average"):
        super().__init__(task)
        problem = problem_of(task)
        self.hold = hold
        if not self.feedforward:
            if not {0, 1, 2} <= set(self.act_idx.tolist()):
                raise ValueError(
                    f"BangBang with reference='none' needs the shuttle moments; actuators={problem.actuators!r}"
                )
            if hold not in self.HOLDS:
                raise ValueError(f"hold={hold!r} is not allowed; allowed: {list(self.HOLDS)}")
            u0 = problem.nominal_model.reference_command(problem.maneuver)
            n = self.max_steps + 1
            if hold == "midpoint":
                table = u0(self.dt * (np.arange(n) + 0.5))
            else:
                table = _interval_means(u0, self.dt, n, problem.maneuver.breakpoints)
            self.table = np.asarray(table, dtype=float)[:, self.act_idx]
        else:
            self.table = np.zeros((1, len(self.act_idx)))

    def command(self, obs):
        if self.feedforward:
            return self.table[0]
        k = min(max(self.step_index(obs), 0), len(self.table) - 1)
        return self.table[k]

    def commands(self, obs):
        if self.feedforward:
            return np.repeat(self.table[:1], len(obs), axis=0)
        return self.table[np.clip(self.step_indices(obs), 0, len(self.table) - 1)]
