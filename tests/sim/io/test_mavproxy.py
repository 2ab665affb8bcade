"""A real, independent ground station (MAVProxy 1.8.75, headless) against the endpoint on loopback.

The vehicle side is driven by a paced 100 Hz loop sending frames of a state advanced here (the helicopter
loop does not exist yet; the end-to-end flight test with the vehicle responding is the lead's). MAVProxy
must: detect the vehicle from its heartbeat, download the parameters with PARAM_REQUEST_LIST
(``set param_ftp 0``, docs/mavlink.md, MAVProxy), show its attitude and position, set a parameter,
and its ``rc 3 1700`` override must reach the endpoint as collective input 0.7. When MAVProxy goes away
the link-loss failsafe must hold the trim collective.

Install (as in docs/mavlink.md; the plain install pulls ~1 GB of GUI dependencies):
    pip install --no-deps MAVProxy==1.8.75 && pip install pyserial defusedxml pynmeagps
"""

import hashlib
import math
import re
import shutil
import socket
import subprocess
import threading
import time

import pytest
from mavlink_helpers import make_row

from sim.io.mavlink import MavlinkEndpoint, ned_to_geodetic
from sim.pacing import Pacer

pytestmark = pytest.mark.network

MAVPROXY = shutil.which("mavproxy.py")
TIMEOUT_S = 40.0


def _free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


needs_mavproxy = pytest.mark.skipif(
    MAVPROXY is None,
    reason="mavproxy.py not installed (pip install --no-deps MAVProxy==1.8.75 && "
    "pip install pyserial defusedxml pynmeagps)",
)


class MavProxy:
    """``mavproxy.py`` as a subprocess listening on udpin:127.0.0.1:PORT, driven through its stdin."""

    def __init__(self, port, cwd):
        self.proc = subprocess.Popen(
            [MAVPROXY, f"--master=udpin:127.0.0.1:{port}", "--no-state", "--cmd=set param_ftp 0"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            cwd=cwd,
            start_new_session=True,
        )
        self.out: list[str] = []
        threading.Thread(target=self._reader, daemon=True).start()

    def _reader(self):
        for line in self.proc.stdout:
            self.out.append(line.rstrip())

    def said(self, pattern):
        return next((m for line in list(self.out) if (m := re.search(pattern, line))), None)

    def send(self, *cmds):
        self.proc.stdin.write("".join(c + "\n" for c in cmds))
        self.proc.stdin.flush()

    def tail(self):
        return "\n".join(self.out[-30:])

    def stop(self):
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()  # EOF: MAVProxy exits (exit code 1, docs/mavlink.md)
            except (BrokenPipeError, OSError):
                pass
            try:
                self.proc.wait(3.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)


@needs_mavproxy
def test_mavproxy_connects_downloads_params_and_flies_collective(tmp_path):
    port = _free_udp_port()
    home = dict(home_lat_deg=52.3192, home_lon_deg=10.5561, home_alt_m=89.0)
    ep = MavlinkEndpoint(f"udpout:127.0.0.1:{port}", frame_dt=0.01, **home)
    ep.set_trim(0.0, 0.0, 0.42, 0.0)
    mp = MavProxy(port, tmp_path)
    pacer = Pacer(0.01)
    pacer.start()
    t, step = 0.0, "wait_heartbeat"
    t_end = time.monotonic() + TIMEOUT_S
    t_closed = None
    try:
        while time.monotonic() < t_end:
            # the state we advance: flying north at 10 m/s, 130 m above home
            row = make_row(t=t, x_n=10.0 * t, y_e=0.0, vn=10.0, ve=0.0)
            ep.poll()
            ep.send_due(t, row)
            t += 0.01
            pacer.wait_next()
            if mp.proc.poll() is not None and step != "gone":
                pytest.fail(f"mavproxy exited early ({mp.proc.returncode}):\n{mp.tail()}")
            c = ep.stats()["counts"]
            if step == "wait_heartbeat" and c.get("gcs_heartbeats", 0) > 0:
                # one-shot commands only now: MAVProxy knows where we are (docs/mavlink.md)
                mp.send("param fetch", "rc 3 1700")
                step = "wait_params"
            elif (
                step == "wait_params" and mp.said(r"Received (\d+) parameters") and ep.pilot_input().active[2]
            ):
                coll_seen = ep.pilot_input()
                mp.send("param set IN_FS_TIME 0.8", "status ATTITUDE", "status GLOBAL_POSITION_INT")
                step = "wait_status"
            elif (
                step == "wait_status"
                and mp.said(r"GLOBAL_POSITION_INT \{")
                and abs(ep.params["IN_FS_TIME"] - 0.8) < 1e-6  # float32 on the wire
                and c.get("input_rc_override", 0) >= 5  # the override is a stream (10 Hz), not a one-shot
            ):
                mp.stop()  # MAVProxy exits and its override stream stops
                t_closed = time.monotonic()
                step = "gone"
            elif step == "gone" and (ep.pilot_input().failsafe or time.monotonic() - t_closed > 5.0):
                break
        else:
            pytest.fail(f"timed out in step {step}:\n{mp.tail()}")
    finally:
        mp.stop()
        ep.close()

    stats = ep.stats()
    # connected: it saw our heartbeat, we saw its heartbeats and requests
    assert mp.said(r"Detected vehicle 1:1"), mp.tail()
    assert stats["counts"]["gcs_heartbeats"] >= 1
    assert stats["rx_messages"].get("PARAM_REQUEST_LIST", 0) >= 1
    # the parameter download completed, with every parameter
    assert int(mp.said(r"Received (\d+) parameters").group(1)) == len(ep.params)
    # it displayed our attitude and position
    att = mp.said(r"ATTITUDE \{.*roll : ([-\d.e]+), pitch : ([-\d.e]+), yaw : ([-\d.e]+)")
    assert att and [float(x) for x in att.groups()] == pytest.approx([0.10, -0.05, 1.0], abs=1e-6)
    gpi = mp.said(
        r"GLOBAL_POSITION_INT \{.*lat : (-?\d+), lon : (-?\d+), alt : (-?\d+), relative_alt : (-?\d+)"
    )
    lat, lon, alt, rel = (int(x) for x in gpi.groups())
    assert lat > 523192000 and abs(lon - 105561000) <= 1  # north of home, on the home meridian
    x_seen = (lat / 1e7 - 52.3192) / (ned_to_geodetic(1.0, 0.0, 52.3192, 10.5561)[0] - 52.3192)
    assert 0.0 < x_seen <= 10.0 * t + 1.0
    assert rel == 130_000 and alt == 219_000  # 130 m above home at 89 m AMSL
    # its parameter set reached us, and its `rc 3 1700` arrived as collective 0.7 on channel 3
    assert ep.params["IN_FS_TIME"] == pytest.approx(0.8) and stats["counts"]["params_set"] >= 1
    assert stats["rx_messages"]["RC_CHANNELS_OVERRIDE"] >= 5
    assert stats["counts"]["input_rc_override"] >= 5
    assert coll_seen.source == "rc_override" and coll_seen.coll == pytest.approx(0.7)
    assert coll_seen.active == (False, False, True, False)  # the channels it did not set were released
    # when MAVProxy went away the failsafe held the trim collective, as reported
    pi = ep.pilot_input()
    assert pi.failsafe and pi.source == "rc_override" and math.isclose(pi.coll, 0.42)
    assert stats["failsafe_events"] == 1


@needs_mavproxy
def test_mavproxy_signing_interoperates(tmp_path):
    """MAVProxy's own MAVLink 2 signing (``signing key PASSPHRASE``: key = sha256(passphrase)) against ours:
    its unsigned override is rejected, its signed one accepted; it accepts our signed telemetry."""
    passphrase = "helisim-test"
    port = _free_udp_port()
    ep = MavlinkEndpoint(f"udpout:127.0.0.1:{port}", signing_key=hashlib.sha256(passphrase.encode()).digest())
    mp = MavProxy(port, tmp_path)
    pacer = Pacer(0.01)
    pacer.start()
    t, step = 0.0, "wait_heartbeat"
    t_end = time.monotonic() + TIMEOUT_S
    try:
        while time.monotonic() < t_end:
            ep.poll()
            ep.send_due(t, make_row(t=t))
            t += 0.01
            pacer.wait_next()
            if mp.proc.poll() is not None:
                pytest.fail(f"mavproxy exited early ({mp.proc.returncode}):\n{mp.tail()}")
            c = ep.stats()["counts"]
            if step == "wait_heartbeat" and c.get("gcs_heartbeats", 0) > 0:
                mp.send("rc 3 1300")  # unsigned: must be refused
                step = "unsigned"
            elif step == "unsigned" and c.get("rejected_unsigned", 0) >= 3:
                assert not ep.pilot_input().active[2]
                mp.send(f"signing key {passphrase}", "rc 3 1700")
                step = "signed"
            elif step == "signed" and ep.pilot_input().active[2] and c.get("input_rc_override", 0) >= 3:
                mp.send("status HEARTBEAT")
                step = "status"
            elif step == "status" and mp.said(r"HEARTBEAT \{"):
                pi = ep.pilot_input()  # now, before MAVProxy stops (then the failsafe would hold trim)
                break
        else:
            pytest.fail(f"timed out in step {step}:\n{mp.tail()}")
    finally:
        mp.stop()
        ep.close()
    assert pi.coll == pytest.approx(0.7) and pi.source == "rc_override" and not pi.failsafe
    assert ep.stats()["counts"].get("rejected_bad_signature", 0) == 0
    assert mp.said(r"Setup signing key")
