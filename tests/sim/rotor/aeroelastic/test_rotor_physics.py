"""Acceptance tests of the full aeroelastic rotor: structure-dynamics consistency, hover
against blade-element momentum theory, Pitt–Peters inflow, forward-flight harmonics, azimuth-step
convergence, the hover development check, force summation and gravity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import curve_fit

from sim.conventions import G0, kn_to_m_s
from sim.rotor.aeroelastic.bemt import RotorGeometry, bemt_axial, uniform_inflow_rotor
from sim.rotor.aeroelastic.modes import modes_at
from sim.rotor.aeroelastic.rotor import AeroelasticRotor
from sim.rotor.aeroelastic.trim import harmonics, periodic_state, trim_rotor
from sim.rotor.contract import HubMotion, RotorControls, steady_hub_motion

W_2200 = 2200.0 * G0


def thrust_coefficient_scale(rot, rho=1.225):
    R, om = rot.model.radius, rot.model.omega
    return rho * math.pi * R * R * (om * R) ** 2


@pytest.fixture(scope="module")
def rotor():
    return AeroelasticRotor()


def _ideal_config():
    """The Bo-105 with ideal momentum inflow (induced-power factor 1), as BEMT assumes."""
    import dataclasses

    from sim.config.aircraft import load_aircraft

    cfg = load_aircraft()
    return dataclasses.replace(cfg, main_rotor=dataclasses.replace(cfg.main_rotor, induced_power_factor=1.0))


@pytest.fixture(scope="module")
def rotor_no_tip_loss():
    return AeroelasticRotor(_ideal_config(), tip_loss_B=1.0)


def test_free_vibration_reproduces_fem_rotating_frequencies():
    """Aerodynamics off (rho -> 0), no hub motion, no gravity: small free oscillations of the marched
    blade have the FEM rotating frequencies, so the inertial loads of the kernel do not count the
    centrifugal stiffening, lag softening and propeller moment of Omega^2 K_cf twice."""
    rot = AeroelasticRotor(dpsi_deg=2.5)
    P = rot.params
    n = P.n
    hub = HubMotion(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), 1e-9, 340.0)
    c = RotorControls(rot.modes.theta0, 0.0, 0.0, rot.model.omega)
    y = np.zeros(rot.n_states)
    y[:n] = P.q_limit * 1e-3  # every mode of blade 1 displaced; modal matrices are diagonal
    rot.reset(y)
    res = rot.march(hub, c, 4 * rot.steps_per_rev * 2, store_states=True)
    for i in range(n):
        f0 = rot.modes.freqs[i]
        qi = res.y[:, i]
        fun = lambda t, a, b, z, w, c0: np.exp(-z * t) * (a * np.cos(w * t) + b * np.sin(w * t)) + c0
        p, _ = curve_fit(fun, res.t, qi, p0=[qi[0], 0.0, 0.01 * f0, f0, 0.0])
        assert abs(p[3] - f0) / f0 < 2e-3, (rot.modes.kinds[i], p[3] / rot.model.omega, f0 / rot.model.omega)


def _hover(rot, theta0):
    hub = steady_hub_motion(0.0, 0.0)
    ps = periodic_state(rot, hub, RotorControls(theta0, 0.0, 0.0, rot.model.omega))
    return hub, ps


def _elastic_pitch(rot, theta0):
    """theta(r/R) of blade 1 including its mean elastic twist (for the rigid-blade BEMT)."""
    R = rot.model.radius
    q = rot.y[: rot.n_modes].copy()
    tw = rot.params.twist

    def th(r):
        return theta0 + tw * r + float(modes_at(rot.modes, np.array([r * R])).phi[:, 0] @ q)

    return th


def test_hover_thrust_and_power_against_bemt(rotor_no_tip_loss):
    """Hover, no tip loss in either model: thrust and power within 3% of BEMT (annulus momentum)
    with the same airfoil and blade pitch (incl. the blade's elastic twist), and within 1% of the same
    blade elements with uniform momentum inflow (what Pitt-Peters gives in hover)."""
    rot = rotor_no_tip_loss
    theta0 = math.radians(13.5)
    hub, ps = _hover(rot, theta0)
    qa = thrust_coefficient_scale(rot)
    OR = rot.model.omega * rot.model.radius
    ct = -ps.rev.hub_aero[:, 2].mean() / qa
    cp = ps.rev.hub_aero[:, 5].mean() * rot.model.omega / (qa * OR)
    geom = RotorGeometry.from_config(rot.config.main_rotor)
    th = _elastic_pitch(rot, theta0)
    b = bemt_axial(rot.model.table, geom, theta0, theta_of_r=th, tip_loss=False)
    assert abs(ct - b.ct) / b.ct < 0.03
    assert abs(cp - b.cp) / b.cp < 0.03
    ct_u, cp_u, _ = uniform_inflow_rotor(rot.model.table, geom, theta0, theta_of_r=th)
    assert abs(ct - ct_u) / ct_u < 0.01
    assert abs(cp - cp_u) / cp_u < 0.01


def test_hover_pitt_peters_inflow_is_momentum_theory(rotor_no_tip_loss, rotor):
    """Steady Pitt-Peters inflow in hover: lambda0 = sqrt(C_T / 2) within 1% (C_T of the aerodynamic
    thrust); with tip loss B the momentum acts on the effective disc: sqrt(C_T / (2 B^2))."""
    for rot, B in ((rotor_no_tip_loss, 1.0), (rotor, rotor.model.options.tip_loss_B)):
        hub, ps = _hover(rot, math.radians(12.0))
        ct = -ps.rev.hub_aero[:, 2].mean() / thrust_coefficient_scale(rot)
        lam0 = ps.rev.lam[:, 0].mean()
        assert abs(lam0 - math.sqrt(ct / 2.0) / B) / lam0 < 0.01
        assert np.all(np.abs(ps.rev.lam[:, 1:]) < 1e-6)


def test_hover_development_check_collective(rotor):
    """Isolated rotor in hover carrying 2200 kg (-Z = 2200 g, blade weight included in the hub loads)
    needs theta0 within 1 deg of 14.3 deg (r = 0 reference; docs/bo105_data.md)."""
    rotor.reset()
    tr = trim_rotor(rotor, steady_hub_motion(0.0, 0.0), W_2200)
    assert abs(-tr.periodic.mean[2] - W_2200) / W_2200 < 2e-3
    assert abs(math.degrees(tr.controls.theta0) - 14.3) < 1.0
    # axisymmetric: no cyclic needed, no in-plane force, power = torque * Omega > 0
    assert abs(tr.controls.theta1s) < 1e-4 and abs(tr.controls.theta1c) < 1e-4
    assert 200e3 < tr.periodic.mean[5] * rotor.model.omega < 450e3


def test_force_summation_in_hover(rotor):
    """Mean hub loads = mean aerodynamic loads + blade weight: the inertial loads of the periodic
    state average to the weight (vertical) and to zero torque."""
    hub = steady_hub_motion(0.0, 0.0)
    ps = periodic_state(
        rotor, hub, RotorControls(math.radians(13.0), 0.0, 0.0, rotor.model.omega), tol=1e-7, max_revs=200
    )
    P = rotor.params
    w_blades = P.nb * G0 * float(np.sum(P.wq * P.mass))
    Z, Za = ps.rev.hub[:, 2].mean(), ps.rev.hub_aero[:, 2].mean()
    assert abs((Z - Za) - w_blades) / w_blades < 1e-4
    N, Na = ps.rev.hub[:, 5].mean(), ps.rev.hub_aero[:, 5].mean()
    assert abs(N - Na) / Na < 1e-4
    assert N > 0  # the blades drag the hub round clockwise seen from above: nose right


def test_gravity_enters_through_the_specific_force():
    """No aerodynamics: the hub carries the blade weight when the hub specific force is (0, 0, -g)
    and nothing when it is zero (free fall)."""
    rot = AeroelasticRotor()
    P = rot.params
    w_blades = P.nb * G0 * float(np.sum(P.wq * P.mass))
    c = RotorControls(0.0, 0.0, 0.0, rot.model.omega)
    for acc, expect in (((0.0, 0.0, -G0), w_blades), ((0.0, 0.0, 0.0), 0.0)):
        rot.reset()
        rot.y[-3] = 0.0
        hub = HubMotion(np.zeros(3), np.zeros(3), np.array(acc), np.zeros(3), 1e-9, 340.0)
        # only 1% structural damping without aerodynamics: average over many revolutions instead of
        # converging a periodic state (the mean of -m w_ddot over a window is -m dw_dot / window)
        res = rot.march(hub, c, 30 * rot.steps_per_rev)
        assert abs(res.hub[10 * rot.steps_per_rev :, 2].mean() - expect) < 3e-3 * w_blades


@pytest.fixture(scope="module")
def trimmed_80kn(rotor):
    rotor.reset()
    hub = steady_hub_motion(kn_to_m_s(80.0), math.radians(-5.0))
    thrust = 0.0049 * thrust_coefficient_scale(rotor)
    return hub, trim_rotor(rotor, hub, thrust)


def test_forward_flight_hub_loads_hold_only_nb_per_rev(rotor, trimmed_80kn):
    """Steady 80 kn: the fixed-frame hub loads hold only the mean and multiples of N_b/rev; every
    other harmonic is below 1% of the mean thrust (moments: of thrust * R)."""
    hub, tr = trimmed_80kn
    T = -tr.periodic.mean[2]
    R = rotor.model.radius
    rev = tr.periodic.rev
    assert rev.hub.shape[0] == rotor.steps_per_rev
    scale = np.array([T, T, T, T * R, T * R, T * R])
    for k in range(1, 12):
        if k % rotor.nb == 0:
            continue
        amp = harmonics(rev.hub, k)
        assert np.all(amp < 0.01 * scale), (k, amp / scale)
    # trim met: thrust and zero hub moments; forward flight needs forward cyclic
    assert abs(T - 0.0049 * thrust_coefficient_scale(rotor)) / T < 2e-3
    assert np.all(np.abs(tr.periodic.mean[3:5]) < 2e-3 * T * R)
    assert tr.controls.theta1s < 0.0


def test_halving_the_azimuth_step_changes_mean_hub_loads_little(rotor, trimmed_80kn):
    """Mean hub loads at the 80-kn trim controls: dpsi 5 deg vs 2.5 deg differ by < 0.5% (forces and
    moments relative to thrust and thrust * R; torque relative to itself)."""
    hub, tr = trimmed_80kn
    rot2 = AeroelasticRotor(dpsi_deg=rotor.model.options.dpsi_deg / 2)
    p1 = periodic_state(rotor, hub, tr.controls)
    p2 = periodic_state(rot2, hub, tr.controls)
    T = -p1.mean[2]
    R = rotor.model.radius
    scale = np.array([T, T, T, T * R, T * R, abs(p1.mean[5])])
    assert np.all(np.abs(p2.mean - p1.mean) / scale < 0.005), (p2.mean - p1.mean) / scale


def test_flapping_trim_target(rotor, trimmed_80kn):
    """Trim to zero first-harmonic flapping instead of zero hub moments."""
    hub, tr = trimmed_80kn
    trf = trim_rotor(rotor, hub, -tr.periodic.mean[2], target="flapping", controls0=tr.controls)
    assert abs(trf.flapping[1]) < 2e-4 and abs(trf.flapping[2]) < 2e-4


def test_shaft_yaw_rate_is_a_change_of_rotor_speed(rotor):
    """Hover: a shaft yaw rate r (about shaft z, down) with rotor speed Omega relative to the shaft is
    the same physics as no yaw rate and rotor speed Omega - r (the rotor spins at -Omega about shaft z).
    Checks the hub-rotation terms (centrifugal cross terms, propeller moment, section velocities)
    against the structural Omega^2 K_cf part."""
    om = rotor.model.omega
    r = 0.05 * om
    hub = steady_hub_motion(0.0, 0.0)
    out = []
    for h, c in ((hub._replace(omega_b=np.array([0.0, 0.0, r])), RotorControls(0.21, 0.0, 0.0, om)),
                 (hub, RotorControls(0.21, 0.0, 0.0, om - r))):
        rotor.reset()
        ps = periodic_state(rotor, h, c, tol=1e-6, max_revs=200)
        out.append((ps.mean, ps.rev.tip[-1, 0]))
    (mA, tA), (mB, tB) = out
    T = -mB[2]
    np.testing.assert_allclose(mA[[2, 5]], mB[[2, 5]], rtol=2e-5)
    assert np.all(np.abs(mA[[0, 1]]) < 1e-6 * T) and np.all(np.abs(mA[[3, 4]]) < 1e-6 * T)
    np.testing.assert_allclose(tA, tB, rtol=1e-4)


def test_gyroscopic_hub_moment_of_a_pitching_shaft():
    """Aerodynamics off, steady shaft pitch rate q (roll rate p): the rotor's angular momentum
    H = -I_z Omega z_shaft turns with the shaft, so the hub moment on the airframe is
    L = +q I_z Omega (M = -p I_z Omega) once the disc follows the shaft (heavy structural damping
    here so that the flap transient dies quickly)."""
    import dataclasses

    from sim.config.aircraft import load_aircraft

    cfg = load_aircraft()
    cfg = dataclasses.replace(cfg, blade=dataclasses.replace(cfg.blade, structural_damping_ratio=0.3))
    rot = AeroelasticRotor(cfg)
    P = rot.params
    om = rot.model.omega
    Iz = P.nb * float(np.sum(P.wq * P.mass * P.xs**2))
    c = RotorControls(0.0, 0.0, 0.0, om)
    n = rot.steps_per_rev
    for rates, k, expect in (((0.0, 0.1, 0.0), 3, 0.1 * Iz * om), ((0.1, 0.0, 0.0), 4, -0.1 * Iz * om)):
        rot.reset()
        rot.y[-3] = 0.0
        hub = HubMotion(np.zeros(3), np.array(rates), np.zeros(3), np.zeros(3), 1e-9, 340.0)
        res = rot.march(hub, c, 20 * n)
        mean = res.hub[10 * n:].mean(axis=0)
        assert abs(mean[k] - expect) < 0.01 * abs(expect)
        assert abs(mean[7 - k]) < 1e-3 * abs(expect)
