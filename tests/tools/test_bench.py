"""``helisim bench``: the --quick run produces the benchmark JSON with every key (smoke test; no timing
assertions: speed is measured by the benchmark, never by a test)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rotor_db.atomic import atomic_write_json
from tools.benchlib import percentiles

ROOT = Path(__file__).resolve().parents[2]
PCT = {"p50", "p90", "p99", "max"}


def _is_pct(d):
    return isinstance(d, dict) and set(d) >= PCT and d["p50"] <= d["p90"] <= d["p99"] <= d["max"]


def test_percentiles_match_numpy_and_empty_is_none():
    x = np.random.default_rng(0).exponential(size=1001)
    p = percentiles(x, 1e6, digits=None)
    assert p["p50"] == pytest.approx(np.median(x) * 1e6)
    assert p["p99"] == pytest.approx(np.percentile(x, 99) * 1e6)
    assert p["max"] == pytest.approx(x.max() * 1e6)
    assert percentiles([]) is None


def test_write_json_atomic_replaces_and_leaves_no_temp(tmp_path):
    out = tmp_path / "sub" / "b.json"
    atomic_write_json(out, {"a": 1}, indent=2, default=str)
    atomic_write_json(out, {"a": 2}, indent=2, default=str)
    assert json.loads(out.read_text()) == {"a": 2}
    assert [p.name for p in out.parent.iterdir()] == ["b.json"]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    p = subprocess.run([sys.executable, "-m", "sim.cli", "bench", "--quick", "--json", "--out", str(out)],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout), json.loads(out.read_text())


def test_quick_json_has_every_key(quick):
    printed, doc = quick
    assert printed == doc  # --json prints exactly what --out holds
    rom_ok = doc["rom"]["available"] and doc["rom"].get("flown", False)
    if not rom_ok:
        assert doc["rom"]["reason"]  # ROM absent (or not flyable): said why
    for key in ("full_frame_us", "io_frame_us", "query_step_us", "loop_frame_us"):
        assert _is_pct(doc[key]), key
    if rom_ok:
        assert _is_pct(doc["rom_frame_us"]) and doc["full_over_rom"] > 0
    else:
        assert doc["rom_frame_us"] is None and doc["full_over_rom"] is None
    assert set(doc["budget_fraction"]) == {"100_hz", "200_hz", "500_hz"}
    for rate, v in doc["budget_fraction"].items():
        assert set(v) == {"rom", "io"}, rate
        assert (v["rom"] is None) == (not rom_ok)
        assert v["io"]["p50"] > 0
    assert doc["budget_fraction"]["500_hz"]["io"]["p50"] > doc["budget_fraction"]["100_hz"]["io"]["p50"]
    rt = doc["realtime"]
    assert isinstance(rt["overruns"], int) and 0 <= rt["overruns"] <= rt["frames"]
    assert rt["rotor"] == ("rom" if rom_ok else "full") and rt["frames"] == 1000
    assert set(rt["jitter_us"]) >= PCT
    st = doc["start_s"]
    assert st["cold"] is None and st["cold_reason"]  # --quick skips the cold start, documented
    assert st["warm"] > 0
    assert "database" in doc["query_step"]
    if doc["peer"]["ran"]:
        assert _is_pct(doc["jsbsim_frame_us"]) and doc["full_over_jsbsim"] > 0
        assert (doc["rom_over_jsbsim"] is None) == (not rom_ok)
    else:
        assert doc["peer"]["reason"] and doc["jsbsim_frame_us"] is None and doc["rom_over_jsbsim"] is None
    hl = doc["headless_flight"]
    for kind in ("rom", "full") if rom_ok else ("full",):
        f = hl[kind]
        assert f["scenario"] == "hover" and f["pilot_model"] and f["status"] == "completed"
        assert f["sim_s"] == 3.0 and f["frames"] == 600 and 0 < f["wall_s"] <= f["run_wall_s"]
        assert f["wall_per_sim_s_ms"] == pytest.approx(1e3 * f["wall_s"] / f["sim_s"], abs=5e-3)
    if rom_ok:
        assert doc["headless_full_over_rom"] > 1
    js = doc["jsbsim_flight"]
    if js is not None:
        assert js["script"] == "scripts/ah1s_flight_test.xml" and abs(js["sim_s"] - 3.0) < js["dt_s"] + 1e-9
        assert js["wall_per_sim_s_ms"] > 0
        assert (doc["headless_over_jsbsim"] is None) == (not rom_ok)
    else:
        assert doc["jsbsim_flight_reason"] and doc["headless_over_jsbsim"] is None
    assert doc["io_budget_share_200hz_p50"] == doc["budget_fraction"]["200_hz"]["io"]["p50"]
    m = doc["machine"]
    for key in ("cpu", "cores", "load_average_start", "load_average_end", "python", "numpy", "numba"):
        assert key in m, key
    assert doc["command"].startswith("helisim bench") and "--quick" in doc["command"]
    assert doc["io"]["mavlink"]["endpoint"]["tx_messages"] > 0 and doc["io"]["rerun_rrd_bytes"] > 0
