"""Helpers for the MAVLink tests: a pymavlink ground station on loopback, a frame row, a scripted clock.

(A plain module rather than a conftest.py, so it cannot collide with other helpers' tests/sim/io files.)
"""

import math
import os
import time

os.environ["MAVLINK20"] = "1"  # before pymavlink.mavutil is imported (docs/mavlink.md)

from pymavlink import mavutil  # noqa: E402

from sim.io.frame import vehicle_schema  # noqa: E402

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # imported earlier without MAVLINK20
    mavutil.set_dialect("all")

STATE = {
    "t": 12.5,
    "x_n": 120.0,
    "y_e": -45.0,
    "z_d": -30.0,
    "alt": 130.0,  # started 100 m above home
    "u": 20.0,
    "v": 1.0,
    "w": 0.5,
    "p": 0.01,
    "q": -0.02,
    "r": 0.03,
    "phi": 0.10,
    "theta": -0.05,
    "psi": 1.0,
    "vn": 10.0,
    "ve": 5.0,
    "vd": -1.5,
    "ax": 0.2,
    "ay": -0.1,
    "az": -9.7,
    "airspeed": 21.0,
    "stick_lat": 0.1,
    "stick_lon": -0.2,
    "collective": 0.55,
    "pedal": 0.05,
    "frame_wall": 0.001,
}


def attitude_quaternion(phi, theta, psi):
    """3-2-1 Euler angles to a scalar-first body-to-NED quaternion."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def make_row(**overrides):
    schema = vehicle_schema()
    row = schema.empty_rows(1)[0]
    vals = dict(STATE, **overrides)
    quat = attitude_quaternion(vals["phi"], vals["theta"], vals["psi"])
    vals.update(dict(zip(("q0", "q1", "q2", "q3"), quat, strict=True)))
    for k, v in vals.items():
        row[schema.index(k)] = v
    return row


class ScriptedClock:
    """Wall clock of the endpoint under test, advanced by the test (schedules become exact)."""

    def __init__(self, t=1000.0):
        self.t = t

    def __call__(self):
        return self.t


class Gcs:
    """A pymavlink ground station (sys 255, comp 190) on loopback, pumping the endpoint while it waits."""

    def __init__(self, url="udpin:127.0.0.1:0", **kw):
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190, **kw)
        self.mav = self.conn.mav
        self.received = []
        self.pending = []

    @property
    def port(self):
        return self.conn.port.getsockname()[1]

    def _read(self):
        while True:
            m = self.conn.recv_match(blocking=False)
            if m is None:
                return
            if m.get_type() != "BAD_DATA":
                self.received.append(m)
                self.pending.append(m)

    def drain(self):
        """Everything received and not yet consumed by :meth:`pump` (consumes it)."""
        self._read()
        out, self.pending = self.pending, []
        return out

    def pump(self, ep, until, row=None, timeout=3.0, t=12.5, send=True):
        """Poll/send on the endpoint and read here until ``until(msg)``; returns that message.

        Messages examined before the match are consumed; those after it stay pending for the next call.
        """
        row = make_row() if row is None else row
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ep.poll()
            if send:
                ep.send_due(t, row)
            self._read()
            while self.pending:
                m = self.pending.pop(0)
                if until(m):
                    return m
            time.sleep(0.001)
        raise AssertionError(f"timed out waiting; got {sorted({m.get_type() for m in self.received})}")

    def collect(self, ep, seconds, row=None, t=12.5):
        row = make_row() if row is None else row
        end = time.monotonic() + seconds
        out = []
        while time.monotonic() < end:
            ep.poll()
            ep.send_due(t, row)
            out += self.drain()
            time.sleep(0.001)
        return out

    def close(self):
        self.conn.close()


def connect(ep, gcs, **kw):
    """Pump until the ground station has the vehicle's heartbeat (it then knows where to reply)."""
    return gcs.pump(ep, lambda m: m.get_type() == "HEARTBEAT", **kw)
