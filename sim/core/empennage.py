"""Horizontal tailplane and vertical fin: lifting surfaces with a smooth stall and flat-plate post-stall.

Each surface sits at ``r`` (body axes, from the reference point O) and sees the local velocity relative to
the air ``v_loc = v_O + omega x r - v_wash`` (Padfield, *Helicopter Flight Dynamics*, 2nd ed., Sec. 3.2.5,
Eqs. 3.216-3.222, which use the same kinematics with small angles). Only the velocity in the surface's
chord plane enters (cross-flow principle): x-z for the tailplane, x-y for the fin.

Incidence: tailplane ``alpha = atan2(w_loc, u_loc) + i_tp`` (nose-up incidence, lift up = -z);
fin ``alpha = -atan2(v_loc, u_loc) + i_fn`` (positive alpha gives a force to starboard, +y; sideslip to
starboard, v > 0, gives a restoring force to port).

Section coefficients over the full circle (``alpha_e`` = alpha folded into [-90, 90] deg, s = sin alpha,
c = cos alpha)::

    CL = sig CL_att + (1 - sig) C_N s c          CD = cd0 + C_N s^2
    CL_att = cl_max y / (1 + y^4)^(1/4),  y = a alpha_e / cl_max     (slope a at 0, |CL_att| < cl_max)

``sig`` is 1 below ``alpha_st - d`` and 0 above ``alpha_st + d`` in ``|alpha_e|`` (C1 smoothstep between),
``alpha_st = cl_max / a`` (where the linear lift reaches its limit, Padfield's clipped-linear model) capped
at 60 deg. ``C_N`` is the flat-plate normal-force coefficient (about 1.2 for low aspect ratio; Hoerner,
*Fluid-Dynamic Drag*, 1965, Ch. 3). So ``|CL| <= cl_max`` everywhere, CL is continuous with a continuous
slope, and at 90 deg the surface is a flat plate (CL = 0, CD = cd0 + C_N). Lift acts perpendicular to the
local velocity in the chord plane, drag along it; the loads on the surface are
``q S (CL e_L + CD e_D)`` with ``q = rho V^2 / 2``.

Optional main-rotor downwash on the tailplane (Padfield Sec. 3.2.5 treats it with a wake-skew dependent
factor): the air moves down (body z) at ``k_wash v_i f`` where ``v_i`` is the main-rotor mean induced
velocity and ``f`` (0..1) says whether the tailplane is inside the skewed wake column: the wake leaves the
disc with the velocity of the air relative to the hub, so at the depth ``dz`` of the tailplane below the
hub its centre has moved by ``dz (u_s, v_s) / (v_i - w_s)`` downstream; ``f`` is a smooth step of
``(R - d)/(0.1 R)`` with ``d`` the horizontal distance from the tailplane to that centre (0 when the flow
through the disc is upward). ``k_wash = 0`` switches it off.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit

__all__ = ["SurfaceParams", "surface_params", "surface_coeffs", "surface_loads", "wake_factor",
           "TAILPLANE", "FIN"]

TAILPLANE = 0
FIN = 1


class SurfaceParams(NamedTuple):
    """A lifting surface of the empennage (SI, radians; position from the reference point, body axes)."""

    kind: int
    """TAILPLANE (0) or FIN (1)."""
    area: float
    incidence: float
    lift_slope: float
    cl_max: float
    cd0: float
    c_n: float
    """Flat-plate normal-force coefficient (post stall)."""
    alpha_stall: float
    """Centre of the stall transition [rad]."""
    stall_width: float
    """Half width of the stall transition [rad]."""
    r: np.ndarray
    """(3,) position from the reference point [m]."""
    k_wash: float
    """Main-rotor downwash factor (tailplane only; 0 = off)."""


def surface_params(surf_cfg, kind: int, *, c_n: float = 1.2, stall_width_deg: float = 5.0,
                   k_wash: float = 0.0, y: float = 0.0) -> SurfaceParams:
    """Build :class:`SurfaceParams` from a ``[tailplane]`` or ``[fin]`` config section (its
    ``profile_drag`` is the zero-lift drag coefficient cd0)."""
    if kind not in (TAILPLANE, FIN):
        raise ValueError(f"surface_params: kind must be TAILPLANE (0) or FIN (1), got {kind}")
    cd0 = float(surf_cfg.profile_drag)
    a = float(surf_cfg.lift_slope)
    cl_max = float(surf_cfg.cl_max)
    a_st = min(cl_max / a, math.radians(60.0))
    d = math.radians(stall_width_deg)
    if not (0.0 < d < a_st and a_st + d < 0.5 * math.pi):
        raise ValueError(f"surface_params: stall width {stall_width_deg} deg incompatible with the stall "
                         f"angle {math.degrees(a_st):.1f} deg")
    if c_n > 2.0 * cl_max:
        raise ValueError("surface_params: flat-plate normal force c_n must be <= 2 cl_max")
    return SurfaceParams(int(kind), float(surf_cfg.area), float(surf_cfg.incidence), a, cl_max, cd0,
                         float(c_n), a_st, d, np.array([surf_cfg.x, y, surf_cfg.z], dtype=float),
                         float(k_wash))


@njit
def surface_coeffs(alpha, sp):
    """(CL, CD) of a surface at incidence ``alpha`` [rad] (any real angle)."""
    s, c = math.sin(alpha), math.cos(alpha)
    # fold into [-pi/2, pi/2]: the plate is symmetric fore and aft
    ae = math.atan(s / c) if c != 0.0 else (0.5 * math.pi if s > 0.0 else -0.5 * math.pi)
    x = abs(ae)
    a1 = sp.alpha_stall - sp.stall_width
    a2 = sp.alpha_stall + sp.stall_width
    if x <= a1:
        sig = 1.0
    elif x >= a2:
        sig = 0.0
    else:
        t = (x - a1) / (a2 - a1)
        sig = 1.0 - t * t * (3.0 - 2.0 * t)
    y = sp.lift_slope * ae / sp.cl_max
    cl_att = sp.cl_max * y / (1.0 + y ** 4) ** 0.25
    cl = sig * cl_att + (1.0 - sig) * sp.c_n * s * c
    cd = sp.cd0 + sp.c_n * s * s
    return cl, cd


@njit
def wake_factor(dx, dy, dz, u_s, v_s, w_s, v_i, radius):
    """Share (0..1) of the main-rotor wake at a point ``(dx, dy, dz)`` from the hub (dz > 0 below) for the
    hub velocity relative to the air ``(u_s, v_s, w_s)`` [m/s] and mean induced velocity ``v_i`` [m/s]."""
    lam = v_i - w_s  # velocity of the air down through the disc
    if lam <= 0.0 or dz <= 0.0:
        return 0.0
    cx = -dz * u_s / lam  # wake centre at the depth dz (moves opposite to the hub's motion)
    cy = -dz * v_s / lam
    d = math.sqrt((dx - cx) ** 2 + (dy - cy) ** 2)
    z = (radius - d) / (0.1 * radius)
    if z > 30.0:
        return 1.0
    if z < -30.0:
        return 0.0
    return 1.0 / (1.0 + math.exp(-z))


@njit
def surface_loads(vx, vy, vz, rho, sp, out):
    """Loads of one surface about the reference point, body axes.

    Parameters
    ----------
    vx, vy, vz : float
        Velocity of the surface relative to the (local) air, body axes [m/s], including ``omega x r`` and
        any downwash.
    rho : float
        Air density [kg/m^3].
    sp : SurfaceParams
    out : (6,) float64
        Receives X, Y, Z [N] and L, M, N [N m] (moments about the reference point).

    Returns
    -------
    alpha : incidence of the surface [rad] (the incidence setting at zero airspeed).
    """
    for i in range(6):
        out[i] = 0.0
    if sp.kind == 0:
        V2 = vx * vx + vz * vz
        if V2 <= 0.0:
            return sp.incidence
        alpha = math.atan2(vz, vx) + sp.incidence
        cl, cd = surface_coeffs(alpha, sp)
        k = 0.5 * rho * sp.area * math.sqrt(V2)
        fx = k * (cl * vz - cd * vx)
        fy = 0.0
        fz = k * (-cl * vx - cd * vz)
    else:
        V2 = vx * vx + vy * vy
        if V2 <= 0.0:
            return sp.incidence
        alpha = -math.atan2(vy, vx) + sp.incidence
        cl, cd = surface_coeffs(alpha, sp)
        k = 0.5 * rho * sp.area * math.sqrt(V2)
        fx = k * (-cl * vy - cd * vx)
        fy = k * (cl * vx - cd * vy)
        fz = 0.0
    rx, ry, rz = sp.r[0], sp.r[1], sp.r[2]
    out[0] = fx
    out[1] = fy
    out[2] = fz
    out[3] = ry * fz - rz * fy
    out[4] = rz * fx - rx * fz
    out[5] = rx * fy - ry * fx
    return alpha
