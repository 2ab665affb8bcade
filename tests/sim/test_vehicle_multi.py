"""The side-by-side UAV as a whole: hub kinematics and loads of every rotor (sim/vehicle.py), trim in the
inceptors (sim/trim/aircraft.py), linear models with the rotors' flap, lag and inflow in multi-blade
coordinates (sim/rotor/mbc.py, sim/linearize_multi.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.core import state as S
from sim.rotor.contract import steady_hub_motion
from sim.rotor.mbc import MultiBladeRotor, _Transform, mbc_matrix
from sim.trim import FlightCondition
from sim.trim.aircraft import trim_aircraft
from sim.vehicle import Vehicle, make_rotors

UAV = load_aircraft("side_by_side")


@settings(max_examples=40, deadline=None)
@given(nb=st.integers(2, 6), psi=st.floats(-10.0, 10.0), seed=st.integers(0, 1000))
def test_mbc_transform_is_invertible_with_its_derivatives(nb, psi, seed):
    T, dT, ddT = mbc_matrix(nb, psi)
    assert np.linalg.cond(T) < 10.0
    h = 1e-5
    Tp, Tm = mbc_matrix(nb, psi + h)[0], mbc_matrix(nb, psi - h)[0]
    np.testing.assert_allclose(dT, (Tp - Tm) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(ddT, (Tp - 2 * T + Tm) / h**2, atol=1e-4)
    rng = np.random.default_rng(seed)
    n = 2
    tr = _Transform(nb, n, psi, 40.0)
    Y = rng.normal(size=2 * nb * n + 3)
    np.testing.assert_allclose(tr.to_mbc(tr.to_blades(Y)), Y, atol=1e-10)


def test_hub_motion_and_loads_of_each_rotor():
    """Rolling at p about the CG: each hub moves vertically at -p y (body z down); a thrust T on both rotors
    makes no roll moment, a thrust on one rolls the aircraft by T |y|."""
    veh = Vehicle(UAV, make_rotors(UAV, "full"))
    x = S.new_state(vel_body=np.zeros(3), quat=np.array([1.0, 0, 0, 0]), rates=np.array([0.5, 0, 0]))
    hubs = veh.hub_motions(x, np.zeros(S.N_STATE))
    for h, e in zip(hubs, UAV.rotors, strict=True):
        assert h.vel[2] == pytest.approx(0.5 * e.position[1])
    T = 100.0
    both = veh.body_loads([np.array([0, 0, -T, 0, 0, 0.0]), np.array([0, 0, -T, 0, 0, 0.0])])
    assert both[2] == pytest.approx(-2 * T) and abs(both[3]) < 1e-12
    right = veh.body_loads([np.zeros(6), np.array([0, 0, -T, 0, 0, 0.0])])
    assert right[3] == pytest.approx(-T * 0.645)  # lift on the right rolls left


def test_load_transform_is_the_loops_sum_of_rotor_loads():
    """The linear model's load map T_i = [[S^T, 0], [r x S^T, S^T]] is the flight kernel's
    shaft-to-body transform (sim.core.airframe.shaft_to_body_loads), here with a tilted shaft."""
    from sim.conventions import body_to_shaft_dcm
    from sim.linearize_multi import load_transform

    Sm, r = body_to_shaft_dcm(math.radians(7.0)), np.array([0.3, -0.645, 0.066])
    rx = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    T = np.zeros((6, 6))
    T[:3, :3], T[3:, :3], T[3:, 3:] = Sm.T, rx @ Sm.T, Sm.T
    np.testing.assert_allclose(load_transform(Sm, r), T, atol=1e-15)


@settings(max_examples=30, deadline=None)
@given(inc=st.tuples(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-0.2, 1.2), st.floats(-1.2, 1.2)))
def test_actuator_channels_are_the_mixing(inc):
    """The flight kernel's channels (lo + (g0 + G u) (hi - lo), held in range, inceptors clipped) give the
    mixing's pitches of every rotor (Vehicle.pitches)."""
    veh = Vehicle(UAV, make_rotors(UAV, "rom"))
    ch = veh.actuator_channels()
    u = np.clip(np.array(inc), [-1, -1, 0, -1], [1, 1, 1, 1])
    kernel = np.clip(ch.lo + (ch.g0 + ch.G @ u) * (ch.hi - ch.lo), ch.lo, ch.hi)
    np.testing.assert_allclose(kernel, veh.channel_pitches(u), atol=1e-14)
    assert ch.names == ("left_theta0", "left_theta1s", "left_theta1c", "right_theta0", "right_theta1s",
                        "right_theta1c")


@pytest.fixture(scope="module")
def hover():
    rotors = make_rotors(UAV, "full")
    wrapped = [MultiBladeRotor(r, prefix=f"{e.name}_") for r, e in zip(rotors, UAV.rotors, strict=True)]
    veh = Vehicle(UAV, wrapped)
    return veh, trim_aircraft(UAV, veh, FlightCondition(speed=0.0))


def test_hover_trim_is_symmetric_and_carries_the_weight(hover):
    veh, tr = hover
    assert tr.converged and tr.residual < 1e-6
    left, right = tr.rotor_loads
    np.testing.assert_allclose(right, left * [1, -1, 1, -1, 1, -1], atol=1e-6 * abs(left[2]))
    g = 9.80665
    blades = 2 * 3 * np.trapezoid(np.interp(np.linspace(0.01485, 1, 2001), UAV.blade.stations,
                                            UAV.blade.mass_per_length), np.linspace(0.01485, 1, 2001) * 0.505)
    assert -(left[2] + right[2]) == pytest.approx((UAV.vehicle.mass - blades) * g, rel=1e-6)
    assert tr.inceptors[0] == pytest.approx(0.0, abs=1e-9) and tr.inceptors[3] == pytest.approx(0.0, abs=1e-9)
    assert tr.rotor_powers[0] == pytest.approx(tr.rotor_powers[1]) and tr.rotor_powers[0] > 0


def test_isolated_rotor_mbc_model_in_hover():
    """The full rotor's MBC model in hover: with the inflow held, each cyclic pair is its collective mode
    shifted by +-i Omega (an isotropic rotor); the lag roots are those of the rigid lag hinge with its
    damper, s^2 + (c / I) s + nu^2 Omega^2 = 0; every pole is stable with the inflow free too."""
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor
    from sim.rotor.aeroelastic.trim import trim_rotor

    rot = MultiBladeRotor(AeroelasticRotor(UAV))
    hub = steady_hub_motion(0.0, 0.0)
    tr = trim_rotor(rot.rotor, hub, 96.36)
    A, B, C, D = rot.linear_model(hub, tr.controls)
    assert np.all(np.linalg.eigvals(A).real < 0)
    names = rot.linear_state_names
    blade = [k for k, n in enumerate(names) if not n.startswith("lambda")]
    coll = [k for k, n in enumerate(names) if n.endswith("_0") or n.endswith("_0_dot")]
    lam_b = np.linalg.eigvals(A[np.ix_(blade, blade)])
    lam_c = np.linalg.eigvals(A[np.ix_(coll, coll)])
    om = UAV.main_rotor.omega
    for r in lam_c:
        for shift in (om, -om):
            assert np.min(np.abs(lam_b - (r + 1j * shift))) < 2e-3 * abs(r + 1j * shift)
    md = rot.rotor.model.modes
    i = md.kinds.index("lag")
    for r in np.roots([1.0, md.C[i, i], md.freqs[i] ** 2]):  # lag: little aerodynamics
        assert np.min(np.abs(lam_c - r)) < 0.01 * abs(r)


def test_hover_linear_model_with_rotor_states(hover):
    """38 states; the rotor modes named, each rotor's pair symmetric/antisymmetric; the reduced model of
    the rotor-state model close to the quasi-static one."""
    from sim.linearize_multi import linearize_multi

    veh, tr = hover
    lm = linearize_multi(UAV, veh, tr, rotor_states=True, check=False)
    assert lm.full.A.shape == (38, 38) and list(lm.full.input_labels) == [
        "stick_lat", "stick_lon", "collective", "pedal"]
    names = {(m.name, m.rotor) for m in lm.full_modes}
    for n in ("collective flap", "regressive flap", "advancing flap", "collective lag", "cyclic lag",
              "inflow, uniform"):
        assert (n, "symmetric") in names and (n, "antisymmetric") in names, n
    d = lm.as_dict()
    rotor_modes = [m for m in d["full"]["modes"] if "rotor" in m]
    assert len(rotor_modes) == 18  # per rotor: 3 flap, 4 lag (2 collective roots, 2 cyclic pairs), 2 inflow
    qs = linearize_multi(UAV, veh, tr, rotor_states=False, check=False)
    for name in ("roll subsidence", "pitch subsidence"):
        a, b = lm.mode(name), qs.mode(name)
        assert a is not None and b is not None
        assert a.eigenvalue.real == pytest.approx(b.eigenvalue.real, rel=0.25)


@pytest.mark.slow
def test_trim_from_hover_to_top_speed_with_the_full_rotors():
    rotors = make_rotors(UAV, "full")
    x0 = None
    pitch = []
    for V in (0.0, 10.0, 20.0, 25.0):
        tr = trim_aircraft(UAV, rotors, FlightCondition(speed=V), x0=x0)
        x0 = np.r_[tr.inceptors, tr.phi, tr.theta, tr.psi, 0.0]
        assert tr.converged
        pitch.append(tr.theta)
    assert pitch[0] == pytest.approx(0.0, abs=1e-6) and pitch[-1] < math.radians(-3.0)  # nose down with speed
    assert np.all(np.diff(pitch) < 0)
