"""Scenario files: the shipped ones parse and say what they fly; bad input fails naming file and key."""

import copy
import dataclasses
import math
import re
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.conventions import DEG, FPM, KT
from sim.io.record import Recording
from sim.pilot import Multistep, ScheduledInput, Sine, Sweep, Table
from sim.scenario import (
    Expectation,
    ScenarioError,
    StopConditions,
    load_scenario,
    parse_scenario,
    shipped_scenarios,
)

REQUIRED = {
    "hover",
    "lateral_cyclic_40kn",
    "decelerated_descent",
    "3211_longitudinal",
    "accel_decel",
    "pedal_turn",
}


def base_doc():
    return {
        "description": "test",
        "duration_s": 10.0,
        "initial": {"speed_kn": 40.0, "altitude_m": 100.0},
        "inputs": [
            {"channel": "stick_lon", "kind": "doublet", "amplitude": 0.1, "pulse_s": 1.0, "start_s": 1.0},
            {"channel": "theta1c", "kind": "sine", "amplitude_deg": 1.0, "frequency_rad_s": 1.0},
            {"channel": "pedal", "kind": "step", "amplitude": 0.05, "start_s": 2.0},
        ],
        "pilot": {
            "phases": [
                {"start_s": 0.0, "hold": ["speed", "altitude"]},
                {"start_s": 5.0, "climb_fpm": -500.0, "climb_rate_ramp_s": 2.0},
            ]
        },
        "stop": {"altitude_below_m": 10.0},
        "outputs": {"formats": ["npz"], "decimation": 2},
        "expect": [
            {"description": "d", "channel": "alt", "kind": "change", "window_s": [0.0, 10.0], "max_m": 0.0}
        ],
    }


def parse(doc, path="scenarios/x.toml"):
    return parse_scenario(doc, path)


def error_of(doc, path="scenarios/x.toml") -> str:
    with pytest.raises(ScenarioError) as e:
        parse(doc, path)
    return str(e.value)


# ------------------------------------------------------------------------------------------------
# the shipped scenarios
# ------------------------------------------------------------------------------------------------
def test_every_required_scenario_is_shipped():
    names = {p.stem for p in shipped_scenarios()}
    assert REQUIRED <= names


@pytest.mark.parametrize("path", shipped_scenarios(), ids=lambda p: p.stem)
def test_shipped_scenario_parses_and_documents_itself(path):
    s = load_scenario(path)
    assert s.name == path.stem
    assert len(s.description) > 80 and s.expected
    assert s.expect, "each shipped scenario states machine-checkable expectations"
    assert s.aircraft.is_file() and s.aircraft.name == "bo105.toml"
    assert s.rotor is None and load_scenario(path, default_rotor="rom").rotor == "rom"
    assert s.dt == 0.005
    for e in s.expect:
        assert e.window[1] <= s.duration
    plan = s.input_plan()
    assert plan.inceptors.shape == (len(s.frame_times()), 4)


def test_lateral_cyclic_scenario_is_seed_000s_manoeuvre():
    s = load_scenario([p for p in shipped_scenarios() if p.stem == "lateral_cyclic_40kn"][0])
    assert s.initial.speed == pytest.approx(40 * KT) and s.initial.climb_rate == 0.0
    (inp,) = s.inputs
    assert inp.channel == "theta1c" and isinstance(inp.schedule, Sine)
    assert inp.schedule.amplitude == pytest.approx(DEG) and inp.schedule.omega == 1.0
    assert s.pilot.phases[0].open_loop == ("stick_lat",)
    plan = s.input_plan()
    t = s.frame_times()
    sel = (t >= 2.0) & (t < 32.0)
    assert np.allclose(plan.pitches[sel, 2], DEG * np.sin(t[sel] - 2.0))


def test_decelerated_descent_phases():
    s = load_scenario([p for p in shipped_scenarios() if p.stem == "decelerated_descent"][0])
    ph = s.pilot.phases
    assert [p.start for p in ph] == [0.0, 10.0, 35.0]
    assert s.initial.speed == pytest.approx(80 * KT)
    assert ph[1].target("climb_rate").value == pytest.approx(-800 * FPM)
    assert ph[1].target("speed").value is None  # speed held at the value of phase entry (80 kn)
    assert ph[2].target("speed").value == pytest.approx(25 * KT) and ph[2].target("speed").ramp == 30.0
    assert ph[2].target("climb_rate").value == pytest.approx(-500 * FPM)


def test_3211_scenario_timing():
    s = load_scenario([p for p in shipped_scenarios() if p.stem == "3211_longitudinal"][0])
    (inp,) = s.inputs
    assert isinstance(inp.schedule, Multistep)
    assert np.allclose(inp.schedule.edges, [2.0, 3.5, 4.5, 5.0, 5.5])


# ------------------------------------------------------------------------------------------------
# conversions and structure
# ------------------------------------------------------------------------------------------------
def test_units_are_converted_to_si():
    doc = base_doc()
    doc["initial"].update(climb_fpm=500.0, heading_deg=90.0, turn_rate_deg_s=3.0, sideslip_deg=-2.0)
    doc["environment"] = {"wind_speed_kn": 10.0, "wind_from_deg": 0.0}
    s = parse(doc)
    ic = s.initial
    assert ic.speed == pytest.approx(40 * KT) and ic.climb_rate == pytest.approx(500 * FPM)
    assert ic.heading == pytest.approx(math.pi / 2) and ic.turn_rate == pytest.approx(3 * DEG)
    assert ic.sideslip == pytest.approx(-2 * DEG) and ic.altitude == 100.0
    assert s.wind_ned == pytest.approx((-10 * KT, 0.0, 0.0))  # a north wind blows towards the south
    assert s.inputs[1].schedule.amplitude == pytest.approx(DEG)
    assert s.outputs.formats == ("npz",) and s.outputs.decimation == 2
    assert s.stop.altitude_below == 10.0
    assert s.expect[0].hi == 0.0 and s.expect[0].lo is None


def test_hz_and_cycles_and_sweep_and_table_and_file(tmp_path):
    from sim.io.record import write_csv

    t = np.linspace(0, 4, 41)
    write_csv(tmp_path / "rec.csv", ["t", "theta1s"], ["s", "deg"], np.column_stack([t, 0.5 * t]))
    doc = base_doc()
    doc["inputs"] = [
        {"channel": "theta1c", "kind": "sine", "amplitude_deg": 1.0, "frequency_hz": 0.5, "cycles": 2},
        {
            "channel": "stick_lat",
            "kind": "sweep",
            "amplitude": 0.05,
            "frequency_start_rad_s": 0.5,
            "frequency_end_hz": 2.0,
            "duration_s": 8.0,
            "fade_s": 1.0,
            "law": "linear",
        },
        {"channel": "collective", "kind": "table", "times_s": [0.0, 1.0, 2.0], "values": [0.0, 0.1, 0.0]},
        {
            "channel": "theta1s",
            "kind": "file",
            "file": "rec.csv",
            "column": "theta1s",
            "unit": "deg",
            "start_s": 1.0,
        },
        {
            "channel": "stick_lon",
            "kind": "multistep",
            "amplitude": 0.1,
            "pulse_s": 0.5,
            "widths": [2, 1, 1],
            "levels": [1, -1, 0.5],
        },
    ]
    s = parse(doc, tmp_path / "x.toml")
    sine, sweep, table, rec, ms = (i.schedule for i in s.inputs)
    assert sine.omega == pytest.approx(math.pi) and sine.duration == pytest.approx(4.0)
    assert (
        isinstance(sweep, Sweep) and sweep.omega_end == pytest.approx(4 * math.pi) and sweep.law == "linear"
    )
    assert isinstance(table, Table) and table.value(0.5) == pytest.approx(0.05)
    assert rec.value(3.0) == pytest.approx(DEG * 0.5 * 2.0)  # file time 2 s shifted by start 1 s
    assert np.allclose(ms.edges, [0, 1.0, 1.5, 2.0])


def test_relative_aircraft_path_and_rotor(tmp_path):
    from sim.config.aircraft import default_aircraft_path

    (tmp_path / "ac.toml").write_text(default_aircraft_path().read_text())
    doc = base_doc()
    doc["aircraft"] = "ac.toml"
    doc["rotor"] = "rom"
    s = parse(doc, tmp_path / "x.toml")
    assert s.aircraft == tmp_path / "ac.toml" and s.rotor == "rom"
    doc["aircraft"] = "missing.toml"
    assert "aircraft: aircraft file" in error_of(doc, tmp_path / "x.toml")


def test_no_pilot_table_means_open_loop_and_disabled_pilot_too():
    doc = base_doc()
    del doc["pilot"]
    assert parse(doc).pilot is None
    doc["pilot"] = {"enabled": False}
    assert parse(doc).pilot is None
    doc["pilot"] = {}
    p = parse(doc).pilot
    assert len(p.phases) == 1 and {t.quantity for t in p.phases[0].targets} == {
        "speed",
        "lateral_speed",
        "altitude",
        "heading",
    }


def test_overrides():
    s = parse(base_doc())
    s2 = s.with_overrides(rotor="full", dt=0.01, duration=2.0)
    assert (s2.rotor, s2.dt, s2.duration) == ("full", 0.01, 2.0) and s.duration == 10.0
    with pytest.raises(ScenarioError, match="rotor override"):
        s.with_overrides(rotor="fast")
    with pytest.raises(ScenarioError, match="dt override"):
        s.with_overrides(dt=float("nan"))
    assert s.expect and not s2.expect  # the expectation's window [0, 10] s does not fit a 2 s run
    fast = dataclasses.replace(s, inputs=(s.inputs[0], ScheduledInput("theta1c", Sine(0.0, DEG, 40.0))))
    with pytest.raises(ScenarioError, match=r"inputs\[1\]: 40 rad/s is not below the Nyquist"):
        fast.with_overrides(dt=0.1)


def test_scenario_autopilot():
    s = parse(base_doc())
    ap = s.autopilot([0.0, 0.0, 0.5, 0.0])
    assert ap.altitude0 == 100.0 and len(ap.phases) == 2
    doc = base_doc()
    del doc["pilot"]
    assert parse(doc).autopilot([0.0, 0.0, 0.5, 0.0]) is None


def test_check_expectations_on_a_recording():
    s = parse(base_doc())
    t = np.arange(0, 10.001, 0.5)
    rec = Recording(("t", "alt"), ("s", "m"), np.column_stack([t, 100 - t]))
    (res,) = s.check_expectations(rec)
    assert res["passed"] and res["value"] == pytest.approx(-10.0) and res["channel"] == "alt"


def test_load_errors_name_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("duration_s = = 3\n")
    with pytest.raises(ScenarioError, match=re.escape(str(p)) + ": not valid TOML"):
        load_scenario(p)
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        load_scenario(tmp_path / "nope.toml")
    p.write_text('description = "x"\nduration_s = nan\n[initial]\nspeed_kn = 0.0\n')
    with pytest.raises(ScenarioError, match=re.escape(f"{p}: duration_s: value nan is not finite")):
        load_scenario(p)


# ------------------------------------------------------------------------------------------------
# bad input: errors name file and dotted key
# ------------------------------------------------------------------------------------------------
BAD = [
    # (mutation, expected message fragment)
    (
        lambda d: d["inputs"][2].__setitem__("amplitude", "big"),
        "scenarios/x.toml: inputs[2].amplitude: expected a number, got 'big'",
    ),
    (
        lambda d: d["inputs"][1].__setitem__("amplitude_deg", "big"),
        "scenarios/x.toml: inputs[1].amplitude_deg: expected a number, got 'big'",
    ),
    (lambda d: d.__setitem__("durations_s", 3.0), "scenarios/x.toml: durations_s: unknown key"),
    (
        lambda d: d["initial"].__setitem__("speed_kt", 3.0),
        "initial.speed_kt: wrong unit: this quantity is given as 'speed_kn'",
    ),
    (
        lambda d: d["initial"].__setitem__("altitude_ft", 3.0),
        "initial.altitude_ft: wrong unit: this quantity is given as 'altitude_m'",
    ),
    (
        lambda d: d["initial"].__setitem__("altitude", 3.0),
        "initial.altitude: wrong unit: this quantity is given as 'altitude_m'",
    ),
    (
        lambda d: d["initial"].__setitem__("speed_kn", float("nan")),
        "initial.speed_kn: value nan is not finite",
    ),
    (
        lambda d: d["initial"].__setitem__("speed_kn", float("inf")),
        "initial.speed_kn: value inf is not finite",
    ),
    (lambda d: d["initial"].__setitem__("speed_kn", -5.0), "initial.speed_kn: value -5.0 is out of range"),
    (lambda d: d["initial"].__setitem__("speed_kn", True), "initial.speed_kn: expected a number, got bool"),
    (lambda d: d.__setitem__("dt_s", 1.0), "dt_s: value 1.0 is out of range"),
    (lambda d: d.__setitem__("duration_s", 0.0), "duration_s: value 0.0 is out of range"),
    (lambda d: d.pop("initial"), "missing table [initial]"),
    (lambda d: d.pop("description"), "description: missing key"),
    (lambda d: d.__setitem__("rotor", "fast"), "rotor: 'fast' is not one of full, rom"),
    (
        lambda d: d["inputs"][0].__setitem__("channel", "throttle"),
        "inputs[0].channel: 'throttle' is not one of",
    ),
    (lambda d: d["inputs"][0].__setitem__("kind", "square"), "inputs[0].kind: 'square' is not one of"),
    (lambda d: d["inputs"][0].__setitem__("amplitude_deg", 1.0), "inputs[0].amplitude_deg: wrong unit"),
    (
        lambda d: d["inputs"][1].__setitem__("amplitude", 1.0),
        "inputs[1].amplitude: wrong unit: this quantity is given as 'amplitude_deg'",
    ),
    (
        lambda d: d["inputs"][1].__setitem__("frequency_rad_s", 1000.0),
        "inputs[1].frequency_rad_s: 1000 rad/s is not below the Nyquist",
    ),
    (lambda d: d["inputs"][1].__setitem__("frequency_hz", 1.0), "inputs[1].frequency_hz: give either"),
    (lambda d: d["inputs"][0].__setitem__("start_s", 99.0), "inputs[0].start_s: input starts at 99 s"),
    (lambda d: d["inputs"][0].__setitem__("pulse_s", -1.0), "inputs[0].pulse_s: value -1.0 is out of range"),
    (
        lambda d: d["inputs"][0].__setitem__("amplitude", 5.0),
        "inputs[0].amplitude: value 5.0 is out of range",
    ),
    (lambda d: d["inputs"][0].__setitem__("wobble", 1), "inputs[0].wobble: unknown key"),
    (lambda d: d.__setitem__("inputs", {"channel": "pedal"}), "inputs: expected an array of tables"),
    (
        lambda d: d["pilot"]["phases"][0].__setitem__("hold", ["speed", "altitude", "warp"]),
        "pilot.phases[0].hold[2]: 'warp' is not one of",
    ),
    (
        lambda d: d["pilot"]["phases"][0].__setitem__("start_s", 1.0),
        "pilot.phases[0].start_s: the first phase must start at 0 s",
    ),
    (
        lambda d: d["pilot"]["phases"][1].__setitem__("start_s", 0.0),
        "pilot.phases[1].start_s: phase start times must be strictly increasing",
    ),
    (
        lambda d: d["pilot"]["phases"][1].__setitem__("altitude_m", 50.0),
        "climb_rate cannot be held in the same phase",
    ),
    (
        lambda d: d["pilot"]["phases"][1].__setitem__("speed_ms", 50.0),
        "pilot.phases[1].speed_ms: wrong unit: this quantity is given as 'speed_kn'",
    ),
    (lambda d: d["pilot"]["phases"][1].__setitem__("sped_kn", 50.0), "pilot.phases[1].sped_kn: unknown key"),
    (
        lambda d: d["pilot"]["phases"][1].__setitem__("speed_m_s", 50.0),
        "pilot.phases[1].speed_m_s: wrong unit: this quantity is given as 'speed_kn'",
    ),
    (
        lambda d: d["pilot"]["phases"][0].__setitem__("speed_kn", 50.0),
        "pilot.phases[0].speed_kn: speed is both in hold",
    ),
    (
        lambda d: d["pilot"]["phases"][0].__setitem__("heading_ramp_s", 5.0),
        "pilot.phases[0].heading_ramp_s: a ramp or profile needs a target heading_deg",
    ),
    (
        lambda d: d["pilot"]["phases"][0].__setitem__("open_loop", ["stick_fwd"]),
        "pilot.phases[0].open_loop[0]",
    ),
    (
        lambda d: d["pilot"]["phases"][0].__setitem__("sas", "yes"),
        "pilot.phases[0].sas: expected true or false",
    ),
    (lambda d: d["pilot"].__setitem__("gains", "nope.npz"), "pilot.gains: gains file"),
    (
        lambda d: d["stop"].__setitem__("roll_limit_deg", -5.0),
        "stop.roll_limit_deg: value -5.0 is out of range",
    ),
    (
        lambda d: d["stop"].__setitem__("altitude_above_m", 5.0),
        "stop.altitude_below_m: must be below altitude_above_m",
    ),
    (lambda d: d["stop"].__setitem__("time_s", 50.0), "stop.time_s: stop time 50 s is after the end"),
    (lambda d: d["outputs"].__setitem__("formats", ["hdf5"]), "outputs.formats[0]: 'hdf5' is not one of"),
    (lambda d: d["outputs"].__setitem__("decimation", 1.5), "outputs.decimation: expected an integer"),
    (
        lambda d: d["expect"][0].__setitem__("channel", "altitude"),
        "expect[0].channel: 'altitude' is not one of",
    ),
    (
        lambda d: d["expect"][0].__setitem__("max_deg", 1.0),
        "expect[0].max_deg: unit 'deg' does not fit channel 'alt'",
    ),
    (lambda d: d["expect"][0].__setitem__("window_s", [5.0, 1.0]), "expect[0].window_s: expected [t0, t1]"),
    (
        lambda d: d["initial"].__setitem__("climb_fpm", 5000.0),
        "initial.climb_fpm: value 5000.0 is out of range",
    ),
    (
        lambda d: d["initial"].update(speed_kn=1.0, climb_fpm=1000.0),
        "initial.climb_fpm: climb rate 5.08 m/s exceeds the airspeed",
    ),
    (lambda d: d.__setitem__("initial", 3), "initial: expected a table"),
]


@pytest.mark.parametrize("mutate,message", BAD, ids=[m for _, m in BAD])
def test_bad_input_names_the_key(mutate, message):
    doc = base_doc()
    mutate(doc)
    msg = error_of(doc)
    assert msg.startswith("scenarios/x.toml: ")
    assert message in msg, msg


# ------------------------------------------------------------------------------------------------
# property-based: the parser
# ------------------------------------------------------------------------------------------------
def _tables(doc, prefix=""):
    """(dotted prefix, table) of every table in the document."""
    yield prefix, doc
    for k, v in doc.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            yield from _tables(v, key)
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):
                yield from _tables(x, f"{key}[{i}]")


def _leaves(doc, prefix=""):
    """(dotted key, container, key) of every numeric leaf."""
    for k, v in doc.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            yield from _leaves(v, key)
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):
                yield from _leaves(x, f"{key}[{i}]")
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            yield key, doc, k


N_TABLES = len(list(_tables(base_doc())))
LEAVES = list(_leaves(base_doc()))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, N_TABLES - 1), st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12))
def test_any_unknown_key_anywhere_is_named(which, name):
    doc = base_doc()
    prefix, table = list(_tables(doc))[which]
    if name in table or name.startswith(("min", "max")):
        return  # an existing key, or a bound key of an expectation (validated by unit elsewhere)
    table[name] = 1.0
    key = f"{prefix}.{name}" if prefix else name
    try:
        parse(doc)
    except ScenarioError as e:
        msg = str(e)
    else:  # a key that is valid where it was put (e.g. an optional one): nothing to check
        return
    assert msg.startswith(f"scenarios/x.toml: {key}: "), msg  # the error names the key it is about


BAD_VALUES = st.one_of(
    st.just(float("nan")),
    st.just(float("inf")),
    st.just(float("-inf")),
    st.text(max_size=5),
    st.booleans(),
    st.lists(st.integers(), max_size=2),
)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, len(LEAVES) - 1), BAD_VALUES)
def test_any_bad_numeric_value_is_named(which, bad):
    doc = base_doc()
    key, container, k = list(_leaves(doc))[which]
    container[k] = bad
    msg = error_of(doc)
    assert f"scenarios/x.toml: {key}" in msg, (key, msg)


@settings(max_examples=60, deadline=None)
@given(
    speed=st.floats(0, 200),
    alt=st.floats(-400, 6000),
    heading=st.floats(-360, 360),
    climb=st.floats(-4000, 4000),
    dur=st.floats(1.0, 1000.0),
    amp=st.floats(-20, 20),
    w=st.floats(0.01, 100.0),
)
def test_valid_values_round_trip_to_si(speed, alt, heading, climb, dur, amp, w):
    doc = base_doc()
    if speed > 0 and abs(climb * FPM) > speed * KT:
        climb = 0.0
    doc["initial"] = {"speed_kn": speed, "altitude_m": alt, "heading_deg": heading, "climb_fpm": climb}
    doc["duration_s"] = dur
    doc["inputs"] = [{"channel": "theta1s", "kind": "sine", "amplitude_deg": amp, "frequency_rad_s": w}]
    doc["pilot"]["phases"][1]["start_s"] = dur / 2
    doc["expect"][0]["window_s"] = [0.0, dur]
    s = parse(doc)
    assert s.initial.speed == speed * KT and s.initial.altitude == alt
    assert s.initial.heading == heading * DEG and s.initial.climb_rate == climb * FPM
    assert s.inputs[0].schedule.amplitude == amp * DEG and s.inputs[0].schedule.omega == w
    assert s.duration == dur


@settings(max_examples=40, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False).filter(lambda x: not 0 <= x <= 200))
def test_out_of_range_speed_is_rejected(v):
    doc = base_doc()
    doc["initial"]["speed_kn"] = v
    assert "initial.speed_kn: value" in error_of(doc)


def test_toml_text_with_nan_literal_is_rejected(tmp_path):
    text = tomllib.loads("x = nan")  # TOML itself allows nan/inf literals: the parser must not
    assert math.isnan(text["x"])
    p = tmp_path / "s.toml"
    p.write_text(
        'description = "d"\nduration_s = 5.0\n[initial]\nspeed_kn = 10.0\n'
        '[[inputs]]\nchannel = "pedal"\nkind = "step"\namplitude = inf\n'
    )
    with pytest.raises(ScenarioError, match=re.escape(f"{p}: inputs[0].amplitude: value inf is not finite")):
        load_scenario(p)


# ------------------------------------------------------------------------------------------------
# stop conditions and expectations
# ------------------------------------------------------------------------------------------------
def _row(**values):
    """A record row of the vehicle channels (zeros but ``values``, by channel name)."""
    from sim.io.frame import vehicle_schema

    sch = vehicle_schema()
    row = np.zeros(len(sch))
    for name, v in values.items():
        row[sch.index(name)] = v
    return row


def test_stop_conditions():
    s = StopConditions(
        altitude_below=10.0, roll_limit=60 * DEG, rate_limit=100 * DEG, speed_above=50 * KT, time=5.0
    )
    assert s.check_row(_row(alt=100.0)) is None
    assert "altitude 5.0 m below 10 m" in s.check_row(_row(alt=5.0))
    assert "roll 70.0 deg beyond 60 deg" in s.check_row(_row(alt=100.0, phi=70 * DEG))
    assert "roll rate 114.6 deg/s beyond 100 deg/s" in s.check_row(_row(alt=100.0, p=2.0))
    assert "airspeed 58.3 kn above 50 kn" in s.check_row(_row(alt=100.0, airspeed=30.0))
    assert "stop time" in s.check_row(_row(t=5.0, alt=100.0))
    assert StopConditions().check_row(_row(alt=np.nan)) is None  # divergence is the loop's own check


def test_expectations_evaluate_on_a_recording():
    t = np.arange(0, 40, 0.01)
    rec = Recording(
        ("t", "p", "alt"), ("s", "rad/s", "m"), np.column_stack([t, 0.1 * np.sin(1.0 * t), 100 - 2 * t])
    )
    f = Expectation("roll at 1 rad/s", "p", "frequency", (5.0, 35.0), 0.95, 1.05)
    val, ok = f.check(rec["t"], rec["p"])
    assert ok and val == pytest.approx(1.0, rel=0.02)
    a, ok = Expectation("amp", "p", "amplitude", (5.0, 35.0), 0.09, 0.11).check(rec["t"], rec["p"])
    assert ok and a == pytest.approx(0.1, rel=1e-3)
    c, ok = Expectation("descends", "alt", "change", (10.0, 30.0), None, -30.0).check(rec["t"], rec["alt"])
    assert ok and c == pytest.approx(-40.0)
    (lo, hi), ok = Expectation("range", "alt", "range", (0.0, 10.0), 70.0, 100.0).check(rec["t"], rec["alt"])
    assert ok and hi == 100.0
    _, ok = Expectation("never", "alt", "mean", (0.0, 10.0), 200.0, None).check(rec["t"], rec["alt"])
    assert not ok


def test_base_doc_is_valid_and_untouched_by_parsing():
    doc = base_doc()
    before = copy.deepcopy(doc)
    parse(doc)
    assert doc == before


def test_phase_profile_targets():
    doc = base_doc()
    doc["pilot"]["phases"][1] = {
        "start_s": 5.0,
        "hold": ["speed"],
        "flight_path_deg": [0.0, -6.0, -6.0],
        "flight_path_times_s": [0.0, 2.0, 4.0],
    }
    tg = parse(doc).pilot.phases[1].target("flight_path")
    assert tg.times == (0.0, 2.0, 4.0) and tg.values == pytest.approx((0.0, -6 * DEG, -6 * DEG))
    doc["pilot"]["phases"][1]["flight_path_times_s"] = [0.0, 2.0]
    assert "pilot.phases[1].flight_path_times_s: 2 times for 3 values" in error_of(doc)
    doc["pilot"]["phases"][1]["flight_path_times_s"] = [0.0, 2.0, 1.0]
    assert "flight_path_times_s: times must be strictly increasing" in error_of(doc)
    doc["pilot"]["phases"][1]["flight_path_times_s"] = [0.0, 2.0, 3.0]
    doc["pilot"]["phases"][1]["flight_path_deg"] = [0.0, -6.0, "steep"]
    assert "pilot.phases[1].flight_path_deg[2]: expected a number, got 'steep'" in error_of(doc)


def test_the_readme_example_parses():
    from sim.scenario import scenarios_dir

    text = (scenarios_dir() / "README.md").read_text()
    block = text.split("```toml\n", 1)[1].split("```", 1)[0]
    doc = tomllib.loads(block)
    assert doc.pop("aircraft") == "my_heli.toml"  # a placeholder name in the example
    s = parse(doc)
    assert s.duration == 35.0 and len(s.pilot.phases) == 2 and s.inputs[0].channel == "theta1c"


def test_temperature_deviation_is_read_in_kelvin_and_range_checked():
    doc = base_doc()
    assert parse(doc).temperature_deviation == 0.0
    doc["environment"] = {"temperature_deviation_k": 20.0}
    assert parse(doc).temperature_deviation == 20.0
    doc["environment"] = {"temperature_deviation_k": 75.0}
    with pytest.raises(ScenarioError,
                       match=r"x\.toml: environment\.temperature_deviation_k: value 75\.0 is out of range"):
        parse(doc)
    doc["environment"] = {"temperature_deviation_deg": 20.0}
    with pytest.raises(ScenarioError, match=r"environment\.temperature_deviation_deg: wrong unit.*"
                                            r"temperature_deviation_k"):
        parse(doc)
