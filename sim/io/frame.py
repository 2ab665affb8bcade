"""The frame record: one schema of named channels with units, shared by every telemetry sink.

The loop fills one preallocated float64 row per recorded frame, in the order of a :class:`FrameSchema`;
sinks (files, Rerun, MAVLink) look channels up by name once, then index the row. Names carry their unit
(SI and radians inside; the unit string is for humans and file headers).

The vehicle channels below are always present and in this order; rotor-specific channels (ROM states,
elastic modes, inflow states) are appended by the rotor model with :meth:`FrameSchema.extended`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Channel", "FrameSchema", "VEHICLE_CHANNELS", "vehicle_schema"]


class Channel(NamedTuple):
    name: str
    unit: str
    description: str


VEHICLE_CHANNELS: tuple[Channel, ...] = (
    Channel("t", "s", "simulated time"),
    # position NED from the scenario origin
    Channel("x_n", "m", "position north"),
    Channel("y_e", "m", "position east"),
    Channel("z_d", "m", "position down"),
    Channel("alt", "m", "altitude above the origin (= -z_d) plus the initial altitude"),
    # body velocity and rates
    Channel("u", "m/s", "body x velocity"),
    Channel("v", "m/s", "body y velocity"),
    Channel("w", "m/s", "body z velocity"),
    Channel("p", "rad/s", "roll rate"),
    Channel("q", "rad/s", "pitch rate"),
    Channel("r", "rad/s", "yaw rate"),
    # attitude
    Channel("q0", "-", "attitude quaternion, scalar part (body to NED)"),
    Channel("q1", "-", "attitude quaternion x"),
    Channel("q2", "-", "attitude quaternion y"),
    Channel("q3", "-", "attitude quaternion z"),
    Channel("phi", "rad", "roll angle (3-2-1 Euler)"),
    Channel("theta", "rad", "pitch angle"),
    Channel("psi", "rad", "heading"),
    # earth-frame velocity and body specific force (accelerometer)
    Channel("vn", "m/s", "velocity north"),
    Channel("ve", "m/s", "velocity east"),
    Channel("vd", "m/s", "velocity down"),
    Channel("ax", "m/s^2", "specific force body x (accelerometer)"),
    Channel("ay", "m/s^2", "specific force body y"),
    Channel("az", "m/s^2", "specific force body z"),
    Channel("airspeed", "m/s", "true airspeed"),
    # pilot inceptors, normalised, and the blade pitches they command
    Channel("stick_lat", "-", "lateral cyclic stick, -1 left .. +1 right"),
    Channel("stick_lon", "-", "longitudinal cyclic stick, -1 aft .. +1 forward"),
    Channel("collective", "-", "collective lever, 0 down .. 1 up"),
    Channel("pedal", "-", "pedals, -1 left .. +1 right"),
    Channel("theta0", "rad", "main-rotor collective pitch at r = 0"),
    Channel("theta1s", "rad", "longitudinal cyclic pitch"),
    Channel("theta1c", "rad", "lateral cyclic pitch"),
    Channel("theta0_tail", "rad", "tail-rotor collective pitch"),
    # main-rotor hub loads on the airframe, shaft axes
    Channel("hub_X", "N", "hub force x (shaft axes)"),
    Channel("hub_Y", "N", "hub force y"),
    Channel("hub_Z", "N", "hub force z"),
    Channel("hub_L", "N m", "hub roll moment"),
    Channel("hub_M", "N m", "hub pitch moment"),
    Channel("hub_N", "N m", "hub yaw moment"),
    Channel("power", "W", "main plus tail rotor shaft power"),
    # rotor flight parameters
    Channel("mu_x", "-", "in-plane advance ratio along shaft x"),
    Channel("mu_y", "-", "in-plane advance ratio along shaft y"),
    Channel("mu_z", "-", "axial velocity ratio along the shaft (positive up through the disc)"),
    Channel("out_of_envelope", "-", "1 when the rotor database was clamped this frame"),
    Channel("frame_wall", "s", "wall time spent computing this frame"),
)


class FrameSchema:
    """An ordered set of channels; ``index(name)`` gives the column of a channel."""

    def __init__(self, channels: tuple[Channel, ...]):
        names = [c.name for c in channels]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"duplicate channel names in frame schema: {dup}")
        self.channels = tuple(channels)
        self._index = {c.name: i for i, c in enumerate(channels)}

    def __len__(self) -> int:
        return len(self.channels)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.channels)

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(c.unit for c in self.channels)

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"no channel {name!r} in the frame schema") from None

    def extended(self, extra: tuple[Channel, ...]) -> FrameSchema:
        return FrameSchema(self.channels + tuple(extra))

    def empty_rows(self, n: int) -> np.ndarray:
        """A preallocated (n, len(self)) float64 buffer filled with NaN."""
        return np.full((n, len(self)), np.nan)


def vehicle_schema() -> FrameSchema:
    """The schema of the vehicle channels alone."""
    return FrameSchema(VEHICLE_CHANNELS)
