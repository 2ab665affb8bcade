"""The AeroelasticRotor behind the rotor contract: stepping, bad input, divergence handling."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from sim.rotor.aeroelastic.rotor import AeroelasticRotor, RotorDivergence, input_row
from sim.rotor.aeroelastic.trim import TrimError, periodic_state, trim_rotor
from sim.rotor.contract import HubMotion, Rotor, RotorControls, steady_hub_motion


@pytest.fixture(scope="module")
def rotor():
    return AeroelasticRotor()


def hover_controls(rot, theta0_deg=12.0):
    return RotorControls(math.radians(theta0_deg), 0.0, 0.0, rot.model.omega)


def test_implements_the_rotor_contract(rotor):
    assert isinstance(rotor, Rotor)
    rotor.reset()
    hub = steady_hub_motion(0.0, 0.0)
    c = hover_controls(rotor)
    t0 = rotor.clock[0]
    loads = rotor.step(hub, c, 0.005)
    # 0.005 s at 44.4 rad/s is 12.7 deg: 3 sub-steps of at most 5 deg, time advanced exactly
    assert rotor.clock[0] - t0 == pytest.approx(0.005, rel=1e-12)
    assert loads.shape == (6,) and np.all(np.isfinite(loads))
    np.testing.assert_array_equal(loads, rotor.loads)
    assert rotor.torque == loads[5]
    assert rotor.power == pytest.approx(loads[5] * c.omega)
    ch = rotor.state_channels
    vals = rotor.state_values()
    assert len(ch) == len(vals) == 4 + rotor.nb * rotor.n_modes
    assert len({c.name for c in ch}) == len(ch)
    mean = rotor.periodic_mean(hub, c)
    assert mean.shape == (6,) and -mean[2] > 1e4  # thrust up


def test_step_response_to_collective_is_physical(rotor):
    """A collective increase raises thrust (and, with the inflow lag, overshoots first)."""
    hub = steady_hub_motion(0.0, 0.0)
    c = hover_controls(rotor)
    base = periodic_state(rotor, hub, c).mean
    up = RotorControls(c.theta0 + math.radians(1.0), 0.0, 0.0, c.omega)
    T = [-rotor.step(hub, up, 0.01)[2] for _ in range(40)]
    assert max(T) > -base[2] * 1.05
    assert T[-1] > -base[2]
    assert max(T) > T[-1]  # dynamic inflow builds up and reduces the initial overshoot


def test_controls_out_of_range_or_nan_are_rejected(rotor):
    hub = steady_hub_motion(0.0, 0.0)
    with pytest.raises(
        ValueError, match=r"theta0 \(collective\) = 17\.000 deg is outside the range \[-2, 16\]"
    ):
        rotor.step(hub, RotorControls(math.radians(17.0), 0.0, 0.0, rotor.model.omega), 0.01)
    with pytest.raises(ValueError, match=r"theta1s \(longitudinal cyclic\) = nan is not finite"):
        rotor.step(hub, RotorControls(0.1, math.nan, 0.0, rotor.model.omega), 0.01)
    with pytest.raises(ValueError, match=r"theta1c .* outside the range \[-7, 13\.5\]"):
        rotor.march(hub, RotorControls(0.1, 0.0, math.radians(-8.0), rotor.model.omega), 1)
    with pytest.raises(ValueError, match="omega"):
        rotor.step(hub, RotorControls(0.1, 0.0, 0.0, math.nan), 0.01)
    bad_hub = hub._replace(vel=np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="hub motion vel"):
        rotor.step(bad_hub, hover_controls(rotor), 0.01)
    with pytest.raises(ValueError, match="hub motion rho"):
        rotor.step(hub._replace(rho=0.0), hover_controls(rotor), 0.01)
    rows = np.repeat(input_row(hub, hover_controls(rotor))[None, :], 11, axis=0)
    rows[7, 14] = math.radians(20.0)
    with pytest.raises(ValueError, match=r"input row 7 is outside"):
        rotor.run_rows(rows, 10, 0.001)


def test_diverging_run_names_time_blade_quantity_and_keeps_history():
    """A 30 deg azimuth step is beyond the RK4 stability limit of the 7.9/rev flap mode: the run
    diverges; the error names the time, the blade and the mode and the steps done are kept."""
    rot = AeroelasticRotor(dpsi_deg=30.0)
    hub = steady_hub_motion(0.0, 0.0)
    c = hover_controls(rot)
    with pytest.raises(RotorDivergence) as ei:
        rot.march(hub, c, 2000)
    e = ei.value
    msg = str(e)
    assert re.match(
        r"t = \d+\.\d{4} s \(step \d+\): blade [1-4] (flap|lag|torsion) mode \d diverged \(\|q\| = ", msg
    ), msg
    n = len(e.result)
    assert 1 < n < 2000
    assert e.time == pytest.approx(e.result.t[-1])
    assert e.blade in (1, 2, 3, 4)
    assert np.all(np.isfinite(e.result.hub[: n - 1]))  # everything before the last step is kept
    # the same through the contract's step(): the error carries the sub-steps of the failing call
    rot.reset()
    with pytest.raises(RotorDivergence, match=r"blade [1-4] (flap|lag|torsion) mode \d diverged"):
        for _ in range(2000):
            rot.step(hub, c, 0.05)


def test_trim_failure_is_clear():
    rot = AeroelasticRotor()
    hub = steady_hub_motion(0.0, 0.0)
    # 60 kN is far beyond what 16 deg of collective gives in hover
    with pytest.raises(TrimError, match=r"did not converge .* controls at their limits: theta0"):
        trim_rotor(rot, hub, 60e3, max_iter=4)


def test_reset_rejects_bad_state(rotor):
    with pytest.raises(ValueError, match="trim state"):
        rotor.reset(np.zeros(3))
    hub = HubMotion(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), 1.225, 340.0)
    rotor.reset()
    rotor.step(hub, hover_controls(rotor), 0.001)
    st = rotor.get_state()
    rotor.reset(st)
    np.testing.assert_array_equal(rotor.y, st["y"])
