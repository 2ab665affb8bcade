"""``helisim validate-db`` (tools/validate_db.py) on the coarse CI database built from scratch.

The coarse database does not meet the acceptance thresholds; these tests check that the metrics are
computed correctly (analytic cases, the database against its own frequency response, the training set
against the build report), that the recording wrapper is transparent, that the JSON has every key and
that a bad database is refused with exit code 2 and a clear message.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from tests.work_items import work_items
from tools import validate_db as V

ROOT = Path(__file__).resolve().parents[2]
CI_CONFIG = ROOT / "rotor_db" / "data" / "bo105_ci.toml"

TOP_KEYS = (
    "database",
    "training",
    "heldout",
    "poles",
    "time_domain",
    "trim_rom_vs_full_max_deg",
    "speed_full_over_rom",
    "acceptance",
    "errors",
)


# ----------------------------------------------------------------------------- metrics, analytic
def test_nrmse_of_identical_signals_is_zero_and_of_an_offset_is_offset_over_range():
    dt = 0.005
    t = (np.arange(4000) + 1) * dt  # 20 s
    full = np.column_stack([3.0 * np.sin(1.0 * t), 100.0 + 0.5 * np.cos(2.0 * t), np.full_like(t, 7.0)])
    m = V.nrmse(full, full.copy(), t)
    np.testing.assert_array_equal(m["nrmse"], 0.0)
    rom = full + np.array([0.3, -0.05, 0.0])
    rom[t <= 1.0] += 1e3  # the first second is outside the window
    m = V.nrmse(full, rom, t)
    w = t > 1.0
    rng = full[w].max(axis=0) - full[w].min(axis=0)
    np.testing.assert_allclose(m["nrmse"][:2], [0.3 / rng[0], 0.05 / rng[1]], rtol=1e-12)
    np.testing.assert_allclose(m["nrmse"][:2], [0.3 / 6.0, 0.05 / 1.0], rtol=1e-4)  # ranges 2 A
    np.testing.assert_allclose(m["rms"][:2], [0.3, 0.05], rtol=1e-12)
    assert m["nrmse"][2] == 0.0  # constant channel, no error
    rom[:, 2] += 1.0
    assert V.nrmse(full, rom, t)["nrmse"][2] == math.inf  # constant channel with an error


def test_lowpass_is_zero_phase_in_band_and_removes_the_blade_passage():
    dt = 0.005
    t = np.arange(6000) * dt
    om = 44.4
    slow = np.sin(1.0 * t)
    nbrev = 0.2 * np.sin(4 * om * t + 0.3)
    y = V.lowpass(np.column_stack([slow + nbrev, slow]), dt, 0.5 * 4 * om)
    inner = slice(400, -400)
    np.testing.assert_allclose(y[inner, 0], slow[inner], atol=2e-3)  # no phase lag at 1 rad/s
    np.testing.assert_allclose(y[inner, 1], slow[inner], atol=1e-6)
    with pytest.raises(ValueError, match="Nyquist"):
        V.lowpass(slow, dt, 1000.0)


def test_frf_metrics_zero_for_identical_and_analytic_for_a_1db_error():
    rng = np.random.default_rng(0)
    H = rng.normal(size=(2, 6, 9, 5)) + 1j * rng.normal(size=(2, 6, 9, 5))
    sig = np.ones((2, 6, 9), dtype=bool)
    m = V.frf_metrics(H, H.copy(), sig)
    assert m["J_ave"] < 1e-20 and m["J_max"] < 1e-20 and m["rel_err"] == 0.0
    g = 10 ** (1.0 / 20.0)  # +1 dB everywhere: J = 20 * 1^2 = 20, relative error g - 1
    m = V.frf_metrics(H * g, H, sig)
    np.testing.assert_allclose([m["J_ave"], m["J_max"]], [20.0, 20.0], rtol=1e-9)
    np.testing.assert_allclose(m["rel_err"], g - 1.0, rtol=1e-9)
    ph = H * np.exp(1j * math.radians(10.0))  # 10 deg phase error: J = 20 * 0.01745 * 100
    np.testing.assert_allclose(V.frf_metrics(ph, H, sig)["J_ave"], 20 * 0.01745 * 100, rtol=1e-9)
    sig2 = sig.copy()
    sig2[:, :, 1:] = False  # only the first input's pairs count
    Hb = H.copy()
    Hb[:, :, 1:] *= 10.0
    assert V.frf_metrics(Hb, H, sig2)["J_max"] < 1e-20


def test_heldout_points_include_30_and_50_kn_at_minus_7_5_deg():
    from tools import buildplan as bp

    cfg = bp.load_build_config(ROOT / "rotor_db" / "data" / "bo105_default.toml")
    omega_r = 44.4 * 4.912
    env = np.array([[cfg.mu[0], cfg.mu[-1]], [cfg.mu_z[0], cfg.mu_z[-1]]])
    pts, labels, skipped = V.heldout_points(cfg, omega_r, env, n_mid=4)
    assert not skipped and len(pts) == 6
    for k, v in enumerate((30.0, 50.0)):
        speed, alpha = bp.flight_to_steady(pts[k, 0], pts[k, 1], omega_r)
        np.testing.assert_allclose([speed / bp.KN, math.degrees(alpha)], [v, -7.5], rtol=1e-12)
    plan = {(round(m, 9), round(z, 9)) for m, z in bp.plan_points(cfg)}
    for m, z in pts[2:]:  # mid-cell points: not plan points, strictly inside a cell
        assert (round(m, 9), round(z, 9)) not in plan
        assert np.sum(np.isclose(m, cfg.mu)) == 0 and np.sum(np.isclose(z, cfg.mu_z)) == 0
    small = env.copy()
    small[0, 1] = 0.1  # 50 kn (mu 0.117) is outside: skipped, not silently clamped
    pts2, _, skipped2 = V.heldout_points(cfg, omega_r, small, n_mid=0)
    assert len(pts2) == 1 and skipped2[0]["label"].startswith("50 kn")


# ----------------------------------------------------------------------------- the CI database
@pytest.fixture(scope="module")
def ci_db(tmp_path_factory):
    from tools.build_db import build

    out = tmp_path_factory.mktemp("validate_ci") / "bo105_ci.npz"
    rep = build(CI_CONFIG, out=out, workers=1, progress=False)
    return out, rep


def test_database_against_its_own_frequency_response_gives_zero_cost(ci_db):
    from tools.excitation import significant_pairs

    path, rep = ci_db
    ctx = V.open_database(path)
    pts = np.array([[r["mu"], r["mu_z"]] for r in rep["per_condition"]])
    om = np.array(rep["frequencies_rad_s"])
    H = ctx.db.frequency_response(pts, om)
    sig = np.array([significant_pairs(h * np.asarray(ctx.cfg.amplitudes)[None, :, None]) for h in H])
    m = V.frf_metrics(H, H.copy(), sig)
    assert m["J_ave"] < 1e-20 and m["J_max"] < 1e-20 and m["rel_err"] < 1e-14


def test_transfer_functions_training_matches_build_report_and_heldout_is_cached(ci_db, tmp_path):
    path, rep = ci_db
    ctx = V.open_database(path, cache=tmp_path / "vcache")
    r = V.frequency_domain(ctx, n_mid=1, plots=tmp_path / "plots")
    assert not r["errors"], r["errors"]
    tr = r["training"]
    # the same sampled data (from the build's job cache) and significant pairs as the build report
    assert tr["sources"] == {"build cache": 6} and tr["n_conditions"] == 6
    np.testing.assert_allclose(tr["J_ave"], rep["J_significant"]["J_ave"], rtol=1e-12)
    np.testing.assert_allclose(tr["J_max"], rep["J_significant"]["J_max"], rtol=1e-12)
    assert tr["n_pairs"] == rep["J_significant"]["n_pairs"]
    ho = r["heldout"]
    # 30 kn at -7.5 deg and one mid-cell point inside the CI envelope (mu <= 0.1); 50 kn is outside
    assert ho["n_conditions"] == 2 and ho["sources"] == {"computed": 2}
    assert [s["label"] for s in ho["skipped"]] == ["50 kn, shaft -7.5 deg"]
    assert abs(ho["conditions"][0]["speed_kn"] - 30.0) < 1e-9
    assert abs(ho["conditions"][0]["shaft_angle_deg"] + 7.5) < 1e-9
    for k in ("J_ave", "J_max", "rel_err"):
        assert math.isfinite(ho[k]) and ho[k] > 0.0  # held out: not identical to the fit
    # the coherence-weighted cost over the points with gamma^2 >= 0.8 (docs/identification.md): the CI
    # database's data are nearly linear, most points pass
    for m in (tr, ho):
        cg = m["coherence_gated"]
        assert cg["gamma2_min"] == 0.8 and 0.5 < cg["points_used_fraction"] <= 1.0
        assert 0.0 < cg["J_ave"] and cg["J_max"] >= cg["J_ave"] and cg["n_pairs"] <= m["n_pairs"]
        # the pairs above J = 150, worst first: as many as counted, the first is the worst pair
        above = m["pairs_above"]
        assert len(above) == m["n_pairs_above"] and all(p["J"] > V.J_PAIR_LIMIT for p in above)
        assert [p["J"] for p in above] == sorted((p["J"] for p in above), reverse=True)
        if above:
            assert above[0]["J"] == m["J_max"] and above[0]["condition"] == m["worst"]["condition"]
            assert all(-30.0 - 1e-9 <= p["peak_db_below_row"] <= 1e-9 for p in above)  # significant
        else:
            assert m["J_max"] <= V.J_PAIR_LIMIT
    for name in ("tf_training.png", "tf_heldout.png"):
        assert (tmp_path / "plots" / name).stat().st_size > 0
    t0 = time.perf_counter()
    again = V.frequency_domain(ctx, n_mid=1)
    assert again["heldout"]["sources"] == {"validate cache": 2}
    assert again["heldout"]["J_ave"] == ho["J_ave"]
    assert time.perf_counter() - t0 < 10.0


def test_training_recomputed_without_the_build_cache(ci_db, tmp_path):
    path, rep = ci_db
    ctx = V.open_database(path, build_cache=tmp_path / "none", cache=tmp_path / "vcache")
    r = V.frequency_domain(ctx, n_mid=0, max_train_compute=1)
    tr = r["training"]
    assert tr["sources"] == {"computed": 1} and len(tr["not_computed"]) == 5
    # the job is deterministic: the recomputed condition has the build's per-condition cost
    np.testing.assert_allclose(tr["J_ave"], rep["per_condition"][0]["J_ave_significant"], rtol=1e-9)


def test_pole_loci_grid_counts_and_smoothness(ci_db, tmp_path):
    path, _ = ci_db
    ctx = V.open_database(path)
    p = V.pole_loci(ctx.db, 41, plots=tmp_path)
    assert p["grid"] == [41, 41]
    env = ctx.db.envelope
    pts = np.array([(m, z) for m in np.linspace(*env[0], 41) for z in np.linspace(*env[1], 41)])
    P = ctx.db.poles(pts)
    assert p["n_unstable"] == int((P.real >= 0).sum()) and p["max_real"] == float(P.real.max())
    # a non-constant locus sampled at 41 points jumps by at least range / 40 somewhere
    assert 1.0 / 40.0 - 1e-12 <= p["max_jump_rel"] <= 1.0
    # refined 16-fold, the sub-steps add up to at least the jump: ratio >= 1; continuous b-spline loci
    # stay far from the 16 of a discontinuity
    assert 1.0 - 1e-9 <= p["continuity_ratio"] < 8.0
    w = p["largest_jumps"][0]
    assert w["rel"] == p["max_jump_rel"] and len(w["between"]) == 2
    assert (tmp_path / "poles.png").stat().st_size > 0


def test_recording_wrapper_is_transparent_and_replay_metrics(ci_db):
    """The flight loop with the full rotor behind RecordingRotor is bit-identical to the bare rotor
    (same trim, same frames); the recorded hub motion replayed through the ROM gives finite NRMSE on
    all six channels; replaying the full loads against themselves gives 0."""
    from sim.loop import Flight, make_rotor
    from sim.scenario import load_scenario

    path, _ = ci_db
    ctx = V.open_database(path)
    sc = load_scenario(ROOT / "scenarios" / "lateral_cyclic_40kn.toml")
    bare = make_rotor("full", ctx.aircraft)
    f1 = Flight(sc, rotor="full", rotor_model=bare, duration=3.0)
    trim = f1.trim
    r1 = f1.run()
    rec = V.RecordingRotor(make_rotor("full", ctx.aircraft))
    f2 = Flight(sc, rotor="full", rotor_model=rec, duration=3.0, trim=trim)
    rec.start()
    r2 = f2.run()
    keep = [i for i, c in enumerate(r2.schema.names) if c != "frame_wall"]  # all but the wall time
    assert r1.schema.names == r2.schema.names
    np.testing.assert_array_equal(r1.data[:, keep], r2.data[:, keep])
    n = r2.n_rows - 1
    assert len(rec.hubs) == len(rec.controls) == len(rec.returned) == n == 600
    loads = np.array(rec.returned)
    np.testing.assert_array_equal(loads, r2.data[1:, [r2.schema.index(f"hub_{c}") for c in V.HUB_CHANNELS]])
    cmp = V.compare_loads(ctx, rec.hubs, rec.controls, loads, rec.dts[0])
    assert set(cmp["nrmse"]) == set(V.HUB_CHANNELS)
    assert all(math.isfinite(v) and v > 0 for v in cmp["nrmse"].values())
    assert abs(cmp["lowpass"]["cutoff_rad_s"] - 2.0 * ctx.aircraft.main_rotor.omega) < 1e-12
    assert set(cmp["nrmse_initial_offset_removed"]) == set(V.HUB_CHANNELS)
    assert all(math.isfinite(v) for v in cmp["initial_offset"].values())
    t = (np.arange(n) + 1) * rec.dts[0]
    lp = V.lowpass(loads, rec.dts[0], cmp["lowpass"]["cutoff_rad_s"])
    assert np.all(V.nrmse(lp, lp, t)["nrmse"] == 0.0)


def test_acceptance_criteria_say_what_they_measure_without_work_items():
    """Each criterion is a sentence of its own (what is measured, on what), names no internal work item,
    and its ``value_key`` is where its value is read from the validation document."""
    empty = V.acceptance({})
    assert len(empty) == 17 and all(c["pass"] is None and c["value"] is None for c in empty)
    keys = [c["value_key"] for c in empty]
    assert len(set(keys)) == len(keys)
    for c in empty:
        assert len(c["criterion"]) > 40 and not c["criterion"].startswith(("the same", "(")), c
        assert not work_items(c["criterion"]), c["criterion"]
    doc: dict = {}
    for i, k in enumerate(keys):  # a distinct value at every key
        *head, last = k.split(".")
        d = doc
        for h in head:
            d = d.setdefault(h, {})
        d[last] = float(i)
    for i, c in enumerate(V.acceptance(doc)):
        assert c["value"] == float(i), c
    assert not work_items(V.HUB_MOTION_NOTE)


def test_json_has_every_key_and_failures_are_recorded(ci_db, tmp_path):
    path, _ = ci_db
    out = tmp_path / "v.json"
    # parts a and b only (fast); a missing manoeuvre scenario in part e is recorded, not fatal
    doc = V.validate(path, out=out, parts="a,b", n_mid=0, cache=tmp_path / "vc")
    on_disk = json.loads(out.read_text())
    for k in TOP_KEYS:
        assert k in on_disk, k
    for k in ("J_ave", "J_max", "rel_err"):
        assert isinstance(on_disk["training"][k], float)
    assert on_disk["poles"]["grid"] == [41, 41] and "n_unstable" in on_disk["poles"]
    assert set(on_disk["time_domain"]) == {"lateral_cyclic", "decelerated_descent"}
    assert on_disk["database"]["content_sha256"] == doc["database"]["content_sha256"]
    assert len(on_disk["database"]["content_sha256"]) == 64
    assert on_disk["database"]["model_version"].startswith("aeroelastic-")
    crit = {c["value_key"]: c for c in on_disk["acceptance"]}
    assert len(crit) == 17
    for c in crit.values():
        assert set(c) == {"criterion", "value_key", "threshold", "value", "pass"}
    assert crit["heldout.J_ave"]["value"] == on_disk["heldout"]["J_ave"]
    assert crit["heldout.J_ave"]["pass"] is False  # the coarse CI database
    assert any(c["pass"] is None for c in crit.values())  # parts not run: not computed
    assert not work_items(out.read_text()), work_items(out.read_text())  # keys and messages
    doc = V.validate(
        path,
        out=out,
        parts="e",
        trim_speeds_kn=[],
        manoeuvre=tmp_path / "missing.toml",
        cache=tmp_path / "vc",
    )
    assert "manoeuvre" in doc["errors"] and "missing.toml" in doc["errors"]["manoeuvre"]["message"]
    assert json.loads(out.read_text())["errors"]["manoeuvre"]["type"] == "FileNotFoundError"


def _resaved(src: Path, dst: Path, edit) -> Path:
    from rotor_db.store import RotorDatabase

    db = RotorDatabase.load(src)
    edit(db.provenance)
    db.save(dst)
    return dst


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda p: p.update(model_version="aeroelastic-0000000000000000"), "stale database"),
        (lambda p: p["aircraft"].update(name="EC-135"), "built for aircraft 'EC-135'"),
        (lambda p: p["aircraft"].update(rotor_config_sha256="0" * 64), "another rotor configuration"),
        (lambda p: p.pop("build_config"), "no build config"),
    ],
)
def test_bad_database_exits_2_with_a_clear_message(ci_db, tmp_path, capsys, edit, match):
    from sim.cli import main

    path, _ = ci_db
    bad = _resaved(path, tmp_path / "bad.npz", edit)
    rc = main(["validate-db", str(bad), "--parts", "b"])
    err = capsys.readouterr().err
    assert rc == 2 and match in err and str(bad) in err
    assert not (tmp_path / "bad.npz.validation.json").exists()


def test_missing_or_non_database_file_exits_2(tmp_path, capsys):
    from sim.cli import main

    assert main(["validate-db", str(tmp_path / "nope.npz")]) == 2
    assert "no such rotor database file" in capsys.readouterr().err
    junk = tmp_path / "junk.npz"
    junk.write_text("not a database")
    assert main(["validate-db", str(junk)]) == 2
    assert "not a rotor database" in capsys.readouterr().err


@pytest.mark.slow
def test_whole_validation_quick_on_the_ci_database(ci_db, tmp_path, capsys):
    """Every part, shortened: the CLI with --json --plots --quick on a copy of the CI database."""
    from sim.cli import main

    path, _ = ci_db
    db = tmp_path / "db" / path.name
    db.parent.mkdir()
    shutil.copy(path, db)
    shutil.copytree(path.with_name(path.name + ".cache"), db.with_name(db.name + ".cache"))
    rc = main(["validate-db", str(db), "--json", "--quick", "--plots", str(tmp_path / "plots")])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert not doc["errors"], doc["errors"]
    for key in ("lateral_cyclic", "decelerated_descent"):
        td = doc["time_domain"][key]
        assert set(td["nrmse"]) == set(V.HUB_CHANNELS) and td["flight_status"] == "completed"
    tr = doc["trim"]
    assert tr["n_compared"] == 3 and doc["trim_rom_vs_full_max_deg"] >= 0.0
    assert doc["trim_altitude"]["altitude_m"] == V.TRIM_ALTITUDE_M
    assert doc["trim_altitude"]["n_compared"] == 3 and doc["trim_rom_vs_full_max_deg_altitude"] >= 0.0
    assert doc["speed_full_over_rom"] > 0.0
    mn = doc["manoeuvre"]
    # the coarse CI database ends at 42 kn: its flight may hit a stop condition; the comparison is over
    # the common part
    assert mn["status"]["full"] == "completed" and mn["status"]["rom"] in ("completed", "stopped")
    assert all(math.isfinite(v) for v in mn["rms_diff"].values()) and mn["duration_s"] > 0.0
    assert (
        json.loads(db.with_name(db.name + ".validation.json").read_text())["acceptance"] == doc["acceptance"]
    )
    for name in (
        "tf_training",
        "tf_heldout",
        "poles",
        "hub_loads_lateral_cyclic",
        "hub_loads_decelerated_descent",
        "manoeuvre_accel_decel",
    ):
        assert (tmp_path / "plots" / f"{name}.png").stat().st_size > 0


def test_term_sizes_against_a_direct_evaluation_and_the_shipped_database():
    """term_sizes on a small grid equals the ratio computed straight from pole_terms and
    frequency_response; the shipped database has no pole term above 30x its pair's RMS (the fit without
    its ridge had terms of 1056x: two nearly coincident real poles with opposite residues)."""
    from rotor_db.store import RotorDatabase
    from sim.rotor.rom import DEFAULT_DATABASE

    db = RotorDatabase.load(DEFAULT_DATABASE)
    om = np.array([0.5, 5.0, 30.0])
    t = V.term_sizes(db, 3, 2, om, chunk=4)
    env = db.envelope
    pts = np.array([(m, z) for m in np.linspace(*env[0], 3) for z in np.linspace(*env[1], 2)])
    H = db.frequency_response(pts, om)
    T, blk = db.pole_terms(pts, np.tile(om, (9, 1)))
    rms = np.sqrt(np.mean(np.abs(H) ** 2, axis=(0, 3)))
    r = np.array([[np.abs(T[:, o][:, blk == j]).max() / rms[o, j] for j in range(9)] for o in range(6)])
    assert t["max_over_rms"] == pytest.approx(r.max(), rel=1e-12)
    assert t["median_over_rms"] == pytest.approx(np.median(r), rel=1e-12)
    assert t["grid"] == [3, 2] and t["omega_rad_s"] == [0.5, 30.0, 3]
    full = V.term_sizes(db)
    print(f"\n[term sizes, shipped database] {full}")
    assert full["max_over_rms"] < V.TERM_RATIO_FLAG and full["n_pairs_above"] == 0
