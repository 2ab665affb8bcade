"""The fixed-step flight loop: pilot -> controls -> rotor -> airframe, one frame at a time.

One frame of length ``dt`` (default 5 ms, 200 Hz):

1. pilot: inceptors = trim + scheduled increments (precomputed for the whole run), or the pilot model's
   commands (which include the schedule), or a ground station's input when one is connected;
2. actuators: rate-limited blade pitches (plus scheduled direct pitch increments);
3. main rotor: ``rotor.step(hub_motion, controls, dt)`` over the frame (the rotor sub-steps inside one
   compiled call); the hub motion uses the airframe state and accelerations at the frame start -- for a
   rotor that reports its loads averaged over the step (``loads_mean``: the ROM) the state predicted at
   the middle of the frame, ``x + (dt/2) x'`` (centred coupling, ``sim.core.frame``);
4. airframe: one RK4 step with the hub loads held over the frame (the step mean for the ROM), then the
   derivative at the new state (accelerations for the next frame's hub motion and the accelerometer
   channels);
5. record: one row of the frame schema (state at the END of the frame, the controls applied during it,
   the hub loads at its end) into a preallocated buffer; sinks get the row.

With the ROM rotor (a rotor with ``frame_arrays()``), steps 2 to 4 and the hub motion are ONE compiled
call per frame, a resume of the generator :func:`sim.core.frame.rom_loop_frames` (actuators,
:func:`sim.core.frame.rom_airframe_frame`) on arrays prepared once per run (the per-frame arrays are views
of one buffer, :func:`sim.core.frame.frame_buffer`; no HubMotion, RotorControls or Controls objects, no
allocation per frame); the numbers are those of the separate calls, bit for bit.

Deterministic: nothing depends on the wall clock, so the same scenario gives bit-identical output (real-time
pacing only sleeps). A divergence (rotor or airframe) stops the run with a message naming the time and the
quantity; everything flown so far is written before the error is raised.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.airframe import airframe_params, derivs
from sim.conventions import dcm_to_euler, quat_to_dcm
from sim.core import state as S
from sim.core.actuators import STATUS_NAN
from sim.core.airframe import (
    D_AIRSPEED,
    D_TR_POWER,
    STATUS_OK,
    airframe_frame,
    airframe_work,
    hub_motion_kernel,
)
from sim.core.frame import frame_buffer, rom_loop_frame, rom_loop_frames, specialised
from sim.io.frame import FrameSchema, vehicle_schema
from sim.pilot import pilot_state as _pilot_state
from sim.rotor import DEFAULT_ROTOR, ROTOR_MODELS
from sim.rotor.contract import HubMotion, RotorControls
from sim.scenario import first_crossed, stop_message

__all__ = ["FlightResult", "FlightDiverged", "Flight", "make_rotor", "fly"]


class FlightDiverged(RuntimeError):
    """The flight stopped because a model diverged; ``result`` holds what was flown (already written)."""

    def __init__(self, message: str, result: FlightResult):
        super().__init__(message)
        self.result = result


@dataclass
class FlightResult:
    """What a flight produced: the schema, the recorded rows (``rows[:n_rows]``), the summary dict, the trim
    it started from, the events, and the output paths (when written)."""

    schema: FrameSchema
    rows: np.ndarray
    n_rows: int
    summary: dict
    trim: object
    events: list = field(default_factory=list)
    paths: dict = field(default_factory=dict)

    @property
    def data(self) -> np.ndarray:
        return self.rows[: self.n_rows]

    def channel(self, name: str) -> np.ndarray:
        return self.data[:, self.schema.index(name)]


def make_rotor(kind: str, cfg, **kw):
    """The main-rotor model ``kind`` (``full`` | ``rom``) for aircraft ``cfg``."""
    if kind == "full":
        from sim.rotor.aeroelastic.rotor import AeroelasticRotor

        return AeroelasticRotor(cfg, **kw)
    if kind == "rom":
        from sim.rotor.rom import RomRotor

        return RomRotor(config=cfg, **kw)
    raise ValueError(f"unknown rotor model {kind!r}: use one of {', '.join(ROTOR_MODELS)}")


_VS = vehicle_schema()


ROTOR_RATE_FILTER_RAD_S = 80.0
"""[rad/s] Cutoff of the critically damped second-order low-pass on the body rates given to a
time-marching main rotor (:class:`RotorRateFilter`)."""


def uses_rate_filter(rotor) -> bool:
    """Whether the loop low-passes the body rates given to this main rotor (:class:`RotorRateFilter`): a
    time-marching rotor (one with ``get_state``, the full aeroelastic model). :mod:`sim.linearize` puts
    the same filter in its linear model."""
    return hasattr(rotor, "get_state")


class RotorRateFilter:
    """Critically damped second-order low-pass, ``y'' + 2 w y' + w^2 y = w^2 u`` (w =
    :data:`ROTOR_RATE_FILTER_RAD_S`), on the three body rates of the hub motion given to the full rotor,
    discretised exactly for inputs held over the frame (zero-order hold), started at the first input.

    Why: the loop couples rotor and airframe explicitly (the rotor sees the hub motion at the start of
    the frame, the airframe the rotor's loads of the end), and through the body rates that half-frame lag
    drove the full rotor's progressing lag mode, (1 + 0.744) Omega = 77 rad/s, 1 % damped, unstable in
    closed-loop flight (growth about 0.14 1/s at 40 kn, faster in the decelerated descent). The filter
    halves the loop gain there and costs 2 atan(w / 80) of phase: 3 deg at 2 rad/s, 7 deg at 5 rad/s."""

    def __init__(self, dt: float, cutoff: float = ROTOR_RATE_FILTER_RAD_S):
        import scipy.linalg as sla

        w = float(cutoff)
        a = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
        m = np.zeros((3, 3))
        m[:2, :2] = a * dt
        m[1, 2] = w * w * dt
        e = sla.expm(m)
        (self.p00, self.p01), (self.p10, self.p11) = e[:2, :2].tolist()
        self.g0, self.g1 = e[:2, 2].tolist()
        self.y = None  # value and rate of each axis, Python floats (per frame: no array allocation)

    def apply(self, rates: np.ndarray) -> None:
        """Filter ``rates`` (3,) in place: advance over the frame with this input held, return the value
        at its end (no extra frame of delay)."""
        if self.y is None:
            self.y = [[float(u), 0.0] for u in rates]
        for i, yi in enumerate(self.y):
            u = float(rates[i])
            y0 = self.p00 * yi[0] + self.p01 * yi[1] + self.g0 * u
            yi[1] = self.p10 * yi[0] + self.p11 * yi[1] + self.g1 * u
            yi[0] = y0
            rates[i] = y0


class Flight:
    """A flight of a scenario: build with the scenario and a rotor kind, then :meth:`run`.

    Parameters
    ----------
    scenario : ``sim.scenario.Scenario``
    rotor : "full" | "rom" (default: the scenario's, else :data:`sim.rotor.DEFAULT_ROTOR`, the ROM)
    dt : frame length [s] (default: the scenario's)
    duration : override of the scenario duration [s] (e.g. shortened runs in CI)
    sinks : objects with ``write(row)`` and ``close()`` (telemetry); ``event(t, text, level)`` if they
        have it receives the events (phases, warnings)
    rotor_model : an already built main rotor (instead of ``make_rotor(rotor)``)
    trim : a :class:`sim.trim.VehicleTrim` of the scenario's initial condition solved before with this rotor
        (skips the trim; the rotor is set to the trim's periodic state)
    ground_station : optional :class:`sim.io.mavlink.MavlinkEndpoint`: polled every frame; in its direct
        mode its pilot input replaces the commands on the axes it controls (the pilot model or schedule
        keeps the others); in its SAS mode the pilot model stays on and the ground-station deflections from
        trim are added to its commands; every frame row is offered to its telemetry streams
    """

    def __init__(self, scenario, rotor: str | None = None, dt: float | None = None,
                 duration: float | None = None, sinks=(), ground_station=None, rotor_model=None, trim=None):
        from sim.config.aircraft import load_aircraft
        from sim.controls import Actuators, control_params, inceptors_for
        from sim.pilot import Autopilot, frame_times, precompute_inputs
        from sim.trim import FlightCondition, trim_vehicle

        self.scenario = scenario
        self.rotor_kind = rotor or scenario.rotor or DEFAULT_ROTOR
        self.dt = float(dt if dt is not None else scenario.dt)
        if not (math.isfinite(self.dt) and 0.0 < self.dt <= 0.05):
            raise ValueError(f"frame length dt = {self.dt!r} s must be in (0, 0.05]")
        self.duration = float(duration if duration is not None else scenario.duration)
        self.cfg = load_aircraft(scenario.aircraft)
        self.rotor = rotor_model if rotor_model is not None else make_rotor(self.rotor_kind, self.cfg)
        ini = scenario.initial
        self.ap = airframe_params(self.cfg, altitude0=ini.altitude)
        self.wind = np.asarray(scenario.wind_ned, dtype=float)
        cond = FlightCondition(speed=ini.speed, climb_rate=ini.climb_rate, turn_rate=ini.turn_rate,
                               sideslip=ini.sideslip, altitude=ini.altitude, heading=ini.heading)
        if trim is None:
            self.trim = trim_vehicle(self.cfg, self.rotor, cond, ap=self.ap)
        else:  # a trim of this condition solved before (e.g. shared by several runs): start the rotor in it
            self.trim = trim
            if getattr(trim, "rotor_state", None) is not None and hasattr(self.rotor, "set_state"):
                self.rotor.set_state(trim.rotor_state)
        self.cp = control_params(self.cfg)
        self.trim_inceptors = inceptors_for(self.cp, *self.trim.controls)
        self.actuators = Actuators(self.cp, pitch=self.trim.controls)
        self.times = frame_times(self.duration, self.dt)
        self.plan = precompute_inputs(scenario.inputs, self.times)
        self.autopilot = None
        if scenario.pilot is not None and scenario.pilot.enabled:
            gains = scenario.pilot.load_gains()  # the gains are data here (sim.gains designs them)
            self.autopilot = Autopilot(gains, scenario.pilot.phases, self.trim_inceptors,
                                       altitude0=ini.altitude, wind_ned=self.wind)
        self.sinks = list(sinks)
        self.gcs = None
        if ground_station is not None:
            self.attach_ground_station(ground_station)
        rotor_channels = tuple(self.rotor.state_channels)
        # a rotor channel the vehicle schema already has (the ROM's out_of_envelope) is recorded once, in
        # the vehicle part
        keep = [i for i, c in enumerate(rotor_channels) if c.name not in _VS.names]
        self._rotor_keep = None if len(keep) == len(rotor_channels) else np.array(keep, dtype=np.intp)
        self.schema = _VS.extended(tuple(rotor_channels[i] for i in keep))
        self.n_vehicle = len(_VS)
        self._mu_scale = 1.0 / (self.cfg.main_rotor.omega * self.cfg.main_rotor.radius)

    def attach_ground_station(self, endpoint) -> None:
        """Fly with a MAVLink ground station (its failsafe holds this flight's trim)."""
        endpoint.set_trim(*self.trim_inceptors)
        self.gcs = endpoint

    # ------------------------------------------------------------------ the loop
    def run(self, out_dir: str | Path | None = None, progress: bool = False, pacer=None) -> FlightResult:
        """Fly the scenario; write the outputs to ``out_dir`` (if given) even when the run fails."""
        from sim.io.record import make_summary, write_run

        sc = self.scenario
        n_frames = len(self.times) - 1
        rows = self.schema.empty_rows(n_frames + 1)
        # a rotor that can be stepped inside the compiled frame (the ROM): its arrays, else None
        frame_arrays = getattr(self.rotor, "frame_arrays", None)
        rom = frame_arrays() if frame_arrays is not None else None
        omega = self.cfg.main_rotor.omega
        # the per-frame arrays are views of one buffer (what the compiled ROM frame takes as one argument)
        fbv = frame_buffer(self.wind, self.actuators.cp, omega, self.dt,
                           *((rom[3], rom[4], rom[5]) if rom is not None else ()))
        x = fbv.x
        x[:] = self.trim.state
        # derivative at the trim point with the trim loads (should be ~0)
        xdot, diag = fbv.xdot, fbv.diag
        xdot[:], diag[:] = derivs(self.ap, x, self.trim.hub_loads, self.trim.controls[3], self.wind)
        loads = np.asarray(self.trim.hub_loads, dtype=float).copy()
        wk = airframe_work()
        gust = fbv.gust_body
        turb = getattr(sc, "turbulence", None)
        if turb is not None:
            from sim.core.wind import dryden_noise, dryden_step, milf8785c_low_altitude

            # MIL-F-8785C low-altitude intensities and scales (the model holds to 1000 ft: clamped there)
            dryden = milf8785c_low_altitude(min(max(sc.initial.altitude, 3.0), 300.0), turb.wind_20ft)
            noise = dryden_noise(turb.seed, n_frames)
            xturb = np.zeros(noise.shape[1])
        hm = fbv.hm
        xdot_hub = fbv.xdot_hub
        pitch = fbv.pitch
        events: list[dict] = []
        stop_reason = None
        error = None
        pitch_inc = self.plan.pitches
        inc_sched = self.plan.inceptors
        inc_plan = self.trim_inceptors + inc_sched  # the inceptors of every frame without the pilot model
        if self.autopilot is not None:
            self.autopilot.reset(_pilot_state(x), 0.0)
        controls = self.actuators.step(*self.trim_inceptors, 0.0, source="trim", t=0.0)
        # hm_rec: the hub motion of the recorded state (x, xdot, no gust) for the record's mu channels;
        # airframe_frame updates it with the state (one compiled call per frame for the airframe)
        zero3 = fbv.gust_rec
        hm_rec = fbv.hm_rec
        hub_motion_kernel(x, xdot, self.wind, zero3, self.ap, hm_rec)
        # the time-marching (full) rotor gets the body rates through a low-pass (RotorRateFilter)
        rate_filter = RotorRateFilter(self.dt) if rom is None and uses_rate_filter(self.rotor) else None
        # a rotor that reports its loads averaged over the step (the ROM) is coupled centred: it gets the
        # hub motion of the mid-frame state predicted from the derivative, the airframe that mean (as the
        # compiled ROM frame, sim/core/frame.py); a time-marching rotor gets the frame-start motion
        centred = hasattr(self.rotor, "loads_mean")
        x_mid = np.empty(S.N_STATE)
        if rom is not None:
            # the arguments of the compiled ROM frame (actuators, hub motion, rotor, airframe): the same
            # objects every frame, updated in place; the frame index in kbuf[0] (advanced by the kernel), its
            # statuses in kbuf[1:5]; the inceptors of frame k in
            # inc_plan[k] (written there when the pilot model or a ground station makes them)
            gust_hub = fbv.gust_hub  # the gust the rotor sees (this frame's start)
            kbuf = np.zeros(5, dtype=np.int64)
            inc_plan = np.ascontiguousarray(inc_plan)
            pitch_inc = np.ascontiguousarray(pitch_inc, dtype=float)
            m_, w_, s_, _, _, _, rom_loads = rom
            rom_args = (kbuf, fbv.fb, inc_plan, pitch_inc, self.actuators.pitch, self.ap, m_, w_, s_,
                        rom_loads, wk)
            # one frame = one resume of the compiled generator (its arguments are unboxed once, here)
            rom_frame = rom_loop_frames(*rom_args).__next__
            self._rom_call = (specialised(rom_loop_frame, *rom_args), rom_args)
            fb_inc = fbv.inc
        self._fill(rows[0], 0.0, x, xdot, diag, loads, controls.inceptors(), self.trim.controls, 0.0, hm_rec)
        self._start_rotor(x, xdot, gust)
        for s in self.sinks:
            s.write(rows[0])
        k_done = 0
        self._gcs_state = (False, False)
        if pacer is not None:
            pacer.start()
        wall0 = time.perf_counter()
        bar = _progress(n_frames, progress, sc.name)
        # per-frame lookups hoisted (a frame is a few microseconds: attribute and array-scalar lookups count)
        times = self.times.tolist()
        rotor_flagged = bool(getattr(self.rotor, "out_of_envelope", False))
        gcs, autopilot, clock = self.gcs, self.autopilot, time.perf_counter
        stop = sc.stop.limits(self.schema).as_lists()  # the scenario's stop check over each record row
        try:
            for k in range(n_frames):
                t = times[k]
                f0 = clock()
                gi = None
                if gcs is not None:
                    gcs.poll()
                    gi = gcs.pilot_input()
                    self._gcs_events(gi, t, events)
                inc = None  # None: the plan's inceptors inc_plan[k]
                if autopilot is not None:
                    inc = autopilot.step(t, _pilot_state(x), self.dt, scheduled=inc_sched[k])
                if gi is not None and any(gi.active):
                    if gi.augment and autopilot is not None:
                        # SAS: the ground station's deflections from trim on top of the pilot model
                        inc = inc + (np.asarray(gi.merge(*self.trim_inceptors)) - self.trim_inceptors)
                    else:
                        # direct: the ground station flies the axes it controls, the rest as before
                        inc = np.asarray(gi.merge(*(inc_plan[k] if inc is None else inc)))
                if rom is not None:
                    # the ROM: actuators, hub motion (no angular acceleration, as below), rotor step, RK4,
                    # derivative and recorded hub motion in one compiled call (sim/core/frame.py); the
                    # numbers of the separate calls
                    if inc is not None:
                        inc_plan[k] = inc
                    if turb is not None:
                        gust_hub[:] = gust
                        dryden_step(xturb, float(diag[D_AIRSPEED]), self.dt, noise[k], dryden, gust)
                    st = st2 = STATUS_OK
                    # a status to act on (in kbuf[1:5]), or the rotor flagged out of its envelope (the flag
                    # changes only in frame_status): else all is as usual
                    if rom_frame() or rotor_flagged:
                        st_a, st_r, st, st2 = kbuf[1:5].tolist()  # st: also a non-finite new state
                        if st_a == STATUS_NAN:  # the error of Actuators.step (pitches held, nothing stepped)
                            i = inc_plan[k]
                            self.actuators.step(i[0], i[1], i[2], i[3], self.dt, t=t)
                        if st_r != 0 or rotor_flagged:
                            try:
                                self.rotor.frame_status(st_r, hm, (pitch[0], pitch[1], pitch[2], omega),
                                                        self.dt)
                            except ValueError as e:
                                raise _Stop(f"t = {t + self.dt:.3f} s: main rotor: {e}") from None
                            rotor_flagged = self.rotor.out_of_envelope
                    loads = rom_loads
                    inceptors = fb_inc
                    finite = True
                else:
                    if inc is None:
                        inc = inc_plan[k]
                    controls = self.actuators.step(inc[0], inc[1], inc[2], inc[3], self.dt, t=t)
                    inceptors = controls.inceptors()
                    pitch[0], pitch[1], pitch[2] = controls.theta0, controls.theta1s, controls.theta1c
                    pitch[3] = controls.theta0_tail
                    pitch += pitch_inc[k]
                    # the hub motion without the angular acceleration: the blades' rotational inertia is
                    # carried by the rigid body (see sim/airframe.py); the explicit coupling would otherwise
                    # be unstable
                    xdot_hub[:] = xdot
                    xdot_hub[S.I_P:S.I_R + 1] = 0.0
                    if centred:  # the hub motion of the predicted mid-frame state (sim/core/frame.py)
                        x_mid[:] = xdot
                        x_mid *= 0.5 * self.dt
                        x_mid += x
                        hub_motion_kernel(x_mid, xdot_hub, self.wind, gust, self.ap, hm)
                    else:
                        hub_motion_kernel(x, xdot_hub, self.wind, gust, self.ap, hm)
                    if rate_filter is not None:  # a time-marching rotor: its body rates low-passed
                        rate_filter.apply(hm[3:6])
                    hub = HubMotion(hm[0:3].copy(), hm[3:6].copy(), hm[6:9].copy(), hm[9:12].copy(),
                                    float(hm[12]), float(hm[13]))
                    try:
                        loads = self.rotor.step(hub, RotorControls(float(pitch[0]), float(pitch[1]),
                                                                   float(pitch[2]), omega), self.dt)
                    except ValueError as e:  # control out of range, non-finite hub motion
                        raise _Stop(f"t = {t + self.dt:.3f} s: main rotor: {e}") from None
                    except RuntimeError as e:  # RotorDivergence
                        raise _Stop(f"main rotor diverged: {e}") from None
                    if turb is not None:  # Dryden gust for this frame, deterministic given the seed
                        dryden_step(xturb, float(diag[D_AIRSPEED]), self.dt, noise[k], dryden, gust)
                    # RK4 step, derivative at the new state (next hub motion, accelerometers), record hub
                    # motion
                    # held on the airframe: the step mean of a centred rotor (recorded: the end-of-step loads)
                    st, st2 = airframe_frame(x, self.rotor.loads_mean if centred else loads, float(pitch[3]),
                                             self.wind, gust, 0.0, self.ap,
                                             self.dt, wk, diag, xdot, zero3, hm_rec)
                    # a non-finite element makes the sum non-finite (cheaper than np.all(np.isfinite(x)))
                    finite = math.isfinite(x.sum())
                if st != STATUS_OK or st2 != STATUS_OK or not finite:
                    bad = [S.STATE_NAMES[i] for i in range(S.N_STATE) if not np.isfinite(x[i])]
                    raise _Stop(
                        f"t = {t + self.dt:.3f} s: airframe diverged (non-finite {bad or 'derivative'})")
                t1 = times[k + 1]
                frame_wall = clock() - f0
                self._fill(rows[k + 1], t1, x, xdot, diag, loads, inceptors, pitch, frame_wall,
                           hm_rec)
                k_done = k + 1
                for s in self.sinks:
                    s.write(rows[k + 1])
                if self.gcs is not None:
                    self.gcs.send_due(t1, rows[k + 1])
                i_stop = first_crossed(stop, rows[k + 1])
                if i_stop >= 0:
                    stop_reason = stop_message(stop, i_stop, rows[k + 1], self.schema.names)
                    events.append({"t": float(t1), "event": f"stopped: {stop_reason}"})
                    break
                if pacer is not None:
                    pacer.wait_next()
                if bar is not None and (k & 63) == 0:
                    bar.update(64 if k else 1)
        except _Stop as e:
            error = str(e)
            events.append({"t": float(self.times[k_done]), "event": f"diverged: {error}"})
        finally:
            if pacer is not None and hasattr(pacer, "stop"):
                pacer.stop()
            if bar is not None:
                bar.close()
            for s in self.sinks:
                for ev in events:
                    if hasattr(s, "event"):
                        try:
                            s.event(ev["t"], ev["event"], "WARN" if "diverged" in ev["event"] else "INFO")
                        except Exception:  # noqa: BLE001 - telemetry must never stop the flight record
                            pass
                try:
                    s.close()
                except Exception as e:  # noqa: BLE001 - a sink must never lose the flight record
                    events.append({"t": float(self.times[k_done]), "event": f"telemetry sink error: {e}"})
        wall = time.perf_counter() - wall0
        n_rows = k_done + 1
        end = {name: float(rows[k_done, i]) for i, name in enumerate(self.schema.names[: self.n_vehicle])}
        status = "failed" if error else ("stopped" if stop_reason else "completed")
        summary = make_summary(
            scenario=sc.name, duration=float(self.times[k_done]), frames=k_done, dt=self.dt, wall_time=wall,
            end_state=end, events=events, error=error, status=status,
            extra={"rotor": self.rotor_kind, "trim": self.trim.as_user_dict(), "aircraft": self.cfg.name,
                   "pacing": pacer.stats() if pacer is not None and hasattr(pacer, "stats") else None,
                   "mavlink": self.gcs.stats() if self.gcs is not None else None})
        result = FlightResult(self.schema, rows, n_rows, summary, self.trim, events)
        if out_dir is not None:
            result.paths = write_run(out_dir, self.schema.names, self.schema.units, rows, summary,
                                     formats=sc.outputs.formats, n_rows=n_rows,
                                     decimation=sc.outputs.decimation,
                                     descriptions=tuple(c.description for c in self.schema.channels))
        if error:
            raise FlightDiverged(error + (f" (what was flown is in {out_dir})" if out_dir else ""), result)
        return result

    # ------------------------------------------------------------------ helpers
    def rom_frame_call(self):
        """``(callable, args)`` of the compiled ROM frame of the last :meth:`run` (``callable(*args)`` is one
        frame, as the loop calls it; for ``tools.profile_rom_frame``); None before a run or without a ROM."""
        return getattr(self, "_rom_call", None)

    def _start_rotor(self, x, xdot, gust) -> None:
        """Put the main rotor in its trim state before a run. A time-marching rotor (``get_state``) is left
        in its periodic trim state by the trim itself (first run) and is set back to it (later runs); any
        other rotor is reset to its steady state at the first frame's hub motion and the trim controls."""
        runs = getattr(self, "_runs", 0)
        self._runs = runs + 1
        if hasattr(self.rotor, "get_state") and self.trim.rotor_state is not None:
            if runs:
                self.rotor.set_state(self.trim.rotor_state)
            return
        xdot_hub = xdot.copy()
        xdot_hub[S.I_P:S.I_R + 1] = 0.0  # as the loop: no angular acceleration in the hub motion
        hm = np.empty(14)
        hub_motion_kernel(x, xdot_hub, self.wind, gust, self.ap, hm)
        hub = HubMotion(hm[0:3].copy(), hm[3:6].copy(), hm[6:9].copy(), hm[9:12].copy(), float(hm[12]),
                        float(hm[13]))
        c = self.trim.controls
        trim_controls = RotorControls(float(c[0]), float(c[1]), float(c[2]), self.cfg.main_rotor.omega)
        self.rotor.reset((hub, trim_controls))

    def _fill(self, row, t, x, xdot, diag, loads, inceptors, pitch, frame_wall, hm):
        """Write the record row of state ``x`` (derivative ``xdot``, hub motion without gust ``hm``)."""
        q = x[S.QUAT]
        R = quat_to_dcm(q)
        phi, theta, psi = dcm_to_euler(R)  # = quat_to_euler(q), without a second DCM
        v_ned = R @ x[S.VEL]
        # specific force in body axes: a - g (accelerometer)
        u, v, w = x[S.VEL]
        p, qq, r = x[S.RATES]
        ax = xdot[S.I_U] + qq * w - r * v
        ay = xdot[S.I_V] + r * u - p * w
        az = xdot[S.I_W] + p * v - qq * u
        g_b = R[2] * self.ap.rb.g  # = R.T @ (0, 0, g)
        mu_scale = self._mu_scale
        vals = (t, x[S.I_XN], x[S.I_YE], x[S.I_ZD], self.ap.altitude0 - x[S.I_ZD], u, v, w, p, qq, r,
                q[0], q[1], q[2], q[3], phi, theta, psi, v_ned[0], v_ned[1], v_ned[2],
                ax - g_b[0], ay - g_b[1], az - g_b[2], diag[D_AIRSPEED],
                inceptors[0], inceptors[1], inceptors[2], inceptors[3],
                pitch[0], pitch[1], pitch[2], pitch[3],
                loads[0], loads[1], loads[2], loads[3], loads[4], loads[5],
                loads[5] * self.cfg.main_rotor.omega + diag[D_TR_POWER],
                hm[0] * mu_scale, hm[1] * mu_scale, -hm[2] * mu_scale,
                float(getattr(self.rotor, "out_of_envelope", 0.0)), frame_wall)
        row[: self.n_vehicle] = vals
        rv = self.rotor.state_values()
        row[self.n_vehicle:] = rv if self._rotor_keep is None else rv[self._rotor_keep]

    def _gcs_events(self, gi, t, events) -> None:
        """Log ground-station control taken/released and link-loss failsafe transitions."""
        state = (any(gi.active), gi.failsafe)
        if state == self._gcs_state:
            return
        was_active, was_fs = self._gcs_state
        if state[1] and not was_fs:
            events.append({"t": float(t), "event": "link loss: failsafe, holding trim"})
        elif was_fs and not state[1]:
            events.append({"t": float(t), "event": "ground-station link recovered"})
        if state[0] and not was_active:
            events.append({"t": float(t), "event": f"ground station in control ({gi.source})"})
        self._gcs_state = state


class _Stop(Exception):
    pass


def _progress(n: int, enabled: bool, name: str):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=n, desc=f"fly {name}", unit="frame", mininterval=0.5, leave=False)


def fly(scenario, rotor: str | None = None, out_dir=None, dt: float | None = None,
        duration: float | None = None, progress: bool = False, sinks=(), ground_station=None,
        pacer=None) -> FlightResult:
    """Trim at the scenario's initial condition and fly it (see :class:`Flight`)."""
    flight = Flight(scenario, rotor=rotor, dt=dt, duration=duration, sinks=sinks,
                    ground_station=ground_station)
    return flight.run(out_dir=out_dir, progress=progress, pacer=pacer)
