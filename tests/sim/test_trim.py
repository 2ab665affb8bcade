"""Vehicle trim with the full aeroelastic rotor: the Bo-105 hover flight test, equilibrium, trends over
speed, clear failures."""

import math

import numpy as np
import pytest

from sim.config.aircraft import load_aircraft
from sim.rotor.aeroelastic.rotor import AeroelasticRotor
from sim.trim import FlightCondition, TrimFailure, trim_vehicle


@pytest.fixture(scope="module")
def cfg():
    return load_aircraft()


@pytest.fixture(scope="module")
def rotor(cfg):
    return AeroelasticRotor(cfg)


@pytest.fixture(scope="module")
def hover(cfg, rotor):
    return trim_vehicle(cfg, rotor, FlightCondition(speed=0.0))


def test_hover_trim_matches_flight_test(hover):
    """The hover check of docs/bo105_data.md: 2200 kg, ISA sea level (flight test and CR-3144 agree)."""
    d = hover.as_user_dict()
    print({k: round(v, 3) if isinstance(v, float) else v for k, v in d.items()})
    assert d["converged"] and d["residual"] <= 1e-6
    assert d["theta0_deg"] == pytest.approx(14.3, abs=1.0)
    assert d["theta0_tail_deg"] == pytest.approx(10.4, abs=1.5)
    assert d["pitch_deg"] == pytest.approx(2.7, abs=1.0)
    assert d["roll_deg"] == pytest.approx(-2.8, abs=1.0)


def test_trim_is_an_equilibrium(cfg, hover):
    """Re-evaluating the airframe derivatives at the trim gives zero accelerations (independent check)."""
    from sim.airframe import airframe_params, derivs
    from sim.core import state as S

    ap = airframe_params(cfg)
    xdot, _ = derivs(ap, hover.state, hover.hub_loads, hover.controls[3])
    acc = np.concatenate([xdot[S.VEL], xdot[S.RATES]])
    assert np.max(np.abs(acc[:3])) < 1e-5 * 9.81
    assert np.max(np.abs(acc[3:])) < 1e-5


def test_forward_flight_trim_trends(cfg, rotor, hover):
    """At 80 kn: forward cyclic, nose down relative to hover, less power than hover (bucket)."""
    tr = trim_vehicle(cfg, rotor, FlightCondition.from_user(speed_kn=80.0))
    d, h = tr.as_user_dict(), hover.as_user_dict()
    assert tr.converged and d["residual"] <= 1e-6
    assert d["theta1s_deg"] < h["theta1s_deg"] - 1.0
    assert d["pitch_deg"] < h["pitch_deg"]
    assert d["power_kw"] < h["power_kw"]


def test_impossible_trim_fails_clearly(cfg, rotor):
    with pytest.raises(TrimFailure, match=r"250\.0 kn"):
        trim_vehicle(cfg, rotor, FlightCondition.from_user(speed_kn=250.0), max_iter=8)


@pytest.mark.parametrize(
    "bad", [dict(speed=float("nan")), dict(speed=-1.0), dict(speed=10.0, climb_rate=20.0)]
)
def test_bad_condition_rejected(bad):
    with pytest.raises(ValueError, match="flight condition|climb rate"):
        FlightCondition(**bad)


@pytest.mark.slow
def test_trim_converges_from_0_to_120_kn_and_stops_at_the_collective_limit_above(cfg, rotor):
    """Level flight trims from hover to 120 kn; above, the full model needs more collective than the
    configured control range ([main_rotor.control_range]) and the trim says so (the collective at its
    limit), it does not return a false trim."""
    for v in range(0, 130, 10):
        tr = trim_vehicle(cfg, rotor, FlightCondition.from_user(speed_kn=float(v)))
        assert tr.converged and tr.residual <= 1e-6, v
        assert math.isfinite(tr.power)
    with pytest.raises(TrimFailure):
        trim_vehicle(cfg, rotor, FlightCondition.from_user(speed_kn=140.0))
