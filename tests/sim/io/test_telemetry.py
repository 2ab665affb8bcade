"""Rerun telemetry sink: write a synthetic flight, read it back with Rerun's own reader.

The flight is an analytic climbing turn with flapping and inflow extras, built through the FrameSchema
(the real-flight test is added with the loop). Reading uses ``rerun.chunk.RrdReader`` (no extras needed).
"""

from __future__ import annotations

import math
import socket
import time
import warnings
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rerun.chunk import RrdReader

from sim.conventions import quat_to_dcm
from sim.io.frame import Channel, vehicle_schema
from sim.io.rerun_geometry import (
    quat_mul_xyzw,
    rotor_quat_xyzw,
    shaft_to_body_quat_xyzw,
    tpp_normal_shaft,
    tpp_quat_xyzw,
)
from sim.io.telemetry import (
    RerunSink,
    Target,
    add_rerun_arguments,
    compare_recording,
    entity_table,
    parse_target,
    parse_targets,
    rerun_executable,
    sink_from_args,
    write_recording,
)

DT = 0.005  # 200 Hz
EXTRAS = (
    Channel("beta0", "rad", "coning"),
    Channel("beta1c", "rad", "longitudinal flapping"),
    Channel("beta1s", "rad", "lateral flapping"),
    Channel("lambda0", "-", "uniform inflow"),
    Channel("x_rom0", "-", "ROM state 0"),
)
SCHEMA = vehicle_schema().extended(EXTRAS)


def flight_rows(schema, seconds: float = 2.0, climb: float = 2.0, alt0: float = 100.0) -> np.ndarray:
    """Rows of a climbing turn at 30 m/s (radius 200 m), out of the envelope between 1.0 and 1.5 s."""
    n = int(round(seconds / DT))
    rows = np.zeros((n, len(schema)))
    t = np.arange(n) * DT
    ix = schema.index
    om, rad, v = 0.15, 200.0, 30.0
    psi = om * t
    rows[:, ix("t")] = t
    rows[:, ix("x_n")] = rad * np.sin(psi)
    rows[:, ix("y_e")] = rad * (1.0 - np.cos(psi))
    rows[:, ix("z_d")] = -climb * t
    rows[:, ix("alt")] = alt0 + climb * t
    rows[:, ix("q0")] = np.cos(psi / 2)
    rows[:, ix("q3")] = np.sin(psi / 2)
    rows[:, ix("psi")] = psi
    rows[:, ix("u")] = v
    rows[:, ix("airspeed")] = v
    rows[:, ix("vn")] = v * np.cos(psi)
    rows[:, ix("ve")] = v * np.sin(psi)
    rows[:, ix("vd")] = -climb
    rows[:, ix("theta0")] = math.radians(8.0) + 0.01 * np.sin(2 * t)
    rows[:, ix("hub_Z")] = -2200 * 9.81
    rows[:, ix("mu_x")] = v / 218.0
    rows[:, ix("out_of_envelope")] = ((t >= 1.0) & (t < 1.5)).astype(float)
    rows[:, ix("frame_wall")] = 1e-3 + 1e-4 * np.sin(t)
    if "beta1c" in schema.names:
        rows[:, ix("beta1c")] = 0.03 * np.sin(3 * t)
        rows[:, ix("beta1s")] = -0.02
        rows[:, ix("lambda0")] = 0.05
    return rows


def read_store(path):
    return RrdReader(str(path)).stream().collect()


def temporal(store, entity: str, component: str):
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


def blueprint_views(path) -> list[dict]:
    """Views of the blueprint stored in an .rrd: class, origin, name and contents queries."""
    r = RrdReader(str(path))
    (bp,) = r.blueprints()
    chunks = list(r.stream(store=bp).collect().stream().to_chunks())
    views: dict[str, dict] = {}
    for c in chunks:
        parts = c.entity_path.split("/")
        if len(parts) < 3 or parts[1] != "view":
            continue
        v = views.setdefault(parts[2], {})
        b = c.to_record_batch()
        for k in b.schema.names:
            if ":" in k:
                val = b.column(k).to_pylist()[0]
                v[k.split(":", 1)[1]] = val[0] if isinstance(val, list) and len(val) == 1 else val
    return list(views.values())


def entities(store) -> set[str]:
    return {c.entity_path for c in store.stream().to_chunks()}


def closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def fly(sink, rows):
    for row in rows:
        sink.write(row)


# ------------------------------------------------------------------------------------------ round trip


@pytest.fixture(scope="module")
def flight_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("rerun") / "flight.rrd"
    rows = flight_rows(SCHEMA)
    sink = RerunSink(SCHEMA, str(path), recording_id="test-flight", envelope={"mu_x": (0.0, 0.35)})
    sink.event(0.0, "phase: climbing turn", "INFO")
    fly(sink, rows)
    sink.event(rows[-1, 0], "phase: end", "INFO")
    sink.close()
    return path, rows, sink


def test_file_is_in_place_and_has_recording_and_blueprint(flight_file):
    path, _, _ = flight_file
    assert path.exists() and not Path(str(path) + ".partial").exists()
    recs = RrdReader(str(path)).recordings()
    assert [r.recording_id for r in recs] == ["test-flight"]
    assert recs[0].application_id == "helisim"
    assert len(RrdReader(str(path)).blueprints()) == 1
    RrdReader(str(path)).store()  # the lazy store needs the footer: the file was closed properly


def test_default_blueprint_lays_out_every_panel(flight_file):
    path, _, _ = flight_file
    views = blueprint_views(path)
    by_origin = {v["space_origin"]: v for v in views}
    assert by_origin["/sim/world"]["class_identifier"] == "3D"
    assert by_origin["/sim/events"]["class_identifier"] == "TextLog"
    series = {p for p, _ in entity_table(SCHEMA, "/sim", {"mu_x": (0.0, 0.35)}) if "/telemetry/" in p}
    ts = {v["space_origin"] for v in views if v["class_identifier"] == "TimeSeries"}
    assert ts == series


def test_every_documented_entity_is_in_the_recording(flight_file):
    path, _, _ = flight_file
    have = entities(read_store(path))
    want = {p for p, _ in entity_table(SCHEMA, "/sim", {"mu_x": (0.0, 0.35)})}
    assert want <= have, sorted(want - have)
    assert "/sim/telemetry/rotor/flapping" in have and "/sim/telemetry/rotor/inflow" in have


def test_altitude_equals_the_rows_at_the_same_times_after_decimation(flight_file):
    path, rows, sink = flight_file
    t_ns, frames, vals = temporal(read_store(path), "/sim/telemetry/flight/altitude", "Scalars:scalars")
    kept = rows[:: sink.decimation]
    assert list(frames) == list(range(0, len(rows), sink.decimation))
    np.testing.assert_allclose(t_ns, kept[:, 0] * 1e9, atol=1.0)
    alt = np.array([v[0] for v in vals])
    np.testing.assert_array_equal(alt, kept[:, SCHEMA.index("alt")])


def test_burst_sending_records_the_same_data(flight_file, tmp_path):
    path, rows, _ = flight_file
    other = tmp_path / "burst.rrd"
    sink = RerunSink(SCHEMA, str(other), spread=False, envelope={"mu_x": (0.0, 0.35)})
    fly(sink, rows)
    sink.close()
    for entity in ("/sim/telemetry/flight/altitude", "/sim/telemetry/hub/forces"):
        a = temporal(read_store(path), entity, "Scalars:scalars")
        b = temporal(read_store(other), entity, "Scalars:scalars")
        assert list(a[1]) == list(b[1]) and a[2] == b[2]


def test_rows_in_blocks_record_the_same_data(flight_file, tmp_path):
    """write_rows (the flight loop's blocks of rows, of any length) records what write of each row does:
    the same decimated rows under the same frame numbers, the same events."""
    path, rows, _ = flight_file
    other = tmp_path / "blocks.rrd"
    sink = RerunSink(SCHEMA, str(other), recording_id="test-flight", envelope={"mu_x": (0.0, 0.35)})
    sink.event(0.0, "phase: climbing turn", "INFO")
    cuts = np.unique(np.r_[0, np.random.default_rng(7).integers(0, len(rows), 40), 1, 2, 3, len(rows)])
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        sink.write_rows(rows[a:b])
    sink.write_rows(rows[:0])
    sink.event(rows[-1, 0], "phase: end", "INFO")
    sink.close()
    for entity in ("/sim/telemetry/flight/altitude", "/sim/telemetry/hub/forces", "/sim/events"):
        comp = "TextLog:text" if entity == "/sim/events" else "Scalars:scalars"
        a = temporal(read_store(path), entity, comp)
        b = temporal(read_store(other), entity, comp)
        assert list(a[1]) == list(b[1]) and a[2] == b[2] and list(a[0]) == list(b[0])
    bad = RerunSink(SCHEMA, str(tmp_path / "bad.rrd"))
    with pytest.raises(ValueError, match="rows of shape"):
        bad.write_rows(rows[:3, :5])
    bad.close()


def test_direct_arrow_columns_are_those_of_rerun_s_own_path(tmp_path):
    """The sink builds its columns in Arrow and sends them with Rerun's native call: the time, scalar and
    transform columns equal (values and types) what ``rr.TimeColumn``, ``rr.Scalars.columns`` and
    ``rr.ComponentColumn`` of Rerun's own batches give for the same rows."""
    import rerun as rr

    from sim.io.telemetry import _Batch

    sink = RerunSink(SCHEMA, str(tmp_path / "cols.rrd"))
    rows = flight_rows(SCHEMA, seconds=0.05)[::4]
    n = len(rows)
    batch = _Batch(rows, np.arange(n, dtype=np.int64) * 4)
    tl = batch.timelines(sink._t_col)
    for ref in (rr.TimeColumn("sim_time", duration=rows[:, sink._t_col].copy()),
                rr.TimeColumn("frame", sequence=batch.frames.copy())):
        a, b = tl[ref.timeline_name()], ref.as_arrow_array()
        assert a.type == b.type and a.equals(b)
    cols = sink._groups[2][1]  # hub forces
    (col,) = rr.Scalars.columns(scalars=rows[:, cols]).partition([len(cols)] * n)
    mine = sink._scalars_column(rows[:, cols])[col.component_descriptor()]
    assert mine.type == col.as_arrow_array().type and mine.equals(col.as_arrow_array())
    pos, quat = rows[:, sink._pos_cols], rows[:, sink._quat_cols]
    mine = sink._transform_columns(pos, quat)
    for desc, ref in ((rr.Transform3D.descriptor_translation(), rr.components.Translation3DBatch(pos)),
                      (rr.Transform3D.descriptor_quaternion(), rr.components.RotationQuatBatch(quat))):
        b = rr.ComponentColumn(desc, ref).as_arrow_array()
        assert mine[desc].type == b.type and mine[desc].equals(b)
    sink.close()


def test_vector_series_keep_si_values_and_order(flight_file):
    path, rows, sink = flight_file
    store = read_store(path)
    kept = rows[:: sink.decimation]
    _, _, vals = temporal(store, "/sim/telemetry/controls/blade_pitch", "Scalars:scalars")
    cols = [SCHEMA.index(c) for c in ("theta0", "theta1s", "theta1c", "theta0_tail")]
    np.testing.assert_array_equal(np.array(vals), kept[:, cols])  # radians, as in the frame record
    _, _, env = temporal(store, "/sim/telemetry/envelope/mu_x", "Scalars:scalars")
    env = np.array(env)
    np.testing.assert_array_equal(env[:, 0], kept[:, SCHEMA.index("mu_x")])
    assert np.all(env[:, 1] == 0.0) and np.all(env[:, 2] == 0.35)
    _, _, timing = temporal(store, "/sim/telemetry/timing/frame_time", "Scalars:scalars")
    assert np.all(np.array(timing)[:, 1] == sink.frame_budget)


def test_series_names_carry_units(flight_file):
    path, _, _ = flight_file
    for c in read_store(path).stream().to_chunks():
        if c.entity_path == "/sim/telemetry/hub/forces":
            b = c.to_record_batch()
            if "SeriesLines:names" in b.schema.names:
                assert b.column("SeriesLines:names").to_pylist()[0] == ["hub_X [N]", "hub_Y [N]", "hub_Z [N]"]
                return
    pytest.fail("no SeriesLines on /sim/telemetry/hub/forces")


def test_vehicle_transform_and_rotor_tilt(flight_file):
    path, rows, sink = flight_file
    store = read_store(path)
    kept = rows[:: sink.decimation]
    _, _, tr = temporal(store, "/sim/world/heli", "Transform3D:translation")
    _, _, q = temporal(store, "/sim/world/heli", "Transform3D:quaternion")
    pos = np.array([v[0] for v in tr])
    np.testing.assert_allclose(
        pos, kept[:, [SCHEMA.index(c) for c in ("x_n", "y_e", "z_d")]], rtol=1e-6, atol=1e-4
    )
    quat = np.array([v[0] for v in q])
    np.testing.assert_allclose(quat, kept[:, [SCHEMA.index(c) for c in ("q1", "q2", "q3", "q0")]], atol=1e-6)
    _, _, qr = temporal(store, "/sim/world/heli/main_rotor", "Transform3D:quaternion")
    qr = np.array([v[0] for v in qr])
    want = rotor_quat_xyzw(
        kept[:, SCHEMA.index("beta1c")], kept[:, SCHEMA.index("beta1s")], sink.geometry.shaft_tilt_forward
    )
    np.testing.assert_allclose(qr, want, atol=1e-6)


def test_trail_segments_cover_the_trajectory(flight_file):
    path, rows, sink = flight_file
    _, _, strips = temporal(read_store(path), "/sim/world/trail", "LineStrips3D:strips")
    pts = np.concatenate([np.array(s[0]) for s in strips])
    kept = rows[:: sink.decimation][:, [SCHEMA.index(c) for c in ("x_n", "y_e", "z_d")]]
    # every recorded position is on the trail (segments share their joining point)
    uniq = np.unique(np.round(pts, 3), axis=0)
    assert len(uniq) == len(kept)
    np.testing.assert_allclose(np.sort(uniq[:, 0]), np.sort(kept[:, 0]), atol=1e-3)


def test_events_and_envelope_transitions_are_logged(flight_file):
    path, _, _ = flight_file
    t_ns, _, texts = temporal(read_store(path), "/sim/events", "TextLog:text")
    texts = [t[0] if isinstance(t, list) else t for t in texts]
    assert "phase: climbing turn" in texts and "phase: end" in texts
    i_out = texts.index("out of the rotor database envelope (clamped)")
    assert abs(t_ns[i_out] * 1e-9 - 1.0) < 1e-9  # at the first decimated row with the flag set
    assert "back inside the envelope" in texts


def test_a_one_frame_envelope_excursion_between_kept_rows_is_reported(tmp_path):
    rows = flight_rows(vehicle_schema(), seconds=0.5)
    oe = vehicle_schema().index("out_of_envelope")
    rows[:, oe] = 0.0
    rows[41, oe] = 1.0  # frame 41 is not kept with decimation 4
    sink = RerunSink(vehicle_schema(), str(tmp_path / "x.rrd"))
    fly(sink, rows)
    sink.close()
    with pytest.raises(RuntimeError, match="after close"):
        sink.write(rows[0])
    t_ns, frames, texts = temporal(read_store(tmp_path / "x.rrd"), "/sim/events", "TextLog:text")
    texts = [t[0] if isinstance(t, list) else t for t in texts]
    i = texts.index("out of the rotor database envelope (clamped)")
    assert frames[i] == 41 and abs(t_ns[i] - 41 * DT * 1e9) <= 1
    assert frames[texts.index("back inside the envelope")] == 42


def test_write_recording_offline(tmp_path):
    rows = flight_rows(SCHEMA, seconds=0.5)
    out = write_recording(
        tmp_path / "off.rrd",
        SCHEMA,
        rows,
        events=[(0.25, "phase: hover", "INFO")],
        decimation=1,
        recording_id="offline",
    )
    _, frames, vals = temporal(read_store(out), "/sim/telemetry/flight/altitude", "Scalars:scalars")
    assert list(frames) == list(range(len(rows)))
    np.testing.assert_array_equal([v[0] for v in vals], rows[:, SCHEMA.index("alt")])
    t_ns, _, texts = temporal(read_store(out), "/sim/events", "TextLog:text")
    (i,) = [k for k, t in enumerate(texts) if (t[0] if isinstance(t, list) else t) == "phase: hover"]
    assert t_ns[i] == 250_000_000
    with pytest.raises(ValueError, match="rows shape"):
        write_recording(tmp_path / "bad.rrd", SCHEMA, rows[:, :3])


# ------------------------------------------------------------------------------------------ comparison


def test_compare_recording_has_both_roots(tmp_path):
    path = tmp_path / "compare.rrd"
    rom_schema = vehicle_schema().extended((Channel("x_rom0", "-", "ROM state 0"),))  # runs differ in extras
    rom = flight_rows(rom_schema, seconds=1.0, climb=2.0)
    full = flight_rows(SCHEMA, seconds=1.0, climb=2.5)
    runs = {"rom": (rom_schema, rom), "full": (SCHEMA, full)}
    roots = compare_recording(path, runs, recording_id="cmp")
    assert roots == ["/rom", "/full"]
    store = read_store(path)
    have = entities(store)
    for (schema, rows), root in zip(runs.values(), roots, strict=True):
        assert {p for p, _ in entity_table(schema, root)} <= have
        _, _, vals = temporal(store, f"{root}/telemetry/flight/altitude", "Scalars:scalars")
        np.testing.assert_array_equal([v[0] for v in vals], rows[::4, schema.index("alt")])
    assert "/rom/telemetry/rotor/flapping" not in have and "/full/telemetry/rotor/flapping" in have
    assert [r.recording_id for r in RrdReader(str(path)).recordings()] == ["cmp"]
    views = blueprint_views(path)
    (alt,) = [v for v in views if v.get("display_name") == "Altitude"]
    assert alt["class_identifier"] == "TimeSeries"
    assert set(alt["query"]) == {"/rom/telemetry/flight/altitude", "/full/telemetry/flight/altitude"}
    (space,) = [v for v in views if v["class_identifier"] == "3D"]
    assert space["space_origin"] == "/"


# ------------------------------------------------------------------------------------------ bad input


def test_unreachable_viewer_warns_once_and_the_file_gets_everything(tmp_path):
    path = tmp_path / "tee.rrd"
    rows = flight_rows(SCHEMA, seconds=1.0)
    url = f"rerun+http://127.0.0.1:{closed_port()}/proxy"
    t0 = time.monotonic()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sink = RerunSink(SCHEMA, targets=[str(path), f"connect={url}"], recording_id="tee")
        fly(sink, rows)
        sink.close()
    elapsed = time.monotonic() - t0
    assert elapsed < 5.0  # Rerun alone would wait 5 s in set_sinks and 5 s more at disconnect
    ours = [w for w in caught if "unreachable" in str(w.message)]
    assert len(ours) == 1 and url in str(ours[0].message) and ours[0].category is RuntimeWarning
    assert sink.live_uris == [] and sink.files == [str(path)]
    store = read_store(path)
    _, frames, _ = temporal(store, "/sim/telemetry/flight/altitude", "Scalars:scalars")
    assert list(frames) == list(range(0, len(rows), 4))
    _, _, texts = temporal(store, "/sim/events", "TextLog:text")
    assert any("unreachable" in (t[0] if isinstance(t, list) else t) for t in texts)


def test_serve_on_a_busy_port_warns_and_keeps_the_file(tmp_path):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = busy.getsockname()[1]
    try:
        with pytest.warns(RuntimeWarning, match="cannot bind"):
            sink = RerunSink(vehicle_schema(), targets=[str(tmp_path / "f.rrd"), f"serve=127.0.0.1:{port}"])
        fly(sink, flight_rows(vehicle_schema(), seconds=0.2))
        sink.close()
    finally:
        busy.close()
    assert (tmp_path / "f.rrd").exists()


def test_bad_arguments_are_named(tmp_path):
    sch = vehicle_schema()
    p = str(tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="decimation"):
        RerunSink(sch, p, decimation=0)
    with pytest.raises(ValueError, match="root"):
        RerunSink(sch, p, root="sim")
    with pytest.raises(KeyError, match="nope"):
        RerunSink(sch, p, envelope={"nope": (0, 1)})
    with pytest.raises(ValueError, match="lo <= hi"):
        RerunSink(sch, p, envelope={"mu_x": (1, 0)})
    with pytest.raises(ValueError, match="target"):
        RerunSink(sch)
    sink = RerunSink(sch, p)
    with pytest.raises(ValueError, match="row shape"):
        sink.write(np.zeros(len(sch) + 1))
    sink.close()
    with pytest.raises(ValueError, match="rows shape"):
        compare_recording(tmp_path / "c.rrd", {"a": (sch, np.zeros((3, 2)))})


def test_parse_targets():
    assert parse_target("spawn") == Target("spawn", "9876")
    assert parse_target("connect") == Target("connect", "rerun+http://127.0.0.1:9876/proxy")
    assert parse_target("connect=rerun+http://host:9000/proxy") == Target(
        "connect", "rerun+http://host:9000/proxy"
    )
    assert parse_target("serve") == Target("serve", "127.0.0.1:9876")  # loopback, never 0.0.0.0 by default
    assert parse_target("serve=9001") == Target("serve", "127.0.0.1:9001")
    assert parse_target("serve=0.0.0.0:9001") == Target("serve", "0.0.0.0:9001")  # only when asked
    assert parse_target("out/flight.rrd") == Target("file", "out/flight.rrd")
    assert parse_targets("a.rrd,connect") == [Target("file", "a.rrd"), parse_target("connect")]
    for bad in (
        "flight.txt",
        "connect=http://x:1/proxy",
        "serve=host:notaport",
        "serve=:9000",
        "spawn=0",
        "",
    ):
        with pytest.raises(ValueError, match="Rerun target"):
            parse_targets(bad)


def test_cli_options_make_a_tee_sink(tmp_path):
    import argparse

    ap = argparse.ArgumentParser()
    add_rerun_arguments(ap)
    assert sink_from_args(ap.parse_args([]), vehicle_schema()) is None
    out = tmp_path / "cli.rrd"
    args = ap.parse_args(["--rerun", f"{out}", "--rerun-decimation", "2", "--rerun-batch", "0.05"])
    sink = sink_from_args(args, vehicle_schema())
    assert (sink.decimation, sink.batch_period, sink.files) == (2, 0.05, [str(out)])
    rows = flight_rows(vehicle_schema(), seconds=0.5)
    fly(sink, rows)
    sink.close()
    _, frames, _ = temporal(read_store(out), "/sim/telemetry/flight/altitude", "Scalars:scalars")
    assert list(frames) == list(range(0, len(rows), 2))


# ------------------------------------------------------------------------------------------ geometry


def _rotate(q_xyzw, v):
    x, y, z, w = q_xyzw
    return quat_to_dcm(np.array([w, x, y, z])) @ v  # repo convention: scalar first, body -> parent


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(0.0, 2 * math.pi))
def test_tip_path_plane_contains_the_flapping_tips(b1c, b1s, psi):
    """Tips at beta(psi) = beta1c cos psi + beta1s sin psi lie on the plane (to second order in beta)."""
    beta = b1c * math.cos(psi) + b1s * math.sin(psi)
    e_r = np.array([-math.cos(psi), math.sin(psi), 0.0])  # sim.conventions span direction, shaft axes
    e_n = np.array([0.0, 0.0, -1.0])
    tip = math.cos(beta) * e_r + math.sin(beta) * e_n
    n = tpp_normal_shaft(b1c, b1s)
    assert abs(float(n @ tip)) <= 0.5 * (abs(b1c) + abs(b1s)) ** 2 + 1e-12
    # the quaternion maps the untilted disc normal onto n
    np.testing.assert_allclose(_rotate(tpp_quat_xyzw(b1c, b1s), e_n), n, atol=1e-12)


def test_tilt_directions():
    up = np.array([0.0, 0.0, -1.0])
    fwd = _rotate(tpp_quat_xyzw(0.1, 0.0), up)
    assert fwd[0] > 0 and abs(fwd[1]) < 1e-15  # beta1c > 0: flapped up over the tail, disc tilts forward
    left = _rotate(tpp_quat_xyzw(0.0, 0.1), up)
    assert left[1] < 0 and abs(left[0]) < 1e-15  # beta1s > 0: up on the advancing (right) side, tilts left
    shaft = _rotate(shaft_to_body_quat_xyzw(math.radians(3.0)), up)
    assert shaft[0] > 0  # the shaft is tilted forward: its up direction leans forward


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)), min_size=1, max_size=8),
    st.floats(-0.2, 0.2),
)
def test_fast_rotor_quaternion_equals_the_composition(betas, tilt):
    b = np.array(betas)
    want = quat_mul_xyzw(shaft_to_body_quat_xyzw(tilt), tpp_quat_xyzw(b[:, 0], b[:, 1]))
    got = rotor_quat_xyzw(b[:, 0], b[:, 1], tilt)
    np.testing.assert_allclose(got, want, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-14)


def test_docs_list_every_entity_path():
    doc = (Path(__file__).resolve().parents[3] / "docs" / "telemetry.md").read_text()
    for path, _ in entity_table(SCHEMA, "/sim", {"mu_x": (0.0, 0.35)}):
        rel = path.replace("/sim/", "{root}/", 1)
        if "/telemetry/envelope/" in rel:
            rel = rel.rsplit("/", 1)[0] + "/<channel>"
        if "/telemetry/rotor/" in rel and rel.rsplit("/", 1)[1] not in ("power",):
            continue  # extras are grouped by rule; the rule is documented
        assert rel in doc, rel


# ------------------------------------------------------------------------------------------ live


def _listening(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp) listening on ``port``."""
    out = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            addr, p = f[1].rsplit(":", 1)
            if int(p, 16) == port and f[3] == "0A":
                out.add(addr)
    return out


@pytest.mark.network
def test_serve_binds_loopback_only(tmp_path):
    if not Path("/proc/net/tcp").exists():
        pytest.skip("needs /proc/net/tcp")
    port = closed_port()
    sink = RerunSink(vehicle_schema(), targets=[str(tmp_path / "f.rrd"), f"serve=127.0.0.1:{port}"])
    try:
        assert sink.live_uris == [f"rerun+http://127.0.0.1:{port}/proxy"]
        deadline = time.monotonic() + 3.0
        while not _listening(port) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _listening(port) == {"0100007F"}  # 127.0.0.1, not 00000000 (0.0.0.0)
    finally:
        sink.close()


@pytest.mark.network
def test_live_viewer_gets_the_same_flight_as_the_file(tmp_path):
    """A headless `rerun --serve-grpc --save` (bound to 127.0.0.1) stands in for the viewer."""
    import signal
    import subprocess

    exe = rerun_executable()  # the binary itself: killing a shell shim would leave the server running
    if exe is None:
        pytest.skip("no rerun CLI")
    port = closed_port()
    via = tmp_path / "via_viewer.rrd"
    srv = subprocess.Popen(
        [exe, "--serve-grpc", "--port", str(port), "--bind", "127.0.0.1", "--save", str(via)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), 0.1).close()
                break
            except OSError:
                time.sleep(0.05)
        rows = flight_rows(SCHEMA, seconds=1.0)
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # a reachable viewer: no warning of ours
            sink = RerunSink(
                SCHEMA,
                targets=[str(tmp_path / "f.rrd"), f"connect=rerun+http://127.0.0.1:{port}/proxy"],
                recording_id="live",
            )
            fly(sink, rows)
            sink.close()
        assert sink.live_uris and not sink.warnings
    finally:
        srv.send_signal(signal.SIGINT)
        try:
            srv.wait(timeout=10)
        except subprocess.TimeoutExpired:
            srv.kill()
            srv.wait()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # files saved by the CLI have no footer; stream() reads them
        live = read_store(via)
        assert [r.recording_id for r in RrdReader(str(via)).recordings()] == ["live"]
        assert len(RrdReader(str(via)).blueprints()) == 1
    _, f_live, v_live = temporal(live, "/sim/telemetry/flight/altitude", "Scalars:scalars")
    _, f_file, v_file = temporal(
        read_store(tmp_path / "f.rrd"), "/sim/telemetry/flight/altitude", "Scalars:scalars"
    )
    assert list(f_live) == list(f_file) == list(range(0, len(rows), 4))
    assert v_live == v_file


@pytest.mark.network
def test_viewer_lost_mid_flight_does_not_block_and_the_file_is_complete(tmp_path):
    import subprocess

    exe = rerun_executable()  # the binary itself: killing a shell shim would leave the server running
    if exe is None:
        pytest.skip("no rerun CLI")
    port = closed_port()
    srv = subprocess.Popen(
        [exe, "--serve-grpc", "--port", str(port), "--bind", "127.0.0.1", "--save", str(tmp_path / "v.rrd")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), 0.1).close()
                break
            except OSError:
                time.sleep(0.05)
        rows = flight_rows(SCHEMA, seconds=2.0)
        sink = RerunSink(
            SCHEMA, targets=[str(tmp_path / "f.rrd"), f"connect=rerun+http://127.0.0.1:{port}/proxy"]
        )
        assert sink.live_uris
        t0 = time.monotonic()
        fly(sink, rows[:200])
        srv.kill()  # the viewer disappears (link loss)
        srv.wait()
        fly(sink, rows[200:])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sink.close(timeout=2.0)
        assert time.monotonic() - t0 < 8.0
    finally:
        if srv.poll() is None:
            srv.kill()
            srv.wait()
    _, frames, _ = temporal(
        read_store(tmp_path / "f.rrd"), "/sim/telemetry/flight/altitude", "Scalars:scalars"
    )
    assert list(frames) == list(range(0, len(rows), 4))


@pytest.mark.network
def test_spawn_without_a_display_warns_once_and_records(tmp_path):
    import os

    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or rerun_executable() is None:
        pytest.skip("needs a headless machine with the rerun CLI (a display would open a viewer)")
    t0 = time.monotonic()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sink = RerunSink(vehicle_schema(), targets=[str(tmp_path / "s.rrd"), f"spawn={closed_port()}"])
        fly(sink, flight_rows(vehicle_schema(), seconds=0.2))
        sink.close()
    assert time.monotonic() - t0 < 5.0
    # at most one warning: on a heavily loaded machine the headless viewer can outlive the grace period
    # before it exits, and then it counts as started (the flight and the file are unaffected either way)
    assert len([w for w in caught if "unreachable" in str(w.message)]) <= 1
    assert (tmp_path / "s.rrd").exists()
