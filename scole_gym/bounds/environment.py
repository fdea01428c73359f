"""Both lower bounds for an environment: :func:`lower_bounds` (its actuators, control interval,
maneuver, nominal model and nominal initial state), cached, and :func:`nominal_initial_state`.
"""

from __future__ import annotations

import math

from ..envs.problem import problem_of
from ..physics.maneuver import PRESETS
from .cache import cached
from .flexible import flexible_min_time
from .rigid import rigid_min_time
from .spec import BoundSpec, actuator_name, steps

__all__ = ["lower_bounds", "nominal_initial_state"]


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
    act = tuple(int(i) for i in problem.act_idx)
    dt = float(problem.dt)
    x0 = problem.initial_state()
    horizon = float(problem.max_time_s) + dt
    spec = BoundSpec(model, man, act, dt, x0=x0, horizon=horizon if linearization == "slew" else None,
                     linearization=linearization)

    def build():
        flex = flexible_min_time(spec)
        shuttle_cont = rigid_min_time(model, man, "shuttle")
        return {
            "rigid_min_time_s": rigid_min_time(model, man, act, dt=dt),
            "rigid_min_time_shuttle_s": steps(shuttle_cont, dt) * dt,
            "rigid_min_time_shuttle_continuous_s": shuttle_cont,
            "flexible_min_time_s": flex["min_time_s"],
            "flexible_n_steps": flex["n_steps"],
            "attitude_controllable": flex["attitude_controllable"],
            "dt": dt,
            "actuators": actuator_name(act),
            "n_modes": model.n_modes,
            "maneuver": man.name if man.name in PRESETS else (tuple(man.axis.tolist()), math.degrees(man.angle)),
            "linearization": linearization,
        }

    # the flexible bound's specification defines the rest (the rigid ones: its rigid counterparts)
    return dict(cached(("lower_bounds", spec), build))
