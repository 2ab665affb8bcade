"""``helisim bench --soak S --flood mixed``: the live session measured from outside, end to end (a real
``helisim fly`` process, a pymavlink ground station, a flood process on loopback, a real SIGINT)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_a_short_soak_under_a_mixed_flood_writes_its_measurements(tmp_path):
    out = tmp_path / "soak.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "sim.cli", "bench", "--soak", "6", "--flood", "mixed",
                        "--out", str(out)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(out.read_text())
    assert res["status"] == "interrupted" and res["exit_code"] == 130
    assert res["frames"] >= 6 / 0.005 * 0.9 and 0 <= res["overruns_waiting"] <= res["overruns"]
    counts = res["mavlink"]["counts"]
    sent = res["flood_sent"]
    assert sent["garbage_datagrams"] > 0 and sent["valid_messages"] > 0
    # every valid control message of the second system was dropped and counted, none taken
    assert res["mavlink"]["my_gcs"] == 255 and counts["ignored_not_my_gcs"] > 0
    assert counts["garbage_bytes"] > 0
    mc = res["machine"]
    assert mc["cores"] >= 1 and mc["loadavg_1min_mean"] >= 0 and mc["flight_process"]["cpu_fraction"] > 0
    assert res["rss_mb"]["samples"] >= 5 and res["rss_mb"]["end"] > 50
