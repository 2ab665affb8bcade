"""The one TOML validation helper (sim.config.toml_tables) and every loader using it: an unknown key is
named with the closest valid key, before any missing key, and every message starts with the file and the
key path."""

import difflib
import math
import re
import tomllib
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

ROOT = Path(__file__).resolve().parents[3]
KEYS = st.from_regex(r"[a-z][a-z0-9_]{2,14}", fullmatch=True)


def _ratio(a, b):
    """difflib's ratio both ways (what closest_key ranks by), computed here on its own."""
    return max(difflib.SequenceMatcher(None, a, b).ratio(), difflib.SequenceMatcher(None, b, a).ratio())


def _check_names_a_valid_key(problem: str, typo: str, meant: str, valid=None):
    """The message part after the key path names valid keys: the one meant or one at least as close
    (difflib), the same quantity in its unit, or, for a key too short to match, the list with the one
    meant."""
    if problem.startswith("unknown key; did you mean "):
        near = problem[len("unknown key; did you mean "):-1]
        assert _ratio(typo, near) >= _ratio(typo, meant) - 1e-12, problem
        assert valid is None or near in valid
    elif problem.startswith("wrong unit: this quantity is given as "):
        named = re.findall(r"'([^']+)'", problem)
        assert named and (valid is None or set(named) <= set(valid)), problem
    else:
        m = re.fullmatch(r"unknown key \(allowed here: (.*)\)", problem)
        assert m and meant in m.group(1).split(", "), problem
        assert _ratio(typo, meant) < 0.6  # difflib's cutoff: too different to be offered


def _one_edit(key: str, data) -> str:
    """``key`` with one character deleted, inserted ('q') or two neighbours swapped."""
    i = data.draw(st.integers(0, len(key) - 1))
    edit = data.draw(st.sampled_from(("delete", "insert", "swap")))
    if edit == "delete":
        return key[:i] + key[i + 1 :]
    if edit == "insert":
        return key[:i] + "q" + key[i:]
    j = min(i + 1, len(key) - 1)
    return key[:i] + key[j] + key[i] + key[j + 1 :] if j > i else key[:-2] + key[-1] + key[-2]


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


# --------------------------------------------------------------------------------------------------
# every loader: the regression of "duraton_s = 30.0" reported as "duration_s: missing key"
# --------------------------------------------------------------------------------------------------
def _scenario(text, path):
    from sim.scenario import parse_scenario

    parse_scenario(tomllib.loads(text), path)


def _aircraft(text, path):
    from sim.config.aircraft import load_aircraft

    path.write_text(text)
    load_aircraft(path)


def _build_config(text, path):
    from tools.buildplan import build_config_from_raw

    build_config_from_raw(tomllib.loads(text), path)


def _rotor_run(text, path):
    from sim.commands.rotor_run import load_scenario

    path.write_text(text)
    load_scenario(path)


def _design_study(text, path):
    from tools.design_study import load_study

    path.write_text(text)
    load_study(path)


LOADERS = {
    "scenario": (_scenario, ROOT / "scenarios" / "hover.toml", ("duration_s = 30.0", "duraton_s = 30.0"),
                 "duraton_s: unknown key; did you mean duration_s?"),
    "aircraft": (_aircraft, ROOT / "sim" / "config" / "bo105.toml", ("radius_m = 4.91", "radus_m = 4.91"),
                 "main_rotor.radus_m: unknown key; did you mean radius_m?"),
    "build config": (_build_config, ROOT / "rotor_db" / "data" / "bo105_ci.toml", ("mu_z = [", "mu_zz = ["),
                     "plan.mu_zz: unknown key; did you mean mu_z?"),
    "rotor-run": (_rotor_run, ROOT / "scenarios" / "rotor" / "hover_collective_step.toml",
                  ("duration_s = 1.0", "duraton_s = 1.0"),
                  "run.duraton_s: unknown key; did you mean duration_s?"),
    "design study": (_design_study, ROOT / "scenarios" / "design" / "bo105_vibration.toml",
                     ("max_stages = 4", "max_stage = 4"),
                     "study.max_stage: unknown key; did you mean max_stages?"),
}


@pytest.mark.parametrize("loader", list(LOADERS))
def test_a_misspelt_required_key_is_named_as_unknown_with_the_one_meant(loader, tmp_path):
    load, src, (old, new), message = LOADERS[loader]
    text = src.read_text()
    assert old in text
    path = tmp_path / src.name
    with pytest.raises(ValueError) as e:
        load(text.replace(old, new, 1), path)
    assert str(e.value) == f"{path}: {message}", str(e.value)


def _keys_of(doc, prefix=""):
    """(dotted path, container, key) of every key of a TOML document."""
    for k, v in doc.items():
        yield (f"{prefix}.{k}" if prefix else k), doc, k
        if isinstance(v, dict):
            yield from _keys_of(v, f"{prefix}.{k}" if prefix else k)
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):
                yield from _keys_of(x, f"{prefix}.{k}[{i}]" if prefix else f"{k}[{i}]")


def _shipped(loader):
    load, src, _, _ = LOADERS[loader]
    doc = tomllib.loads(src.read_text())
    return load, src, doc, len(list(_keys_of(doc)))


def _dump(doc) -> str:
    """A TOML text of a document of tables, arrays of tables and plain values (what the shipped files use)."""
    import json

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return json.dumps(v)

    out = []

    def emit(d, name):
        plain = {k: v for k, v in d.items() if not isinstance(v, dict)
                 and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
        out.extend(f"{json.dumps(k)} = {val(v)}" for k, v in plain.items())
        for k, v in d.items():
            sub = f"{name}.{json.dumps(k)}" if name else json.dumps(k)
            if isinstance(v, dict):
                out.append(f"[{sub}]")
                emit(v, sub)
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for x in v:
                    out.append(f"[[{sub}]]")
                    emit(x, sub)

    emit(doc, "")
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("loader", list(LOADERS))
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_any_misspelt_key_of_a_shipped_file_is_named_with_a_valid_key(loader, data, tmp_path_factory):
    """Misspell any key of the shipped file: the error names the misspelt key (its whole path) and a
    valid key at least as close as the one meant, whatever other keys the file lacks because of it."""
    load, src, doc, n = _shipped(loader)
    where, table, key = list(_keys_of(doc))[data.draw(st.integers(0, n - 1))]
    typo = _one_edit(key, data)
    assume(typo and typo not in table and not typo.startswith(("min", "max")))
    table[typo] = table.pop(key)
    path = tmp_path_factory.mktemp("t") / src.name
    with pytest.raises(ValueError) as e:
        load(_dump(doc), path)
    msg = str(e.value)
    head = f"{path}: {where[: len(where) - len(key)] + typo}: "
    assert msg.startswith(head), msg
    _check_names_a_valid_key(msg[len(head):], typo, key)
