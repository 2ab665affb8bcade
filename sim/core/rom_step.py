"""One frame of the ROM main rotor as one compiled kernel (numba zone: no I/O, no allocation, no raise).

:func:`rom_step` is exactly what :meth:`sim.rotor.rom.RomRotor.step` does (that method is a thin wrapper
around it; its module docstring is the reference for the model):

1. flight parameters from the hub velocity relative to the air ``v`` (shaft axes) and the rotor speed
   Omega: ``mu = |v_xy| / (Omega R)``, ``mu_z = -v_z / (Omega R)`` (positive down through the disc), wind
   azimuth ``beta = atan2(v_y, v_x)``. Hover mode, while ``|v_xy|`` is below :data:`HOVER_SPEED`: the
   wind azimuth is held at its last value (0 after a reset; it is undefined at hover, and the identified
   database is nearly, not exactly, isotropic there, so a turning frame would move the loads) and the
   database is queried at ``mu = 0``: the in-plane velocity, in the held frame, goes through the
   identified dynamics (u and v columns at hover) instead of the schedule. Continuous to first order at
   the switch (the schedule's slope at hover is the identified steady gain);
2. the 9 inputs (u v w p q r theta0 theta1s theta1c) rotated into hub-wind axes by beta about the shaft;
3. input rates (what the database was identified with): velocities ``acc - omega_b x vel - (0, 0, -g)``
   (specific force minus the transport term minus the trim specific force, 1 g along the shaft),
   angular rates from the hub angular acceleration ``alpha``, blade pitches by backward differences of
   consecutive frames in shaft axes (zero on the first frame after a reset; a change of the wind azimuth
   is not a pitch rate); all rotated into hub-wind axes; and, if
   the database has A2 terms, the backward differences of those rates;
4. the scheduling parameters ``p_s`` low-passed with time constant ``tau`` [s] (first order, exact
   discretisation ``p_s += (1 - exp(-dt/tau)) (p - p_s)``; ``p_s = p`` when tau = 0 or after a reset);
5. ``rotor_db.query.query_and_step`` at ``p_s`` (query, output at the start, exact FOH state step; the
   inputs are held, ``x_next = x``) and ``rotor_db.query.output`` with the advanced state: the loads at the
   end of the step, ``f = f0 + A0 dx + A1 dx' + A2 dx'' + C r`` (Gori et al. 2014, Eq. 1);
6. the loads rotated back from hub-wind to shaft axes (X, Y, Z [N], L, M, N [N m] on the airframe); also
   their mean over the step, ``loads_mean`` of the state (the trapezoid of the start and end loads: the
   inputs are held, so only ``C r`` varies, and the exact state step makes it second-order accurate).
   The flight kernel (``sim.core.rotors``, the centred coupling) holds that mean on the airframe over the
   frame: the end-of-step loads lead the rotor's dynamic response by half a frame (at 200 Hz that alone
   changed the heave response to a collective step at 80 kn by 6 % of its peak, ``docs/linearize.md``);
7. air density: the database holds the rotor at the density of its build, rho_db; at the density rho
   of the hub motion the aerodynamic part of the loads is scaled by sigma = rho / rho_db (same mu,
   mu_z and pitches: same C_T, the aerodynamic loads go with rho (Omega R)^2), the blades' weight and
   inertia, ``-m_b acc`` in the forces, are not, and the database's density correction g is added:
   ``F = sigma F_db + (1 - sigma) (-m_b acc) + (rho - rho_db) g``, ``M = sigma M_db + (rho - rho_db) g``,
   ``g = f0_rho(p) + A0_rho(p) dx[3:9]`` (hub-wind axes; the rates' and the pitches' part of dx). g is
   what the scaling misses of the steady loads at the trim pitches and of their rate and pitch
   derivatives, the change of the blades' Lock number with the density (``tools/densityjob.py``). On
   the Bo-105 without it (``python -m tools.density_check --replay``, shipped database): at 80 kn and
   1000 m the roll moment 312 N m off the full rotor's at the same hub motion and pitches (5 N m with
   it, 25 N m at the database's density); at 40 kn and 300 m the pitch moment's derivative with respect
   to the roll rate 1174 N m per rad/s off (a hingeless rotor's moments from the body rates are mostly
   gyroscopic), the lateral-cyclic replay's pitch moment 0.081 NRMSE (0.049 with it, 0.044 at the
   database's density). g is zero for a database built without
   the correction; the frequency dependence of the dynamics' density effect is only scaled.
   The correction is measured between the build density and a second one (``[density] ratio``): outside
   that range, [rho_lo, rho_hi] in ``consts``, it is held at the nearer end (never extrapolated) and the
   step's status has :data:`STATUS_DENSITY_CLAMPED` set (the scaling holds at any density).
   ``consts`` of the state holds rho_db [kg/m^3] (0: no scaling), m_b [kg] (all blades), rho_lo and rho_hi
   [kg/m^3];
8. thrust coefficient: ``C_T = T / (rho pi R^2 (Omega R)^2)`` of the aerodynamic thrust along the shaft,
   ``T = -Z - m_b a_z`` (the hub force at the end of the step without the blades' weight and inertia,
   ``a_z`` the specific force along the shaft, ``hm[8]``), and its first-order low-pass with time
   constant ``tau_ct`` (exact discretisation, started at C_T after a reset), in ``info``; when the
   low-passed value is outside the range [C_T lo, C_T hi] of ``consts`` (the quasi-steady thrust the
   database was identified about, ``sim.rotor.rom``) the status has :data:`STATUS_THRUST_OUT` set (nothing
   is clamped: the flag says the loads are an extrapolation). ``consts`` also holds C_T lo, C_T hi and
   tau_ct [s] (0: no low-pass).

Status (returned): ``>= 0`` the clamp bit mask of ``query_and_step`` (bit d: parameter d was outside the
envelope and clamped), ``< 0`` an error (``rotor_db.query.STATUS_*``, plus :data:`STATUS_BAD_OMEGA`); on
an error the loads and the previous-input memory are left untouched (as the Python method it replaces).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit
from rotor_db.model import N_RHO_IN, RHO_IN0
from rotor_db.query import STATUS_BAD_DT, output, query_and_step
from sim.conventions import G0

__all__ = [
    "RomStepState", "rom_step_state", "rom_step", "rom_shaft_loads", "STATUS_BAD_OMEGA", "HOVER_SPEED",
    "STATUS_DENSITY_CLAMPED", "STATUS_THRUST_OUT",
    "F_HAVE_PREV", "F_HAVE_PS", "F_HAVE_CT", "INFO_MU", "INFO_MU_Z", "INFO_BETA", "INFO_OMEGA", "INFO_CT",
    "INFO_CT_SLOW",
]

HOVER_SPEED = 1.0
"""[m/s] In-plane hub speed below which the ROM is in its hover mode (module docstring, item 1): about
2 kn, mu = 0.005 for the Bo-105."""

STATUS_BAD_OMEGA = -4
"""The rotor speed is not finite and > 0 (nothing evaluated)."""

STATUS_DENSITY_CLAMPED = 1 << 8
"""Status bit 8 (bits 0 .. n_params - 1 are the parameter clamps): the air density was outside the range
of the database's density correction, which was held at the nearer end (module docstring, item 7)."""

STATUS_THRUST_OUT = 1 << 9
"""Status bit 9: the thrust coefficient was outside the database's range (module docstring, item 8)."""

F_HAVE_PREV, F_HAVE_PS, F_HAVE_CT = 0, 1, 2
"""Indices of ``flags``: the inputs of a previous frame are known / the scheduling state is started / the
low-passed thrust coefficient is started."""
INFO_MU, INFO_MU_Z, INFO_BETA, INFO_OMEGA, INFO_CT, INFO_CT_SLOW = 0, 1, 2, 3, 4, 5
"""Indices of ``info`` (set by each successful step): mu, mu_z [-], wind azimuth beta [rad], Omega [rad/s],
thrust coefficient C_T and its low-passed value [-] (module docstring, item 8)."""


class RomStepState(NamedTuple):
    """The ROM rotor's own state and work arrays (float64 unless said; make with :func:`rom_step_state`)."""

    r: np.ndarray
    """(n_states,) ROM states (units of the database)."""
    x: np.ndarray
    """(9,) inputs of this frame in hub-wind axes (u v w [m/s], p q r [rad/s], theta0 theta1s theta1c
    [rad])."""
    xd: np.ndarray
    """(9,) input rates of this frame (module docstring, item 3)."""
    xd_prev: np.ndarray
    """(9,) input rates of the previous frame."""
    xdd: np.ndarray
    """(9,) input second differences (only updated when the database has A2 terms)."""
    p_s: np.ndarray
    """(2,) scheduling parameters (mu, mu_z) after the low-pass: the point queried."""
    f_start: np.ndarray
    """(6,) loads in hub-wind axes at the start of the step (written by ``query_and_step``; after the step
    their mean over it)."""
    fw: np.ndarray
    """(6,) loads in hub-wind axes at the end of the step."""
    flags: np.ndarray
    """(3,) int64: ``F_HAVE_PREV``, ``F_HAVE_PS``, ``F_HAVE_CT`` (0/1)."""
    info: np.ndarray
    """(6,) ``INFO_MU``, ``INFO_MU_Z``, ``INFO_BETA``, ``INFO_OMEGA``, ``INFO_CT``, ``INFO_CT_SLOW`` of the
    last successful step."""
    azimuth: np.ndarray
    """(2,) cos, sin of the held wind azimuth (1, 0 after a reset)."""
    pitch_prev: np.ndarray
    """(3,) blade pitches theta0, theta1s, theta1c [rad] of the previous frame, shaft axes."""
    consts: np.ndarray
    """(7,) the database's air density rho_db [kg/m^3] (0 = no density scaling), the blades' mass [kg],
    the density range [rho_lo, rho_hi] [kg/m^3] of the density correction (module docstring, item 7), the
    thrust-coefficient range [C_T lo, C_T hi] of the database and the time constant tau_ct [s] of its
    low-pass (item 8)."""
    loads_mean: np.ndarray
    """(6,) the hub loads on the airframe in shaft axes averaged over the last step (module docstring,
    item 6)."""
    g_rho: np.ndarray
    """(6,) the density correction of this step in hub-wind axes, per unit density (module docstring,
    item 7)."""


def rom_step_state(n_states: int, omega: float = 0.0, rho_db: float = 0.0,
                   blade_mass: float = 0.0, rho_range=(0.0, np.inf),
                   ct_range=(-np.inf, np.inf), ct_time_constant: float = 0.0) -> RomStepState:
    """Zeroed :class:`RomStepState` for a database of ``n_states`` states (rotor speed ``omega`` in info,
    the database's air density ``rho_db`` [kg/m^3], the blades' mass [kg], the density correction's
    range ``rho_range`` [kg/m^3], the thrust-coefficient range ``ct_range`` and the time constant [s] of
    its low-pass in consts)."""
    z = np.zeros
    info = z(6)
    info[INFO_OMEGA] = omega
    az = z(2)
    az[0] = 1.0
    consts = np.array([float(rho_db), float(blade_mass), float(rho_range[0]), float(rho_range[1]),
                       float(ct_range[0]), float(ct_range[1]), float(ct_time_constant)])
    return RomStepState(z(n_states), z(9), z(9), z(9), z(9), z(2), z(6), z(6), z(3, np.int64), info,
                        az, z(3), consts, z(6), z(6))


@njit
def rom_shaft_loads(fw, g, c, sn, hm, consts, out):
    """Loads ``fw`` (6,) in hub-wind axes at the database's density to ``out`` (6,) in shaft axes
    (rotation by the wind azimuth (c, sn) = (cos, sin) beta) at the air density ``hm[12]``: the scaling
    and the density correction ``g`` (6,) (hub-wind axes, per unit density) of item 7 (``hm[6:9]`` the
    specific force)."""
    rho_db = consts[0]
    if rho_db > 0.0:
        sig = hm[12] / rho_db
        d_rho = min(max(hm[12], consts[2]), consts[3]) - rho_db  # the correction's range: held outside
    else:
        sig, d_rho = 1.0, 0.0
    f0_ = sig * fw[0] + d_rho * g[0]
    f1_ = sig * fw[1] + d_rho * g[1]
    f3_ = sig * fw[3] + d_rho * g[3]
    f4_ = sig * fw[4] + d_rho * g[4]
    out[0] = c * f0_ - sn * f1_
    out[1] = sn * f0_ + c * f1_
    out[2] = sig * fw[2] + d_rho * g[2]
    out[3] = c * f3_ - sn * f4_
    out[4] = sn * f3_ + c * f4_
    out[5] = sig * fw[5] + d_rho * g[5]
    if rho_db > 0.0:
        mb = consts[1]
        for i in range(3):
            out[i] -= (1.0 - sig) * mb * hm[6 + i]


@njit(inline="always")
def density_correction(w, g):
    """``g`` (6,) = f0_rho + A0_rho dx[3:9] at the last query (item 7; ``w.dx0[3:9]`` the rates' and the
    pitches' dx)."""
    for i in range(6):
        acc = w.f0_rho[i]
        for k in range(N_RHO_IN):
            acc += w.A0_rho[i, k] * w.dx0[RHO_IN0 + k]
        g[i] = acc


@njit(inline="always")  # inlined into the loop frame: no call passing the query arrays by value
def rom_step(m, w, s, hm, theta0, theta1s, theta1c, omega, dt, radius, tau, has_a2, loads):
    """Advance the ROM rotor one frame of ``dt`` [s] with the inputs held (see the module docstring).

    Parameters
    ----------
    m, w : ``rotor_db.query.QueryModel`` / ``QueryWork`` of the database (``make_query``).
    s : :class:`RomStepState` (updated in place).
    hm : (>= 13,) hub motion in the layout of ``sim.core.airframe.hub_motion_kernel``, shaft axes:
        velocity of the hub relative to the air (0:3) [m/s], angular velocity (3:6) [rad/s], specific
        force (6:9) [m/s^2], angular acceleration (9:12) [rad/s^2], air density (12) [kg/m^3] (the speed
        of sound (13) is not used).
    theta0, theta1s, theta1c : blade pitch controls [rad] (Padfield); omega : rotor speed [rad/s].
    dt : frame length [s]; radius : rotor radius [m]; tau : scheduling time constant [s] (0 = none);
    has_a2 : the database has A2 (second-derivative) terms.
    loads : (6,) receives the hub loads on the airframe in shaft axes at the end of the step.

    Returns the status (module docstring).
    """
    if not (dt > 0.0 and dt < np.inf):
        return STATUS_BAD_DT
    if not (omega > 0.0 and omega < np.inf):
        return STATUS_BAD_OMEGA
    vx, vy, vz = hm[0], hm[1], hm[2]
    vr = omega * radius
    vxy = math.hypot(vx, vy)
    if vxy > HOVER_SPEED:
        c, sn = vx / vxy, vy / vxy
        mu = vxy / vr
    else:
        c, sn = s.azimuth[0], s.azimuth[1]
        mu = 0.0
    mu_z = -vz / vr
    x, xd, xdd = s.x, s.xd, s.xdd
    x[0] = c * vx + sn * vy
    x[1] = -sn * vx + c * vy
    x[2] = vz
    p, q = hm[3], hm[4]
    x[3] = c * p + sn * q
    x[4] = -sn * p + c * q
    x[5] = hm[5]
    x[6] = theta0
    x[7] = c * theta1s + sn * theta1c
    x[8] = -sn * theta1s + c * theta1c
    have_prev = s.flags[F_HAVE_PREV] != 0
    inv_dt = 1.0 / dt
    pp = s.pitch_prev
    if have_prev:
        d1s = (theta1s - pp[1]) * inv_dt
        d1c = (theta1c - pp[2]) * inv_dt
        xd[6] = (theta0 - pp[0]) * inv_dt
        xd[7] = c * d1s + sn * d1c
        xd[8] = -sn * d1s + c * d1c
    else:
        for j in range(6, 9):
            xd[j] = 0.0
    # velocity rates from the specific force, rate rates = alpha, in hub-wind axes
    wx, wy, wz = hm[3], hm[4], hm[5]
    ex = hm[6] - (wy * vz - wz * vy)
    ey = hm[7] - (wz * vx - wx * vz)
    xd[0] = c * ex + sn * ey
    xd[1] = -sn * ex + c * ey
    xd[2] = hm[8] - (wx * vy - wy * vx) + G0
    a0, a1 = hm[9], hm[10]
    xd[3] = c * a0 + sn * a1
    xd[4] = -sn * a0 + c * a1
    xd[5] = hm[11]
    if has_a2 and have_prev:
        for j in range(9):
            xdd[j] = (xd[j] - s.xd_prev[j]) * inv_dt
    ps = s.p_s
    if tau > 0.0 and s.flags[F_HAVE_PS] != 0:
        g = 1.0 - math.exp(-dt / tau)
        ps[0] += g * (mu - ps[0])
        ps[1] += g * (mu_z - ps[1])
    else:
        ps[0] = mu
        ps[1] = mu_z
    s.flags[F_HAVE_PS] = 1
    st = query_and_step(m, w, ps, x, x, xd, xdd, s.r, dt, s.f_start)
    if st < 0:
        return st
    fw = s.fw
    output(m, w, s.r, w.dx0, xd, xdd, fw)
    density_correction(w, s.g_rho)
    rom_shaft_loads(fw, s.g_rho, c, sn, hm, s.consts, loads)
    fs = s.f_start
    for j in range(6):  # the mean over the step, in f_start (its start value is not needed any more)
        fs[j] = 0.5 * (fs[j] + fw[j])
    rom_shaft_loads(fs, s.g_rho, c, sn, hm, s.consts, s.loads_mean)
    if s.consts[0] > 0.0 and (hm[12] < s.consts[2] or hm[12] > s.consts[3]):
        st |= STATUS_DENSITY_CLAMPED
    # item 8: the aerodynamic thrust coefficient at the end of the step, its low-passed value against the
    # database's range
    den = hm[12] * math.pi * radius * radius * vr * vr
    if den > 0.0:
        ct = (-loads[2] - s.consts[1] * hm[8]) / den
        tau_ct = s.consts[6]
        if s.flags[F_HAVE_CT] != 0 and tau_ct > 0.0:
            s.info[INFO_CT_SLOW] += (1.0 - math.exp(-dt / tau_ct)) * (ct - s.info[INFO_CT_SLOW])
        else:
            s.info[INFO_CT_SLOW] = ct
        s.flags[F_HAVE_CT] = 1
        s.info[INFO_CT] = ct
        if s.info[INFO_CT_SLOW] < s.consts[4] or s.info[INFO_CT_SLOW] > s.consts[5]:
            st |= STATUS_THRUST_OUT
    s.info[INFO_MU] = mu
    s.info[INFO_MU_Z] = mu_z
    s.info[INFO_BETA] = math.atan2(sn, c)
    s.info[INFO_OMEGA] = omega
    for j in range(9):
        s.xd_prev[j] = xd[j]
    pp[0], pp[1], pp[2] = theta0, theta1s, theta1c
    s.azimuth[0], s.azimuth[1] = c, sn
    s.flags[F_HAVE_PREV] = 1
    return st

