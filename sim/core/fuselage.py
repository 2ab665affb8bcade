"""Fuselage aerodynamics: Padfield's Helisim Bo-105 polynomials with smooth large-angle extensions.

Inside ``|alpha|, |beta| <= alpha_L`` (20 deg) the loads are the polynomials of Padfield (*Helicopter
Flight Dynamics*, 2nd ed., Sec. 3.2.4 and Appendix 4B.2, Bo-105 fuselage), dimensional at the reference
speed ``V_ref = 30.48 m/s`` (100 ft/s) at sea level and scaled with the dynamic pressure::

    X = k P_X(alpha),  Z = k P_Z(alpha),  M = k P_M(alpha),  Y = k P_Y(beta),  N = k P_N(beta)
    k = (rho V^2) / (rho0 V_ref^2)        (= (V/30.48)^2 at sea level; rho0 = 1.225 kg/m^3)

with the incidence and sideslip of the fuselage ``alpha = atan2(w, u)``, ``beta = asin(v/V)`` (Padfield
Eq. 3.209-type definitions). The loads act at the reference point O (the CG), body axes, no roll moment.

Beyond the seams a flat-plate-like function ``G`` of the angle (2 pi periodic in alpha, defined on
[-90, 90] deg in beta) takes over; a bridge makes value AND slope continuous at the seam::

    F(a) = G(a) + [D0 + D1 t] exp(-(t/delta)^2),  t = a -+ alpha_L,  D0 = P - G,  D1 = P' - G' at the seam

    G_X = P_X(0) cos a |cos a|                 (axial drag, either direction of flow)
    G_Z = -q_ref S_plan c_z90 sin a |sin a|     (cross-flow drag on the plan area)
    G_M = q_ref S_plan l c_m90 sin a cos a
    G_Y = -q_ref S_side c_y90 sin b |sin b|,    G_N = -q_ref S_side l c_n90 sin b cos b

(flat-plate and bluff-body cross-flow coefficients of order 1: Hoerner, *Fluid-Dynamic Drag*, 1965,
Ch. 3 and 13; the defaults are engineering estimates, not Bo-105 data). In strong sideslip the
longitudinal functions (X, Z, M) use the dynamic pressure of the velocity in the symmetry plane plus a
share of the side velocity that fades smoothly from 1 at ``|beta| = alpha_L`` to 0 at 90 deg, so a pure
side flow gives no axial drag; inside the seams this share is 1 and the polynomials hold exactly.

Optional main-rotor downwash on the fuselage: the air moves down (body z) at ``k_wash v_i`` where ``v_i`` is
the main-rotor mean induced velocity [m/s], i.e. ``w_f = w - k_wash v_i`` (``k_wash = 0`` switches it off).

Rotor hub and mast (:func:`hub_drag_add`): a bluff body of drag area ``f_hub`` (``[fuselage]``
hub_drag_area_m2) at the hub, with the drag ``-1/2 rho |v| v f_hub`` along the velocity ``v`` of the hub
relative to the air (the hub's drag coefficient taken independent of the flow direction, as for the
near-axisymmetric hub); it acts at the hub, so it also pitches (and rolls) the airframe about O. The
airframe adds it to the fuselage part.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit

__all__ = ["FuselageParams", "fuselage_params", "fuselage_loads", "hub_drag_add", "RHO_REF"]

RHO_REF = 1.225
"""Density at which the polynomials are dimensional (ISA sea level) [kg/m^3]."""


class FuselageParams(NamedTuple):
    """Fuselage coefficients (SI); ``coeffs`` rows are X, Z, M (vs alpha) and Y, N (vs beta)."""

    coeffs: np.ndarray
    """(5, 4) cubic coefficients [N or N m per rad^k], rows X, Z, M, Y, N."""
    q_ref: float
    """Dynamic pressure at which the polynomials are dimensional [Pa]."""
    limit: float
    """Seam angle alpha_L [rad]."""
    delta: float
    """Width of the bridge beyond the seam [rad]."""
    plan_area: float
    side_area: float
    length: float
    cz90: float
    cy90: float
    cm90: float
    cn90: float
    k_wash: float
    """Main-rotor downwash factor on the fuselage (0 = off)."""
    hub_drag_area: float = 0.0
    """Drag area of the rotor hub and mast [m^2] (0 = none)."""
    hub_x: float = 0.0
    hub_y: float = 0.0
    hub_z: float = 0.0
    """Hub centre from the reference point O, body axes [m]."""


def fuselage_params(fus_cfg, *, cz90: float = 0.8, cy90: float = 0.8, cm90: float = 0.1, cn90: float = 0.1,
                    delta_deg: float = 10.0, k_wash: float = 0.0, r_hub=(0.0, 0.0, 0.0)) -> FuselageParams:
    """Build :class:`FuselageParams` from the ``[fuselage]`` config section (``AircraftConfig.fuselage``);
    ``r_hub`` [m]: the hub centre from O, body axes (where the hub drag acts)."""
    c = np.array([fus_cfg.x_coeffs, fus_cfg.z_coeffs, fus_cfg.m_coeffs, fus_cfg.y_coeffs, fus_cfg.n_coeffs],
                 dtype=float)
    if not (delta_deg > 0.0 and k_wash >= 0.0):
        raise ValueError(f"fuselage_params: need delta_deg > 0 and k_wash >= 0, got {delta_deg}, {k_wash}")
    q_ref = 0.5 * RHO_REF * fus_cfg.reference_speed**2
    return FuselageParams(c, q_ref, float(fus_cfg.polynomial_limit), math.radians(delta_deg),
                          float(fus_cfg.plan_area), float(fus_cfg.side_area), float(fus_cfg.reference_length),
                          float(cz90), float(cy90), float(cm90), float(cn90), float(k_wash),
                          float(fus_cfg.hub_drag_area), float(r_hub[0]), float(r_hub[1]), float(r_hub[2]))


@njit
def _poly(c, row, a):
    return c[row, 0] + a * (c[row, 1] + a * (c[row, 2] + a * c[row, 3]))


@njit
def _dpoly(c, row, a):
    return c[row, 1] + a * (2.0 * c[row, 2] + 3.0 * a * c[row, 3])


@njit
def _flat(fp, row, a):
    """Large-angle function G and its slope for row 0..4 (X, Z, M, Y, N) at angle a [rad]."""
    s, c = math.sin(a), math.cos(a)
    if row == 0:
        x0 = fp.coeffs[0, 0]
        return x0 * c * abs(c), -2.0 * x0 * s * abs(c)
    if row == 1:
        k = -fp.q_ref * fp.plan_area * fp.cz90
        return k * s * abs(s), 2.0 * k * c * abs(s)
    if row == 2:
        k = fp.q_ref * fp.plan_area * fp.length * fp.cm90
        return k * s * c, k * (c * c - s * s)
    if row == 3:
        k = -fp.q_ref * fp.side_area * fp.cy90
        return k * s * abs(s), 2.0 * k * c * abs(s)
    k = -fp.q_ref * fp.side_area * fp.length * fp.cn90
    return k * s * c, k * (c * c - s * s)


@njit
def _coef(fp, row, a):
    """The dimensional load at q_ref for row ``row`` at angle ``a``: polynomial inside, bridged G outside."""
    lim = fp.limit
    if abs(a) <= lim:
        return _poly(fp.coeffs, row, a)
    a_s = lim if a > 0.0 else -lim
    t = a - a_s
    g, _ = _flat(fp, row, a)
    gs, dgs = _flat(fp, row, a_s)
    d0 = _poly(fp.coeffs, row, a_s) - gs
    d1 = _dpoly(fp.coeffs, row, a_s) - dgs
    return g + (d0 + d1 * t) * math.exp(-(t / fp.delta) ** 2)


@njit
def fuselage_loads(u, v, w, rho, v_i, fp, out):
    """Fuselage loads at the reference point, body axes.

    Parameters
    ----------
    u, v, w : float
        Velocity of the reference point relative to the air, body axes [m/s].
    rho : float
        Air density [kg/m^3].
    v_i : float
        Main-rotor mean induced velocity [m/s] (positive down), used with ``fp.k_wash``.
    fp : FuselageParams
    out : (6,) float64
        Receives X, Y, Z [N], L, M, N [N m].

    Returns
    -------
    (alpha, beta) : fuselage incidence and sideslip [rad] (0, 0 at zero airspeed).
    """
    wf = w - fp.k_wash * v_i
    V2 = u * u + v * v + wf * wf
    for i in range(6):
        out[i] = 0.0
    if V2 <= 0.0:
        return 0.0, 0.0
    V = math.sqrt(V2)
    alpha = math.atan2(wf, u)
    beta = math.asin(max(-1.0, min(1.0, v / V)))
    lim = fp.limit
    ab = abs(beta)
    if ab <= lim:
        share = 1.0
    else:
        share = math.cos(0.5 * math.pi * (ab - lim) / (0.5 * math.pi - lim)) ** 2
    # the polynomials are dimensional at q_ref: scale with the actual dynamic pressure
    k_long = 0.5 * rho * (u * u + wf * wf + share * v * v) / fp.q_ref
    k_lat = 0.5 * rho * V2 / fp.q_ref
    out[0] = k_long * _coef(fp, 0, alpha)
    out[2] = k_long * _coef(fp, 1, alpha)
    out[4] = k_long * _coef(fp, 2, alpha)
    out[1] = k_lat * _coef(fp, 3, beta)
    out[5] = k_lat * _coef(fp, 4, beta)
    return alpha, beta


@njit
def hub_drag_add(u, v, w, p, q, r, rho, fp, out):
    """Add the drag of the rotor hub and mast (module docstring) to the loads ``out`` (6,) at O, body axes.

    ``u, v, w``: velocity of O relative to the air, ``p, q, r``: body rates (body axes, SI)."""
    if fp.hub_drag_area <= 0.0:
        return
    hx, hy, hz = fp.hub_x, fp.hub_y, fp.hub_z
    uh = u + q * hz - r * hy
    vh = v + r * hx - p * hz
    wh = w + p * hy - q * hx
    k = -0.5 * rho * math.sqrt(uh * uh + vh * vh + wh * wh) * fp.hub_drag_area
    fx, fy, fz = k * uh, k * vh, k * wh
    out[0] += fx
    out[1] += fy
    out[2] += fz
    out[3] += hy * fz - hz * fy
    out[4] += hz * fx - hx * fz
    out[5] += hx * fy - hy * fx
