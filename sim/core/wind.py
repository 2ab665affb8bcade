"""Wind: a steady wind in NED plus optional Dryden turbulence in body axes.

Dryden turbulence (MIL-F-8785C, Sec. 3.7.2; also MIL-HDBK-1797): frozen turbulence convected past the
aircraft at the airspeed ``V``, with the spectra realised as forming filters driven by white noise::

    u:    H_u(s) = sigma_u sqrt(2 T_u) / (1 + T_u s)                              T = L / V
    v, w: H(s)   = sigma sqrt(T) (1 + sqrt(3) T s) / (1 + T s)^2

for unit-intensity white noise (two-sided spectral density 1), so that the output variance is exactly
sigma^2 (u: sigma^2 2T/(2T); v, w: the integral of |H|^2 / (2 pi) is sigma^2). These are the Dryden
spectra Phi_u = sigma^2 (2L/(pi V)) / (1 + (L w/V)^2) etc. of the specification.

The filters are advanced with a fixed step ``dt`` by the exact discretisation of the linear SDE (the
transition matrix and the covariance of the noise over one step, in closed form):

- first order: ``x+ = e x + sigma sqrt(1 - e^2) n``, ``e = exp(-dt/T)``;
- second order, two cascaded lags ``x1' = (-x1 + k eta)/T``, ``x2' = (x1 - x2)/T`` (``k = sigma sqrt(T)``),
  output ``sqrt(3) x1 + (1 - sqrt(3)) x2``: transition ``e [[1, 0], [a, 1]]`` with ``a = dt/T``, step noise
  covariance ``sigma^2 [[I0, I1], [I1, I2]]`` with ``I0 = (1 - e^-2a)/2``,
  ``I1 = (1 - e^-2a (1 + 2a))/4``, ``I2 = (1 - e^-2a (1 + 2a + 2a^2))/4``, realised by its Cholesky factor.

The white noise is a precomputed sequence of standard normal samples (:func:`dryden_noise`, NumPy's PCG64
from a seed), so a run is deterministic given the seed. ``V`` is floored at ``v_min`` (the frozen-field
hypothesis fails in hover; MIL-F-8785C is for flight).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit

__all__ = ["steady_wind_ned", "DrydenParams", "dryden_params", "milf8785c_low_altitude", "dryden_noise",
           "dryden_step", "N_DRYDEN_STATE"]

N_DRYDEN_STATE = 5
"""Dryden filter states: u (1), v (2), w (2)."""

_FT = 0.3048


def steady_wind_ned(speed: float, from_direction: float, vertical: float = 0.0) -> np.ndarray:
    """Velocity of the air in NED [m/s] for a wind of ``speed`` [m/s] blowing FROM ``from_direction`` [rad,
    clockwise from north, meteorological convention] plus a vertical air velocity ``vertical`` [m/s, up
    positive]."""
    speed, from_direction, vertical = float(speed), float(from_direction), float(vertical)
    finite = math.isfinite(speed) and math.isfinite(from_direction) and math.isfinite(vertical)
    if not (finite and speed >= 0.0):
        raise ValueError(f"steady_wind_ned: need a finite speed >= 0 and finite angles, got {speed}, "
                         f"{from_direction}, {vertical}")
    return np.array([-speed * math.cos(from_direction), -speed * math.sin(from_direction), -vertical])


class DrydenParams(NamedTuple):
    """Dryden turbulence intensities and scale lengths (body axes u, v, w)."""

    sigma: np.ndarray
    """(3,) RMS turbulence velocities [m/s]."""
    length: np.ndarray
    """(3,) scale lengths L_u, L_v, L_w [m]."""
    v_min: float
    """Floor of the convection speed [m/s]."""


def dryden_params(sigma_u, sigma_v, sigma_w, L_u, L_v, L_w, v_min: float = 5.0) -> DrydenParams:
    """Validated :class:`DrydenParams` (SI)."""
    sig = np.array([sigma_u, sigma_v, sigma_w], dtype=float)
    ln = np.array([L_u, L_v, L_w], dtype=float)
    if not (np.all(np.isfinite(sig)) and np.all(sig >= 0.0)):
        raise ValueError(f"dryden_params: intensities must be finite and >= 0, got {sig}")
    if not (np.all(np.isfinite(ln)) and np.all(ln > 0.0)):
        raise ValueError(f"dryden_params: scale lengths must be finite and > 0, got {ln}")
    if not v_min > 0.0:
        raise ValueError(f"dryden_params: v_min must be > 0, got {v_min}")
    return DrydenParams(sig, ln, float(v_min))


def milf8785c_low_altitude(h: float, w20: float, v_min: float = 5.0) -> DrydenParams:
    """MIL-F-8785C low-altitude model (h < 1000 ft): ``L_w = h``, ``L_u = L_v = h/(0.177 + 0.000823 h)^1.2``,
    ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w/(0.177 + 0.000823 h)^0.4`` (h in ft).

    ``h`` altitude above ground [m] (floored at 10 ft), ``w20`` wind speed at 20 ft [m/s]
    (light 15 kn, moderate 30 kn, severe 45 kn).
    """
    h_ft = max(float(h) / _FT, 10.0)
    if h_ft > 1000.0:
        raise ValueError(f"milf8785c_low_altitude: h = {h} m is above the low-altitude model (1000 ft)")
    den = 0.177 + 0.000823 * h_ft
    L_w = h_ft * _FT
    L_uv = h_ft / den**1.2 * _FT
    s_w = 0.1 * float(w20)
    s_uv = s_w / den**0.4
    return dryden_params(s_uv, s_uv, s_w, L_uv, L_uv, L_w, v_min)


def dryden_noise(seed: int, n: int) -> np.ndarray:
    """(n, 5) standard normal samples for ``n`` turbulence steps, deterministic given ``seed``."""
    return np.random.Generator(np.random.PCG64(int(seed))).standard_normal((int(n), N_DRYDEN_STATE))


@njit
def dryden_step(xt, V, dt, noise, dp, out):
    """Advance the Dryden filters one fixed step and write the turbulence velocity (body axes) [m/s].

    Parameters
    ----------
    xt : (5,) float64
        Filter states (u; v1, v2; w1, w2), updated in place (start from zeros).
    V : float
        Airspeed [m/s] (floored at ``dp.v_min``).
    dt : float
        Fixed step [s].
    noise : (5,) float64
        Independent standard normal samples for this step (one per filter state).
    dp : DrydenParams
    out : (3,) float64
        Turbulence velocity of the AIR in body axes (u_g, v_g, w_g) after the step.
    """
    Vc = max(V, dp.v_min)
    # u: first order
    a = dt * Vc / dp.length[0]
    e = math.exp(-a)
    xt[0] = e * xt[0] + dp.sigma[0] * math.sqrt(max(0.0, 1.0 - e * e)) * noise[0]
    out[0] = xt[0]
    s3 = math.sqrt(3.0)
    for k in range(2):
        sig = dp.sigma[1 + k]
        a = dt * Vc / dp.length[1 + k]
        e = math.exp(-a)
        e2 = e * e
        i0 = 0.5 * (1.0 - e2)
        i1 = 0.25 * (1.0 - e2 * (1.0 + 2.0 * a))
        i2 = 0.25 * (1.0 - e2 * (1.0 + 2.0 * a + 2.0 * a * a))
        l11 = math.sqrt(max(i0, 0.0))
        l21 = i1 / l11 if l11 > 0.0 else 0.0
        l22 = math.sqrt(max(i2 - l21 * l21, 0.0))
        n1 = noise[1 + 2 * k]
        n2 = noise[2 + 2 * k]
        i = 1 + 2 * k
        x1, x2 = xt[i], xt[i + 1]
        xt[i] = e * x1 + sig * l11 * n1
        xt[i + 1] = e * (a * x1 + x2) + sig * (l21 * n1 + l22 * n2)
        out[1 + k] = s3 * xt[i] + (1.0 - s3) * xt[i + 1]
