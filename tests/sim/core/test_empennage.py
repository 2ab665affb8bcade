"""Tailplane and fin: lift slope, CL limit, smooth stall, flat plate at 90 deg, load directions and
rate damping; against a NumPy twin."""

import math

import numpy as np
import pytest
import twins_airframe as T
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.core.empennage import FIN, TAILPLANE, surface_coeffs, surface_loads, surface_params, wake_factor

CFG = load_aircraft()
TP = surface_params(CFG.tailplane, TAILPLANE)
FN = surface_params(CFG.fin, FIN)


@pytest.mark.parametrize("sp", [TP, FN], ids=["tailplane", "fin"])
def test_lift_slope_at_zero_and_in_reverse_flow(sp):
    h = 1e-6
    for a0 in (0.0, math.pi):
        slope = (surface_coeffs(a0 + h, sp)[0] - surface_coeffs(a0 - h, sp)[0]) / (2 * h)
        assert slope == pytest.approx(sp.lift_slope, rel=1e-6)
    assert surface_coeffs(0.0, sp) == (0.0, sp.cd0)


@pytest.mark.parametrize("sp", [TP, FN], ids=["tailplane", "fin"])
def test_cl_limit_and_stall(sp):
    a = np.linspace(-math.pi, math.pi, 20001)
    cl = np.array([surface_coeffs(x, sp)[0] for x in a])
    assert np.all(np.abs(cl) <= sp.cl_max)
    assert cl.max() > 0.75 * sp.cl_max  # the limit is approached before the stall
    # continuous everywhere: the largest step on this grid is bounded by a finite slope (the steepest
    # is the stall break, about 3 times the lift slope), and halves with the grid spacing
    d1 = np.max(np.abs(np.diff(cl)))
    assert d1 < 4.0 * sp.lift_slope * (a[1] - a[0])
    cl2 = np.array([surface_coeffs(x, sp)[0] for x in np.linspace(-math.pi, math.pi, 40001)])
    assert np.max(np.abs(np.diff(cl2))) < 0.55 * d1
    # stalled: flat plate at 90 deg, lift falls after the maximum
    cl90, cd90 = surface_coeffs(math.pi / 2, sp)
    assert abs(cl90) < 1e-12 and cd90 == pytest.approx(sp.cd0 + sp.c_n)
    i_max = int(np.argmax(cl))
    assert a[i_max] < sp.alpha_stall + sp.stall_width
    assert surface_coeffs(math.radians(60.0), sp)[0] < 0.6 * cl.max()


@settings(max_examples=200, deadline=None)
@given(st.floats(-20, 20))
def test_cl_bounded_for_any_angle(alpha):
    for sp in (TP, FN):
        cl, cd = surface_coeffs(alpha, sp)
        assert abs(cl) <= sp.cl_max and sp.cd0 <= cd <= sp.cd0 + sp.c_n + 1e-12


def _loads(sp, v, rho=1.225):
    out = np.empty(6)
    a = surface_loads(v[0], v[1], v[2], rho, sp, out)
    return out, a


def test_tailplane_directions_and_pitch_damping():
    V = 50.0
    out, a = _loads(TP, (V, 0.0, 0.0))
    q = 0.5 * 1.225 * V * V
    cl, cd = surface_coeffs(TP.incidence, TP)
    assert a == pytest.approx(TP.incidence)
    np.testing.assert_allclose(out[[0, 1, 2]], [-q * TP.area * cd, 0.0, -q * TP.area * cl], rtol=1e-12)
    assert out[4] < 0.0  # lift up behind the CG: nose-down moment
    # pitch rate q > 0: the tailplane moves down, more lift, a nose-down (damping) moment
    qrate = 0.2
    w_tail = -qrate * TP.r[0]
    out_q, _ = _loads(TP, (V, 0.0, w_tail))
    assert out_q[4] < out[4]


def test_fin_directions_weathercock_and_incidence_sign():
    V = 50.0
    out, a = _loads(FN, (V, 0.0, 0.0))
    assert a == pytest.approx(FN.incidence)
    assert out[1] > 0.0  # positive incidence: side force to starboard at zero sideslip
    assert out[5] < 0.0  # ... behind the CG: nose left, unloading the tail rotor
    out_b, _ = _loads(FN, (V, 5.0, 0.0))  # sideslip to starboard
    assert out_b[1] < out[1] and out_b[5] > out[5]  # restoring: force to port, nose right


vel = st.floats(-80, 80)


@settings(max_examples=200, deadline=None)
@given(vel, vel, vel, st.sampled_from([0, 1]))
def test_loads_match_numpy_twin(u, v, w, k):
    sp = (TP, FN)[k]
    out, a = _loads(sp, (u, v, w), rho=1.1)
    ref, a_ref = T.surface_loads((u, v, w), 1.1, sp)
    np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-8)


def test_wake_factor_geometry():
    R = 4.91
    # hover: a point 2 m aft and 1.48 m below the hub is under the disc; the Bo-105 tailplane
    # (4.48 m aft, 0.43 m inside the tip) is in the smooth edge zone
    assert wake_factor(-2.0, 0.0, 1.48, 0.0, 0.0, 0.0, 10.0, R) > 0.99
    assert 0.5 < wake_factor(-4.48, 0.0, 1.48, 0.0, 0.0, 0.0, 10.0, R) < 0.9
    # sideways symmetric
    left = wake_factor(0.0, -2.0, 1.48, 0.0, 0.0, 0.0, 10.0, R)
    assert wake_factor(0.0, 2.0, 1.48, 0.0, 0.0, 0.0, 10.0, R) == left
    # fast forward flight: the wake passes below the tail
    assert wake_factor(-4.48, 0.0, 1.48, 60.0, 0.0, 0.0, 3.0, R) < 0.05
    # a point far outside the disc and upward flow through the disc: no wake
    assert wake_factor(-10.0, 0.0, 1.48, 0.0, 0.0, 0.0, 10.0, R) < 1e-3
    assert wake_factor(-4.48, 0.0, 1.48, 0.0, 0.0, 20.0, 10.0, R) == 0.0
