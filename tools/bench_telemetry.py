"""Benchmark of the Rerun telemetry sink in the loop: cost of ``RerunSink.write`` per frame (JSON).

Flies a synthetic 200 Hz flight (analytic climbing turn, vehicle channels plus rotor extras) into a
``.rrd`` file (and optionally a live target) with the default decimation and batching, timing every
``write`` call. ``write`` includes the spread ``send_columns`` of the batches, so its mean is the
amortised logging cost per frame; it is compared with the frame budget (target <= 5 %).

Wall-clock times on a shared 2-core machine include preemption by other processes (the far tail), so
the CPU time of the loop thread per ``write`` and the CPU time of the whole process (Rerun encodes and
writes on its own threads) per frame are reported as well, with the load average.

    python tools/bench_telemetry.py [--seconds 20] [--rate 200] [--decimation 4] [--extra 12]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sim.io.frame import Channel, vehicle_schema  # noqa: E402
from sim.io.telemetry import RerunSink  # noqa: E402
from tools.benchlib import percentiles  # noqa: E402


def synthetic_rows(schema, n: int, dt: float) -> np.ndarray:
    """Rows of a steady climbing turn (all channels filled, extras as slow sines)."""
    rows = np.zeros((n, len(schema)))
    t = np.arange(n) * dt
    ix = schema.index
    rad, v, omega = 200.0, 30.0, 0.15
    rows[:, ix("t")] = t
    rows[:, ix("x_n")] = rad * np.sin(omega * t)
    rows[:, ix("y_e")] = rad * (1 - np.cos(omega * t))
    rows[:, ix("z_d")] = -2.0 * t
    rows[:, ix("alt")] = 100.0 + 2.0 * t
    psi = omega * t
    rows[:, ix("q0")] = np.cos(psi / 2)
    rows[:, ix("q3")] = np.sin(psi / 2)
    rows[:, ix("psi")] = psi
    rows[:, ix("u")] = v
    rows[:, ix("airspeed")] = v
    rows[:, ix("mu_x")] = v / 218.0
    for j, c in enumerate(schema.channels):
        if c.name.startswith("x") and c.name[1:].isdigit():
            rows[:, j] = 0.01 * np.sin(2 * math.pi * 0.3 * t + j)
    rows[:, ix("frame_wall")] = 1.5e-3
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=200.0, help="frame rate [Hz]")
    ap.add_argument("--decimation", type=int, default=4)
    ap.add_argument("--batch-period", type=float, default=0.1)
    ap.add_argument("--extra", type=int, default=12, help="number of extra rotor state channels")
    ap.add_argument("--burst", action="store_true", help="send each batch at once (spread=False)")
    ap.add_argument("--live", default=None, help="also tee to this live target (e.g. serve=127.0.0.1:9877)")
    a = ap.parse_args(argv)

    extras = tuple(Channel(f"x{i}", "-", "ROM state") for i in range(a.extra))
    extras += (
        Channel("beta1c", "rad", "longitudinal flapping"),
        Channel("beta1s", "rad", "lateral flapping"),
        Channel("lambda0", "-", "uniform inflow"),
    )
    schema = vehicle_schema().extended(extras)
    dt = 1.0 / a.rate
    n = int(round(a.seconds * a.rate))
    rows = synthetic_rows(schema, n, dt)
    budget = dt

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bench.rrd")
        targets = [path] + ([a.live] if a.live else [])
        t0 = time.perf_counter()
        sink = RerunSink(
            schema,
            targets=targets,
            decimation=a.decimation,
            batch_period=a.batch_period,
            frame_budget=budget,
            spread=not a.burst,
            envelope={"mu_x": (0.0, 0.4), "mu_z": (-0.1, 0.1)},
        )
        t_init = time.perf_counter() - t0
        times = np.empty(n)
        cpu = np.empty(n)
        clock, tclock = time.perf_counter_ns, time.thread_time_ns
        p0 = time.process_time_ns()
        for i in range(n):
            row = rows[i]
            c0, k0 = clock(), tclock()
            sink.write(row)
            k1, c1 = tclock(), clock()
            times[i] = c1 - c0
            cpu[i] = k1 - k0
        # CPU of all threads (Rerun encodes and writes on its own threads) over the loop, minus the
        # bench's own row loop (measured below without the sink)
        p_loop = time.process_time_ns() - p0
        q0 = time.process_time_ns()
        for i in range(n):
            row = rows[i]
            c0, k0 = clock(), tclock()
            k1, c1 = tclock(), clock()
        p_loop -= time.process_time_ns() - q0
        t0 = time.perf_counter()
        sink.close()
        t_close = time.perf_counter() - t0
        size = os.path.getsize(path)

    us = times / 1e3
    mean = float(us.mean())
    out = {
        "benchmark": "telemetry.RerunSink.write",
        "frames": n,
        "rate_hz": a.rate,
        "decimation": a.decimation,
        "batch_period_s": a.batch_period,
        "spread": not a.burst,
        "channels": len(schema),
        "targets": ["file"] + ([a.live] if a.live else []),
        "write_us": {**percentiles(us), "mean_amortised": round(mean, 2)},
        "write_thread_cpu_us": {
            "p50": round(float(np.percentile(cpu / 1e3, 50)), 2),
            "p99": round(float(np.percentile(cpu / 1e3, 99)), 2),
            "max": round(float(cpu.max() / 1e3), 1),
            "mean_amortised": round(float(cpu.mean() / 1e3), 2),
        },
        "process_cpu_us_per_frame (all threads)": round(p_loop / 1e3 / n, 2),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "budget_us": budget * 1e6,
        "amortised_fraction_of_budget": round(mean / (budget * 1e6), 4),
        "amortised_cpu_fraction_of_budget (loop thread)": round(float(cpu.mean()) / 1e3 / (budget * 1e6), 4),
        "process_cpu_fraction_of_budget (all threads)": round(p_loop / 1e3 / n / (budget * 1e6), 4),
        "p99_fraction_of_budget": round(float(np.percentile(us, 99)) / (budget * 1e6), 4),
        "max_fraction_of_budget": round(float(us.max()) / (budget * 1e6), 4),
        "target_fraction": 0.05,
        "init_ms (warm-up, before the loop)": round(t_init * 1e3, 1),
        "close_ms": round(t_close * 1e3, 1),
        "file_bytes": size,
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
