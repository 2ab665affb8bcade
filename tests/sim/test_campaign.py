"""Campaign files (sim/campaign.py): the shipped ones, the grid / zip / dispersion semantics, the values
applied to the scenario and the aircraft, and bad input named with file and key. Nothing is flown here
(tests/tools/test_batch.py flies campaigns)."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.campaign import (
    FIGURES,
    PARAMETERS,
    CampaignError,
    apply_values,
    load_campaign,
    parse_campaign,
    run_figures,
    shipped_campaigns,
)
from sim.conventions import DEG, FPM, KT
from sim.scenario import load_scenario, scenarios_dir

HOVER = str(scenarios_dir() / "hover.toml")
S3211 = str(scenarios_dir() / "3211_longitudinal.toml")


def doc(**kw):
    d = {"description": "test", "scenario": HOVER, "grid": {"mass_kg": [2000.0, 2200.0]}}
    d.update(kw)
    return d


def parse(d, path="campaigns/c.toml"):
    return parse_campaign(d, path)


def test_shipped_campaigns_have_16_runs_or_more_and_apply_their_values():
    paths = {p.stem: p for p in shipped_campaigns()}
    assert {"hover_turbulence", "weight_cg"} <= set(paths)
    for p in paths.values():
        c = load_campaign(p)
        runs = c.runs()
        assert len(runs) == c.n_runs >= 16 and c.description
        assert len({r.run_id for r in runs}) == len(runs) and all(r.error is None for r in runs)
    runs = load_campaign(paths["hover_turbulence"]).runs()
    for r in runs:  # the wind, the airspeed facing it and the turbulence intensity vary together
        w = r.values["wind_speed_kn"]
        assert r.values["speed_kn"] == w == r.values["turbulence_wind_20ft_kn"]
        assert r.scenario.wind_ned == pytest.approx((-w * KT, 0.0, 0.0))  # from the north
        assert r.scenario.initial.speed == pytest.approx(w * KT)
        assert r.scenario.turbulence.wind_20ft == pytest.approx(w * KT)
        assert r.scenario.turbulence.seed == r.values["turbulence_seed"]
    assert sorted({(r.values["wind_speed_kn"], r.values["turbulence_seed"]) for r in runs}) == sorted(
        itertools.product((5.0, 15.0, 25.0, 35.0), (1, 2, 3, 4)))
    runs = load_campaign(paths["weight_cg"]).runs()
    for r in runs:
        assert r.aircraft.vehicle.mass == r.values["mass_kg"]
        assert r.aircraft.vehicle.cg_offset_x == r.values["cg_x_m"]
        assert r.rotor_aircraft.vehicle.mass == 2200.0  # the ROM of the nominal aircraft
        assert r.rotor == "rom"


def test_grid_is_the_full_factorial_first_key_slowest_and_zip_one_axis():
    c = parse(doc(grid={"mass_kg": [2000.0, 2400.0], "cg_x_m": [-0.1, 0.0, 0.1]},
                  zip={"wind_speed_kn": [0.0, 10.0], "wind_from_deg": [0.0, 90.0]}))
    pts = c.points()
    assert c.varied == ("wind_speed_kn", "wind_from_deg", "mass_kg", "cg_x_m") and len(pts) == c.n_runs == 12
    assert pts[0] == {"wind_speed_kn": 0.0, "wind_from_deg": 0.0, "mass_kg": 2000.0, "cg_x_m": -0.1}
    assert pts[1]["cg_x_m"] == 0.0 and pts[3]["mass_kg"] == 2400.0
    assert pts[6] == {"wind_speed_kn": 10.0, "wind_from_deg": 90.0, "mass_kg": 2000.0, "cg_x_m": -0.1}
    assert [r.run_id for r in c.runs()][:2] == ["r0000", "r0001"]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.sampled_from(["mass_kg", "cg_x_m", "altitude_m", "wind_speed_kn", "speed_kn"]),
                min_size=1, max_size=3, unique=True), st.lists(st.integers(1, 3), min_size=3, max_size=3))
def test_every_grid_combination_appears_once(names, sizes):
    vals = {"mass_kg": [1900.0, 2200.0, 2500.0], "cg_x_m": [-0.1, 0.0, 0.1],
            "altitude_m": [0.0, 500.0, 1000.0], "wind_speed_kn": [0.0, 10.0, 20.0],
            "speed_kn": [0.0, 40.0, 80.0]}
    grid = {n: vals[n][:k] for n, k in zip(names, sizes, strict=False)}
    c = parse(doc(grid=grid))
    pts = [tuple(p[n] for n in names) for p in c.points()]
    assert sorted(pts) == sorted(itertools.product(*grid.values())) and len(pts) == c.n_runs


def test_dispersions_are_seeded_per_parameter_and_inside_their_bounds():
    d = {"samples": 400, "seed": 7,
         "mass_kg": {"distribution": "normal", "mean": 2200.0, "sd": 100.0, "low": 2050.0, "high": 2300.0},
         "cg_x_m": {"distribution": "uniform", "low": -0.05, "high": 0.05},
         "turbulence_seed": {"distribution": "integers", "low": 1, "high": 3},
         "rotor": {"distribution": "choice", "values": ["rom", "full"], "weights": [3.0, 1.0]}}
    base = copy.deepcopy(doc(grid={}))
    base.pop("grid")
    sc_doc = dict(base, dispersions=d, scenario=str(scenarios_dir() / "hover.toml"))
    sc_doc["dispersions"]["turbulence_wind_20ft_kn"] = {"distribution": "uniform", "low": 5.0, "high": 30.0}
    c = parse(sc_doc)
    pts = c.points()
    m = np.array([p["mass_kg"] for p in pts])
    assert len(pts) == 400 and m.min() >= 2050.0 and m.max() <= 2300.0
    assert 2150 < np.median(m) < 2230  # the truncated normal's median (2182 kg) is below the mean
    x = np.array([p["cg_x_m"] for p in pts])
    assert -0.05 <= x.min() and x.max() <= 0.05
    assert {p["turbulence_seed"] for p in pts} == {1, 2, 3}
    frac_full = np.mean([p["rotor"] == "full" for p in pts])
    assert 0.17 < frac_full < 0.33
    assert parse(sc_doc).points() == pts  # deterministic
    # another parameter added: the others' draws are the same (one stream per parameter)
    more = copy.deepcopy(sc_doc)
    more["dispersions"]["altitude_m"] = {"distribution": "uniform", "low": 0.0, "high": 1000.0}
    assert [p["mass_kg"] for p in parse(more).points()] == list(m)
    other = copy.deepcopy(sc_doc)
    other["dispersions"]["seed"] = 8
    assert [p["mass_kg"] for p in parse(other).points()] != list(m)
    # with a grid: every grid point flies the same draws
    g = dict(sc_doc, grid={"altitude_m": [0.0, 1000.0]})
    g["dispersions"] = dict(sc_doc["dispersions"], samples=5)
    pg = parse(g).points()
    assert [p["mass_kg"] for p in pg[:5]] == [p["mass_kg"] for p in pg[5:]]
    assert [p["altitude_m"] for p in pg] == [0.0] * 5 + [1000.0] * 5


def test_values_reach_the_scenario_and_the_aircraft_through_their_types():
    sc = load_scenario(S3211)
    from sim.config.aircraft import load_aircraft

    ac = load_aircraft()
    s2, a2 = apply_values(sc, ac, {
        "mass_kg": 2400.0, "cg_x_m": 0.05, "cg_y_m": -0.02, "altitude_m": 1500.0,
        "temperature_deviation_k": 15.0, "wind_speed_kn": 20.0, "wind_from_deg": 90.0,
        "turbulence_wind_20ft_kn": 30.0, "turbulence_seed": 9, "input_scale": -1.5, "speed_kn": 70.0,
        "climb_fpm": 500.0, "heading_deg": 45.0})
    assert (a2.vehicle.mass, a2.vehicle.cg_offset_x, a2.vehicle.cg_offset_y) == (2400.0, 0.05, -0.02)
    assert a2.vehicle.ixx == ac.vehicle.ixx and ac.vehicle.mass == 2200.0  # the original untouched
    ini = s2.initial
    assert ini.altitude == 1500.0 and ini.speed == pytest.approx(70 * KT)
    assert ini.climb_rate == pytest.approx(500 * FPM) and ini.heading == pytest.approx(45 * DEG)
    assert s2.temperature_deviation == 15.0
    assert s2.wind_ned == pytest.approx((0.0, -20 * KT, 0.0), abs=1e-12)  # from the east: towards the west
    assert s2.turbulence.wind_20ft == pytest.approx(30 * KT) and s2.turbulence.seed == 9
    assert s2.inputs[0].schedule.amplitude == pytest.approx(-1.5 * sc.inputs[0].schedule.amplitude)
    # the altitude moves the altitude stop limit (500 -> 1500 m) and the heading the heading targets
    assert s2.stop.altitude_below == pytest.approx(sc.stop.altitude_below + 1000.0)
    # only the wind speed: the direction of the base (no wind: from the north)
    s3, _ = apply_values(sc, ac, {"wind_speed_kn": 10.0})
    assert s3.wind_ned == pytest.approx((-10 * KT, 0.0, 0.0))


def test_altitude_and_heading_move_the_absolute_targets_and_expectations():
    sc = load_scenario(scenarios_dir() / "hover.toml")
    from sim.config.aircraft import load_aircraft
    from sim.pilot import Phase, Target

    ph = Phase(0.0, "climb", (Target("altitude", 150.0), Target("heading", 0.5)))
    sc = dataclasses.replace(sc, pilot=dataclasses.replace(sc.pilot, phases=(ph,)))
    s2, _ = apply_values(sc, load_aircraft(), {"altitude_m": 1100.0, "heading_deg": 90.0})
    tg = {t.quantity: t for t in s2.pilot.phases[0].targets}
    assert tg["altitude"].value == pytest.approx(1150.0)
    assert tg["heading"].value == pytest.approx(0.5 + math.pi / 2)
    alt = [e for e in s2.expect if e.channel == "alt"][0]  # "within 2 m": 98..102 m -> 1098..1102 m
    assert (alt.lo, alt.hi) == pytest.approx((1098.0, 1102.0))
    other = [e for e in s2.expect if e.channel != "alt"]
    assert other == [e for e in sc.expect if e.channel != "alt"]


def test_an_invalid_variant_is_a_run_with_its_error_the_others_are_fine(tmp_path):
    big = tmp_path / "big_3211.toml"  # the 3-2-1-1 of 0.5 stick: times 5 is beyond full travel (2)
    big.write_text(open(S3211).read().replace("amplitude = 0.1", "amplitude = 0.5"))
    c = parse(doc(scenario=str(big), grid={"input_scale": [1.0, 5.0]}))
    ok, bad = c.runs()
    assert ok.error is None and bad.error is not None
    assert "invalid variant" in bad.error and "inputs[0]" in bad.error and "input_scale 5 " in bad.error
    c = parse(doc(scenario=S3211, zip={"speed_kn": [60.0, 2.0], "climb_fpm": [500.0, 1500.0]}, grid={}))
    assert c.runs()[0].error is None and "faster than the airspeed" in c.runs()[1].error


def test_rotor_precedence_variant_then_command_line_then_file_then_scenario():
    c = parse(doc(grid={"rotor": ["full", "rom"]}))
    assert [r.rotor for r in c.runs("rom")] == ["full", "rom"]
    c = parse(doc(rotor="full"))
    assert {r.rotor for r in c.runs()} == {"full"} and {r.rotor for r in c.runs("rom")} == {"rom"}
    assert {r.rotor for r in parse(doc()).runs()} == {"rom"}
    assert all(r.scenario.rotor == r.rotor for r in c.runs())


def test_duration_shortens_every_run_and_drops_expectations_beyond_it():
    c = parse(doc(duration_s=10.0))
    r = c.runs()[0]
    assert r.scenario.duration == 10.0 and all(e.window[1] <= 10.0 for e in r.scenario.expect)
    assert len(r.scenario.expect) == 2  # the two over 30 s are gone, the two over the first 10 s stay


BAD = [
    (lambda d: d["grid"].update(mas_kg=[1.0]),
     r"c\.toml: grid\.mas_kg: unknown key; did you mean mass_kg\?"),
    (lambda d: (d.pop("description"), d.update(scenaro="x")), r"c\.toml: scenaro: unknown key; did you mean "
                                                             r"scenario\?"),
    (lambda d: d.pop("description"), r"c\.toml: description: missing key"),
    (lambda d: d["grid"].update(mass_kg=[2200.0, 9000.0]),
     r"c\.toml: grid\.mass_kg\[1\]: value 9000\.0 is out of range \[1100, 3300\]"),
    (lambda d: d["grid"].update(mass_kg=["heavy"]), r"grid\.mass_kg\[0\]: expected a number, got 'heavy'"),
    (lambda d: d["grid"].update(mass_kg=2200.0), r"grid\.mass_kg: expected a non-empty list"),
    (lambda d: d["grid"].update(turbulence_seed=[1.5]), r"grid\.turbulence_seed\[0\]: expected an integer"),
    (lambda d: d["grid"].update(turbulence_seed=[1, 2]),
     r"grid\.turbulence_seed: the base scenario hover\.toml has no turbulence"),
    (lambda d: d["grid"].update(input_scale=[1.0]),
     r"grid\.input_scale: the base scenario hover\.toml has no \[\[inputs\]\]"),
    (lambda d: d["grid"].update(rotor=["rom", "fast"]), r"grid\.rotor\[1\]: 'fast' is not one of rom, full"),
    (lambda d: d["grid"].update(cg_x_m=[0.0, 0.0]), r"grid\.cg_x_m: duplicate values"),
    (lambda d: d.update(zip={"speed_kn": [0.0, 10.0], "wind_speed_kn": [0.0]}),
     r"zip\.wind_speed_kn: 1 values, but zip\.speed_kn has 2"),
    (lambda d: d.update(dispersions={"samples": 3, "seed": 1, "mass_kg": {"distribution": "uniform",
                                                                         "low": 2000.0, "high": 2300.0}}),
     r"dispersions\.mass_kg: mass_kg is already varied in \[grid\]"),
    (lambda d: d.update(dispersions={"samples": 3, "seed": 1, "cg_x_m": {"distribution": "gauss"}}),
     r"dispersions\.cg_x_m\.distribution: 'gauss' is not one of uniform, normal, integers, choice"),
    (lambda d: d.update(dispersions={"samples": 3, "seed": 1,
                                     "cg_x_m": {"distribution": "normal", "mean": 0.0, "sd": 0.1,
                                                "hgh": 0.2}}),
     r"dispersions\.cg_x_m\.hgh: unknown key; did you mean high\?"),
    (lambda d: d.update(dispersions={"samples": 3, "cg_x_m": {"distribution": "uniform", "low": 0.1,
                                                             "high": 0.0}}),
     r"dispersions\.seed: missing key"),
    (lambda d: d.update(dispersions={"samples": 3, "seed": 1,
                                     "cg_x_m": {"distribution": "uniform", "low": 0.1, "high": 0.0}}),
     r"dispersions\.cg_x_m: low 0\.1 must be below high 0"),
    (lambda d: d.update(dispersions={"samples": 0, "seed": 1}),
     r"dispersions\.samples: value 0 is out of range"),
    (lambda d: d.update(grid={}), r"nothing varies"),
    (lambda d: d.update(outputs={"channels": ["alt", "altitude"]}),
     r"outputs\.channels\[1\]: no channel 'altitude'"),
    (lambda d: d.update(outputs={"formats": ["xls"]}), r"outputs\.formats: expected a non-empty list"),
    (lambda d: d.update(plots={"figures": ["power_max"]}),
     r"plots\.figures\[0\]: unknown figure 'power_max'; did you mean power_max_kw\?"),
    (lambda d: d.update(scenario="nowhere.toml"),
     r"c\.toml: scenario: base scenario file .*nowhere\.toml.* not found"),
    (lambda d: d.update(rotor="both"), r"c\.toml: rotor: 'both' is not one of full, rom"),
    (lambda d: d.update(duration_s=-1.0), r"c\.toml: duration_s: value -1\.0 is out of range"),
]


@pytest.mark.parametrize("mutate,message", BAD)
def test_bad_campaigns_are_named_with_file_and_key(mutate, message):
    d = copy.deepcopy(doc())
    mutate(d)
    with pytest.raises(CampaignError, match=message):
        parse(d)


def test_every_parameter_is_documented_and_appliable():
    sc = load_scenario(S3211)
    from sim.config.aircraft import load_aircraft

    ac = load_aircraft()
    for name, p in PARAMETERS.items():
        assert p.description
        if name == "rotor":
            continue
        lo, hi = p.bounds(ac)
        v = int(0.5 * (lo + hi)) if p.integer else 0.5 * (lo + hi) if name != "input_scale" else 1.0
        extra = {"turbulence_wind_20ft_kn": 15.0} if name == "turbulence_seed" else {}
        apply_values(sc, ac, {name: v, **extra})
    from sim.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="turbulence_seed: the scenario has no turbulence"):
        apply_values(sc, ac, {"turbulence_seed": 3})


def test_figures_of_a_record():
    names = ["t", "alt", "x_n", "y_e", "phi", "power", "out_of_envelope", "rom_envelope", "rom_ct_slow"]
    t = np.arange(5) * 0.01
    rows = np.column_stack([t, [100, 99, 98, 99, 101], [0, 1, 2, 3, 3], [0, 0, 0, 4, 4],
                            np.radians([0, 5, -10, 2, 0]), [1e5, 2e5, 3e5, 2e5, 1e5], [0, 1, 1, 0, 0],
                            [0, 512, 2, 0, 0], [0.0, 0.005, 0.006, 0.0051, 0.005]])
    f = run_figures(names, rows, {"dt_s": 0.01, "trim": {"theta0_deg": 13.8, "power_kw": 390.0}})
    assert set(FIGURES) <= set(f)
    assert f["alt_min_m"] == 98 and f["alt_change_m"] == 1 and f["drift_m"] == pytest.approx(5.0)
    assert f["roll_max_deg"] == pytest.approx(10.0) and f["power_max_kw"] == pytest.approx(300.0)
    assert f["roll_excursion_deg"] == pytest.approx(10.0)
    assert f["out_of_envelope_s"] == pytest.approx(0.02)
    assert f["envelope_limits"] == "mu_z, thrust coefficient"
    assert (f["ct_min"], f["ct_max"]) == (0.005, 0.006)  # the 0 of the first row is "not computed yet"
    assert f["trim_collective_deg"] == 13.8 and f["trim_power_kw"] == 390.0
    assert math.isnan(f["airspeed_max_kn"])  # no such channel
