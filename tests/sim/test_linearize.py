"""Linearization about trim, modes, the gain design and the trim-sweep / linearize verbs (issue 9).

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
    A, B = _assemble_rotor_states(Fx, FL, Ft, Hx, Hxd, Ar, Br, Cr, Dr)
    assert A.shape == (9 + nz, 9 + nz) and B.shape == (9 + nz, 4)
    Ared, Bred = residualise(A, B, range(9), range(9, 9 + nz))
    J = Dr - Cr @ np.linalg.solve(Ar, Br)
    Aq, Bq = _assemble_quasi_static(Fx, FL, Ft, Hx, Hxd, J)
    assert np.allclose(Ared, Aq, rtol=1e-9, atol=1e-9)
    assert np.allclose(Bred, Bq, rtol=1e-9, atol=1e-9)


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
    from sim.loop import _pilot_state
    from sim.pilot import Autopilot, Phase, PilotGains, Target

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
    # expected: -K C dx, i.e. the LQR's -Kx dx on the 10 design states
    assert np.allclose(cmd - trim_inc, -(K @ C) @ dx, rtol=1e-3, atol=1e-11)


def test_designed_gains_file_is_a_valid_table_and_scenarios_can_select_it(tmp_path):
    from sim.gains import DESIGNED_GAINS_PATH, designed_gains
    from sim.pilot import PilotGains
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
    from sim.commands.trim_sweep import parse_speeds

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
    _, _, lm = hover
    names = {m.name: m for m in lm.modes}
    for n in ("phugoid", "lateral phugoid", "roll subsidence", "pitch subsidence", "heave subsidence",
              "yaw subsidence"):
        assert n in names, [m.name for m in lm.modes]
    ph = names["phugoid"]
    assert ph.oscillatory and ph.eigenvalue.real > 0.0  # hingeless-rotor hover phugoid: unstable
    # heave subsidence ~ Z_w of a hovering helicopter (Padfield Table 4.x range: -0.2 .. -0.4 1/s)
    assert -0.5 < names["heave subsidence"].eigenvalue.real < -0.15
    assert names["roll subsidence"].eigenvalue.real < names["pitch subsidence"].eigenvalue.real < -2.0


def test_hover_eigenvalues_converge_with_the_perturbation_size(hover):
    _, _, lm = hover
    assert lm.convergence["max_relative_change"] < 1e-2
    assert lm.convergence["max_relative_change_B"] < 1e-3


def test_reduced_model_reproduces_the_full_models_rigid_body_poles(hover):
    """The 9-state model keeps the tail-rotor inflow (pole near -120 1/s, well separated); its
    quasi-static reduction must keep the rigid-body poles within 5 %."""
    _, _, lm = hover
    full = np.linalg.eigvals(lm.full.A)
    fast = full[np.argmin(full.real)]
    assert fast.real < -50.0 and [m.name for m in lm.full_modes].count("tail-rotor inflow") == 1
    rigid = np.delete(full, np.argmin(full.real))
    red = np.linalg.eigvals(lm.reduced.A)
    j = match_eigenvalues(rigid, red)
    rel = np.abs(red[j] - rigid) / np.maximum(np.abs(rigid), 0.05)
    assert rel.max() < 0.05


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
    assert np.allclose(z["A"], lm.reduced.A) and z["A_full"].shape == (9, 9)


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
    the quasi-static model) the attitudes are 4.1 % (pitch, longitudinal cyclic) and 4.2 % (roll)."""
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
    from sim.gains import plot_pole_map

    p = tmp_path / "poles.png"
    plot_pole_map([hover[2]], p)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_trim_curves_png(tmp_path):
    from sim.commands.trim_sweep import plot_trim_curves

    pts = [{"speed_kn": v, "converged": True, "theta0_deg": 14 - 0.05 * v, "theta0_tail_deg": 10 - 0.05 * v,
            "theta1s_deg": -0.03 * v, "theta1c_deg": 0.01 * v, "pitch_deg": 2 - 0.05 * v, "roll_deg": -2.5,
            "power_kw": 350 - v, "power_tail_kw": 20 - 0.1 * v} for v in (0.0, 40.0, 80.0)]
    pts.append({"speed_kn": 200.0, "converged": False})  # not plotted
    p = tmp_path / "trim.png"
    plot_trim_curves(pts, p)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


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


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hover", "3211_longitudinal", "accel_decel", "decelerated_descent",
                                  "lateral_cyclic_40kn", "pedal_turn"])
def test_designed_gains_fly_every_shipped_scenario(name):
    """Issue 9 acceptance: the LQR-scheduled pilot model flies every shipped scenario and meets its
    [[expect]] claims, with no hand-tuned gain. At a 2.5 ms frame: at the scenarios' 5 ms frame the pilot
    model's feedback excites a ~78 rad/s (1.76/rev) oscillation, with the hand-set default gains too
    (docs/linearize.md)."""
    import dataclasses

    from sim.loop import Flight
    from sim.scenario import load_scenario, scenarios_dir

    sc = load_scenario(scenarios_dir() / f"{name}.toml")
    sc = dataclasses.replace(sc, pilot=dataclasses.replace(sc.pilot, gains="designed"))
    r = Flight(sc, rotor="full", dt=0.0025).run()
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
    lms = {v: linearize_vehicle(cfg, rotor, FlightCondition.from_user(speed_kn=v), check=False)
           for v in (0.0, 80.0)}
    return cfg, rotor, lms


@pytest.mark.parametrize("speed_kn", [0.0, 80.0])
def test_rom_linear_model_with_rotor_states_matches_the_nonlinear_flight(rom_models, speed_kn):
    """With the ROM the linear model keeps the rotor's own states (8 rigid-body + tail-rotor inflow + 99):
    a 2 s open-loop step of each blade pitch from trim against the nonlinear ROM flight (sim.loop). The
    on-axis errors are printed (`python -m pytest -s tests/sim/test_linearize.py -k rom_linear`); the
    bounds are the measurements with margin. What is left: the ROM's pitch-rate terms A1 dtheta/dt act on
    the step in the nonlinear flight (one frame of backward difference) and are not representable in the
    linear state model."""
    cfg, rotor, lms = rom_models
    lm = lms[speed_kn]
    assert lm.method == "rotor-states" and lm.full.A.shape[0] == 9 + rotor.n_states
    amp = {"theta0": 0.5, "theta0_tail": 0.5, "theta1s": 0.25, "theta1c": 0.25}
    bound = {"theta0": 0.15, "theta0_tail": 0.02, "theta1s": 0.05, "theta1c": 0.05}
    errs = {}
    for c in amp:
        rc = response_check(lm, c, math.radians(amp[c]), rotor=rotor, model="full")
        errs[c] = rc.on_axis_error()
        assert max(rc.peaks[s] for s in ("w", "q", "p", "r")) > 1e-3  # not vacuous
    print(f"\n[ROM {speed_kn:.0f} kn] on-axis max |lin - nl| / peak over 2 s: "
          + ", ".join(f"{c} {e:.3f}" for c, e in errs.items()))
    for c, e in errs.items():
        assert e < bound[c], (c, errs)


def test_rom_hover_modes(rom_models):
    _, _, lms = rom_models
    names = [m.name for m in lms[0.0].modes]
    ph = lms[0.0].mode("phugoid")
    assert "roll subsidence" in names and "pitch subsidence" in names and "heave subsidence" in names, names
    assert ph is not None and ph.eigenvalue.real > 0  # the hingeless helicopter's unstable hover phugoid
