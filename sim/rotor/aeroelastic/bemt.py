"""Blade-element momentum theory (BEMT) for hover and axial flight: the independent reference for the
full aeroelastic rotor model's hover check, with the same airfoil tables and section loads.

Per annulus (Leishman, *Principles of Helicopter Aerodynamics*, 2nd ed., ch. 3; Johnson,
*Helicopter Theory*, ch. 2): the blade-element thrust of a rigid, untilted blade at the local pitch
theta(r) = theta0 + theta_tw r/R (theta0 at r = 0, Padfield) from :func:`section_loads` with
ut = Omega r, up = (mu_z + lambda_i) Omega R (full angles, Mach from the section speed) equals the
annulus momentum thrust

    dC_T/dr = 4 F r lambda_i (mu_z + lambda_i)         (r = r/R, mu_z = V_climb / (Omega R))

with Prandtl's tip-loss factor F = (2/pi) acos(exp(-N_b (1 - r) / (2 r phi))), phi = atan(lambda/r)
(optional; Leishman ch. 3). The blade is aerodynamic from the root cut-out to the tip. Power
C_P = integral of N_b (-fy) r / (rho pi R (Omega R)^2) dr (profile and induced), torque C_Q = C_P.
Coefficients use rho pi R^2 (Omega R)^2 (and (Omega R)^3 for power).

Also :func:`blade_element_uniform`: the same blade elements with a uniform inflow (no momentum per
annulus), and :func:`uniform_inflow_rotor` closing it with global momentum C_T = 2 lambda_i (mu_z +
lambda_i): the classical closed forms C_T = sigma a/2 (theta_75/3 ... ) follow from it for a linear
airfoil.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

from sim.rotor.aeroelastic.aero import section_loads

__all__ = [
    "RotorGeometry",
    "BemtResult",
    "bemt_axial",
    "blade_element_uniform",
    "uniform_inflow_rotor",
    "prandtl_tip_loss",
    "bemt_collective_for_ct",
]

SOUND_SPEED_ISA_SL = 340.294
"""Speed of sound at ISA sea level [m/s]."""
RHO_ISA_SL = 1.225
"""Air density at ISA sea level [kg/m^3]."""


class RotorGeometry(NamedTuple):
    """Rigid-blade rotor geometry for the reference models (SI, radians)."""

    radius: float
    omega: float
    chord: float
    n_blades: int
    twist: float  # linear, theta_tw over r/R from 0 to 1
    root_cutout: float  # r/R where the aerodynamic blade starts

    @classmethod
    def from_config(cls, main_rotor):
        """From ``load_aircraft().main_rotor``."""
        return cls(
            main_rotor.radius,
            main_rotor.omega,
            main_rotor.chord,
            main_rotor.blades,
            main_rotor.twist,
            main_rotor.root_cutout,
        )

    @property
    def solidity(self) -> float:
        return self.n_blades * self.chord / (math.pi * self.radius)


class BemtResult(NamedTuple):
    """Rotor performance and the radial distributions (at the annulus mid-points ``r``)."""

    ct: float
    cp: float
    r: np.ndarray  # r/R
    lam: np.ndarray  # total inflow ratio mu_z + lambda_i
    dct_dr: np.ndarray
    dcp_dr: np.ndarray
    alpha: np.ndarray  # rad
    mach: np.ndarray
    tip_loss: np.ndarray  # F

    @property
    def cq(self) -> float:
        return self.cp

    @property
    def figure_of_merit(self) -> float:
        """Ideal induced power over actual power, C_T^1.5 / (sqrt(2) C_P) (hover only)."""
        return self.ct**1.5 / (math.sqrt(2.0) * self.cp)


def prandtl_tip_loss(n_blades, r, lam):
    """Prandtl's tip-loss factor F at r = r/R for total inflow ratio ``lam`` (Leishman ch. 3)."""
    phi = math.atan2(lam, r)
    if phi <= 0.0:
        return 1.0
    f = 0.5 * n_blades * (1.0 - r) / (r * phi)
    return (2.0 / math.pi) * math.acos(min(1.0, math.exp(-f)))


def _theta_fn(geom, theta0, theta_of_r):
    if theta_of_r is not None:
        return theta_of_r
    return lambda r: theta0 + geom.twist * r


def _stations(geom, n_stations):
    edges = np.linspace(geom.root_cutout, 1.0, n_stations + 1)
    return 0.5 * (edges[1:] + edges[:-1]), np.diff(edges)


def _element(tab, geom, rho, sound_speed, r, theta, lam):
    """(dC_T/dr, dC_P/dr, alpha, mach) of all blades at r for total inflow ratio ``lam``."""
    vtip = geom.omega * geom.radius
    fx, fy, fz, mx, alpha, mach = section_loads(
        tab, rho, sound_speed, geom.chord, vtip * r, vtip * lam, 0.0, theta, 0.0, 0.0, 0.0
    )
    norm = rho * math.pi * geom.radius * vtip * vtip
    return geom.n_blades * fz / norm, geom.n_blades * (-fy) * r / norm, alpha, mach


def bemt_axial(
    tab,
    geom: RotorGeometry,
    theta0: float,
    mu_z: float = 0.0,
    rho: float = RHO_ISA_SL,
    sound_speed: float = SOUND_SPEED_ISA_SL,
    n_stations: int = 100,
    tip_loss: bool = True,
    theta_of_r: Callable | None = None,
) -> BemtResult:
    """BEMT thrust and power in hover (``mu_z = 0``) or axial climb (``mu_z = V_c/(Omega R) > 0``).

    ``theta0`` [rad] is the pitch at r = 0 (Padfield) with the linear twist of ``geom``; or pass
    ``theta_of_r(r/R) -> rad`` for any other pitch distribution. Raises ``ValueError`` naming the station
    if an annulus has no momentum solution (e.g. descent into the vortex-ring state).
    """
    if mu_z < 0.0:
        raise ValueError(f"bemt_axial: mu_z = {mu_z} < 0 (descent) is outside momentum theory")
    th = _theta_fn(geom, theta0, theta_of_r)
    r, dr = _stations(geom, n_stations)
    out = {k: np.empty_like(r) for k in ("lam", "dct", "dcp", "alpha", "mach", "F")}
    for i, ri in enumerate(r):
        theta = th(ri)

        def resid(li, ri=ri, theta=theta):
            lam = mu_z + li
            dct = _element(tab, geom, rho, sound_speed, ri, theta, lam)[0]
            f = prandtl_tip_loss(geom.n_blades, ri, lam) if tip_loss else 1.0
            return dct - 4.0 * f * ri * li * abs(lam)

        lo, hi = -0.3, 0.5
        if resid(lo) * resid(hi) > 0.0:
            raise ValueError(
                f"bemt_axial: no momentum solution at r/R = {ri:.4f} "
                f"(theta = {math.degrees(theta):.2f} deg, mu_z = {mu_z})"
            )
        li = brentq(resid, lo, hi, xtol=1e-14, rtol=1e-13, maxiter=200)
        lam = mu_z + li
        dct, dcp, alpha, mach = _element(tab, geom, rho, sound_speed, ri, theta, lam)
        out["lam"][i], out["dct"][i], out["dcp"][i] = lam, dct, dcp
        out["alpha"][i], out["mach"][i] = alpha, mach
        out["F"][i] = prandtl_tip_loss(geom.n_blades, ri, lam) if tip_loss else 1.0
    ct = float(np.sum(out["dct"] * dr))
    cp = float(np.sum(out["dcp"] * dr))
    return BemtResult(ct, cp, r, out["lam"], out["dct"], out["dcp"], out["alpha"], out["mach"], out["F"])


def blade_element_uniform(
    tab,
    geom: RotorGeometry,
    theta0: float,
    lam: float,
    rho: float = RHO_ISA_SL,
    sound_speed: float = SOUND_SPEED_ISA_SL,
    n_stations: int = 100,
    theta_of_r: Callable | None = None,
):
    """Blade-element (C_T, C_P) of the rotor in axial flow with a uniform total inflow ratio ``lam``."""
    th = _theta_fn(geom, theta0, theta_of_r)
    r, dr = _stations(geom, n_stations)
    ct = cp = 0.0
    for ri, dri in zip(r, dr, strict=True):
        dct, dcp, _, _ = _element(tab, geom, rho, sound_speed, ri, th(ri), lam)
        ct += dct * dri
        cp += dcp * dri
    return ct, cp


def uniform_inflow_rotor(
    tab,
    geom: RotorGeometry,
    theta0: float,
    mu_z: float = 0.0,
    rho: float = RHO_ISA_SL,
    sound_speed: float = SOUND_SPEED_ISA_SL,
    n_stations: int = 100,
    theta_of_r: Callable | None = None,
):
    """Blade elements with uniform inflow closed by global momentum, C_T = 2 lambda_i (mu_z + lambda_i).

    Returns ``(ct, cp, lam_total)``.
    """

    def resid(li):
        ct, _ = blade_element_uniform(tab, geom, theta0, mu_z + li, rho, sound_speed, n_stations, theta_of_r)
        return ct - 2.0 * li * abs(mu_z + li)

    li = brentq(resid, -0.3, 0.5, xtol=1e-14, rtol=1e-13, maxiter=200)
    ct, cp = blade_element_uniform(tab, geom, theta0, mu_z + li, rho, sound_speed, n_stations, theta_of_r)
    return ct, cp, mu_z + li


def bemt_collective_for_ct(
    tab,
    geom: RotorGeometry,
    ct_target: float,
    mu_z: float = 0.0,
    theta_bounds: tuple[float, float] = (0.0, 0.35),
    **kwargs,
) -> tuple[float, BemtResult]:
    """Collective theta0 [rad] (r = 0 reference) that gives ``ct_target`` by BEMT, and the result there.

    Keyword arguments go to :func:`bemt_axial`. Raises ``ValueError`` if the target is not reached
    within ``theta_bounds``.
    """

    def f(th):
        return bemt_axial(tab, geom, th, mu_z=mu_z, **kwargs).ct - ct_target

    lo, hi = theta_bounds
    if f(lo) * f(hi) > 0.0:
        raise ValueError(
            f"bemt_collective_for_ct: C_T = {ct_target} not reached for theta0 in "
            f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg"
        )
    th = brentq(f, lo, hi, xtol=1e-10)
    return th, bemt_axial(tab, geom, th, mu_z=mu_z, **kwargs)
