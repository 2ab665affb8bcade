"""Both senses of rotation: the clockwise rotor is the mirror image of the reference (anticlockwise) one,
in the rotor contract, the full model and the ROM; one database serves both rotors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.rotor.aeroelastic.rotor import AeroelasticRotor
from sim.rotor.contract import (
    HubMotion,
    RotorControls,
    check_sense,
    mirror_hub_motion,
    mirror_loads,
    steady_hub_motion,
)
from sim.rotor.rom import DEFAULT_DATABASE, RomRotor

finite = st.floats(-50.0, 50.0, allow_nan=False)
vec = st.lists(finite, min_size=3, max_size=3).map(np.array)


@settings(max_examples=50, deadline=None)
@given(vec, vec, vec, vec, vec, vec)
def test_reflection_is_an_involution_and_a_reflection(v, w, a, al, f, m):
    h = HubMotion(v, w, a, al, 1.2, 340.0)
    hh = mirror_hub_motion(mirror_hub_motion(h))
    for name in ("vel", "omega_b", "acc", "alpha"):
        np.testing.assert_array_equal(getattr(hh, name), getattr(h, name))
    # polar vectors flip y; axial vectors (cross products of polar ones) flip x and z
    r = mirror_hub_motion(h)
    np.testing.assert_array_equal(r.vel, v * [1, -1, 1])
    np.testing.assert_allclose(np.cross(r.vel, r.acc), mirror_hub_motion(
        HubMotion(v, np.cross(v, a), a, al, 1.2, 340.0)).omega_b, atol=1e-9)
    loads = np.r_[f, m]
    np.testing.assert_array_equal(mirror_loads(mirror_loads(loads)), loads)


def test_sense_is_checked():
    assert check_sense(1) == 1 and check_sense(-1) == -1
    for bad in (0, 2, True, "cw", 1.5):
        with pytest.raises(ValueError, match="sense of rotation"):
            check_sense(bad)


@pytest.fixture(scope="module")
def uav():
    return load_aircraft("side_by_side")


def test_full_model_clockwise_rotor_in_symmetric_flight(uav):
    """In symmetric flight (no sideslip, no rates) the clockwise rotor gives the same thrust, drag and
    pitch moment and the opposite side force, roll moment and torque; its power is the same and positive."""
    hub = steady_hub_motion(15.0, -0.04)
    c = RotorControls(math.radians(9.0), math.radians(-1.0), 0.0, uav.main_rotor.omega)
    ccw = AeroelasticRotor(uav)
    cw = AeroelasticRotor(uav, sense=-1)
    a, b = ccw.periodic_mean(hub, c), cw.periodic_mean(hub, c)
    np.testing.assert_allclose(b, a * [1, -1, 1, -1, 1, -1], rtol=1e-9, atol=1e-9)
    assert a[5] > 0.0 > b[5]  # torque: the anticlockwise rotor yaws the airframe nose right
    assert cw.power == pytest.approx(ccw.power) and cw.power > 0.0
    assert cw.torque == pytest.approx(ccw.torque) and cw.torque > 0.0
    assert abs(a[3]) > 1e-3 * abs(a[2]) * uav.main_rotor.radius  # a real roll moment that changes sign


def test_full_model_clockwise_rotor_steps_as_the_mirror(uav):
    """Time stepping (the flight loop's call) of the clockwise rotor at an asymmetric hub motion is the
    reflected stepping of the reference rotor at the reflected motion."""
    hub = HubMotion(np.array([12.0, 3.0, 0.5]), np.array([0.2, -0.1, 0.05]), np.array([0.3, -0.4, -9.6]),
                    np.zeros(3), 1.2, 340.0)
    c = RotorControls(math.radians(9.0), math.radians(-1.0), math.radians(0.5), uav.main_rotor.omega)
    ccw, cw = AeroelasticRotor(uav), AeroelasticRotor(uav, sense=-1)
    for _ in range(5):
        a = ccw.step(mirror_hub_motion(hub), c, 0.005)
        b = cw.step(hub, c, 0.005)
        np.testing.assert_allclose(b, mirror_loads(a), rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(cw.y, ccw.y)  # the blades' own motion is the same


def _asymmetric(V: float):
    """Forward flight in 25 deg sideslip with roll and pitch rates: nothing mirror-symmetric."""
    b = math.radians(25.0)
    h = steady_hub_motion(V, -0.06)
    return h._replace(vel=np.array([h.vel[0] * math.cos(b), h.vel[0] * math.sin(b), h.vel[2]]),
                      omega_b=np.array([0.03, 0.02, 0.0]))


@pytest.mark.skipif(not DEFAULT_DATABASE.exists(), reason="the shipped Bo-105 database is not built")
def test_mirrored_rom_equals_the_full_model_of_the_mirrored_rotor():
    """One database (identified on the anticlockwise Bo-105 rotor) serves the clockwise rotor: the ROM's
    reflection of its inputs and outputs against the full model's reflection of its kernel rows, at a
    condition with no symmetry, as close as the ROM is to the full model of the reference rotor; a wrong
    sign in either would show as an error of the size of the roll moment, side force or torque."""
    cfg = load_aircraft()
    T = cfg.vehicle.mass * 9.80665
    R = cfg.main_rotor.radius
    scale = np.array([T, T, T, T * R, T * R, T * R])
    hub = _asymmetric(0.15 * cfg.main_rotor.omega * R)
    errs = {}
    for sense in (1, -1):
        rom = RomRotor(config=cfg, sense=sense)
        full = AeroelasticRotor(cfg, sense=sense)
        c = rom.trim_controls(0.15, 0.0)
        fr, ff = rom.periodic_mean(hub, c), full.periodic_mean(hub, c)
        errs[sense] = np.abs(fr - ff) / scale
        if sense == -1:
            wrong = np.abs(mirror_loads(fr) - ff) / scale  # the reflection left out of the ROM
    assert np.max(errs[-1]) < 0.01, errs[-1]
    assert np.max(errs[-1]) < 3.0 * np.max(errs[1]) + 2e-3
    assert np.max(wrong[[1, 3, 5]]) > 10 * np.max(errs[-1])


@pytest.mark.skipif(not DEFAULT_DATABASE.exists(), reason="the shipped Bo-105 database is not built")
def test_mirrored_rom_linear_model_is_its_steady_gain():
    """The clockwise ROM's linear model (the reference model with reflected inputs and outputs) has the
    steady gain D - C A^-1 B of its own steady loads, differenced at an asymmetric condition."""
    cfg = load_aircraft()
    rom = RomRotor(config=cfg, sense=-1)
    hub = _asymmetric(0.12 * cfg.main_rotor.omega * cfg.main_rotor.radius)
    c = rom.trim_controls(0.12, 0.0)
    A, B, C, D = rom.linear_model(hub, c)
    G = D - C @ np.linalg.solve(A, B)
    for k, d in ((1, 0.05), (3, 1e-3), (5, 1e-3)):  # lateral velocity, roll rate, yaw rate
        hp, hm = [np.r_[hub.vel, hub.omega_b] for _ in range(2)]
        hp[k] += d
        hm[k] -= d
        fp = rom.periodic_mean(hub._replace(vel=hp[:3], omega_b=hp[3:]), c)
        fm = rom.periodic_mean(hub._replace(vel=hm[:3], omega_b=hm[3:]), c)
        np.testing.assert_allclose(G[:, k], (fp - fm) / (2 * d), rtol=2e-3,
                                   atol=1e-3 * np.max(np.abs(G[:, k])))


def test_mirrored_uav_rom_equals_the_full_model_of_the_mirrored_uav_rotor():
    """The side-by-side UAV's database (identified on its anticlockwise right rotor) serves its clockwise
    left rotor: the mirrored ROM against the full model of the clockwise articulated rotor, at a condition
    with no symmetry inside the database's envelope, as close as the ROM is to the reference rotor's full
    model; leaving the reflection out would err by the size of the side force, roll moment and torque."""
    cfg = load_aircraft("side_by_side")
    db = cfg.rotors[0].placement.database
    T = cfg.vehicle.mass * 9.80665 / 2.0  # each rotor carries half the weight
    R = cfg.main_rotor.radius
    scale = np.array([T, T, T, T * R, T * R, T * R])
    mu = 0.07
    hub = _asymmetric(mu * cfg.main_rotor.omega * R)
    errs = {}
    for sense in (1, -1):
        rom = RomRotor(database=db, config=cfg, sense=sense)
        full = AeroelasticRotor(cfg, sense=sense)
        c = rom.trim_controls(mu, 0.0)
        fr, ff = rom.periodic_mean(hub, c), full.periodic_mean(hub, c)
        errs[sense] = np.abs(fr - ff) / scale
        if sense == -1:
            wrong = np.abs(mirror_loads(fr) - ff) / scale
    # the coarse CI identification bounds both (its thrust error dominates); the claim is the next line
    assert np.max(errs[-1]) < 0.05, errs[-1]
    assert np.max(errs[-1]) < 3.0 * np.max(errs[1]) + 2e-3, (errs[-1], errs[1])
    # the loads the reflection turns over (side force, roll moment, torque), each ten times closer
    for k in (1, 3, 5):
        assert wrong[k] > 10 * errs[-1][k], (k, wrong, errs[-1])
