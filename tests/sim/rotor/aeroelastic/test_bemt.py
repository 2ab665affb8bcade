"""BEMT reference: classical closed forms for a linear airfoil, momentum consistency, Bo-105 hover."""

import math

import numpy as np
import pytest

from sim.config.aircraft import load_aircraft
from sim.rotor.aeroelastic.airfoil import build_naca23012_table
from sim.rotor.aeroelastic.bemt import (
    RotorGeometry,
    bemt_axial,
    blade_element_uniform,
    prandtl_tip_loss,
    uniform_inflow_rotor,
)

D = math.pi / 180.0
CFG = load_aircraft()
TAB = build_naca23012_table(CFG.airfoil)
GEOM = RotorGeometry.from_config(CFG.main_rotor)
A0 = CFG.airfoil.lift_slope
ALPHA0 = CFG.airfoil.zero_lift_angle
INCOMPRESSIBLE = 1e9  # sound speed that switches compressibility off: the airfoil is then linear


def test_ideal_twist_uniform_inflow_closed_form():
    """theta = theta_t/r (measured from zero lift) gives uniform inflow; with the linear airfoil
    4 lambda^2 = sigma a/2 (theta_t - lambda) and C_T = 2 lambda^2 (1 - r0^2) (Leishman ch. 3)."""
    r0, th_t = 0.3, 0.07
    geom = GEOM._replace(root_cutout=r0)
    sa = geom.solidity * A0
    lam = (-sa / 2 + math.sqrt((sa / 2) ** 2 + 8 * sa * th_t)) / 8
    ct_cf = 2 * lam**2 * (1 - r0**2)
    res = bemt_axial(
        TAB, geom, 0.0, sound_speed=INCOMPRESSIBLE, tip_loss=False, theta_of_r=lambda r: th_t / r + ALPHA0
    )
    assert res.ct == pytest.approx(ct_cf, rel=0.02)
    assert res.ct == pytest.approx(sa / 4 * (th_t - lam) * (1 - r0**2), rel=0.02)
    assert np.ptp(res.lam) / np.mean(res.lam) < 0.03  # uniform to the small-angle error


def test_linear_twist_uniform_inflow_closed_form():
    """C_T = sigma a/2 [theta0 (1-r0^3)/3 + theta_tw (1-r0^4)/4 - lambda (1-r0^2)/2], theta from zero lift."""
    r0, lam = 0.2, 0.05
    geom = GEOM._replace(root_cutout=r0)
    th0 = 14.3 * D
    ct, cp = blade_element_uniform(TAB, geom, th0, lam, sound_speed=INCOMPRESSIBLE)
    sa = geom.solidity * A0
    ct_cf = sa / 2 * ((th0 - ALPHA0) * (1 - r0**3) / 3 + geom.twist * (1 - r0**4) / 4 - lam * (1 - r0**2) / 2)
    assert ct == pytest.approx(ct_cf, rel=0.01)
    # power = induced (lambda C_T) + profile (sigma cd0/8 with cd at the local angle), to first order
    assert cp > lam * ct
    assert cp - lam * ct < geom.solidity * 0.02 / 8 * 2
    # theta_75 form of the same law for r0 = 0
    g0 = GEOM._replace(root_cutout=0.0)
    ct0, _ = blade_element_uniform(TAB, g0, th0, lam, sound_speed=INCOMPRESSIBLE)
    th75 = th0 + 0.75 * g0.twist - ALPHA0
    assert ct0 == pytest.approx(g0.solidity * A0 / 2 * (th75 / 3 - lam / 2), rel=0.01)


def test_uniform_inflow_rotor_momentum():
    ct, cp, lam = uniform_inflow_rotor(TAB, GEOM, 12 * D)
    assert ct == pytest.approx(2 * lam**2, rel=1e-10)


def test_bemt_momentum_consistency_and_tip_loss():
    res = bemt_axial(TAB, GEOM, 14.3 * D)
    r, dr = res.r, np.diff(np.linspace(GEOM.root_cutout, 1.0, len(res.r) + 1))
    mom = np.sum(4 * res.tip_loss * r * res.lam**2 * dr)
    assert mom == pytest.approx(res.ct, rel=1e-9)
    no_tl = bemt_axial(TAB, GEOM, 14.3 * D, tip_loss=False)
    assert res.ct < no_tl.ct
    assert prandtl_tip_loss(4, 0.999, 0.05) < 0.2 and prandtl_tip_loss(4, 0.5, 0.05) > 0.999


def test_bemt_climb_reduces_thrust_and_matches_uniform_limit():
    hover = bemt_axial(TAB, GEOM, 12 * D)
    climb = bemt_axial(TAB, GEOM, 12 * D, mu_z=0.02)
    assert climb.ct < hover.ct
    assert np.all(climb.lam > 0.02)
    with pytest.raises(ValueError, match="mu_z"):
        bemt_axial(TAB, GEOM, 12 * D, mu_z=-0.01)


def test_bo105_hover_reference(capsys):
    """Bo-105 at theta0 = 14.3 deg (r = 0 reference, -8 deg twist), ISA sea level, tip loss, 0.2 R cut-out."""
    res = bemt_axial(TAB, GEOM, 14.3 * D, n_stations=100)
    fine = bemt_axial(TAB, GEOM, 14.3 * D, n_stations=400)
    assert res.ct == pytest.approx(fine.ct, rel=3e-3)
    assert res.cp == pytest.approx(fine.cp, rel=3e-3)
    vt = GEOM.omega * GEOM.radius
    power_kw = fine.cp * 1.225 * math.pi * GEOM.radius**2 * vt**3 / 1e3
    with capsys.disabled():
        print(
            f"\nBEMT Bo-105 hover theta0=14.3 deg: C_T={fine.ct:.6f} C_P={fine.cp:.7f} "
            f"FM={fine.figure_of_merit:.3f} P={power_kw:.0f} kW (rotor, ISA SL)"
        )
    assert 0.004 < fine.ct < 0.008
    assert 0.6 < fine.figure_of_merit < 0.85
    assert np.all(np.abs(fine.alpha) < 16 * D)  # no stall in hover


def test_bo105_hover_collective_for_weight(capsys):
    """The collective that carries 2200 kg in hover by BEMT (rigid blade, isolated rotor, no download)."""
    from sim.conventions import G0
    from sim.rotor.aeroelastic.bemt import bemt_collective_for_ct

    vt = GEOM.omega * GEOM.radius
    ct_w = CFG.vehicle.mass * G0 / (1.225 * math.pi * GEOM.radius**2 * vt**2)
    th, res = bemt_collective_for_ct(TAB, GEOM, ct_w, n_stations=100)
    assert res.ct == pytest.approx(ct_w, rel=1e-8)
    with capsys.disabled():
        print(
            f"\nBEMT Bo-105 hover at 2200 kg: C_T={ct_w:.6f} needs "
            f"theta0={math.degrees(th):.2f} deg, C_P={res.cp:.7f}"
        )
    assert 10.0 < math.degrees(th) < 15.3
    with pytest.raises(ValueError, match="not reached"):
        bemt_collective_for_ct(TAB, GEOM, 0.05)
