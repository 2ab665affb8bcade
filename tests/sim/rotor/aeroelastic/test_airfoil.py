"""NACA 23012 tables: limits against the configured 2-D data and textbook formulae, continuity,
periodicity, and the bilinear kernel against a NumPy twin."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.rotor.aeroelastic.airfoil import (
    CD90,
    airfoil_coeffs,
    build_naca23012_table,
    naca23012_coeffs,
)

D = math.pi / 180.0


@pytest.fixture(scope="module")
def af():
    return load_aircraft().airfoil


@pytest.fixture(scope="module")
def tab(af):
    return build_naca23012_table(af)


def coeffs_twin(tab, alpha, mach):
    """Slow, obviously correct bilinear lookup: np.interp along alpha in every Mach row, then in Mach."""
    n_m, n_a = tab.cl.shape
    ag = tab.alpha_min + tab.dalpha * np.arange(n_a)
    mg = tab.mach_min + tab.dmach * np.arange(n_m)
    a = (alpha + np.pi) % (2.0 * np.pi) - np.pi
    m = min(max(mach, mg[0]), mg[-1])
    out = []
    for t in (tab.cl, tab.cd, tab.cm):
        col = np.array([np.interp(a, ag, row) for row in t])
        out.append(float(np.interp(m, mg, col)))
    return tuple(out)


def test_grid_layout(tab):
    n_m, n_a = tab.cl.shape
    assert tab.alpha_min == -math.pi
    assert tab.alpha_min + (n_a - 1) * tab.dalpha == pytest.approx(math.pi, abs=1e-12)
    assert tab.dalpha <= 1.0 * D + 1e-12 and tab.dmach <= 0.05 + 1e-12
    assert tab.mach_min == 0.0 and tab.mach_min + (n_m - 1) * tab.dmach == pytest.approx(1.0)
    for v in (tab.cl, tab.cd, tab.cm):
        assert v.shape == (n_m, n_a) and v.dtype == np.float64 and np.all(np.isfinite(v))


def test_periodic_at_180(tab, af):
    for v in (tab.cl, tab.cd, tab.cm):
        np.testing.assert_array_equal(v[:, 0], v[:, -1])
    # the analytic model is continuous across the seam too
    m = np.linspace(0.0, 1.0, 11)
    lo = np.array(naca23012_coeffs(af, -math.pi + 1e-9, m))
    hi = np.array(naca23012_coeffs(af, math.pi - 1e-9, m))
    np.testing.assert_allclose(lo, hi, atol=1e-7)
    for a in (0.3, -2.0, 3.1):
        assert airfoil_coeffs(tab, a + 2 * math.pi, 0.4) == pytest.approx(
            airfoil_coeffs(tab, a, 0.4), abs=1e-12
        )
        assert airfoil_coeffs(tab, a - 4 * math.pi, 0.4) == pytest.approx(
            airfoil_coeffs(tab, a, 0.4), abs=1e-12
        )


def test_continuity_fine_sampling(af):
    """No jumps: on a 0.01 deg grid the largest step is bounded by the steepest physical slope (the
    Prandtl-Glauert slope at Mdd), at every Mach number; in Mach, steps of 0.001 stay small."""
    alpha = np.linspace(-math.pi, math.pi, 36001)
    dal = alpha[1] - alpha[0]
    a_max = af.lift_slope / math.sqrt(1.0 - af.drag_divergence_mach**2)
    for m in np.linspace(0.0, 1.0, 21):
        cl, cd, cm = naca23012_coeffs(af, alpha, m)
        assert np.max(np.abs(np.diff(cl))) <= 1.01 * a_max * dal
        assert np.max(np.abs(np.diff(cd))) <= 4.0 * dal
        assert np.max(np.abs(np.diff(cm))) <= 4.0 * dal
    mach = np.linspace(0.0, 1.0, 1001)
    for a_deg in (-170.0, -20.0, -12.0, 0.0, 8.0, 12.0, 15.0, 18.0, 25.0, 90.0, 175.0):
        cl, cd, cm = naca23012_coeffs(af, a_deg * D, mach)
        for v in (cl, cd, cm):
            assert np.max(np.abs(np.diff(v))) < 0.02


def test_table_steps_bounded(tab, af):
    a_max = af.lift_slope / math.sqrt(1.0 - af.drag_divergence_mach**2)
    assert np.max(np.abs(np.diff(tab.cl, axis=1))) <= 1.01 * a_max * tab.dalpha
    assert np.max(np.abs(np.diff(tab.cd, axis=1))) <= 4.0 * tab.dalpha


def test_lift_slope_and_zero_lift_angle(tab):
    slope = (airfoil_coeffs(tab, 3.0 * D, 0.0)[0] - airfoil_coeffs(tab, 1.0 * D, 0.0)[0]) / (2.0 * D)
    assert slope == pytest.approx(6.0, rel=1e-9)
    # zero lift at -1.2 deg
    from scipy.optimize import brentq

    a0 = brentq(lambda a: airfoil_coeffs(tab, a, 0.0)[0], -5 * D, 5 * D)
    assert a0 / D == pytest.approx(-1.2, abs=1e-6)
    assert airfoil_coeffs(tab, 0.0, 0.0)[2] == pytest.approx(0.0, abs=1e-12)  # tabbed section, cm0 = 0


def test_cl_max_near_16_deg(af):
    alpha = np.linspace(0.0, 30.0 * D, 30001)
    for m in (0.0, 0.2, 0.3):
        cl, _, _ = naca23012_coeffs(af, alpha, m)
        i = int(np.argmax(cl))
        assert cl[i] == pytest.approx(1.7, abs=1e-6)
        if m == 0.0:
            assert alpha[i] / D == pytest.approx(16.0, abs=0.01)
        assert 14.0 < alpha[i] / D < 16.5
    # post stall: lift drops and drag rises
    cl, cd, _ = naca23012_coeffs(af, np.array([16.0, 24.0]) * D, 0.2)
    assert cl[1] < 0.7 * cl[0] and cd[1] > 5 * cd[0]
    # cl_max falls at high Mach (stall moves to lower angles)
    assert np.max(naca23012_coeffs(af, alpha, 0.6)[0]) < 1.4


def test_cd_min(tab):
    alpha = np.linspace(-10 * D, 10 * D, 2001)
    cd = np.array([airfoil_coeffs(tab, a, 0.0)[1] for a in alpha])
    cd_min = load_aircraft().airfoil.cd_min
    assert cd.min() == pytest.approx(cd_min, abs=1e-5)
    assert airfoil_coeffs(tab, 10 * D, 0.0)[1] < cd_min + 0.009  # cd_min + 0.2 alpha^2


def test_flat_plate_limits(tab):
    for a in (90 * D, -90 * D):
        cl, cd, cm = airfoil_coeffs(tab, a, 0.2)
        assert abs(cl) < 0.01
        assert cd == pytest.approx(CD90, abs=0.01)
        # centre of pressure at mid-chord: cm = -cn/4
        assert cm == pytest.approx(-0.25 * math.copysign(cd, a), abs=0.02)
    cl45, cd45, _ = airfoil_coeffs(tab, 45 * D, 0.2)
    assert cl45 == pytest.approx(1.0, abs=0.02) and cd45 == pytest.approx(1.0, abs=0.02)


def test_prandtl_glauert_ratio(tab):
    r = airfoil_coeffs(tab, 2 * D, 0.5)[0] / airfoil_coeffs(tab, 2 * D, 0.0)[0]
    assert r == pytest.approx(1.0 / math.sqrt(1.0 - 0.25), rel=1e-9)
    # bounded above drag divergence: the slope stops growing
    s = [(airfoil_coeffs(tab, 1 * D, m)[0] - airfoil_coeffs(tab, 0.0, m)[0]) for m in (0.75, 0.9, 1.0)]
    assert s[0] == pytest.approx(s[1], rel=1e-9) and s[1] == pytest.approx(s[2], rel=1e-9)


def test_drag_rise_above_mdd(tab, af):
    m_cr = af.drag_divergence_mach - (0.1 / 80.0) ** (1.0 / 3.0)
    assert airfoil_coeffs(tab, 0.0, 0.6)[1] == pytest.approx(airfoil_coeffs(tab, 0.0, 0.0)[1], abs=1e-12)
    # d cd / dM = 0.1 at Mdd (definition of drag divergence), from the analytic model
    h = 1e-5
    dcd = (naca23012_coeffs(af, 0.0, 0.75 + h)[1] - naca23012_coeffs(af, 0.0, 0.75 - h)[1]) / (2 * h)
    assert float(dcd) == pytest.approx(0.1, rel=1e-6)
    assert airfoil_coeffs(tab, 0.0, 0.9)[1] == pytest.approx(af.cd_min + 20.0 * (0.9 - m_cr) ** 4, rel=1e-9)


def test_reversed_flow(tab):
    # trailing edge first: positive lift slope through 180 deg, lower than forward, higher drag
    d = 2.0 * D
    slope_rev = (airfoil_coeffs(tab, -math.pi + d, 0.1)[0] - airfoil_coeffs(tab, math.pi - d, 0.1)[0]) / (
        2 * d
    )
    slope_fwd = (airfoil_coeffs(tab, d, 0.1)[0] - airfoil_coeffs(tab, -d, 0.1)[0]) / (2 * d)
    assert 0.3 * slope_fwd < slope_rev < 0.9 * slope_fwd
    assert airfoil_coeffs(tab, math.pi, 0.1)[1] > 2.0 * airfoil_coeffs(tab, 0.0, 0.1)[1]
    # centre of pressure near the geometric 3/4 chord: normal force toward the lower surface at
    # alpha = 180 + delta (delta > 0) gives a nose-up moment about c/4
    cl, cd, cm = airfoil_coeffs(tab, -math.pi + 6 * D, 0.1)
    assert cl > 0 and cm > 0


@settings(max_examples=300, deadline=None)
@given(st.floats(-20.0, 20.0), st.floats(-0.5, 1.5))
def test_kernel_matches_numpy_twin(alpha, mach):
    tab = _TAB
    got = airfoil_coeffs(tab, alpha, mach)
    want = coeffs_twin(tab, alpha, mach)
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-12)


_TAB = build_naca23012_table(load_aircraft().airfoil)


def test_non_finite_input_gives_nan(tab):
    assert all(math.isnan(v) for v in airfoil_coeffs(tab, math.nan, 0.3))
    assert all(math.isnan(v) for v in airfoil_coeffs(tab, 0.1, math.inf))


def test_inconsistent_config_named(af):
    bad = dataclasses.replace(af, stall_angle=10.0 * D)
    with pytest.raises(ValueError, match="stall_angle_deg"):
        build_naca23012_table(bad)
    with pytest.raises(ValueError, match="dalpha_deg"):
        build_naca23012_table(af, dalpha_deg=0.7)
