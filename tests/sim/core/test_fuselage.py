"""Fuselage: Padfield's polynomials inside +-20 deg, V^2 scaling, continuity (value and slope) at the
seams, finite everywhere, zero at zero airspeed; against a NumPy twin."""

import math

import numpy as np
import pytest
import twins_airframe as T
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.core.fuselage import fuselage_loads, fuselage_params

CFG = load_aircraft()
FP = fuselage_params(CFG.fuselage)
F = CFG.fuselage
LIM = F.polynomial_limit


def loads(V, alpha, beta, rho=1.225, v_i=0.0, fp=FP):
    u = V * math.cos(beta) * math.cos(alpha)
    v = V * math.sin(beta)
    w = V * math.cos(beta) * math.sin(alpha)
    out = np.empty(6)
    a, b = fuselage_loads(u, v, w, rho, v_i, fp, out)
    return out, a, b


inside = st.floats(-LIM, LIM)


@settings(max_examples=200, deadline=None)
@given(inside, inside)
def test_equals_padfield_polynomials_at_reference_speed(alpha, beta):
    out, a, b = loads(30.48, alpha, beta)
    assert a == pytest.approx(alpha, abs=1e-12) and b == pytest.approx(beta, abs=1e-12)
    ref = [T.fuselage_poly(F.x_coeffs, alpha), T.fuselage_poly(F.y_coeffs, beta),
           T.fuselage_poly(F.z_coeffs, alpha), 0.0, T.fuselage_poly(F.m_coeffs, alpha),
           T.fuselage_poly(F.n_coeffs, beta)]
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-9)


def test_padfield_values_at_zero_incidence():
    out, _, _ = loads(30.48, 0.0, 0.0)
    np.testing.assert_allclose(out, [-580.6, -6.9, -51.1, 0.0, -1191.8, 0.0], atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-math.pi / 2, math.pi / 2), st.floats(0.5, 90.0),
       st.floats(0.1, 3.0))
def test_scales_with_v_squared_and_density(alpha, beta, V, k):
    a, _, _ = loads(V, alpha, beta)
    b, _, _ = loads(k * V, alpha, beta)
    # round-off relative to the largest load component: a small component (e.g. N near beta = 90 deg, a
    # difference of large terms) carries the round-off of the large ones
    tol = 1e-11 * max(np.abs(a).max() * k * k, 1.0)
    np.testing.assert_allclose(b, k * k * a, rtol=1e-10, atol=tol)
    c, _, _ = loads(V, alpha, beta, rho=0.9)
    np.testing.assert_allclose(c, a * 0.9 / 1.225, rtol=1e-10, atol=1e-11 * max(np.abs(a).max(), 1.0))


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("which", ["alpha", "beta"])
def test_continuous_value_and_slope_at_the_seams(sign, which):
    eps = 1e-7
    h = 1e-5

    def f(angle):
        args = (angle, 0.05) if which == "alpha" else (0.05, angle)
        return loads(30.48, *args)[0]

    s = sign * LIM
    inner, outer = s - sign * eps, s + sign * eps
    np.testing.assert_allclose(f(inner), f(outer), atol=1e-2)  # slopes ~2e4 N/rad times 2e-7 rad
    slope_in = (f(inner) - f(inner - sign * h)) / (sign * h)
    slope_out = (f(outer + sign * h) - f(outer)) / (sign * h)
    np.testing.assert_allclose(slope_in, slope_out, rtol=2e-3, atol=5.0)


def test_large_angle_limits_are_flat_plate_like():
    q = 0.5 * 1.225 * 30.48**2
    # vertical climb through still air (air from above): downward force on the plan area
    out, a, _ = loads(30.48, -math.pi / 2, 0.0)
    assert out[2] == pytest.approx(q * F.plan_area * 0.8, rel=1e-9)
    assert abs(out[0]) < 1e-9
    # pure side flow from starboard: force to port, no axial drag
    out, _, b = loads(30.48, 0.0, math.pi / 2)
    assert out[1] == pytest.approx(-q * F.side_area * 0.8, rel=1e-9)
    assert abs(out[0]) < 1e-9 and abs(out[2]) < 1e-9
    # flying backwards: the axial drag pushes forward
    out, _, _ = loads(30.48, math.pi, 0.0)
    assert out[0] == pytest.approx(-F.x_coeffs[0], rel=1e-9)


@settings(max_examples=300, deadline=None)
@given(st.floats(-200, 200), st.floats(-200, 200), st.floats(-200, 200))
def test_finite_at_any_angle(u, v, w):
    out = np.empty(6)
    fuselage_loads(u, v, w, 1.225, 0.0, FP, out)
    assert np.all(np.isfinite(out))


def test_zero_at_zero_airspeed():
    out = np.full(6, np.nan)
    a, b = fuselage_loads(0.0, 0.0, 0.0, 1.225, 0.0, FP, out)
    assert np.all(out == 0.0) and a == 0.0 and b == 0.0


def test_rotor_downwash_option_gives_hover_download():
    fp = fuselage_params(F, k_wash=1.0)
    out = np.empty(6)
    fuselage_loads(0.0, 0.0, 0.0, 1.225, 10.0, fp, out)
    assert out[2] == pytest.approx(0.5 * 1.225 * 100.0 * F.plan_area * 0.8, rel=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.floats(-80, 80), st.floats(-80, 80), st.floats(-80, 80), st.floats(0.5, 1.3))
def test_matches_numpy_twin(u, v, w, rho):
    if u * u + v * v + w * w < 1.0:
        return
    out = np.empty(6)
    fuselage_loads(u, v, w, rho, 0.0, FP, out)
    np.testing.assert_allclose(out, T.fuselage_loads(u, v, w, rho, F), rtol=1e-6, atol=1e-3)
