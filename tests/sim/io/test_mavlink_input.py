"""The pure parts of the MAVLink endpoint: URL parsing, geodesy, stick shaping and PWM maps, parameter
validation, key files (no sockets). Property-based where they are transforms or parsers."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.io import mavlink as mv
from sim.io.mavlink import (
    ParamSpec,
    ParamTable,
    ned_to_geodetic,
    parse_url,
    pwm_to_bipolar,
    pwm_to_unipolar,
    shape_axis,
)


def test_parse_url_forms_and_errors():
    assert parse_url("udpout:127.0.0.1:14550") == ("udpout", "127.0.0.1", 14550)
    assert parse_url("udpin:0.0.0.0:14550") == ("udpin", "0.0.0.0", 14550)
    assert parse_url("tcp:localhost:5760") == ("tcp", "localhost", 5760)
    assert parse_url("tcpin:127.0.0.1:0")[2] == 0
    for bad, what in [
        ("udp:1.2.3.4:5", "unknown transport"),
        ("udpout:1.2.3.4", "expected"),
        ("udpout:h:x", "not an integer"),
        ("udpout:h:0", "port in 1..65535"),
        ("tcp::5760", "need a host"),
    ]:
        with pytest.raises(ValueError, match=what):
            parse_url(bad)


def test_geodetic_offsets_match_wgs84_degree_lengths():
    # length of one degree of latitude: 110 574 m at the equator, 111 132 m at 45 deg, 111 694 m at the pole
    for lat0, m_per_deg in [(0.0, 110574.3), (45.0, 111132.95), (89.999, 111693.9)]:
        lat, lon = ned_to_geodetic(m_per_deg / 100.0, 0.0, lat0, 10.0)
        assert lat - lat0 == pytest.approx(0.01, rel=2e-5) and lon == 10.0
    # one degree of longitude at the equator is 111 319.49 m, at 60 deg N about half (111 412.9 * cos 60)
    _, lon = ned_to_geodetic(0.0, 1113.1949, 0.0, 0.0)
    assert lon == pytest.approx(0.01, rel=1e-5)
    _, lon = ned_to_geodetic(0.0, 557.9, 60.0, 179.999)
    assert lon == pytest.approx(-179.991, abs=5e-5)  # wrapped across the antimeridian


@given(st.floats(-1.0, 1.0), st.floats(0.0, 0.5), st.floats(0.0, 1.0))
def test_shape_axis_is_odd_bounded_and_has_the_deadband(x, db, e):
    y = shape_axis(x, db, e)
    assert -1.0 <= y <= 1.0
    assert shape_axis(-x, db, e) == pytest.approx(-y, abs=1e-12)
    if abs(x) <= db:
        assert y == 0.0
    assert shape_axis(1.0, db, e) == pytest.approx(1.0)


@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(0.0, 0.5), st.floats(0.0, 1.0))
def test_shape_axis_is_monotonic(a, b, db, e):
    lo, hi = min(a, b), max(a, b)
    assert shape_axis(lo, db, e) <= shape_axis(hi, db, e) + 1e-12


@given(st.integers(800, 2200), st.booleans())
def test_pwm_maps_are_monotonic_clipped_and_hit_the_ends(pwm, rev):
    x = pwm_to_bipolar(pwm, 1000, 1500, 2000, False)
    assert -1.0 <= x <= 1.0
    assert pwm_to_bipolar(pwm, 1000, 1500, 2000, True) == -x
    assert pwm_to_bipolar(min(pwm + 1, 2200), 1000, 1500, 2000, False) >= x
    c = pwm_to_unipolar(pwm, 1000, 2000, rev)
    assert 0.0 <= c <= 1.0
    assert pwm_to_bipolar(1000, 1000, 1500, 2000, False) == -1.0
    assert pwm_to_bipolar(1500, 1000, 1500, 2000, False) == 0.0
    assert pwm_to_unipolar(1700, 1000, 2000, False) == pytest.approx(0.7)
    # asymmetric trim: each side is linear on its own half-range
    assert pwm_to_bipolar(1300, 1000, 1400, 2000, False) == pytest.approx(-0.25)
    assert pwm_to_bipolar(1700, 1000, 1400, 2000, False) == pytest.approx(0.5)


def test_param_table_validation():
    t = ParamTable(mv.default_param_specs())
    assert t.set("IN_FS_TIME", 1.0) == (True, "")
    assert not t.set("IN_FS_TIME", 0.0)[0]  # below 0.1 s
    assert not t.set("IN_FS_TIME", float("nan"))[0]
    assert not t.set("IN_FS_TIME", float("inf"))[0]
    assert not t.set("IN_LAT_CH", 2.5)[0]  # integer parameter
    assert not t.set("IN_LAT_MIN", 1600)[0]  # above the trim 1500: order broken
    assert "order" in t.set("IN_COL_MAX", 900)[1]
    assert not t.set("NO_SUCH", 1)[0]
    with pytest.raises(ValueError, match="IN_FS_TIME"):
        ParamTable(mv.default_param_specs(), {"IN_FS_TIME": 99.0})
    with pytest.raises(ValueError, match="16"):
        ParamTable([ParamSpec("A_VERY_LONG_PARAMETER_NAME", 0, 0, 1)])
    with pytest.raises(ValueError, match="twice"):
        ParamTable([ParamSpec("A", 0, 0, 1), ParamSpec("A", 0, 0, 1)])
    assert all(len(s.name) <= 16 for s in mv.default_param_specs())
