"""The keys added by the airframe task: present in the Bo-105 file, optional (defaults), validated."""

import math
import re

import pytest

from sim.config.aircraft import ConfigError, default_aircraft_path, load_aircraft


def _variant(tmp_path, regex, repl):
    text = default_aircraft_path().read_text()
    new, n = re.subn(regex, repl, text, flags=re.M)
    assert n >= 1, regex
    p = tmp_path / "ac.toml"
    p.write_text(new)
    return p


def test_added_keys_in_bo105():
    c = load_aircraft()
    assert [math.degrees(v) for v in c.tail_rotor.collective_range] == pytest.approx([-8.0, 20.0])
    assert math.degrees(c.tail_rotor.collective_rate) == pytest.approx(60.0)
    assert math.degrees(c.main_rotor.control_range.actuator_rate) == pytest.approx(60.0)
    assert c.tailplane.profile_drag == 0.01 and c.fin.profile_drag == 0.01


def test_added_keys_are_optional(tmp_path):
    keys = r"^(collective_range_deg|collective_rate_deg_s|actuator_rate_deg_s|profile_drag = 0.01).*$"
    p = _variant(tmp_path, keys, "")
    c = load_aircraft(p)
    assert [math.degrees(v) for v in c.tail_rotor.collective_range] == pytest.approx([-8.0, 20.0])
    assert c.fin.profile_drag == 0.01


@pytest.mark.parametrize("regex, repl, key", [
    (r"^collective_range_deg = .*$", "collective_range_deg = [20.0, -8.0]", "collective_range_deg"),
    (r"^collective_rate_deg_s = .*$", "collective_rate_deg_s = 0.0", "tail_rotor.collective_rate_deg_s"),
    (r"^actuator_rate_deg_s = .*$", "actuator_rate_deg_s = -1.0", "control_range.actuator_rate_deg_s"),
])
def test_bad_added_keys_name_the_key(tmp_path, regex, repl, key):
    with pytest.raises(ConfigError, match=re.escape(key)):
        load_aircraft(_variant(tmp_path, regex, repl))
