"""Peters–He finite-state wake (dynamic inflow with radial shapes and higher harmonics): an option of the
full model (``ModelOptions.inflow = "peters-he"``); the default inflow stays Pitt–Peters (``inflow.py``).

Model (Peters & He 1991, JAHS 36(3); Peters & He 1995, J. Aircraft 32(2), "Finite state induced flow
models part II"; Peters, Boyd & He 1989, JAHS 34(4)). Induced inflow, non-dimensional with Omega R, down
through the disc, r = r/R, psi from the tail in the direction of rotation (as ``inflow.py``):

    lambda(r, psi) = sum_r sum_j phi_j^r(r) [alpha_j^r cos(r psi) + beta_j^r sin(r psi)],
    j = r+1, r+3, ... <= max_power + 1,  r = 0 .. max_harmonic,

with the radial shapes (the associated Legendre functions of nu = sqrt(1 - r^2) divided by nu)

    phi_j^r(r) = sqrt((2j+1) H_j^r)
                 sum_{q=r,r+2..j-1} r^q (-1)^((q-r)/2) (j+q)!! / ((q-r)!! (q+r)!! (j-q-1)!!),
    H_n^m = (n+m-1)!! (n-m-1)!! / ((n+m)!! (n-m)!!),

orthonormal with the weight nu r on [0, 1]. In non-dimensional time Omega t, in hub-wind axes
(psi' = psi - psi_w, as Pitt–Peters; the harmonic r rotates by r psi_w):

    K alpha' + V (L^c)^-1 alpha = tau^c / 2,     K beta' + V (L^s)^-1 beta = tau^s / 2,

- apparent mass K = diag(K_n^m), K_n^m = (2/pi) H_n^m;
- V = diag(V_T for the (0, 1) state, V for every other), the Pitt–Peters mass-flow parameters;
- L^c_{(r j)(m n)} = [X^|m-r| + (-1)^min(r,m) X^(m+r)] Gamma_jn^rm (r >= 1), X^m Gamma_jn^0m (r = 0),
  L^s = [X^|m-r| - (-1)^min(r,m) X^(m+r)] Gamma_jn^rm, X = tan(chi/2), chi the wake skew;
- Gamma_jn^rm = (-1)^((n+j-2r)/2) 2 sqrt((2n+1)(2j+1)) / (sqrt(H_n^m H_j^r) (j+n)(j+n+2)((j-n)^2-1))
  for r + m even, (pi/2) sgn(r-m) / (sqrt(H_n^m H_j^r) sqrt((2n+1)(2j+1))) for r + m odd and
  |j - n| = 1, 0 otherwise (the odd constant checked against the exact skewed potential flow of the
  elliptic loading, whose first harmonic is (pi/2) tan(chi/2) r cos(psi) times its centre inflow);
- generalised forces tau^0c_n = (1/2pi) sum_blades int L phi_n^0 dr, tau^mc_n = (1/pi) sum int L
  phi_n^m cos(m psi_b) dr, tau^ms_n likewise with sin, L the aerodynamic force per unit span along the
  shaft (up) / (rho Omega^2 R^3).

In axial flow (X = 0) Gamma is the inverse of the Gram matrix int phi_j phi_n r dr of the shapes: the
model is the Galerkin form of the exact linear actuator disc, whose inflow is the local disc loading
over 2 rho V (tests: ``tests/sim/rotor/aeroelastic/test_peters_he.py``). With one shape per harmonic
(max_harmonic = max_power = 1) it has the Pitt–Peters structure exactly (the same apparent masses
8/(3 pi) and 16/(45 pi) and the same dependence of every L entry on the skew); its constants are the
exact potential-flow ones where Pitt–Peters uses momentum theory's.

:func:`layout` builds the constant arrays (Python, once); :func:`peters_he_derivs` is the kernel. The
state order is every cosine state (r = 0 first) in (r, j) order, then every sine state (r >= 1).
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit

__all__ = [
    "PetersHeLayout",
    "layout",
    "double_factorial",
    "h_coefficient",
    "radial_shape",
    "gamma",
    "peters_he_derivs",
    "workspace_size",
    "DEFAULT_MAX_HARMONIC",
    "DEFAULT_MAX_POWER",
]

DEFAULT_MAX_HARMONIC = 5
"""Harmonics 0..5 of the disc loading: a blade sees the fixed-frame inflow harmonic r at r/rev, so 3, 4
and 5/rev inflow needs r up to 5 (the N_b - 1, N_b, N_b + 1 per rev of the four-bladed rotor)."""
DEFAULT_MAX_POWER = 6
"""Highest power of r in the inflow shapes (j <= 7): 4, 3, 3, 2, 2, 1 radial shapes for r = 0..5, 26
states in all."""


def double_factorial(n: int) -> int:
    """n!! for integers (1 for n <= 0)."""
    return math.prod(range(n, 0, -2)) if n > 0 else 1


def h_coefficient(n: int, m: int) -> float:
    """H_n^m = (n+m-1)!! (n-m-1)!! / ((n+m)!! (n-m)!!) (exact rational arithmetic, then float)."""
    df = double_factorial
    return float(Fraction(df(n + m - 1) * df(n - m - 1), df(n + m) * df(n - m)))


def radial_shape(j: int, r: int, x) -> np.ndarray:
    """phi_j^r(x) at x = r/R (module docstring)."""
    df = double_factorial
    x = np.asarray(x, dtype=float)
    s = np.zeros_like(x)
    for q in range(r, j, 2):
        c = Fraction((-1) ** ((q - r) // 2) * df(j + q), df(q - r) * df(q + r) * df(j - q - 1))
        s = s + float(c) * x**q
    return math.sqrt((2 * j + 1) * h_coefficient(j, r)) * s


def gamma(r: int, j: int, m: int, n: int) -> float:
    """Gamma_jn^rm of the L matrix (module docstring): row state (r, j), column state (m, n)."""
    hh = math.sqrt(h_coefficient(n, m) * h_coefficient(j, r))
    if (r + m) % 2 == 0:
        sign = -1.0 if ((n + j - 2 * r) // 2) % 2 else 1.0
        return (
            sign
            * 2.0
            * math.sqrt((2 * n + 1) * (2 * j + 1))
            / (hh * (j + n) * (j + n + 2) * ((j - n) ** 2 - 1))
        )
    if abs(j - n) == 1:
        return 0.5 * math.pi * float(np.sign(r - m)) / (hh * math.sqrt((2 * n + 1) * (2 * j + 1)))
    return 0.0


class PetersHeLayout(NamedTuple):
    """Constant arrays of a Peters–He model (kernel input, see the module docstring).

    ``harm`` (n,) int64 harmonic r of each state, ``radial`` (n,) int64 index j, ``is_sin`` (n,) int64;
    ``n0`` r = 0 states, ``nc`` cosine states (first), ``ns`` sine states; ``K`` (n,) apparent mass;
    ``gamma_c`` (nc, nc), ``gamma_s`` (ns, ns); X-power structure ``e1_*``, ``e2_*`` (int64) and ``c2_*``
    (float): L_ab = gamma_ab (X^e1_ab + c2_ab X^e2_ab); ``force_scale`` (n,) 1/(2 pi) or 1/pi;
    ``max_harmonic``; ``eq_index`` (3,) int64 and ``eq_scale`` (3,): the states and factors of the
    Pitt–Peters-equivalent (lambda0, lambda_s, lambda_c) = uniform and linear components of the lowest
    shapes (reported as the rotor's inflow channels)."""

    harm: np.ndarray
    radial: np.ndarray
    is_sin: np.ndarray
    n0: int
    nc: int
    ns: int
    K: np.ndarray
    gamma_c: np.ndarray
    gamma_s: np.ndarray
    e1_c: np.ndarray
    e2_c: np.ndarray
    c2_c: np.ndarray
    e1_s: np.ndarray
    e2_s: np.ndarray
    c2_s: np.ndarray
    force_scale: np.ndarray
    max_harmonic: int
    eq_index: np.ndarray
    eq_scale: np.ndarray

    @property
    def n_states(self) -> int:
        return self.nc + self.ns

    def state_names(self) -> tuple:
        return tuple(
            f"ph_{'b' if s else 'a'}{j}_{r}"
            for r, j, s in zip(self.harm, self.radial, self.is_sin, strict=True)
        )

    def shapes(self, x) -> np.ndarray:
        """phi of every state at radii x = r/R: (n_states, n_x)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        return np.array(
            [radial_shape(int(j), int(r), x) for r, j in zip(self.harm, self.radial, strict=True)]
        )


def layout(max_harmonic: int = DEFAULT_MAX_HARMONIC, max_power: int = DEFAULT_MAX_POWER) -> PetersHeLayout:
    """The Peters–He states r = 0..max_harmonic, j = r+1, r+3, .. <= max_power + 1 and their constants."""
    mh, mp = int(max_harmonic), int(max_power)
    if mh < 1 or mp < mh:
        raise ValueError(f"Peters-He: need max_harmonic >= 1 and max_power >= max_harmonic, got {mh}, {mp}")
    cos_states = [(r, j) for r in range(mh + 1) for j in range(r + 1, mp + 2, 2)]
    sin_states = [(r, j) for r, j in cos_states if r >= 1]
    n0 = sum(1 for r, _ in cos_states if r == 0)

    def block(states, sin: bool):
        n = len(states)
        g = np.zeros((n, n))
        e1 = np.zeros((n, n), dtype=np.int64)
        e2 = np.zeros((n, n), dtype=np.int64)
        c2 = np.zeros((n, n))
        for a, (r, j) in enumerate(states):
            for b, (m, nn) in enumerate(states):
                g[a, b] = gamma(r, j, m, nn)
                if r == 0:
                    e1[a, b], e2[a, b], c2[a, b] = m, 0, 0.0
                else:
                    sgn = (-1.0) ** min(r, m)
                    e1[a, b], e2[a, b], c2[a, b] = abs(m - r), m + r, (-sgn if sin else sgn)
        return g, e1, e2, c2

    gc, e1c, e2c, c2c = block(cos_states, False)
    gs, e1s, e2s, c2s = block(sin_states, True)
    states = cos_states + sin_states
    is_sin = np.array([0] * len(cos_states) + [1] * len(sin_states), dtype=np.int64)
    K = np.array([2.0 / math.pi * h_coefficient(j, r) for r, j in states])
    force = np.array([1.0 / (2.0 * math.pi) if r == 0 else 1.0 / math.pi for r, _ in states])
    i0 = cos_states.index((0, 1))
    ic = cos_states.index((1, 2))
    isn = len(cos_states) + sin_states.index((1, 2))
    s0 = float(radial_shape(1, 0, 0.0))  # sqrt(3)
    s1 = float(radial_shape(2, 1, 1.0))  # sqrt(15/2): phi_2^1 = s1 r
    return PetersHeLayout(
        harm=np.array([r for r, _ in states], dtype=np.int64),
        radial=np.array([j for _, j in states], dtype=np.int64),
        is_sin=is_sin,
        n0=n0,
        nc=len(cos_states),
        ns=len(sin_states),
        K=K,
        gamma_c=gc,
        gamma_s=gs,
        e1_c=e1c,
        e2_c=e2c,
        c2_c=c2c,
        e1_s=e1s,
        e2_s=e2s,
        c2_s=c2s,
        force_scale=force,
        max_harmonic=mh,
        eq_index=np.array([i0, isn, ic], dtype=np.int64),
        eq_scale=np.array([s0, s1, s1]),
    )


def workspace_size(lay: PetersHeLayout) -> int:
    """Length of the scratch array :func:`peters_he_derivs` needs."""
    n = lay.nc + lay.ns
    return lay.nc * lay.nc + 4 * n + 2 * lay.max_harmonic + 2


@njit
def _solve(A, b, n):
    """Solve A[:n, :n] x = b[:n] in place (Gaussian elimination with partial pivoting); x in b. A is
    overwritten. Returns 0, or 1 for a singular matrix."""
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        if big == 0.0 or not math.isfinite(big):
            return 1
        if p != k:
            for c in range(n):
                t = A[k, c]
                A[k, c] = A[p, c]
                A[p, c] = t
            t = b[k]
            b[k] = b[p]
            b[p] = t
        for i in range(k + 1, n):
            f = A[i, k] / A[k, k]
            if f != 0.0:
                for c in range(k, n):
                    A[i, c] -= f * A[k, c]
                b[i] -= f * b[k]
    for k in range(n - 1, -1, -1):
        s = b[k]
        for c in range(k + 1, n):
            s -= A[k, c] * b[c]
        b[k] = s / A[k, k]
    return 0


@njit
def peters_he_derivs(
    lam,
    tau,
    mu_x,
    mu_y,
    mu_z,
    out,
    harm,
    n0,
    nc,
    ns,
    K,
    gamma_c,
    gamma_s,
    e1_c,
    e2_c,
    c2_c,
    e1_s,
    e2_s,
    c2_s,
    max_harmonic,
    eq0_scale,
    wk,
):
    """d(state)/d(Omega t) of the Peters–He model (module docstring) from the generalised forces ``tau``
    (n,) in shaft axes; ``mu_x``, ``mu_y`` in-plane hub velocity relative to the air / (Omega R),
    ``mu_z`` air velocity through the disc along the shaft (down) / (Omega R). ``eq0_scale`` = phi_1^0
    (the mean inflow lambda0 = phi_1^0 alpha_1^0 sets the mass flow, as in Pitt–Peters). ``wk`` scratch
    of :func:`workspace_size`. Writes ``out`` (n,); returns 0, or 1 if an L matrix is singular."""
    n = nc + ns
    lam0 = eq0_scale * lam[0]
    mu2 = mu_x * mu_x + mu_y * mu_y
    mu = math.sqrt(mu2)
    lt = mu_z + lam0
    vt = math.sqrt(mu2 + lt * lt)
    if vt > 0.0:
        vm = (mu2 + lt * (lt + lam0)) / vt
    else:
        vm = 0.0
    if lt > 0.0:
        x = mu / (vt + lt)
    elif mu > 0.0:
        x = 1.0
    else:
        x = 0.0
    if mu > 1e-12:
        cw = mu_x / mu
        sw = -mu_y / mu
    else:
        cw = 1.0
        sw = 0.0
    # scratch: A (nc*nc) | lam' (n) | tau' (n) | rhs (n) | dlam' (n) | cos/sin r psi_w (2 (M+1))
    o_l = nc * nc
    o_t = o_l + n
    o_r = o_t + n
    o_d = o_r + n
    o_w = o_d + n
    mh = max_harmonic
    wk[o_w] = 1.0
    wk[o_w + mh + 1] = 0.0
    for r in range(1, mh + 1):  # cos(r psi_w), sin(r psi_w) by recurrence
        c0 = wk[o_w + r - 1]
        s0 = wk[o_w + mh + 1 + r - 1]
        wk[o_w + r] = c0 * cw - s0 * sw
        wk[o_w + mh + 1 + r] = s0 * cw + c0 * sw
    # states and forces into wind axes: a' = a cos r psi_w + b sin r psi_w, b' = -a sin + b cos
    for i in range(n0):
        wk[o_l + i] = lam[i]
        wk[o_t + i] = tau[i]
    for i in range(ns):
        ic = n0 + i
        is_ = nc + i
        r = harm[ic]
        cr = wk[o_w + r]
        sr = wk[o_w + mh + 1 + r]
        wk[o_l + ic] = lam[ic] * cr + lam[is_] * sr
        wk[o_l + is_] = -lam[ic] * sr + lam[is_] * cr
        wk[o_t + ic] = tau[ic] * cr + tau[is_] * sr
        wk[o_t + is_] = -tau[ic] * sr + tau[is_] * cr
    # rhs = V L^-1 lam': solve L z = lam' for each block
    for blk in range(2):
        m = nc if blk == 0 else ns
        off = 0 if blk == 0 else nc
        for a in range(m):
            for b in range(m):
                if blk == 0:
                    g = gamma_c[a, b]
                    f = x ** e1_c[a, b] + c2_c[a, b] * x ** e2_c[a, b]
                else:
                    g = gamma_s[a, b]
                    f = x ** e1_s[a, b] + c2_s[a, b] * x ** e2_s[a, b]
                wk[a * m + b] = g * f
            wk[o_r + off + a] = wk[o_l + off + a]
        # view the scratch head as an (m, m) matrix
        A = wk[: m * m].reshape((m, m))
        bvec = wk[o_r + off : o_r + off + m]
        if _solve(A, bvec, m) != 0:
            for i in range(n):
                out[i] = math.nan
            return 1
    for i in range(n):
        v = vt if i == 0 else vm
        wk[o_d + i] = (0.5 * wk[o_t + i] - v * wk[o_r + i]) / K[i]
    # back to shaft axes
    for i in range(n0):
        out[i] = wk[o_d + i]
    for i in range(ns):
        ic = n0 + i
        is_ = nc + i
        r = harm[ic]
        cr = wk[o_w + r]
        sr = wk[o_w + mh + 1 + r]
        out[ic] = wk[o_d + ic] * cr - wk[o_d + is_] * sr
        out[is_] = wk[o_d + ic] * sr + wk[o_d + is_] * cr
    return 0
