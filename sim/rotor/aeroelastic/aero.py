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

Attached-flow unsteady option (:func:`section_loads_indicial`, Leishman–Beddoes attached flow in
continuous state-space form; Leishman, *Principles of Helicopter Aerodynamics*, 2nd ed., ch. 8;
Leishman & Nguyen 1990, AIAA J. 28(5); the same structure as OpenFAST UA model 4's first two states):
the circulatory lift lags the three-quarter-chord normal velocity w34 = U_P + s b theta_dot through the
two-pole indicial (Wagner) function
phi(s') = 1 - A1 exp(-b1 beta^2 s') - A2 exp(-b2 beta^2 s'), s' = 2 V t / c, with R. T. Jones'
coefficients A1 = 0.165, b1 = 0.0455, A2 = 0.335, b2 = 0.3 (NACA Rep. 681, 1940; within about 1% of the
exact Wagner function and, in the frequency domain, of Theodorsen's C(k)) and Leishman's compressibility
scaling of the exponents by beta^2 = 1 - M^2 (M clamped at INDICIAL_MACH_MAX = 0.8, a modelling choice).
States x1, x2 [m/s] per section:

    dx_i/dt = (2 V / c) beta^2 b_i (A_i w34 - x_i),    w_E = (1 - A1 - A2) w34 + x1 + x2,

and the circulatory loads use alpha_E = atan2(w_E, U_T). The lag acts on the normal velocity, not on
an angle, so it needs no unwrapping through reversed flow and holds with a varying free stream (the
downwash form of Duhamel's integral). At constant inputs x_i = A_i w34 and the loads equal
:func:`section_loads`. The non-circulatory terms stay those of Greenberg (incompressible apparent mass).

Outputs ``(fx, fy, fz, mx, alpha, mach)``: forces [N/m] ON the section along x_b, y_b, z_b, nose-up
moment about the quarter chord [N m/m], the circulatory angle of attack [rad] and the Mach number.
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
]

V_MIN = 1e-9
"""Below this section speed [m/s] the circulatory loads are zero (the direction of the wind is undefined)."""

JONES_A1 = 0.165
JONES_B1 = 0.0455
JONES_A2 = 0.335
JONES_B2 = 0.3
"""R. T. Jones' two-pole approximation of the Wagner function (NACA Report 681)."""
INDICIAL_MACH_MAX = 0.8
"""Mach number at which the beta^2 scaling of the indicial exponents is frozen (modelling choice)."""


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
def section_loads_indicial(
    tab, rho, sound_speed, chord, ut, up, ur, theta, theta_dot, up_dot, ut_dot, x1, x2, xdot
):
    """Section loads with the attached-flow indicial lag of the circulatory lift (module docstring).

    Same arguments and outputs as :func:`section_loads` plus the two lag states ``x1``, ``x2`` [m/s] of
    this section; writes their time derivatives d/dt [m/s^2] into ``xdot[0:2]``.
    """
    u_t, u_p, w34 = _chord_velocities(chord, ut, up, theta, theta_dot)
    v = math.sqrt(ut * ut + up * up)
    m = v / sound_speed
    if m > INDICIAL_MACH_MAX:
        m = INDICIAL_MACH_MAX
    rate = 2.0 * v / chord * (1.0 - m * m)
    xdot[0] = rate * JONES_B1 * (JONES_A1 * w34 - x1)
    xdot[1] = rate * JONES_B2 * (JONES_A2 * w34 - x2)
    w_e = (1.0 - JONES_A1 - JONES_A2) * w34 + x1 + x2
    return _loads(tab, rho, sound_speed, chord, ut, up, ur, theta, theta_dot, up_dot, ut_dot, u_t, w_e)


@njit
def indicial_steady_states(chord, ut, up, theta, theta_dot):
    """The lag states (x1, x2) [m/s] in equilibrium with constant inputs (start of a run, trim)."""
    u_t, u_p, w34 = _chord_velocities(chord, ut, up, theta, theta_dot)
    return JONES_A1 * w34, JONES_A2 * w34
