"""Telemetry to the Rerun viewer (rerun-sdk 0.41): live, to a ``.rrd`` file, or both.

:class:`RerunSink` consumes frame rows of a :class:`~sim.io.frame.FrameSchema` and never stalls the loop:

- ``write(row)`` copies every ``decimation``-th row into a preallocated numpy buffer (about 1-3 us). When
  ``batch_period`` of sim time has been buffered the batch is closed (buffers swapped, no copy) and its
  sends (one per entity, each one call of Rerun's native ``send_arrow_chunk`` with columns built
  directly in Arrow) are spread over the following frames, a few per ``write``, so no single frame pays
  for the whole batch. Nothing calls ``flush()`` in the loop.
- ``event(t, text, level)`` logs a text line (scenario phases, out of envelope, overruns, link loss).
- ``flush_batch()`` sends everything buffered now; ``close()`` sends the rest and closes the sinks with
  bounded waits (an unreachable or stuck viewer cannot hang the end of a flight).
- The constructor logs the static scene (NED view coordinates, airframe shapes, series names, blueprint):
  this is also the warm-up of Rerun's lazy initialisation (the first call of a process costs 0.1-0.2 s).

Targets (``target=`` one, or ``targets=[...]`` to tee): ``"spawn"`` (start a local viewer),
``"connect"`` / ``"connect=rerun+http://HOST:PORT/proxy"`` (a running viewer or server),
``"serve"`` / ``"serve=HOST:PORT"`` (host a gRPC server; bound to 127.0.0.1 unless a host is given),
or a path ``FILE.rrd``. Files go to ``FILE.rrd.partial`` and are renamed at ``close()`` (a crashed run
leaves a readable partial file). Files and live viewers use separate recording streams with the same
recording id, so a dead or unreachable viewer never costs the file anything. A live target that is not
reachable at start (TCP probe, bounded by ``probe_timeout``) warns once and is dropped.

Entity paths and units: ``docs/telemetry.md`` (and :func:`entity_table`). Data stay in SI units and
radians, exactly the values of the frame record; every series name carries its unit (``theta0 [rad]``).
Time: ``sim_time`` (Duration timeline, s) and ``frame`` (sequence: the index of the written row before
decimation).
"""

from __future__ import annotations

import math
import os
import socket
import threading
import uuid
import warnings
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sim.io.frame import VEHICLE_CHANNELS, FrameSchema
from sim.io.rerun_geometry import (
    HeliGeometry,
    bo105_geometry,
    log_static_shapes,
    rotor_quat_xyzw,
    shaft_to_body_quat_xyzw,
)

__all__ = [
    "RerunSink",
    "add_rerun_arguments",
    "sink_from_args",
    "write_recording",
    "Target",
    "compare_blueprint",
    "compare_recording",
    "default_blueprint",
    "entity_table",
    "parse_target",
    "parse_targets",
]

DEFAULT_PORT = 9876
DEFAULT_HOST = "127.0.0.1"
SPAWN_GRACE = 0.5  # s a spawned viewer must survive after opening its port

# (entity path below {root}/telemetry, channels, panel title). Only the channels present are used.
VEHICLE_GROUPS: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("controls/inceptors", ("stick_lat", "stick_lon", "collective", "pedal"), "Inceptors"),
    ("controls/blade_pitch", ("theta0", "theta1s", "theta1c", "theta0_tail"), "Blade pitch"),
    ("hub/forces", ("hub_X", "hub_Y", "hub_Z"), "Hub forces"),
    ("hub/moments", ("hub_L", "hub_M", "hub_N"), "Hub moments"),
    ("rotor/power", ("power",), "Power"),
    ("flight/advance_ratios", ("mu_x", "mu_y", "mu_z"), "Advance ratios"),
    ("flight/altitude", ("alt",), "Altitude"),
    ("flight/airspeed", ("airspeed",), "Airspeed"),
    ("flight/out_of_envelope", ("out_of_envelope",), "Out of envelope"),
    ("kinematics/position_ned", ("x_n", "y_e", "z_d"), "Position NED"),
    ("kinematics/velocity_ned", ("vn", "ve", "vd"), "Velocity NED"),
    ("kinematics/velocity_body", ("u", "v", "w"), "Velocity body"),
    ("kinematics/rates", ("p", "q", "r"), "Body rates"),
    ("kinematics/attitude", ("phi", "theta", "psi"), "Euler angles"),
    ("kinematics/specific_force", ("ax", "ay", "az"), "Specific force"),
)
_NOT_SERIES = {"t", "q0", "q1", "q2", "q3", "frame_wall"}  # time, quaternion (3-D only), timing panel
_VEHICLE_NAMES = {c.name for c in VEHICLE_CHANNELS}
_PALETTE = ((228, 26, 28), (55, 126, 184), (77, 175, 74), (152, 78, 163), (255, 127, 0), (166, 86, 40))
_BOUND_COLOR = (150, 150, 150)


# ---------------------------------------------------------------------------------------------- targets


class Target(NamedTuple):
    """A parsed sink target: ``kind`` in {"file", "connect", "serve", "spawn"} and its argument."""

    kind: str
    arg: str  # file path, URL, "host:port" or port (spawn)


def parse_target(spec: str) -> Target:
    """Parse one target spec (``spawn[=PORT]``, ``connect[=URL]``, ``serve[=HOST:PORT]``, ``FILE.rrd``)."""
    s = str(spec).strip()
    what = f"Rerun target {spec!r}"
    name, sep, arg = s.partition("=")
    if name == "spawn":
        port = _parse_port(arg, what) if sep else DEFAULT_PORT
        return Target("spawn", str(port))
    if name == "connect":
        url = arg if sep else f"rerun+http://{DEFAULT_HOST}:{DEFAULT_PORT}/proxy"
        _url_host_port(url, what)  # validates
        return Target("connect", url)
    if name == "serve":
        if not sep:
            return Target("serve", f"{DEFAULT_HOST}:{DEFAULT_PORT}")
        host, colon, port = arg.rpartition(":")
        if not colon:  # "serve=9000": port only, loopback
            host, port = DEFAULT_HOST, arg
        if not host:
            raise ValueError(f"{what}: empty bind address (give e.g. serve=127.0.0.1:9876)")
        return Target("serve", f"{host}:{_parse_port(port, what)}")
    if s.endswith(".rrd") and len(s) > 4:
        return Target("file", s)
    raise ValueError(f"{what}: expected spawn, connect[=URL], serve[=HOST:PORT] or a path ending in .rrd")


def parse_targets(spec: str | Sequence[str]) -> list[Target]:
    """Parse a comma-separated spec (``"out.rrd,connect"``) or a sequence of specs."""
    items = spec.split(",") if isinstance(spec, str) else list(spec)
    out = [parse_target(x) for x in items if str(x).strip()]
    if not out:
        raise ValueError(f"Rerun target {spec!r}: no target given")
    return out


def _parse_port(text: str, what: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise ValueError(f"{what}: port {text!r} is not an integer") from None
    if not 0 < port < 65536:
        raise ValueError(f"{what}: port {port} out of range 1..65535")
    return port


def _url_host_port(url: str, what: str) -> tuple[str, int]:
    from urllib.parse import urlsplit

    schemes = ("rerun://", "rerun+http://", "rerun+https://")
    if not url.startswith(schemes):
        raise ValueError(f"{what}: URL {url!r} must start with one of {', '.join(schemes)}")
    parts = urlsplit("http://" + url.split("://", 1)[1])
    if not parts.hostname:
        raise ValueError(f"{what}: URL {url!r} has no host")
    try:
        port = parts.port or DEFAULT_PORT
    except ValueError:
        raise ValueError(f"{what}: URL {url!r} has a bad port") from None
    return parts.hostname, port


def rerun_executable() -> str | None:
    """Path of the Rerun CLI/viewer binary shipped with rerun-sdk (not a shell shim), else from PATH."""
    import shutil

    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).with_name("rerun")
        if exe.is_file() and os.access(exe, os.X_OK):
            return str(exe)
    except ImportError:
        pass
    return shutil.which("rerun")


def _probe(host: str, port: int, timeout: float) -> str | None:
    """None if something accepts TCP connections at host:port, else the error text."""
    try:
        socket.create_connection((host, port), timeout=timeout).close()
        return None
    except OSError as e:
        return str(e) or type(e).__name__


def _can_bind(host: str, port: int) -> str | None:
    try:
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
            s.bind((host, port))
        return None
    except OSError as e:
        return str(e) or type(e).__name__


# ---------------------------------------------------------------------------------------------- entities


def _slug(unit: str) -> str:
    s = "".join(ch if ch.isalnum() else "_" for ch in unit.replace("/", "_per_").replace("^", ""))
    s = "_".join(p for p in s.split("_") if p)
    return s or "nd"


def _series_groups(schema: FrameSchema, extra_groups: Mapping[str, Sequence[str]] | None):
    """[(path below telemetry, channel names, title)] for every series entity of this schema."""
    have = set(schema.names)
    groups = []
    for path, names, title in VEHICLE_GROUPS:
        names = tuple(n for n in names if n in have)
        if names:
            groups.append((path, names, title))
    used = {n for _, names, _ in groups for n in names} | _NOT_SERIES
    if extra_groups:
        for path, names in extra_groups.items():
            for n in names:
                schema.index(n)  # clear KeyError naming the channel
            groups.append((f"rotor/{path}", tuple(names), path.replace("_", " ").capitalize()))
            used |= set(names)
    extras = [c for c in schema.channels if c.name not in used and c.name not in _VEHICLE_NAMES]
    buckets: dict[str, list[str]] = {}
    for c in extras:
        low = c.name.lower()
        # a further rotor's channels (``sim.loop``: "<rotor name>: ..." descriptions) in panels of their own
        owner = c.description.split(": ", 1)[0] if ": " in (c.description or "") else ""
        pre = f"{_slug(owner).lower()}_" if owner else ""
        if pre and low.startswith(pre):
            low = low[len(pre):]
        else:
            pre = ""
        if low.startswith("beta"):
            key = "flapping"
        elif low.startswith(("lam", "nu")):
            key = "inflow"
        elif low.startswith("hub_"):
            key = "hub_loads"
        else:
            key = f"states_{_slug(c.unit)}"
        buckets.setdefault(pre + key, []).append(c.name)
    for key, names in buckets.items():
        groups.append((f"rotor/{key}", tuple(names), "Rotor " + key.replace("_", " ")))
    return groups


def entity_table(
    schema: FrameSchema,
    root: str = "/sim",
    envelope: Mapping | None = None,
    extra_groups: Mapping[str, Sequence[str]] | None = None,
    geometry: HeliGeometry | None = None,
) -> list[tuple[str, str]]:
    """(entity path, content with units) of everything a :class:`RerunSink` logs for this schema (and
    this display ``geometry``: with several main rotors, one disc per rotor under ``heli/rotors``)."""
    root = _check_root(root)
    units = dict(zip(schema.names, schema.units, strict=True))
    if geometry is not None and geometry.discs:
        rows = [(f"{root}/world", "ViewCoordinates RIGHT_HAND_Z_DOWN (NED), static"),
                (f"{root}/world/heli", "Transform3D: translation (x_n, y_e, z_d) [m], quaternion body->NED; "
                                       "TransformAxes3D body axes (x fwd, y right, z down)"),
                (f"{root}/world/heli/fuselage", "Ellipsoids3D body, body axes [m], static"),
                (f"{root}/world/heli/tail", "Boxes3D arms to the hubs, body axes [m], static")]
        for d in geometry.discs:
            p = f"{root}/world/heli/rotors/{d.name}"
            rows += [(p, "Transform3D hub position [m] and shaft axes, static"),
                     (f"{p}/disc", "Ellipsoids3D rotor disc radius R [m], static"),
                     (f"{p}/ring", "LineStrips3D tip path circle [m], static")]
        rows.append((f"{root}/world/trail", "LineStrips3D trajectory segment per batch, NED [m]"))
        return rows + _series_rows(schema, root, units, envelope, extra_groups)
    rows = [
        (f"{root}/world", "ViewCoordinates RIGHT_HAND_Z_DOWN (NED), static"),
        (
            f"{root}/world/heli",
            "Transform3D: translation (x_n, y_e, z_d) [m], quaternion body->NED; "
            "TransformAxes3D body axes (x fwd, y right, z down)",
        ),
        (f"{root}/world/heli/fuselage", "Ellipsoids3D cabin, body axes [m], static"),
        (f"{root}/world/heli/tail", "Boxes3D tail boom, tailplane, fin, body axes [m], static"),
        (
            f"{root}/world/heli/main_rotor",
            "Transform3D hub position [m] and shaft tilt, times the "
            "tip-path-plane tilt from beta1c, beta1s when present",
        ),
        (f"{root}/world/heli/main_rotor/disc", "Ellipsoids3D rotor disc radius R [m], static"),
        (f"{root}/world/heli/main_rotor/ring", "LineStrips3D tip path circle [m], static"),
        (f"{root}/world/heli/tail_rotor", "Ellipsoids3D tail-rotor disc [m], static"),
        (f"{root}/world/trail", "LineStrips3D trajectory segment per batch, NED [m]"),
    ]
    return rows + _series_rows(schema, root, units, envelope, extra_groups)


def _series_rows(schema, root, units, envelope, extra_groups) -> list[tuple[str, str]]:
    rows = []
    for path, names, _ in _series_groups(schema, extra_groups):
        rows.append((f"{root}/telemetry/{path}", "Scalars: " + ", ".join(f"{n} [{units[n]}]" for n in names)))
    for name in envelope or {}:
        rows.append(
            (
                f"{root}/telemetry/envelope/{name}",
                f"Scalars: {name} [{units[name]}], {name}_min, {name}_max (database envelope)",
            )
        )
    if "frame_wall" in units:
        rows.append((f"{root}/telemetry/timing/frame_time", "Scalars: frame_wall [s], budget [s]"))
    rows.append((f"{root}/events", "TextLog: scenario phases and warnings (level INFO/WARN/ERROR)"))
    return rows


def _check_root(root: str) -> str:
    r = str(root).rstrip("/")
    if not r.startswith("/") or len(r) < 2 or " " in r:
        raise ValueError(f"Rerun entity root {root!r}: must be an absolute entity path like '/sim'")
    return r


# ---------------------------------------------------------------------------------------------- blueprint


def _panels(root: str, groups, envelope, has_timing: bool, label: str | None = None):
    """(title, entity path) of the time-series panels of one root."""
    pre = f"{label}: " if label else ""
    out = [(pre + title, f"{root}/telemetry/{path}") for path, _, title in groups]
    out += [(f"{pre}Envelope {name}", f"{root}/telemetry/envelope/{name}") for name in envelope or {}]
    if has_timing:
        out.append((pre + "Frame time", f"{root}/telemetry/timing/frame_time"))
    return out


def _tabs_by_section(panels, contents=None):
    """Group panels into Tabs by their first path segment below telemetry (controls, hub, ...)."""
    import rerun.blueprint as rrb

    sections: dict[str, list] = {}
    for title, path in panels:
        sec = path.split("/telemetry/", 1)[1].split("/", 1)[0]
        c = contents(path) if contents else "$origin"
        sections.setdefault(sec, []).append(rrb.TimeSeriesView(name=title, origin=path, contents=c))
    return [rrb.Tabs(*views, name=sec) for sec, views in sections.items()]


def _trail_range():
    import rerun.blueprint as rrb

    # the trail is logged as one segment per batch: show every segment up to the cursor
    return rrb.VisibleTimeRange(
        "sim_time", start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
    )


def default_blueprint(
    schema: FrameSchema,
    root: str = "/sim",
    envelope: Mapping | None = None,
    extra_groups: Mapping[str, Sequence[str]] | None = None,
):
    """The default layout: 3-D view and events on the left, tabs of time series on the right."""
    import rerun.blueprint as rrb

    root = _check_root(root)
    groups = _series_groups(schema, extra_groups)
    panels = _panels(root, groups, envelope, "frame_wall" in schema.names)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="3D (NED)", origin=f"{root}/world", time_ranges=_trail_range()),
                rrb.TextLogView(name="Events", origin=f"{root}/events"),
                row_shares=[3, 1],
            ),
            rrb.Vertical(*_tabs_by_section(panels)),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


def compare_blueprint(runs: Mapping[str, tuple[FrameSchema, str]], envelope: Mapping | None = None):
    """Side-by-side layout for several roots: one 3-D view with all aircraft, and per panel the same
    entity of every run overlaid (series names carry the run name). ``runs``: name -> (schema, root)."""
    import rerun.blueprint as rrb

    roots = {name: _check_root(root) for name, (_, root) in runs.items()}
    # panels keyed by the path below the root, in the order of the first run, then new ones
    seen: dict[str, str] = {}
    for name, (schema, _) in runs.items():
        groups = _series_groups(schema, None)
        for title, path in _panels(roots[name], groups, envelope, "frame_wall" in schema.names):
            seen.setdefault(path[len(roots[name]) :], title)
    views_by_sec: dict[str, list] = {}
    for rel, title in seen.items():
        sec = rel.split("/telemetry/", 1)[1].split("/", 1)[0]
        contents = [f"{r}{rel}" for r in roots.values()]
        views_by_sec.setdefault(sec, []).append(rrb.TimeSeriesView(name=title, origin="/", contents=contents))
    tabs = [rrb.Tabs(*v, name=sec) for sec, v in views_by_sec.items()]
    world_contents = [f"{r}/world/**" for r in roots.values()]
    event_views = [rrb.TextLogView(name=f"Events {n}", origin=f"{r}/events") for n, r in roots.items()]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(
                    name="3D (NED), " + " vs ".join(roots),
                    origin="/",
                    contents=world_contents,
                    time_ranges=_trail_range(),
                ),
                rrb.Horizontal(*event_views),
                row_shares=[3, 1],
            ),
            rrb.Vertical(*tabs),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


# ---------------------------------------------------------------------------------------------- sink


class _Batch:
    """A closed batch: rows (decimated) and their frame numbers, with lazily built time columns."""

    __slots__ = ("rows", "frames", "_timelines")

    def __init__(self, rows: np.ndarray, frames: np.ndarray):
        self.rows, self.frames, self._timelines = rows, frames, None

    def timelines(self, t_col: int) -> dict:
        """``{"sim_time": duration[ns], "frame": int64}`` Arrow arrays of the batch's rows: what
        ``rr.TimeColumn("sim_time", duration=t)`` and ``rr.TimeColumn("frame", sequence=frames)`` hold, made
        once for all the batch's sends."""
        if self._timelines is None:
            import pyarrow as pa

            # fresh arrays: Arrow may wrap numpy memory without copying, and Rerun encodes chunks later on
            # its own threads, after this buffer has been reused
            self._timelines = {
                "sim_time": pa.array((self.rows[:, t_col] * 1e9).astype("timedelta64[ns]"),
                                     pa.duration("ns")),
                "frame": pa.array(self.frames.copy(), pa.int64()),
            }
        return self._timelines


class _Streams:
    """The recording streams of one recording: one for files, one for live viewers (either may be None)."""

    def __init__(self, application_id: str, recording_id: str):
        self.application_id, self.recording_id = application_id, recording_id
        self.file = None
        self.live = None
        self.partial: list[tuple[str, str]] = []  # (temp path, final path)
        self.live_uris: list[str] = []
        self.closed = False
        self.watched: list[str] = []  # the viewer URLs we connected to (watched, reconnected)
        self.dropped: list = []  # live streams replaced after a loss (disconnected at close)

    @property
    def all(self):
        return [r for r in (self.file, self.live) if r is not None]


class RerunSink:
    """Frame rows -> Rerun (3-D helicopter, time series, events), batched and decimated.

    Parameters
    ----------
    schema : FrameSchema
        Channels of the rows given to :meth:`write` (vehicle channels plus rotor extras).
    target : str, optional
        One target spec (see module docstring); ``targets`` gives several (tee). One of them is required
        unless ``share`` is given.
    decimation : int
        Keep every ``decimation``-th row (default 4: 200 Hz frames -> 50 Hz telemetry).
    batch_period : float
        Sim time [s] buffered before a batch is sent (default 0.1 s).
    recording_id, application_id : str
        Rerun ids. Two processes that use the same ids (and different ``root``) produce recordings that
        the viewer merges into one.
    root : str
        Entity root of this flight (``/sim``; ``/rom`` and ``/full`` for comparisons).
    envelope : mapping, optional
        ``{channel: (lo, hi)}`` in the channel's units (e.g. the rotor database's parameter ranges):
        drawn as constant bound series next to the channel.
    geometry : HeliGeometry, optional
        Display geometry (default: the Bo-105 file).
    frame_budget : float
        Frame time budget [s] drawn against ``frame_wall`` (default 0.005 s = 200 Hz).
    label : str, optional
        Prefix of the series names (used to tell runs apart in a comparison).
    share : RerunSink, optional
        Log into the recording streams of another sink (same recording, another root); this sink then
        does not own the streams and its ``close()`` only sends its own data. Close it before the
        owner (data sent after the owner's ``close()`` are dropped).
    blueprint : bool or Blueprint
        ``True``: store :func:`default_blueprint` in the recording; ``False``: none; or a blueprint.
    probe_timeout, close_timeout : float
        Bounds [s] on the reachability probe of a live target at start and on the waits at ``close()``.
    auto_events : bool
        Log an event when ``out_of_envelope`` switches on or off.
    trail_period : float
        Sim time [s] between trajectory segments (each is one LineStrip of the points since the last).
    spread : bool
        True: the sends of a closed batch run a few per ``write`` over the next frames (bounded cost per
        frame). False: all at once in the ``write`` that closes the batch (one burst per batch, the same
        total).
    watch_period : float
        [s] How often a thread probes the live viewers connected to (``connect``, ``spawn``); a viewer
        that stops listening is reported once (a warning and an event) and its data are dropped (nothing
        buffers up for it) until it listens again, when the live stream is opened anew (the static
        scene and the blueprint sent again) and the reconnection is logged. 0: not watched.
    file_footer : bool
        Write the ``.rrd`` footer (chunk manifest; needed by ``RrdReader.store()``). Rerun keeps the
        manifest in memory until the end (about 200 chunks per second of flight): for flights of hours
        pass False and run ``rerun rrd optimize`` on the file afterwards.
    """

    def __init__(
        self,
        schema: FrameSchema,
        target: str | None = None,
        *,
        targets: Iterable[str] | None = None,
        decimation: int = 4,
        batch_period: float = 0.1,
        recording_id: str | None = None,
        application_id: str = "helisim",
        root: str = "/sim",
        envelope: Mapping[str, tuple[float, float]] | None = None,
        geometry: HeliGeometry | None = None,
        frame_budget: float = 0.005,
        label: str | None = None,
        share: RerunSink | None = None,
        blueprint=True,
        extra_groups: Mapping[str, Sequence[str]] | None = None,
        probe_timeout: float = 0.5,
        spawn_timeout: float = 3.0,
        close_timeout: float = 5.0,
        server_memory_limit: str = "256MiB",
        buffer_rows: int = 1024,
        auto_events: bool = True,
        trail_period: float = 0.5,
        file_footer: bool = True,
        spread: bool = True,
        watch_period: float = 1.0,
    ):
        import rerun as rr

        if not isinstance(decimation, int | np.integer) or decimation < 1:
            raise ValueError(f"RerunSink decimation={decimation!r}: must be an integer >= 1")
        if not batch_period > 0.0:
            raise ValueError(f"RerunSink batch_period={batch_period!r}: must be > 0 s")
        self.schema = schema
        self.root = _check_root(root)
        self.decimation = int(decimation)
        self.batch_period = float(batch_period)
        self.frame_budget = float(frame_budget)
        self.close_timeout = float(close_timeout)
        self.label = label
        self.auto_events = auto_events
        self.spread = bool(spread)
        self.warnings: list[str] = []  # the warnings this sink issued (each also a Python warning)
        self.envelope = {}
        for name, bounds in (envelope or {}).items():
            schema.index(name)
            lo, hi = (float(b) for b in bounds)
            if not lo <= hi:
                raise ValueError(f"RerunSink envelope[{name!r}] = {bounds!r}: need lo <= hi")
            self.envelope[name] = (lo, hi)
        self.geometry = geometry if geometry is not None else bo105_geometry()

        n = len(schema)
        self._t_col = schema.index("t")
        self._pos_cols = [schema.index(c) for c in ("x_n", "y_e", "z_d")]
        self._quat_cols = [schema.index(c) for c in ("q1", "q2", "q3", "q0")]  # xyzw
        names = set(schema.names)
        self._oe_col = schema.index("out_of_envelope") if "out_of_envelope" in names else -1
        self._wall_col = schema.index("frame_wall") if "frame_wall" in names else -1
        self._flap_cols = (
            (schema.index("beta1c"), schema.index("beta1s")) if {"beta1c", "beta1s"} <= names else None
        )
        units = dict(zip(schema.names, schema.units, strict=True))
        self._groups = [
            (
                f"{self.root}/telemetry/{path}",
                np.array([schema.index(c) for c in chans]),
                [self._series_name(c, units[c]) for c in chans],
            )
            for path, chans, _ in _series_groups(schema, extra_groups)
        ]
        self._world = f"{self.root}/world"

        # preallocated double buffer (rows, frame numbers)
        self._cap = int(buffer_rows)
        self._bufs = [np.empty((self._cap, n)), np.empty((self._cap, n))]
        self._fbufs = [np.empty(self._cap, np.int64), np.empty(self._cap, np.int64)]
        self._cur = 0
        self._n = 0
        self._frame = 0
        self._t_batch0 = 0.0
        self._t_last = math.nan  # sim time of the last recorded row
        self.trail_period = float(trail_period)
        self._trail = np.empty((256, 3))  # points since the last trail segment (grows if needed)
        self._n_trail = 0
        self._t_trail0 = -math.inf
        self._trail_end = (0.0, 0)  # (t, frame) of the last collected trail point
        self._oe_state = 0.0
        self._tasks: list = []
        self._per_write = 1
        self._frames_since_close = 0
        self._pending_events: list[tuple[float, int, str, str]] = []
        self._closed = False
        self._offset_arrays: dict = {}  # (n, k) -> Arrow offsets (_offsets)
        self._desc = None  # the Scalars descriptor
        self._tf_desc = None  # the Transform3D translation and quaternion descriptors
        self._fixed_types: dict = {}  # Rerun's Arrow types of the translation and quaternion components
        self._send_failed = False

        if share is not None:
            self._streams = share._streams
            self._owner = False
        else:
            specs = list(targets or []) + ([target] if target is not None else [])
            if not specs:
                raise ValueError(
                    "RerunSink: give target= or targets= (spawn, connect[=URL], serve, FILE.rrd)"
                )
            tlist: list[Target] = []
            for t in specs:
                tlist += [t] if isinstance(t, Target) else parse_targets(t)
            if blueprint is True:
                bp = default_blueprint(schema, self.root, self.envelope, extra_groups)
            else:
                bp = blueprint or None
            self._streams = self._open(
                rr,
                tlist,
                recording_id or f"helisim-{uuid.uuid4().hex[:12]}",
                application_id,
                bp,
                probe_timeout,
                spawn_timeout,
                server_memory_limit,
                file_footer,
            )
            self._owner = True
        self.recording_id = self._streams.recording_id
        self._bp = bp if share is None else None
        self._log_static(rr)
        # a viewer killed and restarted mid-flight: watched from a thread, reported once, reconnected
        self.watch_period = float(watch_period)
        self._link_events: deque = deque()
        self._watch_stop = threading.Event()
        self._watch_thread = None
        if self._owner and self._streams.watched and self.watch_period > 0:
            self._watch_thread = threading.Thread(target=self._watch_loop, name="helisim-rerun-watch",
                                                  daemon=True)
            self._watch_thread.start()
        self._pending_events.insert(
            0,
            (
                math.nan,
                -1,
                f"telemetry {self.root}: {n} channels, 1 frame in {self.decimation} kept, "
                f"sent in batches of {self.batch_period:g} s",
                "INFO",
            ),
        )

    # ------------------------------------------------------------------ setup

    def _series_name(self, name: str, unit: str) -> str:
        return f"{self.label} {name} [{unit}]" if self.label else f"{name} [{unit}]"

    def _warn(self, msg: str) -> None:
        self.warnings.append(msg)
        warnings.warn(msg, RuntimeWarning, stacklevel=3)
        self._pending_events.append((math.nan, -1, msg, "WARN"))

    def _open(self, rr, targets, recording_id, application_id, bp, probe_timeout, spawn_timeout, mem, footer):
        st = _Streams(application_id, recording_id)
        files = [t for t in targets if t.kind == "file"]
        live = []
        for t in targets:
            if t.kind == "connect":
                host, port = _url_host_port(t.arg, "Rerun target")
                err = _probe(host, port, probe_timeout)
                if err is None:
                    live.append(rr.GrpcSink(t.arg))
                    st.live_uris.append(t.arg)
                    st.watched.append(t.arg)
                else:
                    self._warn_unreachable(t.arg, err, files)
            elif t.kind == "serve":
                host, _, port = t.arg.rpartition(":")
                err = _can_bind(host, int(port))
                if err is None:
                    srv = rr.GrpcServerSink(bind_ip=host, port=int(port), server_memory_limit=mem)
                    live.append(srv)
                    st.live_uris.append(srv.uri)
                else:
                    self._warn(
                        f"Rerun server cannot bind {t.arg} ({err}); flying without it"
                        + (f", still recording to {', '.join(f.arg for f in files)}" if files else "")
                    )
            elif t.kind == "spawn":
                url = f"rerun+http://{DEFAULT_HOST}:{t.arg}/proxy"
                err = self._spawn(int(t.arg), spawn_timeout, mem)
                if err is None:
                    live.append(rr.GrpcSink(url))
                    st.live_uris.append(url)
                    st.watched.append(url)
                else:
                    self._warn_unreachable(url, f"spawned viewer did not come up: {err}", files)
        if files:
            st.file = rr.RecordingStream(application_id, recording_id=recording_id)
            sinks = []
            for f in files:
                final = os.fspath(Path(f.arg))
                Path(final).parent.mkdir(parents=True, exist_ok=True)
                tmp = final + ".partial"
                sinks.append(rr.FileSink(tmp, write_footer=footer))
                st.partial.append((tmp, final))
            st.file.set_sinks(*sinks, default_blueprint=bp)
        if live:
            st.live = rr.RecordingStream(application_id, recording_id=recording_id)
            st.live.set_sinks(*live, default_blueprint=bp)
        return st

    def _warn_unreachable(self, url: str, err: str, files) -> None:
        where = f"; still recording to {', '.join(f.arg for f in files)}" if files else ""
        self._warn(f"Rerun viewer at {url} is unreachable ({err}); flying without the live view{where}")

    @staticmethod
    def _spawn(port: int, timeout: float, mem: str) -> str | None:
        """Start a local viewer bound to 127.0.0.1:port (``rr.spawn`` would bind 0.0.0.0 and wait 6 s).

        None when the viewer listens, else the reason. The viewer runs in its own session so it outlives
        the flight; without a display it exits at once and we notice it within ``timeout``.
        """
        import subprocess
        import time

        if _probe(DEFAULT_HOST, port, 0.2) is None:
            return None  # a viewer is already listening there
        exe = rerun_executable()
        if exe is None:
            return "no rerun executable (rerun-sdk's rerun_cli) found"
        try:
            proc = subprocess.Popen(
                [exe, "--port", str(port), "--bind", DEFAULT_HOST, "--memory-limit", mem],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
        except OSError as e:
            return f"cannot start {exe}: {e}"
        deadline = time.monotonic() + timeout
        err = "timeout"
        while time.monotonic() < deadline:
            code = proc.poll()
            if code is not None:
                return f"the viewer exited with code {code} (no display?)"
            err = _probe(DEFAULT_HOST, port, 0.2)
            if err is None:
                # the viewer opens its port before it opens a window: without a display it listens for
                # some 50 ms, then exits. Only a viewer still alive after a grace period counts.
                time.sleep(SPAWN_GRACE)
                code = proc.poll()
                if code is not None:
                    return f"the viewer exited with code {code} (no display?)"
                return None
            time.sleep(0.1)
        proc.kill()  # ours, and useless: do not leave it behind
        proc.wait()
        return err

    def _log_static(self, rr, streams=None) -> None:
        """Static scene and series styles (to ``streams``, default all); also the warm-up of Rerun before
        the loop."""
        geo = self.geometry
        for rec in self._streams.all if streams is None else streams:
            rec.log(self._world, rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
            rec.log(
                f"{self._world}/heli", rr.TransformAxes3D(axis_length=0.4 * geo.rotor_radius), static=True
            )
            log_static_shapes(rec, self._world, geo)
            if self._flap_cols is None and not geo.discs:
                q = shaft_to_body_quat_xyzw(geo.shaft_tilt_forward)
                rec.log(
                    f"{self._world}/heli/main_rotor",
                    rr.Transform3D(translation=geo.hub, quaternion=rr.Quaternion(xyzw=q)),
                    static=True,
                )
            rec.log(
                f"{self._world}/trail",
                rr.LineStrips3D.from_fields(colors=[[255, 220, 0, 255]], radii=[0.05]),
                static=True,
            )
            for path, _, names in self._groups:
                cols = [_PALETTE[i % len(_PALETTE)] for i in range(len(names))]
                rec.log(path, rr.SeriesLines(names=names, colors=cols), static=True)
            for name in self.envelope:
                u = self.schema.units[self.schema.index(name)]
                rec.log(
                    f"{self.root}/telemetry/envelope/{name}",
                    rr.SeriesLines(
                        names=[
                            self._series_name(name, u),
                            self._series_name(f"{name}_min", u),
                            self._series_name(f"{name}_max", u),
                        ],
                        colors=[_PALETTE[0], _BOUND_COLOR, _BOUND_COLOR],
                    ),
                    static=True,
                )
            if self._wall_col >= 0:
                rec.log(
                    f"{self.root}/telemetry/timing/frame_time",
                    rr.SeriesLines(
                        names=[self._series_name("frame_wall", "s"), self._series_name("budget", "s")],
                        colors=[_PALETTE[1], _BOUND_COLOR],
                    ),
                    static=True,
                )
        # build (not send) one column of each kind so that the first batch does not pay lazy imports
        self._scalars_column(np.zeros((2, 2)))
        rr.TimeColumn("sim_time", duration=np.zeros(2))
        rr.TimeColumn("frame", sequence=np.zeros(2, np.int64))
        rr.components.Translation3DBatch(np.zeros((2, 3)))
        rr.components.RotationQuatBatch(np.zeros((2, 4)))
        rr.components.LineStrip3DBatch([np.zeros((2, 3))])

    # ------------------------------------------------------------------ loop side

    def write(self, row: np.ndarray) -> None:
        """Record one frame row (``len(schema)`` float64 values in schema order). Cheap; see module doc."""
        if self._closed:
            raise RuntimeError("RerunSink.write after close()")
        if self._link_events:
            self._link_changed()
        i = self._frame
        self._frame = i + 1
        self._frames_since_close += 1
        if self._tasks:
            for _ in range(min(self._per_write, len(self._tasks))):
                self._tasks.pop()()
        if self._oe_col >= 0 and self.auto_events:  # every frame: a short excursion is not decimated away
            self._envelope_event(row, i)
        if i % self.decimation:
            return
        if self._n == 0 and row.shape != (self._bufs[self._cur].shape[1],):
            width = self._bufs[self._cur].shape[1]
            raise ValueError(f"RerunSink.write: row shape {row.shape}, schema has {width} channels")
        self._append(row, i)

    def write_rows(self, rows: np.ndarray) -> None:
        """Record a block of consecutive frame rows (n, ``len(schema)``): what :meth:`write` of each row in
        turn records (the same decimation, batches and events), with Python work only per kept row (the
        flight loop hands its rows over a block at a time)."""
        if self._closed:
            raise RuntimeError("RerunSink.write_rows after close()")
        if self._link_events:
            self._link_changed()
        rows = np.asarray(rows)
        width = self._bufs[self._cur].shape[1]
        if rows.ndim != 2 or rows.shape[1] != width:
            raise ValueError(f"RerunSink.write_rows: rows of shape {rows.shape}, schema has {width} channels")
        n = rows.shape[0]
        i0 = self._frame
        self._frame = i0 + n
        self._frames_since_close += n
        if self._tasks:
            for _ in range(min(self._per_write * n, len(self._tasks))):
                self._tasks.pop()()
        if self._oe_col >= 0 and self.auto_events and n == 1:  # a paced loop's one row: no arrays
            if rows[0, self._oe_col] != self._oe_state:
                self._envelope_event(rows[0], i0)
        elif self._oe_col >= 0 and self.auto_events and n:
            oe = rows[:, self._oe_col]
            prev = np.empty(n)
            prev[0] = self._oe_state
            prev[1:] = oe[:-1]
            for j in np.nonzero(oe != prev)[0]:  # candidates (NaN ones are skipped inside)
                self._envelope_event(rows[j], i0 + int(j))
        d = self.decimation
        for j in range((-i0) % d, n, d):
            self._append(rows[j], i0 + j)

    def _envelope_event(self, row, i: int) -> None:
        oe = row[self._oe_col]
        if oe != self._oe_state and oe == oe:  # changed, and not NaN
            self._oe_state = oe
            txt = "out of the rotor database envelope (clamped)" if oe > 0.5 else "back inside the envelope"
            self._pending_events.append((float(row[self._t_col]), i, txt, "WARN" if oe > 0.5 else "INFO"))

    def _append(self, row, i: int) -> None:
        """Row ``row`` of frame ``i`` (kept by the decimation) into the open batch; close it when full."""
        k = self._n
        buf = self._bufs[self._cur]
        buf[k] = row
        self._fbufs[self._cur][k] = i
        self._n = k + 1
        t = row[self._t_col]
        if k == 0:
            self._t_batch0 = t
        # a batch of rows spaced dt covers span + dt of sim time
        dt_row = t - self._t_last if self._t_last == self._t_last else 0.0
        self._t_last = t
        if t - self._t_batch0 + dt_row >= self.batch_period - 1e-9 or k + 1 == self._cap:
            self._close_batch()

    def event(self, t: float, text: str, level: str = "INFO") -> None:
        """Log a text event at sim time ``t`` [s] (``level``: DEBUG, INFO, WARN, ERROR). Rare: logs now."""
        self._log_events([(float(t), self._frame - 1 if self._frame else 0, str(text), str(level).upper())])

    def flush_batch(self) -> None:
        """Send everything buffered now (the open batch too). Not needed in the loop; used by close()."""
        if self._n:
            self._close_batch()
        while self._tasks:
            self._tasks.pop()()
        if self._n_trail > 1:  # the partial trail segment
            self._trail_task()()

    # ------------------------------------------------------------------ the live viewers, watched
    def _watch_loop(self) -> None:
        """On its thread: probe every watched viewer each ``watch_period``; a change (lost / back) is
        queued for the loop side (:meth:`_link_changed`), which alone touches the streams."""
        up = dict.fromkeys(self._streams.watched, True)
        while not self._watch_stop.wait(self.watch_period):
            for url in up:
                host, port = _url_host_port(url, "Rerun target")
                now_up = _probe(host, port, min(0.2, self.watch_period)) is None
                if now_up != up[url]:
                    up[url] = now_up
                    self._link_events.append((url, now_up))

    def _link_changed(self) -> None:
        """A watched viewer was lost (report once; its data dropped from now on) or is back (reconnect:
        a new live stream with the static scene and the blueprint)."""
        import rerun as rr

        st = self._streams
        t = self._t_last if self._t_last == self._t_last else 0.0
        while self._link_events:
            url, back = self._link_events.popleft()
            self._lost = getattr(self, "_lost", set())
            if not back:
                self._lost.add(url)
                self.viewer_losses = getattr(self, "viewer_losses", 0) + 1
                self._warn(f"Rerun viewer at {url} lost at t = {t:.2f} s; flying on, the file sinks are "
                           f"unharmed; reconnecting when it listens again")
            else:
                self._lost.discard(url)
                self.viewer_reconnects = getattr(self, "viewer_reconnects", 0) + 1
                self._pending_events.append((math.nan, -1, f"Rerun viewer at {url} reconnected at t = "
                                             f"{t:.2f} s", "INFO"))
            if st.live is not None:
                st.dropped.append(st.live)
                st.live = None
            urls = [u for u in st.watched if u not in self._lost]
            if urls:
                rec = rr.RecordingStream(st.application_id, recording_id=st.recording_id)
                rec.set_sinks(*[rr.GrpcSink(u) for u in urls], default_blueprint=self._bp)
                self._log_static(rr, [rec])
                st.live = rec

    def close(self, timeout: float | None = None) -> None:
        """Send the rest, then close the sinks with bounded waits; rename the files into place."""
        if self._closed:
            return
        self._watch_stop.set()
        self.flush_batch()
        self._log_events([])
        self._closed = True
        if not self._owner:
            return
        st = self._streams
        if st.closed:
            return
        st.closed = True
        tmo = self.close_timeout if timeout is None else float(timeout)
        if st.live is not None:
            try:
                st.live.flush(timeout_sec=min(tmo, 2.0))
            except Exception as e:  # viewer gone or stuck: its data are lost, the file is not
                self._warn(f"Rerun live viewer did not take the last data ({e}); the file sinks are complete")
            _bounded(st.live.disconnect, min(tmo, 2.0))
        for rec in st.dropped:  # streams of a lost viewer: nothing to wait for
            _bounded(rec.disconnect, 0.2)
        if st.file is not None:
            try:
                st.file.flush(timeout_sec=max(tmo, 10.0))
            except Exception as e:
                self._warn(f"Rerun file sink flush failed ({e}); keeping the .partial files")
                return
            _bounded(st.file.disconnect, max(tmo, 10.0))
            for tmp, final in st.partial:
                os.replace(tmp, final)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def live_uris(self) -> list[str]:
        """URIs of the live sinks that were attached (viewers connect to ``serve`` URIs)."""
        return list(self._streams.live_uris)

    @property
    def files(self) -> list[str]:
        return [final for _, final in self._streams.partial]

    # ------------------------------------------------------------------ batch side

    def _close_batch(self) -> None:
        while self._tasks:  # the previous batch is not fully sent yet: catch up (rare)
            self._tasks.pop()()
        n, cur = self._n, self._cur
        batch = _Batch(self._bufs[cur][:n], self._fbufs[cur][:n])
        self._cur = 1 - cur
        self._n = 0
        tasks = [lambda p=p, c=c: self._send_scalars(batch, p, c) for p, c, _ in self._groups]
        tasks += [lambda nm=nm: self._send_envelope(batch, nm) for nm in self.envelope]
        if self._wall_col >= 0:
            tasks.append(lambda: self._send_timing(batch))
        tasks.append(lambda: self._send_transforms(batch))
        if self._flap_cols is not None:
            tasks.append(lambda: self._send_rotor_transform(batch))
        # the trail is drawn from segments: collect this batch's points, send one segment per trail_period
        m = self._n_trail + n
        if m > len(self._trail):
            self._trail = np.concatenate([self._trail, np.empty_like(self._trail)])
        self._trail[self._n_trail : m] = batch.rows[:, self._pos_cols]
        self._n_trail = m
        self._trail_end = (float(batch.rows[-1, self._t_col]), int(batch.frames[-1]))
        if self._trail_end[0] - self._t_trail0 >= self.trail_period - 1e-9:
            tasks.append(self._trail_task())
        if self._pending_events:
            ev, self._pending_events = self._pending_events, []
            t0, f0 = float(batch.rows[0, self._t_col]), int(batch.frames[0])
            ev = [(t0, f0, txt, lv) if f < 0 else (t, f, txt, lv) for t, f, txt, lv in ev]
            tasks.append(lambda: self._log_events(ev))
        tasks.reverse()  # pop() from the end runs them in order
        self._tasks = tasks
        if not self.spread:
            while self._tasks:
                self._tasks.pop()()
            return
        # spread over the frames of one batch period (measured on the last one)
        self._per_write = max(1, math.ceil(len(tasks) / max(1, self._frames_since_close - 1)))
        self._frames_since_close = 0

    def _send(self, path: str, batch: _Batch, components: dict) -> None:
        """One chunk of ``components`` (``{descriptor: Arrow list array, one entry per row of the batch}``)
        at the batch's times to every stream: ``rr.send_columns`` without its per-call validation and
        conversion layers (the arrays here are built in their final Arrow form, tests compare them with
        the archetype path's), on the bindings it calls. A failure warns once, as Rerun's own non-strict
        mode does, and never reaches the loop."""
        tl = batch.timelines(self._t_col)
        for rec in self._streams.all:
            try:
                _bindings().send_arrow_chunk(path, timelines=tl, components=components,
                                             recording=rec.to_native())
            except Exception as e:  # noqa: BLE001 - telemetry must never stop the flight
                if not self._send_failed:
                    self._send_failed = True
                    self._warn(f"Rerun: sending {path} failed ({type(e).__name__}: {e}); later failures of "
                               f"this sink are not reported")

    def _offsets(self, n: int, k: int):
        """The int32 Arrow offsets ``0, k, 2k, .. nk`` (n lists of k values), made once per shape."""
        key = (n, k)
        off = self._offset_arrays.get(key)
        if off is None:
            import pyarrow as pa

            off = np.arange(0, (n + 1) * k, k, dtype=np.int32)
            off = self._offset_arrays[key] = pa.array(off, pa.int32())
        return off

    def _scalars_column(self, y: np.ndarray) -> dict:
        """A ``Scalars:scalars`` column of ``y`` (n rows x k series) built directly in Arrow: the array of
        ``rr.Scalars.columns(scalars=y).partition([k] * n)`` (a list of k float64 per row)."""
        import pyarrow as pa

        if self._desc is None:
            import rerun as rr

            self._desc = rr.Scalars.descriptor_scalars()
        n, k = y.shape
        # always a fresh copy (see _Batch.timelines): the buffer rows are reused
        values = pa.array(np.array(y, dtype=np.float64, order="C").reshape(-1), type=pa.float64())
        return {self._desc: pa.ListArray.from_arrays(self._offsets(n, k), values)}

    def _fixed_column(self, which: str, v: np.ndarray):
        """The Arrow column of ``rr.ComponentColumn(descriptor, Batch(v))`` for a Transform3D component of
        fixed-size float32 vectors ``v`` (n x 3 translations or n x 4 quaternions xyzw): one vector per row
        (unit-length lists), the item type as Rerun's own batch makes it."""
        import pyarrow as pa

        t = self._fixed_types.get(which)
        if t is None:
            import rerun as rr

            c = rr.components
            cls = c.Translation3DBatch if which == "translation" else c.RotationQuatBatch
            t = self._fixed_types[which] = cls(np.zeros((1, v.shape[1]))).as_arrow_array().type
        n = v.shape[0]
        items = pa.FixedSizeListArray.from_arrays(
            pa.array(np.ascontiguousarray(v, dtype=np.float32).reshape(-1), pa.float32()), type=t)
        return pa.ListArray.from_arrays(self._offsets(n, 1), items)

    def _transform_columns(self, pos: np.ndarray, quat: np.ndarray) -> dict:
        if self._tf_desc is None:
            import rerun as rr

            self._tf_desc = (rr.Transform3D.descriptor_translation(), rr.Transform3D.descriptor_quaternion())
        return {self._tf_desc[0]: self._fixed_column("translation", pos),
                self._tf_desc[1]: self._fixed_column("quaternion", quat)}

    def _send_scalars(self, batch: _Batch, path: str, cols: np.ndarray) -> None:
        self._send(path, batch, self._scalars_column(batch.rows[:, cols]))

    def _send_envelope(self, batch: _Batch, name: str) -> None:
        lo, hi = self.envelope[name]
        v = batch.rows[:, self.schema.index(name)]
        y = np.column_stack([v, np.full_like(v, lo), np.full_like(v, hi)])
        self._send(f"{self.root}/telemetry/envelope/{name}", batch, self._scalars_column(y))

    def _send_timing(self, batch: _Batch) -> None:
        v = batch.rows[:, self._wall_col]
        y = np.column_stack([v, np.full_like(v, self.frame_budget)])
        self._send(f"{self.root}/telemetry/timing/frame_time", batch, self._scalars_column(y))

    def _send_transforms(self, batch: _Batch) -> None:
        rows = batch.rows
        self._send(f"{self._world}/heli", batch,
                   self._transform_columns(rows[:, self._pos_cols], rows[:, self._quat_cols]))

    def _send_rotor_transform(self, batch: _Batch) -> None:
        rows, geo = batch.rows, self.geometry
        q = rotor_quat_xyzw(rows[:, self._flap_cols[0]], rows[:, self._flap_cols[1]], geo.shaft_tilt_forward)
        hub = np.broadcast_to(np.asarray(geo.hub, float), (len(rows), 3))
        self._send(f"{self._world}/heli/main_rotor", batch, self._transform_columns(hub, q))

    def _trail_task(self):
        """Take the points collected since the last segment; the task sends them as one segment."""
        seg = self._trail[: self._n_trail].copy()
        t_end, f_end = self._trail_end
        self._trail[0] = seg[-1]  # the next segment starts where this one ends
        self._n_trail = 1
        self._t_trail0 = t_end
        return lambda: self._send_trail(seg, t_end, f_end)

    def _send_trail(self, pts: np.ndarray, t: float, frame: int) -> None:
        import rerun as rr

        if len(pts) < 2:
            return
        idx = [
            rr.TimeColumn("sim_time", duration=np.array([t])),
            rr.TimeColumn("frame", sequence=np.array([frame], np.int64)),
        ]
        col = [rr.ComponentColumn(rr.LineStrips3D.descriptor_strips(), rr.components.LineStrip3DBatch([pts]))]
        for rec in self._streams.all:
            rec.send_columns(f"{self._world}/trail", indexes=idx, columns=col)

    def _log_events(self, events) -> None:
        import rerun as rr

        if not events and not self._pending_events:
            return
        if not events:  # at close: pending ones (e.g. warnings after the last batch)
            last_t = self._t_last if self._t_last == self._t_last else 0.0
            events = [(last_t if f < 0 else t, max(f, 0), txt, lv) for t, f, txt, lv in self._pending_events]
            self._pending_events = []
        for t, f, txt, lv in events:
            for rec in self._streams.all:
                rec.set_time("sim_time", duration=t)
                rec.set_time("frame", sequence=f)
                rec.log(f"{self.root}/events", rr.TextLog(txt, level=lv))


def _bindings():
    """Rerun's native module (what ``rr.send_columns`` calls)."""
    import rerun_bindings

    return rerun_bindings


def _bounded(fn, timeout: float) -> None:
    """Run ``fn`` in a daemon thread and wait at most ``timeout`` s (Rerun's disconnect can wait 5 s)."""
    th = threading.Thread(target=fn, daemon=True)
    th.start()
    th.join(timeout)


# ---------------------------------------------------------------------------------------------- comparing


def write_recording(
    path: str | os.PathLike,
    schema: FrameSchema,
    rows: np.ndarray,
    *,
    events: Sequence[tuple[float, str, str]] = (),
    **sink_kwargs,
) -> str:
    """Write a finished flight (rows of shape (n_frames, len(schema))) to ``path`` (.rrd) offline.

    ``events``: (t [s], text, level) logged at their times. Same content as a live sink would record.
    """
    rows = np.asarray(rows, float)
    if rows.ndim != 2 or rows.shape[1] != len(schema):
        raise ValueError(f"write_recording: rows shape {rows.shape}, schema has {len(schema)} channels")
    sink = RerunSink(schema, os.fspath(path), **sink_kwargs)
    for t, text, level in events:
        sink.event(t, text, level)
    for row in rows:
        sink.write(row)
    sink.close()
    return sink.files[0]


def compare_recording(
    path: str | os.PathLike,
    runs: Mapping[str, tuple[FrameSchema, np.ndarray]],
    *,
    recording_id: str | None = None,
    decimation: int = 4,
    envelope: Mapping[str, tuple[float, float]] | None = None,
    **sink_kwargs,
) -> list[str]:
    """Write several flights of the same scenario into one ``.rrd``, one entity root each (``/<name>``).

    ``runs``: ``{name: (schema, rows)}`` with ``rows`` of shape (n_frames, len(schema)), e.g.
    ``{"rom": (...), "full": (...)}``. The stored blueprint (:func:`compare_blueprint`) overlays the same
    panel of every run and shows all aircraft in one 3-D view. Returns the roots written.
    """
    if not runs:
        raise ValueError("compare_recording: no runs given")
    roots = {}
    for name in runs:
        if not name or not all(ch.isalnum() or ch in "_-" for ch in name):
            raise ValueError(
                f"compare_recording: run name {name!r} must be alphanumeric (it becomes /{name})"
            )
        roots[name] = f"/{name}"
    import rerun as rr

    bp = compare_blueprint({n: (s, roots[n]) for n, (s, _) in runs.items()}, envelope)
    first = None
    sinks = []
    for name, (schema, rows) in runs.items():
        rows = np.asarray(rows, float)
        if rows.ndim != 2 or rows.shape[1] != len(schema):
            raise ValueError(
                f"compare_recording: run {name!r} rows shape {rows.shape}, schema has {len(schema)} channels"
            )
        if first is None:
            sink = RerunSink(
                schema,
                os.fspath(path),
                recording_id=recording_id,
                root=roots[name],
                label=name,
                blueprint=bp,
                decimation=decimation,
                envelope=envelope,
                **sink_kwargs,
            )
            first = sink
            for rec in sink._streams.all:  # the shared 3-D view has origin "/": NED there too
                rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
        else:
            sink = RerunSink(
                schema,
                share=first,
                root=roots[name],
                label=name,
                decimation=decimation,
                envelope=envelope,
                **sink_kwargs,
            )
        for row in rows:
            sink.write(row)
        sink.flush_batch()
        sinks.append(sink)
    for s in reversed(sinks):  # the owner last
        s.close()
    return list(roots.values())


# ---------------------------------------------------------------------------------------------- CLI


def add_rerun_arguments(parser) -> None:
    """Add ``--rerun TARGET[,TARGET...]``, ``--rerun-decimation`` and ``--rerun-batch`` to a verb's parser."""
    parser.add_argument(
        "--rerun",
        metavar="TARGET",
        default=None,
        help="telemetry to Rerun: spawn[=PORT] | connect[=URL] | serve[=HOST:PORT] (default 127.0.0.1:9876) "
        "| FILE.rrd; several separated by commas (e.g. out.rrd,connect)",
    )
    parser.add_argument(
        "--rerun-decimation", type=int, default=4, metavar="N", help="log every N-th frame (default 4)"
    )
    parser.add_argument(
        "--rerun-batch", type=float, default=0.1, metavar="S", help="sim seconds per batch sent (default 0.1)"
    )


def sink_from_args(args, schema: FrameSchema, **kwargs) -> RerunSink | None:
    """The sink asked for by :func:`add_rerun_arguments` options, or None without ``--rerun``."""
    if not getattr(args, "rerun", None):
        return None
    return RerunSink(
        schema,
        args.rerun,
        decimation=args.rerun_decimation,
        batch_period=args.rerun_batch,
        **kwargs,
    )
