"""The one stop check (sim.scenario.StopConditions as a sim.core.stop_table.StopTable) over the record
row: its data form (what the compiled flight kernel evaluates) against the definition, and its messages
(the flight loop stopping on it: tests/sim/test_loop_stop.py)."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.conventions import DEG, KT
from sim.core.stop_table import STOP_TIME_TOLERANCE_S, first_crossed
from sim.io.frame import vehicle_schema
from sim.scenario import StopConditions, stop_message

SCHEMA = vehicle_schema()


# --------------------------------------------------------------------------------------------------
# the data form (what a compiled frame kernel evaluates) against the definition
# --------------------------------------------------------------------------------------------------
OPT = st.one_of(st.none(), st.floats(0.01, 200.0))
ROW_VALUES = st.floats(-300.0, 300.0, allow_nan=False)


@st.composite
def stops(draw):
    below, above = draw(OPT), draw(OPT)
    if below is not None and above is not None and below >= above:
        below, above = above, below + 1.0
    speed_below, speed_above = draw(OPT), draw(OPT)
    return StopConditions(
        altitude_below=below, altitude_above=above,
        roll_limit=draw(st.one_of(st.none(), st.floats(0.01, math.pi))),
        pitch_limit=draw(st.one_of(st.none(), st.floats(0.01, math.pi / 2))),
        rate_limit=draw(st.one_of(st.none(), st.floats(0.01, 5.0))),
        speed_below=speed_below, speed_above=speed_above,
        time=draw(st.one_of(st.none(), st.floats(0.01, 100.0))),
    )


@st.composite
def rows(draw):
    row = np.zeros(len(SCHEMA))
    for name in ("t", "alt", "phi", "theta", "p", "q", "r", "airspeed"):
        row[SCHEMA.index(name)] = draw(ROW_VALUES)
    row[SCHEMA.index("t")] = abs(row[SCHEMA.index("t")])
    return row


def _crossed_by_definition(s: StopConditions, row) -> list[str]:
    """The quantities whose limit the row crosses, read off the StopConditions fields directly."""
    v = {n: row[SCHEMA.index(n)] for n in ("t", "alt", "phi", "theta", "p", "q", "r", "airspeed")}
    out = []
    if (s.altitude_below is not None and v["alt"] < s.altitude_below) or (
            s.altitude_above is not None and v["alt"] > s.altitude_above):
        out.append("altitude")
    if s.roll_limit is not None and abs(v["phi"]) > s.roll_limit:
        out.append("roll")
    if s.pitch_limit is not None and abs(v["theta"]) > s.pitch_limit:
        out.append("pitch")
    out += [f"{a} rate" for a, c in (("roll", "p"), ("pitch", "q"), ("yaw", "r"))
            if s.rate_limit is not None and abs(v[c]) > s.rate_limit]
    if (s.speed_below is not None and v["airspeed"] < s.speed_below) or (
            s.speed_above is not None and v["airspeed"] > s.speed_above):
        out.append("airspeed")
    if s.time is not None and v["t"] >= s.time - STOP_TIME_TOLERANCE_S:
        out.append("time")
    return out


def _first_crossed_numpy(lim, row) -> int:
    """A vectorised twin of first_crossed."""
    v = row[lim.channel]
    v = np.where(lim.use_abs, np.abs(v), v)
    hit = np.flatnonzero((v < lim.lower) | (v > lim.upper))
    if hit.size:
        return int(hit[0])
    return len(lim.channel) if row[lim.time_channel] >= lim.time - STOP_TIME_TOLERANCE_S else -1


@settings(max_examples=400, deadline=None)
@given(stops(), rows())
def test_the_data_form_is_the_definition(s, row):
    lim = s.limits(SCHEMA)
    assert lim.channel.dtype == np.int64 and lim.use_abs.dtype == np.bool_
    assert lim.lower.dtype == lim.upper.dtype == np.float64
    i = first_crossed(lim, row)
    assert i == _first_crossed_numpy(lim, row)
    crossed = _crossed_by_definition(s, row)
    if i < 0:
        assert crossed == []
        assert s.check_row(row) is None
    else:
        msg = stop_message(lim, i, row, SCHEMA.names)
        assert msg == s.check_row(row)
        assert msg.split(" ")[0] == crossed[0].split(" ")[0]  # the first crossed quantity, in order
        if i < len(lim.channel):
            assert msg.startswith(crossed[0])


def test_messages_carry_the_bounds_in_user_units():
    s = StopConditions(altitude_below=10.0, altitude_above=300.0, roll_limit=60 * DEG, rate_limit=100 * DEG,
                       speed_below=10 * KT, speed_above=50 * KT, time=5.0)

    def row(**kw):
        r = np.zeros(len(SCHEMA))
        r[SCHEMA.index("alt")], r[SCHEMA.index("airspeed")] = 100.0, 20 * KT
        for k, v in kw.items():
            r[SCHEMA.index(k)] = v
        return r

    assert s.check_row(row()) is None
    assert s.check_row(row(alt=4.84)) == "altitude 4.8 m below 10 m"
    assert s.check_row(row(alt=301.0)) == "altitude 301.0 m above 300 m"
    assert s.check_row(row(phi=-70.2 * DEG)) == "roll -70.2 deg beyond 60 deg"
    assert s.check_row(row(r=-2.0)) == "yaw rate -114.6 deg/s beyond 100 deg/s"
    assert s.check_row(row(airspeed=5 * KT)) == "airspeed 5.0 kn below 10 kn"
    assert s.check_row(row(airspeed=58.3 * KT)) == "airspeed 58.3 kn above 50 kn"
    assert s.check_row(row(t=5.0 - 1e-12)) == "time 5.000 s reached the stop time 5 s"
    assert s.check_row(row(t=4.99)) is None


def test_the_data_form_compiles():
    """The limits are plain arrays and scalars in a NamedTuple: the flight kernel's compiled function is
    this one."""
    from sim.core.flight import first_crossed as compiled

    s = StopConditions(altitude_below=10.0, roll_limit=1.0, rate_limit=2.0, time=5.0)
    lim = s.limits(SCHEMA)
    assert compiled.py_func is first_crossed
    for kw in ({}, {"alt": 5.0}, {"phi": -1.5}, {"q": 3.0}, {"t": 5.0}):
        row = np.zeros(len(SCHEMA))
        row[SCHEMA.index("alt")] = 100.0
        for k, v in kw.items():
            row[SCHEMA.index(k)] = v
        assert compiled(lim, row) == first_crossed(lim, row)
    empty = StopConditions().limits(SCHEMA)
    assert len(empty.channel) == 0 and empty.time == math.inf
    assert compiled(empty, np.zeros(len(SCHEMA))) == -1
