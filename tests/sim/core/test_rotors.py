"""The compiled rotor interface (sim/core/rotors.py) against NumPy twins written from its docstring: the
mirror image of a rotor turning the other way, the rate low-pass of a time-marching rotor, and one frame of
a list of two rotors (the Bo-105 ROM entered twice, at mirrored positions, turning opposite ways) against
the rotor objects stepped one by one through their contract."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.airframe import airframe_params
from sim.config.aircraft import load_aircraft
from sim.conventions import quat_to_dcm
from sim.core import state as S
from sim.core.rotors import (
    N_TRACE,
    RS_OK,
    mirror_hub_motion,
    mirror_loads,
    rate_filter_apply,
    rate_filter_coefficients,
    step_rotors,
)
from sim.rotor.contract import HubMotion, RotorControls
from sim.rotor.kernel import RotorRateFilter, RotorSpec, kernel_rotors
from sim.rotor.rom import RomRotor
from tests.sim.core.rom_synthetic import make_flyable_db

CFG = load_aircraft()
AP = airframe_params(CFG)
OMEGA = CFG.main_rotor.omega
DT = 0.005
M_Y = np.diag([1.0, -1.0, 1.0])  # the reflection y -> -y (shaft axes)

finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(deadline=None)  # the first call compiles
@given(st.lists(finite, min_size=14, max_size=14))
def test_mirror_of_the_hub_motion_reflects_vectors_and_pseudovectors(v):
    """Velocities and accelerations are vectors (M v), angular rates and accelerations pseudo-vectors
    (det(M) M w = -M w); density and speed of sound unchanged; twice is the identity."""
    hm = np.array(v)
    got = hm.copy()
    mirror_hub_motion(got)
    want = np.r_[M_Y @ hm[0:3], -M_Y @ hm[3:6], M_Y @ hm[6:9], -M_Y @ hm[9:12], hm[12:14]]
    assert np.array_equal(got, want)
    mirror_hub_motion(got)
    assert np.array_equal(got, hm)


@settings(deadline=None)
@given(st.lists(finite, min_size=6, max_size=6))
def test_mirror_of_the_loads_reflects_the_force_and_the_moment(v):
    f = np.array(v)
    got = f.copy()
    mirror_loads(got)
    assert np.array_equal(got, np.r_[M_Y @ f[0:3], -M_Y @ f[3:6]])


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=30, max_size=30))
def test_rate_filter_kernel_is_the_python_filter(u):
    """sim.core.rotors.rate_filter_apply = sim.rotor.kernel.RotorRateFilter (the loop's filter before it
    was compiled), bit for bit, started at the first input."""
    c = rate_filter_coefficients(DT)
    y, on = np.zeros((3, 2)), np.zeros(1, np.int64)
    twin = RotorRateFilter(DT)
    seq = np.array(u).reshape(10, 3)
    for r in seq:
        a, b = r.copy(), r.copy()
        rate_filter_apply(c, y, on, a)
        twin.apply(b)
        assert np.array_equal(a, b)


def _hub_motion_twin(x, xdot, wind, r_hub, Sm):
    """Hub motion at a hub (vectors): v_hub = v + w x r - wind - (body), a = v' + w x v + w' x r + w x (w x r)
    - g (no angular acceleration given: xdot's is zeroed by the caller), in shaft axes; density from ISA."""
    from sim.core.atmosphere import atmosphere

    R = quat_to_dcm(x[S.QUAT])
    v, w = x[S.VEL], x[S.RATES]
    vh = v + np.cross(w, r_hub) - R.T @ wind
    a = xdot[S.VEL] + np.cross(w, v) + np.cross(xdot[S.RATES], r_hub) + np.cross(w, np.cross(w, r_hub))
    a = a - R.T @ np.array([0.0, 0.0, AP.rb.g])
    _, _, rho, snd = atmosphere(AP.altitude0 - x[S.I_ZD], AP.dT)
    return np.r_[Sm @ vh, Sm @ w, Sm @ a, Sm @ xdot[S.RATES], rho, snd]


def test_two_mirrored_rotors_are_the_rotors_stepped_one_by_one():
    """A list of two ROM rotors (the same database) at mirrored positions y = +-2 m turning opposite ways:
    each gets the hub motion at its own hub (the centred coupling: the state predicted at mid-frame, no
    angular acceleration), mirrored for the one turning the other way, and its loads come back mirrored;
    what the airframe holds is the sum of the step-mean loads about O, in body axes. Against RomRotor.step
    of two other rotor objects on the twin's hub motions, and NumPy for the sum. In a symmetric state (no
    sideslip, roll or yaw) the two rotors see the same inputs and the side force, roll and yaw moments
    cancel."""
    db = make_flyable_db(seed=3)
    Sm = np.array(AP.body_to_shaft)
    r0 = np.array(AP.r_hub) + np.array([0.0, 2.0, 0.0])
    r1 = np.array(AP.r_hub) + np.array([0.0, -2.0, 0.0])
    specs = [RotorSpec("left", RomRotor(db), r0, Sm, 1, (0, 1, 2), OMEGA),
             RotorSpec("right", RomRotor(db), r1, Sm, -1, (0, 1, 2), OMEGA)]
    kr = kernel_rotors(specs, DT)
    twins = [RomRotor(db), RomRotor(db)]
    wind = np.array([1.0, -0.5, 0.2])
    pitch = np.array([0.2, -0.02, 0.01, 0.1])
    trace = np.zeros((3, 2, N_TRACE))
    for k, (v, rates, phi) in enumerate((((20.0, 0.0, 1.0), (0.0, 0.03, 0.0), 0.0),
                                         ((20.0, 0.0, 1.0), (0.0, 0.03, 0.0), 0.0),
                                         ((18.0, 2.0, -1.0), (0.04, 0.02, -0.03), 0.05))):
        x = S.new_state(vel_body=v, rates=rates, quat=(np.cos(phi / 2), np.sin(phi / 2), 0.0, 0.0))
        xdot = np.zeros(S.N_STATE)
        xdot[S.I_U], xdot[S.I_W], xdot[S.I_Q] = 0.3, -0.2, -0.3
        if k == 2:  # lateral accelerations too (the symmetric frames have none)
            xdot[S.I_V], xdot[S.I_P], xdot[S.I_R] = 0.1, 0.4, -0.2
        w_ = wind if k == 2 else np.zeros(3)
        code, i = step_rotors(kr.rs, kr.roms, None, x, xdot, w_, np.zeros(3), AP, DT, pitch, trace, k)
        assert (code, i) == (RS_OK, -1)
        body = np.zeros(6)
        xm = x + 0.5 * DT * xdot
        xd = xdot.copy()
        xd[S.I_P:S.I_R + 1] = 0.0
        for j, (spec, twin) in enumerate(zip(specs, twins, strict=True)):
            hm = _hub_motion_twin(xm, xd, w_, spec.r_hub, Sm)
            if spec.sense == -1:
                hm = np.r_[M_Y @ hm[0:3], -M_Y @ hm[3:6], M_Y @ hm[6:9], -M_Y @ hm[9:12], hm[12:]]
            np.testing.assert_allclose(kr.rs.hm[j], hm, rtol=1e-12, atol=1e-12)
            g = kr.rs.hm[j]
            hub = HubMotion(g[0:3].copy(), g[3:6].copy(), g[6:9].copy(), g[9:12].copy(), g[12], g[13])
            end = twin.step(hub, RotorControls(pitch[0], pitch[1], pitch[2], OMEGA), DT)
            held = twin.loads_mean
            if spec.sense == -1:
                end, held = np.r_[M_Y @ end[:3], -M_Y @ end[3:]], np.r_[M_Y @ held[:3], -M_Y @ held[3:]]
            assert np.array_equal(kr.rs.loads[j], end) and np.array_equal(kr.rs.held[j], held)
            assert np.array_equal(trace[k, j, -6:], twin.loads)  # the trace: the model's own frame
            F = Sm.T @ held[:3]
            body += np.r_[F, Sm.T @ held[3:] + np.cross(spec.r_hub, F)]
        np.testing.assert_allclose(kr.rs.body, body, rtol=1e-12, atol=1e-9)
        if k < 2:  # symmetric: the same model inputs, side force, roll and yaw moments cancel
            assert np.array_equal(kr.rs.hm[0], kr.rs.hm[1])
            assert abs(kr.rs.body[1]) < 1e-9 * abs(kr.rs.body[2])
            assert abs(kr.rs.body[3]) < 1e-9 * abs(kr.rs.body[2]) and abs(kr.rs.body[5]) < 1e-6
        else:
            assert not np.array_equal(kr.rs.hm[0], kr.rs.hm[1])


@pytest.mark.parametrize("inflow", ["pitt-peters", "peters-he"])
def test_full_rotor_record_channels_are_its_state_values(inflow):
    """What the kernel records of a full rotor (sim.core.rotors.rotor_state_values) is the rotor object's
    state_values(): azimuth in [0, 2 pi), the Pitt-Peters inflow (or its equivalent of the Peters-He
    states), the modal amplitudes."""
    from sim.core.rotors import rotor_state_values
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor
    from sim.rotor.kernel import full_entry

    rotor = AeroelasticRotor(CFG, inflow=inflow)
    rng = np.random.default_rng(1)
    rotor.y[:] = rng.standard_normal(rotor.n_states) * 0.01
    rotor.clock[:] = (0.3, 17.2)
    kr = kernel_rotors([RotorSpec("main rotor", rotor, np.array(AP.r_hub), np.array(AP.body_to_shaft), 1,
                                  (0, 1, 2), OMEGA)], DT)
    row = np.full(3 + len(rotor.state_channels), np.nan)
    rotor_state_values(kr.rs, None, kr.fulls, row, np.array([3], np.int64))
    assert np.array_equal(row[3:], rotor.state_values())
    assert full_entry(0, rotor, OMEGA, DT).n_sub == kr.fulls[0].n_sub
