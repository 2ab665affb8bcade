"""Articulated blades in the full model: flap and lag hinges with offsets, springs and dampers, rigid or
elastic outboard (sim/rotor/aeroelastic/structure.py, modes.py), checked against the analytic rigid
articulated blade and against the clamp limit (an infinitely stiff hinge is today's hingeless blade)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from sim.config.aircraft import Hinges, load_aircraft
from sim.rotor.aeroelastic.modes import blade_modes, fe_quadrature, modes_at
from sim.rotor.aeroelastic.structure import (
    HINGE_TOL,
    Articulation,
    blade_structure,
    properties_at,
    tension_per_omega2,
)

R = 5.0
OMEGA = 40.0
M0 = 8.0  # kg/m


def uniform(root: float, ei=(1e4, 5e4, 1e4)):
    """A uniform blade of mass M0 from ``root`` [m] to the tip."""
    return blade_structure(radius=R, clamp=root, stations=[root, R], mass=M0, ei_flap=ei[0], ei_lag=ei[1],
                           gj=ei[2], k_m=0.1, k_m1=0.0)


def rigid_nu2(e_over_R: float, k: float, flap: bool) -> float:
    """Analytic squared rotating frequency per rev of a uniform rigid blade hinged at e (Johnson,
    Rotorcraft Aeromechanics, ch. 17): 1 + 3e/(2(1-e)) + k/(I Omega^2) in flap, 3e/(2(1-e)) + ... in lag,
    I = m (R - e)^3 / 3 about the hinge."""
    e = e_over_R
    inertia = M0 * (R * (1.0 - e)) ** 3 / 3.0
    return (1.0 if flap else 0.0) + 1.5 * e / (1.0 - e) + k / (inertia * OMEGA**2)


@settings(max_examples=25, deadline=None)
@given(ef=st.floats(0.0, 0.15), el=st.floats(0.0, 0.15), kf=st.floats(0.0, 2e5), kl=st.floats(0.0, 2e5))
@example(ef=1.192092896e-07, el=0.0, kf=0.0, kl=0.0)  # a flap hinge merged into the lag hinge at the root
def test_rigid_blade_frequencies_are_the_analytic_ones(ef, el, kf, kl):
    h = Articulation(ef * R, el * R, kf, kl, 0.0, 0.0, rigid=True)
    md = blade_modes(uniform(h.root), omega=OMEGA, hinges=h, n_elements=12, n_flap=1, n_lag=1, n_torsion=0)
    nu = dict(zip(md.kinds, md.freqs / OMEGA, strict=True))
    # hinges closer than HINGE_TOL R to each other or to the root are one hinge at the inboard radius
    # (structure.HINGE_TOL): there nu^2 moves by up to 1.5 HINGE_TOL / (1 - e)
    merge = 2.0 * HINGE_TOL
    assert nu["flap"] ** 2 == pytest.approx(rigid_nu2(ef, kf, True), rel=1e-9, abs=merge)
    assert nu["lag"] ** 2 == pytest.approx(rigid_nu2(el, kl, False), rel=1e-9, abs=merge)


@pytest.mark.parametrize("ef, el", [(0.04, 0.04), (0.02, 0.08), (0.08, 0.03)])
def test_stiff_elastic_blade_tends_to_the_rigid_one(ef, el):
    """Elastic outboard of the hinges with a stiffness growing without bound: the first flap and lag
    frequencies rise onto the rigid blade's (the rigid shapes are a constraint: Rayleigh's upper bound)."""
    h = Articulation(ef * R, el * R, 3e4, 1e4, 0.0, 0.0)
    prev = None
    for scale in (1.0, 1e2, 1e4):
        md = blade_modes(uniform(h.root, ei=(1e4 * scale, 5e4 * scale, 1e4)), omega=OMEGA, hinges=h,
                         n_elements=16, n_flap=1, n_lag=1, n_torsion=1)
        nu2 = {k: (f / OMEGA) ** 2 for k, f in zip(md.kinds, md.freqs, strict=True)}
        if prev is not None:
            assert nu2["flap"] < rigid_nu2(ef, 3e4, True) and nu2["lag"] < rigid_nu2(el, 1e4, False)
            assert nu2["flap"] > prev["flap"] and nu2["lag"] > prev["lag"]
        prev = nu2
    assert prev["flap"] == pytest.approx(rigid_nu2(ef, 3e4, True), rel=1e-4)
    assert prev["lag"] == pytest.approx(rigid_nu2(el, 1e4, False), rel=1e-4)


def test_hinge_damper_gives_the_rigid_blade_damping():
    """Lag damper c on a rigid blade: modal damping c / I (unit modal mass), damping ratio c/(2 I omega)."""
    el, c = 0.06, 800.0
    h = Articulation(0.02 * R, el * R, 1e4, 0.0, 0.0, c, rigid=True)
    md = blade_modes(uniform(h.root), omega=OMEGA, hinges=h, n_flap=1, n_lag=1, n_torsion=0)
    i = md.kinds.index("lag")
    inertia = M0 * (R * (1.0 - el)) ** 3 / 3.0
    assert md.C[i, i] == pytest.approx(c / inertia, rel=1e-9)
    assert md.C[1 - i, 1 - i] == pytest.approx(0.0, abs=1e-12)  # no flap damper, no structural damping


def test_elastic_hinged_modes_are_consistent_with_their_shapes():
    """Modal matrices rebuilt from the shapes (modes_at through the element maps, the hinge springs on the
    slope jumps) equal those of the FE solution: the kink at the outboard hinge is carried."""
    s = blade_structure(radius=R, clamp=0.1, stations=[0.1, 2.0, R], mass=[9.0, 7.0, 5.0],
                        ei_flap=[3e4, 2e4, 1e4], ei_lag=[2e5, 1.5e5, 1e5], gj=[2e4, 1.5e4, 1e4],
                        k_m=[0.12, 0.1, 0.08], k_m1=[0.02, 0.02, 0.01], twist=-0.14)
    h = Articulation(0.1, 0.4, 2e4, 5e3, 0.0, 300.0)
    md = blade_modes(s, omega=OMEGA, theta=0.2, hinges=h, n_elements=16)
    r, wt = fe_quadrature(md, 5)
    sh = modes_at(md, r)
    p = properties_at(s, r)
    th = md.theta0 + s.twist * r / s.radius
    c, sn = np.cos(th), np.sin(th)
    g = lambda a, b, f: (a * (f * wt)) @ b.T
    M = g(sh.w, sh.w, p.mass) + g(sh.v, sh.v, p.mass) + g(sh.phi, sh.phi, p.mass * p.k_m**2)
    T = tension_per_omega2(s, r)
    Kcf = (g(sh.dw, sh.dw, T) + g(sh.dv, sh.dv, T) - g(sh.v, sh.v, p.mass)
           + g(sh.phi, sh.phi, p.mass * (p.k_m2**2 - p.k_m1**2) * np.cos(2 * th)))
    ww = p.ei_flap * c * c + p.ei_lag * sn * sn
    vv = p.ei_flap * sn * sn + p.ei_lag * c * c
    wv = (p.ei_lag - p.ei_flap) * sn * c
    Kel = (g(sh.ddw, sh.ddw, ww) + g(sh.ddv, sh.ddv, vv) + g(sh.ddw, sh.ddv, wv) + g(sh.ddv, sh.ddw, wv)
           + g(sh.dphi, sh.dphi, p.gj))
    # hinge springs: flap slope at the root (to the hub), lag slope jump at 0.4 m
    eps = 1e-9
    root = modes_at(md, np.array([0.1]))
    jump = modes_at(md, np.array([0.4 + eps])).dv[:, 0] - modes_at(md, np.array([0.4 - eps])).dv[:, 0]
    Kel += h.k_flap * np.outer(root.dw[:, 0], root.dw[:, 0]) + h.k_lag * np.outer(jump, jump)
    scale = np.max(np.abs(md.K_el))
    np.testing.assert_allclose(M, md.M, atol=1e-9)
    np.testing.assert_allclose(Kcf, md.K_cf, atol=1e-8 * np.max(np.abs(md.K_cf)))
    np.testing.assert_allclose(Kel, md.K_el, atol=1e-8 * scale)
    # the lag shapes are continuous across the hinge; their slope jumps
    side = lambda r: modes_at(md, np.array([r])).v  # noqa: E731
    assert np.max(np.abs(side(0.4 + eps) - side(0.4 - eps))) < 1e-7
    lag1 = md.kinds.index("lag")
    assert abs(jump[lag1]) > 1e-3


def clamped_config(stiffness: float):
    """The Bo-105 with flap and lag hinges at its clamp held by springs of ``stiffness`` [N m/rad]."""
    cfg = load_aircraft()
    e = cfg.blade.clamp_offset * cfg.main_rotor.radius
    hg = Hinges(source="test", flap_hinge_offset=e, lag_hinge_offset=e, flap_spring=stiffness,
                lag_spring=stiffness)
    return dataclasses.replace(cfg, hinges=hg, blade=dataclasses.replace(cfg.blade, clamp_offset=None))


def test_clamp_limit_reproduces_the_hingeless_modes():
    ref = blade_modes(load_aircraft())
    errs = []
    for k in (1e8, 1e10, 1e12):
        md = blade_modes(clamped_config(k))
        assert md.kinds == ref.kinds
        errs.append(np.max(np.abs(md.freqs / ref.freqs - 1.0)))
    # the error falls as 1/k (the hinge compliance) down to the round-off of a 1e11 stiffness
    assert errs[0] > 50 * errs[1] and errs[2] < 5e-7
    np.testing.assert_allclose(md.dofs[:, 5:ref.dofs.shape[1]][:, :], ref.dofs[:, 5:], atol=1e-5)


def test_clamp_limit_reproduces_the_hingeless_rotor():
    """The full model of the Bo-105 with stiff hinges at the clamp gives the hingeless rotor's periodic
    hub loads in forward flight."""
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor
    from sim.rotor.aeroelastic.trim import periodic_state
    from sim.rotor.contract import RotorControls, steady_hub_motion

    hub = steady_hub_motion(40.0, -0.06)
    c = RotorControls(math.radians(7.0), math.radians(-4.0), math.radians(1.5), 44.4)
    # the true periodic states, marched without the periodic settling force: the two models apply it
    # differently (an articulated blade's flap mode near 1/rev gets none, params._settle_coefficients),
    # and where it acts it shifts the periodic mean a little
    kw = dict(tol=1e-8, per_tol=1e-5, max_revs=600, settle=0.0)
    ref = periodic_state(AeroelasticRotor(load_aircraft()), hub, c, **kw).mean
    hinged = periodic_state(AeroelasticRotor(clamped_config(1e12)), hub, c, **kw).mean
    R, om = 4.91, 44.4
    F = 1.225 * math.pi * R**2 * (om * R) ** 2 * 0.005  # the thrust of C_T = 0.005 (the trim's load scale)
    np.testing.assert_allclose(hinged[:3], ref[:3], atol=2e-5 * F)
    np.testing.assert_allclose(hinged[3:], ref[3:], atol=2e-5 * F * R)


def test_uav_blade_is_the_rigid_articulated_blade():
    """The side-by-side UAV's rotor: one flap and one lag mode at the frequencies of its hinges, spring and
    tapered mass (rigid blade), the lag damper in the modal damping."""
    cfg = load_aircraft("side_by_side")
    md = blade_modes(cfg, n_flap=1, n_lag=1, n_torsion=0)
    hg, om = cfg.hinges, cfg.main_rotor.omega
    r = np.linspace(hg.flap_hinge_offset, cfg.main_rotor.radius, 20001)
    m = np.interp(r / cfg.main_rotor.radius, cfg.blade.stations, cfg.blade.mass_per_length)
    for kind, e, k in (("flap", hg.flap_hinge_offset, hg.flap_spring), ("lag", hg.lag_hinge_offset, 0.0)):
        sel = r >= e
        inertia = np.trapezoid(m[sel] * (r[sel] - e) ** 2, r[sel])
        static = np.trapezoid(m[sel] * (r[sel] - e), r[sel])
        nu2 = (1.0 if kind == "flap" else 0.0) + e * static / inertia + k / (inertia * om**2)
        i = md.kinds.index(kind)
        assert (md.freqs[i] / om) ** 2 == pytest.approx(nu2, rel=1e-6)
        if kind == "lag":
            assert md.C[i, i] == pytest.approx(hg.lag_damper / inertia, rel=1e-6)


def test_hub_moment_of_the_articulated_rotor_follows_its_disc_tilt():
    """The full model's hub moments (force summation of the blade root loads) against the rigid
    articulated rotor's: per tip-path-plane tilt (N_b / 2) (k_beta + e S Omega^2) (the hinge spring and the
    centrifugal force at the hinge offset; Johnson, Rotorcraft Aeromechanics, ch. 17), at hover with a
    1 deg cyclic, on the UAV's rotor."""
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor
    from sim.rotor.aeroelastic.trim import flapping, periodic_state
    from sim.rotor.contract import RotorControls, steady_hub_motion

    cfg = load_aircraft("side_by_side")
    rot = AeroelasticRotor(cfg)
    om, R, hg = cfg.main_rotor.omega, cfg.main_rotor.radius, cfg.hinges
    e = hg.flap_hinge_offset
    r = np.linspace(e, R, 20001)
    static = np.trapezoid(np.interp(r / R, cfg.blade.stations, cfg.blade.mass_per_length) * (r - e), r)
    k = 0.5 * cfg.main_rotor.blades * (hg.flap_spring + om**2 * e * static)
    for th1s, th1c in ((0.0, math.radians(1.0)), (math.radians(1.0), 0.0)):
        ps = periodic_state(rot, steady_hub_motion(0.0, 0.0),
                            RotorControls(math.radians(9.25), th1s, th1c, om), tol=1e-10, per_tol=1e-7)
        _, b1c, b1s = flapping(ps.rev, R - e)
        # beta1c > 0 tilts the disc forward (nose-down hub moment), beta1s > 0 to the left (roll left)
        assert ps.mean[4] == pytest.approx(-k * b1c, rel=0.03)
        assert ps.mean[3] == pytest.approx(-k * b1s, rel=0.03)
