"""Fit-quality metrics: CIFER cost, relative and maximum error, pole-locus smoothness.

CIFER cost (Tischler & Remple 2012, Eq. 12.23; docs/identification.md) per input-output pair::

    J = 20/n_w * sum_w W_gamma [ W_g (|Hc|_dB - |H|_dB)^2 + W_p (angle(Hc) - angle(H))_deg^2 ]

with W_g = 1, W_p = 0.01745 and W_gamma = [1.58 (1 - exp(-gamma^2))]^2 (W_gamma = 1 for noise-free data,
the default here). Guidelines: J <= 100 acceptable, <= 50 indistinguishable on a Bode plot.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cifer_cost", "coherence_weight", "relative_error", "max_error", "pole_locus_smoothness",
           "amplitude_coherence", "cifer_cost_gated", "GAMMA2_MIN"]

GAMMA2_MIN = 0.8
"""Frequency points with linearity coherence below this are left out of the gated cost (tighter than
CIFER's 0.6 for measured data because the data are simulated; docs/identification.md)."""

W_G = 1.0
W_P = 0.01745


def coherence_weight(gamma2):
    """CIFER's coherence weight W_gamma = [1.58 (1 - exp(-gamma^2))]^2."""
    return (1.58 * (1.0 - np.exp(-np.asarray(gamma2, dtype=np.float64)))) ** 2


def cifer_cost(H_fit, H_ref, weight=None, axis=-1) -> np.ndarray:
    """CIFER cost J over the frequency ``axis`` (all other axes kept). ``weight`` = W_gamma (default 1).

    Magnitudes in dB, phases in degrees; the phase difference is wrapped to [-180, 180).
    """
    e = _point_cost(H_fit, H_ref)
    w = 1.0 if weight is None else np.asarray(weight, dtype=np.float64)
    return 20.0 / e.shape[axis] * np.sum(w * e, axis=axis)


def _point_cost(H_fit, H_ref) -> np.ndarray:
    """W_g (|Hc|_dB - |H|_dB)^2 + W_p (angle difference, deg, wrapped)^2 at every point."""
    Hf = np.asarray(H_fit, dtype=np.complex128)
    Hr = np.asarray(H_ref, dtype=np.complex128)
    tiny = 1e-300
    dmag = 20.0 * np.log10((np.abs(Hf) + tiny) / (np.abs(Hr) + tiny))
    dph = np.degrees(np.angle(Hf * np.conj(Hr)))  # wrapped difference
    return W_G * dmag**2 + W_P * dph**2


def amplitude_coherence(H_a, H_b, a: float, b: float) -> np.ndarray:
    """Linearity coherence of a response measured at two excitation amplitudes ``a`` and ``b`` (same
    input shape, scaled), from the frequency responses ``H_a``, ``H_b`` (any shape, same):

        gamma^2 = |a^2 H_a + b^2 H_b|^2 / ((a^2 + b^2) (a^2 |H_a|^2 + b^2 |H_b|^2))

    the ordinary coherence |S_xy|^2 / (S_xx S_yy) over the two records (x_k = k u, y_k = k H_k u), so
    the fraction of the output power explained by one linear response at that line
    (a "linearity coherence" for noise-free simulated data, docs/identification.md). 1 when the two
    agree, lower as the response stops scaling with the input (e.g. 0.36 for H_b = -H_a at b = a / 2).
    Lines where both are exactly zero count as coherent."""
    Ha = np.asarray(H_a, dtype=np.complex128)
    Hb = np.asarray(H_b, dtype=np.complex128)
    a2, b2 = float(a) ** 2, float(b) ** 2
    num = np.abs(a2 * Ha + b2 * Hb) ** 2
    den = (a2 + b2) * (a2 * np.abs(Ha) ** 2 + b2 * np.abs(Hb) ** 2)
    return np.where(den > 0.0, num / np.where(den > 0.0, den, 1.0), 1.0)


def cifer_cost_gated(H_fit, H_ref, gamma2, gamma2_min: float = GAMMA2_MIN) -> tuple[np.ndarray, np.ndarray]:
    """CIFER cost over the last (frequency) axis as Tischler & Remple define it for measured data: each
    point weighted by W_gamma(gamma^2) and only the points with ``gamma2 >= gamma2_min`` taken (n_w is
    their number). Returns ``(J, n_used)``; J is NaN where no point of a pair passes."""
    e = _point_cost(H_fit, H_ref)
    g2 = np.broadcast_to(np.asarray(gamma2, dtype=np.float64), e.shape)
    use = g2 >= gamma2_min
    term = np.where(use, coherence_weight(g2) * e, 0.0)
    n = use.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        J = np.where(n > 0, 20.0 * term.sum(axis=-1) / n, np.nan)
    return J, n


def relative_error(H_fit, H_ref, axis=-1) -> np.ndarray:
    """||H_fit - H_ref||_2 / ||H_ref||_2 over ``axis`` (the Maraniello–Palacios metric with abs)."""
    num = np.sqrt(np.sum(np.abs(np.asarray(H_fit) - np.asarray(H_ref)) ** 2, axis=axis))
    den = np.sqrt(np.sum(np.abs(np.asarray(H_ref)) ** 2, axis=axis))
    return num / np.where(den > 0.0, den, 1.0)


def max_error(H_fit, H_ref, axis=-1) -> np.ndarray:
    """max |H_fit - H_ref| / max |H_ref| over ``axis``."""
    num = np.max(np.abs(np.asarray(H_fit) - np.asarray(H_ref)), axis=axis)
    den = np.max(np.abs(np.asarray(H_ref)), axis=axis)
    return num / np.where(den > 0.0, den, 1.0)


def pole_locus_smoothness(poles_grid) -> dict:
    """Smoothness of pole loci on a regular 2-D grid: poles_grid (n0, n1, n_poles) complex.

    Reports the largest first and second differences along each grid direction, relative to the pole
    magnitude. A jump (a pole swapping identity) shows as a first difference far above its neighbours.
    """
    P = np.asarray(poles_grid)
    scale = np.maximum(np.abs(P), 1e-12)
    out = {}
    for ax in range(P.ndim - 1):
        d1 = np.abs(np.diff(P, n=1, axis=ax))
        d2 = np.abs(np.diff(P, n=2, axis=ax)) if P.shape[ax] > 2 else np.zeros(1)
        sl = [slice(None)] * P.ndim
        sl[ax] = slice(0, d1.shape[ax])
        out[f"max_rel_d1_axis{ax}"] = float(np.max(d1 / scale[tuple(sl)]))
        if P.shape[ax] > 2:
            sl[ax] = slice(0, d2.shape[ax])
            out[f"max_rel_d2_axis{ax}"] = float(np.max(d2 / scale[tuple(sl)]))
    return out
