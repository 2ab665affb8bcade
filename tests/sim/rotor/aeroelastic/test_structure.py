"""Rotating-beam FEM of the blade against analytic results (Hodges and Dowell, NASA TN D-7818, 1974; the
rotating uniform cantilever of Wright et al. 1982)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from sim.config.aircraft import load_aircraft
from sim.rotor.aeroelastic.modes import blade_modes, solve_modes
from sim.rotor.aeroelastic.structure import (
    BladeStructure,
    assemble,
    blade_structure,
    structure_from_config,
    tension_per_omega2,
)

# roots of 1 + cos(bL) cosh(bL) = 0 (Euler–Bernoulli cantilever), squared
CANTILEVER = (3.5160152732, 22.0344915646, 61.6972144)


def uniform(L=2.0, m=3.0, ei=5.0, ei_lag=None, gj=7.0, k_m=0.05, k_m1=0.0, k_m2=None, clamp=0.0, twist=0.0):
    return blade_structure(radius=clamp + L, clamp=clamp, stations=[clamp, clamp + L], mass=m, ei_flap=ei,
                           ei_lag=ei if ei_lag is None else ei_lag, gj=gj, k_m=k_m, k_m1=k_m1, k_m2=k_m2,
                           twist=twist)


def by_kind(modes, kind):
    return np.array([f for k, f in zip(modes.kinds, modes.freqs, strict=True) if k == kind])


def test_nonrotating_cantilever_bending_and_torsion():
    L, m, ei, gj, km = 2.0, 3.0, 5.0, 7.0, 0.05
    s = uniform(L, m, ei, ei_lag=4 * ei, gj=gj, k_m=km)
    md = blade_modes(s, omega=0.0, n_elements=20, n_flap=3, n_lag=2, n_torsion=3)
    scale = math.sqrt(ei / (m * L**4))
    f = by_kind(md, "flap") / scale
    assert f[:2] == pytest.approx(CANTILEVER[:2], rel=1e-4)  # acceptance: 0.1%
    assert f[2] == pytest.approx(CANTILEVER[2], rel=1e-3)
    assert by_kind(md, "lag") / (2 * scale) == pytest.approx(CANTILEVER[:2], rel=1e-4)
    tors = by_kind(md, "torsion")
    exact = math.sqrt(gj / (m * km**2 * L**2)) * (2 * np.arange(1, 4) - 1) * math.pi / 2
    assert tors == pytest.approx(exact, rel=1e-4)


@pytest.mark.parametrize("lam, expected", [(2, 4.1373), (4, 5.5850), (6, 7.3603), (8, 9.2568), (10, 11.2023)])
def test_rotating_cantilever_benchmark(lam, expected):
    """Wright et al. 1982 / Hodges & Rutkowski 1981: first flap of a uniform rotating cantilever."""
    L, m, ei = 1.5, 2.0, 3.0
    scale = math.sqrt(ei / (m * L**4))
    s = uniform(L, m, ei, ei_lag=50 * ei)
    md = blade_modes(s, omega=lam * scale, n_elements=20, n_flap=1, n_lag=0, n_torsion=0)
    assert md.kinds == ("flap",)
    assert md.freqs[0] / scale == pytest.approx(expected, rel=1e-3)
    assert md.freqs[0] / scale == pytest.approx(expected, abs=1e-4)  # the table's last digit


def test_lag_softening_is_minus_omega_squared():
    """Same EI in flap and lag: omega_lag² = omega_flap² − Omega² for every mode (any hub offset)."""
    s = uniform(L=4.0, m=6.0, ei=2000.0, clamp=0.3)
    om = 40.0
    md = blade_modes(s, omega=om, n_elements=16, n_flap=3, n_lag=3, n_torsion=0)
    fl, lg = by_kind(md, "flap"), by_kind(md, "lag")
    assert lg**2 == pytest.approx(fl**2 - om**2, rel=1e-9)
    assert np.all(fl > by_kind(blade_modes(s, omega=0.0, n_flap=3, n_lag=0, n_torsion=0), "flap"))


@pytest.mark.parametrize("km1, km2", [(0.0, 0.05), (0.02, 0.045)])
def test_torsion_with_propeller_moment(km1, km2):
    """omega² = omega_nonrot² + Omega² (k_m2² − k_m1²)/k_m² for a uniform blade at zero pitch."""
    L, m, gj = 3.0, 5.0, 900.0
    km = math.hypot(km1, km2)
    s = uniform(L, m, 1e4, gj=gj, k_m=km, k_m1=km1, k_m2=km2, clamp=0.2)
    om = 35.0
    md = blade_modes(s, omega=om, n_elements=20, n_flap=0, n_lag=0, n_torsion=2)
    nonrot = math.sqrt(gj / (m * km**2 * L**2)) * np.array([1, 3]) * math.pi / 2
    expected = np.sqrt(nonrot**2 + om**2 * (km2**2 - km1**2) / km**2)
    assert md.freqs == pytest.approx(expected, rel=1e-5)
    # pitch: cos(2 theta) factor
    th = 0.3
    md = blade_modes(s, omega=om, theta=th, n_elements=20, n_flap=0, n_lag=0, n_torsion=1)
    assert md.freqs[0] ** 2 == pytest.approx(
        nonrot[0] ** 2 + om**2 * (km2**2 - km1**2) * math.cos(2 * th) / km**2, rel=1e-5)


def test_pitch_rotates_principal_bending_axes():
    """A constant pitch theta rotates the principal axes: non-rotating frequencies unchanged, the
    flatwise mode moves along (v, w) = (−sin θ, cos θ); at theta = 90° flap and lag swap stiffness."""
    L, m, ei_f, ei_l = 2.0, 3.0, 5.0, 40.0
    s = uniform(L, m, ei_f, ei_lag=ei_l)
    scale = math.sqrt(ei_f / (m * L**4))
    th = math.radians(30.0)
    fe0, fe = assemble(s, 20, 0.0), assemble(s, 20, th)
    f0 = solve_modes(fe0, 0.0)[0]
    f1, X, _ = solve_modes(fe, 0.0)
    assert f1[:6] == pytest.approx(f0[:6], rel=1e-7)  # eigen-solver round-off
    assert f1[0] / scale == pytest.approx(CANTILEVER[0], rel=1e-4)
    md = blade_modes(s, omega=0.0, theta=th, n_flap=1, n_lag=1, n_torsion=0)
    from sim.rotor.aeroelastic.modes import modes_at

    sh = modes_at(md, [L])
    i = md.kinds.index("flap")
    assert sh.v[i, 0] / sh.w[i, 0] == pytest.approx(-math.tan(th), rel=1e-8)
    md90 = blade_modes(s, omega=0.0, theta=math.pi / 2, n_flap=1, n_lag=1, n_torsion=0)
    scale_l = scale * math.sqrt(ei_l / ei_f)
    assert by_kind(md90, "flap")[0] / scale_l == pytest.approx(CANTILEVER[0], rel=1e-4)
    assert by_kind(md90, "lag")[0] / scale == pytest.approx(CANTILEVER[0], rel=1e-4)


def test_mesh_convergence_monotone_from_above():
    """Conforming elements + consistent mass: nested meshes give decreasing (upper-bound) frequencies."""
    cfg = load_aircraft()
    rows = []
    for n in (5, 10, 20, 40):
        md = blade_modes(cfg, n_elements=n)
        rows.append(md.freqs_per_rev)
        kinds = md.kinds
    rows = np.array(rows)
    print("\nmesh convergence (per rev), elements 5/10/20/40:")
    for j, k in enumerate(kinds):
        print(f"  {k:8s}", "  ".join(f"{x:.6f}" for x in rows[:, j]))
    d = np.diff(rows, axis=0)
    assert np.all(d <= 1e-12 * rows[0])
    # and it converges: each refinement shrinks the change (~h^4 for cubic bending)
    assert np.all(np.abs(d[2]) < 0.25 * np.abs(d[1]) + 1e-12)
    assert np.all(np.abs(rows[2] - rows[3]) / rows[3] < 1e-4)


def test_bo105_rotating_frequencies_in_physical_bands():
    md = blade_modes(load_aircraft())
    print("\nBo-105 uniform blade, Omega = 44.4 rad/s, theta0 = 0 (twist -8 deg):")
    for k, i, f in zip(md.kinds, md.kind_index, md.freqs_per_rev, strict=True):
        print(f"  {k:8s} {i}  {f:.3f}/rev")
    got = {(k, i): f for k, i, f in zip(md.kinds, md.kind_index, md.freqs_per_rev, strict=True)}
    want = [("flap", 1), ("flap", 2), ("flap", 3), ("lag", 1), ("lag", 2), ("torsion", 1)]
    assert sorted(got) == sorted(want)
    assert 1.05 < got[("flap", 1)] < 1.20  # hingeless: Helisim's rigid equivalent is about 1.12/rev
    assert 0.6 < got[("lag", 1)] < 0.8  # soft in-plane
    assert 2.5 < got[("flap", 2)] < 4.0
    assert 3.5 < got[("torsion", 1)] < 5.0
    assert md.freqs[0] == min(md.freqs)
    assert np.all(np.diff(md.freqs) > 0)


def _shooting_flap_frequency(s, omega, guess):
    """Independent reference: (EI w'')'' − (T w')' = om² m w integrated as an ODE from the clamp (both
    root solutions at once, the tension T = Omega² ∫_r^R m ξ dξ carried as a state started from a scipy
    quad), the frequency found from the tip condition (no bending moment, no shear): a slow twin."""
    st = s.stations
    mass = lambda r: np.interp(r, st, s.mass)
    T0 = omega**2 * quad(lambda x: mass(x) * x, s.clamp, s.radius, points=list(st), epsabs=0, epsrel=1e-13)[0]

    def rhs(r, y, om):
        m, ei = mass(r), np.interp(r, st, s.ei_flap)
        T = y[8]
        out = np.empty(9)
        for j in (0, 4):
            w, th, mb, q = y[j:j + 4]
            out[j:j + 4] = (th, mb / ei, q + T * th, om**2 * m * w)
        out[8] = -omega**2 * m * r
        return out

    def det(om):
        y0 = np.array([0, 0, 1, 0, 0, 0, 0, 1, T0], dtype=float)
        sol = solve_ivp(rhs, (s.clamp, s.radius), y0, args=(om,), rtol=1e-10, atol=1e-12, method="DOP853")
        y = sol.y[:, -1]
        return y[2] * y[7] - y[3] * y[6]

    return brentq(det, 0.97 * guess, 1.03 * guess, xtol=1e-9 * guess)


def test_nonuniform_blade_against_shooting_reference():
    """Tapered mass and stiffness over 4 stations, hub offset: FEM vs an ODE shooting solution."""
    R, e = 5.0, 0.25
    st = [0.25, 1.5, 3.5, 5.0]
    s = blade_structure(radius=R, clamp=e, stations=st, mass=[12.0, 8.0, 6.0, 5.0],
                        ei_flap=[9e4, 4e4, 2e4, 1e4], ei_lag=[5e5, 3e5, 2e5, 1e5], gj=[4e4, 3e4, 2e4, 1e4],
                        k_m=0.1)
    om = 40.0
    md = blade_modes(s, omega=om, n_elements=40, n_flap=2, n_lag=0, n_torsion=0)
    for f in md.freqs:
        assert f == pytest.approx(_shooting_flap_frequency(s, om, f), rel=1e-6)


def test_tension_closed_form_with_hub_offset():
    R = 4.0
    s = blade_structure(radius=R, clamp=0.4, stations=[0.0, R], mass=[10.0, 2.0], ei_flap=1.0, ei_lag=1.0,
                        gj=1.0, k_m=0.1)
    r = np.array([0.4, 1.0, 2.5, 4.0])
    # m = 10 - 2 xi: ∫_r^R (10 xi − 2 xi²) dxi
    F = lambda x: 5 * x**2 - 2 * x**3 / 3
    assert tension_per_omega2(s, r) == pytest.approx(F(R) - F(r), rel=1e-13, abs=1e-12)


def test_config_structure_is_dimensional():
    cfg = load_aircraft()
    s = structure_from_config(cfg)
    R, om, m0 = cfg.main_rotor.radius, cfg.main_rotor.omega, 6.46
    assert s.clamp == pytest.approx(0.02 * R)
    assert s.ei_flap[0] == pytest.approx(0.0108 * m0 * om**2 * R**4)
    assert s.k_m2[0] == pytest.approx(0.0283 * R)


@pytest.mark.parametrize("field, value",
                         [("ei_flap", -1.0), ("mass", 0.0), ("gj", float("nan")), ("k_m", -0.1)])
def test_bad_properties_raise_naming_the_field(field, value):
    kw = dict(radius=2.0, clamp=0.0, stations=[0.0, 1.0, 2.0], mass=[3.0, 3.0, 3.0], ei_flap=[5.0, 5.0, 5.0],
              ei_lag=[9.0, 9.0, 9.0], gj=[7.0, 7.0, 7.0], k_m=[0.05, 0.05, 0.05])
    kw[field] = [kw[field][0], value, kw[field][2]]
    with pytest.raises(ValueError, match=rf"{field}.*station 1"):
        blade_structure(**kw)
    # the same array passed straight into a NamedTuple is caught when the model is built
    good = blade_structure(**{**kw, field: [kw[field][0]] * 3})
    bad = good._replace(**{field: np.array(kw[field])})
    assert isinstance(bad, BladeStructure)
    with pytest.raises(ValueError, match=field):
        blade_modes(bad, omega=10.0)


def test_bad_geometry_raises():
    with pytest.raises(ValueError, match="clamp"):
        uniform(clamp=-0.1)
    with pytest.raises(ValueError, match="stations"):
        blade_structure(2.0, 0.0, [0.0, 2.0, 1.0], 1.0, 1.0, 1.0, 1.0, 0.1)
    with pytest.raises(ValueError, match="ei_lag: 2 values for 3 stations"):
        blade_structure(2.0, 0.0, [0.0, 1.0, 2.0], 1.0, 1.0, [1.0, 1.0], 1.0, 0.1)
    with pytest.raises(ValueError, match="omega"):
        blade_modes(uniform(), omega=-1.0)
    with pytest.raises(ValueError, match="more elements"):
        blade_modes(uniform(), omega=0.0, n_elements=2, n_flap=5)
