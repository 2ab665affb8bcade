"""The aircraft configuration loads, and bad values fail naming the file and the key."""

import math
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import ConfigError, default_aircraft_path, load_aircraft


def test_default_bo105_loads_in_si():
    c = load_aircraft()
    assert c.name == "Bo-105"
    assert c.main_rotor.blades == 4
    assert c.main_rotor.radius == pytest.approx(4.91)
    assert c.main_rotor.twist == pytest.approx(math.radians(-8.0))
    assert c.main_rotor.solidity == pytest.approx(0.070, abs=5e-4)
    assert c.vehicle.shaft_tilt_forward == pytest.approx(math.radians(3.0))
    lo, hi = c.main_rotor.control_range.collective
    assert (math.degrees(lo), math.degrees(hi)) == pytest.approx((-2.0, 16.0))
    assert c.blade.is_uniform


def _write(tmp_path, text):
    p = tmp_path / "ac.toml"
    p.write_text(text)
    return p


def _mutate(key_line_regex: str, replacement: str) -> str:
    text = default_aircraft_path().read_text()
    new, n = re.subn(key_line_regex, replacement, text, count=1, flags=re.M)
    assert n == 1, key_line_regex
    return new


@pytest.mark.parametrize(
    "regex, repl, key",
    [
        (r"^flap_stiffness_nd = .*$", "flap_stiffness_nd = -0.0108", "blade.flap_stiffness_nd"),
        (r"^radius_m = 4.91$", "radius_m = 0.0", "main_rotor.radius_m"),
        (r"^radius_m = 4.91$", "radius_m = nan", "main_rotor.radius_m"),
        (r"^collective_deg = .*$", "collective_deg = [-2.0, 60.0]",
         "main_rotor.control_range.collective_deg"),
        (r"^chord_m = 0.27$", 'chord_m = "wide"', "main_rotor.chord_m"),
        (r"^blades = 4$", "blades = 4.5", "main_rotor.blades"),
        (r"^mass_kg = 2200.0$", "", "vehicle.mass_kg"),
        (r"^mass_kg = 2200.0$", "mass_kg = 2200.0\nmass_lb = 4850.0", "vehicle"),
    ],
)
def test_bad_values_name_file_and_key(tmp_path, regex, repl, key):
    p = _write(tmp_path, _mutate(regex, repl))
    with pytest.raises(ConfigError) as e:
        load_aircraft(p)
    msg = str(e.value)
    assert str(p) in msg
    assert key in msg


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_aircraft(tmp_path / "nope.toml")
    p = _write(tmp_path, "schema_version = 1\nname = [")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_aircraft(p)


@settings(max_examples=30, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_any_mass_is_accepted_only_if_positive_and_finite(tmp_path_factory, mass):
    p = tmp_path_factory.mktemp("m") / "ac.toml"
    p.write_text(_mutate(r"^mass_kg = 2200.0$", f"mass_kg = {mass!r}"))  # repr: inf, nan are TOML
    if math.isfinite(mass) and mass > 0:
        assert load_aircraft(p).vehicle.mass == mass
    else:
        with pytest.raises(ConfigError, match="vehicle.mass_kg"):
            load_aircraft(p)
