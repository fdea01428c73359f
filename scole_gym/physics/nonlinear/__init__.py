"""Hybrid nonlinear equations of motion: Eq. (18) (orbit) and Eq. (33) (laboratory) of
Meirovitch, Quinn and Norris (1984).

Both are Lagrange's equations in quasi-coordinates (``docs/scole.md`` section 3) for the
discretized, modally reduced structure, with a quaternion attitude, obtained by Kane's method on
the mass points and rotary inertias of :class:`~scole_gym.physics.structure.MassModel`; the mass
matrix M(q) is kept whole, so energy and angular momentum are conserved to integration accuracy.

State ``x = [quat (4), zeta (n_p), w (3 + n_p)]``, ``w = [omega (body), zeta_dot]``; orbit
``zeta = eta`` (the elastic modal coordinates), laboratory ``zeta = [eta, eta_c]`` (plus the cable's
coordinates).  Inputs ``u = [Mx, My, Mz, Fx, Fy]``: shuttle moments (N m) and reflector forces (N)
at the reflector c.m., all in body axes.  Every function is batched (a leading axis) and analytic,
so complex-step differentiation gives its exact Jacobian.  The frames, gravity, cable and friction
models: ``docs/physics.md``.

The package's modules: :mod:`~scole_gym.physics.nonlinear.base` (:class:`NonlinearDynamics`:
the tensors of the reduced structure, the state layout, the fitted equations that one state
and a batch are stepped through), :mod:`~scole_gym.physics.nonlinear.orbit` (:class:`OrbitDynamics`, Eq. 18),
:mod:`~scole_gym.physics.nonlinear.lab` (:class:`LabDynamics`, Eq. 33),
:mod:`~scole_gym.physics.nonlinear.lawson` (:class:`LawsonRK4`, the integrator of one state or a
batch in lockstep) and :mod:`~scole_gym.physics.nonlinear.batched` (:class:`BatchedLawsonRK4`,
a batch of copies, each on its own time, command and structure).  Each is imported from here
(``from scole_gym.physics.nonlinear import LabDynamics``).
"""

from .base import NonlinearDynamics
from .batched import BatchedLawsonRK4
from .lab import LabDynamics
from .lawson import LawsonRK4
from .orbit import OrbitDynamics

__all__ = ["NonlinearDynamics", "OrbitDynamics", "LabDynamics", "LawsonRK4", "BatchedLawsonRK4"]
