"""MavlinkEndpoint against a pymavlink ground station on loopback: every message, command, parameter
operation, pilot input path, the failsafe, signing on/off, transports, and a bounded fuzz test.

Schedules are checked with a scripted wall clock handed to the endpoint (exact, no timing assumptions);
sockets are real loopback sockets.
"""

import base64
import hashlib
import math
import random
import socket
import time

import numpy as np
import pytest
from mavlink_helpers import Gcs, ScriptedClock, connect, make_row, mavutil

from sim.io import mavlink as mv
from sim.io.frame import FrameSchema, vehicle_schema
from sim.io.mavlink import (
    MODE_DIRECT,
    MODE_SAS,
    MavlinkEndpoint,
    ParamSpec,
    load_signing_key,
    ned_to_geodetic,
)

M = mavutil.mavlink
pytestmark = pytest.mark.network


@pytest.fixture
def gcs():
    g = Gcs()
    yield g
    g.close()


@pytest.fixture
def new_endpoint(gcs):
    made = []

    def make(**kw):
        ep = MavlinkEndpoint(f"udpout:127.0.0.1:{gcs.port}", **kw)
        made.append(ep)
        return ep

    yield make
    for ep in made:
        ep.close()


@pytest.fixture
def row():
    return make_row()


def wait_ack(gcs, ep, cmd):
    return gcs.pump(ep, lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)


def of_type(msgs, t):
    return [m for m in msgs if m.get_type() == t]


def test_endpoint_rejects_a_schema_without_the_vehicle_channels():
    schema = FrameSchema(vehicle_schema().channels[:10])
    with pytest.raises(ValueError, match="lacks channels"):
        MavlinkEndpoint("udpin:127.0.0.1:0", schema)
    with pytest.raises(ValueError, match="home"):
        MavlinkEndpoint("udpin:127.0.0.1:0", home_lat_deg=95.0)


def test_signing_key_file_formats(tmp_path):
    key = bytes(range(32))
    (tmp_path / "raw").write_bytes(key)
    (tmp_path / "hex").write_text(key.hex() + "\n")
    (tmp_path / "b64").write_text(base64.b64encode(key).decode() + "\n")
    (tmp_path / "bad").write_text("too short")
    for name in ("raw", "hex", "b64"):
        assert load_signing_key(tmp_path / name) == key
    with pytest.raises(ValueError, match="32 raw bytes"):
        load_signing_key(tmp_path / "bad")


# ----------------------------------------------------------------------------------- heartbeat, streams
def test_heartbeat_identity_and_honest_modes(gcs, new_endpoint):
    ep = new_endpoint()
    hb = connect(ep, gcs)
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.type == M.MAV_TYPE_HELICOPTER and hb.autopilot == M.MAV_AUTOPILOT_GENERIC
    assert hb.base_mode & M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert not hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED  # one mode only: no custom modes claimed
    assert not hb.base_mode & M.MAV_MODE_FLAG_STABILIZE_ENABLED
    assert hb.system_status == M.MAV_STATE_ACTIVE
    assert hb.get_header().incompat_flags == 0 and hb._msgbuf[0] == 0xFD  # MAVLink 2 framing


def test_heartbeat_is_1hz_and_streams_follow_their_rates_scripted_clock(gcs, new_endpoint, row):
    clk = ScriptedClock()
    ep = new_endpoint(clock=clk)
    t_end = clk.t + 2.0
    while clk.t < t_end - 1e-9:  # 2 s of wall time in 5 ms frames
        ep.poll()
        ep.send_due(12.5, row)
        clk.t += 0.005
    time.sleep(0.05)
    msgs = gcs.drain()
    n = {t: len(of_type(msgs, t)) for t in {m.get_type() for m in msgs}}
    assert n["HEARTBEAT"] == 2
    for name, (_, hz) in mv._STREAMS.items():
        assert abs(n.get(name, 0) - 2.0 * hz) <= 1, (name, n.get(name))


def test_stream_contents_follow_the_frame_row(gcs, new_endpoint):
    ep = new_endpoint(home_lat_deg=47.0, home_lon_deg=11.0, home_alt_m=500.0, frame_dt=0.005)
    row = make_row()
    s = make_row  # noqa: F841
    need = set(mv._STREAMS)
    got = {}
    end = time.monotonic() + 3.0
    while need - set(got) and time.monotonic() < end:
        ep.poll()
        ep.send_due(12.5, row)
        for m in gcs.drain():
            got.setdefault(m.get_type(), m)
        time.sleep(0.002)
    assert need <= set(got), need - set(got)
    from mavlink_helpers import STATE as S

    a = got["ATTITUDE"]
    assert a.time_boot_ms == 12500
    assert (a.roll, a.pitch, a.yaw) == pytest.approx((S["phi"], S["theta"], S["psi"]), abs=1e-6)
    assert (a.rollspeed, a.pitchspeed, a.yawspeed) == pytest.approx((S["p"], S["q"], S["r"]), abs=1e-6)
    q = got["ATTITUDE_QUATERNION"]
    assert np.linalg.norm([q.q1, q.q2, q.q3, q.q4]) == pytest.approx(1.0, abs=1e-6)
    g = got["GLOBAL_POSITION_INT"]
    lat, lon = ned_to_geodetic(S["x_n"], S["y_e"], 47.0, 11.0)
    assert g.lat == round(lat * 1e7) and g.lon == round(lon * 1e7)
    assert g.alt == 630_000 and g.relative_alt == 130_000  # home 500 m AMSL + 130 m
    assert (g.vx, g.vy, g.vz) == (1000, 500, -150)
    assert g.hdg == round(math.degrees(1.0) * 100)
    lp = got["LOCAL_POSITION_NED"]
    assert (lp.x, lp.y, lp.z, lp.vz) == pytest.approx((120.0, -45.0, -30.0, -1.5))
    gps = got["GPS_RAW_INT"]
    assert gps.fix_type == M.GPS_FIX_TYPE_3D_FIX and gps.lat == g.lat and gps.alt == 630_000
    assert gps.vel == round(math.hypot(10.0, 5.0) * 100) and gps.satellites_visible == 255
    v = got["VFR_HUD"]
    assert v.airspeed == pytest.approx(21.0) and v.groundspeed == pytest.approx(math.hypot(10, 5), rel=1e-6)
    assert v.throttle == 55 and v.alt == pytest.approx(630.0) and v.climb == pytest.approx(1.5)
    assert v.heading == int(math.degrees(1.0))
    imu = got["HIGHRES_IMU"]
    assert (imu.xacc, imu.yacc, imu.zacc) == pytest.approx((0.2, -0.1, -9.7), abs=1e-6)
    assert (imu.xgyro, imu.zgyro) == pytest.approx((0.01, 0.03), abs=1e-7)
    assert imu.fields_updated == 0x3F | (1 << 11) and imu.pressure_alt == pytest.approx(630.0)
    rc = got["RC_CHANNELS"]
    assert rc.chancount == 4
    assert (rc.chan1_raw, rc.chan2_raw, rc.chan3_raw, rc.chan4_raw) == (1550, 1400, 1550, 1525)
    assert rc.chan5_raw == 65535
    ss = got["SYS_STATUS"]
    sensors = (
        M.MAV_SYS_STATUS_SENSOR_3D_GYRO
        | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | M.MAV_SYS_STATUS_SENSOR_GPS
        | M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    )
    assert ss.onboard_control_sensors_present == sensors == ss.onboard_control_sensors_enabled
    assert ss.onboard_control_sensors_health == sensors
    assert not ss.onboard_control_sensors_present & M.MAV_SYS_STATUS_GEOFENCE
    assert ss.load == 200  # 1 ms of a 5 ms frame


def test_nan_row_does_not_crash_and_reports_unknowns(gcs, new_endpoint):
    ep = new_endpoint()
    row = vehicle_schema().empty_rows(1)[0]  # all NaN
    got = {}
    end = time.monotonic() + 2.0
    while not {"GLOBAL_POSITION_INT", "SYS_STATUS", "GPS_RAW_INT"} <= set(got) and time.monotonic() < end:
        ep.poll()
        ep.send_due(float("nan"), row)
        for m in gcs.drain():
            got[m.get_type()] = m
        time.sleep(0.002)
    assert got["GLOBAL_POSITION_INT"].hdg == 65535
    assert got["SYS_STATUS"].onboard_control_sensors_health == M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    assert ep.stats()["counts"].get("internal_errors", 0) == 0


# ------------------------------------------------------------------------------------------ commands
def test_set_message_interval_changes_rates_scripted_clock(gcs, new_endpoint, row):
    clk = ScriptedClock()
    ep = new_endpoint(clock=clk)
    connect(ep, gcs)
    mav, att = gcs.mav, M.MAVLINK_MSG_ID_ATTITUDE

    def count_attitude(seconds):
        gcs.drain()
        end = clk.t + seconds
        while clk.t < end - 1e-9:
            ep.poll()
            ep.send_due(1.0, row)
            clk.t += 0.005
        time.sleep(0.05)
        return len(of_type(gcs.drain(), "ATTITUDE"))

    for interval_us, expect_hz in [(200_000, 5.0), (-1, 0.0), (0, 20.0), (10, 100.0)]:
        mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, att, interval_us, 0, 0, 0, 0, 0)
        assert wait_ack(gcs, ep, M.MAV_CMD_SET_MESSAGE_INTERVAL).result == M.MAV_RESULT_ACCEPTED
        assert ep.params["SR_ATTITUDE"] == expect_hz
        if expect_hz <= 50:
            assert abs(count_attitude(2.0) - 2 * expect_hz) <= 1
    mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 245, 100_000, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_SET_MESSAGE_INTERVAL).result == M.MAV_RESULT_DENIED
    mav.command_long_send(1, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0, att, 0, 0, 0, 0, 0, 0)
    mi = gcs.pump(ep, lambda m: m.get_type() == "MESSAGE_INTERVAL")
    assert mi.message_id == att and mi.interval_us == 10_000


def test_request_message_autopilot_version_home_and_streams(gcs, new_endpoint):
    ep = new_endpoint(home_lat_deg=47.0, home_lon_deg=11.0, home_alt_m=500.0)
    connect(ep, gcs)
    mav = gcs.mav
    mav.command_long_send(
        1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
    )
    assert wait_ack(gcs, ep, M.MAV_CMD_REQUEST_MESSAGE).result == M.MAV_RESULT_ACCEPTED
    av = gcs.pump(ep, lambda m: m.get_type() == "AUTOPILOT_VERSION")
    expected = (
        M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    )
    assert av.capabilities == expected  # nothing claimed that is not implemented
    assert not av.capabilities & M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    assert not av.capabilities & (M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | M.MAV_PROTOCOL_CAPABILITY_FTP)

    mav.command_long_send(
        1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0
    )
    assert wait_ack(gcs, ep, M.MAV_CMD_REQUEST_MESSAGE).result == M.MAV_RESULT_ACCEPTED
    hp = gcs.pump(ep, lambda m: m.get_type() == "HOME_POSITION")
    assert (hp.latitude, hp.longitude, hp.altitude) == (470_000_000, 110_000_000, 500_000)
    assert hp.z == pytest.approx(100.0)  # home is the ground 100 m below the NED origin

    # a streamed message on request, even with its stream off; over COMMAND_INT as well
    ep.params.set("SR_VFR_HUD", 0.0)
    gcs.drain()
    mav.command_int_send(1, 1, 0, M.MAV_CMD_REQUEST_MESSAGE, 0, 0, M.MAVLINK_MSG_ID_VFR_HUD, 0, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_REQUEST_MESSAGE).result == M.MAV_RESULT_ACCEPTED
    assert gcs.pump(ep, lambda m: m.get_type() == "VFR_HUD").throttle == 55

    mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 99999, 0, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_REQUEST_MESSAGE).result == M.MAV_RESULT_DENIED
    mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES).result == M.MAV_RESULT_ACCEPTED
    assert gcs.pump(ep, lambda m: m.get_type() == "AUTOPILOT_VERSION").capabilities == expected
    mav.command_long_send(1, 0, M.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_GET_HOME_POSITION).result == M.MAV_RESULT_ACCEPTED
    gcs.pump(ep, lambda m: m.get_type() == "HOME_POSITION")


def test_arm_disarm_changes_base_mode_and_status(gcs, new_endpoint):
    ep = new_endpoint()
    connect(ep, gcs)
    mav = gcs.mav
    mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_COMPONENT_ARM_DISARM).result == M.MAV_RESULT_ACCEPTED
    assert not ep.armed and not ep.pilot_input().armed
    mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)  # heartbeat now
    hb = gcs.pump(
        ep, lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    )
    assert hb.system_status == M.MAV_STATE_STANDBY
    mav.command_int_send(1, 1, 0, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 1, 0, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_COMPONENT_ARM_DISARM).result == M.MAV_RESULT_ACCEPTED
    assert ep.armed
    mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0.5, 0, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_COMPONENT_ARM_DISARM).result == M.MAV_RESULT_DENIED
    mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, float("nan"), 0, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_COMPONENT_ARM_DISARM).result == M.MAV_RESULT_DENIED
    assert ep.armed


def test_do_set_mode_only_where_meaningful(gcs, new_endpoint):
    custom = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    ep = new_endpoint()  # no SAS in the loop: one mode
    connect(ep, gcs)
    gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, custom, MODE_SAS, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_DENIED
    gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, custom, MODE_DIRECT, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
    ep.close()

    ep = new_endpoint(sas_available=True)
    hb = connect(ep, gcs)
    assert hb.base_mode & custom and hb.custom_mode == MODE_DIRECT
    gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, custom | 128, MODE_SAS, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_ACCEPTED
    assert ep.pilot_input().mode == MODE_SAS and ep.pilot_input().augment
    gcs.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)
    hb = gcs.pump(ep, lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == MODE_SAS)
    assert hb.base_mode & M.MAV_MODE_FLAG_STABILIZE_ENABLED
    gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, custom, 7, 0, 0, 0, 0, 0)
    assert wait_ack(gcs, ep, M.MAV_CMD_DO_SET_MODE).result == M.MAV_RESULT_DENIED
    # the SET_MODE message does the same (no ack in that protocol)
    gcs.mav.set_mode_send(1, custom, MODE_DIRECT)
    gcs.pump(ep, lambda m: False, timeout=0.2) if False else None
    end = time.monotonic() + 2
    while ep.mode != MODE_DIRECT and time.monotonic() < end:
        ep.poll()
        time.sleep(0.002)
    assert ep.mode == MODE_DIRECT


@pytest.mark.parametrize("cmd", [22, 21, 246, 183, 31000])  # takeoff, land, reboot, servo, user
@pytest.mark.parametrize("via", ["long", "int"])
def test_every_other_command_is_acknowledged_unsupported(gcs, new_endpoint, cmd, via):
    ep = new_endpoint()
    connect(ep, gcs)
    if via == "long":
        gcs.mav.command_long_send(1, 1, cmd, 0, 1, 2, 3, 4, 5, 6, 7)
    else:
        gcs.mav.command_int_send(1, 1, 0, cmd, 0, 0, 1, 2, 3, 4, 5, 6, 7)
    ack = wait_ack(gcs, ep, cmd)
    assert ack.result == M.MAV_RESULT_UNSUPPORTED
    assert ack.target_system == 255 and ack.target_component == 190
    assert ep.stats()["unsupported_commands"] == {cmd: 1}


def test_commands_for_another_system_are_not_acknowledged(gcs, new_endpoint):
    ep = new_endpoint()
    connect(ep, gcs)
    gcs.mav.command_long_send(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    gcs.mav.command_long_send(1, 100, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    gcs.mav.command_long_send(0, 0, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)  # broadcast: ours
    assert wait_ack(gcs, ep, M.MAV_CMD_REQUEST_MESSAGE).result == M.MAV_RESULT_ACCEPTED
    assert ep.armed
    assert not of_type(gcs.received, "COMMAND_ACK")[:-1]
    assert ep.stats()["counts"]["wrong_target"] == 2


# ---------------------------------------------------------------------------------- parameters, mission
def test_parameter_protocol_list_read_set(gcs, new_endpoint):
    extra = [ParamSpec("PM_KP_ROLL", 0.8, 0.0, 5.0, False, "1/s", "pilot model roll gain")]
    changes = []
    ep = new_endpoint(extra_params=extra, on_param_change=lambda n, v: changes.append((n, v)))
    connect(ep, gcs)
    mav = gcs.mav
    mav.param_request_list_send(1, 1)
    values = {}
    end = time.monotonic() + 3
    while len(values) < len(ep.params) and time.monotonic() < end:
        ep.poll()
        ep.send_due(1.0, make_row())
        for m in of_type(gcs.drain(), "PARAM_VALUE"):
            values[m.param_index] = m
        time.sleep(0.001)
    n = len(ep.params)
    assert sorted(values) == list(range(n)) and all(m.param_count == n for m in values.values())
    by_name = {m.param_id: m for m in values.values()}
    assert (
        by_name["IN_COL_CH"].param_value == 3.0 and by_name["IN_COL_CH"].param_type == M.MAV_PARAM_TYPE_INT32
    )
    assert by_name["IN_FS_TIME"].param_value == pytest.approx(0.5)
    assert by_name["IN_FS_TIME"].param_type == M.MAV_PARAM_TYPE_REAL32
    assert by_name["PM_KP_ROLL"].param_value == pytest.approx(0.8)
    assert {"IN_LAT_EXPO", "IN_PED_DZ", "IN_LON_REV", "SR_ATTITUDE", "SR_RC_CHANNELS"} <= set(by_name)

    def read(**kw):
        gcs.drain()
        if "name" in kw:
            mav.param_request_read_send(1, 1, kw["name"].encode(), -1)
        else:
            mav.param_request_read_send(1, 1, b"", kw["index"])
        return gcs.pump(ep, lambda m: m.get_type() == "PARAM_VALUE")

    assert read(name="IN_FS_TIME").param_value == pytest.approx(0.5)
    assert read(index=by_name["IN_PED_CH"].param_index).param_id == "IN_PED_CH"

    def pset(name, value, ptype=M.MAV_PARAM_TYPE_REAL32):
        gcs.drain()
        mav.param_set_send(1, 1, name.encode(), value, ptype)
        return gcs.pump(ep, lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name).param_value

    assert pset("IN_FS_TIME", 0.8) == pytest.approx(0.8) and ep.params["IN_FS_TIME"] == pytest.approx(0.8)
    assert pset("IN_FS_TIME", 50.0) == pytest.approx(0.8)  # out of range: rejected, current value echoed
    assert pset("IN_FS_TIME", float("nan")) == pytest.approx(0.8)
    assert pset("IN_COL_CH", 2.5, M.MAV_PARAM_TYPE_INT32) == 3.0
    assert pset("IN_LAT_TRIM", 2100, M.MAV_PARAM_TYPE_INT32) == 1500.0  # would exceed IN_LAT_MAX
    assert pset("PM_KP_ROLL", 1.25) == pytest.approx(1.25)
    assert changes == [("IN_FS_TIME", pytest.approx(0.8)), ("PM_KP_ROLL", 1.25)]
    c = ep.stats()["counts"]
    assert c["params_rejected"] == 4 and c["params_set"] == 2
    mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32)
    mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    mav.param_request_read_send(1, 1, b"", 999)
    end = time.monotonic() + 1
    while ep.stats()["counts"].get("params_unknown", 0) < 3 and time.monotonic() < end:
        ep.poll()
        time.sleep(0.002)
    assert ep.stats()["counts"]["params_unknown"] == 3
    assert not [m for m in gcs.drain() if m.get_type() == "PARAM_VALUE" and m.param_id == "NO_SUCH_PARAM"]


@pytest.mark.parametrize("mission_type", [0, 1, 2])
def test_mission_request_list_answers_count_zero(gcs, new_endpoint, mission_type):
    ep = new_endpoint()
    connect(ep, gcs)
    gcs.mav.mission_request_list_send(1, 1, mission_type)
    mc = gcs.pump(ep, lambda m: m.get_type() == "MISSION_COUNT")
    assert mc.count == 0 and mc.mission_type == mission_type and mc.target_system == 255


# ------------------------------------------------------------------------------------------ pilot input
def _poll_until(ep, pred, timeout=2.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        ep.poll()
        if pred():
            return
        time.sleep(0.001)
    raise AssertionError("condition not reached")


def test_manual_control_maps_axes_and_overrides_per_axis(gcs, new_endpoint):
    ep = new_endpoint()
    connect(ep, gcs)
    n0 = 0

    def send(*a, **kw):
        nonlocal n0
        n0 += 1
        gcs.mav.manual_control_send(1, *a, **kw)
        _poll_until(
            ep,
            lambda: (
                ep.stats()["counts"].get("input_manual_control", 0)
                + ep.stats()["counts"].get("wrong_target", 0)
                >= n0
            ),
        )

    send(500, -250, 700, 1000, 0)  # x pitch fwd, y roll left, z 0.7, r yaw right
    pi = ep.pilot_input()
    assert (pi.lat, pi.lon, pi.coll, pi.ped) == pytest.approx((-0.25, 0.5, 0.7, 1.0))
    assert pi.active == (True, True, True, True) and pi.source == "manual_control" and not pi.failsafe
    assert pi.merge(0.9, 0.9, 0.1, 0.9) == pytest.approx((-0.25, 0.5, 0.7, 1.0))
    # INT16_MAX = axis invalid: that axis returns to the scenario schedule
    send(32767, -250, 700, 1000, 0)
    pi = ep.pilot_input()
    assert pi.active == (True, False, True, True)
    assert pi.merge(0.9, 0.3, 0.1, 0.9) == pytest.approx((-0.25, 0.3, 0.7, 1.0))
    # out of range: ignored (the axis keeps its last value) and counted
    send(100, 5000, -30000, 1000, 0)
    pi = ep.pilot_input()
    assert (pi.lat, pi.lon, pi.coll) == pytest.approx((-0.25, 0.1, 0.7))
    assert ep.stats()["counts"]["input_out_of_range"] == 2
    # deadband and expo apply to the cyclic and pedal axes
    ep.params.set("IN_LAT_DZ", 0.1)
    ep.params.set("IN_LAT_EXPO", 0.5)
    send(0, 550, 0, 0, 0)
    x = (0.55 - 0.1) / 0.9
    assert ep.pilot_input().lat == pytest.approx(0.5 * x + 0.5 * x**3)
    send(0, 80, 0, 0, 0)
    assert ep.pilot_input().lat == 0.0 and ep.pilot_input().coll == 0.0
    # addressed to another system: ignored
    gcs.mav.manual_control_send(9, 1000, 1000, 1000, 1000, 0)
    _poll_until(ep, lambda: ep.stats()["counts"].get("wrong_target", 0) == 1)
    assert ep.pilot_input().coll == 0.0


def test_rc_override_channel_map_release_ignore_ranges(gcs, new_endpoint):
    ep = new_endpoint()
    connect(ep, gcs)
    k = 0

    def send(*ch):
        nonlocal k
        k += 1
        chans = list(ch) + [65535] * (8 - len(ch))
        gcs.mav.rc_channels_override_send(1, 1, *chans)
        _poll_until(ep, lambda: ep.stats()["counts"].get("input_rc_override", 0) >= k)
        return ep.pilot_input()

    pi = send(1500, 1250, 1700, 2000)
    assert (pi.lat, pi.lon, pi.coll, pi.ped) == pytest.approx((0.0, -0.5, 0.7, 1.0))
    assert pi.active == (True,) * 4 and pi.source == "rc_override"
    pi = send(0, 65535, 1800, 0)  # release roll and yaw, ignore pitch
    assert pi.active == (False, True, True, False)
    assert (pi.lon, pi.coll) == pytest.approx((-0.5, 0.8))
    pi = send(65535, 3000, 500, 65535)  # PWM out of the hard limits: ignored and counted
    assert (pi.lon, pi.coll) == pytest.approx((-0.5, 0.8))
    assert ep.stats()["counts"]["input_out_of_range"] == 2
    pi = send(65535, 65535, 950, 65535)  # inside the hard limits, below IN_COL_MIN: clipped
    assert pi.coll == 0.0
    # remap the collective to channel 6 and reverse it
    ep.params.set("IN_COL_CH", 6)
    ep.params.set("IN_COL_REV", 1)
    pi = send(65535, 65535, 1900, 65535, 65535, 1200)
    assert pi.coll == pytest.approx(0.8)
    # MAVLink 2 extension channels: 65534 releases, 0 ignores
    ep.params.set("IN_PED_CH", 12)
    gcs.mav.rc_channels_override_send(1, 1, *([65535] * 8), 0, 0, 0, 1750)
    _poll_until(ep, lambda: ep.pilot_input().active[3])
    assert ep.pilot_input().ped == pytest.approx(0.5)
    gcs.mav.rc_channels_override_send(1, 1, *([65535] * 8), 0, 0, 0, 65534)
    _poll_until(ep, lambda: not ep.pilot_input().active[3])


def test_link_loss_failsafe_holds_trim_warns_once_and_recovers(gcs, new_endpoint, row, caplog):
    clk = ScriptedClock()
    ep = new_endpoint(clock=clk)
    ep.set_trim(0.02, 0.05, 0.45, -0.03)
    connect(ep, gcs)
    assert not ep.pilot_input().failsafe  # no input yet: nothing to lose
    gcs.mav.rc_channels_override_send(1, 1, 1600, 1600, 1800, 0, 0, 0, 0, 0)
    _poll_until(ep, lambda: ep.pilot_input().active[2])
    clk.t += 0.45
    ep.poll()
    assert not ep.pilot_input().failsafe
    clk.t += 0.1  # 0.55 s without input > IN_FS_TIME = 0.5 s
    with caplog.at_level("WARNING", logger="sim.io.mavlink"):
        for _ in range(5):
            ep.poll()
            ep.send_due(1.0, row)
    pi = ep.pilot_input()
    assert pi.failsafe and pi.active == (True, True, True, False)
    assert (pi.lat, pi.lon, pi.coll) == pytest.approx((0.02, 0.05, 0.45))
    assert len([r for r in caplog.records if "failsafe" in r.message]) == 1
    clk.t += 1.0
    ep.send_due(1.0, row)  # heartbeat due
    time.sleep(0.05)
    msgs = gcs.drain()
    assert len([m for m in of_type(msgs, "STATUSTEXT") if "failsafe" in m.text]) == 1
    assert of_type(msgs, "HEARTBEAT")[-1].system_status == M.MAV_STATE_CRITICAL
    gcs.mav.command_long_send(
        1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_SYS_STATUS, 0, 0, 0, 0, 0, 0
    )
    ss = gcs.pump(ep, lambda m: m.get_type() == "SYS_STATUS")
    assert not ss.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    # input resumes
    gcs.mav.rc_channels_override_send(1, 1, 1500, 1500, 1700, 0, 0, 0, 0, 0)
    _poll_until(ep, lambda: not ep.pilot_input().failsafe)
    assert ep.pilot_input().coll == pytest.approx(0.7)
    s = ep.stats()
    assert s["failsafe_events"] == 1 and s["failsafe_time_s"] == pytest.approx(1.0, abs=1e-6)
    gcs.pump(ep, lambda m: m.get_type() == "STATUSTEXT" and "regained" in m.text)


# ------------------------------------------------------------------------------------------ signing
KEY = hashlib.sha256(b"helisim test key").digest()


def _signed_gcs(key, **kw):
    g = Gcs()
    g.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda *a: True, **kw)
    return g


def test_signing_accepts_signed_control_and_rejects_unsigned_and_wrong(tmp_path):
    keyfile = tmp_path / "key.hex"
    keyfile.write_text(KEY.hex())
    good, plain, wrong = _signed_gcs(KEY), Gcs(), _signed_gcs(b"\x01" * 32)
    eps = [MavlinkEndpoint(f"udpout:127.0.0.1:{g.port}", signing_key=keyfile) for g in (good, plain, wrong)]
    try:
        for g, ep in zip((good, plain, wrong), eps, strict=False):
            hb = connect(ep, g)
            assert hb.get_header().incompat_flags & 1  # our telemetry is signed
        ep_good, ep_plain, ep_wrong = eps
        # signed with the right key: control works
        good.mav.manual_control_send(1, 0, 0, 800, 0, 0)
        good.mav.command_long_send(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0)
        assert wait_ack(good, ep_good, 400).result == M.MAV_RESULT_ACCEPTED
        _poll_until(ep_good, lambda: ep_good.pilot_input().active[2])
        assert ep_good.pilot_input().coll == pytest.approx(0.8) and not ep_good.armed
        # unsigned and wrongly signed control: rejected and counted; read-only requests still answered
        for g, ep, reason in (
            (plain, ep_plain, "rejected_unsigned"),
            (wrong, ep_wrong, "rejected_bad_signature"),
        ):
            g.mav.manual_control_send(1, 0, 0, 800, 0, 0)
            g.mav.rc_channels_override_send(1, 1, 1500, 1500, 1900, 1500, 0, 0, 0, 0)
            g.mav.command_long_send(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0)
            g.mav.command_int_send(1, 1, 0, 400, 0, 0, 0, 0, 0, 0, 0, 0, 0)
            g.mav.param_set_send(1, 1, b"IN_FS_TIME", 2.0, M.MAV_PARAM_TYPE_REAL32)
            g.mav.param_request_read_send(1, 1, b"IN_FS_TIME", -1)
            if reason == "rejected_unsigned":  # unsigned read-only request: answered
                pv = g.pump(ep, lambda m: m.get_type() == "PARAM_VALUE")
                assert pv.param_value == pytest.approx(0.5)
            _poll_until(ep, lambda ep=ep, reason=reason: ep.stats()["counts"].get(reason, 0) >= 5)
            assert not ep.pilot_input().active[2] and ep.armed and ep.params["IN_FS_TIME"] == 0.5
            assert not of_type(g.received, "COMMAND_ACK")
            # telemetry keeps flowing
            g.pump(ep, lambda m: m.get_type() == "ATTITUDE")
        assert ep_plain.stats()["counts"]["rejected_unsigned"] == 5
        assert ep_wrong.stats()["counts"]["rejected_bad_signature"] == 6  # wrong key: even the read
        # the failsafe works with signing on
        ep_good.params.set("IN_FS_TIME", 0.1)
        time.sleep(0.15)
        ep_good.poll()
        assert ep_good.pilot_input().failsafe
    finally:
        for ep in eps:
            ep.close()
        for g in (good, plain, wrong):
            g.close()


def test_signing_rejects_replayed_frames(gcs, tmp_path):
    g = _signed_gcs(KEY)
    ep = MavlinkEndpoint(f"udpout:127.0.0.1:{g.port}", signing_key=KEY)
    try:
        connect(ep, g)
        frame = g.mav.manual_control_encode(1, 0, 0, 300, 0, 0).pack(g.mav)
        dest = ("127.0.0.1", ep.local_address[1])
        g.conn.port.sendto(frame, dest)
        _poll_until(ep, lambda: ep.stats()["counts"].get("input_manual_control", 0) == 1)
        g.conn.port.sendto(frame, dest)  # the same bytes again
        _poll_until(ep, lambda: ep.stats()["counts"].get("rejected_replay", 0) == 1)
        # a forged frame (right layout, wrong signature) does not advance the stream timestamp
        forged = bytearray(g.mav.manual_control_encode(1, 0, 0, 900, 0, 0).pack(g.mav))
        forged[-1] ^= 0xFF
        g.conn.port.sendto(bytes(forged), dest)
        _poll_until(ep, lambda: ep.stats()["counts"].get("rejected_bad_signature", 0) == 1)
        assert ep.pilot_input().coll == pytest.approx(0.3)
    finally:
        ep.close()
        g.close()


def test_signing_off_accepts_unsigned_and_signed(gcs, new_endpoint):
    ep = new_endpoint()
    connect(ep, gcs)
    gcs.mav.manual_control_send(1, 0, 0, 600, 0, 0)
    _poll_until(ep, lambda: ep.pilot_input().active[2])
    hb = gcs.pump(ep, lambda m: m.get_type() == "HEARTBEAT", timeout=2.5)
    assert not hb.get_header().incompat_flags & 1


# ------------------------------------------------------------------------------------------ transports
def test_udpin_replies_to_the_sender():
    ep = MavlinkEndpoint("udpin:127.0.0.1:0")
    g = Gcs(f"udpout:127.0.0.1:{ep.local_address[1]}")
    try:
        g.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = connect(ep, g)
        assert hb.type == M.MAV_TYPE_HELICOPTER
        assert ep.stats()["gcs_seen"] == ["255:190"]
    finally:
        ep.close()
        g.close()


def test_tcpin_and_tcp_client():
    ep = MavlinkEndpoint("tcpin:127.0.0.1:0")
    try:
        g = Gcs(f"tcp:127.0.0.1:{ep.local_address[1]}")
        g.mav.command_long_send(1, 1, 520, 0, 1, 0, 0, 0, 0, 0, 0)
        assert wait_ack(g, ep, 520).result == M.MAV_RESULT_ACCEPTED
        g.close()
    finally:
        ep.close()
    # the vehicle as a TCP client of a ground station's server; it connects without blocking
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    port = srv.getsockname()[1]
    srv.close()
    ep = MavlinkEndpoint(f"tcp:127.0.0.1:{port}")  # nobody listens yet: no error, retries
    try:
        t0 = time.perf_counter()
        for _ in range(5):
            ep.poll()
            ep.send_due(0.0, make_row())
        assert time.perf_counter() - t0 < 0.5
        g = Gcs(f"tcpin:127.0.0.1:{port}")
        hb = g.pump(ep, lambda m: m.get_type() == "HEARTBEAT", timeout=4.0)
        assert hb.type == M.MAV_TYPE_HELICOPTER
        assert ep.stats()["counts"]["tcp_connects"] >= 1
        g.close()
    finally:
        ep.close()


def test_socket_errors_are_counted_and_never_raise():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nobody listens there
    clk = ScriptedClock()
    ep = MavlinkEndpoint(f"udpout:127.0.0.1:{port}", clock=clk)
    try:
        for _ in range(20):
            ep.poll()
            ep.send_due(0.0, make_row())
            clk.t += 0.05
        assert ep.stats()["counts"]["tx_packets"] > 0
        ep._t.sock.close()  # the socket dies under the endpoint: every call now fails with EBADF
        for _ in range(20):
            ep.poll()
            ep.send_due(0.0, make_row())
            clk.t += 0.05
        c = ep.stats()["counts"]
        assert c["rx_errors"] > 0 and c["tx_errors"] > 0
        assert c.get("internal_errors", 0) == 0
    finally:
        ep.close()


# ------------------------------------------------------------------------------------------ fuzz / flood
def test_bounded_fuzz_garbage_bad_fields_and_flood(gcs, new_endpoint):
    rnd = random.Random(1234)
    ep = new_endpoint(max_messages=64, max_poll_s=0.001)
    connect(ep, gcs)
    mav, sock, dest = gcs.mav, gcs.conn.port, ("127.0.0.1", ep.local_address[1])
    poll_times = []

    def pump_all(seconds=3.0, until=None):
        end = time.monotonic() + seconds
        idle = 0
        while time.monotonic() < end:
            t0 = time.thread_time()  # CPU time: the endpoint's work, not the machine's other load
            n = ep.poll()
            poll_times.append(time.thread_time() - t0)
            ep.send_due(1.0, make_row())
            if until is not None and until():
                return
            idle = idle + 1 if n == 0 else 0
            if until is None and idle > 20:
                return
            time.sleep(0.0005)

    # 1. random bytes, including false frame starts
    for _ in range(100):
        blob = bytes(rnd.randrange(256) for _ in range(rnd.randrange(1, 600)))
        if rnd.random() < 0.5:
            blob = b"\xfd" + blob
        sock.sendto(blob, dest)
    pump_all()
    c = ep.stats()["counts"]
    assert c["garbage_bytes"] > 10_000 and c.get("malformed", 0) + c.get("unknown_msgid", 0) > 0

    # 2. valid frames with corrupted bytes (CRC failures), truncated frames
    good = mav.param_request_read_encode(1, 1, b"IN_FS_TIME", -1).pack(mav)
    for _ in range(50):
        bad = bytearray(good)
        bad[rnd.randrange(10, len(bad))] ^= 1 << rnd.randrange(8)
        sock.sendto(bytes(bad), dest)
        sock.sendto(bytes(good[: rnd.randrange(1, len(good))]), dest)
    pump_all()
    assert ep.stats()["counts"]["malformed"] >= 40

    # 3. valid messages with bad fields: wrong targets, out-of-range sticks, NaN/inf params and values
    mav_msgs = []
    for _ in range(300):
        k = rnd.randrange(5)
        if k == 0:
            mav_msgs.append(
                mav.manual_control_encode(
                    rnd.choice([1, 1, 2, 0]), *[rnd.randrange(-32768, 32768) for _ in range(4)], 0
                )
            )
        elif k == 1:
            mav_msgs.append(
                mav.rc_channels_override_encode(
                    rnd.choice([1, 3]), rnd.choice([0, 1, 5]), *[rnd.randrange(65536) for _ in range(8)]
                )
            )
        elif k == 2:
            p = [rnd.choice([float("nan"), float("inf"), -1e30, rnd.uniform(-1e6, 1e6)]) for _ in range(7)]
            mav_msgs.append(
                mav.command_long_encode(
                    rnd.choice([1, 0, 4]),
                    rnd.choice([1, 0, 7]),
                    rnd.choice([400, 176, 511, 512, 520, rnd.randrange(65536)]),
                    0,
                    *p,
                )
            )
        elif k == 3:
            name = rnd.choice([b"IN_FS_TIME", b"IN_COL_CH", b"SR_ATTITUDE", b"\xff\xfe junk", b""])
            val = rnd.choice([float("nan"), float("inf"), -5.0, 1e9, 0.3, 3.0])
            mav_msgs.append(mav.param_set_encode(1, 1, name, val, rnd.randrange(1, 11)))
        else:
            mav_msgs.append(mav.param_request_read_encode(1, 1, b"x" * 16, rnd.randrange(-5, 500)))
    for m in mav_msgs:
        sock.sendto(m.pack(mav), dest)
    pump_all()
    c = ep.stats()["counts"]
    assert c.get("internal_errors", 0) == 0 and c.get("handler_errors", 0) == 0
    assert c["wrong_target"] > 0 and c["input_out_of_range"] > 0
    assert all(math.isfinite(v) for v in ep.params.values.values())
    for name, v in ep.params.values.items():
        s = ep.params.specs[ep.params.index(name)]
        assert s.lo <= v <= s.hi
    pi = ep.pilot_input()
    assert all(math.isfinite(x) for x in (pi.lat, pi.lon, pi.coll, pi.ped))
    assert -1 <= pi.lat <= 1 and -1 <= pi.lon <= 1 and 0 <= pi.coll <= 1 and -1 <= pi.ped <= 1

    # 4. a flood: 3000 MANUAL_CONTROL packed 50 to a datagram (so the kernel keeps them all)
    n_before = ep.stats()["counts"].get("input_manual_control", 0)
    hits_before = ep.stats()["counts"].get("poll_budget_hits", 0)
    frames = [mav.manual_control_encode(1, 0, 0, 500, 0, 0).pack(mav) for _ in range(3000)]
    for i in range(0, 3000, 50):
        sock.sendto(b"".join(frames[i : i + 50]), dest)
    first = ep.poll()
    assert first <= 64  # the budget holds
    pump_all(10.0, until=lambda: ep.stats()["counts"].get("input_manual_control", 0) - n_before >= 3000)
    c = ep.stats()["counts"]
    assert c["input_manual_control"] - n_before == 3000
    assert c["poll_budget_hits"] > hits_before
    # 5. a flood of single-message datagrams: the kernel may drop some, nothing else happens
    n_before = ep.stats()["counts"]["input_manual_control"]
    for f in frames[:2000]:
        sock.sendto(f, dest)
    pump_all(5.0)
    got = ep.stats()["counts"]["input_manual_control"] - n_before
    assert 0 < got <= 2000
    # the endpoint still answers afterwards
    gcs.drain()
    mav.param_request_read_send(1, 1, b"IN_FS_TIME", -1)
    gcs.pump(ep, lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "IN_FS_TIME")
    # bounded work per poll: budget 1 ms + one message; generous for a loaded 2-core machine
    # (the budget is wall time, 1 ms, checked between frames; the CPU bound allows for one slow message
    # and a garbage collection; wall-clock maxima on this shared machine include preemption)
    assert max(poll_times) < 0.02, max(poll_times)
    assert float(np.median(poll_times)) < 0.002


# ------------------------------------------------------------------------------------------ CLI glue
def test_cli_options_build_the_endpoint(tmp_path):
    import argparse

    p = argparse.ArgumentParser()
    mv.add_arguments(p)
    assert mv.endpoint_from_args(p.parse_args([]), vehicle_schema(), 0.005) is None
    assert p.parse_args(["--mavlink"]).mavlink == "udpout:127.0.0.1:14550"
    (tmp_path / "k").write_bytes(bytes(32))
    args = p.parse_args(
        [
            "--mavlink",
            "udpin:127.0.0.1:0",
            "--mavlink-key",
            str(tmp_path / "k"),
            "--home",
            "47.5,11.25,700",
            "--mavlink-param",
            "IN_FS_TIME=1.5",
            "--mavlink-sysid",
            "3",
        ]
    )
    ep = mv.endpoint_from_args(args, vehicle_schema(), 0.005)
    try:
        assert ep.sysid == 3 and ep.home == (47.5, 11.25, 700.0) and ep.params["IN_FS_TIME"] == 1.5
        assert ep.stats()["signing"]
    finally:
        ep.close()
    for bad, what in [
        (["--mavlink-param", "IN_FS_TIME"], "NAME=VALUE"),
        (["--home", "1,2"], "LAT_DEG"),
        (["--mavlink-param", "IN_FS_TIME=99"], "IN_FS_TIME"),
    ]:
        with pytest.raises(ValueError, match=what):
            mv.endpoint_from_args(
                p.parse_args(["--mavlink", "udpin:127.0.0.1:0"] + bad), vehicle_schema(), 0.005
            )
