"""Input schedules (shapes, timing, spectra) and the pilot model (limits, anti-windup, phases, gain
interpolation), closed around a linear Bo-105 hover model as the physics check."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.config.aircraft import load_aircraft
from sim.conventions import DEG, G0, KT, euler_to_quat
from sim.pilot import (
    ERROR_CHANNELS,
    INCEPTOR_LIMITS,
    RATE_FILTER_S,
    Autopilot,
    Phase,
    PilotGains,
    Ramp,
    ScheduledInput,
    Sine,
    Step,
    Sweep,
    Table,
    Target,
    default_gains,
    doublet,
    frame_times,
    load_recorded,
    measure,
    precompute_inputs,
    three_two_one_one,
)

E = {n: i for i, (n, _, _) in enumerate(ERROR_CHANNELS)}
DT = 0.005


# ------------------------------------------------------------------------------------------------
# schedules
# ------------------------------------------------------------------------------------------------
def test_frame_times_are_exact_multiples():
    t = frame_times(10.0, 0.005)
    assert len(t) == 2001 and t[-1] == 10.0
    assert np.array_equal(t, np.arange(2001) * 0.005)


def test_doublet_integrates_to_zero_and_has_two_pulses():
    s = doublet(1.0, 0.3, 0.7)
    t = np.arange(0.0, 5.0, 1e-4)
    x = s.sample(t)
    assert abs(np.sum(x) * 1e-4) < 1e-3 * 0.3 * 0.7
    assert s.value(1.0) == 0.3 and s.value(1.69) == 0.3 and s.value(1.71) == -0.3
    assert s.value(0.99) == 0.0 and s.value(2.41) == 0.0 and s.end == pytest.approx(2.4)


def test_3211_timing_and_levels():
    A, T, t0 = 0.1, 0.5, 2.0
    s = three_two_one_one(t0, A, T)
    assert np.allclose(s.edges, [2.0, 3.5, 4.5, 5.0, 5.5])
    mids = np.array([2.75, 4.0, 4.75, 5.25])
    assert np.array_equal(s.sample(mids), [A, -A, A, -A])
    assert s.value(1.999) == 0 and s.value(5.5) == 0
    # integral: (3 - 2 + 1 - 1) A T
    t = np.arange(0, 8, 1e-4)
    assert np.sum(s.sample(t)) * 1e-4 == pytest.approx(A * T, rel=1e-3)


def test_sine_amplitude_and_frequency_by_fft():
    w, A = 1.0, DEG
    s = Sine(0.0, A, w)
    T = 2 * math.pi / w * 16  # whole periods: the peak falls on a bin
    t = np.arange(0.0, T, 0.01)
    x = s.sample(t)
    spec = np.fft.rfft(x) / len(t) * 2
    freqs = 2 * math.pi * np.fft.rfftfreq(len(t), 0.01)
    k = np.argmax(np.abs(spec))
    assert freqs[k] == pytest.approx(w, rel=1e-3)
    assert abs(spec[k]) == pytest.approx(A, rel=2e-3)


def test_sine_window_and_phase():
    s = Sine(2.0, 1.0, 2.0, phase=math.pi / 2, duration=3.0)
    assert s.value(1.99) == 0.0 and s.value(2.0) == pytest.approx(1.0) and s.value(5.0) == 0.0


@pytest.mark.parametrize("law", ["log", "linear"])
def test_sweep_instantaneous_frequency_matches_phase_derivative(law):
    s = Sweep(1.0, 1.0, 0.5, 20.0, 30.0, law=law, fade=2.0)
    tau = np.linspace(0.1, 29.9, 200)
    h = 1e-5
    dphi = (s.phase_at(tau + h) - s.phase_at(tau - h)) / (2 * h)
    assert np.allclose(dphi, s.instantaneous_omega(1.0 + tau), rtol=1e-6)
    assert s.instantaneous_omega(1.0) == pytest.approx(0.5)
    assert s.instantaneous_omega(31.0) == pytest.approx(20.0)
    if law == "log":  # geometric mean frequency at mid-sweep
        assert s.instantaneous_omega(16.0) == pytest.approx(math.sqrt(0.5 * 20.0))
    else:
        assert s.instantaneous_omega(16.0) == pytest.approx(10.25)


def test_sweep_zero_crossings_follow_the_instantaneous_frequency():
    s = Sweep(0.0, 1.0, 1.0, 10.0, 20.0, law="linear")
    t = np.arange(0.0, 20.0, 1e-4)
    x = s.sample(t)
    zc = t[1:][np.sign(x[1:]) != np.sign(x[:-1])]
    # half-period between successive zero crossings ~ pi / omega(t_mid)
    mid = 0.5 * (zc[1:] + zc[:-1])
    w_est = math.pi / np.diff(zc)
    sel = (mid > 2) & (mid < 18)
    assert np.allclose(w_est[sel], s.instantaneous_omega(mid[sel]), rtol=0.02)


def test_sweep_fades_in_and_out():
    s = Sweep(0.0, 2.0, 1.0, 5.0, 10.0, fade=1.0)
    assert s.value(0.0) == 0.0 and abs(s.value(9.9999)) < 1e-6
    t = np.linspace(0, 10, 10001)
    assert np.max(np.abs(s.sample(t))) <= 2.0 + 1e-12
    assert np.max(np.abs(s.sample(t[(t > 1) & (t < 9)]))) == pytest.approx(2.0, rel=1e-3)
    assert np.all(s.sample(np.array([-1.0, 10.0, 11.0])) == 0)


def test_ramp_and_step():
    r = Ramp(1.0, 0.4, 2.0)
    assert np.allclose(r.sample(np.array([0.0, 1.0, 2.0, 3.0, 9.0])), [0, 0, 0.2, 0.4, 0.4])
    s = Step(1.0, -0.2, duration=1.0)
    assert np.array_equal(s.sample(np.array([0.5, 1.0, 1.5, 2.0])), [0, -0.2, -0.2, 0])


def test_table_interpolates_and_holds():
    tb = Table((0.0, 1.0, 3.0), (0.0, 1.0, -1.0))
    assert np.allclose(tb.sample(np.array([-1, 0.5, 2.0, 5.0])), [0, 0.5, 0.0, -1.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        Table((0.0, 0.0), (1.0, 2.0))


@settings(max_examples=50, deadline=None)
@given(st.floats(0, 10), st.floats(-1, 1), st.floats(0.01, 2))
def test_vectorised_sampling_equals_scalar_value(t0, a, T):
    for s in (
        doublet(t0, a, T),
        three_two_one_one(t0, a, T),
        Ramp(t0, a, T),
        Sine(t0, a, 1 / T),
        Sweep(t0, a, 0.5, 5.0, 4 * T + 1, fade=T),
    ):
        ts = np.linspace(0, t0 + 10 * T + 2, 37)
        assert np.array_equal(s.sample(ts), np.array([s.value(x) for x in ts]))


def test_recorded_input_from_csv_and_npz(tmp_path):
    from sim.io.record import write_csv, write_npz

    t = np.linspace(0, 2, 21)
    x = np.sin(t)
    write_csv(tmp_path / "in.csv", ["t", "theta1s"], ["s", "deg"], np.column_stack([t, x]))
    write_npz(tmp_path / "in.npz", ["t", "theta1s"], ["s", "deg"], np.column_stack([t, x]))
    for f in ("in.csv", "in.npz"):
        rec = load_recorded(tmp_path / f, "theta1s", scale=DEG, time_offset=1.0, subtract_initial=True)
        assert rec.value(1.0) == 0.0
        assert rec.value(2.05) == pytest.approx(DEG * 0.5 * (math.sin(1.0) + math.sin(1.1)))
        assert rec.value(10.0) == pytest.approx(DEG * math.sin(2.0))
    with pytest.raises(ValueError, match="no column 'nope'"):
        load_recorded(tmp_path / "in.csv", "nope")
    with pytest.raises(FileNotFoundError):
        load_recorded(tmp_path / "missing.csv", "x")


def test_precompute_sums_channels_into_frame_arrays():
    t = frame_times(4.0, DT)
    plan = precompute_inputs(
        [
            ScheduledInput("stick_lon", Step(1.0, 0.1)),
            ScheduledInput("stick_lon", Step(2.0, 0.1)),
            ScheduledInput("theta1c", Sine(0.0, DEG, 1.0)),
        ],
        t,
    )
    assert plan.inceptors.shape == (len(t), 4) and plan.pitches.shape == (len(t), 4)
    assert plan.inceptors[int(2.5 / DT), 1] == pytest.approx(0.2)
    assert np.allclose(plan.pitches[:, 2], DEG * np.sin(t))
    assert np.all(plan.inceptors[:, [0, 2, 3]] == 0) and np.all(plan.pitches[:, [0, 1, 3]] == 0)
    with pytest.raises(ValueError, match="unknown input channel"):
        ScheduledInput("throttle", Step(0, 1))


# ------------------------------------------------------------------------------------------------
# gains
# ------------------------------------------------------------------------------------------------
def test_gain_interpolation_is_linear_in_airspeed_and_held_outside():
    g = default_gains()
    v0, v1 = g.speeds[1], g.speeds[2]
    K0, _ = g.at(v0)
    K1, _ = g.at(v1)
    Km, _ = g.at(0.25 * v0 + 0.75 * v1)
    assert np.allclose(Km, 0.25 * K0 + 0.75 * K1)
    assert np.array_equal(g.at(-5.0)[0], g.K[0]) and np.array_equal(g.at(1e3)[0], g.K[-1])


def test_gains_save_load_round_trip(tmp_path):
    g = default_gains()
    g.save(tmp_path / "g.npz")
    h = PilotGains.load(tmp_path / "g.npz")
    assert np.array_equal(g.K, h.K) and np.array_equal(g.Ki, h.Ki) and h.note == g.note
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="bad.npz"):
        PilotGains.load(tmp_path / "bad.npz")


def test_gains_reject_bad_shapes():
    g = default_gains()
    with pytest.raises(ValueError, match="shape"):
        PilotGains(g.speeds, g.K[:, :3], g.Ki, g.i_limit, g.rate_limit)
    with pytest.raises(ValueError, match="ascending"):
        PilotGains(g.speeds[::-1], g.K, g.Ki, g.i_limit, g.rate_limit)


# ------------------------------------------------------------------------------------------------
# a linear Bo-105 hover model (the physics check)
# ------------------------------------------------------------------------------------------------
def bo105_hover_derivatives(k_hub=1.0, damping=1.0, rate_cross=1.0, control_cross=0.0):
    """Hover stability and control derivatives of the Bo-105 from the shipped configuration.

    Padfield, Helicopter Flight Dynamics, 2nd ed. (2007), Sect. 4.3 and Ch. 3: the hingeless rotor as a
    centre-spring equivalent, hub moment (Nb K_beta / 2 + T h_R) per radian of disc tilt; quasi-steady
    flapping in hover with disc lag 16/(gamma Omega) per unit pitch/roll rate and gyroscopic cross tilt
    1/Omega; longitudinal flapping with speed d(beta_1c)/d(mu) = 8/3 theta0 + 2 theta_tw - 2 lambda0;
    heave Zw = -2 a s lambda0 / (16 lambda0 + a s) rho A Omega R / m and
    Z_theta0 = -(8/3) a s lambda0 / (16 lambda0 + a s) rho A (Omega R)^2 / m; tail-rotor yaw damping and
    pedal power from the same momentum/blade-element relations. These are Padfield's first-order
    approximations evaluated with our Bo-105 data, not transcriptions of his derivative tables (which were
    not at hand); the orders of magnitude agree with them (e.g. Mq ~ -3.5 /s, Lp ~ -10 /s, Xq ~ 0.7).
    The multipliers let the tests check robustness: ``k_hub`` scales the hub stiffness, ``damping`` the
    rate damping, ``rate_cross`` (sign included) the gyroscopic cross-coupling, ``control_cross`` the
    off-axis control response (about (lambda_beta^2 - 1) 8 / gamma ~ 0.4 for the Bo-105).
    Inceptor mapping assumed (half span of the control ranges per unit): lateral 10.25 deg, longitudinal
    7 deg, collective 18 deg per unit, pedal 13.5 deg of tail pitch per unit.
    """
    ac = load_aircraft()
    mr, veh, tr = ac.main_rotor, ac.vehicle, ac.tail_rotor
    rho, g, m = 1.225, G0, veh.mass
    T = m * g
    R, Om = mr.radius, mr.omega
    A = math.pi * R**2
    a, s = mr.lift_slope, mr.solidity  # Helisim linear lift slope 6.113 /rad
    Ibeta, Kbeta = mr.flap_inertia, mr.flap_spring  # Helisim rigid-equivalent blade
    gamma = rho * a * mr.chord * R**4 / Ibeta
    ct = T / (rho * A * (Om * R) ** 2)
    lam = math.sqrt(ct / 2)
    Kh = k_hub * (mr.blades * Kbeta / 2 + T * veh.hub_above_cg)
    lag = damping * 16.0 / (gamma * Om)  # disc tilt per unit rate [s]
    cross = rate_cross / Om
    theta0, twist = 14.3 * DEG, -8.0 * DEG
    dbeta_du = (8 / 3 * theta0 + 2 * twist - 2 * lam) / (Om * R)
    d = {}
    d["Xu"] = -g * dbeta_du
    d["Yv"] = -g * dbeta_du
    d["Zw"] = -2 * a * s * lam / (16 * lam + a * s) * rho * A * Om * R / m
    d["Xq"] = g * lag
    d["Yp"] = -g * lag
    d["Mu"] = Kh * dbeta_du / veh.iyy
    d["Lv"] = -Kh * dbeta_du / veh.ixx
    d["Lp"] = -Kh * lag / veh.ixx
    d["Mq"] = -Kh * lag / veh.iyy
    d["Lq"] = Kh * cross / veh.ixx
    d["Mp"] = -Kh * cross / veh.iyy
    # tail rotor
    Rt, Omt, st_ = tr.radius, tr.omega, tr.solidity
    At, lt = math.pi * Rt**2, -tr.x
    Q = 390e3 * 0.85 / Om  # main-rotor torque in hover [N m] (about 85 % of 390 kW)
    ct_t = Q / lt / (rho * At * (Omt * Rt) ** 2)
    lam_t = math.sqrt(ct_t / 2)
    at = tr.lift_slope
    dT_dv = 2 * at * st_ * lam_t / (16 * lam_t + at * st_) * rho * At * Omt * Rt
    dT_dth = 8 / 3 * at * st_ * lam_t / (16 * lam_t + at * st_) * rho * At * (Omt * Rt) ** 2
    d["Nr"] = -(lt**2) * dT_dv / veh.izz
    # controls, per unit inceptor
    lat, lon, col, ped = 10.25 * DEG, 7.0 * DEG, 18.0 * DEG, 13.5 * DEG
    dT_dth0 = 8 / 3 * a * s * lam / (16 * lam + a * s) * rho * A * (Om * R) ** 2
    vi = lam * Om * R
    d["L_lat"] = Kh * lat / veh.ixx
    d["M_lon"] = -Kh * lon / veh.iyy
    d["L_lon"] = control_cross * Kh * lon / veh.ixx
    d["M_lat"] = control_cross * Kh * lat / veh.iyy
    d["Y_lat"] = g * lat
    d["X_lon"] = g * lon
    d["Z_col"] = -dT_dth0 * col / m
    d["N_col"] = 1.5 * vi * dT_dth0 / Om * col / veh.izz  # torque reaction: more collective yaws nose right
    d["N_ped"] = lt * dT_dth * ped / veh.izz
    d["Y_ped"] = dT_dth * ped / m
    d["gamma"] = gamma
    return d


# state of the linear model: u v w p q r phi theta psi x_n y_e z_d
def linear_AB(**kw):
    d = bo105_hover_derivatives(**kw)
    ac = load_aircraft()
    J = np.array(
        [[ac.vehicle.ixx, 0, -ac.vehicle.ixz], [0, ac.vehicle.iyy, 0], [-ac.vehicle.ixz, 0, ac.vehicle.izz]]
    )
    # moments per inertia were computed with the principal inertias; re-couple roll/yaw through Ixz
    Jd = np.diag(np.diag(J))
    Minv = np.linalg.solve(J, Jd)
    A = np.zeros((12, 12))
    B = np.zeros((12, 4))
    A[0, 0], A[0, 4], A[0, 7] = d["Xu"], d["Xq"], -G0
    A[1, 1], A[1, 3], A[1, 6] = d["Yv"], d["Yp"], G0
    A[2, 2] = d["Zw"]
    mom = np.zeros((3, 12))
    mom[0, 1], mom[0, 3], mom[0, 4] = d["Lv"], d["Lp"], d["Lq"]
    mom[1, 0], mom[1, 3], mom[1, 4] = d["Mu"], d["Mp"], d["Mq"]
    mom[2, 5] = d["Nr"]
    A[3:6] = Minv @ mom
    A[6, 3] = A[7, 4] = A[8, 5] = 1.0
    A[9, 0] = A[10, 1] = A[11, 2] = 1.0
    B[0, 1], B[1, 0], B[1, 3], B[2, 2] = d["X_lon"], d["Y_lat"], d["Y_ped"], d["Z_col"]
    bm = np.zeros((3, 4))
    bm[0, 0], bm[0, 1] = d["L_lat"], d["L_lon"]
    bm[1, 1], bm[1, 0] = d["M_lon"], d["M_lat"]
    bm[2, 3], bm[2, 2] = d["N_ped"], d["N_col"]
    B[3:6] = Minv @ bm
    return A, B


def _packed(x):
    q = euler_to_quat(x[6], x[7], x[8])
    return np.concatenate([x[0:6], q, x[9:12]])


def fly_linear(ap, x0, t_end, dt=0.01, trim=(0.0, 0.0, 0.5, 0.0), sched=None, disturbance=None, **kw):
    """Close the Autopilot around the linear model (heading kinematics kept nonlinear for turns).

    ``disturbance(t)`` -> (12,) is added to the state derivative (e.g. a vertical gust force)."""
    A, B = linear_AB(**kw)
    x = np.array(x0, float)
    ap.reset(_packed(x), 0.0)
    n = int(round(t_end / dt))
    hist = np.zeros((n + 1, 12))
    cmds = np.zeros((n + 1, 4))
    hist[0] = x
    for i in range(n):
        t = i * dt
        u = ap.step(t, _packed(x), dt, None if sched is None else sched(t))
        cmds[i] = u
        xd = A @ x + B @ (u - np.asarray(trim))
        if disturbance is not None:
            xd += disturbance(t)
        c, s = math.cos(x[8]), math.sin(x[8])
        xd[9], xd[10] = c * x[0] - s * x[1], s * x[0] + c * x[1]
        x = x + dt * xd
        hist[i + 1] = x
    cmds[n] = cmds[n - 1]
    return hist, cmds


def test_hover_derivatives_have_the_published_orders_of_magnitude():
    d = bo105_hover_derivatives()
    assert 4.5 < d["gamma"] < 5.8  # Bo-105 Lock number ~5 (docs/bo105_data.md: 5.2)
    assert -5.0 < d["Mq"] < -2.5
    assert -16.0 < d["Lp"] < -8.0
    assert -0.5 < d["Zw"] < -0.2
    assert 0.5 < d["Xq"] < 0.9
    assert 0.02 < d["Mu"] < 0.12
    assert -0.6 < d["Nr"] < -0.15


def _closed_loop_matrix(phase, A, B, gains, states=range(12)):
    """Linear closed loop of the law delta = K e + Ki I about hover (references constant)."""
    K, Ki = gains.at(0.0)
    m, im = phase.masks()
    # y = C x for the tracked outputs in hover (heading 0):
    # vx = u, vy = v, climb = -w, alt = -z_d, phi, theta, psi, p, q, r
    C = np.zeros((10, 12))
    C[E["vx"], 0] = C[E["vy"], 1] = 1.0
    C[E["climb"], 2] = -1.0
    C[E["alt"], 11] = -1.0
    C[E["phi"], 6] = C[E["theta"], 7] = C[E["psi"], 8] = 1.0
    C[E["p"], 3] = C[E["q"], 4] = C[E["r"], 5] = 1.0
    rows = np.array(
        [0.0 if c in phase.open_loop else 1.0 for c in ("stick_lat", "stick_lon", "collective", "pedal")]
    )
    Kx = rows[:, None] * (K * m[None, :]) @ C  # e = -C x (references zero)
    idx = np.flatnonzero(im)
    Kii = rows[:, None] * Ki[:, idx]
    Ci = im[idx, None] * (m[idx, None] * C[idx])
    n, ni = 12, len(idx)
    Acl = np.zeros((n + ni, n + ni))
    Acl[:n, :n] = A - B @ Kx
    Acl[:n, n:] = B @ Kii
    Acl[n:, :n] = -Ci
    keep = list(states) + list(range(n, n + ni))
    return Acl[np.ix_(keep, keep)]


ATTITUDE_HOLD = Phase(0.0, "attitude hold")  # SAS + attitude only
HOVER_HOLD = Phase(
    0.0, "hover hold", tuple(Target(q) for q in ("speed", "lateral_speed", "altitude", "heading"))
)


def test_bare_hover_model_is_unstable_and_attitude_hold_stabilises_it():
    A, B = linear_AB()
    ev_open = np.linalg.eigvals(A[:8, :8])
    assert np.max(ev_open.real) > 0.0  # the hover phugoid-like oscillations of the bare helicopter
    # attitude hold: the 8 states u v w p q r phi theta (psi and position are ignorable) + integrators
    Acl = _closed_loop_matrix(ATTITUDE_HOLD, A, B, default_gains(), states=range(8))
    ev = np.linalg.eigvals(Acl)
    # In this model the rotor's X force and pitch moment with speed both come from the disc tilt, so a
    # speed at level attitude is an equilibrium: attitude hold leaves u and v neutral (two zero
    # eigenvalues, as it should: it does not hold speed). Nothing may grow.
    assert np.max(ev.real) < 1e-8, ev
    assert np.count_nonzero(np.abs(ev) < 1e-8) <= 2
    # the attitude modes are fast and well damped
    fast = ev[np.abs(ev) > 1.0]
    assert np.all(-fast.real / np.abs(fast) > 0.35)


@pytest.mark.parametrize("k_hub", [0.5, 1.0, 2.0])
@pytest.mark.parametrize("damping", [0.5, 1.0, 2.0])
@pytest.mark.parametrize("rate_cross", [-1.0, 1.0])
@pytest.mark.parametrize("control_cross", [-0.4, 0.0, 0.4])
def test_hover_hold_is_stable_despite_derivative_uncertainty(k_hub, damping, rate_cross, control_cross):
    A, B = linear_AB(k_hub=k_hub, damping=damping, rate_cross=rate_cross, control_cross=control_cross)
    for phase, states, bound in (
        (ATTITUDE_HOLD, range(8), 1e-8),
        (HOVER_HOLD, (0, 1, 2, 3, 4, 5, 6, 7, 8, 11), -1e-3),
    ):
        ev = np.linalg.eigvals(_closed_loop_matrix(phase, A, B, default_gains(), states))
        assert np.max(ev.real) < bound, (phase.name, ev[np.argmax(ev.real)])


def test_autopilot_recovers_hover_from_a_disturbance_on_the_linear_model():
    ap = Autopilot(default_gains(), [HOVER_HOLD], [0.0, 0.0, 0.5, 0.0], altitude0=100.0)
    x0 = np.zeros(12)
    ap_ref = Autopilot(default_gains(), [HOVER_HOLD], [0.0, 0.0, 0.5, 0.0], altitude0=100.0)
    ap_ref.reset(_packed(x0))  # references captured at the undisturbed hover
    x0[[0, 6, 7, 5]] = [1.0, 5 * DEG, -3 * DEG, 5 * DEG]
    hist, _ = fly_linear(ap, x0, 30.0)
    # captured references are the disturbed entry values for speed etc.; attitude returns to its entry
    # reference within a few seconds and everything stays bounded and settles
    tail = hist[-300:]
    assert np.all(np.abs(tail[:, [3, 4, 5]]) < 0.2 * DEG)  # rates settled
    assert np.all(np.abs(tail[:, 2]) < 0.05)  # no vertical speed
    assert np.max(np.abs(hist[:, 6:8])) < 12 * DEG


def test_pedal_turn_tracks_yaw_rate_and_holds_position_on_the_linear_model():
    hover = tuple(Target(q) for q in ("speed", "lateral_speed", "altitude"))
    phases = [
        Phase(0.0, "hover", hover + (Target("heading"),)),
        Phase(2.0, "turn", hover + (Target("yaw_rate", 20 * DEG, 2.0),)),
        Phase(20.0, "stop", hover + (Target("heading"),)),
    ]
    ap = Autopilot(default_gains(), phases, [0.0, 0.0, 0.5, 0.0], altitude0=100.0)
    hist, cmds = fly_linear(ap, np.zeros(12), 30.0)
    t = np.arange(len(hist)) * 0.01
    sel = (t > 8) & (t < 19)
    assert np.mean(hist[sel, 5]) == pytest.approx(20 * DEG, rel=0.05)
    assert np.max(np.abs(hist[t > 27, 5])) < 1.0 * DEG
    assert np.max(np.abs(hist[:, 11])) < 1.0  # height held to 1 m
    assert np.all(np.isfinite(cmds))


# ------------------------------------------------------------------------------------------------
# law logic: limits, rate limits, anti-windup, phase switching
# ------------------------------------------------------------------------------------------------
def _hover_state(alt_err=0.0, psi=0.0, u=0.0):
    x = np.zeros(12)
    x[0], x[8], x[11] = u, psi, -alt_err
    return _packed(x)


def test_measured_rates_go_through_the_rate_gyro_filter():
    """A step of yaw rate after the reset reaches the law as r (1 - exp(-t / RATE_FILTER_S)) (exact
    first-order low-pass of a held input); the rate feedback acts on that filtered value."""
    g = default_gains()
    ph = Phase(0.0, "hold", (Target("heading", 0.0),))
    ap = Autopilot(g, [ph], [0.0, 0.0, 0.5, 0.0])
    ap.reset(_hover_state())
    x = np.zeros(12)
    x[5] = 0.1  # r [rad/s]
    for k in range(1, 11):
        ap.step((k - 1) * DT, _packed(x), DT)
        assert ap.rates[2] == pytest.approx(0.1 * (1.0 - math.exp(-k * DT / RATE_FILTER_S)), rel=1e-12)
        assert ap.error[E["r"]] == pytest.approx(-ap.rates[2], rel=1e-12)
    assert ap.rates[0] == ap.rates[1] == 0.0


def test_commands_respect_inceptor_limits():
    ph = Phase(0.0, "climb", (Target("altitude", 1000.0),))
    ap = Autopilot(default_gains(), [ph], [0.0, 0.0, 0.5, 0.0], altitude0=100.0)
    ap.reset(_hover_state())
    lo, hi = INCEPTOR_LIMITS
    for i in range(2000):
        u = ap.step(i * DT, _hover_state(), DT)
        assert np.all(u >= lo) and np.all(u <= hi)
    assert u[2] == 1.0 and ap.saturated[2] == 1.0


def test_feedback_rate_limit():
    g = default_gains()
    ph = Phase(0.0, "hold", (Target("pitch", -10 * DEG),))
    ap = Autopilot(g, [ph], [0.0, 0.0, 0.5, 0.0])
    ap.reset(_hover_state())
    u0 = ap.step(0.0, _hover_state(), DT)
    u1 = ap.step(DT, _hover_state(), DT)
    assert abs(u0[1] - 0.0) <= g.rate_limit[1] * DT + 1e-15
    assert abs(u1[1] - u0[1]) <= g.rate_limit[1] * DT + 1e-15
    # scheduled inputs are not rate limited
    u2 = ap.step(2 * DT, _hover_state(), DT, scheduled=[0.0, 0.3, 0.0, 0.0])
    assert u2[1] - u1[1] > 0.25


def test_anti_windup_freezes_integrators_while_saturated():
    ph = Phase(0.0, "climb", (Target("altitude", 1000.0),))
    runs = {}
    for aw in (True, False):
        ap = Autopilot(default_gains(), [ph], [0.0, 0.0, 0.5, 0.0], altitude0=100.0, anti_windup=aw)
        ap.reset(_hover_state())
        for i in range(4000):
            ap.step(i * DT, _hover_state(), DT)
        runs[aw] = ap.integrators[E["alt"]]
    assert runs[True] == 0.0  # the error would only push the saturated collective further
    assert runs[False] == pytest.approx(default_gains().i_limit[E["alt"]])  # wound up to its clamp


def test_anti_windup_in_closed_loop_holds_the_integrator_while_the_collective_is_pinned():
    """A downward force beyond the collective's authority pins it at full travel: with clamping the
    height integrator stays where it was for as long as the error pushes the saturated lever further."""

    def gust(t):
        d = np.zeros(12)
        d[2] = 20.0 if 2.0 <= t < 6.0 else 0.0  # m/s^2 down; the collective gives ~15 above trim
        return d

    phases = [Phase(0.0, "hold", tuple(Target(q) for q in ("speed", "lateral_speed", "heading", "altitude")))]
    integ = {}
    for aw in (True, False):
        for t_end in (3.5, 5.5):  # pinned from about 3.3 s on
            ap = Autopilot(default_gains(), phases, [0.0, 0.0, 0.5, 0.0], altitude0=100.0, anti_windup=aw)
            _, cmds = fly_linear(ap, np.zeros(12), t_end, disturbance=gust)
            assert ap.saturated[2] == 1.0 and cmds[-2, 2] == 1.0
            integ[aw, t_end] = ap.integrators[E["alt"]]
    assert integ[True, 5.5] == integ[True, 3.5]  # frozen while pinned
    assert integ[False, 5.5] > integ[False, 3.5] + 20.0  # without clamping it keeps growing (m s)


def test_phase_switch_is_bumpless_for_held_quantities():
    g = default_gains()
    p1 = Phase(0.0, "one", (Target("speed", 5.0), Target("altitude"), Target("heading")))
    p2 = Phase(1.0, "two", (Target("altitude"), Target("heading")))  # speed no longer held
    ap = Autopilot(g, [p1, p2], [0.0, 0.0, 0.5, 0.0], altitude0=100.0)
    ap.reset(_hover_state())
    st_ = _hover_state(u=1.0)
    cmds = [ap.step(i * DT, st_, DT) for i in range(int(1.0 / DT) + 3)]
    assert ap.phase.name == "two"
    jumps = np.abs(np.diff(np.array(cmds), axis=0))
    k = int(1.0 / DT)  # the switch frame
    assert jumps[k - 2, 1] > 0.0  # before the switch the speed integral was still moving the stick
    assert np.max(jumps[20:]) < 2e-4  # after the initial rate-limited transient: no step at the switch
    assert np.max(jumps[k:]) == pytest.approx(0.0, abs=1e-12)  # then constant: nothing fed back changes
    assert np.all(ap.integrators == 0.0)


def test_phase_targets_ramp_from_the_entry_value():
    p = Phase(0.0, "accel", (Target("speed", 20.0, ramp=10.0),))
    ap = Autopilot(default_gains(), [p], [0.0, 0.0, 0.5, 0.0])
    ap.reset(_hover_state(u=2.0))
    y = measure(_hover_state(u=2.0)).y
    assert ap.references(0.0, y)[E["vx"]] == pytest.approx(2.0)
    assert ap.references(5.0, y)[E["vx"]] == pytest.approx(11.0)
    assert ap.references(50.0, y)[E["vx"]] == pytest.approx(20.0)
    # pitch feedforward during the ramp: nose down for +1.8 m/s^2
    assert ap.references(5.0, y)[E["theta"]] == pytest.approx(-math.atan(1.8 / G0))
    assert ap.references(50.0, y)[E["theta"]] == pytest.approx(0.0)


def test_heading_target_takes_the_short_way_round():
    p = Phase(0.0, "turn", (Target("heading", math.radians(-170.0)),))
    ap = Autopilot(default_gains(), [p], [0.0, 0.0, 0.5, 0.0])
    s = _hover_state(psi=math.radians(170.0))
    ap.reset(s)
    ap.step(0.0, s, DT)
    assert ap.error[E["psi"]] == pytest.approx(math.radians(20.0))


def test_open_loop_inceptor_gets_only_trim_schedule_and_frozen_bias():
    p = Phase(0.0, "free lateral", (Target("lateral_speed", 3.0),), open_loop=("stick_lat",))
    ap = Autopilot(default_gains(), [p], [0.1, 0.0, 0.5, 0.0])
    ap.reset(_hover_state())
    for i in range(100):
        u = ap.step(i * DT, _hover_state(), DT, scheduled=[0.05 * math.sin(i * DT), 0, 0, 0])
        assert u[0] == pytest.approx(0.1 + 0.05 * math.sin(i * DT))


def test_phase_validation():
    with pytest.raises(ValueError, match="cannot be held together"):
        Phase(0.0, "x", (Target("altitude"), Target("climb_rate")))
    with pytest.raises(ValueError, match="unknown quantity"):
        Target("altitude_agl")
    with pytest.raises(ValueError, match="start at t = 0"):
        Autopilot(default_gains(), [Phase(1.0)], [0, 0, 0.5, 0])
    with pytest.raises(ValueError, match="strictly increasing"):
        Autopilot(default_gains(), [Phase(0.0), Phase(0.0)], [0, 0, 0.5, 0])


def test_measure_uses_air_relative_heading_frame_velocity():
    x = np.zeros(12)
    x[0] = 20.0
    x[8] = math.radians(90.0)  # flying east at 20 m/s
    y = measure(_packed(x), altitude0=50.0, wind_ned=(0.0, -10.0, 0.0)).y  # 10 m/s headwind
    assert y[E["vx"]] == pytest.approx(30.0) and y[E["vy"]] == pytest.approx(0.0, abs=1e-12)
    assert y[E["alt"]] == 50.0 and y[E["psi"]] == pytest.approx(math.pi / 2)
    assert KT > 0


# ------------------------------------------------------------------------------------------------
# shipped hover scenarios, flown by their own pilot phases on the linear hover model
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["hover", "pedal_turn"])
def test_shipped_hover_scenarios_meet_their_expectations_on_the_linear_model(name):
    """The scenario -> autopilot -> expectations chain, on the hover surrogate (valid near hover only):
    the phases of the shipped file must produce the manoeuvre its [[expect]] entries claim."""
    from sim.scenario import load_scenario, scenarios_dir

    sc = load_scenario(scenarios_dir() / f"{name}.toml")
    dt = 0.01
    ap = sc.pilot.autopilot([0.0, 0.0, 0.5, 0.0], altitude0=sc.initial.altitude)
    hist, _ = fly_linear(ap, np.zeros(12), sc.duration, dt=dt)
    t = np.arange(len(hist)) * dt
    channels = {
        "alt": sc.initial.altitude - hist[:, 11],
        "airspeed": np.linalg.norm(hist[:, 0:3], axis=1),
        "phi": hist[:, 6],
        "theta": hist[:, 7],
        "r": hist[:, 5],
    }
    for e in sc.expect:
        value, ok = e.check(t, channels[e.channel])
        assert ok, (e.description, value)


def test_profile_target_and_flight_path_reference_use_the_speed_reference():
    prof = Target("flight_path", times=(0.0, 10.0), values=(0.0, -0.1))
    p = Phase(0.0, "glide", (prof, Target("speed", 40.0)))
    ap = Autopilot(default_gains(), [p], [0.0, 0.0, 0.5, 0.0])
    s = _hover_state(u=30.0)
    ap.reset(s)
    y = measure(s).y
    r = ap.references(5.0, y)
    assert r[E["climb"]] == pytest.approx(40.0 * math.tan(-0.05))  # speed reference, not measured 30 m/s
    assert ap.references(20.0, y)[E["climb"]] == pytest.approx(40.0 * math.tan(-0.1))
    with pytest.raises(ValueError, match="not both"):
        Target("speed", 3.0, times=(0.0,), values=(1.0,))


def test_switching_an_inceptor_to_open_loop_freezes_its_last_command():
    p1 = Phase(0.0, "hold", (Target("lateral_speed", 2.0),))
    p2 = Phase(0.5, "free", (Target("lateral_speed", 2.0),), open_loop=("stick_lat",))
    ap = Autopilot(default_gains(), [p1, p2], [0.0, 0.0, 0.5, 0.0])
    s = _hover_state()
    ap.reset(s)
    cmds = np.array([ap.step(i * DT, s, DT) for i in range(200)])
    k = int(0.5 / DT)
    assert cmds[k - 1, 0] != 0.0  # the lateral-speed loop was moving the stick
    assert np.all(cmds[k:, 0] == pytest.approx(cmds[k - 1, 0], abs=1e-4))  # frozen, no jump
    # and a later phase that closes the loop again starts from that value
    p3 = Phase(1.0, "closed", (Target("lateral_speed"),))
    ap = Autopilot(default_gains(), [p1, p2, p3], [0.0, 0.0, 0.5, 0.0])
    ap.reset(s)
    cmds = np.array([ap.step(i * DT, s, DT) for i in range(300)])
    assert abs(cmds[int(1.0 / DT), 0] - cmds[int(1.0 / DT) - 1, 0]) < 1e-3


def _measure_twin(state, altitude0, wind):
    """Slow, obviously correct twin of measure() from sim.conventions."""
    from sim.conventions import quat_to_dcm, quat_to_euler

    x = np.asarray(state, float)
    R = quat_to_dcm(x[6:10])
    v_ned = R @ x[0:3]
    air = v_ned - np.asarray(wind, float)
    phi, theta, psi = quat_to_euler(x[6:10])
    H = np.array([[math.cos(psi), math.sin(psi), 0.0], [-math.sin(psi), math.cos(psi), 0.0]])
    vx, vy = H @ air
    return np.array([vx, vy, -v_ned[2], altitude0 - x[12], phi, theta, psi, *x[3:6]]), np.linalg.norm(air)


@settings(max_examples=80, deadline=None)
@given(
    hnp_state=st.lists(st.floats(-50, 50), min_size=13, max_size=13),
    wind=st.lists(st.floats(-20, 20), min_size=3, max_size=3),
    alt0=st.floats(-100, 3000),
)
def test_measure_matches_its_numpy_twin(hnp_state, wind, alt0):
    x = np.array(hnp_state)
    if np.linalg.norm(x[6:10]) < 1e-3:
        x[6] = 1.0
    m = measure(x, alt0, wind)
    y, va = _measure_twin(x, alt0, wind)
    assert np.allclose(m.y, y, rtol=1e-12, atol=1e-9)
    assert m.airspeed == pytest.approx(va, rel=1e-12, abs=1e-9)
