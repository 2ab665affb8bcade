"""The one TOML validation helper (sim.config.toml_tables): an unknown key is named with the closest
valid key, before any missing key, and every message starts with the file and the key path (every loader
using it: tests/sim/config/test_loaders.py)."""

import math
import re
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from sim.config.toml_tables import (
    ConfigError,
    Table,
    check_keys,
    closest_key,
    key_problem,
    read_toml,
    unit_base,
)
from tests.sim.config.key_checks import check_names_a_valid_key as _check_names_a_valid_key
from tests.sim.config.key_checks import one_edit as _one_edit

ROOT = Path(__file__).resolve().parents[3]
KEYS = st.from_regex(r"[a-z][a-z0-9_]{2,14}", fullmatch=True)


def _typo_of_one(valid, data) -> tuple[str, str]:
    """(a valid key, a one-edit typo of it that is not valid)."""
    meant = data.draw(st.sampled_from(sorted(valid)))
    typo = _one_edit(meant, data)
    assume(typo and typo not in valid)
    return meant, typo


# --------------------------------------------------------------------------------------------------
# the key matching
# --------------------------------------------------------------------------------------------------
def test_messages_of_the_kinds_of_unknown_key():
    valid = ("duration_s", "dt_s", "speed_kn", "amplitude", "name")
    assert key_problem("duraton_s", valid) == "unknown key; did you mean duration_s?"
    assert key_problem("speed_kt", valid) == "wrong unit: this quantity is given as 'speed_kn'"
    assert key_problem("speed", valid) == "wrong unit: this quantity is given as 'speed_kn'"
    assert key_problem("amplitude_deg", valid) == (
        "wrong unit: this quantity is given as 'amplitude' (no unit suffix)")
    assert key_problem("wobble", valid) == (
        "unknown key (allowed here: amplitude, dt_s, duration_s, name, speed_kn)")
    # the longest quantity name wins: a ramp time is not a speed
    assert key_problem("speed_ramp_ms", ("speed_kn", "speed_ramp_s")) == (
        "wrong unit: this quantity is given as 'speed_ramp_s'")
    assert key_problem("frequency_rpm", ("frequency_rad_s", "frequency_hz")) == (
        "wrong unit: this quantity is given as 'frequency_hz' or 'frequency_rad_s'")
    assert unit_base("turn_rate_deg_s") == "turn_rate" and unit_base("stations_r_over_R") == "stations"
    assert unit_base("name") is None and unit_base("_s") is None


@settings(max_examples=300, deadline=None)
@given(st.sets(KEYS, min_size=1, max_size=12), st.data())
def test_a_one_edit_typo_is_named_with_a_closest_valid_key(valid, data):
    meant, typo = _typo_of_one(valid, data)
    with pytest.raises(ConfigError) as e:
        check_keys({typo: 1.0}, valid, path="f.toml", prefix="tab")
    msg = str(e.value)
    assert msg.startswith(f"f.toml: tab.{typo}: "), msg
    _check_names_a_valid_key(msg[len(f"f.toml: tab.{typo}: "):], typo, meant, valid)
    if "did you mean" in msg:
        assert msg.endswith(f"did you mean {closest_key(typo, valid)}?")


@settings(max_examples=200, deadline=None)
@given(st.sets(KEYS, min_size=2, max_size=12), st.data())
def test_unknown_keys_are_reported_before_missing_ones(valid, data):
    """The typo of a required key is reported as an unknown key, not as the missing key it meant."""
    meant, typo = _typo_of_one(valid, data)
    others = {k: 1 for k in sorted(valid - {meant})[: data.draw(st.integers(0, len(valid) - 1))]}
    table = {**others, typo: 2}
    with pytest.raises(ConfigError) as e:
        Table(table, "f.toml", "x").check_keys(valid, required=sorted(valid))
    assert str(e.value).startswith(f"f.toml: x.{typo}: "), str(e.value)
    assert "missing" not in str(e.value)


def test_missing_keys_are_named_once_the_keys_are_valid():
    with pytest.raises(ConfigError, match=r"^f.toml: x.b: missing key$"):
        Table({"a": 1}, "f.toml", "x").check_keys(("a", "b"), required=("a", "b"))


@settings(max_examples=200, deadline=None)
@given(
    st.one_of(st.text(max_size=4), st.booleans(), st.lists(st.integers(), max_size=2),
              st.sampled_from([math.nan, math.inf, -1.0, 1e9]),
              st.dictionaries(KEYS, st.integers(), max_size=1)),
    st.sampled_from(["number", "integer", "numbers", "string", "boolean"]),
)
def test_every_value_error_names_file_and_key_path(value, getter):
    tb = Table({"v_deg": value, "n": value, "s": value, "b": value}, "dir/f.toml", "inputs[3]")
    calls = {
        "number": (lambda: tb.number("v", "deg", ge=-10.0, le=10.0), "v_deg"),
        "integer": (lambda: tb.number("n", "", integer=True, ge=0), "n"),
        "numbers": (lambda: tb.numbers("v", "deg", length=2, ge=-10.0, le=10.0), "v_deg"),
        "string": (lambda: tb.string("s", choices=("a", "b")), "s"),
        "boolean": (lambda: tb.boolean("b"), "b"),
    }
    call, key = calls[getter]
    try:
        call()
    except ConfigError as e:
        assert str(e).startswith(f"dir/f.toml: inputs[3].{key}"), str(e)


def test_numbers_are_returned_in_si():
    tb = Table({"speed_kn": 10.0, "pitch_deg": [90.0, -45.0], "n": 3, "f_hz": 1.0}, "f.toml")
    assert tb.number("speed", "kn") == pytest.approx(10.0 * 1852.0 / 3600.0)
    assert tb.numbers("pitch", "deg") == pytest.approx((math.pi / 2, -math.pi / 4))
    assert tb.number("n", "", integer=True) == 3 and isinstance(tb.number("n", "", integer=True), int)
    assert tb.number("f", "hz") == pytest.approx(2 * math.pi)
    assert tb.number("absent", "s", 7.0) == 7.0
    tb.finish()


def test_finish_rejects_a_key_of_another_variant():
    tb = Table({"kind": "sine", "pulse_s": 1.0}, "f.toml", "inputs[0]")
    tb.check_keys(("kind", "pulse_s", "frequency_hz"))
    tb.string("kind")
    tb.number("frequency", "hz", 1.0)
    with pytest.raises(ConfigError, match=r"^f.toml: inputs\[0\].pulse_s: not used here"):
        tb.finish()


def test_read_toml_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.toml: campaign file not found"):
        read_toml(tmp_path / "nope.toml", "campaign file")
    with pytest.raises(ConfigError, match="nope.toml: campaign file not found"):
        read_toml(tmp_path / "nope.toml", "campaign file", missing=ConfigError)
    bad = tmp_path / "bad.toml"
    bad.write_text("a = = 1\n")
    with pytest.raises(ConfigError, match=re.escape(f"{bad}: not valid TOML")):
        read_toml(bad)
    bad.write_bytes(b"a = '\xff'\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        read_toml(bad)
