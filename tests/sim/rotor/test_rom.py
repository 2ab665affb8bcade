"""The ROM rotor (sim/rotor/rom.py) on a hand-made database with known matrices.

The database has one real pole and one complex pair per input, coefficients linear in (mu, mu_z), a
trim reference consistent with the flight parameters; the tests compare against a slow NumPy twin
(matrix exponential of the assembled A), the analytic steady state, and check the envelope handling and
the provenance checks.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from rotor_db.bspline import clamped_knots, make_tensor_basis
from rotor_db.model import ModelCoefficients, ModelStructure
from rotor_db.store import RotorDatabase
from sim.config.aircraft import load_aircraft
from sim.rotor import rom as R
from sim.rotor import rom_step as rom_step_mod
from sim.rotor.contract import HubMotion, RotorControls

CFG = load_aircraft()
BLADE_MASS = __import__("sim.airframe", fromlist=["x"]).blade_mass_properties(CFG).mass  # about 113 kg
OMR = CFG.main_rotor.omega * CFG.main_rotor.radius
ENV = ((0.0, 0.3), (-0.02, 0.06))


def make_db(seed=0, a2=False, rho_db=None, rho_correction=False):
    rng = np.random.default_rng(seed)
    basis = make_tensor_basis([clamped_knots(ENV[0], 1), clamped_knots(ENV[1], 1)], [1, 1])
    stc = ModelStructure(9, 6, (tuple(range(9)),), ((1, 1),), (True, True, a2))
    Q = basis.n_total
    assert Q == 4
    corners = [(m, z) for m in ENV[0] for z in ENV[1]]  # index = i_mu * 2 + i_muz (last fastest)
    beta = np.log(rng.uniform(2.0, 8.0, (2, Q)))
    omega = np.zeros((2, Q))
    omega[1] = rng.uniform(5.0, 15.0, Q)
    C = rng.normal(0.0, 1.0, (6, stc.n_states, Q)) * 1e3
    A0 = rng.normal(0.0, 1.0, (6, 9, Q)) * 1e3
    A1 = rng.normal(0.0, 1.0, (6, 9, Q)) * 1e2
    A2 = rng.normal(0.0, 1.0, (6, 9, Q)) * 1e1 if a2 else np.zeros((6, 9, Q))
    f0 = np.zeros((6, Q))
    x0 = np.zeros((9, Q))
    for q, (m, z) in enumerate(corners):
        f0[:, q] = [100 * m, -50 * z, -21000 - 1000 * m, 10 * z, 20 * m, 7000 + 3000 * m]
        x0[:, q] = [m * OMR, 0.0, -z * OMR, 0, 0, 0, 0.23 + 0.5 * z, -0.1 * m, 0.05 * m]
    co = ModelCoefficients(beta=beta, omega=omega, C=C, A0=A0, A1=A1, A2=A2, f0=f0, x0=x0)
    if rho_correction:  # loads per kg/m^3 and per rad per kg/m^3, at the scale of the Bo-105's
        co.f0_rho = rng.normal(0.0, 1.0, (6, Q)) * 1e3
        co.A0_rho = rng.normal(0.0, 1.0, (6, 6, Q)) * 1e4
    prov = {
        "rom_interface": R.ROM_INTERFACE,
        "model_version": R.aeroelastic_model_version(),
        "aircraft": {"name": CFG.name, "rotor_config_sha256": R.rotor_config_hash(CFG)},
    }
    if rho_db is not None:
        prov["rho_kg_m3"] = rho_db
    return RotorDatabase(
        basis=basis,
        structure=stc,
        coefs=co,
        param_names=("mu", "mu_z"),
        param_units=("-", "-"),
        input_names=R.INPUT_NAMES,
        input_units=("-",) * 9,
        output_names=R.OUTPUT_NAMES,
        output_units=("-",) * 6,
        provenance=prov,
    )


def hub(u=0.0, v=0.0, w=0.0, p=0.0, q=0.0, r=0.0, alpha=(0.0, 0.0, 0.0), rho=1.225):
    return HubMotion(
        vel=np.array([u, v, w]),
        omega_b=np.array([p, q, r]),
        acc=np.array([0.0, 0.0, -9.80665]),
        alpha=np.array(alpha, dtype=float),
        rho=rho,
        a=340.294,
    )


class Twin:
    """Slow NumPy twin of the ROM step: assembled A, B from evaluate_matrices, ZOH by expm."""

    def __init__(self, db, tau=0.0):
        self.db = db
        self.tau = tau
        self.r = np.zeros(db.structure.n_states)
        self.xprev = None
        self.xdprev = None
        self.ps = None

    def step(self, h, c, dt):
        mu, mu_z, b = R.flight_parameters(h.vel, c.omega, CFG.main_rotor.radius)
        p = np.array([mu, mu_z])
        # scheduling parameters: first-order low-pass, exact for inputs held over the step
        self.ps = p if self.ps is None or self.tau == 0 else p + (self.ps - p) * math.exp(-dt / self.tau)
        M = self.db.matrices(self.ps)
        xs = np.r_[h.vel, h.omega_b, c.theta0, c.theta1s, c.theta1c]
        x = R.to_wind(xs, b, np.zeros(9))
        # rates: velocities from the specific force minus transport minus 1 g along the shaft, angular
        # rates from alpha, pitches by backward difference
        c3 = np.array([c.theta0, c.theta1s, c.theta1c])
        cd = np.zeros(3) if self.xprev is None else (c3 - self.xprev) / dt  # in shaft axes, then turned
        e = h.acc - np.cross(h.omega_b, h.vel) - np.array([0.0, 0.0, -9.80665])
        xd = R.to_wind(np.r_[e, h.alpha, cd], b, np.zeros(9))
        xdd = (
            np.zeros(9) if self.xdprev is None or not self.db.structure.terms[2] else (xd - self.xdprev) / dt
        )
        dx = x - M["x0"]
        n = self.r.size
        big = np.zeros((n + 9, n + 9))
        big[:n, :n] = M["A"] * dt
        big[:n, n:] = M["B"] * dt
        E = sla.expm(big)
        r0 = self.r
        self.r = E[:n, :n] @ self.r + E[:n, n:] @ dx
        static = M["f0"] + M["A0"] @ dx + M["A1"] @ xd + M["A2"] @ xdd
        self.xprev, self.xdprev = c3, xd
        # the mean over the step: trapezoid of the start and end states (the inputs are held)
        g = M["f0_rho"] + M["A0_rho"] @ dx[3:9]  # the density correction (hub-wind, per kg/m^3)
        self.mean = self._shaft(static + M["C"] @ (0.5 * (r0 + self.r)), g, b, h)
        return self._shaft(static + M["C"] @ self.r, g, b, h)

    def _shaft(self, fw, g, b, h):
        f = R.from_wind(fw, b, np.zeros(6))
        rho_db = self.db.provenance.get("rho_kg_m3")
        if rho_db:  # aerodynamic part with the density, the blades' weight and inertia -m_b acc without
            sig = h.rho / rho_db
            wb = -BLADE_MASS * h.acc
            f[0:3] = sig * (f[0:3] - wb) + wb
            f[3:6] *= sig
            # the correction held outside the density range where it was measured (0.8 rho_db .. rho_db)
            co = self.db.coefs
            tol = R.DENSITY_RANGE_TOL  # widened against round-off
            corrected = np.any(co.f0_rho) or np.any(co.A0_rho)
            lo, hi = (0.8 * rho_db * (1 - tol), rho_db * (1 + tol)) if corrected else (0.0, np.inf)
            f += (min(max(h.rho, lo), hi) - rho_db) * R.from_wind(g, b, np.zeros(6))
        return f


@pytest.fixture(scope="module")
def dbfile(tmp_path_factory):
    p = tmp_path_factory.mktemp("rom") / "synthetic.npz"
    make_db().save(p)
    return p


def history(n, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.005
    hubs, ctrls = [], []
    for tk in t:
        u = 20.0 + 10.0 * math.sin(0.7 * tk)
        v = 5.0 * math.sin(1.3 * tk + 0.2)
        hubs.append(
            hub(
                u,
                v,
                -2.0 + math.sin(2 * tk),
                0.05 * math.sin(3 * tk),
                0.03 * math.cos(2 * tk),
                0.01,
                alpha=(0.15 * math.cos(3 * tk), -0.06 * math.sin(2 * tk), 0.0),
            )
        )
        ctrls.append(
            RotorControls(0.22 + 0.01 * math.sin(tk), -0.02 + 0.01 * rng.normal(), 0.01, CFG.main_rotor.omega)
        )
    return hubs, ctrls


@pytest.mark.parametrize("a2,tau", [(False, 0.0), (True, 0.0), (False, 0.7)])
def test_step_matches_numpy_twin(tmp_path, a2, tau):
    p = tmp_path / "db.npz"
    make_db(seed=3, a2=a2).save(p)
    rom = R.RomRotor(p, param_time_constant=tau)
    twin = Twin(RotorDatabase.load(p), tau)
    hubs, ctrls = history(200)
    for h, c in zip(hubs, ctrls, strict=True):
        f = rom.step(h, c, 0.005)
        g = twin.step(h, c, 0.005)
        np.testing.assert_allclose(f, g, rtol=1e-9, atol=1e-6 * np.abs(g).max())
        # the step mean the compiled flight frame holds on the airframe (sim/core/rotors.py)
        np.testing.assert_allclose(rom.frame_arrays()[2].loads_mean, twin.mean, rtol=1e-9,
                                   atol=1e-6 * np.abs(g).max())
    assert not rom.out_of_envelope
    np.testing.assert_allclose(rom.loads, f)
    assert rom.torque == f[5]


def test_constant_inputs_converge_to_periodic_mean(dbfile):
    rom = R.RomRotor(dbfile)
    h, c = hub(30.0, 4.0, -3.0, 0.01, -0.02, 0.0), RotorControls(0.25, -0.03, 0.02, CFG.main_rotor.omega)
    for _ in range(2000):  # 10 s, slowest pole exp(-2 t)
        f = rom.step(h, c, 0.005)
    np.testing.assert_allclose(f, rom.periodic_mean(h, c), rtol=1e-8, atol=1e-6)
    # at the trim reference of the condition the loads are f0(p) (trim reference follows the condition)
    mu, mu_z = 30.0 / OMR, 3.0 / OMR
    M = rom.db.matrices(np.array([mu, mu_z]))
    ht = hub(M["x0"][0], 0.0, M["x0"][2])
    ct = RotorControls(*M["x0"][6:9], CFG.main_rotor.omega)
    np.testing.assert_allclose(rom.periodic_mean(ht, ct), M["f0"], rtol=1e-12, atol=1e-8)
    rom.reset((ht, ct))
    np.testing.assert_allclose(rom.step(ht, ct, 0.005), M["f0"], rtol=1e-9, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-1, 1), st.floats(-1, 1), st.floats(0, 2 * math.pi))
def test_wind_axes_rotation(beta, t1s, t1c, psi):
    """Cyclic pitch referred to the wind azimuth psi_w = psi + beta is the same blade pitch; the
    velocity rotation makes the wind lie along +x; loads rotate back by the inverse rotation."""
    x = np.array([3.0, -2.0, 1.0, 0.1, 0.2, 0.3, 0.2, t1s, t1c])
    xw = R.to_wind(x, beta, np.zeros(9))
    psi_w = psi + beta
    assert math.isclose(
        t1s * math.sin(psi) + t1c * math.cos(psi),
        xw[7] * math.sin(psi_w) + xw[8] * math.cos(psi_w),
        abs_tol=1e-12,
    )
    # blade span unit vector e_r = (-cos psi, sin psi) in shaft axes is (-cos psi_w, sin psi_w) in wind axes
    er = np.array([-math.cos(psi), math.sin(psi), 0, 0, 0, 0, 0, 0, 0])
    erw = R.to_wind(er, beta, np.zeros(9))
    np.testing.assert_allclose(erw[:2], [-math.cos(psi_w), math.sin(psi_w)], atol=1e-12)
    # a velocity along the wind direction becomes pure +x
    v = np.array([math.cos(beta), math.sin(beta), 0, 0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(R.to_wind(v, beta, np.zeros(9))[:2], [1.0, 0.0], atol=1e-12)
    f = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    xx = R.to_wind(np.r_[f[:2], 0, f[3:5], 0, 0, 0, 0], beta, np.zeros(9))
    fw = np.array([xx[0], xx[1], f[2], xx[3], xx[4], f[5]])
    np.testing.assert_allclose(R.from_wind(fw, beta, np.zeros(6)), f, atol=1e-12)


def test_sideslip_is_the_rotated_forward_flight(dbfile):
    """Flying with the wind from the side gives the loads of the same flight with the wind along x,
    rotated (the isolated rotor is symmetric about its shaft)."""
    rom = R.RomRotor(dbfile)
    b = math.radians(70.0)
    c = RotorControls(0.24, -0.02, 0.03, CFG.main_rotor.omega)
    V = 35.0
    f_side = rom.periodic_mean(
        hub(V * math.cos(b), V * math.sin(b), -1.0),
        c._replace(
            theta1s=c.theta1s * math.cos(b) - c.theta1c * math.sin(b),
            theta1c=c.theta1s * math.sin(b) + c.theta1c * math.cos(b),
        ),
    )
    f_fwd = rom.periodic_mean(hub(V, 0.0, -1.0), c)
    np.testing.assert_allclose(f_side[[2, 5]], f_fwd[[2, 5]], rtol=1e-12)
    np.testing.assert_allclose(
        f_side[:2],
        [f_fwd[0] * math.cos(b) - f_fwd[1] * math.sin(b), f_fwd[0] * math.sin(b) + f_fwd[1] * math.cos(b)],
        rtol=1e-10,
    )


def test_out_of_envelope_clamps_warns_once_and_flags(dbfile, caplog):
    rom = R.RomRotor(dbfile)
    names = [ch.name for ch in rom.state_channels]
    i_flag = names.index("out_of_envelope")
    assert len(names) == rom.state_values().size
    c = RotorControls(0.24, 0.0, 0.0, CFG.main_rotor.omega)
    fast = hub(0.45 * OMR)  # mu 0.45 > 0.3
    with caplog.at_level(logging.WARNING, logger="helisim.rom"):
        for _ in range(5):
            f_out = rom.step(fast, c, 0.005)
        assert rom.out_of_envelope and rom.state_values()[i_flag] == 1.0
        assert len([r for r in caplog.records if "outside the database envelope" in r.message]) == 1
        rom.step(hub(0.2 * OMR), c, 0.005)
        assert not rom.out_of_envelope and rom.state_values()[i_flag] == 0.0
        rom.step(fast, c, 0.005)  # a second excursion warns again
        assert len([r for r in caplog.records if "outside the database envelope" in r.message]) == 2
    assert rom.excursions == 2
    assert np.all(np.isfinite(f_out))
    # clamped: the matrices are those at the edge mu = 0.3 (no extrapolation of the spline)
    M = rom.db.matrices(np.array([0.3, 0.0]))
    np.testing.assert_allclose(rom._w.x0, M["x0"], rtol=1e-12, atol=1e-12)


def test_refuses_other_aircraft_stale_model_and_wrong_files(tmp_path):
    p = tmp_path / "db.npz"
    make_db().save(p)
    other = dataclasses.replace(CFG, name="EC-135")
    with pytest.raises(R.DatabaseMismatch, match="built for aircraft 'Bo-105'.*EC-135"):
        R.RomRotor(p, config=other)
    heavier = dataclasses.replace(CFG, vehicle=dataclasses.replace(CFG.vehicle, mass=2500.0))
    with pytest.raises(R.DatabaseMismatch, match="another rotor configuration"):
        R.RomRotor(p, config=heavier)
    db = make_db()
    db.provenance["model_version"] = "aeroelastic-0000000000000000"
    db.save(tmp_path / "stale.npz")
    with pytest.raises(R.DatabaseMismatch, match="stale database.*aeroelastic-0000000000000000"):
        R.RomRotor(tmp_path / "stale.npz")
    R.RomRotor(tmp_path / "stale.npz", check_model_version=False)  # explicitly allowed
    db = make_db()
    db.provenance.pop("rom_interface")
    db.save(tmp_path / "foreign.npz")
    with pytest.raises(R.DatabaseMismatch, match="not a helisim ROM rotor database"):
        R.RomRotor(tmp_path / "foreign.npz")
    with pytest.raises(FileNotFoundError, match="helisim build-db"):
        R.RomRotor(tmp_path / "missing.npz")


def test_bad_inputs_have_clear_errors(dbfile):
    rom = R.RomRotor(dbfile)
    c = RotorControls(0.24, 0.0, 0.0, CFG.main_rotor.omega)
    with pytest.raises(ValueError, match="dt must be positive"):
        rom.step(hub(), c, 0.0)
    with pytest.raises(ValueError, match="not finite|contains NaN"):
        rom.step(hub(u=math.nan), c, 0.005)
    with pytest.raises(ValueError, match="not finite"):
        rom.step(hub(p=math.inf), c, 0.005)
    with pytest.raises(ValueError, match="not finite"):
        rom.step(hub(), c._replace(theta1c=math.nan), 0.005)
    with pytest.raises(ValueError, match="rotor speed"):
        rom.step(hub(), c._replace(omega=0.0), 0.005)
    with pytest.raises(ValueError, match="state must be"):
        rom.reset(np.zeros(3))


def test_contract_protocol(dbfile):
    from sim.rotor.contract import Rotor

    rom = R.RomRotor(dbfile)
    assert isinstance(rom, Rotor)
    assert rom.n_states == rom.db.structure.n_states


@pytest.mark.parametrize("tau", [0.0, 0.4])
def test_linear_model_matches_small_perturbation_response(tmp_path, tau):
    """The ROM's linear state model (for sim.linearize) against the nonlinear ROM stepped from its steady
    state after a small step of the collective, of the forward hub velocity and of the pitch rate."""
    p = tmp_path / "db.npz"
    make_db(seed=5).save(p)
    rom = R.RomRotor(p, param_time_constant=tau)
    h0 = hub(0.12 * OMR, 0.0, -0.01 * OMR)
    c0 = RotorControls(0.24, -0.02, 0.01, CFG.main_rotor.omega)
    A, B, C, D = rom.linear_model(h0, c0)
    nz = rom.n_states + (2 if tau else 0)
    assert A.shape == (nz, nz) and B.shape == (nz, 15) and C.shape == (6, nz) and D.shape == (6, 15)
    assert np.all(np.linalg.eigvals(A).real < 0)
    dt, n = 0.005, 300
    z0 = np.zeros(nz)
    f_ss = rom.periodic_mean(h0, c0)
    for k, size in ((12, 2e-4), (0, 0.05), (3, 1e-3)):  # theta0, u, p
        du = np.zeros(15)
        du[k] = size
        h1 = hub(*(np.r_[h0.vel, h0.omega_b] + du[:6]))
        c1 = c0._replace(theta0=c0.theta0 + du[12])
        rom.reset((h0, c0))
        rom.step(h0, c0, dt)
        nl = np.array([rom.step(h1, c1, dt) for _ in range(n)]) - f_ss
        # linear: exact ZOH of z' = A z + B du, y = C z + D du
        big = np.zeros((nz + 1, nz + 1))
        big[:nz, :nz] = A * dt
        big[:nz, nz] = B @ du * dt
        E = sla.expm(big)
        z = z0.copy()
        lin = []
        for _ in range(n):
            z = E[:nz, :nz] @ z + E[:nz, nz]
            lin.append(C @ z + D @ du)
        # from the second step on: the first holds the pitch-rate spike A1 dtheta/dt of the nonlinear ROM
        # (backward difference of the step), which the linear state model leaves out
        lin, nl = np.array(lin)[1:], nl[1:]
        scale = np.abs(nl).max(axis=0) + 1e-9 * np.abs(f_ss)
        err = np.abs(lin - nl).max(axis=0) / scale
        assert err.max() < 0.02, (k, err)


def test_wind_azimuth_held_near_hover(tmp_path):
    """Below HOVER_SPEED the wind frame is held (hover mode): a velocity of a few um/s in a new direction
    (as the airframe integrator produces in hover) changes neither the frame nor, beyond its size, the
    loads; the cyclic pitch rate is a rate of the pitch, not of the frame."""
    p = tmp_path / "db.npz"
    make_db(seed=2).save(p)
    rom = R.RomRotor(p)
    c = RotorControls(0.24, 0.01, -0.005, CFG.main_rotor.omega)
    h0 = hub(0.0, 0.0, -0.001 * OMR)
    rom.reset((h0, c))
    f0 = rom.step(h0, c, 0.005)
    for v in ((1e-6, 3e-6), (-4e-6, 1e-6), (2e-6, -5e-6)):
        f = rom.step(hub(v[0], v[1], -0.001 * OMR), c, 0.005)
        assert rom.beta == 0.0
        np.testing.assert_allclose(f, f0, rtol=1e-6, atol=0.05)  # a turned frame moves them by ~100 N
    rom.step(hub(3.0, 3.0, -0.001 * OMR), c, 0.005)
    assert math.isclose(rom.beta, math.pi / 4)
    f1 = rom.step(hub(0.01, 0.01, -0.001 * OMR), c, 0.005)  # slows below the threshold: frame kept
    assert math.isclose(rom.beta, math.pi / 4) and np.all(np.isfinite(f1))


def test_density_scales_the_aerodynamic_loads_not_the_blade_weight(tmp_path):
    """At another air density than the database's, the loads are sigma F + (1 - sigma)(-m_b acc) and
    sigma M (sigma = rho / rho_db), in the step (against the twin), the steady state and the linear
    model."""
    assert abs(BLADE_MASS - 4 * CFG.blade.mass_per_length * 0.98 * CFG.main_rotor.radius) < 0.1  # four blades
    p = tmp_path / "db.npz"
    make_db(seed=4, rho_db=1.225).save(p)
    rom = R.RomRotor(p)
    twin = Twin(RotorDatabase.load(p))
    c = RotorControls(0.23, -0.01, 0.01, CFG.main_rotor.omega)
    for k in range(50):
        h = hub(20.0 + 0.1 * k, 1.0, -2.0, rho=1.0 + 0.002 * k)
        np.testing.assert_allclose(rom.step(h, c, 0.005), twin.step(h, c, 0.005), rtol=1e-9, atol=1e-6)
    h_sl, h_hi = hub(25.0, 0.0, -2.0), hub(25.0, 0.0, -2.0, rho=1.0)
    f_sl, f_hi = rom.periodic_mean(h_sl, c), rom.periodic_mean(h_hi, c)
    sig, wb = 1.0 / 1.225, -BLADE_MASS * h_sl.acc
    np.testing.assert_allclose(f_hi[0:3], sig * (f_sl[0:3] - wb) + wb, rtol=1e-12)
    np.testing.assert_allclose(f_hi[3:6], sig * f_sl[3:6], rtol=1e-12)
    D_sl, D_hi = rom.linear_model(h_sl, c)[3], rom.linear_model(h_hi, c)[3]
    np.testing.assert_allclose(D_hi[3:6, 12:], sig * D_sl[3:6, 12:], rtol=1e-6)


def test_density_correction_adds_the_lock_number_terms(tmp_path):
    """With a density correction in the database (f0_rho, A0_rho), the loads at density rho are the
    scaled ones plus (rho - rho_db) (f0_rho + A0_rho dx[3:9]) turned to shaft axes: in the step (against
    the twin, across the lower end of the correction's density range), in the steady state (against the
    formula, at a wind azimuth of 30 deg so the rotation
    matters) and in the linear model's rate and pitch columns; at rho_db the correction vanishes."""
    p0, p1 = tmp_path / "plain.npz", tmp_path / "corr.npz"
    make_db(seed=5, rho_db=1.225).save(p0)
    make_db(seed=5, rho_db=1.225, rho_correction=True).save(p1)
    rom0, rom1 = R.RomRotor(p0), R.RomRotor(p1)
    db1 = RotorDatabase.load(p1)
    assert np.any(db1.coefs.A0_rho != 0.0)  # saved and read back
    twin = Twin(db1)
    c = RotorControls(0.25, -0.02, 0.015, CFG.main_rotor.omega)
    for k in range(40):
        h = hub(20.0 + 0.1 * k, 3.0, -2.0, rho=0.9 + 0.004 * k)
        np.testing.assert_allclose(rom1.step(h, c, 0.005), twin.step(h, c, 0.005), rtol=1e-9, atol=1e-6)
    b = math.radians(30.0)
    for rho in (1.225, 1.0):
        h = hub(25.0 * math.cos(b), 25.0 * math.sin(b), -2.0, rho=rho)
        f0, f1 = rom0.periodic_mean(h, c), rom1.periodic_mean(h, c)
        mu, mu_z, beta = R.flight_parameters(h.vel, c.omega, CFG.main_rotor.radius)
        M = db1.matrices(np.array([mu, mu_z]))
        x = R.to_wind(np.r_[h.vel, h.omega_b, c.theta0, c.theta1s, c.theta1c], beta, np.zeros(9))
        g = M["f0_rho"] + M["A0_rho"] @ (x - M["x0"])[3:9]
        np.testing.assert_allclose(f1 - f0, (rho - 1.225) * R.from_wind(g, beta, np.zeros(6)),
                                   rtol=1e-9, atol=1e-6)
    h = hub(25.0, 0.0, -2.0, rho=1.0)
    D0, D1 = rom0.linear_model(h, c)[3], rom1.linear_model(h, c)[3]
    M = db1.matrices(np.array(R.flight_parameters(h.vel, c.omega, CFG.main_rotor.radius)[:2]))
    # wind along +x: the pitch columns gain (rho - rho_db) A0_rho (the hub-motion columns only through
    # the scheduling of f0_rho and A0_rho, not checked here)
    np.testing.assert_allclose(D1[:, 12:] - D0[:, 12:], (1.0 - 1.225) * M["A0_rho"][:, 3:],
                               rtol=1e-5, atol=1e-3)
    # and the body-rate columns (3:6 of the hub motion) the rates' part
    np.testing.assert_allclose(D1[:, 3:6] - D0[:, 3:6], (1.0 - 1.225) * M["A0_rho"][:, :3],
                               rtol=1e-5, atol=1e-2)


def test_density_correction_is_held_outside_its_range_and_flagged(tmp_path, caplog):
    """Below the density correction's second density (0.8 rho_db by default) the correction is held at
    its value there (never extrapolated), the scaling goes on, and the step is flagged out of the
    envelope with a warning naming the density and the range; back inside, the flag clears."""
    p0, p1 = tmp_path / "plain.npz", tmp_path / "corr.npz"
    make_db(seed=6, rho_db=1.225).save(p0)
    make_db(seed=6, rho_db=1.225, rho_correction=True).save(p1)
    rom0, rom1 = R.RomRotor(p0), R.RomRotor(p1)
    assert rom0.density_range == (0.0, math.inf)
    lo, hi = rom1.density_range
    assert math.isclose(lo, 0.8 * 1.225, rel_tol=2e-6) and math.isclose(hi, 1.225, rel_tol=2e-6)
    c = RotorControls(0.25, -0.02, 0.015, CFG.main_rotor.omega)
    h_lo, h_out = hub(25.0, 0.0, -2.0, rho=lo), hub(25.0, 0.0, -2.0, rho=0.7)
    # steady state: the correction at 0.7 is the one at rho_lo, scaled loads at 0.7
    d_lo = rom1.periodic_mean(h_lo, c) - rom0.periodic_mean(h_lo, c)
    d_out = rom1.periodic_mean(h_out, c) - rom0.periodic_mean(h_out, c)
    np.testing.assert_allclose(d_out, d_lo, rtol=1e-9, atol=1e-6)
    assert np.abs(d_lo).max() > 1.0  # there is a correction to hold
    with caplog.at_level(logging.WARNING, logger="helisim.rom"):
        rom1.step(hub(25.0, 0.0, -2.0, rho=1.0), c, 0.005)
        assert not rom1.out_of_envelope
        rom1.step(h_out, c, 0.005)
        assert rom1.out_of_envelope and rom1.status & rom_step_mod.STATUS_DENSITY_CLAMPED
        rom1.step(h_out, c, 0.005)
        rom1.step(hub(25.0, 0.0, -2.0, rho=1.1), c, 0.005)
        assert not rom1.out_of_envelope
    # the ISA sea-level density (1.225000018 kg/m^3) is inside a range measured from 1.225: not flagged
    from sim.core.atmosphere import isa

    rom1.step(hub(25.0, 0.0, -2.0, rho=isa(0.0)[2]), c, 0.005)
    assert isa(0.0)[2] > 1.225 and not rom1.out_of_envelope
    msgs = [r.getMessage() for r in caplog.records if "air density" in r.getMessage()]
    assert len(msgs) == 1 and "0.7000 kg/m^3 outside the range [0.9800, 1.2250]" in msgs[0]
    # the plain database is never flagged for the density (the scaling holds at any density)
    rom0.step(h_out, c, 0.005)
    assert not rom0.out_of_envelope


def test_thrust_coefficient_range_is_the_shipped_trims_over_the_density_range():
    """The quasi-steady C_T range of the shipped database, recomputed from its provenance: its trims'
    aerodynamic thrust (trim schedule hub force + the blades' weight) at the build density, the upper end
    carried to the low end of the density range, both widened by the thrust swing of one excitation line of
    every input at the lowest line frequency (the database's H(j w) through python-control, a twin of the
    ROM's own evaluation); the time constant 1 / f_min."""
    from rotor_db.export import to_statespace

    rom = R.RomRotor()
    prov = rom.db.provenance
    sched = prov["trim_schedule"]
    ex = prov["build_config"]["contents"]["excitation"]
    scale = prov["rho_kg_m3"] * math.pi * CFG.main_rotor.radius**2 * OMR**2
    ct = (np.array(sched["thrust_N"]) + BLADE_MASS * 9.80665) / scale
    w = ex["f_min_rad_s"]
    amp = np.array([ex["u_m_s"], ex["v_m_s"], ex["w_m_s"]] + [math.radians(ex[k]) for k in (
        "p_deg_s", "q_deg_s", "r_deg_s", "theta0_deg", "theta1s_deg", "theta1c_deg")])
    swings = []
    for p in zip(sched["mu"], sched["mu_z"], strict=True):
        h = np.asarray(to_statespace(rom.db, np.clip(p, rom.envelope[:, 0], rom.envelope[:, 1]))(1j * w))
        hz = h[2, :9] + 1j * w * h[2, 9:18] - w * w * h[2, 18:]
        swings.append(float(np.abs(hz) @ amp))
    margin = min(swings) / scale
    lo, hi = rom.thrust_coefficient_range
    rho_lo = rom.density_range[0]
    assert lo == pytest.approx(ct.min() - margin, rel=1e-9)
    assert hi == pytest.approx(ct.max() * prov["rho_kg_m3"] / rho_lo + margin, rel=1e-9)
    assert 0.005 * ct.min() < margin < 0.05 * ct.min()  # a thrust swing of a few per cent
    assert rom.thrust_time_constant == pytest.approx(1.0 / w)


def test_steady_thrust_outside_the_range_is_flagged_a_short_pulse_is_not(caplog):
    """The low-passed C_T is checked: a collective held 3 deg above the hover trim (about +40 % of thrust)
    is flagged after the low-pass, with a warning naming the range and the status bit; the same collective
    for 0.2 s (a gust-like excursion the identification excited) is not; a database without a trim schedule
    (the hand-made one) never flags the thrust."""
    rom = R.RomRotor()
    h = hub(0.0, 0.0, 0.0, rho=1.225)
    c = rom.trim_controls(0.0, 0.0)
    up = c._replace(theta0=c.theta0 + math.radians(3.0))
    rom.reset((h, c))
    den = 1.225 * math.pi * CFG.main_rotor.radius**2 * OMR**2
    slow = (-rom.periodic_mean(h, c)[2] - BLADE_MASS * h.acc[2]) / den  # starts at the steady C_T
    assert rom.ct_slow == pytest.approx(slow, rel=1e-12)
    g = 1.0 - math.exp(-0.005 / rom.thrust_time_constant)
    for _ in range(40):  # 0.2 s; the twin: C_T of the returned loads, its exact first-order low-pass
        loads = rom.step(h, up, 0.005)
        ct = (-loads[2] - BLADE_MASS * h.acc[2]) / den
        slow += g * (ct - slow)
        assert rom.ct == pytest.approx(ct, rel=1e-12) and rom.ct_slow == pytest.approx(slow, rel=1e-12)
    assert rom.ct > 1.3 * rom.thrust_coefficient_range[0] and not rom.out_of_envelope
    for _ in range(400):
        rom.step(h, c, 0.005)
    ct0 = rom.ct
    lo, hi = rom.thrust_coefficient_range
    assert lo < ct0 < hi and not rom.out_of_envelope
    with caplog.at_level(logging.WARNING, logger="helisim.rom"):
        for _ in range(4000):  # 20 s, 6 time constants
            rom.step(h, up, 0.005)
            if rom.out_of_envelope:
                break
    assert rom.out_of_envelope and rom.status & rom_step_mod.STATUS_THRUST_OUT
    assert rom.ct_slow > hi and rom.ct > hi
    assert rom.state_values()[4] == rom.status  # the rom_envelope channel says why
    msgs = [r.getMessage() for r in caplog.records if "thrust coefficient" in r.getMessage()]
    assert len(msgs) == 1 and f"[{lo:.5f}, {hi:.5f}]" in msgs[0]


def test_a_database_without_trim_schedule_has_no_thrust_range(dbfile):
    rom = R.RomRotor(dbfile)
    assert rom.thrust_coefficient_range == (-math.inf, math.inf)
    c = RotorControls(0.5, 0.0, 0.0, CFG.main_rotor.omega)  # far more collective than any trim
    for _ in range(50):
        rom.step(hub(0.0, 0.0, -1.0), c, 0.005)
    assert not rom.out_of_envelope
