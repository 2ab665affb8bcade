"""Periodic steady state and trim of the isolated aeroelastic rotor.

Periodic steady state (:func:`periodic_state`): march whole revolutions at constant hub motion and
controls until the revolution-mean hub loads change by less than ``tol`` (relative to a load scale)
between two revolutions and the modal rates repeat after one revolution (``max |qd(t) - qd(t - T)|``
relative to ``max(|qd|, Omega |q|)``). The lightly damped lag modes would take ~100 revolutions to settle,
so the march uses the kernel's periodic settling force (``dynamics.py``: a delayed feedback on
``qd(t) - qd(t - T)`` that vanishes on a periodic solution); the final, reported revolution is marched
without it. The delayed feedback cannot damp motion at multiples of Omega and turns a mode close to one
(the 1.15/rev flap mode) into a slow near-1/rev transient if the mode has no physical damping; with the
aerodynamic flap damping of a real rotor this does not arise (with the aerodynamics switched off, average
over many revolutions instead).

Rotor trim (:func:`trim_rotor`): Newton iteration on (theta0, theta1s, theta1c) with a
finite-difference Jacobian (each column a warm-started periodic state) and Broyden updates, to meet
the thrust (hub ``-Z``, N) and either the hub roll/pitch moments (default 0) or zero first-harmonic
tip flapping (``beta1c = beta1s = 0``). It raises :class:`TrimError` when it does not converge or
needs controls outside their range (Bhat & Ganguli sec. 3, Eqs. 13–14, for the rotor alone).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sim.rotor.contract import HubMotion, RotorControls

__all__ = [
    "PeriodicResult",
    "TrimResult",
    "TrimError",
    "periodic_state",
    "trim_rotor",
    "harmonics",
    "flapping",
]


class TrimError(RuntimeError):
    """The periodic state or the trim did not converge (message says what and by how much)."""


class PeriodicResult(NamedTuple):
    """Periodic steady state: ``mean`` (6,) hub loads averaged over the last revolution, ``nbrev`` (6,)
    amplitudes of their N_b/rev harmonic, ``rev`` the RunResult of that revolution, ``n_revs`` marched,
    ``change`` the final relative change of the mean loads, ``periodicity`` the relative
    ``max |qd(t) - qd(t - T)|``."""

    mean: np.ndarray
    nbrev: np.ndarray
    rev: object
    n_revs: int
    change: float
    periodicity: float


def harmonics(x: np.ndarray, k: int) -> np.ndarray:
    """Amplitude of the k-th harmonic (per revolution) of samples ``x`` (n, ...) equally spaced over one
    revolution."""
    X = np.fft.rfft(np.asarray(x), axis=0)
    n = x.shape[0]
    return (2.0 if 0 < k < n / 2 else 1.0) * np.abs(X[k]) / n


def flapping(rev, R_arm: float) -> tuple[float, float, float]:
    """(beta0, beta1c, beta1s) [rad] of blade 1 over one revolution from its tip flap deflection:
    ``beta(psi) = w_tip / R_arm = beta0 + beta1c cos psi + beta1s sin psi`` (Padfield's form; with psi
    from the tail, beta1c > 0 tilts the disc forward and beta1s > 0 to the left)."""
    beta = rev.tip[:, 0, 0] / R_arm
    psi = rev.psi
    A = np.stack((np.ones_like(psi), np.cos(psi), np.sin(psi)), axis=1)
    c, *_ = np.linalg.lstsq(A, beta, rcond=None)
    return float(c[0]), float(c[1]), float(c[2])


def _scale(rotor, hub: HubMotion, controls: RotorControls) -> float:
    """A thrust scale [N] for relative tolerances: rho_SL A (Omega R)^2 * 0.005 (C_T = 0.005 at sea level,
    independent of the actual density so that it stays meaningful with the aerodynamics switched off)."""
    R = rotor.model.radius
    return 1.225 * math.pi * R * R * (controls.omega * R) ** 2 * 0.005


def periodic_state(
    rotor,
    hub: HubMotion,
    controls: RotorControls,
    tol: float = 2e-5,
    max_revs: int = 80,
    min_revs: int = 3,
    settle: float = 0.3,
    per_tol: float | None = None,
) -> PeriodicResult:
    """March ``rotor`` from its current state to the periodic steady state (see module docstring).

    ``tol``: on the change of the revolution-mean loads (forces / F, moments / (F R), F the thrust
    of C_T = 0.005 at sea level); ``per_tol`` (default ``10 tol``) on the periodicity of the modal rates
    (it has a floor near 1e-6 in hover, where the rates are nearly zero). Raises :class:`TrimError` after
    ``max_revs`` revolutions.
    """
    n = rotor.steps_per_rev
    F = _scale(rotor, hub, controls)
    R = rotor.model.radius
    norm = np.array([F, F, F, F * R, F * R, F * R])
    nbn = rotor.nb * rotor.n_modes
    prev = None
    change = math.inf
    per = math.inf
    rotor._hist_info[:] = 0
    ok = 0
    for i in range(max_revs):
        qd0 = rotor.y[nbn : 2 * nbn].copy()
        rev = rotor.march(hub, controls, n, settle=settle)
        qd1 = rotor.y[nbn : 2 * nbn]
        mean = rev.hub.mean(axis=0)
        q1 = rotor.y[:nbn]
        per = float(
            np.max(np.abs(qd1 - qd0)) / max(np.max(np.abs(qd1)), controls.omega * np.max(np.abs(q1)), 1e-9)
        )
        if prev is not None:
            change = float(np.max(np.abs(mean - prev) / norm))
            ok = ok + 1 if (change < tol and per < (10 * tol if per_tol is None else per_tol)) else 0
            if ok >= 2 and i + 1 >= min_revs:
                break
        prev = mean
    else:
        raise TrimError(
            f"periodic steady state not reached in {max_revs} revolutions: mean hub loads still change by "
            f"{change:.2e} (relative) per revolution, modal-rate periodicity {per:.2e} (tolerance {tol:g})"
        )
    rotor._hist_info[:] = 0
    rev = rotor.march(hub, controls, n)
    mean = rev.hub.mean(axis=0)
    nbrev = harmonics(rev.hub, rotor.nb)
    return PeriodicResult(mean, nbrev, rev, i + 2, change, per)


class TrimResult(NamedTuple):
    """Converged rotor trim: ``controls``, the ``periodic`` state, ``iterations``, ``residual`` (3,)
    relative, ``flapping`` (beta0, beta1c, beta1s) [rad], ``state`` (a warm-start copy)."""

    controls: RotorControls
    periodic: PeriodicResult
    iterations: int
    residual: np.ndarray
    flapping: tuple
    state: dict


def trim_rotor(
    rotor,
    hub: HubMotion,
    thrust: float,
    moments=(0.0, 0.0),
    target: str = "moments",
    controls0: RotorControls | None = None,
    tol: float = 1e-3,
    max_iter: int = 12,
    dtheta: float = math.radians(0.2),
) -> TrimResult:
    """Trim the isolated rotor at ``hub`` to hub thrust ``thrust`` = ``-Z`` [N] and either hub roll
    and pitch moments ``moments`` = (L, M) [N m] (``target="moments"``) or zero first-harmonic tip
    flapping (``target="flapping"``). ``tol``: on the residual (thrust / F, moments / (F R), flapping
    in rad / 0.01; F = thrust scale of C_T = 0.005). Newton with a finite-difference Jacobian (step
    ``dtheta`` [rad]) and Broyden updates; warm-started from the rotor's current state.
    """
    if target not in ("moments", "flapping"):
        raise ValueError(f"trim target must be 'moments' or 'flapping', got {target!r}")
    if not math.isfinite(thrust):
        raise ValueError(f"trim thrust target {thrust!r} is not finite")
    rotor.check_hub(hub)
    omega = controls0.omega if controls0 is not None else rotor.model.omega
    if controls0 is None:
        # blade-element/momentum guess for the collective at this thrust
        R = rotor.model.radius
        ct = thrust / (hub.rho * math.pi * R * R * (omega * R) ** 2)
        sigma, a = rotor.model.solidity, 5.7
        lam = math.sqrt(max(ct, 1e-6) / 2.0)
        t75 = 6.0 * ct / (sigma * a) + 1.5 * lam
        tw = rotor.model.params.twist
        controls0 = RotorControls(t75 - 0.75 * tw, 0.0, 0.0, omega)
    lo = np.array([r[0] for r in rotor.model.control_range])
    hi = np.array([r[1] for r in rotor.model.control_range])
    F = _scale(rotor, hub, controls0)
    R = rotor.model.radius
    R_arm = R - rotor.model.modes.structure.clamp
    target_m = np.asarray(moments, dtype=float)

    def residual(x):
        c = RotorControls(float(x[0]), float(x[1]), float(x[2]), omega)
        ps = periodic_state(rotor, hub, c)
        beta = flapping(ps.rev, R_arm)
        r0 = (-ps.mean[2] - thrust) / F
        if target == "moments":
            r12 = (ps.mean[3:5] - target_m) / (F * R)
        else:
            r12 = np.array([beta[1], beta[2]]) / 0.01
        return np.array([r0, r12[0], r12[1]]), ps, beta

    x = np.clip(np.array([controls0.theta0, controls0.theta1s, controls0.theta1c]), lo, hi)
    r, ps, beta = residual(x)
    base = rotor.get_state()
    J = None
    for it in range(1, max_iter + 1):
        if np.max(np.abs(r)) < tol:
            return TrimResult(
                RotorControls(float(x[0]), float(x[1]), float(x[2]), omega),
                ps,
                it - 1,
                r,
                beta,
                rotor.get_state(),
            )
        if J is None:
            J = np.empty((3, 3))
            for j in range(3):
                xp = x.copy()
                xp[j] += dtheta if xp[j] + dtheta <= hi[j] else -dtheta
                rotor.set_state(base)
                rp, _, _ = residual(xp)
                J[:, j] = (rp - r) / (xp[j] - x[j])
            rotor.set_state(base)
        try:
            dx = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            raise TrimError(f"rotor trim: singular Jacobian at controls {np.degrees(x)} deg") from None
        # limit the step to 3 deg per control
        s = min(1.0, math.radians(3.0) / max(np.max(np.abs(dx)), 1e-12))
        x_new = np.clip(x + s * dx, lo, hi)
        r_new, ps_new, beta_new = residual(x_new)
        # Broyden update of the Jacobian
        d = x_new - x
        if np.dot(d, d) > 0:
            J = J + np.outer((r_new - r) - J @ d, d) / np.dot(d, d)
        if np.max(np.abs(r_new)) > np.max(np.abs(r)) and it > 3:
            J = None  # poor model: rebuild by finite differences
        x, r, ps, beta = x_new, r_new, ps_new, beta_new
        base = rotor.get_state()
    if np.max(np.abs(r)) < tol:
        return TrimResult(
            RotorControls(float(x[0]), float(x[1]), float(x[2]), omega),
            ps,
            max_iter,
            r,
            beta,
            rotor.get_state(),
        )
    at_limit = [
        n
        for n, v, a, b in zip(("theta0", "theta1s", "theta1c"), x, lo, hi, strict=False)
        if abs(v - a) < 1e-9 or abs(v - b) < 1e-9
    ]
    extra = f"; controls at their limits: {', '.join(at_limit)}" if at_limit else ""
    raise TrimError(
        f"rotor trim did not converge in {max_iter} iterations: relative residual (thrust, "
        f"{'L, M' if target == 'moments' else 'beta1c, beta1s'}) = {np.array2string(r, precision=4)} at "
        f"controls (theta0, theta1s, theta1c) = {np.array2string(np.degrees(x), precision=3)} deg{extra}"
    )
