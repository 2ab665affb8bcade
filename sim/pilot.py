"""Pilot inputs: time-scheduled inputs on top of trim, and a linear, gain-scheduled pilot model / autopilot.

Part 1, schedules. Each input shape is a small frozen object with ``value(t)`` (scalar) and
``sample(t)`` (vectorised over a float64 array of times [s]). The value is an increment on top of the trim
value of one channel: normalised travel for the pilot inceptors (``stick_lat``, ``stick_lon``,
``collective``, ``pedal``; the same names and signs as :mod:`sim.io.frame`), radians for direct blade-pitch
inputs (``theta0``, ``theta1s``, ``theta1c``, ``theta0_tail``). :func:`precompute_inputs` turns the whole
schedule of a run into two ``(n_frames, 4)`` arrays so the loop does no Python per frame for schedules.

Part 2, the pilot model (:class:`Autopilot`). One linear law for all modes, written so that gains designed
from linear models (python-control LQR with integral action, :mod:`sim.gains`) drop in unchanged::

    e      = mask * (r(t) - y(x))                    tracking errors, 10 channels (ERROR_CHANNELS)
    I'     = imask * e   (frozen where it would wind a saturated inceptor further)
    delta  = delta_trim + bias + K(V) e + Ki(V) I     inceptors, then limits and rate limits

``y(x)`` are pilot-meaningful functions of the airframe state (heading-frame air velocities, climb rate,
altitude, Euler angles, body rates; the body rates through a first-order rate-gyro filter of
:data:`RATE_FILTER_S`); ``r(t)`` are the references of the current :class:`Phase` (targets,
ramps from the value at phase entry, holds of the value at phase entry). ``K`` and ``Ki`` (4 x 10) are
interpolated in airspeed from a :class:`PilotGains` table. Phase changes are bumpless: the integral
contribution is transferred into ``bias`` and held references start at the measured value.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.conventions import G0
from sim.core import state as S

__all__ = [
    # schedules
    "INCEPTOR_CHANNELS",
    "PITCH_CHANNELS",
    "INPUT_CHANNELS",
    "Schedule",
    "Step",
    "Multistep",
    "doublet",
    "three_two_one_one",
    "Sine",
    "Sweep",
    "Ramp",
    "Table",
    "load_recorded",
    "ScheduledInput",
    "InputPlan",
    "frame_times",
    "precompute_inputs",
    # pilot model
    "ERROR_CHANNELS",
    "QUANTITIES",
    "INCEPTOR_LIMITS",
    "RATE_FILTER_S",
    "Target",
    "Phase",
    "PilotGains",
    "default_gains",
    "DESIGNED_GAINS_PATH",
    "designed_gains",
    "Measurements",
    "pilot_state",
    "measure",
    "Autopilot",
]

INCEPTOR_CHANNELS: tuple[str, ...] = ("stick_lat", "stick_lon", "collective", "pedal")
"""Pilot inceptors, normalised (see :mod:`sim.io.frame`): lateral stick -1 left..+1 right, longitudinal
stick -1 aft..+1 forward, collective 0 down..1 up, pedals -1 left..+1 right."""
PITCH_CHANNELS: tuple[str, ...] = ("theta0", "theta1s", "theta1c", "theta0_tail")
"""Blade pitches [rad] that a schedule may drive directly (added after the inceptor mapping)."""
INPUT_CHANNELS: tuple[str, ...] = INCEPTOR_CHANNELS + PITCH_CHANNELS


# --------------------------------------------------------------------------------------------------
# Schedules
# --------------------------------------------------------------------------------------------------
class Schedule:
    """Base of all input shapes: ``sample(t)`` vectorised, ``value(t)`` scalar, both in the channel unit."""

    def sample(self, t) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def value(self, t: float) -> float:
        return float(self.sample(np.array([float(t)]))[0])

    @property
    def end(self) -> float:
        """Time [s] after which the input no longer changes (inf for unbounded shapes)."""
        return math.inf


def _window(t: np.ndarray, start: float, duration: float) -> np.ndarray:
    return (t >= start) & (t < start + duration)


@dataclass(frozen=True)
class Step(Schedule):
    """``amplitude`` from ``start`` [s] on; with a finite ``duration`` [s] a pulse (back to zero after)."""

    start: float
    amplitude: float
    duration: float = math.inf

    def sample(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.where(_window(t, self.start, self.duration), self.amplitude, 0.0)

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class Multistep(Schedule):
    """A sequence of constant pulses of width ``widths[k] * pulse`` [s] and level ``levels[k] * amplitude``.

    A doublet is widths (1, 1), levels (+1, -1); the 3-2-1-1 is widths (3, 2, 1, 1), levels (+1, -1, +1, -1)
    (Tischler & Remple, Aircraft and Rotorcraft System Identification, 2nd ed., 2012, Ch. 5, input design).
    Zero before ``start`` and after the last pulse.
    """

    start: float
    amplitude: float
    pulse: float
    widths: tuple[float, ...]
    levels: tuple[float, ...]

    def __post_init__(self):
        if len(self.widths) != len(self.levels) or not self.widths:
            raise ValueError("Multistep: widths and levels must be non-empty and of equal length")
        if self.pulse <= 0 or any(w <= 0 for w in self.widths):
            raise ValueError("Multistep: pulse and widths must be positive")

    @property
    def edges(self) -> np.ndarray:
        """Switching times [s]: start, end of each pulse."""
        return self.start + self.pulse * np.concatenate([[0.0], np.cumsum(self.widths)])

    def sample(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        edges = self.edges
        k = np.searchsorted(edges, t, side="right") - 1  # pulse index; -1 before, len(widths) after
        levels = np.concatenate([[0.0], np.asarray(self.levels, float), [0.0]])
        return self.amplitude * levels[np.clip(k + 1, 0, len(levels) - 1)]

    @property
    def end(self) -> float:
        return float(self.edges[-1])


def doublet(start: float, amplitude: float, pulse: float) -> Multistep:
    """+amplitude for ``pulse`` seconds, then -amplitude for ``pulse`` seconds (integrates to zero)."""
    return Multistep(start, amplitude, pulse, (1.0, 1.0), (1.0, -1.0))


def three_two_one_one(start: float, amplitude: float, pulse: float) -> Multistep:
    """The 3-2-1-1 multistep: +A for 3T, -A for 2T, +A for T, -A for T (T = ``pulse`` [s])."""
    return Multistep(start, amplitude, pulse, (3.0, 2.0, 1.0, 1.0), (1.0, -1.0, 1.0, -1.0))


@dataclass(frozen=True)
class Sine(Schedule):
    """``amplitude * sin(omega (t - start) + phase)`` for ``start <= t < start + duration``, else 0.

    ``omega`` [rad/s], ``phase`` [rad]; ``duration`` [s] (inf: until the end of the run).
    """

    start: float
    amplitude: float
    omega: float
    phase: float = 0.0
    duration: float = math.inf

    def sample(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        tau = t - self.start
        return np.where(
            _window(t, self.start, self.duration), self.amplitude * np.sin(self.omega * tau + self.phase), 0.0
        )

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class Sweep(Schedule):
    """Frequency sweep (chirp) from ``omega_start`` to ``omega_end`` [rad/s] over ``duration`` [s].

    ``law = "linear"``: omega(tau) = w0 + (w1 - w0) tau / T; ``"log"``: omega(tau) = w0 (w1/w0)^(tau/T)
    (exponential sweep as used for frequency-domain identification, Tischler & Remple Ch. 5). The phase is
    the exact integral of omega, so :meth:`instantaneous_omega` is its derivative. A raised-cosine envelope
    of ``fade`` [s] at both ends removes the start/stop transients; zero outside the sweep.
    """

    start: float
    amplitude: float
    omega_start: float
    omega_end: float
    duration: float
    law: str = "log"
    fade: float = 0.0

    def __post_init__(self):
        if self.law not in ("log", "linear"):
            raise ValueError(f"Sweep: law must be 'log' or 'linear', got {self.law!r}")
        if self.duration <= 0 or self.omega_start <= 0 or self.omega_end <= 0:
            raise ValueError("Sweep: duration and frequencies must be positive")
        if not 0.0 <= 2 * self.fade <= self.duration:
            raise ValueError("Sweep: fade must be >= 0 and at most half the duration")

    def phase_at(self, tau) -> np.ndarray:
        tau = np.asarray(tau, dtype=float)
        w0, w1, T = self.omega_start, self.omega_end, self.duration
        if self.law == "linear" or w0 == w1:
            return w0 * tau + 0.5 * (w1 - w0) * tau**2 / T
        k = math.log(w1 / w0)
        return w0 * T / k * np.expm1(k * tau / T)

    def instantaneous_omega(self, t) -> np.ndarray:
        """Instantaneous frequency [rad/s] at times t inside the sweep."""
        tau = np.asarray(t, dtype=float) - self.start
        w0, w1, T = self.omega_start, self.omega_end, self.duration
        if self.law == "linear":
            return w0 + (w1 - w0) * tau / T
        return w0 * (w1 / w0) ** (tau / T)

    def envelope(self, tau) -> np.ndarray:
        tau = np.asarray(tau, dtype=float)
        if self.fade <= 0:
            return np.ones_like(tau)
        x = np.minimum(np.clip(tau / self.fade, 0, 1), np.clip((self.duration - tau) / self.fade, 0, 1))
        return 0.5 * (1.0 - np.cos(math.pi * x))

    def sample(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        tau = t - self.start
        inside = _window(t, self.start, self.duration)
        tau_c = np.where(inside, tau, 0.0)
        return np.where(inside, self.amplitude * self.envelope(tau_c) * np.sin(self.phase_at(tau_c)), 0.0)

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class Ramp(Schedule):
    """Linear from 0 at ``start`` to ``amplitude`` at ``start + duration`` [s], held afterwards."""

    start: float
    amplitude: float
    duration: float

    def __post_init__(self):
        if not self.duration > 0:
            raise ValueError("Ramp: duration must be positive")

    def sample(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return self.amplitude * np.clip((t - self.start) / self.duration, 0.0, 1.0)

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class Table(Schedule):
    """Piecewise-linear through (``times`` [s], ``values``), held at the first/last value outside.

    Also the form of a recorded input (:func:`load_recorded`); ``source`` names where it came from.
    """

    times: tuple[float, ...]
    values: tuple[float, ...]
    source: str = ""

    def __post_init__(self):
        t = np.asarray(self.times, float)
        if t.ndim != 1 or len(t) < 1 or len(t) != len(self.values):
            raise ValueError("Table: times and values must be 1-D of equal, non-zero length")
        if np.any(np.diff(t) <= 0):
            raise ValueError("Table: times must be strictly increasing")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(np.asarray(self.values, float)))):
            raise ValueError("Table: times and values must be finite")

    def sample(self, t) -> np.ndarray:
        return np.interp(np.asarray(t, dtype=float), np.asarray(self.times), np.asarray(self.values))

    @property
    def end(self) -> float:
        return float(self.times[-1])


def _read_columns(path: Path) -> dict[str, np.ndarray]:
    """Columns of a CSV (header ``name`` or ``name [unit]``) or ``.npz`` (arrays, or a helisim record)."""
    if path.suffix == ".npz":
        from sim.io.record import read_npz

        try:
            return read_npz(path).columns
        except ValueError:
            with np.load(path, allow_pickle=False) as z:
                return {k: np.asarray(z[k], dtype=float) for k in z.files}
    if path.suffix == ".csv":
        from sim.io.record import read_csv

        return read_csv(path).columns
    raise ValueError(f"{path}: recorded inputs must be .csv or .npz, not {path.suffix!r}")


def load_recorded(
    path,
    column: str,
    *,
    time_column: str = "t",
    scale: float = 1.0,
    time_offset: float = 0.0,
    subtract_initial: bool = False,
) -> Table:
    """A recorded input from a file as a :class:`Table` (linear interpolation, held outside).

    ``value(t) = scale * (x(t - time_offset) - (x[0] if subtract_initial else 0))``; ``scale`` converts the
    file's unit to the channel's (e.g. pi/180 for a pitch recorded in degrees). Raises ``ValueError``
    naming the file and column.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: recorded input file not found")
    cols = _read_columns(path)
    for name in (time_column, column):
        if name not in cols:
            raise ValueError(f"{path}: no column {name!r} (has: {', '.join(sorted(cols))})")
    t = np.asarray(cols[time_column], float) + time_offset
    x = np.asarray(cols[column], float)
    if len(t) < 2:
        raise ValueError(f"{path}: recorded input needs at least two samples")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise ValueError(f"{path}: column {column!r} or {time_column!r} has NaN/inf values")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{path}: time column {time_column!r} must be strictly increasing")
    if subtract_initial:
        x = x - x[0]
    return Table(tuple(t.tolist()), tuple((scale * x).tolist()), source=f"{path}:{column}")


@dataclass(frozen=True)
class ScheduledInput:
    """One schedule driving one channel of :data:`INPUT_CHANNELS`."""

    channel: str
    schedule: Schedule

    def __post_init__(self):
        if self.channel not in INPUT_CHANNELS:
            raise ValueError(f"unknown input channel {self.channel!r}; one of {', '.join(INPUT_CHANNELS)}")


@dataclass(frozen=True)
class InputPlan:
    """Precomputed increments on top of trim for every frame of a run.

    ``times`` (n,) [s]; ``inceptors`` (n, 4) in :data:`INCEPTOR_CHANNELS` order (normalised);
    ``pitches`` (n, 4) in :data:`PITCH_CHANNELS` order [rad]. Row i applies during frame i.
    """

    times: np.ndarray
    inceptors: np.ndarray
    pitches: np.ndarray


def frame_times(duration: float, dt: float) -> np.ndarray:
    """Frame start times ``i * dt`` for i = 0..n (exact multiples, no accumulated round-off)."""
    n = int(math.floor(duration / dt + 1e-9))
    return np.arange(n + 1, dtype=float) * dt


def precompute_inputs(inputs, times) -> InputPlan:
    """Sample every :class:`ScheduledInput` at ``times`` [s]; inputs on the same channel add up."""
    times = np.ascontiguousarray(times, dtype=float)
    inc = np.zeros((len(times), 4))
    pit = np.zeros((len(times), 4))
    for item in inputs:
        x = item.schedule.sample(times)
        if item.channel in INCEPTOR_CHANNELS:
            inc[:, INCEPTOR_CHANNELS.index(item.channel)] += x
        else:
            pit[:, PITCH_CHANNELS.index(item.channel)] += x
    return InputPlan(times, inc, pit)


# --------------------------------------------------------------------------------------------------
# Pilot model / autopilot
# --------------------------------------------------------------------------------------------------
ERROR_CHANNELS: tuple[tuple[str, str, str], ...] = (
    ("vx", "m/s", "horizontal air velocity along the heading (forward speed)"),
    ("vy", "m/s", "horizontal air velocity to the right of the heading (lateral speed / sideslip)"),
    ("climb", "m/s", "climb rate (-vd)"),
    ("alt", "m", "altitude"),
    ("phi", "rad", "roll angle"),
    ("theta", "rad", "pitch angle"),
    ("psi", "rad", "heading (errors wrapped to [-pi, pi))"),
    ("p", "rad/s", "roll rate"),
    ("q", "rad/s", "pitch rate"),
    ("r", "rad/s", "yaw rate"),
)
"""The tracked outputs y(x) the feedback acts on: (name, unit, meaning). Columns of K and Ki."""
_E = {name: i for i, (name, _, _) in enumerate(ERROR_CHANNELS)}
N_ERR = len(ERROR_CHANNELS)
_PSI = _E["psi"]
_RATES = [_E["p"], _E["q"], _E["r"]]

QUANTITIES: dict[str, tuple[str, str]] = {
    # phase quantity -> (TOML target key, error channel it sets)
    "speed": ("speed_kn", "vx"),
    "lateral_speed": ("lateral_speed_kn", "vy"),
    "altitude": ("altitude_m", "alt"),
    "climb_rate": ("climb_fpm", "climb"),
    "flight_path": ("flight_path_deg", "climb"),
    "heading": ("heading_deg", "psi"),
    "yaw_rate": ("yaw_rate_deg_s", "r"),
    "roll": ("roll_deg", "phi"),
    "pitch": ("pitch_deg", "theta"),
}
"""Quantities a phase can hold or track, with their TOML key (unit in the name) and error channel."""
EXCLUSIVE = (("altitude", "climb_rate", "flight_path"), ("heading", "yaw_rate"))
"""At most one quantity of each group per phase (they drive the same error channel)."""

RATE_FILTER_S = 0.02
"""Time constant [s] of the first-order low-pass on the measured body rates p, q, r (a rate-gyro filter,
50 rad/s: 2.3 deg of phase at 2 rad/s). Why: without it the yaw-rate feedback drove the ROM rotor's
lightly damped collective-lag torque mode (32 rad/s) unstable in hover (the pedal turn with the previous
database: hub torque oscillation growing from 50 to 4000 N m in 20 s); on the linear ROM model with the
designed hover gains the closed loop has a pole at +0.08 +- 32.0j 1/s without the filter, none unstable
with it (``python -m pytest -s tests/sim/test_linearize.py -k rate_gyro``)."""

INCEPTOR_LIMITS = (np.array([-1.0, -1.0, 0.0, -1.0]), np.array([1.0, 1.0, 1.0, 1.0]))
"""(low, high) travel of the inceptors in :data:`INCEPTOR_CHANNELS` order."""


@dataclass(frozen=True)
class Target:
    """A held or tracked quantity of a phase.

    ``value`` in SI (m/s, m, rad, rad/s; climb and flight path positive up), or None to hold the value
    measured at phase entry. With ``ramp`` > 0 [s] the reference moves linearly from the entry value to
    ``value`` over ``ramp`` seconds (a speed or height profile), then stays there. A ``profile`` of
    ``times`` [s, from phase entry, increasing] and ``values`` (SI) is followed piecewise-linearly instead
    (held at the last value), e.g. a flight-path-angle schedule.
    """

    quantity: str
    value: float | None = None
    ramp: float = 0.0
    times: tuple[float, ...] = ()
    values: tuple[float, ...] = ()

    def __post_init__(self):
        if self.quantity not in QUANTITIES:
            raise ValueError(f"unknown quantity {self.quantity!r}; one of {', '.join(QUANTITIES)}")
        if self.ramp < 0 or not math.isfinite(self.ramp):
            raise ValueError(f"{self.quantity}: ramp must be finite and >= 0")
        if self.value is not None and not math.isfinite(self.value):
            raise ValueError(f"{self.quantity}: target must be finite")
        if len(self.times) != len(self.values):
            raise ValueError(f"{self.quantity}: profile times and values differ in length")
        if self.times:
            if self.value is not None or self.ramp:
                raise ValueError(f"{self.quantity}: give a value (and ramp) or a profile, not both")
            t = np.asarray(self.times, float)
            if t[0] < 0 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(np.asarray(self.values, float))):
                raise ValueError(f"{self.quantity}: profile times must start >= 0, increase; values finite")


@dataclass(frozen=True)
class Phase:
    """A period of the flight, from ``start`` [s] until the next phase starts.

    ``targets``: held/tracked quantities. ``sas``: rate damping (p, q, r) on. ``attitude``: roll and pitch
    attitude held (at the entry value, or the ``roll``/``pitch`` target) — the inner loop that the outer
    loops (speed, lateral speed) move through the gains. ``open_loop``: inceptors that get no feedback in
    this phase (they stay at trim + schedule + the bias frozen at phase entry), e.g. the lateral stick during
    an open-loop lateral input.
    """

    start: float = 0.0
    name: str = ""
    targets: tuple[Target, ...] = ()
    sas: bool = True
    attitude: bool = True
    open_loop: tuple[str, ...] = ()

    def __post_init__(self):
        qs = [t.quantity for t in self.targets]
        if len(set(qs)) != len(qs):
            raise ValueError(f"phase {self.name!r}: a quantity appears twice")
        for group in EXCLUSIVE:
            both = [q for q in qs if q in group]
            if len(both) > 1:
                raise ValueError(f"phase {self.name!r}: {' and '.join(both)} cannot be held together")
        for c in self.open_loop:
            if c not in INCEPTOR_CHANNELS:
                raise ValueError(f"phase {self.name!r}: open_loop {c!r} is not one of {INCEPTOR_CHANNELS}")

    def target(self, quantity: str) -> Target | None:
        for t in self.targets:
            if t.quantity == quantity:
                return t
        return None

    def masks(self) -> tuple[np.ndarray, np.ndarray]:
        """(error mask, integrator mask), float arrays of length 10 over :data:`ERROR_CHANNELS`."""
        m = np.zeros(N_ERR)
        im = np.zeros(N_ERR)
        qs = {t.quantity for t in self.targets}
        if self.sas:
            m[[_E["p"], _E["q"], _E["r"]]] = 1.0
        if self.attitude or "roll" in qs:
            m[_E["phi"]] = 1.0
        if self.attitude or "pitch" in qs:
            m[_E["theta"]] = 1.0
        for q in qs:
            m[_E[QUANTITIES[q][1]]] = 1.0
        if "altitude" in qs:
            m[_E["climb"]] = 1.0  # climb-rate error (reference = ramp slope) damps the height loop
            im[_E["alt"]] = 1.0
        if qs & {"climb_rate", "flight_path"}:
            im[_E["climb"]] = 1.0
        for q, ch in (("speed", "vx"), ("lateral_speed", "vy"), ("heading", "psi"), ("yaw_rate", "r")):
            if q in qs:
                im[_E[ch]] = 1.0
        # attitude integrators only when no outer loop moves the same attitude (they would fight)
        if m[_E["phi"]] and not (qs & {"lateral_speed", "heading"}):
            im[_E["phi"]] = 1.0
        if m[_E["theta"]] and "speed" not in qs:
            im[_E["theta"]] = 1.0
        return m, im


@dataclass(frozen=True)
class PilotGains:
    """Feedback gains scheduled over airspeed.

    ``speeds`` (n,) [m/s] ascending; ``K`` and ``Ki`` (n, 4, 10): rows :data:`INCEPTOR_CHANNELS`, columns
    :data:`ERROR_CHANNELS`, in inceptor travel per SI unit of error (per unit error-time for ``Ki``).
    Interpolated linearly in airspeed and held outside the table. ``i_limit`` (10,) bounds each integrator
    state; ``rate_limit`` (4,) [1/s] bounds how fast the feedback moves each inceptor. ``note`` says where
    the gains come from.
    """

    speeds: np.ndarray
    K: np.ndarray
    Ki: np.ndarray
    i_limit: np.ndarray
    rate_limit: np.ndarray
    note: str = ""

    def __post_init__(self):
        sp = np.asarray(self.speeds, float)
        n = len(sp)
        if sp.ndim != 1 or n < 1 or np.any(np.diff(sp) <= 0):
            raise ValueError("PilotGains: speeds must be a 1-D ascending array")
        for name, shape in (
            ("K", (n, 4, N_ERR)),
            ("Ki", (n, 4, N_ERR)),
            ("i_limit", (N_ERR,)),
            ("rate_limit", (4,)),
        ):
            a = np.asarray(getattr(self, name), float)
            if a.shape != shape:
                raise ValueError(f"PilotGains: {name} must have shape {shape}, got {a.shape}")
            if name in ("K", "Ki") and not np.all(np.isfinite(a)):
                raise ValueError(f"PilotGains: {name} has NaN/inf entries")
            if name in ("i_limit", "rate_limit") and np.any(~(a > 0)):
                raise ValueError(f"PilotGains: {name} must be positive (inf allowed)")

    def at(self, airspeed: float) -> tuple[np.ndarray, np.ndarray]:
        """(K, Ki), each (4, 10), at ``airspeed`` [m/s] by linear interpolation (held at the ends)."""
        cache = self.__dict__.get("_cache")
        if cache is not None and cache[0] == airspeed:
            return cache[1], cache[2]
        K, Ki = self._interp(airspeed)
        object.__setattr__(self, "_cache", (airspeed, K, Ki))
        return K, Ki

    def _interp(self, airspeed: float) -> tuple[np.ndarray, np.ndarray]:
        sp = self.speeds
        if len(sp) == 1 or airspeed <= sp[0]:
            return self.K[0], self.Ki[0]
        if airspeed >= sp[-1]:
            return self.K[-1], self.Ki[-1]
        k = int(np.searchsorted(sp, airspeed, side="right")) - 1
        w = (airspeed - sp[k]) / (sp[k + 1] - sp[k])
        return (1 - w) * self.K[k] + w * self.K[k + 1], (1 - w) * self.Ki[k] + w * self.Ki[k + 1]

    def save(self, path) -> None:
        """Write the table to ``.npz`` (atomic) with a JSON header naming rows, columns and units."""
        from rotor_db.atomic import atomic_write_bytes

        header = {
            "format": "helisim-pilot-gains",
            "version": 1,
            "rows": list(INCEPTOR_CHANNELS),
            "columns": [[n, u] for n, u, _ in ERROR_CHANNELS],
            "speeds_unit": "m/s",
            "note": self.note,
        }
        import io

        buf = io.BytesIO()
        np.savez(
            buf,
            header=np.array(json.dumps(header)),
            speeds=self.speeds,
            K=self.K,
            Ki=self.Ki,
            i_limit=self.i_limit,
            rate_limit=self.rate_limit,
        )
        atomic_write_bytes(Path(path), buf.getvalue())

    @classmethod
    def load(cls, path) -> PilotGains:
        """Read a table written by :meth:`save`; errors name the file."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                header = json.loads(str(z["header"]))
                if header.get("format") != "helisim-pilot-gains":
                    raise ValueError("not a helisim pilot-gains file")
                if [c[0] for c in header["columns"]] != [n for n, _, _ in ERROR_CHANNELS]:
                    raise ValueError("error channels differ from this version's ERROR_CHANNELS")
                return cls(
                    z["speeds"], z["K"], z["Ki"], z["i_limit"], z["rate_limit"], header.get("note", "")
                )
        except (KeyError, OSError, ValueError) as e:
            raise ValueError(f"{path}: cannot read pilot gains: {e}") from None


def default_gains() -> PilotGains:
    """A hand-set gain table for a Bo-105-like helicopter at 0, 40, 80 and 120 kn.

    The designed gains (:mod:`sim.gains`: LQR with integral action on the linearized vehicle, the default
    of the scenarios, ``gains = "designed"``) replace them; these stay as ``gains = "default"``, a
    reference that depends on no linear model. They were set by hand with the
    quasi-steady hover derivatives of a hingeless rotor (Padfield, Helicopter Flight Dynamics, 2nd ed.,
    2007, Ch. 4; see ``tests/sim/test_pilot.py``) so that the attitude loops have roughly 2.5-3 rad/s
    bandwidth and the outer loops are several times slower. Sign convention assumed of the airframe:
    +stick_lat
    rolls right, +stick_lon pitches nose down, +collective climbs, +pedal yaws nose right.
    """
    kn = 1852.0 / 3600.0
    speeds = np.array([0.0, 40.0, 80.0, 120.0]) * kn
    K = np.zeros((4, 4, N_ERR))
    Ki = np.zeros((4, 4, N_ERR))
    LAT, LON, COL, PED = range(4)
    for k, v in enumerate(speeds):
        fwd = min(v / (40 * kn), 1.0)  # 0 in hover -> 1 from 40 kn on
        # lateral stick: roll attitude + rate; lateral speed in hover; heading by bank in forward flight
        K[k, LAT, _E["phi"]] = 1.0
        K[k, LAT, _E["p"]] = 0.1
        K[k, LAT, _E["vy"]] = 0.03 * (1 - fwd)
        K[k, LAT, _E["psi"]] = 1.0 * v * 0.2 / G0  # bank ~ V psi_dot / g for a 0.2 /s heading loop
        Ki[k, LAT, _E["phi"]] = 0.2
        Ki[k, LAT, _E["vy"]] = 0.005 * (1 - fwd)
        Ki[k, LAT, _E["psi"]] = 0.1 * K[k, LAT, _E["psi"]]
        # longitudinal stick (+ forward = nose down): pitch attitude + rate, speed through attitude
        K[k, LON, _E["theta"]] = -1.2
        K[k, LON, _E["q"]] = -0.15
        K[k, LON, _E["vx"]] = 0.03
        Ki[k, LON, _E["theta"]] = -0.2
        Ki[k, LON, _E["vx"]] = 0.005
        # collective: climb rate and height
        K[k, COL, _E["climb"]] = 0.03
        K[k, COL, _E["alt"]] = 0.015
        Ki[k, COL, _E["alt"]] = 0.003
        Ki[k, COL, _E["climb"]] = 0.01
        # pedals: heading and yaw rate in hover; sideslip (vy) coordination in forward flight
        K[k, PED, _E["psi"]] = 1.0 * (1 - fwd)
        K[k, PED, _E["r"]] = 0.7 - 0.4 * fwd
        # +pedal yaws the nose right, towards a wind from the right (v > 0): the error -v needs a negative
        # gain
        K[k, PED, _E["vy"]] = -0.05 * fwd
        Ki[k, PED, _E["psi"]] = 0.1 * (1 - fwd)
        Ki[k, PED, _E["r"]] = 0.3
        Ki[k, PED, _E["vy"]] = -0.005 * fwd
    i_limit = np.array([20.0, 20.0, 10.0, 50.0, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0])
    rate_limit = np.full(4, 4.0)
    return PilotGains(
        speeds, K, Ki, i_limit, rate_limit, note="hand-set default (the designed gains are sim.gains)"
    )


DESIGNED_GAINS_PATH = Path(__file__).resolve().parent / "config" / "bo105_pilot_gains.npz"
"""The committed designed gain table (``sim.gains`` designs it; regenerate with ``python -m sim.gains``)."""


def designed_gains(path=None) -> PilotGains:
    """The designed gain table (``[pilot] gains = "designed"`` in a scenario)."""
    p = Path(path) if path is not None else DESIGNED_GAINS_PATH
    if not p.is_file():
        raise FileNotFoundError(f"{p}: designed pilot gains not found; regenerate with `python -m sim.gains`")
    return PilotGains.load(p)


@dataclass(frozen=True)
class Measurements:
    """What the pilot model sees: ``y`` over :data:`ERROR_CHANNELS` and the true airspeed [m/s]."""

    y: np.ndarray
    airspeed: float


def pilot_state(x: np.ndarray) -> np.ndarray:
    """The state layout of the pilot model (u v w p q r q0..q3 x y z) from the airframe state
    (``sim.core.state``)."""
    return x[_PILOT_ORDER]


_PILOT_ORDER = np.array([S.I_U, S.I_V, S.I_W, S.I_P, S.I_Q, S.I_R, S.I_Q0, S.I_Q1, S.I_Q2, S.I_Q3,
                         S.I_XN, S.I_YE, S.I_ZD])


def measure(state, altitude0: float = 0.0, wind_ned=(0.0, 0.0, 0.0)) -> Measurements:
    """Tracked outputs of the packed airframe state.

    ``state``: u, v, w [m/s] (body, relative to the earth), p, q, r [rad/s], q0..q3 (body -> NED),
    x_n, y_e, z_d [m] at indices 0..12. ``altitude0`` [m] is the altitude at z_d = 0; ``wind_ned`` [m/s] the
    steady wind (the air velocity along the heading uses the air-relative velocity).
    """
    x = state.tolist() if isinstance(state, np.ndarray) else [float(v) for v in state]
    u, v, w, p, q, r, q0, q1, q2, q3 = x[0:10]
    nq = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q0, q1, q2, q3 = q0 / nq, q1 / nq, q2 / nq, q3 / nq
    # body -> NED rotation matrix entries (as sim.conventions.quat_to_dcm), scalar math: this runs per frame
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
    an, ae, ad = vn - wind_ned[0], ve - wind_ned[1], vd - wind_ned[2]
    # 3-2-1 Euler angles (sim.conventions.dcm_to_euler)
    theta = -math.asin(max(-1.0, min(1.0, r20)))
    phi = math.atan2(r21, r22)
    psi = math.atan2(r10, r00)
    c, s = math.cos(psi), math.sin(psi)
    y = np.array([an * c + ae * s, -an * s + ae * c, -vd, altitude0 - x[12], phi, theta, psi, p, q, r])
    return Measurements(y, math.sqrt(an * an + ae * ae + ad * ad))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class _PhaseState:
    index: int
    t0: float
    y0: np.ndarray
    mask: np.ndarray
    imask: np.ndarray
    rows: np.ndarray  # 1 for closed-loop inceptors


class Autopilot:
    """The pilot model: phases of held/tracked quantities, flown by the scheduled linear law (module doc).

    Parameters
    ----------
    gains : PilotGains
    phases : sequence of Phase, start times strictly increasing, the first at t = 0.
    trim_inceptors : (4,) inceptor positions of the trim the run starts from.
    altitude0 : float, altitude [m] at z_d = 0 (the scenario's initial altitude).
    wind_ned : (3,) steady wind [m/s].
    anti_windup : bool, integrator clamping on (default; off only to show the windup it prevents).

    Call :meth:`reset` with the initial state, then :meth:`step` once per frame. Attributes after a step:
    ``reference`` and ``error`` (10,), ``integrators`` (10,), ``bias`` (4,), ``saturated`` (4,) in {-1, 0, 1},
    ``rates`` (3,) the filtered body rates [rad/s], ``phase`` (the active :class:`Phase`).
    """

    def __init__(
        self,
        gains: PilotGains,
        phases,
        trim_inceptors,
        altitude0: float = 0.0,
        wind_ned=(0.0, 0.0, 0.0),
        anti_windup: bool = True,
    ):
        phases = tuple(phases)
        if not phases:
            raise ValueError("Autopilot needs at least one phase")
        if phases[0].start != 0.0:
            raise ValueError("the first pilot phase must start at t = 0")
        if any(b.start <= a.start for a, b in zip(phases, phases[1:], strict=False)):
            raise ValueError("pilot phase start times must be strictly increasing")
        self.gains = gains
        self.phases = phases
        self.trim = np.asarray(trim_inceptors, float).copy()
        if self.trim.shape != (4,):
            raise ValueError("trim_inceptors must have 4 entries")
        self.altitude0 = float(altitude0)
        self.wind = np.asarray(wind_ned, float)
        self.anti_windup = bool(anti_windup)  # off only to demonstrate windup in tests
        self._ps: _PhaseState | None = None

    # -- phases -----------------------------------------------------------------------------------
    @property
    def phase(self) -> Phase:
        return self.phases[self._ps.index]

    def _enter(self, index: int, t: float, y: np.ndarray) -> None:
        ph = self.phases[index]
        m, im = ph.masks()
        rows = np.array([0.0 if c in ph.open_loop else 1.0 for c in INCEPTOR_CHANNELS])
        self._ps = _PhaseState(index, t, y.copy(), m, im, rows)

    def reset(self, state, t: float = 0.0) -> None:
        """Start at time ``t`` [s] from the airframe ``state``: zero integrators and bias."""
        meas = measure(state, self.altitude0, self.wind)
        self.integrators = np.zeros(N_ERR)
        self.bias = np.zeros(4)
        self.u_fb = np.zeros(4)
        self.saturated = np.zeros(4)
        index = max(i for i, p in enumerate(self.phases) if p.start <= t)
        self._enter(index, t, meas.y)
        self.reference = meas.y.copy()
        self.error = np.zeros(N_ERR)
        self.rates = meas.y[_RATES].copy()  # the filtered body rates, started at the measured ones

    def references(self, t: float, y: np.ndarray) -> np.ndarray:
        """References r(t) over :data:`ERROR_CHANNELS` for the active phase.

        ``y`` (measured) is needed for the flight-path and turn references, which depend on the speed."""
        ps, ph = self._ps, self.phase
        r = ps.y0.copy()
        r[_E["p"]] = r[_E["q"]] = r[_E["r"]] = 0.0
        r[_E["climb"]] = 0.0
        tau = t - ps.t0
        slope = np.zeros(N_ERR)
        # flight path last: its climb-rate reference uses the speed reference of this frame
        for tg in sorted(ph.targets, key=lambda g: g.quantity == "flight_path"):
            ch = _E[QUANTITIES[tg.quantity][1]]
            if tg.quantity == "flight_path":  # entry value: the measured flight-path angle
                start = math.atan2(ps.y0[_E["climb"]], max(abs(ps.y0[_E["vx"]]), 1e-6))
            else:
                start = ps.y0[ch]
            goal = start if tg.value is None else tg.value
            delta = _wrap(goal - start) if tg.quantity == "heading" else goal - start
            if tg.times:
                tt, vv = tg.times, tg.values
                val = float(np.interp(tau, tt, vv))
                k = int(np.searchsorted(tt, tau, side="right"))
                if 0 < k < len(tt):
                    slope[ch] = (vv[k] - vv[k - 1]) / (tt[k] - tt[k - 1])
            elif tg.ramp > 0 and tau < tg.ramp:
                val = start + delta * max(tau, 0.0) / tg.ramp
                slope[ch] = delta / tg.ramp
            else:
                val = start + delta
            if tg.quantity == "flight_path":
                vref = r[_E["vx"]] if ph.target("speed") else y[_E["vx"]]
                r[_E["climb"]] = vref * math.tan(val)
            else:
                r[ch] = val
        if ph.target("altitude") is not None:
            r[_E["climb"]] = slope[_E["alt"]]
        if ph.target("yaw_rate") is not None:
            r[_E["psi"]] = y[_E["psi"]]  # heading follows
        # attitude feedforward of the profiles: pitch to accelerate, bank to turn (small-angle kinematics)
        if ph.target("pitch") is None and slope[_E["vx"]] != 0.0:
            r[_E["theta"]] -= math.atan(slope[_E["vx"]] / G0)
        if ph.target("roll") is None and ph.target("yaw_rate") is not None:
            r[_E["phi"]] += math.atan(y[_E["vx"]] * r[_E["r"]] / G0)
        return r

    # -- the law -----------------------------------------------------------------------------------
    def step(self, t: float, state, dt: float, scheduled=None) -> np.ndarray:
        """Inceptor commands (4,) for the frame starting at ``t`` [s], lasting ``dt`` [s].

        ``scheduled`` (4,) are the scheduled inceptor increments of this frame (added to trim, not rate
        limited). The returned commands are within :data:`INCEPTOR_LIMITS`.
        """
        if self._ps is None:
            raise RuntimeError("Autopilot.step before reset")
        meas = measure(state, self.altitude0, self.wind)
        y = meas.y.copy()
        # rate-gyro filter (RATE_FILTER_S), exact for the measurement held over the frame
        self.rates += (1.0 - math.exp(-dt / RATE_FILTER_S)) * (y[_RATES] - self.rates)
        y[_RATES] = self.rates
        K, Ki = self.gains.at(meas.airspeed)
        # phase switch: bumpless transfer of the integral and of errors that stop being fed back
        nxt = self._ps.index + 1
        if nxt < len(self.phases) and t >= self.phases[nxt].start - 1e-12:
            ps = self._ps
            e_old = ps.mask * (self.references(t, y) - y)
            e_old[_E["psi"]] = _wrap(e_old[_E["psi"]])
            old_fb = self.bias + ps.rows * (K @ e_old + Ki @ self.integrators)
            self._enter(nxt, t, y)
            new_mask = self._ps.mask
            leaving = e_old * (1.0 - new_mask)
            self.bias = self.bias + ps.rows * (Ki @ self.integrators + K @ leaving)
            # inceptors that become open loop keep their last feedback value; reopened rows start from it
            self.bias = np.where(self._ps.rows > 0, self.bias, old_fb)
            self.integrators = np.zeros(N_ERR)
        ps = self._ps
        r = self.references(t, y)
        e = ps.mask * (r - y)
        e[_PSI] = _wrap(e[_PSI])
        self.reference, self.error = r, e
        fb = self.bias + ps.rows * (K @ e + Ki @ self.integrators)
        # rate limit of the feedback part (scheduled inputs are not rate limited)
        step_max = self.gains.rate_limit * dt
        fb_limited = np.minimum(np.maximum(fb, self.u_fb - step_max), self.u_fb + step_max)
        rate_sat = np.sign(fb - fb_limited)
        self.u_fb = fb_limited
        raw = self.trim + fb_limited if scheduled is None else self.trim + fb_limited + scheduled
        lo, hi = INCEPTOR_LIMITS
        cmd = np.minimum(np.maximum(raw, lo), hi)
        sat = (raw >= hi).astype(float) - (raw <= lo)
        sat = np.where(sat != 0, sat, rate_sat)
        self.saturated = sat
        de = ps.imask * e
        if self.anti_windup and sat.any():
            # clamping: do not integrate an error that pushes a saturated inceptor further
            push = Ki * e[None, :] * ps.rows[:, None]  # contribution direction per (inceptor, error)
            s_ = sat[:, None]
            blocked = np.any(((s_ > 0) & (push > 0)) | ((s_ < 0) & (push < 0)), axis=0)
            de = np.where(blocked, 0.0, de)
        lim = self.gains.i_limit
        self.integrators = np.minimum(np.maximum(self.integrators + de * dt, -lim), lim)
        return cmd


# --------------------------------------------------------------------------------------------------
# The pilot model as data for the compiled law (sim.core.pilot_law)
# --------------------------------------------------------------------------------------------------
_FLAG_QUANTITIES = ("speed", "pitch", "roll", "altitude", "yaw_rate")  # sim.core.pilot_law.F_* order


def pilot_tables(autopilot: Autopilot | None, trim_inceptors=None):
    """The :class:`Autopilot` ``autopilot`` as :class:`sim.core.pilot_law.PilotTables` (its gains, trim,
    wind, phases with their masks and targets, in the order :meth:`Autopilot.references` evaluates them);
    ``None``: tables that the kernel does not fly (the trim inceptors ``trim_inceptors`` (4,) only)."""
    from sim.core.pilot_law import T_FLIGHT_PATH, T_HEADING, T_PLAIN, PilotTables

    f = np.float64
    if autopilot is None:
        trim = np.zeros(4) if trim_inceptors is None else np.asarray(trim_inceptors, f).copy()
        z = np.zeros
        return PilotTables(z(1), z((1, 4, N_ERR)), z((1, 4, N_ERR)), np.ones(N_ERR), np.ones(4), trim, z(3),
                           np.array([0.0, 1.0, 0.0]), z(1), z((1, N_ERR)), z((1, N_ERR)), z((1, 4)),
                           z((1, 5), np.int64), z(2, np.int64), z((0, 4)), z((0, 2), np.int64), z(0), z(0))
    g = autopilot.gains
    phases = autopilot.phases
    masks, imasks, rows, flags, offsets = [], [], [], [], [0]
    tg, prof, prof_t, prof_v = [], [], [], []
    for ph in phases:
        m, im = ph.masks()
        masks.append(m)
        imasks.append(im)
        rows.append([0.0 if c in ph.open_loop else 1.0 for c in INCEPTOR_CHANNELS])
        flags.append([1 if ph.target(q) is not None else 0 for q in _FLAG_QUANTITIES])
        for t in sorted(ph.targets, key=lambda x: x.quantity == "flight_path"):
            kind = (T_FLIGHT_PATH if t.quantity == "flight_path" else
                    T_HEADING if t.quantity == "heading" else T_PLAIN)
            tg.append([_E[QUANTITIES[t.quantity][1]], kind, math.nan if t.value is None else t.value,
                       t.ramp])
            prof.append([len(prof_t), len(t.times)])
            prof_t.extend(float(v) for v in t.times)
            prof_v.extend(float(v) for v in t.values)
        offsets.append(len(tg))
    c = np.ascontiguousarray
    return PilotTables(
        c(g.speeds, f), c(g.K, f), c(g.Ki, f), c(g.i_limit, f), c(g.rate_limit, f), c(autopilot.trim, f),
        c(autopilot.wind, f).reshape(3), np.array([autopilot.altitude0, 1.0 if autopilot.anti_windup else 0.0,
                                                   1.0]),
        np.array([p.start for p in phases], f), c(masks, f), c(imasks, f), c(rows, f),
        np.array(flags, np.int64).reshape(-1, 5), np.array(offsets, np.int64),
        np.array(tg, f).reshape(-1, 4), np.array(prof, np.int64).reshape(-1, 2), np.array(prof_t, f),
        np.array(prof_v, f))
