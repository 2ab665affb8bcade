"""The compiled flight loop (sim/core/flight.py, flown by sim.loop.Flight) against its slow twin
(tests/sim/twins_loop.py: the Python pilot model, actuators and rotor contract, frame by frame): the same
record bit for bit on every shipped scenario with the ROM and, shorter, with the full rotor; the same
whatever the blocks; the ground station's direct and SAS inputs; the errors; the stop table against the
scenario's check; no allocation per frame; the kernel source in pure Python."""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.conventions import KT
from sim.core import flight as F
from sim.io.frame import VEHICLE_CHANNELS
from sim.loop import Flight, FlightDiverged
from sim.scenario import StopConditions, Turbulence, load_scenario, scenarios_dir, shipped_scenarios
from tests.sim.twins_loop import twin_fly

NAMES = [c.name for c in VEHICLE_CHANNELS]


def test_record_layout_is_the_vehicle_schema():
    assert F.N_VEHICLE == len(NAMES)
    for col, name in ((F.REC_T, "t"), (F.REC_INC, "stick_lat"), (F.REC_PITCH, "theta0"), (F.REC_HUB, "hub_X"),
                      (F.REC_POWER, "power"), (F.REC_MU, "mu_x"), (F.REC_OE, "out_of_envelope"),
                      (F.REC_FRAME_WALL, "frame_wall"), (F.REC_AIRSPEED, "airspeed"), (F.REC_VNED, "vn"),
                      (F.REC_ACC, "ax"), (F.REC_EULER, "phi"), (F.REC_QUAT, "q0"), (F.REC_VEL, "u"),
                      (F.REC_POS, "x_n")):
        assert NAMES[col] == name


def _same(a_rows, b_rows, names):
    keep = [i for i, n in enumerate(names) if n != "frame_wall"]
    bad = [names[i] for i in keep if not np.array_equal(a_rows[:, i], b_rows[:, i])]
    assert not bad, f"channels differ: {bad}"


def _pair(sc, rotor, duration=None, **kw):
    """Two flights of the same trim (the kernel's and the twin's), each with its own rotor object."""
    a = Flight(sc, rotor=rotor, duration=duration, **kw)
    b = Flight(sc, rotor=rotor, duration=duration, trim=a.trim)
    return a, b


@pytest.mark.parametrize("path", shipped_scenarios(), ids=lambda p: p.stem)
def test_every_shipped_scenario_flies_the_twins_record_with_the_rom(path):
    sc = load_scenario(path)
    a, b = _pair(sc, "rom")
    res = a.run()
    rows, n, err = twin_fly(b)
    assert err is None and res.n_rows == n + 1
    _same(res.data, rows[: n + 1], res.schema.names)


@pytest.mark.parametrize("name", ["hover", "lateral_cyclic_40kn"])
def test_the_full_rotor_flies_the_twins_record(name):
    sc = load_scenario(scenarios_dir() / f"{name}.toml")
    a, b = _pair(sc, "full", duration=0.3)
    res = a.run()
    rows, n, err = twin_fly(b)
    assert err is None and n == 60
    _same(res.data, rows, res.schema.names)


@pytest.mark.slow
@pytest.mark.parametrize("path", shipped_scenarios(), ids=lambda p: p.stem)
def test_every_shipped_scenario_flies_the_twins_record_with_the_full_rotor(path):
    sc = load_scenario(path)
    a, b = _pair(sc, "full", duration=3.0)
    res = a.run()
    rows, n, err = twin_fly(b)
    assert err is None
    _same(res.data, rows[: n + 1], res.schema.names)


def _turbulent_hover():
    sc = load_scenario(scenarios_dir() / "hover.toml")
    return dataclasses.replace(sc, turbulence=Turbulence(wind_20ft=15 * KT, seed=3))


@pytest.mark.parametrize("rotor,duration,blocks",
                         [("rom", 2.0, (1, 7, 200, 10**6)), ("full", 0.2, (1, 3, 10**6))])
def test_the_record_does_not_depend_on_the_blocks(rotor, duration, blocks):
    """Headless runs fly blocks of frames per kernel call, paced ones one frame: the same numbers."""
    sc = _turbulent_hover()
    a = Flight(sc, rotor=rotor, duration=duration)
    recs = []
    for blk in blocks:
        fl = Flight(sc, rotor=rotor, duration=duration, trim=a.trim)
        fl.block_frames = blk
        recs.append(fl.run().data)
    for r in recs[1:]:
        _same(recs[0], r, a.schema.names)
    assert np.std(recs[0][:, a.schema.index("q")]) > 1e-5  # the gusts move it


def _fly_kernel(fl, n, gcs_inputs):
    """Fly ``n`` frames of ``fl`` through the kernel one frame at a time, with the ground-station input of
    each frame written into the kernel's input arrays (what Flight.run does from a MAVLink endpoint)."""
    k_ = fl._kernel()
    for k in range(n):
        g = gcs_inputs(k)
        if g is None:
            k_.gcs.mode[0] = F.GCS_NONE
        else:
            mode, active, val = g
            k_.gcs.mode[0] = F.GCS_SAS if (mode == "sas" and fl.autopilot is not None) else F.GCS_DIRECT
            k_.gcs.active[:] = active
            k_.gcs.val[:] = val
        k_.ctl[F.C_END] = k + 1
        ev = k_.fly()
        assert not ev & F.E_ERROR
    return k_.rows[: n + 1]


@pytest.mark.parametrize("mode", ["direct", "sas"])
def test_ground_station_input_is_merged_as_the_twin_merges_it(mode):
    """Direct: the ground station flies the axes it controls; SAS: its deflections from trim on top of the
    pilot model. Inputs on two axes, switching on and off."""
    sc = load_scenario(scenarios_dir() / "gcs_hover.toml")
    a, b = _pair(sc, "rom", duration=1.0)
    trim = a.trim_inceptors

    def gi(k):
        if k < 20 or 120 < k < 150:
            return None
        return mode, np.array([1.0, 0.0, 1.0, 0.0]), trim + np.array([0.1 * np.sin(0.05 * k), 0.0, 0.04, 0.0])

    rows = _fly_kernel(a, 200, gi)
    twin, n, err = twin_fly(b, 200, gcs_inputs=gi)
    assert err is None
    _same(rows, twin, a.schema.names)
    col = a.schema.index("collective")
    assert np.ptp(rows[:, col]) > 0.01  # the input reached the collective


def test_a_rotor_error_stops_with_the_twins_message(tmp_path):
    """A scheduled collective that drives the ROM's input out of range (a NaN pitch increment): the
    rotor's own message, with the time, and what was flown is written."""
    sc = load_scenario(scenarios_dir() / "hover.toml")
    a, b = _pair(sc, "rom", duration=0.5)
    a.plan.pitches[30, 1] = np.nan
    b.plan.pitches[30, 1] = np.nan
    with pytest.raises(FlightDiverged) as e:
        a.run(out_dir=tmp_path)
    rows, n, err = twin_fly(b)
    assert str(e.value).startswith(err) and "main rotor" in err and n == 30
    assert e.value.result.n_rows == 31
    _same(e.value.result.data, rows[:31], a.schema.names)


def test_non_finite_inceptor_raises_the_actuators_error_with_the_pitches_held():
    sc = load_scenario(scenarios_dir() / "hover.toml")
    fl = Flight(sc, rotor="rom", duration=0.1)
    fl.autopilot = None
    fl.plan.inceptors[5, 2] = np.nan
    with pytest.raises(ValueError, match="non-finite inceptor from 'scenario' at t = 0.025"):
        fl.run()
    assert np.all(np.isfinite(fl.actuators.pitch))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-400.0, 1200.0, allow_nan=False), min_size=6, max_size=6),
       st.sampled_from([None, 50.0]), st.sampled_from([None, 900.0]), st.sampled_from([None, 0.5]),
       st.sampled_from([None, 0.3]), st.sampled_from([None, 1.0]), st.sampled_from([None, 60.0]),
       st.sampled_from([None, 5.0]))
def test_the_compiled_stop_table_is_the_scenarios_check(v, lo, hi, roll, pitch, rate, fast, slow):
    """The kernel's compiled stop check over the scenario's stop table fires exactly when the scenario's
    check gives a reason, on rows of random altitude, attitude, rates and airspeed."""
    from sim.io.frame import vehicle_schema

    stop = StopConditions(altitude_below=lo, altitude_above=hi, roll_limit=roll, pitch_limit=pitch,
                          rate_limit=rate, speed_above=fast, speed_below=slow)
    row = np.zeros(len(NAMES))
    vals = (v[0], v[1] / 500, v[2] / 1000, v[3] / 400, v[4] / 300, abs(v[5]) / 10)
    for name, val in zip(("alt", "phi", "theta", "p", "r", "airspeed"), vals, strict=True):
        row[NAMES.index(name)] = val
    table = stop.limits(vehicle_schema())
    assert (F.first_crossed(table, row) >= 0) == (stop.check_row(row) is not None)


def test_no_allocation_per_frame():
    """NRT allocation counter: 10 and 400 frames of a ROM flight with the pilot model allocate the same."""
    code = """
import numpy as np
from numba.core.runtime import rtsys
from sim.core import flight as F
from sim.loop import Flight
from sim.scenario import load_scenario, scenarios_dir
fl = Flight(load_scenario(scenarios_dir() / "hover.toml"), rotor="rom", duration=3.0)
k = fl._kernel()
def fly(n):
    a = rtsys.get_allocation_stats().alloc
    k.ctl[F.C_END] = k.ctl[F.C_K] + n
    k.fly()
    return rtsys.get_allocation_stats().alloc - a
fly(2)
print(fly(10), fly(400))
"""
    env = dict(os.environ, NUMBA_NRT_STATS="1", PYTHONPATH=os.getcwd())
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=1800)
    assert out.returncode == 0, out.stderr
    n10, n400 = map(int, out.stdout.split()[-2:])
    assert n10 == n400


def test_kernel_source_in_pure_python_gives_the_compiled_numbers():
    """NUMBA_DISABLE_JIT=1 (coverage sees the kernel source): the same frames as the compiled kernel, to
    rounding (Python's math functions are not all the C library's)."""
    code = """
import sys, numpy as np
from sim.loop import Flight
from sim.scenario import load_scenario, scenarios_dir
res = Flight(load_scenario(scenarios_dir() / "lateral_cyclic_40kn.toml"), rotor="rom", duration=0.1).run()
np.save(sys.argv[1], res.data)
"""
    path = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"flight_nojit_{os.getpid()}.npy")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=os.getcwd())
    run = subprocess.run([sys.executable, "-c", code, path], capture_output=True, text=True, env=env,
                         timeout=1800)
    assert run.returncode == 0, run.stderr
    slow = np.load(path)
    os.unlink(path)
    sc = load_scenario(scenarios_dir() / "lateral_cyclic_40kn.toml")
    fast = Flight(sc, rotor="rom", duration=0.1).run()
    keep = [i for i, n in enumerate(fast.schema.names) if n != "frame_wall"]
    np.testing.assert_allclose(slow[:, keep], fast.data[:, keep], rtol=1e-9, atol=1e-9)


def _twin_rotor_flight(swap: bool):
    """The Bo-105 hover with its main rotor entered twice, side by side at y = -+1.5 m from the hub, turning
    opposite ways, each on its own three actuator channels (the same mixing), no tail rotor, pilot model
    off, both rotors at the trim pitches (twice the thrust: it climbs), 1 s; ``swap``: the right rotor
    first in the list."""
    from sim.controls import ActuatorChannels, inceptor_mixing
    from sim.rotor.kernel import RotorSpec
    from sim.rotor.rom import RomRotor

    sc = load_scenario(scenarios_dir() / "hover.toml")
    fl = Flight(sc, rotor="rom", duration=1.0, trace_rotors=True)
    fl.autopilot = None
    g0, G = inceptor_mixing()
    cp, idx = fl.cp, [0, 1, 2]
    names = ("theta0", "theta1s", "theta1c", "right_theta0", "right_theta1s", "right_theta1c")
    channels = ActuatorChannels(names, np.r_[cp.lo[idx], cp.lo[idx]], np.r_[cp.hi[idx], cp.hi[idx]],
                                np.r_[cp.rate[idx], cp.rate[idx]], np.r_[g0[idx], g0[idx]],
                                np.r_[G[idx], G[idx]])
    th = np.asarray(fl.trim.controls[:3], float)
    r_hub, Sm, om = np.array(fl.ap.r_hub), np.array(fl.ap.body_to_shaft), float(fl.cfg.main_rotor.omega)
    left = RotorSpec("left rotor", fl.rotor, r_hub - [0.0, 1.5, 0.0], Sm, 1, (0, 1, 2), om)
    right = RotorSpec("right rotor", RomRotor(), r_hub + [0.0, 1.5, 0.0], Sm, -1, (3, 4, 5), om)
    fl.set_rotors([right, left] if swap else [left, right], channels, pitch=np.r_[th, th])
    return fl.run()


def test_a_twin_rotor_aircraft_flies_two_rotor_entries():
    """The interface for any number of rotors, flown (module docstring of sim.core.rotors): the record has
    both rotors' loads, states and pitches, each rotor its own trace; the order of the list changes
    nothing but which rotor the record calls the first (its loads are ``hub_*``, the other's
    ``<name>_hub_*``): the airframe holds their sum either way, bit for bit."""
    a = _twin_rotor_flight(swap=False)
    b = _twin_rotor_flight(swap=True)
    assert a.summary["status"] == b.summary["status"] == "completed"
    na, nb = a.schema.names, b.schema.names
    for ch in ("right_rotor_hub_X", "right_rotor_hub_N", "right_theta0", "right_rotor_rom_mu",
               "right_rotor_rom_r0"):
        assert ch in na
    assert "left_rotor_hub_X" in nb and "left_rotor_rom_r0" in nb
    da, db = a.data, b.data
    assert np.array_equal(da[:, na.index("right_theta0")], da[:, na.index("theta0")])
    for ch in ("x_n", "z_d", "u", "v", "w", "p", "q", "r", "q0", "q1", "q2", "q3", "theta0", "right_theta1c"):
        assert np.array_equal(da[:, na.index(ch)], db[:, nb.index(ch)]), ch
    for c in "XYZLMN":  # from row 1 (row 0 has the trim's loads for the first rotor, none for the other)
        assert np.array_equal(da[1:, na.index(f"hub_{c}")], db[1:, nb.index(f"left_rotor_hub_{c}")])
        assert np.array_equal(da[1:, na.index(f"right_rotor_hub_{c}")], db[1:, nb.index(f"hub_{c}")])
    assert np.array_equal(a.trace["left rotor"], b.trace["left rotor"])
    assert np.array_equal(a.trace["right rotor"], b.trace["right rotor"])
    # the mirrored rotor: nearly the same thrust, side force and yaw moment of the other sign
    zl, zr = da[1:, na.index("hub_Z")], da[1:, na.index("right_rotor_hub_Z")]
    assert np.all(np.abs(zl - zr) < 0.02 * np.abs(zl))
    nl, nr = da[1:, na.index("hub_N")], da[1:, na.index("right_rotor_hub_N")]
    assert np.all(np.sign(nl) == -np.sign(nr))
    assert da[-1, na.index("alt")] > da[0, na.index("alt")] + 1.0  # twice the thrust: it climbs
