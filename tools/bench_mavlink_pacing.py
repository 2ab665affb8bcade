"""Benchmark: real-time pacing at 200 Hz with the MAVLink link active; prints JSON.

The loop paces an (optional) synthetic frame workload with :class:`sim.pacing.Pacer`, polls the
:class:`sim.io.mavlink.MavlinkEndpoint` and sends telemetry every frame. A ground station runs in a
separate process (pymavlink; so it does not share our GIL): it sends heartbeats at 1 Hz,
RC_CHANNELS_OVERRIDE at 10 Hz and MANUAL_CONTROL at 25 Hz (MAVProxy's and QGC's defaults), requests
the parameter list once, and counts what it receives. No physics: this measures the I/O and pacing part
of the real-time budget; the full loop's figure comes from ``helisim fly --realtime``.

    python tools/bench_mavlink_pacing.py --seconds 60 --rate-hz 200 [--work-us 0]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import textwrap
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import numpy as np  # noqa: E402

from sim.io.frame import vehicle_schema  # noqa: E402
from sim.io.mavlink import MavlinkEndpoint  # noqa: E402
from sim.pacing import Pacer  # noqa: E402

GCS = textwrap.dedent(
    """
    import json, os, sys, time
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil
    port, seconds = int(sys.argv[1]), float(sys.argv[2])
    c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    print("ready", flush=True)
    c.wait_heartbeat(timeout=10)
    counts, t0 = {}, time.monotonic()
    nxt = {"hb": t0, "rc": t0, "mc": t0}
    c.mav.param_request_list_send(1, 1)
    while time.monotonic() - t0 < seconds:
        now = time.monotonic()
        if now >= nxt["hb"]:
            c.mav.heartbeat_send(6, 8, 0, 0, 4); nxt["hb"] += 1.0
        if now >= nxt["rc"]:
            c.mav.rc_channels_override_send(1, 1, 1500, 1500, 1600, 1500, 0, 0, 0, 0); nxt["rc"] += 0.1
        if now >= nxt["mc"]:
            c.mav.manual_control_send(1, 0, 0, 600, 0, 0); nxt["mc"] += 0.04
        m = c.recv_match(blocking=True, timeout=0.005)
        while m is not None:
            counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
            m = c.recv_match(blocking=False)
    print(json.dumps(counts), flush=True)
    """
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate-hz", type=float, default=200.0)
    ap.add_argument("--work-us", type=float, default=0.0, help="synthetic busy work per frame [us]")
    ap.add_argument("--spin-us", type=float, default=500.0, help="pacer busy-wait before each deadline [us]")
    a = ap.parse_args(argv)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    gcs = subprocess.Popen(
        [sys.executable, "-c", GCS, str(port), str(a.seconds + 1.0)], stdout=subprocess.PIPE, text=True
    )
    gcs.stdout.readline()  # "ready": it is listening
    dt = 1.0 / a.rate_hz
    schema = vehicle_schema()
    row = np.zeros(len(schema))
    row[schema.index("q0")] = 1.0
    ep = MavlinkEndpoint(f"udpout:127.0.0.1:{port}", schema, frame_dt=dt)
    pacer = Pacer(dt, spin_s=a.spin_us * 1e-6)
    n = int(round(a.seconds / dt))
    work_ns = int(a.work_us * 1000)
    pacer.start()
    for k in range(n):
        t0 = time.perf_counter_ns()
        while time.perf_counter_ns() - t0 < work_ns:
            pass
        row[0] = k * dt
        ep.poll()
        ep.send_due(k * dt, row)
        pacer.wait_next()
    pacer.stop()
    pilot = ep.pilot_input()._asdict()
    out = {
        "command": " ".join(["python", "tools/bench_mavlink_pacing.py"] + (argv or sys.argv[1:])),
        "rate_hz": a.rate_hz,
        "work_us": a.work_us,
        "spin_us": a.spin_us,
        "load_average_1_5_15": os.getloadavg(),
        "cpus": os.cpu_count(),
        "pacing": pacer.stats(),
        "endpoint": ep.stats(),
    }
    ep.close()
    try:
        line = gcs.communicate(timeout=15)[0].strip().splitlines()
        out["gcs_received"] = json.loads(line[-1]) if line else None
    except (subprocess.TimeoutExpired, json.JSONDecodeError):
        gcs.kill()
        out["gcs_received"] = None
    out["endpoint"]["pilot_input_at_end"] = pilot
    print(json.dumps(out, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
