"""The physics of one flight-loop frame with the ROM main rotor as one compiled call (DESIGN.md, One frame).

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

import numpy as np

from rotor_db.jit import njit
from sim.core import state as S
from sim.core.airframe import STATUS_NONFINITE, STATUS_OK, airframe_frame, hub_motion_kernel
from sim.core.rom_step import rom_step

__all__ = ["rom_airframe_frame", "specialised"]


@njit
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


def specialised(kernel, *args):
    """The compiled ``kernel`` for the numba types of ``args`` (compiled or loaded from the cache now), as a
    callable that skips the per-call type dispatch: call it only with objects of those same types (e.g. the
    same arrays, updated in place). Under ``NUMBA_DISABLE_JIT=1`` the plain Python function."""
    compile_ = getattr(kernel, "compile", None)
    if compile_ is None:
        return kernel
    from numba import typeof

    return compile_(tuple(typeof(a) for a in args))
