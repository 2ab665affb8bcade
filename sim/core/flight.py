"""The whole flight-loop frame as one compiled kernel flying blocks of frames per call (docs/flight_loop.md).

Frame ``k`` (start time ``t_k = k dt``) of :func:`flight_frames`:

1. inputs: the pilot model's commands (:func:`sim.core.pilot_law.pilot_step`, which adds the scheduled
   inceptor increments), else trim + the scheduled increments; a ground station's input on the axes it
   controls (direct), or its deflections from trim on top of the pilot model (SAS) (:class:`GcsInput`,
   written by the Python side before the frame);
2. actuators: the inceptors clipped to their travel, mixed into every actuator channel's normalised
   travel ``s = g0 + G [lat, lon, coll, ped]`` and command ``lo + s (hi - lo)``, rate limited, kept in
   range; the channel's pitch this frame = the actuator + its scheduled direct increment
   (:class:`Actuators`);
3. turbulence (Dryden, deterministic given the seed): the rotors see the gust of the frame start, the
   airframe the gust of this frame;
4. every rotor of the list stepped by its coupling rule (:func:`sim.core.rotors.step_rotors`);
5. the airframe RK4 with the rotors' held loads about the reference point, the derivative at the new
   state and the record hub motion (:func:`sim.core.airframe.airframe_frame_body`), and a check that the
   new state is finite;
6. the record row of the new state (:func:`record_row`, the columns of ``sim.io.frame.VEHICLE_CHANNELS``
   then each rotor's own channels), then the stop checks over that row
   (:class:`sim.core.stop_table.StopTable`).

:func:`flight_frames` is a compiled generator: each resume flies frames ``ctl[C_K]`` .. ``ctl[C_END] - 1``
and stops early at the first event that needs Python (bits of ``ctl[C_EVENT]``): a stop condition, a ROM's
out-of-envelope flag changing (logging), an error (non-finite inceptor, a rotor's failure, the airframe
diverged: the frame is not flown, its row not written), the end of the flight. Its arguments stay in its
compiled state, so a call costs one resume (a paced flight or one with a ground station flies one frame per
resume, a headless one blocks of frames). Everything lives in the arrays it is given: the same flight gives
the same numbers bit for bit whatever the blocks. No allocation, no I/O, no raise.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit
from sim.core import state as S
from sim.core.actuators import STATUS_NAN, _clip_inceptors
from sim.core.airframe import D_AIRSPEED, D_TR_POWER, STATUS_NONFINITE, STATUS_OK, airframe_frame_body
from sim.core.pilot_law import pilot_step
from sim.core.rotors import RS_OK, rotor_state_values, step_rotors
from sim.core.stop_table import first_crossed as _first_crossed
from sim.core.wind import dryden_step

__all__ = [
    "FlightPlan", "Actuators", "GcsInput", "FlightVars", "Turbulence", "Record",
    "flight_frames", "fly_frames", "record_row", "C_K", "C_END", "C_EVENT", "C_ERROR", "C_ROTOR",
    "C_CODE", "C_ROW0", "C_BASE", "C_LAST", "N_CTL", "E_BLOCK", "E_FLAG", "E_STOP", "E_ERROR", "E_END",
    "ERR_INCEPTOR", "ERR_ROTOR", "ERR_AIRFRAME", "GCS_NONE", "GCS_DIRECT", "GCS_SAS",
    "first_crossed", "N_VEHICLE", "REC_T", "REC_INC", "REC_PITCH", "REC_HUB", "REC_POWER", "REC_MU",
    "REC_OE", "REC_FRAME_WALL",
]

# the control array ``ctl`` (int64)
C_K = 0
"""The next frame to fly."""
C_END = 1
"""Fly frames up to (not including) this one in this call."""
C_EVENT = 2
"""The events of the call (``E_*`` bits)."""
C_ERROR = 3
"""With ``E_ERROR``: what failed (``ERR_*``)."""
C_ROTOR = 4
"""With ``ERR_ROTOR``: the rotor (its place in the list)."""
C_CODE = 5
"""With ``ERR_ROTOR``: the rotor code (``sim.core.rotors.RS_*``); with ``ERR_AIRFRAME``: the step and
derivative statuses (``10 * step + derivative``)."""
C_ROW0 = 6
"""1: the next call writes row 0 (the state as it is, the inceptors ``act.inc``, pitches ``act.out``, the
rotors' loads and power as set) and flies nothing; reset to 0."""
C_BASE = 7
"""The frame whose start is row 0 of the per-frame arrays (``FlightPlan``, ``Turbulence.noise``,
``Record.rows``): they hold a window of the flight, frames ``C_BASE`` .. ``C_BASE + len - 1``; 0 when they
hold the whole flight. The Python side moves the window (a flight of any length in fixed memory)."""
C_LAST = 8
"""The number of frames of the whole flight (``E_END`` after frame ``C_LAST - 1``)."""
N_CTL = 9

E_BLOCK = 1
"""Frame ``ctl[C_END] - 1`` was flown."""
E_FLAG = 2
"""A ROM's out-of-envelope flag changed at the last frame flown (``RotorSet.flag`` against ``flag_seen``)."""
E_STOP = 4
"""A stop condition holds on the row of the last frame flown."""
E_ERROR = 8
"""Frame ``ctl[C_K]`` could not be flown (``ctl[C_ERROR]``); nothing of it was kept but the rotor's status."""
E_END = 16
"""The last frame of the flight was flown."""

ERR_INCEPTOR, ERR_ROTOR, ERR_AIRFRAME = 1, 2, 3

GCS_NONE, GCS_DIRECT, GCS_SAS = 0, 1, 2

# columns of the vehicle part of the record (sim.io.frame.VEHICLE_CHANNELS; tests check they agree)
REC_T = 0
REC_POS = 1  # x_n, y_e, z_d, alt
REC_VEL = 5  # u v w p q r
REC_QUAT = 11
REC_EULER = 15
REC_VNED = 18
REC_ACC = 21
REC_AIRSPEED = 24
REC_INC = 25
REC_PITCH = 29
REC_HUB = 33
REC_POWER = 39
REC_MU = 40
REC_OE = 43
REC_FRAME_WALL = 44
N_VEHICLE = 45


class FlightPlan(NamedTuple):
    """Per-frame inputs of ``n`` frames of a flight (the whole flight, or a window of it from frame
    ``ctl[C_BASE]``; index ``k - ctl[C_BASE]``): ``times`` (n + 1,) frame start times [s]; ``inc``
    (n, 4) the scheduled inceptor increments; ``inc_plan`` (n, 4) trim + those (the inceptors without the
    pilot model); ``pitch`` (n, n_channels) the scheduled direct pitch increments of each actuator channel
    [rad]; ``dt`` (1,) the frame length [s]."""

    times: np.ndarray
    inc: np.ndarray
    inc_plan: np.ndarray
    pitch: np.ndarray
    dt: np.ndarray


class Actuators(NamedTuple):
    """The actuator channels (``n_ch``; the Bo-105: theta0, theta1s, theta1c, theta0_tail): ranges ``lo``,
    ``hi`` [rad], rate limits ``rate`` [rad/s], the mixing ``g0`` (n_ch,), ``G`` (n_ch, 4) from the clipped
    inceptors to each channel's normalised travel (module docstring); state ``pitch`` (n_ch,) [rad]; per
    frame ``cmd`` (n_ch,) the commands, ``out`` (n_ch,) the pitches applied (actuator + scheduled
    increment), ``inc`` (4,) the clipped inceptors; ``tail`` (1,) int64 the tail rotor's channel (-1:
    none)."""

    lo: np.ndarray
    hi: np.ndarray
    rate: np.ndarray
    g0: np.ndarray
    G: np.ndarray
    pitch: np.ndarray
    cmd: np.ndarray
    out: np.ndarray
    inc: np.ndarray
    tail: np.ndarray


class GcsInput(NamedTuple):
    """A ground station's input for the next frame (written by the Python side): ``mode`` (1,) int64
    (``GCS_NONE`` no axis controlled, ``GCS_DIRECT``, ``GCS_SAS``), ``active`` (4,) 1.0 on the axes it
    controls, ``val`` (4,) its inceptors."""

    mode: np.ndarray
    active: np.ndarray
    val: np.ndarray


class FlightVars(NamedTuple):
    """The airframe's per-frame arrays: state ``x`` and derivative ``xdot`` (N_STATE,), ``diag`` (N_DIAG,),
    steady ``wind`` (3,) NED [m/s], gusts (3,) body axes [m/s] ``gust`` (this frame's, on the airframe),
    ``gust_hub`` (the frame start's, on the rotors), ``gust_rec`` (zeros: the recorded hub motion has
    none), ``hm_rec`` (N_HUB_MOTION,) the hub motion of the new state at the first rotor's hub (``ap``'s),
    ``inc`` (4,) work, ``wk`` the airframe work (``sim.core.airframe.airframe_work``)."""

    x: np.ndarray
    xdot: np.ndarray
    diag: np.ndarray
    wind: np.ndarray
    gust: np.ndarray
    gust_hub: np.ndarray
    gust_rec: np.ndarray
    hm_rec: np.ndarray
    inc: np.ndarray
    wk: tuple


class Turbulence(NamedTuple):
    """Dryden turbulence: ``on`` (1,) int64, ``noise`` (n, 5) the white noise of every frame of the window
    (``sim.core.wind.dryden_noise``; (0, 5) when off), ``dp`` the ``DrydenParams``, ``xt`` (5,) the filter
    states."""

    on: np.ndarray
    noise: np.ndarray
    dp: tuple
    xt: np.ndarray


class Record(NamedTuple):
    """Where the frame rows go: ``rows`` (n + 1, n_columns) (row k + 1 - ``ctl[C_BASE]`` after frame k);
    ``chan_cols``
    (n_ch,) int64 the column of each actuator channel's pitch; ``load_cols`` (n_rotors,) int64 the column
    of each rotor's six loads (rotor 0: ``hub_X``; -1: not recorded); ``state_cols`` (n_rotors,) int64 the
    first column of each rotor's state channels (-1: none); ``consts`` (1,): the first rotor's
    1 / (Omega R) [s/m] (the mu channels); work ``R`` (3, 3), ``v3``, ``o3`` (3,)."""

    rows: np.ndarray
    chan_cols: np.ndarray
    load_cols: np.ndarray
    state_cols: np.ndarray
    consts: np.ndarray
    R: np.ndarray
    v3: np.ndarray
    o3: np.ndarray


@njit  # not inlined: the kernel calls it twice (row 0, every frame)
def record_row(row, t, x, xdot, diag, inc, rs, roms, fulls, hm_rec, ap, rec, pitch):
    """The record row of the state ``x`` (derivative ``xdot``, diagnostics ``diag``, first rotor's hub
    motion without gust ``hm_rec``) at time ``t`` [s] with the clipped inceptors ``inc`` (4,), the
    actuator channels' pitches ``pitch`` and the rotors' loads ``rs.loads`` (end of the step) and power
    ``rs.power[1]``: what ``sim.io.frame.VEHICLE_CHANNELS`` says, then the rotors' state channels
    (``frame_wall`` is the Python side's)."""
    q0, q1, q2, q3 = x[S.I_Q0], x[S.I_Q1], x[S.I_Q2], x[S.I_Q3]
    qv = x[S.I_Q0:S.I_Q3 + 1]
    nq = math.sqrt(np.dot(qv, qv))  # np.linalg.norm
    q0n, q1n, q2n, q3n = q0 / nq, q1 / nq, q2 / nq, q3 / nq
    R = rec.R
    R[0, 0] = q0n * q0n + q1n * q1n - q2n * q2n - q3n * q3n
    R[0, 1] = 2 * (q1n * q2n - q0n * q3n)
    R[0, 2] = 2 * (q1n * q3n + q0n * q2n)
    R[1, 0] = 2 * (q1n * q2n + q0n * q3n)
    R[1, 1] = q0n * q0n - q1n * q1n + q2n * q2n - q3n * q3n
    R[1, 2] = 2 * (q2n * q3n - q0n * q1n)
    R[2, 0] = 2 * (q1n * q3n - q0n * q2n)
    R[2, 1] = 2 * (q2n * q3n + q0n * q1n)
    R[2, 2] = q0n * q0n - q1n * q1n - q2n * q2n + q3n * q3n
    theta = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    phi = math.atan2(R[2, 1], R[2, 2])
    psi = math.atan2(R[1, 0], R[0, 0])
    v3 = rec.v3
    u, v, w = x[S.I_U], x[S.I_V], x[S.I_W]
    v3[0], v3[1], v3[2] = u, v, w
    vned = rec.o3
    np.dot(R, v3, vned)  # R @ v (NumPy's BLAS dgemv)
    p, qq, r = x[S.I_P], x[S.I_Q], x[S.I_R]
    ax = xdot[S.I_U] + qq * w - r * v
    ay = xdot[S.I_V] + r * u - p * w
    az = xdot[S.I_W] + p * v - qq * u
    g = ap.rb.g
    row[REC_T] = t
    row[1] = x[S.I_XN]
    row[2] = x[S.I_YE]
    row[3] = x[S.I_ZD]
    row[4] = ap.altitude0 - x[S.I_ZD]
    row[5] = u
    row[6] = v
    row[7] = w
    row[8] = p
    row[9] = qq
    row[10] = r
    row[11] = q0
    row[12] = q1
    row[13] = q2
    row[14] = q3
    row[15] = phi
    row[16] = theta
    row[17] = psi
    row[18] = vned[0]
    row[19] = vned[1]
    row[20] = vned[2]
    row[21] = ax - R[2, 0] * g
    row[22] = ay - R[2, 1] * g
    row[23] = az - R[2, 2] * g
    row[REC_AIRSPEED] = diag[D_AIRSPEED]
    for j in range(4):
        row[REC_INC + j] = inc[j]
    cc = rec.chan_cols
    for j in range(cc.shape[0]):
        if cc[j] >= 0:
            row[cc[j]] = pitch[j]
    lc = rec.load_cols
    for i in range(lc.shape[0]):
        if lc[i] >= 0:
            for j in range(6):
                row[lc[i] + j] = rs.loads[i, j]
    row[REC_POWER] = rs.power[1] + diag[D_TR_POWER]
    mu_scale = rec.consts[0]
    row[REC_MU] = hm_rec[0] * mu_scale
    row[REC_MU + 1] = hm_rec[1] * mu_scale
    row[REC_MU + 2] = -hm_rec[2] * mu_scale
    oe = 0.0
    for i in range(rs.flag.shape[0]):
        if rs.flag[i] != 0:
            oe = 1.0
    row[REC_OE] = oe
    rotor_state_values(rs, roms, fulls, row, rec.state_cols)


first_crossed = njit(inline="always")(_first_crossed)
"""The compiled :func:`sim.core.stop_table.first_crossed` (the same function)."""


@njit(inline="always")
def _frame(ctl, plan, act, gcs, fv, turb, ap, rs, roms, fulls, tb, ps, rec, stops, trace):
    """Frame ``ctl[C_K]`` (module docstring); returns its event bits (0: flown, nothing to report)."""
    k = ctl[C_K]
    w = k - ctl[C_BASE]  # the frame's place in the window of per-frame arrays
    t = plan.times[w]
    dt = plan.dt[0]
    inc = fv.inc
    # 1. inputs
    if tb.consts[2] != 0.0:
        pilot_step(tb, ps, fv.x, t, dt, plan.inc[w])
        for j in range(4):
            inc[j] = ps.cmd[j]
    else:
        for j in range(4):
            inc[j] = plan.inc_plan[w, j]
    mode = gcs.mode[0]
    if mode != GCS_NONE:
        if mode == GCS_SAS and tb.consts[2] != 0.0:
            for j in range(4):
                m = gcs.val[j] if gcs.active[j] != 0.0 else tb.trim[j]
                inc[j] = inc[j] + (m - tb.trim[j])
        else:
            for j in range(4):
                if gcs.active[j] != 0.0:
                    inc[j] = gcs.val[j]
    # 2. actuators
    a, b, c, d, st_a = _clip_inceptors(inc)
    if st_a == STATUS_NAN:
        ctl[C_ERROR] = ERR_INCEPTOR
        return E_ERROR
    ai = act.inc
    ai[0], ai[1], ai[2], ai[3] = a, b, c, d
    for j in range(act.pitch.shape[0]):
        G = act.G[j]
        s = act.g0[j] + G[0] * a + G[1] * b + G[2] * c + G[3] * d
        lo, hi = act.lo[j], act.hi[j]
        cmd = lo + s * (hi - lo)
        act.cmd[j] = cmd
        dmax = act.rate[j] * dt
        dp = min(dmax, max(-dmax, cmd - act.pitch[j]))
        act.pitch[j] = min(hi, max(lo, act.pitch[j] + dp))
        act.out[j] = act.pitch[j] + plan.pitch[w, j]
    # 3. turbulence
    if turb.on[0] != 0:
        for j in range(3):
            fv.gust_hub[j] = fv.gust[j]
        dryden_step(turb.xt, fv.diag[D_AIRSPEED], dt, turb.noise[w], turb.dp, fv.gust)
    # 4. rotors
    code, i = step_rotors(rs, roms, fulls, fv.x, fv.xdot, fv.wind, fv.gust_hub, ap, dt, act.out, trace, k)
    if code != RS_OK:
        ctl[C_ERROR] = ERR_ROTOR
        ctl[C_ROTOR] = i
        ctl[C_CODE] = code
        return E_ERROR
    # 5. airframe
    x = fv.x
    tail = act.tail[0]
    th_tail = act.out[tail] if tail >= 0 else 0.0
    st, st2 = airframe_frame_body(x, rs.body, rs.power[0], th_tail, fv.wind, fv.gust, 0.0, ap, dt, fv.wk,
                                  fv.diag, fv.xdot, fv.gust_rec, fv.hm_rec)
    if st == STATUS_OK:
        for j in range(x.shape[0]):
            if not math.isfinite(x[j]):
                st = STATUS_NONFINITE
                break
    if st != STATUS_OK or st2 != STATUS_OK:
        ctl[C_ERROR] = ERR_AIRFRAME
        ctl[C_CODE] = 10 * st + st2
        return E_ERROR
    # 6. record, stop checks
    row = rec.rows[w + 1]
    record_row(row, plan.times[w + 1], x, fv.xdot, fv.diag, act.inc, rs, roms, fulls, fv.hm_rec, ap, rec,
               act.out)
    k += 1
    ctl[C_K] = k
    ev = 0
    for i in range(rs.flag.shape[0]):
        if rs.flag[i] != rs.flag_seen[i]:
            ev |= E_FLAG
    if first_crossed(stops, row) >= 0:
        ev |= E_STOP
    if k >= ctl[C_LAST]:
        ev |= E_END
    return ev


@njit(inline="always")
def fly_frames(ctl, plan, act, gcs, fv, turb, ap, rs, roms, fulls, tb, ps, rec, stops, trace):
    """Fly frames ``ctl[C_K]`` .. ``ctl[C_END] - 1``, stopping after the first frame with an event (module
    docstring); the events in ``ctl[C_EVENT]`` (``E_BLOCK`` when the block was flown to its end).

    Arguments: ``ctl`` (N_CTL,) int64; ``plan`` :class:`FlightPlan`; ``act`` :class:`Actuators`; ``gcs``
    :class:`GcsInput`; ``fv`` :class:`FlightVars`; ``turb`` :class:`Turbulence`; ``ap``
    ``sim.core.airframe.AirframeParams``; ``rs``, ``roms``, ``fulls`` the rotors
    (:mod:`sim.core.rotors`); ``tb``, ``ps`` the pilot model (:mod:`sim.core.pilot_law`; flown when
    ``tb.consts[2]`` is 1); ``rec`` :class:`Record`; ``stops`` :class:`sim.core.stop_table.StopTable`;
    ``trace`` (n, n_rotors, N_TRACE) the rotors' inputs per frame (or (0, n_rotors, N_TRACE)).
    """
    if ctl[C_ROW0] != 0:
        ctl[C_ROW0] = 0
        record_row(rec.rows[0], plan.times[0], fv.x, fv.xdot, fv.diag, act.inc, rs, roms, fulls, fv.hm_rec,
                   ap, rec, act.out)
        ctl[C_EVENT] = 0
        return
    ev = 0
    while ctl[C_K] < ctl[C_END]:
        ev = _frame(ctl, plan, act, gcs, fv, turb, ap, rs, roms, fulls, tb, ps, rec, stops, trace)
        if ev != 0:
            break
    if ctl[C_K] >= ctl[C_END] and ev & E_ERROR == 0:
        ev |= E_BLOCK
    ctl[C_EVENT] = ev


# no reference counting: the frame allocates nothing, and counting its ~170 argument arrays up and down
# on every resume and inlined frame was most of a frame's cost; the caller keeps the arrays alive
# (sim.loop._Kernel); the callees that are not inlined keep it (rotor_db.jit.NUMBA_OPTIONS)
@njit(_nrt=False)
def flight_frames(ctl, plan, act, gcs, fv, turb, ap, rs, roms, fulls, tb, ps, rec, stops, trace):
    """:func:`fly_frames` as a compiled generator: each ``next()`` flies one call's frames and yields
    ``ctl[C_EVENT]``. The arguments are given once (the same objects, updated in place): a resume costs
    no argument unboxing. Endless: the Python side stops calling it."""
    while True:
        fly_frames(ctl, plan, act, gcs, fv, turb, ap, rs, roms, fulls, tb, ps, rec, stops, trace)
        yield ctl[C_EVENT]
