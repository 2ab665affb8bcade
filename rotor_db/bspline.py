"""Tensor-product b-splines over N parameters: clamped, non-uniform knots, any degree.

Reference: Piegl & Tiller, *The NURBS Book* (2nd ed.), algorithms A2.1 (find span), A2.2 (basis
functions) and A2.3 (basis functions and derivatives); de Boor, *A Practical Guide to Splines*.

A 1-D basis of degree ``k`` on a knot vector ``t`` (length ``m``) has ``n = m - k - 1`` functions. We only
use *clamped* knot vectors: the first and the last knot repeated ``k + 1`` times, so the spline takes the
end coefficients at the ends of the envelope and the basis is a partition of unity on
``[t[k], t[n]]``. Interior knots may be anywhere (non-uniform), so samples can concentrate where the
response changes fast.

Evaluation outside ``[t[k], t[n]]`` is never done: the point is clamped to the interval and the caller is
told (``clamped`` flag). Nothing extrapolates.

Tensor ordering: the tensor basis index is C-ordered over the parameters (the last parameter varies
fastest), i.e. ``idx = ((i0 * n1) + i1) * n2 + i2 ...``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit

__all__ = [
    "clamped_knots",
    "validate_knots",
    "find_span",
    "basis_funs",
    "basis_funs_ders",
    "basis_matrix",
    "TensorBasis",
    "make_tensor_basis",
    "tensor_design",
    "second_difference_penalty",
]


def clamped_knots(breakpoints, degree: int) -> np.ndarray:
    """Clamped knot vector from strictly increasing breakpoints (ends repeated ``degree + 1`` times).

    ``breakpoints = [lo, b1, ..., hi]`` gives ``len(breakpoints) + degree - 1`` basis functions.
    """
    b = np.asarray(breakpoints, dtype=np.float64).ravel()
    if degree < 0 or int(degree) != degree:
        raise ValueError(f"b-spline degree must be a non-negative integer, got {degree!r}")
    if b.size < 2:
        raise ValueError(f"b-spline breakpoints need at least 2 values (lo, hi), got {b.size}")
    if not np.all(np.isfinite(b)):
        raise ValueError(f"b-spline breakpoints must be finite, got {b.tolist()}")
    if np.any(np.diff(b) <= 0.0):
        raise ValueError(f"b-spline breakpoints must be strictly increasing, got {b.tolist()}")
    k = int(degree)
    return np.concatenate([np.full(k, b[0]), b, np.full(k, b[-1])])


def validate_knots(knots, degree: int, where: str = "knots") -> np.ndarray:
    """Check a clamped knot vector; return it as float64. Raises ValueError naming ``where``."""
    t = np.asarray(knots, dtype=np.float64).ravel()
    k = int(degree)
    if k < 0:
        raise ValueError(f"{where}: degree must be >= 0, got {degree}")
    if t.size < 2 * (k + 1):
        raise ValueError(
            f"{where}: a degree-{k} clamped knot vector needs >= {2 * (k + 1)} knots, got {t.size}"
        )
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{where}: knots must be finite")
    if np.any(np.diff(t) < 0.0):
        raise ValueError(f"{where}: knots must be non-decreasing, got {t.tolist()}")
    if np.any(t[: k + 1] != t[0]) or np.any(t[-(k + 1) :] != t[-1]):
        raise ValueError(f"{where}: knots must be clamped (first and last repeated {k + 1} times)")
    if t[-1] <= t[0]:
        raise ValueError(f"{where}: empty knot span [{t[0]}, {t[-1]}]")
    # an interior knot of multiplicity > k would make the spline discontinuous
    vals, counts = np.unique(t[k + 1 : t.size - k - 1], return_counts=True)
    if vals.size and (np.any(counts > max(k, 1)) or np.any(vals <= t[0]) or np.any(vals >= t[-1])):
        raise ValueError(
            f"{where}: interior knots must lie strictly inside and have multiplicity <= {max(k, 1)}"
        )
    return t


@njit
def find_span(knots, degree, x):
    """Span index i with t[i] <= x < t[i+1] (A2.1); x = t[n] maps to the last non-empty span.

    ``x`` must already be inside ``[t[degree], t[n]]`` (the caller clamps).
    """
    n = knots.shape[0] - degree - 1
    if x >= knots[n]:
        return n - 1
    if x <= knots[degree]:
        return degree
    lo = degree
    hi = n
    mid = (lo + hi) // 2
    while x < knots[mid] or x >= knots[mid + 1]:
        if x < knots[mid]:
            hi = mid
        else:
            lo = mid
        mid = (lo + hi) // 2
    return mid


@njit
def basis_funs(knots, degree, span, x, left, right, out):
    """The ``degree + 1`` non-zero basis values N[span-degree .. span](x) into ``out`` (A2.2).

    ``left``, ``right``, ``out``: preallocated float64 work arrays of length >= degree + 1. No allocation.
    """
    out[0] = 1.0
    for j in range(1, degree + 1):
        left[j] = x - knots[span + 1 - j]
        right[j] = knots[span + j] - x
        saved = 0.0
        for r in range(j):
            temp = out[r] / (right[r + 1] + left[j - r])
            out[r] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        out[j] = saved


@njit
def basis_funs_ders(knots, degree, span, x, nder, ders):
    """Non-zero basis values and derivatives up to order ``nder`` (A2.3) into ``ders[0..nder, 0..degree]``.

    Offline use (it allocates its small work arrays).
    """
    p = degree
    ndu = np.zeros((p + 1, p + 1))
    left = np.zeros(p + 1)
    right = np.zeros(p + 1)
    a = np.zeros((2, p + 1))
    ndu[0, 0] = 1.0
    for j in range(1, p + 1):
        left[j] = x - knots[span + 1 - j]
        right[j] = knots[span + j] - x
        saved = 0.0
        for r in range(j):
            ndu[j, r] = right[r + 1] + left[j - r]
            temp = ndu[r, j - 1] / ndu[j, r]
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved
    for i in range(nder + 1):
        for j in range(p + 1):
            ders[i, j] = 0.0
    for j in range(p + 1):
        ders[0, j] = ndu[j, p]
    for r in range(p + 1):
        s1 = 0
        s2 = 1
        a[0, 0] = 1.0
        for k in range(1, min(nder, p) + 1):
            d = 0.0
            rk = r - k
            pk = p - k
            if r >= k:
                a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                d = a[s2, 0] * ndu[rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                d += a[s2, j] * ndu[rk + j, pk]
            if r <= pk:
                a[s2, k] = -a[s1, k - 1] / ndu[pk + 1, r]
                d += a[s2, k] * ndu[r, pk]
            ders[k, r] = d
            s1, s2 = s2, s1
    fac = float(p)
    for k in range(1, min(nder, p) + 1):
        for j in range(p + 1):
            ders[k, j] *= fac
        fac *= p - k


@njit
def _basis_matrix_kernel(knots, degree, x, nder, out):
    n_x = x.shape[0]
    ders = np.zeros((nder + 1, degree + 1))
    lo = knots[degree]
    hi = knots[knots.shape[0] - degree - 1]
    for i in range(n_x):
        xi = min(max(x[i], lo), hi)
        span = find_span(knots, degree, xi)
        basis_funs_ders(knots, degree, span, xi, nder, ders)
        for j in range(degree + 1):
            out[i, span - degree + j] = ders[nder, j]


def basis_matrix(knots, degree: int, x, deriv: int = 0) -> np.ndarray:
    """Dense 1-D collocation matrix ``M[i, j] = d^deriv N_j / dx^deriv (x_i)``, x clamped to the span.

    Derivatives of order > degree are zero. Shape (len(x), n_basis).
    """
    t = validate_knots(knots, degree)
    xv = np.atleast_1d(np.asarray(x, dtype=np.float64)).ravel()
    if not np.all(np.isfinite(xv)):
        raise ValueError("basis_matrix: x contains NaN or infinity")
    n = t.size - degree - 1
    out = np.zeros((xv.size, n))
    if deriv > degree:
        return out
    _basis_matrix_kernel(t, int(degree), xv, int(deriv), out)
    return out


class TensorBasis(NamedTuple):
    """A tensor-product b-spline basis in a kernel-friendly packed form (float64/int64 arrays only).

    ``knots``: all knot vectors concatenated; ``knot_off[d]:knot_off[d+1]`` is parameter d's vector.
    ``degree[d]``, ``n_basis[d]``, envelope ``lo[d] = t_d[degree]``, ``hi[d] = t_d[n_d]``.
    ``n_total = prod(n_basis)``; ``n_nonzero = prod(degree + 1)`` (the non-zero tensor functions at a point).
    """

    knots: np.ndarray
    knot_off: np.ndarray
    degree: np.ndarray
    n_basis: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    n_total: int
    n_nonzero: int

    @property
    def n_params(self) -> int:
        return int(self.degree.shape[0])

    def knot_vector(self, d: int) -> np.ndarray:
        return self.knots[self.knot_off[d] : self.knot_off[d + 1]]


def make_tensor_basis(knot_vectors, degrees) -> TensorBasis:
    """Pack per-parameter clamped knot vectors and degrees into a :class:`TensorBasis`."""
    kv = [np.asarray(k, dtype=np.float64) for k in knot_vectors]
    degs = [int(d) for d in np.atleast_1d(degrees)]
    if len(kv) == 0:
        raise ValueError("tensor basis: at least one parameter is needed")
    if len(degs) == 1 and len(kv) > 1:
        degs = degs * len(kv)
    if len(degs) != len(kv):
        raise ValueError(f"tensor basis: {len(kv)} knot vectors but {len(degs)} degrees")
    kv = [validate_knots(k, d, where=f"knots[{i}]") for i, (k, d) in enumerate(zip(kv, degs, strict=False))]
    off = np.zeros(len(kv) + 1, dtype=np.int64)
    off[1:] = np.cumsum([k.size for k in kv])
    nb = np.array([k.size - d - 1 for k, d in zip(kv, degs, strict=False)], dtype=np.int64)
    deg = np.array(degs, dtype=np.int64)
    lo = np.array([k[d] for k, d in zip(kv, degs, strict=False)])
    hi = np.array([k[k.size - d - 1] for k, d in zip(kv, degs, strict=False)])
    return TensorBasis(
        knots=np.concatenate(kv),
        knot_off=off,
        degree=deg,
        n_basis=nb,
        lo=lo,
        hi=hi,
        n_total=int(np.prod(nb)),
        n_nonzero=int(np.prod(deg + 1)),
    )


def clamp_points(basis: TensorBasis, points) -> tuple[np.ndarray, np.ndarray]:
    """Clamp (n_pts, n_par) points to the envelope; return (clamped, mask of clamped entries)."""
    P = np.atleast_2d(np.asarray(points, dtype=np.float64))
    if P.shape[1] != basis.n_params:
        raise ValueError(f"points have {P.shape[1]} parameters, the basis has {basis.n_params}")
    Pc = np.clip(P, basis.lo, basis.hi)
    return Pc, Pc != P


def tensor_design(basis: TensorBasis, points, deriv=None) -> np.ndarray:
    """Dense tensor collocation matrix (n_pts, n_total); points are clamped to the envelope.

    ``deriv``: optional per-parameter derivative orders (e.g. ``(1, 0)`` for d/dp0).
    """
    Pc, _ = clamp_points(basis, points)
    nd = basis.n_params
    dv = [0] * nd if deriv is None else [int(v) for v in deriv]
    M = np.ones((Pc.shape[0], 1))
    for d in range(nd):
        Md = basis_matrix(basis.knot_vector(d), int(basis.degree[d]), Pc[:, d], dv[d])
        M = (M[:, :, None] * Md[:, None, :]).reshape(Pc.shape[0], -1)
    return M


def second_difference_penalty(basis: TensorBasis) -> np.ndarray:
    """Rows of second differences of the tensor coefficients along each parameter (roughness penalty).

    Shape (n_rows, n_total). Parameters with fewer than 3 basis functions contribute nothing.
    """
    nb = [int(v) for v in basis.n_basis]
    rows = []
    for d in range(len(nb)):
        if nb[d] < 3:
            continue
        D2 = np.diff(np.eye(nb[d]), n=2, axis=0)
        mats = [np.eye(n) for n in nb]
        mats[d] = D2
        K = mats[0]
        for m in mats[1:]:
            K = np.kron(K, m)
        rows.append(K)
    if not rows:
        return np.zeros((0, basis.n_total))
    return np.vstack(rows)
