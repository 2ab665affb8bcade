"""Real time with a ground station: the full flight loop, paced, with a ground station flying it; prints JSON.

Flies a scenario (default ``scenarios/hover.toml``, full aeroelastic rotor, 200 Hz) for ``--duration-s``
(default 60 s) paced against the wall clock (:class:`sim.pacing.Pacer`, as ``helisim fly --realtime``),
with the MAVLink endpoint attached (as ``--mavlink``) and a ground station in a SEPARATE process flying
it (so it does not share our GIL):

- ``--gcs pymavlink`` (default): heartbeats at 1 Hz, the parameter list once, DO_SET_MODE to mode 1 (SAS:
  the pilot model stays on), then MANUAL_CONTROL at 25 Hz (QGC's default rate) holding the trim
  collective (the other axes left to the pilot model), and it counts what it receives;
- ``--gcs mavproxy``: MAVProxy headless (``mode 1``, ``param fetch``, ``rc 3 <trim PWM>`` at its 10 Hz);
- ``--gcs none``: the link sends telemetry to a port nobody listens on.

Prints one JSON object: the pacer's statistics (overruns, frame work time and wake jitter percentiles,
lateness, slip, real-time factor), the physics time per frame from the record (``frame_wall``
percentiles), the endpoint's counters, what the ground station received, and the load average of the
machine (the 2-core machine is shared: preemption shows in the tail). Not a test: run it by hand.

    python tools/realtime_mavlink.py [--duration-s 60] [--dt 0.005] [--gcs pymavlink|mavproxy|none]
        [--scenario scenarios/hover.toml] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

PEER = textwrap.dedent(
    """
    import json, os, sys, time
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil
    port, seconds, coll = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    M = c.mav
    print("ready", flush=True)
    hb = c.wait_heartbeat(timeout=120)
    if hb is None:
        print(json.dumps({"error": "no heartbeat"}), flush=True); sys.exit(1)
    M.param_request_list_send(1, 1)
    M.command_long_send(1, 1, 176, 0, 1, 1, 0, 0, 0, 0, 0)  # DO_SET_MODE custom mode 1 (SAS)
    counts, t0, z = {}, time.monotonic(), int(round(coll * 1000))
    nxt = {"hb": t0, "mc": t0}
    quiet_since = t0
    while time.monotonic() - t0 < seconds:
        now = time.monotonic()
        if now >= nxt["hb"]:
            M.heartbeat_send(6, 8, 0, 0, 4); nxt["hb"] += 1.0
        if now >= nxt["mc"]:
            M.manual_control_send(1, 32767, 32767, z, 32767, 0); nxt["mc"] += 0.04  # only the collective
        m = c.recv_match(blocking=True, timeout=0.005)
        if m is not None:
            quiet_since = now
        elif now - quiet_since > 3.0:
            break  # the flight is over
        while m is not None:
            counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
            m = c.recv_match(blocking=False)
    print(json.dumps(counts), flush=True)
    """
)


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _pct(x: np.ndarray) -> dict:
    if len(x) == 0:
        return {}
    p50, p90, p99, p999 = np.percentile(x, [50.0, 90.0, 99.0, 99.9])
    return {
        "p50": float(p50),
        "p90": float(p90),
        "p99": float(p99),
        "p99.9": float(p999),
        "max": float(x.max()),
    }


class _Lines:
    def __init__(self, proc):
        self.proc, self.out = proc, []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.out.append(line.rstrip())

    def wait_for(self, text, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(text in line for line in self.out):
                return True
            time.sleep(0.05)
        return False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default=str(REPO / "scenarios" / "hover.toml"))
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--dt", type=float, default=None, help="frame length [s] (default: the scenario's)")
    ap.add_argument("--gcs", choices=("pymavlink", "mavproxy", "none"), default="pymavlink")
    ap.add_argument("--out", default=None, help="also write the flight record here")
    args = ap.parse_args(argv)

    from sim.io.mavlink import MavlinkEndpoint
    from sim.loop import Flight
    from sim.pacing import Pacer
    from sim.scenario import load_scenario

    t_setup = time.perf_counter()
    sc = load_scenario(args.scenario)
    flight = Flight(sc, rotor="full", dt=args.dt, duration=args.duration_s)
    port = _free_udp_port()
    ep = MavlinkEndpoint(
        f"udpout:127.0.0.1:{port}",
        flight.schema,
        frame_dt=flight.dt,
        sas_available=flight.autopilot is not None,
    )
    flight.attach_ground_station(ep)
    coll = float(flight.trim_inceptors[2])
    peer = mp = None
    if args.gcs == "pymavlink":
        peer = subprocess.Popen(
            [sys.executable, "-c", PEER, str(port), str(args.duration_s + 30.0), str(coll)],
            stdout=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        peer.stdout.readline()  # "ready": listening
    elif args.gcs == "mavproxy":
        exe = shutil.which("mavproxy.py")
        if exe is None:
            print(
                "mavproxy.py not installed (pip install --no-deps MAVProxy==1.8.75 && "
                "pip install pyserial defusedxml pynmeagps)",
                file=sys.stderr,
            )
            return 2
        mp = subprocess.Popen(
            [exe, f"--master=udpin:127.0.0.1:{port}", "--no-state", "--cmd=set param_ftp 0"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,
        )
        mp_lines = _Lines(mp)
        pwm = int(round(1000 + 1000 * coll))

        def drive():  # MAVProxy's one-shot commands after it saw the vehicle (docs/mavlink.md, MAVProxy)
            if mp_lines.wait_for("Detected vehicle", 60.0):
                mp.stdin.write(f"mode 1\nparam fetch\nrc 3 {pwm}\n")
                mp.stdin.flush()

        threading.Thread(target=drive, daemon=True).start()
    setup_s = time.perf_counter() - t_setup

    pacer = Pacer(flight.dt)
    load0 = os.getloadavg()
    try:
        res = flight.run(out_dir=args.out, pacer=pacer)
    finally:
        ep.close()
    load1 = os.getloadavg()
    gcs_rx = None
    if peer is not None:
        try:
            out, _ = peer.communicate(timeout=10.0)
            gcs_rx = json.loads(out.strip().splitlines()[-1]) if out.strip() else None
        except (subprocess.TimeoutExpired, ValueError):
            peer.kill()
            peer.wait()
    if mp is not None:
        try:
            mp.stdin.close()
            mp.wait(5.0)
        except (OSError, subprocess.TimeoutExpired):
            mp.kill()
            mp.wait()
        gcs_rx = {"mavproxy_said": [ln for ln in mp_lines.out if "Received" in ln or "ACK" in ln][:5]}
    s = res.summary
    ml = s["mavlink"]
    fw = res.channel("frame_wall")[1:]
    report = {
        "scenario": sc.name,
        "rotor": s["rotor"],
        "status": s["status"],
        "sim_time_s": s["duration_s"],
        "dt_s": flight.dt,
        "frames": s["frames"],
        "setup_s": setup_s,
        "gcs": args.gcs,
        "pacing": s["pacing"],
        "physics_frame_time_s": _pct(fw),
        "frames_over_budget_physics": int(np.sum(fw > flight.dt)),
        "mavlink": {
            "rx_messages": ml["rx_messages"],
            "counts": {k: v for k, v in ml["counts"].items() if not k.startswith("tx_")},
            "tx_messages": ml["tx_messages"],
            "failsafe_events": ml["failsafe_events"],
            "poll_time_max_s": ml["poll_time_max_s"],
            "poll_time_mean_s": ml["poll_time_mean_s"],
        },
        "gcs_received": gcs_rx,
        "events": s["events"],
        "loadavg_before": load0,
        "loadavg_after": load1,
        "cpu_count": os.cpu_count(),
        "command": "python tools/realtime_mavlink.py " + " ".join(argv if argv is not None else sys.argv[1:]),
    }
    print(json.dumps(report, indent=2, default=str))
    return 0 if s["status"] != "failed" else 1


if __name__ == "__main__":
    sys.exit(main())
