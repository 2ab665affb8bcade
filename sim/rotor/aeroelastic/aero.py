"""Blade-element section loads with full angles, reversed and yawed flow, quasi-steady Greenberg terms.

Frames and signs (see ``sim/conventions.py`` and BRIEF "Aerodynamic interface"): blade frame x_b radial
out, y_b in the direction of rotation (lead), z_b up. Velocities are those of the AIR relative to the
section: ``ut`` flows from the leading edge to the trailing edge (air velocity -ut along y_b), ``up``
flows down through the disc (air velocity -up along z_b), ``ur`` radially outward (+x_b). ``theta`` is
the section pitch (nose up) from the plane in which ut and up are measured.

Model (per unit span, elastic axis = aerodynamic centre = quarter chord, b = c/2):

- Chord-frame velocities (exact rotation by theta): tangential U_T = ut cos(theta) + up sin(theta)
  (along the chord towards the trailing edge), normal U_P = ut sin(theta) - up cos(theta) (air moving
  towards the upper surface). Geometric angle of attack alpha_g = atan2(U_P, U_T) = theta - atan2(up, ut)
  (wrapped into [-pi, pi)), no small-angle approximation.
- Circulatory part, quasi-steady Theodorsen/Greenberg (C(k) = 1): the boundary condition is taken at
  the three-quarter chord, so the pitch rate about the quarter chord adds b theta_dot to U_P
  (Greenberg 1947, NACA TN-1326; Bisplinghoff, Ashley & Halfman, *Aeroelasticity*, ch. 5):
  alpha = atan2(U_P + s b theta_dot, U_T). In reversed flow the trailing edge leads and the
  three-quarter-chord point of the reversed section is the quarter chord,
  where a pitch rate induces nothing; the lever is blended smoothly with
  s = smoothstep((1 + cos alpha_g)/2) (1 in forward flow to O(alpha^4), 0 at 180 deg; a modelling choice).
  Lift L = q c cl(alpha, M) perpendicular to the relative wind, direction (-up, ut)/V in (y_b, z_b);
  drag D = q c cd(alpha, M) along the air velocity (-ut, -up)/V; q = rho V^2 / 2 with
  V^2 = ut^2 + up^2 and M = V / sound_speed: independence (sweep) principle, the radial component does
  not change the section coefficients (Johnson, *Rotorcraft Aeromechanics*, 2013, section aerodynamics).
- Radial drag (yawed flow): the same profile drag acts along the full air velocity, fx = rho/2 c cd V ur
  (so the drag vector is rho/2 c cd V (ur, -ut, -up); ibid.).
- Moment about the quarter chord: q c^2 cm(alpha, M) from the table.
- Non-circulatory (apparent mass, Greenberg's pulsating free stream) with Theodorsen's a = -1/2:
  L_nc = pi rho b^2 (h_ddot + U_dot alpha + U alpha_dot) normal to the chord, and
  M_nc = pi rho b^2 [b a (h_ddot + U_dot alpha) - U b (1/2 - a) alpha_dot] about the elastic axis,
  with the plunge h (down) <-> -up, U <-> ut, alpha <-> theta written with full angles:
  h_ddot + U_dot alpha -> dU_P/dt|_(theta_dot=0) = ut_dot sin(theta) - up_dot cos(theta),
  U alpha_dot -> U_T theta_dot. The pitch-acceleration term (-b a alpha_ddot, an added torsional
  inertia pi rho b^4 (1/8 + a^2), about 0.4% of the Bo-105 blade's) is not in the interface and left out.

Attached-flow unsteady option (:func:`section_loads_indicial`): the indicial model of Leishman and
Beddoes with compressibility (Leishman & Beddoes, JAHS 34(3), 1989; Leishman, *Principles of Helicopter
Aerodynamics*, 2nd ed., ch. 8; state-space form of Leishman & Nguyen, AIAA J. 28(5), 1990). With
s' = 2 V t / c, M = V / a, beta^2 = 1 - M^2 (M clamped at INDICIAL_MACH_MAX for the time constants, a
modelling choice) and T_I = c / a (the chord's acoustic transit time), the indicial responses to a step
in angle of attack and in pitch rate q = c theta_dot / V about the quarter chord (the elastic axis) are

    alpha step:  C_N = (4/M) exp(-t / T_a) + (2 pi / beta) phi_c(t),  C_M = -(1/M) phi_aM(t) + cm_c(alpha_E)
    q step:      C_N = (1/M) exp(-t / T_q) + (pi / beta) phi_c(t),
                 C_M = -(7/(12 M)) exp(-t / T_qM) - (pi / (8 beta)) (1 - exp(-b5 beta^2 s'))

- Circulatory lift: phi_c = 1 - A1 exp(-b1 beta^2 s') - A2 exp(-b2 beta^2 s') - A0 exp(-t / T_0) with
  R. T. Jones' coefficients A1 = 0.165, b1 = 0.0455, A2 = 0.335, b2 = 0.3 (NACA Rep. 681, 1940: Wagner's
  function within about 1 %, Theodorsen's C(k) in the frequency domain) and Leishman's beta^2 scaling.
  The acoustic onset A0 = 1 - A1 - A2 lets the circulatory lift start from zero, as exact linear
  compressible theory has it (Lomax; the total starts at the piston-theory 4/M); T_0 -> 0 as M -> 0, so
  phi_c -> Jones' Wagner function. It acts on the three-quarter-chord normal velocity
  w34 = U_P + s b theta_dot (the downwash form of Duhamel's integral: no unwrapping in reversed flow,
  valid with a varying free stream); the circulatory loads use alpha_E = atan2(w_E, U_T) in the airfoil
  tables. Their moment cm(alpha_E, M) is the circulatory moment about the quarter chord: in attached flow
  cm0 + (1/4 - x_ac(M)) cn_c, the aerodynamic-centre shift of the table.
- Non-circulatory (impulsive) lift and moment, piston theory at t = 0 (the pressure jump 2 rho a w of a
  chordwise normal velocity w): a step in the uniform normal velocity U_P gives the normal force
  2 rho a c dU_P exp(-t/T_a) (C_N = 4/M per unit alpha) and the moment -(rho a c^2 / 2) dU_P phi_aM,
  phi_aM = A3 exp(-t/(b3 K_aM T_I)) + A4 exp(-t/(b4 K_aM T_I)), A3 = 1.5, A4 = -0.5, b3 = 0.25, b4 = 0.1
  (Leishman & Beddoes 1989; C_M = -1/M, centre of pressure at mid-chord); a step in theta_dot gives
  (rho a c^2 / 2) d theta_dot exp(-t/T_q) and -(7/24) rho a c^3 d theta_dot exp(-t/T_qM) (C_N = q/M,
  C_M = -7 q / (12 M)).
- Circulatory pitch-rate moment (virtual camber): -(pi/16) rho V c^3 / beta s theta_dot lagged by
  exp(-b5 beta^2 s'), b5 = 5 (Leishman & Beddoes 1989; -C_N_alpha q / 16).
- Time constants T = K T_I. Their Mach dependence is that of Leishman & Beddoes (from the initial slope
  of the exact indicial response): K_a = K_a0 / D_a, D_a = (1 - M) + pi beta M^2 (A1 b1 + A2 b2);
  K_q = K_q0 / ((1 - M) + 2 pi beta M^2 (A1 b1 + A2 b2)); K_aM = K_aM0 / (1 - M);
  K_qM = K_qM0 15 / (15 (1 - M) + 3 pi beta M^2 b5). Their values at M = 0 follow from the incompressible
  limit: as T_I -> 0 each exponential becomes an impulse of area (initial value) x T, and these areas
  must be Theodorsen's apparent-mass terms (pi rho b^2 of h_ddot + U alpha_dot, pi rho b^3 / 2 alpha_ddot,
  the mid-chord moment of the first and -3/8 pi rho b^4 alpha_ddot; Theodorsen, NACA Rep. 496, 1935):
  K_a0 = K_q0 = pi/8, K_aM0 = pi / (8 (A3 b3 + A4 b4)), K_qM0 = (6/7) (3 pi/32 + pi/(8 b5)) (the second
  term restores the impulse the b5 lag of the virtual-camber moment removes). (Leishman & Beddoes'
  initial-slope values K_a0 = K_q0 = 1, K_aM0 = 1, K_qM0 = 7/15 make the incompressible impulses 8/pi,
  8/pi, 0.83 and 1.58 times Theodorsen's.) The onset T_0 = K_0 T_I,
  K_0 = pi A0 M / (2 beta D_a (8/pi - 1)), is the one that, with K_a, restores the initial slope of the
  exact lift response to a step in alpha, dC_N/ds' = -2 (1 - M) / M^2 (Lomax).

The circulatory lags x1, x2 [m/s] are states of the rotor's RK4 step:

    dx_i/dt = (2 V / c) beta^2 b_i (A_i w34 - x_i),    w_E = (1 - A1 - A2) w34 - z_0 + x1 + x2.

The fast lags (time constants of order c / a, far below the azimuth step) are advanced exactly, as
Leishman and Beddoes' recurrences but for inputs linear in time between evaluations: each deficiency
z = u - x of a first-order lag x of an input u (dz/dt = du/dt - z / T) goes over an interval tau with
input change du to z exp(-tau/T) + du T/tau (1 - exp(-tau/T)). They are stored with the inputs they
refer to (``lag`` = [z_0, z_a, z_q, z_aM3, z_aM4, z_qM, z_5, w34, U_P, theta_dot], INDICIAL_N_LAG values)
and the time ``tau`` since; ``tau < 0`` starts them in equilibrium with the current inputs. In
equilibrium with constant inputs and no pitch rate (x_i = A_i w34, z = 0) the loads are those of
:func:`section_loads`.

Outputs ``(fx, fy, fz, mx, alpha, mach)``: forces [N/m] ON the section along x_b, y_b, z_b, nose-up
moment about the quarter chord [N m/m], the circulatory (effective) angle of attack [rad] and the Mach
number.
"""

from __future__ import annotations

import math

from rotor_db.jit import njit
from sim.rotor.aeroelastic.airfoil import airfoil_coeffs

__all__ = [
    "section_loads",
    "section_loads_indicial",
    "indicial_steady_states",
    "V_MIN",
    "JONES_A1",
    "JONES_B1",
    "JONES_A2",
    "JONES_B2",
    "INDICIAL_MACH_MAX",
    "INDICIAL_N_LAG",
    "LB_A3",
    "LB_A4",
    "LB_B3",
    "LB_B4",
    "LB_B5",
    "indicial_time_constants",
    "lag_update",
]

V_MIN = 1e-9
"""Below this section speed [m/s] the circulatory loads are zero (the direction of the wind is undefined)."""

JONES_A1 = 0.165
JONES_B1 = 0.0455
JONES_A2 = 0.335
JONES_B2 = 0.3
"""R. T. Jones' two-pole approximation of the Wagner function (NACA Report 681)."""
INDICIAL_MACH_MAX = 0.8
"""Mach number at which the Mach dependence of the indicial time constants is frozen (modelling choice)."""
LB_A3 = 1.5
LB_A4 = -0.5
LB_B3 = 0.25
LB_B4 = 0.1
LB_B5 = 5.0
"""Leishman & Beddoes (1989): the non-circulatory moment's two exponentials (A3, b3, A4, b4) and the lag
b5 of the circulatory pitch-rate moment."""
INDICIAL_N_LAG = 10
"""Stored values per section of the exactly advanced lags: 7 deficiencies and the 3 inputs they refer to."""
_K_A0 = math.pi / 8.0
_K_Q0 = math.pi / 8.0
_K_AM0 = math.pi / (8.0 * (LB_A3 * LB_B3 + LB_A4 * LB_B4))
_K_QM0 = 6.0 / 7.0 * (3.0 * math.pi / 32.0 + math.pi / (8.0 * LB_B5))
_AB = JONES_A1 * JONES_B1 + JONES_A2 * JONES_B2
_A0 = 1.0 - JONES_A1 - JONES_A2


@njit
def _chord_velocities(chord, ut, up, theta, theta_dot):
    """(U_T, U_P, w34): chord-frame velocities and the normal velocity at the boundary-condition point."""
    b = 0.5 * chord
    st = math.sin(theta)
    ct = math.cos(theta)
    u_t = ut * ct + up * st
    u_p = ut * st - up * ct
    v = math.sqrt(u_t * u_t + u_p * u_p)
    xs = 0.5 * (1.0 + u_t / v) if v > 0.0 else 1.0  # (1 + cos alpha_g) / 2
    s = xs * xs * (3.0 - 2.0 * xs)
    return u_t, u_p, u_p + s * b * theta_dot


@njit
def _loads(tab, rho, sound_speed, chord, ut, up, ur, theta, theta_dot, up_dot, ut_dot, u_t, w_eff):
    """Circulatory loads at alpha = atan2(w_eff, U_T) plus the Greenberg non-circulatory terms."""
    b = 0.5 * chord
    st = math.sin(theta)
    ct = math.cos(theta)
    v2 = ut * ut + up * up
    v = math.sqrt(v2)
    fx = 0.0
    fy = 0.0
    fz = 0.0
    mx = 0.0
    if v > V_MIN:
        alpha = math.atan2(w_eff, u_t)
        mach = v / sound_speed
        cl, cd, cm = airfoil_coeffs(tab, alpha, mach)
        qc = 0.5 * rho * v2 * chord
        lift = qc * cl
        drag = qc * cd
        fy = (-lift * up - drag * ut) / v
        fz = (lift * ut - drag * up) / v
        fx = 0.5 * rho * chord * cd * v * ur
        mx = qc * chord * cm
    else:
        alpha = theta - 2.0 * math.pi * math.floor((theta + math.pi) / (2.0 * math.pi))
        mach = 0.0

    # non-circulatory (apparent mass) terms, normal to the chord (+ towards the upper surface)
    a_h = ut_dot * st - up_dot * ct  # h_ddot + U_dot alpha
    a_q = u_t * theta_dot  # U alpha_dot
    mass_a = math.pi * rho * b * b
    l_nc = mass_a * (a_h + a_q)
    fy += -l_nc * st
    fz += l_nc * ct
    mx += mass_a * (-0.5 * b * a_h - b * a_q)
    return fx, fy, fz, mx, alpha, mach


@njit
def section_loads(tab, rho, sound_speed, chord, ut, up, ur, theta, theta_dot, up_dot, ut_dot):
    """Aerodynamic loads per unit span on a blade section, quasi-steady (module docstring for the model
    and signs).

    Parameters: ``tab`` AirfoilTable; ``rho`` [kg/m^3]; ``sound_speed`` [m/s]; ``chord`` [m];
    ``ut``, ``up``, ``ur`` [m/s] air velocity relative to the section (tangential LE->TE, down through the
    disc, radial out); ``theta`` [rad] section pitch nose up; ``theta_dot`` [rad/s]; ``up_dot``,
    ``ut_dot`` [m/s^2].

    Returns ``(fx, fy, fz, mx, alpha, mach)`` in the blade frame [N/m, N/m, N/m, N m/m, rad, -].
    """
    u_t, u_p, w34 = _chord_velocities(chord, ut, up, theta, theta_dot)
    return _loads(tab, rho, sound_speed, chord, ut, up, ur, theta, theta_dot, up_dot, ut_dot, u_t, w34)


@njit
def indicial_time_constants(chord, v, sound_speed):
    """The fast time constants [s] (T_0, T_a, T_q, T_aM3, T_aM4, T_qM, T_5) of the indicial model at the
    section speed ``v`` [m/s] (module docstring); T_5 is infinite at rest."""
    m = v / sound_speed
    if m > INDICIAL_MACH_MAX:
        m = INDICIAL_MACH_MAX
    b2 = 1.0 - m * m
    beta = math.sqrt(b2)
    t_i = chord / sound_speed
    d_a = (1.0 - m) + math.pi * beta * m * m * _AB
    t_0 = math.pi * _A0 * m / (2.0 * beta * d_a * (8.0 / math.pi - 1.0)) * t_i
    t_a = _K_A0 / d_a * t_i
    t_q = _K_Q0 / ((1.0 - m) + 2.0 * math.pi * beta * m * m * _AB) * t_i
    k_am = _K_AM0 / (1.0 - m)
    t_qm = _K_QM0 * 15.0 / (15.0 * (1.0 - m) + 3.0 * math.pi * beta * m * m * LB_B5) * t_i
    t_5 = chord / (2.0 * v * LB_B5 * b2) if v > V_MIN else math.inf
    return t_0, t_a, t_q, LB_B3 * k_am * t_i, LB_B4 * k_am * t_i, t_qm, t_5


@njit
def lag_update(z, du, tau, t):
    """Deficiency z = u - x of the lag dx/dt = (u - x) / t after ``tau`` [s] with the input changing by
    ``du`` linearly (exact; ``t`` = 0: no memory, ``t`` = inf: no decay)."""
    if tau <= 0.0:
        return z + du
    if t <= 0.0:
        return 0.0
    r = tau / t
    if r < 1e-12:  # t = inf or far above tau
        return z + du
    return z * math.exp(-r) - du * math.expm1(-r) / r


@njit
def section_loads_indicial(
    tab, rho, sound_speed, chord, ut, up, ur, theta, theta_dot, up_dot, ut_dot, x1, x2, lag, tau, xdot,
    lag_new,
):
    """Section loads of the Leishman–Beddoes attached-flow indicial model (module docstring).

    Same arguments and outputs as :func:`section_loads` (``up_dot``, ``ut_dot`` unused: the lags see the
    actual time history) plus the circulatory lag states ``x1``, ``x2`` [m/s], the stored fast lags
    ``lag`` (INDICIAL_N_LAG,) and the time ``tau`` [s] since they were stored (< 0: start in equilibrium).
    Writes d/dt of x1, x2 [m/s^2] into ``xdot[0:2]`` and the fast lags brought to this instant into
    ``lag_new`` (INDICIAL_N_LAG,).
    """
    b = 0.5 * chord
    st = math.sin(theta)
    ct = math.cos(theta)
    u_t = ut * ct + up * st
    u_p = ut * st - up * ct
    v2 = ut * ut + up * up
    v = math.sqrt(v2)
    vn = math.sqrt(u_t * u_t + u_p * u_p)
    xs = 0.5 * (1.0 + u_t / vn) if vn > 0.0 else 1.0  # (1 + cos alpha_g) / 2, as _chord_velocities
    s = xs * xs * (3.0 - 2.0 * xs)
    w34 = u_p + s * b * theta_dot
    m = v / sound_speed
    if m > INDICIAL_MACH_MAX:
        m = INDICIAL_MACH_MAX
    b2 = 1.0 - m * m
    rate = 2.0 * v / chord * b2
    xdot[0] = rate * JONES_B1 * (JONES_A1 * w34 - x1)
    xdot[1] = rate * JONES_B2 * (JONES_A2 * w34 - x2)
    # fast lags brought to this instant
    if tau < 0.0:
        for i in range(7):
            lag_new[i] = 0.0
    else:
        t_0, t_a, t_q, t_m3, t_m4, t_qm, t_5 = indicial_time_constants(chord, v, sound_speed)
        d_w = w34 - lag[7]
        d_p = u_p - lag[8]
        d_q = theta_dot - lag[9]
        lag_new[0] = lag_update(lag[0], _A0 * d_w, tau, t_0)
        lag_new[1] = lag_update(lag[1], d_p, tau, t_a)
        lag_new[2] = lag_update(lag[2], d_q, tau, t_q)
        lag_new[3] = lag_update(lag[3], d_p, tau, t_m3)
        lag_new[4] = lag_update(lag[4], d_p, tau, t_m4)
        lag_new[5] = lag_update(lag[5], d_q, tau, t_qm)
        lag_new[6] = lag_update(lag[6], d_q, tau, t_5)
    lag_new[7] = w34
    lag_new[8] = u_p
    lag_new[9] = theta_dot
    # circulatory loads at the effective angle of attack (tables: lift, drag, moment with the a.c. shift)
    w_e = _A0 * w34 - lag_new[0] + x1 + x2
    fx = 0.0
    fy = 0.0
    fz = 0.0
    mx = 0.0
    if v > V_MIN:
        alpha = math.atan2(w_e, u_t)
        mach = v / sound_speed
        cl, cd, cm = airfoil_coeffs(tab, alpha, mach)
        qc = 0.5 * rho * v2 * chord
        lift = qc * cl
        drag = qc * cd
        fy = (-lift * up - drag * ut) / v
        fz = (lift * ut - drag * up) / v
        fx = 0.5 * rho * chord * cd * v * ur
        mx = qc * chord * cm
        # circulatory pitch-rate (virtual camber) moment, lagged by b5
        mx -= math.pi / 16.0 * rho * v * chord**3 / math.sqrt(b2) * s * (theta_dot - lag_new[6])
    else:
        alpha = theta - 2.0 * math.pi * math.floor((theta + math.pi) / (2.0 * math.pi))
        mach = 0.0
    # non-circulatory (impulsive) normal force and moment, normal to the chord
    ra = rho * sound_speed
    n_i = 2.0 * ra * chord * lag_new[1] + 0.5 * ra * chord * chord * lag_new[2]
    fy += -n_i * st
    fz += n_i * ct
    mx -= 0.5 * ra * chord * chord * (LB_A3 * lag_new[3] + LB_A4 * lag_new[4])
    mx -= 7.0 / 24.0 * ra * chord**3 * lag_new[5]
    return fx, fy, fz, mx, alpha, mach


@njit
def indicial_steady_states(chord, ut, up, theta, theta_dot):
    """The circulatory lag states (x1, x2) [m/s] in equilibrium with constant inputs (start of a run,
    trim; the fast lags start in equilibrium with ``tau < 0``)."""
    u_t, u_p, w34 = _chord_velocities(chord, ut, up, theta, theta_dot)
    return JONES_A1 * w34, JONES_A2 * w34
