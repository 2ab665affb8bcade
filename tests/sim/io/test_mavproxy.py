"""A real, independent ground station (MAVProxy 1.8.75, headless) against the endpoint on loopback.

The vehicle side is driven by a paced 100 Hz loop sending frames of a state advanced here (the helicopter
loop does not exist yet; the end-to-end flight test with the vehicle responding is the lead's). MAVProxy
must: detect the vehicle from its heartbeat, download the parameters with PARAM_REQUEST_LIST
(``set param_ftp 0``, ecosystem.md §2.2 pitfall 2), show its attitude and position, set a parameter,
and its ``rc 3 1700`` override must reach the endpoint as collective input 0.7. When MAVProxy goes away
the link-loss failsafe must hold the trim collective.

Install (as in ecosystem.md; the plain install pulls ~1 GB of GUI dependencies):
    pip install --no-deps MAVProxy==1.8.75 && pip install pyserial defusedxml pynmeagps
"""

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


@pytest.mark.skipif(
    MAVPROXY is None,
    reason="mavproxy.py not installed (pip install --no-deps MAVProxy==1.8.75 && "
    "pip install pyserial defusedxml pynmeagps)",
)
def test_mavproxy_connects_downloads_params_and_flies_collective(tmp_path):
    port = _free_udp_port()
    ep = MavlinkEndpoint(
        f"udpout:127.0.0.1:{port}", frame_dt=0.01, home_lat_deg=52.3192, home_lon_deg=10.5561
    )
    ep.set_trim(0.0, 0.0, 0.42, 0.0)
    proc = subprocess.Popen(
        [MAVPROXY, f"--master=udpin:127.0.0.1:{port}", "--no-state", "--cmd=set param_ftp 0"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
        cwd=tmp_path,
        start_new_session=True,
    )
    out: list[str] = []

    def reader():
        for line in proc.stdout:
            out.append(line.rstrip())

    threading.Thread(target=reader, daemon=True).start()

    def said(pattern):
        return next((m for line in list(out) if (m := re.search(pattern, line))), None)

    def send(*cmds):
        proc.stdin.write("".join(c + "\n" for c in cmds))
        proc.stdin.flush()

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
            if proc.poll() is not None and step != "gone":
                pytest.fail(f"mavproxy exited early ({proc.returncode}):\n" + "\n".join(out[-30:]))
            c = ep.stats()["counts"]
            if step == "wait_heartbeat" and c.get("gcs_heartbeats", 0) > 0:
                # one-shot commands only now: MAVProxy knows where we are (ecosystem.md §2.2 pitfall 1)
                send("param fetch", "rc 3 1700")
                step = "wait_params"
            elif step == "wait_params" and said(r"Received (\d+) parameters") and ep.pilot_input().active[2]:
                coll_seen = ep.pilot_input()
                send("param set IN_FS_TIME 0.8", "status ATTITUDE", "status GLOBAL_POSITION_INT")
                step = "wait_status"
            elif (
                step == "wait_status"
                and said(r"GLOBAL_POSITION_INT \{")
                and abs(ep.params["IN_FS_TIME"] - 0.8) < 1e-6  # float32 on the wire
                and c.get("input_rc_override", 0) >= 5  # the override is a stream (10 Hz), not a one-shot
            ):
                proc.stdin.close()  # EOF: MAVProxy exits and its override stream stops
                t_closed = time.monotonic()
                step = "gone"
            elif step == "gone" and (ep.pilot_input().failsafe or time.monotonic() - t_closed > 5.0):
                break
        else:
            pytest.fail(f"timed out in step {step}:\n" + "\n".join(out[-30:]))
    finally:
        if proc.poll() is None:
            try:
                proc.stdin.close()
            except (BrokenPipeError, OSError):
                pass
            try:
                proc.wait(3.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5.0)
        ep.close()

    stats = ep.stats()
    # connected: it saw our heartbeat, we saw its heartbeats and requests
    assert said(r"Detected vehicle 1:1"), out[-30:]
    assert stats["counts"]["gcs_heartbeats"] >= 1
    assert stats["rx_messages"].get("PARAM_REQUEST_LIST", 0) >= 1
    # the parameter download completed, with every parameter
    assert int(said(r"Received (\d+) parameters").group(1)) == len(ep.params)
    # it displayed our attitude and position
    att = said(r"ATTITUDE \{.*roll : ([-\d.e]+), pitch : ([-\d.e]+), yaw : ([-\d.e]+)")
    assert att and [float(x) for x in att.groups()] == pytest.approx([0.10, -0.05, 1.0], abs=1e-6)
    gpi = said(r"GLOBAL_POSITION_INT \{.*lat : (-?\d+), lon : (-?\d+), alt : (-?\d+), relative_alt : (-?\d+)")
    lat, lon, alt, rel = (int(x) for x in gpi.groups())
    assert lat > 523192000 and abs(lon - 105561000) <= 1  # north of home, on the home meridian
    x_seen = (lat / 1e7 - 52.3192) / (ned_to_geodetic(1.0, 0.0, 52.3192, 10.5561)[0] - 52.3192)
    assert 0.0 < x_seen <= 10.0 * t + 1.0
    assert rel == 130_000 and alt == 219_000  # 130 m above home at 89 m AMSL
    # its parameter set reached us, and its `rc 3 1700` arrived as collective 0.7 on channel 3
    assert ep.params["IN_FS_TIME"] == pytest.approx(0.8) and stats["counts"]["params_set"] >= 1
    assert stats["rx_messages"]["RC_CHANNELS_OVERRIDE"] >= 5, stats
    assert stats["counts"]["input_rc_override"] >= 5
    assert coll_seen.source == "rc_override" and coll_seen.coll == pytest.approx(0.7)
    assert coll_seen.active == (False, False, True, False)  # the channels it did not set were released
    # when MAVProxy went away the failsafe held the trim collective, as reported
    pi = ep.pilot_input()
    assert pi.failsafe and pi.source == "rc_override" and math.isclose(pi.coll, 0.42)
    assert stats["failsafe_events"] == 1
