"""Tail rotor: hover thrust against the blade-element/momentum closed form, Pitt–Peters inflow settling
to momentum theory, torque and power, directions; against a NumPy twin."""

import math

import numpy as np
import pytest
import twins_airframe as T
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.core.tail_rotor import (
    hover_inflow_closed_form,
    steady_inflow,
    tail_rotor_loads,
    tail_rotor_params,
    thrust_coefficient,
)

CFG = load_aircraft()
# the closed forms below are ideal momentum theory: kappa = 1 (the configured kappa is tested separately)
TP = tail_rotor_params(CFG.tail_rotor)._replace(kappa=1.0)
TPQ = tail_rotor_params(CFG.tail_rotor, dynamic=False)._replace(kappa=1.0)
TPK = tail_rotor_params(CFG.tail_rotor)
RHO = 1.225
AREA = math.pi * TP.radius**2
VT = TP.omega * TP.radius


@pytest.mark.parametrize("theta_deg", [2.0, 6.0, 10.4, 15.0])
def test_hover_thrust_matches_closed_form(theta_deg):
    th = math.radians(theta_deg)
    lam = hover_inflow_closed_form(th, TP.lift_slope, TP.solidity)
    # the closed form satisfies both blade element and momentum theory
    ct_be = TP.lift_slope * TP.solidity / 2 * (th / 3 - lam / 2)
    assert ct_be == pytest.approx(2 * lam * lam, rel=1e-12)
    assert steady_inflow(th, 0.0, 0.0, TP) == pytest.approx(lam, abs=1e-14)
    out = np.empty(6)
    lam_dot, thrust, torque, power, lam_u = tail_rotor_loads(th, lam, 0.0, 0.0, 0.0, RHO, TP, out)
    assert lam_dot == pytest.approx(0.0, abs=1e-10)  # the fixed point of the Pitt–Peters mode
    assert thrust == pytest.approx(RHO * AREA * VT**2 * 2 * lam * lam, rel=1e-12)
    # momentum theory: T = 2 rho A v_i^2, ideal power T v_i, plus profile power rho A Vt^3 s d0/8
    vi = lam * VT
    assert thrust == pytest.approx(2 * RHO * AREA * vi * vi, rel=1e-12)
    profile = RHO * AREA * VT**3 * TP.solidity * TP.profile_drag / 8
    assert power == pytest.approx(thrust * vi + profile, rel=1e-12)
    assert torque * TP.omega == pytest.approx(power, rel=1e-12)


def test_bo105_hover_tail_thrust_order_of_magnitude():
    # the hover trim tail pitch of 10.4 deg gives ~ the thrust needed against ~ 300 kW of rotor torque
    th = math.radians(10.4)
    out = np.empty(6)
    lam = steady_inflow(th, 0.0, 0.0, TP)
    _, thrust, _, power, _ = tail_rotor_loads(th, lam, 0.0, 0.0, 0.0, RHO, TP, out)
    needed = 3.0e5 / CFG.main_rotor.omega / abs(CFG.tail_rotor.x)
    assert 0.5 * needed < thrust < 2.0 * needed
    assert 10e3 < power < 60e3


def test_dynamic_inflow_settles_to_momentum_theory_in_forward_flight():
    th, u, w, v = math.radians(8.0), 40.0, 3.0, 2.0
    out = np.empty(6)
    lam, h = 0.0, 5e-4
    for _ in range(400):  # 0.2 s, many time constants (~10 ms)
        lam_dot = tail_rotor_loads(th, lam, u, v, w, RHO, TP, out)[0]
        lam += h * lam_dot
    mu, mu_z = math.hypot(u, w) / VT, v / VT
    lam_ss = steady_inflow(th, mu, mu_z, TP)
    assert lam == pytest.approx(lam_ss, rel=1e-6)
    ct = thrust_coefficient(th, lam_ss, mu, mu_z, TP)
    assert ct == pytest.approx(2 * lam_ss * math.sqrt(mu**2 + (mu_z + lam_ss) ** 2), rel=1e-10)
    # the quasi-steady option gives the same loads
    out_q = np.empty(6)
    tail_rotor_loads(th, 0.0, u, v, w, RHO, TPQ, out_q)
    tail_rotor_loads(th, lam, u, v, w, RHO, TP, out)
    np.testing.assert_allclose(out_q, out, rtol=1e-5)


def test_directions_thrust_to_starboard_yaws_nose_left():
    out = np.empty(6)
    th = math.radians(10.0)
    _, thrust, torque, _, _ = tail_rotor_loads(th, 0.05, 0.0, 0.0, 0.0, RHO, TP, out)
    assert thrust > 0 and out[1] == thrust
    assert out[5] == pytest.approx(TP.r[0] * thrust) and out[5] < 0.0  # nose left
    assert out[3] == pytest.approx(-TP.r[2] * thrust) and out[3] > 0.0  # above the CG: roll right
    assert out[4] == pytest.approx(-torque)  # top blade aft: drive reaction nose down
    # less pitch (right pedal) -> less thrust -> the yaw moment increases (towards nose right)
    out2 = np.empty(6)
    tail_rotor_loads(math.radians(5.0), 0.05, 0.0, 0.0, 0.0, RHO, TP, out2)
    assert out2[5] > out[5]
    # negative pitch reverses the thrust
    lam_n = steady_inflow(math.radians(-5.0), 0.0, 0.0, TP)
    _, thr_n, _, _, _ = tail_rotor_loads(math.radians(-5.0), lam_n, 0.0, 0.0, 0.0, RHO, TP, out2)
    assert lam_n < 0 and thr_n < 0


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.15, 0.35), st.floats(-0.1, 0.2), st.floats(-60, 60), st.floats(-20, 20),
       st.floats(-30, 30))
def test_matches_numpy_twin(th, lam, u, v, w):
    out = np.empty(6)
    lam_dot, thrust, torque, _, _ = tail_rotor_loads(th, lam, u, v, w, 1.1, TP, out)
    ref, lam_dot_ref, T_ref, Q_ref = T.tail_rotor(th, lam, (u, v, w), 1.1, TP)
    np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-8)
    assert lam_dot == pytest.approx(lam_dot_ref, rel=1e-10, abs=1e-10)
    assert torque == pytest.approx(Q_ref, rel=1e-10, abs=1e-9)


def test_induced_power_factor_scales_the_induced_inflow_the_blades_see():
    """With kappa, hover blade-element thrust uses kappa*lam and the induced torque is kappa C_T lam:
    C_T = a s/2 (theta/3 - kappa lam/2) = 2 lam^2 (momentum) has the closed-form root below."""
    assert TPK.kappa == pytest.approx(CFG.tail_rotor.induced_power_factor) and TPK.kappa > 1.0
    th, k = math.radians(10.4), TPK.kappa
    a_s = TPK.lift_slope * TPK.solidity
    # 2 lam^2 + (a s k / 4) lam - a s th / 6 = 0
    lam = (-(a_s * k / 4) + math.sqrt((a_s * k / 4) ** 2 + 4 * 2 * a_s * th / 6)) / 4
    assert steady_inflow(th, 0.0, 0.0, TPK) == pytest.approx(lam, rel=1e-12)
    out = np.zeros(6)
    _, thrust, torque, _, _ = tail_rotor_loads(th, lam, 0.0, 0.0, 0.0, RHO, TPK, out)
    ct = thrust / (RHO * AREA * VT**2)
    cq = torque / (RHO * AREA * VT**2 * TPK.radius)
    assert cq == pytest.approx(k * ct * lam + TPK.solidity * TPK.profile_drag / 8, rel=1e-12)
