"""The 6-DOF rigid body against analytic cases: free fall, torque-free rotation with Ixz, conservation
of energy and momentum, axisymmetric precession; and the kernel against its NumPy twin."""

import math

import numpy as np
import pytest
import twins_airframe as T
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.conventions import G0, euler_to_quat, quat_to_dcm
from sim.core import state as S
from sim.core.integrator import rk4_workspace
from sim.core.rigid_body import rigid_body_derivs, rigid_body_params, rigid_body_step

BO_I = dict(ixx=1433.0, iyy=4973.0, izz=4099.0, ixz=660.0)
ZERO3 = np.zeros(3)


def run(x, rb, h, n, force=ZERO3, moment=ZERO3, every=None):
    work = rk4_workspace(x.shape[0])
    hist = []
    for k in range(n):
        rigid_body_step(x, force, moment, rb, h, work)
        if every and (k + 1) % every == 0:
            hist.append(x.copy())
    return hist


def test_free_fall_matches_half_g_t_squared():
    rb = rigid_body_params(2200.0, **BO_I)
    q = euler_to_quat(0.3, -0.2, 1.0)
    R = quat_to_dcm(q)
    v0_ned = np.array([3.0, -1.0, -4.0])
    x = S.new_state(pos_ned=(1.0, 2.0, -100.0), vel_body=R.T @ v0_ned, quat=q)
    h, n = 0.01, 300
    run(x, rb, h, n)
    t = h * n
    np.testing.assert_allclose(x[S.POS], np.array([1.0, 2.0, -100.0]) + v0_ned * t + [0, 0, 0.5 * G0 * t * t],
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(quat_to_dcm(x[S.QUAT]) @ x[S.VEL], v0_ned + [0, 0, G0 * t], atol=1e-10)
    np.testing.assert_allclose(x[S.QUAT], q, atol=1e-14)


def _energy_momentum(x, rb):
    R = quat_to_dcm(x[S.QUAT])
    v, w = x[S.VEL], x[S.RATES]
    m, c, I = rb.mass, rb.cg, rb.inertia
    vw = np.concatenate([v, w])
    from sim.core.rigid_body import spatial_inertia
    ke = 0.5 * vw @ spatial_inertia(m, I, c) @ vw
    p_ned = x[S.POS]
    v_cg = R @ (v + np.cross(w, c))
    H_world = np.cross(p_ned, m * v_cg) + R @ (I @ w + m * np.cross(c, v))
    z_cg = p_ned[2] + (R @ c)[2]
    return ke, -m * rb.g * z_cg, m * v_cg, H_world


def test_torque_free_rotation_with_ixz_conserves_energy_and_angular_momentum():
    rb = rigid_body_params(2200.0, **BO_I, g=0.0)
    x = S.new_state(quat=euler_to_quat(0.1, 0.2, 0.3), rates=(0.8, -0.5, 0.6))
    ke0, _, _, H0 = _energy_momentum(x, rb)
    hist = run(x, rb, 1e-3, 10000, every=500)
    for xs in hist:
        ke, _, _, H = _energy_momentum(xs, rb)
        assert abs(ke - ke0) / ke0 < 1e-8
        assert np.linalg.norm(H - H0) / np.linalg.norm(H0) < 1e-8
        assert abs(np.linalg.norm(xs[S.QUAT]) - 1.0) < 1e-14
    # the motion is not trivial: the body rates changed a lot (tumbling with the Ixz coupling)
    assert max(np.linalg.norm(xs[S.RATES] - [0.8, -0.5, 0.6]) for xs in hist) > 0.1


def test_axisymmetric_body_precession_rate():
    I1, I3 = 1000.0, 3000.0
    rb = rigid_body_params(500.0, I1, I1, I3, 0.0, g=0.0)
    w_perp, r = 0.3, 1.0
    x = S.new_state(rates=(w_perp, 0.0, r))
    lam = (I3 - I1) / I1 * r  # body-frame precession rate of (p, q)
    H = np.array([I1 * w_perp, 0.0, I3 * r])  # NED (attitude starts at identity)
    prec = np.linalg.norm(H) / I1  # space-frame precession rate of the symmetry axis about H
    h = 1e-3
    hist = run(x, rb, h, 5000, every=1000)
    for k, xs in enumerate(hist):
        t = (k + 1) * 1000 * h
        np.testing.assert_allclose(xs[S.RATES], [w_perp * math.cos(lam * t), w_perp * math.sin(lam * t), r],
                                   atol=1e-10)
        # symmetry axis (body z) in NED: cone about H at a constant angle, swept at rate |H|/I1
        ez = quat_to_dcm(xs[S.QUAT])[:, 2]
        hh = H / np.linalg.norm(H)
        ez0 = np.array([0.0, 0.0, 1.0])
        assert abs(ez @ hh - ez0 @ hh) < 1e-10
        a0 = ez0 - hh * (ez0 @ hh)
        a1 = ez - hh * (ez @ hh)
        ang = math.atan2(np.cross(a0, a1) @ hh, a0 @ a1)
        d = (ang - prec * t + math.pi) % (2 * math.pi) - math.pi
        assert abs(d) < 1e-8


def test_energy_and_momentum_in_gravity_with_cg_offset():
    c = (0.02, -0.01, 0.09)
    rb = rigid_body_params(2075.0, 650.0, 4190.0, 3080.0, 618.0, cg=c)
    x = S.new_state(pos_ned=(0.0, 0.0, -500.0), vel_body=(10.0, 2.0, -5.0),
                    quat=euler_to_quat(0.2, 0.1, -0.4), rates=(0.4, -0.2, 0.3))
    ke0, pe0, P0, _ = _energy_momentum(x, rb)
    h, n = 1e-3, 5000
    hist = run(x, rb, h, n, every=1000)
    for k, xs in enumerate(hist):
        t = (k + 1) * 1000 * h
        ke, pe, P, _ = _energy_momentum(xs, rb)
        assert abs((ke + pe) - (ke0 + pe0)) / ke0 < 1e-9
        P_ref = P0 + rb.mass * np.array([0, 0, G0]) * t
        np.testing.assert_allclose(P, P_ref, rtol=0, atol=1e-7 * abs(P0).max())
        assert abs(pe - pe0) > 1.0 or k == 0  # it does fall: energy is exchanged


def test_quaternion_stays_normalised_under_fast_rotation():
    rb = rigid_body_params(2200.0, **BO_I)
    x = S.new_state(rates=(3.0, -2.0, 4.0))
    run(x, rb, 0.02, 500)
    assert abs(np.linalg.norm(x[S.QUAT]) - 1.0) < 1e-14


def test_extra_state_entries_untouched_by_rigid_step():
    rb = rigid_body_params(2200.0, **BO_I)
    x = S.new_state(rates=(0.1, 0.2, 0.3), lam_tr=0.123)
    run(x, rb, 0.01, 10)
    assert x[S.I_LAM_TR] == 0.123


f = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(st.tuples(*(f,) * 17), st.tuples(f, f, f))
def test_derivs_match_numpy_twin(vals, cg):
    v = np.array(vals)
    q = v[3:7] + np.array([1.5, 0, 0, 0])
    q *= (1.0 + 1e-3 * v[0]) / np.linalg.norm(q)  # slightly off the unit sphere, like an RK4 stage state
    x = np.zeros(S.N_STATE)
    x[S.POS] = v[0:3] * 100
    x[S.QUAT] = q
    x[S.VEL] = v[7:10] * 50
    x[S.RATES] = v[10:13]
    force = np.array([v[13], v[14], v[15]]) * 1e4
    moment = np.array([v[16], -v[13], v[15]]) * 1e4
    c = np.array(cg) * 0.2
    rb = rigid_body_params(2075.0, 650.0, 4190.0, 3080.0, 618.0, cg=c)
    out = np.full(S.N_STATE, np.nan)
    rigid_body_derivs(x, force, moment, rb, out)
    ref = T.rigid_body_derivs(x, force, moment, rb.mass, rb.inertia, c, rb.g)
    np.testing.assert_allclose(out[:13], ref, rtol=1e-10, atol=1e-9)
    assert np.isnan(out[S.I_LAM_TR])  # not written by the rigid body


def test_params_reject_non_positive_inertia():
    with pytest.raises(ValueError, match="positive definite"):
        rigid_body_params(100.0, 10.0, 10.0, 10.0, 20.0)
    with pytest.raises(ValueError, match="mass"):
        rigid_body_params(0.0, 10.0, 10.0, 10.0, 0.0)
