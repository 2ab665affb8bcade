"""Tail rotor: blade-element thrust with uniform inflow, Pitt–Peters mean (uniform) dynamic inflow,
torque and power (Bailey-type actuator-disc rotor as in Helisim; Padfield, *Helicopter Flight Dynamics*,
2nd ed., Sec. 3.2.3, Eqs. 3.196-3.205; Bailey, NACA Report 716, 1941).

The tail rotor sits at ``r`` (body axes from the reference point) with its thrust along body +y (to
starboard: with the anticlockwise main rotor this balances the main-rotor torque). Non-dimensional with
``Omega_t R_t``: the velocity of the hub relative to the air ``v_t = v_O + omega x r`` gives the advance
ratio in the disc plane ``mu = sqrt(u_t^2 + w_t^2)/(Omega R)`` and the axial ratio ``mu_z = v_t,y/(Omega R)``
(positive when moving along the thrust, i.e. climb, same convention as the main-rotor inflow: the total
flow through the disc against the thrust is ``lam_tot = mu_z + lam``). Blade element with a linear lift
slope ``a``, solidity ``s``, linear twist ``theta_tw``, no flapping (Padfield Eq. 3.197 without the
flapping and delta-3 terms; Johnson, *Helicopter Theory*, Eq. 5.35)::

    C_T = (a s / 2) [theta0 (1/3 + mu^2/2) + theta_tw (1 + mu^2)/4 - lam_tot/2]
    C_Q = C_T lam_tot + (s delta0/8)(1 + 3 mu^2)                      (Padfield Eq. 3.205)

Inflow: the Pitt–Peters uniform mode (Pitt & Peters, Vertica 5, 1981; Peters & HaQuang, JAHS 33, 1988)
``(8/(3 pi)) d(lam)/d(psi) = C_T - 2 lam V_T``, ``V_T = sqrt(mu^2 + lam_tot^2)``, psi = Omega t, whose
fixed point is Glauert's momentum theory ``C_T = 2 lam V_T``. Its time constant is small (about 10 ms
for the Bo-105: the RK4 step must stay below about 12 ms); :func:`steady_inflow` gives the quasi-steady
solution by bisection (used when ``tp.dynamic`` is 0 and for trim). In hover the fixed point is the
closed form ``lam = (a s/16) (sqrt(1 + 64 theta0/(3 a s)) - 1)`` (untwisted).

Dimensional: ``T = rho pi R^2 (Omega R)^2 C_T`` along +y, torque ``Q = rho pi R^3 (Omega R)^2 C_Q`` and
power ``P = Q Omega``. The rotor's angular velocity is ``spin Omega`` about body +y (``spin = +1``: the top
blade moves aft); the drive-torque reaction on the airframe is ``-spin Q`` about body y.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit

__all__ = ["TailRotorParams", "tail_rotor_params", "thrust_coefficient", "steady_inflow", "tail_rotor_loads",
           "hover_inflow_closed_form"]


class TailRotorParams(NamedTuple):
    """Tail-rotor data (SI, radians)."""

    radius: float
    omega: float
    solidity: float
    lift_slope: float
    profile_drag: float
    twist: float
    r: np.ndarray
    """(3,) hub position from the reference point, body axes [m]."""
    spin: float
    """+1: angular velocity along body +y (top blade moving aft); -1 the other way."""
    dynamic: int
    """1: Pitt–Peters uniform dynamic inflow (state); 0: quasi-steady inflow."""
    kappa: float = 1.0
    """Empirical induced-power factor: the blades see kappa times the momentum inflow."""


def tail_rotor_params(tr_cfg, *, spin: float = 1.0, dynamic: bool = True, y: float = 0.0) -> TailRotorParams:
    """Build :class:`TailRotorParams` from the ``[tail_rotor]`` config section."""
    if spin not in (1.0, -1.0):
        raise ValueError(f"tail_rotor_params: spin must be +1 or -1, got {spin}")
    return TailRotorParams(float(tr_cfg.radius), float(tr_cfg.omega), float(tr_cfg.solidity),
                           float(tr_cfg.lift_slope), float(tr_cfg.profile_drag), float(tr_cfg.twist),
                           np.array([tr_cfg.x, y, tr_cfg.z], dtype=float), float(spin), 1 if dynamic else 0,
                           float(tr_cfg.induced_power_factor))


def hover_inflow_closed_form(theta0: float, lift_slope: float, solidity: float) -> float:
    """Hover inflow of an untwisted rotor from blade element + momentum theory:
    ``(a s/16)(sqrt(1 + 64 theta0/(3 a s)) - 1)``."""
    k = lift_slope * solidity
    return k / 16.0 * (math.sqrt(1.0 + 64.0 * theta0 / (3.0 * k)) - 1.0)


@njit
def thrust_coefficient(theta0, lam, mu, mu_z, tp):
    """Blade-element C_T of the tail rotor (thrust along +y positive)."""
    return 0.5 * tp.lift_slope * tp.solidity * (theta0 * (1.0 / 3.0 + 0.5 * mu * mu)
                                                + 0.25 * tp.twist * (1.0 + mu * mu)
                                                - 0.5 * (mu_z + tp.kappa * lam))


@njit
def steady_inflow(theta0, mu, mu_z, tp):
    """Quasi-steady inflow: the root of ``C_T(lam) - 2 lam V_T(lam)``, bisection on [-1, 1] (52 halvings)."""
    lo, hi = -1.0, 1.0
    for _ in range(52):
        mid = 0.5 * (lo + hi)
        f = thrust_coefficient(theta0, mid, mu, mu_z, tp) - 2.0 * mid * math.sqrt(mu * mu + (mu_z + mid) ** 2)
        if f > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit
def tail_rotor_loads(theta0, lam, vx, vy, vz, rho, tp, out):
    """Tail-rotor loads about the reference point and the inflow derivative.

    Parameters
    ----------
    theta0 : float
        Tail-rotor collective pitch [rad].
    lam : float
        Inflow state (uniform induced inflow / (Omega R), positive against the thrust).
    vx, vy, vz : float
        Velocity of the tail-rotor hub relative to the air, body axes [m/s] (includes omega x r).
    rho : float
        Air density [kg/m^3].
    tp : TailRotorParams
    out : (6,) float64
        Receives X, Y, Z [N] and L, M, N [N m] about the reference point, body axes.

    Returns
    -------
    (lam_dot [1/s], thrust [N], torque [N m], power [W], lam_used)
    """
    vt = tp.omega * tp.radius
    mu = math.sqrt(vx * vx + vz * vz) / vt
    mu_z = vy / vt
    if tp.dynamic == 1:
        lam_u = lam
    else:
        lam_u = steady_inflow(theta0, mu, mu_z, tp)
    ct = thrust_coefficient(theta0, lam_u, mu, mu_z, tp)
    lt = mu_z + lam_u
    v_t = math.sqrt(mu * mu + lt * lt)
    if tp.dynamic == 1:
        lam_dot = tp.omega * (3.0 * math.pi / 8.0) * (ct - 2.0 * lam_u * v_t)
    else:
        lam_dot = 0.0
    # induced power with the empirical factor kappa (the blades see kappa times the momentum inflow)
    cq = ct * (mu_z + tp.kappa * lam_u) + tp.solidity * tp.profile_drag / 8.0 * (1.0 + 3.0 * mu * mu)
    area = math.pi * tp.radius * tp.radius
    thrust = rho * area * vt * vt * ct
    torque = rho * area * vt * vt * tp.radius * cq
    rx, rz = tp.r[0], tp.r[2]  # (r_y does not enter: the thrust is along y)
    out[0] = 0.0
    out[1] = thrust
    out[2] = 0.0
    # r x (0, T, 0) plus the drive-torque reaction about y
    out[3] = -rz * thrust
    out[4] = -tp.spin * torque
    out[5] = rx * thrust
    return lam_dot, thrust, torque, torque * tp.omega, lam_u
