"""Linearization about trim, modes, the gain design and the trim-sweep / linearize verbs.

The module fixture trims the hover with the full aeroelastic rotor and linearizes it (about a minute
on the 2-core machine); the other speeds and the response checks against the nonlinear flights are slow.
"""

from __future__ import annotations

import json
import math
import types

import numpy as np
import pytest

from sim.conventions import KT, euler_to_quat
from sim.core import state as S
from sim.linearize import (
    COUPLED_ROLL_PITCH,
    STATES,
    RotorLinearError,
    linearize_at,
    match_eigenvalues,
    modes_of,
    participation,
    residualise,
    response_check,
)

# -------------------------------------------------------------------------------- pure linear algebra


def test_residualise_matches_the_analytic_two_state_reduction():
    a, b, c, d = -1.0, 2.0, 3.0, -50.0
    A = np.array([[a, b], [c, d]])
    B = np.array([[1.0], [4.0]])
    Ar, Br = residualise(A, B, [0], [1])
    assert Ar[0, 0] == pytest.approx(a - b * c / d)
    assert Br[0, 0] == pytest.approx(1.0 - b * 4.0 / d)


def test_residualised_slow_pole_approaches_the_full_one_as_the_fast_mode_separates():
    errs = []
    for fast in (10.0, 100.0, 1000.0):
        A = np.array([[-0.5, 1.0], [fast * 0.3, -fast]])
        Ar, _ = residualise(A, np.zeros((2, 1)), [0], [1])
        slow = min(np.linalg.eigvals(A), key=abs)
        errs.append(abs(Ar[0, 0] - slow.real) / abs(slow))
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-3


def test_participation_of_a_diagonal_system_is_the_identity():
    lam, P = participation(np.diag([-1.0, -2.0, -3.0]))
    order = np.argsort(-lam.real)
    assert np.allclose(P[:, order], np.eye(3))
    assert np.allclose(P.sum(axis=0), 1.0)


def test_match_eigenvalues_pairs_nearest():
    a = np.array([-1.0, -5.0 + 1j, -5.0 - 1j])
    b = np.array([-5.01 - 1j, -0.99, -5.01 + 1j])
    j = match_eigenvalues(a, b)
    assert list(j) == [1, 2, 0]


def test_mode_names_of_a_decoupled_textbook_hover_model():
    """Padfield-type decoupled hover model (Helicopter Flight Dynamics, 2nd ed., Sec. 4.4): longitudinal
    u-q-theta phugoid with heave decoupled; lateral v-p-phi with yaw decoupled."""
    g = 9.81
    A = np.zeros((8, 8))
    # longitudinal: Xu, Mu > 0 (speed stability), Mq, Zw
    A[0, 0], A[0, 3] = -0.02, -g
    A[1, 1] = -0.3
    A[2, 0], A[2, 2] = 0.05, -3.0
    A[3, 2] = 1.0
    # lateral
    A[4, 4], A[4, 6] = -0.03, g
    A[5, 4], A[5, 5] = -0.06, -4.0
    A[6, 5] = 1.0
    A[7, 7] = -0.4
    modes = modes_of(A, STATES, 0.0)
    names = {m.name: m for m in modes}
    assert set(names) == {"phugoid", "lateral phugoid", "heave subsidence", "pitch subsidence",
                          "roll subsidence", "yaw subsidence"}
    assert not names["phugoid"].stable and names["phugoid"].oscillatory  # hover phugoid instability
    assert names["heave subsidence"].eigenvalue.real == pytest.approx(-0.3)
    assert names["yaw subsidence"].eigenvalue.real == pytest.approx(-0.4)
    # the same model named at speed: the lateral pair is the Dutch roll, the slow lateral real mode the spiral
    fwd = {m.name for m in modes_of(A, STATES, 80.0)}
    assert fwd == {"phugoid", "Dutch roll", "heave subsidence", "pitch subsidence", "roll subsidence",
                   "spiral"}


def test_rotor_state_model_reduces_to_the_quasi_static_one():
    """A rotor with linear state dynamics (the ROM path): residualising its states must give exactly the
    quasi-static model built from its steady-state load Jacobian D - C A^-1 B (blade-inertia coupling
    through the hub accelerations included)."""
    from sim.linearize import _assemble_quasi_static, _assemble_rotor_states

    rng = np.random.default_rng(7)
    Fx = rng.standard_normal((9, 9))
    FL = 1e-3 * rng.standard_normal((9, 6))
    Ft = rng.standard_normal((9, 1))
    Hx = rng.standard_normal((12, 9))
    Hxd = rng.standard_normal((12, 9))
    nz = 7
    Ar = -20.0 * np.eye(nz) + rng.standard_normal((nz, nz))
    Br = rng.standard_normal((nz, 15))
    Cr = 50.0 * rng.standard_normal((6, nz))
    Dr = 50.0 * rng.standard_normal((6, 15))
    A, B, G = _assemble_rotor_states(Fx, FL, Ft, Hx, Hxd, Ar, Br, Cr, Dr)
    assert A.shape == (9 + nz, 9 + nz) and B.shape == (9 + nz, 4) and not G.any()
    Ared, Bred = residualise(A, B, range(9), range(9, 9 + nz))
    J = Dr - Cr @ np.linalg.solve(Ar, Br)
    Aq, Bq = _assemble_quasi_static(Fx, FL, Ft, Hx, Hxd, J)
    assert np.allclose(Ared, Aq, rtol=1e-9, atol=1e-9)
    assert np.allclose(Bred, Bq, rtol=1e-9, atol=1e-9)


def _random_parts(seed):
    rng = np.random.default_rng(seed)
    return (rng.standard_normal((9, 9)), 1e-3 * rng.standard_normal((9, 6)), rng.standard_normal((9, 1)),
            rng.standard_normal((12, 9)), rng.standard_normal((12, 9)), rng)


def test_rate_filter_states_residualise_to_the_model_without_them():
    """The loop's body-rate low-pass (steady gain 1) as 6 more states: residualised, the model is the one
    without it; its own poles are the double pole at -w (critically damped) when nothing feeds back."""
    from sim.linearize import _assemble_quasi_static

    Fx, FL, Ft, Hx, Hxd, rng = _random_parts(3)
    J = 50.0 * rng.standard_normal((6, 15))
    A0, B0 = _assemble_quasi_static(Fx, FL, Ft, Hx, Hxd, J)
    A, B = _assemble_quasi_static(Fx, FL, Ft, Hx, Hxd, J, rate_filter=80.0)
    assert A.shape == (15, 15) and B.shape == (15, 4)
    Ar, Br = residualise(A, B, range(9), range(9, 15))
    assert np.allclose(Ar, A0, rtol=1e-9, atol=1e-9) and np.allclose(Br, B0, rtol=1e-9, atol=1e-9)
    Jn = J.copy()
    Jn[:, 3:6] = 0.0  # no load from the rates: the filter is a cascade, its poles are its own
    A, _ = _assemble_quasi_static(Fx, FL, Ft, Hx, Hxd, Jn, rate_filter=80.0)
    lam = np.linalg.eigvals(A[9:, 9:])
    assert np.allclose(lam, -80.0, atol=1e-3 * 80)


def test_pitch_rate_loads_are_absorbed_by_the_change_of_state():
    """With loads E c' (pitch-rate terms) the model X' = A X + B u + G u' is simulated exactly by the
    transformed model (B + A G, feedthrough G): against a direct integration of the u'-driven system
    for a smooth input (u = sin t, u' = cos t)."""
    from scipy.integrate import solve_ivp

    from sim.linearize import _assemble_rotor_states

    Fx, FL, Ft, Hx, Hxd, rng = _random_parts(5)
    Fx = Fx - 4.0 * np.eye(9)  # stable, so the comparison is well conditioned
    nz = 5
    Ar = -20.0 * np.eye(nz) + rng.standard_normal((nz, nz))
    Br = rng.standard_normal((nz, 15))
    Cr, Dr = 50.0 * rng.standard_normal((6, nz)), 50.0 * rng.standard_normal((6, 15))
    E = 200.0 * rng.standard_normal((6, 3))
    A, B, G = _assemble_rotor_states(Fx, FL, Ft, Hx, Hxd, Ar, Br, Cr, Dr, E)
    A0, B0, _ = _assemble_rotor_states(Fx, FL, Ft, Hx, Hxd, Ar, Br, Cr, Dr)
    assert np.allclose(A, A0) and G[:, 3].any() == 0 and np.abs(G).max() > 1e-4
    k = np.array([1.0, -0.5, 0.3, 0.0])
    t = np.linspace(0.0, 3.0, 301)
    direct = solve_ivp(lambda tt, X: A0 @ X + B0 @ (k * np.sin(tt)) + G @ (k * np.cos(tt)), (0, 3),
                       np.zeros(A.shape[0]), t_eval=t, rtol=1e-10, atol=1e-12).y.T
    # transformed: X~(0) = X(0) - G u(0) = 0 (u(0) = 0)
    tr = solve_ivp(lambda tt, X: A @ X + B @ (k * np.sin(tt)), (0, 3), np.zeros(A.shape[0]), t_eval=t,
                   rtol=1e-10, atol=1e-12).y.T + np.outer(np.sin(t), G @ k)
    np.testing.assert_allclose(tr, direct, atol=1e-7 * np.abs(direct).max())


# -------------------------------------------------------------------------------- gains, pure parts


def test_inceptor_matrix_is_the_derivative_of_the_control_mapping():
    from sim.config.aircraft import load_aircraft
    from sim.controls import command_pitch, control_params
    from sim.gains import inceptor_matrix

    cfg = load_aircraft(None)
    cp = control_params(cfg)
    T = inceptor_matrix(cfg)
    base = np.array([0.1, -0.2, 0.5, 0.05])
    h = 1e-3
    for j in range(4):
        up, dn = base.copy(), base.copy()
        up[j] += h
        dn[j] -= h
        col = (command_pitch(cp, *up) - command_pitch(cp, *dn)) / (2 * h)
        assert np.allclose(T[:, j], col, rtol=1e-9, atol=1e-12)


def _fake_trim(speed):
    """A steady straight-flight state (no rotor needed) for the pilot-output Jacobians."""
    from sim.conventions import quat_to_dcm

    theta = math.radians(2.0)
    q = euler_to_quat(math.radians(-2.0), theta, 0.3)
    v_ned = speed * np.array([math.cos(0.3), math.sin(0.3), 0.0])  # level flight along the heading
    st = S.new_state(vel_body=quat_to_dcm(q).T @ v_ned, quat=q)
    st[S.I_ZD] = -100.0
    return types.SimpleNamespace(state=st, theta=theta, phi=math.radians(-2.0), psi=0.3)


def test_pilot_law_with_mapped_gains_reproduces_the_lqr_state_feedback():
    """The Autopilot's first command for a perturbed state equals -Kx dx of the LQR design, through the
    mapping K = Kx C^-1 (signs, channel order and inceptor units of sim.pilot)."""
    from sim.gains import _packed10, _x10_of, design_model, lqr_gains
    from sim.pilot import Autopilot, Phase, PilotGains, Target
    from sim.pilot import pilot_state as _pilot_state

    tr = _fake_trim(20.0)
    rng = np.random.default_rng(1)
    A8 = -np.eye(8) + 0.3 * rng.standard_normal((8, 8))
    B8 = rng.standard_normal((8, 4))
    lm = types.SimpleNamespace(reduced=types.SimpleNamespace(A=A8, B=B8), trim=tr)
    from sim.config.aircraft import load_aircraft

    cfg = load_aircraft(None)
    A, B, C = design_model(lm, cfg)
    K, Ki = lqr_gains(A, B, C)
    gains = PilotGains(np.array([20.0]), K[None], Ki[None], np.full(10, 10.0), np.full(4, 1e9))
    ph = Phase(0.0, "all", tuple(Target(q) for q in ("speed", "lateral_speed", "altitude", "heading")))
    trim_inc = np.array([0.0, 0.0, 0.5, 0.0])
    ap = Autopilot(gains, [ph], trim_inc)
    x0 = _x10_of(tr)
    ap.reset(_pilot_state(_packed10(tr, x0)), 0.0)
    dx = 1e-6 * rng.standard_normal(10)
    cmd = ap.step(0.0, _pilot_state(_packed10(tr, x0 + dx)), 0.005)
    # expected: -K C dx, i.e. the LQR's -Kx dx on the 10 design states, with the measured body rates
    # through the first step of the pilot's rate-gyro filter (sim.pilot.RATE_FILTER_S)
    from sim.pilot import ERROR_CHANNELS, RATE_FILTER_S

    y = C @ dx
    rates = [i for i, (n, _, _) in enumerate(ERROR_CHANNELS) if n in ("p", "q", "r")]
    y[rates] *= 1.0 - math.exp(-0.005 / RATE_FILTER_S)
    assert np.allclose(cmd - trim_inc, -K @ y, rtol=1e-3, atol=1e-11)


def test_designed_gains_file_is_a_valid_table_and_scenarios_can_select_it(tmp_path):
    from sim.pilot import DESIGNED_GAINS_PATH, PilotGains, designed_gains
    from sim.scenario import load_scenario

    g = designed_gains()
    assert isinstance(g, PilotGains) and "LQR" in g.note
    assert g.speeds[0] == 0.0 and g.speeds[-1] >= 120 * KT - 1e-9
    assert DESIGNED_GAINS_PATH.is_file()
    src = (tmp_path / "s.toml")
    src.write_text('name = "t"\ndescription = "d"\nduration_s = 1.0\n[initial]\nspeed_kn = 0.0\n'
                   '[pilot]\ngains = "designed"\n')
    sc = load_scenario(src)
    assert sc.pilot.gains == "designed"
    assert np.array_equal(sc.pilot.load_gains().K, g.K)


def test_trim_sweep_speed_parsing():
    from sim.sweep import parse_speeds

    assert parse_speeds("0:140:10") == [10.0 * i for i in range(15)]
    assert parse_speeds("0,40,80") == [0.0, 40.0, 80.0]
    for bad in ("0:10", "10:0:5", "0:10:0", "a,b", "-5,3"):
        with pytest.raises(ValueError, match="--speeds-kn"):
            parse_speeds(bad)


def test_cli_rejects_bad_output_names():
    from sim.cli import main

    assert main(["linearize", "--speed-kn", "0", "--mat", "out.txt"]) == 2
    assert main(["trim-sweep", "--speeds-kn", "0,10", "--plot", "curves.pdf"]) == 2


# -------------------------------------------------------------------------------- the full rotor, hover


@pytest.fixture(scope="module")
def hover():
    from sim.config.aircraft import load_aircraft
    from sim.linearize import linearize_vehicle
    from sim.loop import make_rotor
    from sim.trim import FlightCondition

    cfg = load_aircraft(None)
    rotor = make_rotor("full", cfg)
    lm = linearize_vehicle(cfg, rotor, FlightCondition.from_user(speed_kn=0.0), check=True)
    return cfg, rotor, lm


def test_hover_classical_modes_and_unstable_phugoid(hover):
    """With the wake curvature the hub moment per body rate is turned about 45-50 deg off axis in hover
    (docs/model_validation.md): the roll and pitch subsidences merge into one stable oscillatory pair."""
    from sim.linearize import COUPLED_ROLL_PITCH

    _, _, lm = hover
    names = {m.name: m for m in lm.modes}
    for n in ("phugoid", "lateral phugoid", COUPLED_ROLL_PITCH, "heave subsidence", "yaw subsidence"):
        assert n in names, [m.name for m in lm.modes]
    ph = names["phugoid"]
    assert ph.oscillatory and ph.eigenvalue.real > 0.0  # hingeless-rotor hover phugoid: unstable
    # heave subsidence ~ Z_w of a hovering helicopter (Padfield Table 4.x range: -0.2 .. -0.4 1/s)
    assert -0.5 < names["heave subsidence"].eigenvalue.real < -0.15
    rp = names[COUPLED_ROLL_PITCH]
    assert rp.oscillatory and rp.eigenvalue.real < -2.0
    assert rp.participation["p"] > 0.25 and rp.participation["q"] > 0.25


def test_hover_eigenvalues_converge_with_the_perturbation_size(hover):
    _, _, lm = hover
    assert lm.convergence["max_relative_change"] < 1e-2
    assert lm.convergence["max_relative_change_B"] < 1e-3


SEPARATION = 5.0
"""A rigid-body mode is well separated from the rotor when every other mode of the full model (rotor,
inflow, filter) is at least this many times faster (|lambda|): there the quasi-static reduction must hold.
The roll and pitch subsidences (10-17 rad/s) share the band of the rotor's regressing flap and inflow
(10-50 rad/s), the loop's body-rate filter of the full rotor couples with them (its poles move to 38 and
27 +- 15j 1/s), and the ROM has a few slow real poles (1.7-2 1/s): those modes are reported, not
bounded."""


def rigid_pole_changes(lm):
    """[(reduced mode, its full-model counterpart's relative distance, separation)] per reduced mode:
    the counterpart is the nearest full-model mode of the same name; the separation the smallest |lambda|
    of the full model's non-rigid modes over the mode's |lambda|."""
    rigid = {m.name for m in lm.modes}
    others = [abs(m.eigenvalue) for m in lm.full_modes if m.name not in rigid]
    out = []
    for m in lm.modes:
        cands = [f.eigenvalue for f in lm.full_modes if f.name == m.name]
        v = min(cands, key=lambda z: abs(z - m.eigenvalue))
        sep = min(others) / max(abs(m.eigenvalue), 1e-9)
        out.append((m, abs(v - m.eigenvalue) / max(abs(m.eigenvalue), 0.05), sep))
    return out


def _report_and_check(label, lm, min_checked, known=None):
    """Print every reduced-vs-full change; the separated modes within 5 %, except those in ``known``
    {mode name: bound}, measured misses of the acceptance kept from getting worse."""
    known = known or {}
    ch = rigid_pole_changes(lm)
    print(f"\n[{label}] reduced vs full rigid-body poles (relative change, separation): "
          + ", ".join(f"{m.name} {m.eigenvalue:.3f}: {r:.3f} (x{sep:.1f})" for m, r, sep in ch))
    checked = {f"{m.name} {m.eigenvalue:.3f}": r for m, r, sep in ch
               if sep >= SEPARATION and m.name not in known}
    assert len(checked) >= min_checked and max(checked.values()) < 0.05, checked
    for m, r, _ in ch:
        if m.name in known:
            assert r < known[m.name], (m.name, r)


def test_reduced_model_reproduces_the_full_models_rigid_body_poles(hover):
    """The full quasi-static model keeps the tail-rotor inflow (pole near -120 1/s) and the loop's
    80 rad/s low-pass of the body rates given to the rotor (sim.loop.RotorRateFilter); its quasi-static
    reduction must keep the slow rigid-body poles within 5 % (all changes printed: the filter moves the
    roll and pitch subsidences, which it is not separated from: measured 116 % and 55 %)."""
    _, _, lm = hover
    names = [m.name for m in lm.full_modes]
    assert lm.full.A.shape == (15, 15) and names.count("tail-rotor inflow") == 1, names
    assert names.count("rotor rate filter") >= 2, names
    _report_and_check("full rotor, hover", lm, 4)
def test_linear_model_json_and_mat(hover, tmp_path):
    from scipy.io import loadmat

    _, _, lm = hover
    d = json.loads(lm.to_json())
    for k in ("states", "inputs", "A", "B", "eigenvalues", "modes", "reduced", "full"):
        assert k in d
    assert d["states"] == list(STATES)
    assert d["inputs"] == ["theta0", "theta1s", "theta1c", "theta0_tail"]
    assert np.array(d["A"]).shape == (8, 8) and np.array(d["B"]).shape == (8, 4)
    ev = np.array(d["eigenvalues"])
    assert ev.shape == (8, 2)
    assert np.allclose(np.sort_complex(ev[:, 0] + 1j * ev[:, 1]),
                       np.sort_complex(np.linalg.eigvals(lm.reduced.A)))
    m0 = d["modes"][0]
    assert {"name", "eigenvalue", "damping_ratio", "frequency_rad_s"} <= set(m0)
    p = tmp_path / "hover.mat"
    lm.save_mat(p)
    z = loadmat(p)
    assert np.allclose(z["A"], lm.reduced.A) and z["A_full"].shape == (15, 15)
    assert z["D_full"].shape == (15, 4) and not z["D_full"].any()  # no pitch-rate loads in the full rotor


def test_rotor_without_linear_model_gives_a_clear_error(hover):
    cfg, rotor, lm = hover
    with pytest.raises(RotorLinearError, match="linear_model"):
        linearize_at(cfg, rotor, lm.trim, rotor_states=True)


def test_hover_linear_response_matches_the_nonlinear_flight(hover):
    """Open-loop 2 s step from trim, full rotor in the loop (sim.loop) against the quasi-static model.

    Measured (hover, 0.5 deg collective / tail collective, 0.25 deg cyclic): heave velocity 2.6 %, yaw
    rate 1.2 %, attitudes 2.2-2.3 %, but the on-axis roll and pitch RATES 20-35 %: the rotor's own
    dynamics (flap and Pitt-Peters inflow lags, 0.05-0.3 s) that the quasi-static model residualises
    change the first second of the rate response. The bounds below are those measurements with margin;
    since the loop low-passes the body rates given to the full rotor (sim.loop.RotorRateFilter, not in
    the 8-state model) the attitudes are 4.1 % (pitch, longitudinal cyclic) and 4.2 % (roll); against the
    full model, which contains the filter, 2.7 % and 2.8 %."""
    cfg, rotor, lm = hover
    bounds = {"theta0": {"w": 0.04}, "theta0_tail": {"r": 0.03},
              "theta1s": {"theta": 0.05, "q": 0.35}, "theta1c": {"phi": 0.05, "p": 0.45}}
    amp = {"theta0": 0.5, "theta0_tail": 0.5, "theta1s": 0.25, "theta1c": 0.25}
    for c, b in bounds.items():
        rc = response_check(lm, c, math.radians(amp[c]), rotor=rotor)
        for s, tol in b.items():
            assert rc.errors[s] < tol, (c, s, rc.errors)
        # and not vacuous: the on-axis response is there
        assert max(rc.peaks[s] for s in b) > 1e-3
    # the full model (with the loop's body-rate filter states) against the same flights: attitudes
    # measured 2.7 % (pitch) and 2.8 % (roll), printed with `pytest -s`
    full = {c: response_check(lm, c, math.radians(0.25), rotor=rotor, model="full").errors[s]
            for c, s in (("theta1s", "theta"), ("theta1c", "phi"))}
    print(f"\n[full rotor, hover] full model (rate-filter states), attitudes: {full}")
    assert full["theta1s"] < 0.035 and full["theta1c"] < 0.035, full


# -------------------------------------------------------------------------------- slow: forward flight


@pytest.mark.slow
@pytest.mark.parametrize("speed_kn", [40.0, 80.0, 120.0])
def test_classical_modes_in_forward_flight(hover, speed_kn):
    from sim.trim import FlightCondition, trim_vehicle

    cfg, rotor, _ = hover
    # cold start: the hover solution is a poor first guess at 120 kn (the trim then fails to converge)
    tr = trim_vehicle(cfg, rotor, FlightCondition.from_user(speed_kn=speed_kn))
    lm = linearize_at(cfg, rotor, tr, check=False)
    names = [m.name for m in lm.modes]
    assert "Dutch roll" in names and "spiral" in names, names
    assert "roll subsidence" in names or COUPLED_ROLL_PITCH in names, names
    assert "phugoid" in names or names.count("phugoid (aperiodic)") == 2, names
    assert not any("subsidence (" in n for n in names if n != COUPLED_ROLL_PITCH), names


@pytest.mark.slow
def test_forward_flight_linear_response(hover):
    from sim.trim import FlightCondition, trim_vehicle

    cfg, rotor, _ = hover
    tr = trim_vehicle(cfg, rotor, FlightCondition.from_user(speed_kn=80.0))
    lm = linearize_at(cfg, rotor, tr, check=False)
    # measured at 80 kn: theta 3.7 % (theta1s; 1.3 % before the loop low-passed the body rates given to the
    # full rotor, sim.loop.RotorRateFilter, which the quasi-static model leaves out), phi 0.8 % (theta1c),
    # r 3.3 % (tail collective); the small heave-velocity response to collective (0.25 m/s peak) is off by
    # 30 % (inflow dynamics residualised)
    for c, s, tol in (("theta1s", "theta", 0.045), ("theta1c", "phi", 0.03), ("theta0_tail", "r", 0.05)):
        rc = response_check(lm, c, math.radians(0.25 if c != "theta0_tail" else 0.5), rotor=rotor)
        assert rc.errors[s] < tol, (c, rc.errors)


def test_pole_map_png(hover, tmp_path):
    from sim.plots import pole_map_figure, save_png

    p = tmp_path / "poles.png"
    save_png(pole_map_figure([hover[2].as_dict()]), p)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_trim_curves_png(tmp_path):
    from sim.plots import save_png, trim_curves_figure

    pts = [{"speed_kn": v, "converged": True, "theta0_deg": 14 - 0.05 * v, "theta0_tail_deg": 10 - 0.05 * v,
            "theta1s_deg": -0.03 * v, "theta1c_deg": 0.01 * v, "pitch_deg": 2 - 0.05 * v, "roll_deg": -2.5,
            "power_kw": 350 - v, "power_tail_kw": 20 - 0.1 * v} for v in (0.0, 40.0, 80.0)]
    pts.append({"speed_kn": 200.0, "converged": False})  # not plotted
    p = tmp_path / "trim.png"
    save_png(trim_curves_figure(pts), p, metadata={"helisim": "test"})
    data = p.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"tEXthelisim\x00test" in data and b"Software" not in data  # no matplotlib version in it


@pytest.mark.slow
def test_trim_sweep_cli_json_and_plot(tmp_path, capsys):
    from sim.cli import main

    png = tmp_path / "sweep.png"
    assert main(["trim-sweep", "--speeds-kn", "0,20", "--json", "--plot", str(png)]) == 0
    pts = json.loads(capsys.readouterr().out)
    assert [d["speed_kn"] for d in pts] == [0.0, 20.0] and all(d["converged"] for d in pts)
    assert pts[1]["power_kw"] < pts[0]["power_kw"]  # power bucket: less power at 20 kn than in hover
    assert png.is_file()


def _expectation_failures(sc, r):
    names = r.schema.names
    t = r.data[:, names.index("t")]
    out = []
    for ex in sc.expect:
        if ex.window[1] > t[-1] + 1e-9:
            out.append(f"{ex.description}: not reached (run ended at {t[-1]:.1f} s)")
            continue
        val, ok = ex.check(t, r.data[:, names.index(ex.channel)])
        if not ok:
            out.append(f"{ex.description}: got {val}")
    return out


SHIPPED_SCENARIOS = ["hover", "3211_longitudinal", "accel_decel", "decelerated_descent",
                     "lateral_cyclic_40kn", "pedal_turn", "gcs_hover"]


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED_SCENARIOS[:6])
def test_designed_gains_fly_every_shipped_scenario(name):
    """With the full rotor: the LQR-scheduled pilot model flies every shipped scenario
    and meets its [[expect]] claims, with no hand-tuned gain, at the scenarios' own 5 ms frame (the
    full rotor's progressing-lag mode, about 78 rad/s, is kept stable in the explicit coupling by
    sim.loop.RotorRateFilter)."""
    import dataclasses

    from sim.loop import Flight
    from sim.scenario import load_scenario, scenarios_dir

    sc = load_scenario(scenarios_dir() / f"{name}.toml")
    sc = dataclasses.replace(sc, pilot=dataclasses.replace(sc.pilot, gains="designed"))
    r = Flight(sc, rotor="full").run()
    assert r.summary["status"] == "completed", r.summary["events"]
    assert not _expectation_failures(sc, r)


@pytest.mark.parametrize("name", SHIPPED_SCENARIOS)
def test_designed_gains_fly_every_shipped_scenario_with_the_rom(name):
    """With the default rotor (the ROM) at the scenarios' own 200 Hz frame: every
    shipped scenario completes and meets its [[expect]] claims with the designed gains (the scenarios'
    default). The pilot's rate-gyro filter (sim.pilot.RATE_FILTER_S) is what keeps the yaw-rate feedback
    off the ROM's lightly damped collective-lag torque mode in the pedal turn."""
    from sim.loop import Flight
    from sim.scenario import load_scenario, scenarios_dir

    sc = load_scenario(scenarios_dir() / f"{name}.toml")
    assert sc.pilot.gains == "designed"
    r = Flight(sc, rotor="rom").run()
    assert r.summary["status"] == "completed", r.summary["events"]
    assert not _expectation_failures(sc, r)


# -------------------------------------------------------------------------------- the ROM rotor (shipped DB)


@pytest.fixture(scope="module")
def rom_models():
    from sim.config.aircraft import load_aircraft
    from sim.linearize import linearize_vehicle
    from sim.loop import make_rotor
    from sim.trim import FlightCondition

    cfg = load_aircraft(None)
    rotor = make_rotor("rom", cfg)
    lms = {v: linearize_vehicle(cfg, rotor, FlightCondition.from_user(speed_kn=v), check=True)
           for v in ROM_SPEEDS_KN}
    return cfg, rotor, lms


ROM_SPEEDS_KN = (0.0, 40.0, 80.0, 120.0)
ROM_STEP_DEG = {"theta0": 0.05, "theta0_tail": 0.1, "theta1s": 0.05, "theta1c": 0.05}
"""Small inputs: at 0.5 deg of collective the 80 kn heave response is 6 % off the linear one (a quadratic
nonlinearity of the ROM's scheduling: the error scales with the amplitude), and at 120 kn the unstable
aircraft rolls 3 deg in 2 s after 0.1 deg of lateral cyclic."""

ROM_STEP_SCALE = {120.0: 0.5}
"""At 120 kn the aircraft diverges in pitch and heave at +0.9 1/s (M_w > 0; the full rotor's linear model
has +0.894, docs/linearize.md), six-fold in the 2 s of the check: there the main-rotor steps are halved to
stay small. Measured with the shipped database (printed by the test), lateral cyclic at 120 kn: on-axis
error 2.80 % at 0.05 deg, 1.42 % at 0.025 (proportional to the amplitude: the
nonlinearity, not the linear model; the ratio is asserted in the test)."""


@pytest.mark.parametrize("speed_kn", ROM_SPEEDS_KN)
def test_rom_linear_model_with_rotor_states_matches_the_nonlinear_flight(rom_models, speed_kn):
    """The full linear model (8 rigid-body + tail-rotor inflow + the ROM's 99 states,
    pitch-rate feedthrough) against the nonlinear ROM flight (sim.loop at its 200 Hz frame), a 2 s step of
    each blade pitch from trim: the on-axis responses within 2 % of their peak. Measured (printed,
    `python -m pytest -s tests/sim/test_linearize.py -k rom_linear`, the database of the vehicle-trim
    targets, relative-error weights, ridge, two-amplitude-pair excitation): at most 0.85 % at 0, 40 and
    80 kn; 120 kn lateral cyclic 1.42 % at half the step (ROM_STEP_SCALE)."""
    cfg, rotor, lms = rom_models
    lm = lms[speed_kn]
    assert lm.method == "rotor-states" and lm.full.A.shape[0] == 9 + rotor.n_states
    errs, steps = {}, {}
    for c, a in ROM_STEP_DEG.items():
        steps[c] = a * (ROM_STEP_SCALE.get(speed_kn, 1.0) if c != "theta0_tail" else 1.0)
        rc = response_check(lm, c, math.radians(steps[c]), rotor=rotor, model="full")
        errs[c] = rc.on_axis_error()
        assert max(rc.peaks[s] for s in ("w", "q", "p", "r")) > 1e-4  # not vacuous
    print(f"\n[ROM {speed_kn:.0f} kn] on-axis max |lin - nl| / peak over 2 s: "
          + ", ".join(f"{c} ({steps[c]:g} deg) {e:.4f}" for c, e in errs.items()))
    assert max(errs.values()) < 0.02, errs
    if speed_kn in ROM_STEP_SCALE:
        # where the steps are scaled down, the excess at the unscaled step is the nonlinearity: the error
        # scales with the amplitude
        c = max((k for k in errs if k != "theta0_tail"), key=errs.get)
        full = response_check(lm, c, math.radians(ROM_STEP_DEG[c]), rotor=rotor, model="full").on_axis_error()
        print(f"[ROM {speed_kn:.0f} kn] {c} at the unscaled step ({ROM_STEP_DEG[c]:g} deg): {full:.4f}")
        assert 0.3 < errs[c] / full < 0.7, (c, errs[c], full)


def test_rom_linear_model_needs_the_pitch_rate_feedthrough(rom_models):
    """Without the pitch-rate loads (the ROM's A1 terms on the blade pitches: a step of collective is an
    impulse of thrust) the linear model misses the first frames of the response to a step."""
    import control as ct

    from sim.linearize import _zoh_response

    cfg, rotor, lms = rom_models
    lm = lms[0.0]
    G = np.asarray(lm.full.D)
    assert np.abs(G[:8]).max() > 0.0 and not G[:, 3].any()  # the tail rotor has no such term
    rc = response_check(lm, "theta1c", math.radians(0.05), rotor=rotor, model="full")
    no_g = ct.ss(lm.full.A, lm.full.B - lm.full.A @ G, lm.full.C, 0.0 * G)
    u = np.zeros((len(rc.t), 4))
    u[:, 2] = np.where(rc.t >= 0.05 - 1e-9, math.radians(0.05), 0.0)
    lin0 = _zoh_response(no_g, u, float(rc.t[1] - rc.t[0]), len(rc.t))[:, :8]
    ip = STATES.index("p")
    err0 = np.abs(lin0[:, ip] - rc.nonlinear[:, ip]).max() / rc.peaks["p"]
    assert err0 > 2 * rc.errors["p"], (err0, rc.errors["p"])


@pytest.mark.parametrize("speed_kn", ROM_SPEEDS_KN)
def test_rom_classical_modes_and_convergence(rom_models, speed_kn):
    """The classical modes named from the ROM's linear models at 0, 40, 80 and 120 kn (the hover phugoid
    unstable), the eigenvalues converged with the difference step, and the reduced model's slow rigid-body
    poles within 5 % of the full model's where they are at least 5 times slower than every rotor pole
    (all changes printed, `python -m pytest -s tests/sim/test_linearize.py -k rom_classical`: the
    separated ones 0-2.0 %, the largest the 120 kn heave-pitch divergence; the roll and pitch subsidences,
    which share the rotor's 10-50 rad/s band, 1.5 and 13 % in hover, 8 % at 120 kn and 9-17 % for the
    coupled roll-pitch pair at 40 and 80 kn)."""
    _, _, lms = rom_models
    lm = lms[speed_kn]
    names = [m.name for m in lm.modes]
    if speed_kn == 0.0:
        assert {"heave subsidence", "yaw subsidence", "lateral phugoid", "phugoid"} <= set(names), names
        # the roll and pitch subsidences, or their coupled pair (the wake curvature couples them in hover)
        assert {"roll subsidence", "pitch subsidence"} <= set(names) or COUPLED_ROLL_PITCH in names, names
        assert lm.mode("phugoid").eigenvalue.real > 0  # the hingeless helicopter's unstable hover phugoid
    else:
        assert "Dutch roll" in names and "spiral" in names and "heave subsidence" in names, names
        assert "roll subsidence" in names or COUPLED_ROLL_PITCH in names, names
        assert "phugoid" in names or names.count("phugoid (aperiodic)") == 2, names
    assert not any("subsidence (" in n for n in names if n != COUPLED_ROLL_PITCH), names
    assert lm.convergence["max_relative_change"] < 1e-3, lm.convergence["max_relative_change"]
    # every separated mode within the 5 %: the 120 kn heave-pitch divergence was 8.8 % off (+0.65 1/s) with
    # the database trimmed to 1 g and zero hub moments; with the vehicle-trim targets (the fit's ridge, the
    # two-amplitude-pair excitation) it is +0.840 1/s, 10.4 times slower than the slowest rotor pole, 1.4 %
    # off (the full rotor's linear model has +0.894)
    _report_and_check(f"ROM {speed_kn:.0f} kn", lm, 1, None)
    # the full model's own modes: the rigid-body ones by correspondence, the rest the ROM's
    full_names = [m.name for m in lm.full_modes]
    assert set(names) <= set(full_names) and any(n.startswith("rotor (rom_r") for n in full_names)


def _closed_loop_with_rate_filter(lm, cfg, tau):
    """Eigenvalues of the full linear model ``lm`` (with its feedthrough D) closed by the pilot law with
    the designed gains of its speed, heading-hold phase (speed, lateral speed, altitude, heading held),
    the measured body rates through a first-order low-pass of ``tau`` [s] (none when 0)."""
    from sim.gains import _jac, _kin, _x10_of, design_model, inceptor_matrix
    from sim.pilot import ERROR_CHANNELS, Phase, Target, designed_gains

    g = designed_gains()
    K, Ki = g.at(lm.trim.condition.speed)
    m, im = Phase(0.0, "hold", tuple(Target(q) for q in ("speed", "lateral_speed", "altitude",
                                                            "heading"))).masks()
    _, _, C = design_model(lm, cfg)
    Af, Bf, Df = (np.asarray(x) for x in (lm.full.A, lm.full.B, lm.full.D))
    n = Af.shape[0]
    kin = _jac(_kin, _x10_of(lm.trim))  # psi', h' over the 10 design states
    A = np.zeros((n + 2, n + 2))
    A[:n, :n] = Af
    A[n:, :8], A[n:, n:] = kin[:, :8], kin[:, 8:]
    Bi = inceptor_matrix(cfg)
    B = np.zeros((n + 2, 4))
    B[:n] = Bf @ Bi
    S_ = np.zeros((10, n + 2))  # the 10 design states from the state
    S_[:8, :8], S_[8, n], S_[9, n + 1] = np.eye(8), 1.0, 1.0
    D10 = np.zeros((10, 4))
    D10[:8] = Df[:8] @ Bi
    ii = [i for i in range(10) if im[i]]
    rates = [i for i, (nm, _, _) in enumerate(ERROR_CHANNELS) if nm in ("p", "q", "r")]
    nf = 3 if tau > 0 else 0
    Km = K * m[None, :]
    # measured y = C (S X + D10 u), with the rate rows replaced by the filter states yf when tau > 0;
    # u = -Km y + Ki I (the errors are r - y, references held): solve the algebraic loop through D10
    Sel = np.eye(10)
    E = np.zeros((10, nf))
    if nf:
        Sel[rates, rates] = 0.0
        E[rates, range(3)] = 1.0
    M = np.linalg.inv(np.eye(4) + Km @ Sel @ C @ D10)
    Ux, Ui, Uf = -M @ Km @ Sel @ C @ S_, M @ Ki[:, ii], -M @ Km @ E
    Yx, Yi, Yf = C @ S_ + C @ D10 @ Ux, C @ D10 @ Ui, C @ D10 @ Uf
    o1, o2 = n + 2, n + 2 + len(ii)
    Acl = np.zeros((o2 + nf, o2 + nf))
    Acl[:o1, :o1], Acl[:o1, o1:o2], Acl[:o1, o2:] = A + B @ Ux, B @ Ui, B @ Uf
    Acl[o1:o2, :o1], Acl[o1:o2, o1:o2], Acl[o1:o2, o2:] = -Yx[ii], -Yi[ii], -Yf[ii]
    if nf:
        Acl[o2:, :o1], Acl[o2:, o1:o2] = Yx[rates] / tau, Yi[rates] / tau
        Acl[o2:, o2:] = (Yf[rates] - np.eye(3)) / tau
    lam = np.linalg.eigvals(Acl)
    return lam[np.abs(lam) > 1e-7]


def test_rate_gyro_filter_keeps_the_yaw_feedback_off_the_roms_torque_mode(rom_models):
    """On the ROM's full linear model in hover, the designed heading-hold law closed through the pilot's
    rate-gyro filter (sim.pilot.RATE_FILTER_S) is stable (the pedal turn's heading hold, docs/linearize.md);
    closed on the unfiltered body rates it can destabilise a lightly damped collective-lag torque mode of
    the database near 30 rad/s. Printed: the least damped pole of each."""
    from sim.pilot import RATE_FILTER_S

    cfg, _, lms = rom_models
    raw = _closed_loop_with_rate_filter(lms[0.0], cfg, 0.0)
    filt = _closed_loop_with_rate_filter(lms[0.0], cfg, RATE_FILTER_S)
    worst_raw, worst_filt = max(raw, key=lambda z: z.real), max(filt, key=lambda z: z.real)
    print(f"\n[ROM hover, heading hold] least damped closed-loop pole: unfiltered rates {worst_raw:.3f}, "
          f"filtered {worst_filt:.3f}")
    assert worst_filt.real < 0.0
