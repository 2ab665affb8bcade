"""The flight loop with the ROM rotor: the compiled frame (sim/core/frame.py, one call per frame) flies
exactly the record of the frame made of separate calls (``RomRotor.step`` between the hub motion and the
airframe), for the hover with the pilot model and turbulence, a lateral-cyclic run at 40 kn, and a flight
that leaves the database envelope."""

import dataclasses
import logging

import numpy as np
import pytest

from sim.conventions import KT
from sim.loop import Flight
from sim.rotor.rom import RomRotor
from sim.scenario import Turbulence, load_scenario, scenarios_dir
from tests.sim.core.rom_synthetic import make_flyable_db


class SeparateCalls(RomRotor):
    """The same ROM rotor, without ``frame_arrays``: the loop then steps it through ``RomRotor.step``."""

    frame_arrays = None


def _fly_both(sc, duration, db, pilot=True):
    out = []
    for cls in (RomRotor, SeparateCalls):
        rotor = cls(db)
        fl = Flight(sc, rotor="rom", duration=duration, rotor_model=rotor)
        if not pilot:
            fl.autopilot = None  # as the benchmark flies it
        out.append((fl.run(), rotor))
    return out


def _same_record(a, b):
    assert a.schema.names == b.schema.names and a.n_rows == b.n_rows
    keep = [i for i, n in enumerate(a.schema.names) if n != "frame_wall"]  # wall time differs, of course
    da, db = a.data[:, keep], b.data[:, keep]
    bad = [a.schema.names[keep[j]] for j in range(len(keep)) if not np.array_equal(da[:, j], db[:, j])]
    assert not bad, f"channels differ: {bad}"
    assert a.summary["status"] == b.summary["status"] and a.events == b.events


@pytest.fixture(scope="module")
def db():
    return make_flyable_db(seed=2)


def test_hover_with_pilot_model_and_turbulence_is_the_same_record(db):
    sc = load_scenario(scenarios_dir() / "hover.toml")
    sc = dataclasses.replace(sc, turbulence=Turbulence(wind_20ft=15 * KT, seed=3))
    (a, ra), (b, rb) = _fly_both(sc, 1.5, db)
    _same_record(a, b)
    assert a.summary["status"] == "completed" and a.n_rows == 301
    assert np.std(a.channel("q")) > 1e-5  # the gusts move it: the gust path is exercised
    assert np.ptp(a.channel("rom_r0")) > 0.0  # the ROM states move
    assert np.array_equal(ra.r, rb.r) and ra.mu == rb.mu and ra.beta == rb.beta


@pytest.mark.parametrize("pilot", [True, False])
def test_lateral_cyclic_40kn_is_the_same_record(db, pilot):
    sc = load_scenario(scenarios_dir() / "lateral_cyclic_40kn.toml")
    (a, _), (b, _) = _fly_both(sc, 3.0, db, pilot)
    _same_record(a, b)
    assert a.summary["status"] == "completed"
    # the lateral cyclic from t = 2 s rolls the helicopter (the inputs reach the rotor)
    assert np.ptp(a.channel("hub_L")[a.channel("t") > 2.0]) > 100.0


def test_out_of_envelope_flags_and_warnings_are_the_same(caplog):
    """A database whose mu_z envelope starts above the hover: clamped from the first frame, the flag, the
    warning and the excursion count come out the same through the compiled frame."""
    db = make_flyable_db(seed=4, env=((0.0, 0.3), (0.005, 0.06)))
    sc = load_scenario(scenarios_dir() / "hover.toml")
    with caplog.at_level(logging.WARNING, logger="helisim.rom"):
        (a, ra), (b, rb) = _fly_both(sc, 0.5, db)
    _same_record(a, b)
    assert np.all(a.channel("out_of_envelope")[1:] == 1.0)
    assert ra.excursions == rb.excursions >= 1 and ra.out_of_envelope and ra.status == rb.status > 0
    warned = [r for r in caplog.records if "outside the database envelope" in r.message]
    assert len(warned) == ra.excursions + rb.excursions


def test_non_finite_inceptor_is_the_same_error(db):
    """The actuators run inside the compiled frame: a non-finite inceptor still raises the error of
    ``Actuators.step`` (source and time named), with the pitches held, as through the separate calls."""
    sc = load_scenario(scenarios_dir() / "hover.toml")
    msgs = []
    for cls in (RomRotor, SeparateCalls):
        fl = Flight(sc, rotor="rom", duration=0.1, rotor_model=cls(db))
        fl.autopilot = None
        fl.plan.inceptors[5, 2] = np.nan
        with pytest.raises(ValueError, match="non-finite inceptor from 'scenario' at t = 0.025") as e:
            fl.run()
        msgs.append(str(e.value))
        assert np.all(np.isfinite(fl.actuators.pitch))  # held, not NaN
    assert msgs[0] == msgs[1]
