"""Real-time pacing of a fixed-step loop against the wall clock.

Frame ``k`` (0-based) of a loop with step ``dt`` is due to END at wall time ``t0 + (k + 1) dt``, where ``t0``
is the moment :meth:`Pacer.start` was called. After computing a frame the loop calls
:meth:`Pacer.wait_next`, which sleeps until shortly before that deadline (``time.sleep`` is coarse and
wakes late by 50 us .. several ms on a loaded machine) and then spins on ``time.perf_counter_ns`` for the
last ``spin_s`` so the next frame starts on time.

Policy when late (never drop simulated time)
--------------------------------------------
A frame that finishes after its deadline is an **overrun**; it is counted and its lateness recorded.
The pacer never skips frames and never stretches ``dt``: every frame is still simulated with the same
``dt``, so simulated time is never lost.

* Lateness up to ``max_catchup_s`` (default 0.25 s): the schedule is kept. The following frames start
  immediately, back to back, until the loop is again ahead of the wall clock (catch-up). Simulated time
  and wall time re-align; the pilot sees a short hiccup, not a time warp.
* Lateness beyond ``max_catchup_s`` (a stall: swapping, a debugger, a suspended process): catching up
  would fast-forward many seconds of flight in a burst, which is worse for a pilot in the loop. The
  schedule is re-anchored at the current time instead: the simulation then runs **behind** the wall clock
  by the excess, which is accumulated in ``slip_s`` and counted in ``resyncs``. Simulated time is still
  complete; it is the real-time correspondence that is reported as lost.

The garbage collector
---------------------
A full collection of Python's cyclic garbage collector scans every tracked object: after the simulator's
start (numba, numpy, the telemetry and MAVLink libraries, about 100 000 objects) one can take longer
than a frame (``stats()["gc"]["initial_full_collection_s"]`` is what it took at the start of the run).
:meth:`Pacer.start` therefore collects once and freezes what is there (``gc.freeze``: the startup heap
moves to a permanent generation that later collections skip; a full collection then scans only what the
run itself allocated), and times every collection during the run (``gc.callbacks``); :meth:`Pacer.stop`
unfreezes. ``gc_freeze=False`` leaves the collector alone.

Statistics (:meth:`Pacer.stats`) give frame work time (from the wake-up of the previous wait to the call
of ``wait_next``), the CPU time the loop's thread spent in it (``time.thread_time_ns``) and wake jitter
(wake-up time minus the deadline, on frames that were on time) as p50/p90/p99/max, the overrun count, the
maximum lateness, the slip, and the real-time factor. ``overruns_waiting`` counts the overruns whose frame
used less CPU than one period: the frame's own work fitted, the time went to waiting (for a CPU taken by
other processes, for the interpreter lock held by another thread, or a late wake-up) -- on a loaded
machine, the overruns the load caused. Samples go
into fixed histograms (:class:`DurationHistogram`: logarithmic bins 1 % wide from 100 ns to 100 s), so a
session of any length keeps the same few kilobytes; percentiles are exact to the bin (1 %), maxima exact.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable

import numpy as np

__all__ = ["Pacer", "DurationHistogram"]

_NS = 1_000_000_000


class DurationHistogram:
    """Durations [ns] counted in logarithmic bins (ratio ``1 + rel`` between bin edges, from ``lo_ns`` to
    ``hi_ns``; below and above counted in the first and last bin): fixed memory for any number of samples.
    :meth:`percentile` gives the geometric centre of the bin holding it (within ``rel / 2``); the maximum
    and the count are exact."""

    def __init__(self, lo_ns: float = 100.0, hi_ns: float = 100.0 * _NS, rel: float = 0.01):
        self._lo = float(lo_ns)
        self._log_ratio = float(np.log1p(rel))
        self._n_bins = int(np.ceil(np.log(hi_ns / lo_ns) / self._log_ratio)) + 1
        self.counts = np.zeros(self._n_bins, np.int64)
        self.n = 0
        self.max_ns = 0
        self.total_ns = 0

    def __len__(self) -> int:
        return self.n

    def add(self, ns: int) -> None:
        if ns > self.max_ns:
            self.max_ns = ns
        self.n += 1
        self.total_ns += ns
        i = 0 if ns <= self._lo else int(math.log(ns / self._lo) / self._log_ratio) + 1
        self.counts[min(i, self._n_bins - 1)] += 1

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile [ns] (0 <= q <= 100); NaN without samples."""
        if self.n == 0:
            return math.nan
        rank = max(1, int(math.ceil(q / 100.0 * self.n)))
        i = int(np.searchsorted(np.cumsum(self.counts), rank))
        if i == 0:
            return min(self._lo, float(self.max_ns))
        centre = self._lo * math.exp((i - 0.5) * self._log_ratio)
        return min(centre, float(self.max_ns))


class Pacer:
    """Lock a fixed-step loop to the wall clock.

    Parameters
    ----------
    dt : frame period [s], > 0.
    spin_s : busy-wait for the last ``spin_s`` [s] before each deadline (0 disables spinning: pure sleep).
    max_catchup_s : lateness [s] up to which late frames are caught up; beyond it the schedule is
        re-anchored and the excess counted as slip (see the module docstring).
    clock_ns, sleep : the monotonic clock (int ns) and sleep function; the defaults are
        ``time.perf_counter_ns`` and ``time.sleep``. Exposed so that a loop can share one clock.

    Usage::

        pacer = Pacer(0.005)
        pacer.start()
        for k in range(n):
            step()
            lateness = pacer.wait_next()   # [s], > 0 when this frame overran its deadline
        summary["pacing"] = pacer.stats()
    """

    def __init__(
        self,
        dt: float,
        *,
        spin_s: float = 0.0005,
        max_catchup_s: float = 0.25,
        clock_ns: Callable[[], int] = time.perf_counter_ns,
        sleep: Callable[[float], None] = time.sleep,
        gc_freeze: bool = True,
    ):
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"Pacer: dt must be a positive number of seconds, got {dt!r}")
        if not (np.isfinite(spin_s) and 0.0 <= spin_s):
            raise ValueError(f"Pacer: spin_s must be >= 0 s, got {spin_s!r}")
        if not (np.isfinite(max_catchup_s) and max_catchup_s >= dt):
            raise ValueError(f"Pacer: max_catchup_s must be >= dt = {dt} s, got {max_catchup_s!r}")
        self.dt = float(dt)
        self._dt_ns = int(round(dt * _NS))
        self._spin_ns = int(round(spin_s * _NS))
        self._catchup_ns = int(round(max_catchup_s * _NS))
        self._clock = clock_ns
        self._sleep = sleep
        self._t0 = None
        self._deadline = 0
        self._wake = 0
        self.frames = 0
        self.overruns = 0
        self.overruns_waiting = 0
        self.resyncs = 0
        self._slip_ns = 0
        self._max_late_ns = 0
        self._work = DurationHistogram()
        self._cpu = DurationHistogram()
        self._wake_cpu = 0
        self._jitter = DurationHistogram()
        self._late = DurationHistogram()
        self._gc_freeze = bool(gc_freeze)
        self._gc_on = False
        self._gc_t = 0
        self._gc_n = [0, 0, 0]
        self._gc_pause = DurationHistogram()
        self._gc_initial_ns = 0

    def _gc_callback(self, phase: str, info: dict) -> None:
        # perf_counter_ns, not the injectable clock: a collection's pause is always real time
        if phase == "start":
            self._gc_t = time.perf_counter_ns()
        else:
            self._gc_pause.add(time.perf_counter_ns() - self._gc_t)
            self._gc_n[info.get("generation", 2)] += 1

    # ------------------------------------------------------------------ schedule
    def start(self) -> None:
        """Anchor the schedule at the current time (the first frame starts now); with ``gc_freeze`` first
        collect and freeze the heap and start timing the collections (module docstring)."""
        if self._gc_freeze and not self._gc_on:
            t = time.perf_counter_ns()
            gc.collect()
            self._gc_initial_ns = time.perf_counter_ns() - t  # what one full collection costs now
            gc.freeze()
            gc.callbacks.append(self._gc_callback)
            self._gc_on = True
        now = self._clock()
        self._t0 = now
        self._deadline = now + self._dt_ns
        self._wake = now
        self._wake_cpu = time.thread_time_ns()

    def stop(self) -> None:
        """End of the paced run: stop timing the collections and unfreeze the heap (idempotent)."""
        if self._gc_on:
            gc.callbacks.remove(self._gc_callback)
            gc.unfreeze()
            self._gc_on = False

    @property
    def started(self) -> bool:
        return self._t0 is not None

    def wait_next(self) -> float:
        """Mark the end of a frame, wait for the start of the next one; return this frame's lateness [s].

        Lateness is 0.0 when the frame finished before its deadline (the pacer then waits), otherwise the
        time by which it overran (the next frame then starts at once; see the module docstring for the
        catch-up / re-anchor policy).
        """
        if self._t0 is None:
            self.start()
        now = self._clock()
        cpu = time.thread_time_ns()  # the thread's CPU time, always real (not the injectable clock)
        self._work.add(now - self._wake)
        cpu_frame = cpu - self._wake_cpu
        self._cpu.add(cpu_frame)
        deadline = self._deadline
        self.frames += 1
        late = now - deadline
        if late > 0:
            self.overruns += 1
            if cpu_frame < self._dt_ns:
                self.overruns_waiting += 1
            self._late.add(late)
            if late > self._max_late_ns:
                self._max_late_ns = late
            if late > self._catchup_ns:
                # stall: re-anchor instead of fast-forwarding; the excess is reported as slip
                self.resyncs += 1
                self._slip_ns += late
                self._deadline = now + self._dt_ns
            else:
                self._deadline = deadline + self._dt_ns
            self._wake = now
            self._wake_cpu = cpu
            return late / _NS
        # on time: coarse sleep, then spin to the deadline
        remaining = deadline - now - self._spin_ns
        if remaining > 0:
            self._sleep(remaining / _NS)
        now = self._clock()
        while now < deadline:
            now = self._clock()
        self._jitter.add(max(0, now - deadline))
        self._deadline = deadline + self._dt_ns
        self._wake = now
        self._wake_cpu = time.thread_time_ns()
        return 0.0

    # ------------------------------------------------------------------ reporting
    @property
    def sim_time(self) -> float:
        """Simulated time paced so far, frames * dt [s]."""
        return self.frames * self.dt

    @property
    def lag(self) -> float:
        """How far the loop is behind its schedule right now [s] (0 when ahead)."""
        if self._t0 is None:
            return 0.0
        return max(0.0, (self._clock() - self._deadline + self._dt_ns) / _NS)

    def stats(self) -> dict:
        """Pacing summary for the run report (seconds; percentiles over all frames so far)."""
        # wall time up to the end of the last paced frame (not "now": stats may be read much later)
        wall = (self._wake - self._t0) / _NS if self._t0 is not None else 0.0

        def pct(h: DurationHistogram) -> dict:
            if len(h) == 0:
                return {"p50": None, "p90": None, "p99": None, "p999": None, "max": None}
            out = {k: h.percentile(q) / _NS for k, q in (("p50", 50.0), ("p90", 90.0), ("p99", 99.0),
                                                          ("p999", 99.9))}
            out["max"] = h.max_ns / _NS
            return out

        return {
            "dt_s": self.dt,
            "frames": self.frames,
            "sim_time_s": self.sim_time,
            "wall_time_s": wall,
            "realtime_factor": (self.sim_time / wall) if wall > 0 else None,
            "overruns": self.overruns,
            "overruns_waiting": self.overruns_waiting,
            "overrun_fraction": (self.overruns / self.frames) if self.frames else 0.0,
            "max_lateness_s": self._max_late_ns / _NS,
            "resyncs": self.resyncs,
            "slip_s": self._slip_ns / _NS,
            "frame_time_s": pct(self._work),
            "frame_cpu_s": pct(self._cpu),
            "jitter_s": pct(self._jitter),
            "lateness_s": pct(self._late),
            "gc": {"frozen": self._gc_freeze, "initial_full_collection_s": self._gc_initial_ns / _NS,
                   "collections": list(self._gc_n),
                   "max_pause_s": self._gc_pause.max_ns / _NS,
                   "total_pause_s": self._gc_pause.total_ns / _NS},
        }
