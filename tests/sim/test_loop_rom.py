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
