r"""Analytic quasi-steady response of a centre-spring rotor in hover to the body rates p and q.

What
----
The rigid-blade rotor of Helisim (Padfield, *Helicopter Flight Dynamics*, 2nd ed., 2007, sec. 3.2.1 and
the hover derivatives of sec. 4.3; Johnson, *Helicopter Theory*, 1980, ch. 5 and 12): every blade
flaps by beta about a hinge at the rotor centre against the hub spring K_beta, flap inertia I_beta,
and the hub turns at the constant rates (p, q) (shaft axes: x forward, y right, z down; the rotor
turns anticlockwise seen from above; psi from the tail). In non-dimensional time psi = Omega t the
flap equation is

.. math::

    \beta'' + 2\zeta\lambda_\beta \beta' + \lambda_\beta^2 \beta
        = m_a(\psi) + 2(\bar p \cos\psi - \bar q \sin\psi),
    \qquad \lambda_\beta^2 = 1 + K_\beta / (I_\beta \Omega^2),

with the gyroscopic forcing 2 (p cos psi - q sin psi) / Omega of the rotating hub (Padfield Eq.
3.19 without the hub angular accelerations) and the aerodynamic flap moment of the linear blade
element (lift slope a(r), small angles, root cut-out r_c R, no lift outboard of B R)

.. math::

    m_a = A_3 \left( -\beta' + \bar p \sin\psi + \bar q \cos\psi
          - \kappa (\lambda_s \sin\psi + \lambda_c \cos\psi) \right),
    \qquad A_3 = \frac{\rho c R^4}{2 I_\beta} \int_{r_c}^{B} a(\bar r) \bar r^3 d\bar r

(A_3 = gamma / 8 for a constant lift slope, no cut-out and no tip loss). The first-harmonic inflow
lambda_s, lambda_c (inflow = lambda0 + r (lambda_s sin psi + lambda_c cos psi), down) is

- zero (``inflow="uniform"``: the classical result, Helisim), or
- the quasi-steady Pitt–Peters response of hover (``inflow="pitt-peters"``; Pitt & Peters 1981,
  Peters & HaQuang 1988): ``lambda_{s,c} = C_{sin,cos} / lambda0`` with the lift moments
  ``C_sin = N_b I_beta m_s / (2 rho pi R^5 B^2)`` (the load coefficients of the model's effective disc,
  ``sim.rotor.aeroelastic.dynamics``) and the blades seeing kappa times the states, plus optionally the
  wake-curvature inflow ``K_R (p_bar, q_bar)`` (``inflow.wake_curvature_inflow`` in hover).

The harmonic balance beta = beta1c cos psi + beta1s sin psi gives two linear equations,

.. math::

    S \beta_{1c} + G \beta_{1s} = f A_3 (1 - \kappa K_R) \bar q + 2 \bar p, \qquad
    -G \beta_{1c} + S \beta_{1s} = f A_3 (1 - \kappa K_R) \bar p - 2 \bar q,

with S = lambda_beta^2 - 1, G = f A_3 + 2 zeta lambda_beta and the inflow factor
f = 1 / (1 + kappa A_3 K_in), K_in = N_b I_beta / (2 rho pi R^5 B^2 lambda0) (f = 1 for uniform inflow):
the effective Lock number reduced by the inflow that the blades' own aerodynamic moment induces.

Hub moments on the airframe at the hub centre (shaft axes) are the spring moments of the blades,
``L = -N_b/2 K_beta beta1s``, ``M = -N_b/2 K_beta beta1c`` (Padfield Eq. 3.92), plus two moments in
quadrature: the moment of the in-plane blade forces acting at the flapped height (the "torque tilt":
with a blade torque Q_b the drag of a blade flapped by beta acts r beta above the hub plane) and that
of the flap damper C_beta beta_dot (C_beta = 2 zeta lambda_beta I_beta Omega), together
``dL = -N_b/2 Q' beta1c``, ``dM = N_b/2 Q' beta1s`` with ``Q' = Q_b - C_beta Omega``.

Without spring (S = 0) and with uniform inflow this is the articulated-rotor result beta1c = 16 q_bar
/ gamma - p_bar (the disc lags the shaft by 16/gamma rate / Omega and is tilted by the gyroscopic
term); with a stiff spring the hub carries the whole gyroscopic moment N_b I_beta Omega (q, -p).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["CentreSpringRotor", "RateResponse", "lift_moment_integral", "hover_rate_response"]


class CentreSpringRotor(NamedTuple):
    """The rotor data the analytic result needs (SI)."""

    blades: int
    radius: float
    omega: float
    chord: float
    flap_inertia: float
    flap_spring: float
    lift_slope: float
    """Low-Mach lift slope a0 [1/rad] (Prandtl–Glauert a0 / sqrt(1 - M^2) along the span)."""
    root_cutout: float = 0.0
    """r_c / R of the first lifting station."""
    tip_loss: float = 1.0
    """B: no lift outboard of B R."""
    damping_ratio: float = 0.0
    """Structural damping ratio of the flap mode."""
    drag_divergence_mach: float = 0.75
    """Above this Mach number the lift slope is held (as ``sim.rotor.aeroelastic.airfoil``)."""


class RateResponse(NamedTuple):
    """First-harmonic flapping [rad per rad/s] and hub moments [N m per rad/s] per unit body rate.

    ``dbeta_dp = (dbeta1c/dp, dbeta1s/dp)``, ``dbeta_dq`` likewise; ``dmoment_dp = (dL/dp, dM/dp)``,
    ``dmoment_dq = (dL/dq, dM/dq)`` in shaft axes at the hub centre; ``a3`` the aerodynamic flap-moment
    coefficient A_3, ``inflow_factor`` f."""

    dbeta_dp: tuple
    dbeta_dq: tuple
    dmoment_dp: tuple
    dmoment_dq: tuple
    a3: float
    inflow_factor: float


def lift_moment_integral(rotor: CentreSpringRotor, sound_speed: float, n: int = 400) -> float:
    """int_{r_c}^{B} a(r) r^3 dr (r = r/R) with the Prandtl–Glauert lift slope of the hover Mach number
    Omega r / sound_speed (Gauss–Legendre)."""
    x, w = np.polynomial.legendre.leggauss(n)
    lo, hi = rotor.root_cutout, rotor.tip_loss
    r = 0.5 * (lo + hi) + 0.5 * (hi - lo) * x
    mach = np.minimum(rotor.omega * rotor.radius * r / sound_speed, rotor.drag_divergence_mach)
    a = rotor.lift_slope / np.sqrt(1.0 - mach * mach)
    return float(0.5 * (hi - lo) * np.sum(w * a * r**3))


def hover_rate_response(rotor: CentreSpringRotor, rho: float, sound_speed: float, lambda0: float = 0.05,
                        inflow: str = "uniform", kappa: float = 1.0, wake_curvature: float = 0.0,
                        blade_torque: float = 0.0) -> RateResponse:
    """The analytic quasi-steady flapping and hub moments per unit p and q in hover (module docstring).

    ``lambda0``: mean Pitt–Peters inflow state (used with ``inflow="pitt-peters"``); ``kappa``: the
    factor on the inflow the blades see; ``wake_curvature``: K_R (Pitt–Peters only); ``blade_torque``
    Q_b [N m]: the in-plane moment of one blade's forces about the shaft (its share of the rotor
    torque), for the torque-tilt term."""
    if inflow not in ("uniform", "pitt-peters"):
        raise ValueError(f"inflow must be 'uniform' or 'pitt-peters', got {inflow!r}")
    nb, R, om = rotor.blades, rotor.radius, rotor.omega
    ib, kb = rotor.flap_inertia, rotor.flap_spring
    a3 = rho * rotor.chord * R**4 / (2.0 * ib) * lift_moment_integral(rotor, sound_speed)
    if inflow == "pitt-peters":
        k_in = nb * ib / (2.0 * rho * math.pi * R**5 * rotor.tip_loss**2 * lambda0)
        f = 1.0 / (1.0 + kappa * a3 * k_in)
        k_r = wake_curvature
    else:
        f, k_r = 1.0, 0.0
    lam_b = math.sqrt(1.0 + kb / (ib * om * om))
    S = lam_b * lam_b - 1.0
    G = f * a3 + 2.0 * rotor.damping_ratio * lam_b
    aero = f * a3 * (1.0 - kappa * k_r)
    A = np.array([[S, G], [-G, S]])

    quad = blade_torque - 2.0 * rotor.damping_ratio * lam_b * ib * om * om

    def per_rate(pbar, qbar):
        b1c, b1s = np.linalg.solve(A, [aero * qbar + 2.0 * pbar, aero * pbar - 2.0 * qbar])
        L = -0.5 * nb * (kb * b1s + quad * b1c)
        M = -0.5 * nb * (kb * b1c - quad * b1s)
        return (b1c / om, b1s / om), (L / om, M / om)

    bp, mp = per_rate(1.0, 0.0)
    bq, mq = per_rate(0.0, 1.0)
    return RateResponse(bp, bq, mp, mq, float(a3), float(f))
