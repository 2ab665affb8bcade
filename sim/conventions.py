"""Frames, units and sign conventions: the one place they are defined.

Frames (all right-handed)
-------------------------
- Earth: NED (x north, y east, z down), flat earth, origin at the scenario start point on the ground.
- Body: origin at the CG, x forward, y right (starboard), z down. Attitude is a unit quaternion
  ``q = (q0, q1, q2, q3)`` (scalar first) rotating body vectors into NED: ``v_ned = R(q) v_body``.
  Euler angles (roll phi, pitch theta, yaw psi) follow the aerospace 3-2-1 sequence.
- Shaft (hub) axes: origin at the hub centre, x forward, y right, z down along the shaft; obtained from
  body axes by the forward shaft tilt (a rotation about body y by ``-shaft_tilt``: the rotor disc tilts
  forward, the shaft z axis points down and aft).
- Rotating blade frame of blade k: azimuth ``psi_k = Omega t + 2 pi k / N_b`` measured from the tail
  (shaft -x) in the direction of rotation. The main rotor turns anticlockwise seen from above, i.e. its
  angular velocity is ``-Omega`` about shaft z. The blade span unit vector in shaft axes is
  ``e_r = (-cos psi, sin psi, 0)``, the direction of motion ``e_t = (sin psi, cos psi, 0)``, and up is
  ``e_n = (0, 0, -1)``; the blade at psi = 90 deg points to starboard and advances.
- Hub loads returned by a rotor are forces and moments ON the airframe AT the hub centre in shaft axes:
  ``(X, Y, Z, L, M, N)`` in N and N m. Thrust is ``T = -Z``.

Controls (Padfield): blade pitch ``theta(r, psi) = theta0 + theta_tw r/R + theta1s sin psi +
theta1c cos psi``, theta0 referenced to r = 0; theta1s < 0 is forward (nose-down) cyclic; theta1c is
lateral cyclic.

Units: SI and radians inside. Degrees, knots and ft/min appear only at the user boundary (CLI, TOML,
reports), always with the unit in the name (``speed_kn``, ``theta0_deg``, ``climb_fpm``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "DEG",
    "KT",
    "FPM",
    "G0",
    "kn_to_m_s",
    "m_s_to_kn",
    "deg",
    "rad",
    "euler_to_dcm",
    "dcm_to_euler",
    "quat_to_dcm",
    "dcm_to_quat",
    "euler_to_quat",
    "quat_to_euler",
    "body_to_shaft_dcm",
]

DEG = math.pi / 180.0
"""One degree in radians."""
KT = 1852.0 / 3600.0
"""One knot in m/s."""
FPM = 0.3048 / 60.0
"""One foot per minute in m/s."""
G0 = 9.80665
"""Standard gravity [m/s^2]."""


def kn_to_m_s(v_kn: float) -> float:
    """Knots to m/s."""
    return v_kn * KT


def m_s_to_kn(v: float) -> float:
    """m/s to knots."""
    return v / KT


def deg(x):
    """Radians to degrees."""
    return np.degrees(x)


def rad(x):
    """Degrees to radians."""
    return np.radians(x)


def euler_to_dcm(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body-to-earth rotation matrix ``R`` (``v_ned = R @ v_body``) from 3-2-1 Euler angles [rad]."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
            [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ]
    )


def dcm_to_euler(R: np.ndarray) -> tuple[float, float, float]:
    """3-2-1 Euler angles (phi, theta, psi) [rad] of a body-to-earth rotation matrix."""
    theta = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    phi = math.atan2(R[2, 1], R[2, 2])
    psi = math.atan2(R[1, 0], R[0, 0])
    return phi, theta, psi


def quat_to_dcm(q) -> np.ndarray:
    """Body-to-earth rotation matrix of a scalar-first quaternion (normalised first)."""
    q0, q1, q2, q3 = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
            [2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)],
            [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3],
        ]
    )


def dcm_to_quat(R: np.ndarray) -> np.ndarray:
    """Scalar-first unit quaternion (q0 >= 0) of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    cands = np.array([tr, R[0, 0], R[1, 1], R[2, 2]])
    i = int(np.argmax(cands))
    if i == 0:
        q0 = 0.5 * math.sqrt(1.0 + tr)
        q = np.array([q0, (R[2, 1] - R[1, 2]) / (4 * q0), (R[0, 2] - R[2, 0]) / (4 * q0),
                      (R[1, 0] - R[0, 1]) / (4 * q0)])
    elif i == 1:
        q1 = 0.5 * math.sqrt(1.0 + 2 * R[0, 0] - tr)
        q = np.array([(R[2, 1] - R[1, 2]) / (4 * q1), q1, (R[0, 1] + R[1, 0]) / (4 * q1),
                      (R[0, 2] + R[2, 0]) / (4 * q1)])
    elif i == 2:
        q2 = 0.5 * math.sqrt(1.0 + 2 * R[1, 1] - tr)
        q = np.array([(R[0, 2] - R[2, 0]) / (4 * q2), (R[0, 1] + R[1, 0]) / (4 * q2), q2,
                      (R[1, 2] + R[2, 1]) / (4 * q2)])
    else:
        q3 = 0.5 * math.sqrt(1.0 + 2 * R[2, 2] - tr)
        q = np.array([(R[1, 0] - R[0, 1]) / (4 * q3), (R[0, 2] + R[2, 0]) / (4 * q3),
                      (R[1, 2] + R[2, 1]) / (4 * q3), q3])
    if q[0] < 0:
        q = -q
    return q / np.linalg.norm(q)


def euler_to_quat(phi: float, theta: float, psi: float) -> np.ndarray:
    """Scalar-first quaternion from 3-2-1 Euler angles [rad]."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return np.array(
        [
            cf * ct * cp + sf * st * sp,
            sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp,
        ]
    )


def quat_to_euler(q) -> tuple[float, float, float]:
    """3-2-1 Euler angles (phi, theta, psi) [rad] of a scalar-first quaternion."""
    return dcm_to_euler(quat_to_dcm(q))


def body_to_shaft_dcm(shaft_tilt_forward: float) -> np.ndarray:
    """Matrix ``S`` with ``v_shaft = S @ v_body`` for a shaft tilted forward by ``shaft_tilt_forward`` [rad].

    The shaft axes are the body axes pitched nose-down by the tilt: shaft x points forward and down,
    shaft z down and aft. Rotation about y by ``-shaft_tilt_forward``.
    """
    c, s = math.cos(shaft_tilt_forward), math.sin(shaft_tilt_forward)
    # frame rotated by angle a = -tilt about y: v_new = Ry(a)^T v_old
    a_c, a_s = c, -s
    return np.array([[a_c, 0.0, -a_s], [0.0, 1.0, 0.0], [a_s, 0.0, a_c]])
