"""The fixed-step flight loop: Python at the I/O boundary around one compiled kernel.

The whole frame -- scheduled inputs, the pilot model, a ground station's input, actuators, every rotor,
the airframe, the record row, the stop checks -- is :func:`sim.core.flight.flight_frames`, a compiled
generator on arrays prepared once per run (its module docstring is the reference for one frame; the
rotors and their coupling rules are :mod:`sim.core.rotors`, the pilot model's law
:mod:`sim.core.pilot_law`). :meth:`Flight.run` is: prepare, then repeat

    fly a block (one resume: up to ``block`` frames, or fewer at an event) -> hand its rows to the sinks
    -> poll the ground station / send its streams -> act on the events (a stop, a ROM leaving or entering
    its envelope, an error) -> wait for the pacer

Headless it flies blocks of frames (``Flight.block_frames``); paced in real time or with a ground station,
one frame per resume. The numbers do not depend on the blocks (the kernel keeps everything in its arrays),
nor on the wall clock (real-time pacing only sleeps): the same scenario gives the same record bit for bit.
A failure (a rotor's, the airframe diverged) stops the run with a message naming the time and the
quantity; everything flown so far is written before the error is raised.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.airframe import airframe_params, derivs, derivs_body
from sim.controls import single_rotor_channels
from sim.conventions import quat_to_dcm
from sim.core import state as S
from sim.core.airframe import N_HUB_MOTION, airframe_work, hub_motion_at, hub_motion_kernel
from sim.core.stop_table import first_crossed
from sim.io.frame import Channel, FrameSchema, vehicle_schema
from sim.pilot import PITCH_CHANNELS
from sim.rotor import DEFAULT_ROTOR, ROTOR_MODELS
from sim.rotor.contract import HUB_LOAD_NAMES, HUB_LOAD_UNITS, RotorControls
from sim.rotorset import (  # noqa: F401 - ROTOR_RATE_FILTER_RAD_S, RotorRateFilter, uses_rate_filter: API
    ROTOR_RATE_FILTER_RAD_S,
    RotorRateFilter,
    bo105_rotors,
    hub_motion_of,
    kernel_rotors,
    rotor_error,
    uses_rate_filter,
)
from sim.scenario import stop_message
from sim.vehicle import INCEPTOR_LOWER, INCEPTOR_UPPER

__all__ = ["FlightResult", "FlightDiverged", "Flight", "make_rotor", "fly", "BLOCK_FRAMES", "STREAM_WINDOW",
           "CONVERT_MAX_FRAMES", "ENDLESS_FRAMES"]

BLOCK_FRAMES = 200
"""Frames per kernel call of a headless flight (one second at 200 Hz): the sinks get rows in batches of
this many (fewer when a block would take longer than ``BLOCK_WALL_S``); the numbers do not depend on it."""

BLOCK_WALL_S = 0.05
"""[s] A headless block is shortened to about this much wall time, so that a stop request (Ctrl-C) is
seen soon whatever the rotor model costs."""

STREAM_WINDOW = 2000
"""Frames of the per-frame arrays held in memory by a windowed flight (``Flight(window_frames=...)``; ten
seconds at 200 Hz): its memory does not grow with its duration. Also the rows per chunk of the record
stream (``history.arrows``)."""

CONVERT_MAX_FRAMES = 120_000
"""A windowed flight's ``history.npz`` / ``csv`` / ``parquet`` are converted from the record stream at the
end (in one pass, a chunk at a time) when it holds at most this many frames (ten minutes at 200 Hz); longer
flights keep ``history.arrows`` only (``sim.io.record.read_record`` reads it)."""

ENDLESS_FRAMES = 2**62
"""The frame count of a flight without an end (``duration = inf``): it flies until stopped."""


class FlightDiverged(RuntimeError):
    """The flight stopped because a model diverged; ``result`` holds what was flown (already written)."""

    def __init__(self, message: str, result: FlightResult):
        super().__init__(message)
        self.result = result


@dataclass
class FlightResult:
    """What a flight produced: the schema, the recorded rows (``rows[:n_rows]``), the summary dict, the trim
    it started from, the events, the output paths (when written), and with ``Flight(trace_rotors=True)``
    the inputs of every rotor per frame (``trace[name]`` (n_rows - 1, ``sim.core.rotors.N_TRACE``)).
    A windowed flight (``Flight(window_frames=...)``) keeps its last window in memory: ``rows[0]`` is frame
    ``first_frame`` (0 when the whole flight is there); the whole record is on disk (``history.arrows``)."""

    schema: FrameSchema
    rows: np.ndarray
    n_rows: int
    summary: dict
    trim: object
    events: list = field(default_factory=list)
    paths: dict = field(default_factory=dict)
    trace: dict = field(default_factory=dict)
    first_frame: int = 0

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


# indices of the vehicle channels, resolved once
_VS = vehicle_schema()
_IX = {c.name: i for i, c in enumerate(_VS.channels)}


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_")


class Flight:
    """A flight of a scenario: build with the scenario and a rotor kind, then :meth:`run`.

    Parameters
    ----------
    scenario : ``sim.scenario.Scenario``
    rotor : "full" | "rom" (default: the scenario's, else :data:`sim.rotor.DEFAULT_ROTOR`, the ROM)
    dt : frame length [s] (default: the scenario's)
    duration : override of the scenario duration [s] (e.g. shortened runs in CI)
    sinks : objects with ``write(row)`` (or ``write_rows(rows)``, preferred: a block at a time) and
        ``close()`` (telemetry); ``event(t, text, level)`` if they have it receives the events
    rotor_model : an already built main rotor (instead of ``make_rotor(rotor)``)
    trim : a :class:`sim.trim.VehicleTrim` of the scenario's initial condition solved before with this rotor
        (skips the trim; the rotor is set to the trim's periodic state)
    aircraft : an ``AircraftConfig`` flown instead of the scenario's aircraft file (e.g. a mass or
        centre-of-gravity variant of it, ``sim.campaign``)
    ground_station : optional :class:`sim.io.mavlink.MavlinkEndpoint`: polled every frame; in its direct
        mode its pilot input replaces the commands on the axes it controls (the pilot model or schedule
        keeps the others); in its SAS mode the pilot model stays on and the ground-station deflections from
        trim are added to its commands; every frame row is offered to its telemetry streams
    trace_rotors : keep every rotor's inputs and loads per frame (``FlightResult.trace``)

    A ``rotor_model`` that only watches another rotor (it has ``kernel_model``, the rotor flown, and
    ``record_trace(trace, dt)``, e.g. ``tools.validate_db.RecordingRotor``) is handed the main rotor's trace
    (``sim.core.rotors.N_TRACE`` columns per frame) after the run.

    ``rotors`` (after construction) is the aircraft's rotor list (:class:`sim.rotorset.RotorSpec`: the
    main rotor, the tail rotor); ``block_frames`` the frames per kernel call of a headless run.
    """

    def __init__(self, scenario, rotor: str | None = None, dt: float | None = None,
                 duration: float | None = None, sinks=(), ground_station=None, rotor_model=None, trim=None,
                 trace_rotors: bool = False, aircraft=None, window_frames: int | None = None):
        from sim.airframe import is_multi_rotor
        from sim.config.aircraft import AircraftConfig, load_aircraft
        from sim.controls import Actuators, control_params, inceptors_for
        from sim.pilot import Autopilot
        from sim.trim import FlightCondition, trim_vehicle

        self.scenario = scenario
        self.rotor_kind = rotor or scenario.rotor or DEFAULT_ROTOR
        self.dt = float(dt if dt is not None else scenario.dt)
        if not (math.isfinite(self.dt) and 0.0 < self.dt <= 0.05):
            raise ValueError(f"frame length dt = {self.dt!r} s must be in (0, 0.05]")
        self.duration = float(duration if duration is not None else scenario.duration)
        if not (self.duration >= 0.0):  # NaN or negative
            raise ValueError(f"flight duration {self.duration!r} s must be >= 0 (or inf: until stopped)")
        if window_frames is None and not math.isfinite(self.duration):
            window_frames = STREAM_WINDOW
        if window_frames is not None and (int(window_frames) < 1 or int(window_frames) != window_frames):
            raise ValueError(f"window_frames = {window_frames!r} must be a positive integer")
        self.window_frames = None if window_frames is None else int(window_frames)
        if self.window_frames is not None and trace_rotors:
            raise ValueError("trace_rotors keeps every frame in memory: fly it without window_frames")
        # the aircraft: the scenario's, another (a shipped name or a file) or a configuration object (a
        # variant of one, e.g. its CG moved)
        self.cfg = aircraft if isinstance(aircraft, AircraftConfig) else load_aircraft(
            aircraft if aircraft is not None else scenario.aircraft)
        ini = scenario.initial
        self.ap = airframe_params(self.cfg, altitude0=ini.altitude,
                                  dT=getattr(scenario, "temperature_deviation", 0.0))
        self.wind = np.asarray(scenario.wind_ned, dtype=float)
        cond = FlightCondition(speed=ini.speed, climb_rate=ini.climb_rate, turn_rate=ini.turn_rate,
                               sideslip=ini.sideslip, altitude=ini.altitude, heading=ini.heading)
        self.vehicle = None
        if is_multi_rotor(self.cfg):  # every main rotor at its hub, the mixing as actuator channels
            self._init_vehicle(rotor or scenario.rotor, rotor_model, trim, cond)
        else:
            self.rotor = rotor_model if rotor_model is not None else make_rotor(self.rotor_kind, self.cfg)
            # a trim of this condition solved before (e.g. shared by several runs), or solved now; the rotor
            # starts in its periodic state either way (not in the trim's last evaluation)
            self.trim = trim if trim is not None else trim_vehicle(self.cfg, self.rotor, cond, ap=self.ap)
            if getattr(self.trim, "rotor_state", None) is not None and hasattr(self.rotor, "set_state"):
                self.rotor.set_state(self.trim.rotor_state)
        if np.any(self.wind):
            # the trim is relative to the air (the initial speed is an airspeed): in a steady wind the
            # aircraft starts moving with the air, the same trim (a uniform wind is Galilean)
            st = np.array(self.trim.state, dtype=float)
            st[S.VEL] += quat_to_dcm(st[S.QUAT]).T @ self.wind
            self.trim = dataclasses.replace(self.trim, state=st)
        if self.vehicle is None:
            self.cp = control_params(self.cfg)
            self.trim_inceptors = inceptors_for(self.cp, *self.trim.controls)
            self.actuators = Actuators(self.cp, pitch=self.trim.controls)
        self.set_duration(self.duration)
        if self.vehicle is not None:
            bad = sorted({i.channel for i in scenario.inputs if i.channel in PITCH_CHANNELS})
            if bad:
                raise ValueError(f"{scenario.name}: inputs on the blade-pitch channel(s) {bad} of a "
                                 f"single-rotor helicopter; {self.cfg.name} has the inceptors (stick_lat, "
                                 f"stick_lon, collective, pedal) and its mixing")
        self.autopilot = None
        if scenario.pilot is not None and scenario.pilot.enabled:
            gains = scenario.pilot.load_gains(self.cfg)  # the gains are data here (sim.gains designs them)
            self.autopilot = Autopilot(gains, scenario.pilot.phases, self.trim_inceptors,
                                       altitude0=ini.altitude, wind_ned=self.wind)
        self.sinks = list(sinks)
        self.gcs = None
        if ground_station is not None:
            self.attach_ground_station(ground_station)
        self._watcher = self.rotor if hasattr(self.rotor, "record_trace") else None
        if self._watcher is not None and self.window_frames is not None:
            raise ValueError("a rotor that records the trace needs every frame in memory: no window_frames")
        self.trace_rotors = bool(trace_rotors)
        self.block_frames = BLOCK_FRAMES
        self.n_vehicle = len(_VS)
        if self.vehicle is not None:
            self.set_rotors(self.vehicle.rotor_specs(), self.vehicle.actuator_channels(), self._pitch0)
        else:
            self.set_rotors(bo105_rotors(self.cfg, self.ap, getattr(self.rotor, "kernel_model", self.rotor)),
                            single_rotor_channels(self.cp))
        self._mu_scale = 1.0 / (self.cfg.main_rotor.omega * self.cfg.main_rotor.radius)
        self._runs = 0

    def _init_vehicle(self, rotor, rotor_model, trim, cond) -> None:
        """An aircraft with ``[[main_rotors]]`` (``sim.vehicle``): one rotor model per main rotor (``rotor``
        for all of them, else each rotor's own ``model``; ``rotor_model`` a list of built ones), trimmed in
        its inceptors (``sim.trim.aircraft``), flown with one actuator channel per rotor pitch and the
        mixing of its configuration."""
        from sim.trim.aircraft import trim_aircraft
        from sim.vehicle import Vehicle, make_rotors

        kinds = {rotor} if rotor else {e.placement.model for e in self.cfg.rotors}
        self.rotor_kind = kinds.pop() if len(kinds) == 1 else "mixed"
        rotors = list(rotor_model) if rotor_model is not None else make_rotors(self.cfg, rotor or None)
        self.vehicle = veh = Vehicle(self.cfg, rotors, self.ap)
        self.rotor = rotors[0]
        if trim is None:
            self.trim = trim_aircraft(self.cfg, veh, cond, ap=self.ap)
        else:
            self.trim = trim
            for rot, st in zip(rotors, trim.rotor_states or (), strict=False):
                if st is not None and hasattr(rot, "set_state"):
                    rot.set_state(st)
        self.cp = None
        self.actuators = None
        self.trim_inceptors = np.asarray(self.trim.inceptors, float).copy()
        self._pitch0 = veh.channel_pitches(self.trim_inceptors)
        self._tail0 = veh.pitches(self.trim_inceptors)[1]

    def set_rotors(self, rotors, channels=None, pitch=None) -> None:
        """Fly this list of rotors (:class:`sim.rotorset.RotorSpec`; the first is the record's main rotor)
        with these actuator channels (:class:`sim.controls.ActuatorChannels`, default the ones set) starting
        at the pitches ``pitch`` (n_channels,) [rad] (default: the trim's for the four standard channels).
        The schema follows (each further rotor's loads and states, each further channel's pitch)."""
        from sim.controls import CHANNELS

        if channels is not None:
            self.channels = channels
        ch = self.channels
        if tuple(ch.names) == CHANNELS and self.actuators is not None:
            self._act_pitch = self.actuators.pitch  # the Python actuators' state: one pitch per channel
        else:
            if pitch is None:
                raise ValueError(f"set_rotors: channels {ch.names} need their starting pitches")
            self._act_pitch = np.clip(np.asarray(pitch, float).reshape(len(ch.names)), ch.lo, ch.hi)
        self.rotors = list(rotors)
        self._kr = kernel_rotors(self.rotors, self.dt)
        self.schema, self._cols = _schema(self._kr.specs, ch.names)

    def attach_ground_station(self, endpoint) -> None:
        """Fly with a MAVLink ground station (its failsafe holds this flight's trim)."""
        endpoint.set_trim(*self.trim_inceptors)
        self.gcs = endpoint

    # ------------------------------------------------------------------ the loop
    def set_duration(self, duration: float) -> None:
        """Fly ``duration`` [s] (``inf``: until stopped) from the initial condition: the frame count and,
        for a flight held in memory, the frame times and scheduled inputs."""
        from sim.pilot import frame_times, precompute_inputs

        self.duration = float(duration)
        if math.isfinite(self.duration):
            self.n_frames = int(math.floor(self.duration / self.dt + 1e-9))  # as frame_times
        else:
            self.n_frames = ENDLESS_FRAMES
        if self.window_frames is None:  # the whole flight in memory
            self.times = frame_times(self.duration, self.dt)
            self.plan = precompute_inputs(self.scenario.inputs, self.times)
        else:  # a window of it at a time (Flight._fill_window)
            self.times = self.plan = None

    def run(self, out_dir: str | Path | None = None, progress: bool = False, pacer=None,
            stop=None) -> FlightResult:
        """Fly the scenario; write the outputs to ``out_dir`` (if given) even when the run fails or is
        stopped.

        ``stop`` (e.g. a :class:`sim.stopping.StopRequest`) is looked at before every block: once true the
        flight ends at that frame boundary with status ``interrupted`` and its ``reason``. With ``out_dir``
        the record streams to ``history.arrows`` as it flies (:mod:`sim.io.stream`) and the configured
        formats are written at the end (from memory, or converted from the stream for a windowed flight
        of at most ``CONVERT_MAX_FRAMES`` frames). A write that fails is reported with its path in the events
        and the summary's ``record``; the record in memory then goes to a rescue directory
        (:func:`rescue_dir`)."""
        from sim.core.flight import C_BASE, C_END, C_K, C_LAST, E_END, E_ERROR, E_FLAG, E_STOP
        from sim.io.record import make_summary

        sc = self.scenario
        stream = self._open_stream(out_dir) if out_dir is not None else None
        k_ = self._kernel()
        ctl, rows = k_.ctl, k_.rows
        n_frames = self.n_frames
        ctl[C_LAST] = n_frames
        W = rows.shape[0] - 1  # frames per window (the whole flight when not windowed)
        dt = self.dt
        events: list[dict] = []
        stop_reason = error = interrupted = None
        gcs = self.gcs
        self._gcs_state = (False, False)
        paced = pacer is not None or gcs is not None
        block_max = 1 if paced else max(1, int(self.block_frames))
        block = block_max
        wall_col = _IX["frame_wall"]
        rows[0, wall_col] = 0.0
        self._to_sinks(rows[0:1])
        flushed = 0  # the first frame whose row has not gone to the stream
        chunk = STREAM_WINDOW

        def flush(k_end):  # rows of frames flushed .. k_end to the stream
            nonlocal flushed
            if stream is not None and k_end >= flushed:
                b = int(ctl[C_BASE])
                stream.write(rows[flushed - b:k_end - b + 1], flushed, k_end * dt)
                if stream.error is not None and not any(e.get("kind") == "record" for e in events):
                    events.append({"t": k_end * dt, "event": stream.error, "kind": "record"})
            flushed = k_end + 1

        if pacer is not None:
            pacer.start()
        wall0 = time.perf_counter()
        bar = _progress(None if n_frames == ENDLESS_FRAMES else n_frames, progress, sc.name)
        clock = time.perf_counter
        fly = k_.fly
        try:
            while ctl[C_K] < n_frames:
                if stop:
                    interrupted = getattr(stop, "reason", None) or "stop requested"
                    events.append({"t": float(ctl[C_K]) * dt, "event": f"interrupted: {interrupted}"})
                    break
                k0 = int(ctl[C_K])
                base = int(ctl[C_BASE])
                if k0 == base + W:  # the window is full: its rows to the stream, the next window
                    flush(k0)
                    self._next_window(k_, k0)
                    base = k0
                if gcs is not None:
                    self._poll_ground_station(k_, k0 * dt, events)
                ctl[C_END] = min(k0 + block, n_frames, base + W)
                f0 = clock()
                ev = fly()
                k1 = int(ctl[C_K])
                if k1 > k0:
                    w_frame = (clock() - f0) / (k1 - k0)
                    rows[k0 + 1 - base:k1 + 1 - base, wall_col] = w_frame
                    self._to_sinks(rows[k0 + 1 - base:k1 + 1 - base])
                    if gcs is not None:
                        gcs.send_due(k1 * dt, rows[k1 - base])
                    if not paced:  # about BLOCK_WALL_S per block: a stop request is seen soon
                        block = max(1, min(block_max, int(BLOCK_WALL_S / max(w_frame, 1e-9))))
                    if k1 - flushed + 1 >= chunk:
                        flush(k1)
                if ev & E_FLAG:
                    self._rom_flags()
                if ev & E_ERROR:
                    raise _Stop(self._error_message(k_))
                if ev & E_STOP:
                    stop_reason = self._stop_reason(k_.stops, rows[k1 - base])
                    events.append({"t": k1 * dt, "event": f"stopped: {stop_reason}"})
                    break
                if pacer is not None:
                    pacer.wait_next()
                if bar is not None:
                    bar.update(k1 - k0)
                if ev & E_END:
                    break
        except _Stop as e:
            error = str(e)
            events.append({"t": float(ctl[C_K]) * dt, "event": f"diverged: {error}"})
        finally:
            k_done = int(ctl[C_K])
            base = int(ctl[C_BASE])
            self._sync_roms()
            if pacer is not None and hasattr(pacer, "stop"):
                pacer.stop()
            if bar is not None:
                bar.close()
            status = ("failed" if error else "interrupted" if interrupted
                      else "stopped" if stop_reason else "completed")
            if gcs is not None and hasattr(gcs, "announce_end"):
                gcs.announce_end(status, error or interrupted or stop_reason)
            self._close_sinks(events, k_done * dt)
            if stream is not None:
                flush(k_done)
                stream.close(rows[k_done - base], k_done)
                if stream.error is not None and not any(e.get("kind") == "record" for e in events):
                    events.append({"t": k_done * dt, "event": stream.error, "kind": "record"})
        wall = time.perf_counter() - wall0
        n_rows = k_done + 1 - base  # rows of this run in memory (the last window's when windowed)
        end = {name: float(rows[k_done - base, i])
               for i, name in enumerate(self.schema.names[: self.n_vehicle])}
        summary = make_summary(
            scenario=sc.name, duration=k_done * dt, frames=k_done, dt=self.dt, wall_time=wall,
            end_state=end, events=events, error=error, status=status,
            reason=error or interrupted or stop_reason,
            extra={"rotor": self.rotor_kind, "trim": self.trim.as_user_dict(), "aircraft": self.cfg.name,
                   "pacing": pacer.stats() if pacer is not None and hasattr(pacer, "stats") else None,
                   "mavlink": self.gcs.stats() if self.gcs is not None else None,
                   "record": self._record_info(stream, base)})
        trace = ({s.name: k_.trace[:k_done, i].copy() for i, s in enumerate(self._kr.specs)}
                 if self.trace_rotors else {})
        if self._watcher is not None:
            self._watcher.record_trace(k_.trace[:k_done, 0], self.dt)
        result = FlightResult(self.schema, rows, n_rows, summary, self.trim, events, trace=trace,
                              first_frame=base)
        if out_dir is not None:
            result.paths = self._write_outputs(out_dir, result, stream)
        if error:
            where = result.paths.get("summary")
            raise FlightDiverged(error + (f" (what was flown is in {where.parent})" if where else ""), result)
        return result

    # ------------------------------------------------------------------ the kernel's arrays
    def _kernel(self) -> _Kernel:
        """Everything the kernel flies on, for one run from the trim state; row 0 written, rotors started."""
        from sim.core.airframe import N_DIAG
        from sim.core.flight import (
            C_ROW0,
            N_CTL,
            Actuators,
            FlightPlan,
            FlightVars,
            GcsInput,
            Record,
            Turbulence,
            flight_frames,
        )
        from sim.core.pilot_law import pilot_reset, pilot_state
        from sim.core.wind import N_DRYDEN_STATE, DrydenParams, dryden_noise, milf8785c_low_altitude
        from sim.pilot import pilot_tables

        sc, dt, kr = self.scenario, self.dt, self._kr
        n_frames = self.n_frames if self.window_frames is None else min(self.window_frames, self.n_frames)
        c = np.ascontiguousarray
        ch = self.channels
        n_ch = len(ch.names)
        plan = FlightPlan(*self._plan_arrays(0, n_frames), np.array([dt]))
        act = Actuators(c(ch.lo, float), c(ch.hi, float), c(ch.rate, float), c(ch.g0, float), c(ch.G, float),
                        self._act_pitch, np.zeros(n_ch), np.zeros(n_ch), np.zeros(4),
                        np.array([kr.tail_channel], np.int64))
        gcs = GcsInput(np.zeros(1, np.int64), np.zeros(4), np.zeros(4))
        x = self.trim.state.astype(float).copy()
        if self.vehicle is None:
            xdot, diag = derivs(self.ap, x, self.trim.hub_loads, self.trim.controls[3], self.wind)
        else:
            self._act_pitch[:] = self._pitch0  # every run starts with the actuators at the trim pitches
            xdot, diag = derivs_body(self.ap, x, self.trim.hub_loads, float(np.sum(self.trim.rotor_powers)),
                                     self._tail0, self.wind)
        hm_rec = np.zeros(N_HUB_MOTION)
        zero3 = np.zeros(3)
        hub_motion_kernel(x, xdot, self.wind, zero3, self.ap, hm_rec)
        fv = FlightVars(x, c(xdot), c(diag).reshape(N_DIAG), c(self.wind).reshape(3), np.zeros(3),
                        np.zeros(3), zero3, hm_rec, np.zeros(4), airframe_work())
        turb = getattr(sc, "turbulence", None)
        if turb is not None:
            # MIL-F-8785C low-altitude intensities and scales (the model holds to 1000 ft: clamped there)
            dp = milf8785c_low_altitude(min(max(sc.initial.altitude, 3.0), 300.0), turb.wind_20ft)
            if self.window_frames is None:
                noise = dryden_noise(turb.seed, n_frames)
            else:  # the same sequence, a window at a time (Flight._next_window)
                self._noise_gen = np.random.Generator(np.random.PCG64(int(turb.seed)))
                noise = self._noise_gen.standard_normal((n_frames, N_DRYDEN_STATE))
            tu = Turbulence(np.ones(1, np.int64), noise, dp, np.zeros(5))
        else:
            off = DrydenParams(np.zeros(3), np.ones(3), 1.0)
            tu = Turbulence(np.zeros(1, np.int64), np.zeros((0, 5)), off, np.zeros(5))
        tb = pilot_tables(self.autopilot, self.trim_inceptors)
        ps = pilot_state()
        if self.autopilot is not None:
            pilot_reset(tb, ps, x, 0.0)
        rows = self.schema.empty_rows(n_frames + 1)
        cols = self._cols
        rec = Record(rows, cols["chan"], cols["loads"], cols["state"], np.array([self._mu_scale]),
                     np.zeros((3, 3)), np.zeros(3), np.zeros(3))
        stops = self.scenario.stop.limits(self.schema)  # the scenario's one stop check, as data
        trace = kr.trace(n_frames if (self.trace_rotors or self._watcher is not None) else 0)
        ctl = np.zeros(N_CTL, np.int64)
        # row 0: the trim state, the trim's loads, inceptors and pitches; the rotors' states as they are
        rs = kr.rs
        kr.start()
        rs.loads[:] = 0.0
        if self.vehicle is None:
            rs.loads[0] = self.trim.hub_loads
            rs.power[1] = float(self.trim.hub_loads[5]) * float(rs.omega[0])
            controls = self.actuators.step(*self.trim_inceptors, 0.0, source="trim", t=0.0)
            act.inc[:] = controls.inceptors()
        else:
            rs.loads[: len(self.trim.rotor_loads)] = self.trim.rotor_loads
            rs.power[1] = float(np.sum(self.trim.rotor_powers))
            act.inc[:] = np.clip(self.trim_inceptors, INCEPTOR_LOWER, INCEPTOR_UPPER)
        act.out[:] = self.trim.controls if n_ch == 4 and self.vehicle is None else self._act_pitch
        args = (ctl, plan, act, gcs, fv, tu, self.ap, rs, kr.roms, kr.fulls, tb, ps, rec, stops, trace)
        gen = flight_frames(*args)
        ctl[C_ROW0] = 1
        next(gen)
        self._start_rotors(x, xdot, fv.gust)
        kr.start()
        return _Kernel(ctl, rows, gen.__next__, args, trace, gcs, stops)

    def _plan_arrays(self, base: int, n: int):
        """The scheduled inputs of frames ``base`` .. ``base + n - 1`` (``FlightPlan`` without ``dt``): the
        frame start times ``(base + i) dt`` (i = 0..n, exact multiples as ``sim.pilot.frame_times``), the
        inceptor increments, trim + those, the direct pitch increments by actuator channel."""
        from sim.pilot import precompute_inputs

        c = np.ascontiguousarray
        if base == 0 and self.plan is not None:
            times, ip = self.times, self.plan
        else:
            times = (base + np.arange(n + 1, dtype=float)) * self.dt
            ip = precompute_inputs(self.scenario.inputs, times)
        inc_sched = c(ip.inceptors, float)
        ch = self.channels
        pitch_plan = np.zeros((n + 1, len(ch.names)))  # the scenario's direct pitch inputs, by channel name
        for j, name in enumerate(PITCH_CHANNELS):
            if name in ch.names:
                pitch_plan[:, ch.names.index(name)] = ip.pitches[:, j]
        return c(times, float), inc_sched, c(self.trim_inceptors + inc_sched), pitch_plan

    def _next_window(self, k_, base: int) -> None:
        """Move a windowed flight's per-frame arrays on to frames ``base`` .. (in place: the kernel holds
        them): the last row becomes row 0, the scheduled inputs and the turbulence noise of the new frames."""
        from sim.core.flight import C_BASE

        ctl, rows = k_.ctl, k_.rows
        W = rows.shape[0] - 1
        rows[0] = rows[W]
        rows[1:] = np.nan
        plan = k_.args[1]
        for dst, src in zip(plan[:4], self._plan_arrays(base, W), strict=True):
            dst[:] = src
        turb = k_.args[5]
        if turb.noise.shape[0]:
            turb.noise[:] = self._noise_gen.standard_normal(turb.noise.shape)
        ctl[C_BASE] = base

    def _open_stream(self, out_dir):
        """The record stream ``out_dir/history.arrows``; an output directory that cannot be written is an
        ``OSError`` naming it, before anything is flown."""
        from sim.io.stream import RecordStream

        out = Path(out_dir)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OSError(e.errno, f"cannot create the output directory {out}: {e.strerror or e}") from e
        sch, sc = self.schema, self.scenario
        return RecordStream(out / "history.arrows", sch.names, sch.units,
                            tuple(ch.description for ch in sch.channels),
                            meta={"scenario": sc.name}, decimation=sc.outputs.decimation,
                            rescue=lambda: rescue_dir(sc.name))

    @staticmethod
    def _record_info(stream, base: int) -> dict:
        if stream is None:
            return {"stream": None, "in_memory_from_frame": base}
        return {"stream": stream.first_path.name, "stream_rows": stream.rows_written,
                "rows_lost": stream.rows_lost, "error": stream.error, "in_memory_from_frame": base,
                "stream_rescued_to": None if stream.rescued is None else str(stream.rescued)}

    def _write_outputs(self, out_dir, result, stream) -> dict:
        """``history.<format>`` and ``summary.json`` in ``out_dir`` (from memory when the whole flight is
        there, else converted from the stream up to ``CONVERT_MAX_FRAMES`` frames; where the stream went
        on after the disk filled, when it did). If that fails, the record in memory goes to
        :func:`rescue_dir` and every place is named in the summary and the events; if even that fails, the
        events say so (nothing is raised: what reached the disk stays there)."""
        from sim.io.record import write_run, write_summary
        from sim.io.stream import convert_stream

        sc, sch = self.scenario, self.schema
        desc = tuple(c.description for c in sch.channels)
        summary = result.summary
        rec = summary["record"]
        formats = sc.outputs.formats
        whole = result.first_frame == 0
        if stream is not None and stream.rescued is not None:  # the disk filled: the rest goes where it went
            out_dir = stream.rescued.parent
        try:
            if whole:
                rec["converted"] = False  # written from memory
                paths = write_run(out_dir, sch.names, sch.units, result.rows, summary, formats=formats,
                                  n_rows=result.n_rows, decimation=sc.outputs.decimation, descriptions=desc)
                if stream is not None:
                    paths["stream"] = stream.path
                return paths
            paths = {"stream": stream.path}
            summary = dict(summary)
            rec["converted"] = (stream.error is None and stream.rescued is None
                                and stream.rows_written - 1 <= CONVERT_MAX_FRAMES)
            if rec["converted"]:
                paths.update(convert_stream(stream.path, out_dir, formats))
            summary["files"] = {k: v.name for k, v in paths.items()}
            summary["recorded_frames"] = stream.rows_written
            paths["summary"] = write_summary(Path(out_dir) / "summary.json", summary)
            return paths
        except OSError as e:
            return self._rescue(out_dir, result, stream, e)

    def _rescue(self, out_dir, result, stream, e: OSError) -> dict:
        """Writing to ``out_dir`` failed with ``e``: the record in memory (the whole flight, or its last
        window) and the summary go to a new :func:`rescue_dir`; the events and the summary's ``record`` say
        where everything is."""
        from sim.io.record import write_run

        sc, sch = self.scenario, self.schema
        summary = result.summary
        rec = summary["record"]
        rec["converted"] = False
        rec["error"] = rec.get("error") or f"{out_dir}: {e}"
        first, last = result.first_frame, result.first_frame + result.n_rows - 1
        whole_stream = stream is not None and stream.error is None
        text = f"writing the flight's outputs to {out_dir} failed: {e}"
        if whole_stream:
            text += f"; the whole record is in {stream.path}"
        try:
            where = rescue_dir(sc.name)
            rec["rescued_to"] = str(where)
            text += f"; the record in memory (frames {first} .. {last}) and the summary are in {where}"
            ev = {"t": summary["duration_s"], "event": text, "kind": "record"}
            result.events.append(ev)
            summary["events"].append(ev)
            paths = write_run(where, sch.names, sch.units, result.rows, summary, formats=("npz",),
                              n_rows=result.n_rows, decimation=sc.outputs.decimation if first == 0 else 1,
                              descriptions=tuple(c.description for c in sch.channels))
        except OSError as e2:
            text = f"{text}; the rescue failed too ({e2}): " + (
                "the record on disk is the stream" if whole_stream else
                f"frames {first} .. {last} are lost")
            if result.events and result.events[-1].get("kind") == "record":
                result.events[-1]["event"] = text  # the same dict as the summary's
            else:
                ev = {"t": summary["duration_s"], "event": text, "kind": "record"}
                result.events.append(ev)
                summary["events"].append(ev)
            rec["rescued_to"] = None
            paths = {}
        if stream is not None:
            paths["stream"] = stream.path
        return paths

    def _start_rotors(self, x, xdot, gust) -> None:
        """Put every rotor in its trim state before a run. A time-marching rotor (``get_state``) is left in
        its periodic trim state by the trim itself (first run) and is set back to it (later runs); any
        other rotor is reset to its steady state at the first frame's hub motion and its trim pitches."""
        runs = self._runs
        self._runs = runs + 1
        xdot_hub = xdot.copy()
        xdot_hub[S.I_P:S.I_R + 1] = 0.0  # as the loop: no angular acceleration in the hub motion
        rs = self._kr.rs
        pitch = np.asarray(self.trim.controls if len(self.channels.names) == 4 else self._act_pitch, float)
        states = (list(self.trim.rotor_states) if self.vehicle is not None else [self.trim.rotor_state])
        for i, spec in enumerate(self._kr.specs):
            rotor = spec.model
            if hasattr(rotor, "get_state"):
                if i < len(states) and states[i] is not None and runs:
                    rotor.set_state(states[i])
                continue
            hm = np.empty(N_HUB_MOTION)
            hub_motion_at(x, xdot_hub, self.wind, gust, rs.r_hub[i], rs.shaft[i], self.ap, hm)
            if rs.mirror[i] and getattr(rotor, "sense", 1) != spec.sense:  # else the object mirrors itself
                hm[[1, 3, 5, 7, 9, 11]] *= -1.0
            th = [float(pitch[ch]) if ch >= 0 else 0.0 for ch in spec.channels]
            rotor.reset((hub_motion_of(hm), RotorControls(th[0], th[1], th[2], float(rs.omega[i]))))

    def _stop_reason(self, stops, row) -> str:
        """Why the kernel stopped after ``row``: the limit of the scenario's stop table it crossed
        (``sim.scenario.stop_message``)."""
        i = first_crossed(stops, row)
        if i < 0:  # the compiled function and the same function in Python disagree: a bug
            raise RuntimeError(f"the compiled stop check fired, the uncompiled one does not (row "
                               f"{row.tolist()})")
        return stop_message(stops, i, row, self.schema.names)

    # ------------------------------------------------------------------ I/O and events
    def _to_sinks(self, rows) -> None:
        for s in self.sinks:
            w = getattr(s, "write_rows", None)
            if w is not None:
                w(rows)
            else:
                for r in rows:
                    s.write(r)

    def _close_sinks(self, events, t_end) -> None:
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
                events.append({"t": float(t_end), "event": f"telemetry sink error: {e}"})
            for w in getattr(s, "warnings", ()):  # e.g. a viewer lost (each reported once by the sink)
                events.append({"t": float(t_end), "event": f"telemetry: {w}"})

    def _poll_ground_station(self, k_, t, events) -> None:
        """Poll the ground station and give its input to the next frame (``sim.core.flight.GcsInput``)."""
        from sim.core.flight import GCS_DIRECT, GCS_NONE, GCS_SAS

        gcs = self.gcs
        gcs.poll()
        gi = gcs.pilot_input()
        self._gcs_events(gi, t, events)
        g = k_.gcs
        if any(gi.active):
            g.mode[0] = GCS_SAS if (gi.augment and self.autopilot is not None) else GCS_DIRECT
            g.active[:] = [1.0 if a else 0.0 for a in gi.active]
            g.val[:] = (gi.lat, gi.lon, gi.coll, gi.ped)
        else:
            g.mode[0] = GCS_NONE

    def _rom_flags(self) -> None:
        """A ROM entered or left its envelope at the last frame: its own bookkeeping (warning, count)."""
        kr = self._kr
        rs = kr.rs
        for i, spec in enumerate(kr.specs):
            if rs.flag[i] != rs.flag_seen[i]:
                th = rs.pitch[i]
                ctl = (float(th[0]), float(th[1]), float(th[2]), float(rs.omega[i]))
                spec.model.frame_status(int(rs.status[i]), rs.hm[i], ctl, self.dt)
                rs.flag_seen[i] = rs.flag[i]

    def _sync_roms(self) -> None:
        """After a run: a ROM still flagged keeps the status and density of its last step (as it would
        after its own ``step``)."""
        rs = self._kr.rs
        for i, spec in enumerate(self._kr.specs):
            if rs.flag[i] and spec.kind == "rom":
                spec.model.status = int(rs.status[i])
                spec.model.rho = float(rs.hm[i, 12])

    def _error_message(self, k_) -> str:
        from sim.core.flight import C_CODE, C_ERROR, C_K, C_ROTOR, ERR_INCEPTOR, ERR_ROTOR

        ctl = k_.ctl
        k = int(ctl[C_K])
        t = k * self.dt
        what = int(ctl[C_ERROR])
        if what == ERR_INCEPTOR:  # the error of Actuators.step (pitches held): raised as before
            i = k_.args[4].inc
            if self.actuators is None:
                raise ValueError(f"Actuators.step: non-finite inceptor at t = {t} s: {tuple(i.tolist())}")
            self.actuators.step(float(i[0]), float(i[1]), float(i[2]), float(i[3]), self.dt, t=t)
        if what == ERR_ROTOR:
            return rotor_error(self._kr, int(ctl[C_ROTOR]), int(ctl[C_CODE]), self.dt, t + self.dt)
        x = k_.args[4].x
        bad = [S.STATE_NAMES[i] for i in range(S.N_STATE) if not np.isfinite(x[i])]
        return f"t = {t + self.dt:.3f} s: airframe diverged (non-finite {bad or 'derivative'})"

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


class _Kernel:
    """One run's kernel: ``ctl`` (the control array), ``rows`` (the record), ``fly`` (one resume), ``args``
    (what the kernel was given, in its order), ``trace``, ``gcs`` (the ground-station input arrays),
    ``stops`` (the stop table it checks). ``args`` must live as long as ``fly``: the compiled generator
    holds no references to its arrays (``sim.core.flight.flight_frames`` is compiled without reference
    counting, docs/flight_loop.md)."""

    def __init__(self, ctl, rows, fly, args, trace, gcs, stops):
        self.ctl, self.rows, self.fly, self.args, self.trace, self.gcs = ctl, rows, fly, args, trace, gcs
        self.stops = stops


def _schema(specs, channel_names) -> tuple[FrameSchema, dict]:
    """The frame schema of a flight with these frame-stepped rotors and actuator channels, and where the
    kernel writes: the vehicle channels (the first rotor's loads and flight parameters, the four standard
    pitch channels among them), then the pitch of every other channel, then per rotor its own channels (a
    rotor channel the vehicle part already has, the ROM's ``out_of_envelope``, is recorded once); the loads
    of every further rotor as ``<name>_hub_X`` ... ."""
    chans = list(_VS.channels)
    chan = []
    for name in channel_names:
        if name in _IX:
            chan.append(_IX[name])
        else:
            chan.append(len(chans))
            chans.append(Channel(name, "rad", f"blade pitch of actuator channel {name}"))
    load_cols, state_cols = [], []
    for i, spec in enumerate(specs):
        slug = _slug(spec.name)
        if i == 0:
            load_cols.append(_IX["hub_X"])
        else:
            load_cols.append(len(chans))
            chans += [Channel(f"{slug}_hub_{n}", u, f"{spec.name}: hub load {n} (its shaft axes)")
                      for n, u in zip(HUB_LOAD_NAMES, HUB_LOAD_UNITS, strict=True)]
        own = [ch for ch in spec.model.state_channels if ch.name not in _VS.names]
        state_cols.append(len(chans) if own else -1)
        if i > 0:
            own = [Channel(f"{slug}_{ch.name}", ch.unit, f"{spec.name}: {ch.description}") for ch in own]
        chans += own
    cols = {"chan": np.array(chan, np.int64), "loads": np.array(load_cols, np.int64),
            "state": np.array(state_cols, np.int64)}
    return FrameSchema(tuple(chans)), cols


class _Stop(Exception):
    pass


def _progress(n: int | None, enabled: bool, name: str):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=n, desc=f"fly {name}", unit="frame", mininterval=0.5, leave=False)


def fly(scenario, rotor: str | None = None, out_dir=None, dt: float | None = None,
        duration: float | None = None, progress: bool = False, sinks=(), ground_station=None,
        pacer=None, aircraft=None) -> FlightResult:
    """Trim at the scenario's initial condition and fly it (see :class:`Flight`)."""
    flight = Flight(scenario, rotor=rotor, dt=dt, duration=duration, sinks=sinks,
                    ground_station=ground_station, aircraft=aircraft)
    return flight.run(out_dir=out_dir, progress=progress, pacer=pacer)


def rescue_dir(name: str) -> Path:
    """Where a flight's record goes when its output directory cannot be written: a new directory in the
    system's temporary directory (``$TMPDIR``)."""
    import tempfile

    return Path(tempfile.mkdtemp(prefix=f"helisim-rescue-{_slug(name)}-"))
