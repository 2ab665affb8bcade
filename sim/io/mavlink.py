"""The simulator as a MAVLink 2 vehicle: telemetry out, parameters and commands, pilot input in.

:class:`MavlinkEndpoint` is polled by the fixed-step loop. Each frame the loop calls
:meth:`~MavlinkEndpoint.poll` (drain the socket with a bounded budget, answer requests, update the pilot
input) and :meth:`~MavlinkEndpoint.send_due` (send the telemetry that is due, from the frame row); neither
blocks. Every I/O error is caught and counted in :meth:`~MavlinkEndpoint.stats`; nothing here may crash
the physics.

What a ground station sees (docs/mavlink.md, "What the vehicle sends and answers" and "What a ground
station needs from a vehicle"):

* HEARTBEAT at 1 Hz (wall clock) from component 1, ``MAV_TYPE_HELICOPTER``, ``MAV_AUTOPILOT_GENERIC``.
  base_mode: MANUAL_INPUT_ENABLED always (the pilot flies); SAFETY_ARMED when armed; STABILIZE_ENABLED in
  the SAS mode; CUSTOM_MODE_ENABLED only when more than one mode exists (``sas_available=True``).
  Custom modes: 0 = DIRECT (ground-station inceptors drive the controls), 1 = SAS (the loop keeps the
  pilot model on as stability augmentation). system_status: STANDBY disarmed, ACTIVE armed, CRITICAL
  during the link-loss failsafe.
* Streams at configurable rates (parameters ``SR_*`` [Hz], also set by SET_MESSAGE_INTERVAL): SYS_STATUS,
  ATTITUDE, ATTITUDE_QUATERNION, GLOBAL_POSITION_INT, LOCAL_POSITION_NED, GPS_RAW_INT, VFR_HUD, HIGHRES_IMU,
  RC_CHANNELS. Rates are wall-clock rates; the time stamps are simulated time. SYS_STATUS claims a 3-D
  gyro, accelerometer, GPS and RC receiver (healthy unless their channels are NaN / the failsafe is on),
  load = frame_wall / frame_dt; no geofence bits (MAVProxy then prints "fence breach" once: harmless).
  RC_CHANNELS reports the inceptors being flown (frame row), mapped back to PWM on their channels.
* Position: the NED frame of the frame row has its origin at the initial position; ``home`` is the ground
  point below it at ``home_lat_deg, home_lon_deg, home_alt_m`` (AMSL). The vehicle's AMSL altitude is
  ``home_alt_m + alt`` (the ``alt`` channel is the height above that ground point); latitude/longitude
  come from a flat-earth offset with the WGS-84 radii of curvature at home (:func:`ned_to_geodetic`).
* Commands (COMMAND_LONG and COMMAND_INT, each acknowledged): COMPONENT_ARM_DISARM (400), DO_SET_MODE
  (176), REQUEST_MESSAGE (512: AUTOPILOT_VERSION, HOME_POSITION, HEARTBEAT and the streamed messages;
  other ids DENIED), SET_MESSAGE_INTERVAL (511), GET_MESSAGE_INTERVAL (510),
  REQUEST_AUTOPILOT_CAPABILITIES (520), GET_HOME_POSITION (410, polled by MAVProxy); everything else
  MAV_RESULT_UNSUPPORTED. Commands addressed to another system/component are not acknowledged (counted).
* Parameters (PARAM_REQUEST_LIST / _READ / PARAM_SET, C-cast float encoding): input channel map, PWM
  ranges, reverse, deadband and expo per axis, the failsafe time, the stream rates, plus any
  ``extra_params`` the loop registers (pilot-model gains). Out-of-range, non-finite, non-integral (for
  integer parameters) or inconsistent (min < trim < max) sets are rejected: the current value is echoed.
* MISSION_REQUEST_LIST is answered with MISSION_COUNT 0 (of the requested mission type).
* AUTOPILOT_VERSION capabilities: MAVLINK2, PARAM_FLOAT, PARAM_ENCODE_C_CAST, COMMAND_INT: what is
  implemented, nothing more (no mission upload, fence, rally, FTP, SET_ATTITUDE_TARGET).

Pilot input (:class:`PilotInput`): MANUAL_CONTROL (x pitch, y roll, r yaw in +-1000, z 0..1000; positive r
= yaw right, as QGC, PX4 and ArduPilot use it) and RC_CHANNELS_OVERRIDE (PWM; 0 releases a channel,
65535 ignores it; channels 9..18: 0/65535 ignore, 65534 release) become normalised inceptors: lateral and
longitudinal cyclic -1..1, collective 0..1, pedal -1..1. Ground-station input overrides the scenario's
schedule PER AXIS: a released channel (or an INT16_MAX axis of MANUAL_CONTROL) hands the axis back to
the schedule (:meth:`PilotInput.merge`). Values out of the MAVLink range are ignored (the axis keeps its
last value) and counted. Link-loss failsafe: when an axis is under ground-station control and no input
message has arrived for ``IN_FS_TIME`` seconds (default 0.5 s), the controlled axes hold the trim
inceptors (:meth:`MavlinkEndpoint.set_trim`), a warning is logged and sent as STATUSTEXT once per event,
SYS_STATUS reports the RC receiver unhealthy and the heartbeat CRITICAL, until input resumes.
Why 0.5 s: the slowest common sender is an idle old QGC at 5 Hz (200 ms between messages; PX4 users saw
spurious failsafes below 0.2 s); MAVProxy sends 10 Hz, Mission Planner ~20 Hz, QGC 25 Hz; 0.5 s tolerates
two lost messages at 5 Hz while limiting a hover to about half a second on stale sticks (PX4's
COM_RC_LOSS_T default is also 0.5 s).

Signing (MAVLink 2, optional): ``signing_key`` is 32 raw bytes or the path of a key file holding either
exactly 32 raw bytes, or 64 hex digits, or the base64 of 32 bytes (text, surrounding whitespace ignored);
see :func:`load_signing_key`. (MAVProxy's ``signing setup PASSPHRASE`` uses sha256(passphrase) as the key:
write ``hashlib.sha256(passphrase.encode()).hexdigest()`` to the file.) When on, outgoing messages are
signed; incoming signatures are verified here (SHA-256, per-stream timestamps that must increase, new
streams no older than one minute; the timestamp of a stream is only advanced by a valid signature).
Wrongly signed messages of any type are rejected; unsigned CONTROL messages (MANUAL_CONTROL,
RC_CHANNELS_OVERRIDE, COMMAND_LONG, COMMAND_INT, PARAM_SET, SET_MODE) are rejected; unsigned read-only
requests (heartbeat, parameter reads, mission count) are accepted. Telemetry and the failsafe keep
working throughout. All rejections are counted.

Robustness: our own framing finds MAVLink frames in the byte stream (garbage bytes skipped in C by
``bytearray.find``), pymavlink decodes and checks the CRC; a failed frame is skipped by one byte so the
parser resynchronises. Each poll handles at most ``max_messages`` frames and stops after ``max_poll_s``;
the rest stays queued (in our buffer or the kernel's) for the next frame.
"""

from __future__ import annotations

import base64
import binascii
import errno
import hashlib
import logging
import math
import os
import select
import socket
import sys
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

# The v20 dialect module is MAVLink 2 whatever MAVLINK20 says (importing it directly avoids mavutil's
# MAVLink 1 default, docs/mavlink.md); "all" decodes anything a ground station may send.
from pymavlink.dialects.v20 import all as mavlink2

from sim.io.frame import FrameSchema, vehicle_schema

__all__ = [
    "AXES",
    "DEFAULT_URL",
    "add_arguments",
    "endpoint_from_args",
    "MODE_DIRECT",
    "MODE_SAS",
    "MavlinkEndpoint",
    "ParamSpec",
    "ParamTable",
    "PilotInput",
    "default_param_specs",
    "load_signing_key",
    "ned_to_geodetic",
    "parse_url",
    "pwm_to_bipolar",
    "pwm_to_unipolar",
    "shape_axis",
]

log = logging.getLogger(__name__)
M = mavlink2

MODE_DIRECT = 0
MODE_SAS = 1
MODE_NAMES = {MODE_DIRECT: "DIRECT", MODE_SAS: "SAS"}

# inceptor axes in PilotInput order; the frame channels that hold the applied values
AXES = ("LAT", "LON", "COL", "PED")
_AXIS_CHANNELS = ("stick_lat", "stick_lon", "collective", "pedal")
_BIPOLAR = (True, True, False, True)
# PWM outside these hard limits is not a stick position: ignored and counted (ranges clip inside them)
PWM_HARD_MIN = 800
PWM_HARD_MAX = 2200

CONTROL_MESSAGES = frozenset(
    {"MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "COMMAND_LONG", "COMMAND_INT", "PARAM_SET", "SET_MODE"}
)

RECEIVE_PERIOD_S = 0.002
"""[s] The receive thread drains the socket at most this often (its latency for pilot input)."""

_UINT16_MAX = 65535
_INT16_MAX = 32767
_SIGN_EPOCH = 1420070400  # 2015-01-01 00:00:00 UTC, the MAVLink signing epoch
_SIGN_WINDOW = 6_000_000  # one minute in 10 us units

# ----------------------------------------------------------------------------------------- geodesy
_WGS84_A = 6378137.0
_WGS84_F = 1.0 / 298.257223563
_WGS84_E2 = _WGS84_F * (2.0 - _WGS84_F)


def ned_to_geodetic(x_n: float, y_e: float, home_lat_deg: float, home_lon_deg: float) -> tuple[float, float]:
    """Latitude and longitude [deg] of a point ``x_n`` north, ``y_e`` east [m] of home (flat earth).

    Uses the WGS-84 meridian radius M and prime-vertical radius N at the home latitude:
    lat = lat0 + x_n / M, lon = lon0 + y_e / (N cos lat0). Valid for offsets of a few km (error grows
    with the square of the offset / earth radius); longitude is wrapped into [-180, 180).
    """
    phi0 = math.radians(home_lat_deg)
    s2 = math.sin(phi0) ** 2
    w = math.sqrt(1.0 - _WGS84_E2 * s2)
    n_rad = _WGS84_A / w
    m_rad = _WGS84_A * (1.0 - _WGS84_E2) / w**3
    lat = home_lat_deg + math.degrees(x_n / m_rad)
    cphi = max(math.cos(phi0), 1e-9)
    lon = home_lon_deg + math.degrees(y_e / (n_rad * cphi))
    lon = (lon + 180.0) % 360.0 - 180.0
    return lat, lon


# ----------------------------------------------------------------------------------------- URL, key
def parse_url(url: str) -> tuple[str, str, int]:
    """Split ``udpout:HOST:PORT`` | ``udpin:`` | ``tcp:`` | ``tcpin:`` URLs into (kind, host, port).

    udpout: send to a ground station listening there (the default, QGC/MAVProxy listen on 14550);
    udpin: listen there, reply to the last sender; tcp: connect to a ground station's TCP server
    (reconnects); tcpin: listen for one TCP client at a time (like ArduPilot SITL).
    """
    forms = "udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT or tcpin:HOST:PORT"
    if not isinstance(url, str) or url.count(":") != 2:
        raise ValueError(f"MAVLink URL {url!r}: expected {forms}")
    kind, host, port_s = url.split(":")
    if kind not in ("udpout", "udpin", "tcp", "tcpin"):
        raise ValueError(f"MAVLink URL {url!r}: unknown transport {kind!r}; expected {forms}")
    try:
        port = int(port_s)
    except ValueError:
        raise ValueError(f"MAVLink URL {url!r}: port {port_s!r} is not an integer") from None
    lo = 0 if kind in ("udpin", "tcpin") else 1  # listening on port 0 = any free port (see local_address)
    if not lo <= port <= 65535 or not host:
        raise ValueError(f"MAVLink URL {url!r}: need a host and a port in {lo}..65535")
    return kind, host, port


def load_signing_key(path: str | os.PathLike) -> bytes:
    """Read a 32-byte MAVLink 2 signing key from a file.

    Accepted contents: exactly 32 raw bytes (taken as is, even if printable); otherwise text (whitespace
    stripped) holding 64 hexadecimal digits or the base64 encoding of 32 bytes.
    """
    with open(path, "rb") as f:
        raw = f.read(4097)
    if len(raw) == 32:
        return raw
    text = raw.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (ValueError, UnicodeDecodeError):
            pass
    try:
        key = base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError):
        key = b""
    if len(key) == 32:
        return key
    raise ValueError(
        f"signing key file {os.fspath(path)!r}: expected 32 raw bytes, 64 hex digits or base64 of 32 bytes "
        f"(got {len(raw)} bytes)"
    )


# ----------------------------------------------------------------------------------------- parameters
class ParamSpec(NamedTuple):
    """One parameter: name (<= 16 chars), default, bounds (inclusive), integer or float, unit, doc."""

    name: str
    default: float
    lo: float
    hi: float
    integer: bool = False
    unit: str = ""
    doc: str = ""


# stream message -> (rate parameter, default rate [Hz])
_STREAMS: dict[str, tuple[str, float]] = {
    "SYS_STATUS": ("SR_SYS_STATUS", 1.0),
    "ATTITUDE": ("SR_ATTITUDE", 20.0),
    "ATTITUDE_QUATERNION": ("SR_ATT_QUAT", 10.0),
    "GLOBAL_POSITION_INT": ("SR_GLOBAL_POS", 10.0),
    "LOCAL_POSITION_NED": ("SR_LOCAL_POS", 10.0),
    "GPS_RAW_INT": ("SR_GPS_RAW", 5.0),
    "VFR_HUD": ("SR_VFR_HUD", 10.0),
    "HIGHRES_IMU": ("SR_HIGHRES_IMU", 10.0),
    "RC_CHANNELS": ("SR_RC_CHANNELS", 5.0),
}
STREAM_MAX_HZ = 100.0


def default_param_specs() -> list[ParamSpec]:
    """The endpoint's own parameters (input mapping, failsafe, stream rates)."""
    specs: list[ParamSpec] = []
    names = {"LAT": "lateral cyclic", "LON": "longitudinal cyclic", "COL": "collective", "PED": "pedals"}
    for k, (axis, bipolar) in enumerate(zip(AXES, _BIPOLAR, strict=False)):
        what = names[axis]
        specs.append(
            ParamSpec(f"IN_{axis}_CH", k + 1, 0, 18, True, "", f"RC channel of the {what} (0: none)")
        )
        specs.append(
            ParamSpec(f"IN_{axis}_MIN", 1000, PWM_HARD_MIN, PWM_HARD_MAX, True, "us", f"{what} PWM min")
        )
        specs.append(
            ParamSpec(f"IN_{axis}_MAX", 2000, PWM_HARD_MIN, PWM_HARD_MAX, True, "us", f"{what} PWM max")
        )
        if bipolar:
            specs.append(
                ParamSpec(
                    f"IN_{axis}_TRIM", 1500, PWM_HARD_MIN, PWM_HARD_MAX, True, "us", f"{what} PWM centre"
                )
            )
        specs.append(ParamSpec(f"IN_{axis}_REV", 0, 0, 1, True, "", f"{what} channel reversed (1)"))
        if bipolar:
            specs.append(ParamSpec(f"IN_{axis}_DZ", 0.0, 0.0, 0.5, False, "", f"{what} deadband (fraction)"))
            specs.append(ParamSpec(f"IN_{axis}_EXPO", 0.0, 0.0, 1.0, False, "", f"{what} expo (0 linear)"))
    specs.append(ParamSpec("IN_FS_TIME", 0.5, 0.1, 10.0, False, "s", "link-loss failsafe time"))
    specs.append(ParamSpec("SYSID_MYGCS", 0, 0, 255, True, "",
                           "system id of the one ground station whose control is taken (0: the first one)"))
    for msg, (pname, hz) in _STREAMS.items():
        specs.append(ParamSpec(pname, hz, 0.0, STREAM_MAX_HZ, False, "Hz", f"{msg} stream rate (0 off)"))
    return specs


class ParamTable:
    """Typed, bounded parameters in a fixed order (the PARAM_VALUE index)."""

    def __init__(self, specs: Sequence[ParamSpec], overrides: Mapping[str, float] | None = None):
        self.specs: list[ParamSpec] = []
        self._index: dict[str, int] = {}
        self.values: dict[str, float] = {}
        for s in specs:
            if not (1 <= len(s.name) <= 16) or not s.name.isascii():
                raise ValueError(f"parameter name {s.name!r}: must be 1..16 ASCII characters")
            if s.name in self._index:
                raise ValueError(f"parameter {s.name!r} defined twice")
            if not (s.lo <= s.default <= s.hi):
                raise ValueError(f"parameter {s.name}: default {s.default} outside [{s.lo}, {s.hi}]")
            self._index[s.name] = len(self.specs)
            self.specs.append(s)
            self.values[s.name] = float(s.default)
        self.listeners: list[Callable[[str, float], None]] = []
        for name, v in (overrides or {}).items():
            ok, why = self.set(name, v)
            if not ok:
                raise ValueError(f"parameter override {name} = {v!r}: {why}")

    def __len__(self) -> int:
        return len(self.specs)

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def index(self, name: str) -> int:
        return self._index[name]

    def check(self, name: str, value: float) -> str | None:
        """Why ``value`` cannot be set (None if it can)."""
        if name not in self._index:
            return "unknown parameter"
        s = self.specs[self._index[name]]
        try:
            v = float(value)
        except (TypeError, ValueError):
            return f"not a number: {value!r}"
        if not math.isfinite(v):
            return f"not finite: {v}"
        if not (s.lo <= v <= s.hi):
            return f"{v} outside [{s.lo}, {s.hi}]"
        if s.integer and abs(v - round(v)) > 1e-6:
            return f"{v} is not an integer"
        # axis ranges must stay ordered: MIN < TRIM < MAX (MIN < MAX for the collective)
        for axis in AXES:
            keys = [f"IN_{axis}_MIN", f"IN_{axis}_TRIM", f"IN_{axis}_MAX"]
            if name in keys:
                vals = [v if k == name else self.values.get(k) for k in keys]
                vals = [x for x in vals if x is not None]
                if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
                    return f"would break the order {' < '.join(k for k in keys if k in self.values)}"
        return None

    def set(self, name: str, value: float) -> tuple[bool, str]:
        why = self.check(name, value)
        if why is not None:
            return False, why
        s = self.specs[self._index[name]]
        v = float(round(value)) if s.integer else float(value)
        self.values[name] = v
        for f in self.listeners:
            f(name, v)
        return True, ""


# ----------------------------------------------------------------------------------------- inceptors
def shape_axis(x: float, deadband: float, expo: float) -> float:
    """Deadband then expo on a normalised bipolar axis in [-1, 1].

    Deadband: |x| < db -> 0, otherwise rescaled so that the output is continuous and reaches +-1:
    sign(x) (|x| - db) / (1 - db). Expo: y = (1 - e) x + e x^3 (monotonic for e in [0, 1], y(+-1) = +-1).
    """
    x = min(1.0, max(-1.0, x))
    ax = abs(x)
    if ax <= deadband:
        return 0.0
    x = math.copysign((ax - deadband) / (1.0 - deadband), x)
    return (1.0 - expo) * x + expo * x * x * x


def pwm_to_bipolar(pwm: float, lo: float, trim: float, hi: float, reverse: bool) -> float:
    """PWM [us] to -1..1: linear on each side of ``trim`` (clipped to [lo, hi]); ``reverse`` flips it."""
    pwm = min(hi, max(lo, pwm))
    x = (pwm - trim) / (hi - trim) if pwm >= trim else (pwm - trim) / (trim - lo)
    return -x if reverse else x


def pwm_to_unipolar(pwm: float, lo: float, hi: float, reverse: bool) -> float:
    """PWM [us] to 0..1, linear between ``lo`` and ``hi`` (clipped); ``reverse`` gives 1 - x."""
    pwm = min(hi, max(lo, pwm))
    x = (pwm - lo) / (hi - lo)
    return 1.0 - x if reverse else x


def _bipolar_to_pwm(x: float, lo: float, trim: float, hi: float, reverse: bool) -> int:
    if not math.isfinite(x):
        return _UINT16_MAX
    x = -x if reverse else x
    x = min(1.0, max(-1.0, x))
    return int(round(trim + x * ((hi - trim) if x >= 0 else (trim - lo))))


def _unipolar_to_pwm(x: float, lo: float, hi: float, reverse: bool) -> int:
    if not math.isfinite(x):
        return _UINT16_MAX
    x = min(1.0, max(0.0, 1.0 - x if reverse else x))
    return int(round(lo + x * (hi - lo)))


class PilotInput(NamedTuple):
    """Ground-station pilot input at one instant (normalised inceptors).

    ``lat``, ``lon`` [-1, 1], ``coll`` [0, 1], ``ped`` [-1, 1]: meaningful where ``active`` is True (the
    axis is under ground-station control); in failsafe the active axes hold the trim values.
    ``source``: "none", "manual_control" or "rc_override" (the last accepted message);
    ``t_wall``: wall time of the last accepted input [s] (NaN if none); ``age_s`` its age;
    ``mode``: MODE_DIRECT or MODE_SAS (keep the pilot model on as stability augmentation).
    """

    lat: float
    lon: float
    coll: float
    ped: float
    active: tuple[bool, bool, bool, bool]
    source: str
    t_wall: float
    age_s: float
    failsafe: bool
    armed: bool
    mode: int

    def merge(self, lat: float, lon: float, coll: float, ped: float) -> tuple[float, float, float, float]:
        """The inceptors to fly: ground-station values on the active axes, the given schedule elsewhere."""
        a = self.active
        return (
            self.lat if a[0] else lat,
            self.lon if a[1] else lon,
            self.coll if a[2] else coll,
            self.ped if a[3] else ped,
        )

    @property
    def augment(self) -> bool:
        return self.mode == MODE_SAS


# ----------------------------------------------------------------------------------------- transports
class _Udp:
    datagram = True

    def __init__(self, host: str, port: int, listen: bool):
        self.listen = listen
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        if listen:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((host, port))
            self.peer = None
        else:
            self.sock.bind(("0.0.0.0", 0))
            self.peer = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4]
        self._buf = bytearray(65536)
        self.last_addr = None
        self.counts = Counter()

    def service(self) -> None:
        pass

    def recv(self) -> bytes | None:
        try:
            n, addr = self.sock.recvfrom_into(self._buf)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:  # e.g. ECONNREFUSED from an ICMP port-unreachable after a send
            self.counts["rx_errors"] += 1
            return None
        self.last_addr = addr
        return bytes(self._buf[:n])

    def confirm_peer(self) -> None:
        """A valid message came from ``last_addr``: reply there (udpin)."""
        if self.listen and self.last_addr is not None:
            self.peer = self.last_addr

    def send(self, data: bytes) -> None:
        if self.peer is None:
            self.counts["tx_no_peer"] += 1
            return
        try:
            self.sock.sendto(data, self.peer)
            self.counts["tx_packets"] += 1
        except (BlockingIOError, InterruptedError):
            self.counts["tx_dropped"] += 1
        except OSError:
            self.counts["tx_errors"] += 1

    @property
    def connected(self) -> bool:
        return self.peer is not None

    def close(self) -> None:
        self.sock.close()


class _Tcp:
    """TCP client (reconnecting every second) or server (one client at a time); non-blocking throughout."""

    datagram = False
    OUTBUF_MAX = 256 * 1024

    def __init__(self, host: str, port: int, listen: bool):
        self.listen = listen
        self.addr = (host, port)
        self.conn: socket.socket | None = None
        self.connecting = False
        self.retry_at = 0.0
        self.out = bytearray()
        self.counts = Counter()
        self.server = None
        if listen:
            self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.server.bind(self.addr)
            self.server.listen(1)
            self.server.setblocking(False)
        else:
            self.addr = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_STREAM)[0][4]

    def _drop(self) -> None:
        if self.conn is not None:
            try:
                self.conn.close()
            except OSError:
                pass
        self.conn = None
        self.connecting = False
        self.out.clear()
        self.retry_at = time.monotonic() + 1.0

    def service(self) -> None:
        if self.listen:
            try:
                c, _ = self.server.accept()
                c.setblocking(False)
                c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                if self.conn is not None:
                    self.counts["tcp_replaced"] += 1
                    self._drop()
                self.conn = c
                self.counts["tcp_accepts"] += 1
            except (BlockingIOError, InterruptedError):
                pass
            except OSError:
                self.counts["rx_errors"] += 1
        elif self.conn is None and time.monotonic() >= self.retry_at:
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.setblocking(False)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            err = s.connect_ex(self.addr)
            self.conn = s
            if err in (0, errno.EISCONN):
                self.connecting = False
                self.counts["tcp_connects"] += 1
            elif err in (errno.EINPROGRESS, errno.EWOULDBLOCK, errno.EALREADY):
                self.connecting = True
            else:
                self.counts["tcp_connect_failures"] += 1
                self._drop()
        if self.conn is not None and self.connecting:
            try:
                _, w, _ = select.select([], [self.conn], [], 0)
            except (OSError, ValueError):
                w = []
                self._drop()
            if w:
                err = self.conn.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
                if err == 0:
                    self.connecting = False
                    self.counts["tcp_connects"] += 1
                else:
                    self.counts["tcp_connect_failures"] += 1
                    self._drop()
        self._flush()

    def _flush(self) -> None:
        if self.conn is None or self.connecting or not self.out:
            return
        try:
            n = self.conn.send(self.out)
            del self.out[:n]
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:
            self.counts["tx_errors"] += 1
            self._drop()

    def recv(self) -> bytes | None:
        if self.conn is None or self.connecting:
            return None
        try:
            data = self.conn.recv(65536)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:
            self.counts["rx_errors"] += 1
            self._drop()
            return None
        if not data:  # orderly close by the peer
            self.counts["tcp_closed"] += 1
            self._drop()
            return None
        return data

    def confirm_peer(self) -> None:
        pass

    def send(self, data: bytes) -> None:
        if self.conn is None or self.connecting:
            self.counts["tx_no_peer"] += 1
            return
        if len(self.out) + len(data) > self.OUTBUF_MAX:
            self.counts["tx_dropped"] += 1
            return
        self.out += data
        self.counts["tx_packets"] += 1
        self._flush()

    @property
    def connected(self) -> bool:
        return self.conn is not None and not self.connecting

    def close(self) -> None:
        self._drop()
        if self.server is not None:
            self.server.close()


class _Writer:
    """The ``file`` pymavlink writes packed messages to."""

    def __init__(self, transport, lock):
        self.t = transport
        self.lock = lock

    def write(self, data: bytes) -> None:
        with self.lock:
            self.t.send(bytes(data))


# ----------------------------------------------------------------------------------------- endpoint
def _finite(x: float, default: float = 0.0) -> float:
    return x if math.isfinite(x) else default


def _clip_int(x: float, lo: int, hi: int, bad: int) -> int:
    if not math.isfinite(x):
        return bad
    return int(min(hi, max(lo, round(x))))


class MavlinkEndpoint:
    """The simulator as a MAVLink 2 vehicle (see the module docstring for the behaviour).

    Parameters
    ----------
    url : transport, see :func:`parse_url` (default ``udpout:127.0.0.1:14550``).
    schema : the frame schema of the rows given to :meth:`send_due` (the vehicle channels are read by
        name); default :func:`sim.io.frame.vehicle_schema`.
    params : initial values for parameters, ``{name: value}``, validated like PARAM_SET.
    extra_params : more :class:`ParamSpec` (e.g. pilot-model gains) served and validated the same way;
        the loop reads them from ``endpoint.params`` or registers ``on_param_change(name, value)``.
    system_id, component_id : our MAVLink ids (component 1 = MAV_COMP_ID_AUTOPILOT1: MAVSDK needs it).
    home_lat_deg, home_lon_deg, home_alt_m : the ground point below the NED origin (default: Braunschweig
        airport, EDVE, 89 m AMSL).
    trim : inceptors held in failsafe (lat, lon, coll, ped); the loop should set the trim solution with
        :meth:`set_trim` (the default is neutral cyclic and pedals, mid collective).
    frame_dt : the loop's frame period [s], for the SYS_STATUS load (frame_wall / frame_dt).
    signing_key : 32-byte key or a key file path (see :func:`load_signing_key`); None = no signing.
    sas_available : the loop can run the pilot model as stability augmentation (enables mode SAS).
    armed : initial arming state (the simulated rotor is turning at start, so True by default). Arming
        state is reported and exposed in :class:`PilotInput`; what disarm does is up to the loop.
    max_messages, max_poll_s : per-poll budget (frames handled, seconds).
    param_burst : PARAM_VALUE messages sent per call while a parameter list is being streamed.
    clock : wall clock [s] (monotonic), default ``time.perf_counter``.

    In the loop::

        ep = MavlinkEndpoint(url, schema, frame_dt=dt, sas_available=pilot_model is not None)
        ep.set_trim(*trim_inceptors)
        pacer.start()
        while running:
            ep.poll()                                   # bounded; never blocks
            gcs = ep.pilot_input()
            lat, lon, coll, ped = gcs.merge(*scenario_inceptors(t))   # per-axis override
            ... step the physics (pilot model on as SAS if gcs.augment) and fill row ...
            ep.send_due(t, row)
            pacer.wait_next()
        summary["mavlink"] = ep.stats()
    """

    def __init__(
        self,
        url: str = "udpout:127.0.0.1:14550",
        schema: FrameSchema | None = None,
        params: Mapping[str, float] | None = None,
        *,
        extra_params: Sequence[ParamSpec] = (),
        system_id: int = 1,
        component_id: int = 1,
        home_lat_deg: float = 52.3192,
        home_lon_deg: float = 10.5561,
        home_alt_m: float = 89.0,
        trim: tuple[float, float, float, float] = (0.0, 0.0, 0.5, 0.0),
        frame_dt: float | None = None,
        signing_key: bytes | str | os.PathLike | None = None,
        sign_link_id: int = 0,
        sas_available: bool = False,
        armed: bool = True,
        max_messages: int = 64,
        max_poll_s: float = 0.001,
        param_burst: int = 10,
        clock: Callable[[], float] = time.perf_counter,
        on_param_change: Callable[[str, float], None] | None = None,
        receive_thread: bool = False,
        my_gcs: int = 0,
    ):
        kind, host, port = parse_url(url)
        if not (1 <= system_id <= 255 and 1 <= component_id <= 255):
            raise ValueError(
                f"MAVLink ids must be in 1..255, got system {system_id}, component {component_id}"
            )
        if not (-90.0 <= home_lat_deg <= 90.0 and -180.0 <= home_lon_deg <= 180.0):
            raise ValueError(
                f"home position ({home_lat_deg}, {home_lon_deg}) deg is not a latitude/longitude"
            )
        self.url = url
        self.schema = schema if schema is not None else vehicle_schema()
        need = (
            "phi theta psi p q r q0 q1 q2 q3 x_n y_e z_d alt vn ve vd ax ay az airspeed "
            "stick_lat stick_lon collective pedal frame_wall"
        ).split()
        missing = [n for n in need if n not in self.schema.names]
        if missing:
            raise ValueError(f"MavlinkEndpoint: the frame schema lacks channels {missing}")
        self._ix = {n: self.schema.index(n) for n in need}
        if not 0 <= int(my_gcs) <= 255:
            raise ValueError(f"my_gcs = {my_gcs!r}: a MAVLink system id 1..255, or 0 for the first one")
        params = dict(params or {})
        if my_gcs:
            params.setdefault("SYSID_MYGCS", int(my_gcs))
        self.params = ParamTable(list(default_param_specs()) + list(extra_params), params)
        if on_param_change is not None:
            self.params.listeners.append(on_param_change)
        self.sysid = system_id
        self.compid = component_id
        self.home = (float(home_lat_deg), float(home_lon_deg), float(home_alt_m))
        self.frame_dt = frame_dt
        self.sas_available = bool(sas_available)
        self.armed = bool(armed)
        self.mode = MODE_DIRECT
        self.max_messages = int(max_messages)
        self.max_poll_ns = int(max_poll_s * 1e9)
        self.param_burst = int(param_burst)
        self._clock = clock
        self._failsafe = False
        self._active = [False, False, False, False]
        self.set_trim(*trim)

        self._t = self._udp_or_tcp(kind, host, port)
        self._io_lock = threading.Lock()  # the transport: the receive thread reads, the frame writes
        self._tx = M.MAVLink(_Writer(self._t, self._io_lock), srcSystem=system_id, srcComponent=component_id)
        # decoding uses a separate codec with no key: signatures are verified here (see _check_signature)
        self._rx = M.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._key: bytes | None = None
        self._stream_ts: dict[tuple[int, int, int], int] = {}
        if signing_key is not None:
            key = signing_key if isinstance(signing_key, bytes) else load_signing_key(signing_key)
            if len(key) != 32:
                raise ValueError(f"signing key must be 32 bytes, got {len(key)}")
            self._key = key
            self._tx.signing.secret_key = key
            self._tx.signing.sign_outgoing = True
            self._tx.signing.link_id = int(sign_link_id) & 0xFF
            self._tx.signing.timestamp = self._sign_now()

        # receive framing
        self._rxbuf = bytearray()
        self._rxpos = 0

        # pilot input state (per axis)
        self._val = list(self._trim)
        self._source = "none"
        self._t_input = math.nan
        self._fs_started = 0.0

        # telemetry schedule (wall clock), phase-offset so streams do not all fire in one frame
        now = clock()
        self._next_hb = now
        self._next: dict[str, float] = {}
        for i, name in enumerate(_STREAMS):
            self._next[name] = now + 0.01 * i
        self._pending_frame_msgs: list[str] = []
        self._param_queue: list[int] = []
        self._row = None
        self._t_sim = 0.0

        self.counts: Counter = Counter()
        self.rx_types: Counter = Counter()
        self.commands: Counter = Counter()
        self.unsupported_commands: Counter = Counter()
        self.ignored_types: Counter = Counter()
        self.gcs: dict[tuple[int, int], float] = {}
        self._poll_ns_max = 0
        self._poll_ns_total = 0
        self._polls = 0
        self._handlers = {
            "HEARTBEAT": self._on_heartbeat,
            "MANUAL_CONTROL": self._on_manual_control,
            "RC_CHANNELS_OVERRIDE": self._on_rc_override,
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set,
            "MISSION_REQUEST_LIST": self._on_mission_request_list,
            "SET_MODE": self._on_set_mode,
        }
        self._senders = {
            "SYS_STATUS": self._send_sys_status,
            "ATTITUDE": self._send_attitude,
            "ATTITUDE_QUATERNION": self._send_attitude_quaternion,
            "GLOBAL_POSITION_INT": self._send_global_position_int,
            "LOCAL_POSITION_NED": self._send_local_position_ned,
            "GPS_RAW_INT": self._send_gps_raw_int,
            "VFR_HUD": self._send_vfr_hud,
            "HIGHRES_IMU": self._send_highres_imu,
            "RC_CHANNELS": self._send_rc_channels,
        }
        self._msg_ids = {name: getattr(M, f"MAVLINK_MSG_ID_{name}") for name in _STREAMS}
        self._id_to_stream = {v: k for k, v in self._msg_ids.items()}

        # the one ground station in control (SYSID_MYGCS; 0: not chosen yet)
        self.my_gcs = int(self.params["SYSID_MYGCS"])
        self.params.listeners.append(self._on_my_gcs_param)
        # the receive thread (receive_thread=True): it decodes, the frame's poll acts
        self._latest: dict[str, object] = {}  # the newest MANUAL_CONTROL / RC_CHANNELS_OVERRIDE
        self._queue: deque = deque()
        self.queue_max = 256
        self._thread: threading.Thread | None = None
        self._stop_thread = threading.Event()
        self._switch_interval = None
        if receive_thread:
            self.start_receiving()

    @staticmethod
    def _udp_or_tcp(kind, host, port):
        try:
            if kind in ("udpout", "udpin"):
                return _Udp(host, port, listen=(kind == "udpin"))
            return _Tcp(host, port, listen=(kind == "tcpin"))
        except OSError as e:
            raise ValueError(f"MAVLink {kind}:{host}:{port}: cannot open the socket: {e}") from e

    # ------------------------------------------------------------------ public API
    @property
    def local_address(self) -> tuple[str, int]:
        """The (host, port) our socket is bound to (the listening socket for udpin/tcpin)."""
        s = self._t.sock if isinstance(self._t, _Udp) else (self._t.server or self._t.conn)
        return s.getsockname() if s is not None else ("", 0)

    def set_trim(self, lat: float, lon: float, coll: float, ped: float) -> None:
        """The inceptors the failsafe holds (normally the trim solution of the scenario)."""
        vals = (lat, lon, coll, ped)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"set_trim: non-finite inceptor in {vals}")
        self._trim = (
            min(1.0, max(-1.0, lat)),
            min(1.0, max(-1.0, lon)),
            min(1.0, max(0.0, coll)),
            min(1.0, max(-1.0, ped)),
        )
        if self._failsafe:
            self._apply_trim()

    def pilot_input(self, now: float | None = None) -> PilotInput:
        """The current ground-station pilot input (evaluates the failsafe at ``now``)."""
        now = self._clock() if now is None else now
        self._update_failsafe(now)
        age = now - self._t_input if math.isfinite(self._t_input) else math.inf
        return PilotInput(
            self._val[0],
            self._val[1],
            self._val[2],
            self._val[3],
            tuple(self._active),
            self._source,
            self._t_input,
            age,
            self._failsafe,
            self.armed,
            self.mode,
        )

    def start_receiving(self) -> None:
        """Receive and decode on a thread of its own from now on (idempotent): :meth:`poll` then only acts
        on what it decoded -- the newest pilot input of each kind and the queued requests, within its
        budget -- and never reads the socket. Control from any system but the ground station in control
        (``SYSID_MYGCS``) is dropped on the thread, counted. While it runs the interpreter switches threads
        every 0.2 ms (``sys.setswitchinterval``) so that the frame never waits long for the thread."""
        if self._thread is not None:
            return
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch_interval, 0.0002))
        self._stop_thread.clear()
        self._thread = threading.Thread(target=self._receive_loop, name="helisim-mavlink-rx", daemon=True)
        self._thread.start()

    def stop_receiving(self) -> None:
        """Stop the receive thread (idempotent; :meth:`close` does it)."""
        th = self._thread
        if th is None:
            return
        self._stop_thread.set()
        th.join(timeout=2.0)
        self._thread = None
        if self._switch_interval is not None:
            sys.setswitchinterval(self._switch_interval)
            self._switch_interval = None

    @property
    def receiving(self) -> bool:
        return self._thread is not None

    def _receive_loop(self) -> None:
        """The receive thread: wait for data (50 ms at most), then read, frame and decode in slices of at
        most ``max_poll_s``, giving the interpreter back between slices."""
        budget = self.max_poll_ns
        while not self._stop_thread.is_set():
            try:
                sock = self._rx_socket()
                if sock is None:
                    self._stop_thread.wait(0.02)
                    continue
                try:
                    r, _, _ = select.select([sock], [], [], 0.05)
                except (OSError, ValueError):  # closed under us (reconnect): look again
                    self._stop_thread.wait(0.02)
                    continue
                if not r:
                    continue
                t0 = time.perf_counter_ns()
                while time.perf_counter_ns() - t0 < budget:
                    fr = self._next_frame()
                    if fr is None:
                        with self._io_lock:
                            data = self._t.recv()
                        if data is None:
                            break
                        self._feed(data)
                        continue
                    start, length = fr
                    pre = self._prefilter(start, length)
                    if pre is not None:
                        if pre:  # a whole frame not to act on (control from another system)
                            self._rxpos = start + length
                        else:  # not a frame: resync by one byte
                            self.counts["garbage_bytes"] += 1
                            self._rxpos = start + 1
                        continue
                    msg = self._decode(bytes(self._rxbuf[start:start + length]))
                    if msg is False:
                        self.counts["garbage_bytes"] += 1
                        self._rxpos = start + 1
                        continue
                    self._rxpos = start + length
                    if msg is not None:
                        self._take(msg)
                else:
                    self.counts["receive_slices_full"] += 1
                # the frame's turn: at most one drain per RECEIVE_PERIOD_S (a flood wakes us that often, not
                # once per datagram: each wake-up takes the interpreter from the frame)
                time.sleep(RECEIVE_PERIOD_S)
            except Exception:  # never let the link thread die; count and go on
                self.counts["internal_errors"] += 1
                log.exception("MAVLink receive failed (counted, continuing)")
                self._stop_thread.wait(0.01)

    def _prefilter(self, start: int, length: int) -> bool | None:
        """Before decoding (pymavlink's decode is the costly part of a flood): a candidate whose payload is
        longer than its message allows is not a frame (False); control from a system other than the
        ground station in control is dropped and counted from the header alone (True); else None."""
        buf = self._rxbuf
        if buf[start] == 0xFD:
            plen, sysid = buf[start + 1], buf[start + 5]
            msgid = buf[start + 7] | (buf[start + 8] << 8) | (buf[start + 9] << 16)
        else:
            plen, sysid, msgid = buf[start + 1], buf[start + 3], buf[start + 5]
        cls = M.mavlink_map.get(msgid)
        if cls is None:
            return None  # pymavlink reports it (unknown_msgid)
        if plen > cls.unpacker.size:
            self.counts["malformed"] += 1
            return False
        mine = self.my_gcs
        # MAVLink 2 only: its 24-bit id makes a random match of garbage negligible; v1 goes through the CRC
        if mine and sysid != mine and buf[start] == 0xFD and cls.msgname in CONTROL_MESSAGES:
            self.counts["ignored_not_my_gcs"] += 1
            self.counts[f"ignored_not_my_gcs_{cls.msgname}"] += 1
            return True
        return None

    def _rx_socket(self):
        t = self._t
        if isinstance(t, _Udp):
            return t.sock
        return t.conn if (t.conn is not None and not t.connecting) else None

    def _take(self, msg) -> None:
        """On the receive thread: heartbeats at once, control from another system dropped, the newest
        pilot input kept, everything else queued (bounded: the oldest dropped, counted)."""
        mtype = msg.get_type()
        if mtype == "HEARTBEAT":
            self._on_heartbeat(msg)
            return
        if mtype in CONTROL_MESSAGES and not self._from_my_gcs(msg):
            return
        if mtype in ("MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE"):
            if mtype in self._latest:
                self.counts["input_superseded"] += 1
            self._latest[mtype] = msg
            return
        if len(self._queue) >= self.queue_max:
            self._queue.popleft()
            self.counts["queue_dropped"] += 1
        self._queue.append(msg)

    def poll(self, now: float | None = None) -> int:
        """Act on received data within the budget, answer requests; returns the number of frames handled.

        Without the receive thread it reads the socket too (at most ``max_messages`` frames and
        ``max_poll_s``); with it (:meth:`start_receiving`) it takes the newest pilot input and the queued
        requests the thread decoded."""
        if self._thread is not None:
            return self._poll_queued(now)
        t0 = time.perf_counter_ns()
        handled = 0
        try:
            with self._io_lock:
                self._t.service()
            while handled < self.max_messages:
                if time.perf_counter_ns() - t0 > self.max_poll_ns:
                    self.counts["poll_budget_hits"] += 1
                    break
                fr = self._next_frame()
                if fr is None:
                    data = self._t.recv()
                    if data is None:
                        break
                    self._feed(data)
                    continue
                handled += 1
                start, length = fr
                if self._handle_frame(bytes(self._rxbuf[start : start + length])):
                    self._rxpos = start + length
                else:
                    self.counts["garbage_bytes"] += 1
                    self._rxpos = start + 1
            else:
                self.counts["poll_budget_hits"] += 1
            now = self._clock() if now is None else now
            self._update_failsafe(now)
            self._drain_params()
        except Exception:  # never crash the sim; count and go on
            self.counts["internal_errors"] += 1
            log.exception("MAVLink poll failed (counted, continuing)")
        dt = time.perf_counter_ns() - t0
        self._polls += 1
        self._poll_ns_total += dt
        self._poll_ns_max = max(self._poll_ns_max, dt)
        return handled

    def _poll_queued(self, now: float | None) -> int:
        t0 = time.perf_counter_ns()
        handled = 0
        try:
            with self._io_lock:
                self._t.service()
            for mtype in ("MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE"):
                msg = self._latest.pop(mtype, None)
                if msg is not None:
                    self._dispatch(msg)
                    handled += 1
            q = self._queue
            while q and handled < self.max_messages:
                if time.perf_counter_ns() - t0 > self.max_poll_ns:
                    self.counts["poll_budget_hits"] += 1
                    break
                self._dispatch(q.popleft())
                handled += 1
            now = self._clock() if now is None else now
            self._update_failsafe(now)
            self._drain_params()
        except Exception:
            self.counts["internal_errors"] += 1
            log.exception("MAVLink poll failed (counted, continuing)")
        dt = time.perf_counter_ns() - t0
        self._polls += 1
        self._poll_ns_total += dt
        self._poll_ns_max = max(self._poll_ns_max, dt)
        return handled

    def announce_end(self, status: str, reason: str | None = None) -> None:
        """Tell the ground station the flight is over: a STATUSTEXT with the status and the reason and a
        last HEARTBEAT with system status POWEROFF (sent at once, whatever the schedule)."""
        try:
            text = f"helisim: flight {status}" + (f": {reason}" if reason else "")
            self._statustext(M.MAV_SEVERITY_NOTICE if status != "failed" else M.MAV_SEVERITY_CRITICAL, text)
            self._ending = True
            self._send_heartbeat()
            with self._io_lock:
                self._t.service()  # a TCP link: push what is buffered
            self.counts["end_announced"] += 1
        except Exception:
            self.counts["internal_errors"] += 1
            log.exception("MAVLink end of flight not sent (counted)")

    def send_due(self, t: float, row, now: float | None = None) -> int:
        """Send the heartbeat and every stream that is due at wall time ``now``; ``t`` is simulated time [s]
        and ``row`` a frame row of ``schema``. Returns the number of messages sent."""
        sent = 0
        try:
            now = self._clock() if now is None else now
            self._row = row
            self._t_sim = float(t) if math.isfinite(t) else 0.0
            if now >= self._next_hb:
                self._send_heartbeat()
                sent += 1
                self._next_hb = max(self._next_hb + 1.0, now + 0.5)
            while self._pending_frame_msgs:
                self._senders[self._pending_frame_msgs.pop(0)]()
                sent += 1
            for name, due in self._next.items():
                if now < due:
                    continue
                hz = self.params[_STREAMS[name][0]]
                if hz <= 0.0:
                    self._next[name] = now + 0.1  # look again later (rate may be re-enabled)
                    continue
                self._senders[name]()
                sent += 1
                interval = 1.0 / hz
                nxt = due + interval
                self._next[name] = nxt if nxt > now else now + interval  # no bursts after a stall
            sent += self._drain_params()
        except Exception:
            self.counts["internal_errors"] += 1
            log.exception("MAVLink send failed (counted, continuing)")
        return sent

    def stats(self) -> dict:
        """Counters for the run summary (all plain ints/floats/dicts)."""
        c = dict(self.counts)
        c.update(self._t.counts)
        return {
            "url": self.url,
            "counts": c,
            "rx_messages": dict(self.rx_types),
            "commands": dict(self.commands),
            "unsupported_commands": dict(self.unsupported_commands),
            "ignored_messages": dict(self.ignored_types),
            "gcs_seen": [f"{s}:{c_}" for (s, c_) in self.gcs],
            "tx_messages": self._tx.total_packets_sent,
            "failsafe": self._failsafe,
            "failsafe_events": self.counts.get("failsafe_events", 0),
            "failsafe_time_s": self.counts.get("failsafe_time_ns", 0) / 1e9
            + ((self._clock() - self._fs_started) if self._failsafe else 0.0),
            "signing": self._key is not None,
            "my_gcs": self.my_gcs or None,
            "receive_thread": self._thread is not None,
            "queued": len(self._queue),
            "poll_time_max_s": self._poll_ns_max / 1e9,
            "poll_time_mean_s": (self._poll_ns_total / self._polls / 1e9) if self._polls else 0.0,
            "polls": self._polls,
        }

    def close(self) -> None:
        self.stop_receiving()
        try:
            self._t.close()
        except OSError:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ receive: framing
    def _feed(self, data: bytes) -> None:
        if self._t.datagram:
            # a datagram holds whole frames: leftovers of the previous one were truncated garbage
            self.counts["garbage_bytes"] += len(self._rxbuf) - self._rxpos
            self._rxbuf = bytearray(data)
        else:
            del self._rxbuf[: self._rxpos]
            if len(self._rxbuf) > 65536:  # a stream that never yields a frame: drop the backlog
                self.counts["garbage_bytes"] += len(self._rxbuf)
                self._rxbuf.clear()
            self._rxbuf += data
        self._rxpos = 0
        self.counts["rx_bytes"] += len(data)

    def _next_frame(self) -> tuple[int, int] | None:
        buf, i = self._rxbuf, self._rxpos
        n = len(buf)
        while i < n:
            j1 = buf.find(b"\xfd", i)
            j2 = buf.find(b"\xfe", i)
            j = j1 if j2 < 0 else (j2 if j1 < 0 else min(j1, j2))
            if j < 0:
                self.counts["garbage_bytes"] += n - i
                i = n
                break
            self.counts["garbage_bytes"] += j - i
            i = j
            if n - i < 3:
                break
            if buf[i] == 0xFD:
                flags = buf[i + 2]
                if flags & ~0x01:  # unknown incompatibility flag: not a frame we can read
                    self.counts["garbage_bytes"] += 1
                    i += 1
                    continue
                length = 12 + buf[i + 1] + (13 if flags & 0x01 else 0)
            else:
                length = 8 + buf[i + 1]
            if n - i < length:
                break
            self._rxpos = i
            return i, length
        self._rxpos = i
        return None

    def _handle_frame(self, frame: bytes) -> bool:
        """Decode and act on one frame; False if it is not a valid frame (resync by one byte)."""
        msg = self._decode(frame)
        if msg is False:
            return False
        if msg is not None:
            if msg.get_type() in CONTROL_MESSAGES and not self._from_my_gcs(msg):
                return True
            self._dispatch(msg)
        return True

    def _decode(self, frame: bytes):
        """The message of one frame (None: valid but not to act on -- unknown id, rejected by signing;
        False: not a valid frame). Counts what it finds; the only state it changes is the signing's."""
        try:
            msg = self._rx.decode(bytearray(frame))
        except Exception:
            self.counts["malformed"] += 1
            return False
        if isinstance(msg, M.MAVLink_unknown):
            self.counts["unknown_msgid"] += 1
            return None
        mtype = msg.get_type()
        signed = frame[0] == 0xFD and bool(frame[2] & 0x01)
        if self._key is not None:
            hdr = msg.get_header()
            if signed:
                why = self._check_signature(frame, hdr.srcSystem, hdr.srcComponent)
                if why is not None:
                    self.counts[f"rejected_{why}"] += 1
                    return None
            elif mtype in CONTROL_MESSAGES:
                self.counts["rejected_unsigned"] += 1
                return None
        msg._signed = self._key is not None and signed  # verified against our key (get_signed())
        self.rx_types[mtype] += 1
        if (self._key is None or signed) and self.my_gcs in (0, msg.get_header().srcSystem):
            self._t.confirm_peer()  # udpin: telemetry goes to the ground station in control
        return msg

    def _dispatch(self, msg) -> None:
        mtype = msg.get_type()
        h = self._handlers.get(mtype)
        if h is None:
            self.ignored_types[mtype] += 1
            return
        try:
            h(msg)
        except Exception:
            self.counts["handler_errors"] += 1
            log.exception("MAVLink handler for %s failed (counted, continuing)", mtype)

    # ------------------------------------------------------------------ the ground station in control
    def _from_my_gcs(self, msg) -> bool:
        """Control from the ground station in control (``SYSID_MYGCS``): if none is chosen yet, the sender
        of this control message becomes it. Control from any other system: counted, False."""
        src = msg.get_header().srcSystem
        mine = self.my_gcs
        if mine == 0:
            self._choose_gcs(src, "its control message")
            return True
        if src == mine:
            return True
        self.counts["ignored_not_my_gcs"] += 1
        self.counts[f"ignored_not_my_gcs_{msg.get_type()}"] += 1
        return False

    def _choose_gcs(self, sysid: int, why: str) -> None:
        self.my_gcs = int(sysid)
        self.params.values["SYSID_MYGCS"] = float(sysid)  # what PARAM_REQUEST shows; not a user's set
        log.info("helisim MAVLink: ground station in control: system %d (%s)", sysid, why)

    def _on_my_gcs_param(self, name: str, value: float) -> None:
        if name == "SYSID_MYGCS":
            self.my_gcs = int(value)  # 0: the next ground station to send a heartbeat or control

    def _sign_now(self) -> int:
        return int((time.time() - _SIGN_EPOCH) * 100_000)

    def _check_signature(self, frame: bytes, src_sys: int, src_comp: int) -> str | None:
        """MAVLink 2 signature check; returns the reason of a rejection or None."""
        sig = hashlib.sha256(self._key + frame[:-6]).digest()[:6]
        if sig != frame[-6:]:
            return "bad_signature"
        link_id = frame[-13]
        ts = int.from_bytes(frame[-12:-6], "little")
        key = (link_id, src_sys, src_comp)
        last = self._stream_ts.get(key)
        if last is not None:
            if ts <= last:
                return "replay"
        elif ts + _SIGN_WINDOW < max(self._sign_now(), self._tx.signing.timestamp):
            return "replay"
        if last is None and len(self._stream_ts) >= 256:
            self._stream_ts.pop(next(iter(self._stream_ts)))
        self._stream_ts[key] = ts
        self._tx.signing.timestamp = max(self._tx.signing.timestamp, ts)
        return None

    # ------------------------------------------------------------------ receive: handlers
    def _for_us(self, sysid: int, compid: int | None = None, allow_broadcast: bool = True) -> bool:
        ok = sysid == self.sysid or (allow_broadcast and sysid == 0)
        if ok and compid is not None:
            ok = compid in (0, self.compid)
        if not ok:
            self.counts["wrong_target"] += 1
        return ok

    def _on_heartbeat(self, m) -> None:
        h = m.get_header()
        key = (h.srcSystem, h.srcComponent)
        # with signing on only a signed heartbeat chooses the ground station: an unsigned sender that
        # beat the real one to it would lock the real one out
        if (self.my_gcs == 0 and m.type == M.MAV_TYPE_GCS and h.srcSystem != self.sysid
                and (self._key is None or m.get_signed())):
            self._choose_gcs(h.srcSystem, "the first ground-station heartbeat")
        if key in self.gcs or len(self.gcs) < 16:  # bounded: a flood of fake ids cannot grow it
            self.gcs[key] = self._clock()
        self.counts["gcs_heartbeats"] += 1

    def _input_accepted(self, source: str) -> None:
        self._source = source
        self._t_input = self._clock()
        self.counts[f"input_{source}"] += 1
        if self._failsafe:
            self._leave_failsafe()

    def _on_manual_control(self, m) -> None:
        if not self._for_us(m.target, allow_broadcast=False):
            return
        p = self.params
        raw = (m.y, m.x, m.z, m.r)  # lat <- y (roll), lon <- x (pitch), coll <- z, ped <- r (yaw)
        new_val, new_act = list(self._val), list(self._active)
        for k, v in enumerate(raw):
            if v == _INT16_MAX:  # "axis invalid": not controlled by the ground station
                new_act[k] = False
                continue
            if not -1000 <= v <= 1000:
                self.counts["input_out_of_range"] += 1
                continue
            if k == 2:
                new_val[k] = max(0.0, v / 1000.0)  # QGC/MAVSDK send 0..1000; negative thrust -> 0
            else:
                a = AXES[k]
                new_val[k] = shape_axis(v / 1000.0, p[f"IN_{a}_DZ"], p[f"IN_{a}_EXPO"])
            new_act[k] = True
        self._val, self._active = new_val, new_act
        self._input_accepted("manual_control")

    def _on_rc_override(self, m) -> None:
        if not self._for_us(m.target_system, m.target_component, allow_broadcast=False):
            return
        p = self.params
        chans = [getattr(m, f"chan{i}_raw") for i in range(1, 19)]
        new_val, new_act = list(self._val), list(self._active)
        for k, a in enumerate(AXES):
            ch = int(p[f"IN_{a}_CH"])
            if ch == 0:
                continue
            v = chans[ch - 1]
            if ch <= 8:
                if v == _UINT16_MAX:
                    continue
                if v == 0:
                    new_act[k] = False
                    continue
            else:
                if v in (0, _UINT16_MAX):
                    continue
                if v == _UINT16_MAX - 1:
                    new_act[k] = False
                    continue
            if not PWM_HARD_MIN <= v <= PWM_HARD_MAX:
                self.counts["input_out_of_range"] += 1
                continue
            lo, hi, rev = p[f"IN_{a}_MIN"], p[f"IN_{a}_MAX"], p[f"IN_{a}_REV"] >= 0.5
            if _BIPOLAR[k]:
                x = pwm_to_bipolar(v, lo, p[f"IN_{a}_TRIM"], hi, rev)
                new_val[k] = shape_axis(x, p[f"IN_{a}_DZ"], p[f"IN_{a}_EXPO"])
            else:
                new_val[k] = pwm_to_unipolar(v, lo, hi, rev)
            new_act[k] = True
        self._val, self._active = new_val, new_act
        self._input_accepted("rc_override")

    def _on_command_long(self, m) -> None:
        if not self._for_us(m.target_system, m.target_component):
            return
        p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._command(m, m.command, p)

    def _on_command_int(self, m) -> None:
        if not self._for_us(m.target_system, m.target_component):
            return
        p = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z)
        self._command(m, m.command, p)

    def _command(self, m, cmd: int, p: tuple) -> None:
        self.commands[cmd] += 1
        follow: list[Callable[[], None]] = []
        handler = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm,
            M.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            M.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_message_interval,
            M.MAV_CMD_GET_MESSAGE_INTERVAL: self._cmd_get_message_interval,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._cmd_request_capabilities,
            M.MAV_CMD_GET_HOME_POSITION: self._cmd_get_home,
        }.get(cmd)
        if handler is None:
            result = M.MAV_RESULT_UNSUPPORTED
            self.unsupported_commands[cmd] += 1
        else:
            try:
                result = handler(p, follow)
            except (ValueError, OverflowError):  # NaN/inf where a number is needed: refuse, do nothing
                result = M.MAV_RESULT_DENIED
                follow.clear()
                self.counts["commands_bad_params"] += 1
        h = m.get_header()
        self._tx.command_ack_send(cmd, result, 0, 0, h.srcSystem, h.srcComponent)
        for f in follow:  # responses go after the ACK
            f()

    def _cmd_arm(self, p, follow) -> int:
        if p[0] == 1.0:
            self.armed = True
        elif p[0] == 0.0:
            self.armed = False
        else:
            return M.MAV_RESULT_DENIED
        return M.MAV_RESULT_ACCEPTED

    def _mode_from(self, base_mode: int, custom_mode: float) -> int | None:
        if base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            mode = int(custom_mode) if float(custom_mode).is_integer() else None
        else:
            mode = MODE_SAS if base_mode & M.MAV_MODE_FLAG_STABILIZE_ENABLED else MODE_DIRECT
        if mode == MODE_DIRECT or (mode == MODE_SAS and self.sas_available):
            return mode
        return None

    def _cmd_set_mode(self, p, follow) -> int:
        mode = self._mode_from(int(p[0]), p[1])
        if mode is None:
            return M.MAV_RESULT_DENIED
        self.mode = mode
        return M.MAV_RESULT_ACCEPTED

    def _on_set_mode(self, m) -> None:
        if not self._for_us(m.target_system, allow_broadcast=False):
            return
        mode = self._mode_from(m.base_mode, m.custom_mode)
        if mode is None:
            self.counts["set_mode_denied"] += 1
        else:
            self.mode = mode

    def _cmd_request_message(self, p, follow) -> int:
        mid = int(p[0])
        if mid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            follow.append(self._send_autopilot_version)
        elif mid == M.MAVLINK_MSG_ID_HOME_POSITION:
            follow.append(self._send_home_position)
        elif mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            follow.append(self._send_heartbeat)
        elif mid in self._id_to_stream:
            self._pending_frame_msgs.append(self._id_to_stream[mid])  # needs a frame row: next send_due
        else:
            return M.MAV_RESULT_DENIED
        return M.MAV_RESULT_ACCEPTED

    def _cmd_set_message_interval(self, p, follow) -> int:
        mid, interval_us = int(p[0]), p[1]
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            return M.MAV_RESULT_ACCEPTED if interval_us in (0.0, 1e6) else M.MAV_RESULT_DENIED
        name = self._id_to_stream.get(mid)
        if name is None:
            return M.MAV_RESULT_DENIED
        pname, default_hz = _STREAMS[name]
        if interval_us == -1:
            hz = 0.0
        elif interval_us == 0:
            hz = default_hz
        elif interval_us > 0:
            hz = min(STREAM_MAX_HZ, 1e6 / interval_us)
        else:
            return M.MAV_RESULT_DENIED
        self.params.set(pname, hz)
        self._next[name] = self._clock()
        return M.MAV_RESULT_ACCEPTED

    def _cmd_get_message_interval(self, p, follow) -> int:
        mid = int(p[0])
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            us = 1_000_000
        elif mid in self._id_to_stream:
            hz = self.params[_STREAMS[self._id_to_stream[mid]][0]]
            us = int(round(1e6 / hz)) if hz > 0 else -1
        else:
            us = 0  # "not available"
        follow.append(lambda: self._tx.message_interval_send(mid, us))
        return M.MAV_RESULT_ACCEPTED

    def _cmd_request_capabilities(self, p, follow) -> int:
        if p[0] != 1.0:
            return M.MAV_RESULT_DENIED
        follow.append(self._send_autopilot_version)
        return M.MAV_RESULT_ACCEPTED

    def _cmd_get_home(self, p, follow) -> int:
        follow.append(self._send_home_position)
        return M.MAV_RESULT_ACCEPTED

    # parameters
    def _on_param_request_list(self, m) -> None:
        if not self._for_us(m.target_system, m.target_component):
            return
        self._param_queue = list(range(len(self.params)))
        self._drain_params()

    def _drain_params(self) -> int:
        n = 0
        while self._param_queue and n < self.param_burst:
            self._send_param(self._param_queue.pop(0))
            n += 1
        return n

    def _send_param(self, idx: int) -> None:
        s = self.params.specs[idx]
        ptype = M.MAV_PARAM_TYPE_INT32 if s.integer else M.MAV_PARAM_TYPE_REAL32
        self._tx.param_value_send(s.name.encode(), self.params[s.name], ptype, len(self.params), idx)

    def _on_param_request_read(self, m) -> None:
        if not self._for_us(m.target_system, m.target_component):
            return
        if m.param_index >= 0:
            if m.param_index >= len(self.params):
                self.counts["params_unknown"] += 1
                return
            self._send_param(m.param_index)
            return
        name = _param_name(m.param_id)
        if name not in self.params:
            self.counts["params_unknown"] += 1
            return
        self._send_param(self.params.index(name))

    def _on_param_set(self, m) -> None:
        if not self._for_us(m.target_system, m.target_component):
            return
        name = _param_name(m.param_id)
        if name not in self.params:
            self.counts["params_unknown"] += 1  # no reply: the protocol has no "unknown" answer
            return
        ok, why = self.params.set(name, m.param_value)
        if ok:
            self.counts["params_set"] += 1
        else:
            self.counts["params_rejected"] += 1
            log.info("PARAM_SET %s = %r rejected: %s", name, m.param_value, why)
        self._send_param(self.params.index(name))  # echo the current value either way

    def _on_mission_request_list(self, m) -> None:
        if not self._for_us(m.target_system, m.target_component):
            return
        h = m.get_header()
        self._tx.mission_count_send(h.srcSystem, h.srcComponent, 0, getattr(m, "mission_type", 0))

    # ------------------------------------------------------------------ failsafe
    def _update_failsafe(self, now: float) -> None:
        if self._failsafe or not any(self._active) or not math.isfinite(self._t_input):
            return
        age = now - self._t_input
        if age > self.params["IN_FS_TIME"]:
            self._failsafe = True
            self._fs_started = now
            self.counts["failsafe_events"] += 1
            self._apply_trim()
            text = f"link-loss failsafe: no pilot input for {age:.2f} s, holding trim"
            log.warning("helisim MAVLink: %s", text)
            self._statustext(M.MAV_SEVERITY_WARNING, text)

    def _apply_trim(self) -> None:
        for k in range(4):
            if self._active[k]:
                self._val[k] = self._trim[k]

    def _leave_failsafe(self) -> None:
        self._failsafe = False
        self.counts["failsafe_time_ns"] += int((self._clock() - self._fs_started) * 1e9)
        log.info("helisim MAVLink: pilot input regained")
        self._statustext(M.MAV_SEVERITY_INFO, "pilot input regained")

    def _statustext(self, severity: int, text: str) -> None:
        self._tx.statustext_send(severity, text.encode()[:50])

    # ------------------------------------------------------------------ transmit
    def _r(self, name: str) -> float:
        row = self._row
        if row is None:
            return math.nan
        return float(row[self._ix[name]])

    def _boot_ms(self) -> int:
        return int(self._t_sim * 1000.0) & 0xFFFFFFFF

    def _base_mode(self) -> int:
        b = M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.armed:
            b |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode == MODE_SAS:
            b |= M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.sas_available:
            b |= M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        return b

    def _send_heartbeat(self) -> None:
        if getattr(self, "_ending", False):
            status = M.MAV_STATE_POWEROFF
        elif self._failsafe:
            status = M.MAV_STATE_CRITICAL
        else:
            status = M.MAV_STATE_ACTIVE if self.armed else M.MAV_STATE_STANDBY
        self._tx.heartbeat_send(
            M.MAV_TYPE_HELICOPTER,
            M.MAV_AUTOPILOT_GENERIC,
            self._base_mode(),
            self.mode if self.sas_available else 0,
            status,
        )

    def _send_sys_status(self) -> None:
        S = M
        gyro, acc, gps, rc = (
            S.MAV_SYS_STATUS_SENSOR_3D_GYRO,
            S.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
            S.MAV_SYS_STATUS_SENSOR_GPS,
            S.MAV_SYS_STATUS_SENSOR_RC_RECEIVER,
        )
        present = gyro | acc | gps | rc
        health = rc if not self._failsafe else 0
        if all(math.isfinite(self._r(n)) for n in ("p", "q", "r")):
            health |= gyro
        if all(math.isfinite(self._r(n)) for n in ("ax", "ay", "az")):
            health |= acc
        if all(math.isfinite(self._r(n)) for n in ("x_n", "y_e", "alt")):
            health |= gps
        load = 0
        fw = self._r("frame_wall")
        if self.frame_dt and math.isfinite(fw):
            load = _clip_int(1000.0 * fw / self.frame_dt, 0, 1000, 0)
        errors = self.counts.get("malformed", 0) + self.counts.get("unknown_msgid", 0)
        self._tx.sys_status_send(
            present, present, health, load, _UINT16_MAX, -1, -1, 0, min(errors, _UINT16_MAX), 0, 0, 0, 0
        )

    def _send_attitude(self) -> None:
        r = self._r
        self._tx.attitude_send(self._boot_ms(), r("phi"), r("theta"), r("psi"), r("p"), r("q"), r("r"))

    def _send_attitude_quaternion(self) -> None:
        r = self._r
        self._tx.attitude_quaternion_send(
            self._boot_ms(), r("q0"), r("q1"), r("q2"), r("q3"), r("p"), r("q"), r("r"), (0.0, 0.0, 0.0, 0.0)
        )

    def _geo(self) -> tuple[int, int, int, int]:
        """lat, lon [degE7], AMSL and relative altitude [mm] of the vehicle."""
        x, y, alt = self._r("x_n"), self._r("y_e"), self._r("alt")
        if not math.isfinite(alt):
            alt = -self._r("z_d")
        lat, lon = ned_to_geodetic(_finite(x), _finite(y), self.home[0], self.home[1])
        alt = _finite(alt)
        return (
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            _clip_int((self.home[2] + alt) * 1000.0, -(2**31), 2**31 - 1, 0),
            _clip_int(alt * 1000.0, -(2**31), 2**31 - 1, 0),
        )

    def _heading_cdeg(self) -> int:
        psi = self._r("psi")
        if not math.isfinite(psi):
            return _UINT16_MAX
        return int(round(math.degrees(psi) % 360.0 * 100.0)) % 36000

    def _send_global_position_int(self) -> None:
        lat, lon, alt, rel = self._geo()
        cm = lambda n: _clip_int(self._r(n) * 100.0, -32768, 32767, 0)
        self._tx.global_position_int_send(
            self._boot_ms(), lat, lon, alt, rel, cm("vn"), cm("ve"), cm("vd"), self._heading_cdeg()
        )

    def _send_local_position_ned(self) -> None:
        r = self._r
        self._tx.local_position_ned_send(
            self._boot_ms(), r("x_n"), r("y_e"), r("z_d"), r("vn"), r("ve"), r("vd")
        )

    def _ground_speed(self) -> float:
        return math.hypot(_finite(self._r("vn")), _finite(self._r("ve")))

    def _send_gps_raw_int(self) -> None:
        lat, lon, alt, _ = self._geo()
        vn, ve = self._r("vn"), self._r("ve")
        gs = self._ground_speed()
        cog = (
            int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0)) % 36000 if gs > 0.1 else _UINT16_MAX
        )
        # simulated truth: a 3-D fix; accuracy and satellite count are not modelled, so "unknown"
        self._tx.gps_raw_int_send(
            int(self._t_sim * 1e6),
            M.GPS_FIX_TYPE_3D_FIX,
            lat,
            lon,
            alt,
            _UINT16_MAX,
            _UINT16_MAX,
            _clip_int(gs * 100.0, 0, 65534, 0),
            cog,
            255,
        )

    def _send_vfr_hud(self) -> None:
        lat, lon, alt, _ = self._geo()
        hdg = self._heading_cdeg()
        self._tx.vfr_hud_send(
            _finite(self._r("airspeed")),
            self._ground_speed(),
            hdg // 100 if hdg != _UINT16_MAX else 0,
            _clip_int(self._r("collective") * 100.0, 0, 100, 0),
            alt / 1000.0,
            -_finite(self._r("vd")),
        )

    def _send_highres_imu(self) -> None:
        r = self._r
        _, _, alt, _ = self._geo()
        fields = 0x3F | (1 << 11)  # accelerometer, gyro, pressure altitude
        self._tx.highres_imu_send(
            int(self._t_sim * 1e6),
            r("ax"),
            r("ay"),
            r("az"),
            r("p"),
            r("q"),
            r("r"),
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            alt / 1000.0,
            0.0,
            fields,
        )

    def _send_rc_channels(self) -> None:
        """The inceptors being flown (frame row), mapped back to PWM on their channels (linear, no expo)."""
        p = self.params
        chans = [_UINT16_MAX] * 18
        count = 0
        for k, a in enumerate(AXES):
            ch = int(p[f"IN_{a}_CH"])
            if ch == 0:
                continue
            x = self._r(_AXIS_CHANNELS[k])
            lo, hi, rev = p[f"IN_{a}_MIN"], p[f"IN_{a}_MAX"], p[f"IN_{a}_REV"] >= 0.5
            if _BIPOLAR[k]:
                chans[ch - 1] = _bipolar_to_pwm(x, lo, p[f"IN_{a}_TRIM"], hi, rev)
            else:
                chans[ch - 1] = _unipolar_to_pwm(x, lo, hi, rev)
            count = max(count, ch)
        self._tx.rc_channels_send(self._boot_ms(), count, *chans, 255)

    def _send_home_position(self) -> None:
        lat, lon = int(round(self.home[0] * 1e7)), int(round(self.home[1] * 1e7))
        # home is the ground point below the NED origin: z_home = alt0 = alt + z_d (constant in flight)
        alt, zd = self._r("alt"), self._r("z_d")
        z_home = alt + zd if math.isfinite(alt) and math.isfinite(zd) else 0.0
        self._tx.home_position_send(
            lat,
            lon,
            int(round(self.home[2] * 1000.0)),
            0.0,
            0.0,
            z_home,
            (1.0, 0.0, 0.0, 0.0),
            0.0,
            0.0,
            0.0,
            int(self._t_sim * 1e6),
        )

    def _send_autopilot_version(self) -> None:
        caps = (
            M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        )
        self._tx.autopilot_version_send(caps, _sw_version(), 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)


# ----------------------------------------------------------------------------------------- CLI glue
DEFAULT_URL = "udpout:127.0.0.1:14550"


def add_arguments(parser) -> None:
    """The MAVLink options of a verb (``helisim fly``): ``--mavlink [URL]``, key, ids, home, params."""
    g = parser.add_argument_group("MAVLink ground station")
    g.add_argument(
        "--mavlink",
        nargs="?",
        const=DEFAULT_URL,
        default=None,
        metavar="URL",
        help=f"act as a MAVLink 2 vehicle (default URL {DEFAULT_URL}; also udpin:, tcp:, tcpin:)",
    )
    g.add_argument(
        "--mavlink-key",
        metavar="FILE",
        default=None,
        help="MAVLink 2 signing key file (32 raw bytes, 64 hex digits or base64); enables signing",
    )
    g.add_argument("--mavlink-sysid", type=int, default=1, metavar="N", help="our MAVLink system id")
    g.add_argument("--mavlink-gcs", type=int, default=0, metavar="SYSID",
                   help="take control only from the ground station with this system id (parameter "
                        "SYSID_MYGCS; default 0: the first ground station that sends a heartbeat)")
    g.add_argument(
        "--home",
        default=None,
        metavar="LAT_DEG,LON_DEG,ALT_M",
        help="home (ground below the start point), degrees and metres AMSL",
    )
    g.add_argument(
        "--mavlink-param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="initial value of an endpoint parameter (repeatable), e.g. IN_FS_TIME=1.0",
    )


def endpoint_from_args(args, schema: FrameSchema, frame_dt: float, **kw) -> MavlinkEndpoint | None:
    """Build the endpoint from :func:`add_arguments` options (None if ``--mavlink`` was not given)."""
    if getattr(args, "mavlink", None) is None:
        return None
    params = {}
    for item in args.mavlink_param:
        name, sep, value = item.partition("=")
        try:
            params[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep:
            raise ValueError(f"--mavlink-param {item!r}: expected NAME=VALUE with a number")
    if args.home is not None:
        try:
            lat, lon, alt = (float(x) for x in args.home.split(","))
        except ValueError:
            raise ValueError(f"--home {args.home!r}: expected LAT_DEG,LON_DEG,ALT_M") from None
        kw.update(home_lat_deg=lat, home_lon_deg=lon, home_alt_m=alt)
    return MavlinkEndpoint(
        args.mavlink,
        schema,
        params,
        system_id=args.mavlink_sysid,
        signing_key=args.mavlink_key,
        frame_dt=frame_dt,
        my_gcs=getattr(args, "mavlink_gcs", 0),
        receive_thread=True,
        **kw,
    )


def _param_name(param_id) -> str:
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", errors="replace")
    return param_id.rstrip("\x00")


def _sw_version() -> int:
    """helisim version as MAVLink's flight_sw_version: major << 24 | minor << 16 | patch << 8 | type (dev)."""
    from sim import __version__

    parts = [int(x) if x.isdigit() else 0 for x in __version__.split(".")[:3]] + [0, 0, 0]
    return (
        (parts[0] & 0xFF) << 24
        | (parts[1] & 0xFF) << 16
        | (parts[2] & 0xFF) << 8
        | M.FIRMWARE_VERSION_TYPE_DEV
    )
