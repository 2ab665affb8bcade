"""End to end: the flying simulator (``helisim fly --realtime --mavlink``) flown by a real ground station.

An independent ground-station client (MAVProxy 1.8.75, headless) connects on loopback,
downloads the parameters, sees the helicopter's attitude and position, sends stick input, and the
helicopter responds: collective up, it climbs. The effects are asserted from the simulator's OWN record
(``history.npz``, ``summary.json``), not from what MAVProxy believes.

The flight is ``scenarios/gcs_hover.toml`` (hover with the pilot model holding attitude, heading and
ground speeds; the collective open loop, at trim until the ground station moves it). MAVProxy switches the
vehicle to custom mode 1 (SAS: the pilot model stays on as stability augmentation and the ground-station
deflections are added; ``mode 1`` sends DO_SET_MODE with CUSTOM_MODE_ENABLED), then sends ``rc 3 1980``:
RC_CHANNELS_OVERRIDE at 10 Hz with channel 3 (collective, 1000..2000 us -> 0..1) at 0.98, the other
channels released (0). The trim collective of the Bo-105 in hover is about 0.88.

One-shot MAVProxy commands are sent through its stdin after it has detected the vehicle (``--cmd`` runs
them before the first heartbeat, when a ``udpin`` link has no peer yet: docs/mavlink.md, MAVProxy);
``set param_ftp 0`` makes ``param fetch`` use PARAM_REQUEST_LIST.

Install (as .ci/run does; the plain install pulls ~1 GB of GUI dependencies):
    pip install --no-deps MAVProxy==1.8.75 && pip install pyserial defusedxml pynmeagps

Wall time with a warm numba cache: ~20 s start-up (imports, trim) + 14 s of real-time flight. A cold cache
compiles the rotor kernels first (a minute or two on a loaded machine): the wait for the vehicle's first
heartbeat is generous for that reason only.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from sim.io.mavlink import default_param_specs
from sim.io.record import read_npz, read_summary

pytestmark = [pytest.mark.network, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[3]
MAVPROXY = shutil.which("mavproxy.py")
FLIGHT_S = 14.0  # simulated (and, paced, wall) seconds of flight
STARTUP_TIMEOUT_S = 300.0  # until the first heartbeat: imports + trim (+ numba compile on a cold cache)
STEP_TIMEOUT_S = 8.0  # each protocol step once connected (well inside the flight)
COLLECTIVE_PWM = 1980  # -> collective 0.98 (trim ~0.88)

needs_mavproxy = pytest.mark.skipif(
    MAVPROXY is None,
    reason="mavproxy.py not installed (pip install --no-deps MAVProxy==1.8.75 && "
    "pip install pyserial defusedxml pynmeagps)",
)


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class _Proc:
    """A subprocess whose merged stdout/stderr is collected line by line by a reader thread."""

    def __init__(self, argv, cwd, env=None, stdin=False):
        self.proc = subprocess.Popen(
            argv,
            stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            cwd=cwd,
            env=env,
            start_new_session=True,
        )
        self.out: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.out.append(line.rstrip())

    def said(self, pattern):
        """The first match of ``pattern`` in the output so far (or None)."""
        return next((m for line in list(self.out) if (m := re.search(pattern, line))), None)

    def all_said(self, pattern):
        return [m for line in list(self.out) if (m := re.search(pattern, line))]

    def send(self, *cmds):
        self.proc.stdin.write("".join(c + "\n" for c in cmds))
        self.proc.stdin.flush()

    def tail(self, n=40):
        return "\n".join(self.out[-n:])

    def running(self):
        return self.proc.poll() is None

    def stop(self, grace=5.0):
        """Close stdin (MAVProxy exits on EOF), then SIGTERM, then SIGKILL; only our own process group."""
        if self.proc.stdin is not None:
            try:
                self.proc.stdin.close()
            except (BrokenPipeError, OSError):
                pass
        for sig in (None, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            if sig is not None:
                try:
                    os.killpg(self.proc.pid, sig)
                except ProcessLookupError:
                    break
            try:
                self.proc.wait(grace)
            except subprocess.TimeoutExpired:
                pass
        self._reader.join(2.0)


def _wait(cond, timeout, what, *procs):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        for p in procs:
            if not p.running() and not cond():
                pytest.fail(f"{what}: process exited early ({p.proc.returncode}):\n{p.tail()}")
        time.sleep(0.05)
    pytest.fail(
        f"timed out ({timeout:.0f} s) waiting for {what}:\n" + "\n---\n".join(p.tail() for p in procs)
    )


def _row_at(t_rec, t):
    """Index of the recorded frame whose time is closest to ``t`` [s]."""
    return int(np.argmin(np.abs(t_rec - t)))


@needs_mavproxy
def test_mavproxy_flies_the_helicopter_collective_up_it_climbs(tmp_path):
    port = _free_udp_port()
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    fly = _Proc(
        [
            sys.executable,
            "-m",
            "sim.cli",
            "fly",
            str(REPO / "scenarios" / "gcs_hover.toml"),
            "--realtime",
            "--mavlink",
            f"udpout:127.0.0.1:{port}",
            "--duration-s",
            str(FLIGHT_S),
            "--out",
            str(out),
            "--no-progress",
            # a 2 s failsafe time: a stall of MAVProxy's 10 Hz override on a loaded machine must not trip the
            # failsafe in this test (the failsafe itself is tested in test_mavproxy.py and test_mavlink.py)
            "--mavlink-param",
            "IN_FS_TIME=2.0",
        ],
        cwd=REPO,
        env=env,
    )
    mp = _Proc(
        [MAVPROXY, f"--master=udpin:127.0.0.1:{port}", "--no-state", "--cmd=set param_ftp 0"],
        cwd=tmp_path,
        stdin=True,
    )
    try:
        _wait(lambda: mp.said(r"Detected vehicle 1:1"), STARTUP_TIMEOUT_S, "the vehicle's heartbeat", fly, mp)
        t_connected = time.monotonic()
        # one-shot commands only now that MAVProxy has the vehicle's address
        mp.send("param fetch", "mode 1")
        _wait(
            lambda: mp.said(r"Received (\d+) parameters"), STEP_TIMEOUT_S, "the parameter download", fly, mp
        )
        _wait(lambda: mp.said(r"DO_SET_MODE: ACCEPTED"), STEP_TIMEOUT_S, "the mode change", fly, mp)
        mp.send("status ATTITUDE", "status GLOBAL_POSITION_INT")
        _wait(
            lambda: mp.said(r"GLOBAL_POSITION_INT \{") and mp.said(r"ATTITUDE \{"),
            STEP_TIMEOUT_S,
            "attitude and position",
            fly,
            mp,
        )
        time.sleep(1.0)  # a stretch of hover before the stick input, visible in the record
        mp.send(f"rc 3 {COLLECTIVE_PWM}")
        t_stick = time.monotonic()
        # the flight ends by itself after FLIGHT_S of simulated time
        _wait(lambda: not fly.running(), FLIGHT_S + 60.0, "the end of the flight", mp)
    finally:
        mp.stop()
        fly.stop()
    print("MAVProxy said:\n" + mp.tail(60))
    print("helisim fly said:\n" + fly.tail(20))
    assert fly.proc.returncode == 0, fly.tail()
    assert t_stick - t_connected < FLIGHT_S - 4.0, "the stick input came too late to see a climb"

    # ---- what the ground station saw
    n_params = int(mp.said(r"Received (\d+) parameters").group(1))
    assert n_params == len(default_param_specs())  # every parameter (the fly CLI registers no extra ones)
    summary = read_summary(out / "summary.json")
    rec = read_npz(out / "history.npz")
    t = rec["t"]
    att = mp.said(r"ATTITUDE \{time_boot_ms : (\d+), roll : ([-\d.e]+), pitch : ([-\d.e]+), yaw : ([-\d.e]+)")
    assert att, mp.tail()
    k = _row_at(t, int(att.group(1)) / 1000.0)
    # MAVProxy's numbers are the simulator's attitude at that simulated time (float32 on the wire)
    for name, val in zip(("phi", "theta", "psi"), att.groups()[1:], strict=True):
        assert float(val) == pytest.approx(rec[name][k], abs=2e-4), (name, val, rec[name][k])
    gpi = mp.said(
        r"GLOBAL_POSITION_INT \{time_boot_ms : (\d+), lat : (-?\d+), lon : (-?\d+), alt : (-?\d+), "
        r"relative_alt : (-?\d+)"
    )
    assert gpi, mp.tail()
    k = _row_at(t, int(gpi.group(1)) / 1000.0)
    lat, lon, alt_mm, rel_mm = (int(x) for x in gpi.groups()[1:])
    assert rel_mm / 1000.0 == pytest.approx(rec["alt"][k], abs=0.01)  # height above home [m]
    assert (alt_mm - rel_mm) / 1000.0 == pytest.approx(89.0, abs=1e-3)  # home AMSL (default, EDVE)
    assert lat / 1e7 == pytest.approx(52.3192, abs=1e-4) and lon / 1e7 == pytest.approx(10.5561, abs=1e-4)

    # ---- what the simulator recorded: the override took the collective, and the helicopter climbed
    ev = [e for e in summary["events"] if e["event"].startswith("ground station in control")]
    assert ev and "rc_override" in ev[0]["event"], summary["events"]
    t_in = ev[0]["t"]
    assert 1.0 < t_in < FLIGHT_S - 4.0, t_in
    col, alt = rec["collective"], rec["alt"]
    before = t < t_in
    after = t > t_in + 1.0
    assert np.ptp(col[before]) < 1e-9 and 0.8 < col[0] < 0.95  # the trim collective (row 0) until then
    assert col[after] == pytest.approx(np.full(after.sum(), COLLECTIVE_PWM / 1000.0 - 1.0), abs=1e-3)
    assert np.ptp(alt[before]) < 0.5  # a steady hover before the input
    k_in = _row_at(t, t_in)
    climb = alt[-1] - alt[k_in]
    climb_rate_end = -rec["vd"][-1]
    print(
        f"RECORD: override at t = {t_in:.3f} s; collective {col[k_in - 1]:.4f} -> {col[-1]:.4f}; "
        f"alt {alt[k_in]:.2f} m -> {alt[-1]:.2f} m at t = {t[-1]:.2f} s (+{climb:.2f} m), "
        f"climb rate at the end {climb_rate_end:.2f} m/s"
    )
    assert climb > 3.0 and climb_rate_end > 1.0
    assert np.all(np.diff(alt[after]) > -1e-3)  # climbing throughout, no sink back

    # ---- the simulator's MAVLink statistics in the summary
    ml = summary["mavlink"]
    assert ml["rx_messages"].get("PARAM_REQUEST_LIST", 0) >= 1
    assert ml["counts"].get("gcs_heartbeats", 0) >= 1
    assert ml["commands"].get("176", ml["commands"].get(176, 0)) >= 1  # DO_SET_MODE
    n_over = ml["counts"].get("input_rc_override", 0)
    flown_after = t[-1] - t_in
    assert n_over >= 0.5 * 10.0 * flown_after, (n_over, flown_after)  # MAVProxy's 10 Hz override stream
    assert ml["failsafe_events"] == 0  # the link never dropped during the flight
    assert summary["pacing"]["frames"] == summary["frames"]
    print(
        f"SUMMARY: {n_params} parameters fetched, {n_over} RC_CHANNELS_OVERRIDE accepted, "
        f"rx {ml['rx_messages']}, pacing overruns {summary['pacing']['overruns']} "
        f"of {summary['pacing']['frames']} frames"
    )
    assert math.isfinite(summary["real_time_factor"])
