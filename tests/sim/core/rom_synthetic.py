"""A small synthetic ROM rotor database the Bo-105 can trim and fly with (for the frame-kernel tests).

Not a model of the Bo-105 rotor: hand-set hub-load derivatives with the right signs and orders of
magnitude (thrust from collective, hub pitch/roll moment and force tilt from longitudinal/lateral cyclic,
rate damping, torque from collective), coefficients linear in (mu, mu_z) on the corners of the envelope,
one real pole and one oscillatory pair per input with seeded random output gains, so that a trimmed
flight runs a few seconds with every term of the ROM step active (states, A1, optional A2, clamping).
"""

from __future__ import annotations

import numpy as np

from rotor_db.bspline import clamped_knots, make_tensor_basis
from rotor_db.model import ModelCoefficients, ModelStructure
from rotor_db.store import RotorDatabase
from sim.config.aircraft import load_aircraft
from sim.rotor import rom as R

CFG = load_aircraft()
OMR = CFG.main_rotor.omega * CFG.main_rotor.radius
ENV = ((0.0, 0.3), (-0.02, 0.06))
WEIGHT = CFG.vehicle.mass * 9.80665

# steady hub-load derivatives (on the airframe, hub-wind shaft axes) [N or N m per m/s, rad/s, rad]
_U, _V, _W, _P, _Q, _R, _T0, _T1S, _T1C = range(9)
_DERIV = {
    (0, _U): -150.0, (0, _T1S): -WEIGHT,  # thrust tilted back by longitudinal cyclic
    (1, _V): -150.0, (1, _T1C): -WEIGHT,  # ... to the left by lateral cyclic
    (2, _W): -1500.0, (2, _T0): -1.2e5,  # thrust from collective
    (3, _P): -8.0e3, (3, _T1C): -1.0e5,  # roll moment (hingeless hub) and damping
    (4, _Q): -8.0e3, (4, _T1S): 1.0e5,  # pitch moment and damping
    (5, _R): -500.0, (5, _T0): 3.0e4,  # torque from collective
}


def make_flyable_db(seed: int = 0, a2: bool = False, env=ENV) -> RotorDatabase:
    """The database (module docstring) over the envelope ``env`` ((mu_lo, mu_hi), (mu_z_lo, mu_z_hi))."""
    rng = np.random.default_rng(seed)
    basis = make_tensor_basis([clamped_knots(env[0], 1), clamped_knots(env[1], 1)], [1, 1])
    stc = ModelStructure(9, 6, (tuple(range(9)),), ((1, 1),), (True, True, a2))
    Q = basis.n_total
    corners = [(m, z) for m in env[0] for z in env[1]]  # basis index = i_mu * 2 + i_muz
    beta = np.log(rng.uniform(10.0, 30.0, (2, Q)))  # poles -10 .. -30 1/s
    omega = np.zeros((2, Q))
    omega[1] = rng.uniform(10.0, 40.0, Q)
    C = rng.normal(0.0, 1.0, (6, stc.n_states, Q)) * 2e4
    A0 = np.zeros((6, 9, Q))
    for (i, j), v in _DERIV.items():
        A0[i, j] = v
    A1 = rng.normal(0.0, 1.0, (6, 9, Q)) * 1e2
    A2 = rng.normal(0.0, 1.0, (6, 9, Q)) if a2 else np.zeros((6, 9, Q))
    f0 = np.zeros((6, Q))
    x0 = np.zeros((9, Q))
    for q, (m, z) in enumerate(corners):
        f0[:, q] = [-300.0 * m, 0.0, -WEIGHT * (1.0 + 0.2 * m), 0.0, 0.0, 6300.0 * (1.0 - m)]
        x0[:, q] = [m * OMR, 0.0, -z * OMR, 0, 0, 0, 0.24 + 0.3 * z, -0.02 - 0.1 * m, 0.01]
    co = ModelCoefficients(beta=beta, omega=omega, C=C, A0=A0, A1=A1, A2=A2, f0=f0, x0=x0)
    prov = {
        "rom_interface": R.ROM_INTERFACE,
        "model_version": R.aeroelastic_model_version(),
        "aircraft": {"name": CFG.name, "rotor_config_sha256": R.rotor_config_hash(CFG)},
    }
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
