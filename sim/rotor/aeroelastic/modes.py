"""Coupled rotating modes of the elastic blade, and the modal interface of the time-marching model.

What
----
:func:`blade_modes` assembles the rotating-beam FEM of :mod:`sim.rotor.aeroelastic.structure` at the
root pitch ``theta`` and solves the generalised eigenproblem (K_el + Omega² K_cf) x = omega² M x at the
rotor speed ``omega`` (scipy.linalg.eigh; eigenvectors mass-normalised, xᵀ M x = 1). Each mode is
classified by its dominant motion: the kinetic-energy fraction xᵀ M_k x of the flap (w), lag (v) and
torsion (phi) DOFs (M has no cross terms between the three, so the fractions add up to 1). The lowest
``n_flap`` flap, ``n_lag`` lag and ``n_torsion`` torsion modes are kept, ordered by frequency.

Interface for the nonlinear time-marching model (NLTM)
-----------------------------------------------------
Blade frame: x_b radial out, y_b lead, z_b up. Flap w along +z_b, lag v along +y_b, elastic twist phi
about +x_b (nose up). The elastic deflections are u(r, t) = Σ_k q_k(t) u_k(r), u ∈ {w, v, phi}.

- ``BladeModes`` (NamedTuple):
  ``omega_ref`` [rad/s] rotor speed of the eigen-solution, ``theta0`` [rad] root pitch (at r = 0) used,
  ``freqs`` [rad/s] rotating natural frequencies at (omega_ref, theta0), ``kinds`` ("flap"/"lag"/
  "torsion"), ``kind_index`` (1-based within kind), ``fractions`` (n, 3) energy fractions (flap, lag,
  torsion); modal matrices ``M`` (= I), ``K_el`` (elastic, Omega-independent), ``K_cf`` (per Omega²),
  ``C`` = diag(2 zeta omega_k) from the structural damping ratio; FE data ``nodes`` [m], ``dofs``
  (n, n_dof) mode vectors in the global layout (clamp DOFs zero), ``structure``.
- Linear modal equations at any rotor speed Omega (no aerodynamics, no hub motion):
      M q'' + C q' + (K_el + Omega² K_cf) q = Q,
  which at Omega = omega_ref is diagonal with diag(freqs²). K_cf already holds the LINEAR centrifugal
  effects: the tension stiffening of flap and lag (T = Omega² ∫_r^R m ξ dξ, ξ from the rotor centre,
  hub offset included), the lag softening −Omega² ∫ m v² and the propeller moment
  Omega² ∫ m (k_m2² − k_m1²) cos 2θ phi² (θ = theta0 + twist r/R). A model that adds its own
  centrifugal/inertial loads must not count these linear terms twice (e.g. subtract K_cf or leave the
  linear parts of the inertial loads out). The pitch-coupled bending stiffness (θ(r) rotates EI_flap and
  EI_lag into w/v) is in K_el, evaluated at theta0; the Coriolis terms are not in K/C (they couple to
  the axial foreshortening and are nonlinear: see :func:`foreshortening`).
- :func:`modes_at` ``(modes, r) -> ModeShapes``: shapes at any radii r [m] (arrays shaped (n, n_r)):
  ``w, dw, ddw, v, dv, ddv, phi, dphi`` (value, d/dr, d²/dr²), evaluated with the element shape
  functions (exact within the FE approximation); zero inboard of the clamp. Cost: a gather and a small
  product, O(n · n_r); call it once at set-up for the aerodynamic stations.
- :func:`load_projection` ``(modes, r, dr) -> LoadProjection``: ``Pw, Pv, Pphi`` (n, n_r) = shape(r_i)
  · dr_i, so the generalised forces of distributed loads are
      Q_k = Σ_i (fz_i w_k(r_i) + fy_i v_k(r_i) + mx_i phi_k(r_i)) dr_i = Pw @ fz + Pv @ fy + Pphi @ mx
  (fz up [N/m], fy lead [N/m], mx nose-up moment about the elastic axis [N m/m]).
- :func:`foreshortening` ``(modes, r) -> A`` (n_r, n, n): A_jk(r) = ∫_clamp^r (w_j' w_k' + v_j' v_k') dξ,
  so the radial shortening of the elastic axis is u_fs(r) = −½ qᵀ A(r) q (moderate deflections).
- :func:`modal_integrals` ``(modes) -> ModalIntegrals``: the spanwise inertial integrals of the shapes,
  exact within the FE approximation (r from the rotor centre):
  ``m_w``/``m_v`` = ∫ m w_k / ∫ m v_k dr [kg^½], ``mr_w``/``mr_v`` = ∫ m r w_k / ∫ m r v_k dr,
  ``mk2_phi`` = ∫ m k_m² phi_k dr, ``mass``/``static``/``inertia`` = ∫ m dr, ∫ m r dr, ∫ m r² dr of the
  beam (clamp to tip), ``cf_fs`` (n, n) = ∫ m r A(r) dr (= ∫ T̂ (w_j' w_k' + v_j' v_k') dr: the
  centrifugal work on the foreshortening, i.e. the tension-stiffening part of K_cf), and ``cor_fs``
  (n, n, n) = ∫ m v_k(r) A_jl(r) dr, so the Coriolis lead force of the foreshortening velocity
  (−2 Omega m u̇_fs per length, u̇_fs = −qᵀ A q̇) has generalised force Q_k = 2 Omega Σ_jl cor_fs[k, j, l]
  q_j q̇_l.
- :func:`fe_quadrature` ``(modes, n_gauss) -> (r, weight)``: Gauss points and weights on the FE mesh, for
  exact spanwise integrals of shape products with :func:`~sim.rotor.aeroelastic.structure.properties_at`
  (e.g. Σ weight · m · w_k = ∫ m w_k dr).

Fan plot: :func:`fan_plot` (frequencies vs rotor speed) and :func:`save_fan_plot` (matplotlib PNG).
Reference: Hodges & Dowell, NASA TN D-7818 (1974); the rotating uniform cantilever of Wright et al. (1982).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import scipy.linalg

from sim.rotor.aeroelastic.structure import (
    NODE_DOFS,
    BladeFE,
    BladeStructure,
    assemble,
    hermite,
    lagrange2,
    mesh_quadrature,
    properties_at,
    structure_from_config,
)

__all__ = [
    "KINDS",
    "BladeModes",
    "ModeShapes",
    "LoadProjection",
    "blade_modes",
    "modes_from_fe",
    "solve_modes",
    "modes_at",
    "load_projection",
    "foreshortening",
    "fe_quadrature",
    "ModalIntegrals",
    "modal_integrals",
    "fan_plot",
    "save_fan_plot",
]

KINDS = ("flap", "lag", "torsion")


class BladeModes(NamedTuple):
    """Selected coupled rotating modes (see the module docstring for every field)."""

    omega_ref: float
    theta0: float
    freqs: np.ndarray
    kinds: tuple
    kind_index: tuple
    fractions: np.ndarray
    M: np.ndarray
    K_el: np.ndarray
    K_cf: np.ndarray
    C: np.ndarray
    damping_ratio: float
    nodes: np.ndarray
    dofs: np.ndarray
    structure: BladeStructure

    @property
    def n_modes(self) -> int:
        return len(self.freqs)

    @property
    def freqs_per_rev(self) -> np.ndarray:
        return self.freqs / self.omega_ref


class ModeShapes(NamedTuple):
    """Mode shapes at radii ``r`` [m]; every other field has shape (n_modes, n_r), SI (m/m, 1/m, rad/m)
    for modes normalised to unit modal mass."""

    r: np.ndarray
    w: np.ndarray
    dw: np.ndarray
    ddw: np.ndarray
    v: np.ndarray
    dv: np.ndarray
    ddv: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray


class LoadProjection(NamedTuple):
    """Shapes times strip widths: Q = Pw @ fz + Pv @ fy + Pphi @ mx (each (n_modes, n_r))."""

    r: np.ndarray
    dr: np.ndarray
    Pw: np.ndarray
    Pv: np.ndarray
    Pphi: np.ndarray


def solve_modes(fe: BladeFE, omega: float):
    """All eigen-solutions of the FE model at rotor speed ``omega`` [rad/s].

    Returns (freqs [rad/s] ascending, vectors (n_free, n_free) mass-normalised as columns, fractions
    (n_free, 3) of flap/lag/torsion kinetic energy). Negative eigenvalues (a statically unstable blade)
    give negative frequencies, -sqrt(|lambda|), so they are never mistaken for slow modes.
    """
    if not (math.isfinite(omega) and omega >= 0.0):
        raise ValueError(f"rotor speed omega must be finite and >= 0, got {omega!r} rad/s")
    lam, X = scipy.linalg.eigh(fe.K_el + omega * omega * fe.K_cf, fe.M)
    MX = fe.M @ X
    prod = X * MX  # per-DOF kinetic-energy contributions, column sums = 1
    frac = np.stack([prod[fe.kind_of_dof == k].sum(axis=0) for k in range(3)], axis=1)
    freqs = np.sign(lam) * np.sqrt(np.abs(lam))
    return freqs, X, frac


def _signs(fe: BladeFE, X: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """+1/-1 per mode so that the tip displacement of the dominant motion is positive."""
    n_el = fe.nodes.size - 1
    tip = NODE_DOFS * n_el - NODE_DOFS  # tip node in the free numbering
    sel = np.array([tip + 0, tip + 2, tip + 4])[kind]
    val = X[sel, np.arange(X.shape[1])]
    return np.where(val < 0.0, -1.0, 1.0)


def modes_from_fe(fe: BladeFE, omega: float, n_flap: int = 3, n_lag: int = 2,
                  n_torsion: int = 1) -> BladeModes:
    """Select the lowest ``n_flap``/``n_lag``/``n_torsion`` modes of each kind at ``omega`` [rad/s]."""
    want = {0: int(n_flap), 1: int(n_lag), 2: int(n_torsion)}
    for k, n in want.items():
        if n < 0:
            raise ValueError(f"n_{KINDS[k]}: must be >= 0, got {n}")
    if sum(want.values()) == 0:
        raise ValueError("need at least one mode (n_flap + n_lag + n_torsion > 0)")
    freqs, X, frac = solve_modes(fe, omega)
    kind = np.argmax(frac, axis=1)
    chosen, counts = [], {0: 0, 1: 0, 2: 0}
    for j in range(len(freqs)):
        k = int(kind[j])
        if counts[k] < want[k]:
            counts[k] += 1
            chosen.append((j, k, counts[k]))
    for k, n in want.items():
        if counts[k] < n:
            raise ValueError(
                f"only {counts[k]} {KINDS[k]} modes in the FE model ({fe.nodes.size - 1} elements), "
                f"{n} requested: use more elements"
            )
    idx = np.array([c[0] for c in chosen])
    kinds = np.array([c[1] for c in chosen])
    Phi = X[:, idx] * _signs(fe, X[:, idx], kinds)
    s = fe.structure
    sym = lambda A: 0.5 * (A + A.T)
    Mm = sym(Phi.T @ fe.M @ Phi)
    f = freqs[idx]
    dofs = np.zeros((len(idx), fe.n_dof))
    dofs[:, fe.free] = Phi.T
    return BladeModes(
        omega_ref=float(omega),
        theta0=fe.theta0,
        freqs=f.copy(),
        kinds=tuple(KINDS[k] for k in kinds),
        kind_index=tuple(int(c[2]) for c in chosen),
        fractions=frac[idx].copy(),
        M=Mm,
        K_el=sym(Phi.T @ fe.K_el @ Phi),
        K_cf=sym(Phi.T @ fe.K_cf @ Phi),
        C=np.diag(2.0 * s.damping_ratio * np.abs(f)),
        damping_ratio=s.damping_ratio,
        nodes=fe.nodes.copy(),
        dofs=dofs,
        structure=s,
    )


def _structure_and_omega(cfg, omega):
    if isinstance(cfg, BladeStructure):
        if omega is None:
            raise ValueError("blade_modes: omega [rad/s] is required with a BladeStructure")
        return cfg, float(omega)
    s = structure_from_config(cfg)
    return s, float(cfg.main_rotor.omega if omega is None else omega)


def blade_modes(
    cfg,
    omega: float | None = None,
    theta: float = 0.0,
    n_elements: int = 20,
    n_flap: int = 3,
    n_lag: int = 2,
    n_torsion: int = 1,
    nodes=None,
) -> BladeModes:
    """Coupled rotating modes of the blade.

    Parameters
    ----------
    cfg : ``AircraftConfig`` (main-rotor blade) or a :class:`BladeStructure`.
    omega : rotor speed [rad/s] (default: the configuration's operating speed).
    theta : root pitch theta0 [rad] at r = 0 (the built-in twist is added: θ = theta + twist r/R).
    n_elements : number of equal finite elements from the clamp to the tip (or give ``nodes`` [m]).
    n_flap, n_lag, n_torsion : modes kept of each kind.
    """
    s, om = _structure_and_omega(cfg, omega)
    fe = assemble(s, n_elements=n_elements, theta0=theta, nodes=nodes)
    return modes_from_fe(fe, om, n_flap=n_flap, n_lag=n_lag, n_torsion=n_torsion)


def _locate(modes: BladeModes, r):
    r = np.atleast_1d(np.asarray(r, dtype=float))
    if r.ndim != 1 or not np.all(np.isfinite(r)):
        raise ValueError("modes_at: r must be a 1-D array of finite radii [m]")
    nodes = modes.nodes
    R = nodes[-1]
    if np.any(r > R * (1.0 + 1e-12)) or np.any(r < 0.0):
        raise ValueError(f"modes_at: radii must lie in [0, R = {R:g}] m, got [{r.min():g}, {r.max():g}]")
    n_el = nodes.size - 1
    e = np.clip(np.searchsorted(nodes, r, side="right") - 1, 0, n_el - 1)
    h = nodes[e + 1] - nodes[e]
    xi = np.clip((r - nodes[e]) / h, 0.0, 1.0)
    inside = r >= nodes[0]
    return r, e, h, xi, inside, n_el


def modes_at(modes: BladeModes, r) -> ModeShapes:
    """Mode shapes and derivatives at radii ``r`` [m] (see the module docstring)."""
    r, e, h, xi, inside, n_el = _locate(modes, r)
    N, dN, ddN = hermite(xi, h)  # (4, n_r)
    L, dL = lagrange2(xi, h)  # (3, n_r)
    a, b = NODE_DOFS * e, NODE_DOFS * (e + 1)
    D = modes.dofs
    iw = np.stack((a, a + 1, b, b + 1))  # (4, n_r)
    iv = iw + 2
    ip = np.stack((a + 4, NODE_DOFS * (n_el + 1) + e, b + 4))
    Dw, Dv, Dp = D[:, iw], D[:, iv], D[:, ip]  # (n, 4|3, n_r)
    mask = inside.astype(float)

    def comb(Dx, S):
        return np.einsum("nar,ar->nr", Dx, S) * mask

    return ModeShapes(
        r=r,
        w=comb(Dw, N), dw=comb(Dw, dN), ddw=comb(Dw, ddN),
        v=comb(Dv, N), dv=comb(Dv, dN), ddv=comb(Dv, ddN),
        phi=comb(Dp, L), dphi=comb(Dp, dL),
    )


def load_projection(modes: BladeModes, r, dr) -> LoadProjection:
    """Per-mode spanwise weights for generalised forces at strips centred at ``r`` of widths ``dr`` [m]."""
    sh = modes_at(modes, r)
    dr = np.broadcast_to(np.asarray(dr, dtype=float), sh.r.shape).copy()
    if not np.all(np.isfinite(dr)) or np.any(dr < 0.0):
        raise ValueError("load_projection: dr must be finite and non-negative [m]")
    return LoadProjection(r=sh.r, dr=dr, Pw=sh.w * dr, Pv=sh.v * dr, Pphi=sh.phi * dr)


def fe_quadrature(modes: BladeModes, n_gauss: int = 4):
    """Gauss–Legendre points ``r`` [m] and weights [m] on the FE mesh, every element split at the
    property stations inside it: exact for integrands that are polynomials of degree 2 n_gauss − 1 on
    each piece (shape products times the piecewise-linear properties)."""
    r, w, _ = mesh_quadrature(modes.nodes, modes.structure.stations, n_gauss)
    return r, w


def foreshortening(modes: BladeModes, r) -> np.ndarray:
    """A(r) (n_r, n, n) with A_jk(r) = ∫_clamp^r (w_j' w_k' + v_j' v_k') dξ [1/m · m = -]; the radial
    shortening of the elastic axis is u_fs(r) = −½ qᵀ A(r) q. Exact within the FE approximation."""
    r = np.atleast_1d(np.asarray(r, dtype=float))
    nodes = modes.nodes
    gx, gw = np.polynomial.legendre.leggauss(3)  # slopes are quadratic per element: products degree 4
    gx = 0.5 * (gx + 1.0)
    gw = 0.5 * gw

    def integral(a, b):  # ∫_a^b over pieces within single elements (a, b arrays, same element)
        pts = a[:, None] + (b - a)[:, None] * gx[None, :]
        sh = modes_at(modes, pts.ravel())
        n = modes.n_modes
        dw = sh.dw.reshape(n, a.size, gx.size)
        dv = sh.dv.reshape(n, a.size, gx.size)
        wt = (b - a)[:, None] * gw[None, :]
        return np.einsum("jig,kig,ig->ijk", dw, dw, wt) + np.einsum("jig,kig,ig->ijk", dv, dv, wt)

    per_el = integral(nodes[:-1], nodes[1:])  # (n_el, n, n)
    cum = np.concatenate((np.zeros((1,) + per_el.shape[1:]), np.cumsum(per_el, axis=0)))
    rr, e, h, xi, inside, _ = _locate(modes, r)
    rc = np.maximum(rr, nodes[0])
    part = integral(nodes[e], rc)
    out = cum[e] + part
    out[~inside] = 0.0
    return out


class ModalIntegrals(NamedTuple):
    """Spanwise inertial integrals of the mode shapes (see the module docstring), SI."""

    m_w: np.ndarray
    m_v: np.ndarray
    mr_w: np.ndarray
    mr_v: np.ndarray
    mk2_phi: np.ndarray
    mass: float
    static: float
    inertia: float
    cf_fs: np.ndarray
    cor_fs: np.ndarray


def modal_integrals(modes: BladeModes, n_gauss: int = 6) -> ModalIntegrals:
    """Inertial integrals of the shapes by Gauss quadrature on the FE mesh (exact for a linear mass
    distribution within an element: shape products with A(r) are polynomials of degree ≤ 11 there)."""
    r, wt = fe_quadrature(modes, n_gauss)
    sh = modes_at(modes, r)
    p = properties_at(modes.structure, r)
    mw = p.mass * wt
    A = foreshortening(modes, r)  # (n_r, n, n)
    return ModalIntegrals(
        m_w=sh.w @ mw, m_v=sh.v @ mw, mr_w=sh.w @ (mw * r), mr_v=sh.v @ (mw * r),
        mk2_phi=sh.phi @ (mw * p.k_m**2),
        mass=float(mw.sum()), static=float((mw * r).sum()), inertia=float((mw * r * r).sum()),
        cf_fs=np.einsum("i,ijk->jk", mw * r, A),
        cor_fs=np.einsum("ki,ijl->kjl", sh.v * mw, A),
    )


def fan_plot(cfg, omegas, theta: float = 0.0, n_elements: int = 20, n_flap: int = 3, n_lag: int = 2,
             n_torsion: int = 1) -> dict:
    """Frequencies of the selected modes vs rotor speed (the FE model is assembled once).

    Returns ``{"omega_rad_s": [...], "omega_ref_rad_s": Omega_ref or None, "modes": [{"kind", "index",
    "freq_rad_s": [...]}, ...]}``; modes are tracked by kind and index within kind.
    """
    s, om_ref = _structure_and_omega(cfg, None if not isinstance(cfg, BladeStructure) else 1.0)
    omegas = np.asarray(omegas, dtype=float)
    fe = assemble(s, n_elements=n_elements, theta0=theta)
    table: dict[tuple, list] = {}
    for om in omegas:
        m = modes_from_fe(fe, float(om), n_flap, n_lag, n_torsion)
        for k, i, f in zip(m.kinds, m.kind_index, m.freqs, strict=True):
            table.setdefault((k, i), []).append(float(f))
    order = sorted(table, key=lambda key: (KINDS.index(key[0]), key[1]))
    return {
        "omega_rad_s": [float(o) for o in omegas],
        "omega_ref_rad_s": None if isinstance(cfg, BladeStructure) else om_ref,
        "modes": [{"kind": k, "index": i, "freq_rad_s": table[(k, i)]} for k, i in order],
    }


def save_fan_plot(fan: dict, path, max_per_rev: int = 8, title: str = "Blade fan plot") -> None:
    """Draw the fan plot (frequencies [Hz] vs rotor speed [rad/s], per-rev lines) into a PNG (atomic)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    om = np.asarray(fan["omega_rad_s"])
    fig, ax = plt.subplots(figsize=(8, 6), dpi=110)
    styles = {"flap": ("tab:blue", "-"), "lag": ("tab:green", "--"), "torsion": ("tab:red", "-.")}
    fmax = 0.0
    for mode in fan["modes"]:
        f = np.asarray(mode["freq_rad_s"]) / (2 * np.pi)
        fmax = max(fmax, float(np.max(f)))
        color, ls = styles[mode["kind"]]
        ax.plot(om, f, color=color, ls=ls, lw=2, label=f"{mode['kind']} {mode['index']}")
        ax.annotate(f"{mode['kind'][0].upper()}{mode['index']}", (om[-1], f[-1]), xytext=(4, 0),
                    textcoords="offset points", va="center", color=color, fontsize=9)
    ytop = fmax * 1.05
    for n in range(1, max_per_rev + 1):
        ax.plot(om, n * om / (2 * np.pi), color="0.6", lw=0.8, zorder=0)
        f_end = n * om[-1] / (2 * np.pi)
        # label where the line leaves the axes: the top edge, or the right end
        at = (2 * np.pi * ytop / n, ytop) if f_end > ytop else (om[-1], f_end)
        ax.annotate(f"{n}/rev", at, fontsize=8, color="0.4", xytext=(-14, -10) if f_end > ytop else (-26, 4),
                    textcoords="offset points")
    ref = fan.get("omega_ref_rad_s")
    if ref:
        ax.axvline(ref, color="k", lw=1, ls=":")
        ax.annotate(f"Ω_ref = {ref:g} rad/s", (ref, 0.02 * fmax), rotation=90, fontsize=8,
                    xytext=(-10, 0), textcoords="offset points")
    ax.set_xlim(om[0], om[-1] * 1.08)
    ax.set_ylim(0, ytop)
    ax.set_xlabel("rotor speed Ω [rad/s]")
    ax.set_ylabel("frequency [Hz]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8, ncol=2)
    from rotor_db.atomic import atomic_open

    try:
        with atomic_open(path, "wb") as fh:
            fig.savefig(fh, format="png")
    finally:
        plt.close(fig)
