"""A synthetic parametric system with known smooth poles and residues (tests and benchmarks).

The truth is written in pole-residue form directly (not through rotor_db.model), with smooth but not
polynomial parameter dependence, so a b-spline fit has to approximate it::

    H_ij(s; p) = A0_ij(p) + A1_ij(p) s + A2_ij(p) s^2 + sum_k [ R_kij(p)/(s - l_k(p)) (+ conj for pairs) ]

Two parameters (``mu`` in [0, 0.4], ``alpha`` in [-0.1, 0.1] rad): one real pole and two lightly damped
pairs common to all inputs, modal (rank-one) residues R_k = c_k(p) b_k(p)^T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotor_db.fit import FRFData

__all__ = ["SyntheticSystem"]


@dataclass
class SyntheticSystem:
    n_inputs: int = 9
    n_outputs: int = 6
    seed: int = 1
    envelope: tuple = ((0.0, 0.4), (-0.1, 0.1))
    extra_mode: float = 0.0  # residue scale of an unmodelled pair above the band (0: none)

    def __post_init__(self):
        rng = np.random.default_rng(self.seed)
        no, ni = self.n_outputs, self.n_inputs
        self._c = rng.normal(size=(3, no)) + 1j * rng.normal(size=(3, no)) * np.array([0, 1, 1])[:, None]
        self._b = rng.normal(size=(3, ni))
        self._dc = rng.normal(size=(3, no))
        self._db = rng.normal(size=(3, ni))
        self._a0 = rng.normal(size=(2, no, ni))
        self._a1 = 0.02 * rng.normal(size=(2, no, ni))
        self._a2 = 2e-4 * rng.normal(size=(no, ni))
        self._x0 = rng.normal(size=(2, ni))
        self._f0 = rng.normal(size=(2, no))

    # normalised coordinates u, v in [-1, 1]
    def _uv(self, P):
        P = np.atleast_2d(np.asarray(P, dtype=float))
        (a0, a1), (b0, b1) = self.envelope
        return (2 * P[:, 0] - a0 - a1) / (a1 - a0), (2 * P[:, 1] - b0 - b1) / (b1 - b0)

    def poles(self, P) -> np.ndarray:
        """(n_pts, 3): real pole, pair 1, pair 2 (upper members)."""
        u, v = self._uv(P)
        lr = -2.0 * np.exp(0.25 * u - 0.15 * v)
        l1 = -0.9 * (1 + 0.15 * np.sin(0.6 * u) + 0.1 * v) + 1j * 4.0 * (1 + 0.1 * u + 0.05 * np.sin(0.6 * v))
        l2 = -2.0 * np.exp(0.1 * u * v + 0.1 * u) + 1j * 14.0 * (1 + 0.08 * np.sin(0.6 * u) + 0.04 * v)
        return np.stack([lr + 0j, l1, l2], axis=1)

    def residues(self, P) -> np.ndarray:
        """(n_pts, 3, n_out, n_in) complex residues (modal, rank one per pole)."""
        u, v = self._uv(P)
        c = (
            self._c[None] * (1 + 0.2 * np.sin(0.6 * u))[:, None, None]
            + self._dc[None] * (0.15 * np.sin(0.6 * v))[:, None, None]
        )
        b = (
            self._b[None] * (1 + 0.1 * u * v)[:, None, None]
            + self._db[None] * (0.1 * np.cos(0.6 * u))[:, None, None]
        )
        scale = np.abs(self.poles(P))[:, :, None, None]
        return 0.5 * scale * c[:, :, :, None] * b[:, :, None, :]

    def frequency_response(self, P, omega) -> np.ndarray:
        u, v = self._uv(P)
        s = 1j * np.asarray(omega, dtype=float)
        lam = self.poles(P)
        R = self.residues(P)
        A0 = self._a0[0][None] + self._a0[1][None] * (0.3 * np.sin(0.6 * u + 0.3 * v))[:, None, None]
        A1 = self._a1[0][None] * (1 + 0.2 * u)[:, None, None] + self._a1[1][None] * (0.2 * v)[:, None, None]
        A2 = self._a2[None] * (1 + 0.1 * np.sin(0.6 * v))[:, None, None]
        H = A0[..., None] + A1[..., None] * s + A2[..., None] * s**2
        H = H + R[:, 0, :, :, None] / (s - lam[:, 0, None, None, None])
        for k in (1, 2):
            lk = lam[:, k, None, None, None]
            H = H + R[:, k, :, :, None] / (s - lk) + np.conj(R[:, k, :, :, None]) / (s - np.conj(lk))
        if self.extra_mode:
            le = (-6.0 * (1 + 0.2 * u) + 1j * 60.0 * (1 + 0.15 * u - 0.1 * v))[:, None, None, None]
            Re = (
                self.extra_mode
                * 30.0
                * (self._c[1][:, None] * self._b[2][None, :])[None, :, :, None]
                * (1 + 0.3 * v)[:, None, None, None]
            )
            H = H + Re / (s - le) + np.conj(Re) / (s - np.conj(le))
        return H

    def trim(self, P):
        u, v = self._uv(P)
        x0 = self._x0[0][None] + self._x0[1][None] * (0.5 * u + 0.2 * v**2)[:, None]
        f0 = self._f0[0][None] * (1 + 0.3 * u)[:, None] + self._f0[1][None] * np.sin(0.6 * v)[:, None]
        return x0, f0

    def grid(self, n0=5, n1=5) -> np.ndarray:
        (a0, a1), (b0, b1) = self.envelope
        g0, g1 = np.linspace(a0, a1, n0), np.linspace(b0, b1, n1)
        return np.array([(x, y) for x in g0 for y in g1])

    def data(self, points=None, omega=None) -> FRFData:
        P = self.grid() if points is None else np.atleast_2d(points)
        w = np.geomspace(0.5, 40.0, 20) if omega is None else np.asarray(omega, dtype=float)
        x0, f0 = self.trim(P)
        return FRFData(
            points=P,
            omega=w,
            H=self.frequency_response(P, w),
            x0=x0,
            f0=f0,
            param_names=("mu", "alpha"),
            param_units=("-", "rad"),
            input_names=tuple(f"u{j}" for j in range(self.n_inputs)),
            input_units=("-",) * self.n_inputs,
            output_names=tuple(f"y{i}" for i in range(self.n_outputs)),
            output_units=("-",) * self.n_outputs,
        )
