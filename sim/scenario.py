"""Scenarios: a TOML file -> a frozen, validated :class:`Scenario` (SI units and radians inside).

A scenario says what to fly: the aircraft, the rotor model, the initial condition (by trim), the duration
and step, input schedules on top of trim, the pilot model's phases and targets, stop conditions, outputs,
and the expected manoeuvre as machine-checkable expectations. Units are part of the key names (``_deg``,
``_kn``, ``_fpm``, ``_m``, ``_s``, ``_deg_s``, ``_rad_s``, ``_hz``); inceptor amplitudes are normalised
travel and have no suffix. Validation is strict (:mod:`sim.config.toml_tables`): unknown keys (named with
the closest valid key, before any missing key), wrong types, a wrong unit suffix, NaN/inf and out-of-range
values raise :class:`ScenarioError` naming the file and the dotted key, e.g.
``scenarios/x.toml: inputs[2].amplitude_deg: expected a number, got 'big'`` or
``scenarios/x.toml: duraton_s: unknown key; did you mean duration_s?``.

File layout (every table but ``[initial]`` optional; see ``scenarios/*.toml`` for complete examples)::

    name, description, expected, aircraft (path, default the shipped Bo-105), rotor ("full" | "rom",
    default ``sim.rotor.DEFAULT_ROTOR``, the ROM), duration_s, dt_s (default 0.005)
    [initial]      speed_kn, climb_fpm, heading_deg, altitude_m, turn_rate_deg_s, sideslip_deg
    [environment]  wind_speed_kn, wind_from_deg, turbulence ("none" | "dryden"), turbulence_wind_20ft_kn,
                   turbulence_seed, temperature_deviation_k (ISA + dT day, -60 .. 60 K)
    [[inputs]]     channel, kind (step | doublet | 3211 | multistep | sine | sweep | ramp | table | file),
                   start_s and the shape's keys (amplitude or amplitude_deg, pulse_s, frequency_rad_s, ...)
    [pilot]        enabled, gains ("designed" (default: LQR, sim.gains), "default" (hand-set) or a .npz
                   written by PilotGains.save)
    [[pilot.phases]] start_s, name, hold = [...], open_loop = [...], sas, attitude,
                   targets speed_kn, lateral_speed_kn, altitude_m, climb_fpm, flight_path_deg, heading_deg,
                   yaw_rate_deg_s, roll_deg, pitch_deg, each with an optional <quantity>_ramp_s, or as a
                   profile: a list of values with <quantity>_times_s (from phase entry)
    [stop]         altitude_below_m, altitude_above_m, roll_limit_deg, pitch_limit_deg, rate_limit_deg_s,
                   speed_above_kn, speed_below_kn, time_s
    [outputs]      formats = ["npz", "csv", "parquet"], decimation
    [[expect]]     description, channel, kind (change | mean | range | amplitude | frequency), window_s,
                   min_<unit>, max_<unit>
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.config.toml_tables import UNITS, ConfigError, read_toml
from sim.config.toml_tables import Table as TomlTable
from sim.conventions import DEG, KT
from sim.core.stop_table import StopTable, first_crossed
from sim.pilot import (
    DESIGNED_GAINS_PATH,
    EXCLUSIVE,
    INCEPTOR_CHANNELS,
    INPUT_CHANNELS,
    PITCH_CHANNELS,
    QUANTITIES,
    Autopilot,
    InputPlan,
    Multistep,
    Phase,
    PilotGains,
    Ramp,
    ScheduledInput,
    Sine,
    Step,
    Sweep,
    Table,
    Target,
    default_gains,
    designed_gains,
    doublet,
    frame_times,
    load_recorded,
    precompute_inputs,
    three_two_one_one,
)
from sim.rotor import ROTOR_MODELS

__all__ = [
    "ScenarioError",
    "InitialCondition",
    "PilotSpec",
    "StopConditions",
    "stop_message",
    "Outputs",
    "Expectation",
    "Scenario",
    "load_scenario",
    "parse_scenario",
    "scenarios_dir",
    "shipped_scenarios",
    "INPUT_KINDS",
    "ROTORS",
]

ROTORS = ROTOR_MODELS
INPUT_KINDS = ("step", "doublet", "3211", "multistep", "sine", "sweep", "ramp", "table", "file")
EXPECT_KINDS = ("change", "mean", "range", "amplitude", "frequency")

# channel unit of the frame schema -> TOML unit suffixes that convert to it
_COMPATIBLE = {
    "m": ("m",),
    "m/s": ("m_s", "kn", "fpm"),
    "rad": ("deg", "rad"),
    "rad/s": ("deg_s", "rad_s"),
    "-": ("",),
    "s": ("s",),
    "N": ("",),
    "N m": ("",),
    "W": ("",),
    "m/s^2": ("",),
}


class ScenarioError(ConfigError):
    """A scenario is invalid; the message names the file and the dotted key."""


# --------------------------------------------------------------------------------------------------
# the parts of a scenario
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class InitialCondition:
    """The trim the run starts from: ``speed`` [m/s] (airspeed), ``climb_rate`` [m/s] (up positive),
    ``heading`` [rad], ``altitude`` [m] (ISA, at z_d = 0), ``turn_rate`` [rad/s], ``sideslip`` [rad]."""

    speed: float = 0.0
    climb_rate: float = 0.0
    heading: float = 0.0
    altitude: float = 0.0
    turn_rate: float = 0.0
    sideslip: float = 0.0

    @property
    def flight_path_angle(self) -> float:
        """Flight-path angle [rad] (climb positive); +-pi/2 in a vertical climb/descent, 0 in hover."""
        if self.speed == 0.0 and self.climb_rate == 0.0:
            return 0.0
        return (
            math.asin(max(-1.0, min(1.0, self.climb_rate / self.speed)))
            if self.speed > 0
            else math.copysign(math.pi / 2, self.climb_rate)
        )


@dataclass(frozen=True)
class PilotSpec:
    """The pilot model of a scenario: ``enabled``, ``gains`` ("default", "designed" or a path), ``phases``."""

    enabled: bool = True
    gains: str = "designed"
    phases: tuple[Phase, ...] = (Phase(),)

    def load_gains(self) -> PilotGains:
        if self.gains == "designed":
            return designed_gains()
        return default_gains() if self.gains == "default" else PilotGains.load(self.gains)

    def autopilot(self, trim_inceptors, altitude0: float = 0.0, wind_ned=(0.0, 0.0, 0.0)) -> Autopilot:
        """An :class:`~sim.pilot.Autopilot` flying these phases from the given trim."""
        return Autopilot(self.load_gains(), self.phases, trim_inceptors, altitude0, wind_ned)


# record-row channel of a stop limit -> (quantity in messages, message unit, SI value of one message unit)
_STOP_CHANNELS = {
    "alt": ("altitude", "m", 1.0),
    "phi": ("roll", "deg", DEG),
    "theta": ("pitch", "deg", DEG),
    "p": ("roll rate", "deg/s", DEG),
    "q": ("pitch rate", "deg/s", DEG),
    "r": ("yaw rate", "deg/s", DEG),
    "airspeed": ("airspeed", "kn", KT),
}


def stop_message(limits: StopTable, i: int, row, names) -> str:
    """Why the run stopped at limit ``i`` (``sim.core.stop_table.first_crossed``) of ``row``; ``names`` of
    the row's channels. E.g. ``roll -70.2 deg beyond 60 deg``, ``altitude 4.8 m below 10 m``."""
    if i == len(limits.channel):
        return f"time {float(row[limits.time_channel]):.3f} s reached the stop time {limits.time:g} s"
    quantity, unit, scale = _STOP_CHANNELS[names[limits.channel[i]]]
    v = float(row[limits.channel[i]])
    if limits.use_abs[i]:
        side, bound = "beyond", limits.upper[i]
    elif v < limits.lower[i]:
        side, bound = "below", limits.lower[i]
    else:
        side, bound = "above", limits.upper[i]
    return f"{quantity} {v / scale:.1f} {unit} {side} {bound / scale:g} {unit}"


@dataclass(frozen=True)
class StopConditions:
    """Stop the run early when any limit is crossed (None: no limit). SI/radians:
    ``altitude_below``/``altitude_above`` [m], ``roll_limit``/``pitch_limit`` [rad] on |phi|, |theta|,
    ``rate_limit`` [rad/s] on |p|, |q|, |r|, ``speed_above``/``speed_below`` [m/s] (airspeed),
    ``time`` [s] (the run ends at the first frame ending at or after it).

    Evaluated over the record row of every frame (:meth:`limits`: the data form, :meth:`check_row`)."""

    altitude_below: float | None = None
    altitude_above: float | None = None
    roll_limit: float | None = None
    pitch_limit: float | None = None
    rate_limit: float | None = None
    speed_above: float | None = None
    speed_below: float | None = None
    time: float | None = None

    def limits(self, schema=None) -> StopTable:
        """The limits over the rows of ``schema`` (a :class:`sim.io.frame.FrameSchema`; default: the
        vehicle channels, which every record starts with)."""
        from sim.io.frame import vehicle_schema

        schema = vehicle_schema() if schema is None else schema
        inf = math.inf
        rows = [  # (channel, lower, upper, abs), in the order they are checked
            ("alt", self.altitude_below, self.altitude_above, False),
            ("phi", None, self.roll_limit, True),
            ("theta", None, self.pitch_limit, True),
            *((c, None, self.rate_limit, True) for c in ("p", "q", "r")),
            ("airspeed", self.speed_below, self.speed_above, False),
        ]
        rows = [(schema.index(c), -inf if lo is None else lo, inf if hi is None else hi, a)
                for c, lo, hi, a in rows if lo is not None or hi is not None]
        return StopTable(
            np.array([r[0] for r in rows], dtype=np.int64),
            np.array([r[1] for r in rows], dtype=np.float64),
            np.array([r[2] for r in rows], dtype=np.float64),
            np.array([r[3] for r in rows], dtype=np.bool_),
            schema.index("t"),
            inf if self.time is None else float(self.time),
        )

    def check_row(self, row, schema=None) -> str | None:
        """The first limit the record ``row`` (of ``schema``, default the vehicle channels) crosses, as a
        message, or None."""
        from sim.io.frame import vehicle_schema

        schema = vehicle_schema() if schema is None else schema
        lim = self.limits(schema)
        i = first_crossed(lim, row)
        return None if i < 0 else stop_message(lim, i, row, schema.names)


@dataclass(frozen=True)
class Outputs:
    """Files to write: ``formats`` among npz, csv, parquet; every ``decimation``-th frame."""

    formats: tuple[str, ...] = ("npz", "csv")
    decimation: int = 1


@dataclass(frozen=True)
class Expectation:
    """A machine-checkable claim about the flown time history.

    Over ``window`` (t0, t1) [s] of ``channel`` (a frame-schema channel, SI), the statistic of ``kind``
    must lie in [lo, hi] (SI; None = unbounded): ``change`` = value at t1 - value at t0, ``mean``,
    ``range`` = every sample, ``amplitude`` = (max - min) / 2, ``frequency`` = dominant angular frequency
    [rad/s] of the detrended signal (FFT peak).
    """

    description: str
    channel: str
    kind: str
    window: tuple[float, float]
    lo: float | None
    hi: float | None

    def statistic(self, t: np.ndarray, x: np.ndarray):
        """The statistic over the window; for ``range`` the (min, max) pair."""
        t0, t1 = self.window
        sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        if np.count_nonzero(sel) < 2:
            raise ValueError(f"expectation {self.description!r}: fewer than two samples in {self.window}")
        ts, xs = t[sel], x[sel]
        if self.kind == "change":
            return float(xs[-1] - xs[0])
        if self.kind == "mean":
            return float(np.mean(xs))
        if self.kind == "range":
            return float(np.min(xs)), float(np.max(xs))
        if self.kind == "amplitude":
            return float(0.5 * (np.max(xs) - np.min(xs)))
        # frequency: uniform resampling, linear detrend, Hann window, FFT peak
        n = len(ts)
        tu = np.linspace(ts[0], ts[-1], n)
        xu = np.interp(tu, ts, xs)
        xu = xu - np.polyval(np.polyfit(tu, xu, 1), tu)
        spec = np.abs(np.fft.rfft(xu * np.hanning(n)))
        freqs = 2 * math.pi * np.fft.rfftfreq(n, d=(tu[-1] - tu[0]) / (n - 1))
        k = int(np.argmax(spec[1:])) + 1
        if 1 <= k < len(spec) - 1:  # parabolic interpolation of the peak in log magnitude
            a, b, c = np.log(spec[k - 1 : k + 2] + 1e-300)
            k = k + 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else k
        return float(k * (freqs[1] - freqs[0]))

    def check(self, t, x) -> tuple[Any, bool]:
        """(statistic, passed)."""
        s = self.statistic(np.asarray(t, float), np.asarray(x, float))
        vals = s if isinstance(s, tuple) else (s,)
        ok = all((self.lo is None or v >= self.lo) and (self.hi is None or v <= self.hi) for v in vals)
        return s, bool(ok)


@dataclass(frozen=True)
class Turbulence:
    """Dryden turbulence (MIL-F-8785C low-altitude intensities from the wind at 20 ft, ``wind_20ft`` [m/s]),
    deterministic given ``seed`` (see :mod:`sim.core.wind`)."""

    wind_20ft: float
    seed: int = 0


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (SI, radians). Build with :func:`load_scenario`."""

    path: str
    name: str
    description: str
    expected: str
    aircraft: Path
    rotor: str | None
    initial: InitialCondition
    duration: float
    dt: float
    inputs: tuple[ScheduledInput, ...] = ()
    pilot: PilotSpec | None = None
    stop: StopConditions = StopConditions()
    outputs: Outputs = Outputs()
    expect: tuple[Expectation, ...] = ()
    wind_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: Turbulence | None = None
    temperature_deviation: float = 0.0
    """ISA temperature deviation dT [K]: an ISA + dT day (``sim.core.atmosphere``: the ISA pressure at the
    altitude, the temperature shifted, so density and speed of sound change)."""

    def frame_times(self) -> np.ndarray:
        """Start times [s] of every frame, ``i * dt`` up to the duration."""
        return frame_times(self.duration, self.dt)

    def input_plan(self, times=None) -> InputPlan:
        """The schedules precomputed for every frame (two (n, 4) arrays on top of trim)."""
        return precompute_inputs(self.inputs, self.frame_times() if times is None else times)

    def with_overrides(
        self, *, rotor: str | None = None, dt: float | None = None, duration: float | None = None
    ) -> Scenario:
        """A copy with the CLI overrides (``--rotor``, ``--dt``, a shortened duration for CI).

        A shortened run keeps only the expectations whose window still fits (and drops a stop time
        beyond the new end); a changed dt is checked against the Nyquist frequency of sine and sweep
        inputs."""
        changes: dict[str, Any] = {}
        if rotor is not None:
            if rotor not in ROTORS:
                raise ScenarioError(f"{self.path}: rotor override {rotor!r} is not one of {ROTORS}")
            changes["rotor"] = rotor
        if dt is not None:
            if not (math.isfinite(dt) and 1e-5 <= dt <= 0.1):
                raise ScenarioError(f"{self.path}: dt override {dt!r} must be in [1e-5, 0.1] s")
            changes["dt"] = float(dt)
        if duration is not None:
            if not (math.isfinite(duration) and duration > 0):
                raise ScenarioError(f"{self.path}: duration override {duration!r} must be positive")
            changes["duration"] = float(duration)
            changes["expect"] = tuple(e for e in self.expect if e.window[1] <= duration + 1e-9)
            if self.stop.time is not None and self.stop.time > duration:
                changes["stop"] = dataclasses.replace(self.stop, time=None)
        out = dataclasses.replace(self, **changes)
        if out.dt > out.duration:
            raise ScenarioError(f"{self.path}: dt_s {out.dt:g} exceeds duration_s {out.duration:g}")
        nyq = math.pi / out.dt
        for i, item in enumerate(out.inputs):
            sch = item.schedule
            w = max(
                getattr(sch, "omega", 0.0), getattr(sch, "omega_start", 0.0), getattr(sch, "omega_end", 0.0)
            )
            if w >= nyq:
                raise ScenarioError(
                    f"{self.path}: inputs[{i}]: {w:.4g} rad/s is not below the Nyquist frequency "
                    f"{nyq:.4g} rad/s of the dt override {out.dt:g} s"
                )
        return out

    def autopilot(self, trim_inceptors) -> Autopilot | None:
        """The pilot model of this scenario started from ``trim_inceptors`` (4,), or None without one."""
        if self.pilot is None:
            return None
        return self.pilot.autopilot(trim_inceptors, self.initial.altitude, self.wind_ned)

    def check_expectations(self, recording) -> list[dict]:
        """Evaluate every :class:`Expectation` on a recording (anything indexable by channel name with a
        ``t`` channel, e.g. :class:`sim.io.record.Recording`): a list of {description, channel, kind,
        value, passed}."""
        t = np.asarray(recording["t"], float)
        out = []
        for e in self.expect:
            value, ok = e.check(t, recording[e.channel])
            out.append(
                {
                    "description": e.description,
                    "channel": e.channel,
                    "kind": e.kind,
                    "value": value,
                    "passed": ok,
                }
            )
        return out


# --------------------------------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------------------------------
def _initial(tb: TomlTable) -> InitialCondition:
    tb.check_keys(("speed_kn", "climb_fpm", "heading_deg", "altitude_m", "turn_rate_deg_s", "sideslip_deg"))
    ic = InitialCondition(
        speed=tb.number("speed", "kn", ge=0.0, le=200.0),
        climb_rate=tb.number("climb", "fpm", 0.0, ge=-4000.0, le=4000.0),
        heading=tb.number("heading", "deg", 0.0, ge=-360.0, le=360.0),
        altitude=tb.number("altitude", "m", 0.0, ge=-400.0, le=6000.0),
        turn_rate=tb.number("turn_rate", "deg_s", 0.0, ge=-30.0, le=30.0),
        sideslip=tb.number("sideslip", "deg", 0.0, ge=-45.0, le=45.0),
    )
    tb.finish()
    if ic.speed > 0 and abs(ic.climb_rate) > ic.speed:
        raise tb.error(
            "climb_fpm", f"climb rate {ic.climb_rate:.2f} m/s exceeds the airspeed {ic.speed:.2f} m/s"
        )
    return ic


def _frequency(tb: TomlTable, base: str, nyquist: float) -> float:
    keys = [k for k in (f"{base}_rad_s", f"{base}_hz") if tb.has(k)]
    if len(keys) > 1:
        raise tb.error(keys[1], f"give either {base}_rad_s or {base}_hz, not both")
    unit = "hz" if keys == [f"{base}_hz"] else "rad_s"
    w = tb.number(base, unit, gt=0.0)
    if w >= nyquist:
        raise tb.error(
            f"{base}_{unit}", f"{w:.4g} rad/s is not below the Nyquist frequency {nyquist:.4g} rad/s of dt_s"
        )
    return w


# the keys of an input besides channel, kind and start_s, per kind; "amplitude" and "values" are in degrees
# (amplitude_deg, values_deg) on a blade-pitch channel, normalised travel on an inceptor
_INPUT_KEYS = {
    "step": ("amplitude", "duration_s"),
    "doublet": ("amplitude", "pulse_s"),
    "3211": ("amplitude", "pulse_s"),
    "multistep": ("amplitude", "pulse_s", "widths", "levels"),
    "sine": ("amplitude", "frequency_rad_s", "frequency_hz", "phase_deg", "duration_s", "cycles"),
    "sweep": ("amplitude", "frequency_start_rad_s", "frequency_start_hz", "frequency_end_rad_s",
              "frequency_end_hz", "duration_s", "law", "fade_s"),
    "ramp": ("amplitude", "duration_s"),
    "table": ("times_s", "values"),
    "file": ("file", "column", "time_column", "scale", "subtract_initial", "unit"),
}


def _input_keys(channel: Any, kind: Any) -> set[str]:
    """The keys an input of ``channel`` and ``kind`` may have (of every channel or kind not valid)."""
    kinds = [kind] if isinstance(kind, str) and kind in _INPUT_KEYS else list(_INPUT_KEYS)
    keys = {"channel", "kind", "start_s", *(k for kd in kinds for k in _INPUT_KEYS[kd])}
    pitch = channel in PITCH_CHANNELS if isinstance(channel, str) and channel in INPUT_CHANNELS else None
    for q in ("amplitude", "values"):
        if q in keys and pitch is not False:
            keys.add(q + "_deg")
            if pitch:
                keys.discard(q)
    return keys


def _input(tb: TomlTable, duration: float, dt: float, base_dir: Path) -> ScheduledInput:
    tb.check_keys(_input_keys(tb.t.get("channel"), tb.t.get("kind")))
    channel = tb.string("channel", choices=INPUT_CHANNELS)
    kind = tb.string("kind", choices=INPUT_KINDS)
    pitch = channel in PITCH_CHANNELS
    vunit = "deg" if pitch else ""
    amax = 20.0 if pitch else 2.0  # degrees of blade pitch, or inceptor travel (full span is 2)
    start = tb.number("start", "s", 0.0, ge=0.0)
    if start >= duration:
        raise tb.error(
            "start_s", f"input starts at {start:g} s, at or after the end of the run ({duration:g} s)"
        )

    def amp():
        return tb.number("amplitude", vunit, ge=-amax, le=amax)

    nyq = math.pi / dt
    if kind == "step":
        a = amp()
        d = tb.number("duration", "s", math.inf, gt=0.0)
        sched = Step(start, a, d)
    elif kind in ("doublet", "3211"):
        a = amp()
        T = tb.number("pulse", "s", gt=0.0)
        if T < dt:
            raise tb.error("pulse_s", f"pulse {T:g} s is shorter than dt_s {dt:g}")
        sched = doublet(start, a, T) if kind == "doublet" else three_two_one_one(start, a, T)
    elif kind == "multistep":
        a = amp()
        T = tb.number("pulse", "s", gt=0.0)
        widths = tb.numbers("widths", "", gt=0.0)
        levels = tb.numbers("levels", "", ge=-1.0, le=1.0)
        if len(widths) != len(levels):
            raise tb.error("levels", f"{len(levels)} levels for {len(widths)} widths")
        sched = Multistep(start, a, T, widths, levels)
    elif kind == "sine":
        a = amp()
        w = _frequency(tb, "frequency", nyq)
        ph = tb.number("phase", "deg", 0.0, ge=-360.0, le=360.0)
        if tb.has("duration_s") and tb.has("cycles"):
            raise tb.error("cycles", "give either duration_s or cycles, not both")
        d = tb.number("duration", "s", math.inf, gt=0.0)
        if tb.has("cycles"):
            d = tb.number("cycles", "", gt=0.0) * 2 * math.pi / w
        sched = Sine(start, a, w, ph, d)
    elif kind == "sweep":
        a = amp()
        w0 = _frequency(tb, "frequency_start", nyq)
        w1 = _frequency(tb, "frequency_end", nyq)
        d = tb.number("duration", "s", gt=0.0)
        law = tb.string("law", "log", choices=("log", "linear"))
        fade = tb.number("fade", "s", 0.0, ge=0.0)
        if 2 * fade > d:
            raise tb.error("fade_s", f"fade-in plus fade-out ({2 * fade:g} s) exceeds duration_s {d:g}")
        sched = Sweep(start, a, w0, w1, d, law, fade)
    elif kind == "ramp":
        a = amp()
        d = tb.number("duration", "s", gt=0.0)
        sched = Ramp(start, a, d)
    elif kind == "table":
        times = tb.numbers("times", "s", ge=0.0)
        values = tb.numbers("values", vunit, ge=-amax, le=amax)
        if len(times) != len(values):
            raise tb.error("values", f"{len(values)} values for {len(times)} times")
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise tb.error("times_s", "times must be strictly increasing")
        sched = Table(tuple(start + t for t in times), values, source="table")
    else:  # file
        fname = tb.string("file")
        column = tb.string("column")
        tcol = tb.string("time_column", "t")
        scale = tb.number("scale", "", 1.0, ge=-1e3, le=1e3)
        sub0 = tb.boolean("subtract_initial", False)
        if pitch:
            unit = tb.string("unit", choices=("deg", "rad"))
            scale *= DEG if unit == "deg" else 1.0
        elif tb.has("unit"):
            raise tb.error("unit", f"{channel} is a normalised inceptor: its file values have no unit")
        fpath = Path(fname) if Path(fname).is_absolute() else base_dir / fname
        try:
            sched = load_recorded(
                fpath, column, time_column=tcol, scale=scale, time_offset=start, subtract_initial=sub0
            )
        except (ValueError, FileNotFoundError) as e:
            raise tb.error("file", str(e)) from None
    tb.finish()
    return ScheduledInput(channel, sched)


_TARGET_RANGES = {
    "speed": ("kn", -30.0, 200.0),
    "lateral_speed": ("kn", -50.0, 50.0),
    "altitude": ("m", -400.0, 6000.0),
    "climb_rate": ("fpm", -4000.0, 4000.0),
    "flight_path": ("deg", -45.0, 45.0),
    "heading": ("deg", -360.0, 360.0),
    "yaw_rate": ("deg_s", -60.0, 60.0),
    "roll": ("deg", -60.0, 60.0),
    "pitch": ("deg", -45.0, 45.0),
}


_PHASE_KEYS = ("start_s", "name", "hold", "open_loop", "sas", "attitude",
               *(k for q, (key, _) in QUANTITIES.items() for k in (key, f"{q}_ramp_s", f"{q}_times_s")))


def _phase(tb: TomlTable, i: int, duration: float) -> Phase:
    tb.check_keys(_PHASE_KEYS)
    start = tb.number("start", "s", ge=0.0)
    if start >= duration:
        raise tb.error(
            "start_s", f"phase starts at {start:g} s, at or after the end of the run ({duration:g} s)"
        )
    name = tb.string("name", f"phase{i}")
    hold = tb.strings("hold", (), choices=tuple(QUANTITIES))
    open_loop = tb.strings("open_loop", (), choices=INCEPTOR_CHANNELS)
    sas = tb.boolean("sas", True)
    attitude = tb.boolean("attitude", True)
    targets = [Target(q) for q in hold]
    for q, (key, _) in QUANTITIES.items():
        unit, lo, hi = _TARGET_RANGES[q]
        base = key[: -len(unit) - 1]
        ramp_key, times_key = f"{q}_ramp_s", f"{q}_times_s"
        # present under its key, or under a wrong unit suffix (tb.number then names the right key)
        if tb.has(key) or any(k.startswith(base + "_") and k[len(base) + 1 :] in UNITS for k in tb.t):
            if q in hold:
                raise tb.error(key, f"{q} is both in hold (hold the entry value) and given a target")
            if isinstance(tb.t.get(key), list) or tb.has(times_key):  # a profile: values at times
                if not tb.has(times_key):
                    raise tb.error(key, f"a profile (a list of values) needs {times_key}")
                values = tb.numbers(base, unit, ge=lo, le=hi)
                times = tb.numbers(f"{q}_times", "s", ge=0.0)
                if len(times) != len(values):
                    raise tb.error(times_key, f"{len(times)} times for {len(values)} values of {key}")
                if any(b <= a for a, b in zip(times, times[1:], strict=False)):
                    raise tb.error(times_key, "times must be strictly increasing")
                if tb.has(ramp_key):
                    raise tb.error(ramp_key, f"a profile ({times_key}) has no ramp")
                targets.append(Target(q, None, 0.0, times, values))
            else:
                value = tb.number(base, unit, ge=lo, le=hi)
                ramp = tb.number(f"{q}_ramp", "s", 0.0, ge=0.0)
                targets.append(Target(q, value, ramp))
        elif tb.has(ramp_key) or tb.has(times_key):
            bad = ramp_key if tb.has(ramp_key) else times_key
            raise tb.error(bad, f"a ramp or profile needs a target {key}")
    qs = [t.quantity for t in targets]
    for group in EXCLUSIVE:
        both = [q for q in qs if q in group]
        if len(both) > 1:
            raise tb.error(
                "hold" if all(q in hold for q in both) else QUANTITIES[both[1]][0],
                f"{' and '.join(both)} cannot be held in the same phase",
            )
    tb.finish()
    return Phase(start, name, tuple(targets), sas, attitude, open_loop)


def _pilot(tb: TomlTable, duration: float, base_dir: Path) -> PilotSpec:
    tb.check_keys(("enabled", "gains", "phases"))
    enabled = tb.boolean("enabled", True)
    gains = tb.string("gains", "designed")
    if gains == "designed":  # the LQR table designed from the linear models (sim.gains)
        if not DESIGNED_GAINS_PATH.is_file():
            raise tb.error("gains", f"designed gains {str(DESIGNED_GAINS_PATH)!r} not found "
                                    "(python -m sim.gains)")
    elif gains != "default":
        gp = Path(gains) if Path(gains).is_absolute() else base_dir / gains
        if not gp.is_file():
            raise tb.error("gains", f'gains file {str(gp)!r} not found (or use "default")')
        try:
            PilotGains.load(gp)
        except ValueError as e:
            raise tb.error("gains", str(e)) from None
        gains = str(gp)
    phases = tuple(_phase(p, i, duration) for i, p in enumerate(tb.array_of_tables("phases")))
    tb.finish()
    if not phases:
        phases = (
            Phase(0.0, "hold", tuple(Target(q) for q in ("speed", "lateral_speed", "altitude", "heading"))),
        )
    if phases[0].start != 0.0:
        raise tb.error("phases[0].start_s", "the first phase must start at 0 s")
    for i in range(1, len(phases)):
        if phases[i].start <= phases[i - 1].start:
            raise tb.error(f"phases[{i}].start_s", "phase start times must be strictly increasing")
    return PilotSpec(enabled, gains, phases)


def _stop(tb: TomlTable, duration: float) -> StopConditions:
    tb.check_keys(("altitude_below_m", "altitude_above_m", "roll_limit_deg", "pitch_limit_deg",
                   "rate_limit_deg_s", "speed_above_kn", "speed_below_kn", "time_s"))
    s = StopConditions(
        altitude_below=tb.number("altitude_below", "m", None, ge=-400.0, le=10000.0),
        altitude_above=tb.number("altitude_above", "m", None, ge=-400.0, le=10000.0),
        roll_limit=tb.number("roll_limit", "deg", None, gt=0.0, le=180.0),
        pitch_limit=tb.number("pitch_limit", "deg", None, gt=0.0, le=90.0),
        rate_limit=tb.number("rate_limit", "deg_s", None, gt=0.0, le=3600.0),
        speed_above=tb.number("speed_above", "kn", None, gt=0.0, le=400.0),
        speed_below=tb.number("speed_below", "kn", None, ge=0.0, le=400.0),
        time=tb.number("time", "s", None, gt=0.0),
    )
    tb.finish()
    if s.altitude_below is not None and s.altitude_above is not None and s.altitude_below >= s.altitude_above:
        raise tb.error("altitude_below_m", "must be below altitude_above_m")
    if s.time is not None and s.time > duration:
        raise tb.error("time_s", f"stop time {s.time:g} s is after the end of the run ({duration:g} s)")
    return s


def _outputs(tb: TomlTable) -> Outputs:
    from sim.io.record import FORMATS, parquet_available

    tb.check_keys(("formats", "decimation"))
    fm = tb.strings("formats", ("npz", "csv"), choices=FORMATS)
    if not fm:
        raise tb.error("formats", "at least one format")
    if "parquet" in fm and not parquet_available():
        raise tb.error("formats", "parquet output needs pyarrow, which is not installed")
    dec = tb.number("decimation", "", 1, ge=1, le=100000, integer=True)
    tb.finish()
    return Outputs(fm, dec)


def _bound_units(schema, channel: Any, kind: Any) -> tuple[str, tuple[str, ...]]:
    """(unit of the statistic, the TOML unit suffixes of its bounds) of an expectation on ``channel``
    (every suffix while the channel is not valid)."""
    if kind == "frequency":
        return "rad/s", ("rad_s", "hz")
    if isinstance(channel, str) and channel in schema.names:
        cunit = schema.channels[schema.index(channel)].unit
        return cunit, _COMPATIBLE.get(cunit, ("",))
    return "", tuple(dict.fromkeys(u for us in _COMPATIBLE.values() for u in us))


def _expectation(tb: TomlTable, duration: float) -> Expectation:
    from sim.io.frame import vehicle_schema

    schema = vehicle_schema()
    # bounds: min_<unit>, max_<unit> in a unit of the channel (a present one in another unit is named below)
    _, units = _bound_units(schema, tb.t.get("channel"), tb.t.get("kind"))
    bounds_keys = {k for k in tb.t if k in ("min", "max") or k.startswith(("min_", "max_"))}
    bounds_keys |= {side + ("_" + u if u else "") for side in ("min", "max") for u in units}
    tb.check_keys(("description", "channel", "kind", "window_s", *bounds_keys))
    desc = tb.string("description")
    channel = tb.string("channel", choices=schema.names)
    kind = tb.string("kind", choices=EXPECT_KINDS)
    window = tb.numbers("window", "s", (0.0, duration), ge=0.0)
    if len(window) != 2 or not window[0] < window[1]:
        raise tb.error("window_s", "expected [t0, t1] with t0 < t1")
    if window[1] > duration + 1e-9:
        raise tb.error("window_s", f"window ends after the run ({duration:g} s)")
    cunit, allowed = _bound_units(schema, channel, kind)
    bounds: dict[str, float | None] = {"min": None, "max": None}
    for side in ("min", "max"):
        keys = [k for k in tb.t if k == side or k.startswith(side + "_")]
        for k in keys:
            unit = k[len(side) + 1 :]
            if unit not in allowed:
                raise tb.error(
                    k,
                    f"unit {unit or '(none)'!r} does not fit channel {channel!r} in {cunit}; "
                    f"use {' or '.join(side + ('_' + u if u else '') for u in allowed)}",
                )
            if bounds[side] is not None:
                raise tb.error(k, f"{side} given twice")
            bounds[side] = tb.number(side, unit)
    if bounds["min"] is None and bounds["max"] is None:
        raise ScenarioError(f"{tb.path}: {tb.prefix}: give min_<unit> and/or max_<unit>")
    if bounds["min"] is not None and bounds["max"] is not None and bounds["min"] > bounds["max"]:
        raise ScenarioError(f"{tb.path}: {tb.prefix}: min is above max")
    tb.finish()
    return Expectation(desc, channel, kind, (window[0], window[1]), bounds["min"], bounds["max"])


def parse_scenario(doc: dict, path: str | Path = "<scenario>", default_rotor: str | None = None) -> Scenario:
    """Validate a TOML document (already parsed into a dict) into a :class:`Scenario`.

    ``path`` names the file in errors and anchors relative paths (aircraft, recorded inputs, gains).
    ``default_rotor`` is used when the scenario has no ``rotor`` key (the CLI's default).
    """
    from sim.config.aircraft import default_aircraft_path

    spath = str(path)
    base_dir = Path(path).parent if Path(path).name else Path(".")
    top = TomlTable(doc, spath, "", ScenarioError)
    top.check_keys(("name", "description", "expected", "aircraft", "rotor", "duration_s", "dt_s", "initial",
                    "environment", "inputs", "pilot", "stop", "outputs", "expect"))
    name = top.string("name", Path(spath).stem)
    description = top.string("description")
    expected = top.string("expected", "")
    ac = top.string("aircraft", "")
    if ac:
        acp = Path(ac) if Path(ac).is_absolute() else base_dir / ac
        if not acp.is_file():
            raise top.error("aircraft", f"aircraft file {str(acp)!r} not found")
    else:
        acp = default_aircraft_path()
    rotor = top.string("rotor", default_rotor, choices=ROTORS) if top.has("rotor") else default_rotor
    if rotor is not None and rotor not in ROTORS:
        raise ScenarioError(f"{spath}: rotor {rotor!r} is not one of {ROTORS}")
    duration = top.number("duration", "s", gt=0.0, le=1.0e5)
    dt = top.number("dt", "s", 0.005, ge=1e-5, le=0.1)
    if dt > duration:
        raise top.error("dt_s", f"dt_s {dt:g} exceeds duration_s {duration:g}")
    initial = _initial(top.table("initial", required=True))
    env = top.table("environment")
    wind = (0.0, 0.0, 0.0)
    turbulence = None
    dT = 0.0
    if env is not None:
        env.check_keys(("wind_speed_kn", "wind_from_deg", "turbulence", "turbulence_wind_20ft_kn",
                        "turbulence_seed", "temperature_deviation_k"))
        ws = env.number("wind_speed", "kn", 0.0, ge=0.0, le=80.0)
        wf = env.number("wind_from", "deg", 0.0, ge=-360.0, le=360.0)
        model = env.string("turbulence", "none", choices=("none", "dryden"))
        w20 = env.number("turbulence_wind_20ft", "kn", 15.0, ge=0.0, le=100.0)
        seed = env.number("turbulence_seed", "", 0, ge=0, integer=True) if env.has("turbulence_seed") else 0
        if model == "dryden":
            turbulence = Turbulence(w20, int(seed))
        dT = env.number("temperature_deviation", "k", 0.0, ge=-60.0, le=60.0)
        env.finish()
        # the wind blows FROM wf: air moves towards wf + 180 deg
        wind = (-ws * math.cos(wf), -ws * math.sin(wf), 0.0)
    inputs = tuple(_input(t, duration, dt, base_dir) for t in top.array_of_tables("inputs"))
    ptb = top.table("pilot")
    pilot = _pilot(ptb, duration, base_dir) if ptb is not None else None
    if pilot is not None and not pilot.enabled:
        pilot = None
    stb = top.table("stop")
    stop = _stop(stb, duration) if stb is not None else StopConditions()
    otb = top.table("outputs")
    outputs = _outputs(otb) if otb is not None else Outputs()
    expect = tuple(_expectation(t, duration) for t in top.array_of_tables("expect"))
    top.finish()
    return Scenario(
        spath,
        name,
        description,
        expected,
        acp,
        rotor,
        initial,
        duration,
        dt,
        inputs,
        pilot,
        stop,
        outputs,
        expect,
        wind,
        turbulence,
        dT,
    )


def load_scenario(path: str | Path, default_rotor: str | None = None) -> Scenario:
    """Read and validate a scenario TOML file; errors name the file and the key."""
    return parse_scenario(read_toml(path, "scenario file", ScenarioError), path, default_rotor)


def scenarios_dir() -> Path:
    """The shipped ``scenarios/`` directory (next to the ``sim`` package in a source tree)."""
    import scenarios

    return Path(scenarios.__file__).resolve().parent


def shipped_scenarios() -> list[Path]:
    """Paths of the shipped scenario files, sorted."""
    return sorted(scenarios_dir().glob("*.toml"))
