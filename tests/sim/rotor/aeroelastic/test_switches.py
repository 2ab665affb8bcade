"""The full model's physics switches (rigid centre-spring blade, uniform inflow, wake curvature, the hub-rate
ablation diagnostics), the conservation of the blades' momentum in the hub-load summation, and the
energy split of the shaft power."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim.config.aircraft import load_aircraft
from sim.conventions import G0
from sim.rotor.aeroelastic.params import ModelOptions, check_options
from sim.rotor.aeroelastic.power import rotor_power_split
from sim.rotor.aeroelastic.rotor import AeroelasticRotor
from sim.rotor.aeroelastic.trim import periodic_state
from sim.rotor.contract import HubMotion, RotorControls

CFG = load_aircraft()
OM = CFG.main_rotor.omega


def hover(rates=(0.0, 0.0, 0.0)):
    acc = np.array([0.0, 0.0, -G0])
    return HubMotion(np.zeros(3), np.array(rates, float), acc, np.zeros(3), 1.225, 340.3)


def forward(speed=51.4, tilt=0.105):
    """Level forward flight with the shaft tilted forward by ``tilt`` [rad]: the hub velocity relative
    to the air and the specific force (1 g up) in shaft axes (the air flows down through the disc)."""
    vel = speed * np.array([math.cos(tilt), 0.0, -math.sin(tilt)])
    acc = G0 * np.array([-math.sin(tilt), 0.0, -math.cos(tilt)])
    return HubMotion(vel, np.zeros(3), acc, np.zeros(3), 1.225, 340.3)


@pytest.mark.parametrize("field, value", [("blade", "flexible"), ("inflow", "free-wake"),
                                          ("wake_curvature", 1), ("hub_rate_loads", "no")])
def test_bad_switch_names_the_option(field, value):
    with pytest.raises(ValueError, match=field):
        check_options(ModelOptions()._replace(**{field: value}))


def test_rigid_blade_has_the_centre_spring_flap_frequency():
    """The rigid blade is one flap mode with lambda_beta^2 = 1 + K_beta / (I_beta Omega^2) and the flap
    inertia I_beta of the configuration."""
    rot = AeroelasticRotor(CFG, blade="rigid")
    mr = CFG.main_rotor
    nu = math.sqrt(1.0 + mr.flap_spring / (mr.flap_inertia * OM**2))
    assert rot.modes.kinds == ("flap",)
    assert rot.modes.freqs[0] / OM == pytest.approx(nu, rel=1e-12)
    P = rot.params
    assert float(np.sum(P.wq * P.mass * P.xs**2)) == pytest.approx(mr.flap_inertia, rel=1e-6)
    assert P.flap_arm == pytest.approx(mr.radius)


def test_uniform_inflow_has_no_harmonics():
    rot = AeroelasticRotor(CFG, inflow="uniform")
    c = RotorControls(math.radians(10.0), math.radians(-3.0), math.radians(1.0), OM)
    ps = periodic_state(rot, forward(), c, tol=1e-6)
    lam = ps.rev.lam
    assert np.max(np.abs(lam[:, 1:])) < 1e-12
    # lambda0 is Glauert's momentum inflow of the aerodynamic thrust (effective disc of radius B R)
    R, B = rot.model.radius, rot.model.options.tip_loss_B
    ct = -ps.rev.hub_aero[:, 2].mean() / (1.225 * math.pi * (B * R) ** 2 * (OM * R) ** 2)
    mu = forward().vel / (OM * R)
    l0 = lam[:, 0].mean()
    assert l0 == pytest.approx(ct / (2 * math.hypot(mu[0], -mu[2] + l0)), rel=0.01)


def test_wake_curvature_adds_k_r_times_the_rate_in_hover():
    """A steady pitch rate in hover: the longitudinal inflow with the wake curvature exceeds that without
    by K_R q / Omega (lambda0 / V_T = 1 in hover; in steady state the tip-path plane turns with the hub)."""
    q = 0.1
    c = RotorControls(math.radians(13.0), 0.0, 0.0, OM)
    lam = {}
    for on in (False, True):
        rot = AeroelasticRotor(CFG, wake_curvature=on)
        ps = periodic_state(rot, hover((0.0, q, 0.0)), c, tol=1e-7, per_tol=2e-5, max_revs=200)
        lam[on] = ps.rev.lam.mean(axis=0)
    assert lam[True][0] == pytest.approx(lam[False][0], rel=0.02)
    # the curvature inflow also changes the aerodynamic moment and so the Pitt-Peters part: compare the
    # total change with K_R q / Omega within the 30 % that this feedback takes (the f factor of
    # sim.rotor.centre_spring)
    d = lam[True][2] - lam[False][2]
    k_r = CFG.main_rotor.wake_curvature_factor
    assert 0.55 * k_r * q / OM < d < 1.0 * k_r * q / OM


def test_hub_rate_ablation_changes_only_the_inertial_summation():
    """``hub_rate_loads = False`` leaves the blades' motion unchanged and removes exactly the gyroscopic hub
    moment of the spinning blades, N_b J Omega (q, -p), from the hub loads."""
    q = 0.05
    c = RotorControls(math.radians(13.0), 0.0, 0.0, OM)
    out = {}
    for flag in (True, False):
        rot = AeroelasticRotor(CFG, hub_rate_loads=flag)
        ps = periodic_state(rot, hover((0.0, q, 0.0)), c, tol=1e-7, per_tol=2e-5, max_revs=200)
        out[flag] = (ps.mean, ps.rev.tip[:, 0, 0].copy())
    P = AeroelasticRotor(CFG).params
    J = float(np.sum(P.wq * P.mass * P.xs**2))
    np.testing.assert_allclose(out[True][1], out[False][1], rtol=1e-9, atol=1e-12)
    d = out[True][0] - out[False][0]
    assert d[3] == pytest.approx(P.nb * J * OM * q, rel=0.01)
    assert abs(d[4]) < 0.01 * P.nb * J * OM * q


def test_mean_inertial_hub_force_is_the_blade_weight():
    """Momentum of the blades: over a revolution of a periodic state their inertial loads on the hub average
    to their weight, -m_b (specific force), also in forward flight with coning and 1/rev flapping (where the
    radial acceleration of the foreshortening matters)."""
    rot = AeroelasticRotor(CFG)
    hub = forward()
    c = RotorControls(math.radians(11.0), math.radians(-4.0), math.radians(1.5), OM)
    ps = periodic_state(rot, hub, c, tol=1e-6, max_revs=200)
    rev = ps.rev
    inertial = (rev.hub - rev.hub_aero).mean(axis=0)
    P = rot.params
    m_b = P.nb * float(np.sum(P.wq * P.mass))
    np.testing.assert_allclose(inertial[:3], -m_b * hub.acc, atol=2.0)  # [N], against about 1100 N
    assert np.all(np.abs(inertial[3:5]) < 20.0)  # [N m]: no mean inertial moment either


def test_power_split_adds_up_and_profile_is_the_drag():
    """shaft = induced + profile + propulsive; with the profile drag of the table removed the profile
    power (the remainder) is only the small work of the apparent-mass forces and the damping; in hover
    the induced power is kappa / B times the ideal momentum power of the aerodynamic thrust."""
    rot = AeroelasticRotor(CFG)
    c = RotorControls(math.radians(13.5), 0.0, 0.0, OM)
    sp = rotor_power_split(rot, hover(), c, tol=1e-6)
    assert sp.shaft == pytest.approx(sp.induced + sp.profile + sp.propulsive, rel=1e-12)
    assert sp.propulsive == pytest.approx(0.0, abs=1e-6 * sp.shaft)
    ps = periodic_state(rot, hover(), c, tol=1e-7, per_tol=2e-5, max_revs=200)
    T = -ps.rev.hub_aero[:, 2].mean()
    R = rot.model.radius
    ideal = T * math.sqrt(T / (2 * 1.225 * math.pi * R * R))
    B = rot.model.options.tip_loss_B
    assert sp.induced == pytest.approx(CFG.main_rotor.induced_power_factor / B * ideal, rel=0.02)
    assert 0.1 * sp.shaft < sp.profile < 0.3 * sp.shaft
    rot.model = rot.model._replace(table=rot.model.table._replace(cd=np.zeros_like(rot.model.table.cd)))
    sp0 = rotor_power_split(rot, hover(), c, tol=1e-6)
    assert abs(sp0.profile) < 0.005 * sp0.shaft


def test_power_split_in_forward_flight():
    rot = AeroelasticRotor(CFG)
    hub = forward()
    c = RotorControls(math.radians(11.0), math.radians(-4.0), math.radians(1.5), OM)
    sp = rotor_power_split(rot, hub, c, tol=1e-6)
    ps = periodic_state(rot, hub, c, tol=1e-6, max_revs=200)
    F_a = ps.rev.hub_aero[:, :3].mean(axis=0)
    assert sp.propulsive == pytest.approx(float(F_a @ hub.vel), rel=1e-4)
    assert sp.propulsive > 0
    assert sp.induced > 0 and sp.profile > 0
    assert sp.shaft == pytest.approx(ps.mean[5] * OM, rel=1e-4)


def test_config_keys_are_optional():
    """Aircraft files without the new keys load with neutral defaults (no wake curvature, ideal drive
    train, no hub drag)."""
    from sim.config.aircraft import Fuselage, MainRotor, Vehicle

    f = {f.name: f for f in dataclasses.fields(MainRotor)}
    assert f["wake_curvature_factor"].default == 0.0
    v = {f.name: f for f in dataclasses.fields(Vehicle)}
    assert v["transmission_efficiency"].default == 1.0 and v["accessory_power"].default == 0.0
    assert {f.name: f for f in dataclasses.fields(Fuselage)}["hub_drag_area"].default == 0.0
