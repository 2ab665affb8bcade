"""Jitted twins of the rotation helpers of :mod:`sim.conventions` (same conventions, tested against it).

Quaternions are scalar first and rotate body vectors into NED: ``v_ned = R(q) v_body``; Euler angles are
aerospace 3-2-1 (roll phi, pitch theta, yaw psi). No allocation: results go into caller arrays or are
returned as scalars/tuples.
"""

from __future__ import annotations

import math

from rotor_db.jit import njit

__all__ = ["quat_to_dcm", "body_to_ned", "ned_to_body", "quat_to_euler", "euler_to_quat",
           "quat_normalise", "quat_rate"]


@njit
def quat_to_dcm(q0, q1, q2, q3, R):
    """Write the body->NED matrix of a (unit) quaternion into ``R`` (3, 3)."""
    R[0, 0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    R[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    R[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    R[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    R[1, 1] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    R[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    R[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    R[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    R[2, 2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3


@njit
def body_to_ned(q0, q1, q2, q3, x, y, z):
    """Rotate a body vector into NED with a unit quaternion; returns (n, e, d)."""
    n = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * x + 2.0 * (q1 * q2 - q0 * q3) * y \
        + 2.0 * (q1 * q3 + q0 * q2) * z
    e = 2.0 * (q1 * q2 + q0 * q3) * x + (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * y \
        + 2.0 * (q2 * q3 - q0 * q1) * z
    d = 2.0 * (q1 * q3 - q0 * q2) * x + 2.0 * (q2 * q3 + q0 * q1) * y \
        + (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * z
    return n, e, d


@njit
def ned_to_body(q0, q1, q2, q3, n, e, d):
    """Rotate a NED vector into body axes (transpose of :func:`body_to_ned`); returns (x, y, z)."""
    x = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * n + 2.0 * (q1 * q2 + q0 * q3) * e \
        + 2.0 * (q1 * q3 - q0 * q2) * d
    y = 2.0 * (q1 * q2 - q0 * q3) * n + (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * e \
        + 2.0 * (q2 * q3 + q0 * q1) * d
    z = 2.0 * (q1 * q3 + q0 * q2) * n + 2.0 * (q2 * q3 - q0 * q1) * e \
        + (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * d
    return x, y, z


@njit
def quat_to_euler(q0, q1, q2, q3):
    """3-2-1 Euler angles (phi, theta, psi) [rad] of a unit quaternion (as conventions.quat_to_euler)."""
    r20 = 2.0 * (q1 * q3 - q0 * q2)
    r21 = 2.0 * (q2 * q3 + q0 * q1)
    r22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    r10 = 2.0 * (q1 * q2 + q0 * q3)
    r00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    theta = -math.asin(max(-1.0, min(1.0, r20)))
    phi = math.atan2(r21, r22)
    psi = math.atan2(r10, r00)
    return phi, theta, psi


@njit
def euler_to_quat(phi, theta, psi):
    """Scalar-first quaternion (q0, q1, q2, q3) from 3-2-1 Euler angles [rad]."""
    cf, sf = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (cf * ct * cp + sf * st * sp,
            sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp)


@njit
def quat_normalise(x, i0):
    """Normalise in place the quaternion stored at ``x[i0:i0+4]``; returns its norm before."""
    n = math.sqrt(x[i0] ** 2 + x[i0 + 1] ** 2 + x[i0 + 2] ** 2 + x[i0 + 3] ** 2)
    if n > 0.0:
        for k in range(4):
            x[i0 + k] /= n
    return n


@njit
def quat_rate(q0, q1, q2, q3, p, q, r):
    """Quaternion derivative ``0.5 q (x) (0, omega)`` for body rates ``omega = (p, q, r)`` [rad/s]."""
    return (0.5 * (-q1 * p - q2 * q - q3 * r),
            0.5 * (q0 * p + q2 * r - q3 * q),
            0.5 * (q0 * q - q1 * r + q3 * p),
            0.5 * (q0 * r + q1 * q - q2 * p))
