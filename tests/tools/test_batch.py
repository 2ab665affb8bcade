"""``helisim batch`` (tools/batch.py): real flights, a real Dask cluster, the table read back with pyarrow,
a campaign killed by a real signal and resumed, failed and invalid variants as rows."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from sim.campaign import FIGURES, load_campaign, shipped_campaigns
from sim.cli import main
from sim.scenario import scenarios_dir

ROOT = Path(__file__).resolve().parents[2]

BASE = """
name = "step_hover"
description = "hover at 100 m, a collective step of 0.02 at 1 s (collective open loop)"
duration_s = 10.0
[initial]
speed_kn = 0.0
altitude_m = 100.0
[[inputs]]
channel = "collective"
kind = "step"
amplitude = 0.02
start_s = 1.0
[pilot]
[[pilot.phases]]
start_s = 0.0
hold = ["speed", "lateral_speed", "heading"]
open_loop = ["collective"]
[stop]
altitude_above_m = 100.5
[[expect]]
description = "altitude within 0.5 m"
channel = "alt"
kind = "range"
window_s = [0.0, 2.0]
min_m = 99.5
max_m = 100.5
[[expect]]
description = "climbs less than 0.3 m"
channel = "alt"
kind = "change"
window_s = [0.0, 2.0]
max_m = 0.3
"""

# r0000 nominal: completed; r0001 light: completed, below the database's thrust range; r0002 too heavy:
# no trim (collective at its limit); r0003 the step times 8: climbs through the stop altitude; r0004 a
# climb faster than the airspeed: an invalid variant
CAMPAIGN = """
description = "five variants of a collective step in hover"
scenario = "base.toml"
duration_s = 2.0
[zip]
mass_kg = [2200.0, 2000.0, 3300.0, 2200.0, 2200.0]
input_scale = [1.0, 1.0, 1.0, 8.0, 1.0]
speed_kn = [0.0, 0.0, 0.0, 0.0, 10.0]
climb_fpm = [0.0, 0.0, 0.0, 0.0, 2000.0]
[outputs]
formats = ["npz", "csv"]
decimation = 2
"""


def _write(d: Path, campaign: str = CAMPAIGN, base: str = BASE) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    (d / "base.toml").write_text(base)
    (d / "c.toml").write_text(campaign)
    return d / "c.toml"


def _table(out: Path) -> list[dict]:
    return pq.read_table(out / "runs.parquet").to_pylist()


def _same_table(a, b, ignore=("wall_time_s",)):
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert ra.keys() == rb.keys()
        for k in ra:
            if k in ignore:
                continue
            va, vb = ra[k], rb[k]
            if isinstance(va, float) and np.isnan(va):
                assert isinstance(vb, float) and np.isnan(vb), (ra["run_id"], k)
            else:
                assert va == vb, (ra["run_id"], k, va, vb)


@pytest.fixture(scope="module")
def five(tmp_path_factory):
    d = tmp_path_factory.mktemp("five")
    camp = _write(d)
    assert main(["batch", str(camp), "--out", str(d / "out"), "--workers", "0", "--no-progress"]) == 0
    return camp, d / "out"


def test_table_has_a_row_per_run_with_every_column(five):
    camp, out = five
    rows = _table(out)
    assert [r["run_id"] for r in rows] == [f"r{i:04d}" for i in range(5)]
    cols = set(rows[0])
    assert {"run_id", "mass_kg", "input_scale", "speed_kn", "climb_fpm", "rotor", "status", "error",
            "out_of_envelope", "envelope_limits", "wall_time_s", "cache_key"} <= cols
    assert set(FIGURES) <= cols
    assert {"expect0_min", "expect0_max", "expect0_passed", "expect1_value", "expect1_passed"} <= cols
    assert [r["status"] for r in rows] == ["completed", "completed", "failed", "stopped", "failed"]
    assert [r["mass_kg"] for r in rows] == [2200.0, 2000.0, 3300.0, 2200.0, 2200.0]
    ok, light, heavy, stopped, invalid = rows
    assert ok["error"] == "" and ok["expect0_passed"] is True and ok["expect1_passed"] is True
    assert ok["duration_flown_s"] == pytest.approx(2.0) and 99.9 < ok["alt_final_m"] < 100.3
    assert not ok["out_of_envelope"] and ok["ct_min"] > 0
    assert light["out_of_envelope"] and light["envelope_limits"] == "thrust coefficient"
    assert light["out_of_envelope_s"] == pytest.approx(2.0, abs=0.01) and light["ct_max"] < ok["ct_min"]
    assert "TrimFailure" in heavy["error"] and "theta0" in heavy["error"] and heavy["expect0_passed"] is None
    assert np.isnan(heavy["alt_min_m"])
    assert stopped["error"] == "" and stopped["alt_max_m"] > 100.5 and stopped["duration_flown_s"] < 2.0
    assert stopped["expect0_passed"] is None  # the flight ended before the window did
    assert "invalid variant" in invalid["error"] and "faster than the airspeed" in invalid["error"]
    assert ok["trim_power_kw"] > light["trim_power_kw"]  # heavier needs more power


def test_run_directories_and_campaign_json(five):
    from sim.io.record import read_csv, read_npz, read_summary

    camp, out = five
    s = json.loads((out / "campaign.json").read_text())
    counts = (s["runs"], s["completed"], s["stopped"], s["failed"], s["cached"], s["computed"])
    assert counts == (5, 2, 1, 2, 0, 5)
    assert s["out_of_envelope"] == 1 and s["out_of_envelope_runs"] == ["r0001"]
    assert set(s["failed_runs"]) == {"r0002", "r0004"} and s["runs_per_second"] > 0
    assert [e["passed"] for e in s["expects"]] == [2, 2] and s["expects"][0]["not_evaluated"] == 3
    assert s["varied"]["mass_kg"].startswith("gross mass")
    rec = read_npz(out / "runs" / "r0000" / "history.npz")
    assert read_csv(out / "runs" / "r0000" / "history.csv").data.shape == rec.data.shape
    assert rec.data.shape[0] == 201 and rec["t"][1] == pytest.approx(0.01)  # decimation 2 of 401 frames
    assert "rom_ct_slow" in rec.names and not any(n.startswith("rom_r") for n in rec.names)
    summ = read_summary(out / "runs" / "r0000" / "summary.json")
    assert summ["status"] == "completed" and summ["campaign"]["values"]["mass_kg"] == 2200.0
    assert summ["campaign"]["cache_key"] == _table(out)[0]["cache_key"]
    failed = read_summary(out / "runs" / "r0002" / "summary.json")
    assert failed["status"] == "failed" and "TrimFailure" in failed["error"]
    assert not (out / "runs" / "r0002" / "history.npz").exists()
    assert pq.read_table(out / "runs.parquet").schema.metadata[b"helisim"]


def test_a_second_run_is_every_run_cached_and_the_same_table(five, capsys):
    camp, out = five
    before = _table(out)
    capsys.readouterr()
    assert main(["batch", str(camp), "--out", str(out), "--workers", "0", "--no-progress", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["cached"], s["computed"], s["runs"]) == (5, 0, 5) and s["engine"].startswith("none")
    _same_table(before, _table(out), ignore=())


def test_cache_keys_depend_on_content_not_on_paths(five, tmp_path):
    from tools.batch import _Versions, run_key

    camp, out = five
    moved = _write(tmp_path / "elsewhere")
    v = _Versions()
    c1, c2 = load_campaign(camp), load_campaign(moved)
    k1 = [run_key(r, c1.outputs, v) for r in c1.runs()]
    assert k1 == [run_key(r, c2.outputs, v) for r in c2.runs()] == [r["cache_key"] for r in _table(out)]
    assert len(set(k1)) == 5
    changed = _write(tmp_path / "changed", base=BASE.replace("amplitude = 0.02", "amplitude = 0.03"))
    c3 = load_campaign(changed)
    assert not set(k1) & {run_key(r, c3.outputs, v) for r in c3.runs()}
    assert run_key(c1.runs()[0], c1.outputs, v) != run_key(c1.runs("full")[0], c1.outputs, v)
    v.code = "flight-0000000000000000"  # another version of the flight code
    assert run_key(c1.runs()[0], c1.outputs, v) != k1[0]


KILL = """
description = "ten hovers of 5 s, killed midway"
scenario = "base.toml"
duration_s = 5.0
[grid]
mass_kg = [2150.0, 2175.0, 2200.0, 2225.0, 2250.0]
cg_x_m = [-0.02, 0.02]
"""


def test_a_killed_campaign_resumes_without_recomputing_and_gives_the_same_table(tmp_path):
    """A real subprocess on a real local Dask worker, killed (SIGKILL to its process group: the driver
    and the worker) once two runs are in the cache; the resumed campaign recomputes none of them (their
    cache entries untouched) and gives the table of an uninterrupted campaign."""
    camp = _write(tmp_path / "k", KILL, BASE.replace("altitude_above_m = 100.5", "altitude_above_m = 150.0"))
    out = tmp_path / "k" / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "sim.cli", "batch", str(camp), "--out", str(out),
                             "--workers", "1", "--no-progress"], cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    cache = out / "cache"
    t0 = time.monotonic()
    try:
        while len(list(cache.glob("*.npz"))) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            assert time.monotonic() - t0 < 600, "no run finished in 10 min"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in cache.glob("*.npz")}
    assert 2 <= len(done) < 10, "the campaign finished before it was killed"
    assert not (out / "runs.parquet").exists()
    assert main(["batch", str(camp), "--out", str(out), "--workers", "0", "--no-progress"]) == 0
    s = json.loads((out / "campaign.json").read_text())
    assert (s["cached"], s["computed"], s["runs"]) == (len(done), 10 - len(done), 10)
    for name, ident in done.items():  # nothing finished was recomputed or rewritten
        p = cache / name
        assert (p.stat().st_ino, p.stat().st_mtime_ns) == ident
    assert not list(cache.glob("*.tmp-*"))
    fresh = tmp_path / "fresh"
    shutil.copytree(tmp_path / "k", fresh, ignore=shutil.ignore_patterns("out"))
    assert main(["batch", str(fresh / "c.toml"), "--out", str(fresh / "out"), "--workers", "0",
                 "--no-progress"]) == 0
    _same_table(_table(out), _table(fresh / "out"))
    assert all(r["status"] == "completed" for r in _table(out))


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    """Both shipped campaigns with the default command (a local Dask cluster of 2 workers)."""
    out = {}
    for p in shipped_campaigns():
        d = tmp_path_factory.mktemp(p.stem)
        assert main(["batch", str(p), "--out", str(d), "--no-progress", "--plots"]) == 0
        out[p.stem] = d
    return out


def test_shipped_campaigns_run_with_the_default_command(shipped):
    for name, d in shipped.items():
        s = json.loads((d / "campaign.json").read_text())
        rows = _table(d)
        assert len(rows) == s["runs"] == load_campaign(scenarios_dir() / "campaigns" / f"{name}.toml").n_runs
        assert s["runs"] >= 16 and s["failed"] == 0 and s["engine"] == "dask LocalCluster(2 workers)"
        assert s["completed"] + s["stopped"] == s["runs"]
        assert all((d / "runs" / r["run_id"] / "history.npz").is_file() for r in rows)
        assert list((d / "plots").glob("envelope_*.png")) and list((d / "plots").glob("*_vs_*.png"))


def test_weight_and_balance_move_the_trim_as_they_should(shipped):
    """CG forward: more aft cyclic (theta1s up) and the nose lower; heavier: more power; the light runs
    are below the thrust coefficient the database was identified about, and flagged."""
    rows = _table(shipped["weight_cg"])
    masses = sorted({r["mass_kg"] for r in rows})
    for m in masses:
        at = sorted((r for r in rows if r["mass_kg"] == m), key=lambda r: r["cg_x_m"])
        assert np.all(np.diff([r["trim_theta1s_deg"] for r in at]) > 0)
        assert np.all(np.diff([r["trim_pitch_deg"] for r in at]) < 0)
    p = [np.mean([r["trim_power_kw"] for r in rows if r["mass_kg"] == m]) for m in masses]
    assert np.all(np.diff(p) > 0)
    light = [r for r in rows if r["mass_kg"] == masses[0]]
    assert all(r["out_of_envelope"] and "thrust coefficient" in r["envelope_limits"] for r in light)
    nominal_side = [r for r in rows if r["mass_kg"] in (2300.0, 2500.0)]
    assert not any(r["out_of_envelope"] for r in nominal_side)


def test_hover_gusts_grow_with_the_wind(shipped):
    """The turbulence intensity follows the wind at 20 ft (MIL-F-8785C): the altitude excursions across
    the four seeds grow from 5 to 35 kn; every hover holds its spot facing the wind (ground speed zero at
    trim, so the drift is the gusts' alone)."""
    rows = _table(shipped["hover_turbulence"])
    spread = {w: np.mean([r["alt_max_m"] - r["alt_min_m"] for r in rows if r["wind_speed_kn"] == w])
              for w in (5.0, 15.0, 25.0, 35.0)}
    assert spread[35.0] > 2 * spread[5.0] and spread[25.0] > spread[5.0]
    assert all(r["drift_m"] < 10.0 for r in rows)
    seeds = [r["alt_min_m"] for r in rows if r["wind_speed_kn"] == 25.0]
    assert len(set(seeds)) == 4  # four seeds, four flights


@pytest.mark.slow
def test_a_diverging_variant_is_a_failed_row_with_its_message(tmp_path):
    """The full rotor driven beyond its collective range diverges (FlightDiverged: what was flown is kept):
    a failed row with the time and the quantity; the ROM variant of the same scenario completes."""
    base = BASE.replace('channel = "collective"\nkind = "step"\namplitude = 0.02',
                        'channel = "theta0"\nkind = "step"\namplitude_deg = 4.0').replace(
        "altitude_above_m = 100.5", "altitude_above_m = 200.0")
    camp = _write(tmp_path, CAMPAIGN.split("[zip]")[0] + '[grid]\nrotor = ["rom", "full"]\n', base)
    assert main(["batch", str(camp), "--out", str(tmp_path / "out"), "--workers", "0", "--no-progress"]) == 0
    rom, full = _table(tmp_path / "out")
    assert rom["status"] == "completed"
    assert full["status"] == "failed" and "control theta0" in full["error"] and "t = 1.0" in full["error"]
    assert 0.99 < full["duration_flown_s"] < 1.01  # the rows up to the divergence are kept


@pytest.mark.slow
def test_an_existing_cluster_started_with_dask_scheduler_and_dask_worker(five, tmp_path):
    """``--scheduler ADDR``: a cluster started as docs/campaigns.md says (``dask scheduler``, ``dask
    worker``, separate processes); the workers get the runs as data and the driver writes every output: the
    table equals the in-process one."""
    camp, out_serial = five
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_NUM_THREADS="1")
    sfile = tmp_path / "scheduler.json"
    procs = [subprocess.Popen(["dask", "scheduler", "--scheduler-file", str(sfile), "--port", "0",
                               "--no-dashboard"], env=env, start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        t0 = time.monotonic()
        while not sfile.is_file():
            assert time.monotonic() - t0 < 120, "the scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.5)
        addr = json.loads(sfile.read_text())["address"]
        procs.append(subprocess.Popen(["dask", "worker", addr, "--nworkers", "1", "--nthreads", "1",
                                       "--no-dashboard"], env=env, cwd=tmp_path, start_new_session=True,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from dask.distributed import Client

        with Client(addr, timeout=120) as c:
            c.wait_for_workers(1, timeout=120)
        out = tmp_path / "out"
        assert main(["batch", str(camp), "--out", str(out), "--scheduler", addr, "--no-progress"]) == 0
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGTERM)
            p.wait(timeout=60)
    s = json.loads((out / "campaign.json").read_text())
    assert s["engine"] == f"dask {addr}" and s["computed"] == 5 and s["workers"] is None
    _same_table(_table(out_serial), _table(out))


def test_a_deleted_run_directory_is_written_again_from_the_cache(five, tmp_path):
    camp, out = five
    copy = tmp_path / "out"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns(".batch.lock"))
    before = (copy / "runs" / "r0000" / "history.npz").read_bytes()
    shutil.rmtree(copy / "runs" / "r0000")
    assert main(["batch", str(camp), "--out", str(copy), "--workers", "0", "--no-progress"]) == 0
    assert json.loads((copy / "campaign.json").read_text())["cached"] == 5
    assert (copy / "runs" / "r0000" / "history.npz").read_bytes() == before


def test_a_bad_campaign_file_is_a_clear_error_naming_file_and_key(tmp_path, capsys):
    camp = _write(tmp_path, CAMPAIGN.replace("mass_kg", "mass_kgs"))
    assert main(["batch", str(camp), "--out", str(tmp_path / "out"), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "helisim batch: error:" in err
    assert "c.toml: zip.mass_kgs: wrong unit: this quantity is given as 'mass_kg'" in err
    assert not (tmp_path / "out").exists()
    assert main(["batch", str(tmp_path / "none.toml"), "--workers", "0"]) == 2
    assert "none.toml: campaign file not found" in capsys.readouterr().err


def test_ctrl_c_ends_a_campaign_with_what_finished_and_it_resumes(tmp_path):
    """SIGINT to the process group (as Ctrl-C from a terminal) of a campaign flown in its own process
    (--workers 0) in its third run: exit 130 without a traceback; the table and campaign.json
    written with status interrupted, the unfinished runs as interrupted rows; a run caught in flight has
    its history and a summary with status interrupted and is not cached; the same command resumes,
    recomputing none of the finished runs."""
    # 300 s flights (about a second of wall time each, headless): a run is in flight for long enough that
    # the signal, sent once the second run is written, lands in the third and not after it
    six = (KILL.replace("duration_s = 5.0", "duration_s = 300.0").replace(", 2225.0, 2250.0]", "]")
           + '[outputs]\nformats = ["npz"]\ndecimation = 20\n')  # writing a run: short against flying it
    camp = _write(tmp_path / "i", six, BASE.replace("altitude_above_m = 100.5", "altitude_above_m = 3000.0"))
    out = tmp_path / "i" / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "sim.cli", "batch", str(camp), "--out", str(out),
                             "--workers", "0", "--no-progress"], cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    cache = out / "cache"
    t0 = time.monotonic()
    try:  # the second run's directory written (its summary last): the third run has started
        while not (out / "runs" / "r0001" / "summary.json").exists():
            assert proc.poll() is None, proc.stderr.read()[-2000:]
            assert time.monotonic() - t0 < 600, "no run finished in 10 min"
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr and "SIGINT" in stderr and "resumes" in stderr
    s = json.loads((out / "campaign.json").read_text())
    assert s["status"] == "interrupted" and "SIGINT" in s["reason"]
    done = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in cache.glob("*.npz")}
    assert 2 <= len(done) < 6 and s["interrupted"] == 6 - len(done)
    rows = _table(out)
    assert sorted(r["status"] for r in rows) == ["completed"] * len(done) + ["interrupted"] * (6 - len(done))
    caught = [d for d in (out / "runs").iterdir()
              if json.loads((d / "summary.json").read_text())["status"] == "interrupted"]
    assert len(caught) == 1
    for d in caught:
        sm = json.loads((d / "summary.json").read_text())
        assert "SIGINT" in sm["reason"] and sm["duration_s"] < 300.0
        h = np.load(d / "history.npz")
        assert len(h["t"]) == sm["recorded_frames"] and h["t"][-1] == pytest.approx(sm["duration_s"])
    # resumed: only the rest is flown, the finished runs' entries untouched
    assert main(["batch", str(camp), "--out", str(out), "--workers", "0", "--no-progress"]) == 0
    s = json.loads((out / "campaign.json").read_text())
    assert s["status"] == "completed" and (s["cached"], s["computed"]) == (len(done), 6 - len(done))
    for name, ident in done.items():
        assert ((cache / name).stat().st_ino, (cache / name).stat().st_mtime_ns) == ident
    assert all(r["status"] == "completed" for r in _table(out))
    for d in caught:
        assert json.loads((d / "summary.json").read_text())["status"] == "completed"
