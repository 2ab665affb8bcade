"""An aircraft with several main rotors in the compiled flight loop (sim.loop.Flight, sim.vehicle): the
side-by-side UAV trimmed with both rotor models, its counter-rotating rotors mirrored by the loop, its
mixing as actuator channels, the inputs it refuses."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim.loop import Flight
from sim.pilot import ScheduledInput, Step, doublet
from sim.scenario import load_scenario, scenarios_dir, shipped_scenarios

HOVER = scenarios_dir() / "side_by_side_hover.toml"


def _open_loop(sc, inputs=()):
    return dataclasses.replace(sc, pilot=dataclasses.replace(sc.pilot, enabled=False), inputs=tuple(inputs))


@pytest.fixture(scope="module")
def rom_hover():
    return Flight(_open_loop(load_scenario(HOVER)), rotor="rom", duration=1.0)


def test_rom_trim_is_an_equilibrium_and_the_rotors_mirror_each_other(rom_hover):
    """Open loop from trim, no input: nothing moves; the clockwise left rotor's loads are the mirror image
    of the right one's (same thrust and in-plane force along x, opposite side force, roll moment and
    torque), so the aircraft stays level with its heading; each rotor carries half the weight of the rigid
    body (the blades' mass is in the rotors, sim.airframe)."""
    f = rom_hover
    r = f.run()
    assert r.summary["status"] == "completed" and f.trim.converged
    for ch in ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi"):
        assert np.max(np.abs(r.channel(ch))) < 1e-4, ch
    left = np.array([r.channel(n) for n in ("hub_X", "hub_Y", "hub_Z", "hub_L", "hub_M", "hub_N")])
    right = np.array([r.channel(f"right_hub_{n}") for n in "XYZLMN"])
    mirror = np.array([1, -1, 1, -1, 1, -1])[:, None]
    np.testing.assert_allclose(left, mirror * right, atol=1e-6 * np.max(np.abs(left[2])))
    W = f.ap.rb.mass * f.ap.rb.g
    assert -left[2, -1] == pytest.approx(W / 2, rel=0.01)
    assert left[5, -1] != 0.0 and np.sign(left[5, -1]) == -np.sign(right[5, -1])  # opposite torques


def test_the_mixing_reaches_every_rotor(rom_hover):
    """A right-stick step: 3 deg less collective on the right rotor and 3 deg more on the left per unit
    stick (the configuration's mixing), recorded per actuator channel; the UAV rolls right."""
    f = rom_hover
    sc = _open_loop(f.scenario, [ScheduledInput("stick_lat", Step(start=0.1, amplitude=0.05))])
    g = Flight(sc, rotor="rom", duration=0.6, trim=f.trim, rotor_model=f.vehicle.rotors)
    r = g.run()
    dl = r.channel("left_theta0")[-1] - r.channel("left_theta0")[0]
    dr = r.channel("right_theta0")[-1] - r.channel("right_theta0")[0]
    assert dl == pytest.approx(math.radians(0.15), rel=1e-6)
    assert dr == pytest.approx(-math.radians(0.15), rel=1e-6)
    assert r.channel("p")[-1] > 0.0 and r.channel("phi")[-1] > 0.0


def test_blade_pitch_inputs_of_a_single_rotor_helicopter_are_refused():
    sc = _open_loop(load_scenario(HOVER), [ScheduledInput("theta0", doublet(0.5, 0.01, 0.2))])
    with pytest.raises(ValueError, match=r"blade-pitch channel\(s\) \['theta0'\].*inceptors"):
        Flight(sc, rotor="rom", duration=1.0)


def test_full_rotors_trim_and_fly_from_trim():
    """Both rotors the full aeroelastic model (articulated, one clockwise): trim converges and the first
    half second open loop stays at the trim."""
    sc = _open_loop(load_scenario(HOVER))
    f = Flight(sc, rotor="full", duration=0.5)
    r = f.run()
    assert f.trim.converged and r.summary["status"] == "completed"
    for ch in ("u", "v", "w", "p", "q", "r"):
        assert np.max(np.abs(r.channel(ch))) < 2e-3, ch


def _aircraft_of(path):
    return load_scenario(path).aircraft.stem


UAV_SCENARIOS = [p for p in shipped_scenarios() if _aircraft_of(p) == "side_by_side"]


def test_every_shipped_scenario_of_every_aircraft_is_flown_in_ci():
    """The Bo-105's scenarios are flown with the ROM and the designed gains by
    tests/sim/test_linearize.py (its list), the UAV's by the test below: together every shipped one."""
    from tests.sim.test_linearize import SHIPPED_SCENARIOS

    by_aircraft = {}
    for p in shipped_scenarios():
        by_aircraft.setdefault(_aircraft_of(p), set()).add(p.stem)
    assert set(by_aircraft) == {"bo105", "side_by_side"}
    assert by_aircraft["bo105"] == set(SHIPPED_SCENARIOS)
    assert by_aircraft["side_by_side"] == {p.stem for p in UAV_SCENARIOS} and len(UAV_SCENARIOS) >= 2


def _failures(sc, r):
    names = r.schema.names
    t = r.data[:, names.index("t")]
    out = []
    for ex in sc.expect:
        if ex.window[1] > t[-1] + 1e-9:
            out.append(f"{ex.description}: not reached (run ended at {t[-1]:.1f} s)")
            continue
        val, ok = ex.check(t, r.data[:, names.index(ex.channel)])
        if not ok:
            out.append(f"{ex.description}: got {val}")
    return out


@pytest.mark.parametrize("path", UAV_SCENARIOS, ids=lambda p: p.stem)
def test_every_uav_scenario_flies_its_manoeuvre_with_the_rom(path):
    """The default rotor (both ROM rotors on the aircraft's database) with the UAV's designed gains: the
    flight completes and meets every [[expect]] claim of its scenario."""
    sc = load_scenario(path)
    assert sc.pilot.gains == "designed"
    r = Flight(sc, rotor="rom").run()
    assert r.summary["status"] == "completed", r.summary["events"]
    assert not _failures(sc, r)


@pytest.mark.slow
@pytest.mark.parametrize("path", UAV_SCENARIOS, ids=lambda p: p.stem)
def test_every_uav_scenario_flies_its_manoeuvre_with_the_full_rotors(path):
    sc = load_scenario(path)
    r = Flight(sc, rotor="full").run()
    assert r.summary["status"] == "completed", r.summary["events"]
    assert not _failures(sc, r)
