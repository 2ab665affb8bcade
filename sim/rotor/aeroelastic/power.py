r"""Where the aeroelastic rotor's shaft power goes: induced, profile and propulsive power.

Energy balance of the blades over one revolution of a periodic steady state in a steady, non-rotating
hub frame (Johnson, *Helicopter Theory*, 1980, sec. 5.7; Padfield, *Helicopter Flight Dynamics*, 2nd ed.,
sec. 3.2.1): the shaft power equals the mean rate of work of the blades against the air,
``P = -sum int f . v_sec dr`` (f the air load on a section, v_sec its velocity in the hub frame; the
kinetic and strain energy of the blades are periodic). With the velocity of the air relative to a
section ``V = W - lambda_b Omega R z + (-v_sec)`` (W the free stream in the hub frame, ``-vel_hub``;
lambda_b the inflow the blades see) this splits exactly into

- the **profile** power ``sum int f . V dr``: only the drag does work along the relative wind, so
  this is ``sum int D |V| dr`` (skin friction, pressure drag, the compressibility drag rise, stall),
  plus the small work of the apparent-mass forces and the structural damping;
- the **induced** power ``sum int f_up lambda_b Omega R dr``: with the Pitt–Peters inflow
  ``lambda_b = kappa (lambda0 + r (lambda_s sin psi + lambda_c cos psi))`` it is
  ``kappa Omega R (lambda0 T_a - lambda_s L_a / R - lambda_c M_a / R)`` from the aerodynamic thrust and
  hub moments (the same lift moments that drive the inflow);
- the **propulsive** power ``F_a . vel_hub``: the rotor's aerodynamic force times the hub velocity
  relative to the air (in level flight the parasite power of everything the rotor pulls, in a climb
  also the climb power).

:func:`rotor_power_split` computes the shaft, induced and propulsive powers from one revolution and
gives the profile power as the remainder (so the three add up to the shaft power exactly); with the
profile drag of the airfoil table set to zero the remainder is the apparent-mass and damping work only
(checked in the tests).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["RotorPower", "rotor_power_split", "power_of_revolution"]


class RotorPower(NamedTuple):
    """Mean powers over one revolution [W]: ``shaft`` = induced + profile + propulsive."""

    shaft: float
    induced: float
    profile: float
    propulsive: float


def power_of_revolution(params, rev, vel_hub, omega: float) -> RotorPower:
    """The power split (module docstring) of one revolution ``rev`` (a ``RunResult`` of equally spaced
    steps over one revolution) at the hub velocity ``vel_hub`` (shaft axes, relative to the air) [m/s]."""
    R = params.R
    shaft = float(np.mean(rev.hub[:, 5]) * omega)
    ha = rev.hub_aero
    lam = rev.lam
    thrust = -ha[:, 2]
    harm = params.harmonic_inflow * (lam[:, 1] * (-ha[:, 3]) + lam[:, 2] * (-ha[:, 4])) / R
    induced = float(np.mean(params.kappa * omega * R * (lam[:, 0] * thrust + harm)))
    propulsive = float(np.mean(ha[:, 0:3] @ np.asarray(vel_hub, dtype=float)))
    return RotorPower(shaft, induced, shaft - induced - propulsive, propulsive)


def rotor_power_split(rotor, hub, controls, tol: float = 1e-8) -> RotorPower:
    """March ``rotor`` (an :class:`~sim.rotor.aeroelastic.rotor.AeroelasticRotor`, best already in the
    periodic state of ``hub``, ``controls``) to its periodic state and split the power of the last
    revolution."""
    from sim.rotor.aeroelastic.trim import periodic_state

    ps = periodic_state(rotor, hub, controls, tol=tol, per_tol=2e-5)
    return power_of_revolution(rotor.model.params, ps.rev, hub.vel, controls.omega)
