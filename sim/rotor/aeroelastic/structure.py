"""Rotating-beam finite elements for the elastic blade (Euler–Bernoulli, flap–lag–torsion).

What
----
A cantilever beam clamped at the hub offset ``clamp`` and running to the tip ``radius``, discretised in
``n_elements`` elements:

- flap bending ``w`` (up, +z_b) and lag bending ``v`` (lead, +y_b): Hermite cubic elements, nodal DOFs
  (w, w', v, v');
- elastic torsion ``phi`` (nose up, about +x_b): quadratic Lagrange elements (nodal phi plus one
  internal mid-element phi).

Node DOF layout (global, before the clamp is removed): node i holds ``[w, w', v, v', phi]`` at
``5 i .. 5 i + 4``; the mid-element torsion DOF of element e is at ``5 (n_el + 1) + e``. Node 0 is the
clamp; its five DOFs are removed (``BladeFE.free``).

Matrices (Hodges & Dowell, NASA TN D-7818, 1974, linearised about the
undeformed pitched blade, elastic axis = mass axis = aerodynamic centre):

- consistent mass ``M``: ∫ m (δw w + δv v) + m k_m² δphi phi dx;
- elastic stiffness ``K_el`` (Omega-independent):
  ∫ EI_ww w''² + 2 EI_wv w'' v'' + EI_vv v''² + GJ phi'² dx, with the principal-axis stiffnesses rotated
  by the pitch theta(r) = theta0 + twist·r/R (theta0 at the rotor centre, Padfield's convention):
  EI_ww = EI_flap cos²θ + EI_lag sin²θ, EI_vv = EI_flap sin²θ + EI_lag cos²θ,
  EI_wv = (EI_lag − EI_flap) sinθ cosθ (Hodges & Dowell Eq. 43 stiffness terms);
- centrifugal stiffness per Omega², ``K_cf`` (the full stiffness is K_el + Omega² K_cf):
  ∫ T̂(r) (w'² + v'²) dx  (centrifugal stiffening, T = Omega² T̂, T̂(r) = ∫_r^R m ξ dξ with ξ from the
  rotor centre, so the hub offset is included)
  − ∫ m v² dx            (lag softening: the in-plane component of the centrifugal force)
  + ∫ m (k_m2² − k_m1²) cos 2θ phi² dx  (propeller moment, "tennis racket" term in torsion).

Mesh convergence: the elements are conforming and the mass is consistent, so the frequencies are
Rayleigh–Ritz upper bounds and decrease monotonically on nested meshes.

All inputs and outputs are SI (m, kg/m, N m², rad). Bad input raises ``ValueError`` naming the field.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = [
    "BladeStructure",
    "BladeFE",
    "blade_structure",
    "structure_from_config",
    "validate_structure",
    "properties_at",
    "tension_per_omega2",
    "assemble",
    "hermite",
    "lagrange2",
    "NODE_DOFS",
    "mesh_quadrature",
]

NODE_DOFS = 5  # w, w', v, v', phi
N_GAUSS = 5  # per piece: exact to degree 9


class BladeStructure(NamedTuple):
    """Structural description of one blade (SI). Distributed properties are given at ``stations`` and
    interpolated linearly between them (held constant outside).

    Fields
    ------
    radius : rotor radius R [m] (the beam tip)
    clamp : radius of the clamp (hub offset) [m]; the beam is a cantilever from there to the tip
    stations : radii r [m] of the property stations (strictly increasing)
    mass : mass per length [kg/m]
    ei_flap : out-of-plane (flatwise) principal bending stiffness EI_y [N m²]
    ei_lag : in-plane (chordwise) principal bending stiffness EI_z [N m²]
    gj : torsion stiffness [N m²]
    k_m : polar mass radius of gyration [m] (torsional inertia per length m k_m²)
    k_m1, k_m2 : mass radii of gyration about the chord and normal to it [m] (propeller moment)
    twist : linear built-in twist over the radius [rad] (theta = theta0 + twist r/R)
    damping_ratio : structural damping ratio of every mode [-]
    """

    radius: float
    clamp: float
    stations: np.ndarray
    mass: np.ndarray
    ei_flap: np.ndarray
    ei_lag: np.ndarray
    gj: np.ndarray
    k_m: np.ndarray
    k_m1: np.ndarray
    k_m2: np.ndarray
    twist: float
    damping_ratio: float


_POSITIVE = ("mass", "ei_flap", "ei_lag", "gj", "k_m")
_NONNEG = ("k_m1", "k_m2")


def validate_structure(s: BladeStructure) -> BladeStructure:
    """Check a :class:`BladeStructure` for non-physical values; raise ``ValueError`` naming the field."""
    for name in ("radius", "clamp", "twist", "damping_ratio"):
        val = getattr(s, name)
        if not (isinstance(val, (int, float, np.floating, np.integer)) and math.isfinite(float(val))):
            raise ValueError(f"BladeStructure.{name}: must be a finite number, got {val!r}")
    if not s.radius > 0.0:
        raise ValueError(f"BladeStructure.radius: must be positive, got {s.radius!r} m")
    if not 0.0 <= s.clamp < s.radius:
        raise ValueError(f"BladeStructure.clamp: must be in [0, radius = {s.radius:g}) m, got {s.clamp!r} m")
    if not 0.0 <= s.damping_ratio < 1.0:
        raise ValueError(f"BladeStructure.damping_ratio: must be in [0, 1), got {s.damping_ratio!r}")
    st = np.asarray(s.stations, dtype=float)
    if st.ndim != 1 or st.size < 1 or not np.all(np.isfinite(st)):
        raise ValueError(f"BladeStructure.stations: need a 1-D array of finite radii [m], got {s.stations!r}")
    if np.any(np.diff(st) <= 0.0):
        raise ValueError("BladeStructure.stations: radii must be strictly increasing")
    for name in _POSITIVE + _NONNEG:
        a = np.asarray(getattr(s, name), dtype=float)
        if a.shape != st.shape:
            raise ValueError(f"BladeStructure.{name}: {a.size} values for {st.size} stations")
        bad = ~np.isfinite(a) | ((a <= 0.0) if name in _POSITIVE else (a < 0.0))
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            need = "positive" if name in _POSITIVE else "non-negative"
            raise ValueError(
                f"BladeStructure.{name}: must be finite and {need}, got {a[i]!r} at station {i} "
                f"(r = {st[i]:g} m)"
            )
    return s


def blade_structure(
    radius,
    clamp,
    stations,
    mass,
    ei_flap,
    ei_lag,
    gj,
    k_m,
    k_m1=0.0,
    k_m2=None,
    twist=0.0,
    damping_ratio=0.0,
) -> BladeStructure:
    """Build and validate a :class:`BladeStructure` from numbers or arrays (SI).

    Scalars are broadcast over ``stations``; ``k_m2`` defaults to ``sqrt(k_m² − k_m1²)`` (thin section).
    """
    st = np.atleast_1d(np.asarray(stations, dtype=float))

    def arr(name, v):
        a = np.asarray(v, dtype=float)
        if a.ndim == 0:
            return np.full(st.shape, float(a))
        if a.shape != st.shape:
            raise ValueError(f"BladeStructure.{name}: {a.size} values for {st.size} stations")
        return a.copy()

    km = arr("k_m", k_m)
    km1 = arr("k_m1", k_m1)
    km2 = np.sqrt(np.maximum(km**2 - km1**2, 0.0)) if k_m2 is None else arr("k_m2", k_m2)
    s = BladeStructure(
        radius=float(radius),
        clamp=float(clamp),
        stations=st.copy(),
        mass=arr("mass", mass),
        ei_flap=arr("ei_flap", ei_flap),
        ei_lag=arr("ei_lag", ei_lag),
        gj=arr("gj", gj),
        k_m=km,
        k_m1=km1,
        k_m2=km2,
        twist=float(twist),
        damping_ratio=float(damping_ratio),
    )
    return validate_structure(s)


def structure_from_config(cfg) -> BladeStructure:
    """:class:`BladeStructure` of the main-rotor blade of an ``AircraftConfig``.

    The published stiffnesses are non-dimensional with m0 Omega_ref² R⁴ (m0 = mass per length at the first
    station, Omega_ref = ``main_rotor.omega``) and become dimensional here; radii of gyration given in r/R
    are multiplied by R.
    """
    b, mr = cfg.blade, cfg.main_rotor
    R = mr.radius
    st = np.asarray(b.stations, dtype=float)
    m = b.distribution("mass_per_length", st)
    scale = float(m[0]) * mr.omega**2 * R**4
    return blade_structure(
        radius=R,
        clamp=b.clamp_offset * R,
        stations=st * R,
        mass=m,
        ei_flap=b.distribution("flap_stiffness", st) * scale,
        ei_lag=b.distribution("lag_stiffness", st) * scale,
        gj=b.distribution("torsion_stiffness", st) * scale,
        k_m=b.distribution("mass_radius_of_gyration", st) * R,
        k_m1=b.distribution("km1", st) * R,
        k_m2=b.distribution("km2", st) * R,
        twist=mr.twist,
        damping_ratio=b.structural_damping_ratio,
    )


class SectionProperties(NamedTuple):
    """Structural properties at radii r (arrays of the shape of r), SI."""

    mass: np.ndarray
    ei_flap: np.ndarray
    ei_lag: np.ndarray
    gj: np.ndarray
    k_m: np.ndarray
    k_m1: np.ndarray
    k_m2: np.ndarray


def properties_at(s: BladeStructure, r) -> SectionProperties:
    """Properties at radii ``r`` [m]: linear interpolation between stations, constant outside."""
    r = np.asarray(r, dtype=float)
    st = s.stations
    return SectionProperties(*(np.interp(r, st, getattr(s, n)) for n in SectionProperties._fields))


def tension_per_omega2(s: BladeStructure, r) -> np.ndarray:
    """Centrifugal tension per Omega², T̂(r) = ∫_r^R m(ξ) ξ dξ [kg m], ξ from the rotor centre.

    Exact for the piecewise-linear mass distribution (3-point Gauss on each linear piece).
    """
    r = np.asarray(r, dtype=float)
    R = s.radius
    if np.any(r > R * (1 + 1e-12)) or np.any(r < 0.0):
        raise ValueError(f"tension_per_omega2: radii must lie in [0, R = {R:g}] m")
    r = np.clip(r, 0.0, R)
    inner = s.stations[(s.stations > 0.0) & (s.stations < R)]
    b = np.concatenate(([0.0], inner, [R]))  # breakpoints of the piecewise-linear m(ξ)
    gx, gw = np.polynomial.legendre.leggauss(3)

    def seg(a, c):  # ∫_a^c m ξ dξ on pieces where m is linear
        h = 0.5 * (c - a)
        xi = 0.5 * (a + c)[..., None] + h[..., None] * gx
        return np.sum(np.interp(xi, s.stations, s.mass) * xi * gw, axis=-1) * h

    piece = seg(b[:-1], b[1:])
    tail = np.concatenate((np.cumsum(piece[::-1])[::-1], [0.0]))  # ∫_{b_j}^R
    j = np.clip(np.searchsorted(b, r, side="right") - 1, 0, b.size - 2)
    return tail[j + 1] + seg(r, b[j + 1])


def hermite(xi, h):
    """Hermite cubic shape functions on an element of length h at local coordinates xi in [0, 1].

    Returns (N, dN, ddN), each of shape (4,) + xi.shape, for the DOFs (u_a, u'_a, u_b, u'_b); the
    derivatives are with respect to the physical coordinate.
    """
    xi = np.asarray(xi, dtype=float)
    x2, x3 = xi * xi, xi * xi * xi
    N = np.stack((1 - 3 * x2 + 2 * x3, h * (xi - 2 * x2 + x3), 3 * x2 - 2 * x3, h * (-x2 + x3)))
    dN = np.stack((-6 * xi + 6 * x2, h * (1 - 4 * xi + 3 * x2), 6 * xi - 6 * x2, h * (-2 * xi + 3 * x2))) / h
    ddN = np.stack((-6 + 12 * xi, h * (-4 + 6 * xi), 6 - 12 * xi, h * (-2 + 6 * xi))) / (h * h)
    return N, dN, ddN


def lagrange2(xi, h):
    """Quadratic Lagrange shape functions (nodes at xi = 0, 1/2, 1; DOF order: a, mid, b) and their
    physical derivatives, each of shape (3,) + xi.shape."""
    xi = np.asarray(xi, dtype=float)
    N = np.stack(((1 - xi) * (1 - 2 * xi), 4 * xi * (1 - xi), xi * (2 * xi - 1)))
    dN = np.stack((4 * xi - 3, 4 - 8 * xi, 4 * xi - 1)) / h
    return N, dN


def mesh_quadrature(nodes, breaks, n_gauss: int = N_GAUSS):
    """Gauss–Legendre points on a mesh, each element split at the property stations ``breaks`` that fall
    inside it, so integrands with the piecewise-linear properties are smooth on every piece.

    Returns (r [m], weight [m], element index) flattened; exact for piecewise polynomials of degree
    2 n_gauss − 1.
    """
    nodes = np.asarray(nodes, dtype=float)
    br = np.asarray(breaks, dtype=float)
    tol = 1e-12 * (nodes[-1] - nodes[0])
    inner = br[(br > nodes[0] + tol) & (br < nodes[-1] - tol)]
    inner = inner[np.min(np.abs(inner[:, None] - nodes[None, :]), axis=1) > tol] if inner.size else inner
    edges = np.union1d(nodes, inner)
    gx, gw = np.polynomial.legendre.leggauss(int(n_gauss))
    h = np.diff(edges)
    r = edges[:-1, None] + h[:, None] * 0.5 * (gx + 1.0)
    w = h[:, None] * 0.5 * gw
    mid = 0.5 * (edges[:-1] + edges[1:])
    e = np.clip(np.searchsorted(nodes, mid) - 1, 0, nodes.size - 2)
    return r.ravel(), w.ravel(), np.repeat(e, gx.size)


def element_dofs(e: int, n_el: int):
    """Global DOF indices (w[4], v[4], phi[3]) of element e."""
    a, b = NODE_DOFS * e, NODE_DOFS * (e + 1)
    w = np.array([a, a + 1, b, b + 1])
    v = np.array([a + 2, a + 3, b + 2, b + 3])
    p = np.array([a + 4, NODE_DOFS * (n_el + 1) + e, b + 4])
    return w, v, p


class BladeFE(NamedTuple):
    """Assembled finite-element model (global matrices on the free DOFs).

    ``M``, ``K_el``, ``K_cf``: (n_free, n_free); stiffness at rotor speed Omega is K_el + Omega² K_cf.
    ``nodes``: radii [m] of the FE nodes (nodes[0] = clamp, nodes[-1] = R). ``free``: indices of the free
    DOFs in the global layout (see module docstring); ``n_dof``: size of the global layout.
    ``kind_of_dof``: 0 flap, 1 lag, 2 torsion per free DOF. ``theta0``: pitch at r = 0 [rad].
    """

    M: np.ndarray
    K_el: np.ndarray
    K_cf: np.ndarray
    nodes: np.ndarray
    free: np.ndarray
    n_dof: int
    kind_of_dof: np.ndarray
    theta0: float
    structure: BladeStructure


def assemble(s: BladeStructure, n_elements: int = 20, theta0: float = 0.0, nodes=None) -> BladeFE:
    """Assemble M, K_el, K_cf of the rotating blade at root pitch ``theta0`` [rad] (at r = 0).

    ``nodes`` (optional): radii [m] of the FE nodes, strictly increasing from ``s.clamp`` to ``s.radius``;
    by default ``n_elements`` equal elements.
    """
    validate_structure(s)
    if nodes is None:
        if int(n_elements) != n_elements or n_elements < 1:
            raise ValueError(f"assemble: n_elements must be a positive integer, got {n_elements!r}")
        nodes = np.linspace(s.clamp, s.radius, int(n_elements) + 1)
    else:
        nodes = np.asarray(nodes, dtype=float)
        if (nodes.ndim != 1 or nodes.size < 2 or np.any(np.diff(nodes) <= 0)
                or abs(nodes[0] - s.clamp) > 1e-9 * s.radius or abs(nodes[-1] - s.radius) > 1e-9 * s.radius):
            raise ValueError("assemble: nodes must increase strictly from the clamp to the tip radius")
    if not math.isfinite(theta0):
        raise ValueError(f"assemble: theta0 must be finite, got {theta0!r}")
    n_el = nodes.size - 1
    n_dof = NODE_DOFS * (n_el + 1) + n_el
    M = np.zeros((n_dof, n_dof))
    Ke = np.zeros((n_dof, n_dof))
    Kc = np.zeros((n_dof, n_dof))
    h = np.diff(nodes)
    # Gauss points of every element, split at the property stations (exact for piecewise-linear data)
    rg, wg, eg = mesh_quadrature(nodes, s.stations)
    xi = (rg - nodes[eg]) / h[eg]
    p = properties_at(s, rg)
    th = theta0 + s.twist * rg / s.radius
    c, sn = np.cos(th), np.sin(th)
    ei_ww = p.ei_flap * c * c + p.ei_lag * sn * sn
    ei_vv = p.ei_flap * sn * sn + p.ei_lag * c * c
    ei_wv = (p.ei_lag - p.ei_flap) * sn * c
    That = tension_per_omega2(s, rg)
    prop = p.mass * (p.k_m2**2 - p.k_m1**2) * np.cos(2 * th)
    N, dN, ddN = hermite(xi, h[eg])  # (4, n_points)
    L, dL = lagrange2(xi, h[eg])  # (3, n_points)

    def elem(A, B, f):  # element matrices sum_p f_p A_ap B_bp, grouped by element: (n_el, a, b)
        out = np.zeros((n_el, A.shape[0], B.shape[0]))
        np.add.at(out, eg, np.einsum("ap,bp,p->pab", A, B, f * wg))
        return out

    mNN = elem(N, N, p.mass)
    tNN = elem(dN, dN, That)
    mLL = elem(L, L, p.mass * p.k_m**2)
    kww, kvv, kwv = elem(ddN, ddN, ei_ww), elem(ddN, ddN, ei_vv), elem(ddN, ddN, ei_wv)
    kpp, cpp = elem(dL, dL, p.gj), elem(L, L, prop)
    for e in range(n_el):
        dw, dv, dp = element_dofs(e, n_el)
        M[np.ix_(dw, dw)] += mNN[e]
        M[np.ix_(dv, dv)] += mNN[e]
        M[np.ix_(dp, dp)] += mLL[e]
        Ke[np.ix_(dw, dw)] += kww[e]
        Ke[np.ix_(dv, dv)] += kvv[e]
        Ke[np.ix_(dw, dv)] += kwv[e]
        Ke[np.ix_(dv, dw)] += kwv[e].T
        Ke[np.ix_(dp, dp)] += kpp[e]
        Kc[np.ix_(dw, dw)] += tNN[e]
        Kc[np.ix_(dv, dv)] += tNN[e] - mNN[e]
        Kc[np.ix_(dp, dp)] += cpp[e]
    free = np.arange(NODE_DOFS, n_dof)  # clamp: node 0 fully fixed
    kind = np.empty(n_dof, dtype=np.int64)
    kind[: NODE_DOFS * (n_el + 1)] = np.tile([0, 0, 1, 1, 2], n_el + 1)
    kind[NODE_DOFS * (n_el + 1):] = 2
    ix = np.ix_(free, free)
    return BladeFE(
        M=M[ix], K_el=Ke[ix], K_cf=Kc[ix], nodes=nodes, free=free, n_dof=n_dof,
        kind_of_dof=kind[free], theta0=float(theta0), structure=s,
    )
