"""Lower bounds on the slew time that every result is compared with (``docs/scole.md`` section 5).

Both are for the *same actuators* as the controller being judged:

* :func:`~scole_gym.bounds.rigid.rigid_min_time`: the rigid-body time-optimal rest-to-rest time
  (the bang-bang eigen-axis time with the shuttle moments alone, a linear program on a rigid
  model otherwise);
* :func:`~scole_gym.bounds.flexible.flexible_min_time`: the shortest horizon of whole control
  intervals for which bounded inputs bring *every* state, rigid and elastic, exactly to rest at
  the target on the discretized perturbation model (a linear-programming feasibility problem,
  HiGHS).

:func:`~scole_gym.bounds.environment.lower_bounds` gives both for an environment, cached.  They
are exact bounds of their *linear* models on the control grid, not of the nonlinear equations:
:func:`~scole_gym.bounds.open_loop.open_loop_error` flies a bound's command on the nonlinear
equations (``python benchmarks/bounds_linearization.py``; the numbers in
``docs/results/README.md``).

A bound problem is a :class:`~scole_gym.bounds.spec.BoundSpec` (frozen, validated, the cache's
key); the bound functions take one in place of their keyword arguments.  The modules:

* :mod:`~scole_gym.bounds.spec`: the specification and its validation;
* :mod:`~scole_gym.bounds.cache`: the cache (:func:`cache_info`, :func:`cache_clear`);
* :mod:`~scole_gym.bounds.lp`: the linear program (HiGHS) and its path constraint;
* :mod:`~scole_gym.bounds.search`: the horizon search;
* :mod:`~scole_gym.bounds.rigid`, :mod:`~scole_gym.bounds.flexible`: the bounds;
* :mod:`~scole_gym.bounds.environment`: both for an environment;
* :mod:`~scole_gym.bounds.open_loop`: the linearization error of a bound's command.
"""

from ..envs.problem import ACTUATORS, DEFAULT_CONTROL_DT
from ..physics.rotation import rotvec_from_dcm
from .cache import cache_clear, cache_info
from .environment import lower_bounds, nominal_initial_state
from .flexible import constrained_states, flexible_feasible, flexible_min_time, target_state
from .lp import PATH_CHECK_INTERVAL_S, PATH_TOLERANCE
from .open_loop import open_loop_error
from .rigid import attitude_controllable, rigid_min_time
from .spec import BOUNDS, LINEARIZATIONS, SPEC_FORMAT, BoundSpec

# the private names of the module this package was, which baselines.time_optimal,
# baselines.scvx and the tests import from scole_gym.bounds
from .cache import _model_key  # noqa: F401
from .flexible import _path_constraint  # noqa: F401
from .lp import _LinearProblem  # noqa: F401
from .search import _first_feasible  # noqa: F401

__all__ = [
    "ACTUATORS",
    "BOUNDS",
    "DEFAULT_CONTROL_DT",
    "LINEARIZATIONS",
    "PATH_CHECK_INTERVAL_S",
    "PATH_TOLERANCE",
    "SPEC_FORMAT",
    "BoundSpec",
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

