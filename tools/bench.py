"""``helisim bench``: benchmarks of the real-time budget, as JSON.

    helisim bench [--json] [--quick] [--out bench.json] [--rom-db FILE] [--no-peer]
    python -m tools.bench ...                                    (the same without installing)

What is measured (each figure as ``{p50, p90, p99, max}`` in microseconds; ratios from the same run):

``headless_flight``
    What users of headless flights feel: a whole shipped scenario (``hover``, 30 s, the pilot model on,
    the record kept, no sinks) flown by :meth:`sim.loop.Flight.run` in blocks of frames, once to load the
    compiled kernel, then timed: ``{rom | full: {scenario, sim_s, frames, wall_s, wall_per_sim_s_ms,
    run_wall_s}}``, ``wall_s`` the loop itself (the run's ``wall_time_s``), ``run_wall_s`` the whole call
    (with the kernel's preparation; the trim is before it).
``jsbsim_flight``
    JSBSim's own scripted AH-1S flight (``scripts/ah1s_flight_test.xml`` of the ``jsbsim`` package data, its
    default test variant, its dt of 7.5 ms), in a separate process, run for the same simulated duration:
    ``{sim_s, frames, dt_s, wall_s, wall_per_sim_s_ms, setup_s}`` (``wall_s`` the ``fdm.run()`` loop,
    ``setup_s`` loading the script and its initial condition). ``null`` with ``jsbsim_flight_reason``
    when the package is absent.
``headless_over_jsbsim``, ``headless_full_over_rom``
    Wall time per simulated second, the ROM flight over JSBSim's, and the full rotor's over the ROM's.
``rom_frame_us``
    One frame of the flight loop (:class:`sim.loop.Flight`) with the ROM main rotor
    (:class:`sim.rotor.rom.RomRotor`), flown one frame per call of the compiled kernel (as a paced flight
    does): inputs, actuators, hub motion, ROM query + step, airframe RK4 with the tail rotor and
    empennage, the derivative at the new state, the record row, the stop checks -- one resume of
    :func:`sim.core.flight.flight_frames`, as the AH-1S's ``flight_control`` section is inside JSBSim's
    frame. It is the ``frame_wall`` channel the loop records itself. Pilot model off, no I/O, hover at
    100 m (the shipped ``hover`` scenario), 200 Hz. ``null`` when no ROM database is available
    (``rom.reason`` says why).
``full_frame_us``
    The same with the full aeroelastic rotor (:class:`sim.rotor.aeroelastic.rotor.AeroelasticRotor`).
``full_over_rom``
    Wall time per simulated second, full / ROM (sum of the physics frames over the simulated time of each
    run); ``full_over_rom_p50`` is the ratio of the median frames.
``budget_fraction``
    ``{"100_hz" | "200_hz" | "500_hz": {"rom": {p50, p99, max}, "io": {...}}}``: frame time / (1 / rate);
    ``io_budget_share_200hz_p50`` is the median loop iteration with MAVLink and Rerun over the 5 ms.
    The ROM frame is measured at 5 ms; its cost does not depend on dt (one query and one exact
    discrete-time step per frame). ``io`` is the ``io_frame_us`` figure.
``query_step_us``
    ``rotor_db.query.query_and_step`` alone, one call from Python per sample, the parameter point moving
    every call: on the ROM database flown if there is one, else on a synthetic 54-state, 9-input, 6-output
    database (``query_step.database`` says which).
``io_frame_us``
    One whole loop iteration (time between consecutive record rows: pilot model, physics, record, sinks,
    ground-station I/O, stop checks; one frame per kernel call) with the pilot model on, MAVLink
    telemetry streams at their default rates to a UDP listener on 127.0.0.1 opened by the benchmark, and
    a Rerun sink at its default decimation into a temporary ``.rrd`` file. ``loop_frame_us`` is the same
    iteration without I/O.
``realtime``
    The same loop (ROM if available, else full; ``realtime.rotor`` says which) paced by
    :class:`sim.pacing.Pacer` at 200 Hz for N s of wall time (60 s; 5 s with ``--quick``), with the
    I/O above: ``overruns`` and wake-up ``jitter_us`` percentiles.
``start_s``
    ``cold``: a fresh process with an empty ``NUMBA_CACHE_DIR`` (temporary directory), from the start of
    the process to the end of the first frame of the loop (imports, compile, aircraft, trim, one frame);
    ``warm``: the same with the cache the cold run populated. ``--quick`` skips the cold start (``cold``
    null with ``cold_reason``: it recompiles every kernel, about 40 s of CPU) and measures ``warm`` with
    the cache in use. The in-process time (``*_in_process``, from the first statement) is given too.
``jsbsim_frame_us``, ``rom_over_jsbsim``, ``full_over_jsbsim``
    When the optional peer is installed (``pip install helisim[peer]``: the ``jsbsim`` package): JSBSim's
    AH-1S (aircraft ``ah1s`` of the package's data) run the same way, fixed dt = 5 ms, the same number of
    frames as the ROM run, one ``fdm.run()`` per frame, started in the air at 100 m, engine running, with
    mid collective (not trimmed: its frame cost does not depend on the trim). Ratios of the medians.
    ``null`` (with ``peer.reason``) when the package is absent.

Also ``machine`` (CPU model, cores, load average at start and end, versions) and ``command``.
Noisy machine: read the ratios first; the load average is recorded to judge a run.
"""

from __future__ import annotations

import argparse
import os
import shlex
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

from rotor_db.atomic import atomic_write_json
from tools.benchlib import load_average, machine_info, percentiles

ROOT = Path(__file__).resolve().parent.parent
RATES_HZ = (100, 200, 500)
DT = 0.005
SCENARIO = "hover.toml"
HEADLESS_SCENARIO = "hover.toml"

# (physics-frame flight [s], full-rotor flight [s], I/O flight [s], realtime [s], query calls, start timeout)
PLANS = {
    "default": {"frames_s": 10.0, "full_s": 5.0, "io_s": 10.0, "realtime_s": 60.0, "query_calls": 20000},
    "quick": {"frames_s": 1.0, "full_s": 0.5, "io_s": 1.0, "realtime_s": 5.0, "query_calls": 2000},
}
WARMUP_S = 0.05  # frames flown before each measured run (first calls, lazy imports)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the JSON result on stdout")
    p.add_argument("--markdown", action="store_true", help="print the result as Markdown tables")
    p.add_argument(
        "--from-json",
        metavar="FILE",
        default=None,
        help="do not measure: print the table (or --json) of an earlier result FILE",
    )
    p.add_argument(
        "--quick", action="store_true", help="short runs (about a minute: realtime 5 s, no cold start)"
    )
    p.add_argument("--out", default="bench.json", help="write the JSON here (atomically; default bench.json)")
    p.add_argument(
        "--rom-db",
        default=None,
        metavar="FILE",
        help="ROM rotor database (default: rotor_db/data/bo105_default.npz, else bo105_ci.npz)",
    )
    p.add_argument(
        "--realtime-s", type=float, default=None, help="seconds of paced flight (default 60; 5 with --quick)"
    )
    p.add_argument(
        "--aircraft",
        default=None,
        metavar="NAME|FILE.toml",
        help="aircraft to time (default: the Bo-105): a shipped name (bo105, side_by_side) or a file; an "
        "aircraft with several main rotors flies its hover scenario (scenarios/<aircraft>_hover.toml) with "
        "the ROM on its own database and with the full model",
    )
    p.add_argument("--no-peer", action="store_true", help="skip the JSBSim peer even when installed")
    p.add_argument(
        "--no-start",
        action="store_true",
        help="skip the cold/warm start processes (start_s null with a reason)",
    )
    p.add_argument(
        "--soak", type=float, default=None, metavar="S",
        help="instead: a live flight of S seconds (helisim fly --realtime with a MAVLink ground station and "
             "Rerun) measured from outside: resident-memory growth, overruns, lateness percentiles "
             "(default --out soak.json)",
    )
    p.add_argument(
        "--flood", choices=("garbage", "valid", "mixed"), default=None,
        help="with --soak: a loopback sender at the vehicle's port: garbage datagrams (1 MB/s), valid "
             "MAVLink from a second system (5000 messages/s), or half of each",
    )
    p.add_argument("--flood-rate", type=float, default=None, metavar="R",
                   help="the flood's rate: bytes/s (garbage) or messages/s (valid)")
    p.add_argument(
        "--start-timeout",
        type=float,
        default=600.0,
        metavar="S",
        help="the longest a start process may take [s] (default 600)",
    )


# ---------------------------------------------------------------------------- the ROM
def rom_database(path: str | None = None) -> tuple[Path | None, str]:
    """The ROM database file to fly: ``path``, else the shipped default, else the shipped CI database;
    (None, reason) when there is none."""
    if path is not None:
        p = Path(path)
        return (p, "given") if p.exists() else (None, f"{p}: no such file")
    data = ROOT / "rotor_db" / "data"
    for name in ("bo105_default.npz", "bo105_ci.npz"):
        if (data / name).exists():
            return data / name, "shipped"
    return None, (
        "no ROM database: neither rotor_db/data/bo105_default.npz nor bo105_ci.npz exists "
        "(build one with `helisim build-db rotor_db/data/bo105_ci.toml`, or pass --rom-db)"
    )


def make_rom(cfg, path: Path) -> tuple[object, dict]:
    """A RomRotor on ``path`` for aircraft ``cfg``. A database whose provenance names other full-model
    sources (stale) or another rotor configuration of the same aircraft is still flown, for timing only
    (the cost of a frame does not depend on the coefficients), and reported as such; any other mismatch
    (aircraft, ROM interface) is refused."""
    from sim.rotor.rom import DatabaseMismatch, RomRotor

    class TimingRom(RomRotor):
        """The ROM rotor, unchanged, except that a stale or other-configuration provenance is recorded
        in ``provenance_note`` instead of refused."""

        provenance_note = None

        def _check(self, db, where, check_model_version):
            try:
                super()._check(db, where, check_model_version)
            except DatabaseMismatch as e:
                if "stale" not in str(e) and "another rotor configuration" not in str(e):
                    raise
                self.provenance_note = str(e)

    rotor = TimingRom(path, cfg)
    info = {"database": str(path), "provenance_ok": rotor.provenance_note is None}
    if rotor.provenance_note is not None:
        info["note"] = "flown for timing only: " + rotor.provenance_note
    info["n_states"] = int(rotor.n_states)
    return rotor, info


# ---------------------------------------------------------------------------- flights
class _Stamp:
    """A sink that stamps the wall clock at every record row: consecutive stamps bound one whole loop
    iteration (pilot, physics, record, sinks, ground station, stop checks)."""

    def __init__(self):
        self.t = []

    def write(self, row) -> None:
        self.t.append(time.perf_counter_ns())

    def close(self) -> None:
        pass


class Bench:
    """One trimmed :class:`sim.loop.Flight` re-flown with different durations, pilot and I/O (each run
    starts from the trim state; :meth:`Flight.run` puts the rotor in its trim state; the actuator and
    pilot-model states carry over, which changes nothing in the cost of a frame)."""

    def __init__(self, scenario, rotor_kind: str, rotor_model=None):
        from sim.loop import Flight

        self.flight = Flight(scenario, rotor=rotor_kind, dt=DT, duration=1.0, rotor_model=rotor_model)
        self.autopilot = self.flight.autopilot
        self.error = None

    def fly(self, duration: float, pilot: bool, sinks=(), gcs=None, pacer=None):
        """Fly ``duration`` s; a divergence is kept in ``self.error`` and what was flown is returned."""
        from sim.loop import FlightDiverged

        f = self.flight
        f.set_duration(duration)
        f.autopilot = self.autopilot if pilot else None
        f.sinks = list(sinks)
        f.gcs = None
        if gcs is not None:
            f.attach_ground_station(gcs)
        try:
            return f.run(pacer=pacer)
        except FlightDiverged as e:
            self.error = str(e)
            return e.result

    def frames(self, duration: float, pilot: bool, sinks=(), gcs=None, pacer=None):
        """(frame times [s], whole-iteration times [s], result) of a run after a short warm-up, flown one
        frame per kernel call (as a paced flight: the frame times are per frame)."""
        from sim.loop import BLOCK_FRAMES

        self.flight.block_frames = 1
        self.fly(WARMUP_S, pilot)
        stamp = _Stamp()
        res = self.fly(duration, pilot, sinks=list(sinks) + [stamp], gcs=gcs, pacer=pacer)
        self.flight.block_frames = BLOCK_FRAMES
        phys = res.channel("frame_wall")[1:]
        loop = np.diff(np.asarray(stamp.t, dtype=np.int64)) * 1e-9
        return phys, loop, res


def headless_flight(scenario, rotor_kind: str, rotor_model=None, trim=None) -> dict:
    """``scenario`` flown whole, headless (blocks of frames), pilot model as the scenario has it, record
    kept: once to load the kernel, then timed (module docstring, ``headless_flight``); ``trim`` of its
    initial condition with this rotor, if solved before."""
    from sim.loop import Flight, FlightDiverged

    f = Flight(scenario, rotor=rotor_kind, rotor_model=rotor_model, trim=trim)
    out = {"scenario": scenario.name, "pilot_model": f.autopilot is not None, "block_frames": f.block_frames}
    for _ in range(2):
        t0 = time.perf_counter()
        try:
            res = f.run()
        except FlightDiverged as e:
            res = e.result
            out["error"] = str(e)
        run_wall = time.perf_counter() - t0
    s = res.summary
    out.update(sim_s=s["duration_s"], frames=s["frames"], status=s["status"],
               wall_s=round(s["wall_time_s"], 5), run_wall_s=round(run_wall, 5),
               wall_per_sim_s_ms=round(1e3 * s["wall_time_s"] / max(s["duration_s"], 1e-9), 4))
    return out


def rom_step(bench: Bench, n: int) -> dict | None:
    """``RomRotor.step`` alone at the trim hub motion and controls (constant inputs), per call [us]."""
    from sim.rotor.contract import HubMotion, RotorControls

    f = bench.flight
    hm = np.empty(14)
    from sim.airframe import derivs
    from sim.core.airframe import hub_motion_kernel

    x = f.trim.state.copy()
    xdot, _ = derivs(f.ap, x, f.trim.hub_loads, f.trim.controls[3], f.wind)
    hub_motion_kernel(x, xdot, f.wind, np.zeros(3), f.ap, hm)
    hub = HubMotion(
        hm[0:3].copy(), hm[3:6].copy(), hm[6:9].copy(), hm[9:12].copy(), float(hm[12]), float(hm[13])
    )
    c = f.trim.controls
    ctl = RotorControls(float(c[0]), float(c[1]), float(c[2]), f.cfg.main_rotor.omega)
    rot = f.rotor
    rot.reset((hub, ctl))
    for _ in range(10):
        rot.step(hub, ctl, DT)
    times = np.empty(n)
    clock = time.perf_counter_ns
    for k in range(n):
        t0 = clock()
        rot.step(hub, ctl, DT)
        times[k] = clock() - t0
    return percentiles(times, 1e-3)


def _us(samples_s) -> dict | None:
    return percentiles(samples_s, 1e6)


def _io(schema, tmp: Path, dt: float):
    """A Rerun sink into ``tmp/bench.rrd`` (default decimation) and a MAVLink endpoint streaming to a UDP
    listener on 127.0.0.1 (default rates), plus the listener."""
    from sim.io.mavlink import MavlinkEndpoint
    from sim.io.telemetry import RerunSink

    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.setblocking(False)
    port = listener.getsockname()[1]
    ep = MavlinkEndpoint(f"udpout:127.0.0.1:{port}", schema, frame_dt=dt)
    sink = RerunSink(schema, str(tmp / "bench.rrd"))
    return sink, ep, listener


def _drain(listener) -> tuple[int, int]:
    n = nbytes = 0
    while True:
        try:
            data = listener.recv(65536)
        except (BlockingIOError, OSError):
            return n, nbytes
        n += 1
        nbytes += len(data)


def io_run(bench: Bench, duration: float, pacer=None) -> dict:
    """A run with MAVLink and Rerun (and the pilot model): whole-iteration times, I/O counters."""
    with tempfile.TemporaryDirectory(prefix="helisim-bench-") as d:
        tmp = Path(d)
        sink, ep, listener = _io(bench.flight.schema, tmp, bench.flight.dt)
        try:
            bench.fly(WARMUP_S, True)
            stamp = _Stamp()
            res = bench.fly(duration, True, sinks=[sink, stamp], gcs=ep, pacer=pacer)
            # drained after the run (not during: a reader thread would take the GIL from the loop); what
            # exceeded the socket buffer was dropped by the kernel, the endpoint's own counters are exact
            got, got_bytes = _drain(listener)
            stats = ep.stats()
        finally:
            ep.close()
            listener.close()
        size = (tmp / "bench.rrd").stat().st_size if (tmp / "bench.rrd").exists() else 0
    loop = np.diff(np.asarray(stamp.t, dtype=np.int64)) * 1e-9
    return {
        "loop": loop,
        "phys": res.channel("frame_wall")[1:],
        "result": res,
        "mavlink": {
            "received_datagrams": got,
            "received_bytes": got_bytes,
            "endpoint": {k: v for k, v in stats.items() if isinstance(v, (int, float, str))},
        },
        "rrd_bytes": size,
    }


# ---------------------------------------------------------------------------- query + step
def query_step(db=None, n_calls: int = 20000) -> dict:
    """Per-call time of ``rotor_db.query.query_and_step`` from Python on ``db`` (else a synthetic one)."""
    from rotor_db.query import make_query, query_and_step

    if db is None:
        from tools.bench_rotor_db import _random_db

        db = _random_db(6, 5)
        which = "synthetic (tools.bench_rotor_db: random stable 9-input, 6-output model, cubic 7x7 splines)"
    else:
        which = "ROM database"
    m, w = make_query(db)
    st = db.structure
    ni, no, ns = st.n_inputs, st.n_outputs, st.n_states
    lo, hi = np.asarray(db.basis.lo, float), np.asarray(db.basis.hi, float)
    s = np.linspace(0.0, 1.0, n_calls)
    P = lo + (hi - lo) * np.column_stack([0.5 + 0.45 * np.sin(7 * s), 0.5 + 0.45 * np.cos(5 * s)])
    P = np.ascontiguousarray(P)
    rng = np.random.default_rng(1)
    X = 1e-3 * rng.normal(size=(n_calls + 1, ni))
    xd = np.zeros(ni)
    r = np.zeros(ns)
    f = np.zeros(no)
    query_and_step(m, w, P[0], X[0], X[1], xd, xd, r, DT, f)  # compile or load from the cache
    times = np.empty(n_calls)
    clock = time.perf_counter_ns
    ok = np.ones(n_calls, dtype=bool)
    clamped = 0
    for k in range(n_calls):
        t0 = clock()
        st_ = query_and_step(m, w, P[k], X[k], X[k + 1], xd, xd, r, DT, f)
        times[k] = clock() - t0
        if st_ < 0:
            # an error status returns early (a non-finite state of a database with an unstable or
            # overflowing pole): not a timing of the query; the state is restarted from zero
            ok[k] = False
            r[:] = 0.0
        elif st_ > 0:
            clamped += 1
    return {
        "us": percentiles(times[ok], 1e-3),
        "database": which,
        "n_states": int(ns),
        "n_inputs": int(ni),
        "n_outputs": int(no),
        "calls": n_calls,
        "calls_timed": int(ok.sum()),
        "calls_error_status": int((~ok).sum()),
        "calls_clamped": clamped,
    }


# ---------------------------------------------------------------------------- start times
START = textwrap.dedent(
    """
    import sys, time
    t0 = time.perf_counter()
    from tools.bench import start_probe
    t1 = start_probe(sys.argv[1] or None)
    print("START", t1 - t0, flush=True)
    """
)


def start_probe(rom_db: str | None) -> float:
    """Build the loop (aircraft, rotor, trim) and fly its first frame; return ``time.perf_counter()``."""
    from sim.config.aircraft import load_aircraft
    from sim.loop import Flight
    from sim.scenario import load_scenario, scenarios_dir

    sc = load_scenario(scenarios_dir() / SCENARIO)
    rotor = None
    if rom_db:
        rotor, _ = make_rom(load_aircraft(sc.aircraft), Path(rom_db))
    from sim.loop import FlightDiverged

    f = Flight(sc, rotor="rom" if rotor is not None else "full", dt=DT, duration=DT, rotor_model=rotor)
    try:
        f.run()
    except FlightDiverged:  # the frame was computed; only its result was non-finite
        pass
    return time.perf_counter()


def start_times(rom_db: Path | None, cold: bool = True, timeout: float | None = 600.0) -> dict:
    """Process start to the end of the first frame: ``cold`` with an empty numba cache (a temporary
    ``NUMBA_CACHE_DIR``), ``warm`` with the cache the cold run filled. Without ``cold`` (``--quick``: a cold
    start recompiles every kernel, about 40 s of CPU) ``cold`` is null with a reason and ``warm`` uses the
    cache of this process (populated by the runs above)."""
    out = {"cold": None, "warm": None, "rotor": "rom" if rom_db else "full"}
    with tempfile.TemporaryDirectory(prefix="helisim-numba-") as cache:
        env = dict(os.environ)
        env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        if cold:
            env["NUMBA_CACHE_DIR"] = cache
            out["numba_cache"] = "fresh temporary directory"
        else:
            out["cold_reason"] = "skipped with --quick (a cold start recompiles every kernel)"
            out["numba_cache"] = "this process's (already populated)"
        for key in ("cold", "warm") if cold else ("warm",):
            t0 = time.perf_counter()
            try:
                p = subprocess.run(
                    [sys.executable, "-c", START, str(rom_db or "")],
                    env=env,
                    cwd=str(ROOT),
                    capture_output=True,
                    text=True,
                    timeout=timeout,
                )
            except subprocess.TimeoutExpired:
                out[f"{key}_reason"] = f"not finished within {timeout:g} s (--start-timeout)"
                if key == "cold":
                    out["warm_reason"] = "no populated cache (the cold start did not finish)"
                    break
                continue
            whole = time.perf_counter() - t0
            lines = [ln for ln in p.stdout.splitlines() if ln.startswith("START ")]
            if p.returncode != 0 or not lines:
                out[f"{key}_reason"] = f"start process failed ({p.returncode}): {p.stderr.strip()[-300:]}"
                continue
            out[key] = round(whole, 3)
            out[f"{key}_in_process"] = round(float(lines[-1].split()[1]), 3)
    return out


# ---------------------------------------------------------------------------- peer
PEER = textwrap.dedent(
    """
    import json, sys
    from tools.bench import jsbsim_frames
    times, info = jsbsim_frames(int(sys.argv[1]))
    sys.stdout.flush()
    doc = {"times": None if times is None else times.tolist(), "info": info}
    print("PEER " + json.dumps(doc), flush=True)
    """
)


def peer_frames(n_frames: int) -> tuple[np.ndarray | None, dict]:
    """:func:`jsbsim_frames` in a fresh process (JSBSim writes its banner on the C++ stdout, which must
    not mix with the JSON of ``--json``)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    try:
        p = subprocess.run(
            [sys.executable, "-c", PEER, str(n_frames)],
            env=env,
            cwd=str(ROOT),
            capture_output=True,
            text=True,
            timeout=300,
        )
    except subprocess.TimeoutExpired:
        return None, {"ran": False, "reason": "the peer process did not finish within 300 s"}
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("PEER ")]
    if p.returncode != 0 or not lines:
        return None, {
            "ran": False,
            "reason": f"peer process failed ({p.returncode}): {p.stderr.strip()[-300:]}",
        }
    import json

    doc = json.loads(lines[-1][5:])
    return (None if doc["times"] is None else np.asarray(doc["times"])), doc["info"]


def jsbsim_frames(n_frames: int, dt: float = DT) -> tuple[np.ndarray | None, dict]:
    """JSBSim's AH-1S: ``n_frames`` of ``fdm.run()`` at fixed ``dt`` (seconds per frame), or None + reason."""
    try:
        import jsbsim
    except ImportError:
        return None, {
            "ran": False,
            "reason": "jsbsim not installed (optional extra: pip install helisim[peer])",
        }
    root = Path(jsbsim.get_default_root_dir())
    model = "ah1s"
    if not (root / "aircraft" / model / f"{model}.xml").exists():
        return None, {"ran": False, "reason": f"{root}/aircraft/{model}/{model}.xml not in the package"}
    fdm = jsbsim.FGFDMExec(str(root), None)
    fdm.set_debug_level(0)
    if not fdm.load_model(model):
        return None, {"ran": False, "reason": f"jsbsim could not load aircraft {model!r}"}
    fdm.set_dt(dt)
    fdm["ic/h-agl-ft"] = 100.0 / 0.3048
    fdm["ic/vc-kts"] = 0.0
    fdm["ic/psi-true-deg"] = 0.0
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm["fcs/collective-cmd-norm"] = 0.6
    for _ in range(int(round(WARMUP_S / dt))):
        fdm.run()
    times = np.empty(n_frames)
    clock = time.perf_counter_ns
    for k in range(n_frames):
        t0 = clock()
        fdm.run()
        times[k] = clock() - t0
    info = {
        "ran": True,
        "version": jsbsim.__version__,
        "aircraft": model,
        "dt_s": dt,
        "frames": n_frames,
        "altitude_end_m": float(fdm["position/h-agl-ft"]) * 0.3048,
    }
    return times * 1e-9, info


JSBSIM_SCRIPT = "ah1s_flight_test.xml"

SCRIPT_PEER = textwrap.dedent(
    """
    import json, sys
    from tools.bench import jsbsim_script_flight
    info = jsbsim_script_flight(float(sys.argv[1]))
    sys.stdout.flush()
    print("PEER " + json.dumps(info), flush=True)
    """
)


def jsbsim_script_flight(sim_s: float) -> dict:
    """JSBSim's scripted AH-1S flight (``scripts/ah1s_flight_test.xml``, its own dt and test variant) for
    ``sim_s`` simulated seconds: ``{"ran", "sim_s", "frames", "dt_s", "wall_s", "wall_per_sim_s_ms",
    "setup_s", "version", "script"}`` (or ``ran`` False and a ``reason``)."""
    try:
        import jsbsim
    except ImportError:
        return {"ran": False, "reason": "jsbsim not installed (optional extra: pip install helisim[peer])"}
    root = Path(jsbsim.get_default_root_dir())
    script = root / "scripts" / JSBSIM_SCRIPT
    if not script.exists():
        return {"ran": False, "reason": f"{script} not in the package"}
    t0 = time.perf_counter()
    fdm = jsbsim.FGFDMExec(str(root), None)
    fdm.set_debug_level(0)
    if not fdm.load_script(str(script)):
        return {"ran": False, "reason": f"jsbsim could not load {script}"}
    fdm.run_ic()
    setup = time.perf_counter() - t0
    n = 0
    t1 = time.perf_counter()
    while fdm.get_sim_time() < sim_s - 1e-9:
        if not fdm.run():
            break
        n += 1
    wall = time.perf_counter() - t1
    t_end = float(fdm.get_sim_time())
    return {"ran": True, "version": jsbsim.__version__, "script": f"scripts/{JSBSIM_SCRIPT}",
            "sim_s": t_end, "frames": n, "dt_s": float(fdm.get_delta_t()), "wall_s": round(wall, 5),
            "setup_s": round(setup, 4), "wall_per_sim_s_ms": round(1e3 * wall / max(t_end, 1e-9), 4)}


def jsbsim_flight(sim_s: float) -> dict:
    """:func:`jsbsim_script_flight` in a fresh process (JSBSim prints its banner and the script's notices on
    the C++ stdout)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    try:
        p = subprocess.run([sys.executable, "-c", SCRIPT_PEER, repr(float(sim_s))], env=env, cwd=str(ROOT),
                           capture_output=True, text=True, timeout=600)
    except subprocess.TimeoutExpired:
        return {"ran": False, "reason": "the JSBSim process did not finish within 600 s"}
    import json

    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("PEER ")]
    if p.returncode != 0 or not lines:
        return {"ran": False, "reason": f"JSBSim process failed ({p.returncode}): {p.stderr.strip()[-300:]}"}
    return json.loads(lines[-1][5:])


# ---------------------------------------------------------------------------- the run
def _ratio(a, b):
    return None if a is None or b is None or b == 0 else round(a / b, 3)


def _s_to_us(d: dict) -> dict:
    return {k: (round(v * 1e6, 2) if v is not None else None) for k, v in d.items()}


def _budget(fr_us: dict | None, rate: float) -> dict | None:
    if fr_us is None:
        return None
    b = 1e6 / rate
    return {k: round(fr_us[k] / b, 5) for k in ("p50", "p99", "max")}


def bench(args) -> dict:
    from sim.config.aircraft import load_aircraft
    from sim.pacing import Pacer
    from sim.scenario import load_scenario, scenarios_dir

    plan = PLANS["quick" if args.quick else "default"]
    realtime_s = args.realtime_s if args.realtime_s is not None else plan["realtime_s"]
    out: dict = {
        "command": "helisim bench " + " ".join(shlex.quote(a) for a in getattr(args, "_argv", [])),
        "machine": machine_info(),
        "quick": bool(args.quick),
        "scenario": SCENARIO,
        "dt_s": DT,
    }
    t_all = time.perf_counter()
    scenario_file, headless_file, multi = _scenarios(args)
    out["scenario"] = scenario_file
    sc = load_scenario(scenarios_dir() / scenario_file)
    cfg = load_aircraft(sc.aircraft)
    out["aircraft"] = cfg.name

    # ROM
    rom = None
    if multi:  # every main rotor's ROM on the database its configuration names (one database, mirrored)
        rom_path = Path(cfg.rotors[0].placement.database)
        why = "the aircraft's"
        rom_info: dict = {"available": False, "reason": f"{rom_path}: no such file"}
        if rom_path.exists():
            try:
                rom = Bench(sc, "rom")
                rom_info = {"available": True, "flown": True, "source": why, "database": str(rom_path),
                            "n_rotors": len(cfg.rotors),
                            "n_states": int(sum(r.n_states for r in rom.flight.vehicle.rotors))}
            except Exception as e:  # noqa: BLE001 - reported, the other figures still run
                rom_info = {"available": False, "reason": f"{rom_path}: {type(e).__name__}: {e}"}
    else:
        rom_path, why = rom_database(args.rom_db)
        rom_info = {"available": False, "reason": why}
    if rom_path is not None and not multi:
        try:
            rotor, info = make_rom(cfg, rom_path)
            rom = Bench(sc, "rom", rotor_model=rotor)
            rom_info = {"available": True, "flown": True, "source": why, **info}
        except Exception as e:  # noqa: BLE001 - reported, the other figures still run
            rom_info = {"available": False, "reason": f"{rom_path}: {type(e).__name__}: {e}"}
    out["rom"] = rom_info
    _progress(args, "rom", t_all)

    # physics frames
    rom_phys = None
    out["rom_frame_us"] = None
    if rom is not None:
        phys, _, rres = rom.frames(plan["frames_s"], pilot=False)
        rom_info["flight_status"] = rres.summary["status"]
        rom_info["frames"] = int(len(phys))
        rom_info["step_us"] = None if multi else rom_step(rom, plan["query_calls"] // 4)
        if rom.error is None:
            rom_phys = phys
            out["rom_frame_us"] = _us(rom_phys)
        else:
            # a ROM that diverges in the loop is not timed over a few frames: its figures are null
            rom_info["flight_error"] = rom.error
            rom_info["partial_frame_us"] = _us(phys)
            rom_info["reason"] = f"the ROM flight diverged, the ROM loop figures are absent: {rom.error}"
            rom_info["flown"] = False
    _progress(args, "rom frames", t_all)
    full = Bench(sc, "full")
    _progress(args, "full trim", t_all)
    full_phys, _, fres = full.frames(plan["full_s"], pilot=False)
    out["full_frame_us"] = _us(full_phys)
    out["full_frames"] = int(len(full_phys))
    out["full_flight_status"] = fres.summary["status"]
    if rom_phys is not None:
        out["full_over_rom"] = _ratio(
            full_phys.sum() / (len(full_phys) * DT), rom_phys.sum() / (len(rom_phys) * DT)
        )
        out["full_over_rom_p50"] = _ratio(out["full_frame_us"]["p50"], out["rom_frame_us"]["p50"])
    else:
        out["full_over_rom"] = None
        out["full_over_rom_p50"] = None
    _progress(args, "frames", t_all)

    # the loop as flown (ROM if any): without and with I/O
    loop = rom if rom_phys is not None else full
    loop_kind = "rom" if rom_phys is not None else "full"
    _, loop_it, _ = loop.frames(plan["io_s"], pilot=True)
    out["loop_frame_us"] = _us(loop_it)
    io = io_run(loop, plan["io_s"])
    out["io_frame_us"] = _us(io["loop"])
    out["io"] = {
        "rotor": loop_kind,
        "pilot_model": True,
        "frames": int(len(io["loop"])),
        "mavlink": io["mavlink"],
        "rerun_rrd_bytes": io["rrd_bytes"],
        "rerun_decimation": 4,
    }
    out["budget_fraction"] = {
        f"{r}_hz": {"rom": _budget(out["rom_frame_us"], r), "io": _budget(out["io_frame_us"], r)}
        for r in RATES_HZ
    }
    out["io_budget_share_200hz_p50"] = out["budget_fraction"]["200_hz"]["io"]["p50"]
    _progress(args, "io", t_all)

    # headless flights (a whole shipped scenario, pilot model on, record kept) and JSBSim's scripted flight
    hl_sc = load_scenario(scenarios_dir() / headless_file)
    if args.quick:
        hl_sc = hl_sc.with_overrides(duration=3.0)
    out["headless_flight"] = {}
    same = headless_file == scenario_file  # the benches' trims are of this scenario's condition

    def models(b):
        return b.flight.vehicle.rotors if multi else b.flight.rotor

    if rom is not None:
        out["headless_flight"]["rom"] = headless_flight(hl_sc, "rom", models(rom),
                                                        rom.flight.trim if same else None)
    out["headless_flight"]["full"] = headless_flight(hl_sc, "full", models(full),
                                                     full.flight.trim if same else None)
    _progress(args, "headless flights", t_all)
    if args.no_peer:
        out["jsbsim_flight"], out["jsbsim_flight_reason"] = None, "--no-peer"
    else:
        jf = jsbsim_flight(out["headless_flight"]["full"]["sim_s"])
        out["jsbsim_flight"] = jf if jf.get("ran") else None
        if not jf.get("ran"):
            out["jsbsim_flight_reason"] = jf.get("reason")
    hl = out["headless_flight"]
    rom_ms = hl["rom"]["wall_per_sim_s_ms"] if "rom" in hl else None
    js_ms = out["jsbsim_flight"]["wall_per_sim_s_ms"] if out["jsbsim_flight"] else None
    out["headless_over_jsbsim"] = _ratio(rom_ms, js_ms)
    out["headless_full_over_rom"] = _ratio(hl["full"]["wall_per_sim_s_ms"], rom_ms)
    _progress(args, "jsbsim flight", t_all)

    # query + step
    out["query_step"] = query_step(rom.flight.rotor.db if rom is not None else None, plan["query_calls"])
    out["query_step_us"] = out["query_step"].pop("us")
    _progress(args, "query", t_all)

    # real time
    pacer = Pacer(DT)
    io_run(loop, realtime_s, pacer=pacer)
    ps = pacer.stats()
    out["realtime"] = {
        "rotor": loop_kind,
        "io": True,
        "pilot_model": True,
        "seconds": realtime_s,
        "rate_hz": 1.0 / DT,
        "frames": ps["frames"],
        "overruns": ps["overruns"],
        "resyncs": ps["resyncs"],
        "max_lateness_us": round(ps["max_lateness_s"] * 1e6, 1),
        "jitter_us": _s_to_us(ps["jitter_s"]),
        "frame_work_us": _s_to_us(ps["frame_time_s"]),
        "realtime_factor": ps["realtime_factor"],
        "gc": ps["gc"],
    }
    _progress(args, "realtime", t_all)

    # peer
    n_peer = len(rom_phys) if rom_phys is not None else len(full_phys)
    if args.no_peer:
        jt, pinfo = None, {"ran": False, "reason": "--no-peer"}
    else:
        jt, pinfo = peer_frames(n_peer)
    out["peer"] = pinfo
    out["jsbsim_frame_us"] = _us(jt) if jt is not None else None
    jp50 = out["jsbsim_frame_us"]["p50"] if jt is not None else None
    out["rom_over_jsbsim"] = _ratio(out["rom_frame_us"]["p50"] if out["rom_frame_us"] else None, jp50)
    out["full_over_jsbsim"] = _ratio(out["full_frame_us"]["p50"], jp50)
    _progress(args, "peer", t_all)

    # start times (fresh processes; last, so the in-process figures above are not disturbed)
    if args.no_start or multi:
        why = "--no-start" if args.no_start else "start processes time the Bo-105's loop only"
        out["start_s"] = {
            "cold": None,
            "warm": None,
            "cold_reason": why,
            "warm_reason": why,
        }
    else:
        out["start_s"] = start_times(
            rom_path if loop_kind == "rom" else None, cold=not args.quick, timeout=args.start_timeout
        )
    _progress(args, "start", t_all)

    out["machine"]["load_average_end"] = load_average()
    out["wall_s"] = round(time.perf_counter() - t_all, 1)
    return out


def _scenarios(args) -> tuple[str, str, bool]:
    """(timed scenario, headless scenario, several main rotors) of ``--aircraft``: the Bo-105's
    :data:`SCENARIO` and :data:`HEADLESS_SCENARIO`, or the aircraft's ``<name>_hover.toml`` for both."""
    from sim.airframe import is_multi_rotor
    from sim.config.aircraft import aircraft_path, load_aircraft
    from sim.scenario import scenarios_dir

    if getattr(args, "aircraft", None) is None:
        return SCENARIO, HEADLESS_SCENARIO, False
    cfg = load_aircraft(args.aircraft)
    if not is_multi_rotor(cfg):
        return SCENARIO, HEADLESS_SCENARIO, False
    name = f"{aircraft_path(args.aircraft).stem}_hover.toml"
    if not (scenarios_dir() / name).is_file():
        raise ValueError(f"bench --aircraft {args.aircraft}: no hover scenario scenarios/{name} to time")
    return name, name, True


def _progress(args, what: str, t0: float) -> None:
    if not args.json:
        print(f"bench: {what} done at {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)


def run(args) -> int:
    import json

    if not hasattr(args, "_argv"):
        cli = len(sys.argv) > 1 and sys.argv[1] == "bench"
        args._argv = sys.argv[2:] if cli else sys.argv[1:]
    if getattr(args, "soak", None) is not None:
        return _run_soak(args)
    if getattr(args, "flood", None) is not None:
        raise ValueError("--flood goes with --soak S")
    if args.from_json:
        res = json.loads(Path(args.from_json).read_text())
    else:
        res = bench(args)
        atomic_write_json(args.out, res, indent=2, default=str)
    if args.json:
        print(json.dumps(res, indent=2, default=str))
    elif args.markdown:
        print(markdown(res))
    else:
        print(_table(res))
        if not args.from_json:
            print(f"written: {args.out}")
    return 0


def _run_soak(args) -> int:
    import json

    from tools.soak import soak

    out = args.out if args.out != "bench.json" else "soak.json"
    t0 = time.perf_counter()

    def progress(t, kb):
        if sys.stderr.isatty():
            mb = kb / 1024 if kb else float("nan")
            print(f"\rsoak: {t:7.0f} s, RSS {mb:.1f} MB", end="", file=sys.stderr)

    res = soak(args.soak, flood=args.flood, flood_rate=args.flood_rate, progress=progress)
    res["wall_s"] = time.perf_counter() - t0
    atomic_write_json(out, res)
    if args.json:
        print(json.dumps(res, indent=2, default=str))
    else:
        lt, rm = res["lateness_s"] or {}, res["rss_mb"]
        p99 = lt.get("p99")
        growth = rm["growth_after_warmup"]
        mc = res["machine"]
        print(f"soak {res['soak_s']:g} s{' flood ' + res['flood'] if res['flood'] else ''}: "
              f"{res['overruns']} overruns ({res['overruns_waiting']} waiting) in {res['frames']} frames, "
              f"lateness p99 {p99 * 1e3 if p99 is not None else 0.0:.2f} ms, RSS growth "
              f"{growth if growth is not None else float('nan'):.1f} MB; load average "
              f"{mc['loadavg_1min_mean'] if mc['loadavg_1min_mean'] is not None else float('nan'):.2f} on "
              f"{mc['cores']} cores")
        print(f"written: {out}")
    return 0


def _table(res: dict) -> str:
    def fmt(d):
        return "-" if d is None else f"{d['p50']:9.1f} {d['p90']:9.1f} {d['p99']:9.1f} {d['max']:9.1f}"

    lines = [f"{'figure':16s} {'p50':>9s} {'p90':>9s} {'p99':>9s} {'max':>9s}  [us]"]
    for key in (
        "rom_frame_us",
        "full_frame_us",
        "loop_frame_us",
        "io_frame_us",
        "query_step_us",
        "jsbsim_frame_us",
    ):
        lines.append(f"{key:16s} {fmt(res.get(key))}")
    lines.append(
        f"full_over_rom {res['full_over_rom']}  rom_over_jsbsim {res['rom_over_jsbsim']}  "
        f"full_over_jsbsim {res['full_over_jsbsim']}"
    )
    hl = res.get("headless_flight") or {}
    js = res.get("jsbsim_flight") or {}
    lines.append(
        f"headless flight [ms per simulated s]: rom {hl.get('rom', {}).get('wall_per_sim_s_ms')}  full "
        f"{hl.get('full', {}).get('wall_per_sim_s_ms')}  JSBSim script {js.get('wall_per_sim_s_ms')}  "
        f"headless_over_jsbsim {res.get('headless_over_jsbsim')}  headless_full_over_rom "
        f"{res.get('headless_full_over_rom')}"
    )
    rt = res["realtime"]
    lines.append(
        f"realtime ({rt['rotor']}, {rt['seconds']:g} s): {rt['overruns']} overruns, jitter {rt['jitter_us']}"
    )
    lines.append(f"start_s: cold {res['start_s']['cold']} warm {res['start_s']['warm']}")
    return "\n".join(lines)


def markdown(res: dict) -> str:
    """The Markdown tables of a result: ratios first (this machine is noisy), then the frames [us], the
    budget fractions, real time and starts, with the command and the machine."""

    def r(key):
        v = res.get(key)
        return "absent" if v is None else f"{v:g}"

    def pct(key, d=None):
        d = res.get(key) if d is None else d
        return (
            "absent | - | - | -"
            if d is None
            else " | ".join(f"{d[k]:.1f}" for k in ("p50", "p90", "p99", "max"))
        )

    m = res["machine"]
    rt, st = res["realtime"], res["start_s"]
    bf = res["budget_fraction"]["200_hz"]
    lines = [
        f"`{res['command']}` on {m['cpu']} ({m['cores']} cores), load average {m['load_average_start']} at "
        f"start, {m['load_average_end']} at the end; Python {m['python']}, numpy {m['numpy']}, "
        f"numba {m['numba']}.",
        "",
        "| ratio (same run, medians except full/ROM and the flights: per simulated second) | value |",
        "| --- | --- |",
        f"| headless flight, ROM / JSBSim's scripted AH-1S flight | {r('headless_over_jsbsim')} |",
        f"| headless flight, full rotor / ROM | {r('headless_full_over_rom')} |",
        f"| full / ROM | {r('full_over_rom')} |",
        f"| ROM / JSBSim AH-1S | {r('rom_over_jsbsim')} |",
        f"| full / JSBSim AH-1S | {r('full_over_jsbsim')} |",
        "",
        "| per frame [us] | p50 | p90 | p99 | max |",
        "| --- | --- | --- | --- | --- |",
    ]
    for key, label in (
        ("rom_frame_us", "physics frame, ROM rotor"),
        ("full_frame_us", "physics frame, full rotor"),
        ("loop_frame_us", f"loop iteration ({res['io']['rotor']} rotor, pilot model)"),
        ("io_frame_us", f"loop iteration with MAVLink + Rerun ({res['io']['rotor']} rotor)"),
        ("query_step_us", f"database query + step ({res['query_step']['database'].split(' (')[0]})"),
        ("jsbsim_frame_us", "JSBSim AH-1S fdm.run()"),
    ):
        lines.append(f"| {label} | {pct(key)} |")
    if res["rom"].get("step_us") is not None:
        lines.append(f"| RomRotor.step alone | {pct(None, res['rom']['step_us'])} |")

    def frac(d):
        return "absent" if d is None else f"{100 * d['p50']:.2f} % (p99 {100 * d['p99']:.2f} %)"

    lines += [
        "",
        f"200 Hz budget: ROM physics frame {frac(bf['rom'])}, frame with I/O {frac(bf['io'])}. "
        f"Real time ({rt['rotor']} loop with I/O, {rt['seconds']:g} s at {rt['rate_hz']:g} Hz): "
        f"{rt['overruns']} overruns in {rt['frames']} frames, wake jitter p50/p99 "
        f"{rt['jitter_us']['p50']}/{rt['jitter_us']['p99']} us. Start to the first frame "
        f"({st['rotor']} loop): cold {st['cold']} s, warm {st['warm']} s.",
    ]
    if not res["rom"].get("flown", False):
        lines += ["", f"ROM: {res['rom']['reason']}"]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.bench", description=__doc__.splitlines()[0])
    add_arguments(p)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = p.parse_args(argv)
    args._argv = argv
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
