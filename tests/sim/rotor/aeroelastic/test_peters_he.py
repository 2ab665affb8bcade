"""Peters–He finite-state inflow: shapes, the exact axial actuator disc, the Pitt–Peters limit, the kernel
against a NumPy twin."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.rotor.aeroelastic.inflow import pitt_peters_derivs_tau
from sim.rotor.aeroelastic.peters_he import (
    gamma,
    layout,
    peters_he_derivs,
    radial_shape,
    workspace_size,
)

X_G, W_G = np.polynomial.legendre.leggauss(120)
X_G, W_G = 0.5 * (X_G + 1.0), 0.5 * W_G


def call(lay, lam, tau, mux, muy, muz, gc=None, gs=None):
    out = np.zeros(lay.n_states)
    wk = np.zeros(workspace_size(lay))
    st_ = peters_he_derivs(
        np.asarray(lam, float),
        np.asarray(tau, float),
        mux,
        muy,
        muz,
        out,
        lay.harm,
        lay.n0,
        lay.nc,
        lay.ns,
        lay.K,
        lay.gamma_c if gc is None else gc,
        lay.gamma_s if gs is None else gs,
        lay.e1_c,
        lay.e2_c,
        lay.c2_c,
        lay.e1_s,
        lay.e2_s,
        lay.c2_s,
        lay.max_harmonic,
        float(lay.eq_scale[0]),
        wk,
    )
    assert st_ == 0
    return out


def twin(lay, lam, tau, mux, muy, muz):
    """NumPy twin: the L matrices entry by entry from the closed forms, rotations as matrices, solve."""
    states = list(zip(lay.harm, lay.radial, lay.is_sin, strict=True))
    n = len(states)
    lam0 = math.sqrt(3.0) * lam[0]
    mu = math.hypot(mux, muy)
    lt = muz + lam0
    vt = math.hypot(mu, lt)
    vm = (mu * mu + lt * (lt + lam0)) / vt
    X = mu / (vt + lt) if lt > 0 else (1.0 if mu > 0 else 0.0)
    psi_w = math.atan2(-muy, mux) if mu > 1e-12 else 0.0
    Rm = np.zeros((n, n))  # shaft -> wind
    for a, (r, j, s) in enumerate(states):
        if r == 0:
            Rm[a, a] = 1.0
            continue
        ca = states.index((r, j, 0))
        sa = states.index((r, j, 1))
        c, sn = math.cos(r * psi_w), math.sin(r * psi_w)
        if s == 0:
            Rm[a, ca], Rm[a, sa] = c, sn
        else:
            Rm[a, ca], Rm[a, sa] = -sn, c
    lw, tw = Rm @ lam, Rm @ tau
    L = np.zeros((n, n))
    for a, (r, j, s) in enumerate(states):
        for b, (m, nn, s2) in enumerate(states):
            if s != s2:
                continue
            g = gamma(int(r), int(j), int(m), int(nn))
            if r == 0:
                f = X**m
            else:
                f = X ** abs(m - r) + (-1 if s else 1) * (-1) ** min(r, m) * X ** (m + r)
            L[a, b] = g * f
    V = np.full(n, vm)
    V[0] = vt
    d = (0.5 * tw - V * np.linalg.solve(L, lw)) / lay.K
    return Rm.T @ d


def test_shapes_orthonormal_with_weight_nu_r():
    lay = layout()
    t, wt = np.polynomial.legendre.leggauss(60)  # r = sin(t): the weight nu r dr = cos^2 t sin t dt
    t, wt = 0.25 * math.pi * (t + 1.0), 0.25 * math.pi * wt
    P = lay.shapes(np.sin(t))
    for r in range(lay.max_harmonic + 1):
        sel = lay.harm == r
        sel &= lay.is_sin == 0
        G = (P[sel] * wt * np.cos(t) ** 2 * np.sin(t)) @ P[sel].T
        np.testing.assert_allclose(G, np.eye(sel.sum()), atol=1e-9)


def test_axial_flow_gamma_is_the_exact_actuator_disc():
    """In axial flow the linear actuator disc has the local inflow w = dP / (2 rho V) (the pressure on
    the upstream face is half the jump); in the shapes' coefficients that is the inverse Gram matrix
    int phi_j phi_n r dr. The closed-form Gamma is its limit: the leading block of the inverse of ever
    larger Gram matrices converges to it."""
    for m in (0, 1, 2):
        errs = []
        for n_terms in (3, 5, 8):
            js = list(range(m + 1, m + 1 + 2 * n_terms, 2))
            P = np.array([radial_shape(j, m, X_G) for j in js])
            G = (P * W_G * X_G) @ P.T
            Gi = np.linalg.inv(G)[:3, :3]
            Gam = np.array([[gamma(m, j, m, n) for n in js[:3]] for j in js[:3]])
            errs.append(np.max(np.abs(Gi - Gam)))
        assert errs[0] > errs[1] > errs[2]
        assert errs[2] < 3e-4


def test_one_shape_per_harmonic_in_hover_is_pitt_peters():
    """The Galerkin truncation to the lowest shapes (the inverse of the 1x1 Gram blocks) gives Pitt–Peters'
    hover L (1/2 and 2 in its normalisation): Pitt–Peters is the one-shape-per-harmonic axial disc."""
    p10 = radial_shape(1, 0, X_G)
    p21 = radial_shape(2, 1, X_G)
    g0 = 1.0 / np.sum(W_G * X_G * p10**2)  # L of the (0, 1) state alone
    g1 = 1.0 / np.sum(W_G * X_G * p21**2)
    s0, s1 = math.sqrt(3.0), math.sqrt(7.5)
    assert s0 * g0 * (s0 / 2.0) / 2.0 == pytest.approx(0.5, rel=1e-12)
    assert s1 * g1 * s1 / 2.0 == pytest.approx(2.0, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.005, 0.08),
    st.floats(-0.02, 0.02),
    st.floats(-0.02, 0.02),
    st.floats(-0.01, 0.01),
    st.floats(-0.005, 0.005),
    st.floats(-0.005, 0.005),
    st.floats(0.0, 0.4),
    st.floats(-0.2, 0.2),
    st.floats(-0.1, 0.1),
)
def test_pitt_peters_limit(l0, ls, lc, ct, csin, ccos, mux, muy, muz):
    """One shape per harmonic with the Pitt–Peters constants in place of Gamma is Pitt–Peters exactly
    (apparent masses, skew structure of L, mass flow, wind axes), for any state, forcing and wind."""
    lay = layout(1, 1)
    s0, s1 = math.sqrt(3.0), math.sqrt(7.5)
    k = 15.0 * math.pi / 64.0
    g13 = -2.0 * k / (s0 * s1)
    gc = np.array([[2.0 / 3.0, g13], [-g13, 4.0 / s1**2]])
    gs = np.array([[4.0 / s1**2]])
    lam_ph = np.array([l0 / s0, lc / s1, ls / s1])
    tau_ph = np.array([0.5 * s0 * ct, s1 * ccos, s1 * csin])
    d = call(lay, lam_ph, tau_ph, mux, muy, muz, gc, gs)
    want = np.zeros(3)
    pitt_peters_derivs_tau(np.array([l0, ls, lc]), (ct, csin, ccos), mux, muy, muz, want)
    got = np.array([s0 * d[0], s1 * d[2], s1 * d[1]])
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-13)


@pytest.mark.parametrize(
    "mu,muy,muz", [(0.0, 0.0, 0.0), (0.12, 0.0, 0.01), (0.3, 0.08, -0.02), (0.05, -0.1, 0.03)]
)
def test_kernel_matches_numpy_twin(mu, muy, muz):
    lay = layout()
    rng = np.random.default_rng(3)
    lam = rng.normal(size=lay.n_states) * 0.003
    lam[0] = 0.05 / math.sqrt(3.0)
    tau = rng.normal(size=lay.n_states) * 0.002
    np.testing.assert_allclose(
        call(lay, lam, tau, mu, muy, muz), twin(lay, lam, tau, mu, muy, muz), rtol=1e-9, atol=1e-12
    )


def _steady(lay, tau, lam_guess, mu=0.0, muz=0.0):
    lam = lam_guess.copy()
    for _ in range(60):  # fixed point on the mass flow (Newton not needed: V depends weakly on lambda)
        h = 1e-7
        f = call(lay, lam, tau, mu, 0.0, muz)
        J = np.empty((lay.n_states, lay.n_states))
        for i in range(lay.n_states):
            e = lam.copy()
            e[i] += h
            J[:, i] = (call(lay, e, tau, mu, 0.0, muz) - f) / h
        lam = lam - np.linalg.solve(J, f)
        if np.max(np.abs(f)) < 1e-14:
            break
    return lam


def test_steady_axial_limit_is_the_exact_actuator_disc():
    """Steady axial flow (a fast climb, mu_z = 1, where the linear actuator disc is exact) with a lift per
    unit span r^2 nu (disc loading dP proportional to r nu, zero at the tip): the inflow converges, as
    radial shapes are added, to the exact value dP / (2 rho V) at every radius, V the mass flow through
    the disc."""
    ct = 0.005
    load = X_G**2 * np.sqrt(1.0 - X_G**2)  # dP proportional to r nu: vanishes at the tip
    load *= math.pi * ct / np.sum(W_G * load)  # sum over the blades of int L dr = pi C_T
    errs = []
    for mp in (1, 3, 6, 10):
        lay = layout(1, mp)
        tau = np.zeros(lay.n_states)
        P = lay.shapes(X_G)
        for i in range(lay.n_states):
            if lay.harm[i] == 0:
                tau[i] = lay.force_scale[i] * np.sum(W_G * load * P[i])
        lam0 = np.zeros(lay.n_states)
        lam0[0] = ct / 2.0 / math.sqrt(3.0)
        lam = _steady(lay, tau, lam0, muz=1.0)
        inflow = P[lay.harm == 0].T @ lam[lay.harm == 0]
        v = 1.0 + math.sqrt(3.0) * lam[0]  # V_T (= V to 0.3 %)
        dp = load / (2.0 * math.pi * X_G)  # loading / (rho Omega^2 R^2) on the annulus
        exact = dp / (2.0 * v)
        inner = (X_G > 0.2) & (X_G < 0.9)
        errs.append(np.max(np.abs(inflow[inner] - exact[inner])) / np.max(exact))
    assert errs[0] > errs[1] > errs[2] > errs[3]
    assert errs[3] < 0.025  # 6 shapes; the error halves from 4 to 6 shapes


def test_forward_flight_inflow_is_larger_at_the_rear():
    lay = layout()
    tau = np.zeros(lay.n_states)
    tau[0] = 0.5 * math.sqrt(3.0) * 0.006  # uniform thrust
    lam0 = np.zeros(lay.n_states)
    lam0[0] = 0.01 / math.sqrt(3.0)
    lam = _steady(lay, tau, lam0, mu=0.25, muz=0.01)
    eq = lay.eq_scale * lam[lay.eq_index]
    assert eq[0] > 0.0 and eq[2] > 0.0  # lambda_c > 0: more inflow at psi = 0 (the tail)
    assert abs(eq[1]) < 1e-9 * abs(eq[2])  # no lateral gradient from a symmetric load


def _kinner_dphi_dz(x, y, z):
    """d/dz of the acceleration potential of the elliptic disc loading, Phi = nu (1 - eta arccot eta) in
    oblate spheroidal coordinates (r^2 = (1 + eta^2)(1 - nu^2), z = nu eta; Phi = nu on the upper face,
    a pressure jump 2 nu): Kinner's P_1^0(nu) Q_1^0(i eta) solution (Peters, Boyd & He 1989)."""
    a = x * x + y * y + z * z - 1.0
    sq = math.sqrt(a * a + 4.0 * z * z)
    eta = math.sqrt(0.5 * (a + sq)) if a >= 0.0 else math.sqrt(2.0 * z * z / (sq - a))
    nu = z / eta
    acot = 0.5 * math.pi - math.atan(eta)
    d = eta * eta + nu * nu
    return ((1.0 - eta * acot) * eta * (1.0 - nu * nu) + nu * (eta / (1.0 + eta * eta) - acot) * nu
            * (1.0 + eta * eta)) / d


def _exact_skewed_inflow(r, psi, chi):
    """Normal velocity through the disc (free stream 1, wake skew chi towards psi = 0) induced by that
    loading in linear potential flow: minus the integral of dPhi/dz along the free-stream line from far
    upstream to the point."""
    from scipy.integrate import quad

    x0, y0 = r * math.cos(psi), r * math.sin(psi)
    vx, vz = math.sin(chi), math.cos(chi)

    def f(s):
        return _kinner_dphi_dz(x0 - s * vx, y0, -s * vz)

    edges = (1e-12, 1e-6, 1e-3, 0.1, 0.5, 1.0, 2.0, 5.0, 50.0)
    spans = zip(edges[:-1], edges[1:], strict=True)
    v = sum(quad(f, a, b, limit=400, epsabs=1e-11, epsrel=1e-10)[0] for a, b in spans)
    return -(v + quad(f, 50.0, np.inf, limit=400)[0])


@pytest.mark.parametrize("chi_deg", [25.0, 65.0])
def test_odd_gamma_is_the_skewed_potential_flow(chi_deg):
    """The r + m odd constant of Gamma (the pi/2 of Peters & He 1991) against the exact linear potential
    flow of a skewed actuator disc, computed independently: the elliptic loading (the (0, 1) pressure
    mode, generalised force tau_1^0 = 1/sqrt(3) per unit free stream) induces in skewed flow the axial
    inflow nu unchanged plus a first harmonic that Peters–He puts in the (1, 2) shape alone,
    L = 2 X Gamma_21^10 with X = tan(chi/2): X r pi/2 cos(psi). The exact flow has exactly that (and no
    sine part), at every radius and skew; the other odd entries of that column vanish."""
    chi = math.radians(chi_deg)
    X = math.tan(0.5 * chi)
    tau = 1.0 / math.sqrt(3.0)
    assert all(gamma(1, j, 0, 1) == 0.0 for j in (4, 6))
    psis = np.linspace(0.0, 2.0 * math.pi, 17)[:-1]
    for r in (0.2, 0.5, 0.8):
        w = np.array([_exact_skewed_inflow(r, p, chi) for p in psis])
        ph_first = 2.0 * X * gamma(1, 2, 0, 1) * tau * float(radial_shape(2, 1, np.array([r]))[0])
        assert np.mean(w) == pytest.approx(math.sqrt(1.0 - r * r), rel=1e-7)
        assert 2.0 * np.mean(w * np.cos(psis)) == pytest.approx(ph_first, rel=1e-6)
        assert 2.0 * np.mean(w * np.cos(psis)) == pytest.approx(0.5 * math.pi * X * r, rel=1e-6)
        assert abs(np.mean(w * np.sin(psis))) < 1e-9
