"""The full model's options in the march: unsteady aerodynamics and Peters–He inflow against their limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.rotor.aeroelastic.rotor import AeroelasticRotor
from sim.rotor.aeroelastic.trim import periodic_state
from sim.rotor.contract import RotorControls, steady_hub_motion


def test_unsteady_quasi_steady_limit_in_hover():
    """In hover every section sees constant inputs (zero reduced frequency): the indicial states settle at
    their equilibrium and the unsteady model's loads equal the quasi-steady (default) model's."""
    hub = steady_hub_motion(0.0, 0.0)
    out = {}
    for aero in ("quasi-steady", "unsteady"):
        rot = AeroelasticRotor(aero=aero)
        c = RotorControls(math.radians(12.0), 0.0, 0.0, rot.model.omega)
        ps = periodic_state(rot, hub, c, tol=1e-9, per_tol=1e-7, max_revs=200)
        out[aero] = (ps.mean, ps.rev.root[:, 0, :].mean(axis=0))
    scale = abs(out["quasi-steady"][0][2])
    np.testing.assert_allclose(out["unsteady"][0], out["quasi-steady"][0], atol=1e-6 * scale)
    np.testing.assert_allclose(out["unsteady"][1], out["quasi-steady"][1], atol=1e-6 * scale)


def test_unsteady_lags_the_cyclic_lift():
    """In forward flight the circulatory lift lags the 1/rev pitch: the unsteady and quasi-steady
    models differ (and not by a constant factor)."""
    hub = steady_hub_motion(60.0, math.radians(-5.0))
    res = {}
    for aero in ("quasi-steady", "unsteady"):
        rot = AeroelasticRotor(aero=aero)
        c = RotorControls(math.radians(10.0), math.radians(-4.0), math.radians(1.5), rot.model.omega)
        res[aero] = periodic_state(rot, hub, c).mean
    assert not np.allclose(res["unsteady"], res["quasi-steady"], rtol=1e-3)
    assert res["unsteady"][2] == pytest.approx(res["quasi-steady"][2], rel=0.05)  # same thrust to 5%


def test_peters_he_pitt_peters_limit_in_the_march():
    """Peters–He with one shape per harmonic and the Pitt–Peters constants in place of Gamma marches
    as the Pitt–Peters rotor (the forcing weights, induced inflow, wind axes and the kernel's state
    layout checked end to end). The one difference is the forcing's definition: Pitt–Peters is driven
    by the aerodynamic hub moments (which also hold the section pitching moments and the lever arms of
    the deflected blade), Peters–He by the lift at the undeformed radius, a 0.1 % effect here."""
    hub = steady_hub_motion(50.0, math.radians(-4.0))
    pp = AeroelasticRotor()
    ph = AeroelasticRotor(inflow="peters-he", ph_max_harmonic=1, ph_max_power=1)
    s0, s1 = math.sqrt(3.0), math.sqrt(7.5)
    g13 = -2.0 * (15.0 * math.pi / 64.0) / (s0 * s1)
    P = ph.model.params._replace(
        ph_gamma_c=np.array([[2.0 / 3.0, g13], [-g13, 4.0 / s1**2]]), ph_gamma_s=np.array([[4.0 / s1**2]])
    )
    ph.model = ph.model._replace(params=P)
    c = RotorControls(math.radians(11.0), math.radians(-3.0), math.radians(1.0), pp.model.omega)
    pp.march(hub, c, 72)  # start both from the same developed state
    ph.y[: ph.n_states - 3] = pp.y[:-3]
    il = 2 * pp.nb * pp.n_modes
    ph.y[il : il + 3] = (pp.y[il] / s0, pp.y[il + 2] / s1, pp.y[il + 1] / s1)
    ph.clock[:] = pp.clock
    a = pp.march(hub, c, 72)
    b = ph.march(hub, c, 72)
    np.testing.assert_allclose(b.hub, a.hub, rtol=0, atol=3e-3 * np.max(np.abs(a.hub)))
    np.testing.assert_allclose(b.lam, a.lam, rtol=0, atol=1e-2 * np.max(np.abs(a.lam)))
    ref = AeroelasticRotor(inflow="peters-he", ph_max_harmonic=1, ph_max_power=1)  # the published Gamma
    ref.y[:] = ph.y
    ref.clock[:] = ph.clock
    far = ref.march(hub, c, 72)
    assert np.max(np.abs(far.lam[:, 0] - a.lam[:, 0])) > 10 * np.max(np.abs(b.lam[:, 0] - a.lam[:, 0]))


def test_peters_he_carries_higher_harmonic_inflow():
    """With harmonics up to 5 the inflow a blade sees has 3, 4 and 5/rev content in forward flight;
    Pitt–Peters' has none above 1/rev in a steady periodic state apart from the N_b/rev of its states."""
    hub = steady_hub_motion(60.0, math.radians(-5.0))
    rot = AeroelasticRotor(inflow="peters-he")
    c = RotorControls(math.radians(10.0), math.radians(-4.0), math.radians(1.5), rot.model.omega)
    periodic_state(rot, hub, c)
    P = rot.params
    il = 2 * rot.nb * rot.n_modes
    lam = rot.y[il : il + P.n_inflow]
    x = 0.75
    psi = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    from sim.rotor.aeroelastic.peters_he import layout

    lay = layout(rot.model.options.ph_max_harmonic, rot.model.options.ph_max_power)
    shp = lay.shapes(np.array([x]))[:, 0]
    trig = np.where(
        lay.is_sin[:, None] == 1, np.sin(lay.harm[:, None] * psi), np.cos(lay.harm[:, None] * psi)
    )
    inflow = (shp * lam) @ trig
    amp = np.abs(np.fft.rfft(inflow)) / psi.size * 2
    assert amp[3] > 1e-3 * amp[0] and amp[4] > 1e-4 * amp[0] and amp[5] > 1e-4 * amp[0]


@pytest.mark.parametrize(
    "kw,msg",
    [
        ({"aero": "steady"}, "rotor option aero"),
        ({"inflow": "free-wake"}, "rotor option inflow"),
        ({"ph_max_harmonic": 0}, "ph_max_harmonic"),
        ({"ph_max_harmonic": 4, "ph_max_power": 3}, "ph_max_power"),
    ],
)
def test_bad_options_named(kw, msg):
    with pytest.raises(ValueError, match=msg):
        AeroelasticRotor(**kw)
