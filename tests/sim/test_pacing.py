"""Pacer: schedule, overrun detection, catch-up and re-anchor policy, statistics.

Pass/fail never depends on timing precision beyond generous bounds: overruns are provoked by sleeping far
longer than a frame, and wall-clock checks allow a large margin for a loaded 2-core machine. The policy
itself is also checked exactly with a scripted clock (the clock is an input of the pacer, like the frame
step; a scripted clock makes "the loop was 0.4 s late" a fact, not a hope).
"""

import time

import pytest

from sim.pacing import Pacer


@pytest.fixture(autouse=True)
def _collector_restored():
    """A test's pacers that were started and not stopped leave the heap frozen and their callback in
    ``gc.callbacks``: restored after each test (the flight loop always stops its pacer)."""
    import gc

    callbacks = list(gc.callbacks)
    yield
    gc.callbacks[:] = callbacks
    gc.unfreeze()


class ScriptedClock:
    """A monotonic ns clock advanced explicitly; ``sleep`` advances it by the requested time."""

    def __init__(self):
        self.now = 1_000_000_000
        self.sleeps = []

    def clock(self):
        return self.now

    def sleep(self, s):
        self.sleeps.append(s)
        self.now += int(round(s * 1e9))

    def work(self, s):
        self.now += int(round(s * 1e9))


def test_rejects_bad_arguments():
    with pytest.raises(ValueError, match="dt"):
        Pacer(0.0)
    with pytest.raises(ValueError, match="dt"):
        Pacer(float("nan"))
    with pytest.raises(ValueError, match="spin_s"):
        Pacer(0.01, spin_s=-1)
    with pytest.raises(ValueError, match="max_catchup_s"):
        Pacer(0.01, max_catchup_s=0.001)


def test_on_time_frames_sleep_to_the_deadline_exactly_scripted():
    c = ScriptedClock()
    p = Pacer(0.01, spin_s=0.0, clock_ns=c.clock, sleep=c.sleep)
    p.start()
    t0 = c.now
    for k in range(5):
        c.work(0.003)
        assert p.wait_next() == 0.0
        assert c.now == t0 + (k + 1) * 10_000_000  # woke exactly at the deadline
    s = p.stats()
    assert s["overruns"] == 0 and s["frames"] == 5
    assert s["frame_time_s"]["max"] == pytest.approx(0.003)
    assert s["jitter_s"]["max"] == 0.0
    assert s["sim_time_s"] == pytest.approx(0.05)
    assert s["realtime_factor"] == pytest.approx(1.0)


def test_late_frame_is_counted_and_the_next_frames_catch_up_scripted():
    c = ScriptedClock()
    p = Pacer(0.01, spin_s=0.0, clock_ns=c.clock, sleep=c.sleep)
    p.start()
    t0 = c.now
    c.work(0.035)  # frame 0 ends 25 ms after its deadline
    assert p.wait_next() == pytest.approx(0.025)
    # frames 1 and 2 were due at 20 and 30 ms: they run without waiting
    n_sleeps = len(c.sleeps)
    c.work(0.001)
    assert p.wait_next() == pytest.approx(0.016)
    c.work(0.001)
    assert p.wait_next() == pytest.approx(0.007)
    assert len(c.sleeps) == n_sleeps  # no sleep while catching up
    c.work(0.001)  # frame 3 due at 40 ms, now 38 ms: on time again
    assert p.wait_next() == 0.0
    assert c.now == t0 + 40_000_000  # back on the original schedule: no simulated time dropped
    s = p.stats()
    assert s["overruns"] == 3 and s["resyncs"] == 0 and s["slip_s"] == 0.0
    assert s["max_lateness_s"] == pytest.approx(0.025)
    assert s["realtime_factor"] == pytest.approx(1.0)


def test_stall_beyond_max_catchup_reanchors_and_reports_slip_scripted():
    c = ScriptedClock()
    p = Pacer(0.01, spin_s=0.0, max_catchup_s=0.1, clock_ns=c.clock, sleep=c.sleep)
    p.start()
    c.work(0.51)  # 0.5 s late: a stall
    assert p.wait_next() == pytest.approx(0.5)
    t_stall = c.now
    c.work(0.002)
    assert p.wait_next() == 0.0  # re-anchored: the next frame is due one dt after the stall
    assert c.now == t_stall + 10_000_000
    s = p.stats()
    assert s["resyncs"] == 1 and s["overruns"] == 1
    assert s["slip_s"] == pytest.approx(0.5)
    assert s["frames"] == 2 and s["sim_time_s"] == pytest.approx(0.02)  # every frame still simulated
    assert s["realtime_factor"] < 0.1


def test_real_clock_paces_and_detects_a_provoked_overrun():
    dt = 0.005
    p = Pacer(dt, spin_s=0.0005)
    p.start()
    t0 = time.perf_counter()
    lates = []
    for k in range(40):
        if k == 10:
            time.sleep(0.04)  # 8 frames' worth: certainly an overrun
        lates.append(p.wait_next())
    wall = time.perf_counter() - t0
    s = p.stats()
    assert lates[10] > 0.02
    assert s["overruns"] >= 1
    assert s["max_lateness_s"] >= 0.02
    assert s["frames"] == 40
    # paced, not free-running: 40 frames of 5 ms take about 0.2 s; generous bounds for a loaded machine
    assert 0.19 <= wall < 2.0
    for key in ("frame_time_s", "jitter_s"):
        d = s[key]
        assert d["p50"] <= d["p90"] <= d["p99"] <= d["max"]
    assert s["jitter_s"]["p50"] >= 0.0


def test_stats_before_any_frame():
    s = Pacer(0.01).stats()
    assert s["frames"] == 0 and s["overruns"] == 0 and s["frame_time_s"]["p50"] is None


def test_start_freezes_the_heap_times_each_collection_and_stop_unfreezes():
    """``gc_freeze``: the startup heap is frozen (a full collection then skips it) and every collection
    during the run is counted by generation with its pause; ``stop`` restores the collector."""
    import gc

    class Node:
        pass

    gc.unfreeze()
    p = Pacer(0.01)
    p.start()
    try:
        assert gc.get_freeze_count() > 0
        for _ in range(1000):  # garbage cycles: automatic generation-0 collections (threshold 700)
            a, b = Node(), Node()
            a.other, b.other = b, a
        del a, b
        n = p.stats()["gc"]["collections"]
        assert n[0] >= 1
        assert gc.collect() > 0  # the explicit full collection finds what was left
        g = p.stats()["gc"]
        assert g["frozen"] and g["collections"][2] == n[2] + 1 and g["initial_full_collection_s"] > 0.0
        assert 0.0 < g["max_pause_s"] <= g["total_pause_s"]
    finally:
        p.stop()
    assert gc.get_freeze_count() == 0
    p.stop()  # idempotent
    n = p.stats()["gc"]["collections"][2]
    gc.collect()
    assert p.stats()["gc"]["collections"][2] == n  # no longer timed


def test_gc_freeze_off_leaves_the_collector_alone():
    import gc

    gc.unfreeze()
    p = Pacer(0.01, gc_freeze=False)
    p.start()
    gc.collect()
    assert gc.get_freeze_count() == 0 and p.stats()["gc"] == {
        "frozen": False, "initial_full_collection_s": 0.0, "collections": [0, 0, 0], "max_pause_s": 0.0,
        "total_pause_s": 0.0}
    p.stop()


def test_an_overrun_spent_waiting_is_told_from_one_spent_computing():
    """The frame's thread CPU time tells them apart: a frame that slept past its deadline (as one that
    waits for a CPU taken by another process) is ``overruns_waiting``; one that computed past it is not."""
    dt = 0.005
    p = Pacer(dt, spin_s=0.0)
    p.start()
    p.wait_next()
    time.sleep(0.04)  # waiting: almost no CPU
    assert p.wait_next() > 0.0
    c0 = time.thread_time_ns()
    while time.thread_time_ns() - c0 < 15_000_000:  # computing: 15 ms of this thread's CPU, 3 periods
        pass
    assert p.wait_next() > 0.0
    s = p.stats()
    assert s["overruns"] >= 2 and s["overruns_waiting"] == s["overruns"] - 1
    assert s["frame_cpu_s"]["max"] >= 0.015
