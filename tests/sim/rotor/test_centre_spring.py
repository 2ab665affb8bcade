"""The analytic quasi-steady centre-spring rotor in hover (sim.rotor.centre_spring): its classical limits,
and the full model's rigid centre-spring blade reproducing it (the slow twin)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.rotor.centre_spring import CentreSpringRotor, hover_rate_response, lift_moment_integral

BO105 = CentreSpringRotor(blades=4, radius=4.91, omega=44.4, chord=0.27, flap_inertia=231.7,
                          flap_spring=113330.0, lift_slope=6.113, root_cutout=0.0, tip_loss=1.0,
                          damping_ratio=0.0, drag_divergence_mach=0.0)
"""Helisim's Bo-105 rotor with a constant lift slope (drag_divergence_mach 0 freezes it at a0)."""
RHO, SOUND = 1.225, 340.3


def test_constant_lift_slope_gives_the_lock_number():
    gamma = RHO * BO105.lift_slope * BO105.chord * BO105.radius**4 / BO105.flap_inertia
    r = hover_rate_response(BO105, RHO, SOUND)
    assert lift_moment_integral(BO105, SOUND) == pytest.approx(BO105.lift_slope / 4, rel=1e-12)
    assert r.a3 == pytest.approx(gamma / 8, rel=1e-12)
    assert r.inflow_factor == 1.0


def test_articulated_rotor_limit():
    """No spring: beta1c = 16 q_bar / gamma - p_bar, beta1s = 16 p_bar / gamma + q_bar (Johnson, Helicopter
    Theory, sec. 12.1; the disc lags the shaft), and no hub moment."""
    rot = BO105._replace(flap_spring=0.0)
    r = hover_rate_response(rot, RHO, SOUND)
    g8 = r.a3
    om = rot.omega
    np.testing.assert_allclose(np.array(r.dbeta_dq) * om, [2.0 / g8, 1.0], rtol=1e-12)
    np.testing.assert_allclose(np.array(r.dbeta_dp) * om, [-1.0, 2.0 / g8], rtol=1e-12)
    assert np.allclose(r.dmoment_dp, 0.0) and np.allclose(r.dmoment_dq, 0.0)


def test_stiff_rotor_carries_the_whole_gyroscopic_moment():
    """A very stiff hub spring: the disc follows the shaft, so the hub carries the gyroscopic moment of the
    rotor's angular momentum N_b I_beta Omega turning with the shaft (L = H q, M = -H p) and the
    aerodynamic damping of the rigid disc, N_b/2 I_beta Omega A_3 per unit rate on axis."""
    rot = BO105._replace(flap_spring=1e12)
    r = hover_rate_response(rot, RHO, SOUND)
    H = rot.blades * rot.flap_inertia * rot.omega
    D = 0.5 * rot.blades * rot.flap_inertia * rot.omega * r.a3
    np.testing.assert_allclose(r.dmoment_dq, [H, -D], rtol=1e-4)
    np.testing.assert_allclose(r.dmoment_dp, [-D, -H], rtol=1e-4)


def test_helisim_hub_moment_per_rate():
    """The classical result with the Helisim data: about 15.7 kN m/(rad/s) on axis, a few degrees off axis
    (the spring moment alone; Padfield's L_p adds the thrust tilt about the CG and the tail)."""
    r = hover_rate_response(BO105, RHO, SOUND)
    L, M = r.dmoment_dp
    assert -L == pytest.approx(15.7e3, rel=0.02)
    assert 0.0 < math.degrees(math.atan2(-M, -L)) < 6.0
    assert r.dmoment_dq[0] == pytest.approx(-M, rel=1e-12) and r.dmoment_dq[1] == pytest.approx(L, rel=1e-12)


def test_inflow_lowers_the_effective_lock_number_and_turns_the_moment():
    """The quasi-steady Pitt–Peters inflow takes part of the blades' aerodynamic moment away (f < 1): the
    hub spring carries more of the gyroscopic moment, so the moment per rate grows and turns off axis;
    the wake curvature (K_R) takes more of the on-axis damping away."""
    u = hover_rate_response(BO105, RHO, SOUND)
    pp = hover_rate_response(BO105, RHO, SOUND, lambda0=0.05, inflow="pitt-peters")
    kr = hover_rate_response(BO105, RHO, SOUND, lambda0=0.05, inflow="pitt-peters", wake_curvature=1.5)
    k_in = BO105.blades * BO105.flap_inertia / (2 * RHO * math.pi * BO105.radius**5 * 0.05)
    assert pp.inflow_factor == pytest.approx(1.0 / (1.0 + u.a3 * k_in), rel=1e-12)

    def mag_angle(r):
        L, M = r.dmoment_dp
        return math.hypot(L, M), math.degrees(math.atan2(-M, -L))

    (mu, au), (mp, ap), (_, ak) = mag_angle(u), mag_angle(pp), mag_angle(kr)
    assert mp > 1.2 * mu and ap > au + 10.0
    assert -kr.dmoment_dp[0] < -pp.dmoment_dp[0] and ak > ap


def test_bad_inflow_name():
    with pytest.raises(ValueError, match="inflow"):
        hover_rate_response(BO105, RHO, SOUND, inflow="peters-he")


# ---------------------------------------------------------------------------------------------------
# the slow twin: the full model's rigid centre-spring blade against the analytic result
# ---------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hover_reference():
    from sim.config.aircraft import load_aircraft
    from sim.conventions import G0

    cfg = load_aircraft()
    # hover, shaft vertical, thrust = weight, zero hub moments (the analytic result is for any trim)
    return cfg, {"speed_kn": 0.0, "vel": [0.0, 0.0, 0.0], "acc": [0.0, 0.0, -G0], "rho": RHO, "a": SOUND,
                 "controls": [math.radians(14.0), 0.0, 0.0], "omega_b": [0.0, 0.0, 0.0],
                 "hub_loads": [0.0, 0.0, -cfg.vehicle.mass * G0, 0.0, 0.0, 0.0]}


@pytest.mark.slow
@pytest.mark.parametrize("options, inflow, k_r", [
    ({"blade": "rigid", "inflow": "uniform"}, "uniform", False),
    ({"blade": "rigid", "wake_curvature": False}, "pitt-peters", False),
    ({"blade": "rigid", "wake_curvature": True}, "pitt-peters", True),
])
def test_rigid_blade_reproduces_the_analytic_centre_spring_rotor(hover_reference, options, inflow, k_r):
    """Acceptance: the rigid-blade variant of the full model (same aerodynamics, inflow and hub-load
    summation as the elastic blade) reproduces the analytic quasi-steady flapping and hub moments per unit
    p and q in hover within 5 %, and the off-axis angle within 2 deg."""
    from sim.rotor.aeroelastic.params import ModelOptions
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor
    from tools.rate_ablation import rate_response

    cfg, ref = hover_reference
    mr = cfg.main_rotor
    rot = AeroelasticRotor(cfg, **options)
    got = rate_response(rot, ref)
    analytic = CentreSpringRotor(mr.blades, mr.radius, mr.omega, mr.chord, mr.flap_inertia, mr.flap_spring,
                                 cfg.airfoil.lift_slope, mr.root_cutout, ModelOptions().tip_loss_B,
                                 cfg.blade.structural_damping_ratio, cfg.airfoil.drag_divergence_mach)
    r = hover_rate_response(analytic, RHO, SOUND, lambda0=got["lambda0"], inflow=inflow,
                            kappa=mr.induced_power_factor,
                            wake_curvature=mr.wake_curvature_factor if k_r else 0.0,
                            blade_torque=got["torque_N_m"] / mr.blades)
    for axis, mom, beta in (("p", r.dmoment_dp, r.dbeta_dp), ("q", r.dmoment_dq, r.dbeta_dq)):
        m_full = np.array([got[f"dL_d{axis}"], got[f"dM_d{axis}"]])
        b_full = np.array(got[f"dbeta_d{axis}"])
        assert np.linalg.norm(m_full - mom) < 0.05 * np.linalg.norm(mom), (axis, m_full, mom)
        assert np.linalg.norm(b_full - beta) < 0.05 * np.linalg.norm(beta), (axis, b_full, beta)
        ang = lambda v: math.degrees(math.atan2(v[1], v[0]))
        assert abs(ang(m_full) - ang(mom)) < 2.0
    # the inertial part of the hub moment is the gyroscopic moment of the spinning blades, counted once
    H = mr.blades * mr.flap_inertia * mr.omega
    assert got["dL_dq_inertial"] == pytest.approx(H, rel=0.01)
    assert got["dM_dp_inertial"] == pytest.approx(-H, rel=0.01)
