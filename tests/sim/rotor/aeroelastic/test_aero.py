"""Section loads: thin-airfoil limits, Greenberg terms, reversed flow, rotation invariance, NumPy twin."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.rotor.aeroelastic.aero import section_loads
from sim.rotor.aeroelastic.airfoil import build_naca23012_table

D = math.pi / 180.0
RHO = 1.225
A_SND = 340.294
C = 0.27
B = 0.5 * C
TAB = build_naca23012_table(load_aircraft().airfoil)
A0 = 6.0
ALPHA0 = -1.2 * D


def coeffs_twin(tab, alpha, mach):
    """Slow bilinear lookup (same twin as in test_airfoil.py): np.interp in alpha per Mach row, then Mach."""
    ag = tab.alpha_min + tab.dalpha * np.arange(tab.cl.shape[1])
    mg = tab.mach_min + tab.dmach * np.arange(tab.cl.shape[0])
    a = (alpha + np.pi) % (2.0 * np.pi) - np.pi
    m = min(max(mach, mg[0]), mg[-1])
    return tuple(
        float(np.interp(m, mg, [np.interp(a, ag, row) for row in t])) for t in (tab.cl, tab.cd, tab.cm)
    )


def loads(ut, up, ur=0.0, theta=0.0, theta_dot=0.0, up_dot=0.0, ut_dot=0.0, tab=TAB, a=A_SND):
    return section_loads(tab, RHO, a, C, ut, up, ur, theta, theta_dot, up_dot, ut_dot)


def loads_twin(tab, rho, a_snd, c, ut, up, ur, theta, theta_dot, up_dot, ut_dot):
    """Slow vector-algebra twin of section_loads (blade frame x radial, y lead, z up)."""
    b = 0.5 * c
    w = np.array([0.0, -ut, -up])  # air velocity relative to the section in the section plane
    v = np.linalg.norm(w)
    e_c = np.array([0.0, math.cos(theta), math.sin(theta)])  # towards the leading edge
    e_n = np.array([0.0, -math.sin(theta), math.cos(theta)])  # upper-surface normal
    e_x = np.array([1.0, 0.0, 0.0])
    f = np.zeros(3)
    mx = 0.0
    u_t = -w @ e_c
    u_p = w @ e_n
    alpha_g = math.atan2(u_p, u_t)
    s = np.interp(0.5 * (1 + math.cos(alpha_g)), [0, 1], [0, 1])
    s = s * s * (3 - 2 * s)
    alpha = math.atan2(u_p + s * b * theta_dot, u_t)  # 3/4-chord boundary condition
    mach = v / a_snd
    cl, cd, cm = coeffs_twin(tab, alpha, mach)
    q = 0.5 * rho * v * v
    lift_dir = np.cross(w, e_x) / v
    drag_dir = w / v
    f += q * c * (cl * lift_dir + cd * drag_dir)
    f[0] += 0.5 * rho * c * cd * v * ur
    mx += q * c * c * cm
    # Greenberg non-circulatory, a = -1/2
    h_acc = np.array([0.0, -ut_dot, -up_dot]) @ e_n  # h_ddot + U_dot alpha
    u_adot = u_t * theta_dot
    m_a = math.pi * rho * b * b
    f += m_a * (h_acc + u_adot) * e_n
    mx += m_a * (b * (-0.5) * h_acc - u_adot * b * (0.5 + 0.5))
    return f[0], f[1], f[2], mx, (alpha + math.pi) % (2 * math.pi) - math.pi, mach


def test_thin_airfoil_small_angles():
    ut, up, theta = 60.0, 1.2, 4.0 * D
    fx, fy, fz, mx, alpha, mach = loads(ut, up, theta=theta, a=1e9)  # incompressible
    q = 0.5 * RHO * ut * ut
    lift_lin = q * C * A0 * (theta - up / ut - ALPHA0)
    assert fz == pytest.approx(lift_lin, rel=2e-3)
    assert alpha == pytest.approx(theta - math.atan(up / ut), abs=1e-14)
    # in-plane: induced drag (lift tilted back by phi) plus profile drag, both opposing motion
    cl = A0 * (alpha - ALPHA0)
    cd = 0.006 + 0.2 * alpha**2
    assert fy == pytest.approx(-q * C * (cl * up / ut + cd), rel=2e-3)
    assert fx == 0.0 and mx == pytest.approx(0.0, abs=1e-12)
    # compressible: Prandtl-Glauert on the lift slope
    fx, fy, fz_m, mx, alpha, mach = loads(170.0, 3.4, theta=theta)
    beta = math.sqrt(1.0 - mach**2)
    assert fz_m == pytest.approx(
        0.5 * RHO * 170.0**2 * C * A0 / beta * (theta - 3.4 / 170.0 - ALPHA0), rel=3e-3
    )


def test_greenberg_pitch_rate_three_quarter_chord():
    ut, theta, qd = 80.0, 3.0 * D, 2.0
    base = loads(ut, 0.0, theta=theta, a=1e9)
    pit = loads(ut, 0.0, theta=theta, theta_dot=qd, a=1e9)
    # circulatory: + b theta_dot / ut in the angle of attack; non-circulatory: pi rho b^2 U alpha_dot
    d_alpha = math.atan2(ut * math.sin(theta) + B * qd, ut * math.cos(theta)) - theta
    assert pit[4] - base[4] == pytest.approx(d_alpha, rel=1e-4)
    q = 0.5 * RHO * ut * ut
    d_fz_expected = q * C * A0 * d_alpha + math.pi * RHO * B**2 * ut * qd * math.cos(theta) ** 2
    assert pit[2] - base[2] == pytest.approx(d_fz_expected, rel=5e-3)
    # moment about c/4: circulatory lift acts at c/4 (no moment); pi rho b^2 U alpha_dot at 3/4 chord
    assert pit[3] - base[3] == pytest.approx(-math.pi * RHO * B**3 * ut * math.cos(theta) * qd, rel=1e-6)


def test_plunge_acceleration_apparent_mass():
    # no wind: only the apparent mass acts; up_dot > 0 = air accelerating down past the section,
    # i.e. the section accelerating up: the reaction pushes it down, at mid-chord (nose-up about c/4)
    upd = 3.0
    fx, fy, fz, mx, _, mach = loads(0.0, 0.0, up_dot=upd)
    m_a = math.pi * RHO * B * B
    assert fz == pytest.approx(-m_a * upd, rel=1e-14)
    assert fy == 0.0 and fx == 0.0 and mach == 0.0
    assert mx == pytest.approx(0.5 * B * m_a * upd, rel=1e-14)
    # with wind, the plunge acceleration adds the same amount (quasi-steady: no lag)
    a = loads(100.0, 2.0, theta=5 * D)
    b = loads(100.0, 2.0, theta=5 * D, up_dot=upd)
    assert b[2] - a[2] == pytest.approx(-m_a * upd * math.cos(5 * D) ** 2, rel=1e-12)


def test_pulsating_free_stream_term():
    th, utd = 6.0 * D, 40.0
    a = loads(100.0, 0.0, theta=th)
    b = loads(100.0, 0.0, theta=th, ut_dot=utd)
    m_a = math.pi * RHO * B * B
    # L_nc = pi rho b^2 U_dot alpha, normal to the chord
    assert b[2] - a[2] == pytest.approx(m_a * utd * math.sin(th) * math.cos(th), rel=1e-12)
    assert b[1] - a[1] == pytest.approx(-m_a * utd * math.sin(th) ** 2, rel=1e-12)


def test_reversed_flow_signs():
    # trailing edge first (ut < 0), no inflow: nose-up pitch points the leading trailing edge down,
    # the flow meets the upper surface and pushes the section down
    for th in (3 * D, 6 * D):
        fx, fy, fz, mx, alpha, _ = loads(-60.0, 0.0, theta=th)
        assert fz < 0.0
        assert fy > 0.0  # drag along the air velocity, which now flows towards +y_b
        assert abs(alpha) > 170 * D
        fwd = loads(60.0, 0.0, theta=th)
        assert abs(fz) < abs(fwd[2])  # lower lift slope in reversed flow
    fz_neg = loads(-60.0, 0.0, theta=-6 * D)[2]
    assert fz_neg > 0.0
    # downward air through a reversed section (up > 0) loads it down as in forward flow
    assert loads(-60.0, 3.0, theta=0.0)[2] < loads(-60.0, 0.0, theta=0.0)[2]


def test_radial_drag():
    a = loads(100.0, 5.0, ur=20.0, theta=8 * D)
    b = loads(100.0, 5.0, ur=-20.0, theta=8 * D)
    c = loads(100.0, 5.0, ur=0.0, theta=8 * D)
    assert a[0] > 0.0 and b[0] == pytest.approx(-a[0]) and c[0] == 0.0
    assert a[1:] == pytest.approx(c[1:])  # independence principle: section loads unchanged


@settings(max_examples=150, deadline=None)
@given(
    st.floats(-250.0, 250.0),
    st.floats(-60.0, 60.0),
    st.floats(-50.0, 50.0),
    st.floats(-math.pi, math.pi),
    st.floats(-20.0, 20.0),
    st.floats(-500.0, 500.0),
    st.floats(-500.0, 500.0),
)
def test_kernel_matches_numpy_twin(ut, up, ur, theta, theta_dot, up_dot, ut_dot):
    if math.hypot(ut, up) < 1e-3:
        return
    got = section_loads(TAB, RHO, A_SND, C, ut, up, ur, theta, theta_dot, up_dot, ut_dot)
    want = loads_twin(TAB, RHO, A_SND, C, ut, up, ur, theta, theta_dot, up_dot, ut_dot)
    scale = (
        0.5 * RHO * (ut * ut + up * up + ur * ur) * C
        + math.pi * RHO * B * B * (abs(up_dot) + abs(ut_dot) + 300 * abs(theta_dot))
        + 1.0
    )
    np.testing.assert_allclose(got[:4], want[:4], rtol=0, atol=1e-10 * scale)
    assert math.cos(got[4] - want[4]) == pytest.approx(1.0, abs=1e-12)
    assert got[5] == pytest.approx(want[5], rel=1e-13)


@settings(max_examples=150, deadline=None)
@given(
    st.floats(1.0, 250.0),
    st.floats(-math.pi, math.pi),
    st.floats(-math.pi, math.pi),
    st.floats(-math.pi, math.pi),
    st.floats(-20.0, 20.0),
    st.floats(-300.0, 300.0),
    st.floats(-300.0, 300.0),
)
def test_rotation_invariance(v, phi, alpha, beta, theta_dot, a1, a2):
    """Turning the whole picture (wind, its rate of change and the chord) by beta about the span
    turns the force by beta and leaves its magnitude, the moment and alpha unchanged."""
    ut, up = v * math.cos(phi), v * math.sin(phi)
    theta = alpha + phi
    cb, sb = math.cos(beta), math.sin(beta)
    rot = lambda y, z: (cb * y - sb * z, sb * y + cb * z)  # noqa: E731
    ut2, up2 = rot(ut, up)
    utd2, upd2 = rot(a1, a2)
    f1 = loads(ut, up, theta=theta, theta_dot=theta_dot, ut_dot=a1, up_dot=a2)
    f2 = loads(ut2, up2, theta=theta + beta, theta_dot=theta_dot, ut_dot=utd2, up_dot=upd2)
    # the force rotates like the (-ut, -up) velocity, i.e. by beta in the (y, z) plane
    fy_r, fz_r = rot(f1[1], f1[2])
    scale = 0.5 * RHO * v * v * C * 3 + 1.0
    assert f2[1] == pytest.approx(fy_r, abs=1e-9 * scale)
    assert f2[2] == pytest.approx(fz_r, abs=1e-9 * scale)
    assert math.hypot(f2[1], f2[2]) == pytest.approx(math.hypot(f1[1], f1[2]), abs=1e-9 * scale)
    assert f2[3] == pytest.approx(f1[3], abs=1e-9 * scale)
    assert math.cos(f2[4] - f1[4]) == pytest.approx(1.0, abs=1e-12)


def test_non_finite_input_propagates_nan():
    out = loads(100.0, math.nan, theta=0.1)
    assert math.isnan(out[2]) and math.isnan(out[1])


_PURE_SCRIPT = """
import json, numpy as np
from sim.config.aircraft import load_aircraft
from sim.rotor.aeroelastic.airfoil import build_naca23012_table, airfoil_coeffs
from sim.rotor.aeroelastic.aero import section_loads
from sim.rotor.aeroelastic.inflow import pitt_peters_derivs, induced_inflow
tab = build_naca23012_table(load_aircraft().airfoil)
out = np.empty(3)
pitt_peters_derivs(np.array([0.04, 0.003, -0.002]), 0.005, -1e-4, 2e-4, 0.15, 0.05, 0.02, out)
print(json.dumps({
    "coeffs": list(airfoil_coeffs(tab, 2.5, 0.43)),
    "loads": list(section_loads(tab, 1.2, 340.0, 0.27, -40.0, 7.0, 3.0, 0.2, 1.5, 20.0, -30.0)),
    "inflow": list(out),
    "induced": induced_inflow(np.array([0.04, 0.003, -0.002]), 0.7, 1.1),
}))
"""


def test_kernels_run_as_plain_python():
    """NUMBA_DISABLE_JIT=1: the kernel source itself runs (coverage sees it) and gives the same numbers."""
    import json
    import os
    import subprocess
    import sys

    from sim.rotor.aeroelastic.inflow import induced_inflow, pitt_peters_derivs

    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    res = subprocess.run(
        [sys.executable, "-c", _PURE_SCRIPT], env=env, capture_output=True, text=True, check=True
    )
    pure = json.loads(res.stdout)
    from sim.rotor.aeroelastic.airfoil import airfoil_coeffs

    np.testing.assert_allclose(pure["coeffs"], airfoil_coeffs(TAB, 2.5, 0.43), rtol=1e-13)
    jit = section_loads(TAB, 1.2, 340.0, 0.27, -40.0, 7.0, 3.0, 0.2, 1.5, 20.0, -30.0)
    np.testing.assert_allclose(pure["loads"], jit, rtol=1e-12)
    out = np.empty(3)
    pitt_peters_derivs(np.array([0.04, 0.003, -0.002]), 0.005, -1e-4, 2e-4, 0.15, 0.05, 0.02, out)
    np.testing.assert_allclose(pure["inflow"], out, rtol=1e-12)
    assert pure["induced"] == pytest.approx(
        induced_inflow(np.array([0.04, 0.003, -0.002]), 0.7, 1.1), rel=1e-14
    )


# --- attached-flow indicial option (Leishman–Beddoes attached flow, Jones' Wagner coefficients) --------

from sim.rotor.aeroelastic.aero import (  # noqa: E402
    JONES_A1,
    JONES_A2,
    JONES_B1,
    JONES_B2,
    indicial_steady_states,
    section_loads_indicial,
)


@settings(max_examples=100, deadline=None)
@given(
    st.floats(-250.0, 250.0),
    st.floats(-60.0, 60.0),
    st.floats(-math.pi, math.pi),
    st.floats(-20.0, 20.0),
    st.floats(-500.0, 500.0),
)
def test_indicial_equals_quasi_steady_at_equilibrium(ut, up, theta, theta_dot, up_dot):
    x1, x2 = indicial_steady_states(C, ut, up, theta, theta_dot)
    xdot = np.empty(2)
    got = section_loads_indicial(TAB, RHO, A_SND, C, ut, up, 2.0, theta, theta_dot, up_dot, 0.0, x1, x2, xdot)
    want = section_loads(TAB, RHO, A_SND, C, ut, up, 2.0, theta, theta_dot, up_dot, 0.0)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(xdot, 0.0, atol=1e-9 * (abs(ut) + abs(up) + 1.0) ** 2)


def test_indicial_state_derivatives_twin():
    ut, up, th, thd, a = 120.0, 4.0, 0.1, 0.7, 340.0
    x1, x2 = 0.3, -0.2
    xdot = np.empty(2)
    out = section_loads_indicial(TAB, RHO, a, C, ut, up, 0.0, th, thd, 0.0, 0.0, x1, x2, xdot)
    v = math.hypot(ut, up)
    w34 = ut * math.sin(th) - up * math.cos(th) + B * thd  # forward flow: full 3/4-chord lever
    rate = 2 * v / C * (1 - (v / a) ** 2)
    assert xdot[0] == pytest.approx(rate * JONES_B1 * (JONES_A1 * w34 - x1), rel=1e-6)
    assert xdot[1] == pytest.approx(rate * JONES_B2 * (JONES_A2 * w34 - x2), rel=1e-6)
    u_t = ut * math.cos(th) + up * math.sin(th)
    w_e = (1 - JONES_A1 - JONES_A2) * w34 + x1 + x2
    assert out[4] == pytest.approx(math.atan2(w_e, u_t), rel=1e-6)


@pytest.mark.parametrize("k", [0.05, 0.2, 0.6])
def test_indicial_frequency_response_is_theodorsen(k):
    """Harmonic plunge at reduced frequency k: the effective normal velocity follows w34 through C(k)
    (exact Theodorsen function from Hankel functions) within the accuracy of Jones' approximation."""
    from scipy.special import hankel2

    u, w0 = 50.0, 0.5
    omega = k * u / B
    period = 2 * math.pi / omega
    n_per = 200
    dt = period / n_per
    t_settle = 12.0 / ((2 * u / C) * JONES_B1)
    n_cycles = int(math.ceil(t_settle / period)) + 3
    x = np.zeros(2)
    xd = np.empty(2)

    def rhs(t, x):
        up = -w0 * math.sin(omega * t)  # w34 = -up = w0 sin(omega t)
        out = section_loads_indicial(TAB, RHO, 1e9, C, u, up, 0.0, 0.0, 0.0, 0.0, 0.0, x[0], x[1], xd)
        return xd.copy(), out[4]

    ts, we = [], []
    t = 0.0
    for i in range(n_cycles * n_per):
        k1, al = rhs(t, x)
        if i >= (n_cycles - 2) * n_per:
            ts.append(t)
            we.append(u * math.tan(al))
        k2, _ = rhs(t + dt / 2, x + dt / 2 * k1)
        k3, _ = rhs(t + dt / 2, x + dt / 2 * k2)
        k4, _ = rhs(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    ts, we = np.array(ts), np.array(we)
    basis = np.c_[np.sin(omega * ts), np.cos(omega * ts), np.ones_like(ts)]
    cs, cc, _ = np.linalg.lstsq(basis, we, rcond=None)[0]
    c_sim = complex(cs, cc) / w0  # w_E = Re/Im parts of C w0 e^{i omega t}
    h1, h0 = hankel2(1, k), hankel2(0, k)
    c_exact = h1 / (h1 + 1j * h0)
    c_jones = 1 - JONES_A1 * k / (k - 1j * JONES_B1) - JONES_A2 * k / (k - 1j * JONES_B2)
    assert abs(c_sim - c_jones) < 2e-3  # the kernel realises Jones' two-pole function
    assert abs(c_sim - c_exact) < 0.02  # which is Theodorsen's C(k) to about 1-2%
    assert c_sim.imag < 0.0  # lift lags


def _wagner_exact(s, k_max=400.0):
    """Wagner's function from Theodorsen's C(k) = F + iG: phi(s) = 1 + (2/pi) int_0^inf G(k)/k cos(k s) dk
    (Bisplinghoff, Ashley & Halfman, Aeroelasticity, sec. 5-6), integrated numerically in pieces; beyond
    k_max the tail G ~ -1/(8 k) is integrated analytically (s = 0) or is negligible (oscillating)."""
    from scipy.integrate import quad
    from scipy.special import hankel2

    def g_over_k(k):
        k = max(k, 1e-7)
        h1, h0 = hankel2(1, k), hankel2(0, k)
        return (h1 / (h1 + 1j * h0)).imag / k

    if s == 0.0:
        val = quad(g_over_k, 0.0, 1.0, limit=200)[0] + quad(g_over_k, 1.0, k_max, limit=400)[0]
        val -= 1.0 / (8.0 * k_max)
    else:
        val = quad(g_over_k, 0.0, 1.0, weight="cos", wvar=s, limit=200)[0]
        val += sum(quad(g_over_k, a, a + 10.0, weight="cos", wvar=s, limit=200)[0]
                   for a in np.arange(1.0, k_max, 10.0))
    return 1.0 + 2.0 / math.pi * val


def test_indicial_step_response_is_wagner():
    """A step of the three-quarter-chord downwash (a plunge-velocity step) at M -> 0: the effective
    downwash follows Wagner's function of the distance travelled in semi-chords, within the accuracy of
    Jones' two-pole approximation (the analytic slow twin integrates Theodorsen's function)."""
    u, w0 = 60.0, 0.8
    x = np.zeros(2)
    xd = np.empty(2)
    ds = 0.01  # semi-chords per step
    dt = ds * B / u
    s_out = (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 15.0, 30.0)
    got = {}
    s = 0.0

    def f(x):
        out = section_loads_indicial(TAB, RHO, 1e9, C, u, -w0, 0.0, 0.0, 0.0, 0.0, 0.0, x[0], x[1], xd)
        return xd.copy(), u * math.tan(out[4])

    for _ in range(int(round(max(s_out) / ds)) + 1):
        for so in s_out:
            if abs(s - so) < 0.5 * ds:
                got[so] = f(x)[1] / w0
        k1 = f(x)[0]
        k2 = f(x + 0.5 * dt * k1)[0]
        k3 = f(x + 0.5 * dt * k2)[0]
        k4 = f(x + dt * k3)[0]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        s += ds
    assert _wagner_exact(0.0) == pytest.approx(0.5, abs=1e-6)
    for so in s_out:
        jones = 1 - JONES_A1 * math.exp(-JONES_B1 * so) - JONES_A2 * math.exp(-JONES_B2 * so)
        assert got[so] == pytest.approx(jones, abs=2e-5)
        assert got[so] == pytest.approx(_wagner_exact(so), abs=0.012)


@pytest.mark.parametrize("k", [0.02, 0.1, 0.3, 0.8])
def test_indicial_pitching_follows_theodorsen(k):
    """Pitching about the quarter chord (the elastic axis) at reduced frequency k, M -> 0: the circulatory
    downwash is C(k) (U theta + b theta_dot), Theodorsen's with a = -1/2."""
    from scipy.special import hankel2

    u, th_a = 50.0, 0.01
    omega = k * u / B
    n_per = 400
    dt = 2 * math.pi / omega / n_per
    n_cycles = int(math.ceil(14.0 / ((2 * u / C) * JONES_B1) / (n_per * dt))) + 2
    xd = np.empty(2)

    def f(t, x):
        th = th_a * math.sin(omega * t)
        thd = th_a * omega * math.cos(omega * t)
        out = section_loads_indicial(TAB, RHO, 1e9, C, u, 0.0, 0.0, th, thd, 0.0, 0.0, x[0], x[1], xd)
        u_t = u * math.cos(th)
        return xd.copy(), u_t * math.tan(out[4])

    th0 = 0.0
    x = np.array(indicial_steady_states(C, u, 0.0, th0, th_a * omega))
    ts, we = [], []
    t = 0.0
    for i in range(n_cycles * n_per):
        k1, w_e = f(t, x)
        if i >= (n_cycles - 1) * n_per:
            ts.append(t)
            we.append(w_e)
        k2 = f(t + dt / 2, x + dt / 2 * k1)[0]
        k3 = f(t + dt / 2, x + dt / 2 * k2)[0]
        k4 = f(t + dt, x + dt * k3)[0]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    ts, we = np.array(ts), np.array(we)
    basis = np.c_[np.sin(omega * ts), np.cos(omega * ts), np.ones_like(ts)]
    cs, cc, _ = np.linalg.lstsq(basis, we, rcond=None)[0]
    q_hat = u * th_a + 1j * B * omega * th_a  # complex amplitude of U theta + b theta_dot (sin -> 1)
    c_sim = complex(cs, cc) / q_hat
    h1, h0 = hankel2(1, k), hankel2(0, k)
    c_exact = h1 / (h1 + 1j * h0)
    c_jones = 1 - JONES_A1 * k / (k - 1j * JONES_B1) - JONES_A2 * k / (k - 1j * JONES_B2)
    assert abs(c_sim - c_jones) < 3e-3
    assert abs(c_sim - c_exact) < 0.02
