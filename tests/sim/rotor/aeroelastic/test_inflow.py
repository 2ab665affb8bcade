"""Pitt–Peters inflow: momentum-theory limits, time constants, signs, wind-direction invariance."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.rotor.aeroelastic.inflow import (
    M_DIAG,
    PITT_PETERS,
    InflowError,
    induced_inflow,
    pitt_peters_derivs,
    pitt_peters_derivs_tau,
    pitt_peters_forcing_weights,
    steady_inflow,
)


def derivs(lam, ct, cl, cm, mx, my, mz):
    out = np.empty(3)
    assert pitt_peters_derivs(np.asarray(lam, dtype=float), ct, cl, cm, mx, my, mz, out) == 0
    return out


@pytest.mark.parametrize("ct", [0.002, 0.0049, 0.01])
def test_hover_is_momentum_theory(ct):
    lam = steady_inflow(ct, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert lam[0] == pytest.approx(math.sqrt(ct / 2.0), rel=1e-12)
    assert lam[1] == pytest.approx(0.0, abs=1e-14) and lam[2] == pytest.approx(0.0, abs=1e-14)


@pytest.mark.parametrize("mu_z", [0.01, 0.05, 0.2])
def test_axial_climb_is_momentum_theory(mu_z):
    ct = 0.005
    lam = steady_inflow(ct, 0.0, 0.0, 0.0, 0.0, mu_z)
    assert lam[0] == pytest.approx(-mu_z / 2 + math.sqrt((mu_z / 2) ** 2 + ct / 2), rel=1e-12)


@pytest.mark.parametrize("mu", [0.1, 0.2, 0.35])
def test_forward_flight_glauert(mu):
    ct, mz = 0.005, 0.01
    lam = steady_inflow(ct, 0.0, 0.0, mu, 0.0, mz)
    # Glauert: lambda0 = C_T / (2 sqrt(mu^2 + (mu_z + lambda0)^2)) exactly
    assert lam[0] == pytest.approx(ct / (2 * math.hypot(mu, mz + lam[0])), rel=1e-12)
    # skewed wake: more inflow at the rear, k_x = 15 pi/32 tan(chi/2) (Pitt-Peters)
    chi = math.atan2(mu, mz + lam[0])
    assert lam[2] > 0.0 and lam[1] == pytest.approx(0.0, abs=1e-14)
    assert lam[2] / lam[0] == pytest.approx(15 * math.pi / 32 * math.tan(chi / 2), rel=1e-10)
    if mu >= 0.35:  # high speed: lambda0 -> C_T/(2 mu)
        assert lam[0] == pytest.approx(ct / (2 * mu), rel=0.01)


def test_hover_time_constants_are_diag_M_L_over_V():
    ct = 0.0049
    lam = steady_inflow(ct, 0.0, 0.0, 0.0, 0.0, 0.0)
    h = 1e-7
    jac = np.empty((3, 3))
    for j in range(3):
        lp, lm = lam.copy(), lam.copy()
        lp[j] += h
        lm[j] -= h
        jac[:, j] = (derivs(lp, ct, 0, 0, 0, 0, 0) - derivs(lm, ct, 0, 0, 0, 0, 0)) / (2 * h)
    assert np.allclose(jac - np.diag(np.diag(jac)), 0.0, atol=1e-9)
    v = 2.0 * lam[0]  # perturbation mass-flow parameter in hover
    tau = np.array([M_DIAG[0] * 0.5, M_DIAG[1] * 2.0, M_DIAG[2] * 2.0]) / v  # diag(M L) / V
    np.testing.assert_allclose(-1.0 / np.diag(jac), tau, rtol=1e-6)
    assert tau[0] == pytest.approx(4 / (3 * math.pi) / (2 * lam[0]))


def test_sign_conventions():
    ct = 0.005
    # more lift on the advancing (right, psi = 90 deg) side: right side up = negative roll moment
    lam = steady_inflow(ct, -2e-4, 0.0, 0.0, 0.0, 0.0)
    assert lam[1] > 0.0 and abs(lam[2]) < 1e-14
    assert induced_inflow(lam, 1.0, math.pi / 2) > induced_inflow(lam, 1.0, 3 * math.pi / 2)
    # more lift at the tail (psi = 0): tail up = nose-down pitch moment
    lam = steady_inflow(ct, 0.0, -2e-4, 0.0, 0.0, 0.0)
    assert lam[2] > 0.0 and abs(lam[1]) < 1e-14
    assert induced_inflow(lam, 1.0, 0.0) > induced_inflow(lam, 1.0, math.pi)
    # forward flight: rear loading lowers the mean inflow (its wake leaves the disc at once)
    l_ff = steady_inflow(ct, 0.0, 0.0, 0.2, 0.0, 0.0)
    l_rear = steady_inflow(ct, 0.0, -2e-4, 0.2, 0.0, 0.0)
    assert l_rear[0] < l_ff[0] and l_rear[2] > l_ff[2]
    # sideways flight to the right: the wake skews to the left (psi = 270 deg), more inflow there
    lam = steady_inflow(ct, 0.0, 0.0, 0.0, 0.2, 0.0)
    assert lam[1] < 0.0 and abs(lam[2]) < 1e-14
    # rearward flight: more inflow at the front
    assert steady_inflow(ct, 0.0, 0.0, -0.2, 0.0, 0.0)[2] < 0.0
    # thrust builds inflow from rest
    assert derivs([0, 0, 0], ct, 0, 0, 0, 0, 0)[0] == pytest.approx(ct / M_DIAG[0])


def test_induced_inflow_and_weights():
    lam = np.array([0.05, 0.01, 0.02])
    assert induced_inflow(lam, 0.5, 0.0) == pytest.approx(0.05 + 0.5 * 0.02)
    assert induced_inflow(lam, 0.5, math.pi / 2) == pytest.approx(0.05 + 0.5 * 0.01)
    w = np.empty(3)
    pitt_peters_forcing_weights(0.8, math.pi / 2, w)
    np.testing.assert_allclose(w, [1.0, 0.8, 0.0], atol=1e-15)
    assert PITT_PETERS.n_states == 3 and PITT_PETERS.derivs is pitt_peters_derivs_tau


def test_tau_form_equals_moment_form():
    lam = np.array([0.04, 0.003, -0.002])
    out = np.empty(3)
    PITT_PETERS.derivs(lam, np.array([0.005, 3e-4, -1e-4]), 0.15, 0.05, 0.02, out)
    np.testing.assert_allclose(out, derivs(lam, 0.005, -3e-4, 1e-4, 0.15, 0.05, 0.02), rtol=1e-14)


@settings(max_examples=100, deadline=None)
@given(
    st.floats(0.0, 0.4),
    st.floats(-0.02, 0.1),
    st.floats(-math.pi, math.pi),
    st.floats(0.001, 0.01),
    st.floats(-5e-4, 5e-4),
    st.floats(-5e-4, 5e-4),
    st.floats(0.01, 0.08),
    st.floats(-0.02, 0.02),
    st.floats(-0.02, 0.02),
)
def test_wind_direction_invariance(mu, mz, delta, ct, f_s, f_c, l0, ls, lc):
    """Shifting the whole picture by an azimuth delta (wind, loads and inflow pattern) shifts the
    derivative pattern by delta: the wake skew follows the in-plane wind direction."""

    def shift(s, c):  # harmonics of f(psi - delta)
        return s * math.cos(delta) + c * math.sin(delta), -s * math.sin(delta) + c * math.cos(delta)

    # wind from the nose (hub moving +x), then the same rotated: e_r(psi + delta) = R(-delta) e_r(psi)
    d1 = derivs([l0, ls, lc], ct, -f_s, -f_c, mu, 0.0, mz)
    ls2, lc2 = shift(ls, lc)
    fs2, fc2 = shift(f_s, f_c)
    mx2, my2 = mu * math.cos(delta), -mu * math.sin(delta)
    d2 = derivs([l0, ls2, lc2], ct, -fs2, -fc2, mx2, my2, mz)
    ds, dc = shift(d1[1], d1[2])
    np.testing.assert_allclose(d2, [d1[0], ds, dc], rtol=1e-9, atol=1e-12)


def test_steady_inflow_bad_input():
    with pytest.raises(InflowError, match="mu_x"):
        steady_inflow(0.005, 0.0, 0.0, math.nan, 0.0, 0.0)


def test_uniform_momentum_inflow_is_glauert_without_harmonics():
    from sim.rotor.aeroelastic.inflow import uniform_momentum_derivs

    ct, mu, mz = 0.005, 0.2, 0.01
    l0 = steady_inflow(ct, 0.0, 0.0, mu, 0.0, mz)[0]
    out = np.empty(3)
    uniform_momentum_derivs(np.array([l0, 0.01, -0.02]), ct, mu, 0.0, mz, out)
    assert out[0] == pytest.approx(0.0, abs=1e-12)  # the same lambda0 as Pitt-Peters
    assert out[1] == pytest.approx(-0.01) and out[2] == pytest.approx(0.02)  # harmonics relax to zero
    uniform_momentum_derivs(np.array([0.0, 0.0, 0.0]), ct, 0.0, 0.0, 0.0, out)
    assert out[0] == pytest.approx(ct / M_DIAG[0])


def test_wake_curvature_inflow_signs_and_scaling():
    """More inflow under the side of the disc that moves down (the tail in a nose-up pitch, the advancing
    side in a right roll); K_R times the rate in hover, falling with lambda0 / V_T in forward flight."""
    from sim.rotor.aeroelastic.inflow import wake_curvature_inflow

    ls, lc = wake_curvature_inflow(1.5, 0.05, 0.0, 0.0, 0.0, 0.0, 0.01)
    assert ls == 0.0 and lc == pytest.approx(0.015)
    ls, lc = wake_curvature_inflow(1.5, 0.05, 0.0, 0.0, 0.0, 0.01, 0.0)
    assert ls == pytest.approx(0.015) and lc == 0.0
    ls, lc = wake_curvature_inflow(1.5, 0.012, 0.19, 0.0, 0.0, 0.0, 0.01)
    assert lc == pytest.approx(0.015 * 0.012 / math.hypot(0.19, 0.012))

