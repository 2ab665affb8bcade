"""``helisim bench --soak S [--flood KIND]``: a live session of S seconds, measured from outside.

The flight is the user's command, ``helisim fly --realtime --mavlink udpin:... --rerun FILE.rrd[,connect]``,
in a process of its own. This process is its ground station (pymavlink: a heartbeat at 1 Hz and
MANUAL_CONTROL at 25 Hz with every axis "not controlled", so that the scenario's pilot model holds the
hover for as long as the soak lasts) and samples the flight
process's resident memory (``/proc/PID/status``, VmRSS) every second. A live Rerun viewer is a headless
``rerun --serve-grpc`` when the Rerun CLI is there. With ``--flood`` a third process sends, at the
vehicle's port:

- ``garbage``: random datagrams of 1 kB at ``--flood-rate`` bytes per second (default 1 MB/s);
- ``valid``: well-formed MAVLink 2 from a second system (id 77): MANUAL_CONTROL, RC_CHANNELS_OVERRIDE,
  PARAM_SET, COMMAND_LONG and HEARTBEAT in turn, at ``--flood-rate`` messages per second (default 5000);
- ``mixed``: both, each at half its default rate.

The JSON: the flight's pacing (overruns, of which ``overruns_waiting`` spent waiting rather than
computing, frame time, frame CPU time and lateness percentiles, slip), the machine's load during the soak
(the 1-minute load average at the start, the end, its mean and maximum; the share of the time some task
waited for a CPU, from ``/proc/pressure/cpu``; the flight process's CPU use), the resident memory
(after the warm-up, at the end, the growth between and the slope of a straight line fitted after the
warm-up, MB per hour), the link's counters, the flood actually sent. The first ``WARMUP_S`` seconds
(startup, first allocations) are not counted in the growth.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
WARMUP_S = 10.0
INT16_MAX = 32767
FLOOD_KINDS = ("garbage", "valid", "mixed")
DEFAULT_RATE = {"garbage": 1_000_000.0, "valid": 5000.0}

_FLOOD = textwrap.dedent(
    """
    import json, os, socket, sys, time
    os.environ["MAVLINK20"] = "1"
    from pymavlink.dialects.v20 import all as M
    port, kind, garbage_bps, valid_hz, seconds = (int(sys.argv[1]), sys.argv[2], float(sys.argv[3]),
                                                  float(sys.argv[4]), float(sys.argv[5]))
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dst = ("127.0.0.1", port)
    mav = M.MAVLink(None, srcSystem=77, srcComponent=190)
    msgs = [mav.manual_control_encode(1, 0, 1000, 0, 0, 0),
            mav.rc_channels_override_encode(1, 1, 2000, 1000, 1000, 1500, 0, 0, 0, 0),
            mav.param_set_encode(1, 1, b"IN_FS_TIME", 5.0, M.MAV_PARAM_TYPE_REAL32),
            mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0),
            mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)]
    valid = [bytes(m.pack(mav)) for m in msgs]
    rnd = os.urandom(1 << 20)
    slot = 0.01
    n_g = garbage_bps * slot / 1024.0
    n_v = valid_hz * slot
    sent = {"garbage_bytes": 0, "garbage_datagrams": 0, "valid_messages": 0, "errors": 0}
    print("ready", flush=True)
    t0 = time.perf_counter()
    acc_g = acc_v = 0.0
    k = 0
    while True:
        now = time.perf_counter()
        if now - t0 >= seconds:
            break
        acc_g += n_g
        acc_v += n_v
        try:
            while acc_g >= 1.0:
                off = (k * 1031) % ((1 << 20) - 1024)
                s.sendto(rnd[off:off + 1024], dst)
                sent["garbage_bytes"] += 1024
                sent["garbage_datagrams"] += 1
                acc_g -= 1.0
                k += 1
            while acc_v >= 1.0:
                s.sendto(valid[k % len(valid)], dst)
                sent["valid_messages"] += 1
                acc_v -= 1.0
                k += 1
        except OSError:
            sent["errors"] += 1
        k += 1
        nxt = t0 + slot * (int((time.perf_counter() - t0) / slot) + 1)
        time.sleep(max(0.0, nxt - time.perf_counter()))
    sent["seconds"] = time.perf_counter() - t0
    print(json.dumps(sent), flush=True)
    """
)


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _heartbeat(gcs) -> None:
    from pymavlink import mavutil

    gcs.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def _rss_kb(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def _machine_sample() -> dict:
    """The machine's load now: the 1-minute load average and the CPU pressure stall counter
    (``/proc/pressure/cpu`` "some": microseconds during which a runnable task waited for a CPU)."""
    out = {"load1": os.getloadavg()[0], "cpu_stall_us": None}
    try:
        for line in Path("/proc/pressure/cpu").read_text().splitlines():
            if line.startswith("some"):
                out["cpu_stall_us"] = int(line.rsplit("total=", 1)[1])
    except (OSError, ValueError, IndexError):
        pass
    return out


def _process_cpu(pid: int) -> dict | None:
    """A process's CPU time [s] (user + system, all threads) and its involuntary context switches."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        tick = os.sysconf("SC_CLK_TCK")
        cpu = (int(fields[11]) + int(fields[12])) / tick
        nvcs = None
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("nonvoluntary_ctxt_switches:"):
                nvcs = int(line.split()[1])
        return {"cpu_s": cpu, "nonvoluntary_switches": nvcs}
    except (OSError, ValueError, IndexError):
        return None


def _load_summary(start: dict, end: dict, load1: list, wall: float, cpu0, cpu1) -> dict:
    stall = None
    if start["cpu_stall_us"] is not None and end["cpu_stall_us"] is not None and wall > 0:
        stall = (end["cpu_stall_us"] - start["cpu_stall_us"]) / 1e6 / wall
    flight = None
    if cpu0 and cpu1 and wall > 0:
        flight = {"cpu_fraction": (cpu1["cpu_s"] - cpu0["cpu_s"]) / wall,
                  "nonvoluntary_switches_per_s": None if cpu0["nonvoluntary_switches"] is None else
                  (cpu1["nonvoluntary_switches"] - cpu0["nonvoluntary_switches"]) / wall}
    return {"cores": os.cpu_count(), "loadavg_1min_start": start["load1"], "loadavg_1min_end": end["load1"],
            "loadavg_1min_mean": float(np.mean(load1)) if load1 else None,
            "loadavg_1min_max": float(np.max(load1)) if load1 else None,
            "cpu_pressure_some": stall, "flight_process": flight}


def _viewer(tmp: Path):
    """A headless Rerun viewer (``rerun --serve-grpc``) on a free port, or (None, None)."""
    from sim.io.telemetry import rerun_executable

    exe = rerun_executable()
    if exe is None:
        return None, None
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    p = subprocess.Popen([exe, "--serve-grpc", "--port", str(port), "--bind", "127.0.0.1",
                          "--server-memory-limit", "64MiB"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), 0.1).close()
            return p, f"connect=rerun+http://127.0.0.1:{port}/proxy"
        except OSError:
            time.sleep(0.05)
    p.kill()
    return None, None


def soak(seconds: float, flood: str | None = None, flood_rate: float | None = None,
         scenario: str | None = None, out_dir: str | None = None, progress=None) -> dict:
    """Fly ``seconds`` of a paced session with a ground station, Rerun (file and, with the Rerun CLI, a
    live viewer) and an optional flood; the measurements as a dict (module docstring)."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    if flood is not None and flood not in FLOOD_KINDS:
        raise ValueError(f"--flood {flood!r}: one of {', '.join(FLOOD_KINDS)}")
    if not (seconds > 0 and np.isfinite(seconds)):
        raise ValueError(f"--soak {seconds!r}: a positive number of seconds")
    garbage_bps = valid_hz = 0.0
    if flood in ("garbage", "mixed"):
        garbage_bps = flood_rate if (flood_rate and flood == "garbage") else DEFAULT_RATE["garbage"]
    if flood in ("valid", "mixed"):
        valid_hz = flood_rate if (flood_rate and flood == "valid") else DEFAULT_RATE["valid"]
    if flood == "mixed":
        garbage_bps, valid_hz = garbage_bps / 2, valid_hz / 2
    tmp = Path(out_dir) if out_dir else Path(tempfile.mkdtemp(prefix="helisim-soak-"))
    tmp.mkdir(parents=True, exist_ok=True)
    port = _free_udp_port()
    viewer, live = _viewer(tmp)
    targets = str(tmp / "soak.rrd") + (f",{live}" if live else "")
    cmd = [sys.executable, "-m", "sim.cli", "fly", *([scenario] if scenario else []), "--realtime",
           "--no-progress", "--duration-s", "inf", "--out", str(tmp / "run"),
           "--mavlink", f"udpin:127.0.0.1:{port}", "--rerun", targets]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    fl = None
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    samples: list[tuple[float, int]] = []
    sent = None
    try:
        t_wait = time.monotonic() + 600.0
        while True:  # until the vehicle answers (startup: the trim, the compiled code from its cache)
            if proc.poll() is not None or time.monotonic() > t_wait:
                raise RuntimeError(f"the flight did not start: {proc.communicate()[1][-2000:]}")
            _heartbeat(gcs)
            m = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if m is not None and m.get_srcSystem() == 1:
                break
        if flood:
            fl = subprocess.Popen([sys.executable, "-c", _FLOOD, str(port), flood, str(garbage_bps),
                                   str(valid_hz), str(seconds)], stdout=subprocess.PIPE, text=True)
            fl.stdout.readline()
        t0 = time.monotonic()
        m0, cpu0, load1 = _machine_sample(), _process_cpu(proc.pid), []
        next_hb = next_mc = next_rss = t0
        while (now := time.monotonic()) - t0 < seconds:
            if proc.poll() is not None:
                raise RuntimeError(f"the flight ended early: {proc.communicate()[1][-2000:]}")
            if now >= next_hb:
                _heartbeat(gcs)
                next_hb += 1.0
            if now >= next_mc:  # the link active, the pilot model flying: every axis "not controlled"
                gcs.mav.manual_control_send(1, INT16_MAX, INT16_MAX, INT16_MAX, INT16_MAX, 0)
                next_mc += 0.04
            if now >= next_rss:
                kb = _rss_kb(proc.pid)
                if kb is not None:
                    samples.append((now - t0, kb))
                load1.append(os.getloadavg()[0])
                next_rss += 1.0
                if progress is not None:
                    progress(now - t0, kb)
            while gcs.recv_match(blocking=False) is not None:  # drain the telemetry
                pass
            time.sleep(0.005)
        wall = time.monotonic() - t0
        m1, cpu1 = _machine_sample(), _process_cpu(proc.pid)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=300)
        if fl is not None:
            sent = json.loads(fl.communicate(timeout=60)[0].strip().splitlines()[-1])
    finally:
        for p in (proc, fl, viewer):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
        gcs.close()
    summary = json.loads((tmp / "run" / "summary.json").read_text())
    pc = summary.get("pacing") or {}
    t = np.array([s[0] for s in samples])
    rss = np.array([s[1] for s in samples], float) / 1024.0
    after = t >= min(WARMUP_S, 0.2 * seconds)
    growth = slope = None
    if after.sum() >= 2:
        growth = float(rss[after][-1] - rss[after][0])
        slope = float(np.polyfit(t[after], rss[after], 1)[0] * 3600.0)
    mv = summary.get("mavlink") or {}
    res = {
        "soak_s": seconds,
        "flood": flood,
        "flood_rate": {"garbage_bytes_per_s": garbage_bps, "valid_messages_per_s": valid_hz},
        "flood_sent": sent,
        "live_viewer": live is not None,
        "exit_code": proc.returncode,
        "status": summary.get("status"),
        "flown_s": summary.get("duration_s"),
        "frames": pc.get("frames"),
        "dt_s": pc.get("dt_s"),
        "overruns": pc.get("overruns"),
        "overruns_waiting": pc.get("overruns_waiting"),
        "max_lateness_s": pc.get("max_lateness_s"),
        "lateness_s": pc.get("lateness_s"),
        "frame_time_s": pc.get("frame_time_s"),
        "frame_cpu_s": pc.get("frame_cpu_s"),
        "jitter_s": pc.get("jitter_s"),
        "slip_s": pc.get("slip_s"),
        "realtime_factor": pc.get("realtime_factor"),
        "gc": pc.get("gc"),
        "rss_mb": {"warmup_s": min(WARMUP_S, 0.2 * seconds),
                   "after_warmup": float(rss[after][0]) if after.any() else None,
                   "end": float(rss[-1]) if len(rss) else None, "max": float(rss.max()) if len(rss) else None,
                   "growth_after_warmup": growth, "slope_mb_per_h": slope, "samples": len(rss)},
        "machine": _load_summary(m0, m1, load1, wall, cpu0, cpu1),
        "mavlink": {k: mv.get(k) for k in ("counts", "my_gcs", "poll_time_max_s", "poll_time_mean_s",
                                            "receive_thread")},
        "events": [e["event"] for e in summary.get("events", [])][:20],
        "stderr_tail": err[-500:] if proc.returncode not in (130,) else "",
    }
    if out_dir is None:
        shutil.rmtree(tmp, ignore_errors=True)
    return res
