"""6-DOF rigid body over a flat, non-rotating earth: body-axes velocity and rates, quaternion attitude
body -> NED, NED position.

The reference point O (origin of the body axes, the state's position and velocity) is the CG of the whole
vehicle. The rigid body integrated here may have its own CG at an offset ``c`` from O: the main-rotor
blades are not part of it (their weight and inertia reach the airframe through the hub loads, which the
rotor computes with the hub's specific force), so the rigid airframe's CG sits slightly below O. The
Newton–Euler equations about a body point O that is not the CG (e.g. Greenwood, *Principles of Dynamics*,
2nd ed., Sec. 7.5; Featherstone, *Rigid Body Dynamics Algorithms*, Sec. 2.13) are

    m (a_O + w' x c + w x (w x c)) = F                 a_O = v' + w x v  (v' = body-axes derivative)
    I_O w' + w x (I_O w) + m c x a_O = M_O

i.e. ``M6 [v'; w'] = [F - m w x v - m w x (w x c);  M_O - w x (I_O w) - m c x (w x v)]`` with the
constant spatial inertia ``M6 = [[m 1, -m [c x]], [m [c x], I_O]]``, inverted once in
:func:`rigid_body_params`. For ``c = 0`` these are the usual Euler equations with the product of inertia
Ixz (Padfield, *Helicopter Flight Dynamics*, 2nd ed., Eqs. 3.1-3.2 and 3.43-3.49). Gravity ``m g`` acts at
the CG (NED down). Kinematics: ``p_ned' = R(q/|q|) v``, ``q' = 1/2 q (x) (0, w)``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit
from sim.conventions import G0
from sim.core import state as S
from sim.core.integrator import rk4_combine, rk4_stage_state
from sim.core.rotations import body_to_ned, ned_to_body, quat_normalise, quat_rate

__all__ = ["RigidBodyParams", "rigid_body_params", "rigid_body_derivs", "rigid_body_step",
           "spatial_inertia"]


class RigidBodyParams(NamedTuple):
    """Mass properties of the integrated rigid body (body axes, about the reference point O)."""

    mass: float
    """Mass of the rigid body [kg]."""
    inertia: np.ndarray
    """(3, 3) inertia tensor about O [kg m^2] (Ixz enters with a minus sign off the diagonal)."""
    cg: np.ndarray
    """(3,) position of the rigid body's CG from O, body axes [m]."""
    m6inv: np.ndarray
    """(6, 6) inverse of the spatial inertia about O."""
    g: float
    """Gravitational acceleration [m/s^2] (NED +z)."""


def spatial_inertia(mass: float, inertia: np.ndarray, cg: np.ndarray) -> np.ndarray:
    """The 6x6 spatial inertia about O: ``[[m 1, -m [c x]], [m [c x], I_O]]``."""
    c = np.asarray(cg, dtype=float)
    cx = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    m6 = np.zeros((6, 6))
    m6[:3, :3] = mass * np.eye(3)
    m6[:3, 3:] = -mass * cx
    m6[3:, :3] = mass * cx
    m6[3:, 3:] = inertia
    return m6


def rigid_body_params(mass: float, ixx: float, iyy: float, izz: float, ixz: float,
                      cg=(0.0, 0.0, 0.0), g: float = G0, ixy: float = 0.0,
                      iyz: float = 0.0) -> RigidBodyParams:
    """Build :class:`RigidBodyParams` (SI) and check that the spatial inertia is positive definite."""
    inertia = np.array([[ixx, -ixy, -ixz], [-ixy, iyy, -iyz], [-ixz, -iyz, izz]], dtype=float)
    cg = np.asarray(cg, dtype=float).reshape(3)
    if not mass > 0.0:
        raise ValueError(f"rigid_body_params: mass must be positive, got {mass}")
    m6 = spatial_inertia(mass, inertia, cg)
    ev = np.linalg.eigvalsh(m6)
    if not np.all(np.isfinite(ev)) or ev.min() <= 0.0:
        raise ValueError(f"rigid_body_params: spatial inertia not positive definite (eigenvalues {ev})")
    return RigidBodyParams(float(mass), inertia, cg, np.ascontiguousarray(np.linalg.inv(m6)), float(g))


@njit
def rigid_body_derivs(x, force, moment, rb, out):
    """Rigid-body state derivatives.

    Parameters
    ----------
    x : (>= 13,) float64
        Packed state (:mod:`sim.core.state`); only the first 13 entries are read.
    force, moment : (3,) float64
        External force [N] and moment about O [N m] in body axes, gravity excluded (added here).
    rb : RigidBodyParams
    out : (>= 13,) float64
        Receives d(x)/dt for the first 13 entries (others untouched).
    """
    u, v, w = x[S.I_U], x[S.I_V], x[S.I_W]
    q0, q1, q2, q3 = x[S.I_Q0], x[S.I_Q1], x[S.I_Q2], x[S.I_Q3]
    # rotations with the unit quaternion: RK4 stage states are off the unit sphere by O(h^2); the
    # quaternion rate below uses the raw quaternion (its exact flow keeps the norm)
    nq = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    n0, n1, n2, n3 = q0 / nq, q1 / nq, q2 / nq, q3 / nq
    p, q, r = x[S.I_P], x[S.I_Q], x[S.I_R]
    m = rb.mass
    cx, cy, cz = rb.cg[0], rb.cg[1], rb.cg[2]
    I = rb.inertia
    # gravity in body axes, acting at the CG
    gx, gy, gz = ned_to_body(n0, n1, n2, n3, 0.0, 0.0, rb.g)
    fx = force[0] + m * gx
    fy = force[1] + m * gy
    fz = force[2] + m * gz
    mx = moment[0] + m * (cy * gz - cz * gy)
    my = moment[1] + m * (cz * gx - cx * gz)
    mz = moment[2] + m * (cx * gy - cy * gx)
    # w x v
    wvx = q * w - r * v
    wvy = r * u - p * w
    wvz = p * v - q * u
    # w x (w x c)
    wcx = q * cz - r * cy
    wcy = r * cx - p * cz
    wcz = p * cy - q * cx
    wwcx = q * wcz - r * wcy
    wwcy = r * wcx - p * wcz
    wwcz = p * wcy - q * wcx
    # I w and w x (I w)
    hx = I[0, 0] * p + I[0, 1] * q + I[0, 2] * r
    hy = I[1, 0] * p + I[1, 1] * q + I[1, 2] * r
    hz = I[2, 0] * p + I[2, 1] * q + I[2, 2] * r
    # right-hand side
    b0 = fx - m * (wvx + wwcx)
    b1 = fy - m * (wvy + wwcy)
    b2 = fz - m * (wvz + wwcz)
    b3 = mx - (q * hz - r * hy) - m * (cy * wvz - cz * wvy)
    b4 = my - (r * hx - p * hz) - m * (cz * wvx - cx * wvz)
    b5 = mz - (p * hy - q * hx) - m * (cx * wvy - cy * wvx)
    A = rb.m6inv
    for i in range(6):
        acc = A[i, 0] * b0 + A[i, 1] * b1 + A[i, 2] * b2 + A[i, 3] * b3 + A[i, 4] * b4 + A[i, 5] * b5
        if i < 3:
            out[S.I_U + i] = acc
        else:
            out[S.I_P + i - 3] = acc
    n, e, d = body_to_ned(n0, n1, n2, n3, u, v, w)
    out[S.I_XN] = n
    out[S.I_YE] = e
    out[S.I_ZD] = d
    dq0, dq1, dq2, dq3 = quat_rate(q0, q1, q2, q3, p, q, r)
    out[S.I_Q0] = dq0
    out[S.I_Q1] = dq1
    out[S.I_Q2] = dq2
    out[S.I_Q3] = dq3


@njit
def rigid_body_step(x, force, moment, rb, h, work):
    """One RK4 step of length ``h`` [s] in place on ``x`` (13 rigid states; loads held constant over the
    step; extra entries of ``x`` are left unchanged), then quaternion renormalisation.

    ``work`` is a (5, len(x)) workspace (:func:`sim.core.integrator.rk4_workspace`). Returns 0.
    """
    n = x.shape[0]
    for i in range(4):
        for j in range(n):
            work[i, j] = 0.0
    xs = work[4]
    rigid_body_derivs(x, force, moment, rb, work[0])
    rk4_stage_state(x, work[0], 0.5 * h, xs)
    rigid_body_derivs(xs, force, moment, rb, work[1])
    rk4_stage_state(x, work[1], 0.5 * h, xs)
    rigid_body_derivs(xs, force, moment, rb, work[2])
    rk4_stage_state(x, work[2], h, xs)
    rigid_body_derivs(xs, force, moment, rb, work[3])
    rk4_combine(x, work, h, x)
    quat_normalise(x, S.I_Q0)
    return 0
