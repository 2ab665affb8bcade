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

Articulated blades (:class:`Articulation`, ``assemble(..., hinges=...)``): the beam starts at the inboard
hinge instead of a clamp. There w, v and phi stay fixed and the slope of the hinged motion (w' for the
flap hinge, v' for the lag hinge) is free, held by the hinge spring ``k`` to the hub: energy
½ k (slope)²; the outboard hinge is a node of the mesh where that slope is discontinuous: the elements
on its two sides get their own slope DOF (the outboard one appended to the global layout), joined by the
hinge spring, energy ½ k (slope_out − slope_in)². Hinge dampers ``c`` give the damping matrix
``C_hinge`` of the same pattern. Everything else (the centrifugal stiffening with the tension from the
rotor centre, the lag softening) is the beam's, so the rigid-blade limits follow:
ν_β² = 1 + e S_β / I_β + k_β/(I_β Ω²) and ν_ζ² = e S_ζ / I_ζ + k_ζ/(I_ζ Ω²), S and I the first and
second mass moments about each hinge of the blade outboard of it (for a uniform blade and one hinge,
ν_β² = 1 + 3e/(2(1 − e)) + k_β/(I_β Ω²); Johnson, *Rotorcraft Aeromechanics*, 2013, ch. 17). A blade
"rigid outboard" (``Articulation.rigid``) keeps only the two hinge rotations: the FE matrices are reduced
on the rigid shapes w = (r − e_β) β, v = (r − e_ζ) ζ outboard of each hinge (``BladeFE.basis``); its
bending stiffness does not enter. An infinite hinge spring is a clamp: the hingeless blade.

All inputs and outputs are SI (m, kg/m, N m², rad). Bad input raises ``ValueError`` naming the field.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = [
    "Articulation",
    "articulation_from_config",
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


class Articulation(NamedTuple):
    """Flap and lag hinges of an articulated blade (SI): ``flap``, ``lag`` hinge radii from the rotor
    centre [m], ``k_flap``, ``k_lag`` hinge springs [N m/rad], ``c_flap``, ``c_lag`` hinge dampers
    [N m s/rad], ``rigid``: the blade is rigid outboard of the hinges (module docstring)."""

    flap: float
    lag: float
    k_flap: float
    k_lag: float
    c_flap: float
    c_lag: float
    rigid: bool = False

    @property
    def root(self) -> float:
        """Radius of the inboard hinge, the root of the beam [m]."""
        return min(self.flap, self.lag)


def validate_articulation(h: Articulation, s: BladeStructure) -> Articulation:
    """Check the hinges against the blade (``ValueError`` naming the field)."""
    for name in Articulation._fields[:6]:
        v = getattr(h, name)
        number = isinstance(v, (int, float, np.floating, np.integer))
        if not (number and math.isfinite(float(v)) and v >= 0.0):
            raise ValueError(f"Articulation.{name}: must be a finite number >= 0, got {v!r}")
    if abs(h.root - s.clamp) > 1e-12 * s.radius:
        raise ValueError(f"Articulation: the inboard hinge ({h.root:g} m) must be the root of the blade "
                         f"structure (BladeStructure.clamp = {s.clamp:g} m)")
    if max(h.flap, h.lag) >= s.radius:
        raise ValueError(f"Articulation: hinges ({h.flap:g}, {h.lag:g} m) must lie inboard of the tip")
    return h


def articulation_from_config(cfg) -> Articulation | None:
    """The :class:`Articulation` of the ``[hinges]`` of an ``AircraftConfig`` (None for a hingeless rotor)."""
    hg = getattr(cfg, "hinges", None)
    if hg is None:
        return None
    return Articulation(float(hg.flap_hinge_offset), float(hg.lag_hinge_offset), float(hg.flap_spring),
                        float(hg.lag_spring), float(hg.flap_damper), float(hg.lag_damper), bool(hg.rigid))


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
    are multiplied by R. An articulated blade (``[hinges]``) starts at its inboard hinge; a blade rigid
    outboard of its hinges has no stiffnesses (1 N m² stands in: a rigid blade's shapes have no curvature,
    so they do not enter).
    """
    b, mr = cfg.blade, cfg.main_rotor
    R = mr.radius
    st = np.asarray(b.stations, dtype=float)
    m = b.distribution("mass_per_length", st)
    scale = float(m[0]) * mr.omega**2 * R**4
    hg = getattr(cfg, "hinges", None)
    clamp = b.clamp_offset * R if hg is None else min(hg.flap_hinge_offset, hg.lag_hinge_offset)

    def stiff(name):
        return b.distribution(name, st) * scale if getattr(b, name) is not None else np.ones_like(st)

    return blade_structure(
        radius=R,
        clamp=clamp,
        stations=st * R,
        mass=m,
        ei_flap=stiff("flap_stiffness"),
        ei_lag=stiff("lag_stiffness"),
        gj=stiff("torsion_stiffness"),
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
    Articulated blades (module docstring) also have: ``C_hinge`` the hinge dampers' damping matrix,
    ``basis`` (n_dof, n) the global DOFs of each coordinate of M, K (None: the identity on ``free``),
    ``elem_map`` (n_el, 11) the global DOFs of each element (w 4, v 4, phi 3; None: the standard layout
    of :func:`element_dofs`), ``hinges`` and ``rigid`` (coordinates = the two hinge rotations).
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
    C_hinge: np.ndarray | None = None
    basis: np.ndarray | None = None
    elem_map: np.ndarray | None = None
    hinges: Articulation | None = None
    rigid: bool = False


HINGE_TOL = 1e-6
"""Hinges closer than this fraction of the radius are one (coincident) hinge at the inboard radius."""


def hinged_nodes(s: BladeStructure, hinges: Articulation, n_elements: int) -> np.ndarray:
    """``n_elements`` elements from the inboard hinge to the tip with the outboard hinge on a node: equal
    elements on each side, in proportion to the lengths (at least one inboard of the outboard hinge)."""
    e0, e1 = hinges.root, max(hinges.flap, hinges.lag)
    n = int(n_elements)
    if e1 - e0 <= HINGE_TOL * s.radius:
        return np.linspace(e0, s.radius, n + 1)
    if n < 2:
        raise ValueError("assemble: an articulated blade with separate hinges needs at least 2 elements")
    n1 = min(n - 1, max(1, int(round(n * (e1 - e0) / (s.radius - e0)))))
    return np.concatenate((np.linspace(e0, e1, n1 + 1), np.linspace(e1, s.radius, n - n1 + 1)[1:]))


def assemble(s: BladeStructure, n_elements: int = 20, theta0: float = 0.0, nodes=None,
             hinges: Articulation | None = None) -> BladeFE:
    """Assemble M, K_el, K_cf of the rotating blade at root pitch ``theta0`` [rad] (at r = 0).

    ``nodes`` (optional): radii [m] of the FE nodes, strictly increasing from ``s.clamp`` to ``s.radius``;
    by default ``n_elements`` equal elements. ``hinges``: an articulated blade (module docstring); the
    outboard hinge must then be a node.
    """
    validate_structure(s)
    if hinges is not None:
        return _assemble_hinged(s, n_elements, theta0, nodes, validate_articulation(hinges, s))
    nodes = _mesh(s, n_elements, nodes, None)
    if not math.isfinite(theta0):
        raise ValueError(f"assemble: theta0 must be finite, got {theta0!r}")
    n_el = nodes.size - 1
    n_dof = NODE_DOFS * (n_el + 1) + n_el
    elem = np.array([np.concatenate(element_dofs(e, n_el)) for e in range(n_el)], dtype=np.int64)
    M, Ke, Kc = assemble_global(s, nodes, theta0, elem, n_dof)
    free = np.arange(NODE_DOFS, n_dof)  # clamp: node 0 fully fixed
    kind = np.empty(n_dof, dtype=np.int64)
    kind[: NODE_DOFS * (n_el + 1)] = np.tile([0, 0, 1, 1, 2], n_el + 1)
    kind[NODE_DOFS * (n_el + 1):] = 2
    ix = np.ix_(free, free)
    return BladeFE(
        M=M[ix], K_el=Ke[ix], K_cf=Kc[ix], nodes=nodes, free=free, n_dof=n_dof,
        kind_of_dof=kind[free], theta0=float(theta0), structure=s,
    )


def _mesh(s: BladeStructure, n_elements, nodes, hinges: Articulation | None) -> np.ndarray:
    """The FE nodes [m]: given (checked) or ``n_elements`` equal elements (:func:`hinged_nodes` for an
    articulated blade)."""
    if nodes is None:
        if int(n_elements) != n_elements or n_elements < 1:
            raise ValueError(f"assemble: n_elements must be a positive integer, got {n_elements!r}")
        if hinges is not None:
            return hinged_nodes(s, hinges, int(n_elements))
        return np.linspace(s.clamp, s.radius, int(n_elements) + 1)
    nodes = np.asarray(nodes, dtype=float)
    if (nodes.ndim != 1 or nodes.size < 2 or np.any(np.diff(nodes) <= 0)
            or abs(nodes[0] - s.clamp) > 1e-9 * s.radius or abs(nodes[-1] - s.radius) > 1e-9 * s.radius):
        raise ValueError("assemble: nodes must increase strictly from the clamp to the tip radius")
    return nodes


def _assemble_hinged(s: BladeStructure, n_elements, theta0: float, nodes, h: Articulation) -> BladeFE:
    """:func:`assemble` of an articulated blade (module docstring)."""
    nodes = _mesh(s, n_elements, nodes, h)
    if not math.isfinite(theta0):
        raise ValueError(f"assemble: theta0 must be finite, got {theta0!r}")
    n_el = nodes.size - 1
    tol = 1e-9 * s.radius
    e_out = max(h.flap, h.lag)
    separate = e_out - h.root > HINGE_TOL * s.radius
    j_out = int(np.argmin(np.abs(nodes - e_out)))
    if separate and abs(nodes[j_out] - e_out) > tol:
        raise ValueError(f"assemble: the outboard hinge at {e_out:g} m must be a node of the mesh")
    # global layout: the standard one plus, with separate hinges, the outboard side's slope at the hinge
    n_std = NODE_DOFS * (n_el + 1) + n_el
    n_dof = n_std + (1 if separate else 0)
    # element maps; the slope DOF of each kind: 1 (w') for flap, 3 (v') for lag within a node
    slope = {0: 1, 1: 3}
    kinds = {0: (h.flap, h.k_flap, h.c_flap), 1: (h.lag, h.k_lag, h.c_lag)}
    if not separate:  # coincident hinges: both at the root
        kinds = {k: (h.root, kk, cc) for k, (_, kk, cc) in kinds.items()}
    out_kind = (0 if h.flap > h.lag else 1) if separate else None
    elem = np.empty((n_el, 11), dtype=np.int64)
    for e in range(n_el):
        dw, dv, dp = element_dofs(e, n_el)
        elem[e] = np.concatenate((dw, dv, dp))
    if separate:
        col = 1 if out_kind == 0 else 5  # the left-end slope entry of the w (0..3) or v (4..7) block
        elem[j_out, col] = n_std
    # matrices in the global layout: the standard ones re-assembled through the element maps
    M, Ke, Kc = assemble_global(s, nodes, theta0, elem, n_dof)
    Ch = np.zeros((n_dof, n_dof))
    fixed = {0, 2, 4}  # w, v, phi at the root
    for k, (_, k_k, c_k) in kinds.items():
        if separate and k == out_kind:
            a, b = NODE_DOFS * j_out + slope[k], n_std
            for A, val in ((Ke, k_k), (Ch, c_k)):
                A[a, a] += val
                A[b, b] += val
                A[a, b] -= val
                A[b, a] -= val
        else:  # the hinge at the root: a spring to the hub
            Ke[slope[k], slope[k]] += k_k
            Ch[slope[k], slope[k]] += c_k
    if separate:
        fixed.add(slope[out_kind])  # the root slope of the kind hinged further out is clamped
    free = np.array([i for i in range(n_dof) if i not in fixed])
    kind = np.empty(n_dof, dtype=np.int64)
    kind[:n_std] = np.concatenate((np.tile([0, 0, 1, 1, 2], n_el + 1), np.full(n_el, 2)))
    if separate:
        kind[n_std] = out_kind
    if not h.rigid:
        ix = np.ix_(free, free)
        basis = np.zeros((n_dof, free.size))
        basis[free, np.arange(free.size)] = 1.0
        return BladeFE(M=M[ix], K_el=Ke[ix], K_cf=Kc[ix], nodes=nodes, free=free, n_dof=n_dof,
                       kind_of_dof=kind[free], theta0=float(theta0), structure=s, C_hinge=Ch[ix], basis=basis,
                       elem_map=elem, hinges=h, rigid=False)
    # rigid outboard: w = (r - e_flap) beta, v = (r - e_lag) zeta outboard of each hinge
    T = np.zeros((n_dof, 2))
    for k in (0, 1):
        e_k = kinds[k][0]
        for j, r in enumerate(nodes):
            if r < e_k - tol:
                continue
            T[NODE_DOFS * j + 2 * k, k] = r - e_k
            if separate and k == out_kind and j == j_out:
                T[n_std, k] = 1.0  # the outboard side's slope; the inboard side's stays 0
            else:
                T[NODE_DOFS * j + slope[k], k] = 1.0
    sym = lambda A: 0.5 * (A + A.T)
    return BladeFE(M=sym(T.T @ M @ T), K_el=sym(T.T @ Ke @ T), K_cf=sym(T.T @ Kc @ T), nodes=nodes,
                   free=free, n_dof=n_dof, kind_of_dof=np.array([0, 1]), theta0=float(theta0), structure=s,
                   C_hinge=sym(T.T @ Ch @ T), basis=T, elem_map=elem, hinges=h, rigid=True)


def assemble_global(s: BladeStructure, nodes: np.ndarray, theta0: float, elem: np.ndarray, n_dof: int):
    """M, K_el, K_cf (n_dof, n_dof) of the beam on ``nodes`` with the element DOF maps ``elem`` (n_el, 11)
    (the element matrices of :func:`assemble`, gathered into any global layout)."""
    n_el = nodes.size - 1
    h = np.diff(nodes)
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
    N, dN, ddN = hermite(xi, h[eg])
    L, dL = lagrange2(xi, h[eg])

    def el(A, B, f):
        out = np.zeros((n_el, A.shape[0], B.shape[0]))
        np.add.at(out, eg, np.einsum("ap,bp,p->pab", A, B, f * wg))
        return out

    mNN, tNN, mLL = el(N, N, p.mass), el(dN, dN, That), el(L, L, p.mass * p.k_m**2)
    kww, kvv, kwv = el(ddN, ddN, ei_ww), el(ddN, ddN, ei_vv), el(ddN, ddN, ei_wv)
    kpp, cpp = el(dL, dL, p.gj), el(L, L, prop)
    M = np.zeros((n_dof, n_dof))
    Ke = np.zeros((n_dof, n_dof))
    Kc = np.zeros((n_dof, n_dof))
    for e in range(n_el):
        dw, dv, dp = elem[e, 0:4], elem[e, 4:8], elem[e, 8:11]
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
    return M, Ke, Kc
