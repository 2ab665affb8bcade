"""A live Rerun viewer killed and restarted mid-flight: reported once, reconnected, the file unharmed.

A headless ``rerun --serve-grpc --save`` stands in for the viewer (the real gRPC peer)."""

import signal
import socket
import subprocess
import time
import warnings

import pytest

from sim.io.telemetry import RerunSink, rerun_executable
from tests.sim.io.test_telemetry import SCHEMA, closed_port, flight_rows, read_store, temporal


def _serve(exe, port, path):
    cmd = [exe, "--serve-grpc", "--port", str(port), "--bind", "127.0.0.1", "--save", str(path)]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), 0.1).close()
            return p
        except OSError:
            time.sleep(0.05)
    p.kill()
    raise AssertionError("rerun --serve-grpc did not come up")


def _stop(p):
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _fly_paced(sink, rows, period):
    for r in rows:
        sink.write(r)
        time.sleep(period)


@pytest.mark.network
def test_a_viewer_killed_and_restarted_is_reported_once_and_reconnected(tmp_path):
    exe = rerun_executable()
    if exe is None:
        pytest.skip("no rerun CLI")
    port = closed_port()
    first = _serve(exe, port, tmp_path / "v1.rrd")
    second = None
    rows = flight_rows(SCHEMA, seconds=6.0)
    try:
        sink = RerunSink(SCHEMA, targets=[str(tmp_path / "f.rrd"), f"connect=rerun+http://127.0.0.1:{port}/proxy"],
                         watch_period=0.2)
        _fly_paced(sink, rows[:400], 0.002)
        first.kill()  # the viewer dies
        first.wait()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            _fly_paced(sink, rows[400:800], 0.003)
        lost = [w for w in caught if "lost" in str(w.message)]
        assert len(lost) == 1, [str(w.message) for w in caught]
        second = _serve(exe, port, tmp_path / "v2.rrd")  # and comes back on the same port
        _fly_paced(sink, rows[800:], 0.005)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sink.close(timeout=3.0)
        assert sink.viewer_losses == 1 and sink.viewer_reconnects == 1
    finally:
        _stop(first)
        if second is not None:
            _stop(second)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, f_file, _ = temporal(read_store(tmp_path / "f.rrd"), "/sim/telemetry/flight/altitude",
                                "Scalars:scalars")
        _, f_back, _ = temporal(read_store(tmp_path / "v2.rrd"), "/sim/telemetry/flight/altitude",
                                "Scalars:scalars")
    assert list(f_file) == list(range(0, len(rows), 4))  # the file: every kept frame
    assert len(f_back) > 20 and f_back[-1] == f_file[-1]  # the restarted viewer: the flight from then on
    # nothing from before the first viewer died: the sink does not replay the flight on a reconnect; the
    # last frames sent while no viewer listened may still reach the new one from the SDK's send buffer
    assert f_back[0] >= 400
