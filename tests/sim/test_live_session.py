"""A live session as a user runs it: ``helisim fly --realtime --mavlink`` in a subprocess, a real pymavlink
ground station on loopback, real signals.

SIGINT / SIGTERM end the flight at a frame boundary: exit 130 / 143, no traceback, the history and a summary
with status ``interrupted`` and the reason, the ground station told (a last heartbeat, POWEROFF).
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.sim.io.mavlink_helpers import mavutil

M = mavutil.mavlink
ROOT = Path(__file__).resolve().parents[2]


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _start_fly(tmp_path, port, *extra):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "sim.cli", "fly", "--realtime", "--no-progress", "--out", str(out),
           "--mavlink", f"udpin:127.0.0.1:{port}", *extra]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, out


def _gcs(port, sysid=255):
    g = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=190)
    return g


def _wait_vehicle(g, proc, timeout=240.0):
    """Heartbeats to the vehicle until it answers (startup: trim, compiled code from the cache)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        assert proc.poll() is None, proc.communicate()
        g.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        m = g.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if m is not None and m.get_srcSystem() == 1:
            return m
    raise AssertionError("the vehicle never sent a heartbeat")


def _fly_a_while(g, seconds, **mc):
    """Fly MANUAL_CONTROL at 20 Hz for ``seconds``; returns the heartbeats received."""
    beats = []
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        g.mav.manual_control_send(1, mc.get("x", 0), mc.get("y", 0), mc.get("z", 500), mc.get("r", 0), 0)
        m = g.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
        if m is not None and m.get_srcSystem() == 1:
            beats.append(m)
    return beats


def _last_heartbeats(g, timeout=5.0):
    beats, t_end = [], time.monotonic() + timeout
    while time.monotonic() < t_end:
        m = g.recv_match(type=["HEARTBEAT", "STATUSTEXT"], blocking=True, timeout=0.2)
        if m is not None:
            beats.append(m)
    return beats


@pytest.mark.parametrize(("sig", "code", "name"), [(signal.SIGINT, 130, "SIGINT"),
                                                   (signal.SIGTERM, 143, "SIGTERM")])
def test_a_signal_ends_a_realtime_ground_station_flight_cleanly(tmp_path, sig, code, name):
    port = _free_udp_port()
    proc, out = _start_fly(tmp_path, port)  # no duration: flies until stopped
    g = _gcs(port)
    try:
        _wait_vehicle(g, proc)
        _fly_a_while(g, 1.5)
        proc.send_signal(sig)
        tail = _last_heartbeats(g, timeout=3.0)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
        g.close()
    assert proc.returncode == code, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert name in stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted"
    assert name in s["reason"]
    assert any(name in e["event"] for e in s["events"])
    assert s["duration_s"] > 1.0
    assert s["mavlink"]["counts"]["input_manual_control"] > 5
    from sim.io.record import read_record

    h = read_record(out / "history.npz")
    stream = read_record(out / "history.arrows")
    assert len(h) == s["frames"] + 1 == len(stream)
    assert h["t"][-1] == pytest.approx(s["duration_s"])
    assert np.array_equal(h.data, stream.data, equal_nan=True)
    # the ground station was told: the last heartbeat says POWEROFF, a STATUSTEXT the reason
    hb = [m for m in tail if m.get_type() == "HEARTBEAT"]
    assert hb and hb[-1].system_status == M.MAV_STATE_POWEROFF
    texts = [m.text for m in tail if m.get_type() == "STATUSTEXT"]
    assert any("interrupted" in t for t in texts), texts


def test_a_second_system_is_ignored_and_counted_while_the_first_gcs_flies(tmp_path):
    """SYSID_MYGCS: the first ground station to send a heartbeat has control; a second system's
    MANUAL_CONTROL (full right roll, full down collective) is counted and changes nothing."""
    port = _free_udp_port()
    proc, out = _start_fly(tmp_path, port, "--duration-s", "inf")
    g1 = _gcs(port, sysid=255)
    g2 = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=77, source_component=190)
    try:
        _wait_vehicle(g1, proc)
        t_end = time.monotonic() + 2.0
        n2 = 0
        while time.monotonic() < t_end:
            g1.mav.manual_control_send(1, 0, 0, 500, 0, 0)
            for _ in range(10):
                g2.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                g2.mav.manual_control_send(1, 0, 1000, 0, 0, 0)
                n2 += 1
            time.sleep(0.05)
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
        g1.close()
        g2.close()
    assert proc.returncode == 130, stderr
    s = json.loads((out / "summary.json").read_text())
    mv = s["mavlink"]
    assert mv["my_gcs"] == 255
    assert mv["counts"]["ignored_not_my_gcs_MANUAL_CONTROL"] == n2
    from sim.io.record import read_record

    h = read_record(out / "history.npz")
    # the first GCS's centred sticks and mid collective were flown, never the second's full roll
    assert np.nanmax(np.abs(h["stick_lat"])) < 0.5
    assert np.nanmin(h["collective"][-100:]) > 0.4
