"""Nonlinear equation solving for trims: Newton with a finite-difference Jacobian, Broyden updates and a
backtracking line search, falling back to Levenberg–Marquardt (scipy) when Newton stalls.

Used by the vehicle trim (``sim/trim/``) and anything else that needs ``F(x) = 0`` for a small,
expensive residual (each evaluation may run a rotor to periodic steady state).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SolveResult", "newton_solve"]


@dataclass
class SolveResult:
    """Outcome of :func:`newton_solve`."""

    x: np.ndarray
    residual: np.ndarray
    norm: float
    converged: bool
    iterations: int
    evaluations: int
    method: str
    history: list = field(default_factory=list)
    message: str = ""


def newton_solve(
    fun: Callable[[np.ndarray], np.ndarray],
    x0,
    *,
    steps,
    tol: float = 1e-6,
    max_iter: int = 30,
    lower=None,
    upper=None,
    jacobian_every: int = 4,
    fallback: bool = True,
) -> SolveResult:
    """Solve ``fun(x) = 0`` (square system) from ``x0``.

    Parameters
    ----------
    fun : callable
        Residual, already normalised so that ``tol`` is meaningful for every component.
    steps : array_like
        Finite-difference step per unknown (in the unknown's units).
    tol : float
        Convergence on the max-norm of the residual.
    lower, upper : array_like, optional
        Box bounds on ``x``; Newton steps are clipped to them.
    jacobian_every : int
        Recompute the finite-difference Jacobian every this many iterations (Broyden updates between).
    fallback : bool
        When Newton has not converged, try ``scipy.optimize.least_squares`` (method ``trf``) from the best
        point found.
    """
    x = np.array(x0, dtype=float)
    n = x.size
    h = np.broadcast_to(np.asarray(steps, dtype=float), (n,)).copy()
    lo = np.full(n, -np.inf) if lower is None else np.asarray(lower, dtype=float)
    hi = np.full(n, np.inf) if upper is None else np.asarray(upper, dtype=float)
    nev = 0
    history = []

    def F(z):
        nonlocal nev
        nev += 1
        r = np.asarray(fun(z), dtype=float)
        if r.shape != (n,):
            raise ValueError(f"residual has shape {r.shape}, expected ({n},)")
        return r

    def fd_jacobian(z, r0):
        J = np.empty((n, n))
        for j in range(n):
            zj = z.copy()
            step = h[j] if z[j] + h[j] <= hi[j] else -h[j]
            zj[j] += step
            J[:, j] = (F(zj) - r0) / step
        return J

    x = np.clip(x, lo, hi)
    r = F(x)
    best_x, best_r = x.copy(), r.copy()
    J = None
    it = 0
    for it in range(1, max_iter + 1):
        norm = float(np.max(np.abs(r)))
        history.append(norm)
        if not np.all(np.isfinite(r)):
            break
        if norm < tol:
            return SolveResult(x, r, norm, True, it - 1, nev, "newton", history)
        if J is None or (it - 1) % jacobian_every == 0:
            J = fd_jacobian(x, r)
        try:
            dx = -np.linalg.lstsq(J, r, rcond=None)[0]
        except np.linalg.LinAlgError:
            break
        # backtracking line search on the max-norm
        lam = 1.0
        accepted = False
        for _ in range(8):
            xn = np.clip(x + lam * dx, lo, hi)
            rn = F(xn)
            if np.all(np.isfinite(rn)) and np.max(np.abs(rn)) < norm * (1.0 - 1e-4 * lam):
                accepted = True
                break
            lam *= 0.5
        if not accepted:
            J = None  # stale Jacobian: recompute once before giving up
            if it > 1 and history[-1] >= (history[-2] if len(history) > 1 else np.inf):
                break
            continue
        s = xn - x
        y = rn - r
        # Broyden "good" rank-one update keeps the Jacobian current between recomputations
        ss = float(s @ s)
        if ss > 0:
            J = J + np.outer(y - J @ s, s) / ss
        x, r = xn, rn
        if np.max(np.abs(r)) < np.max(np.abs(best_r)):
            best_x, best_r = x.copy(), r.copy()
    norm = float(np.max(np.abs(r)))
    if norm < tol:
        return SolveResult(x, r, norm, True, it, nev, "newton", history)
    if np.max(np.abs(best_r)) < norm:
        x, r = best_x, best_r
    if fallback:
        from scipy.optimize import least_squares

        lo_f = np.where(np.isfinite(lo), lo, -np.inf)
        hi_f = np.where(np.isfinite(hi), hi, np.inf)
        x_start = np.clip(x, lo_f + 1e-12 * (np.isfinite(lo_f)), hi_f - 1e-12 * (np.isfinite(hi_f)))
        try:
            sol = least_squares(F, x_start, bounds=(lo_f, hi_f),
                                diff_step=h / np.maximum(np.abs(x_start), 1.0),
                                xtol=1e-12, ftol=1e-14, gtol=1e-14, max_nfev=200)
            rr = F(sol.x)
            nn = float(np.max(np.abs(rr)))
            if nn < float(np.max(np.abs(r))):
                x, r = sol.x, rr
            if nn < tol:
                return SolveResult(x, r, nn, True, it, nev, "least_squares", history)
        except (ValueError, np.linalg.LinAlgError) as e:  # pragma: no cover - diagnostic path
            return SolveResult(x, r, float(np.max(np.abs(r))), False, it, nev, "newton", history, str(e))
    norm = float(np.max(np.abs(r)))
    return SolveResult(x, r, norm, False, it, nev, "least_squares" if fallback else "newton", history,
                       f"no convergence: residual max-norm {norm:.3g} > tol {tol:g}")
