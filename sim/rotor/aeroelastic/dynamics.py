r"""Nonlinear time marching (NLTM) of the elastic rotor: the compiled kernel.

What
----
Every blade ``b`` of the rotor is integrated on its own (no multi-blade reduction) in its coupled
rotating modes ``q_b`` (``n`` modes, from the rotating-beam FEM of ``structure.py``/``modes.py``):

.. math::

    M \ddot q + C \dot q + (K_{el} + \Omega^2 K_{cf}) q
        = Q(q, \dot q, \psi, \text{hub motion}, \text{controls})

together with the 3 Pitt–Peters inflow states ``lam = (lambda0, lambda_s, lambda_c)``, all in ONE state
vector ``y = [q_0 .. q_{Nb-1}, qd_0 .. qd_{Nb-1}, lam]`` advanced by classical RK4 with a fixed time step
(fixed azimuth step ``dpsi = Omega dt``). One call of :func:`advance` marches ``n_steps`` steps and writes
its outputs into preallocated arrays; it allocates only a few scratch vectors once per call, does no
I/O and returns a status code (0 = ok, 1 = a modal amplitude or inflow state left its admissible range or
became non-finite; ``status[1:4]`` = step, blade, quantity index).

Frames (sim/conventions.py): shaft axes x fwd, y right, z down; blade frame of blade b at azimuth
psi_b: x_b radial out (``e_r = (-cos psi, sin psi, 0)`` in shaft axes), y_b lead (``e_t``), z_b up
(``e_n = (0, 0, -1)``). ``v_shaft = T v_blade`` with ``T = [e_r e_t e_n]``. The rotor turns at +Omega
about z_b. Blade-frame deflections: flap w (+z_b), lag v (+y_b), elastic twist phi (nose up, +x_b).

Kinematics (exact in the rotation, moderate deflections in the beam)
----------------------------------------------------------------------
Position of the elastic axis at radius x (from the rotor centre) in the blade frame:
``p = (x - u_fs, v, w)``, with the foreshortening ``u_fs(x) = 1/2 int_e^x (w'^2 + v'^2) dxi`` (no axial
elasticity), i.e. ``u_fs = 1/2 q^T G(x) q`` with ``G_ij(x) = int_e^x (w_i' w_j' + v_i' v_j') dxi``.
Velocity relative to the blade frame ``pdot = (-q^T G qd, v_dot, w_dot)``. The blade frame turns with
``omega = T^T omega_hub + Omega z_b`` and
``alpha = T^T alpha_hub + (T^T omega_hub) x Omega z_b + Omega_dot z_b``.
Absolute acceleration minus gravity of a section (hub specific force ``a0 = T^T acc``):

.. math::  A = a_0 + \alpha \times p + \omega \times (\omega \times p) + 2\,\omega \times \dot p + \ddot p

(Johnson, *Rotorcraft Aeromechanics*, ch. 16; Hodges & Dowell, NASA TN D-7818, 1974). This contains
the Coriolis flap–lag coupling through the foreshortening (radial force ``2 m Omega v_dot`` acting on
``delta u``, lag force ``2 m Omega u_fs_dot``), the centrifugal loads, and all hub-motion terms
(translation, rotation, angular acceleration, gravity).

Section inertial moment about x_b of a thin section (mass radii of gyration ``k_m1`` about the chord,
``k_m2`` normal to it, ``k_m^2 = k_m1^2 + k_m2^2``, mass axis on the elastic axis), total pitch
``theta_t = theta + phi``, ``c = cos theta_t``, ``s = sin theta_t``:

.. math::  m_I = -m k_m^2 (\ddot\theta_t + \alpha_x)
           - m (k_{m2}^2 - k_{m1}^2) (\omega_y c + \omega_z s)(\omega_z c - \omega_y s)

whose ``omega = Omega z_b`` part is the propeller ("tennis racket") moment
``-1/2 Omega^2 m (k_m2^2 - k_m1^2) sin 2 theta_t`` coupling pitch with the rotation (pitch–flap–lag
inertial coupling enters through the hub-rate components omega_x, omega_y and through theta_t).
Bending rotary inertia and chordwise mass offsets are neglected (mass axis = elastic axis for the Bo-105
equivalent blade).

No double counting
------------------
The generalised forces are the virtual work of the distributed loads,
``Q_i = int [f_x du/dq_i + f_y v_i + f_z w_i + m_x phi_i] dx`` with ``du/dq_i = -(G q)_i``, evaluated by
Gauss quadrature. The parts of the inertial loads that the FEM already holds are removed:

- ``-m p_ddot`` (linear in q_ddot) is ``-M q_ddot``;
- the nominal centrifugal force ``m Omega^2 (x, v, 0)``: its radial part acting on ``delta u`` is the
  centrifugal stiffening ``int T du'...`` and its lag part is the lag softening, both in ``Omega^2 K_cf``;
  the load used in Q is therefore ``f_I + (-m Omega^2 x, -m Omega^2 v, 0)`` (the higher-order
  ``-m Omega^2 u_fs`` radial part stays);
- the linear propeller moment of the FEM (``-Omega^2 m dk^2 cos 2 theta_ref phi`` at the reference pitch
  ``theta_ref(x)`` of the modes) is added back, so the full nonlinear ``sin 2 theta_t`` moment acts;
- ``-m k_m^2 phi_ddot`` is in M.

Structural nonlinearity (moderate deflections, Hodges & Dowell 1974 Eq. 43 bending terms): the bending
stiffnesses act in the principal axes rotated by the total pitch ``theta_t = theta + phi``. With the
curvatures in the blade frame (w'', v'') the principal curvatures are ``k_zeta = w'' c - v'' s``
(flatwise) and ``k_eta = v'' c + w'' s`` (edgewise), the bending moments ``M_zeta = EI_flap k_zeta``,
``M_eta = EI_lag k_eta`` and

.. math::  \partial U / \partial q_i = \int (M_\zeta c + M_\eta s) w_i'' + (M_\eta c - M_\zeta s) v_i''
           + (EI_{lag} - EI_{flap}) k_\zeta k_\eta \phi_i \, dx

The FEM's ``K_el`` is this, linearised at ``theta_ref(x)`` with ``phi = 0``; the kernel adds
``-(dU/dq - K_el^{quad} q)``, both terms by the same quadrature, so it vanishes exactly when
``theta_t = theta_ref``.

Aerodynamics
------------
At every aerodynamic station (root cut-out to the tip) the air velocity relative to the section in the
blade frame is ``V = T^T(-vel_hub + lambda Omega R z_shaft) - (omega x p + pdot)`` with the Pitt–Peters
induced velocity ``lambda(r, psi) = lambda0 + r/R (lambda_s sin psi + lambda_c cos psi)`` (down). It is
resolved in the deformed section axes (flap and lag slopes, small-slope rotation
``x' = x + v' y + w' z`` ...) to give ``ut = -V_y'``, ``up = -V_z'``, ``ur = V_x'`` for
``aero.section_loads`` with the total pitch ``theta_t``; its loads come back to the blade frame by the
transposed rotation. Greenberg quasi-steady terms get the pitch rate ``theta_dot + phi_dot + omega_x``, the
pulsating free stream ``ut_dot = Omega W_x`` of the rigid rotation through the hub wind, and
``up_dot = 0`` (the apparent-mass term of the elastic plunge acceleration, about 1 % of the blade mass,
is neglected). Tip loss (Johnson, *Helicopter Theory*, sec. 2.6.1): no circulatory lift outboard of
``B R`` (drag and moment kept), B = 0.97 by default (``ModelOptions.tip_loss_B``; 1 disables it).

Hub loads (force summation, Bhat & Ganguli Eq. 12 with zero precone)
--------------------------------------------------------------------
Root loads of blade b on the hub, at the hub centre, in its blade frame:
``F_b = int f dx``, ``M_b = int (p x f + m_x x_b) dx`` with the complete distributed loads (aerodynamic
plus inertial including ``-m p_ddot``); in shaft axes ``T F_b``, ``T M_b``; the hub loads on the airframe
are their sum over the blades. The aerodynamic part alone drives the inflow: ``C_T = -Z_a/(rho pi R^2
(Omega R)^2)``, ``C_L = L_a/(rho pi R^3 (Omega R)^2)``, ``C_M = M_a/(rho pi R^3 (Omega R)^2)``.

Periodic "settling" force (trim only)
-------------------------------------
With ``settle > 0`` the kernel adds ``-settle * c_i (qd_i(t) - qd_i(t - T))`` (T = one revolution) to
every modal equation: a delayed feedback that damps transients at frequencies that are not multiples of
Omega (the lightly damped lag modes) and vanishes identically on a periodic solution, so the converged
periodic state is that of the unmodified equations. Only valid at constant Omega with an integer number
of steps per revolution; ``settle = 0`` in all ordinary runs.

Options (``ModelOptions.aero``, ``ModelOptions.inflow``; the defaults are the model above)
-------------------------------------------------------------------------------------------
- ``aero_model = AERO_UNSTEADY``: the attached-flow indicial model of Leishman and Beddoes with
  compressibility, ``aero.section_loads_indicial``: per blade and station two circulatory lag states
  (their equations in the same RK4 step) and the INDICIAL_N_LAG stored fast lags, advanced exactly
  (``aero.lag_update``) and committed once per step after its first stage, followed by one scalar
  ``tau``, the time since they were committed (d tau/dt = 1 in the RK4 step; ``tau < 0`` starts them in
  equilibrium); ``n_ua = (2 + INDICIAL_N_LAG) nb n_st + 1``. Its aerodynamic pitching moment (circulatory,
  pitch-rate and non-circulatory) is the section moment ``m_x`` of the torsion loading.
- ``inflow_model = INFLOW_PETERS_HE``: the ``n_inflow`` Peters–He states (``peters_he.py``) replace the
  three Pitt–Peters states; the blades see ``kappa`` times the Peters–He inflow, driven by the
  generalised forces of the aerodynamic lift along the shaft (on the effective disc of radius B R, as
  Pitt–Peters); ``out_lam`` then holds the Pitt–Peters-equivalent (lambda0, lambda_s, lambda_c) of the
  lowest shapes.
State layout: ``y = [q, qd, inflow (n_inflow), indicial states (n_ua)]``.

Input row layout (``inputs[k]``, held at the step boundaries, linear in between):
``[vel(3), omega_hub(3), acc(3), alpha_hub(3), rho, a, theta0, theta1s, theta1c, Omega]`` in shaft
axes, SI.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit
from sim.rotor.aeroelastic.aero import INDICIAL_N_LAG, section_loads, section_loads_indicial
from sim.rotor.aeroelastic.airfoil import airfoil_coeffs
from sim.rotor.aeroelastic.inflow import pitt_peters_derivs
from sim.rotor.aeroelastic.peters_he import peters_he_derivs

__all__ = [
    "KernelParams",
    "N_INPUT",
    "IN_VEL",
    "IN_OMEGA_HUB",
    "IN_ACC",
    "IN_ALPHA_HUB",
    "IN_RHO",
    "IN_A",
    "IN_THETA0",
    "IN_THETA1S",
    "IN_THETA1C",
    "IN_OMEGA",
    "STATUS_OK",
    "STATUS_DIVERGED",
    "rotor_rhs",
    "advance",
    "evaluate",
    "AERO_QUASI_STEADY",
    "AERO_UNSTEADY",
    "INFLOW_PITT_PETERS",
    "INFLOW_PETERS_HE",
    "workspace_size",
]

AERO_QUASI_STEADY = 0
AERO_UNSTEADY = 1
INFLOW_PITT_PETERS = 0
INFLOW_PETERS_HE = 1

N_INPUT = 18
IN_VEL, IN_OMEGA_HUB, IN_ACC, IN_ALPHA_HUB = 0, 3, 6, 9
IN_RHO, IN_A, IN_THETA0, IN_THETA1S, IN_THETA1C, IN_OMEGA = 12, 13, 14, 15, 16, 17

STATUS_OK = 0
STATUS_DIVERGED = 1

TWO_PI = 2.0 * math.pi


class KernelParams(NamedTuple):
    """Everything the kernel needs about the rotor, as float64 arrays and scalars (SI, radians).

    Stations ``j`` (Gauss points of the structural/inertial quadrature, clamp to tip; those beyond the
    root cut-out also carry aerodynamics):
    ``xs`` radius from the rotor centre [m], ``wq`` quadrature weight [m], ``aero`` 1.0 where aerodynamic,
    ``lift_factor`` 1.0, or 0.0 outboard of the tip-loss radius B R (drag only),
    ``mass`` [kg/m], ``kmsq`` = k_m^2, ``dk2`` = k_m2^2 - k_m1^2 [m^2], ``chord`` [m], ``ei_f``, ``ei_l``
    principal bending stiffnesses [N m^2], ``ei_ww``, ``ei_wv``, ``ei_vv`` the stiffnesses of K_el at
    the reference pitch, ``c2ref`` = cos 2 theta_ref.
    Mode shapes at the stations (n_modes, n_st): ``W, DW, DDW, V, DV, DDV, PHI``; ``G`` (n_st, n, n)
    foreshortening matrices; tip shapes ``W_tip, V_tip, PHI_tip`` (n,).
    Modal matrices (n, n): ``Minv`` (inverse modal mass), ``K_el``, ``K_cf`` (per Omega^2), ``C``.
    ``q_limit`` (n,) divergence threshold per mode; ``settle_c`` (n,) settling-force coefficients
    [1/s]. Scalars: ``nb`` blades, ``R`` radius [m], ``twist`` [rad] (theta = theta0 + twist x/R),
    ``inflow_scale`` = 1/B^2: the inflow is driven by the load coefficients on the effective disc of
    radius B R (tip loss, 1 without); ``kappa``: empirical induced-power factor, the blades see kappa
    times the Pitt-Peters inflow (1: ideal momentum theory).
    """

    nb: int
    n: int
    R: float
    twist: float
    inflow_scale: float
    kappa: float
    xs: np.ndarray
    wq: np.ndarray
    aero: np.ndarray
    lift_factor: np.ndarray
    mass: np.ndarray
    kmsq: np.ndarray
    dk2: np.ndarray
    chord: np.ndarray
    ei_f: np.ndarray
    ei_l: np.ndarray
    ei_ww: np.ndarray
    ei_wv: np.ndarray
    ei_vv: np.ndarray
    c2ref: np.ndarray
    W: np.ndarray
    DW: np.ndarray
    DDW: np.ndarray
    V: np.ndarray
    DV: np.ndarray
    DDV: np.ndarray
    PHI: np.ndarray
    G: np.ndarray
    W_tip: np.ndarray
    V_tip: np.ndarray
    PHI_tip: np.ndarray
    Minv: np.ndarray
    K_el: np.ndarray
    K_cf: np.ndarray
    C: np.ndarray
    q_limit: np.ndarray
    settle_c: np.ndarray
    # --- model options (unsteady aerodynamics, Peters-He inflow; module docstring "Options") ---
    aero_model: int
    inflow_model: int
    n_inflow: int
    n_ua: int
    ph_harm: np.ndarray
    ph_n0: int
    ph_nc: int
    ph_ns: int
    ph_K: np.ndarray
    ph_gamma_c: np.ndarray
    ph_gamma_s: np.ndarray
    ph_e1_c: np.ndarray
    ph_e2_c: np.ndarray
    ph_c2_c: np.ndarray
    ph_e1_s: np.ndarray
    ph_e2_s: np.ndarray
    ph_c2_s: np.ndarray
    ph_max_harmonic: int
    ph_phi: np.ndarray
    ph_force: np.ndarray
    ph_eq_index: np.ndarray
    ph_eq_scale: np.ndarray


@njit
def rotor_rhs(
    P, tab, y, psi, inp, slope, settle, qd_ref, want, dy, Q, Gq, fst, lamv, lamd, hub, hub_aero, root, tip, wk
):
    """Time derivative ``dy`` of the rotor state ``y`` at azimuth ``psi`` (blade 0) [rad] for the input
    row ``inp`` (and its time derivative ``slope``). With ``want`` true it also writes the hub loads on
    the airframe ``hub`` (6,), their aerodynamic part ``hub_aero`` (6,), the root loads of each blade in
    its blade frame ``root`` (nb, 6) and the tip deflections ``tip`` (nb, 3: flap w [m], lag v [m],
    twist phi [rad]). The aerodynamic hub loads ``hub_aero`` are always computed (they drive the inflow).
    ``Q``, ``Gq`` (n,), ``fst`` (n_st, 7), ``lamv``, ``lamd`` (3,) and ``wk`` (:func:`workspace_size`)
    are scratch. See the module docstring."""
    nb = P.nb
    n = P.n
    ns = P.xs.shape[0]
    R = P.R
    vx = inp[0]
    vy = inp[1]
    vz = inp[2]
    Om = inp[IN_OMEGA]
    Omd = slope[IN_OMEGA]
    Om2 = Om * Om
    OR = Om * R
    rho = inp[IN_RHO]
    asound = inp[IN_A]
    th0 = inp[IN_THETA0]
    th1s = inp[IN_THETA1S]
    th1c = inp[IN_THETA1C]
    il = 2 * nb * n
    lam0 = y[il]
    lams = y[il + 1]
    lamc = y[il + 2]
    for k in range(6):
        hub[k] = 0.0
        hub_aero[k] = 0.0
    # options: scratch layout of wk = [Peters-He solver | tau (n_in) | cos, sin r psi (2 (M+1)) | xdot (2)
    # | Peters-He derivatives (n_in) | committed fast lags (unsteady)]
    use_ph = P.inflow_model == INFLOW_PETERS_HE
    ua = P.aero_model == AERO_UNSTEADY
    n_in = P.n_inflow
    iua = il + n_in
    mh = P.ph_max_harmonic
    o_tau = _ph_workspace(P)
    o_trig = o_tau + n_in
    o_xd = o_trig + 2 * (mh + 1)
    o_lag = o_xd + 2 + n_in  # committed fast lags (unsteady), after the Peters-He derivatives
    ilag = iua + 2 * nb * ns
    tau_ua = y[ilag + INDICIAL_N_LAG * nb * ns] if ua else 0.0
    if use_ph:
        for k in range(n_in):
            wk[o_tau + k] = 0.0
    if ua:  # the fast lags are not RK4 states; tau is the time since they were committed
        nlag = INDICIAL_N_LAG * nb * ns
        for k in range(nlag):
            dy[ilag + k] = 0.0
        dy[ilag + nlag] = 1.0
    for b in range(nb):
        ps = psi + TWO_PI * b / nb
        cp = math.cos(ps)
        sp = math.sin(ps)
        # shaft -> blade: T^T u = (-cp u0 + sp u1, sp u0 + cp u1, -u2)
        o0 = inp[IN_OMEGA_HUB]
        o1 = inp[IN_OMEGA_HUB + 1]
        o2 = inp[IN_OMEGA_HUB + 2]
        ohx = -cp * o0 + sp * o1
        ohy = sp * o0 + cp * o1
        ohz = -o2
        a0_ = inp[IN_ALPHA_HUB]
        a1_ = inp[IN_ALPHA_HUB + 1]
        a2_ = inp[IN_ALPHA_HUB + 2]
        alx = -cp * a0_ + sp * a1_ + Om * ohy
        aly = sp * a0_ + cp * a1_ - Om * ohx
        alz = -a2_ + Omd
        g0 = inp[IN_ACC]
        g1 = inp[IN_ACC + 1]
        g2 = inp[IN_ACC + 2]
        a0x = -cp * g0 + sp * g1
        a0y = sp * g0 + cp * g1
        a0z = -g2
        wx = ohx
        wy = ohy
        wz = ohz + Om
        # wind (air relative to the hub, without induced velocity) in the blade frame
        Wx = cp * vx - sp * vy
        Wy = -sp * vx - cp * vy
        Wz = vz
        # root pitch and its rates (controls held linear within the step)
        th_c = th0 + th1s * sp + th1c * cp
        thd = (
            slope[IN_THETA0] + slope[IN_THETA1S] * sp + slope[IN_THETA1C] * cp + Om * (th1s * cp - th1c * sp)
        )
        thdd = -Om2 * (th1s * sp + th1c * cp)
        iq = b * n
        iqd = nb * n + b * n
        for i in range(n):
            Q[i] = 0.0
        if use_ph:  # cos(r psi_b), sin(r psi_b), r = 0..M
            wk[o_trig] = 1.0
            wk[o_trig + mh + 1] = 0.0
            for r in range(1, mh + 1):
                c0 = wk[o_trig + r - 1]
                s0 = wk[o_trig + mh + r]
                wk[o_trig + r] = c0 * cp - s0 * sp
                wk[o_trig + mh + 1 + r] = s0 * cp + c0 * sp
        fax_s = 0.0
        fay_s = 0.0
        faz_s = 0.0
        max_s = 0.0
        may_s = 0.0
        maz_s = 0.0
        for j in range(ns):
            x = P.xs[j]
            wq = P.wq[j]
            w = 0.0
            dw = 0.0
            ddw = 0.0
            v = 0.0
            dv = 0.0
            ddv = 0.0
            ph = 0.0
            wd = 0.0
            vd = 0.0
            phd = 0.0
            for i in range(n):
                qi = y[iq + i]
                qdi = y[iqd + i]
                w += P.W[i, j] * qi
                dw += P.DW[i, j] * qi
                ddw += P.DDW[i, j] * qi
                v += P.V[i, j] * qi
                dv += P.DV[i, j] * qi
                ddv += P.DDV[i, j] * qi
                ph += P.PHI[i, j] * qi
                wd += P.W[i, j] * qdi
                vd += P.V[i, j] * qdi
                phd += P.PHI[i, j] * qdi
            ufs = 0.0
            ufsd = 0.0
            for i in range(n):
                s_ = 0.0
                for k in range(n):
                    s_ += P.G[j, i, k] * y[iq + k]
                Gq[i] = s_
                ufs += 0.5 * y[iq + i] * s_
                ufsd += y[iqd + i] * s_
            px = x - ufs
            py = v
            pz = w
            vrx = -ufsd
            vry = vd
            vrz = wd
            # omega x p, omega x (omega x p), alpha x p, 2 omega x pdot
            oxpx = wy * pz - wz * py
            oxpy = wz * px - wx * pz
            oxpz = wx * py - wy * px
            cx = wy * oxpz - wz * oxpy
            cy = wz * oxpx - wx * oxpz
            cz = wx * oxpy - wy * oxpx
            ax_ = aly * pz - alz * py
            ay_ = alz * px - alx * pz
            az_ = alx * py - aly * px
            kx = 2.0 * (wy * vrz - wz * vry)
            ky = 2.0 * (wz * vrx - wx * vrz)
            kz = 2.0 * (wx * vry - wy * vrx)
            m = P.mass[j]
            fIx = -m * (a0x + ax_ + cx + kx)
            fIy = -m * (a0y + ay_ + cy + ky)
            fIz = -m * (a0z + az_ + cz + kz)
            tht = th_c + P.twist * x / R + ph
            c = math.cos(tht)
            s = math.sin(tht)
            mI = -m * P.kmsq[j] * (thdd + alx) - m * P.dk2[j] * ((wy * c + wz * s) * (wz * c - wy * s))
            # generalised-force loads: remove what Omega^2 K_cf already holds
            Fx = fIx - m * Om2 * x
            Fy = fIy - m * Om2 * v
            Fz = fIz
            Mx = mI + m * P.dk2[j] * Om2 * P.c2ref[j] * ph
            fax = 0.0
            fay = 0.0
            faz = 0.0
            mxa = 0.0
            if P.aero[j] > 0.0:
                if use_ph:
                    lsum = 0.0
                    for k in range(n_in):
                        r = P.ph_harm[k]
                        tr = wk[o_trig + mh + 1 + r] if k >= P.ph_nc else wk[o_trig + r]
                        lsum += P.ph_phi[k, j] * tr * y[il + k]
                    lam_loc = P.kappa * lsum
                else:
                    lam_loc = P.kappa * (lam0 + (x / R) * (lams * sp + lamc * cp))
                Vx = Wx - (oxpx + vrx)
                Vy = Wy - (oxpy + vry)
                Vz = Wz - lam_loc * OR - (oxpz + vrz)
                Vxd = Vx + dv * Vy + dw * Vz
                Vyd = Vy - dv * Vx
                Vzd = Vz - dw * Vx
                if ua:
                    iz = iua + 2 * (b * ns + j)
                    jl = INDICIAL_N_LAG * (b * ns + j)
                    fx_, fy_, fz_, mx_, al_, ma_ = section_loads_indicial(
                        tab, rho, asound, P.chord[j], -Vyd, -Vzd, Vxd, tht, thd + phd + wx, 0.0, Om * Wx,
                        y[iz], y[iz + 1], y[ilag + jl : ilag + jl + INDICIAL_N_LAG], tau_ua,
                        wk[o_xd : o_xd + 2], wk[o_lag + jl : o_lag + jl + INDICIAL_N_LAG],
                    )
                    dy[iz] = wk[o_xd]
                    dy[iz + 1] = wk[o_xd + 1]
                else:
                    fx_, fy_, fz_, mx_, al_, ma_ = section_loads(
                        tab, rho, asound, P.chord[j], -Vyd, -Vzd, Vxd, tht, thd + phd + wx, 0.0, Om * Wx
                    )
                if P.lift_factor[j] < 1.0:
                    # tip loss: remove (part of) the circulatory lift, keep drag and moment
                    ut_ = -Vyd
                    up_ = -Vzd
                    vv = math.sqrt(ut_ * ut_ + up_ * up_)
                    if vv > 1e-9:
                        cl_, cd_, cm_ = airfoil_coeffs(tab, al_, ma_)
                        lift = (1.0 - P.lift_factor[j]) * 0.5 * rho * vv * vv * P.chord[j] * cl_
                        fy_ -= lift * (-up_) / vv
                        fz_ -= lift * ut_ / vv
                fax = fx_ - dv * fy_ - dw * fz_
                fay = fy_ + dv * fx_
                faz = fz_ + dw * fx_
                mxa = mx_
                Fx += fax
                Fy += fay
                Fz += faz
                Mx += mxa
                fax_s += wq * fax
                fay_s += wq * fay
                faz_s += wq * faz
                max_s += wq * (py * faz - pz * fay + mxa)
                may_s += wq * (pz * fax - px * faz)
                maz_s += wq * (px * fay - py * fax)
                if use_ph:  # Peters-He generalised forces: lift along the shaft (up) times the shapes
                    for k in range(n_in):
                        r = P.ph_harm[k]
                        tr = wk[o_trig + mh + 1 + r] if k >= P.ph_nc else wk[o_trig + r]
                        wk[o_tau + k] += wq * faz * P.ph_force[k, j] * tr
            elif ua:
                iz = iua + 2 * (b * ns + j)
                dy[iz] = 0.0
                dy[iz + 1] = 0.0
                jl = INDICIAL_N_LAG * (b * ns + j)
                for i in range(INDICIAL_N_LAG):
                    wk[o_lag + jl + i] = y[ilag + jl + i]
            # moderate-deflection bending in the principal axes rotated by theta_t, minus K_el part
            kze = ddw * c - ddv * s
            ket = ddv * c + ddw * s
            Mze = P.ei_f[j] * kze
            Met = P.ei_l[j] * ket
            gw = Mze * c + Met * s - (P.ei_ww[j] * ddw + P.ei_wv[j] * ddv)
            gv = Met * c - Mze * s - (P.ei_wv[j] * ddw + P.ei_vv[j] * ddv)
            gp = (P.ei_l[j] - P.ei_f[j]) * kze * ket
            for i in range(n):
                Q[i] += wq * (
                    -Fx * Gq[i]
                    + Fy * P.V[i, j]
                    + Fz * P.W[i, j]
                    + Mx * P.PHI[i, j]
                    - gw * P.DDW[i, j]
                    - gv * P.DDV[i, j]
                    - gp * P.PHI[i, j]
                )
            if want:
                fst[j, 0] = fIx + fax
                fst[j, 1] = fIy + fay
                fst[j, 2] = fIz + faz
                fst[j, 3] = mI + mxa
                fst[j, 4] = px
                fst[j, 5] = py
                fst[j, 6] = pz
        # modal accelerations
        for i in range(n):
            r_ = Q[i]
            for k in range(n):
                r_ -= P.C[i, k] * y[iqd + k] + (P.K_el[i, k] + Om2 * P.K_cf[i, k]) * y[iq + k]
            if settle > 0.0:
                r_ -= settle * P.settle_c[i] * (y[iqd + i] - qd_ref[iq + i])
            Gq[i] = r_
        for i in range(n):
            acc = 0.0
            for k in range(n):
                acc += P.Minv[i, k] * Gq[k]
            dy[iq + i] = y[iqd + i]
            dy[iqd + i] = acc
        if want:
            Fbx = 0.0
            Fby = 0.0
            Fbz = 0.0
            Mbx = 0.0
            Mby = 0.0
            Mbz = 0.0
            for j in range(ns):
                wdd = 0.0
                vdd = 0.0
                pdd = 0.0
                for i in range(n):
                    a_ = dy[iqd + i]
                    wdd += P.W[i, j] * a_
                    vdd += P.V[i, j] * a_
                    pdd += P.PHI[i, j] * a_
                m = P.mass[j]
                fx = fst[j, 0]
                fy = fst[j, 1] - m * vdd
                fz = fst[j, 2] - m * wdd
                mx = fst[j, 3] - m * P.kmsq[j] * pdd
                px = fst[j, 4]
                py = fst[j, 5]
                pz = fst[j, 6]
                wq = P.wq[j]
                Fbx += wq * fx
                Fby += wq * fy
                Fbz += wq * fz
                Mbx += wq * (py * fz - pz * fy + mx)
                Mby += wq * (pz * fx - px * fz)
                Mbz += wq * (px * fy - py * fx)
            root[b, 0] = Fbx
            root[b, 1] = Fby
            root[b, 2] = Fbz
            root[b, 3] = Mbx
            root[b, 4] = Mby
            root[b, 5] = Mbz
            # blade -> shaft: T u = (-cp u0 + sp u1, sp u0 + cp u1, -u2)
            hub[0] += -cp * Fbx + sp * Fby
            hub[1] += sp * Fbx + cp * Fby
            hub[2] += -Fbz
            hub[3] += -cp * Mbx + sp * Mby
            hub[4] += sp * Mbx + cp * Mby
            hub[5] += -Mbz
            tw = 0.0
            tv = 0.0
            tp = 0.0
            for i in range(n):
                tw += P.W_tip[i] * y[iq + i]
                tv += P.V_tip[i] * y[iq + i]
                tp += P.PHI_tip[i] * y[iq + i]
            tip[b, 0] = tw
            tip[b, 1] = tv
            tip[b, 2] = tp
        hub_aero[0] += -cp * fax_s + sp * fay_s
        hub_aero[1] += sp * fax_s + cp * fay_s
        hub_aero[2] += -faz_s
        hub_aero[3] += -cp * max_s + sp * may_s
        hub_aero[4] += sp * max_s + cp * may_s
        hub_aero[5] += -maz_s
    if use_ph:
        # Peters-He: tau / (rho Omega^2 R^4) on the effective disc (tip loss), d/d(Omega t) -> d/dt
        fs = P.inflow_scale / (rho * Om2 * R * R * R * R)
        for k in range(n_in):
            wk[o_tau + k] *= fs
        o_d = o_xd + 2
        peters_he_derivs(
            y[il : il + n_in], wk[o_tau : o_tau + n_in], vx / OR, vy / OR, -vz / OR, wk[o_d : o_d + n_in],
            P.ph_harm, P.ph_n0, P.ph_nc, P.ph_ns, P.ph_K, P.ph_gamma_c, P.ph_gamma_s, P.ph_e1_c, P.ph_e2_c,
            P.ph_c2_c, P.ph_e1_s, P.ph_e2_s, P.ph_c2_s, mh, P.ph_eq_scale[0], wk[:o_tau],
        )
        for k in range(n_in):
            dy[il + k] = Om * wk[o_d + k]
        return 0
    # inflow: Pitt-Peters driven by the aerodynamic hub loads only (non-dimensional time Omega t)
    qa = rho * math.pi * R * R * OR * OR / P.inflow_scale
    ct = -hub_aero[2] / qa
    cl = hub_aero[3] / (qa * R)
    cm = hub_aero[4] / (qa * R)
    for k in range(3):
        lamv[k] = y[il + k]
    pitt_peters_derivs(lamv, ct, cl, cm, vx / OR, vy / OR, -vz / OR, lamd)
    for k in range(3):
        dy[il + k] = Om * lamd[k]
    return 0


@njit
def _ph_workspace(P):
    """Length of the Peters-He solver's part of the scratch (0 without Peters-He)."""
    if P.inflow_model != INFLOW_PETERS_HE:
        return 0
    nn = P.ph_nc + P.ph_ns
    return P.ph_nc * P.ph_nc + 4 * nn + 2 * P.ph_max_harmonic + 2


@njit
def workspace_size(P):
    """Length of the scratch array ``wk`` of :func:`rotor_rhs`."""
    n_lag = INDICIAL_N_LAG * P.nb * P.xs.shape[0] if P.aero_model == AERO_UNSTEADY else 0
    return _ph_workspace(P) + 2 * P.n_inflow + 2 * (P.ph_max_harmonic + 1) + 2 + n_lag


@njit
def _commit_lags(P, y, wk):
    """Unsteady aerodynamics: store the fast lags that the last :func:`rotor_rhs` call at ``y`` brought to
    its instant, and restart their clock ``tau``."""
    if P.aero_model != AERO_UNSTEADY:
        return
    ns = P.xs.shape[0]
    ilag = 2 * P.nb * P.n + P.n_inflow + 2 * P.nb * ns
    o_lag = _ph_workspace(P) + P.n_inflow + 2 * (P.ph_max_harmonic + 1) + 2 + P.n_inflow
    nlag = INDICIAL_N_LAG * P.nb * ns
    for k in range(nlag):
        y[ilag + k] = wk[o_lag + k]
    y[ilag + nlag] = 0.0


@njit
def evaluate(P, tab, y, psi, inp, dy, hub, hub_aero, root, tip):
    """One evaluation of the derivative and all loads at (y, psi, inp) with constant inputs (no
    settling force): for tests and the Python side."""
    n = P.n
    ns = P.xs.shape[0]
    slope = np.zeros(N_INPUT)
    qd_ref = np.zeros(2 * P.nb * n)
    Q = np.zeros(n)
    Gq = np.zeros(n)
    fst = np.zeros((ns, 7))
    lamv = np.zeros(3)
    lamd = np.zeros(3)
    wk = np.zeros(workspace_size(P))
    rotor_rhs(
        P, tab, y, psi, inp, slope, 0.0, qd_ref, True, dy, Q, Gq, fst, lamv, lamd, hub, hub_aero, root, tip,
        wk,
    )
    return 0


@njit
def _check(P, y, status, k):
    """Divergence check after step k: non-finite or out-of-range modal amplitude or inflow state."""
    nb = P.nb
    n = P.n
    for b in range(nb):
        for i in range(n):
            q = y[b * n + i]
            qd = y[nb * n + b * n + i]
            if not (abs(q) <= P.q_limit[i]) or not math.isfinite(qd):
                status[0] = STATUS_DIVERGED
                status[1] = k
                status[2] = b
                status[3] = i
                return True
    il = 2 * nb * n
    for i in range(P.n_inflow):
        if not (abs(y[il + i]) <= 2.0):
            status[0] = STATUS_DIVERGED
            status[1] = k
            status[2] = -1
            status[3] = i
            return True
    return False


@njit
def advance(
    P,
    tab,
    y,
    clock,
    inputs,
    n_steps,
    dt,
    settle,
    hist,
    hist_info,
    out_t,
    out_psi,
    out_hub,
    out_hub_aero,
    out_root,
    out_tip,
    out_lam,
    out_y,
    status,
):
    """March the rotor ``n_steps`` RK4 steps of ``dt`` [s] in place.

    ``y`` state (2 nb n + 3,), updated; ``clock`` = [t, psi] [s, rad] (azimuth of blade 0), updated;
    ``inputs`` (1, N_INPUT) constant or (n_steps + 1, N_INPUT) at the step boundaries (linear within a
    step). ``settle`` >= 0: gain of the periodic settling force (0 in ordinary runs); ``hist``
    (n_rev + 1, nb n) ring buffer of qd one revolution back and ``hist_info`` = [position, count]
    (int64, updated), with n_rev steps per revolution.
    Outputs, row k = the state after step k: ``out_t``, ``out_psi`` (n_steps,), ``out_hub``,
    ``out_hub_aero`` (n_steps, 6) hub loads on the airframe (total and aerodynamic part), ``out_root``
    (n_steps, nb, 6) blade-frame root loads, ``out_tip`` (n_steps, nb, 3), ``out_lam`` (n_steps, 3)
    inflow states, ``out_y`` (n_steps, ny) or
    (0, ny) not to store states. ``status`` (4,) int64: [code, step, blade (-1: inflow), index].
    Returns the number of steps completed.
    """
    nb = P.nb
    n = P.n
    ns = P.xs.shape[0]
    ny = y.shape[0]
    nbn = nb * n
    k1 = np.zeros(ny)
    k2 = np.zeros(ny)
    k3 = np.zeros(ny)
    k4 = np.zeros(ny)
    yt = np.zeros(ny)
    Q = np.zeros(n)
    Gq = np.zeros(n)
    fst = np.zeros((ns, 7))
    lamv = np.zeros(3)
    lamd = np.zeros(3)
    hub = np.zeros(6)
    hub_a = np.zeros(6)
    inp = np.zeros(N_INPUT)
    slope = np.zeros(N_INPUT)
    ref0 = np.zeros(2 * nbn)
    ref1 = np.zeros(2 * nbn)
    refm = np.zeros(2 * nbn)
    wk = np.zeros(workspace_size(P))
    n_rows = inputs.shape[0]
    n_hist = hist.shape[0]
    store_y = out_y.shape[0] > 0
    status[0] = STATUS_OK
    use_settle = settle > 0.0 and n_hist > 1
    if use_settle and hist_info[1] == 0:
        for i in range(nbn):
            hist[hist_info[0], i] = y[nbn + i]
        hist_info[0] = (hist_info[0] + 1) % n_hist
        hist_info[1] = 1
    for k in range(n_steps):
        r0 = 0 if n_rows == 1 else k
        r1 = 0 if n_rows == 1 else k + 1
        for i in range(N_INPUT):
            slope[i] = (inputs[r1, i] - inputs[r0, i]) / dt
        om0 = inputs[r0, IN_OMEGA]
        om1 = inputs[r1, IN_OMEGA]
        psi = clock[1]
        s_eff = 0.0
        if use_settle and hist_info[1] >= n_hist:
            s_eff = settle
            p0 = hist_info[0]
            p1 = (p0 + 1) % n_hist
            for i in range(nbn):
                ref0[i] = hist[p0, i]
                ref1[i] = hist[p1, i]
                refm[i] = 0.5 * (ref0[i] + ref1[i])
        # stage 1 (its loads are those of the state after step k - 1)
        for i in range(N_INPUT):
            inp[i] = inputs[r0, i]
        want = k > 0
        rotor_rhs(
            P,
            tab,
            y,
            psi,
            inp,
            slope,
            s_eff,
            ref0,
            want,
            k1,
            Q,
            Gq,
            fst,
            lamv,
            lamd,
            hub,
            hub_a,
            out_root[k - 1] if want else out_root[0],
            out_tip[k - 1] if want else out_tip[0],
            wk,
        )
        if want:
            for i in range(6):
                out_hub[k - 1, i] = hub[i]
                out_hub_aero[k - 1, i] = hub_a[i]
        _commit_lags(P, y, wk)
        # stage 2
        for i in range(N_INPUT):
            inp[i] = 0.5 * (inputs[r0, i] + inputs[r1, i])
        for i in range(ny):
            yt[i] = y[i] + 0.5 * dt * k1[i]
        psim = psi + 0.5 * dt * (0.75 * om0 + 0.25 * om1)
        rotor_rhs(
            P,
            tab,
            yt,
            psim,
            inp,
            slope,
            s_eff,
            refm,
            False,
            k2,
            Q,
            Gq,
            fst,
            lamv,
            lamd,
            hub,
            hub_a,
            out_root[0],
            out_tip[0],
            wk,
        )
        # stage 3
        for i in range(ny):
            yt[i] = y[i] + 0.5 * dt * k2[i]
        rotor_rhs(
            P,
            tab,
            yt,
            psim,
            inp,
            slope,
            s_eff,
            refm,
            False,
            k3,
            Q,
            Gq,
            fst,
            lamv,
            lamd,
            hub,
            hub_a,
            out_root[0],
            out_tip[0],
            wk,
        )
        # stage 4
        for i in range(N_INPUT):
            inp[i] = inputs[r1, i]
        for i in range(ny):
            yt[i] = y[i] + dt * k3[i]
        psi1 = psi + dt * 0.5 * (om0 + om1)
        rotor_rhs(
            P,
            tab,
            yt,
            psi1,
            inp,
            slope,
            s_eff,
            ref1,
            False,
            k4,
            Q,
            Gq,
            fst,
            lamv,
            lamd,
            hub,
            hub_a,
            out_root[0],
            out_tip[0],
            wk,
        )
        for i in range(ny):
            y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        clock[0] += dt
        clock[1] = psi1
        out_t[k] = clock[0]
        out_psi[k] = psi1
        il = 2 * nbn
        if P.inflow_model == INFLOW_PETERS_HE:
            for i in range(3):
                out_lam[k, i] = P.ph_eq_scale[i] * y[il + P.ph_eq_index[i]]
        else:
            for i in range(3):
                out_lam[k, i] = y[il + i]
        if store_y:
            for i in range(ny):
                out_y[k, i] = y[i]
        if use_settle:
            p = hist_info[0]
            for i in range(nbn):
                hist[p, i] = y[nbn + i]
            hist_info[0] = (p + 1) % n_hist
            hist_info[1] += 1
        if _check(P, y, status, k):
            return k + 1
    # loads of the final state
    if n_steps > 0:
        r1 = 0 if n_rows == 1 else n_steps
        for i in range(N_INPUT):
            inp[i] = inputs[r1, i]
        rotor_rhs(
            P,
            tab,
            y,
            clock[1],
            inp,
            slope,
            0.0,
            ref1,
            True,
            k1,
            Q,
            Gq,
            fst,
            lamv,
            lamd,
            hub,
            hub_a,
            out_root[n_steps - 1],
            out_tip[n_steps - 1],
            wk,
        )
        for i in range(6):
            out_hub[n_steps - 1, i] = hub[i]
            out_hub_aero[n_steps - 1, i] = hub_a[i]
        _commit_lags(P, y, wk)
    return n_steps
