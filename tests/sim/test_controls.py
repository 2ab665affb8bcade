"""Controls: mapping endpoints equal the config ranges, directions, limits, rate limits, inverse mapping;
the kernel against a NumPy twin."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.controls import Actuators, Controls, command_pitch, control_params, inceptors_for
from sim.core.actuators import STATUS_CLIPPED, STATUS_NAN, STATUS_OK, actuator_step, inceptors_to_pitch

CFG = load_aircraft()
CP = control_params(CFG)
CR = CFG.main_rotor.control_range
D = math.radians


def test_config_ranges_of_the_bo105():
    np.testing.assert_allclose(CR.collective, (D(-2), D(16)))
    np.testing.assert_allclose(CFG.tail_rotor.collective_range, (D(-8), D(20)))
    assert CR.actuator_rate == pytest.approx(D(60))


@pytest.mark.parametrize(
    "inc, index, value",
    [
        ((0, 0, 0.0, 0), 0, CR.collective[0]),  # lever down
        ((0, 0, 1.0, 0), 0, CR.collective[1]),  # lever up
        ((0, 1.0, 0.5, 0), 1, CR.longitudinal_cyclic[0]),  # stick forward -> theta1s most negative
        ((0, -1.0, 0.5, 0), 1, CR.longitudinal_cyclic[1]),
        ((1.0, 0, 0.5, 0), 2, CR.lateral_cyclic[0]),  # stick right -> theta1c low (disc tilts right)
        ((-1.0, 0, 0.5, 0), 2, CR.lateral_cyclic[1]),
        ((0, 0, 0.5, 1.0), 3, CFG.tail_rotor.collective_range[0]),  # right pedal -> least tail thrust
        ((0, 0, 0.5, -1.0), 3, CFG.tail_rotor.collective_range[1]),
    ],
)
def test_mapping_endpoints_equal_config_ranges(inc, index, value):
    assert command_pitch(CP, *inc)[index] == pytest.approx(value, abs=1e-15)


def test_centre_positions_map_to_mid_range():
    p = command_pitch(CP, 0.0, 0.0, 0.5, 0.0)
    np.testing.assert_allclose(p, 0.5 * (CP.lo + CP.hi), atol=1e-15)


def test_out_of_range_inceptors_are_clipped():
    out = np.empty(4)
    st_ = inceptors_to_pitch(np.array([3.0, -2.0, 1.5, -7.0]), CP, out)
    assert st_ == STATUS_CLIPPED
    # lever up, stick aft (theta1s high), stick right (theta1c low), left pedal (tail pitch high)
    np.testing.assert_allclose(out, [CP.hi[0], CP.hi[1], CP.lo[2], CP.hi[3]])
    assert inceptors_to_pitch(np.array([0.1, 0.2, 0.3, 0.4]), CP, out) == STATUS_OK


def test_rate_limit_and_hold_on_nan():
    act = Actuators(CP, command_pitch(CP, 0.0, 0.0, 0.0, 0.0))
    dt = 0.005
    rate = CP.rate[0]
    span = CP.hi[0] - CP.lo[0]
    n_full = int(math.ceil(span / (rate * dt)))
    c = None
    for k in range(n_full - 1):
        c = act.step(0.0, 0.0, 1.0, 0.0, dt, source="test", t=k * dt)
        assert c.theta0 == pytest.approx(CP.lo[0] + (k + 1) * rate * dt, abs=1e-12)
    c = act.step(0.0, 0.0, 1.0, 0.0, dt)
    assert c.theta0 == pytest.approx(CP.hi[0], abs=1e-15)  # reached, not overshot
    assert isinstance(c, Controls) and c.collective == 1.0 and c.source == "scenario"
    held = act.pitch.copy()
    with pytest.raises(ValueError, match="non-finite inceptor from 'mavlink' at t = 2.5"):
        act.step(float("nan"), 0.0, 0.5, 0.0, dt, source="mavlink", t=2.5)
    np.testing.assert_array_equal(act.pitch, held)


def test_actuator_kernel_status_and_limits():
    pitch = CP.hi.copy()
    cmd = np.empty(4)
    assert actuator_step(np.array([np.nan, 0, 0, 0]), pitch, 0.01, CP, cmd) == STATUS_NAN
    np.testing.assert_array_equal(pitch, CP.hi)
    assert actuator_step(np.array([-5.0, -5.0, 5.0, -5.0]), pitch, 0.01, CP, cmd) == STATUS_CLIPPED
    np.testing.assert_array_equal(pitch, CP.hi)  # stays on the stop


inc = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(0, 1), st.floats(-1, 1))


@settings(max_examples=200, deadline=None)
@given(inc)
def test_inverse_mapping_round_trip_and_numpy_twin(i):
    p = command_pitch(CP, *i)
    # twin: linear interpolation between the end stops, as np.interp
    twin = [np.interp(i[2], [0, 1], [CP.lo[0], CP.hi[0]]),
            np.interp(i[1], [-1, 1], [CP.hi[1], CP.lo[1]]),
            np.interp(i[0], [-1, 1], [CP.hi[2], CP.lo[2]]),
            np.interp(i[3], [-1, 1], [CP.hi[3], CP.lo[3]])]
    np.testing.assert_allclose(p, twin, atol=1e-14)
    back = inceptors_for(CP, *p)
    np.testing.assert_allclose(back, i, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(inc, inc, st.floats(1e-4, 0.1))
def test_rate_limited_step_twin(i0, i1, dt):
    pitch = command_pitch(CP, *i0)
    ref = pitch.copy()
    cmd = np.empty(4)
    actuator_step(np.array(i1), pitch, dt, CP, cmd)
    target = command_pitch(CP, *i1)
    ref = np.clip(ref + np.clip(target - ref, -CP.rate * dt, CP.rate * dt), CP.lo, CP.hi)
    np.testing.assert_allclose(pitch, ref, atol=1e-15)


def test_inceptors_for_rejects_pitch_outside_range():
    with pytest.raises(ValueError, match="theta0_tail = 25.000 deg outside its range -8.00 .. 20.00 deg"):
        inceptors_for(CP, D(5), 0.0, 0.0, D(25))
