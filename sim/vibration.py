"""N/rev vibratory hub loads and blade-root fatigue measures from a periodic solution of the full rotor.

From one revolution of the periodic steady state (``sim.rotor.aeroelastic.trim.periodic_state``, equally
spaced azimuth samples):

- the N_b/rev harmonic amplitudes of the six fixed-frame hub loads (X, Y, Z [N], L, M, N [N m], shaft
  axes; the hub loads summed from the blade root loads: Bhat & Ganguli, Eq. 12), dimensional and
  non-dimensional: forces / (m0 Omega^2 R^2), moments / (m0 Omega^2 R^3), m0 the blade mass per length
  (the convention of Ganguli et al.'s response-surface study of the uniform Bo-105 blade);
- the vibration index ``J = |F_Nb| + |M_Nb|``: the sum of the Euclidean norms of the non-dimensional
  N_b/rev force and moment amplitude vectors;
- the blade-root fatigue measures ``J_1p``, ``J_2p``: the same sum of norms for the 1/rev and 2/rev
  harmonics of the root loads of one blade in its rotating frame (radial, lead, up forces; the moments
  about those axes), non-dimensional likewise.

A harmonic amplitude is that of ``a cos(k psi) + b sin(k psi)``: ``sqrt(a^2 + b^2)``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = [
    "VibrationMeasures",
    "harmonic_amplitudes",
    "vibration_measures",
    "reference_mass_per_length",
    "HUB_KEYS",
]

HUB_KEYS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


class VibrationMeasures(NamedTuple):
    """Vibration and fatigue measures of one periodic solution (module docstring).

    ``hub_nbrev`` (6,) dimensional N_b/rev amplitudes [N, N m]; ``hub_nbrev_nd`` (6,) non-dimensional;
    ``J``; ``root_1p``, ``root_2p`` (the fatigue measures J_1p, J_2p); ``root_1p_nd``, ``root_2p_nd`` (6,)
    the non-dimensional root-load harmonics of blade 1; ``force_scale`` [N] = m0 Omega^2 R^2 and
    ``moment_scale`` [N m] = m0 Omega^2 R^3."""

    hub_nbrev: np.ndarray
    hub_nbrev_nd: np.ndarray
    J: float
    root_1p: float
    root_2p: float
    root_1p_nd: np.ndarray
    root_2p_nd: np.ndarray
    force_scale: float
    moment_scale: float


def harmonic_amplitudes(x: np.ndarray, k: int) -> np.ndarray:
    """Amplitude of the k-th harmonic (per revolution) of samples ``x`` (n, ...) equally spaced over one
    revolution (k >= 1, below the Nyquist harmonic n/2)."""
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    if not 1 <= k < n / 2:
        raise ValueError(f"harmonic {k}: need 1 <= k < {n / 2:g} (samples per revolution / 2)")
    X = np.fft.rfft(x, axis=0)
    return 2.0 * np.abs(X[k]) / n


def reference_mass_per_length(cfg) -> float:
    """m0 [kg/m]: the blade's mass per length averaged over its span (the uniform blade's value)."""
    from sim.rotor.aeroelastic.structure import properties_at, structure_from_config

    s = structure_from_config(cfg)
    r = np.linspace(s.clamp, s.radius, 401)
    m = properties_at(s, r).mass
    return float(np.trapezoid(m, r) / (r[-1] - r[0]))


def vibration_measures(rev, nb: int, omega: float, radius: float, m0: float) -> VibrationMeasures:
    """The measures (module docstring) of one revolution ``rev`` (a ``RunResult`` with ``hub`` (n, 6) and
    ``root`` (n, nb, 6), equally spaced in azimuth) of an ``nb``-bladed rotor at ``omega`` [rad/s] with
    radius [m] and the reference mass per length ``m0`` [kg/m]."""
    for name, v in (("omega", omega), ("radius", radius), ("m0", m0)):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"vibration_measures: {name} must be finite and positive, got {v!r}")
    fs = m0 * omega**2 * radius**2
    ms = fs * radius
    scale = np.array([fs, fs, fs, ms, ms, ms])
    hub = harmonic_amplitudes(rev.hub, nb)
    hub_nd = hub / scale
    r1 = harmonic_amplitudes(rev.root[:, 0, :], 1) / scale
    r2 = harmonic_amplitudes(rev.root[:, 0, :], 2) / scale

    def j(v):
        return float(np.linalg.norm(v[:3]) + np.linalg.norm(v[3:]))

    return VibrationMeasures(hub, hub_nd, j(hub_nd), j(r1), j(r2), r1, r2, float(fs), float(ms))
