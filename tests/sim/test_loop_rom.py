"""The flight loop with the ROM rotor: the compiled kernel (sim/core/flight.py) flies exactly the record of
its slow twin (tests/sim/twins_loop.py: ``RomRotor.step`` between the hub motion and the airframe, the
Python pilot model and actuators), for the hover with the pilot model and turbulence, a lateral-cyclic run
at 40 kn with and without the pilot model, and a flight that leaves the database envelope (the flag, the
warnings and the excursion count too)."""

import dataclasses
import logging

import numpy as np
import pytest

from sim.conventions import KT
from sim.loop import Flight
from sim.rotor.rom import RomRotor
from sim.scenario import Turbulence, load_scenario, scenarios_dir
from tests.sim.core.rom_synthetic import make_flyable_db
from tests.sim.twins_loop import twin_fly


def _fly_both(sc, duration, db, pilot=True):
    ra, rb = RomRotor(db), RomRotor(db)
    a = Flight(sc, rotor="rom", duration=duration, rotor_model=ra)
    b = Flight(sc, rotor="rom", duration=duration, rotor_model=rb, trim=a.trim)
    if not pilot:
        a.autopilot = b.autopilot = None  # as the benchmark flies it
    res = a.run()
    rows, n, err = twin_fly(b)
    assert err is None
    return res, rows[: n + 1], ra, rb


def _same_record(res, rows):
    names = res.schema.names
    assert res.n_rows == len(rows)
    keep = [i for i, n in enumerate(names) if n != "frame_wall"]  # wall time differs, of course
    bad = [names[i] for i in keep if not np.array_equal(res.data[:, i], rows[:, i])]
    assert not bad, f"channels differ: {bad}"


@pytest.fixture(scope="module")
def db():
    return make_flyable_db(seed=2)


def test_hover_with_pilot_model_and_turbulence_is_the_same_record(db):
    sc = load_scenario(scenarios_dir() / "hover.toml")
    sc = dataclasses.replace(sc, turbulence=Turbulence(wind_20ft=15 * KT, seed=3))
    a, rows, ra, rb = _fly_both(sc, 1.5, db)
    _same_record(a, rows)
    assert a.summary["status"] == "completed" and a.n_rows == 301
    assert np.std(a.channel("q")) > 1e-5  # the gusts move it: the gust path is exercised
    assert np.ptp(a.channel("rom_r0")) > 0.0  # the ROM states move
    assert np.array_equal(ra.r, rb.r) and ra.mu == rb.mu and ra.beta == rb.beta


@pytest.mark.parametrize("pilot", [True, False])
def test_lateral_cyclic_40kn_is_the_same_record(db, pilot):
    sc = load_scenario(scenarios_dir() / "lateral_cyclic_40kn.toml")
    a, rows, _, _ = _fly_both(sc, 3.0, db, pilot)
    _same_record(a, rows)
    assert a.summary["status"] == "completed"
    # the lateral cyclic from t = 2 s rolls the helicopter (the inputs reach the rotor)
    assert np.ptp(a.channel("hub_L")[a.channel("t") > 2.0]) > 100.0


def test_out_of_envelope_flags_and_warnings_are_the_same(caplog):
    """A database whose mu_z envelope starts above the hover: clamped from the first frame, the flag, the
    warning and the excursion count come out the same through the compiled loop."""
    db = make_flyable_db(seed=4, env=((0.0, 0.3), (0.005, 0.06)))
    sc = load_scenario(scenarios_dir() / "hover.toml")
    with caplog.at_level(logging.WARNING, logger="helisim.rom"):
        a, rows, ra, rb = _fly_both(sc, 0.5, db)
    _same_record(a, rows)
    assert np.all(a.channel("out_of_envelope")[1:] == 1.0)
    assert ra.excursions == rb.excursions >= 1 and ra.out_of_envelope and ra.status == rb.status > 0
    assert ra.rho == rb.rho
    warned = [r for r in caplog.records if "outside the database envelope" in r.message]
    assert len(warned) == ra.excursions + rb.excursions


def test_isa_temperature_deviation_flies_at_its_density_altitude():
    """[environment] temperature_deviation_k reaches the airframe and the rotor: a hover trim at 1000 m on
    an ISA + 20 K day equals the trim at the ISA altitude of the same density (its density altitude, about
    1700 m: ISO 2533 pressure at 1000 m over R (T_isa + 20 K)); the ROM and the airframe only see the
    density. At ISA it differs (the check can fail)."""
    from scipy.optimize import brentq

    from sim.core.atmosphere import isa

    sc = load_scenario(scenarios_dir() / "hover.toml")
    hot = dataclasses.replace(sc, temperature_deviation=20.0,
                              initial=dataclasses.replace(sc.initial, altitude=1000.0))
    rho = isa(1000.0, 20.0)[2]
    assert rho == pytest.approx(89874.6 / (287.05287 * (281.651 + 20.0)), rel=2e-5)  # the ISA table's p, T
    h_rho = brentq(lambda h: isa(h)[2] - rho, 0.0, 5000.0)
    assert 1650.0 < h_rho < 1800.0
    same = dataclasses.replace(sc, initial=dataclasses.replace(sc.initial, altitude=h_rho))
    isa_day = dataclasses.replace(hot, temperature_deviation=0.0)
    trims = [Flight(s, rotor="rom").trim for s in (hot, same, isa_day)]
    np.testing.assert_allclose(trims[0].controls, trims[1].controls, rtol=0, atol=1e-7)
    assert trims[0].power_main == pytest.approx(trims[1].power_main, rel=1e-6)
    assert abs(trims[0].controls[0] - trims[2].controls[0]) > 1e-3  # a hot day needs more collective


def test_a_steady_wind_starts_in_the_air_relative_trim():
    """The initial speed is an airspeed: in a steady 15 kn wind from the north, a trim at 15 kn heading
    north hovers over the ground (ground speed zero) and flies, relative to the air, the windless 15 kn
    trim (a uniform wind is Galilean)."""
    from sim.conventions import KT

    sc = load_scenario(scenarios_dir() / "hover.toml")
    sc = dataclasses.replace(sc, initial=dataclasses.replace(sc.initial, speed=15 * KT))
    windy = dataclasses.replace(sc, wind_ned=(-15 * KT, 0.0, 0.0))
    a, b = (Flight(s, rotor="rom", duration=3.0).run() for s in (sc, windy))
    np.testing.assert_allclose(b.channel("airspeed"), a.channel("airspeed"), rtol=0, atol=1e-6)
    np.testing.assert_allclose(b.channel("theta"), a.channel("theta"), rtol=0, atol=1e-8)
    assert np.max(np.abs(a.channel("vn") - 15 * KT)) < 0.05
    assert np.max(np.abs(b.channel("vn"))) < 0.05 and abs(b.channel("x_n")[-1]) < 0.1
