"""The database build (tools/build_db.py and its parts) with the real full aeroelastic model.

* plan and config parsing (both parametrisations, clear errors);
* the multisine design and FRF projection against an analytic LTI response;
* the job cache;
* the CI database built from scratch on a local Dask cluster: it loads and flies in the ROM rotor;
* a tiny build killed midway (SIGKILL) and resumed: nothing finished is recomputed and the file is the
  same as an uninterrupted build (same content hash).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tools import buildplan as bp
from tools import excitation as ex
from tools.jobcache import JobCache, job_key

ROOT = Path(__file__).resolve().parents[2]
CI_CONFIG = ROOT / "rotor_db" / "data" / "bo105_ci.toml"
DEFAULT_CONFIG = ROOT / "rotor_db" / "data" / "bo105_default.toml"

MICRO = """
[model]
dpsi_deg = 10.0
[plan]
mu = [0.0, 0.04, 0.08]
mu_z = [0.0, 0.02]
[trim]
tol = 2e-3
[excitation]
revs_per_period = 30
settle_revs = 4
f_min_rad_s = 1.0
f_max_rad_s = 40.0
lines_per_input = 3
amplitude_ratios = [1.0, 0.5]
[identification]
orders = [[1, 0]]
terms = [true, true, false]
degree_mu = 1
degree_mu_z = 1
max_nfev = 10
vf_iterations = 4
"""


# ----------------------------------------------------------------------------- plan and config
def test_configs_parse_and_plan_in_both_parametrisations():
    from sim.config.aircraft import load_aircraft
    from sim.rotor.contract import steady_hub_motion

    ac = load_aircraft()
    omr = ac.main_rotor.omega * ac.main_rotor.radius
    for path in (CI_CONFIG, DEFAULT_CONFIG):
        cfg = bp.load_build_config(path)
        rows = bp.plan_table(cfg, omr)
        assert len(rows) == len(cfg.mu) * len(cfg.mu_z)
        for r in rows:
            V, a = r["speed_kn"] * bp.KN, math.radians(r["shaft_angle_deg"])
            h = steady_hub_motion(V, a)
            np.testing.assert_allclose(h.vel, [r["mu"] * omr, 0.0, -r["mu_z"] * omr], atol=1e-9)
    d = bp.load_build_config(DEFAULT_CONFIG)
    rows = bp.plan_table(d, omr)
    # the paper's envelope (0..80 kn, shaft -21..+3 deg) lies inside the default (mu, mu_z) box
    for V_kn in (20.0, 50.0, 80.0):
        for a_deg in (-21.0, -7.5, 3.0):
            V, a = V_kn * bp.KN, math.radians(a_deg)
            mu, mu_z = V * math.cos(a) / omr, -V * math.sin(a) / omr
            assert d.mu[0] <= mu <= d.mu[-1] and d.mu_z[0] <= mu_z <= d.mu_z[-1], (V_kn, a_deg)
    assert max(r["speed_kn"] for r in rows) >= 140.0
    # knots concentrated near hover: the first mu spacing is the smallest
    assert np.argmin(np.diff(d.mu)) == 0


@pytest.mark.parametrize(
    "text, match",
    [
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[excitation]\nfoo = 1\n",
            r"excitation\.foo: unknown key",
        ),
        ("[plan]\nmu = [0.1, 0.0]\nmu_z = [0.0, 0.1]\n", r"plan\.mu: values must be strictly increasing"),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\ndegree_mu = 3\n",
            r"identification\.degree_mu: 4 b-spline coefficients need",
        ),
        ("[plan]\nmu = [0.0, 0.1]\n", r"plan\.mu_z: missing key"),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[trim]\nload_factor = -1.0\n",
            r"trim\.load_factor: must be > 0",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[trim]\ntargets = 'aircraft'\n",
            r"trim\.targets: must be 'fixed' or 'vehicle', got 'aircraft'",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[trim]\ntargets = 'vehicle'\n"
            "pitch_moment_N_m = 0.0\n",
            r"trim\.pitch_moment_N_m: is set, but targets = 'vehicle' takes the thrust and hub moments",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[trim]\ncyclic_margin_deg = -1.0\n",
            r"trim\.cyclic_margin_deg: must be in \[0, 10\] deg, got -1.0",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[trim]\ncyclic_margin_deg = 12.5\n",
            r"trim\.cyclic_margin_deg: must be in \[0, 10\] deg, got 12.5",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[trim]\ncyclic_margin_deg = nan\n",
            r"trim\.cyclic_margin_deg: must be finite, got nan",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[trim]\ncyclic_margin_deg = 'two'\n",
            r"trim\.cyclic_margin_deg: expected a number",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[excitation]\nu_m_s = 'big'\n",
            r"excitation\.u_m_s: expected a number",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[excitation]\nf_knee_rad_s = 50.0\n",
            r"excitation\.f_knee_rad_s: .*f_min < f_knee < f_max",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[excitation]\namplitude_ratios = [-1.0, 1.0]\n",
            r"excitation\.amplitude_ratios: .*positive first ratio",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\nsigma_min_1_s = -0.1\n",
            r"identification\.sigma_min_1_s: must be finite and >= 0",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\nrelative_weight = -0.5\n",
            r"identification\.relative_weight: must be finite and >= 0, got -0.5",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\nrelative_weight = 'dB'\n",
            r"identification\.relative_weight: expected a number",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\nridge = -1e-6\n",
            r"identification\.ridge: must be finite and >= 0, got -1e-06",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\nridge = 'small'\n",
            r"identification\.ridge: expected a number",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\nnonlinear_fraction_max = 0.0\n",
            r"identification\.nonlinear_fraction_max: must be in \(0, 1\] \(a fraction of the significant "
            r"pairs\), got 0\.0",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\npenalty_response = -0.01\n",
            r"identification\.penalty_response: must be finite and >= 0, got -0.01",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\nblade_inertia = 1\n",
            r"identification\.blade_inertia: expected true or false, got 1",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\nblade_inertia = true\n"
            "terms = [true, false, false]\n",
            r"identification\.blade_inertia: fixes entries of A1, but terms .* does not fit A1",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\ndegree_mu = 1\ndegree_mu_z = 1\n"
            "[density]\nratio = 1.0\n",
            r"density\.ratio: must be in \[0.3, 0.95\] \(rho / rho_db\), got 1.0",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\ndegree_mu = 1\ndegree_mu_z = 1\n"
            "[density]\npitch_step_deg = 0.0\n",
            r"density\.pitch_step_deg: must be in \(0, 3\] deg, got 0.0",
        ),
        (
            "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.1]\n[identification]\ndegree_mu = 1\ndegree_mu_z = 1\n"
            "[density]\nenabled = 'yes'\n",
            r"density\.enabled: expected true or false",
        ),
    ],
)
def test_bad_config_names_file_table_and_key(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ValueError, match=match) as e:
        bp.load_build_config(p)
    assert str(p) in str(e.value)


def test_a_condition_that_is_not_a_linear_response_is_left_out_of_the_fit():
    """The two-amplitude check of a job (the share of its significant pairs whose responses at the two
    amplitudes differ by more than 5 % of the peak) above the limit leaves it out, with the reason;
    a single-amplitude job (NaN) and the limit itself are kept."""
    from tools.build_db import nonlinear_conditions

    specs = [{"mu": 0.1 * i, "mu_z": -0.01 * i} for i in range(4)]
    results = {0: {"linearity_frac_above_5pct": 0.01, "linearity_max": 0.06},
               1: {"linearity_frac_above_5pct": 0.78, "linearity_max": 3.8},
               2: {"linearity_frac_above_5pct": float("nan")},
               3: {"linearity_frac_above_5pct": 0.5, "linearity_max": 0.4}}
    out = nonlinear_conditions(results, [0, 1, 2, 3], specs, 0.5)
    assert [e["index"] for e in out] == [1]
    assert out[0]["mu"] == pytest.approx(0.1) and out[0]["mu_z"] == pytest.approx(-0.01)
    assert "78 % of the significant pairs" in out[0]["reason"] and out[0]["linearity_max"] == 3.8
    idr = bp.load_build_config(CI_CONFIG).identification
    assert idr["nonlinear_fraction_max"] == bp.NONLINEAR_FRACTION_MAX


def test_blade_inertia_fixes_the_inplane_a1_block_to_the_blade_mass():
    """``[identification] blade_inertia``: A1[X,u] = A1[Y,v] = -m_b, A1[X,v] = A1[Y,u] = 0 (hub-wind axes),
    m_b of all blades from the aircraft config; the vertical and moment entries stay free. On in the
    shipped config, off by default."""
    from sim.airframe import blade_mass_properties
    from sim.config.aircraft import load_aircraft
    from tools.build_db import blade_inertia_terms, fit_config_of

    cfg = bp.load_build_config(DEFAULT_CONFIG)
    assert cfg.identification["blade_inertia"] is True
    mb = blade_mass_properties(load_aircraft(cfg.aircraft)).mass
    assert 110.0 < mb < 130.0  # four Bo-105 blades, about 113 kg
    fc = fit_config_of(cfg)
    X, Y, u, v = bp.OUTPUT_NAMES.index("X"), bp.OUTPUT_NAMES.index("Y"), bp.INPUT_NAMES.index("u"), \
        bp.INPUT_NAMES.index("v")
    assert fc.fixed_terms == {(1, X, u): -mb, (1, Y, v): -mb, (1, X, v): 0.0, (1, Y, u): 0.0}
    assert fit_config_of(cfg, blade_mass=100.0).fixed_terms[(1, X, u)] == -100.0
    assert fit_config_of(bp.load_build_config(CI_CONFIG)).fixed_terms is None
    assert fit_config_of(bp.load_build_config(CI_CONFIG)).relative_weight == 0.0  # the default
    assert fit_config_of(bp.load_build_config(CI_CONFIG)).ridge == 0.0  # the default
    assert fc.ridge == bp.load_build_config(DEFAULT_CONFIG).identification["ridge"] > 0.0
    assert fit_config_of(bp.load_build_config(CI_CONFIG)).penalty_response == 0.0  # the default
    tried = bp.load_build_config(DEFAULT_CONFIG)
    tried.identification["penalty_response"] = 0.003  # tried on the shipped build, not used (its comment)
    assert fc.penalty_response == 0.0 and fit_config_of(tried).penalty_response == 0.003
    with pytest.raises(ValueError, match=r"blade mass must be finite and > 0 kg, got -1.0"):
        blade_inertia_terms(-1.0)


def test_default_config_widens_the_cyclic_ranges():
    cfg = bp.load_build_config(DEFAULT_CONFIG)
    assert cfg.trim["cyclic_margin_deg"] == 2.0  # the 140 kn climb corner (mu 0.33, mu_z 0.07) needs it
    assert bp.load_build_config(CI_CONFIG).trim["cyclic_margin_deg"] == 0.0  # default when not given


def test_cyclic_margin_widens_both_cyclic_ranges_for_trim_and_excitation_only():
    """``_rotor`` widens theta1s and theta1c by the margin on both sides (the collective by its own
    margin), from the aircraft config's ranges every call: an excitation row at theta1s -8.012 deg (what
    the 140 kn climb corner reached) is refused by the -8 deg limit and accepted with a 2 deg margin, and
    the next job without margins gets the config's ranges back."""
    from sim.rotor.aeroelastic import dynamics as dyn
    from sim.rotor.aeroelastic.rotor import input_row
    from sim.rotor.contract import RotorControls
    from tools.buildjob import _rotor, hub_at

    r = _rotor(None, {"dpsi_deg": 10.0})
    (c0, s0, k0) = r.model.control_range
    assert math.isclose(math.degrees(s0[0]), -8.0) and math.isclose(math.degrees(s0[1]), 6.0)
    m = r.model
    hub = hub_at(0.33, 0.07, m.omega * m.radius, 1.225, 340.294)
    row = input_row(hub, RotorControls(0.2, math.radians(-8.012), 0.0, m.omega))
    rows = np.repeat(row[None, :], 3, axis=0)
    with pytest.raises(ValueError, match=r"theta1s .* = -8.012 deg .*outside the range \[-8, 6\]"):
        r.check_rows(rows)

    cm, ym = math.radians(4.0), math.radians(2.0)
    r = _rotor(None, {"dpsi_deg": 10.0}, cm, ym)
    (c1, s1, k1) = r.model.control_range
    np.testing.assert_allclose(c1, (c0[0] - cm, c0[1] + cm), rtol=0, atol=1e-15)
    np.testing.assert_allclose(s1, (s0[0] - ym, s0[1] + ym), rtol=0, atol=1e-15)
    np.testing.assert_allclose(k1, (k0[0] - ym, k0[1] + ym), rtol=0, atol=1e-15)
    r.check_rows(rows)  # accepted
    rows_far = rows.copy()
    rows_far[:, dyn.IN_THETA1C] = k0[1] + ym + math.radians(0.01)
    with pytest.raises(ValueError, match=r"theta1c .*outside the range"):
        r.check_rows(rows_far)  # the margin bounds the lateral cyclic too

    r = _rotor(None, {"dpsi_deg": 10.0})
    assert r.model.control_range == (c0, s0, k0)  # no margin carried over
    with pytest.raises(ValueError, match="theta1s"):
        r.check_rows(rows)


def test_run_job_trims_beyond_the_config_cyclic_limit_only_with_the_margin(tmp_path):
    """End to end through ``run_job``: an aircraft file whose longitudinal cyclic is limited to
    [-0.5, 6] deg cannot trim at mu 0.08 (about 34 kn; zero hub moments need a forward theta1s of more
    than 0.5 deg); with ``cyclic_margin_deg = 3`` the job trims and excites there with theta1s beyond
    -0.5 deg, and the flown aircraft's range is untouched."""
    from sim.config.aircraft import default_aircraft_path
    from tools.buildjob import _rotor, job_spec, run_job

    text = Path(default_aircraft_path()).read_text()
    assert "longitudinal_cyclic_deg = [-8.0, 6.0]" in text
    ac = tmp_path / "narrow.toml"
    ac.write_text(text.replace("longitudinal_cyclic_deg = [-8.0, 6.0]",
                               "longitudinal_cyclic_deg = [-0.5, 6.0]"))
    cfg_text = MICRO.replace("[plan]\nmu = [0.0, 0.04, 0.08]", "[plan]\nmu = [0.0, 0.08]").replace(
        "[trim]\ntol = 2e-3", "[trim]\ntol = 2e-3\nmax_iter = 6")
    cfg_text = f'[aircraft]\nconfig = "{ac.name}"\n' + cfg_text
    results = {}
    for margin in (0.0, 3.0):
        p = tmp_path / f"cfg{margin}.toml"
        p.write_text(cfg_text.replace("max_iter = 6", f"max_iter = 6\ncyclic_margin_deg = {margin}"))
        cfg = bp.load_build_config(p)
        results[margin] = run_job(job_spec(cfg, 1, 0.08, 0.0))
    assert results[0.0]["status"] == "failed", results[0.0]
    assert "controls at their limits: theta1s" in results[0.0]["message"]
    ok = results[3.0]
    assert ok["status"] == "ok", ok["message"]
    assert math.degrees(ok["controls"][1]) < -0.5
    assert np.all(np.isfinite(ok["H"]))
    rng = _rotor(str(ac.resolve()), dict(cfg.model)).model.control_range[1]
    np.testing.assert_allclose(np.degrees(rng), (-0.5, 6.0))


# ----------------------------------------------------------------------------- excitation
def test_multisine_lines_and_projection_against_analytic_response():
    omega_rot, n_rev, revs = 44.4, 36, 60
    amps = np.linspace(0.1, 0.9, 9)
    des = ex.design_multisine(omega_rot, n_rev, revs, 0.8, 40.0, 4, amps, seed=3)
    k = des.k.ravel()
    assert len(set(k.tolist())) == k.size  # each input on its own lines
    assert np.all(k % revs != 0) and des.omega.max() <= 40.0
    assert math.isclose(des.period, revs * 2 * math.pi / omega_rot)
    # response of y = H x per input with H_j(s) = g_j / (s + a_j): steady state of the periodic input
    dt = 2 * math.pi / (omega_rot * n_rev)
    t = (np.arange(revs * n_rev) + 1) * dt
    g, a = np.arange(1.0, 10.0), np.linspace(0.5, 20.0, 9)
    Htrue = g[:, None] / (1j * des.omega + a[:, None])
    y = np.zeros((t.size, 2))
    for j in range(9):
        for i in range(4):
            X = amps[j] * np.exp(1j * des.phase[j, i])
            y[:, 0] += np.real(Htrue[j, i] * X * np.exp(1j * des.omega[j, i] * t))
    y[:, 1] = 5.0 + np.cos(4 * omega_rot * t)  # periodic rotor content: must not leak into the FRF
    H, coh = ex.frf_from_run(des, t, y, 1.0)
    np.testing.assert_allclose(H[0], Htrue, rtol=1e-10)
    assert np.abs(H[1]).max() < 1e-10
    assert coh[0] > 1 - 1e-12
    x, xd = ex.input_signals(des, np.array([0.3]))
    h = 1e-6
    xp, _ = ex.input_signals(des, np.array([0.3 + h]))
    xm, _ = ex.input_signals(des, np.array([0.3 - h]))
    np.testing.assert_allclose(xd, (xp - xm) / (2 * h), rtol=1e-6, atol=1e-8)
    with pytest.raises(ValueError, match="free harmonics"):
        ex.design_multisine(omega_rot, n_rev, 10, 0.8, 40.0, 4, amps)


def test_knee_spacing_is_log_then_even():
    w = ex.nominal_lines(0.3, 40.0, 28, 4.0, 6)
    assert w.size == 28 and w[0] == 0.3 and w[-1] == 40.0
    np.testing.assert_allclose(np.diff(np.log(w[:7])), np.log(4.0 / 0.3) / 6)
    np.testing.assert_allclose(np.diff(w[6:]), (40.0 - 4.0) / 21)
    np.testing.assert_allclose(ex.nominal_lines(0.3, 40.0, 5), np.geomspace(0.3, 40.0, 5))
    with pytest.raises(ValueError, match="f_knee"):
        ex.nominal_lines(0.3, 40.0, 5, 4.0, 4)


# ----------------------------------------------------------------------------- cache
def test_job_cache_atomic_and_keyed(tmp_path):
    c = JobCache(tmp_path / "c")
    spec = {"mu": 0.1, "mu_z": 0.0}
    k1 = job_key(spec, "acft", "aeroelastic-1", "job-1")
    assert k1 != job_key(spec, "acft", "aeroelastic-2", "job-1")
    assert k1 != job_key(dict(spec, mu=0.2), "acft", "aeroelastic-1", "job-1")
    assert c.load(k1) is None
    res = {"status": "ok", "H": np.array([[1 + 2j, 3.0]]), "wall_s": 1.5, "message": ""}
    c.save(k1, res, inputs=spec)
    back = c.load(k1)
    assert back["status"] == "ok" and back["wall_s"] == 1.5
    np.testing.assert_array_equal(back["H"], res["H"])
    assert [p.name for p in c.entries()] == [f"{k1}.npz"]  # no temporary file left
    c.path(k1).write_bytes(c.path(k1).read_bytes()[:50])  # truncated entry = not cached
    assert c.load(k1) is None


# ----------------------------------------------------------------------------- the CI database
@pytest.fixture(scope="module")
def ci_build(tmp_path_factory):
    from tools.build_db import build

    out = tmp_path_factory.mktemp("ci") / "bo105_ci.npz"
    t0 = time.perf_counter()
    rep = build(CI_CONFIG, out, workers=2, progress=False)
    rep["_wall"] = time.perf_counter() - t0
    return out, rep


def test_ci_database_builds_loads_and_flies(ci_build):
    from rotor_db.store import RotorDatabase
    from sim.config.aircraft import load_aircraft
    from sim.rotor.rom import RomRotor, short_flight

    out, rep = ci_build
    print(
        json.dumps(
            {
                "ci_build_wall_s": rep["_wall"],
                "jobs": rep["jobs"],
                "timing_s": rep["timing_s"],
                "J": rep["J_significant"],
            },
            default=float,
        )
    )
    assert rep["jobs"]["total"] == 6 and rep["jobs"]["computed"] == 6 and rep["jobs"]["failed"] == 0
    assert rep["engine"].startswith("dask LocalCluster")
    assert rep["poles"]["n_unstable"] == 0
    for suffix in (".report.json", ".tf.png", ".poles.png"):
        assert out.with_name(out.stem + suffix).stat().st_size > 0
    db = RotorDatabase.load(out)
    prov = db.provenance
    assert prov["build_config"]["file"] == "bo105_ci.toml" and prov["model_version"].startswith(
        "aeroelastic-"
    )
    assert prov["aircraft"]["name"] == "Bo-105" and prov["created_utc"] is None
    rom = RomRotor(out)
    fl = short_flight(rom, duration=2.0, dt=0.005)
    L = fl["loads"]
    assert np.all(np.isfinite(L)) and not fl["out_of_envelope"].any()
    W = load_aircraft().vehicle.mass * 9.80665
    hover = L[: int(0.2 * len(L))]
    # trimmed to the hover vehicle trim's thrust and hub moments (build config [trim] targets = "vehicle",
    # the schedule in the provenance): the hover loads of the ROM at the database trim are those targets
    sch = prov["trim_schedule"]
    assert sch["mu"] == [0.0, 0.05, 0.1]
    T0, L0, M0 = sch["thrust_N"][0], sch["roll_moment_N_m"][0], sch["pitch_moment_N_m"][0]
    assert 0.9 * W < T0 < W and L0 < -500.0 and M0 > 1000.0  # the fuselage weight; tail-rotor roll; c.g.
    np.testing.assert_allclose(-hover[-1, 2], T0, rtol=0.01)
    np.testing.assert_allclose(hover[-1, 3:5], [L0, M0], atol=0.005 * W * rom.radius)
    assert fl["mu"][-1] > 0.5 * rom.envelope[0, 1]
    # the lateral-cyclic doublet moves the roll moment
    assert np.ptp(L[:, 3]) > 100.0


def test_ci_database_density_correction_matches_the_full_rotor_at_altitude(ci_build):
    """From the build's air density to 85 % of it (about 1600 m), with pitches off the database trim,
    the change of the ROM's steady hub moments follows the full rotor's (same model options as the
    build) with the density correction much better than with the density scaling alone (the Lock number
    changes with the density: sim.rotor.rom_step, item 7). The change, not the moments: the coarse CI
    database's own error at the build density is not what is tested."""
    import dataclasses

    from rotor_db.store import RotorDatabase
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor
    from sim.rotor.rom import RomRotor
    from tools.buildjob import hub_at

    out, rep = ci_build
    dc = rep["density_correction"]
    assert dc["conditions"] == 6 and dc["computed"] == 6 and not dc["failed"]
    db = RotorDatabase.load(out)
    assert np.abs(db.coefs.A0_rho).max() > 0.0
    plain = out.with_name("plain.npz")
    dataclasses.replace(db, coefs=dataclasses.replace(db.coefs, f0_rho=None, A0_rho=None)).save(plain)
    rom, rom0 = RomRotor(out), RomRotor(plain)
    full = AeroelasticRotor(dpsi_deg=10.0)
    rho_db = db.provenance["rho_kg_m3"]
    err, err0 = [], []
    for mu, mu_z, d_theta0 in ((0.07, 0.01, 0.6), (0.03, 0.005, -0.4)):
        hub = hub_at(mu, mu_z, rom.omega_design * rom.radius, rho_db, 340.294)
        hub1 = hub._replace(rho=0.85 * rho_db)
        c = rom.trim_controls(mu, mu_z)
        c = c._replace(theta0=c.theta0 + math.radians(d_theta0), theta1c=c.theta1c + math.radians(0.3))
        df = full.periodic_mean(hub1, c) - full.periodic_mean(hub, c)
        err.append(rom.periodic_mean(hub1, c)[3:5] - rom.periodic_mean(hub, c)[3:5] - df[3:5])
        err0.append(rom0.periodic_mean(hub1, c)[3:5] - rom0.periodic_mean(hub, c)[3:5] - df[3:5])
    err, err0 = np.abs(err), np.abs(err0)
    print("density: errors of the change of the hub moments (L, M) with / without the correction [N m]",
          err.tolist(), err0.tolist())
    assert err0.max() > 50.0  # the scaling alone misses the Lock-number effect
    assert err.max() < 0.5 * err0.max()


# ----------------------------------------------------------------------------- kill and resume
def _entries(cache):
    """Finished entries (not the temporary file of a write in progress)."""
    return [p for p in cache.glob("*.npz") if len(p.stem) == 64]


def _cli_build(cfg, out, cache, **popen):
    cmd = [
        sys.executable,
        "-m",
        "sim.cli",
        "build-db",
        str(cfg),
        "--out",
        str(out),
        "--cache",
        str(cache),
        "--workers",
        "0",
        "--no-progress",
    ]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, **popen)


def test_excitation_check_compares_the_build_excitation_with_one_input_alone(ci_build, tmp_path, capsys):
    """tools.excitation_check on the CI config: the all-input job and one single-input job per input of
    the pairs; an on-axis pair (Z/theta0) hardly depends on the other inputs, the JSON has every line."""
    from tools import excitation_check as xc

    out, _ = ci_build
    dest = tmp_path / "x.json"
    rc = xc.main(["--config", str(CI_CONFIG), "--db", str(out), "--mu", "0.05", "--mu-z", "0.01",
                  "--pairs", "Z/theta0,M/r", "--out", str(dest)])
    assert rc == 0
    doc = json.loads(dest.read_text())
    assert json.loads(capsys.readouterr().out) == doc
    assert [p["pair"] for p in doc["pairs"]] == ["Z/theta0", "M/r"]
    z = doc["pairs"][0]
    assert z["J_all_vs_single"] < 5.0
    assert len(z["lines"]) == 4 and all(ln["omega_rad_s"] > 0 for ln in z["lines"])
    assert doc["excitation"]["extrapolation"] == "none" and len(doc["job_wall_s"]) == 3
    spec = {"amplitudes": [1.0, 2.0, 3.0]}
    assert xc.single_input_spec(spec, 1)["amplitudes"] == [0.0, 2.0, 0.0] and spec["amplitudes"][0] == 1.0
    with pytest.raises(ValueError, match="'M/s' is not output/input"):
        xc.parse_pairs("M/r,M/s")
    assert xc.main(["--config", str(CI_CONFIG), "--mu", "0.05", "--mu-z", "0", "--pairs", "Q/r"]) == 2
    assert "'Q/r'" in capsys.readouterr().err


def test_killed_build_resumes_without_recomputing_and_gives_the_same_file(tmp_path):
    from tools.build_db import build

    cfg = tmp_path / "micro.toml"
    cfg.write_text(MICRO)
    cache = tmp_path / "cache"
    out = tmp_path / "micro.npz"
    proc = _cli_build(cfg, out, cache, start_new_session=True)
    t0 = time.time()
    try:
        while time.time() - t0 < 240:
            done = _entries(cache) if cache.exists() else []
            if len(done) >= 2 or proc.poll() is not None:
                break
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the process group of the build we started
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, proc.stdout.read().decode()[-2000:]
    assert not out.exists()
    done = {p.name: p.stat().st_mtime_ns for p in _entries(cache)}
    assert 2 <= len(done) < 6
    rep = build(cfg, out, workers=0, cache_dir=cache, progress=False)
    assert rep["jobs"]["cached"] == len(done)
    assert rep["jobs"]["computed"] == 6 - len(done)
    assert {p.name: p.stat().st_mtime_ns for p in JobCache(cache).entries() if p.name in done} == done
    # 6 condition jobs and their 6 density corrections (computed after the last condition job)
    assert rep["density_correction"]["computed"] == 6 and not rep["density_correction"]["failed"]
    assert len(JobCache(cache).entries()) == 12 and not list(cache.glob("*.tmp-*"))
    # an uninterrupted build from scratch (new cache) gives the same file
    ref = build(cfg, tmp_path / "ref.npz", workers=0, cache_dir=tmp_path / "cache2", progress=False)
    assert ref["jobs"]["computed"] == 6
    assert ref["content_sha256"] == rep["content_sha256"]
    # and a rebuild with everything cached computes nothing
    again = build(cfg, out, workers=0, cache_dir=cache, progress=False)
    assert again["jobs"]["computed"] == 0 and again["content_sha256"] == rep["content_sha256"]
    assert again["density_correction"]["computed"] == 0


def test_odd_harmonic_design_keeps_quadratic_distortion_off_the_lines():
    """With odd harmonics only, a quadratic nonlinearity y = x_a x_b of two inputs puts nothing on any
    excited line (sums and differences of odd harmonics are even); the default design does."""
    omega_rot, n_rev, revs = 44.4, 36, 120
    amps = np.ones(9)
    dt = 2 * math.pi / (omega_rot * n_rev)
    t = (np.arange(revs * n_rev) + 1) * dt
    leaks = {}
    for odd in (False, True):
        des = ex.design_multisine(omega_rot, n_rev, revs, 0.8, 40.0, 4, amps, seed=2, odd=odd)
        assert np.all(des.k % 2 == 1) or not odd
        x, _ = ex.input_signals(des, t)
        y = np.zeros((t.size, 1))
        for a in range(9):
            for b in range(a, 9):
                y[:, 0] += x[:, a] * x[:, b]
        H, _ = ex.frf_from_run(des, t, y, 1.0)
        leaks[odd] = np.abs(H).max()
    assert leaks[True] < 1e-10 < 1e-3 < leaks[False]


def test_two_amplitude_pairs_remove_even_and_cubic_distortion():
    """A memoryless y = x_r + q (sum x)^2 + c (sum x)^3 of all 9 inputs excited together: the odd part of
    one +-pair keeps the cubic intermodulation on input r's lines (and the single amplitude b = 0.5
    the quadratic part too); the zero-amplitude limit of the pairs +-1, +-0.5 is the linear response
    (1 on r's lines, 0 on the others') to round-off."""
    omega_rot, n_rev, revs = 44.4, 36, 120
    amps = np.full(9, 0.3)
    des = ex.design_multisine(omega_rot, n_rev, revs, 0.8, 40.0, 4, amps, seed=2)
    dt = 2 * math.pi / (omega_rot * n_rev)
    t = (np.arange(revs * n_rev) + 1) * dt
    j = 5

    def run(scale):
        x, _ = ex.input_signals(des, t, scale)
        s = x.sum(axis=1)
        return (x[:, j] + 0.4 * s ** 2 + 0.2 * s ** 3)[:, None] + 7.0  # + content that does not scale

    Htrue = np.zeros((1, 9, des.k.shape[1]), complex)
    Htrue[0, j] = 1.0
    ratios = [1.0, -1.0, 0.5, -0.5]
    Y = {b: run(b) for b in ratios}
    est = ex.amplitude_estimates(Y, ratios)
    assert [b for b, _ in est] == [1.0, 0.5]
    H1 = ex.frf_from_run(des, t, est[0][1], 1.0)[0]
    H05 = ex.frf_from_run(des, t, est[1][1], 0.5)[0]
    H0 = ex.zero_amplitude_limit(H1, H05, 1.0, 0.5)
    assert np.abs(H1 - Htrue).max() > 0.05  # the cubic term on the lines, scaling with a^2:
    np.testing.assert_allclose(H05 - Htrue, (H1 - Htrue) / 4, atol=1e-10)
    np.testing.assert_allclose(H0, Htrue, atol=1e-10)
    # the old layout (+-1 and a single 0.5): the 0.5 estimate carries the quadratic part as well
    est3 = ex.amplitude_estimates({b: Y[b] for b in (1.0, -1.0)} | {0.5: Y[0.5]}, [1.0, -1.0, 0.5])
    H05s = ex.frf_from_run(des, t, est3[1][1], 0.5)[0]
    assert np.abs(H05s - H05).max() > 0.1
    # no pair: the runs as they are
    est2 = ex.amplitude_estimates({1.0: Y[1.0], 0.5: Y[0.5]}, [1.0, 0.5])
    assert est2[0][1] is Y[1.0] and est2[1][1] is Y[0.5]
    with pytest.raises(ValueError, match="must differ"):
        ex.zero_amplitude_limit(H1, H05, 1.0, -1.0)
