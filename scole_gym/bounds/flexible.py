"""The flexible lower bound (``docs/scole.md`` section 5): :func:`flexible_min_time`, the
shortest horizon of whole control intervals for which bounded inputs bring *every* state, rigid
and elastic, exactly to rest at the target on the discretized perturbation model (a
linear-programming feasibility problem, HiGHS), and :func:`flexible_feasible`, its LP at one
horizon.  A problem is a :class:`~scole_gym.bounds.spec.BoundSpec`; the keyword arguments build
one.
"""

from __future__ import annotations

import math

import numpy as np

from ..envs.library import perturbation_model
from ..physics.perturbation import PerturbationModel
from ..physics.rotation import rotvec_from_dcm, rotvec_to_dcm
from .cache import cached
from .lp import _LinearProblem
from .rigid import attitude_controllable, rigid_min_time
from .search import extend_horizon
from .spec import BoundSpec, spec_alone, steps, with_modes

__all__ = ["constrained_states", "flexible_feasible", "flexible_min_time", "target_state"]

#: flexible_min_time's problem options and their defaults (a BoundSpec passed instead has them all)
_OPTIONS = {"maneuver_spec": "roll20", "actuators": "both", "dt": 0.05, "n_modes": None, "margin": 1.0,
            "linearization": "slew", "x0": None, "horizon": None, "max_mode_hz": None, "target_offset": None,
            "path_limit": None}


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



def _rest_model(model, C_T, dt, horizon):
    """The perturbation model about rest at the target attitude C_T over ``horizon`` s, cached
    (the key holds the model)."""
    key = ("rest-model", model, tuple(np.round(C_T, 15).ravel()), dt, horizon)

    def build():
        rest = _RestAt(C_T)
        # one Magnus substep per interval: at rest the coefficients vary only with the orbit (2 n t)
        return PerturbationModel(model.dynamics, rest, _zero_command, dt, horizon, n_substeps=1, feedforward=False)

    return cached(key, build)


def _flexible_problem(spec, horizon):
    """The LP of ``spec`` on its perturbation model discretized over ``horizon`` s."""
    model, maneuver, dt = spec.model, spec.maneuver, spec.dt
    n_p = model.dynamics.n_p
    n_x = 6 + 2 * n_p
    rows, _ = constrained_states(model, dt, spec.max_mode_hz)
    x0 = np.zeros(n_x) if spec.x0 is None else np.asarray(spec.x0, float)
    path = _path_constraint(maneuver, n_x, dt, spec.path_limit)
    tols = {"path_tolerance": spec.path_tolerance, "path_check_interval_s": spec.path_check_interval_s}
    if spec.linearization == "slew":
        pm = perturbation_model(model, maneuver, dt, horizon, feedforward=False)
        prob = _LinearProblem(pm.Phi, pm.Gamma, pm.c, x0, lambda N: target_state(maneuver, N * dt, n_p), model.u_max,
                              spec.actuators, rows, path, **tols)
    else:
        C_T = maneuver.dcm(maneuver.duration)
        pm = _rest_model(model, C_T, dt, horizon)
        # the initial state (perturbation coordinates about the maneuver at t = 0) relative to the target
        xr = x0.copy()
        C = rotvec_to_dcm(x0[:3]) @ maneuver.dcm(0.0)
        xr[:3] = -rotvec_from_dcm(C @ C_T.T)
        xr[3 + n_p : 6 + n_p] = x0[3 + n_p : 6 + n_p] + maneuver.omega(0.0)
        prob = _LinearProblem(pm.Phi, pm.Gamma, pm.c, xr, lambda N: np.zeros(n_x), model.u_max, spec.actuators, rows,
                              path, **tols)
    prob.dt = dt
    if spec.target_offset is not None:
        off = np.asarray(spec.target_offset, float)
        prob.target = lambda M, t0=prob.target, off=off: t0(M) + off
    return prob


def _spec(model, options):
    """A BoundSpec from a bound function's arguments (``options``: {name: value} of
    :data:`_OPTIONS`' names), or ``model`` itself when it is one and no option is given."""
    if isinstance(model, BoundSpec):
        if model.bound != "flexible":
            raise ValueError(f"the flexible bound needs a flexible BoundSpec, got bound={model.bound!r}")
        return spec_alone(model, {k: (v, _OPTIONS[k]) for k, v in options.items()})
    options = dict(options)
    model = with_modes(model, options.pop("n_modes", None))
    man, act, dt = options.pop("maneuver_spec"), options.pop("actuators"), options.pop("dt")
    return BoundSpec(model, man, act, dt, **options)


def flexible_feasible(model, maneuver_spec="roll20", actuators="both", dt=0.05, n_steps=None, *, margin=1.0,
                      linearization="slew", x0=None, horizon=None, max_mode_hz=None):
    """The LP of :func:`flexible_min_time` at one horizon: (feasible, command (N, 5) or None).

    For checking a bound (``flexible_feasible(..., result["infeasible_at"])`` is False) or for a
    command of a chosen length.  The discretization's horizon must cover ``n_steps``.  ``model``
    may be a :class:`~scole_gym.bounds.spec.BoundSpec` instead (``flexible_feasible(spec,
    n_steps=N)``; its target offset and path limit included).
    """
    if n_steps is None:
        raise ValueError("flexible_feasible needs n_steps (the horizon in control intervals), got None")
    spec = _spec(model, {"maneuver_spec": maneuver_spec, "actuators": actuators, "dt": dt, "margin": margin,
                         "linearization": linearization, "x0": x0, "horizon": horizon, "max_mode_hz": max_mode_hz})
    horizon = max(spec.horizon_s, (int(n_steps) + 1) * spec.dt)
    prob = _flexible_problem(spec, horizon)
    ok, u, _ = prob.solve(int(n_steps), spec.margin * spec.model.u_max)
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
    (a :class:`~scole_gym.physics.SCOLEModel`, or a :class:`~scole_gym.bounds.spec.BoundSpec`
    holding all the options below but ``return_command``), ``maneuver_spec`` (preset,
    ``(axis, angle_deg)`` or a Maneuver), ``actuators`` (``"both"``, ``"shuttle"``, ``"reflector"``
    or indices), ``dt`` (s), ``n_modes`` (None: the model's), ``return_command``, ``margin`` (1 for
    the bound), ``x0``, ``target_offset``, ``path_limit`` (rad), ``max_mode_hz``, ``horizon`` (s),
    ``linearization`` (``"slew"`` or ``"target"``); what each does: ``docs/scole.md`` section 5.

    Returns a dict: ``min_time_s`` (N dt, or ``inf``), ``n_steps``, ``feasible_at``, ``infeasible_at``,
    the options used, ``attitude_controllable``, ``residual``, ``lp_status`` and, with ``return_command``,
    ``command`` (N, 5; N m / N), ``states`` (N + 1, n_x) and ``target`` (the required x_N).
    """
    spec = _spec(model, {"maneuver_spec": maneuver_spec, "actuators": actuators, "dt": dt, "n_modes": n_modes,
                         "margin": margin, "linearization": linearization, "x0": x0, "horizon": horizon,
                         "max_mode_hz": max_mode_hz, "target_offset": target_offset, "path_limit": path_limit})
    res = dict(cached(spec, lambda: _solve(spec)))
    if not return_command:
        for k in ("command", "states", "target"):
            res.pop(k, None)
    else:
        for k in ("command", "states", "target"):
            if k in res:
                res[k] = res[k].copy()
    return res


def _search_start(spec):
    """The first horizon N :func:`flexible_min_time` tries: a little below the rigid bound of the
    same actuators (the flexible one may undercut it by an interval: the discretization), at the
    bang-bang time without one (the reflector forces alone), or, with a path limit, the free LP's
    N (a lower bound of the constrained one)."""
    model, man, act, dt = spec.model, spec.maneuver, spec.actuators, spec.dt
    rigid = rigid_min_time(model, man, act, dt) if attitude_controllable(model, act) else math.inf
    start = int(0.9 * rigid / dt) if math.isfinite(rigid) else max(1, steps(man.duration, dt))
    if spec.path_limit is not None:
        free = flexible_min_time(spec.replace(path_limit=None))
        if free["n_steps"] is not None:
            start = free["n_steps"]
    return start


def _solve(spec):
    """:func:`flexible_min_time`'s result dict (with ``command``, ``states`` and ``target`` where
    feasible), the horizon doubled while the LP is infeasible over it."""
    model, man, act, dt = spec.model, spec.maneuver, spec.actuators, spec.dt
    rows, free_modes = constrained_states(model, dt, spec.max_mode_hz)
    start = _search_start(spec)
    # infeasible over the whole horizon: extend it while it is shorter than 4 bang-bang times
    # (beyond that, the actuators cannot do it: e.g. the reflector forces alone)
    N, u, info_n, info_below, prob = extend_horizon(lambda h: _flexible_problem(spec, h), spec.margin * model.u_max,
                                                    start, 2 * max(start, 1), spec.horizon_s,
                                                    max(4.0 * man.duration, 20.0))
    out = {
        "min_time_s": math.inf if N is None else N * dt,
        "n_steps": N,
        "feasible_at": N,
        "infeasible_at": None if N is None else N - 1,
        "dt": dt,
        "actuators": tuple(act),
        "margin": float(spec.margin),
        "linearization": spec.linearization,
        "n_modes": model.n_modes,
        "lp_status": (info_n.get("status"), info_below.get("status")),
        "attitude_controllable": attitude_controllable(model, act),
        "free_modes": tuple(int(i) for i in free_modes),
        "path_limit": spec.path_limit,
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
