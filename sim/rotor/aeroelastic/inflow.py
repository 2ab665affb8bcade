"""Pitt–Peters 3-state dynamic inflow in shaft axes, with the interface ready for Peters–He.

State ``lam = [lambda0, lambda_s, lambda_c]``, non-dimensional with Omega R, positive DOWN through the
disc; induced inflow ``lambda(r, psi) = lambda0 + r (lambda_s sin psi + lambda_c cos psi)`` with r = r/R
and psi from the tail in the direction of rotation (``sim/conventions.py``). Time is Omega t.

Equations (Pitt & Peters 1981; Peters & HaQuang 1988, JAHS 33(4); Chen 1990, NASA TM-102219), written
in hub-WIND axes (psi' = psi - psi_w, psi_w the azimuth of
the downstream direction, psi_w = 0 in forward flight):

    M dlam'/dpsi + D Lt^-1 lam' = tau'

- M = diag(8/(3 pi), 16/(45 pi), 16/(45 pi)) (apparent mass of the actuator disc).
- tau = (C_T, C_sin, C_cos): thrust and first moments of the lift, C_sin = sum lift r sin psi
  = -cl_roll (advancing-side lift rolls the hub to the left), C_cos = sum lift r cos psi = -cm_pitch
  (lift at the tail pitches the hub nose down), all / (rho pi R^2 (Omega R)^2) with r = r/R. With this
  sign choice more lift on the advancing side drives lambda_s > 0 and more lift at the tail drives
  lambda_c > 0, as the physics requires.
- D = diag(V_T, V, V): mass-flow parameters, V_T = sqrt(mu^2 + lt^2) for lambda0 and
  V = (mu^2 + lt (lt + lambda0)) / V_T for the harmonics, lt = mu_z + lambda0 the total inflow
  (so the steady lambda0 = C_T / (2 V_T) is Glauert's momentum theory and the perturbation time
  constants in hover are diag(M Lt) / V with V = 2 lambda0).
- Wake skew chi = atan(mu / lt) (clamped to 90 deg when lt <= 0, outside momentum theory),
  X = tan(chi/2) = mu / (V_T + lt), k = 15 pi / 64 X and, in the (lambda0, lambda_s, lambda_c) order,

      Lt = [[1/2, 0,              -k                  ],
            [0,   4/(1+cos chi),   0                  ],
            [k,   0,               4 cos chi/(1+cos chi)]].

  The signs of the lambda0-lambda_c coupling are checked against the physics, not copied: thrust in
  edgewise flight gives more inflow at the rear (Lt31 = +k: lambda_c = k C_T / V_T > 0, i.e.
  lambda = lambda0 (1 + k_x r cos psi) with k_x = 15 pi/32 tan(chi/2), the Pitt–Peters value of the
  Glauert/Coleman form); lift at the rear (C_cos > 0) trails its wake away from the disc and so lowers
  the mean inflow (Lt13 = -k). In Peters' own convention the moment is nose-up positive
  (C_M = -C_cos), which makes the coupling symmetric (+k, +k) with a negative Lt33; both are the same
  equations. This form is never singular (det of the (0, c) block = 2 cos chi/(1+cos chi) + k^2 > 0).
- Sideslip: the in-plane wind direction psi_w = atan2(-mu_y, mu_x) rotates the (s, c) harmonics and
  moments into wind axes and the derivatives back (Lt is defined for the wind from the nose).

The inflow model interface (Peters–He ready): an :class:`InflowModel` names ``n_states``, a derivative
kernel on generalised forces ``derivs(lam, tau, mu_x, mu_y, mu_z, out)``, the induced-inflow kernel
``induced(lam, r, psi)`` and ``forcing_weights(r, psi, out)``: the weight of a unit lift (per
rho pi R^2 (Omega R)^2) acting at (r, psi) in each generalised force, so a caller builds ``tau`` by
summing blade-element lift times these weights for any model. A Peters–He model provides the same three
kernels with more states (pressure harmonics phi_j^r(r) cos/sin r psi as weights).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit

__all__ = [
    "M_DIAG",
    "InflowModel",
    "PITT_PETERS",
    "pitt_peters_derivs",
    "pitt_peters_derivs_tau",
    "pitt_peters_forcing_weights",
    "induced_inflow",
    "steady_inflow",
    "InflowError",
]

M_DIAG = (8.0 / (3.0 * math.pi), 16.0 / (45.0 * math.pi), 16.0 / (45.0 * math.pi))
"""Apparent-mass matrix diagonal of the Pitt–Peters model (Pitt & Peters 1981)."""

_M0 = 8.0 / (3.0 * math.pi)
_M1 = 16.0 / (45.0 * math.pi)
_K13 = 15.0 * math.pi / 64.0


class InflowError(RuntimeError):
    """The steady inflow could not be found (no convergence, non-finite input)."""


@njit
def pitt_peters_derivs_tau(lam, tau, mu_x, mu_y, mu_z, out):
    """d(lam)/d(Omega t) of the Pitt–Peters model from generalised forces ``tau = (C_T, C_sin, C_cos)``
    (array or tuple; module docstring). Writes ``out[0:3]``; returns 0 (always valid; NaN propagates)."""
    lam0 = lam[0]
    mu2 = mu_x * mu_x + mu_y * mu_y
    mu = math.sqrt(mu2)
    lt = mu_z + lam0
    vt = math.sqrt(mu2 + lt * lt)
    if vt > 0.0:
        vm = (mu2 + lt * (lt + lam0)) / vt
    else:
        vm = 0.0
    # wake skew: cos chi and tan(chi/2), clamped to chi <= 90 deg when the total inflow is not positive
    if lt > 0.0:
        cchi = lt / vt
        x = mu / (vt + lt)
    elif mu > 0.0:
        cchi = 0.0
        x = 1.0
    else:
        cchi = 1.0
        x = 0.0
    k = _K13 * x
    q = 4.0 * cchi / (1.0 + cchi)
    l22_inv = (1.0 + cchi) / 4.0
    det = 0.5 * q + k * k
    # in-plane wind direction: downstream azimuth psi_w
    if mu > 1e-12:
        cw = mu_x / mu
        sw = -mu_y / mu
    else:
        cw = 1.0
        sw = 0.0
    ls = cw * lam[1] - sw * lam[2]
    lc = sw * lam[1] + cw * lam[2]
    fs = cw * tau[1] - sw * tau[2]
    fc = sw * tau[1] + cw * tau[2]
    # D Lt^-1 lam' with Lt^-1 of the (0, c) block = [[q, k], [-k, 1/2]] / det
    g0 = vt * (q * lam0 + k * lc) / det
    gc = vm * (-k * lam0 + 0.5 * lc) / det
    gs = vm * l22_inv * ls
    d0 = (tau[0] - g0) / _M0
    ds = (fs - gs) / _M1
    dc = (fc - gc) / _M1
    out[0] = d0
    out[1] = cw * ds + sw * dc
    out[2] = -sw * ds + cw * dc
    return 0


@njit
def pitt_peters_derivs(lam, ct, cl_roll, cm_pitch, mu_x, mu_y, mu_z, out):
    """d(lam)/d(Omega t) of the Pitt–Peters 3-state model, written into ``out``.

    ``ct`` thrust coefficient of the aerodynamic loads (up positive), ``cl_roll`` aerodynamic hub roll
    moment coefficient (about +x shaft, right side down positive), ``cm_pitch`` pitch moment coefficient
    (about +y shaft, nose up positive), both / (rho pi R^3 (Omega R)^2); ``mu_x``, ``mu_y`` in-plane hub
    velocity relative to the air / (Omega R) in shaft axes; ``mu_z`` air velocity through the disc along
    the shaft, positive down / (Omega R). Returns 0.
    """
    return pitt_peters_derivs_tau(lam, (ct, -cl_roll, -cm_pitch), mu_x, mu_y, mu_z, out)


@njit
def induced_inflow(lam, r, psi):
    """Induced inflow ratio (down positive) at r = r/R and azimuth psi [rad] of the 3-state model."""
    return lam[0] + r * (lam[1] * math.sin(psi) + lam[2] * math.cos(psi))


@njit
def pitt_peters_forcing_weights(r, psi, out):
    """Weights of a unit lift at (r/R, psi) in the generalised forces (C_T, C_sin, C_cos)."""
    out[0] = 1.0
    out[1] = r * math.sin(psi)
    out[2] = r * math.cos(psi)
    return 0


class InflowModel(NamedTuple):
    """A dynamic-inflow model as the time-marching kernel sees it (Peters–He drops in here)."""

    name: str
    n_states: int
    state_names: tuple
    derivs: Callable  # @njit (lam, tau, mu_x, mu_y, mu_z, out) -> status
    induced: Callable  # @njit (lam, r, psi) -> float
    forcing_weights: Callable  # @njit (r, psi, out) -> status


PITT_PETERS = InflowModel(
    "pitt-peters",
    3,
    ("lambda0", "lambda_s", "lambda_c"),
    pitt_peters_derivs_tau,
    induced_inflow,
    pitt_peters_forcing_weights,
)


def _glauert_lambda0(ct, mu, mu_z):
    """Root of 2 lambda0 sqrt(mu^2 + (mu_z + lambda0)^2) = ct (momentum theory), bracketed."""
    from scipy.optimize import brentq

    if ct == 0.0:
        return 0.0

    def f(l0):
        return 2.0 * l0 * math.hypot(mu, mu_z + l0) - ct

    span = math.sqrt(abs(ct) / 2.0) + abs(mu_z) + 1.0
    lo, hi = (0.0, span) if ct > 0.0 else (-span, 0.0)
    return brentq(f, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=200)


def steady_inflow(ct, cl_roll, cm_pitch, mu_x, mu_y, mu_z, tol=1e-13, max_iter=50):
    """Steady Pitt–Peters inflow: the fixed point of :func:`pitt_peters_derivs` (Newton iteration with a
    finite-difference Jacobian, started from Glauert's momentum solution). Arguments as for
    :func:`pitt_peters_derivs`. Returns ``lam`` (3,). Raises :class:`InflowError` if it does not converge.
    """
    args = [float(v) for v in (ct, cl_roll, cm_pitch, mu_x, mu_y, mu_z)]
    names = ("ct", "cl_roll", "cm_pitch", "mu_x", "mu_y", "mu_z")
    for n, v in zip(names, args, strict=True):
        if not math.isfinite(v):
            raise InflowError(f"steady_inflow: {n} = {v} is not finite")
    ct, cl_roll, cm_pitch, mu_x, mu_y, mu_z = args
    lam = np.zeros(3)
    lam[0] = _glauert_lambda0(ct, math.hypot(mu_x, mu_y), mu_z)
    f = np.empty(3)
    fp = np.empty(3)
    jac = np.empty((3, 3))
    scale = max(abs(ct), abs(cl_roll), abs(cm_pitch), 1e-12)
    for _ in range(max_iter):
        pitt_peters_derivs(lam, ct, cl_roll, cm_pitch, mu_x, mu_y, mu_z, f)
        if np.max(np.abs(f)) <= tol * scale:
            return lam
        h = 1e-7 * max(abs(lam[0]), 1e-6)
        for j in range(3):
            lp = lam.copy()
            lp[j] += h
            pitt_peters_derivs(lp, ct, cl_roll, cm_pitch, mu_x, mu_y, mu_z, fp)
            jac[:, j] = (fp - f) / h
        step = np.linalg.solve(jac, -f)
        lam = lam + step
    pitt_peters_derivs(lam, ct, cl_roll, cm_pitch, mu_x, mu_y, mu_z, f)
    if np.max(np.abs(f)) <= 1e3 * tol * scale:
        return lam
    raise InflowError(
        f"steady_inflow: no convergence after {max_iter} Newton steps at ct={ct}, cl_roll={cl_roll}, "
        f"cm_pitch={cm_pitch}, mu=({mu_x}, {mu_y}, {mu_z}); residual {np.max(np.abs(f)):.3e}"
    )
