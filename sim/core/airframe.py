"""The airframe kernel: fuselage + tailplane + fin + tail rotor + gravity + given main-rotor hub loads ->
derivatives of the packed state (:mod:`sim.core.state`), an RK4 step, and the hub motion for the rotor.

Frames: body axes at the reference point O (vehicle CG), NED earth, shaft axes at the hub
(``v_shaft = S v_body``, ``S`` from :func:`sim.conventions.body_to_shaft_dcm`). The main-rotor hub loads
are given in shaft axes at the hub (forces and moments ON the airframe); here they are moved to body axes
at O: ``F_b = S^T F_s``, ``M_b = S^T M_s + r_hub x F_b``. The parameters are built from the aircraft
config by :func:`sim.airframe.airframe_params`.

Inputs that the loop holds constant over a step: the hub loads, the tail-rotor collective, the wind in
NED (steady wind, any shear evaluated by the caller), the turbulence velocity in body axes, and the
main-rotor mean induced velocity ``v_i`` (for the optional downwash on the fuselage and tailplane).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit
from sim.core import state as S
from sim.core.atmosphere import atmosphere
from sim.core.empennage import SurfaceParams, surface_loads, wake_factor
from sim.core.fuselage import FuselageParams, fuselage_loads
from sim.core.integrator import rk4_combine, rk4_stage_state
from sim.core.rigid_body import RigidBodyParams, rigid_body_derivs
from sim.core.rotations import ned_to_body, quat_normalise
from sim.core.tail_rotor import TailRotorParams, steady_inflow, tail_rotor_loads

__all__ = [
    "AirframeParams", "AirframeWork", "airframe_work", "airframe_derivs", "airframe_derivs_body",
    "airframe_step", "airframe_step_body", "airframe_advance", "airframe_frame", "airframe_frame_body",
    "shaft_to_body_loads", "hub_motion_kernel", "hub_motion_at", "specific_force_at",
    "tail_rotor_steady_inflow", "momentum_induced_velocity",
    "DIAG_NAMES", "DIAG_UNITS", "N_DIAG", "N_HUB_MOTION", "STATUS_OK", "STATUS_NONFINITE",
]

STATUS_OK = 0
STATUS_NONFINITE = 1
"""A derivative or load was NaN or infinite."""

# diagnostic vector layout: loads about O in body axes (X, Y, Z, L, M, N) per part, then scalars
D_FUS, D_TP, D_FIN, D_TR, D_HUB = 0, 6, 12, 18, 24
D_GRAV = 30
D_ALPHA_FUS, D_BETA_FUS, D_ALPHA_TP, D_ALPHA_FIN = 33, 34, 35, 36
D_AIRSPEED, D_RHO, D_SOUND, D_TEMP = 37, 38, 39, 40
D_TR_THRUST, D_TR_TORQUE, D_TR_POWER, D_TR_LAMBDA = 41, 42, 43, 44
D_MR_POWER, D_WAKE_TP = 45, 46
D_VAIR = 47
N_DIAG = 50

_LOAD = (("X", "N"), ("Y", "N"), ("Z", "N"), ("L", "N m"), ("M", "N m"), ("N", "N m"))
DIAG_NAMES = tuple(f"{part}_{c}" for part in ("fus", "tp", "fin", "tr", "hub") for c, _ in _LOAD) + (
    "grav_X", "grav_Y", "grav_Z", "alpha_fus", "beta_fus", "alpha_tp", "alpha_fin", "airspeed", "rho",
    "sound_speed", "temperature", "tr_thrust", "tr_torque", "tr_power", "tr_lambda", "mr_power",
    "wake_tp", "u_air", "v_air", "w_air")
DIAG_UNITS = tuple(u for _ in range(5) for _, u in _LOAD) + (
    "N", "N", "N", "rad", "rad", "rad", "rad", "m/s", "kg/m^3", "m/s", "K", "N", "N m", "W", "-", "W", "-",
    "m/s", "m/s", "m/s")
assert len(DIAG_NAMES) == N_DIAG and len(DIAG_UNITS) == N_DIAG

N_HUB_MOTION = 14
"""Hub motion vector: vel (3), omega (3), acc (3), alpha (3) in shaft axes, rho, sound speed."""


class AirframeParams(NamedTuple):
    """Everything the airframe kernel needs (SI, radians); build with :func:`sim.airframe.airframe_params`."""

    rb: RigidBodyParams
    fus: FuselageParams
    tp: SurfaceParams
    fin: SurfaceParams
    tr: TailRotorParams
    r_hub: np.ndarray
    """(3,) hub centre from the reference point, body axes [m]."""
    r_fus: np.ndarray
    """(3,) point of the fuselage loads (the CG of the aircraft data) from the CG, body axes [m]."""
    body_to_shaft: np.ndarray
    """(3, 3) ``S``: ``v_shaft = S v_body``."""
    mr_radius: float
    mr_omega: float
    altitude0: float
    """Altitude of the NED origin [m] (altitude = altitude0 - z_d)."""
    dT: float
    """ISA temperature offset [K]."""


@njit
def _copy6(src, dst, off):
    for i in range(6):
        dst[off + i] = src[i]


@njit(inline="always")
def shaft_to_body_loads(hub_loads, Sm, rh, out, off):
    """Loads ``hub_loads`` (6,) on the airframe at a hub in its shaft axes (``v_shaft = Sm v_body``,
    hub at ``rh`` (3,) from the reference point O, body axes [m]) as loads about O in body axes into
    ``out[off:off + 6]``: ``F_b = Sm^T F_s``, ``M_b = Sm^T M_s + rh x F_b``."""
    fx = Sm[0, 0] * hub_loads[0] + Sm[1, 0] * hub_loads[1] + Sm[2, 0] * hub_loads[2]
    fy = Sm[0, 1] * hub_loads[0] + Sm[1, 1] * hub_loads[1] + Sm[2, 1] * hub_loads[2]
    fz = Sm[0, 2] * hub_loads[0] + Sm[1, 2] * hub_loads[1] + Sm[2, 2] * hub_loads[2]
    mx = Sm[0, 0] * hub_loads[3] + Sm[1, 0] * hub_loads[4] + Sm[2, 0] * hub_loads[5]
    my = Sm[0, 1] * hub_loads[3] + Sm[1, 1] * hub_loads[4] + Sm[2, 1] * hub_loads[5]
    mz = Sm[0, 2] * hub_loads[3] + Sm[1, 2] * hub_loads[4] + Sm[2, 2] * hub_loads[5]
    out[off] = fx
    out[off + 1] = fy
    out[off + 2] = fz
    out[off + 3] = mx + rh[1] * fz - rh[2] * fy
    out[off + 4] = my + rh[2] * fx - rh[0] * fz
    out[off + 5] = mz + rh[0] * fy - rh[1] * fx


@njit
def airframe_derivs(x, hub_loads, theta0_tail, wind_ned, gust_body, v_i, ap, out, diag, scratch):
    """Derivatives of the packed airframe state.

    Parameters
    ----------
    x : (N_STATE,) float64
        Packed state.
    hub_loads : (6,) float64
        Main-rotor loads on the airframe at the hub, shaft axes (X, Y, Z [N], L, M, N [N m]).
    theta0_tail : float
        Tail-rotor collective pitch [rad].
    wind_ned : (3,) float64
        Velocity of the air relative to the earth, NED [m/s].
    gust_body : (3,) float64
        Turbulence velocity of the air, body axes [m/s].
    v_i : float
        Main-rotor mean induced velocity [m/s], positive down (used only by the optional downwash).
    ap : AirframeParams
    out : (N_STATE,) float64
        Receives dx/dt.
    diag : (N_DIAG,) float64
        Receives the loads of each part and the air data (see ``DIAG_NAMES``).
    scratch : (12,) float64
        Work array (loads of one part, total force and moment).

    Returns
    -------
    status : 0 ok, 1 non-finite derivative.
    """
    shaft_to_body_loads(hub_loads, ap.body_to_shaft, ap.r_hub, diag, D_HUB)
    diag[D_MR_POWER] = hub_loads[5] * ap.mr_omega
    return _derivs_core(x, theta0_tail, wind_ned, gust_body, v_i, ap, out, diag, scratch)


@njit
def airframe_derivs_body(x, rotor_body, rotor_power, theta0_tail, wind_ned, gust_body, v_i, ap, out, diag,
                         scratch):
    """:func:`airframe_derivs` with the loads of every frame-stepped rotor given as their sum about the
    reference point O in body axes, ``rotor_body`` (6,) [N, N m] (:func:`shaft_to_body_loads` of each
    rotor, summed), and their shaft power ``rotor_power`` [W] (the ``mr_power`` diagnostic). For one
    rotor at ``ap``'s hub the numbers of :func:`airframe_derivs`, bit for bit."""
    for i in range(6):
        diag[D_HUB + i] = rotor_body[i]
    diag[D_MR_POWER] = rotor_power
    return _derivs_core(x, theta0_tail, wind_ned, gust_body, v_i, ap, out, diag, scratch)


@njit(inline="always")
def _derivs_core(x, theta0_tail, wind_ned, gust_body, v_i, ap, out, diag, scratch):
    """The derivative with the rotor loads about O already in ``diag[D_HUB:D_HUB + 6]`` and their power in
    ``diag[D_MR_POWER]`` (parameters as :func:`airframe_derivs`)."""
    nq = math.sqrt(x[S.I_Q0] ** 2 + x[S.I_Q1] ** 2 + x[S.I_Q2] ** 2 + x[S.I_Q3] ** 2)
    q0, q1, q2, q3 = x[S.I_Q0] / nq, x[S.I_Q1] / nq, x[S.I_Q2] / nq, x[S.I_Q3] / nq
    p, q, r = x[S.I_P], x[S.I_Q], x[S.I_R]
    t_k, _, rho, a_snd = atmosphere(ap.altitude0 - x[S.I_ZD], ap.dT)
    wx, wy, wz = ned_to_body(q0, q1, q2, q3, wind_ned[0], wind_ned[1], wind_ned[2])
    ua = x[S.I_U] - wx - gust_body[0]
    va = x[S.I_V] - wy - gust_body[1]
    wa = x[S.I_W] - wz - gust_body[2]
    part = scratch[0:6]
    tot = scratch[6:12]
    for i in range(6):
        tot[i] = 0.0
    # fuselage: its loads are given at the CG of the aircraft data, r_fus from the CG (a CG variant moves
    # the CG): the air velocity there, and the moment of its force about the CG
    rfu = ap.r_fus
    alpha_f, beta_f = fuselage_loads(ua + q * rfu[2] - r * rfu[1], va + r * rfu[0] - p * rfu[2],
                                     wa + p * rfu[1] - q * rfu[0], rho, v_i, ap.fus, part)
    part[3] += rfu[1] * part[2] - rfu[2] * part[1]
    part[4] += rfu[2] * part[0] - rfu[0] * part[2]
    part[5] += rfu[0] * part[1] - rfu[1] * part[0]
    _copy6(part, diag, D_FUS)
    for i in range(6):
        tot[i] += part[i]
    # main-rotor loads about O in body axes (set by the caller in diag[D_HUB:D_HUB + 6])
    for i in range(6):
        tot[i] += diag[D_HUB + i]
    Sm = ap.body_to_shaft
    rh = ap.r_hub
    # tailplane, with the optional main-rotor downwash
    rt = ap.tp.r
    ux = ua + q * rt[2] - r * rt[1]
    uy = va + r * rt[0] - p * rt[2]
    uz = wa + p * rt[1] - q * rt[0]
    f_wake = 0.0
    if ap.tp.k_wash > 0.0 and v_i > 0.0:
        hx = ua + q * rh[2] - r * rh[1]
        hy = va + r * rh[0] - p * rh[2]
        hz = wa + p * rh[1] - q * rh[0]
        us = Sm[0, 0] * hx + Sm[0, 1] * hy + Sm[0, 2] * hz
        vs = Sm[1, 0] * hx + Sm[1, 1] * hy + Sm[1, 2] * hz
        ws = Sm[2, 0] * hx + Sm[2, 1] * hy + Sm[2, 2] * hz
        dbx, dby, dbz = rt[0] - rh[0], rt[1] - rh[1], rt[2] - rh[2]
        dsx = Sm[0, 0] * dbx + Sm[0, 1] * dby + Sm[0, 2] * dbz
        dsy = Sm[1, 0] * dbx + Sm[1, 1] * dby + Sm[1, 2] * dbz
        dsz = Sm[2, 0] * dbx + Sm[2, 1] * dby + Sm[2, 2] * dbz
        f_wake = wake_factor(dsx, dsy, dsz, us, vs, ws, v_i, ap.mr_radius)
        ww = ap.tp.k_wash * v_i * f_wake  # air moving down along the shaft
        ux -= Sm[2, 0] * ww
        uy -= Sm[2, 1] * ww
        uz -= Sm[2, 2] * ww
    alpha_tp = surface_loads(ux, uy, uz, rho, ap.tp, part)
    _copy6(part, diag, D_TP)
    for i in range(6):
        tot[i] += part[i]
    # fin
    rf = ap.fin.r
    alpha_fn = surface_loads(ua + q * rf[2] - r * rf[1], va + r * rf[0] - p * rf[2],
                             wa + p * rf[1] - q * rf[0], rho, ap.fin, part)
    _copy6(part, diag, D_FIN)
    for i in range(6):
        tot[i] += part[i]
    # tail rotor
    rr = ap.tr.r
    lam_dot, thr, torq, pwr, lam_u = tail_rotor_loads(
        theta0_tail, x[S.I_LAM_TR], ua + q * rr[2] - r * rr[1], va + r * rr[0] - p * rr[2],
        wa + p * rr[1] - q * rr[0], rho, ap.tr, part)
    _copy6(part, diag, D_TR)
    for i in range(6):
        tot[i] += part[i]
    # rigid body (adds gravity)
    rigid_body_derivs(x, tot[0:3], tot[3:6], ap.rb, out)
    out[S.I_LAM_TR] = lam_dot
    gx, gy, gz = ned_to_body(q0, q1, q2, q3, 0.0, 0.0, ap.rb.g)
    m = ap.rb.mass
    diag[D_GRAV] = m * gx
    diag[D_GRAV + 1] = m * gy
    diag[D_GRAV + 2] = m * gz
    diag[D_ALPHA_FUS] = alpha_f
    diag[D_BETA_FUS] = beta_f
    diag[D_ALPHA_TP] = alpha_tp
    diag[D_ALPHA_FIN] = alpha_fn
    diag[D_AIRSPEED] = math.sqrt(ua * ua + va * va + wa * wa)
    diag[D_RHO] = rho
    diag[D_SOUND] = a_snd
    diag[D_TEMP] = t_k
    diag[D_TR_THRUST] = thr
    diag[D_TR_TORQUE] = torq
    diag[D_TR_POWER] = pwr
    diag[D_TR_LAMBDA] = lam_u
    diag[D_WAKE_TP] = f_wake
    diag[D_VAIR] = ua
    diag[D_VAIR + 1] = va
    diag[D_VAIR + 2] = wa
    for i in range(S.N_STATE):
        if not np.isfinite(out[i]):
            return STATUS_NONFINITE
    return STATUS_OK


class AirframeWork(NamedTuple):
    """Preallocated work arrays of :func:`airframe_step` (make with :func:`airframe_work`)."""

    rk: np.ndarray
    """(5, N_STATE) RK4 stages and stage state."""
    stage_diag: np.ndarray
    """(N_DIAG,) diagnostics of the inner stages (discarded)."""
    scratch: np.ndarray
    """(18,) loads scratch (0:12 the derivative's, 12:18 the rotor loads in body axes of a step)."""


def airframe_work() -> AirframeWork:
    """Fresh work arrays for :func:`airframe_step`."""
    return AirframeWork(np.zeros((5, S.N_STATE)), np.zeros(N_DIAG), np.zeros(18))


@njit(inline="always")  # as airframe_frame, hub_motion_kernel: no call passing all of ``ap`` by value
def airframe_step(x, hub_loads, theta0_tail, wind_ned, gust_body, v_i, ap, h, wk, diag, xdot):
    """One RK4 step of length ``h`` [s] in place on ``x`` with the inputs held, then quaternion
    renormalisation.

    ``wk`` is an :class:`AirframeWork`; ``diag`` (N_DIAG,) and ``xdot`` (N_STATE,) receive the diagnostics
    and the derivative at the START of the step (what the hub motion of this frame needs). Returns the worst
    status of the four stages. The main-rotor loads go to body axes once (into ``wk.scratch[12:18]``), then
    :func:`airframe_step_body`.
    """
    body = wk.scratch[12:18]
    shaft_to_body_loads(hub_loads, ap.body_to_shaft, ap.r_hub, body, 0)
    return airframe_step_body(x, body, hub_loads[5] * ap.mr_omega, theta0_tail, wind_ned, gust_body, v_i, ap,
                              h, wk, diag, xdot)


@njit(inline="always")
def airframe_step_body(x, rotor_body, rotor_power, theta0_tail, wind_ned, gust_body, v_i, ap, h, wk, diag,
                       xdot):
    """:func:`airframe_step` with the rotor loads about O in body axes (:func:`airframe_derivs_body`)."""
    work = wk.rk
    sc = wk.scratch
    sd = wk.stage_diag
    st = airframe_derivs_body(x, rotor_body, rotor_power, theta0_tail, wind_ned, gust_body, v_i, ap, work[0],
                              diag, sc)
    for i in range(x.shape[0]):
        xdot[i] = work[0, i]
    xs = work[4]
    rk4_stage_state(x, work[0], 0.5 * h, xs)
    st = max(st, airframe_derivs_body(xs, rotor_body, rotor_power, theta0_tail, wind_ned, gust_body, v_i, ap,
                                      work[1], sd, sc))
    rk4_stage_state(x, work[1], 0.5 * h, xs)
    st = max(st, airframe_derivs_body(xs, rotor_body, rotor_power, theta0_tail, wind_ned, gust_body, v_i, ap,
                                      work[2], sd, sc))
    rk4_stage_state(x, work[2], h, xs)
    st = max(st, airframe_derivs_body(xs, rotor_body, rotor_power, theta0_tail, wind_ned, gust_body, v_i, ap,
                                      work[3], sd, sc))
    rk4_combine(x, work, h, x)
    quat_normalise(x, S.I_Q0)
    return st


@njit
def airframe_advance(x, hub_loads, theta0_tail, wind_ned, gust_body, v_i, ap, h, n, wk, diag, xdot):
    """``n`` RK4 substeps of length ``h`` [s] in one call (inputs held); ``diag``/``xdot`` are those at the
    start of the LAST substep. Stops early and returns the status at the first non-finite derivative.
    Bit-identical to ``n`` calls of :func:`airframe_step`."""
    for _ in range(n):
        st = airframe_step(x, hub_loads, theta0_tail, wind_ned, gust_body, v_i, ap, h, wk, diag, xdot)
        if st != STATUS_OK:
            return st
    return STATUS_OK


@njit
def specific_force_at(x, xdot, rx, ry, rz, g):
    """Specific force (accelerometer reading: inertial acceleration minus gravity) at the body point
    ``(rx, ry, rz)`` from the reference point, body axes [m/s^2], from the state and its derivative:
    ``a = v' + w x v + w' x r + w x (w x r) - g_body``."""
    nq = math.sqrt(x[S.I_Q0] ** 2 + x[S.I_Q1] ** 2 + x[S.I_Q2] ** 2 + x[S.I_Q3] ** 2)
    q0, q1, q2, q3 = x[S.I_Q0] / nq, x[S.I_Q1] / nq, x[S.I_Q2] / nq, x[S.I_Q3] / nq
    u, v, w = x[S.I_U], x[S.I_V], x[S.I_W]
    p, q, r = x[S.I_P], x[S.I_Q], x[S.I_R]
    dp, dq, dr = xdot[S.I_P], xdot[S.I_Q], xdot[S.I_R]
    ax = xdot[S.I_U] + q * w - r * v
    ay = xdot[S.I_V] + r * u - p * w
    az = xdot[S.I_W] + p * v - q * u
    wrx = q * rz - r * ry
    wry = r * rx - p * rz
    wrz = p * ry - q * rx
    ax += dq * rz - dr * ry + q * wrz - r * wry
    ay += dr * rx - dp * rz + r * wrx - p * wrz
    az += dp * ry - dq * rx + p * wry - q * wrx
    gx, gy, gz = ned_to_body(q0, q1, q2, q3, 0.0, 0.0, g)
    return ax - gx, ay - gy, az - gz


@njit
def tail_rotor_steady_inflow(x, theta0_tail, wind_ned, gust_body, ap):
    """Quasi-steady tail-rotor inflow at the state ``x`` (to initialise the inflow state, e.g. at trim)."""
    nq = math.sqrt(x[S.I_Q0] ** 2 + x[S.I_Q1] ** 2 + x[S.I_Q2] ** 2 + x[S.I_Q3] ** 2)
    q0, q1, q2, q3 = x[S.I_Q0] / nq, x[S.I_Q1] / nq, x[S.I_Q2] / nq, x[S.I_Q3] / nq
    p, q, r = x[S.I_P], x[S.I_Q], x[S.I_R]
    wx, wy, wz = ned_to_body(q0, q1, q2, q3, wind_ned[0], wind_ned[1], wind_ned[2])
    rr = ap.tr.r
    vx = x[S.I_U] - wx - gust_body[0] + q * rr[2] - r * rr[1]
    vy = x[S.I_V] - wy - gust_body[1] + r * rr[0] - p * rr[2]
    vz = x[S.I_W] - wz - gust_body[2] + p * rr[1] - q * rr[0]
    vt = ap.tr.omega * ap.tr.radius
    return steady_inflow(theta0_tail, math.sqrt(vx * vx + vz * vz) / vt, vy / vt, ap.tr)


@njit(inline="always")
def hub_motion_kernel(x, xdot, wind_ned, gust_body, ap, out):
    """Hub motion for the rotor contract from the state and its derivative, at the main-rotor hub of
    ``ap`` (:func:`hub_motion_at` with ``ap.r_hub`` and ``ap.body_to_shaft``).

    Writes into ``out`` (14,): shaft-axes velocity of the hub relative to the air (3) [m/s], angular
    velocity of the shaft frame (3) [rad/s], specific force at the hub (3) [m/s^2] (inertial acceleration
    minus gravity: what an accelerometer at the hub reads), angular acceleration (3) [rad/s^2], air
    density [kg/m^3], speed of sound [m/s].
    """
    hub_motion_at(x, xdot, wind_ned, gust_body, ap.r_hub, ap.body_to_shaft, ap, out)


@njit(inline="always")
def hub_motion_at(x, xdot, wind_ned, gust_body, r_hub, Sm, ap, out):
    """:func:`hub_motion_kernel` of a hub at ``r_hub`` (3,) from the reference point (body axes [m]) with
    the shaft axes ``Sm`` (3, 3) (``v_shaft = Sm v_body``): any rotor of the aircraft (``ap`` gives
    gravity and the atmosphere).

    The hub acceleration is ``a_O + w' x r + w x (w x r)`` with ``a_O = v' + w x v`` (body axes). The
    shaft frame is fixed to the body, so its rates are the body rates expressed in shaft axes.
    """
    nq = math.sqrt(x[S.I_Q0] ** 2 + x[S.I_Q1] ** 2 + x[S.I_Q2] ** 2 + x[S.I_Q3] ** 2)
    q0, q1, q2, q3 = x[S.I_Q0] / nq, x[S.I_Q1] / nq, x[S.I_Q2] / nq, x[S.I_Q3] / nq
    u, v, w = x[S.I_U], x[S.I_V], x[S.I_W]
    p, q, r = x[S.I_P], x[S.I_Q], x[S.I_R]
    dp, dq, dr = xdot[S.I_P], xdot[S.I_Q], xdot[S.I_R]
    rx, ry, rz = r_hub[0], r_hub[1], r_hub[2]
    wx, wy, wz = ned_to_body(q0, q1, q2, q3, wind_ned[0], wind_ned[1], wind_ned[2])
    # hub velocity relative to the air, body axes
    hx = u - wx - gust_body[0] + q * rz - r * ry
    hy = v - wy - gust_body[1] + r * rx - p * rz
    hz = w - wz - gust_body[2] + p * ry - q * rx
    ax, ay, az = specific_force_at(x, xdot, rx, ry, rz, ap.rb.g)
    vecs = ((hx, hy, hz), (p, q, r), (ax, ay, az), (dp, dq, dr))
    for k in range(4):
        bx, by, bz = vecs[k]
        for i in range(3):
            out[3 * k + i] = Sm[i, 0] * bx + Sm[i, 1] * by + Sm[i, 2] * bz
    _, _, rho, a_snd = atmosphere(ap.altitude0 - x[S.I_ZD], ap.dT)
    out[12] = rho
    out[13] = a_snd


@njit
def momentum_induced_velocity(thrust, u_s, v_s, w_s, rho, radius):
    """Mean induced velocity [m/s] of a rotor from Glauert's momentum theory (Padfield Eq. 3.61 type):
    ``v_i = T / (2 rho A sqrt(u^2 + v^2 + (v_i - w)^2))`` for thrust ``T`` [N] (up along the shaft) and hub
    velocity relative to the air ``(u_s, v_s, w_s)`` in shaft axes [m/s] (w_s > 0: descending).

    Solved by bisection on [0, 4 v_h] (v_h the hover value; 60 halvings); returns 0 for T <= 0. For the
    optional downwash on the empennage when the rotor model does not report its inflow. In the vortex-ring
    region (several roots) it returns one of them.
    """
    if thrust <= 0.0:
        return 0.0
    area = math.pi * radius * radius
    vh = math.sqrt(thrust / (2.0 * rho * area))
    vip2 = u_s * u_s + v_s * v_s
    lo, hi = 0.0, 4.0 * vh + abs(w_s)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        f = 2.0 * rho * area * mid * math.sqrt(vip2 + (mid - w_s) ** 2) - thrust
        if f < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(inline="always")
def airframe_frame(x, hub_loads, theta0_tail, wind_ned, gust_body, v_i, ap, h, wk, diag, xdot, gust_rec, hm):
    """One frame of the flight loop in one compiled call (each call from Python pays ~10 us of argument
    unboxing for ``ap``): :func:`airframe_step` over ``h`` with ``gust_body``, then the derivative at the new
    state into ``xdot``/``diag`` (:func:`airframe_derivs`), then the hub motion of the new state and its
    derivative with the gust ``gust_rec`` into ``hm`` (:func:`hub_motion_kernel`, (N_HUB_MOTION,); the
    loop records it with no gust). Bit-identical to the three calls. Returns the statuses
    ``(step, derivative)``."""
    body = wk.scratch[12:18]
    shaft_to_body_loads(hub_loads, ap.body_to_shaft, ap.r_hub, body, 0)
    return airframe_frame_body(x, body, hub_loads[5] * ap.mr_omega, theta0_tail, wind_ned, gust_body, v_i, ap,
                               h, wk, diag, xdot, gust_rec, hm)


@njit(inline="always")
def airframe_frame_body(x, rotor_body, rotor_power, theta0_tail, wind_ned, gust_body, v_i, ap, h, wk, diag,
                        xdot, gust_rec, hm):
    """:func:`airframe_frame` with the rotor loads about O in body axes, ``rotor_body`` (6,), and their
    power [W] (:func:`airframe_derivs_body`): what the flight kernel holds on the airframe over a frame
    for any number of rotors (``sim.core.rotors``)."""
    st = airframe_step_body(x, rotor_body, rotor_power, theta0_tail, wind_ned, gust_body, v_i, ap, h, wk,
                            diag, xdot)
    st2 = airframe_derivs_body(x, rotor_body, rotor_power, theta0_tail, wind_ned, gust_body, v_i, ap, xdot,
                               diag, wk.scratch)
    hub_motion_kernel(x, xdot, wind_ned, gust_rec, ap, hm)
    return st, st2
