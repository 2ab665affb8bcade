"""Flights of any length in fixed memory: the record streamed to disk, endless flights stopped by a signal,
output directories that cannot be written or fill up (real subprocesses, real signals, real OS errors)."""

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sim.io.record import read_record
from sim.scenario import scenarios_dir

ROOT = Path(__file__).resolve().parents[2]


def _scenario(tmp_path, formats='["npz"]', decimation=1) -> Path:
    """The shipped hover with the outputs given (its expectations dropped: they hold for its duration)."""
    text = (scenarios_dir() / "hover.toml").read_text()
    text = text[:text.index("[outputs]")]
    p = tmp_path / "hover_out.toml"
    p.write_text(text + f"\n[outputs]\nformats = {formats}\ndecimation = {decimation}\n")
    return p


def _fly_cmd(scenario, out, *extra):
    return [sys.executable, "-m", "sim.cli", "fly", str(scenario), "--no-progress", "--out", str(out), *extra]


_PEAK_RSS = """
import resource, subprocess, sys
r = subprocess.run(sys.argv[1:], capture_output=True, text=True)
print(r.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
sys.stderr.write(r.stderr)
"""


def _peak_rss_kb(cmd) -> int:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-c", _PEAK_RSS, *cmd], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=900)
    code, kb = (int(x) for x in r.stdout.split())
    assert code == 0, r.stderr
    return kb


@pytest.mark.slow
def test_resident_memory_does_not_grow_with_the_flight_duration(tmp_path):
    """A 60 s and a 600 s headless flight (12 000 and 120 000 frames, both converted to history.npz at the
    end): the same peak resident memory within a few MB."""
    sc = _scenario(tmp_path)
    short = _peak_rss_kb(_fly_cmd(sc, tmp_path / "s", "--duration-s", "60"))
    long_ = _peak_rss_kb(_fly_cmd(sc, tmp_path / "l", "--duration-s", "600"))
    assert abs(long_ - short) < 8 * 1024, (short, long_)
    h = read_record(tmp_path / "l" / "history.npz")
    assert len(h) == 120_001 and h["t"][-1] == pytest.approx(600.0)


def test_the_stream_and_its_conversions_are_the_in_memory_record(tmp_path):
    """A windowed flight (a window much shorter than the flight, turbulence on) streams and converts to
    exactly the record of the same flight held in memory, decimated alike."""
    import dataclasses

    from sim.conventions import KT
    from sim.loop import Flight
    from sim.scenario import Turbulence, load_scenario

    sc = load_scenario(_scenario(tmp_path, formats='["npz", "csv", "parquet"]', decimation=3))
    sc = dataclasses.replace(sc, turbulence=Turbulence(wind_20ft=15 * KT, seed=3))
    a = Flight(sc, rotor="rom", duration=4.0).run(out_dir=tmp_path / "a")
    b = Flight(sc, rotor="rom", duration=4.0, window_frames=150).run(out_dir=tmp_path / "b")
    assert b.first_frame > 0 and a.first_frame == 0
    keep = [n != "frame_wall" for n in a.schema.names]
    ref = read_record(tmp_path / "a" / "history.npz")
    for name in ("history.arrows", "history.npz", "history.csv", "history.parquet"):
        got = read_record(tmp_path / "b" / name)
        assert got.names == ref.names
        assert np.array_equal(got.data[:, keep], ref.data[:, keep], equal_nan=True), name
    assert len(ref) == len(range(0, 801, 3)) + 1  # every third frame and the last one
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s["record"]["converted"] and s["record"]["rows_lost"] == 0


def test_an_endless_headless_flight_flies_until_sigterm(tmp_path):
    sc = _scenario(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = tmp_path / "run"
    proc = subprocess.Popen(_fly_cmd(sc, out, "--duration-s", "inf"), cwd=ROOT, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 240
        stream = out / "history.arrows"
        while time.monotonic() < deadline and not (stream.exists() and stream.stat().st_size > 4_000_000):
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.2)  # at least a chunk of ten seconds flown
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "SIGTERM" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and "SIGTERM" in s["reason"]
    h = read_record(out / "history.npz")
    assert len(h) == s["frames"] + 1 and s["duration_s"] > 10.0
    assert np.all(np.diff(h["t"]) > 0)


def test_an_output_directory_that_cannot_be_created_is_named_before_flying(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run(_fly_cmd(_scenario(tmp_path), blocker / "run", "--duration-s", "1"), cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 2
    assert str(blocker / "run") in r.stderr and "Traceback" not in r.stderr
    assert "flew" not in r.stdout


def test_a_disk_that_fills_mid_flight_is_reported_and_the_record_goes_on_elsewhere(tmp_path):
    """The file-size limit (RLIMIT_FSIZE) makes the kernel refuse writes past 3 MB, as a full disk does:
    the failure is reported with the path and the time, the record goes on in a rescue directory, the
    exit code is 1, and every frame is on disk in one of the two files."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), TMPDIR=str(tmp_path / "rescue"))
    (tmp_path / "rescue").mkdir()
    out = tmp_path / "run"

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (3_000_000, 3_000_000))

    # chunks of 2000 rows are 2.35 MB: the second fails in the first file, the rescue file takes the rest
    r = subprocess.run(_fly_cmd(_scenario(tmp_path), out, "--duration-s", "22"), cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=600, preexec_fn=limit)
    assert r.returncode == 1, r.stderr
    assert f"{out / 'history.arrows'} failed at t = " in r.stderr and "Traceback" not in r.stderr
    rescued = list((tmp_path / "rescue").glob("helisim-rescue-hover-*/history.arrows"))
    assert len(rescued) == 1 and str(rescued[0]) in r.stderr
    first, rest = read_record(out / "history.arrows"), read_record(rescued[0])
    t = np.concatenate([first["t"], rest["t"]])
    assert t[0] == 0.0 and t[-1] == pytest.approx(22.0)
    assert np.array_equal(t, np.arange(len(t)) * 0.005)  # every frame once, in order
    s = json.loads((rescued[0].parent / "summary.json").read_text())
    assert s["record"]["stream_rescued_to"] == str(rescued[0]) and s["record"]["rows_lost"] == 0


def _fly_limited(tmp_path, limit_bytes, *args, formats='["npz"]'):
    """``helisim fly`` with writes past ``limit_bytes`` per file refused by the kernel (RLIMIT_FSIZE, as
    a full disk refuses them) and $TMPDIR (the rescue directories) in ``tmp_path/rescue``."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), TMPDIR=str(tmp_path / "rescue"))
    (tmp_path / "rescue").mkdir()
    out = tmp_path / "run"

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    r = subprocess.run(_fly_cmd(_scenario(tmp_path, formats=formats), out, *args), cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=600, preexec_fn=limit)
    return r, out


def test_a_conversion_that_fails_names_the_whole_stream_and_rescues_the_window(tmp_path):
    """12 s (2401 rows, 2.8 MB of stream) fit under a 4 MB limit; their CSV (about 7 MB) does not: the
    failure names the directory, the stream that holds the whole record and the rescue directory with the
    last window in memory and the summary."""
    r, out = _fly_limited(tmp_path, 4_000_000, "--duration-s", "12", formats='["csv"]')
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert f"writing the flight's outputs to {out} failed" in r.stderr
    assert f"the whole record is in {out / 'history.arrows'}" in r.stderr
    assert not list(out.glob("history.csv*")) and not list(out.glob(".history.csv*"))
    stream = read_record(out / "history.arrows")
    assert len(stream) == 2401 and stream["t"][-1] == pytest.approx(12.0)
    (rescued,) = (tmp_path / "rescue").glob("helisim-rescue-hover-*")
    assert str(rescued) in r.stderr
    s = json.loads((rescued / "summary.json").read_text())
    assert s["status"] == "completed" and s["record"]["rescued_to"] == str(rescued)
    assert not s["record"]["converted"] and any(e.get("kind") == "record" for e in s["events"])
    window = read_record(rescued / "history.npz")
    assert np.array_equal(window.data, stream.data[-len(window):], equal_nan=True)


def test_when_nothing_can_be_written_it_is_said_without_a_traceback(tmp_path):
    """Every file refused past 100 kB (a 2 s flight's record is about 470 kB): the stream, its rescue, the
    history and its rescue all fail; the exit code is 1 and the message says what was lost."""
    r, out = _fly_limited(tmp_path, 100_000, "--duration-s", "2")
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert f"{out / 'history.arrows'} failed" in r.stderr
    assert "the rescue failed too" in r.stderr and "frames 0 .. 400 are lost" in r.stderr
