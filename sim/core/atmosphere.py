"""International Standard Atmosphere: troposphere (0-11 km) and the isothermal lower stratosphere
(11-20 km), with a temperature offset.

ISO 2533:1975 / ICAO Doc 7488 (also U.S. Standard Atmosphere 1976, identical below 32 km):
``T = T0 - L h`` and ``p = p0 (T/T0)^(g0/(R L))`` up to the tropopause ``h11 = 11 000 m``, then
``T = 216.65 K`` and ``p = p11 exp(-g0 (h - h11)/(R T11))``. ``rho = p/(R T)``, ``a = sqrt(gamma R T)``.
Here ``h`` is the geopotential altitude [m] (the difference from geometric altitude is 0.2 % at 11 km and
is neglected for a helicopter). Above 20 km the isothermal layer is continued; below sea level the
tropospheric law is continued.

Temperature offset ``dT`` [K] (ISA + dT day): the pressure stays the ISA pressure at the altitude
(pressure altitude = altitude) and the temperature is shifted, so ``rho = p/(R (T_isa + dT))``.
"""

from __future__ import annotations

import math

from rotor_db.jit import njit

__all__ = ["T0", "P0", "RHO0", "LAPSE", "R_AIR", "GAMMA", "H_TROPOPAUSE", "isa", "atmosphere"]

T0 = 288.15
"""Sea-level temperature [K]."""
P0 = 101325.0
"""Sea-level pressure [Pa]."""
LAPSE = 0.0065
"""Tropospheric temperature lapse rate [K/m]."""
R_AIR = 287.05287
"""Specific gas constant of dry air [J/(kg K)] (ISO 2533)."""
GAMMA = 1.4
"""Ratio of specific heats [-]."""
G_ISA = 9.80665
"""Standard gravity used by the ISA [m/s^2]."""
H_TROPOPAUSE = 11000.0
"""Tropopause altitude [m]."""
T11 = T0 - LAPSE * H_TROPOPAUSE
P11 = P0 * (T11 / T0) ** (G_ISA / (R_AIR * LAPSE))
RHO0 = P0 / (R_AIR * T0)
"""Sea-level density [kg/m^3] (1.2250)."""


@njit
def atmosphere(h, dT):
    """ISA + dT at altitude ``h`` [m]; returns ``(T [K], p [Pa], rho [kg/m^3], a [m/s])``."""
    if h <= H_TROPOPAUSE:
        t_isa = T0 - LAPSE * h
        p = P0 * (t_isa / T0) ** (G_ISA / (R_AIR * LAPSE))
    else:
        t_isa = T11
        p = P11 * math.exp(-G_ISA * (h - H_TROPOPAUSE) / (R_AIR * T11))
    t = t_isa + dT
    rho = p / (R_AIR * t)
    a = math.sqrt(GAMMA * R_AIR * t)
    return t, p, rho, a


def isa(h: float, dT: float = 0.0) -> tuple[float, float, float, float]:
    """Python entry point of :func:`atmosphere` with input checks (altitude -1 km .. 20 km)."""
    h = float(h)
    dT = float(dT)
    if not (math.isfinite(h) and -1000.0 <= h <= 20000.0):
        raise ValueError(f"isa: altitude {h} m outside the modelled range -1000 .. 20000 m")
    if not (math.isfinite(dT) and -80.0 <= dT <= 80.0):
        raise ValueError(f"isa: temperature offset {dT} K outside -80 .. 80 K")
    return atmosphere(h, dT)
