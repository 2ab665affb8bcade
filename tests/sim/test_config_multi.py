"""Aircraft with any number of main rotors (the [[main_rotors]] layout, sim/config/side_by_side.toml):
loaded in SI, every rotor with its design, placement and sense, the mixing as data; bad values refused
naming the file, the key and the value."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from sim.config.aircraft import (
    ConfigError,
    aircraft_path,
    load_aircraft,
    shipped_aircraft,
)

UAV = shipped_aircraft()["side_by_side"]


def test_side_by_side_loads_from_appendix_a():
    c = load_aircraft("side_by_side")
    assert c.name == "side-by-side UAV"
    assert c.vehicle.mass == 20.62 and c.vehicle.ixz == -0.052 and c.vehicle.iyz == -0.001
    assert c.rotor_names == ("left", "right")
    left, right = c.rotors
    np.testing.assert_array_equal(left.position, [0.0, -0.645, 0.066])
    np.testing.assert_array_equal(right.position, [0.0, 0.645, 0.066])
    assert (left.sense, right.sense) == (-1, 1)
    assert left.main_rotor == right.main_rotor and left.hinges == right.hinges
    mr = c.main_rotor
    assert (mr.blades, mr.radius, mr.chord) == (3, 0.505, 0.051)
    assert mr.solidity == pytest.approx(0.0964, abs=5e-5)
    assert mr.omega * 60 / (2 * math.pi) == pytest.approx(2400.0, rel=1e-5)
    h = c.hinges
    assert (h.flap_hinge_offset, h.lag_hinge_offset, h.flap_spring, h.lag_damper, h.outboard) == (
        0.0075, 0.075, 162.0, 5.0, "rigid")
    # the blade's mass and centre of gravity of Appendix A
    r = np.linspace(h.flap_hinge_offset, mr.radius, 20001)
    m = np.interp(r / mr.radius, c.blade.stations, c.blade.mass_per_length)
    assert np.trapezoid(m, r) == pytest.approx(0.1613, rel=2e-4)
    assert np.trapezoid(m * r, r) / np.trapezoid(m, r) == pytest.approx(0.224, rel=2e-4)
    assert c.tail_rotor is None and c.tailplane is None and c.fin is None
    assert c.blade_root == pytest.approx(0.0075 / 0.505)
    assert c.for_rotor(1).main_rotor == mr
    assert left.body_to_shaft.shape == (3, 3)
    # one database for both rotors (mirrored for the clockwise one), shipped in rotor_db/data/
    db = c.rotors[0].placement.database
    assert db == c.rotors[1].placement.database and re.search(r"rotor_db/data/side_by_side_\w+\.npz$", db)
    assert Path(db).is_file()


def test_mixing_is_the_side_by_side_scheme():
    """Right stick: differential collective rolling right; forward stick: both discs forward; right pedal:
    the left disc forward and the right one aft (nose right); collective: both."""
    c = load_aircraft("side_by_side")
    mx = c.mixing
    M = mx.matrix_array
    row = mx.row
    lat, lon, col, ped = range(4)
    assert M[row("left.theta0"), lat] > 0 > M[row("right.theta0"), lat]
    for side, sign in (("left", -1.0), ("right", 1.0)):  # the phased cyclic: theta1s and theta1c together
        s, c = M[row(f"{side}.theta1s")], M[row(f"{side}.theta1c")]
        assert s[lon] < 0 < c[lon]
        assert sign * s[ped] > 0 > sign * c[ped]
        assert s[lat] == c[lat] == 0.0
    assert M[row("left.theta0"), col] == M[row("right.theta0"), col] > 0


def test_bo105_mixing_is_its_end_stop_mapping():
    """The single-rotor layout without [mixing]: each inceptor moves one pitch linearly between its end
    stops, as the actuator kernel does."""
    from sim.controls import command_pitch, control_params

    c = load_aircraft()
    cp = control_params(c)
    rng = np.random.default_rng(1)
    for _ in range(20):
        inc = np.r_[rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0, 1), rng.uniform(-1, 1)]
        mixed = c.mixing.offset_array + c.mixing.matrix_array @ inc
        np.testing.assert_allclose(mixed, command_pitch(cp, *inc), atol=1e-15)


def test_names_and_files():
    assert set(shipped_aircraft()) >= {"bo105", "side_by_side"}
    assert aircraft_path("bo105").name == "bo105.toml"
    assert load_aircraft(UAV).name == load_aircraft("side_by_side").name
    with pytest.raises(ConfigError, match="unknown aircraft 'b0105'.*bo105"):
        load_aircraft("b0105")


def _variant(tmp_path, regex, repl, count=1):
    text = UAV.read_text()
    new, n = re.subn(regex, repl, text, count=count, flags=re.M)
    assert n >= 1, regex
    p = tmp_path / "uav.toml"
    p.write_text(new)
    return p


@pytest.mark.parametrize("regex, repl, key, value", [
    (r"^mass_kg = 20.62$", "mass_kg = -20.62", "vehicle.mass_kg", "-20.62"),
    (r"^blades = 3$", "blades = 0", "designs.uav_rotor.main_rotor.blades", "0"),
    (r"^flap_spring_N_m_per_rad = 162.0\nlag", "flap_spring_N_m_per_rad = -162.0\nlag",
     "designs.uav_rotor.hinges.flap_spring_N_m_per_rad", "-162"),
    (r"^rotation = \"clockwise\"$", 'rotation = "widdershins"', "main_rotors[0]", "widdershins"),
    (r"^position_m = \[0.0, -0.645, 0.066\]$", "position_m = [0.0, -0.645]", "main_rotors[0].position_m",
     "[0.0, -0.645]"),
    (r"^    \[0.0, 7.305, 0.0, -3.653\],      # right.theta1c\n", "", "mixing.matrix_deg", "wrong shape"),
    (r"^    \[3.0, 0.0, 20.0, 0.0\],", "    [3.0, 0.0, 20.0],", "mixing.matrix_deg", "[3.0, 0.0, 20.0]"),
    (r"^offset_deg = .*$", "offset_deg = [-4.0, 0.0]", "mixing.offset_deg", "[-4.0, 0.0]"),
    (r"\"right.theta1c\"\]", '"right.theta1c", "tail.theta0"]', "mixing.pitches", "tail.theta0"),
    (r"^design = \"uav_rotor\"$", 'design = "uav_rotr"', "main_rotors[0].design", "uav_rotr"),
    (r"^outboard = \"rigid\"", 'outboard = "elastic"', "hinges.outboard", "flap_stiffness_nd"),
    (r"^lag_hinge_offset_m = 0.075$", "lag_hinge_offset_m = 0.3",
     "designs.uav_rotor.hinges.lag_hinge_offset_m", "0.3"),
    (r"^ixz_kg_m2 = -0.052$", "ixz_kg_m2 = -5.0", "vehicle", "not positive definite"),
    (r"^mass_kg = 20.62$", "mass_kg = 20.62\nhub_above_cg_m = 0.1", "vehicle.hub_above_cg_m", "position_m"),
])
def test_bad_values_name_file_key_and_value(tmp_path, regex, repl, key, value):
    p = _variant(tmp_path, regex, repl)
    with pytest.raises(ConfigError) as e:
        load_aircraft(p)
    msg = str(e.value)
    assert str(p) in msg and key in msg and value in msg, msg


def test_database_path_is_relative_to_the_aircraft_file(tmp_path):
    p = _variant(tmp_path, r'^database = "../../rotor_db/data/side_by_side_\w+\.npz"$',
                 'database = "db/x.npz"', count=2)
    c = load_aircraft(p)
    assert c.rotors[0].placement.database == str((tmp_path / "db" / "x.npz").resolve())
