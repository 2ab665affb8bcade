"""The database's trim targets from the vehicle trim (tools/trimtargets.py).

* the schedule's reader: the samples exactly, monotone cubic in between (never beyond the neighbouring
  samples), a clear error outside;
* the ISA altitude of a density (inverse of ``sim.core.atmosphere.isa``);
* one vehicle trim with the full rotor: the airspeed is found so that the hub-wind advance ratio is the
  one asked, and the isolated rotor trimmed with the build job's own conventions (``tools.buildjob``:
  hub-wind axes, 1 g along the shaft) to the targets flies the vehicle trim's blade pitches -- the
  targets, their axes and signs are the ones the database trim needs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tools.trimtargets import MU_TOL, isa_altitude, run_vehicle_trim, targets_at

KEYS = ("thrust_N", "roll_moment_N_m", "pitch_moment_N_m")


def _schedule(mus, values):
    return {"mu": list(mus), **{k: list(values[:, n]) for n, k in enumerate(KEYS)}}


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 8),
    seed=st.integers(0, 2**31 - 1),
    frac=st.floats(0.0, 1.0),
)
def test_targets_at_hits_the_samples_and_never_overshoots_between_them(n, seed, frac):
    rng = np.random.default_rng(seed)
    mus = np.sort(rng.choice(np.linspace(0.0, 0.4, 81), size=n, replace=False))
    vals = rng.normal(0.0, 5e3, size=(n, 3))
    sch = _schedule(mus, vals)
    for i, m in enumerate(mus):
        assert targets_at(sch, float(m)) == tuple(vals[i])
    k = int(frac * (n - 1) * 0.999)
    mu = float(mus[k] + frac * (mus[k + 1] - mus[k]))
    got = np.array(targets_at(sch, mu))
    lo, hi = np.minimum(vals[k], vals[k + 1]), np.maximum(vals[k], vals[k + 1])
    assert np.all(got >= lo - 1e-9 * (1 + np.abs(lo))) and np.all(got <= hi + 1e-9 * (1 + np.abs(hi)))


def test_targets_at_linear_data_is_reproduced_and_outside_is_an_error():
    mus = np.array([0.0, 0.1, 0.2, 0.35])
    vals = np.stack([2e4 + 1e4 * mus, -1e3 + 0 * mus, 3e3 + 4e4 * mus], axis=1)
    sch = _schedule(mus, vals)
    np.testing.assert_allclose(targets_at(sch, 0.27), [2e4 + 2.7e3, -1e3, 3e3 + 4e4 * 0.27], rtol=1e-12)
    with pytest.raises(ValueError, match=r"mu 0.4 is outside the vehicle-trim schedule \[0, 0.35\]"):
        targets_at(sch, 0.4)


@settings(max_examples=40, deadline=None)
@given(h=st.floats(-1000.0, 20000.0))
def test_isa_altitude_inverts_the_isa_density(h):
    from sim.core.atmosphere import isa

    assert abs(isa_altitude(isa(h)[2]) - h) < 1e-3


def test_isa_altitude_outside_the_atmosphere_is_an_error():
    with pytest.raises(ValueError, match=r"air density 2.0 kg/m\^3 is outside the ISA range"):
        isa_altitude(2.0)


@pytest.mark.slow
def test_vehicle_trim_targets_trim_the_isolated_rotor_to_the_vehicle_pitches():
    """40 kn: the vehicle trim (full rotor, whole helicopter) at the airspeed of hub-wind mu = 0.09, then
    the build job's rotor trim at (mu, mu_z of that level flight) to the targets: same collective and
    cyclic (turned into hub-wind axes) within 0.03 deg. What differs between the two is only the
    direction of the specific force (the job's 1 g along the shaft, the aircraft's gravity tilted by
    attitude and shaft tilt), a few newtons of blade weight in-plane."""
    from sim.conventions import G0
    from sim.rotor.aeroelastic.trim import trim_rotor
    from tools.buildjob import _rotor, hub_at

    spec = {"kind": "vehicle trim target", "aircraft": None, "model": {"dpsi_deg": 10.0}, "mu": 0.09,
            "rho_kg_m3": 1.225, "tol": 1e-6, "collective_margin_deg": 0.0, "cyclic_margin_deg": 0.0}
    r = run_vehicle_trim(spec)
    assert r["status"] == "ok", r["message"]
    assert abs(r["mu"] - 0.09) < MU_TOL
    rotor = _rotor(None, spec["model"])
    omega_r = rotor.model.omega * rotor.model.radius
    assert r["speed_m_s"] > 0.09 * omega_r  # the shaft is tilted: the airspeed exceeds the in-plane speed
    # level flight at 40 kn: the disc is tilted forward, the air comes down through it (mu_z > 0)
    assert 0.0 < r["mu_z"] < 0.02
    # the thrust carries the weight less the blades' (carried inside the rotor), within 2 %
    from sim.airframe import blade_mass_properties
    from sim.config.aircraft import load_aircraft

    ac = load_aircraft()
    fuselage_weight = (ac.vehicle.mass - blade_mass_properties(ac).mass) * G0
    assert abs(r["thrust_N"] / fuselage_weight - 1.0) < 0.02
    hub = hub_at(r["mu"], r["mu_z"], omega_r, 1.225, 340.294)
    rotor.reset()
    tr = trim_rotor(rotor, hub, r["thrust_N"], (r["roll_moment_N_m"], r["pitch_moment_N_m"]), tol=1e-5,
                    max_iter=20)
    b = r["wind_azimuth_rad"]
    t0, t1s, t1c, _ = r["controls_rad"]
    c, s = math.cos(b), math.sin(b)
    vehicle = np.array([t0, c * t1s + s * t1c, -s * t1s + c * t1c])
    got = np.array([tr.controls.theta0, tr.controls.theta1s, tr.controls.theta1c])
    np.testing.assert_allclose(np.degrees(got), np.degrees(vehicle), atol=0.03)
