"""Zero-order maneuvers: rest-to-rest rigid-body slews (the "open-loop, rigid body maneuver"
of Meirovitch, Quinn and Norris 1984).

The default is the minimum-time bang-bang eigen-axis slew of the rigid structure with the shuttle
moments: the structure rotates about a fixed axis e with angular acceleration +alpha then -alpha,
switching at half time.  The command that makes a rigid body do exactly that is

    M0(t) = J e theta''(t) + theta'(t)^2 e x (J e) - tau_g(t)

(J the rigid inertia about the c.m. in orbit, about the ball joint in the laboratory; tau_g the
moment of the weight in the laboratory).  alpha is the largest value for which every component of
M0 stays within the shuttle moment limits over the whole slew (``authority`` < 1 keeps a margin
for feedback).  For this family of commands that is the minimum time; for an axis other than a
principal one, it is the time-optimal *eigen-axis* slew, not the unconstrained time-optimal one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .rotation import quat_from_axis_angle, rotation_matrix

__all__ = ["Maneuver", "PRESETS", "bang_bang", "bang_bang_rates", "resolve_maneuver"]

PRESETS = {
    "roll20": (np.array([1.0, 0.0, 0.0]), 20.0),
    "pitch90": (np.array([0.0, 1.0, 0.0]), 90.0),
    "hold": (np.array([1.0, 0.0, 0.0]), 0.0),
}


@dataclass(frozen=True)
class Maneuver:
    """A rest-to-rest eigen-axis slew with a symmetric bang-bang acceleration profile.

    ``alpha`` in rad/s^2, ``angle`` in rad; ``duration = 2 sqrt(angle / alpha)`` (0 for a hold).
    All functions of time are vectorized; before 0 the structure is at rest at the initial
    attitude, after ``duration`` at rest at the target.
    """

    axis: np.ndarray
    angle: float
    alpha: float
    name: str = "custom"

    @property
    def duration(self) -> float:
        if self.angle == 0.0:
            return 0.0
        return 2.0 * math.sqrt(self.angle / self.alpha)

    @property
    def breakpoints(self):
        """Times where the acceleration jumps (integration pieces must not straddle them)."""
        T = self.duration
        return np.array([0.0, T / 2, T]) if T > 0 else np.array([0.0])

    @property
    def peak_rate(self) -> float:
        return self.alpha * self.duration / 2

    def theta(self, t):
        t = np.asarray(t, float)
        T, a = self.duration, self.alpha
        if T == 0:
            return np.zeros_like(t)
        tc = np.clip(t, 0.0, T)
        first = 0.5 * a * tc**2
        second = self.angle - 0.5 * a * (T - tc) ** 2
        return np.where(tc <= T / 2, first, second)

    def theta_dot(self, t):
        t = np.asarray(t, float)
        T = self.duration
        if T == 0:
            return np.zeros_like(t)
        return _theta_dot(t, T, self.alpha)

    def theta_ddot(self, t):
        t = np.asarray(t, float)
        T = self.duration
        if T == 0:
            return np.zeros_like(t)
        return _theta_ddot(t, T, self.alpha)

    def omega(self, t):
        """Nominal body angular velocity (for an eigen-axis slew body and inertial axis agree)."""
        return np.asarray(self.theta_dot(t))[..., None] * self.axis

    def omega_dot(self, t):
        return np.asarray(self.theta_ddot(t))[..., None] * self.axis

    def quat(self, t):
        return quat_from_axis_angle(self.axis, self.theta(t))

    def dcm(self, t):
        """Nominal inertial-to-body rotation C0(t)."""
        return np.swapaxes(rotation_matrix(self.quat(t)), -1, -2)

    @property
    def final_rotation(self):
        """Body-to-inertial rotation at the target (rotates the initial LOS onto the target LOS)."""
        return rotation_matrix(quat_from_axis_angle(self.axis, self.angle))

    def command(self, t, inertia, gravity_torque=None):
        """Zero-order shuttle moments M0(t) (body axes, N m) for a rigid body of this inertia."""
        Je = inertia @ self.axis
        gyro = np.cross(self.axis, Je)
        td = np.asarray(self.theta_dot(t))[..., None]
        tdd = np.asarray(self.theta_ddot(t))[..., None]
        M = tdd * Je + td**2 * gyro
        if gravity_torque is not None:
            M = M - gravity_torque(self.dcm(t))
        return M


def _theta_dot(t, T, a):
    """The bang-bang slew's rate at times ``t`` for durations ``T`` > 0 and accelerations ``a``
    (numbers or arrays of one shape): :meth:`Maneuver.theta_dot`'s formula."""
    tc = np.clip(t, 0.0, T)
    return np.where(tc <= T / 2, a * tc, a * (T - tc)) * ((t >= 0) & (t <= T))


def _theta_ddot(t, T, a):
    """The bang-bang slew's acceleration (:meth:`Maneuver.theta_ddot`'s formula), as :func:`_theta_dot`."""
    return np.where((t >= 0) & (t < T / 2), a, np.where((t >= T / 2) & (t < T), -a, 0.0))


def bang_bang_rates(maneuvers, m_idx, t):
    """The body rate and acceleration (n, 3) of the maneuvers ``maneuvers[m_idx]`` at times ``t``
    (n,): each row's :meth:`Maneuver.omega` and :meth:`Maneuver.omega_dot`, the same operations
    element for element, in one pass over the rows (a batch whose copies fly maneuvers of their
    own)."""
    m_idx = np.asarray(m_idx)
    t = np.broadcast_to(np.asarray(t, float), m_idx.shape)
    if m_idx.size and m_idx.min() == m_idx.max():  # one maneuver: its own functions
        man = maneuvers[int(m_idx.flat[0])]
        return man.omega(t).reshape(-1, 3), man.omega_dot(t).reshape(-1, 3)
    uniq, inv = np.unique(m_idx, return_inverse=True)
    mans = [maneuvers[int(j)] for j in uniq]
    axis = np.stack([np.asarray(m.axis, float) for m in mans])[inv]
    T = np.array([m.duration for m in mans])[inv]
    a = np.array([m.alpha for m in mans])[inv]
    td, tdd = _theta_dot(t, T, a), _theta_ddot(t, T, a)
    hold = T == 0  # (a hold: at rest)
    td[hold] = 0.0
    tdd[hold] = 0.0
    return td[:, None] * axis, tdd[:, None] * axis


def bang_bang(axis, angle_deg, inertia, moment_max, gravity_torque=None, authority=1.0, name="custom"):
    """The minimum-time rest-to-rest eigen-axis bang-bang slew within the moment limits."""
    axis = np.asarray(axis, float)
    if axis.shape != (3,) or not np.all(np.isfinite(axis)) or not np.any(axis):
        raise ValueError(f"maneuver axis must be a non-zero finite 3-vector, got {axis!r}")
    axis = axis / np.linalg.norm(axis)
    if not (np.isfinite(angle_deg) and 0.0 <= angle_deg <= 180.0):
        raise ValueError(f"maneuver angle must be in [0, 180] degrees, got {angle_deg!r}")
    if not (0.0 < authority <= 1.0):
        raise ValueError(f"authority must be in (0, 1], got {authority!r}")
    angle = math.radians(angle_deg)
    if angle == 0.0:
        return Maneuver(axis=axis, angle=0.0, alpha=1.0, name=name)
    limit = authority * np.asarray(moment_max, float)
    b = np.abs(inertia @ axis)
    g = np.abs(np.cross(axis, inertia @ axis))
    grav = np.zeros(3)
    if gravity_torque is not None:
        thetas = np.linspace(0.0, angle, 181)
        C = np.swapaxes(rotation_matrix(quat_from_axis_angle(axis, thetas)), -1, -2)
        grav = np.abs(gravity_torque(C)).max(axis=0)
    if np.any(grav >= limit):
        raise ValueError(
            f"the shuttle moments {limit.tolist()} N m cannot hold the weight's moment {grav.tolist()} N m "
            "over this maneuver"
        )
    # |M0_i| <= alpha (|b_i| + |g_i| angle) + grav_i  over the whole slew (see module docstring)
    denom = b + g * angle
    with np.errstate(divide="ignore"):
        alphas = np.where(denom > 0, (limit - grav) / denom, np.inf)
    alpha = float(alphas.min())
    return Maneuver(axis=axis, angle=angle, alpha=alpha, name=name)


def resolve_maneuver(spec):
    """(axis, angle_deg, name) for a preset name or an (axis, angle_deg) pair."""
    if isinstance(spec, str):
        if spec not in PRESETS:
            raise ValueError(f"unknown maneuver {spec!r}; allowed: {sorted(PRESETS)} or (axis, angle_deg)")
        axis, angle = PRESETS[spec]
        return axis, angle, spec
    try:
        axis, angle = spec
        axis = np.asarray(axis, float)
        angle = float(angle)
    except (TypeError, ValueError):
        raise ValueError(
            f"maneuver must be one of {sorted(PRESETS)} or an (axis, angle_deg) pair, got {spec!r}"
        ) from None
    if axis.shape != (3,):
        raise ValueError(f"maneuver axis must be a 3-vector, got {axis.tolist()!r}")
    return axis, angle, "custom"
