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


# --- attached-flow indicial model (Leishman–Beddoes with compressibility) -----------------------------

from sim.rotor.aeroelastic.aero import (  # noqa: E402
    INDICIAL_MACH_MAX,
    INDICIAL_N_LAG,
    JONES_A1,
    JONES_A2,
    JONES_B1,
    JONES_B2,
    indicial_steady_states,
    section_loads_indicial,
)
from sim.rotor.aeroelastic.airfoil import AirfoilTable  # noqa: E402


def _thin_airfoil_table():
    """Flat-plate table: cl = 2 pi sin(alpha) / beta (Prandtl–Glauert, beta frozen at the indicial Mach
    limit), no drag, no moment about the quarter chord (x_ac = c/4)."""
    al = np.linspace(-np.pi, np.pi, 721)
    ma = np.linspace(0.0, 1.0, 21)
    beta = np.sqrt(1.0 - np.minimum(ma, INDICIAL_MACH_MAX) ** 2)
    cl = np.ascontiguousarray(2.0 * np.pi * np.sin(al)[None, :] / beta[:, None])
    zero = np.zeros_like(cl)
    return AirfoilTable(-np.pi, al[1] - al[0], 0.0, ma[1] - ma[0], cl, zero, zero.copy())


THIN = _thin_airfoil_table()


def _indicial(tab, a, ut, up, theta, theta_dot, x, lag, tau):
    """One evaluation: (loads, d/dt (x1, x2), the fast lags at this instant)."""
    xd = np.zeros(2)
    lag_new = np.zeros(INDICIAL_N_LAG)
    out = section_loads_indicial(
        tab, RHO, a, C, ut, up, 0.5, theta, theta_dot, 0.0, 0.0, x[0], x[1], lag, tau, xd, lag_new
    )
    return np.array(out), xd, lag_new


def _march(tab, a, ut, up_f, th_f, thd_f, t_end, dt):
    """The section marched as in the rotor kernel: RK4 for x1, x2; the fast lags committed after each
    step's first stage and evaluated exactly at the later stages. Returns rows (t, N, M): the normal
    force [N/m] (towards the upper surface) and the moment about the quarter chord [N m/m]."""
    x = np.array(indicial_steady_states(C, ut, up_f(0.0), th_f(0.0), thd_f(0.0)))
    lag = np.zeros(INDICIAL_N_LAG)
    tau = -1.0
    t = 0.0
    rows = []
    for _ in range(int(round(t_end / dt))):
        out, k1, lag = _indicial(tab, a, ut, up_f(t), th_f(t), thd_f(t), x, lag, tau)
        th = th_f(t)
        rows.append((t, -out[1] * math.sin(th) + out[2] * math.cos(th), out[3]))
        th2, th4 = th_f(t + dt / 2), th_f(t + dt)
        k2 = _indicial(tab, a, ut, up_f(t + dt / 2), th2, thd_f(t + dt / 2), x + dt / 2 * k1, lag, dt / 2)[1]
        k3 = _indicial(tab, a, ut, up_f(t + dt / 2), th2, thd_f(t + dt / 2), x + dt / 2 * k2, lag, dt / 2)[1]
        k4 = _indicial(tab, a, ut, up_f(t + dt), th4, thd_f(t + dt), x + dt * k3, lag, dt)[1]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        tau = dt
    return np.array(rows)


@settings(max_examples=100, deadline=None)
@given(st.floats(-250.0, 250.0), st.floats(-60.0, 60.0), st.floats(-math.pi, math.pi))
def test_indicial_equals_quasi_steady_at_equilibrium(ut, up, theta):
    """Constant inputs, no pitch rate, lags in equilibrium: the quasi-steady loads."""
    x1, x2 = indicial_steady_states(C, ut, up, theta, 0.0)
    got = _indicial(TAB, A_SND, ut, up, theta, 0.0, (x1, x2), np.zeros(INDICIAL_N_LAG), -1.0)
    want = section_loads(TAB, RHO, A_SND, C, ut, up, 0.5, theta, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(got[0], want, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(got[1], 0.0, atol=1e-9 * (abs(ut) + abs(up) + 1.0) ** 2)


def _twin_time_constants(v, a):
    """The docstring's time constants written out again (slow twin)."""
    m = min(v / a, INDICIAL_MACH_MAX)
    beta = math.sqrt(1 - m * m)
    ti = C / a
    ab = JONES_A1 * JONES_B1 + JONES_A2 * JONES_B2
    d_a = 1 - m + math.pi * beta * m * m * ab
    k_am = math.pi / (8 * (1.5 * 0.25 - 0.5 * 0.1)) / (1 - m)
    k_qm = 6 / 7 * (3 * math.pi / 32 + math.pi / 40) * 15 / (15 * (1 - m) + 3 * math.pi * beta * m * m * 5)
    return dict(
        t0=math.pi * (1 - JONES_A1 - JONES_A2) * m / (2 * beta * d_a * (8 / math.pi - 1)) * ti,
        ta=math.pi / 8 / d_a * ti,
        tq=math.pi / 8 / (1 - m + 2 * math.pi * beta * m * m * ab) * ti,
        tm3=0.25 * k_am * ti,
        tm4=0.1 * k_am * ti,
        tqm=k_qm * ti,
        t5=C / (2 * v * 5 * beta**2),
        m=m,
        beta=beta,
    )


def _twin_lag(z, du, tau, t):
    """Deficiency after tau of dz/dt = du/tau - z/t, by quadrature of the convolution."""
    from scipy.integrate import quad

    return z * math.exp(-tau / t) + quad(lambda s: math.exp(-(tau - s) / t) * du / tau, 0.0, tau)[0]


@settings(max_examples=40, deadline=None)
@given(
    st.floats(20.0, 250.0),
    st.floats(-30.0, 30.0),
    st.floats(-0.3, 0.3),
    st.floats(-20.0, 20.0),
    st.floats(1e-5, 3e-3),
    st.lists(st.floats(-5.0, 5.0), min_size=INDICIAL_N_LAG + 2, max_size=INDICIAL_N_LAG + 2),
)
def test_indicial_section_update_twin(ut, up, theta, theta_dot, tau, vals):
    """The compiled per-element update against a slow NumPy/SciPy twin: forward flow, the docstring's
    formulas term by term, the exact lag update by quadrature of the convolution integral."""
    x = np.array(vals[:2])
    lag = np.array(vals[2:])
    lag[7:] += (ut * math.sin(theta) - up * math.cos(theta), ut * math.sin(theta) - up * math.cos(theta),
                theta_dot)
    out, xd, lag_new = _indicial(TAB, A_SND, ut, up, theta, theta_dot, x, lag, tau)
    v = math.hypot(ut, up)
    tc = _twin_time_constants(v, A_SND)
    u_t = ut * math.cos(theta) + up * math.sin(theta)
    u_p = ut * math.sin(theta) - up * math.cos(theta)
    xs = (1 + u_t / math.hypot(u_t, u_p)) / 2  # (1 + cos alpha_g) / 2
    lever = xs * xs * (3 - 2 * xs)  # smoothstep: the three-quarter-chord lever, 1 - O(alpha^4)
    w34 = u_p + lever * B * theta_dot
    rate = 2 * v / C * tc["beta"] ** 2
    np.testing.assert_allclose(xd, [rate * JONES_B1 * (JONES_A1 * w34 - x[0]),
                                    rate * JONES_B2 * (JONES_A2 * w34 - x[1])], rtol=1e-9, atol=1e-9)
    a0 = 1 - JONES_A1 - JONES_A2
    ins = [a0 * (w34 - lag[7]), u_p - lag[8], theta_dot - lag[9], u_p - lag[8], u_p - lag[8],
           theta_dot - lag[9], theta_dot - lag[9]]
    tcs = [tc[k] for k in ("t0", "ta", "tq", "tm3", "tm4", "tqm", "t5")]
    z = [_twin_lag(lag[i], ins[i], tau, tcs[i]) for i in range(7)]
    np.testing.assert_allclose(lag_new[:7], z, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(lag_new[7:], [w34, u_p, theta_dot], rtol=1e-12)
    # loads
    w_e = a0 * w34 - z[0] + x[0] + x[1]
    alpha = math.atan2(w_e, u_t)
    cl, cd, cm = coeffs_twin(TAB, alpha, v / A_SND)
    q = 0.5 * RHO * v * v
    air = np.array([0.0, -ut, -up]) / v  # direction of the air velocity in (x_b, y_b, z_b)
    lift_dir = np.array([0.0, -up, ut]) / v
    normal = np.array([0.0, -math.sin(theta), math.cos(theta)])
    n_i = 2 * RHO * A_SND * C * z[1] + 0.5 * RHO * A_SND * C**2 * z[2]
    f = q * C * (cl * lift_dir + cd * air) + n_i * normal
    f[0] = 0.5 * RHO * C * cd * v * 0.5
    m_c = q * C * C * cm - math.pi / 16 * RHO * v * C**3 / tc["beta"] * lever * (theta_dot - z[6])
    m_i = -0.5 * RHO * A_SND * C**2 * (1.5 * z[3] - 0.5 * z[4]) - 7 / 24 * RHO * A_SND * C**3 * z[5]
    np.testing.assert_allclose(out[:3], f, rtol=1e-6, atol=1e-6 * (q * C + abs(n_i)))
    assert out[3] == pytest.approx(m_c + m_i, rel=1e-6, abs=1e-6 * (q * C * C + abs(m_i)))
    assert out[4] == pytest.approx(alpha, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("mach", [0.3, 0.5, 0.7])
def test_indicial_compressible_step_in_alpha(mach):
    """A step in angle of attack (a pitch step without pitch rate) at Mach M: the normal force starts at
    the piston-theory 4/M per radian, with the initial slope of the exact linear response
    dC_N/ds' = -2 (1 - M) / M^2 (Lomax), and ends at the Prandtl–Glauert 2 pi / beta; the moment about the
    quarter chord starts at -1/M (centre of pressure at mid-chord) and ends at 0 (thin airfoil)."""
    u = mach * A_SND
    d = 0.002
    q = 0.5 * RHO * u * u
    x = np.zeros(2)
    lag = _indicial(THIN, A_SND, u, 0.0, 0.0, 0.0, x, np.zeros(INDICIAL_N_LAG), -1.0)[2]
    _, xd, lag = _indicial(THIN, A_SND, u, 0.0, d, 0.0, x, lag, 0.0)  # the step, at t = 0+
    out = [_indicial(THIN, A_SND, u, 0.0, d, 0.0, x + xd * t, lag, t)[0] for t in (0.0, 1e-3 * C / (2 * u))]
    cn = [(-o[1] * math.sin(d) + o[2] * math.cos(d)) / (q * C * d) for o in out]
    assert cn[0] == pytest.approx(4 / mach, rel=1e-3)
    assert out[0][3] / (q * C * C * d) == pytest.approx(-1 / mach, rel=1e-3)
    assert (cn[1] - cn[0]) / 1e-3 == pytest.approx(-2 * (1 - mach) / mach**2, rel=0.02)
    beta = math.sqrt(1 - mach**2)
    ds = 0.05
    zero = lambda t: 0.0  # noqa: E731
    rows = _march(THIN, A_SND, u, zero, lambda t: d, zero, 400 * C / (2 * u), ds * C / (2 * u))
    assert rows[-1, 1] / (q * C * d) == pytest.approx(2 * math.pi / beta, rel=1e-3)
    assert abs(rows[-1, 2]) / (q * C * C * d) < 1e-3


@pytest.mark.parametrize("mach", [0.3, 0.6])
def test_indicial_compressible_step_in_pitch_rate(mach):
    """A step in pitch rate q = c theta_dot / V about the quarter chord: piston theory, C_N = q/M and
    C_M = -7 q / (12 M) at t = 0+; steady C_M = -pi q / (8 beta) (the virtual camber of thin-airfoil
    theory, -C_N_alpha q / 16)."""
    u = mach * A_SND
    qr = 0.01
    thd = qr * u / C
    q = 0.5 * RHO * u * u
    x = (0.0, 0.0)
    lag = _indicial(THIN, A_SND, u, 0.0, 0.0, 0.0, x, np.zeros(INDICIAL_N_LAG), -1.0)[2]
    lag = _indicial(THIN, A_SND, u, 0.0, 0.0, thd, x, lag, 0.0)[2]
    out = _indicial(THIN, A_SND, u, 0.0, 0.0, thd, x, lag, 0.0)[0]
    assert out[2] / (q * C * qr) == pytest.approx(1 / mach, rel=1e-3)
    assert out[3] / (q * C * C * qr) == pytest.approx(-7 / (12 * mach), rel=1e-3)
    late = _indicial(THIN, A_SND, u, 0.0, 0.0, thd, x, lag, 1.0)[0]  # lags settled, no pitch change
    beta = math.sqrt(1 - mach**2)
    assert late[3] / (q * C * C * qr) == pytest.approx(-math.pi / (8 * beta), rel=1e-9)


def _theodorsen(k):
    from scipy.special import hankel2

    h1, h0 = hankel2(1, k), hankel2(0, k)
    return h1 / (h1 + 1j * h0)


@pytest.mark.parametrize("motion", ["plunge", "pitch"])
@pytest.mark.parametrize("k", [0.1, 0.3, 0.6, 1.0])
def test_indicial_incompressible_limit_is_theodorsen(motion, k):
    """M -> 0: harmonic plunge and pitch about the quarter chord at reduced frequency k = omega b / U.
    The normal force and the quarter-chord moment of the compressible model tend to Theodorsen's
    (NACA Rep. 496; a = -1/2, h down): plunge (h_dot / U = e^{i omega t}) C_N = 2 pi C(k) + i pi k,
    C_M = -i pi k / 4; pitch (theta = e^{i omega t}) C_N = 2 pi C(k) (1 + i k) + pi (i k - k^2 / 2),
    C_M = -i pi k / 2 + 3 pi k^2 / 16. With Jones' C(k) the analytic transfer functions agree to 0.3 %
    (the time step and the b5 lag of the virtual-camber moment); with the exact C(k) the lift agrees
    within Jones' approximation (2.5 %)."""
    a_snd = 1e7
    u, amp = 50.0, 0.01
    omega = k * u / B
    period = 2 * math.pi / omega
    n_per = 800
    if motion == "plunge":
        up_f, th_f, thd_f = (lambda t: -u * amp * math.sin(omega * t)), (lambda t: 0.0), (lambda t: 0.0)
    else:
        up_f = lambda t: 0.0  # noqa: E731
        th_f = lambda t: amp * math.sin(omega * t)  # noqa: E731
        thd_f = lambda t: amp * omega * math.cos(omega * t)  # noqa: E731
    n_cyc = int(math.ceil(14.0 / ((2 * u / C) * JONES_B1) / period)) + 2
    rows = _march(THIN, a_snd, u, up_f, th_f, thd_f, n_cyc * period, period / n_per)[-n_per:]
    ts = rows[:, 0]
    basis = np.c_[np.sin(omega * ts), np.cos(omega * ts), np.ones_like(ts)]
    q = 0.5 * RHO * u * u
    fit = [np.linalg.lstsq(basis, rows[:, i] / (q * C**i), rcond=None)[0] for i in (1, 2)]
    cn, cm = (complex(f[0], f[1]) / amp for f in fit)
    c_jones = 1 - JONES_A1 * k / (k - 1j * JONES_B1) - JONES_A2 * k / (k - 1j * JONES_B2)
    for ck, tol_n in ((c_jones, 0.004), (_theodorsen(k), 0.025)):
        if motion == "plunge":
            cn_t, cm_t = 2 * math.pi * ck + 1j * math.pi * k, -1j * math.pi * k / 4
        else:
            cn_t = 2 * math.pi * ck * (1 + 1j * k) + math.pi * (1j * k - k * k / 2)
            cm_t = -1j * math.pi * k / 2 + 3 * math.pi * k * k / 16
        assert abs(cn - cn_t) < tol_n * abs(cn_t)
        assert abs(cm - cm_t) < 0.02 * abs(cm_t)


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
    """A step of the plunge velocity at M -> 0: the effective (circulatory) downwash follows Wagner's
    function of the distance travelled in semi-chords, within the accuracy of Jones' two-pole
    approximation (the analytic slow twin integrates Theodorsen's function); the acoustic onset of the
    compressible model has vanished."""
    u, w0 = 60.0, 0.8
    ds = 0.01  # semi-chords per step
    dt = ds * B / u
    s_out = (0.5, 1.0, 2.0, 4.0, 8.0, 15.0, 30.0)
    got = {}
    x = np.zeros(2)
    lag = _indicial(TAB, 1e9, u, 0.0, 0.0, 0.0, x, np.zeros(INDICIAL_N_LAG), -1.0)[2]
    tau = 0.0
    s = 0.0

    def f(x, tau, lag):
        out, xd, lag_new = _indicial(TAB, 1e9, u, -w0, 0.0, 0.0, x, lag, tau)
        return xd, u * math.tan(out[4]), lag_new

    for _ in range(int(round(max(s_out) / ds)) + 1):
        k1, we, lag = f(x, tau, lag)
        for so in s_out:
            if abs(s - so) < 0.5 * ds:
                got[so] = we / w0
        k2 = f(x + 0.5 * dt * k1, dt / 2, lag)[0]
        k3 = f(x + 0.5 * dt * k2, dt / 2, lag)[0]
        k4 = f(x + dt * k3, dt, lag)[0]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        s += ds
        tau = dt
    assert _wagner_exact(0.0) == pytest.approx(0.5, abs=1e-6)
    for so in s_out:
        jones = 1 - JONES_A1 * math.exp(-JONES_B1 * so) - JONES_A2 * math.exp(-JONES_B2 * so)
        assert got[so] == pytest.approx(jones, abs=2e-5)
        assert got[so] == pytest.approx(_wagner_exact(so), abs=0.012)
