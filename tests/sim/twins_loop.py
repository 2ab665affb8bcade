"""The slow twin of the compiled flight loop: the frame of ``sim.core.flight`` in Python, piece by piece.

What the loop did before its frame was compiled, kept as the reference: the Python pilot model
(:class:`sim.pilot.Autopilot`), the Python actuators (:class:`sim.controls.Actuators`), the rotor through
its contract (``rotor.step(HubMotion, RotorControls, dt)``, the full rotor's body rates through
:class:`sim.rotor.kernel.RotorRateFilter`, the ROM coupled centred on ``loads_mean``), one compiled airframe
frame per call (``airframe_frame``, itself checked against its NumPy twin in
``tests/sim/core/test_airframe.py``) and the record row in NumPy. It flies a :class:`sim.loop.Flight`'s
scenario from the same trim on its own copies of the state (the rotor object is the flight's: fly the
twin and the kernel on two Flights).
"""

from __future__ import annotations

import math

import numpy as np

from sim.airframe import derivs
from sim.conventions import dcm_to_euler, quat_to_dcm
from sim.core import state as S
from sim.core.airframe import (
    D_AIRSPEED,
    D_TR_POWER,
    STATUS_OK,
    airframe_frame,
    airframe_work,
    hub_motion_kernel,
)
from sim.pilot import pilot_state as _pilot_state
from sim.rotor.contract import HubMotion, RotorControls
from sim.rotor.kernel import RotorRateFilter, uses_rate_filter


def _hub(hm):
    return HubMotion(hm[0:3].copy(), hm[3:6].copy(), hm[6:9].copy(), hm[9:12].copy(), float(hm[12]),
                     float(hm[13]))


def _fill(fl, row, t, x, xdot, diag, loads, inceptors, pitch, hm):
    """The record row of state ``x`` (vehicle channels, then the rotor's ``state_values``)."""
    q = x[S.QUAT]
    R = quat_to_dcm(q)
    phi, theta, psi = dcm_to_euler(R)
    v_ned = R @ x[S.VEL]
    u, v, w = x[S.VEL]
    p, qq, r = x[S.RATES]
    ax = xdot[S.I_U] + qq * w - r * v
    ay = xdot[S.I_V] + r * u - p * w
    az = xdot[S.I_W] + p * v - qq * u
    g_b = R[2] * fl.ap.rb.g
    mu_scale = fl._mu_scale
    vals = (t, x[S.I_XN], x[S.I_YE], x[S.I_ZD], fl.ap.altitude0 - x[S.I_ZD], u, v, w, p, qq, r,
            q[0], q[1], q[2], q[3], phi, theta, psi, v_ned[0], v_ned[1], v_ned[2],
            ax - g_b[0], ay - g_b[1], az - g_b[2], diag[D_AIRSPEED],
            inceptors[0], inceptors[1], inceptors[2], inceptors[3],
            pitch[0], pitch[1], pitch[2], pitch[3],
            loads[0], loads[1], loads[2], loads[3], loads[4], loads[5],
            loads[5] * fl.cfg.main_rotor.omega + diag[D_TR_POWER],
            hm[0] * mu_scale, hm[1] * mu_scale, -hm[2] * mu_scale,
            float(getattr(fl.rotor, "out_of_envelope", 0.0)), 0.0)
    row[: fl.n_vehicle] = vals
    rv = fl.rotor.state_values()
    keep = [i for i, c in enumerate(fl.rotor.state_channels) if c.name != "out_of_envelope"]
    row[fl.n_vehicle:] = rv[keep]


def _merge(active, val, base):
    """``sim.io.mavlink.PilotInput.merge``: the ground station's values on its active axes."""
    return np.array([val[j] if active[j] else base[j] for j in range(4)])


def twin_fly(fl, n_frames=None, gcs_inputs=None):
    """Fly ``fl`` (a fresh :class:`sim.loop.Flight`) the slow way; returns (rows (n + 1, n_columns), the
    last frame flown, the error message or None). ``gcs_inputs(k)`` -> None or (mode, active (4,), values
    (4,)) gives a ground station's input per frame (mode ``"direct"`` or ``"sas"``)."""
    sc = fl.scenario
    times = fl.times
    n = len(times) - 1 if n_frames is None else n_frames
    dt = fl.dt
    rows = fl.schema.empty_rows(n + 1)
    omega = fl.cfg.main_rotor.omega
    x = fl.trim.state.astype(float).copy()
    xdot, diag = derivs(fl.ap, x, fl.trim.hub_loads, fl.trim.controls[3], fl.wind)
    loads = np.asarray(fl.trim.hub_loads, float).copy()
    wk = airframe_work()
    gust = np.zeros(3)
    turb = getattr(sc, "turbulence", None)
    if turb is not None:
        from sim.core.wind import dryden_noise, dryden_step, milf8785c_low_altitude

        dryden = milf8785c_low_altitude(min(max(sc.initial.altitude, 3.0), 300.0), turb.wind_20ft)
        noise = dryden_noise(turb.seed, len(times) - 1)
        xturb = np.zeros(noise.shape[1])
    hm = np.zeros(14)
    pitch = np.zeros(4)
    inc_sched = fl.plan.inceptors
    inc_plan = fl.trim_inceptors + inc_sched
    ap_ = fl.autopilot
    if ap_ is not None:
        ap_.reset(_pilot_state(x), 0.0)
    controls = fl.actuators.step(*fl.trim_inceptors, 0.0, source="trim", t=0.0)
    zero3 = np.zeros(3)
    hm_rec = np.zeros(14)
    hub_motion_kernel(x, xdot, fl.wind, zero3, fl.ap, hm_rec)
    rate_filter = RotorRateFilter(dt) if uses_rate_filter(fl.rotor) else None
    centred = hasattr(fl.rotor, "loads_mean")
    _fill(fl, rows[0], 0.0, x, xdot, diag, loads, controls.inceptors(), fl.trim.controls, hm_rec)
    fl._start_rotors(x, xdot, gust)
    x_mid = np.empty(S.N_STATE)
    xdot_hub = np.empty(S.N_STATE)
    for k in range(n):
        t = times[k]
        inc = None
        if ap_ is not None:
            inc = ap_.step(t, _pilot_state(x), dt, scheduled=inc_sched[k])
        g = gcs_inputs(k) if gcs_inputs is not None else None
        if g is not None:
            mode, active, val = g
            if mode == "sas" and ap_ is not None:
                inc = inc + (_merge(active, val, fl.trim_inceptors) - fl.trim_inceptors)
            else:
                inc = _merge(active, val, inc_plan[k] if inc is None else inc)
        if inc is None:
            inc = inc_plan[k]
        controls = fl.actuators.step(inc[0], inc[1], inc[2], inc[3], dt, t=t)
        inceptors = controls.inceptors()
        pitch[0], pitch[1], pitch[2] = controls.theta0, controls.theta1s, controls.theta1c
        pitch[3] = controls.theta0_tail
        pitch += fl.plan.pitches[k]
        xdot_hub[:] = xdot
        xdot_hub[S.I_P:S.I_R + 1] = 0.0
        gust_hub = gust.copy()
        if centred:
            x_mid[:] = xdot
            x_mid *= 0.5 * dt
            x_mid += x
            hub_motion_kernel(x_mid, xdot_hub, fl.wind, gust_hub, fl.ap, hm)
        else:
            hub_motion_kernel(x, xdot_hub, fl.wind, gust_hub, fl.ap, hm)
        if rate_filter is not None:
            rate_filter.apply(hm[3:6])
        try:
            loads = fl.rotor.step(_hub(hm), RotorControls(float(pitch[0]), float(pitch[1]), float(pitch[2]),
                                                          omega), dt)
        except ValueError as e:
            return rows, k, f"t = {t + dt:.3f} s: main rotor: {e}"
        except RuntimeError as e:
            return rows, k, f"main rotor diverged: {e}"
        if turb is not None:
            dryden_step(xturb, float(diag[D_AIRSPEED]), dt, noise[k], dryden, gust)
        st, st2 = airframe_frame(x, fl.rotor.loads_mean if centred else loads, float(pitch[3]), fl.wind, gust,
                                 0.0, fl.ap, dt, wk, diag, xdot, zero3, hm_rec)
        if st != STATUS_OK or st2 != STATUS_OK or not math.isfinite(x.sum()):
            bad = [S.STATE_NAMES[i] for i in range(S.N_STATE) if not np.isfinite(x[i])]
            return rows, k, f"t = {t + dt:.3f} s: airframe diverged (non-finite {bad or 'derivative'})"
        _fill(fl, rows[k + 1], times[k + 1], x, xdot, diag, loads, inceptors, pitch, hm_rec)
        if fl.scenario.stop.check_row(rows[k + 1], fl.schema):
            return rows, k + 1, None
    return rows, n, None
