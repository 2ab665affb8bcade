"""Multisine excitation of the 9 rotor inputs and extraction of the 0th-harmonic transfer functions.

(Written here because ``rotor_db.frf`` was not yet available on the ``rotordb`` branch when the build
tool was written; the maths is generic: a periodic multisine on a frequency grid, DFT projection.)

Design (docs/identification.md, excitation and data-quality gates): the analysis window holds ``M`` whole
rotor revolutions, so the base frequency is ``w_f = Omega / M`` and every excitation line is a harmonic
``k w_f`` of it; the window therefore holds whole periods of every line AND of the rotor revolution (no
leakage; the periodic trim response f0(psi) and its N_b/rev harmonics fall on multiples of ``M`` and are
removed exactly). Each input gets its own lines (nominally log-spaced from ``f_min`` to ``f_max``; a line
taken by another input is moved to the nearest free harmonic), so one run excites all 9 inputs without
them aliasing each other; Schroeder phases keep the crest factor low. The response of an LTP rotor to a
line at w appears at w and at w +- k N_b Omega; the ROM's H(i w) is the component at w (the 0th harmonic
transfer function); with ``f_max < N_b Omega / 2`` the sidebands fall outside the band.

Linearity checks: (1) two (or more) amplitudes: ``|H_a - H_b|`` relative to the peak of the pair;
(2) a coherence-like measure per output: in-band power at the excited lines over all in-band power
after removing the periodic trim response (nonlinear distortion and residual transients show up on the
non-excited lines).

Amplitude pairs (:func:`amplitude_estimates`, :func:`zero_amplitude_limit`): a run at ``+a`` and one at
``-a`` give the odd part of the response, ``(y(+a) - y(-a)) / 2``, free of every even-order term (and of
whatever does not scale with the excitation); what is left besides the linear response is odd-order,
mostly the cubic intermodulation of the inputs excited together, ``H_a = H + c a^2 + O(a^4)``: on a weak
cross pair it can be as large as the pair itself (the Bo-105 at 73 kn, mu 0.17, mu_z -0.0225: M/r below
5 rad/s 50 at 0.8 rad/s with all 9 inputs excited against 117 with r alone). Two pairs ``+-a1``,
``+-a2`` remove the cubic term: ``H = (a1^2 H_a2 - a2^2 H_a1) / (a1^2 - a2^2)`` (Richardson's
extrapolation to zero amplitude).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["MultisineDesign", "design_multisine", "nominal_lines", "input_signals", "project", "frf_from_run",
           "linearity_metrics", "amplitude_estimates", "zero_amplitude_limit"]


class MultisineDesign(NamedTuple):
    """``k`` (n_in, n_lines) harmonic indices of the lines of each input, ``omega`` (n_in, n_lines)
    [rad/s] = k w_f, ``phase`` (n_in, n_lines) [rad], ``amp`` (n_in,) amplitude per line (SI),
    ``w_f`` base frequency [rad/s], ``period`` [s] = 2 pi / w_f, ``revs`` = M, ``steps_per_rev``."""

    k: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    amp: np.ndarray
    w_f: float
    period: float
    revs: int
    steps_per_rev: int


def nominal_lines(f_min: float, f_max: float, n: int, f_knee: float | None = None,
                  n_below_knee: int = 0) -> np.ndarray:
    """Nominal line frequencies [rad/s]: ``n`` log-spaced from ``f_min`` to ``f_max``, or, with a knee,
    ``n_below_knee`` log-spaced from ``f_min`` up to (not including) ``f_knee`` and the rest evenly spaced
    from ``f_knee`` to ``f_max`` (the lightly damped lag modes above the knee need an even, dense grid:
    a log grid leaves a resonance between two lines unresolved)."""
    if f_knee is None:
        return np.geomspace(f_min, f_max, n) if n > 1 else np.array([f_min])
    if not (f_min < f_knee < f_max and 0 <= n_below_knee < n - 1):
        raise ValueError(
            f"excitation: need f_min < f_knee < f_max and 0 <= lines below the knee < lines_per_input - 1, "
            f"got f_min {f_min}, f_knee {f_knee}, f_max {f_max}, {n_below_knee} of {n} lines"
        )
    lo = np.geomspace(f_min, f_knee, n_below_knee + 1)[:-1] if n_below_knee else np.zeros(0)
    return np.concatenate([lo, np.linspace(f_knee, f_max, n - n_below_knee)])


def design_multisine(omega_rotor: float, steps_per_rev: int, revs: int, f_min: float, f_max: float,
                     lines_per_input: int, amplitudes, seed: int = 0, odd: bool = False,
                     f_knee: float | None = None, n_below_knee: int = 0) -> MultisineDesign:
    """Lines and phases of the multisine (see the module docstring). Raises ``ValueError`` if the band
    does not hold enough free harmonics or reaches N_b/rev territory.

    ``odd``: use odd harmonics of w_f only, so that every even-order intermodulation product
    (k_i +- k_j even) falls on a non-excited line and cannot bias an FRF (a quadratic nonlinearity
    otherwise shows up as a response at another input's line that scales with the amplitude squared).
    ``f_knee``, ``n_below_knee``: log-then-even line spacing (:func:`nominal_lines`)."""
    amp = np.asarray(amplitudes, dtype=np.float64)
    n_in = amp.size
    w_f = omega_rotor / revs
    k_max = int(math.floor(f_max / w_f + 1e-9))
    k_min = max(1, int(math.ceil(f_min / w_f - 1e-9)))
    free = [k for k in range(k_min, k_max + 1) if k % revs != 0 and (not odd or k % 2 == 1)]
    need = n_in * lines_per_input
    if len(free) < need:
        raise ValueError(
            f"excitation: {need} lines ({n_in} inputs x {lines_per_input}) need as many free harmonics of "
            f"w_f = Omega/revs_per_period = {w_f:.4g} rad/s between f_min = {f_min:g} and f_max = {f_max:g} "
            f"rad/s, only {len(free)} exist: raise revs_per_period or lower lines_per_input"
        )
    nominal = nominal_lines(f_min, f_max, lines_per_input, f_knee, n_below_knee)
    taken: set[int] = set()
    k = np.zeros((n_in, lines_per_input), dtype=np.int64)
    lo_free, hi_free = free[0], free[-1]
    for i, f in enumerate(nominal):
        for j in range(n_in):
            k0 = int(round(f / w_f))
            # nearest free harmonic, searching upward first (keeps the lowest lines near f_min)
            for d in range(0, k_max + 1):
                cands = (k0 + d, k0 - d) if d else (k0,)
                ok = (c for c in cands if lo_free <= c <= hi_free and c % revs and c not in taken
                      and (not odd or c % 2 == 1))
                hit = next(ok, None)
                if hit is not None:
                    break
            else:  # pragma: no cover - guarded by the count check above
                raise ValueError("excitation: ran out of free harmonics")
            taken.add(hit)
            k[j, i] = hit
    k.sort(axis=1)
    n = lines_per_input
    rng = np.random.default_rng(seed)
    idx = np.arange(1, n + 1)
    phase = np.empty((n_in, n))
    for j in range(n_in):
        # Schroeder phases plus a per-input random offset (the inputs are not in phase with each other)
        phase[j] = -math.pi * idx * (idx - 1) / n + rng.uniform(0.0, 2.0 * math.pi)
    return MultisineDesign(k=k, omega=k * w_f, phase=phase, amp=amp, w_f=w_f, period=2 * math.pi / w_f,
                           revs=int(revs), steps_per_rev=int(steps_per_rev))


def input_signals(des: MultisineDesign, t: np.ndarray, scale: float = 1.0):
    """Perturbations of the inputs at times ``t`` (n,): ``(x, xd)`` each (n, n_in), with
    ``x_j(t) = scale amp_j sum_i cos(omega_ji t + phase_ji)`` and its exact time derivative."""
    t = np.asarray(t, dtype=np.float64)
    arg = des.omega[None, :, :] * t[:, None, None] + des.phase[None, :, :]
    a = scale * des.amp[None, :, None]
    x = (a * np.cos(arg)).sum(axis=2)
    xd = (-a * des.omega[None, :, :] * np.sin(arg)).sum(axis=2)
    return x, xd


def project(y: np.ndarray, t: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Complex amplitudes Y (n_out, *omega.shape) of samples ``y`` (n, n_out) at times ``t`` (n,)
    uniformly covering whole periods: ``y(t) ~ Re(Y e^{i omega t})`` (Fourier projection)."""
    n = t.shape[0]
    w = np.asarray(omega).ravel()
    E = np.exp(-1j * np.outer(t, w))  # (n, n_w)
    Y = (2.0 / n) * (np.asarray(y).T @ E)  # (n_out, n_w)
    return Y.reshape((y.shape[1],) + np.asarray(omega).shape)


def frf_from_run(des: MultisineDesign, t: np.ndarray, y: np.ndarray, scale: float = 1.0,
                 f_band: float | None = None):
    """0th-harmonic FRFs from one analysis window: ``t`` (n,) times of the samples measured from the
    start of the excitation, ``y`` (n, n_out) outputs with the periodic trim response removed.

    Returns ``(H, coherence)``: ``H`` (n_out, n_in, n_lines) complex = Y(omega_ji) / X_j(omega_ji), and
    per output the fraction of in-band power (1 .. f_band) that sits on the excited lines."""
    n_in, n_l = des.k.shape
    Y = project(y, t, des.omega)  # (n_out, n_in, n_l)
    X = scale * des.amp[:, None] * np.exp(1j * des.phase)  # (n_in, n_l)
    H = Y / X[None, :, :]
    f_band = float(des.omega.max()) if f_band is None else f_band
    k_all = np.arange(1, int(f_band / des.w_f) + 1)
    k_all = k_all[k_all % des.revs != 0]
    Yall = project(y, t, k_all * des.w_f)  # (n_out, n_k)
    p_all = (np.abs(Yall) ** 2).sum(axis=1)
    p_ex = (np.abs(Y) ** 2).reshape(Y.shape[0], -1).sum(axis=1)
    coh = np.where(p_all > 0, p_ex / np.maximum(p_all, 1e-300), 1.0)
    return H, coh


def amplitude_estimates(Y: dict, ratios) -> list:
    """The response per amplitude from the runs ``Y`` {ratio: (n, n_out) outputs, trim response removed}
    at the amplitude ``ratios`` (the config's order; the first positive): ``[(b, y_b), ...]`` with ``y_b``
    the response to use with scale ``b``, one entry per amplitude, in the order of ``ratios``.

    A ratio ``b > 0`` whose negative ``-b`` was also run gives the odd part ``(y(b) - y(-b)) / 2`` (the
    entry of ``-b`` is dropped). Any other ratio gives ``y(b) - n`` with ``n = (y(a) + y(-a)) / 2`` of the
    first ratio ``a`` when ``-a`` was run (what does not scale with the excitation, and a's even-order
    part), else ``y(b)`` itself (module docstring)."""
    ratios = [float(r) for r in ratios]
    a = ratios[0]
    n_det = 0.5 * (Y[a] + Y[-a]) if -a in Y else None
    out = []
    for b in ratios:
        if b < 0.0 and -b in Y:
            continue  # the partner of a pair
        if b > 0.0 and -b in Y:
            out.append((b, 0.5 * (Y[b] - Y[-b])))
        else:
            out.append((b, Y[b] - n_det if n_det is not None else Y[b]))
    return out


def zero_amplitude_limit(H_a1: np.ndarray, H_a2: np.ndarray, a1: float, a2: float) -> np.ndarray:
    """The linear response from two odd-part estimates at amplitudes ``a1 != a2`` (module docstring):
    ``(a1^2 H_a2 - a2^2 H_a1) / (a1^2 - a2^2)``, exact when ``H_a = H + c a^2`` (the cubic term)."""
    s1, s2 = float(a1) ** 2, float(a2) ** 2
    if s1 == s2:
        raise ValueError(f"zero_amplitude_limit: the two amplitudes must differ in size, got {a1} and {a2}")
    return (s1 * H_a2 - s2 * H_a1) / (s1 - s2)


def linearity_metrics(H_a: np.ndarray, H_b: np.ndarray, significant: np.ndarray | None = None) -> dict:
    """Two-amplitude check: ``rel`` (n_out, n_in, n_l) = |H_a - H_b| / max over the lines of |H_a| of
    that pair; the maximum and the fraction above 5% over the significant pairs."""
    peak = np.abs(H_a).max(axis=2, keepdims=True)
    rel = np.abs(H_a - H_b) / np.maximum(peak, 1e-300)
    if significant is None:
        significant = np.ones(H_a.shape[:2], dtype=bool)
    r = rel[significant]
    return {"rel": rel, "max": float(r.max()) if r.size else 0.0,
            "frac_above_5pct": float(np.mean(r > 0.05)) if r.size else 0.0}


def significant_pairs(H: np.ndarray, db_below: float = 30.0) -> np.ndarray:
    """(n_out, n_in) mask: pairs whose peak |H| in normalised units is within ``db_below`` dB of the
    largest pair of its output row (docs/identification.md), with inputs normalised by their amplitude
    scale -- callers pass H already scaled by the input amplitudes."""
    peak = np.abs(H).max(axis=2)
    row = peak.max(axis=1, keepdims=True)
    return peak >= row * 10 ** (-db_below / 20.0)
