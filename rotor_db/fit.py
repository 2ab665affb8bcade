"""Identification of the parametric model from sampled frequency responses.

* :func:`fit_global` — Gori et al. (2014), Eq. 2 and Appendix A: all b-spline coefficients in ONE
  separable nonlinear least-squares problem, solved by variable projection (Golub & Pereyra 1973;
  O'Leary & Rust 2013). For fixed poles the model is linear in the coefficients of C, A0, A1, A2, so
  they are eliminated by a linear least-squares solve over all conditions and frequencies at once (a
  block-Kronecker design: column = (frequency basis) x (tensor b-spline of p)). Because B is fixed and
  block-diagonal by input, every input-output pair decouples given the poles and all pairs of one input
  share one design matrix: one QR per input (SVD if rank-deficient), all outputs as right-hand sides.
  Per-channel normalisation leaves each pair's linear solution unchanged. The pole coefficients
  (beta of sigma = -exp(beta), and omega) are solved by ``scipy.optimize.least_squares`` with Kaufman's
  approximate Jacobian J ~ -P_perp (dPhi/dalpha) c.
* Per-channel normalisation: each input-output pair is divided by its RMS over all frequencies and
  conditions. Optional roughness penalties (second differences of the spline coefficients) on the linear
  and on the pole coefficients.
* Initialisation: per-condition vector fitting (Gustavsen & Semlyen 1999, with pole relocation and a
  common pole set per group), poles tracked across conditions by Hungarian assignment
  (``scipy.optimize.linear_sum_assignment``), b-splines fitted to the tracked loci.
* :func:`fit_sequential` — the baseline Gori et al. argue against: fit every condition on its own, then
  fit the same b-splines to the per-condition matrices. Measured on the synthetic case (tests): with
  per-condition realisations that have their own A, B, C (balanced, as a per-condition identification
  delivers) it is ~1000x worse off-grid than the global fit; with the unique fixed-B realisation of this
  package it is about as good as the global fit on noise-free (and on 1 %-noise) data. The unique
  realisation removes most of the problem; the global fit adds the right objective and one smooth
  pole set.
* Known feedthrough entries (``FitConfig.fixed_terms``): an entry of A0, A1 or A2 that physics gives but
  the data cannot identify (e.g. the blade-mass inertia of A1 against velocity lines >= 0.3 rad/s, where
  s A1 is small beside the aerodynamic derivatives) is fixed over the whole envelope: s^d value is
  subtracted from that pair's data, its column leaves the design (the outputs of an input are split by
  their set of fixed entries, one design each) and everything else is identified with it known.
* Data weights: per pair (RMS normalisation) and, with ``FitConfig.relative_weight`` > 0, per point
  (:func:`point_weights`: the relative error of each point counted beside its absolute error, the
  CIFER cost's view; every output then has its own weighted design). Per-frequency coherence weights
  W_gamma are not applied in the fit (noise-free simulated data: W_gamma ~ 1).
* Size penalty (``FitConfig.ridge``): Tikhonov regularisation of the linear coefficients in the
  column-normalised design, i.e. of the energy each term (one pole's residue, one feedthrough, one
  b-spline coefficient each) puts into the data. It stops two nearly coincident poles from being used
  as a cancelling pair of huge residues (a double pole in disguise), which matches the samples and swings
  between them.
* Between-samples penalty (``FitConfig.penalty_response``): at the centre of every cell of the sampled
  grid (:func:`cell_centres`) the identified response minus the mean of its values at the cell's corners,
  at every line, in the normalised and point-weighted units of the data. Linear in the coefficients for
  fixed poles (rows of the same design, target zero) and differentiated with the poles in Kaufman's
  Jacobian like the data rows. It needs no data at the centres: it stops terms that cancel at the
  samples (the inflow poles near hover) from swinging between them.
* :func:`select_order` — J_ave on training and held-out frequencies versus order (docs/identification.md,
  data-quality gates).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_triangular
from scipy.optimize import least_squares, linear_sum_assignment

from rotor_db import metrics as _metrics
from rotor_db.bspline import (
    TensorBasis,
    clamped_knots,
    make_tensor_basis,
    second_difference_penalty,
    tensor_design,
)
from rotor_db.model import N_RHO_IN, ModelCoefficients, ModelStructure, pole_basis, pole_basis_derivs
from rotor_db.model import frequency_response as _model_frequency_response
from rotor_db.store import RotorDatabase

__all__ = [
    "FRFData",
    "FitConfig",
    "FitResult",
    "fit_global",
    "fit_sequential",
    "vector_fit",
    "residue_fit",
    "track_poles",
    "select_order",
    "make_basis",
    "fixed_terms_of",
    "cell_centres",
]


def blas_threads(n: int | None = 1):
    """Context limiting BLAS threads (threadpoolctl). The fit does many small dense solves: on a shared
    2-core machine a multi-threaded BLAS spends far more time spinning than computing (measured 100x
    slower under load), so the fits run single-threaded by default (``FitConfig.blas_threads``)."""
    if n is None:
        return contextlib.nullcontext()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # optional: without it the BLAS default applies
        return contextlib.nullcontext()
    return threadpool_limits(limits=n, user_api="blas")


# ============================================================================ data and options
@dataclass
class FRFData:
    """Sampled frequency responses at flight conditions.

    ``points (L, n_par)``: parameter values of the L conditions (SI). ``omega``: angular frequencies
    [rad/s], (n_f,) common to all inputs or (n_in, n_f) one line set per input (multisine designs put each
    input on its own lines). ``H (L, n_out, n_in, n_f)`` complex, output per input in the stored units.
    ``x0 (L, n_in)``, ``f0 (L, n_out)``: trim inputs and outputs (optional, zero if absent).
    ``f0_rho (L, n_out)``, ``A0_rho (L, n_out, 6)``: the air-density correction per condition
    (``rotor_db.model.ModelCoefficients``; optional, zero if absent; a condition whose correction failed
    is a row of NaN and left out of its fit).
    """

    points: np.ndarray
    omega: np.ndarray
    H: np.ndarray
    x0: np.ndarray | None = None
    f0: np.ndarray | None = None
    f0_rho: np.ndarray | None = None
    A0_rho: np.ndarray | None = None
    param_names: tuple = ()
    param_units: tuple = ()
    input_names: tuple = ()
    input_units: tuple = ()
    output_names: tuple = ()
    output_units: tuple = ()

    def validate(self) -> None:
        """Raise ValueError naming the field and index of the first problem."""
        P = np.asarray(self.points)
        if P.ndim != 2:
            raise ValueError(f"FRFData.points must be 2-D (n_conditions, n_params), got shape {P.shape}")
        if P.shape[0] == 0:
            raise ValueError("FRFData.points: the grid of flight conditions is empty (0 conditions)")
        if P.shape[1] == 0:
            raise ValueError("FRFData.points: no flight parameters (shape (L, 0))")
        H = np.asarray(self.H)
        if H.ndim != 4:
            raise ValueError(
                f"FRFData.H must be 4-D (n_conditions, n_out, n_in, n_freq), got shape {H.shape}"
            )
        L, no, ni, nf = H.shape
        if L != P.shape[0]:
            raise ValueError(f"FRFData.H has {L} conditions but FRFData.points has {P.shape[0]}")
        if nf == 0 or no == 0 or ni == 0:
            raise ValueError(f"FRFData.H has an empty axis: shape {H.shape}")
        w = np.asarray(self.omega)
        if not (w.shape == (nf,) or w.shape == (ni, nf)):
            raise ValueError(
                f"FRFData.omega has shape {w.shape}, expected ({nf},) or ({ni}, {nf}) to match H"
            )
        for name, arr in (("points", P), ("omega", w), ("H", H)):
            bad = ~np.isfinite(arr)
            if np.any(bad):
                idx = np.argwhere(bad)[0].tolist()
                raise ValueError(f"FRFData.{name} has a non-finite value (NaN/inf) at index {idx}")
        if np.any(w <= 0.0):
            raise ValueError(
                f"FRFData.omega must be > 0 rad/s; first bad index {np.argwhere(w <= 0)[0].tolist()}"
            )
        for name, arr, shape in (("f0_rho", self.f0_rho, (L, no)),
                                 ("A0_rho", self.A0_rho, (L, no, N_RHO_IN))):
            if arr is None:
                continue
            a = np.asarray(arr, dtype=float)
            if a.shape != shape:
                raise ValueError(f"FRFData.{name} has shape {a.shape}, expected {shape}")
            rows = np.isfinite(a.reshape(L, -1))
            part = np.argwhere(rows.any(axis=1) & ~rows.all(axis=1))
            if part.size:
                raise ValueError(f"FRFData.{name}: condition {int(part[0, 0])} is partly NaN (a failed "
                                 "condition must be NaN in every entry)")
            if not rows.all(axis=1).any():
                raise ValueError(f"FRFData.{name}: NaN at every condition (give None for no correction)")
        for name, arr, n in (("x0", self.x0, ni), ("f0", self.f0, no)):
            if arr is None:
                continue
            a = np.asarray(arr)
            if a.shape != (L, n):
                raise ValueError(f"FRFData.{name} has shape {a.shape}, expected ({L}, {n})")
            if not np.all(np.isfinite(a)):
                raise ValueError(
                    f"FRFData.{name} has a non-finite value at index "
                    f"{np.argwhere(~np.isfinite(a))[0].tolist()}"
                )
        for name, vals, n in (
            ("param_names", self.param_names, P.shape[1]),
            ("param_units", self.param_units, P.shape[1]),
            ("input_names", self.input_names, ni),
            ("input_units", self.input_units, ni),
            ("output_names", self.output_names, no),
            ("output_units", self.output_units, no),
        ):
            if vals and len(vals) != n:
                raise ValueError(f"FRFData.{name} has {len(vals)} entries, expected {n}")
        if len({tuple(r) for r in P.tolist()}) != L:
            raise ValueError("FRFData.points has duplicate flight conditions")

    @property
    def shape(self):
        return np.asarray(self.H).shape

    def omega_per_input(self) -> np.ndarray:
        L, no, ni, nf = self.shape
        w = np.asarray(self.omega, dtype=np.float64)
        return np.broadcast_to(w if w.ndim == 2 else w[None, :], (ni, nf))

    def names(self):
        L, no, ni, nf = self.shape
        npar = np.asarray(self.points).shape[1]

        def dflt(v, n, pre):
            return tuple(v) if v else tuple(f"{pre}{k}" for k in range(n))

        return (
            dflt(self.param_names, npar, "p"),
            dflt(self.param_units, npar, "-") if self.param_units else ("-",) * npar,
            dflt(self.input_names, ni, "u"),
            tuple(self.input_units) if self.input_units else ("-",) * ni,
            dflt(self.output_names, no, "y"),
            tuple(self.output_units) if self.output_units else ("-",) * no,
        )


@dataclass
class FitConfig:
    """Options of the fits (all have defaults; SI).

    ``orders``: (n_real, n_complex) per pole group; ``groups``: "shared" (one pole set for all inputs),
    "per-input", or an explicit list of input-index lists. ``terms``: which of A0, A1, A2 to fit.
    ``degree``: b-spline degree (int or per parameter); ``breakpoints``: per-parameter breakpoints
    (None: just the envelope ends, i.e. one polynomial piece) or ``knots`` (explicit clamped vectors).
    ``envelope``: (n_par, 2) lo/hi (default: the data's range). ``penalty_linear``/``penalty_poles``:
    weights of the second-difference roughness penalties (in RMS-normalised units). ``sigma_min``
    [1/s]: damping floor, every pole has ``Re <= -sigma_min`` everywhere in the envelope (a bound on the
    b-spline coefficients of beta = log(-sigma): the basis is a non-negative partition of unity, so the
    bound on the coefficients bounds beta(p) at every p); 0 = no floor. ``workers``: processes for the
    separate problems of disjoint pole groups (1 = in this process).
    ``fixed_terms``: feedthrough entries KNOWN over the whole envelope, ``{(d, output, input): value}``
    with d = 0, 1, 2 for A0, A1, A2 (SI, output units per input unit times s^d); the fit subtracts
    ``s^d value`` from the data of that pair and identifies everything else with the entry known (its
    column is left out of the linear least squares; the b-spline coefficients are set to ``value``: the
    basis is a partition of unity, so the entry is ``value`` at every p). Use it for a derivative the
    excitation cannot identify but physics gives (e.g. the blade-mass inertia term of A1). Checked by
    :func:`fixed_terms_of`. Supported by :func:`fit_global` only.
    ``trim_inputs``: the inputs that trim the outputs (the blade pitches); when given, the trim reference
    is fitted consistently (:func:`_consistent_trim`) instead of x0 and f0 each on their own;
    ``trim_weight`` [output units per input unit]: how much a departure of the fitted x0 from the sampled
    trim inputs weighs against a load inconsistency (1e5 N/rad: 0.01 deg of pitch weighs as 17 N).
    ``relative_weight`` (lambda >= 0, default 0): how much the relative error of each frequency point
    counts beside its absolute error (:func:`point_weights`); 0 is the plain per-pair RMS normalisation,
    with lambda above ``|H / rms|^2`` of a point that point counts by its relative error, as it does in the
    CIFER cost (dB and degrees, docs/identification.md). Supported by :func:`fit_global` only.
    ``ridge`` (mu >= 0, default 0): Tikhonov penalty ``mu ||c'||^2`` on the linear coefficients c' of
    the column-normalised design (each column scaled to unit norm over the weighted data rows and the
    roughness rows, which weigh little): ||c'||^2 is about the energy the terms put into the data, whose
    own energy per pair is about the number of points, so a term of RMS a (in units of its pair's RMS)
    costs about mu a^2 of that pair's whole data. Supported by :func:`fit_global` only.
    ``penalty_response`` (nu >= 0, default 0): weight of the between-samples penalty
    (:func:`cell_centres`): at the centre of every cell of the sampled grid, the identified response
    (every frequency line of the input, RMS-normalised and point-weighted as the data) minus the mean of
    its values at the cell's corners, ``nu |H_c - mean H_corners|^2`` per point: the model's own values,
    no data, so it asks the model to be no rougher between the samples than the bilinear interpolation of
    itself. Its rows cost as much as data rows: 49 cell centres beside 64 samples made the Bo-105 fit
    take 42 min instead of 21. Supported by :func:`fit_global` only.
    """

    orders: tuple = ((1, 2),)
    groups: object = "shared"
    terms: tuple = (True, True, True)
    degree: object = 3
    breakpoints: list | None = None
    knots: list | None = None
    envelope: np.ndarray | None = None
    penalty_linear: float = 0.0
    penalty_poles: float = 0.0
    sigma_min: float = 0.0
    vf_iterations: int = 12
    max_nfev: int = 60
    tol: float = 1e-10
    verbose: int = 0
    blas_threads: int | None = 1
    workers: int = 1
    fixed_terms: dict | None = None
    trim_inputs: tuple | None = None
    trim_weight: float = 1e5
    relative_weight: float = 0.0
    ridge: float = 0.0
    penalty_response: float = 0.0

    def to_json(self) -> dict:
        d = {
            k: getattr(self, k)
            for k in (
                "orders",
                "groups",
                "terms",
                "degree",
                "breakpoints",
                "knots",
                "penalty_linear",
                "penalty_poles",
                "sigma_min",
                "vf_iterations",
                "max_nfev",
                "tol",
            )
        }
        d["envelope"] = None if self.envelope is None else np.asarray(self.envelope).tolist()
        if self.trim_inputs is not None:
            d["trim_inputs"] = [int(j) for j in self.trim_inputs]
            d["trim_weight"] = float(self.trim_weight)
        if self.relative_weight:
            d["relative_weight"] = float(self.relative_weight)
        if self.ridge:
            d["ridge"] = float(self.ridge)
        if self.penalty_response:
            d["penalty_response"] = float(self.penalty_response)
        if self.fixed_terms:
            d["fixed_terms"] = [[int(k[0]), int(k[1]), int(k[2]), float(v)]
                                for k, v in sorted(self.fixed_terms.items())]
        return d


def fixed_terms_of(cfg: FitConfig, n_out: int, n_in: int) -> dict:
    """``cfg.fixed_terms`` checked against the model: {(d, o, i): float}. Raises ValueError naming the
    entry if a key is not a (term, output, input) triple of integers, the term is not 0..2 or not fitted
    (``cfg.terms``), an index is out of range, or the value is not finite."""
    ft = cfg.fixed_terms
    if ft is None:
        return {}
    if not isinstance(ft, dict):
        raise ValueError(f"FitConfig.fixed_terms must be a dict {{(d, output, input): value}}, got {ft!r}")
    out = {}
    for key, val in ft.items():
        try:
            d, o, i = key
            ok = all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in (d, o, i))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(
                f"FitConfig.fixed_terms: key {key!r} is not a (term, output, input) triple of ints")
        d, o, i = int(d), int(o), int(i)
        if not 0 <= d <= 2:
            raise ValueError(f"FitConfig.fixed_terms[{key!r}]: term {d} is not 0, 1 or 2 (A0, A1, A2)")
        if not cfg.terms[d]:
            raise ValueError(f"FitConfig.fixed_terms[{key!r}]: term A{d} is not fitted (FitConfig.terms)")
        if not 0 <= o < n_out:
            raise ValueError(f"FitConfig.fixed_terms[{key!r}]: output index {o} out of range 0..{n_out - 1}")
        if not 0 <= i < n_in:
            raise ValueError(f"FitConfig.fixed_terms[{key!r}]: input index {i} out of range 0..{n_in - 1}")
        try:
            v = float(val)
        except (TypeError, ValueError):
            raise ValueError(f"FitConfig.fixed_terms[{key!r}]: value {val!r} is not a number") from None
        if not math.isfinite(v):
            raise ValueError(f"FitConfig.fixed_terms[{key!r}]: value must be finite, got {val!r}")
        out[(d, o, i)] = v
    return out


@dataclass
class FitResult:
    """A fitted database and the report of how it was obtained."""

    db: RotorDatabase
    report: dict = field(default_factory=dict)


def make_basis(data: FRFData, cfg: FitConfig) -> TensorBasis:
    P = np.asarray(data.points, dtype=np.float64)
    npar = P.shape[1]
    degs = list(np.broadcast_to(np.atleast_1d(cfg.degree), (npar,)).astype(int))
    if cfg.knots is not None:
        if len(cfg.knots) != npar:
            raise ValueError(f"FitConfig.knots has {len(cfg.knots)} vectors, data have {npar} parameters")
        basis = make_tensor_basis(cfg.knots, degs)
    else:
        env = (
            np.stack([P.min(0), P.max(0)], 1)
            if cfg.envelope is None
            else np.asarray(cfg.envelope, dtype=float)
        )
        if env.shape != (npar, 2):
            raise ValueError(f"FitConfig.envelope has shape {env.shape}, expected ({npar}, 2)")
        kv = []
        for d in range(npar):
            if env[d, 1] <= env[d, 0]:
                raise ValueError(
                    f"parameter {d}: envelope [{env[d, 0]}, {env[d, 1]}] is empty "
                    "(all conditions share one value?)"
                )
            bp = (
                [env[d, 0], env[d, 1]]
                if cfg.breakpoints is None or cfg.breakpoints[d] is None
                else cfg.breakpoints[d]
            )
            kv.append(clamped_knots(bp, degs[d]))
        basis = make_tensor_basis(kv, degs)
    outside = (P < basis.lo - 1e-12 * (1 + abs(basis.lo))) | (P > basis.hi + 1e-12 * (1 + abs(basis.hi)))
    if np.any(outside):
        l, d = np.argwhere(outside)[0]
        raise ValueError(
            f"condition {l}: parameter {d} = {P[l, d]} is outside the spline envelope "
            f"[{basis.lo[d]}, {basis.hi[d]}]"
        )
    return basis


def _structure(data: FRFData, cfg: FitConfig) -> ModelStructure:
    L, no, ni, nf = data.shape
    if cfg.groups == "shared":
        groups = (tuple(range(ni)),)
    elif cfg.groups == "per-input":
        groups = tuple((j,) for j in range(ni))
    else:
        groups = tuple(tuple(int(v) for v in g) for g in cfg.groups)
    orders = tuple(tuple(int(v) for v in o) for o in cfg.orders)
    if len(orders) == 1 and len(groups) > 1:
        orders = orders * len(groups)
    st = ModelStructure(ni, no, groups, orders, tuple(bool(t) for t in cfg.terms))
    # enough equations per pair and condition for the per-condition fits
    for g in range(st.n_groups):
        ncol = st.group_states(g) * 2 + sum(st.terms)
        if 2 * nf < ncol:
            raise ValueError(
                f"pole group {g}: {nf} frequencies give {2 * nf} real equations per pair, fewer than "
                f"the {ncol} unknowns of vector fitting; lower the order or add frequencies"
            )
    return st


# ============================================================================ linear part
def _group_columns(st: ModelStructure, g: int):
    """(pole index, which column 0/1) for each state column of group g, and the pole slice."""
    k0, k1 = int(st.pole_offset[g]), int(st.pole_offset[g + 1])
    cplx = st.pole_is_complex()
    cols = []
    for k in range(k0, k1):
        cols.append((k, 0))
        if cplx[k]:
            cols.append((k, 1))
    return cols, k0, k1


def _state_columns(s, sigma, omega, cplx_g, cols_local):
    """phi (L, F, n_st) complex: s (F,), sigma/omega (L, Kg)."""
    phi = pole_basis(
        s[None, :, None], sigma[:, None, :], omega[:, None, :], cplx_g[None, None, :]
    )  # L,F,Kg,2
    return np.stack([phi[:, :, k, m] for k, m in cols_local], axis=-1)


def _poly_columns(s, terms):
    return (
        np.stack([s**d for d in range(3) if terms[d]], axis=-1)
        if any(terms)
        else np.zeros((s.size, 0), complex)
    )


def _linear_design(phi, poly, N, pen, row_weight=None, ridge=0.0, between=None):
    """Real augmented design (2 L F + n_pen, n_col*Q) and its column scales.

    phi (L, F, n_st), poly (F, n_poly), N (L, Q), pen (R, Q) (already sqrt-weighted); ``row_weight``
    (L, F) real: each point's weight (its real and imaginary row), None for 1; ``ridge`` > 0 appends
    sqrt(ridge) I under the column-normalised design (``FitConfig.ridge``; n_pen counts those rows).
    ``between``: the between-samples rows (``FitConfig.penalty_response``), ``(phi_v (V, F, n_st),
    N_v (V, Q), M (V, L), w_v (V, F) or None, sqrt(nu))``: for each centre v and line f,
    ``sqrt(nu) w_v (Phi(v) - sum_l M[v, l] Phi(l))``, after the data rows (real then imaginary parts;
    n_pen counts them too)."""
    L, F, n_st = phi.shape
    Q = N.shape[1]
    cols = np.concatenate([phi, np.broadcast_to(poly[None], (L, F, poly.shape[1]))], axis=-1)  # L,F,nc
    nc = cols.shape[2]
    # the data rows in the same arithmetic order as without the between-samples rows (a refit from the
    # same jobs gives the same file)
    cols_w = cols if row_weight is None else cols * row_weight[:, :, None]
    Pd = (cols_w[:, :, :, None] * N[:, None, None, :]).reshape(L * F, nc * Q)
    blocks = [Pd.real, Pd.imag]
    if between is not None:
        Pv = _between_rows(cols[:, :, :, None] * N[:, None, None, :], poly, between)  # unweighted corners
        blocks += [Pv.real, Pv.imag]
    if pen.shape[0]:
        blocks.append(np.kron(np.eye(nc), pen))
    A = np.concatenate(blocks, axis=0)
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0.0] = 1.0
    A = A / scale
    if ridge > 0.0:
        A = np.concatenate([A, math.sqrt(ridge) * np.eye(A.shape[1])], axis=0)
    return A, scale


def _between_rows(Phi, poly, between):
    """The between-samples rows (V F, nc Q) complex of the unweighted data columns Phi (L, F, nc, Q)."""
    phi_v, N_v, M, w_v, root_nu = between
    V, F = phi_v.shape[:2]
    cols_v = np.concatenate([phi_v, np.broadcast_to(poly[None], (V, F, poly.shape[1]))], axis=-1)
    Pv = cols_v[:, :, :, None] * N_v[:, None, None, :] - np.einsum("vl,lfcq->vfcq", M, Phi)
    wv = root_nu if w_v is None else root_nu * w_v[:, :, None, None]
    return (Pv * wv).reshape(V * F, -1)


def cell_centres(points: np.ndarray):
    """Centres of the cells of the tensor grid the sampled ``points`` (L, n_par) lie on, for the
    between-samples penalty (``FitConfig.penalty_response``): (V, n_par) centres and M (V, L), the
    weights of the corners (1 / 2^n_par each) whose mean is the bilinear (multilinear) interpolation at
    the centre. A cell is used when all its corners were sampled (a failed condition drops its cells)."""
    import itertools

    P = np.asarray(points, dtype=float)
    L, n_par = P.shape
    axes = [np.unique(np.round(P[:, k], 12)) for k in range(n_par)]
    index = {tuple(int(np.argmin(np.abs(axes[k] - P[l, k]))) for k in range(n_par)): l for l in range(L)}
    centres, rows = [], []
    for cell in itertools.product(*[range(a.size - 1) for a in axes]):
        corners = [tuple(c + d for c, d in zip(cell, ds, strict=True))
                   for ds in itertools.product((0, 1), repeat=n_par)]
        if all(c in index for c in corners):
            centres.append([0.5 * (axes[k][cell[k]] + axes[k][cell[k] + 1]) for k in range(n_par)])
            m = np.zeros(L)
            m[[index[c] for c in corners]] = 1.0 / len(corners)
            rows.append(m)
    return np.array(centres).reshape(-1, n_par), np.array(rows).reshape(-1, L)


def _range_basis(As):
    """Orthonormal basis U of range(As) and a solver ``c = solve(U.T @ Y)`` (QR; SVD if rank-deficient)."""
    Qm, R = np.linalg.qr(As)
    d = np.abs(np.diag(R))
    if d.size and d.min() > 1e-11 * d.max():
        return Qm, lambda UtY: solve_triangular(R, UtY)
    U, sv, Vt = np.linalg.svd(As, full_matrices=False)
    keep = sv > sv[0] * 1e-12 if sv.size else np.zeros(0, bool)
    U, sv, Vt = U[:, keep], sv[keep], Vt[keep]
    return U, lambda UtY: Vt.T @ (UtY / sv[:, None])


def _real_rhs(Y, n_pen):
    """Y (L, F, n_out) complex -> (2 L F + n_pen, n_out)."""
    L, F, no = Y.shape
    Yr = Y.reshape(L * F, no)
    return np.concatenate([Yr.real, Yr.imag, np.zeros((n_pen, no))], axis=0)


# ============================================================================ vector fitting
def _initial_poles(w_min, w_max, n_real, n_cplx):
    wc = np.geomspace(w_min, w_max, n_cplx) if n_cplx else np.zeros(0)
    wr = np.geomspace(w_min, w_max, n_real + 2)[1:-1] if n_real else np.zeros(0)
    sig = np.concatenate([-wr, -0.05 * wc])
    om = np.concatenate([np.zeros(n_real), wc])
    return sig, om


def _coerce(eigs, n_real, n_cplx):
    """Split eigenvalues into exactly n_real real poles and n_cplx pairs (sigma, omega), stable."""
    eigs = np.asarray(eigs)
    tol = 1e-9 * max(1.0, float(np.max(np.abs(eigs))))
    up = eigs[eigs.imag > tol]
    re = list(eigs[np.abs(eigs.imag) <= tol].real)
    cp = [(z.real, z.imag) for z in up]
    while len(cp) > n_cplx:  # split the most damped pair into two reals
        i = int(np.argmax([abs(a) / max(abs(b), 1e-300) for a, b in cp]))
        a, b = cp.pop(i)
        re += [a - abs(b), a + abs(b)]
    re.sort()
    while len(cp) < n_cplx and len(re) >= 2:  # merge the two closest reals into a pair
        re.sort()
        i = int(np.argmin(np.diff(re)))
        a, b = re[i], re[i + 1]
        del re[i : i + 2]
        cp.append((0.5 * (a + b), max(0.5 * abs(b - a), 1e-3 * abs(a + b) + 1e-12)))
    while len(re) > n_real:
        re.pop(int(np.argmin(np.abs(re))))
    while len(re) < n_real:
        re.append(-1.0 if not re else 2.0 * min(re))
    sig = np.array([-abs(v) if v != 0 else -1e-6 for v in re] + [-abs(a) if a != 0 else -1e-6 for a, b in cp])
    om = np.array([0.0] * len(re) + [abs(b) for a, b in cp])
    return sig, om


def _block_matrices(sig, om, n_real):
    n = n_real + 2 * (sig.size - n_real)
    A = np.zeros((n, n))
    b = np.zeros(n)
    i = 0
    for k in range(sig.size):
        if k < n_real:
            A[i, i] = sig[k]
            b[i] = 1.0
            i += 1
        else:
            A[i : i + 2, i : i + 2] = [[sig[k], om[k]], [-om[k], sig[k]]]
            b[i] = 2.0
            i += 2
    return A, b


def vector_fit(H, omega, n_real, n_cplx, terms=(True, True, True), n_iter=12, poles=None):
    """Vector fitting with a common pole set (Gustavsen & Semlyen 1999) at ONE condition.

    ``H (n_out, n_in, n_f)``, ``omega (n_in, n_f)`` [rad/s]; each pair normalised by its RMS.
    Returns (sigma, omega_poles) arrays (real poles first, then pairs), stable (unstable poles flipped).
    """
    H = np.asarray(H, dtype=np.complex128)
    no, ni, nf = H.shape
    W = np.broadcast_to(np.asarray(omega, dtype=float), (ni, nf))
    S = 1j * W
    if poles is None:
        sig, om = _initial_poles(W.min(), W.max(), n_real, n_cplx)
    else:
        sig, om = (np.asarray(v, dtype=float).copy() for v in poles)
    cplx = np.array([False] * n_real + [True] * n_cplx)
    cols_local = [(k, m) for k in range(n_real + n_cplx) for m in ((0, 1) if cplx[k] else (0,))]
    rms = np.sqrt(np.mean(np.abs(H) ** 2, axis=-1))
    rms[rms == 0.0] = 1.0
    Hn = H / rms[..., None]
    for _ in range(n_iter):
        rows_R, rows_q = [], []
        for j in range(ni):
            phi = _state_columns(S[j], sig[None], om[None], cplx, cols_local)[0]  # F, n_st
            num = np.concatenate([phi, _poly_columns(S[j], terms)], axis=1)  # F, n_num
            n_num = num.shape[1]
            Hj = Hn[:, j, :]  # no, F
            M = np.concatenate([np.broadcast_to(num, (no,) + num.shape), -Hj[:, :, None] * phi[None]], axis=2)
            Mr = np.concatenate([M.real, M.imag], axis=1)  # no, 2F, ncol
            br = np.concatenate([Hj.real, Hj.imag], axis=1)  # no, 2F
            Qm, R = np.linalg.qr(Mr)
            qb = np.einsum("pri,pr->pi", Qm, br)
            rows_R.append(R[:, n_num:, n_num:].reshape(-1, phi.shape[1]))
            rows_q.append(qb[:, n_num:].reshape(-1))
        Rall = np.concatenate(rows_R)
        qall = np.concatenate(rows_q)
        ct, *_ = np.linalg.lstsq(Rall, qall, rcond=None)
        A, b = _block_matrices(sig, om, n_real)
        eigs = np.linalg.eigvals(A - np.outer(b, ct))
        sig_new, om_new = _coerce(eigs, n_real, n_cplx)
        done = np.allclose(
            np.sort_complex(sig_new + 1j * om_new), np.sort_complex(sig + 1j * om), rtol=1e-12, atol=0
        )
        sig, om = sig_new, om_new
        if done:
            break
    return sig, om


def track_poles(points, sigmas, omegas, n_real, envelope=None):
    """Order each condition's poles consistently across the grid (Hungarian assignment to a neighbour).

    ``sigmas, omegas (L, K)`` with the first ``n_real`` real. Conditions are visited from the one nearest
    the centre outward (each matched to its nearest already-ordered condition, in envelope-normalised
    coordinates); real poles and pairs are matched separately by relative distance. Returns reordered
    copies.
    """
    P = np.asarray(points, dtype=float)
    lo = P.min(0) if envelope is None else np.asarray(envelope)[:, 0]
    hi = P.max(0) if envelope is None else np.asarray(envelope)[:, 1]
    X = (P - lo) / np.where(hi > lo, hi - lo, 1.0)
    L = X.shape[0]
    sig = np.array(sigmas, dtype=float)
    om = np.array(omegas, dtype=float)
    done = np.zeros(L, bool)
    first = int(np.argmin(np.linalg.norm(X - X.mean(0), axis=1)))
    done[first] = True
    K = sig.shape[1]
    groups = [np.arange(n_real), np.arange(n_real, K)]
    while not np.all(done):
        D = np.linalg.norm(X[:, None, :] - X[None, :, :], axis=2)
        D[~done, :] = np.inf
        D[:, done] = np.inf
        ref, new = np.unravel_index(np.argmin(D), D.shape)
        lam_ref = sig[ref] + 1j * om[ref]
        lam_new = sig[new] + 1j * om[new]
        for idx in groups:
            if idx.size == 0:
                continue
            a = lam_ref[idx]
            b = lam_new[idx]
            cost = np.abs(a[:, None] - b[None, :]) / (np.abs(a[:, None]) + np.abs(b[None, :]) + 1e-300)
            r, c = linear_sum_assignment(cost)
            perm = idx[c[np.argsort(r)]]
            sig[new, idx] = sig[new, perm].copy()
            om[new, idx] = om[new, perm].copy()
        done[new] = True
    return sig, om


def _spline_ls(N, Y, pen):
    """Least-squares tensor-spline coefficients: N (L, Q), Y (L, m) -> (m, Q), with penalty rows pen."""
    A = np.concatenate([N, pen], axis=0) if pen.shape[0] else N
    B = np.concatenate([Y, np.zeros((pen.shape[0], Y.shape[1]))], axis=0) if pen.shape[0] else Y
    c, *_ = np.linalg.lstsq(A, B, rcond=None)
    return c.T


# ============================================================================ the global problem
POINT_WEIGHT_FLOOR = 1e-3
"""Smallest |H / rms| a point's relative-error weight is taken at (-60 dB of the pair's RMS): a point
at the noise floor or in a deep notch does not take over its pair."""


def point_weights(Hn: np.ndarray, relative_weight: float, floor: float = POINT_WEIGHT_FLOOR) -> np.ndarray:
    """Per-point residual weights of the RMS-normalised responses ``Hn (L, F, n_out)`` of one input
    (conditions, frequencies, outputs): ``w = sqrt(1 + lambda / max(|Hn|, floor)^2)``, scaled so that
    the mean of w^2 over the conditions and frequencies of each pair is 1.

    The weighted squared residual of a point is ``|e|^2 + lambda |e|^2 / |Hn|^2``: its absolute error
    (the plain fit) plus lambda times its squared relative error, which is what the CIFER cost measures
    (for small errors ``(20 log10 |H_c / H|)^2 + 0.01745 (phase, deg)^2 ~ 66 |e / H|^2``; Tischler and
    Remple 2012, Eq. 12.23).
    The normalisation keeps each pair's total weight, so the roughness penalties keep their meaning."""
    lam = float(relative_weight)
    if not (math.isfinite(lam) and lam >= 0.0):
        raise ValueError(f"FitConfig.relative_weight must be finite and >= 0, got {relative_weight!r}")
    a2 = np.maximum(np.abs(np.asarray(Hn)), floor) ** 2
    w2 = 1.0 + lam / a2
    return np.sqrt(w2 / np.mean(w2, axis=(0, 1), keepdims=True))


class _VarPro:
    """Residual and Kaufman Jacobian of the separable problem (cached per alpha)."""

    def __init__(self, data: FRFData, st: ModelStructure, basis: TensorBasis, cfg: FitConfig):
        self.st, self.basis, self.cfg = st, basis, cfg
        H = np.asarray(data.H, dtype=np.complex128)
        self.L, self.no, self.ni, self.nf = H.shape
        self.N = tensor_design(basis, data.points)  # L, Q
        self.Q = self.N.shape[1]
        self.S = 1j * data.omega_per_input()
        rms = np.sqrt(np.mean(np.abs(H) ** 2, axis=(0, 3)))  # no, ni
        rms[rms == 0.0] = 1.0
        self.rms = rms
        self.Y = [
            np.transpose(H[:, :, j, :] / rms[None, :, j, None], (0, 2, 1)) for j in range(self.ni)
        ]  # L,F,no
        # per-point weights (relative_weight > 0, from the data as sampled): every output has its own
        # weighted design then, each output is a set of its own
        self.W = (
            [point_weights(y, cfg.relative_weight) for y in self.Y] if cfg.relative_weight > 0 else None
        )
        # fixed feedthrough entries: subtract s^d value from the (normalised) data of the pair; per input
        # the outputs are split by their set of fixed terms (each set has its own design: those columns out)
        self.fixed = fixed_terms_of(cfg, self.no, self.ni)
        self.out_sets = []
        for j in range(self.ni):
            sets: dict = {}
            for o in range(self.no):
                drop = tuple(d for d in range(3) if (d, o, j) in self.fixed)
                sets.setdefault(drop if self.W is None else (drop, o), []).append(o)
                for d in drop:
                    self.Y[j][:, :, o] -= (self.S[j] ** d * self.fixed[(d, o, j)] / rms[o, j])[None, :]
            self.out_sets.append(
                [(k if self.W is None else k[0], np.array(outs)) for k, outs in sets.items()]
            )
        # between-samples penalty (its weight checked by _fit_global): the cell centres of the sampled
        # grid, their corners' weights, and the point weights of a centre (the mean of its corners')
        nu = float(cfg.penalty_response)
        self.between = None
        if nu > 0.0:
            centres, M = cell_centres(data.points)
            if centres.shape[0]:
                Wv = None if self.W is None else [np.einsum("vl,lfo->vfo", M, w) for w in self.W]
                self.between = (centres, tensor_design(basis, centres), M, Wv, math.sqrt(nu))
        D2 = second_difference_penalty(basis)
        self.pen_lin = np.sqrt(cfg.penalty_linear) * D2 if cfg.penalty_linear > 0 else np.zeros((0, self.Q))
        self.pen_pole = np.sqrt(cfg.penalty_poles) * D2 if cfg.penalty_poles > 0 else np.zeros((0, self.Q))
        self.cplx = st.pole_is_complex()
        # alpha layout per group: beta (Kg, Q) then omega (n_cplx_g, Q)
        self.alpha_slices = []
        off = 0
        for g in range(st.n_groups):
            nr, nc = st.orders[g]
            n = (nr + nc) * self.Q + nc * self.Q
            self.alpha_slices.append(slice(off, off + n))
            off += n
        self.n_alpha = off
        self._cache_alpha = None

    def unpack(self, alpha):
        """Per group: beta (Kg, Q), omega (Kg, Q) (zeros for real poles)."""
        out = []
        for g in range(self.st.n_groups):
            nr, nc = self.st.orders[g]
            a = alpha[self.alpha_slices[g]]
            beta = a[: (nr + nc) * self.Q].reshape(nr + nc, self.Q)
            om = np.zeros_like(beta)
            om[nr:] = a[(nr + nc) * self.Q :].reshape(nc, self.Q)
            out.append((beta, om))
        return out

    def pack(self, betas, omegas):
        parts = []
        for g in range(self.st.n_groups):
            nr, nc = self.st.orders[g]
            parts += [betas[g].ravel(), omegas[g][nr:].ravel()]
        return np.concatenate(parts)

    def _evaluate(self, alpha, want_jac):
        st, N, _Q = self.st, self.N, self.Q
        res_parts, jac_rows, coefs = [], [], {}
        for g, (beta, om_c) in enumerate(self.unpack(alpha)):
            cols_local, k0, k1 = _group_columns(st, g)
            cols_local = [(k - k0, m) for k, m in cols_local]
            cplx_g = self.cplx[k0:k1]
            sig_l = -np.exp(N @ beta.T)  # L, Kg
            om_l = N @ om_c.T
            if self.between is not None:
                Nv = self.between[1]
                sig_v, om_v = -np.exp(Nv @ beta.T), Nv @ om_c.T
            cache = {}
            for j in st.groups[g]:
                for si, (drop, outs) in enumerate(self.out_sets[j]):
                    # unweighted, the inputs of a group that share their lines share the design
                    wgt = None if self.W is None else self.W[j][:, :, outs[0]]
                    key = (self.S[j].tobytes(), drop) if wgt is None else (j, si)
                    if key not in cache:
                        terms = tuple(t and d not in drop for d, t in enumerate(st.terms))
                        phi = _state_columns(self.S[j], sig_l, om_l, cplx_g, cols_local)
                        poly = _poly_columns(self.S[j], terms)
                        between = None
                        if self.between is not None:
                            _, Nv, M, Wv, root_nu = self.between
                            phi_v = _state_columns(self.S[j], sig_v, om_v, cplx_g, cols_local)
                            between = (phi_v, Nv, M, None if Wv is None else Wv[j][:, :, outs[0]], root_nu)
                        As, scale = _linear_design(phi, poly, N, self.pen_lin, wgt, self.cfg.ridge, between)
                        U, solve = _range_basis(As)
                        n_pen = As.shape[0] - 2 * phi.shape[0] * phi.shape[1]  # roughness + ridge rows
                        cache[key] = (U, solve, scale, n_pen)
                    U, solve, scale, n_pen = cache[key]
                    Yj = self.Y[j][:, :, outs]
                    Yr = _real_rhs(Yj if wgt is None else Yj * wgt[:, :, None], n_pen)
                    UtY = U.T @ Yr
                    R = Yr - U @ UtY
                    c = solve(UtY) / scale[:, None]  # (n_columns * Q, n_outs), unscaled
                    coefs[(j, si)] = c
                    res_parts.append(R.T.ravel())  # rows ordered (output, row)
                    if want_jac:
                        vpts = None
                        if self.between is not None:
                            Wv = self.between[3]
                            vpts = (sig_v, om_v, None if Wv is None else Wv[j][:, :, outs[0]])
                        Jg = self._kaufman(j, g, c, U, sig_l, om_l, cplx_g, cols_local, n_pen, wgt, vpts)
                        Jfull = np.zeros((Jg.shape[0], self.n_alpha))
                        Jfull[:, self.alpha_slices[g]] = Jg
                        jac_rows.append(Jfull)
        # roughness penalty on the pole splines (constant Jacobian)
        if self.pen_pole.shape[0]:
            npen_b = self.n_alpha // self.Q
            Pp = np.kron(np.eye(npen_b), self.pen_pole)
            res_parts.append(Pp @ alpha)
            if want_jac:
                jac_rows.append(Pp)
        r = np.concatenate(res_parts)
        J = np.concatenate(jac_rows, axis=0) if want_jac else None
        return r, J, coefs

    def _kaufman(self, j, g, c, U, sig_l, om_l, cplx_g, cols_local, n_pen, wgt=None, vpts=None):
        """J ~ -P_perp (dPhi/dalpha) c for input j: (n_out * n_rows, n_alpha_g); ``wgt`` (L, F): the
        point weights of the design (None: 1); ``vpts`` (sig_v, om_v, w_v): the poles and the point
        weights at the cell centres when the between-samples rows are in the design."""
        s = self.S[j]
        V = self._dphi_c(s, self.N, sig_l, om_l, cplx_g, cols_local, c)  # na, L, F, no
        na, L, F, no = V.shape
        parts = [V if wgt is None else V * wgt[None, :, :, None]]
        if vpts is not None:
            sig_v, om_v, w_v = vpts
            _, Nv, M, _, root_nu = self.between
            Vv = self._dphi_c(s, Nv, sig_v, om_v, cplx_g, cols_local, c) - np.einsum("vl,alfo->avfo", M, V)
            parts.append(Vv * (root_nu if w_v is None else root_nu * w_v[None, :, :, None]))
        parts = [p.reshape(na, -1, no) for p in parts]
        n_rest = n_pen - sum(2 * p.shape[1] for p in parts[1:])  # roughness + ridge rows
        Vr = np.concatenate([parts[0].real, parts[0].imag] + [x for p in parts[1:] for x in (p.real, p.imag)]
                            + [np.zeros((na, n_rest, no))], axis=1)  # na, rows, no
        nrow = Vr.shape[1]
        Mx = Vr.transpose(1, 0, 2).reshape(nrow, na * no)
        Mx = Mx - U @ (U.T @ Mx)
        return -Mx.reshape(nrow, na, no).transpose(2, 0, 1).reshape(no * nrow, na)

    def _dphi_c(self, s, N, sig_l, om_l, cplx_g, cols_local, c):
        """(dPhi/dalpha) c at the points of N (P, Q) with poles sig_l, om_l (P, Kg): (na_g, P, F, no)."""
        Q = self.Q
        P = N.shape[0]
        Kg = sig_l.shape[1]
        n_st = len(cols_local)
        no = c.shape[1]  # the outputs of this design (a subset when entries are fixed)
        Cres = np.einsum("lq,mqo->lmo", N, c[: n_st * Q].reshape(n_st, Q, -1))  # P, n_st, no (residue values)
        dS, dW = pole_basis_derivs(
            s[None, :, None], sig_l[:, None, :], om_l[:, None, :], cplx_g[None, None, :]
        )
        Gs = np.zeros((Kg, P, s.size, no), complex)
        Gw = np.zeros_like(Gs)
        for col, (k, m) in enumerate(cols_local):
            Gs[k] += dS[:, :, k, m][:, :, None] * Cres[:, None, col, :]
            Gw[k] += dW[:, :, k, m][:, :, None] * Cres[:, None, col, :]
        nr = int(np.sum(~cplx_g))
        Vb = (sig_l.T[:, None, :, None, None] * N.T[None, :, :, None, None]) * Gs[:, None]  # Kg,Q,P,F,no
        Vw = N.T[None, :, :, None, None] * Gw[nr:, None]  # nc,Q,P,F,no
        return np.concatenate([Vb.reshape(-1, P, s.size, no), Vw.reshape(-1, P, s.size, no)], axis=0)

    def fun(self, alpha):
        r, _, _ = self._evaluate(alpha, False)
        return r

    def jac(self, alpha):
        # MINPACK asks for the Jacobian at the point whose residual it has: one evaluation gives both
        _, J, _ = self._evaluate(alpha, True)
        return J

    def coefficients(self, alpha) -> tuple:
        """Model coefficient arrays (beta, omega, C, A0, A1, A2) at alpha, denormalised."""
        st, Q = self.st, self.Q
        _, _, coefs = self._evaluate(alpha, False)
        beta = np.zeros((st.n_poles, Q))
        omega = np.zeros((st.n_poles, Q))
        for g, (b, o) in enumerate(self.unpack(alpha)):
            beta[st.pole_offset[g] : st.pole_offset[g + 1]] = b
            omega[st.pole_offset[g] : st.pole_offset[g + 1]] = o
        C = np.zeros((st.n_outputs, st.n_states, Q))
        Ad = np.zeros((3, st.n_outputs, st.n_inputs, Q))
        for (j, si), c in coefs.items():
            g = int(st.input_group[j])
            n_st = st.group_states(g)
            drop, outs = self.out_sets[j][si]
            cc = c.reshape(-1, Q, outs.size) * self.rms[None, None, outs, j]  # ncol, Q, n_outs
            s0 = int(st.state_offset[j])
            C[outs, s0 : s0 + n_st, :] = cc[:n_st].transpose(2, 0, 1)
            col = n_st
            for d in range(3):
                if st.terms[d] and d not in drop:
                    Ad[d, outs, j, :] = cc[col].T
                    col += 1
        for (d, o, j), v in self.fixed.items():  # partition of unity: all coefficients = the value
            Ad[d, o, j, :] = v
        return beta, omega, C, Ad[0], Ad[1], Ad[2]


def _per_condition_poles(data: FRFData, st: ModelStructure, cfg: FitConfig):
    """VF at every condition for every group, tracked. Returns list per group of (sig (L,K), om (L,K))."""
    H = np.asarray(data.H, dtype=np.complex128)
    W = data.omega_per_input()
    out = []
    for g in range(st.n_groups):
        nr, nc = st.orders[g]
        idx = list(st.groups[g])
        sig = np.zeros((H.shape[0], nr + nc))
        om = np.zeros_like(sig)
        for l in range(H.shape[0]):
            sig[l], om[l] = vector_fit(H[l][:, idx, :], W[idx], nr, nc, st.terms, cfg.vf_iterations)
        sig, om = track_poles(data.points, sig, om, nr, cfg.envelope)
        out.append((sig, om))
    return out


def _density_coefs(data: FRFData, N, pen) -> dict:
    """The density correction's coefficients ``f0_rho (n_out, Q)``, ``A0_rho (n_out, 6, Q)`` fitted as f0
    (conditions with NaN left out), or {} when the data has none (ModelCoefficients' zeros)."""
    if data.f0_rho is None or data.A0_rho is None:
        return {}
    L, no = data.H.shape[:2]
    Y = np.concatenate([np.asarray(data.f0_rho, float), np.asarray(data.A0_rho, float).reshape(L, -1)], 1)
    ok = np.all(np.isfinite(Y), axis=1)
    c = _spline_ls(N[ok], Y[ok], pen)  # (no + 6 no, Q)
    return {"f0_rho": np.ascontiguousarray(c[:no]),
            "A0_rho": np.ascontiguousarray(c[no:].reshape(no, N_RHO_IN, -1))}


def _consistent_trim(data: FRFData, N, pen, basis, st, co, inputs, weight):
    """Trim reference (x0, f0 coefficients) fitted jointly so that the model's steady loads at the fitted
    trim inputs are the sampled trim loads at every condition.

    The model's steady state at inputs x is ``f0(p) + H(0; p) (x - x0(p))``; fitted on their own, x0(p)
    misses the sampled trim inputs x0_n by the spline's least-squares residual, and a few hundredths of a
    degree of blade pitch are 100 N m of hub moment at the Bo-105's H(0), which f0(p) does not know about.
    Here the trim-input fields of ``inputs`` (the pitches) and f0 minimise, over the conditions n,
    ``|f0(p_n) - H0_n[:, inputs] (x0(p_n) - x0_n)[inputs] - f0_n|^2 + weight^2 |(x0(p_n) - x0_n)[inputs]|^2``
    plus the roughness penalty ``pen`` on each field (the x0 fields' scaled by ``weight``), with H0_n the
    identified model's steady gain at condition n. The other x0 fields (velocities, rates) are fitted on
    their own (``co.x0``). Returns (x0 (n_in, Q), f0 (n_out, Q))."""
    L, no = data.shape[:2]
    Q = N.shape[1]
    X0 = np.asarray(data.x0, float)
    F0 = np.asarray(data.f0, float)
    x0 = co.x0.copy()  # the other fields stay as fitted on their own (_trim_coefs)
    idx = [int(j) for j in inputs]
    k = len(idx)
    H0 = _model_frequency_response(basis, st, co, data.points, np.zeros(1, np.complex128))[..., 0].real
    G = H0[:, :, idx]  # (L, no, k)
    nu = (no + k) * Q
    n_pen = pen.shape[0]
    A = np.zeros((L * (no + k) + (no + k) * n_pen, nu))
    y = np.zeros(A.shape[0])
    r = 0
    for n in range(L):
        for i in range(no):
            A[r, i * Q:(i + 1) * Q] = N[n]
            for m in range(k):
                A[r, (no + m) * Q:(no + m + 1) * Q] = -G[n, i, m] * N[n]
            y[r] = F0[n, i] - G[n, i] @ X0[n, idx]
            r += 1
        for m in range(k):
            A[r, (no + m) * Q:(no + m + 1) * Q] = weight * N[n]
            y[r] = weight * X0[n, idx[m]]
            r += 1
    for j in range(no + k):
        sc = 1.0 if j < no else weight
        A[r:r + n_pen, j * Q:(j + 1) * Q] = sc * pen
        r += n_pen
    c, *_ = np.linalg.lstsq(A, y, rcond=None)
    f0 = np.ascontiguousarray(c[:no * Q].reshape(no, Q))
    x0[idx] = c[no * Q:].reshape(k, Q)
    return x0, f0


def _trim_reference(data: FRFData, N, pen, basis, st, co, cfg) -> ModelCoefficients:
    """``co`` with its trim reference refitted consistently when ``cfg.trim_inputs`` asks for it (and the
    data have x0 and f0); else ``co`` unchanged."""
    if cfg.trim_inputs is None or data.x0 is None or data.f0 is None:
        return co
    x0, f0 = _consistent_trim(data, N, pen, basis, st, co, cfg.trim_inputs, cfg.trim_weight)
    return dataclasses.replace(co, x0=x0, f0=f0)


def _trim_coefs(data: FRFData, N, pen):
    L, no, ni, nf = data.shape
    x0 = np.zeros((ni, N.shape[1])) if data.x0 is None else _spline_ls(N, np.asarray(data.x0, float), pen)
    f0 = np.zeros((no, N.shape[1])) if data.f0 is None else _spline_ls(N, np.asarray(data.f0, float), pen)
    return x0, f0


def _train_metrics(db: RotorDatabase, data: FRFData) -> dict:
    Hf = db.frequency_response(data.points, data.omega_per_input())
    H = np.asarray(data.H)
    J = _metrics.cifer_cost(Hf, H)
    eps = _metrics.relative_error(Hf, H)
    return {
        "J_pair_max": np.max(J, axis=0).tolist(),  # (n_out, n_in): worst condition per pair
        "J_ave": float(np.mean(J)),
        "J_max": float(np.max(J)),
        "rel_err_mean": float(np.mean(eps)),
        "rel_err_max": float(np.max(eps)),
    }


def _make_db(data, st, basis, co, metrics, prov):
    pn, pu, inn, iu, on, ou = data.names()
    return RotorDatabase(
        basis=basis,
        structure=st,
        coefs=co,
        param_names=pn,
        param_units=pu,
        input_names=inn,
        input_units=iu,
        output_names=on,
        output_units=ou,
        metrics=metrics,
        provenance=prov,
    )


def fit_global(data: FRFData, cfg: FitConfig | None = None) -> FitResult:
    """The global VarPro fit (see the module docstring). Returns the database and a report."""
    cfg = cfg or FitConfig()
    with blas_threads(cfg.blas_threads):
        return _fit_global(data, cfg)


def _fit_global(data: FRFData, cfg: FitConfig) -> FitResult:
    data.validate()
    st = _structure(data, cfg)
    fixed_terms_of(cfg, st.n_outputs, st.n_inputs)  # a bad entry fails before any work
    point_weights(np.ones((1, 1, 1)), cfg.relative_weight)  # so does a bad relative weight
    if not (math.isfinite(float(cfg.ridge)) and cfg.ridge >= 0.0):  # and a bad ridge
        raise ValueError(f"FitConfig.ridge must be finite and >= 0, got {cfg.ridge!r}")
    nu = float(cfg.penalty_response)  # and a bad between-samples weight
    if not (math.isfinite(nu) and nu >= 0.0):
        raise ValueError(f"FitConfig.penalty_response must be finite and >= 0, got {cfg.penalty_response!r}")
    if st.n_groups == 1:
        return _fit_one(data, cfg, st)
    return _fit_by_group(data, cfg, st)


def _fit_sub(job):
    """One pole group's problem (module-level: picklable for a process pool)."""
    sub, sub_cfg = job
    with blas_threads(sub_cfg.blas_threads):
        sst = _structure(sub, sub_cfg)
        return sst, _fit_one(sub, sub_cfg, sst)


def _fit_by_group(data: FRFData, cfg: FitConfig, st: ModelStructure) -> FitResult:
    """Pole groups partition the inputs and the states of an input see only its group's poles, so the
    problem separates: each group is fitted on its own inputs' responses (its own VarPro problem, the same
    cost terms), and the coefficients are assembled. Identical optimum, far smaller Jacobians."""
    t0 = time.perf_counter()
    basis = make_basis(data, cfg)
    Q = basis.n_total
    beta = np.zeros((st.n_poles, Q))
    omega = np.zeros((st.n_poles, Q))
    C = np.zeros((st.n_outputs, st.n_states, Q))
    Ad = np.zeros((3, st.n_outputs, st.n_inputs, Q))
    W = data.omega_per_input()
    fixed = fixed_terms_of(cfg, st.n_outputs, st.n_inputs)
    reports, cost0, cost1, nfev, status, n_alpha = [], 0.0, 0.0, 0, [], 0
    t_init = 0.0
    jobs = []
    for g in range(st.n_groups):
        idx = list(st.groups[g])
        sub = FRFData(points=data.points, omega=W[idx], H=np.asarray(data.H)[:, :, idx, :],
                      x0=None, f0=None)
        sub_fixed = {(d, o, idx.index(i)): v for (d, o, i), v in fixed.items() if i in idx}
        sub_cfg = dataclasses.replace(cfg, orders=(tuple(st.orders[g]),), groups="shared", workers=1,
                                      fixed_terms=sub_fixed or None)
        jobs.append((sub, sub_cfg))
    if cfg.workers > 1 and len(jobs) > 1:
        import concurrent.futures as cf
        import multiprocessing as mp

        with cf.ProcessPoolExecutor(max_workers=int(cfg.workers), mp_context=mp.get_context("spawn")) as ex:
            results = list(ex.map(_fit_sub, jobs))
    else:
        results = [_fit_sub(j) for j in jobs]
    for g, (sst, res) in enumerate(results):
        idx = list(st.groups[g])
        co = res.db.coefs
        k0, k1 = int(st.pole_offset[g]), int(st.pole_offset[g + 1])
        beta[k0:k1] = co.beta
        omega[k0:k1] = co.omega
        n_g = st.group_states(g)
        for m, j in enumerate(idx):
            s0, ss = int(st.state_offset[j]), int(sst.state_offset[m])
            C[:, s0:s0 + n_g, :] = co.C[:, ss:ss + n_g, :]
            Ad[0, :, j], Ad[1, :, j], Ad[2, :, j] = co.A0[:, m], co.A1[:, m], co.A2[:, m]
        mt = res.db.metrics
        cost0 += mt["cost_initial"]
        cost1 += mt["cost_final"]
        nfev = max(nfev, mt["nfev"])
        n_alpha += mt["n_alpha"]
        status.append(mt["status"])
        t_init += mt["init_time_s"]
        reports.append({"group": g, "inputs": idx, "message": res.report["message"], "nfev": mt["nfev"],
                        "cost_initial": mt["cost_initial"], "cost_final": mt["cost_final"]})
    N = tensor_design(basis, data.points)
    pen = np.sqrt(cfg.penalty_linear) * second_difference_penalty(basis) if cfg.penalty_linear > 0 else (
        np.zeros((0, Q)))
    x0, f0 = _trim_coefs(data, N, pen)
    co = ModelCoefficients(beta=beta, omega=omega, C=C, A0=Ad[0], A1=Ad[1], A2=Ad[2], f0=f0, x0=x0,
                           **_density_coefs(data, N, pen))
    co = _trim_reference(data, N, pen, basis, st, co, cfg)
    prov = {
        "method": "global variable projection (Gori et al. 2014, Eq. 2, App. A), one problem per pole group",
        "config": cfg.to_json(),
        "n_conditions": int(data.shape[0]),
        "n_frequencies": int(data.shape[3]),
    }
    db = _make_db(data, st, basis, co, {}, prov)
    m = _train_metrics(db, data)
    m.update({"cost_initial": float(cost0), "cost_final": float(cost1), "nfev": int(nfev),
              "n_alpha": int(n_alpha), "status": int(min(status)), "fit_time_s": time.perf_counter() - t0,
              "init_time_s": t_init,
              "n_linear_per_pair": (max(st.group_states(g) for g in range(st.n_groups)) + sum(st.terms)) * Q})
    db.metrics = m
    return FitResult(db=db, report={"metrics": m, "message": "; ".join(r["message"] for r in reports),
                                    "groups": reports})


def _fit_one(data: FRFData, cfg: FitConfig, st: ModelStructure) -> FitResult:
    """The VarPro fit of one coupled problem (all groups of ``st`` together)."""
    t0 = time.perf_counter()
    basis = make_basis(data, cfg)
    vp = _VarPro(data, st, basis, cfg)
    N = vp.N
    pen_fit = vp.pen_pole if vp.pen_pole.shape[0] else np.zeros((0, vp.Q))
    loci = _per_condition_poles(data, st, cfg)
    t_init = time.perf_counter() - t0
    betas, omegas = [], []
    floor = float(cfg.sigma_min)
    if not (math.isfinite(floor) and floor >= 0.0):
        raise ValueError(f"FitConfig.sigma_min must be finite and >= 0, got {cfg.sigma_min!r}")
    for sig, om in loci:
        betas.append(_spline_ls(N, np.log(np.maximum(-sig, 1.05 * floor)), pen_fit))
        omegas.append(_spline_ls(N, om, pen_fit))
    lower = np.full(vp.n_alpha, -np.inf)
    if floor > 0.0:
        bmin = math.log(floor)
        for b in betas:
            np.maximum(b, bmin + 0.05, out=b)
        for g in range(st.n_groups):
            nr, nc = st.orders[g]
            sl = vp.alpha_slices[g]
            lower[sl.start : sl.start + (nr + nc) * vp.Q] = bmin
    alpha0 = vp.pack(betas, omegas)
    r0 = vp.fun(alpha0)
    bounded = floor > 0.0
    sol = least_squares(
        vp.fun,
        alpha0,
        jac=vp.jac,
        bounds=(lower, np.inf) if bounded else (-np.inf, np.inf),
        method="trf" if bounded or r0.size < alpha0.size else "lm",
        x_scale="jac",
        ftol=cfg.tol,
        xtol=cfg.tol,
        gtol=cfg.tol,
        max_nfev=cfg.max_nfev,
        verbose=cfg.verbose,
    )
    beta, omega, C, A0, A1, A2 = vp.coefficients(sol.x)
    x0, f0 = _trim_coefs(data, N, vp.pen_lin)
    co = ModelCoefficients(beta=beta, omega=omega, C=C, A0=A0, A1=A1, A2=A2, f0=f0, x0=x0,
                           **_density_coefs(data, N, vp.pen_lin))
    co = _trim_reference(data, N, vp.pen_lin, basis, st, co, cfg)
    t_fit = time.perf_counter() - t0
    prov = {
        "method": "global variable projection (Gori et al. 2014, Eq. 2, App. A)",
        "config": cfg.to_json(),
        "n_conditions": int(data.shape[0]),
        "n_frequencies": int(data.shape[3]),
    }
    db = _make_db(data, st, basis, co, {}, prov)
    m = _train_metrics(db, data)
    m.update(
        {
            "cost_initial": float(0.5 * r0 @ r0),
            "cost_final": float(sol.cost),
            "nfev": int(sol.nfev),
            "n_alpha": int(alpha0.size),
            "n_linear_per_pair": int((st.n_states // st.n_inputs + sum(st.terms)) * vp.Q),
            "status": int(sol.status),
            "fit_time_s": t_fit,
            "init_time_s": t_init,
        }
    )
    db.metrics = m
    return FitResult(db=db, report={"metrics": m, "message": sol.message, "loci_init": loci})


class SequentialStateSpaceModel:
    """The sequential baseline with per-condition state-space realisations that have their own A, B, C.

    At each condition the per-condition fit (poles and residue matrices R_k) is realised minimally:
    Gilbert's realisation per pole (R_k = U S V^H by SVD, C_k = U sqrt(S), B_k = sqrt(S) V^H, complex
    pairs in real 2x2 form) — ``realisation="minimal"`` — or, further, in balanced coordinates
    (square-root balancing with the controllability and observability Gramians) — ``"balanced"``, the
    fully populated A, B, C a per-condition identification typically delivers. The entries of A, B, C and
    of A0..A2 are then fitted with the same tensor b-splines. Nothing aligns the realisations across
    conditions, as when each condition is identified on its own (Gori et al. 2014, App. A: "B and C are not
    uniquely defined ... accurate interpolation is not achievable").
    ``A (n, n, Q)``, ``B (n, n_in, Q)``, ``C (n_out, n, Q)`` real coefficients.
    """

    def __init__(self, basis, structure, A, B, C, A0, A1, A2, realisation):
        self.basis, self.structure, self.realisation = basis, structure, realisation
        self.A, self.B, self.C = A, B, C
        self.Ad = (A0, A1, A2)

    def frequency_response(self, points, omega):
        st = self.structure
        N = tensor_design(self.basis, points)
        w = np.asarray(omega, dtype=float)
        S = np.broadcast_to(1j * (w if w.ndim == 2 else w[None]), (st.n_inputs, w.shape[-1]))
        n = self.A.shape[0]
        out = np.zeros((N.shape[0], st.n_outputs, st.n_inputs, S.shape[1]), complex)
        for d in range(3):
            if st.terms[d]:
                out += np.einsum("oiq,lq->loi", self.Ad[d], N)[..., None] * S[None, None] ** d
        for l in range(N.shape[0]):
            A, B, C = self.A @ N[l], self.B @ N[l], self.C @ N[l]
            for j in range(st.n_inputs):
                X = np.linalg.solve(
                    S[j][:, None, None] * np.eye(n)[None] - A[None],
                    np.broadcast_to(B[:, j], (S.shape[1], n))[..., None],
                )
                out[l, :, j, :] += C @ X[..., 0].T
        return out


def _gilbert_realisation(poles, residues, tol=1e-8):
    """Real minimal realisation of sum_k R_k/(s - l_k) (+ conj for complex l_k): (A, B, C)."""
    Ab, Bb, Cb = [], [], []
    for lk, Rk in zip(poles, residues, strict=False):
        U, sv, Vh = np.linalg.svd(Rk, full_matrices=False)
        r = max(1, int(np.sum(sv > tol * sv[0])))
        c = U[:, :r] * np.sqrt(sv[:r])
        b = np.sqrt(sv[:r])[:, None] * Vh[:r]
        if abs(lk.imag) == 0.0:
            Ab.append(np.eye(r) * lk.real)
            Bb.append(b.real)
            Cb.append(c.real)
        else:  # z = x1 + i x2, z' = l z + b u, y = 2 Re(c z)
            blk = np.array([[lk.real, -lk.imag], [lk.imag, lk.real]])
            Ab.append(np.kron(np.eye(r), blk))
            Bb.append(np.stack([b.real, b.imag], axis=1).reshape(2 * r, -1))
            Cb.append(np.stack([2 * c.real, -2 * c.imag], axis=2).reshape(c.shape[0], 2 * r))
    from scipy.linalg import block_diag

    return block_diag(*Ab), np.vstack(Bb), np.hstack(Cb)


def _balance(A, B, C):
    """Square-root balanced realisation (Laub et al. 1987)."""
    from scipy.linalg import cholesky, solve_continuous_lyapunov, svd

    Wc = solve_continuous_lyapunov(A, -B @ B.T)
    Wo = solve_continuous_lyapunov(A.T, -C.T @ C)
    Lc = cholesky(Wc, lower=True)
    Lo = cholesky(Wo, lower=True)
    U, hsv, Vt = svd(Lo.T @ Lc)
    T = Lc @ Vt.T / np.sqrt(hsv)
    Ti = (U / np.sqrt(hsv)).T @ Lo.T
    return Ti @ A @ T, Ti @ B, C @ T


def fit_sequential(data: FRFData, cfg: FitConfig | None = None, realisation: str = "balanced") -> FitResult:
    """Baseline: fit each condition alone (VF poles, then its own residues and A0, A1, A2), then fit the
    same b-splines to the per-condition values of beta = log(-sigma), omega and the matrices.

    ``realisation="balanced"`` or ``"minimal"``: each condition gets its own A, B and C
    (:class:`SequentialStateSpaceModel`, the paper's sequential procedure; ``FitResult.db`` is that model,
    with ``frequency_response``). ``"modal"``: the realisation of
    :mod:`rotor_db.model` (fixed B, tracked poles), so only the objective differs from the global fit;
    ``FitResult.db`` is then a :class:`RotorDatabase`."""
    if realisation not in ("balanced", "minimal", "modal"):
        raise ValueError(
            f"fit_sequential: realisation must be 'balanced', 'minimal' or 'modal', got {realisation!r}"
        )
    cfg = cfg or FitConfig()
    with blas_threads(cfg.blas_threads):
        return _fit_sequential(data, cfg, realisation)


def _fit_sequential(data: FRFData, cfg: FitConfig, realisation: str) -> FitResult:
    if cfg.fixed_terms:
        raise ValueError("fit_sequential: FitConfig.fixed_terms is supported by fit_global only")
    if cfg.relative_weight:
        raise ValueError("fit_sequential: FitConfig.relative_weight is supported by fit_global only")
    if cfg.ridge:
        raise ValueError("fit_sequential: FitConfig.ridge is supported by fit_global only")
    if cfg.penalty_response:
        raise ValueError("fit_sequential: FitConfig.penalty_response is supported by fit_global only")
    data.validate()
    t0 = time.perf_counter()
    st = _structure(data, cfg)
    basis = make_basis(data, cfg)
    N = tensor_design(basis, data.points)
    Q = N.shape[1]
    D2 = second_difference_penalty(basis)
    pen = np.sqrt(cfg.penalty_linear) * D2 if cfg.penalty_linear > 0 else np.zeros((0, Q))
    loci = _per_condition_poles(data, st, cfg)
    H = np.asarray(data.H, dtype=np.complex128)
    L = H.shape[0]
    S = 1j * data.omega_per_input()
    beta = np.zeros((st.n_poles, Q))
    omega = np.zeros((st.n_poles, Q))
    C_l = np.zeros((L, st.n_outputs, st.n_states))
    Ad_l = np.zeros((3, L, st.n_outputs, st.n_inputs))
    cplx = st.pole_is_complex()
    one = np.ones((1, 1))
    for g, (sig, om) in enumerate(loci):
        k0, k1 = int(st.pole_offset[g]), int(st.pole_offset[g + 1])
        beta[k0:k1] = _spline_ls(N, np.log(-sig), np.zeros((0, Q)))
        omega[k0:k1] = _spline_ls(N, om, np.zeros((0, Q)))
        cols_local, _, _ = _group_columns(st, g)
        cols_local = [(k - k0, m) for k, m in cols_local]
        n_st = len(cols_local)
        for l in range(L):
            for j in st.groups[g]:
                phi = _state_columns(S[j], sig[l][None], om[l][None], cplx[k0:k1], cols_local)
                poly = _poly_columns(S[j], st.terms)
                As, scale = _linear_design(phi, poly, one, np.zeros((0, 1)))
                Y = np.transpose(H[l, :, j, :], (1, 0))[None]  # 1,F,no
                c, *_ = np.linalg.lstsq(As, _real_rhs(Y, 0), rcond=None)
                c = c / scale[:, None]
                s0 = int(st.state_offset[j])
                C_l[l, :, s0 : s0 + n_st] = c[:n_st].T
                col = n_st
                for d in range(3):
                    if st.terms[d]:
                        Ad_l[d, l, :, j] = c[col]
                        col += 1
    Ad = [_spline_ls(N, Ad_l[d].reshape(L, -1), pen).reshape(st.n_outputs, st.n_inputs, Q) for d in range(3)]
    if realisation in ("minimal", "balanced"):
        if st.n_groups != 1:
            raise ValueError("fit_sequential: the minimal/balanced baselines need one shared pole group")
        R_l = np.zeros((st.n_poles, L, st.n_outputs, st.n_inputs), complex)
        for j, k, s0, cx in st.blocks():
            R_l[k, :, :, j] = C_l[:, :, s0] + (1j * C_l[:, :, s0 + 1] if cx else 0.0)
        sig, om = loci[0]
        real = []
        for l in range(L):
            A, B, C = _gilbert_realisation(sig[l] + 1j * om[l], R_l[:, l])
            if realisation == "balanced":
                A, B, C = _balance(A, B, C)
            real.append((A, B, C))
        n = min(r[0].shape[0] for r in real)
        if any(r[0].shape[0] != n for r in real):
            raise ValueError("fit_sequential: the per-condition minimal orders differ; cannot interpolate")
        fitm = lambda X: _spline_ls(N, np.array(X).reshape(L, -1), pen)
        Am = fitm([r[0] for r in real]).reshape(n, n, Q)
        Bm = fitm([r[1] for r in real]).reshape(n, st.n_inputs, Q)
        Cm = fitm([r[2] for r in real]).reshape(st.n_outputs, n, Q)
        model = SequentialStateSpaceModel(basis, st, Am, Bm, Cm, *Ad, realisation=realisation)
        Hf = model.frequency_response(data.points, data.omega)
        m = {
            "J_ave": float(np.mean(_metrics.cifer_cost(Hf, H))),
            "rel_err_max": float(np.max(_metrics.relative_error(Hf, H))),
            "fit_time_s": time.perf_counter() - t0,
            "n_states_minimal": int(n),
        }
        return FitResult(db=model, report={"metrics": m, "loci_init": loci})
    C = _spline_ls(N, C_l.reshape(L, -1), pen).reshape(st.n_outputs, st.n_states, Q)
    x0, f0 = _trim_coefs(data, N, pen)
    co = ModelCoefficients(beta=beta, omega=omega, C=C, A0=Ad[0], A1=Ad[1], A2=Ad[2], f0=f0, x0=x0,
                           **_density_coefs(data, N, pen))
    prov = {
        "method": "sequential: per-condition vector fitting, then b-spline fit of the matrices",
        "config": cfg.to_json(),
    }
    db = _make_db(data, st, basis, co, {}, prov)
    m = _train_metrics(db, data)
    m["fit_time_s"] = time.perf_counter() - t0
    db.metrics = m
    return FitResult(db=db, report={"metrics": m, "loci_init": loci})


def residue_fit(H, omega, sigma, omega_poles, n_real: int, terms=(True, True, True), mask=None):
    """The response of one input fitted at ONE condition for given poles: residues and feedthrough terms
    by linear least squares. ``H (n_out, n_f)`` complex, ``omega (n_f,)`` [rad/s], the poles as
    :func:`vector_fit` returns them (``n_real`` real first, then the upper members of the pairs); ``mask``
    (n_f,) bool selects the frequencies fitted (default all). Returns the fitted response (n_out, n_f) at
    every frequency."""
    H = np.asarray(H, dtype=np.complex128)
    s = 1j * np.asarray(omega, dtype=float)
    k = len(sigma)
    cplx = np.array([False] * n_real + [True] * (k - n_real))
    cols = [(i, m) for i in range(k) for m in ((0, 1) if cplx[i] else (0,))]
    sg, om = np.asarray(sigma, float)[None], np.asarray(omega_poles, float)[None]
    phi = _state_columns(s, sg, om, cplx, cols)[0]
    full = np.concatenate([phi, _poly_columns(s, terms)], axis=1)
    use = slice(None) if mask is None else np.asarray(mask, dtype=bool)
    a = full[use]
    b = H[:, use].T
    c, *_ = np.linalg.lstsq(np.concatenate([a.real, a.imag]), np.concatenate([b.real, b.imag]), rcond=None)
    return (full @ c).T


def select_order(
    data: FRFData,
    candidates,
    holdout_every: int = 5,
    terms=(True, True, True),
    vf_iterations=12,
    J_floor: float = 1.0,
):
    """Model-order selection by per-condition vector fitting (docs/identification.md, data-quality gates).

    Every ``holdout_every``-th frequency is held out; for each candidate (n_real, n_complex) of one shared
    pole group, J_ave is reported on the training and on the held-out frequencies (averaged over pairs and
    conditions). The chosen order is the first whose held-out J_ave is below ``J_floor`` (default 1, far
    below CIFER's "indistinguishable" 50: noise-free data keep improving with order) or after which one
    more candidate lowers held-out J_ave by less than 10 %.
    Returns {"table": [...], "chosen": (n_real, n_complex)}.
    """
    data.validate()
    with blas_threads(1):
        return _select_order(data, candidates, holdout_every, terms, vf_iterations, J_floor)


def _select_order(data, candidates, holdout_every, terms, vf_iterations, J_floor):
    H = np.asarray(data.H, dtype=np.complex128)
    L, no, ni, nf = H.shape
    W = data.omega_per_input()
    mask = np.ones(nf, bool)
    if holdout_every > 1:
        mask[holdout_every // 2 :: holdout_every] = False
    table = []
    for nr, nc in candidates:
        Jt, Jh = [], []
        for l in range(L):
            sig, om = vector_fit(H[l][:, :, mask], W[:, mask], nr, nc, terms, vf_iterations)
            st = ModelStructure.shared(ni, no, nr, nc, terms)
            Hf = np.zeros_like(H[l])
            for j in range(ni):
                Hf[:, j, :] = residue_fit(H[l, :, j, :], W[j], sig, om, nr, st.terms, mask)
            J = _metrics.cifer_cost(Hf, H[l])
            Jt.append(np.mean(_metrics.cifer_cost(Hf[..., mask], H[l][..., mask])))
            Jh.append(
                np.mean(_metrics.cifer_cost(Hf[..., ~mask], H[l][..., ~mask]))
                if np.any(~mask)
                else np.mean(J)
            )
        table.append(
            {
                "n_real": nr,
                "n_complex": nc,
                "n_states_per_input": nr + 2 * nc,
                "J_ave_train": float(np.mean(Jt)),
                "J_ave_holdout": float(np.mean(Jh)),
            }
        )
    chosen = (table[-1]["n_real"], table[-1]["n_complex"])
    for a, b in zip(table[:-1], table[1:], strict=False):
        if (
            a["J_ave_holdout"] <= J_floor
            or (a["J_ave_holdout"] - b["J_ave_holdout"]) < 0.1 * a["J_ave_holdout"]
        ):
            chosen = (a["n_real"], a["n_complex"])
            break
    return {"table": table, "chosen": chosen, "holdout_every": holdout_every}
