"""The assembled airframe: kernel against the NumPy twin, hub-load transform, mass bookkeeping,
direction conventions (right pedal), wind invariance, hub motion for the rotor contract, RK4 step."""

import dataclasses
import math

import numpy as np
import pytest
import twins_airframe as T
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.airframe import airframe_params, blade_mass_properties, derivs, hub_motion, hub_motion_array
from sim.config.aircraft import load_aircraft
from sim.controls import command_pitch, control_params
from sim.conventions import G0, body_to_shaft_dcm, euler_to_quat, quat_to_dcm
from sim.core import state as S
from sim.core.airframe import DIAG_NAMES, N_DIAG, airframe_step, airframe_work
from sim.core.tail_rotor import steady_inflow

CFG = load_aircraft()
AP = airframe_params(CFG)
AP_WASH = airframe_params(CFG, tail_downwash=1.5, fuselage_downwash=1.0)
CFG_CG = dataclasses.replace(CFG, vehicle=dataclasses.replace(CFG.vehicle, cg_offset_x=0.12,
                                                               cg_offset_y=-0.05))
AP_CG = airframe_params(CFG_CG)  # the CG moved 0.12 m forward and 0.05 m left of the data's point
DI = {n: i for i, n in enumerate(DIAG_NAMES)}
HOVER_HUB = np.array([0.0, 0.0, -2200.0 * G0, 0.0, 0.0, 8000.0])


def test_blade_mass_bookkeeping():
    bm = blade_mass_properties(CFG)
    m0, R = 6.46, 4.91
    assert bm.mass_per_blade == pytest.approx(m0 * 0.98 * R, rel=1e-12)
    assert bm.mass == pytest.approx(4 * m0 * 0.98 * R, rel=1e-12)  # 124.3 kg
    assert bm.second_moment_per_blade == pytest.approx(m0 * R**3 * (1 - 0.02**3) / 3, rel=1e-6)
    rb = AP.rb
    assert rb.mass == pytest.approx(2200.0 - bm.mass)
    # the whole vehicle's CG stays at the reference point, its inertia is the published one
    np.testing.assert_allclose(rb.mass * rb.cg + bm.mass * AP.r_hub, 0.0, atol=1e-12)
    I_vehicle = np.array([[1433.0, 0, -660.0], [0, 4973.0, 0], [-660.0, 0, 4099.0]])
    # default: the blades' rotational inertia stays in the rigid body (the loop gives the rotor no angular
    # acceleration); optionally it is removed and left to the rotor's hub loads
    np.testing.assert_allclose(rb.inertia, I_vehicle, atol=1e-9)
    rb_sub = airframe_params(CFG, subtract_blade_inertia=True).rb
    np.testing.assert_allclose(rb_sub.inertia + bm.inertia_body, I_vehicle, atol=1e-9)
    full = airframe_params(CFG, subtract_blades=False)
    assert full.rb.mass == 2200.0 and np.all(full.rb.cg == 0.0)
    np.testing.assert_allclose(full.rb.inertia, I_vehicle)


def test_hub_loads_move_to_body_axes_at_the_cg():
    thrust = 20000.0
    x = S.new_state()
    hub = np.array([0.0, 0.0, -thrust, 0.0, 0.0, 0.0])
    _, d = derivs(AP, x, hub, 0.0)
    tilt = CFG.vehicle.shaft_tilt_forward
    F = np.array([d[DI["hub_X"]], d[DI["hub_Y"]], d[DI["hub_Z"]]])
    np.testing.assert_allclose(F, [thrust * math.sin(tilt), 0.0, -thrust * math.cos(tilt)], rtol=1e-12)
    # thrust tilted forward, hub above and aft of the CG: nose-down pitching moment
    M_expected = (-1.48 * thrust * math.sin(tilt)) - (-0.08) * (-thrust * math.cos(tilt))
    assert d[DI["hub_M"]] == pytest.approx(M_expected, rel=1e-12) and M_expected < 0
    # a pure shaft torque (the reaction of the anticlockwise rotor) yaws the nose right
    _, d = derivs(AP, x, np.array([0, 0, 0, 0, 0, 5000.0]), 0.0)
    assert d[DI["hub_N"]] == pytest.approx(5000.0 * math.cos(tilt))
    assert d[DI["hub_L"]] == pytest.approx(-5000.0 * math.sin(tilt))
    assert d[DI["mr_power"]] == pytest.approx(5000.0 * CFG.main_rotor.omega)


def test_right_pedal_gives_nose_right_yaw_acceleration():
    cp = control_params(CFG)
    ap = airframe_params(CFG, tr_dynamic=False)
    x = S.new_state()
    r_dot = []
    for pedal in (-0.5, 0.0, 0.5):
        th_tail = command_pitch(cp, 0.0, 0.0, 0.5, pedal)[3]
        xd, _ = derivs(ap, x, HOVER_HUB, th_tail)
        r_dot.append(xd[S.I_R])
    assert r_dot[0] < r_dot[1] < r_dot[2]  # right pedal (+) -> yaw acceleration to the right (+)


def test_wind_is_galilean_for_the_air_loads():
    q = euler_to_quat(0.1, 0.05, 0.7)
    R = quat_to_dcm(q)
    v_b = np.array([30.0, 2.0, 1.0])
    x1 = S.new_state(vel_body=v_b, quat=q, rates=(0.1, -0.05, 0.2), lam_tr=0.05)
    x2 = S.new_state(vel_body=(0, 0, 0), quat=q, rates=(0.1, -0.05, 0.2), lam_tr=0.05)
    xd1, d1 = derivs(AP, x1, HOVER_HUB, 0.15)
    xd2, d2 = derivs(AP, x2, HOVER_HUB, 0.15, wind_ned=-(R @ v_b) * 0.5, gust_body=-0.5 * v_b)
    np.testing.assert_allclose(d1[:30], d2[:30], rtol=1e-10, atol=1e-8)
    np.testing.assert_allclose(xd1[S.I_LAM_TR], xd2[S.I_LAM_TR], rtol=1e-10)


f1 = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(st.tuples(*(f1,) * 20), st.sampled_from(("plain", "wash", "cg")))
def test_derivs_match_numpy_twin(v, variant):
    v = np.array(v)
    ap = {"plain": AP, "wash": AP_WASH, "cg": AP_CG}[variant]
    q = v[0:4] + np.array([2.0, 0, 0, 0])
    x = S.new_state(pos_ned=(0.0, 0.0, -1000.0 * (v[4] + 1.0)), vel_body=v[5:8] * np.array([70, 15, 15]),
                    quat=q, rates=v[8:11] * 0.5, lam_tr=0.05 + 0.05 * v[11])
    hub = np.array([1000 * v[12], 800 * v[13], -21000 + 3000 * v[14], 2000 * v[15], 3000 * v[16], 9000.0])
    wind = v[17:20] * 10
    gust = v[[19, 17, 18]] * 3
    v_i = 10.0 + 5 * v[12]
    xd, _ = derivs(ap, x, hub, 0.1 + 0.1 * v[13], wind, gust, v_i)
    ref = T.airframe_derivs(x, hub, 0.1 + 0.1 * v[13], wind, gust, v_i, ap, CFG.fuselage)
    np.testing.assert_allclose(xd, ref, rtol=1e-7, atol=1e-7)


def test_tail_downwash_option_pushes_the_tail_down_in_hover():
    x = S.new_state()
    _, d0 = derivs(AP, x, HOVER_HUB, 0.15, v_i=10.0)
    _, d1 = derivs(AP_WASH, x, HOVER_HUB, 0.15, v_i=10.0)
    assert d0[DI["tp_Z"]] == 0.0 and d0[DI["wake_tp"]] == 0.0
    assert d1[DI["tp_Z"]] > 0.0 and d1[DI["tp_M"]] > 0.0  # download behind the CG: nose up
    assert d1[DI["fus_Z"]] > 0.0  # fuselage download


def test_hub_motion_at_rest_reads_one_g_up_in_shaft_axes():
    x = S.new_state(quat=euler_to_quat(0.0, 0.0, 1.0))
    xdot = np.zeros(S.N_STATE)
    h = hub_motion_array(AP, x, xdot, wind_ned=(5.0, 0.0, 0.0))
    Sm = body_to_shaft_dcm(CFG.vehicle.shaft_tilt_forward)
    np.testing.assert_allclose(h[6:9], Sm @ [0.0, 0.0, -G0], atol=1e-12)
    R = quat_to_dcm(x[S.QUAT])
    np.testing.assert_allclose(h[0:3], Sm @ (-(R.T @ [5.0, 0, 0])), atol=1e-12)
    assert h[12] == pytest.approx(1.225, abs=1e-4) and h[13] == pytest.approx(340.294, abs=1e-3)


def test_hub_motion_acceleration_equals_second_derivative_of_hub_position():
    """Integrate the airframe with constant loads; the finite-difference acceleration of the hub point in
    NED must equal R (acc_specific + g_body) from the hub-motion kernel."""
    x = S.new_state(pos_ned=(0, 0, -300.0), vel_body=(30.0, 1.0, 2.0), quat=euler_to_quat(0.1, 0.05, 0.3),
                    rates=(0.3, -0.2, 0.25), lam_tr=0.05)
    hub = np.array([800.0, -300.0, -23000.0, 3000.0, -2000.0, 9000.0])
    h = 1e-3
    wk = airframe_work()
    diag = np.empty(N_DIAG)
    xdot = np.empty(S.N_STATE)
    zeros = np.zeros(3)
    pos, motions = [], []
    for _ in range(3):
        R = quat_to_dcm(x[S.QUAT])
        pos.append(x[S.POS] + R @ AP.r_hub)
        xd, _ = derivs(AP, x, hub, 0.15)
        motions.append((R, hub_motion_array(AP, x, xd)))
        airframe_step(x, hub, 0.15, zeros, zeros, 0.0, AP, h, wk, diag, xdot)
    a_fd = (pos[2] - 2 * pos[1] + pos[0]) / h**2
    R, m = motions[1]
    Sm = AP.body_to_shaft
    a_kernel = R @ (Sm.T @ m[6:9]) + np.array([0.0, 0.0, G0])
    np.testing.assert_allclose(a_fd, a_kernel, rtol=0, atol=2e-4 * np.linalg.norm(a_kernel))
    # angular velocity and acceleration in shaft axes
    np.testing.assert_allclose(Sm.T @ m[3:6], motions[1][1][3:6] @ Sm, atol=1e-12)


def test_hub_motion_named_tuple_agrees_with_contract_steady_flight():
    contract = pytest.importorskip("sim.rotor.contract")
    # steady level flight at 20 m/s with the fuselage pitched 2 deg nose up: shaft angle 2 - 3 deg
    pitch = math.radians(2.0)
    R = quat_to_dcm(euler_to_quat(0.0, pitch, 0.0))
    x = S.new_state(vel_body=R.T @ [20.0, 0.0, 0.0], quat=euler_to_quat(0.0, pitch, 0.0))
    hm = hub_motion(AP, x, np.zeros(S.N_STATE))
    ref = contract.steady_hub_motion(20.0, pitch - CFG.vehicle.shaft_tilt_forward)
    assert isinstance(hm, contract.HubMotion)
    for name in ("vel", "omega_b", "acc", "alpha"):
        np.testing.assert_allclose(getattr(hm, name), getattr(ref, name), atol=1e-12)
    assert hm.rho == pytest.approx(ref.rho, abs=1e-6) and hm.a == pytest.approx(ref.a, abs=1e-3)


def test_step_conserves_quaternion_and_matches_twin_rk4():
    x = S.new_state(vel_body=(40.0, 0, 1.0), rates=(0.2, 0.1, -0.1), lam_tr=0.05)
    x0 = x.copy()
    hub = np.array([500.0, 0.0, -21500.0, 0.0, 0.0, 12000.0])
    wk = airframe_work()
    diag = np.empty(N_DIAG)
    xdot = np.empty(S.N_STATE)
    h = 0.005
    st_ = airframe_step(x, hub, 0.15, np.zeros(3), np.zeros(3), 0.0, AP, h, wk, diag, xdot)
    assert st_ == 0
    assert abs(np.linalg.norm(x[S.QUAT]) - 1.0) < 1e-15

    def f(y):
        return T.airframe_derivs(y, hub, 0.15, np.zeros(3), np.zeros(3), 0.0, AP, CFG.fuselage)

    k1 = f(x0)
    k2 = f(x0 + h / 2 * k1)
    k3 = f(x0 + h / 2 * k2)
    k4 = f(x0 + h * k3)
    ref = x0 + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    ref[S.QUAT] /= np.linalg.norm(ref[S.QUAT])
    np.testing.assert_allclose(x, ref, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(xdot, k1, rtol=1e-9, atol=1e-9)


def test_non_finite_input_is_reported():
    with pytest.raises(ValueError, match="non-finite derivative"):
        derivs(AP, S.new_state(), np.array([0, 0, np.nan, 0, 0, 0]), 0.1)
    with pytest.raises(ValueError, match="wind_ned"):
        derivs(AP, S.new_state(), HOVER_HUB, 0.1, wind_ned=(np.nan, 0, 0))
    with pytest.raises(ValueError, match="state must have shape"):
        derivs(AP, np.zeros(13), HOVER_HUB, 0.1)


def test_hover_tail_rotor_balances_main_rotor_torque_near_trim_pitch():
    """With the quasi-steady tail rotor, the tail pitch that zeroes the yaw moment in hover for a main-rotor
    torque of ~300 kW / Omega lies in the flight-test range (10.4 +- 1.5 deg; the fin blockage and the
    exact power are not modelled here, so this is an order check, not the trim acceptance)."""
    ap = airframe_params(CFG, tr_dynamic=False)
    Q = 3.0e5 / CFG.main_rotor.omega
    hub = np.array([0.0, 0.0, -2200 * G0, 0.0, 0.0, Q])
    x = S.new_state()
    lo, hi = math.radians(0.0), math.radians(20.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        n = derivs(ap, x, hub, mid)[1][DI["tr_N"]] + derivs(ap, x, hub, mid)[1][DI["hub_N"]]
        lo, hi = (mid, hi) if n > 0 else (lo, mid)
    assert 6.0 < math.degrees(mid) < 14.0
    assert steady_inflow(mid, 0.0, 0.0, ap.tr) > 0


def test_momentum_induced_velocity_hover_climb_and_forward_flight():
    from sim.core.airframe import momentum_induced_velocity

    T_, rho, R = 2200 * G0, 1.225, 4.91
    A = math.pi * R * R
    vh = math.sqrt(T_ / (2 * rho * A))
    assert momentum_induced_velocity(T_, 0.0, 0.0, 0.0, rho, R) == pytest.approx(vh, rel=1e-12)
    # axial climb at Vc (w_s = -Vc): v_i = -Vc/2 + sqrt(Vc^2/4 + vh^2)
    Vc = 5.0
    assert momentum_induced_velocity(T_, 0.0, 0.0, -Vc, rho, R) == pytest.approx(
        -Vc / 2 + math.sqrt(Vc * Vc / 4 + vh * vh), rel=1e-12)
    # fast forward flight: v_i -> T / (2 rho A V)
    V = 70.0
    vi = momentum_induced_velocity(T_, V, 0.0, 0.0, rho, R)
    assert vi == pytest.approx(T_ / (2 * rho * A * math.hypot(V, vi)), rel=1e-12)
    assert momentum_induced_velocity(-5.0, 0.0, 0.0, 0.0, rho, R) == 0.0


def test_specific_force_at_cg_and_tail_rotor_steady_inflow():
    from sim.core.airframe import specific_force_at, tail_rotor_steady_inflow

    x = S.new_state(vel_body=(30.0, 0.0, 0.0), quat=euler_to_quat(0.0, 0.1, 0.0), rates=(0.0, 0.0, 0.2))
    xdot = np.zeros(S.N_STATE)
    # steady turn about body z at 30 m/s: centripetal w x v = (0, r u, 0); accelerometer adds -g_body
    a = np.array(specific_force_at(x, xdot, 0.0, 0.0, 0.0, G0))
    g_b = quat_to_dcm(x[S.QUAT]).T @ [0.0, 0.0, G0]
    np.testing.assert_allclose(a, np.array([0.0, 0.2 * 30.0, 0.0]) - g_b, atol=1e-12)
    lam = tail_rotor_steady_inflow(S.new_state(), math.radians(10.0), np.zeros(3), np.zeros(3), AP)
    assert lam == pytest.approx(steady_inflow(math.radians(10.0), 0.0, 0.0, AP.tr), abs=1e-15)


@settings(max_examples=100, deadline=None)
@given(st.tuples(*(f1,) * 23))
def test_hub_motion_matches_numpy_twin(v):
    v = np.array(v)
    x = S.new_state(pos_ned=(0.0, 0.0, -2000.0 * (v[0] + 1.0)), vel_body=v[1:4] * 60,
                    quat=v[4:8] + [2.0, 0, 0, 0], rates=v[8:11])
    xdot = np.concatenate([v[11:14] * 5, v[14:17] * 5, v[17:21] * 0.1, v[[21, 22, 11]] * 2, [0.0]])
    wind, gust = v[[1, 5, 9]] * 10, v[[2, 6, 10]] * 3
    h = hub_motion_array(AP, x, xdot, wind, gust)
    R = quat_to_dcm(x[S.QUAT])
    Sm = AP.body_to_shaft
    vb, w, r = x[S.VEL], x[S.RATES], AP.r_hub
    v_air = Sm @ (vb - R.T @ wind - gust + np.cross(w, r))
    a = xdot[S.VEL] + np.cross(w, vb) + np.cross(xdot[S.RATES], r) + np.cross(w, np.cross(w, r))
    f = Sm @ (a - R.T @ [0.0, 0.0, G0])
    np.testing.assert_allclose(h[0:3], v_air, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(h[3:6], Sm @ w, atol=1e-14)
    np.testing.assert_allclose(h[6:9], f, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(h[9:12], Sm @ xdot[S.RATES], atol=1e-13)
    T_, _, rho, a_snd = T.isa(-x[S.I_ZD])
    assert h[12] == pytest.approx(rho, rel=1e-12) and h[13] == pytest.approx(a_snd, rel=1e-12)


def test_airframe_damping_and_static_stability_signs_in_forward_flight():
    """Finite-difference stability derivatives of the airframe alone (hub loads held) at 40 m/s: the
    empennage and tail rotor give pitch and yaw damping, weathercock stability and side-force damping."""
    ap = airframe_params(CFG, tr_dynamic=False)
    x0 = S.new_state(vel_body=(40.0, 0.0, 0.0))
    hub = HOVER_HUB

    def loads(i, dv):
        x = x0.copy()
        x[i] += dv
        d = derivs(ap, x, hub, math.radians(5.0))[1]
        return np.array([sum(d[o + k] for o in (0, 6, 12, 18)) for k in range(6)])  # fus+tp+fin+tr

    def deriv(i, k, h=0.01):
        return (loads(i, h)[k] - loads(i, -h)[k]) / (2 * h)

    assert deriv(S.I_Q, 4) < 0.0  # M_q: pitch damping (tailplane)
    assert deriv(S.I_R, 5) < 0.0  # N_r: yaw damping (fin and tail rotor)
    assert deriv(S.I_V, 5) > 0.0  # N_v: weathercock stability (fin and tail rotor beat the fuselage)
    assert deriv(S.I_V, 1) < 0.0  # Y_v: side-force damping
    assert deriv(S.I_W, 2) < 0.0  # Z_w: heave damping (tailplane + fuselage)
    assert deriv(S.I_U, 0) < 0.0  # X_u: drag damping


def test_advance_equals_repeated_steps_bitwise_and_stops_on_nan():
    from sim.core.airframe import airframe_advance

    x1 = S.new_state(vel_body=(30.0, 1.0, 0.5), rates=(0.05, 0.02, -0.03), lam_tr=0.05)
    x2 = x1.copy()
    hub = np.array([400.0, 50.0, -21000.0, 300.0, -500.0, 10000.0])
    z3 = np.zeros(3)
    wk, diag, xdot = airframe_work(), np.empty(N_DIAG), np.empty(S.N_STATE)
    for _ in range(7):
        airframe_step(x1, hub, 0.15, z3, z3, 0.0, AP, 0.005, wk, diag, xdot)
    assert airframe_advance(x2, hub, 0.15, z3, z3, 0.0, AP, 0.005, 7, wk, diag, xdot) == 0
    assert np.array_equal(x1, x2)
    bad = hub.copy()
    bad[0] = np.inf
    assert airframe_advance(x2, bad, 0.15, z3, z3, 0.0, AP, 0.005, 3, wk, diag, xdot) == 1


def test_cg_offset_moves_every_arm_and_the_fuselage_moment():
    """A CG moved by d from the data's point: every position (hub, tail rotor, tailplane, fin) is measured
    from the new CG (r - d), the fuselage loads act at -d; the same loads give the moment about the new
    CG, M' = M - d x F (rigid-body statics), for every part and in total."""
    d = np.array([0.12, -0.05, 0.0])
    np.testing.assert_allclose(AP_CG.r_hub, AP.r_hub - d, atol=1e-15)
    for part in ("tp", "fin", "tr"):
        np.testing.assert_allclose(getattr(AP_CG, part).r, getattr(AP, part).r - d, atol=1e-15)
    np.testing.assert_allclose(AP_CG.r_fus, -d, atol=1e-15)
    np.testing.assert_allclose(AP.r_fus, 0.0, atol=0.0)
    # at zero body rates the air velocity of every part is the same: forces equal, moments transferred
    x = S.new_state(pos_ned=(0.0, 0.0, -500.0), vel_body=(40.0, 2.0, 3.0),
                    quat=euler_to_quat(0.02, 0.05, 0.0), rates=(0.0, 0.0, 0.0), lam_tr=0.05)
    hub = np.array([800.0, -300.0, -21000.0, 1500.0, 2500.0, 9000.0])
    _, d0 = derivs(AP, x, hub, 0.12)
    _, d1 = derivs(AP_CG, x, hub, 0.12)
    for name in ("fus", "hub", "tp", "fin", "tr"):
        i = DI[f"{name}_X"]
        f0, m0, f1, m1 = d0[i:i + 3], d0[i + 3:i + 6], d1[i:i + 3], d1[i + 3:i + 6]
        np.testing.assert_allclose(f1, f0, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(m1, m0 - np.cross(d, f0), rtol=1e-12, atol=1e-6)
