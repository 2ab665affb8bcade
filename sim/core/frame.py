"""The physics of one flight-loop frame with the ROM main rotor as one compiled call (the frame of sim.loop).

:func:`rom_airframe_frame` = what :meth:`sim.loop.Flight.run` does per frame between the actuators and
the record, for a :class:`sim.rotor.rom.RomRotor`:

1. the hub motion at the middle of the frame, predicted from the state and its derivative at the frame
   start, ``x + (dt/2) x'``, with the angular-acceleration part zeroed
   (:func:`sim.core.airframe.hub_motion_kernel` on ``xdot`` with ``p' = q' = r' = 0``: the blades'
   rotational inertia is carried by the rigid body, see ``sim/airframe.py``, and the database is identified
   without hub angular acceleration);
2. the ROM rotor step (:func:`sim.core.rom_step.rom_step`) with that hub motion and the blade pitches
   held over the frame;
3. :func:`sim.core.airframe.airframe_frame`: RK4 over the frame with the rotor's hub loads averaged over
   the step (``RomStepState.loads_mean``), the derivative at the new state, the hub motion of the new
   state (the record's).

Why the middle and the mean: the airframe and the rotor exchange held values once per frame; holding the
start-of-frame hub motion lags the rotor's inputs by half a frame, and holding the end-of-step loads leads
its dynamic response by half a frame. Centred, the coupling is second-order accurate: at 200 Hz the
responses to 0.1 deg steps of the blade pitches match the continuous linear model (``sim.linearize``)
within 1.4 % on axis, against 2.2-8 % with the start-of-frame motion and end-of-step loads
(``docs/linearize.md``).

and a check that the new state is finite (folded into the step status). Bit-identical to those calls
made one by one (the kernels are the same; tested in ``tests/sim/core/test_frame.py`` and
``tests/sim/test_loop_rom.py``). No allocation, no I/O, no raise.

:func:`specialised` gives the compiled kernel for a fixed set of argument objects, callable without
numba's per-call type dispatch (the loop passes the same arrays every frame: typing them once per run
instead of once per frame halves the cost of the call, most of which is argument handling).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit
from sim.core import state as S
from sim.core.actuators import STATUS_NAN, ControlParams, _clip_inceptors, actuator_step
from sim.core.airframe import (
    N_DIAG,
    N_HUB_MOTION,
    STATUS_NONFINITE,
    STATUS_OK,
    airframe_frame,
    hub_motion_kernel,
)
from sim.core.rom_step import rom_step

__all__ = ["rom_airframe_frame", "rom_loop_frame", "rom_loop_frames", "specialised", "FrameBuffer",
           "frame_buffer", "N_FB"]

# Layout of the loop's frame buffer (one float64 array: the loop's per-frame arrays and scalars as views of
# it, so the compiled frame unboxes one array instead of a dozen; see :func:`frame_buffer`).
FB_X = 0
FB_XDOT = FB_X + S.N_STATE
FB_XDOT_HUB = FB_XDOT + S.N_STATE
FB_WIND = FB_XDOT_HUB + S.N_STATE
FB_GUST_HUB = FB_WIND + 3
FB_GUST_BODY = FB_GUST_HUB + 3
FB_GUST_REC = FB_GUST_BODY + 3
FB_PITCH = FB_GUST_REC + 3
FB_INC = FB_PITCH + 4
FB_CMD = FB_INC + 4
FB_CP_LO = FB_CMD + 4
FB_CP_HI = FB_CP_LO + 4
FB_CP_RATE = FB_CP_HI + 4
FB_HM = FB_CP_RATE + 4
FB_HM_REC = FB_HM + N_HUB_MOTION
FB_DIAG = FB_HM_REC + N_HUB_MOTION
FB_V_I = FB_DIAG + N_DIAG
FB_OMEGA = FB_V_I + 1
FB_DT = FB_OMEGA + 1
FB_RADIUS = FB_DT + 1
FB_TAU = FB_RADIUS + 1
FB_HAS_A2 = FB_TAU + 1
N_FB = FB_HAS_A2 + 1
"""Length of the frame buffer."""


@njit(inline="always")  # inlined at the numba IR level: no call passing ~100 arrays by value
def rom_airframe_frame(x, xdot, xdot_hub, wind_ned, gust_hub, gust_body, v_i, ap, pitch, omega, dt,
                       m, w, s, radius, tau, has_a2, loads, hm, wk, diag, gust_rec, hm_rec):
    """One physics frame of length ``dt`` [s] with the ROM rotor (module docstring).

    Parameters
    ----------
    x, xdot : (N_STATE,) airframe state and its derivative at the frame start (both updated: the state
        and the derivative at the END of the frame).
    xdot_hub : (N_STATE,) work: ``xdot`` with the angular accelerations zeroed.
    wind_ned : (3,) steady wind, NED [m/s]; gust_hub / gust_body : (3,) turbulence velocity, body axes [m/s],
        seen by the rotor (this frame's start) / by the airframe over the frame.
    v_i : main-rotor mean induced velocity for the optional downwash [m/s].
    ap : ``sim.core.airframe.AirframeParams``.
    pitch : (4,) theta0, theta1s, theta1c, tail-rotor collective [rad], held over the frame.
    omega : rotor speed [rad/s].
    m, w, s, radius, tau, has_a2, loads : as :meth:`sim.rotor.rom.RomRotor.frame_arrays` (``loads`` (6,)
        receives the hub loads on the airframe in shaft axes at the end of the step).
    hm : (N_HUB_MOTION,) receives the hub motion given to the rotor (that of the predicted mid-frame state).
    wk, diag : airframe work (``airframe_work()``) and diagnostics (N_DIAG,) (updated).
    gust_rec : (3,) gust of the recorded hub motion ``hm_rec`` (N_HUB_MOTION,) of the new state.

    Returns
    -------
    (rotor status, airframe step status, airframe derivative status): the rotor's as
    :func:`sim.core.rom_step.rom_step`; when it is negative the airframe is not stepped (statuses 0). The
    step status is ``STATUS_NONFINITE`` also when an element of the new state is not finite.
    """
    for i in range(x.shape[0]):
        xdot_hub[i] = xdot[i]
    xdot_hub[S.I_P] = 0.0
    xdot_hub[S.I_Q] = 0.0
    xdot_hub[S.I_R] = 0.0
    xm = wk.rk[4]  # the predicted mid-frame state, in a scratch row of the RK4 stages (free until below)
    for i in range(x.shape[0]):
        xm[i] = x[i] + 0.5 * dt * xdot[i]
    hub_motion_kernel(xm, xdot_hub, wind_ned, gust_hub, ap, hm)
    st_r = rom_step(m, w, s, hm, pitch[0], pitch[1], pitch[2], omega, dt, radius, tau, has_a2, loads)
    if st_r < 0:
        return st_r, 0, 0
    st, st2 = airframe_frame(x, s.loads_mean, pitch[3], wind_ned, gust_body, v_i, ap, dt, wk, diag, xdot,
                             gust_rec, hm_rec)
    if st == STATUS_OK:
        for i in range(x.shape[0]):
            if not np.isfinite(x[i]):
                st = STATUS_NONFINITE
                break
    return st_r, st, st2


class FrameBuffer(NamedTuple):
    """Views of one frame buffer ``fb`` (:func:`frame_buffer`): what the loop reads and writes every frame.

    ``x, xdot`` (N_STATE,) airframe state and derivative; ``xdot_hub`` work; ``wind`` (3,) NED [m/s];
    ``gust_hub, gust_body`` (3,) turbulence, body axes [m/s] (rotor at the frame start / airframe over the
    frame); ``gust_rec`` (3,) zeros (the recorded hub motion has no gust); ``pitch`` (4,) the pitches
    applied over the frame (actuators + scheduled increments) [rad]; ``inc`` (4,) the frame's inceptors
    as the actuators took them (clipped); ``cmd`` (4,) the commanded pitches; ``hm, hm_rec``
    (N_HUB_MOTION,) hub motion given to the rotor / of the new state; ``diag`` (N_DIAG,) airframe
    diagnostics; ``scalars`` (6,) v_i [m/s], omega [rad/s], dt [s], rotor radius [m], scheduling time
    constant tau [s], has_a2 (0/1)."""

    fb: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    xdot_hub: np.ndarray
    wind: np.ndarray
    gust_hub: np.ndarray
    gust_body: np.ndarray
    gust_rec: np.ndarray
    pitch: np.ndarray
    inc: np.ndarray
    cmd: np.ndarray
    hm: np.ndarray
    hm_rec: np.ndarray
    diag: np.ndarray


def frame_buffer(wind, cp: ControlParams, omega: float, dt: float, radius: float = 0.0, tau: float = 0.0,
                 has_a2: bool = False, v_i: float = 0.0) -> FrameBuffer:
    """A zeroed frame buffer of :data:`N_FB` floats with the constants set: steady ``wind`` (3,) NED [m/s],
    the actuators' ``cp`` (ranges [rad], rates [rad/s]), rotor speed [rad/s], frame length [s], rotor
    radius [m], scheduling time constant [s], A2 flag, downwash velocity [m/s]; and its views."""
    fb = np.zeros(N_FB)
    fb[FB_WIND:FB_WIND + 3] = wind
    fb[FB_CP_LO:FB_CP_LO + 4] = cp.lo
    fb[FB_CP_HI:FB_CP_HI + 4] = cp.hi
    fb[FB_CP_RATE:FB_CP_RATE + 4] = cp.rate
    fb[FB_V_I], fb[FB_OMEGA], fb[FB_DT] = float(v_i), float(omega), float(dt)
    fb[FB_RADIUS], fb[FB_TAU], fb[FB_HAS_A2] = float(radius), float(tau), 1.0 if has_a2 else 0.0

    def v(o, n):
        return fb[o:o + n]

    n = S.N_STATE
    return FrameBuffer(fb, v(FB_X, n), v(FB_XDOT, n), v(FB_XDOT_HUB, n), v(FB_WIND, 3), v(FB_GUST_HUB, 3),
                       v(FB_GUST_BODY, 3), v(FB_GUST_REC, 3), v(FB_PITCH, 4), v(FB_INC, 4), v(FB_CMD, 4),
                       v(FB_HM, N_HUB_MOTION), v(FB_HM_REC, N_HUB_MOTION), v(FB_DIAG, N_DIAG))


@njit(inline="always")  # inlined at the numba IR level: no call passing ~100 arrays by value
def rom_loop_frame(ib, fb, inc_rows, pitch_rows, act, ap, m, w, s, loads, wk):
    """The loop's whole physics frame with the ROM rotor: the actuators, then :func:`rom_airframe_frame`.

    Parameters
    ----------
    ib : (1,) int64: the frame index k (the row of ``inc_rows`` / ``pitch_rows`` flown).
    fb : the frame buffer (:func:`frame_buffer`; its views are the arrays of :func:`rom_airframe_frame`).
    inc_rows : (n, 4) inceptors per frame (stick_lat, stick_lon, collective, pedal; ``sim.core.actuators``).
    pitch_rows : (n, 4) scheduled direct pitch increments per frame [rad], added to the actuators' pitches.
    act : (4,) the actuators' pitches [rad] (state of ``sim.controls.Actuators``; updated in place).
    ap, m, w, s, loads, wk : as :func:`rom_airframe_frame`.

    Steps: ``actuator_step(inc_rows[k], act, dt, cp, cmd)`` (rate limits and ranges; the inceptors it
    took, clipped, into ``inc``); ``pitch = act + pitch_rows[k]``; the ROM frame with those pitches. The
    numbers are those of ``sim.controls.Actuators.step`` and the pitch sum in Python, then the frame.

    Returns (actuator status, rotor status, airframe step status, airframe derivative status); on a
    non-finite inceptor (actuator status ``STATUS_NAN``) the pitches are held and nothing else is done.
    """
    k = ib[0]
    n = S.N_STATE
    inc = inc_rows[k]
    cp = ControlParams(fb[FB_CP_LO:FB_CP_LO + 4], fb[FB_CP_HI:FB_CP_HI + 4], fb[FB_CP_RATE:FB_CP_RATE + 4])
    dt = fb[FB_DT]
    sta = actuator_step(inc, act, dt, cp, fb[FB_CMD:FB_CMD + 4])
    if sta == STATUS_NAN:
        return sta, 0, 0, 0
    a, b, c, d, _ = _clip_inceptors(inc)
    fb[FB_INC], fb[FB_INC + 1], fb[FB_INC + 2], fb[FB_INC + 3] = a, b, c, d
    pitch = fb[FB_PITCH:FB_PITCH + 4]
    for i in range(4):
        pitch[i] = act[i] + pitch_rows[k, i]
    st_r, st, st2 = rom_airframe_frame(
        fb[FB_X:FB_X + n], fb[FB_XDOT:FB_XDOT + n], fb[FB_XDOT_HUB:FB_XDOT_HUB + n], fb[FB_WIND:FB_WIND + 3],
        fb[FB_GUST_HUB:FB_GUST_HUB + 3], fb[FB_GUST_BODY:FB_GUST_BODY + 3], fb[FB_V_I], ap, pitch,
        fb[FB_OMEGA], dt, m, w, s, fb[FB_RADIUS], fb[FB_TAU], fb[FB_HAS_A2] != 0.0, loads,
        fb[FB_HM:FB_HM + N_HUB_MOTION], wk, fb[FB_DIAG:FB_DIAG + N_DIAG], fb[FB_GUST_REC:FB_GUST_REC + 3],
        fb[FB_HM_REC:FB_HM_REC + N_HUB_MOTION])
    return sta, st_r, st, st2


@njit
def rom_loop_frames(ib, fb, inc_rows, pitch_rows, act, ap, m, w, s, loads, wk):
    """:func:`rom_loop_frame` as a compiled generator, for the loop: each ``next()`` flies frame ``ib[0]``,
    then advances ``ib[0]`` by one and writes the four statuses of :func:`rom_loop_frame` into ``ib[1:5]``;
    it yields 0 when they are all as usual (actuator status not ``STATUS_NAN``, rotor, step and derivative
    statuses 0), else 1 (then read ``ib[1:5]``). ``ib`` is (5,) int64; the other arguments as
    :func:`rom_loop_frame`, given once here (the same objects, updated in place).

    Why: a call from Python unboxes every argument (about 100 arrays inside the NamedTuples: ~3 us, a
    quarter of the frame); a generator keeps them in its compiled state, so a frame costs one resume, and
    one small int back instead of a tuple. Endless: the loop stops calling it."""
    while True:
        sta, st_r, st, st2 = rom_loop_frame(ib, fb, inc_rows, pitch_rows, act, ap, m, w, s, loads, wk)
        ib[0] += 1
        ib[1], ib[2], ib[3], ib[4] = sta, st_r, st, st2
        yield 0 if (sta != STATUS_NAN and st_r == 0 and st == 0 and st2 == 0) else 1


def specialised(kernel, *args):
    """The compiled ``kernel`` for the numba types of ``args`` (compiled or loaded from the cache now), as a
    callable that skips the per-call type dispatch: call it only with objects of those same types (e.g. the
    same arrays, updated in place). Under ``NUMBA_DISABLE_JIT=1`` the plain Python function."""
    compile_ = getattr(kernel, "compile", None)
    if compile_ is None:
        return kernel
    from numba import typeof

    return compile_(tuple(typeof(a) for a in args))
