"""The rigid-body lower bound (``docs/scole.md`` section 5): :func:`rigid_min_time`, the
time-optimal rest-to-rest time of the rigid structure (the bang-bang eigen-axis time with the
shuttle moments alone, a linear program on a rigid model otherwise), and
:func:`attitude_controllable`, whether actuators give moments about every axis.
"""

from __future__ import annotations

import math

import numpy as np

from ..envs.problem import ACTUATORS, DEFAULT_CONTROL_DT
from ..physics.rotation import rotvec_from_dcm, rotvec_to_dcm, skew
from .cache import cached
from .lp import _LinearProblem
from .search import _first_feasible
from .spec import BoundSpec, actuator_indices, check_dt, resolve_maneuver, spec_alone, steps

__all__ = ["attitude_controllable", "rigid_min_time"]

#: rigid_min_time's methods
METHODS = ("auto", "bang-bang", "lp")


def _lever_arm(model):
    """The reflector c.m. relative to the point the rigid body turns about (c.m. / ball joint)."""
    dyn = model.dynamics
    return dyn.refl_pos - dyn.S0 / dyn.m if model.config == "orbit" else dyn.refl_pos


def attitude_controllable(model, actuators):
    """Whether the actuators give moments about every axis (rank 3 of the rigid moment map
    [I | skew(r)[:, :2]]).  The reflector forces alone give none about the lever arm r (close to
    the LOS): the attitude of the free rigid body is then not controllable at rest, and a finite
    N comes from couplings that are weak or artifacts of the linearization -- in orbit the slew
    linearization's gyroscopic coupling with the (not flown) nominal rate, or the slow
    gravity-gradient variation; in the laboratory the weight's moment.  Treat such a number with
    caution."""
    act = list(actuator_indices(actuators))
    B_u = np.concatenate([np.eye(3), skew(_lever_arm(model))[:, :2]], axis=1)[:, act]
    sv = np.linalg.svd(B_u / np.abs(B_u).max(), compute_uv=False)
    return bool(len(sv) >= 3 and sv[2] > 1e-9 * sv[0])


def _rigid_problem(model, maneuver, act, dt, n_steps):
    """Rigid rest-to-rest model about rest at the target, exact zero-order-hold discretization.

    State [phi (3), omega (3)]: phi the attitude error relative to the target (body axes), omega
    the body rate.  ``J omega' = M + r x F + tau_g(C)``: J the rigid inertia of the undeformed
    structure (about the system c.m. in orbit, about the ball joint B in the laboratory), r the
    reflector c.m. relative to that point, F = [Fx, Fy, 0]; tau_g the moment of the weight in the
    laboratory, linearized about the target attitude (affine: its value there plus its gradient).
    Linearizations: phi' = omega (exact for a rotation about a fixed axis, such as the eigen-axis
    slew); the gyroscopic term omega x J omega (second order in the rate) is dropped, and so is the
    orbit's gravity-gradient torque (~1e-3 of the shuttle moment limits).
    """
    import scipy.linalg as sla

    dyn = model.dynamics
    J = dyn.rigid_inertia
    r = _lever_arm(model)  # the lab positions are relative to B, the pivot
    B_u = np.concatenate([np.eye(3), skew(r)[:, :2]], axis=1)
    C_T = maneuver.dcm(maneuver.duration)
    tau = np.asarray(dyn.rigid_gravity_torque(C_T), float)
    K_g = np.zeros((3, 3))
    h = 1e-6
    for j in range(3):  # gradient of the weight's moment wrt the attitude error (exp(-skew) convention)
        e = np.zeros(3)
        e[j] = h
        K_g[:, j] = (dyn.rigid_gravity_torque(rotvec_to_dcm(e) @ C_T) - dyn.rigid_gravity_torque(rotvec_to_dcm(-e) @ C_T)) / (2 * h)
    Jinv = np.linalg.inv(J)
    n = 6 + 5 + 1
    Aug = np.zeros((n, n))
    Aug[0:3, 3:6] = np.eye(3)
    Aug[3:6, 0:3] = Jinv @ K_g
    Aug[3:6, 6:11] = Jinv @ B_u
    Aug[3:6, 11] = Jinv @ tau
    E = sla.expm(Aug * dt)
    Phi = np.broadcast_to(E[:6, :6], (n_steps, 6, 6))
    Gamma = np.broadcast_to(E[:6, 6:11], (n_steps, 6, 5))
    c = np.broadcast_to(E[:6, 11], (n_steps, 6))
    x0 = np.zeros(6)
    x0[:3] = -rotvec_from_dcm(maneuver.dcm(0.0) @ C_T.T)
    return _LinearProblem(Phi, Gamma, c, x0, lambda N: np.zeros(6), model.u_max, act)

def rigid_min_time(model, maneuver_spec="roll20", actuators="shuttle", dt=None, method="auto"):
    """Rigid-body time-optimal rest-to-rest time (s) for ``actuators``.

    Args:
        model: a :class:`~scole_gym.physics.SCOLEModel`, or a rigid
            :class:`~scole_gym.bounds.spec.BoundSpec` (``spec.rigid()``; then pass none of
            ``maneuver_spec``, ``actuators`` and ``dt``: the spec's, its ``dt`` a whole interval).
        maneuver_spec: ``"roll20"``, ``"pitch90"``, ``"hold"``, ``(axis, angle_deg)`` or a Maneuver.
        actuators: ``"shuttle"``, ``"both"``, ``"reflector"`` or indices into [Mx, My, Mz, Fx, Fy].
        dt: control interval.  None: continuous time for the bang-bang (the LP then uses the
            config's default control interval); given: whole intervals (the time rounded up).
        method: ``"auto"`` (bang-bang for the shuttle moments alone, LP otherwise),
            ``"bang-bang"`` (the eigen-axis minimum with the full nonlinear rigid dynamics; needs
            the shuttle moments) or ``"lp"`` (the shortest horizon of the rigid linear model of
            :func:`_rigid_problem`, an unconstrained-path minimum bisected from the bang-bang
            time; ``inf`` if the actuators cannot do the maneuver).
    """
    if isinstance(model, BoundSpec):
        spec = spec_alone(model, {"maneuver_spec": (maneuver_spec, "roll20"), "actuators": (actuators, "shuttle"),
                                  "dt": (dt, None)})
        if spec.bound != "rigid":
            raise ValueError(f"rigid_min_time needs a rigid BoundSpec (spec.rigid()), got bound={spec.bound!r}")
        model, man, act, dt = spec.model, spec.maneuver, spec.actuators, spec.dt
    else:
        man = resolve_maneuver(model, maneuver_spec)
        act = actuator_indices(actuators)
    if method not in METHODS:
        raise ValueError(f"method={method!r} is not allowed; allowed: {list(METHODS)}")
    if dt is not None:
        dt = check_dt(dt)
    if man.angle == 0.0:
        return 0.0
    if method == "auto":
        method = "bang-bang" if tuple(act) == ACTUATORS["shuttle"] else "lp"
    if method == "bang-bang":
        if not set(ACTUATORS["shuttle"]) <= set(act):
            raise ValueError(f"the bang-bang rigid time needs the shuttle moments; actuators={act!r}")
        T = man.duration
        return T if dt is None else steps(T, dt) * dt
    dt_lp = DEFAULT_CONTROL_DT[model.config] if dt is None else dt
    spec = BoundSpec(model, man, act, dt_lp, bound="rigid")
    return cached(spec, lambda: _rigid_lp(spec))


def _rigid_lp(spec):
    """The rigid LP's shortest horizon (s) of a rigid specification, ``inf`` where there is none."""
    model, man, dt = spec.model, spec.maneuver, spec.dt
    T = model.maneuver((man.axis, math.degrees(man.angle))).duration
    n_max = max(4 * steps(T, dt), 20)
    prob = _rigid_problem(model, man, spec.actuators, dt, n_max)
    # feasibility of the rigid LP is monotone in N: a bisection from the bang-bang time
    N, _, _, _ = _first_feasible(prob, model.u_max, steps(T, dt), fine_until=0)
    return math.inf if N is None else N * dt
