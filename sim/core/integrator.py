"""Fixed-step classical Runge–Kutta (RK4) building blocks over a packed float64 state.

Numba's on-disk cache does not hold a kernel that takes another jitted function as an argument (checked
with numba 0.68: the cache is missed and re-saved in every process), so there is no generic
``rk4(f, x)``. Each model writes its own stepper from these primitives with its derivative kernel called
four times (see :func:`sim.core.rigid_body.rigid_body_step` and :func:`sim.core.airframe.airframe_step`):

    k1 = f(x);  k2 = f(x + h/2 k1);  k3 = f(x + h/2 k2);  k4 = f(x + h k3)
    x+ = x + h/6 (k1 + 2 k2 + 2 k3 + k4)          (Butcher 1964; Hairer, Norsett & Wanner I, II.1)

followed by :func:`sim.core.rotations.quat_normalise` on the attitude quaternion (the RK4 update does not
preserve the unit norm exactly; renormalising is the usual projection). A workspace of shape (5, n)
(four stages plus the stage state) is passed in so that a step allocates nothing.
"""

from __future__ import annotations

import numpy as np

from rotor_db.jit import njit

__all__ = ["rk4_stage_state", "rk4_combine", "rk4_workspace"]


def rk4_workspace(n: int) -> np.ndarray:
    """The (5, n) float64 workspace of an RK4 step: rows 0..3 are k1..k4, row 4 the stage state."""
    return np.zeros((5, int(n)))


@njit
def rk4_stage_state(x, k, a, out):
    """``out = x + a k`` (the state at which the next stage derivative is evaluated)."""
    for i in range(x.shape[0]):
        out[i] = x[i] + a * k[i]


@njit
def rk4_combine(x, work, h, out):
    """``out = x + h/6 (k1 + 2 k2 + 2 k3 + k4)`` with ``k1..k4 = work[0..3]``; ``out`` may be ``x``."""
    c = h / 6.0
    for i in range(x.shape[0]):
        out[i] = x[i] + c * (work[0, i] + 2.0 * work[1, i] + 2.0 * work[2, i] + work[3, i])
