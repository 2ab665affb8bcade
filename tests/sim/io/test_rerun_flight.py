"""Rerun telemetry of REAL flights, read back with Rerun's own reader.

A short flight of the helicopter (hover at 100 m, trimmed, a collective step of +0.05 at 0.2 s, pilot model
off, full aeroelastic rotor) is flown through :class:`sim.loop.Flight` with :class:`RerunSink` objects in
``flight.sinks``, the way ``helisim fly --rerun`` does. Checked from the ``.rrd`` files with
``rerun.chunk.RrdReader`` (no extras):

- every entity of :func:`entity_table` is there (with the real rotor's state channels), the blueprint is
  stored, and the logged altitude (and attitude, collective, time stamps) equal the simulator's own record
  (``history.npz``) at the same frames after decimation, bit for bit;
- a tee of a file with an unreachable viewer (``connect=rerun+http://127.0.0.1:<closed>/proxy``) warns
  once, does not block or crash the flight, and the file gets exactly what the file-only sink got;
- two flights of the same scenario in one recording under two roots (``compare_recording``); the ROM does
  not exist yet, so the two runs are full-rotor flights at 200 Hz and 100 Hz frames (a time-step study).

Each flight costs a vehicle trim (15-20 s on the shared 2-core machine) plus ~1 s of flying.
"""

from __future__ import annotations

import math
import socket
import time
import warnings

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from sim.io.record import read_npz
from sim.io.telemetry import RerunSink, compare_recording, entity_table
from sim.loop import Flight
from sim.scenario import load_scenario

pytestmark = pytest.mark.slow

DURATION_S = 1.5
DECIMATION = 4

SCENARIO = """\
name = "collective_step"
description = "Hover at 100 m in trim, collective step +0.05 at 0.2 s, no pilot model (Rerun flight test)."
expected = "Climbs after the step."
duration_s = 1.5
dt_s = 0.005

[initial]
speed_kn = 0.0
altitude_m = 100.0

[[inputs]]
channel = "collective"
kind = "step"
start_s = 0.2
amplitude = 0.05

[outputs]
formats = ["npz"]
decimation = 1
"""


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _store(path):
    return RrdReader(str(path)).stream().collect()


def _entities(store) -> set[str]:
    return {c.entity_path for c in store.stream().to_chunks()}


def _temporal(store, entity: str, component: str = "Scalars:scalars"):
    """(sim_time [ns], frame, values) of an entity's temporal rows, sorted by frame."""
    ts, fs, vs = [], [], []
    for c in store.stream().to_chunks():
        if c.entity_path != entity:
            continue
        b = c.to_record_batch()
        if "sim_time" not in b.schema.names or component not in b.schema.names:
            continue
        ts += b.column("sim_time").cast(pa.int64()).to_pylist()
        fs += b.column("frame").to_pylist()
        vs += b.column(component).to_pylist()
    order = np.argsort(fs, kind="stable")
    return np.asarray(ts)[order], np.asarray(fs)[order], [vs[i] for i in order]


def _texts(store) -> list[str]:
    _, _, vals = _temporal(store, "/sim/events", "TextLog:text")
    out = []
    for v in vals:
        out += v if isinstance(v, list) else [v]
    return out


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    path = tmp_path_factory.mktemp("scenario") / "collective_step.toml"
    path.write_text(SCENARIO)
    return load_scenario(path)


@pytest.fixture(scope="module")
def flown(scenario, tmp_path_factory):
    """One real flight with two Rerun sinks: a file, and a file teed with an unreachable viewer."""
    d = tmp_path_factory.mktemp("rerun_flight")
    flight = Flight(scenario, rotor="full")
    url = f"rerun+http://127.0.0.1:{_closed_port()}/proxy"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plain = RerunSink(flight.schema, str(d / "flight.rrd"), recording_id="flight", decimation=DECIMATION)
        t0 = time.monotonic()
        tee = RerunSink(
            flight.schema,
            targets=[str(d / "tee.rrd"), f"connect={url}"],
            recording_id="flight",
            decimation=DECIMATION,
        )
        t_tee = time.monotonic() - t0
        flight.sinks += [plain, tee]
        t0 = time.monotonic()
        result = flight.run(out_dir=d / "run")
        t_run = time.monotonic() - t0
    return dict(
        dir=d,
        flight=flight,
        result=result,
        plain=plain,
        tee=tee,
        url=url,
        caught=caught,
        t_tee=t_tee,
        t_run=t_run,
        record=read_npz(d / "run" / "history.npz"),
    )


def test_real_flight_recording_has_every_entity_and_the_blueprint(flown):
    path, schema = flown["dir"] / "flight.rrd", flown["flight"].schema
    assert path.exists() and not (flown["dir"] / "flight.rrd.partial").exists()
    reader = RrdReader(str(path))
    assert [r.recording_id for r in reader.recordings()] == ["flight"]
    assert len(reader.blueprints()) == 1  # the default blueprint is stored in the recording
    have = _entities(_store(path))
    want = {p for p, _ in entity_table(schema, "/sim")}
    assert want <= have, sorted(want - have)
    # the real aeroelastic rotor's states are there, not just the vehicle channels
    rotor_entities = {p for p in have if p.startswith("/sim/telemetry/rotor/")}
    assert len(rotor_entities) >= 2, rotor_entities
    assert {"/sim/world/heli", "/sim/world/heli/main_rotor", "/sim/world/trail", "/sim/events"} <= have


def test_logged_altitude_equals_the_sims_own_record(flown):
    store, rec, res = _store(flown["dir"] / "flight.rrd"), flown["record"], flown["result"]
    n = len(rec)
    assert n == res.n_rows == int(round(DURATION_S / 0.005)) + 1 and res.summary["status"] == "completed"
    ts, frames, vals = _temporal(store, "/sim/telemetry/flight/altitude")
    kept = np.arange(0, n, DECIMATION)
    np.testing.assert_array_equal(frames, kept)  # frame k of the .rrd is row k of the record
    np.testing.assert_array_equal(ts, np.round(rec["t"][kept] * 1e9).astype(np.int64))
    alt = np.array([v[0] for v in vals])
    np.testing.assert_array_equal(alt, rec["alt"][kept])  # float64 both ways: bit-identical
    # a real flight: it climbs after the collective step (so equality is not a constant matched)
    assert alt[-1] - alt[0] > 0.5 and np.ptp(alt[: int(0.2 / 0.005) // DECIMATION]) < 1e-6
    # more than one channel per entity: the inceptors and the attitude are the record's too
    _, f2, inc = _temporal(store, "/sim/telemetry/controls/inceptors")
    np.testing.assert_array_equal(f2, kept)
    np.testing.assert_array_equal(
        np.array(inc),
        np.column_stack([rec[c][kept] for c in ("stick_lat", "stick_lon", "collective", "pedal")]),
    )
    _, _, att = _temporal(store, "/sim/telemetry/kinematics/attitude")
    np.testing.assert_array_equal(
        np.array(att), np.column_stack([rec[c][kept] for c in ("phi", "theta", "psi")])
    )
    # the 3-D helicopter follows the flown position (NED, z down)
    _, ft, tr = _temporal(store, "/sim/world/heli", "Transform3D:translation")
    np.testing.assert_array_equal(ft, kept)
    np.testing.assert_allclose(
        np.array(tr).reshape(len(ft), 3),
        np.column_stack([rec[c][kept] for c in ("x_n", "y_e", "z_d")]),
        rtol=0,
        atol=1e-5,
    )


def test_unreachable_viewer_neither_blocks_nor_crashes_the_flight(flown):
    res, tee, url = flown["result"], flown["tee"], flown["url"]
    ours = [w for w in flown["caught"] if "unreachable" in str(w.message)]
    assert len(ours) == 1 and url in str(ours[0].message)  # warned once
    assert tee.warnings == [str(ours[0].message)] and flown["plain"].warnings == []
    assert tee.live_uris == [] and tee.files == [str(flown["dir"] / "tee.rrd")]
    assert flown["t_tee"] < 2.0  # the reachability probe is bounded (Rerun alone waits 5 s + 5 s)
    # the flight completed, no sink error, and its own timing shows no stall
    assert res.summary["status"] == "completed"
    assert not [e for e in res.events if "sink error" in e["event"]], res.events
    assert np.max(res.channel("frame_wall")) < 1.0
    assert flown["t_run"] < res.summary["wall_time_s"] + 6.0  # close() bounded
    # the teed file got everything the file-only sink got
    a, b = _store(flown["dir"] / "flight.rrd"), _store(flown["dir"] / "tee.rrd")
    assert _entities(a) == _entities(b)
    for ent in ("/sim/telemetry/flight/altitude", "/sim/telemetry/kinematics/rates"):
        ta, fa, va = _temporal(a, ent)
        tb, fb, vb = _temporal(b, ent)
        np.testing.assert_array_equal(fa, fb)
        np.testing.assert_array_equal(ta, tb)
        assert va == vb
    assert any("unreachable" in t for t in _texts(b)) and not any("unreachable" in t for t in _texts(a))


def test_two_flights_in_one_recording_under_two_roots(scenario, flown, tmp_path):
    """Comparing runs: the same scenario flown twice, 200 Hz and 100 Hz frames."""
    fine = flown["result"]
    coarse = Flight(scenario, rotor="full", dt=0.01).run()
    assert coarse.summary["status"] == "completed"
    path = tmp_path / "compare.rrd"
    runs = {"dt5ms": (fine.schema, fine.data), "dt10ms": (coarse.schema, coarse.data)}
    roots = compare_recording(path, runs, recording_id="cmp", decimation=2)
    assert roots == ["/dt5ms", "/dt10ms"]
    store = _store(path)
    have = _entities(store)
    for (schema, rows), root in zip(runs.values(), roots, strict=True):
        assert {p for p, _ in entity_table(schema, root)} <= have
        ts, frames, vals = _temporal(store, f"{root}/telemetry/flight/altitude")
        np.testing.assert_array_equal([v[0] for v in vals], rows[::2, schema.index("alt")])
        np.testing.assert_array_equal(ts, np.round(rows[::2, 0] * 1e9).astype(np.int64))
    assert [r.recording_id for r in RrdReader(str(path)).recordings()] == ["cmp"]
    assert len(RrdReader(str(path)).blueprints()) == 1
    # same physics at two frame rates: the climbs agree to a few centimetres at the common times
    t_f, t_c = fine.channel("t"), coarse.channel("t")
    common = np.isin(np.round(t_f, 9), np.round(t_c, 9))
    d_alt = fine.channel("alt")[common] - coarse.channel("alt")[np.isin(np.round(t_c, 9), np.round(t_f, 9))]
    assert np.max(np.abs(d_alt)) < 0.05 and math.isfinite(d_alt[-1])


def test_twin_rotor_flight_draws_both_discs_and_plots_each_rotor(tmp_path):
    """The side-by-side UAV (two ROM rotors, one clockwise) flown with a Rerun file sink: one disc per rotor
    at its hub (entity_table with the aircraft's geometry), the right rotor's loads in panels of its own,
    and the logged altitude the record's."""
    from sim.io.rerun_geometry import geometry_from_aircraft
    from sim.scenario import scenarios_dir

    sc = load_scenario(scenarios_dir() / "side_by_side_doublets.toml")
    flight = Flight(sc, rotor="rom", duration=1.6)
    geo = geometry_from_aircraft(flight.cfg)
    assert [d.name for d in geo.discs] == ["left", "right"]
    assert geo.discs[0].hub[1] == pytest.approx(-0.645) and geo.discs[1].hub[1] == pytest.approx(0.645)
    sink = RerunSink(flight.schema, str(tmp_path / "uav.rrd"), recording_id="uav", decimation=DECIMATION,
                     geometry=geo)
    flight.sinks.append(sink)
    res = flight.run()
    assert res.summary["status"] == "completed"
    store = _store(tmp_path / "uav.rrd")
    have = _entities(store)
    want = {p for p, _ in entity_table(flight.schema, "/sim", geometry=geo)}
    assert want <= have, sorted(want - have)
    assert {"/sim/world/heli/rotors/left/disc", "/sim/world/heli/rotors/right/ring"} <= have
    assert "/sim/world/heli/main_rotor" not in have
    assert any(p.startswith("/sim/telemetry/rotor/right_hub_loads") for p in have), sorted(have)
    _, frames, vals = _temporal(store, "/sim/telemetry/flight/altitude")
    kept = np.arange(0, res.n_rows, DECIMATION)
    np.testing.assert_array_equal(frames, kept)
    np.testing.assert_array_equal(np.array([v[0] for v in vals]), res.channel("alt")[kept])
