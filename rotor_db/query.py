"""Real-time query and exact state step of a :class:`~rotor_db.store.RotorDatabase` (numba kernels).

``query(m, w, p)`` evaluates every matrix and the trim references at the parameter point ``p`` in one
call into the preallocated :class:`QueryWork` (no allocation). A ``p`` outside the envelope is clamped
to it and flagged, never extrapolated. ``step(m, w, r, dx0, dx1, dt)`` advances the ROM states over
``dt`` with the exact exponential of each block and a first-order hold on dx (dx linear from ``dx0`` at
the start to ``dx1`` at the end of the step). ``query_and_step`` does both plus the output for the
simulator's per-frame use.

Model (Gori et al. 2014, Eq. 1): ``f = f0 + A0 dx + A1 dx' + A2 dx'' + C r``, ``r' = A r + B dx``,
``dx = x - x0(p)``. Per block, with complex ``mu = sigma - i omega`` for a 2x2 block
``[[sigma, omega], [-omega, sigma]]`` acting on ``z = r1 + i r2`` (``b = [2, 0]`` -> ``z' = mu z + 2 u``)
and ``mu = sigma``, ``b = 1`` for a real pole, the exact FOH step is::

    z(dt) = e^{mu dt} z(0) + b [ dt phi1(mu dt) u0 + dt phi2(mu dt) (u1 - u0) ],
    phi1(z) = (e^z - 1)/z,  phi2(z) = (e^z - 1 - z)/z^2      (series for |z| < 0.1)

O(n) per step instead of an O(n^3) matrix exponential. Status codes (returned, never raised):
``>= 0`` bit mask of the clamped parameters (bit d = parameter d was outside its envelope);
``-1`` p contains NaN (nothing evaluated); ``-2`` dt <= 0 or not finite; ``-3`` non-finite input.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.bspline import basis_funs, find_span
from rotor_db.jit import njit
from rotor_db.model import N_RHO_IN

__all__ = [
    "QueryModel",
    "QueryWork",
    "RotorQuery",
    "make_query",
    "query",
    "step",
    "output",
    "query_and_step",
    "STATUS_NAN_P",
    "STATUS_BAD_DT",
    "STATUS_BAD_INPUT",
    "status_message",
]

# The per-frame kernels are inlined into their callers at the numba IR level (``inline="always"``): a
# call between compiled functions passes every array of the QueryModel/QueryWork NamedTuples by value
# (~40 arrays, a few hundred words each time); inlining the loop frame's call chain took about 1.6 us off
# an 11 us frame (tools/profile_rom_frame.py, docs/benchmarks.md).

STATUS_NAN_P = -1
STATUS_BAD_DT = -2
STATUS_BAD_INPUT = -3


class QueryModel(NamedTuple):
    """The database packed for the kernels (float64 / int64 arrays only).

    Every spline-valued quantity is one column of ``coefT (Q, n_values)``, in the order
    ``beta (n_poles) | omega (n_poles) | C (n_out*n_states) | A0 | A1 | A2 (n_out*n_in each) | f0 | x0 |
    f0_rho | A0_rho (n_out*6)``,
    so the evaluation is ``n_nonzero`` contiguous AXPYs (vectorisable) rather than scattered dot products.
    """

    knots: np.ndarray
    knot_off: np.ndarray
    degree: np.ndarray
    n_basis: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    strides: np.ndarray
    coefT: np.ndarray  # (Q, n_values)
    pole_cplx: np.ndarray  # (n_poles,) 0/1
    blk_input: np.ndarray
    blk_pole: np.ndarray
    blk_state: np.ndarray


class QueryWork(NamedTuple):
    """Preallocated work and result arrays (the matrices at the last queried p live here)."""

    left: np.ndarray
    right: np.ndarray
    bvals: np.ndarray  # (n_par, max_deg + 1)
    span: np.ndarray  # (n_par,) int64
    ctr: np.ndarray  # (n_par,) int64
    nz_idx: np.ndarray  # (n_nonzero,) int64 (after a query: the rows of non-zero weight first)
    nz_w: np.ndarray  # (n_nonzero,)
    p: np.ndarray  # (n_par,) the clamped point
    vals: np.ndarray  # (n_values,) all evaluated quantities; the arrays below are views into it
    sigma: np.ndarray  # (n_poles,)
    omega: np.ndarray
    C: np.ndarray  # (n_out, n_states)
    A0: np.ndarray
    A1: np.ndarray
    A2: np.ndarray  # (n_out, n_in)
    f0: np.ndarray
    x0: np.ndarray
    f0_rho: np.ndarray  # (n_out,) density correction (rotor_db.model.ModelCoefficients)
    A0_rho: np.ndarray  # (n_out, 6)
    e_re: np.ndarray  # (n_poles,) e^{mu dt}
    e_im: np.ndarray
    g0_re: np.ndarray  # dt phi1(mu dt)
    g0_im: np.ndarray
    g1_re: np.ndarray  # dt phi2(mu dt)
    g1_im: np.ndarray
    dx0: np.ndarray  # (n_in,)
    dx1: np.ndarray


def make_query(db) -> tuple[QueryModel, QueryWork]:
    """Pack a RotorDatabase for the kernels and allocate its work arrays (done once, outside the loop)."""
    b, st, co = db.basis, db.structure, db.coefs
    npar = b.n_params
    strides = np.ones(npar, dtype=np.int64)
    for d in range(npar - 2, -1, -1):
        strides[d] = strides[d + 1] * b.n_basis[d + 1]
    blocks = st.blocks()
    c = np.ascontiguousarray
    Q = b.n_total
    parts = [co.beta, co.omega, co.C, co.A0, co.A1, co.A2, co.f0, co.x0, co.f0_rho, co.A0_rho]
    coefT = c(np.concatenate([a.reshape(-1, Q) for a in parts], axis=0).T)
    m = QueryModel(
        knots=c(b.knots),
        knot_off=c(b.knot_off),
        degree=c(b.degree),
        n_basis=c(b.n_basis),
        lo=c(b.lo),
        hi=c(b.hi),
        strides=strides,
        coefT=coefT,
        pole_cplx=st.pole_is_complex().astype(np.int64),
        blk_input=c(blocks[:, 0]),
        blk_pole=c(blocks[:, 1]),
        blk_state=c(blocks[:, 2]),
    )
    kmax = int(b.degree.max()) + 1
    no, ni, ns, npo = st.n_outputs, st.n_inputs, st.n_states, st.n_poles
    vals = np.zeros(coefT.shape[1])
    views = []
    off = 0
    shapes = ((npo,), (npo,), (no, ns), (no, ni), (no, ni), (no, ni), (no,), (ni,), (no,), (no, N_RHO_IN))
    for shape in shapes:
        n = int(np.prod(shape))
        views.append(vals[off : off + n].reshape(shape))
        off += n
    z = np.zeros
    w = QueryWork(
        left=z(kmax),
        right=z(kmax),
        bvals=z((npar, kmax)),
        span=z(npar, np.int64),
        ctr=z(npar, np.int64),
        nz_idx=z(b.n_nonzero, np.int64),
        nz_w=z(b.n_nonzero),
        p=z(npar),
        vals=vals,
        sigma=views[0],
        omega=views[1],
        C=views[2],
        A0=views[3],
        A1=views[4],
        A2=views[5],
        f0=views[6],
        x0=views[7],
        f0_rho=views[8],
        A0_rho=views[9],
        e_re=z(npo),
        e_im=z(npo),
        g0_re=z(npo),
        g0_im=z(npo),
        g1_re=z(npo),
        g1_im=z(npo),
        dx0=z(ni),
        dx1=z(ni),
    )
    return m, w


def status_message(status: int, param_names=None) -> str:
    """Human-readable meaning of a kernel status code."""
    if status == STATUS_NAN_P:
        return "the parameter point contains NaN"
    if status == STATUS_BAD_DT:
        return "the time step dt must be finite and > 0"
    if status == STATUS_BAD_INPUT:
        return "an input (x, x_next, xd, xdd or the state r) is not finite"
    if status == 0:
        return "inside the envelope"
    names = [param_names[d] if param_names else f"p[{d}]" for d in range(63) if status >> d & 1]
    return "clamped to the envelope: " + ", ".join(names)


@njit(inline="always")
def _tensor_weights(m, w, p):
    """Non-zero tensor basis indices and weights at p (clamped). Returns the clamp bit mask or -1."""
    npar = m.degree.shape[0]
    status = 0
    for d in range(npar):
        x = p[d]
        if x != x:
            return STATUS_NAN_P
        if x < m.lo[d]:
            x = m.lo[d]
            status |= 1 << d
        elif x > m.hi[d]:
            x = m.hi[d]
            status |= 1 << d
        w.p[d] = x
        kd = m.knots[m.knot_off[d] : m.knot_off[d + 1]]
        deg = m.degree[d]
        sp = find_span(kd, deg, x)
        w.span[d] = sp
        basis_funs(kd, deg, sp, x, w.left, w.right, w.bvals[d])
        w.ctr[d] = 0
    n_nz = w.nz_idx.shape[0]
    for t in range(n_nz):
        idx = 0
        wt = 1.0
        for d in range(npar):
            idx += (w.span[d] - m.degree[d] + w.ctr[d]) * m.strides[d]
            wt *= w.bvals[d, w.ctr[d]]
        w.nz_idx[t] = idx
        w.nz_w[t] = wt
        # odometer increment, last parameter fastest
        d = npar - 1
        while d >= 0:
            w.ctr[d] += 1
            if w.ctr[d] <= m.degree[d]:
                break
            w.ctr[d] = 0
            d -= 1
    return status


@njit(inline="always")
def query(m, w, p):
    """Evaluate sigma, omega, C, A0, A1, A2, f0, x0 at p into ``w``. Returns the status (see module)."""
    status = _tensor_weights(m, w, p)
    if status < 0:
        return status
    vals = w.vals
    nv = vals.shape[0]
    for v in range(nv):
        vals[v] = 0.0
    # the rows of zero weight add nothing: drop them (nz_idx/nz_w keep the n_nz non-zero ones first). At
    # the edge of the envelope a clamped spline has one non-zero basis function in that direction (the
    # ROM's hover mode queries mu = 0: 4 of the 16 bicubic rows), elsewhere all rows stay.
    n_nz = 0
    for t in range(w.nz_idx.shape[0]):
        if w.nz_w[t] != 0.0:
            w.nz_idx[n_nz] = w.nz_idx[t]
            w.nz_w[n_nz] = w.nz_w[t]
            n_nz += 1
    cT = m.coefT
    t = 0
    while t + 8 <= n_nz:  # eight rows per pass: fewer loads/stores of vals (2-D cubic: 16 rows = 2 passes)
        i0, i1, i2, i3 = w.nz_idx[t], w.nz_idx[t + 1], w.nz_idx[t + 2], w.nz_idx[t + 3]
        i4, i5, i6, i7 = w.nz_idx[t + 4], w.nz_idx[t + 5], w.nz_idx[t + 6], w.nz_idx[t + 7]
        w0, w1, w2, w3 = w.nz_w[t], w.nz_w[t + 1], w.nz_w[t + 2], w.nz_w[t + 3]
        w4, w5, w6, w7 = w.nz_w[t + 4], w.nz_w[t + 5], w.nz_w[t + 6], w.nz_w[t + 7]
        for v in range(nv):
            vals[v] += (w0 * cT[i0, v] + w1 * cT[i1, v] + w2 * cT[i2, v] + w3 * cT[i3, v]) + (
                w4 * cT[i4, v] + w5 * cT[i5, v] + w6 * cT[i6, v] + w7 * cT[i7, v]
            )
        t += 8
    while t + 4 <= n_nz:  # (the hover mode's 4 rows: one pass)
        i0, i1, i2, i3 = w.nz_idx[t], w.nz_idx[t + 1], w.nz_idx[t + 2], w.nz_idx[t + 3]
        w0, w1, w2, w3 = w.nz_w[t], w.nz_w[t + 1], w.nz_w[t + 2], w.nz_w[t + 3]
        for v in range(nv):
            vals[v] += w0 * cT[i0, v] + w1 * cT[i1, v] + w2 * cT[i2, v] + w3 * cT[i3, v]
        t += 4
    while t < n_nz:
        i0 = w.nz_idx[t]
        w0 = w.nz_w[t]
        for v in range(nv):
            vals[v] += w0 * cT[i0, v]
        t += 1
    for k in range(w.sigma.shape[0]):
        w.sigma[k] = -np.exp(w.sigma[k])
    return status


_N_SERIES = 12
_C1 = tuple(1.0 / math.factorial(k + 1) for k in range(_N_SERIES))
"""1/(k+1)!, k = 0..11: phi1(z) = sum_k z^k/(k+1)! (|z| < 0.1: truncation below 1e-20)."""
_C2 = tuple(1.0 / math.factorial(k + 2) for k in range(_N_SERIES))
"""1/(k+2)!: phi2(z) = sum_k z^k/(k+2)!."""


@njit
def _phi12(a, b):
    """e^z, phi1(z) = (e^z - 1)/z, phi2(z) = (e^z - 1 - z)/z^2 for z = a + i b, as real and imaginary parts
    (six floats). Near 0 (|z| < 0.1) the series in Horner form and e^z = 1 + z phi1(z); else the closed
    forms with phi2 = (phi1 - 1)/z. Real arithmetic only (no complex division, no allocation)."""
    r2 = a * a + b * b
    if r2 < 0.01:
        p1r, p1i = _C1[_N_SERIES - 1], 0.0
        p2r, p2i = _C2[_N_SERIES - 1], 0.0
        for k in range(_N_SERIES - 2, -1, -1):
            t = p1r * a - p1i * b + _C1[k]
            p1i = p1r * b + p1i * a
            p1r = t
            t = p2r * a - p2i * b + _C2[k]
            p2i = p2r * b + p2i * a
            p2r = t
        er = 1.0 + (a * p1r - b * p1i)
        ei = a * p1i + b * p1r
        return er, ei, p1r, p1i, p2r, p2i
    ex = math.exp(a)
    er = ex * math.cos(b)
    ei = ex * math.sin(b)
    # 1/z = conj(z) / |z|^2
    ir, ii = a / r2, -b / r2
    nr = er - 1.0
    p1r = nr * ir - ei * ii
    p1i = nr * ii + ei * ir
    qr = p1r - 1.0
    p2r = qr * ir - p1i * ii
    p2i = qr * ii + p1i * ir
    return er, ei, p1r, p1i, p2r, p2i


@njit
def _phi12_real(x):
    """e^x, phi1(x), phi2(x) for real x (as :func:`_phi12`)."""
    if abs(x) < 0.1:
        p1 = _C1[_N_SERIES - 1]
        p2 = _C2[_N_SERIES - 1]
        for k in range(_N_SERIES - 2, -1, -1):
            p1 = p1 * x + _C1[k]
            p2 = p2 * x + _C2[k]
        return 1.0 + x * p1, p1, p2
    e = math.exp(x)
    p1 = (e - 1.0) / x
    return e, p1, (p1 - 1.0) / x


@njit(inline="always")
def discretise(m, w, dt):
    """Per-pole exact exponential and FOH input gains for step dt (uses w.sigma, w.omega)."""
    for k in range(w.sigma.shape[0]):
        if m.pole_cplx[k]:
            er, ei, p1r, p1i, p2r, p2i = _phi12(w.sigma[k] * dt, -w.omega[k] * dt)
            w.e_re[k] = er
            w.e_im[k] = ei
            w.g0_re[k] = dt * p1r
            w.g0_im[k] = dt * p1i
            w.g1_re[k] = dt * p2r
            w.g1_im[k] = dt * p2i
        else:
            e, q1, q2 = _phi12_real(w.sigma[k] * dt)
            w.e_re[k] = e
            w.e_im[k] = 0.0
            w.g0_re[k] = dt * q1
            w.g0_im[k] = 0.0
            w.g1_re[k] = dt * q2
            w.g1_im[k] = 0.0


@njit(inline="always")
def advance(m, w, r):
    """r <- r(dt) for the gains of :func:`discretise` and the inputs w.dx0 -> w.dx1 (in place)."""
    for b in range(m.blk_pole.shape[0]):
        k = m.blk_pole[b]
        s0 = m.blk_state[b]
        j = m.blk_input[b]
        u0 = w.dx0[j]
        du = w.dx1[j] - u0
        if m.pole_cplx[k]:
            zr = r[s0]
            zi = r[s0 + 1]
            er = w.e_re[k]
            ei = w.e_im[k]
            fr = 2.0 * (w.g0_re[k] * u0 + w.g1_re[k] * du)
            fi = 2.0 * (w.g0_im[k] * u0 + w.g1_im[k] * du)
            r[s0] = er * zr - ei * zi + fr
            r[s0 + 1] = er * zi + ei * zr + fi
        else:
            r[s0] = w.e_re[k] * r[s0] + w.g0_re[k] * u0 + w.g1_re[k] * du


@njit(inline="always")
def output(m, w, r, dx, xd, xdd, f):
    """f = f0 + A0 dx + A1 xd + A2 xdd + C r (matrices of the last query)."""
    no = f.shape[0]
    ni = dx.shape[0]
    ns = r.shape[0]
    for i in range(no):
        acc = w.f0[i]
        for j in range(ni):
            acc += w.A0[i, j] * dx[j] + w.A1[i, j] * xd[j] + w.A2[i, j] * xdd[j]
        f[i] = acc
    C = w.C
    if no == 6:
        # the six hub loads: six independent sums side by side in registers (one chain of 99 dependent
        # additions per output otherwise); each still sums in the order s = 0, 1, ...: the same numbers
        a0, a1, a2, a3, a4, a5 = f[0], f[1], f[2], f[3], f[4], f[5]
        for s in range(ns):
            rs = r[s]
            a0 += C[0, s] * rs
            a1 += C[1, s] * rs
            a2 += C[2, s] * rs
            a3 += C[3, s] * rs
            a4 += C[4, s] * rs
            a5 += C[5, s] * rs
        f[0], f[1], f[2], f[3], f[4], f[5] = a0, a1, a2, a3, a4, a5
    else:
        for i in range(no):
            acc = f[i]
            for s in range(ns):
                acc += C[i, s] * r[s]
            f[i] = acc


@njit
def step(m, w, r, dx0, dx1, dt):
    """Advance r over dt (exact per block, FOH from dx0 to dx1) with the matrices of the last query."""
    if not (dt > 0.0) or dt == np.inf:
        return STATUS_BAD_DT
    for j in range(dx0.shape[0]):
        w.dx0[j] = dx0[j]
        w.dx1[j] = dx1[j]
    discretise(m, w, dt)
    advance(m, w, r)
    return 0


@njit
def query_and_step(m, w, p, x, x_next, xd, xdd, r, dt, f):
    """One frame: query at p; f = output at the start of the step (state r before the update);
    then r advanced over dt with dx = x - x0(p) going linearly to x_next - x0(p) (FOH).

    ``x, x_next, xd, xdd``: inputs (absolute, SI) at the start and the end of the step, and the input
    rate and acceleration at the start (when x_next is unknown, pass x + dt * xd). Returns the status.
    """
    if not (dt > 0.0) or dt == np.inf:
        return STATUS_BAD_DT
    status = query(m, w, p)
    if status < 0:
        return status
    ni = x.shape[0]
    for j in range(ni):
        v = x[j] + x_next[j] + xd[j] + xdd[j]
        if v != v or v == np.inf or v == -np.inf:
            return STATUS_BAD_INPUT
        w.dx0[j] = x[j] - w.x0[j]
        w.dx1[j] = x_next[j] - w.x0[j]
    for s in range(r.shape[0]):
        if r[s] != r[s] or abs(r[s]) == np.inf:
            return STATUS_BAD_INPUT
    output(m, w, r, w.dx0, xd, xdd, f)
    discretise(m, w, dt)
    advance(m, w, r)
    return status


@njit
def simulate(m, w, P, X, Xd, Xdd, r, dt, F):
    """Run ``query_and_step`` over a time history (offline validation; also measures the kernel cost).

    ``P (n_t, n_par)``, ``X, Xd, Xdd (n_t, n_in)`` sampled every dt; ``F (n_t, n_out)`` receives the
    outputs; ``r`` the initial state (advanced in place). The last sample's step uses x_next = x + dt xd.
    Returns the first negative status, else the OR of all clamp masks.
    """
    n_t = P.shape[0]
    acc = 0
    for k in range(n_t):
        if k + 1 < n_t:
            st = query_and_step(m, w, P[k], X[k], X[k + 1], Xd[k], Xdd[k], r, dt, F[k])
        else:
            st = _last_step(m, w, P[k], X[k], Xd[k], Xdd[k], r, dt, F[k])
        if st < 0:
            return st
        acc |= st
    return acc


@njit
def _last_step(m, w, p, x, xd, xdd, r, dt, f):
    status = query(m, w, p)
    if status < 0:
        return status
    for j in range(x.shape[0]):
        w.dx0[j] = x[j] - w.x0[j]
        w.dx1[j] = w.dx0[j] + dt * xd[j]
    output(m, w, r, w.dx0, xd, xdd, f)
    discretise(m, w, dt)
    advance(m, w, r)
    return status


class RotorQuery:
    """Python-side wrapper of the kernels: checks shapes once per call and turns status codes into
    errors (the kernels themselves never raise). For per-frame use inside compiled code call
    :func:`query_and_step` with ``self.model`` and ``self.work`` directly.
    """

    def __init__(self, db):
        self.db = db
        self.model, self.work = make_query(db)
        st = db.structure
        self.n_in, self.n_out, self.n_states, self.n_par = (
            st.n_inputs,
            st.n_outputs,
            st.n_states,
            db.basis.n_params,
        )

    def _vec(self, name, v, n):
        a = np.ascontiguousarray(v, dtype=np.float64)
        if a.shape != (n,):
            raise ValueError(f"RotorQuery: {name} has shape {a.shape}, expected ({n},)")
        return a

    def _check(self, status, where):
        if status < 0:
            raise ValueError(f"RotorQuery.{where}: {status_message(status, self.db.param_names)}")
        return status

    def query(self, p) -> int:
        """Evaluate at p; returns the clamp mask (0 inside the envelope). Results in ``self.work``."""
        return self._check(query(self.model, self.work, self._vec("p", p, self.n_par)), "query")

    def query_and_step(self, p, x, x_next, xd, xdd, r, dt, f) -> int:
        """One frame (see :func:`query_and_step`); ``r`` and ``f`` are updated in place."""
        if not (isinstance(r, np.ndarray) and r.dtype == np.float64 and r.shape == (self.n_states,)):
            raise ValueError(f"RotorQuery: state r must be a float64 array of shape ({self.n_states},)")
        if not (isinstance(f, np.ndarray) and f.dtype == np.float64 and f.shape == (self.n_out,)):
            raise ValueError(f"RotorQuery: output f must be a float64 array of shape ({self.n_out},)")
        args = [
            self._vec(n, v, self.n_in) for n, v in (("x", x), ("x_next", x_next), ("xd", xd), ("xdd", xdd))
        ]
        st = query_and_step(self.model, self.work, self._vec("p", p, self.n_par), *args, r, float(dt), f)
        return self._check(st, "query_and_step")
