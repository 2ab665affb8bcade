"""ISA against the published table values (ICAO Doc 7488 / U.S. Standard Atmosphere 1976)."""

import math

import pytest
import twins_airframe as T
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.core.atmosphere import RHO0, atmosphere, isa

# geopotential altitude [m]: T [K], p [Pa], rho [kg/m^3], a [m/s] (ISO 2533 / ICAO Doc 7488 tables)
TABLE = {
    0.0: (288.150, 101325.0, 1.2250, 340.294),
    1000.0: (281.651, 89874.6, 1.1117, 336.435),
    11000.0: (216.650, 22632.1, 0.36392, 295.070),
    15000.0: (216.650, 12044.6, 0.19367, 295.070),
    20000.0: (216.650, 5474.89, 0.088035, 295.070),
}


@pytest.mark.parametrize("h", sorted(TABLE))
def test_isa_table(h):
    t, p, rho, a = isa(h)
    T_, p_, rho_, a_ = TABLE[h]
    assert t == pytest.approx(T_, abs=2e-3)
    assert p == pytest.approx(p_, rel=2e-5)
    assert rho == pytest.approx(rho_, rel=1e-4)
    assert a == pytest.approx(a_, abs=2e-3)


def test_sea_level_density_constant():
    assert RHO0 == pytest.approx(1.225, abs=1e-5)


def test_temperature_offset_keeps_pressure_and_lowers_density():
    t0, p0, r0, a0 = isa(1000.0)
    t1, p1, r1, a1 = isa(1000.0, 20.0)
    assert t1 == pytest.approx(t0 + 20.0)
    assert p1 == p0
    assert r1 == pytest.approx(r0 * t0 / t1)
    assert a1 == pytest.approx(a0 * math.sqrt(t1 / t0))


def test_continuous_at_tropopause():
    lo = atmosphere(11000.0 - 1e-6, 0.0)
    hi = atmosphere(11000.0 + 1e-6, 0.0)
    for a, b in zip(lo, hi, strict=True):
        assert a == pytest.approx(b, rel=1e-8)


@settings(max_examples=100, deadline=None)
@given(st.floats(-1000.0, 20000.0), st.floats(-40.0, 40.0))
def test_matches_numpy_twin(h, dT):
    for a, b in zip(atmosphere(h, dT), T.isa(h, dT), strict=True):
        assert a == pytest.approx(b, rel=1e-13)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="altitude"):
        isa(float("nan"))
    with pytest.raises(ValueError, match="temperature offset"):
        isa(0.0, 200.0)
