"""Frequency responses from time histories: multisine design, Fourier projection, linearity checks.

Design (Pintelon & Schoukens, *System Identification: a Frequency Domain Approach*, ch. 2 and 5):

* The analysis window has length T; every excited frequency is a line k/T (Hz), so one window holds a
  whole number of periods of every line and the DFT over whole windows has no leakage.
* **Each input has its own lines** (no two inputs share one): the lines of input j are the harmonics
  with ``k mod n_in == j``, the one nearest each target frequency, so all inputs are excited at once
  and their responses are separated exactly by the DFT (no aliasing between inputs).
* A given fundamental (e.g. the rotor period 2 pi/Omega) is respected by making T a whole multiple of
  it; the lines that are harmonics of the fundamental are then skipped (the periodic response of the
  trimmed rotor lives there).
* Schroeder phases ``phi_k = -pi k (k - 1) / K`` keep the crest factor low; the peak of each input over a
  window is scaled to its amplitude.
* Transients are removed by discarding leading windows; the remaining whole windows are projected
  (DFT at the excited lines) and averaged; the window-to-window spread reports residual transients.
* Linearity: the energy at the excited lines versus the energy at all other lines per output channel
  (a coherence-like ratio: 1 for a linear, settled response), and the agreement of H taken at two
  amplitudes (:func:`linearity_check`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "MultisineDesign",
    "window_length",
    "design_multisine",
    "extract_frf",
    "linearity_check",
    "schroeder_phases",
    "crest_factor",
]


@dataclass(frozen=True)
class MultisineDesign:
    """``T`` window [s], ``dt`` sample time [s], ``lines (n_in, n_lines)`` harmonic indices of 1/T,
    ``phases (n_in, n_lines)`` [rad], ``amplitude (n_in,)`` peak per input (input units)."""

    T: float
    dt: float
    lines: np.ndarray
    phases: np.ndarray
    amplitude: np.ndarray
    scale: np.ndarray  # (n_in,) per-line amplitude giving the requested peak

    @property
    def n_samples(self) -> int:
        return int(round(self.T / self.dt))

    @property
    def omega(self) -> np.ndarray:
        """Excited angular frequencies (n_in, n_lines) [rad/s]."""
        return 2.0 * np.pi * self.lines / self.T

    def signal(self, t) -> np.ndarray:
        """Input signals (n_in, len(t)) at times t [s]."""
        t = np.asarray(t, dtype=np.float64)
        arg = self.omega[:, :, None] * t[None, None, :] + self.phases[:, :, None]
        return self.scale[:, None] * np.sum(np.cos(arg), axis=1)


def schroeder_phases(n_lines: int) -> np.ndarray:
    """Schroeder's low-crest-factor phases for a flat-spectrum multisine (Schroeder 1970)."""
    k = np.arange(1, n_lines + 1)
    return -np.pi * k * (k - 1) / n_lines


def crest_factor(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x)) / np.sqrt(np.mean(x**2)))


def window_length(omega_min, n_inputs, rel_tol=0.05, fundamental_period=None, dt=None) -> float:
    """Shortest window T [s] such that every input gets a line within ``rel_tol`` of ``omega_min``
    [rad/s] (lines of one input are n_inputs/T apart), rounded up to a whole multiple of
    ``fundamental_period`` if given, and to a whole number of samples of ``dt`` if given."""
    if omega_min <= 0:
        raise ValueError(f"window_length: omega_min must be > 0 rad/s, got {omega_min}")
    f_min = omega_min / (2 * np.pi)
    T = n_inputs / (2.0 * rel_tol * f_min)
    if fundamental_period is not None:
        if fundamental_period <= 0:
            raise ValueError(f"window_length: fundamental_period must be > 0 s, got {fundamental_period}")
        T = np.ceil(T / fundamental_period - 1e-9) * fundamental_period
    if dt is not None:
        T = np.ceil(T / dt - 1e-9) * dt
    return float(T)


def design_multisine(
    n_inputs, omega_targets, T, dt, amplitude=1.0, fundamental_period=None
) -> MultisineDesign:
    """Multisine with each input on its own lines near each target [rad/s] (see the module docstring).

    ``T`` must be a whole number of samples ``dt`` (and of ``fundamental_period`` if given); the highest
    line must stay below the Nyquist frequency. Raises ValueError naming the offending quantity.
    """
    w = np.sort(np.asarray(omega_targets, dtype=float).ravel())
    if w.size == 0 or np.any(w <= 0):
        raise ValueError("design_multisine: omega_targets must be a non-empty list of positive rad/s")
    N = int(round(T / dt))
    if N < 2 or abs(N * dt - T) > 1e-9 * T:
        raise ValueError(f"design_multisine: T = {T} s is not a whole number of samples dt = {dt} s")
    per = None
    if fundamental_period is not None:
        per = T / fundamental_period
        if abs(per - round(per)) > 1e-9 * per:
            raise ValueError(
                f"design_multisine: T = {T} s is not a whole multiple of the fundamental period "
                f"{fundamental_period} s"
            )
        per = int(round(per))
    lines = np.zeros((n_inputs, w.size), dtype=np.int64)
    for j in range(n_inputs):
        used = set()
        for i, wt in enumerate(w):
            k0 = wt * T / (2 * np.pi)
            # nearest index with k mod n_in == j (and not a harmonic of the fundamental, not used)
            base = int(np.floor((k0 - j) / n_inputs))
            cands = [j + n_inputs * (base + d) for d in range(-3, 5)]
            cands = [k for k in cands if k > 0 and k not in used and (per is None or k % per != 0)]
            if not cands:
                raise ValueError(f"design_multisine: no free line for input {j} near {wt} rad/s; lengthen T")
            k = min(cands, key=lambda k: abs(k - k0))
            if abs(k - k0) / k0 > 0.5:
                raise ValueError(
                    f"design_multisine: input {j}: nearest free line to {wt:.4g} rad/s is "
                    f"{2 * np.pi * k / T:.4g} rad/s; lengthen T (T = {T} s)"
                )
            used.add(k)
            lines[j, i] = k
    if lines.max() >= N // 2:
        raise ValueError(
            f"design_multisine: highest line {2 * np.pi * lines.max() / T:.4g} rad/s is not below the "
            f"Nyquist frequency {np.pi / dt:.4g} rad/s; reduce dt"
        )
    phases = np.tile(schroeder_phases(w.size), (n_inputs, 1))
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), (n_inputs,)).copy()
    d0 = MultisineDesign(
        T=float(T), dt=float(dt), lines=lines, phases=phases, amplitude=amp, scale=np.ones(n_inputs)
    )
    u = d0.signal(np.arange(N) * dt)
    scale = amp / np.max(np.abs(u), axis=1)
    return MultisineDesign(T=float(T), dt=float(dt), lines=lines, phases=phases, amplitude=amp, scale=scale)


def extract_frf(design: MultisineDesign, u, y, n_discard: int = 1) -> tuple[np.ndarray, dict]:
    """H (n_out, n_in, n_lines) at ``design.omega`` from sampled inputs ``u (n_in, n_t)`` and outputs
    ``y (n_out, n_t)`` starting at t = 0. The first ``n_discard`` windows are dropped (transient), the
    remaining whole windows are DFT'd and averaged.

    Diagnostics: ``excited_energy_fraction`` per output (energy at the excited lines / energy at all
    non-DC lines; 1 for a linear settled response), ``input_purity`` per input (energy on its own lines /
    all its non-DC energy), ``window_spread`` (max relative change of H between windows), ``n_windows``.
    """
    u = np.atleast_2d(np.asarray(u, dtype=float))
    y = np.atleast_2d(np.asarray(y, dtype=float))
    ni, nl = design.lines.shape
    N = design.n_samples
    if u.shape[0] != ni:
        raise ValueError(f"extract_frf: u has {u.shape[0]} rows, the design has {ni} inputs")
    if u.shape[1] != y.shape[1]:
        raise ValueError(f"extract_frf: u has {u.shape[1]} samples but y has {y.shape[1]}")
    for name, a in (("u", u), ("y", y)):
        if not np.all(np.isfinite(a)):
            raise ValueError(
                f"extract_frf: {name} has a non-finite value at index "
                f"{np.argwhere(~np.isfinite(a))[0].tolist()}"
            )
    n_win = u.shape[1] // N - n_discard
    if n_win < 1:
        raise ValueError(
            f"extract_frf: {u.shape[1]} samples hold {u.shape[1] // N} windows of {N}; need more than "
            f"n_discard = {n_discard}"
        )
    s0 = n_discard * N
    U = np.fft.rfft(u[:, s0 : s0 + n_win * N].reshape(ni, n_win, N), axis=2) * (2.0 / N)
    Y = np.fft.rfft(y[:, s0 : s0 + n_win * N].reshape(y.shape[0], n_win, N), axis=2) * (2.0 / N)
    Ul = np.take_along_axis(U, design.lines[:, None, :], axis=2)  # ni, n_win, nl
    Yl = Y[:, :, design.lines]  # no, n_win, ni, nl
    Hw = Yl / Ul.transpose(1, 0, 2)[None]  # no, n_win, ni, nl
    H = np.mean(Yl, axis=1) / np.mean(Ul, axis=1)[None]
    spread = (
        float(np.max(np.abs(Hw - H[:, None]) / np.maximum(np.abs(H[:, None]), 1e-300))) if n_win > 1 else 0.0
    )
    Pu = np.mean(np.abs(U[:, :, 1:]) ** 2, axis=1)
    Py = np.mean(np.abs(Y[:, :, 1:]) ** 2, axis=1)
    excited = np.zeros(Py.shape[1], bool)
    excited[design.lines.ravel() - 1] = True
    own = np.array([np.sum(Pu[j, design.lines[j] - 1]) for j in range(ni)])
    diag = {
        "excited_energy_fraction": np.sum(Py[:, excited], axis=1) / np.maximum(np.sum(Py, axis=1), 1e-300),
        "input_purity": own / np.maximum(np.sum(Pu, axis=1), 1e-300),
        "window_spread": spread,
        "n_windows": int(n_win),
    }
    return H, diag


def linearity_check(H_a, H_b, amplitude_a, amplitude_b) -> dict:
    """Agreement of H measured at two excitation amplitudes: per pair the max relative difference over
    the lines (``rel_diff (n_out, n_in)``) and its maximum. A linear system gives 0."""
    Ha, Hb = np.asarray(H_a), np.asarray(H_b)
    if Ha.shape != Hb.shape:
        raise ValueError(f"linearity_check: shapes differ {Ha.shape} vs {Hb.shape}")
    rel = np.max(np.abs(Ha - Hb), axis=-1) / np.maximum(np.max(np.abs(Hb), axis=-1), 1e-300)
    return {
        "rel_diff": rel,
        "max_rel_diff": float(np.max(rel)),
        "amplitudes": (float(amplitude_a), float(amplitude_b)),
    }
