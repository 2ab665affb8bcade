"""The parametric model form and its (slow, clear) NumPy evaluation.

Model (Gori et al. 2014, Eqs. 1 and 3)::

    f = f0(p) + A0(p) dx + A1(p) dx' + A2(p) dx'' + C(p) r,     r' = A(p) r + B dx,   dx = x - x0(p)
    H(s; p) = A2(p) s^2 + A1(p) s + A0(p) + C(p) (sI - A(p))^-1 B

Realisation (unique by construction):

* **Pole groups.** The inputs are partitioned into groups; every input of a group sees the same pole set
  (the physical modes are common to the inputs: the paper's single A). Each input gets its *own copy* of
  its group's poles as states, so ``B`` is block-diagonal by input and fixed — this is the column-wise
  realisation of vector fitting with a common pole set. It is non-minimal (n_states = sum over inputs of
  the group order) but unique: with B fixed, C holds the residues and nothing can be traded between B and
  C from one flight condition to the next, which is the non-uniqueness Gori et al. (Appendix A) blame for
  rough sequential databases. One group per input gives per-input pole sets.
* **Blocks.** A real pole is a 1x1 block ``sigma`` with ``b = 1``; a complex pair ``sigma +- i omega`` is
  the 2x2 block ``[[sigma, omega], [-omega, sigma]]`` with ``b = [2, 0]`` (as pyMOR's ``vf.py``). Then the
  block's transfer to the outputs is ``c1 phi1 + c2 phi2`` with ``phi1 = 1/(s-l) + 1/(s-conj l)``,
  ``phi2 = i (1/(s-l) - 1/(s-conj l))``, ``l = sigma + i omega``, and ``(c1, c2) = (Re, Im)`` of the
  residue: C is exactly the residue table.
* **Stability by construction.** ``sigma(p) = -exp(beta(p))`` with ``beta`` a tensor b-spline;
  ``omega(p)`` is a plain tensor b-spline (its sign is immaterial: the pair is the same).
* Which polynomial terms (A0, A1, A2) exist is an option (absent terms are stored as zeros).

Everything of shape ``(..., Q)`` holds tensor b-spline coefficients (Q = basis.n_total).
State order: input by input; within an input, its group's poles in order (real poles first, then the
complex pairs, two states each).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rotor_db.bspline import TensorBasis, clamp_points, tensor_design

__all__ = [
    "ModelStructure",
    "ModelCoefficients",
    "pole_basis",
    "pole_basis_derivs",
    "evaluate_matrices",
    "frequency_response",
    "pole_terms",
    "poles_at",
]

TERMS = ("A0", "A1", "A2")


@dataclass(frozen=True)
class ModelStructure:
    """Orders and layout of the model (no numbers, only integers).

    ``groups[g]``: the inputs (indices) whose states use pole group g; each input in exactly one group.
    ``orders[g] = (n_real, n_complex)``: real poles and complex pairs of group g.
    ``terms``: which of A0, A1, A2 are present.
    """

    n_inputs: int
    n_outputs: int
    groups: tuple[tuple[int, ...], ...]
    orders: tuple[tuple[int, int], ...]
    terms: tuple[bool, bool, bool] = (True, True, True)

    # derived layout (filled in __post_init__)
    input_group: np.ndarray = field(init=False, repr=False, compare=False)
    pole_offset: np.ndarray = field(init=False, repr=False, compare=False)
    state_offset: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.n_inputs <= 0 or self.n_outputs <= 0:
            raise ValueError(
                f"model structure: need >= 1 input and output, got {self.n_inputs}, {self.n_outputs}"
            )
        if len(self.groups) != len(self.orders) or not self.groups:
            raise ValueError(f"model structure: {len(self.groups)} pole groups but {len(self.orders)} orders")
        seen = np.full(self.n_inputs, -1, dtype=np.int64)
        for g, members in enumerate(self.groups):
            for j in members:
                if not 0 <= j < self.n_inputs:
                    raise ValueError(
                        f"model structure: group {g} names input {j}, only {self.n_inputs} exist"
                    )
                if seen[j] >= 0:
                    raise ValueError(f"model structure: input {j} is in groups {seen[j]} and {g}")
                seen[j] = g
        if np.any(seen < 0):
            raise ValueError(
                f"model structure: inputs {np.flatnonzero(seen < 0).tolist()} are in no pole group"
            )
        for g, (nr, nc) in enumerate(self.orders):
            if nr < 0 or nc < 0 or nr + nc == 0:
                raise ValueError(f"model structure: group {g} order (n_real={nr}, n_complex={nc}) is invalid")
        object.__setattr__(self, "input_group", seen)
        po = np.zeros(len(self.orders) + 1, dtype=np.int64)
        po[1:] = np.cumsum([nr + nc for nr, nc in self.orders])
        object.__setattr__(self, "pole_offset", po)
        so = np.zeros(self.n_inputs + 1, dtype=np.int64)
        so[1:] = np.cumsum([self.group_states(int(g)) for g in seen])
        object.__setattr__(self, "state_offset", so)

    @staticmethod
    def shared(n_inputs, n_outputs, n_real, n_complex, terms=(True, True, True)) -> ModelStructure:
        """One pole set common to all inputs (each input its own copy of the states)."""
        return ModelStructure(
            n_inputs,
            n_outputs,
            (tuple(range(n_inputs)),),
            ((n_real, n_complex),),
            tuple(bool(t) for t in terms),
        )

    def group_states(self, g: int) -> int:
        nr, nc = self.orders[g]
        return nr + 2 * nc

    @property
    def n_groups(self) -> int:
        return len(self.groups)

    @property
    def n_poles(self) -> int:
        return int(self.pole_offset[-1])

    @property
    def n_states(self) -> int:
        return int(self.state_offset[-1])

    def pole_is_complex(self) -> np.ndarray:
        out = np.zeros(self.n_poles, dtype=bool)
        for g, (nr, _nc) in enumerate(self.orders):
            out[self.pole_offset[g] + nr : self.pole_offset[g + 1]] = True
        return out

    def blocks(self) -> np.ndarray:
        """(n_blocks, 4) int64 rows ``(input, pole, first_state, is_complex)`` in state order."""
        rows = []
        cplx = self.pole_is_complex()
        for j in range(self.n_inputs):
            g = int(self.input_group[j])
            s = int(self.state_offset[j])
            for k in range(int(self.pole_offset[g]), int(self.pole_offset[g + 1])):
                rows.append((j, k, s, int(cplx[k])))
                s += 2 if cplx[k] else 1
        return np.array(rows, dtype=np.int64).reshape(-1, 4)

    def to_json(self) -> dict:
        return {
            "n_inputs": self.n_inputs,
            "n_outputs": self.n_outputs,
            "groups": [list(map(int, g)) for g in self.groups],
            "orders": [[int(a), int(b)] for a, b in self.orders],
            "terms": [bool(t) for t in self.terms],
        }

    @staticmethod
    def from_json(d: dict) -> ModelStructure:
        return ModelStructure(
            int(d["n_inputs"]),
            int(d["n_outputs"]),
            tuple(tuple(int(v) for v in g) for g in d["groups"]),
            tuple((int(a), int(b)) for a, b in d["orders"]),
            tuple(bool(t) for t in d["terms"]),
        )


RHO_IN0, N_RHO_IN = 3, 6
"""The inputs of the density correction's derivatives ``A0_rho`` are ``RHO_IN0 .. RHO_IN0 + N_RHO_IN - 1``:
the hub rates p, q, r and the blade pitches theta0, theta1s, theta1c (the velocities' dx is zero at the
scheduled condition)."""
DENSITY_RATIO_DEFAULT = 0.8
"""The second density of the correction, as a fraction of the build's, when a build config does not say
(``[density] ratio``): the correction is measured between it and the build density."""


@dataclass
class ModelCoefficients:
    """Tensor b-spline coefficients of every model quantity (last axis Q = basis.n_total).

    ``beta (n_poles, Q)``: sigma = -exp(beta(p)); ``omega (n_poles, Q)`` (rows of real poles are zero);
    ``C (n_out, n_states, Q)``; ``A0, A1, A2 (n_out, n_in, Q)`` (zero when the term is absent);
    ``f0 (n_out, Q)``, ``x0 (n_in, Q)``: trim reference outputs and inputs.

    The air-density correction (zero when not built; ``sim.core.rom_step``, item 7): the database holds
    the rotor at one density rho_db, and scaling its aerodynamic loads by rho / rho_db misses the change of
    the blades' Lock number (flapping, so the hub moments, are not proportional to the density at the same
    pitches). ``f0_rho (n_out, Q)`` [load / (kg/m^3)]: the part of d f0 / d rho at the trim pitches that
    the scaling misses; ``A0_rho (n_out, 6, Q)`` [load / (rad or rad/s) / (kg/m^3)]: the same for the
    steady derivatives with respect to the hub rates p, q, r and the blade pitches theta0, theta1s,
    theta1c (hub-wind axes, :data:`RHO_IN0`; a hingeless rotor's moments from the body rates are
    mostly gyroscopic, not proportional to the density). Both from the full model's periodic loads at a
    second density (``tools/densityjob.py``).
    """

    beta: np.ndarray
    omega: np.ndarray
    C: np.ndarray
    A0: np.ndarray
    A1: np.ndarray
    A2: np.ndarray
    f0: np.ndarray
    x0: np.ndarray
    f0_rho: np.ndarray | None = None
    A0_rho: np.ndarray | None = None

    NAMES = ("beta", "omega", "C", "A0", "A1", "A2", "f0", "x0", "f0_rho", "A0_rho")
    OPTIONAL = ("f0_rho", "A0_rho")
    """Arrays a file may lack (written before the density correction existed): read as zeros."""

    def __post_init__(self):
        if self.f0_rho is None:
            self.f0_rho = np.zeros_like(np.asarray(self.f0, dtype=np.float64))
        if self.A0_rho is None:
            f0 = np.asarray(self.f0)
            self.A0_rho = np.zeros((f0.shape[0], N_RHO_IN) + f0.shape[1:])

    def expected_shapes(self, st: ModelStructure, Q: int) -> dict:
        return expected_shapes(st, Q)

    def as_dict(self) -> dict:
        return {n: getattr(self, n) for n in self.NAMES}


def expected_shapes(st: ModelStructure, Q: int) -> dict:
    no, ni = st.n_outputs, st.n_inputs
    return {
        "beta": (st.n_poles, Q),
        "omega": (st.n_poles, Q),
        "C": (no, st.n_states, Q),
        "A0": (no, ni, Q),
        "A1": (no, ni, Q),
        "A2": (no, ni, Q),
        "f0": (no, Q),
        "x0": (ni, Q),
        "f0_rho": (no, Q),
        "A0_rho": (no, N_RHO_IN, Q),
    }


def pole_basis(s, sigma, omega, is_complex):
    """Transfer basis of each pole: returns (..., 2) complex with columns (phi1, phi2) (phi2 = 0 for real).

    ``s`` broadcastable against ``sigma``/``omega``. Real pole: phi1 = 1/(s - sigma).
    Complex pair: phi1 = 1/(s-l) + 1/(s-conj l), phi2 = i (1/(s-l) - 1/(s-conj l)), l = sigma + i omega.
    """
    lam = sigma + 1j * omega
    a = 1.0 / (s - lam)
    b = 1.0 / (s - np.conj(lam))
    ic = np.asarray(is_complex, dtype=bool)
    phi1 = np.where(ic, a + b, 1.0 / (s - sigma + 0j))
    phi2 = np.where(ic, 1j * (a - b), 0.0)
    return np.stack([phi1, phi2], axis=-1)


def pole_basis_derivs(s, sigma, omega, is_complex):
    """d(phi1, phi2)/d sigma and d(phi1, phi2)/d omega, each (..., 2) complex."""
    lam = sigma + 1j * omega
    a2 = 1.0 / (s - lam) ** 2
    b2 = 1.0 / (s - np.conj(lam)) ** 2
    ic = np.asarray(is_complex, dtype=bool)
    ds1 = np.where(ic, a2 + b2, 1.0 / (s - sigma + 0j) ** 2)
    ds2 = np.where(ic, 1j * (a2 - b2), 0.0)
    dw1 = np.where(ic, 1j * (a2 - b2), 0.0)
    dw2 = np.where(ic, -(a2 + b2), 0.0)
    return np.stack([ds1, ds2], axis=-1), np.stack([dw1, dw2], axis=-1)


def poles_at(basis: TensorBasis, st: ModelStructure, co: ModelCoefficients, points) -> np.ndarray:
    """Complex poles (n_pts, n_poles) (upper member of each pair) at parameter points (clamped)."""
    N = tensor_design(basis, points)
    sigma = -np.exp(N @ co.beta.T)
    omega = N @ co.omega.T
    return sigma + 1j * np.where(st.pole_is_complex(), np.abs(omega), 0.0)


def evaluate_matrices(basis: TensorBasis, st: ModelStructure, co: ModelCoefficients, p) -> dict:
    """All model matrices at one parameter point (slow reference; the kernel is query.query).

    Returns dict with A (n_s, n_s), B (n_s, n_in), C, A0, A1, A2, f0, x0 and ``clamped`` (bool per parameter).
    """
    pc, mask = clamp_points(basis, np.asarray(p, dtype=np.float64).reshape(1, -1))
    N = tensor_design(basis, pc)[0]
    sigma = -np.exp(co.beta @ N)
    omega = co.omega @ N
    ns = st.n_states
    A = np.zeros((ns, ns))
    B = np.zeros((ns, st.n_inputs))
    for j, k, s0, cx in st.blocks():
        if cx:
            A[s0 : s0 + 2, s0 : s0 + 2] = [[sigma[k], omega[k]], [-omega[k], sigma[k]]]
            B[s0, j] = 2.0
        else:
            A[s0, s0] = sigma[k]
            B[s0, j] = 1.0
    return {
        "A": A,
        "B": B,
        "C": co.C @ N,
        "A0": co.A0 @ N,
        "A1": co.A1 @ N,
        "A2": co.A2 @ N,
        "f0": co.f0 @ N,
        "x0": co.x0 @ N,
        "f0_rho": co.f0_rho @ N,
        "A0_rho": co.A0_rho @ N,
        "clamped": mask[0],
        "sigma": sigma,
        "omega": omega,
    }


def frequency_response(
    basis: TensorBasis, st: ModelStructure, co: ModelCoefficients, points, s
) -> np.ndarray:
    """H(s; p) for points (n_pts, n_par) and s (n_f,) or (n_in, n_f): returns (n_pts, n_out, n_in, n_f).

    Uses the residue form (no matrix inverse). Points are clamped to the envelope.
    """
    P = np.atleast_2d(np.asarray(points, dtype=np.float64))
    N = tensor_design(basis, P)
    s = np.asarray(s, dtype=np.complex128)
    S = np.broadcast_to(s if s.ndim == 2 else s[None, :], (st.n_inputs, s.shape[-1]))
    sigma = -np.exp(N @ co.beta.T)  # (n_pts, n_poles)
    omega = N @ co.omega.T
    st.pole_is_complex()
    Cp = np.einsum("osq,lq->los", co.C, N)
    out = np.zeros((P.shape[0], st.n_outputs, st.n_inputs, S.shape[1]), dtype=np.complex128)
    for d, name in enumerate(TERMS):
        if st.terms[d]:
            M = np.einsum("oiq,lq->loi", getattr(co, name), N)
            out += M[..., None] * (S[None, None, :, :] ** d)
    for j, k, s0, cx in st.blocks():
        phi = pole_basis(S[j][None, :], sigma[:, k, None], omega[:, k, None], bool(cx))  # (n_pts, n_f, 2)
        out[:, :, j, :] += Cp[:, :, s0, None] * phi[None, :, :, 0].transpose(1, 0, 2)
        if cx:
            out[:, :, j, :] += Cp[:, :, s0 + 1, None] * phi[None, :, :, 1].transpose(1, 0, 2)
    return out


def pole_terms(basis: TensorBasis, st: ModelStructure, co: ModelCoefficients, points, s) -> tuple:
    """Each pole's (or pole pair's) own term of H(s; p), as ``frequency_response`` sums them.

    Returns (T, inputs): T (n_pts, n_out, n_blocks, n_f) complex, the term C_k phi_k(s) of block k of
    ``st.blocks()``, and inputs (n_blocks,) the input each block belongs to. H of input j is the sum of
    its blocks plus its A0 + A1 s + A2 s^2. Terms far larger than H itself mean that poles cancel each
    other (e.g. two nearly coincident real poles with opposite residues), which the data at the samples
    do not see and the b-splines between them do."""
    P = np.atleast_2d(np.asarray(points, dtype=np.float64))
    N = tensor_design(basis, P)
    s = np.asarray(s, dtype=np.complex128)
    S = np.broadcast_to(s if s.ndim == 2 else s[None, :], (st.n_inputs, s.shape[-1]))
    sigma = -np.exp(N @ co.beta.T)
    omega = N @ co.omega.T
    Cp = np.einsum("osq,lq->los", co.C, N)
    blocks = st.blocks()
    T = np.zeros((P.shape[0], st.n_outputs, len(blocks), S.shape[1]), dtype=np.complex128)
    for b, (j, k, s0, cx) in enumerate(blocks):
        phi = pole_basis(S[j][None, :], sigma[:, k, None], omega[:, k, None], bool(cx))  # (n_pts, n_f, 2)
        T[:, :, b, :] = Cp[:, :, s0, None] * phi[:, None, :, 0]
        if cx:
            T[:, :, b, :] += Cp[:, :, s0 + 1, None] * phi[:, None, :, 1]
    return T, blocks[:, 0].copy()
