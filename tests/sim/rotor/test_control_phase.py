"""The control phase angle (sim/rotor/control_phase.py) on a rotor with known hub-moment derivatives and on
the side-by-side UAV's rotor, whose mixing (sim/config/side_by_side.toml) is phased by it."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.rotor.contract import RotorControls, steady_hub_motion
from sim.rotor.control_phase import control_phase


class LinearRotor:
    """Hub moments (L, M) = D (theta1s, theta1c): a flap response lagging the pitch by ``lag``."""

    def __init__(self, lag, gain=100.0):
        # pitch at psi -> flapping peak lag later; theta1s (peak at psi = 90 deg) tilts the disc forward
        # at lag = 90 deg (M < 0 ... by convention here: M = -gain sin(lag) theta1s ...)
        c, s = math.cos(lag), math.sin(lag)
        self.D = gain * np.array([[-c, -s], [s, -c]])

    def periodic_mean(self, hub, controls):
        L, M = self.D @ np.array([controls.theta1s, controls.theta1c])
        return np.array([0.0, 0.0, -1000.0, L, M, 0.0])


@settings(max_examples=30, deadline=None)
@given(st.floats(0.1, 3.0))
def test_phase_of_a_linear_rotor(lag):
    rot = LinearRotor(lag)
    cp = control_phase(rot, steady_hub_motion(0.0, 0.0), RotorControls(0.1, 0.0, 0.0, 40.0))
    d = cp.delta
    L, M = rot.D @ np.array([math.cos(d), math.sin(d)])
    assert abs(L) < 1e-9 * 100 and M == pytest.approx(cp.pitch_moment) and M > 0


def test_uav_mixing_is_phased_by_its_rotor():
    """The side-by-side's forward stick moves (theta1s, theta1c) along the direction of a pure pitching
    moment of its rotor at hover (the full model, both senses of rotation)."""
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor

    cfg = load_aircraft("side_by_side")
    mx = cfg.mixing
    M = mx.matrix_array
    for e in cfg.rotors:
        rot = AeroelasticRotor(cfg, sense=e.sense)
        cp = control_phase(rot, steady_hub_motion(0.0, 0.0),
                           RotorControls(math.radians(9.25), 0.0, 0.0, cfg.main_rotor.omega), tol=1e-9,
                           per_tol=1e-6)
        col = np.array([M[mx.row(f"{e.name}.theta1s"), 1], M[mx.row(f"{e.name}.theta1c"), 1]])
        want = -np.array([math.cos(cp.delta), math.sin(cp.delta)])  # forward stick: nose down
        assert np.dot(col / np.linalg.norm(col), want) > math.cos(math.radians(0.5))
