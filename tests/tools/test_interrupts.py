"""Ctrl-C and SIGTERM on the job commands: a real signal to a real ``helisim`` subprocess; exit 130 / 143,
no traceback, and what finished is in the cache (the same command resumes without recomputing it)."""

from __future__ import annotations

import signal
import time

import pytest

from tests.tools.test_build_db import MICRO, _cli_build, _entries
from tools.jobcache import JobCache


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_build_exits_cleanly_and_resumes_without_recomputing(tmp_path, sig, code):
    from tools.build_db import build

    cfg = tmp_path / "micro.toml"
    cfg.write_text(MICRO)
    cache = tmp_path / "cache"
    out = tmp_path / "micro.npz"
    proc = _cli_build(cfg, out, cache)
    t0 = time.time()
    try:
        while time.time() - t0 < 600:
            done = _entries(cache) if cache.exists() else []
            if len(done) >= 2 or proc.poll() is not None:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the build ended before it could be interrupted"
        proc.send_signal(sig)
        stdout, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = stdout.decode() if isinstance(stdout, bytes) else stdout
    assert proc.returncode == code, text[-2000:]
    assert "Traceback" not in text and "interrupted by" in text and "resumes" in text
    assert not out.exists()
    done = {p.name: p.stat().st_mtime_ns for p in _entries(cache)}
    assert 2 <= len(done) < 6 and not list(cache.glob("*.tmp-*"))
    rep = build(cfg, out, workers=0, cache_dir=cache, progress=False)
    assert rep["jobs"]["cached"] == len(done) and rep["jobs"]["computed"] == 6 - len(done)
    assert {p.name: p.stat().st_mtime_ns for p in JobCache(cache).entries() if p.name in done} == done
