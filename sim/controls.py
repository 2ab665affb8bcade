"""Pilot controls: normalised inceptors, the blade pitches they command, with source and time stamp.

The mapping, limits and rate limits are the jitted kernels of :mod:`sim.core.actuators` (their docstring
defines the directions: stick forward/right, collective up, right pedal positive). Ranges come from the
aircraft config: ``[main_rotor.control_range]`` (``collective_deg``, ``longitudinal_cyclic_deg``,
``lateral_cyclic_deg``, ``actuator_rate_deg_s``) and ``[tail_rotor]`` (``collective_range_deg``,
``collective_rate_deg_s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sim.core.actuators import (
    STATUS_CLIPPED,
    STATUS_NAN,
    ControlParams,
    actuator_step,
    inceptors_to_pitch,
    pitch_to_inceptors,
)

__all__ = ["Controls", "ControlParams", "control_params", "Actuators", "command_pitch", "inceptors_for",
           "CHANNELS", "inceptor_mixing", "ActuatorChannels", "single_rotor_channels"]


class Controls(NamedTuple):
    """One set of pilot inputs and the resulting blade pitches (SI, radians)."""

    stick_lat: float
    """Lateral cyclic stick, -1 full left .. +1 full right."""
    stick_lon: float
    """Longitudinal cyclic stick, -1 full aft .. +1 full forward."""
    collective: float
    """Collective lever, 0 full down .. 1 full up."""
    pedal: float
    """Pedals, -1 full left .. +1 full right."""
    theta0: float
    """Main-rotor collective pitch at r = 0 [rad]."""
    theta1s: float
    """Longitudinal cyclic pitch [rad] (negative: forward)."""
    theta1c: float
    """Lateral cyclic pitch [rad]."""
    theta0_tail: float
    """Tail-rotor collective pitch [rad]."""
    source: str
    """Where the inputs came from (``"trim"``, ``"scenario"``, ``"pilot_model"``, ``"mavlink"`` ...)."""
    t: float
    """Simulated time of the inputs [s]."""

    def inceptors(self) -> np.ndarray:
        return np.array([self.stick_lat, self.stick_lon, self.collective, self.pedal])

    def pitches(self) -> np.ndarray:
        return np.array([self.theta0, self.theta1s, self.theta1c, self.theta0_tail])


def control_params(cfg, *, actuator_rate: float | None = None,
                   tail_rate: float | None = None) -> ControlParams:
    """:class:`ControlParams` from an ``AircraftConfig`` (rates [rad/s] override the config when given)."""
    cr = cfg.main_rotor.control_range
    tr = cfg.tail_rotor
    lo = np.array([cr.collective[0], cr.longitudinal_cyclic[0], cr.lateral_cyclic[0], tr.collective_range[0]])
    hi = np.array([cr.collective[1], cr.longitudinal_cyclic[1], cr.lateral_cyclic[1], tr.collective_range[1]])
    ra = cr.actuator_rate if actuator_rate is None else float(actuator_rate)
    rt = tr.collective_rate if tail_rate is None else float(tail_rate)
    rate = np.array([ra, ra, ra, rt], dtype=float)
    if not (np.all(np.isfinite(rate)) and np.all(rate > 0.0)):
        raise ValueError(f"control_params: rate limits must be finite and > 0 rad/s, got {rate}")
    return ControlParams(lo, hi, rate)


CHANNELS = ("theta0", "theta1s", "theta1c", "theta0_tail")
"""The actuator channels of a single-main-rotor helicopter, in the order of :class:`ControlParams`."""


def inceptor_mixing() -> tuple[np.ndarray, np.ndarray]:
    """``(g0, G)``: the mixing of the four (clipped) inceptors into the normalised travel of each actuator
    channel of :data:`CHANNELS`, ``s = g0 + G @ (stick_lat, stick_lon, collective, pedal)``, the command
    being ``lo + s (hi - lo)`` (``sim.core.flight``): collective -> theta0; stick forward -> theta1s down;
    stick right -> theta1c down; right pedal -> theta0_tail down (the directions of
    :func:`sim.core.actuators.inceptors_to_pitch`, whose numbers these are bit for bit: ``0.5 - 0.5 b`` is
    ``0.5 (1 - b)`` exactly)."""
    g0 = np.array([0.0, 0.5, 0.5, 0.5])
    G = np.array([[0.0, 0.0, 1.0, 0.0],
                  [0.0, -0.5, 0.0, 0.0],
                  [-0.5, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.0, -0.5]])
    return g0, G


@dataclass(frozen=True)
class ActuatorChannels:
    """The actuator channels of an aircraft, what the flight kernel takes (``sim.core.flight.Actuators``):
    ``names`` (n,) (the record's pitch channels: the vehicle schema has theta0, theta1s, theta1c,
    theta0_tail; any other is appended), ranges ``lo``, ``hi`` [rad] and rate limits ``rate`` [rad/s]
    (n,), the mixing ``g0`` (n,), ``G`` (n, 4) from the clipped inceptors (stick_lat, stick_lon,
    collective, pedal) to each channel's normalised travel ``s = g0 + G u`` (command ``lo + s (hi - lo)``).
    A rotor names the channels of its collective and cyclics (``sim.rotor.kernel.RotorSpec.channels``)."""

    names: tuple
    lo: np.ndarray
    hi: np.ndarray
    rate: np.ndarray
    g0: np.ndarray
    G: np.ndarray

    def __post_init__(self):
        n = len(self.names)
        for k in ("lo", "hi", "rate", "g0"):
            if np.shape(getattr(self, k)) != (n,):
                raise ValueError(f"ActuatorChannels.{k}: need {n} values (one per channel {self.names})")
        if np.shape(self.G) != (n, 4):
            raise ValueError(f"ActuatorChannels.G: need shape ({n}, 4), got {np.shape(self.G)}")
        if not (np.all(np.asarray(self.lo) <= np.asarray(self.hi)) and np.all(np.asarray(self.rate) > 0)):
            raise ValueError("ActuatorChannels: need lo <= hi and rate > 0 on every channel")


def single_rotor_channels(cp: ControlParams) -> ActuatorChannels:
    """The four channels of a single-main-rotor helicopter (:data:`CHANNELS`) with the ranges and rates of
    ``cp`` and :func:`inceptor_mixing`."""
    g0, G = inceptor_mixing()
    return ActuatorChannels(CHANNELS, np.asarray(cp.lo, float), np.asarray(cp.hi, float),
                            np.asarray(cp.rate, float), g0, G)


def _inceptor_array(stick_lat, stick_lon, collective, pedal) -> np.ndarray:
    return np.array([stick_lat, stick_lon, collective, pedal], dtype=float)


def command_pitch(cp: ControlParams, stick_lat: float, stick_lon: float, collective: float,
                  pedal: float) -> np.ndarray:
    """Commanded pitches (theta0, theta1s, theta1c, theta0_tail) [rad] without rate limits; raises for a
    non-finite inceptor, clips out-of-range ones."""
    out = np.empty(4)
    st = inceptors_to_pitch(_inceptor_array(stick_lat, stick_lon, collective, pedal), cp, out)
    if st == STATUS_NAN:
        raise ValueError(f"command_pitch: non-finite inceptor in {(stick_lat, stick_lon, collective, pedal)}")
    return out


def inceptors_for(cp: ControlParams, theta0: float, theta1s: float, theta1c: float, theta0_tail: float,
                  *, strict: bool = True) -> np.ndarray:
    """Inceptor positions (stick_lat, stick_lon, collective, pedal) that command the given pitches [rad].

    With ``strict`` a pitch outside its range raises, naming the control and the range in degrees.
    """
    pitch = np.array([theta0, theta1s, theta1c, theta0_tail], dtype=float)
    if strict:
        names = ("theta0", "theta1s", "theta1c", "theta0_tail")
        for i, n in enumerate(names):
            if not (cp.lo[i] - 1e-12 <= pitch[i] <= cp.hi[i] + 1e-12):
                raise ValueError(f"inceptors_for: {n} = {math.degrees(pitch[i]):.3f} deg outside its range "
                                 f"{math.degrees(cp.lo[i]):.2f} .. {math.degrees(cp.hi[i]):.2f} deg")
    out = np.empty(4)
    pitch_to_inceptors(pitch, cp, out)
    return out


class Actuators:
    """Rate-limited actuators between the inceptors and the blade pitches (state: the current pitches)."""

    def __init__(self, cp: ControlParams, pitch=None):
        self.cp = cp
        self.pitch = np.empty(4)
        self._cmd = np.empty(4)
        self._inc = np.empty(4)
        self.reset(pitch if pitch is not None else command_pitch(cp, 0.0, 0.0, 0.5, 0.0))

    def reset(self, pitch) -> None:
        """Set the current pitches [rad] (e.g. from trim), clamped to the ranges."""
        p = np.asarray(pitch, dtype=float).reshape(4)
        if not np.all(np.isfinite(p)):
            raise ValueError(f"Actuators.reset: non-finite pitch {p}")
        self.pitch[:] = np.clip(p, self.cp.lo, self.cp.hi)

    def step(self, stick_lat: float, stick_lon: float, collective: float, pedal: float, dt: float,
             source: str = "scenario", t: float = 0.0) -> Controls:
        """Advance the actuators by ``dt`` [s] towards the inceptor command and return the :class:`Controls`.

        Raises ``ValueError`` for a non-finite inceptor (pitches held) naming the source and time.
        """
        if not dt >= 0.0:
            raise ValueError(f"Actuators.step: dt must be >= 0, got {dt}")
        self._inc[:] = (stick_lat, stick_lon, collective, pedal)
        st = actuator_step(self._inc, self.pitch, float(dt), self.cp, self._cmd)
        if st == STATUS_NAN:
            raise ValueError(f"Actuators.step: non-finite inceptor from {source!r} at t = {t} s: "
                             f"{tuple(self._inc)}")
        inc = self._inc
        if st == STATUS_CLIPPED:
            inc = np.array([np.clip(inc[0], -1, 1), np.clip(inc[1], -1, 1), np.clip(inc[2], 0, 1),
                            np.clip(inc[3], -1, 1)])
        p = self.pitch
        return Controls(float(inc[0]), float(inc[1]), float(inc[2]), float(inc[3]),
                        float(p[0]), float(p[1]), float(p[2]), float(p[3]), str(source), float(t))
