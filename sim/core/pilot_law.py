"""The pilot model's law compiled: what :class:`sim.pilot.Autopilot` does per frame, on plain arrays.

The model (``sim/pilot.py``, its module docstring is the reference)::

    e      = mask * (r(t) - y(x))                    tracking errors over ERROR_CHANNELS (10)
    I'     = imask * e   (frozen where it would wind a saturated inceptor further)
    delta  = delta_trim + bias + K(V) e + Ki(V) I     inceptors, then limits and rate limits

with ``y(x)`` the tracked outputs of the airframe state (body rates through the rate-gyro low-pass),
``r(t)`` the references of the active phase (targets, ramps, profiles, holds of the value at phase
entry, attitude feed-forward of the profiles), ``K``, ``Ki`` interpolated in airspeed, bumpless phase
changes (the integral and the errors that stop being fed back go into ``bias``).

The phases and targets are data (:class:`PilotTables`, made by :func:`sim.pilot.pilot_tables` from an
``Autopilot``); the law's state is :class:`PilotState`. :func:`pilot_step` is
``Autopilot.step`` operation for operation (the same order of the floating-point operations, the gain
products through the same BLAS ``dgemv`` as NumPy's ``@``), so the commands are the Python law's bit for
bit (``tests/sim/test_pilot_law.py`` flies both on every shipped scenario). No allocation, no I/O.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit
from sim.conventions import G0
from sim.core import state as S

__all__ = ["PilotTables", "PilotState", "pilot_state", "pilot_reset", "pilot_step", "measure_kernel",
           "interp_scalar", "wrap_angle", "N_ERR", "T_PLAIN", "T_HEADING", "T_FLIGHT_PATH", "F_SPEED",
           "F_PITCH", "F_ROLL", "F_ALTITUDE", "F_YAW_RATE", "RATE_FILTER_S"]

N_ERR = 10
E_VX, E_VY, E_CLIMB, E_ALT, E_PHI, E_THETA, E_PSI, E_P, E_Q, E_R = range(N_ERR)

T_PLAIN, T_HEADING, T_FLIGHT_PATH = 0, 1, 2
"""Target kinds (``PilotTables.tg[:, 1]``): a plain quantity, the heading (delta wrapped), the flight-path
angle (its reference is a climb rate)."""
F_SPEED, F_PITCH, F_ROLL, F_ALTITUDE, F_YAW_RATE = range(5)
"""Columns of ``PilotTables.ph_flags``: the phase has a speed / pitch / roll / altitude / yaw-rate
target."""

RATE_FILTER_S = 0.02
"""Time constant [s] of the rate-gyro low-pass (``sim.pilot.RATE_FILTER_S``, the same number)."""

LO = (-1.0, -1.0, 0.0, -1.0)
HI = (1.0, 1.0, 1.0, 1.0)


class PilotTables(NamedTuple):
    """The pilot model as data (float64 unless said).

    Gains: ``speeds`` (ns,) [m/s], ``K``, ``Ki`` (ns, 4, 10), ``i_limit`` (10,), ``rate_limit`` (4,) [1/s].
    ``trim`` (4,) trim inceptors; ``wind`` (3,) steady wind NED [m/s]; ``consts`` (3,): altitude at
    z_d = 0 [m], anti-windup on (1/0), the law flies (1/0: off, the kernel skips it).
    Phases (np_ of them): ``ph_start`` (np_,) [s]; ``ph_mask``, ``ph_imask`` (np_, 10) error and
    integrator masks; ``ph_rows`` (np_, 4) 1 for closed-loop inceptors; ``ph_flags`` (np_, 5) int64
    (``F_*``); ``ph_tg`` (np_ + 1,) int64 the phase's targets are rows ``ph_tg[j]:ph_tg[j + 1]`` of ``tg``,
    in the order they are evaluated (the flight path last).
    Targets: ``tg`` (nt, 4): error channel, kind (``T_*``), value (NaN: hold the entry value), ramp [s];
    ``tg_prof`` (nt, 2) int64: offset and length of its profile in ``prof_t``, ``prof_v`` (times [s] from
    phase entry, values SI; length 0: no profile)."""

    speeds: np.ndarray
    K: np.ndarray
    Ki: np.ndarray
    i_limit: np.ndarray
    rate_limit: np.ndarray
    trim: np.ndarray
    wind: np.ndarray
    consts: np.ndarray
    ph_start: np.ndarray
    ph_mask: np.ndarray
    ph_imask: np.ndarray
    ph_rows: np.ndarray
    ph_flags: np.ndarray
    ph_tg: np.ndarray
    tg: np.ndarray
    tg_prof: np.ndarray
    prof_t: np.ndarray
    prof_v: np.ndarray


class PilotState(NamedTuple):
    """The law's state (``Autopilot`` attributes of the same names) and work arrays.

    ``integ`` (10,) integrators; ``bias`` (4,); ``u_fb`` (4,) the rate-limited feedback; ``sat`` (4,) in
    {-1, 0, 1}; ``rates`` (3,) the filtered body rates [rad/s]; ``ref``, ``err`` (10,) the last reference
    and error; ``y0`` (10,) the outputs at phase entry; ``iphase`` (1,) int64 the active phase; ``t0``
    (1,) its entry time [s]; ``cmd`` (4,) the last commands. Work: ``y``, ``r``, ``e``, ``slope``,
    ``e_old``, ``v10`` (10,), ``K``, ``Ki`` (4, 10), ``a4``, ``b4``, ``old_fb`` (4,), ``meas`` (1,) the
    last measured airspeed [m/s]."""

    integ: np.ndarray
    bias: np.ndarray
    u_fb: np.ndarray
    sat: np.ndarray
    rates: np.ndarray
    ref: np.ndarray
    err: np.ndarray
    y0: np.ndarray
    iphase: np.ndarray
    t0: np.ndarray
    cmd: np.ndarray
    y: np.ndarray
    r: np.ndarray
    e: np.ndarray
    slope: np.ndarray
    e_old: np.ndarray
    v10: np.ndarray
    K: np.ndarray
    Ki: np.ndarray
    a4: np.ndarray
    b4: np.ndarray
    old_fb: np.ndarray
    meas: np.ndarray


def pilot_state() -> PilotState:
    """A zeroed :class:`PilotState`."""
    z = np.zeros
    return PilotState(z(N_ERR), z(4), z(4), z(4), z(3), z(N_ERR), z(N_ERR), z(N_ERR), z(1, np.int64), z(1),
                      z(4), z(N_ERR), z(N_ERR), z(N_ERR), z(N_ERR), z(N_ERR), z(N_ERR), z((4, N_ERR)),
                      z((4, N_ERR)), z(4), z(4), z(4), z(1))


@njit
def wrap_angle(a):
    """``a`` [rad] wrapped to [-pi, pi) (Python's floored modulo, as ``sim.pilot._wrap``)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


@njit
def interp_scalar(x, xp, fp, off, n):
    """``np.interp(x, xp[off:off + n], fp[off:off + n])`` for a scalar ``x`` (increasing ``xp``), with
    NumPy's arithmetic: held outside, the left value at a knot, ``slope * (x - x_j) + f_j`` inside."""
    if n == 1:
        return fp[off]
    if x < xp[off]:
        return fp[off]
    last = off + n - 1
    if x > xp[last]:
        return fp[last]
    j = off
    while j < last and xp[j + 1] <= x:
        j += 1
    if j == last:
        return fp[last]
    if xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    res = slope * (x - xp[j]) + fp[j]
    if math.isnan(res):
        res = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(res) and fp[j] == fp[j + 1]:
            res = fp[j]
    return res


@njit(inline="always")
def measure_kernel(x, altitude0, wind, y):
    """``sim.pilot.measure`` of the packed airframe state ``x``: the tracked outputs into ``y`` (10,);
    returns the true airspeed [m/s]."""
    u, v, w = x[S.I_U], x[S.I_V], x[S.I_W]
    p, q, r = x[S.I_P], x[S.I_Q], x[S.I_R]
    q0, q1, q2, q3 = x[S.I_Q0], x[S.I_Q1], x[S.I_Q2], x[S.I_Q3]
    nq = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q0, q1, q2, q3 = q0 / nq, q1 / nq, q2 / nq, q3 / nq
    r00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    r01 = 2 * (q1 * q2 - q0 * q3)
    r02 = 2 * (q1 * q3 + q0 * q2)
    r10 = 2 * (q1 * q2 + q0 * q3)
    r11 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    r12 = 2 * (q2 * q3 - q0 * q1)
    r20 = 2 * (q1 * q3 - q0 * q2)
    r21 = 2 * (q2 * q3 + q0 * q1)
    r22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    vn = r00 * u + r01 * v + r02 * w
    ve = r10 * u + r11 * v + r12 * w
    vd = r20 * u + r21 * v + r22 * w
    an, ae, ad = vn - wind[0], ve - wind[1], vd - wind[2]
    theta = -math.asin(max(-1.0, min(1.0, r20)))
    phi = math.atan2(r21, r22)
    psi = math.atan2(r10, r00)
    c, s = math.cos(psi), math.sin(psi)
    y[0] = an * c + ae * s
    y[1] = -an * s + ae * c
    y[2] = -vd
    y[3] = altitude0 - x[S.I_ZD]
    y[4] = phi
    y[5] = theta
    y[6] = psi
    y[7] = p
    y[8] = q
    y[9] = r
    return math.sqrt(an * an + ae * ae + ad * ad)


@njit(inline="always")
def _gains_at(tb, airspeed, K, Ki):
    """``PilotGains.at``: K, Ki (4, 10) interpolated linearly in airspeed, held at the ends."""
    sp = tb.speeds
    n = sp.shape[0]
    if n == 1 or airspeed <= sp[0]:
        K[:, :] = tb.K[0]
        Ki[:, :] = tb.Ki[0]
        return
    if airspeed >= sp[n - 1]:
        K[:, :] = tb.K[n - 1]
        Ki[:, :] = tb.Ki[n - 1]
        return
    k = 0
    while k + 1 < n and sp[k + 1] <= airspeed:
        k += 1
    w = (airspeed - sp[k]) / (sp[k + 1] - sp[k])
    for a in range(4):
        for b in range(N_ERR):
            K[a, b] = (1 - w) * tb.K[k, a, b] + w * tb.K[k + 1, a, b]
            Ki[a, b] = (1 - w) * tb.Ki[k, a, b] + w * tb.Ki[k + 1, a, b]


@njit(inline="always")
def _references(tb, st, t, y, r):
    """``Autopilot.references`` of the active phase into ``r`` (10,)."""
    j = st.iphase[0]
    y0 = st.y0
    for c in range(N_ERR):
        r[c] = y0[c]
    r[E_P] = 0.0
    r[E_Q] = 0.0
    r[E_R] = 0.0
    r[E_CLIMB] = 0.0
    tau = t - st.t0[0]
    slope = st.slope
    for c in range(N_ERR):
        slope[c] = 0.0
    flags = tb.ph_flags[j]
    for it in range(tb.ph_tg[j], tb.ph_tg[j + 1]):
        ch = int(tb.tg[it, 0])
        kind = int(tb.tg[it, 1])
        value = tb.tg[it, 2]
        ramp = tb.tg[it, 3]
        if kind == T_FLIGHT_PATH:
            start = math.atan2(y0[E_CLIMB], max(abs(y0[E_VX]), 1e-6))
        else:
            start = y0[ch]
        goal = start if math.isnan(value) else value
        delta = wrap_angle(goal - start) if kind == T_HEADING else goal - start
        off = tb.tg_prof[it, 0]
        npf = tb.tg_prof[it, 1]
        if npf > 0:
            val = interp_scalar(tau, tb.prof_t, tb.prof_v, off, npf)
            k = 0  # np.searchsorted(times, tau, side="right")
            while k < npf and tb.prof_t[off + k] <= tau:
                k += 1
            if 0 < k < npf:
                slope[ch] = ((tb.prof_v[off + k] - tb.prof_v[off + k - 1])
                             / (tb.prof_t[off + k] - tb.prof_t[off + k - 1]))
        elif ramp > 0 and tau < ramp:
            val = start + delta * max(tau, 0.0) / ramp
            slope[ch] = delta / ramp
        else:
            val = start + delta
        if kind == T_FLIGHT_PATH:
            vref = r[E_VX] if flags[F_SPEED] != 0 else y[E_VX]
            r[E_CLIMB] = vref * math.tan(val)
        else:
            r[ch] = val
    if flags[F_ALTITUDE] != 0:
        r[E_CLIMB] = slope[E_ALT]
    if flags[F_YAW_RATE] != 0:
        r[E_PSI] = y[E_PSI]
    if flags[F_PITCH] == 0 and slope[E_VX] != 0.0:
        r[E_THETA] -= math.atan(slope[E_VX] / G0)
    if flags[F_ROLL] == 0 and flags[F_YAW_RATE] != 0:
        r[E_PHI] += math.atan(y[E_VX] * r[E_R] / G0)


@njit(inline="always")
def _enter(tb, st, j, t, y):
    st.iphase[0] = j
    st.t0[0] = t
    for c in range(N_ERR):
        st.y0[c] = y[c]


@njit
def pilot_reset(tb, st, x, t):
    """``Autopilot.reset``: start at time ``t`` [s] from the airframe state ``x``: integrators, bias,
    feedback and saturation zero, the phase active at ``t`` entered, the filtered rates at the measured
    ones."""
    y = st.y
    measure_kernel(x, tb.consts[0], tb.wind, y)
    for c in range(N_ERR):
        st.integ[c] = 0.0
        st.ref[c] = y[c]
        st.err[c] = 0.0
    for c in range(4):
        st.bias[c] = 0.0
        st.u_fb[c] = 0.0
        st.sat[c] = 0.0
    j = 0
    for k in range(tb.ph_start.shape[0]):
        if tb.ph_start[k] <= t:
            j = k
    _enter(tb, st, j, t, y)
    st.rates[0] = y[E_P]
    st.rates[1] = y[E_Q]
    st.rates[2] = y[E_R]


@njit  # not inlined: compiled once for every flight kernel (its types do not depend on the rotors)
def pilot_step(tb, st, x, t, dt, scheduled):
    """``Autopilot.step``: the inceptor commands of the frame starting at ``t`` [s], lasting ``dt`` [s], from
    the airframe state ``x`` at its start, with the scheduled inceptor increments ``scheduled`` (4,) (added
    to trim, not rate limited), into ``st.cmd`` (4,) (within the inceptor limits); updates the state."""
    y = st.y
    airspeed = measure_kernel(x, tb.consts[0], tb.wind, y)
    st.meas[0] = airspeed
    g = 1.0 - math.exp(-dt / RATE_FILTER_S)
    for c in range(3):
        st.rates[c] += g * (y[E_P + c] - st.rates[c])
        y[E_P + c] = st.rates[c]
    K, Ki = st.K, st.Ki
    _gains_at(tb, airspeed, K, Ki)
    a4, b4 = st.a4, st.b4
    # phase switch: bumpless transfer of the integral and of errors that stop being fed back
    j = st.iphase[0]
    nxt = j + 1
    if nxt < tb.ph_start.shape[0] and t >= tb.ph_start[nxt] - 1e-12:
        e_old = st.e_old
        r = st.r
        _references(tb, st, t, y, r)
        m_old = tb.ph_mask[j]
        for c in range(N_ERR):
            e_old[c] = m_old[c] * (r[c] - y[c])
        e_old[E_PSI] = wrap_angle(e_old[E_PSI])
        rows_old = tb.ph_rows[j]
        np.dot(K, e_old, a4)
        np.dot(Ki, st.integ, b4)
        old_fb = st.old_fb
        for c in range(4):
            old_fb[c] = st.bias[c] + rows_old[c] * (a4[c] + b4[c])
        _enter(tb, st, nxt, t, y)
        new_mask = tb.ph_mask[nxt]
        leaving = st.v10
        for c in range(N_ERR):
            leaving[c] = e_old[c] * (1.0 - new_mask[c])
        np.dot(Ki, st.integ, a4)
        np.dot(K, leaving, b4)
        new_rows = tb.ph_rows[nxt]
        for c in range(4):
            bias = st.bias[c] + rows_old[c] * (a4[c] + b4[c])
            st.bias[c] = bias if new_rows[c] > 0 else old_fb[c]
        for c in range(N_ERR):
            st.integ[c] = 0.0
    j = st.iphase[0]
    r = st.r
    _references(tb, st, t, y, r)
    e = st.e
    mask = tb.ph_mask[j]
    for c in range(N_ERR):
        e[c] = mask[c] * (r[c] - y[c])
    e[E_PSI] = wrap_angle(e[E_PSI])
    for c in range(N_ERR):
        st.ref[c] = r[c]
        st.err[c] = e[c]
    rows = tb.ph_rows[j]
    np.dot(K, e, a4)
    np.dot(Ki, st.integ, b4)
    any_sat = False
    for c in range(4):
        fb = st.bias[c] + rows[c] * (a4[c] + b4[c])
        step_max = tb.rate_limit[c] * dt
        fb_limited = min(max(fb, st.u_fb[c] - step_max), st.u_fb[c] + step_max)
        d = fb - fb_limited
        rate_sat = 1.0 if d > 0.0 else (-1.0 if d < 0.0 else 0.0)
        st.u_fb[c] = fb_limited
        raw = tb.trim[c] + fb_limited + scheduled[c]
        lo, hi = LO[c], HI[c]
        st.cmd[c] = min(max(raw, lo), hi)
        sat = (1.0 if raw >= hi else 0.0) - (1.0 if raw <= lo else 0.0)
        if sat == 0:
            sat = rate_sat
        st.sat[c] = sat
        if sat != 0:
            any_sat = True
    imask = tb.ph_imask[j]
    lim = tb.i_limit
    for c in range(N_ERR):
        de = imask[c] * e[c]
        if tb.consts[1] != 0.0 and any_sat:
            # clamping: do not integrate an error that pushes a saturated inceptor further
            for a in range(4):
                push = Ki[a, c] * e[c] * rows[a]
                s_ = st.sat[a]
                if (s_ > 0 and push > 0) or (s_ < 0 and push < 0):
                    de = 0.0
                    break
        st.integ[c] = min(max(st.integ[c] + de * dt, -lim[c]), lim[c])
