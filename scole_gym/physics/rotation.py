"""Rotation utilities, batched over leading axes and safe for complex-step differentiation.

Conventions: ``skew(v) @ w == cross(v, w)``.  A quaternion ``[w, x, y, z]`` (scalar first) is the
rotation from body to inertial axes; ``dcm(quat)`` is its transpose ``C``, the rotation from inertial
to body axes used throughout (``v_body = C @ v_inertial``), as in Eq. (9) of Meirovitch, Quinn
and Norris (1984).
Nothing here calls ``abs`` or ``norm`` on values that may carry a complex perturbation.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "skew",
    "cross",
    "dcm",
    "quat_from_axis_angle",
    "quat_multiply",
    "quat_derivative",
    "rotation_matrix",
    "rotvec_to_dcm",
    "rotvec_from_dcm",
    "relative_rotvec_one",
    "relative_rotvec_rows",
]


def skew(v):
    v = np.asarray(v)
    z = np.zeros_like(v[..., 0])
    return np.stack(
        [
            np.stack([z, -v[..., 2], v[..., 1]], axis=-1),
            np.stack([v[..., 2], z, -v[..., 0]], axis=-1),
            np.stack([-v[..., 1], v[..., 0], z], axis=-1),
        ],
        axis=-2,
    )


def cross(a, b):
    """Cross product on the last axis (works for complex arrays; np.cross does too but is slower)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def rotation_matrix(quat):
    """Body-to-inertial rotation matrix of a unit quaternion [w, x, y, z] (batched)."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def dcm(quat):
    """Inertial-to-body rotation matrix C (the transpose of :func:`rotation_matrix`)."""
    return np.swapaxes(rotation_matrix(quat), -1, -2)


def quat_from_axis_angle(axis, angle):
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    half = 0.5 * angle
    return np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * axis], axis=-1)


def quat_multiply(p, q):
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_derivative(quat, omega_body):
    """dq/dt = 1/2 q (x) [0, omega] for body angular velocity omega."""
    zero = np.zeros_like(omega_body[..., :1])
    return 0.5 * quat_multiply(quat, np.concatenate([zero, omega_body], axis=-1))


def rotvec_to_dcm(phi):
    """exp(-skew(phi)): the body-frame attitude error used by the perturbation model.

    The perturbed attitude is ``C = rotvec_to_dcm(dphi) @ C0``, i.e. the body axes are rotated by
    the small rotation vector ``dphi`` (body components) away from the nominal ones.
    """
    phi = np.asarray(phi, dtype=float)
    theta2 = np.sum(phi * phi, axis=-1)[..., None, None]
    theta = np.sqrt(theta2)
    small = theta2 < 1e-12
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / np.where(small, 1.0, theta2))
    k = skew(phi)
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye - a * k + b * (k @ k)


def rotvec_from_dcm(R):
    """Rotation vector v with R = exp(skew(v)) (the log map, batched; angles up to pi).

    The inverse of :func:`rotvec_to_dcm` up to sign: ``rotvec_from_dcm(rotvec_to_dcm(p)) = -p``.
    """
    R = np.asarray(R, float)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    s = 0.5 * np.linalg.norm(v, axis=-1)
    c = 0.5 * (R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0)
    angle = np.arctan2(s, c)
    factor = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 1.0 + angle**2 / 6.0)
    return 0.5 * factor[..., None] * v


def _product_axis(a, b, d, p0, p1, p2, M, sqrt):
    """The axis vector, half-sine and half-(trace - 1) of ``R M``, R = d I - a skew(phi) + b phi
    phi': the same operations in the same order on floats or on arrays (one code for
    :func:`relative_rotvec_one` and :func:`relative_rotvec_rows`, equal bit for bit)."""
    r00, r01, r02 = d + b * p0 * p0, a * p2 + b * p0 * p1, -a * p1 + b * p0 * p2
    r10, r11, r12 = -a * p2 + b * p1 * p0, d + b * p1 * p1, a * p0 + b * p1 * p2
    r20, r21, r22 = a * p1 + b * p2 * p0, -a * p0 + b * p2 * p1, d + b * p2 * p2
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = M
    c00 = r00 * m00 + r01 * m10 + r02 * m20
    c11 = r10 * m01 + r11 * m11 + r12 * m21
    c22 = r20 * m02 + r21 * m12 + r22 * m22
    c01 = r00 * m01 + r01 * m11 + r02 * m21
    c02 = r00 * m02 + r01 * m12 + r02 * m22
    c10 = r10 * m00 + r11 * m10 + r12 * m20
    c12 = r10 * m02 + r11 * m12 + r12 * m22
    c20 = r20 * m00 + r21 * m10 + r22 * m20
    c21 = r20 * m01 + r21 * m11 + r22 * m21
    v0, v1, v2 = c21 - c12, c02 - c20, c10 - c01
    return v0, v1, v2, 0.5 * sqrt(v0 * v0 + v1 * v1 + v2 * v2), 0.5 * (c00 + c11 + c22 - 1.0)


def relative_rotvec_one(phi, M):
    """``rotvec_from_dcm(rotvec_to_dcm(phi) @ M)`` for one rotation vector ``phi`` (3 floats) and
    one 3x3 matrix ``M`` (nested lists), in plain Python floats: the per-step attitude error of a
    single environment, where numpy's per-call overhead would dominate."""
    p0, p1, p2 = phi
    th2 = p0 * p0 + p1 * p1 + p2 * p2
    if th2 < 1e-12:
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    d = 1.0 - b * th2
    v0, v1, v2, sn, cs = _product_axis(a, b, d, p0, p1, p2, M, math.sqrt)
    ang = math.atan2(sn, cs)
    f = 0.5 * (ang / sn if sn > 1e-12 else 1.0 + ang * ang / 6.0)
    return f * v0, f * v1, f * v2


def relative_rotvec_rows(phi, M):
    """:func:`relative_rotvec_one` of every row: ``phi`` (n, 3), ``M`` (n, 3, 3); returns (n, 3).

    The same operations in the same order on float64 arrays (and ``math.sin``, ``math.cos``,
    ``math.atan2`` row by row), so that every row is bit for bit what
    :func:`relative_rotvec_one` gives it alone: a batched controller then equals its
    single-environment twin exactly."""
    phi = np.asarray(phi, dtype=float)
    M = np.asarray(M, dtype=float)
    p0, p1, p2 = phi[:, 0], phi[:, 1], phi[:, 2]
    th2 = p0 * p0 + p1 * p1 + p2 * p2
    small = th2 < 1e-12
    th = np.sqrt(th2)
    sin_th = np.array([math.sin(t) for t in th.tolist()])
    cos_th = np.array([math.cos(t) for t in th.tolist()])
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(small, 1.0 - th2 / 6.0, sin_th / th)
        b = np.where(small, 0.5 - th2 / 24.0, (1.0 - cos_th) / th2)
    d = 1.0 - b * th2
    M3 = ((M[:, 0, 0], M[:, 0, 1], M[:, 0, 2]), (M[:, 1, 0], M[:, 1, 1], M[:, 1, 2]), (M[:, 2, 0], M[:, 2, 1], M[:, 2, 2]))
    v0, v1, v2, sn, cs = _product_axis(a, b, d, p0, p1, p2, M3, np.sqrt)
    ang = np.array([math.atan2(y, x) for y, x in zip(sn.tolist(), cs.tolist())])
    with np.errstate(divide="ignore", invalid="ignore"):
        f = 0.5 * np.where(sn > 1e-12, ang / sn, 1.0 + ang * ang / 6.0)
    return np.stack([f * v0, f * v1, f * v2], axis=1)
