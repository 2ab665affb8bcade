"""The NLTM kernel against its slow, obviously correct NumPy twin (one derivative evaluation).

The twin is written independently with vector algebra: rotation matrices, ``np.cross`` for the
kinematics, the section inertia tensor and Euler's equation for the section moment, and the bending
strain energy differentiated numerically for the moderate-deflection structural terms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.rotor.aeroelastic import dynamics as dyn
from sim.rotor.aeroelastic.aero import INDICIAL_N_LAG, section_loads, section_loads_indicial
from sim.rotor.aeroelastic.inflow import pitt_peters_derivs
from sim.rotor.aeroelastic.peters_he import layout, peters_he_derivs, radial_shape, workspace_size
from sim.rotor.aeroelastic.rotor import AeroelasticRotor


def T_blade(psi):
    """Columns e_r, e_t, e_n of the blade frame in shaft axes (sim/conventions.py)."""
    return np.array(
        [[-math.cos(psi), math.sin(psi), 0.0], [math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, -1.0]]
    ).T


def strain_energy(P, q, theta_g, ei_f, ei_l, rotate_with_phi=True):
    """U = 1/2 sum w [EI_f k_zeta^2 + EI_l k_eta^2], principal axes at theta_g (+ phi)."""
    ddw = P.DDW.T @ q
    ddv = P.DDV.T @ q
    th = theta_g + (P.PHI.T @ q if rotate_with_phi else 0.0)
    c, s = np.cos(th), np.sin(th)
    kz = ddw * c - ddv * s
    ke = ddv * c + ddw * s
    return 0.5 * np.sum(P.wq * (ei_f * kz**2 + ei_l * ke**2))


def grad(f, q, h=1e-6):
    g = np.zeros_like(q)
    for i in range(q.size):
        e = np.zeros_like(q)
        e[i] = h
        g[i] = (f(q + e) - f(q - e)) / (2 * h)
    return g


def twin(P, tab, y, psi, inp, theta_ref0, opts=None):
    nb, n = P.nb, P.n
    R = P.R
    vel, om_h, acc, alp_h = inp[0:3], inp[3:6], inp[6:9], inp[9:12]
    rho, a_snd, th0, th1s, th1c, Om = inp[12:18]
    il = 2 * nb * n
    unsteady = opts is not None and opts.aero == "unsteady"
    ph = opts is not None and opts.inflow == "peters-he"
    lay = layout(opts.ph_max_harmonic, opts.ph_max_power) if ph else None
    n_in = 3 if lay is None else lay.n_states
    lam = y[il : il + n_in]
    iua = il + n_in
    tau = np.zeros(n_in)
    dy = np.zeros_like(y)
    if unsteady:
        dy[-1] = 1.0  # the clock of the fast lags (advanced exactly, not by the RK4 step)
    hub = np.zeros(6)
    hub_a = np.zeros(6)
    root = np.zeros((nb, 6))
    zhat = np.array([0.0, 0.0, 1.0])
    xhat = np.array([1.0, 0.0, 0.0])
    for b in range(nb):
        ps = psi + 2 * math.pi * b / nb
        T = T_blade(ps)
        q = y[b * n : (b + 1) * n]
        qd = y[nb * n + b * n : nb * n + (b + 1) * n]
        w_h = T.T @ om_h
        omega = w_h + Om * zhat
        alpha = T.T @ alp_h + np.cross(w_h, Om * zhat)
        a0 = T.T @ acc
        th_c = th0 + th1s * math.sin(ps) + th1c * math.cos(ps)
        thd = Om * (th1s * math.cos(ps) - th1c * math.sin(ps))
        thdd = -(Om**2) * (th1s * math.sin(ps) + th1c * math.cos(ps))
        x = P.xs
        w, v, ph = P.W.T @ q, P.V.T @ q, P.PHI.T @ q
        dw, dv = P.DW.T @ q, P.DV.T @ q
        wd, vd, phd = P.W.T @ qd, P.V.T @ qd, P.PHI.T @ qd
        Gq = np.einsum("jik,k->ji", P.G, q)  # (ns, n)
        ufs = 0.5 * Gq @ q
        ufsd = Gq @ qd
        p = np.stack((x - ufs, v, w), axis=1)
        pdot = np.stack((-ufsd, vd, wd), axis=1)
        A = a0 + np.cross(alpha, p) + np.cross(omega, np.cross(omega, p)) + 2 * np.cross(omega, pdot)
        m = P.mass[:, None]
        fI = -m * A
        theta_g = th_c + P.twist * x / R
        th_t = theta_g + ph
        # section inertia tensor in the blade frame and Euler's equation (rigid pitch acceleration)
        mI = np.zeros(x.size)
        for j in range(x.size):
            c, s = math.cos(th_t[j]), math.sin(th_t[j])
            Rs = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])  # columns x, eta, zeta
            k1sq = (P.kmsq[j] - P.dk2[j]) / 2
            k2sq = (P.kmsq[j] + P.dk2[j]) / 2
            I = Rs @ np.diag([P.mass[j] * P.kmsq[j], P.mass[j] * k1sq, P.mass[j] * k2sq]) @ Rs.T
            om_s = omega + (thd + phd[j]) * xhat
            al_s = alpha + thdd * xhat + (thd + phd[j]) * np.cross(omega, xhat)
            Mvec = -(I @ al_s + np.cross(om_s, I @ om_s))
            mI[j] = Mvec[0]
        # aerodynamics
        fa = np.zeros((x.size, 3))
        ma = np.zeros(x.size)
        for j in range(x.size):
            if P.aero[j] == 0:
                continue
            if lay is None:
                lam_loc = P.kappa * (lam[0] + x[j] / R * (lam[1] * math.sin(ps) + lam[2] * math.cos(ps)))
            else:  # Peters-He: the shapes from their closed form, trigonometry directly
                hs = zip(lay.harm, lay.is_sin, strict=True)
                trig = [math.sin(r * ps) if sn else math.cos(r * ps) for r, sn in hs]
                hj = zip(lay.harm, lay.radial, strict=True)
                shp = [float(radial_shape(int(jj), int(r), x[j] / R)) for r, jj in hj]
                lam_loc = P.kappa * float(np.sum(np.array(shp) * np.array(trig) * lam))
            Wair = T.T @ (-vel + np.array([0.0, 0.0, lam_loc * Om * R]))
            V = Wair - (np.cross(omega, p[j]) + pdot[j])
            Td = np.array([[1.0, dv[j], dw[j]], [-dv[j], 1.0, 0.0], [-dw[j], 0.0, 1.0]])
            Vd = Td @ V
            Wrot = T.T @ (-vel)
            args = (tab, rho, a_snd, P.chord[j], -Vd[1], -Vd[2], Vd[0], th_t[j], thd + phd[j] + omega[0], 0.0,
                    Om * Wrot[0])
            if unsteady:
                iz = iua + 2 * (b * x.size + j)
                ilag = iua + 2 * nb * x.size + INDICIAL_N_LAG * (b * x.size + j)
                xd = np.zeros(2)
                lag = y[ilag : ilag + INDICIAL_N_LAG]
                fx, fy, fz, mx, _, _ = section_loads_indicial(
                    *args, y[iz], y[iz + 1], lag, y[-1], xd, np.zeros(INDICIAL_N_LAG)
                )
                dy[iz : iz + 2] = xd
            else:
                fx, fy, fz, mx, _, _ = section_loads(*args)
            fa[j] = Td.T @ np.array([fx, fy, fz])
            ma[j] = mx
            if lay is not None:
                tau += P.wq[j] * fa[j][2] * np.array(shp) * np.array(trig) * lay.force_scale
        # generalised forces: virtual work of the loads minus what the FEM holds
        f_gen = fI + fa - P.mass[:, None] * Om**2 * np.stack((x, v, 0 * x), axis=1)
        m_gen = mI + ma + P.mass * P.dk2 * Om**2 * P.c2ref * ph
        dpdq = np.stack((-Gq.T, P.V, P.W), axis=2)  # (n, ns, 3)
        Q = np.einsum("j,ijk,jk->i", P.wq, dpdq, f_gen) + (P.PHI * P.wq) @ m_gen
        U = lambda qq, tg=theta_g: strain_energy(P, qq, tg, P.ei_f, P.ei_l)
        # K_el by the same quadrature: energy at the reference pitch, no phi rotation
        th_ref = theta_ref0 + P.twist * x / R
        U0 = lambda qq, tr=th_ref: strain_energy(P, qq, tr, P.ei_f, P.ei_l, rotate_with_phi=False)
        Q -= grad(U, q) - grad(U0, q)
        K = P.K_el + Om**2 * P.K_cf
        qdd = P.Minv @ (Q - P.C @ qd - K @ q)
        dy[b * n : (b + 1) * n] = qd
        dy[nb * n + b * n : nb * n + (b + 1) * n] = qdd
        # root loads: full distributed loads, incl. elastic accelerations
        pdd = np.stack((0 * x, P.V.T @ qdd, P.W.T @ qdd), axis=1)
        f_full = fI + fa - m * pdd
        m_full = mI + ma - P.mass * P.kmsq * (P.PHI.T @ qdd)
        F_b = P.wq @ f_full
        M_b = P.wq @ (np.cross(p, f_full) + np.outer(m_full, xhat))
        Fa_b = P.wq @ fa
        Ma_b = P.wq @ (np.cross(p, fa) + np.outer(ma, xhat))
        root[b, :3], root[b, 3:] = F_b, M_b
        hub[:3] += T @ F_b
        hub[3:] += T @ M_b
        hub_a[:3] += T @ Fa_b
        hub_a[3:] += T @ Ma_b
    if lay is not None:
        tau *= P.inflow_scale / (rho * Om**2 * R**4)
        out = np.zeros(n_in)
        peters_he_derivs(lam.copy(), tau, vel[0] / (Om * R), vel[1] / (Om * R), -vel[2] / (Om * R), out,
                         lay.harm, lay.n0, lay.nc, lay.ns, lay.K, lay.gamma_c, lay.gamma_s, lay.e1_c,
                         lay.e2_c,
                         lay.c2_c, lay.e1_s, lay.e2_s, lay.c2_s, lay.max_harmonic, float(lay.eq_scale[0]),
                         np.zeros(workspace_size(lay)))
        dy[il : il + n_in] = Om * out
        return dy, hub, hub_a, root
    qa = rho * math.pi * R**2 * (Om * R) ** 2 / P.inflow_scale
    out = np.zeros(3)
    pitt_peters_derivs(
        lam.copy(),
        -hub_a[2] / qa,
        hub_a[3] / (qa * R),
        hub_a[4] / (qa * R),
        vel[0] / (Om * R),
        vel[1] / (Om * R),
        -vel[2] / (Om * R),
        out,
    )
    dy[il : il + 3] = Om * out
    return dy, hub, hub_a, root


@pytest.fixture(scope="module", params=[("quasi-steady", "pitt-peters"), ("unsteady", "peters-he")],
                ids=["default", "unsteady-peters-he"])
def rotor(request):
    aero, inflow = request.param
    return AeroelasticRotor(tip_loss_B=1.0, theta_ref_deg=6.0, aero=aero, inflow=inflow)


def test_kernel_matches_numpy_twin(rotor):
    P = rotor.params
    rng = np.random.default_rng(7)
    y = np.zeros(rotor.n_states)
    nbn = P.nb * P.n
    y[:nbn] = rng.normal(size=nbn) * np.tile(P.q_limit, P.nb) * 0.02
    y[nbn : 2 * nbn] = rng.normal(size=nbn) * np.tile(P.q_limit, P.nb) * 0.2
    il = 2 * nbn
    if P.n_inflow == 3:
        y[il : il + 3] = (0.04, 0.004, 0.01)
    else:
        y[il : il + P.n_inflow] = rng.normal(size=P.n_inflow) * 0.002
        y[il] = 0.04 / math.sqrt(3.0)
    y[il + P.n_inflow :] = rng.normal(size=P.n_ua) * 2.0  # indicial states [m/s], stored inputs
    if P.n_ua:
        y[-1] = 1.3e-3  # time [s] since the fast lags were stored
    inp = np.array(
        [
            38.0,
            -3.0,
            2.5,
            0.05,
            -0.08,
            0.03,
            1.2,
            -0.7,
            -9.5,
            0.4,
            0.6,
            -0.2,
            1.1,
            335.0,
            math.radians(11.0),
            math.radians(-4.0),
            math.radians(2.0),
            43.0,
        ]
    )
    psi = 0.37
    dy = np.zeros_like(y)
    hub, hub_a = np.zeros(6), np.zeros(6)
    root, tip = np.zeros((P.nb, 6)), np.zeros((P.nb, 3))
    dyn.evaluate(P, rotor.model.table, y, psi, inp, dy, hub, hub_a, root, tip)
    opts = rotor.model.options
    dy2, hub2, hub_a2, root2 = twin(P, rotor.model.table, y, psi, inp, rotor.modes.theta0, opts)
    np.testing.assert_allclose(dy[:nbn], dy2[:nbn], rtol=1e-12)
    scale = np.max(np.abs(dy2[nbn : 2 * nbn]))
    np.testing.assert_allclose(dy[nbn : 2 * nbn], dy2[nbn : 2 * nbn], rtol=1e-6, atol=1e-7 * scale)
    np.testing.assert_allclose(dy[2 * nbn :], dy2[2 * nbn :], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(hub_a, hub_a2, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(hub, hub2, rtol=1e-6, atol=1e-3)
    np.testing.assert_allclose(root, root2, rtol=1e-6, atol=1e-3)
