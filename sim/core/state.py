"""Packed airframe state: one float64 vector with named index constants (the one place the layout lives).

Layout (SI, radians)::

    0..2    x_n, y_e, z_d   position of the reference point (vehicle CG) in NED [m]
    3..5    u, v, w         velocity of the reference point relative to the earth, body axes [m/s]
    6..9    q0..q3          attitude quaternion body -> NED, scalar first [-]
    10..12  p, q, r         angular velocity of the body relative to the earth, body axes [rad/s]
    13      lam_tr          tail-rotor uniform induced inflow, /(Omega_tr R_tr), positive through the
                            disc against the thrust (towards port) [-]

Kernels use the integer constants (``POS``, ``VEL`` ... slices for humans, ``I_U`` etc. for kernels);
:func:`state_view` gives a read-only dict of named values for people and tests.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "I_XN", "I_YE", "I_ZD", "I_U", "I_V", "I_W", "I_Q0", "I_Q1", "I_Q2", "I_Q3", "I_P", "I_Q", "I_R",
    "I_LAM_TR", "N_STATE", "N_RIGID", "POS", "VEL", "QUAT", "RATES", "STATE_NAMES", "STATE_UNITS",
    "new_state", "state_view",
]

I_XN, I_YE, I_ZD = 0, 1, 2
I_U, I_V, I_W = 3, 4, 5
I_Q0, I_Q1, I_Q2, I_Q3 = 6, 7, 8, 9
I_P, I_Q, I_R = 10, 11, 12
I_LAM_TR = 13
N_RIGID = 13
"""Number of rigid-body states (position, velocity, quaternion, rates)."""
N_STATE = 14
"""Length of the packed airframe state."""

POS = slice(I_XN, I_ZD + 1)
VEL = slice(I_U, I_W + 1)
QUAT = slice(I_Q0, I_Q3 + 1)
RATES = slice(I_P, I_R + 1)

STATE_NAMES = ("x_n", "y_e", "z_d", "u", "v", "w", "q0", "q1", "q2", "q3", "p", "q", "r", "lam_tr")
STATE_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "-", "-", "-", "-", "rad/s", "rad/s", "rad/s", "-")


def new_state(pos_ned=(0.0, 0.0, 0.0), vel_body=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0),
              rates=(0.0, 0.0, 0.0), lam_tr=0.0) -> np.ndarray:
    """A packed state vector (the quaternion is normalised)."""
    x = np.zeros(N_STATE)
    x[POS] = pos_ned
    x[VEL] = vel_body
    q = np.asarray(quat, dtype=float)
    n = np.linalg.norm(q)
    if not np.isfinite(n) or n == 0.0:
        raise ValueError(f"new_state: quaternion {tuple(q)} has no direction")
    x[QUAT] = q / n
    x[RATES] = rates
    x[I_LAM_TR] = lam_tr
    return x


def state_view(x: np.ndarray) -> dict[str, float]:
    """Named values of a packed state (a copy, for people and tests)."""
    x = np.asarray(x, dtype=float)
    if x.shape != (N_STATE,):
        raise ValueError(f"state_view: expected a state of shape ({N_STATE},), got {x.shape}")
    return {n: float(v) for n, v in zip(STATE_NAMES, x, strict=True)}
