"""helisim vibration: speed lists, blade scaling, and one real case through the job function."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.rotor.aeroelastic.structure import structure_from_config
from sim.sweep import parse_speeds
from tools.vibration_sweep import run_case, scaled_aircraft


def test_parse_speeds():
    assert parse_speeds("0:140:20") == [0, 20, 40, 60, 80, 100, 120, 140]
    assert parse_speeds("30, 60,90") == [30, 60, 90]
    for bad in ("", "a:b:c", "0:10:0", "10:0:5", "-5,10", "0:10"):
        with pytest.raises(ValueError, match="--speeds-kn"):
            parse_speeds(bad)


@settings(max_examples=40, deadline=None)
@given(st.floats(0, 100), st.floats(0, 100), st.floats(0.5, 30))
def test_parse_range_property(a, span, step):
    v = parse_speeds(f"{a!r}:{a + span!r}:{step!r}")
    assert v[0] == a and v[-1] <= a + span + 1e-9 and a + span - v[-1] < step + 1e-9


def test_scaled_blade():
    cfg = load_aircraft()
    s0 = structure_from_config(cfg)
    s1 = structure_from_config(scaled_aircraft(cfg, {"mass": 1.1, "flap": 0.8, "lag": 1.3, "torsion": 1.2}))
    assert s1.mass[0] == pytest.approx(1.1 * s0.mass[0])
    assert s1.ei_flap[0] == pytest.approx(0.8 * s0.ei_flap[0])  # dimensional stiffness: its own factor only
    assert s1.ei_lag[0] == pytest.approx(1.3 * s0.ei_lag[0])
    assert s1.gj[0] == pytest.approx(1.2 * s0.gj[0])
    with pytest.raises(ValueError, match="unknown design variable"):
        scaled_aircraft(cfg, {"chord": 1.1})
    with pytest.raises(ValueError, match="flap = 0.0"):
        scaled_aircraft(cfg, {"flap": 0.0})


@pytest.mark.slow
def test_case_and_a_failing_trim_reported():
    spec = {
        "aircraft": str(load_aircraft().path),
        "model": {},
        "blade_factors": {},
        "speed_kn": 100.0,
        "ct_sigma": 0.07,
        "shaft_angle_deg": -5.0,
        "m0": 6.46,
    }
    r = run_case(spec)
    mu = 100 * 0.514444 * math.cos(math.radians(5.0)) / (44.4 * 4.91)  # in-plane: the shaft is tilted
    assert r["status"] == "ok" and r["J"] > 0 and r["mu"] == pytest.approx(mu)
    assert math.isclose(
        r["thrust_N"], 0.07 * 0.07 * 1.225 * math.pi * 4.91**2 * (44.4 * 4.91) ** 2, rel_tol=2e-3
    )
    bad = run_case(dict(spec, ct_sigma=0.25))  # beyond the collective range: a reported failure
    assert bad["status"] == "failed" and "100 kn" in bad["message"]
