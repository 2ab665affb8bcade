"""Slow, obviously correct NumPy twins of the airframe kernels (vectors, matrices, np.linalg.solve).

Written from the equations in the kernels' docstrings, not from the kernels' code.
"""

from __future__ import annotations

import math

import numpy as np

from sim.conventions import quat_to_dcm


def skew(c):
    c = np.asarray(c, dtype=float)
    return np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])


def rigid_body_derivs(x, force, moment, mass, inertia, cg, g):
    """Newton–Euler about a body point O that is not the CG, solved with np.linalg.solve."""
    v = x[3:6]
    q = x[6:10]
    w = x[10:13]
    R = quat_to_dcm(q)
    grav = R.T @ np.array([0.0, 0.0, g]) * mass
    c = np.asarray(cg, dtype=float)
    F = np.asarray(force) + grav
    M = np.asarray(moment) + np.cross(c, grav)
    A = np.block([[mass * np.eye(3), -mass * skew(c)], [mass * skew(c), inertia]])
    b = np.concatenate([F - mass * np.cross(w, v) - mass * np.cross(w, np.cross(w, c)),
                        M - np.cross(w, inertia @ w) - mass * np.cross(c, np.cross(w, v))])
    acc = np.linalg.solve(A, b)
    Omega = np.array([[0, -w[0], -w[1], -w[2]], [w[0], 0, w[2], -w[1]], [w[1], -w[2], 0, w[0]],
                      [w[2], w[1], -w[0], 0]])
    out = np.zeros(13)
    out[0:3] = R @ v
    out[3:6] = acc[:3]
    out[6:10] = 0.5 * Omega @ q
    out[10:13] = acc[3:]
    return out


def isa(h, dT=0.0):
    T0, p0, L, R, g = 288.15, 101325.0, 0.0065, 287.05287, 9.80665
    if h <= 11000.0:
        T = T0 - L * h
        p = p0 * (T / T0) ** (g / (R * L))
    else:
        T11 = T0 - L * 11000.0
        p11 = p0 * (T11 / T0) ** (g / (R * L))
        T = T11
        p = p11 * math.exp(-g * (h - 11000.0) / (R * T11))
    T = T + dT
    return T, p, p / (R * T), math.sqrt(1.4 * R * T)


def fuselage_poly(coeffs, a):
    return sum(c * a**k for k, c in enumerate(coeffs))


def fuselage_loads(u, v, w, rho, F, k_wash=0.0, v_i=0.0):
    """Independent NumPy evaluation of the documented formulas."""
    w = w - k_wash * v_i
    V = math.sqrt(u * u + v * v + w * w)
    if V == 0.0:
        return np.zeros(6)
    al = math.atan2(w, u)
    be = math.asin(v / V)
    lim, dl = F.polynomial_limit, math.radians(10.0)
    q_ref = 0.5 * 1.225 * 30.48**2

    def G(row, a):
        s, c = math.sin(a), math.cos(a)
        return [F.x_coeffs[0] * c * abs(c), -q_ref * F.plan_area * 0.8 * s * abs(s),
                q_ref * F.plan_area * F.reference_length * 0.1 * s * c,
                -q_ref * F.side_area * 0.8 * s * abs(s),
                -q_ref * F.side_area * F.reference_length * 0.1 * s * c][row]

    co = [F.x_coeffs, F.z_coeffs, F.m_coeffs, F.y_coeffs, F.n_coeffs]

    def Fn(row, a):
        if abs(a) <= lim:
            return fuselage_poly(co[row], a)
        s = math.copysign(lim, a)
        hh = 1e-6
        dG = (G(row, s + hh) - G(row, s - hh)) / (2 * hh)
        dP = np.polyval(np.polyder(co[row][::-1]), s)
        t = a - s
        return G(row, a) + (fuselage_poly(co[row], s) - G(row, s) + (dP - dG) * t) * math.exp(-(t / dl) ** 2)

    share = 1.0 if abs(be) <= lim else math.cos(math.pi / 2 * (abs(be) - lim) / (math.pi / 2 - lim)) ** 2
    kl = 0.5 * rho * (u * u + w * w + share * v * v) / q_ref
    kt = 0.5 * rho * V * V / q_ref
    return np.array([kl * Fn(0, al), kt * Fn(3, be), kl * Fn(1, al), 0.0, kl * Fn(2, al), kt * Fn(4, be)])


def surface_cl_cd(alpha, a, cl_max, c_n, cd0, a_st, d):
    s, c = math.sin(alpha), math.cos(alpha)
    ae = math.atan(s / c) if c != 0 else math.copysign(math.pi / 2, s)
    x = abs(ae)
    if x <= a_st - d:
        sig = 1.0
    elif x >= a_st + d:
        sig = 0.0
    else:
        t = (x - (a_st - d)) / (2 * d)
        sig = 1.0 - (3 * t * t - 2 * t**3)
    y = a * ae / cl_max
    cl = sig * cl_max * y / (1 + y**4) ** 0.25 + (1 - sig) * c_n * s * c
    return cl, cd0 + c_n * s * s


def surface_loads(v_loc, rho, sp):
    """Loads (6,) of a surface with local air-relative velocity ``v_loc`` (body), as vectors."""
    v_loc = np.asarray(v_loc, dtype=float)
    if sp.kind == 0:
        n = np.array([0.0, 1.0, 0.0])  # span axis
        vp = v_loc - n * (n @ v_loc)
        alpha = math.atan2(vp[2], vp[0]) + sp.incidence
        e_lift_dir = np.cross(n, vp)  # (vz, 0, -vx)
    else:
        n = np.array([0.0, 0.0, 1.0])
        vp = v_loc - n * (n @ v_loc)
        alpha = -math.atan2(vp[1], vp[0]) + sp.incidence
        e_lift_dir = np.cross(n, vp)  # (-vy, vx, 0)
    V = np.linalg.norm(vp)
    if V == 0:
        return np.zeros(6), sp.incidence
    cl, cd = surface_cl_cd(alpha, sp.lift_slope, sp.cl_max, sp.c_n, sp.cd0, sp.alpha_stall, sp.stall_width)
    q = 0.5 * rho * V * V
    F = q * sp.area * (cl * e_lift_dir / V - cd * vp / V)
    return np.concatenate([F, np.cross(sp.r, F)]), alpha


def tail_rotor(theta0, lam, v_hub, rho, tp):
    vt = tp.omega * tp.radius
    mu = math.hypot(v_hub[0], v_hub[2]) / vt
    mu_z = v_hub[1] / vt
    a, s = tp.lift_slope, tp.solidity
    # the blades see kappa times the momentum inflow (empirical induced-power factor)
    ct = a * s / 2 * (theta0 * (1 / 3 + mu**2 / 2) + tp.twist * (1 + mu**2) / 4 - (mu_z + tp.kappa * lam) / 2)
    V_T = math.sqrt(mu**2 + (mu_z + lam) ** 2)
    lam_dot = tp.omega * (ct - 2 * lam * V_T) / (8 / (3 * math.pi))
    cq = ct * (mu_z + tp.kappa * lam) + s * tp.profile_drag / 8 * (1 + 3 * mu**2)
    A = math.pi * tp.radius**2
    T = rho * A * vt**2 * ct
    Q = rho * A * vt**2 * tp.radius * cq
    F = np.array([0.0, T, 0.0])
    M = np.cross(tp.r, F) + np.array([0.0, -tp.spin * Q, 0.0])
    return np.concatenate([F, M]), lam_dot, T, Q


def wake_factor(d_shaft, v_hub_shaft, v_i, R):
    lam = v_i - v_hub_shaft[2]
    if lam <= 0 or d_shaft[2] <= 0:
        return 0.0
    centre = -d_shaft[2] * np.asarray(v_hub_shaft[:2]) / lam
    d = np.linalg.norm(np.asarray(d_shaft[:2]) - centre)
    return 1.0 / (1.0 + math.exp(-(R - d) / (0.1 * R)))


def airframe_derivs(x, hub_loads, theta0_tail, wind_ned, gust_body, v_i, ap, fus_cfg):
    """The whole airframe derivative from the part twins, with vectors and matrices."""
    q = x[6:10] / np.linalg.norm(x[6:10])
    R = quat_to_dcm(q)
    w = x[10:13]
    T_, _, rho, _ = isa(ap.altitude0 - x[2], ap.dT)
    v_air = x[3:6] - R.T @ np.asarray(wind_ned) - np.asarray(gust_body)
    S = ap.body_to_shaft
    total = np.zeros(6)
    # the fuselage loads act at r_fus from the CG (the data's CG point): local air velocity, moment transfer
    f_fus = fuselage_loads(*(v_air + np.cross(w, ap.r_fus)), rho, fus_cfg, ap.fus.k_wash, v_i)
    total += np.concatenate([f_fus[:3], f_fus[3:] + np.cross(ap.r_fus, f_fus[:3])])
    F_hub = S.T @ np.asarray(hub_loads[:3])
    M_hub = S.T @ np.asarray(hub_loads[3:]) + np.cross(ap.r_hub, F_hub)
    total += np.concatenate([F_hub, M_hub])
    v_tp = v_air + np.cross(w, ap.tp.r)
    if ap.tp.k_wash > 0 and v_i > 0:
        v_hub_s = S @ (v_air + np.cross(w, ap.r_hub))
        f = wake_factor(S @ (ap.tp.r - ap.r_hub), v_hub_s, v_i, ap.mr_radius)
        v_tp = v_tp - S.T @ np.array([0.0, 0.0, ap.tp.k_wash * v_i * f])
    total += surface_loads(v_tp, rho, ap.tp)[0]
    total += surface_loads(v_air + np.cross(w, ap.fin.r), rho, ap.fin)[0]
    tr, lam_dot, _, _ = tail_rotor(theta0_tail, x[13], v_air + np.cross(w, ap.tr.r), rho, ap.tr)
    total += tr
    rb = ap.rb
    out = np.zeros(14)
    out[:13] = rigid_body_derivs(x, total[:3], total[3:], rb.mass, rb.inertia, rb.cg, rb.g)
    out[13] = lam_dot
    return out
