"""The endpoint with its receive thread (``receive_thread=True``, what ``helisim fly --mavlink`` uses), with
real pymavlink senders on loopback: the frame's poll takes only the newest pilot input of the ground station
in control (SYSID_MYGCS), a second system's control and garbage are dropped on the thread, counted."""

import os
import socket
import time

import pytest

from sim.io.mavlink import MavlinkEndpoint
from tests.sim.io.mavlink_helpers import mavutil

M = mavutil.mavlink


def _sender(port, sysid):
    return mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=190)


def _until(cond, timeout=5.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return True
        time.sleep(0.01)
    return False


@pytest.fixture
def endpoint():
    ep = MavlinkEndpoint("udpin:127.0.0.1:0", receive_thread=True)
    yield ep
    ep.close()


def test_the_thread_hands_the_frame_the_newest_input_of_the_gcs_in_control(endpoint):
    ep = endpoint
    port = ep.local_address[1]
    g1, g2 = _sender(port, 255), _sender(port, 42)
    try:
        g1.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # the first GCS: in control
        assert _until(lambda: ep.my_gcs == 255)
        g2.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        for x in (100, 200, 300):  # several before the frame polls: only the newest is acted on
            g1.mav.manual_control_send(1, x, 0, 500, 0, 0)
        for _ in range(50):
            g2.mav.manual_control_send(1, -1000, 1000, 0, 0, 0)
            g2.mav.param_set_send(1, 1, b"IN_FS_TIME", 5.0, M.MAV_PARAM_TYPE_REAL32)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _ in range(20):
            s.sendto(os.urandom(1000), ("127.0.0.1", port))
        s.close()
        assert _until(lambda: ep.counts["ignored_not_my_gcs"] >= 100 and ep.counts["garbage_bytes"] > 0)
        assert _until(lambda: "MANUAL_CONTROL" in ep._latest)
        time.sleep(0.05)
        n = ep.poll()
        gi = ep.pilot_input()
        assert n >= 1 and gi.lon == pytest.approx(0.3) and gi.coll == pytest.approx(0.5)  # x=300: the newest
        assert ep.counts["input_manual_control"] == 1 and ep.counts["input_superseded"] == 2
        assert ep.counts["ignored_not_my_gcs_MANUAL_CONTROL"] == 50
        assert ep.counts["ignored_not_my_gcs_PARAM_SET"] == 50
        assert ep.params["IN_FS_TIME"] == 0.5  # the second system's PARAM_SET changed nothing
        st = ep.stats()
        assert st["receive_thread"] and st["my_gcs"] == 255
        assert ep.params["SYSID_MYGCS"] == 255
    finally:
        g1.close()
        g2.close()


def test_a_configured_gcs_id_is_the_only_one_obeyed():
    ep = MavlinkEndpoint("udpin:127.0.0.1:0", receive_thread=True, my_gcs=42)
    port = ep.local_address[1]
    g1, g2 = _sender(port, 255), _sender(port, 42)
    try:
        g1.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        g1.mav.manual_control_send(1, 1000, 0, 0, 0, 0)
        g2.mav.manual_control_send(1, -500, 0, 800, 0, 0)
        assert _until(lambda: "MANUAL_CONTROL" in ep._latest and ep.counts["ignored_not_my_gcs"] == 1)
        ep.poll()
        gi = ep.pilot_input()
        assert gi.lon == pytest.approx(-0.5) and gi.coll == pytest.approx(0.8) and ep.my_gcs == 42
    finally:
        g1.close()
        g2.close()
        ep.close()
    assert not ep.receiving


def test_with_signing_an_unsigned_sender_neither_flies_nor_becomes_the_gcs_in_control():
    """Signing on: an unsigned ground station that sends its heartbeat first does not become SYSID_MYGCS
    (it would lock the real one out); its control is rejected and counted; the signed one flies."""
    import hashlib

    key = hashlib.sha256(b"helisim thread test key").digest()
    ep = MavlinkEndpoint("udpin:127.0.0.1:0", receive_thread=True, signing_key=key)
    port = ep.local_address[1]
    plain, good = _sender(port, 42), _sender(port, 255)
    good.setup_signing(key, sign_outgoing=True)
    try:
        plain.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        for _ in range(5):
            plain.mav.manual_control_send(1, 1000, 1000, 0, 0, 0)
        assert _until(lambda: ep.counts["rejected_unsigned"] == 5 and ep.counts["gcs_heartbeats"] >= 1)
        ep.poll()
        assert ep.my_gcs == 0 and not any(ep.pilot_input().active)
        good.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert _until(lambda: ep.my_gcs == 255)
        good.mav.manual_control_send(1, -400, 0, 700, 0, 0)
        assert _until(lambda: "MANUAL_CONTROL" in ep._latest)
        ep.poll()
        gi = ep.pilot_input()
        assert gi.lon == pytest.approx(-0.4) and gi.coll == pytest.approx(0.7)
        assert ep.counts["rejected_unsigned"] == 5 and ep.counts["input_manual_control"] == 1
    finally:
        plain.close()
        good.close()
        ep.close()
