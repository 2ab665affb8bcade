"""Shared helpers of the benchmark scripts in ``tools/``: percentiles, per-call timing, machine description.
Benchmarks print JSON (written with ``rotor_db.atomic.atomic_write_json``); nothing here asserts a time.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Iterable

import numpy as np

__all__ = [
    "percentiles",
    "per_call_us",
    "best_of",
    "cpu_model",
    "machine_info",
    "load_average",
]


def percentiles(samples: Iterable[float], scale: float = 1.0, digits: int | None = 2) -> dict | None:
    """``{p50, p90, p99, max}`` of ``samples`` times ``scale`` (e.g. 1e6 for seconds -> microseconds);
    None for an empty sample (nothing was measured)."""
    a = np.asarray(list(samples) if not isinstance(samples, np.ndarray) else samples, dtype=float) * scale
    if a.size == 0:
        return None
    p50, p90, p99 = np.percentile(a, [50.0, 90.0, 99.0])
    out = {"p50": float(p50), "p90": float(p90), "p99": float(p99), "max": float(a.max())}
    if digits is not None:
        out = {k: round(v, digits) for k, v in out.items()}
    return out


def per_call_us(fn: Callable[[], object], n: int) -> float:
    """Mean wall time of ``fn()`` over ``n`` back-to-back calls [us] (warm it up first)."""
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e6


def best_of(fn: Callable[[], object], repeat: int = 3) -> float:
    """Shortest wall time of ``repeat`` calls of ``fn()`` [s]."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo (``platform.processor()`` elsewhere)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def load_average() -> list[float] | None:
    """1, 5 and 15 min load averages (None where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def machine_info() -> dict:
    """CPU model, core count, load average now, Python / numpy / numba versions."""
    import numba

    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "load_average_start": load_average(),
    }
