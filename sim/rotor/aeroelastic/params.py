"""From the aircraft configuration to the kernel inputs of the aeroelastic rotor (:class:`KernelParams`).

The blade is integrated spanwise by Gauss–Legendre quadrature on three intervals: ``n_inboard`` points
from the clamp to the root cut-out (structure and inertia only), ``n_aero`` points from the root
cut-out to the tip-loss radius B R (structure, inertia and aerodynamics) and ``n_tip`` points from B R
to the tip (no lift; drag and moment only). The coupled modes come from the rotating-beam
FEM (``modes.py``) at the operating speed and a reference root pitch ``theta_ref`` (the nonlinear kernel
corrects for the actual pitch, see ``dynamics.py``).

Blade models (``ModelOptions.blade``):

- ``"elastic"`` (default): the coupled flap-lag-torsion modes of the ``[blade]`` beam;
- ``"rigid"``: the centre-spring rigid blade (Padfield, *Helicopter Flight Dynamics*, 2nd ed., sec.
  3.2.1, the Helisim rotor): one flap degree of freedom beta about a hinge at the rotor centre with the
  hub spring ``main_rotor.flap_spring_N_m_per_rad`` K_beta and the flap inertia
  ``main_rotor.flap_inertia_kg_m2`` I_beta; the ``[blade]`` mass distribution scaled so that
  ``int m r^2 dr = I_beta``, no lag or torsion (stiff), the same aerodynamics, inflow and hub-load
  summation as the elastic blade. Mode shape ``w = r beta``; in unit modal mass ``q = sqrt(I_beta) beta``,
  ``K_el = K_beta / I_beta``, ``K_cf = 1`` (the centrifugal stiffness of a centre hinge), so the
  flap frequency is ``lambda_beta^2 = 1 + K_beta / (I_beta Omega^2)`` per rev.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sim.rotor.aeroelastic.aero import INDICIAL_N_LAG
from sim.rotor.aeroelastic.airfoil import AirfoilTable, build_naca23012_table
from sim.rotor.aeroelastic.dynamics import (
    AERO_QUASI_STEADY,
    AERO_UNSTEADY,
    INFLOW_PETERS_HE,
    INFLOW_PITT_PETERS,
    KernelParams,
)
from sim.rotor.aeroelastic.modes import BladeModes, blade_modes, foreshortening, modes_at
from sim.rotor.aeroelastic.peters_he import layout as ph_layout
from sim.rotor.aeroelastic.structure import properties_at

__all__ = ["ModelOptions", "RotorModel", "build_model", "kernel_params", "rigid_blade_modes", "AERO_MODELS",
           "BLADE_MODELS", "INFLOW_MODELS"]


class ModelOptions(NamedTuple):
    """Discretisation options of the aeroelastic rotor.

    ``n_flap``, ``n_lag``, ``n_torsion``: modes kept; ``n_elements``: FE elements; ``n_aero`` (>= 15)
    aerodynamic Gauss stations from the root cut-out to the tip, ``n_inboard`` structural stations from
    the clamp to the cut-out; ``dpsi_deg``: azimuth step of the time marching [deg] (360/dpsi_deg must
    be an integer); ``theta_ref_deg``: root pitch at which the modes are computed [deg];
    ``q_limit_deflection_R`` / ``q_limit_twist_rad``: a run is declared diverged when one mode alone
    gives a bending deflection above this fraction of R or a twist above this angle; ``tip_loss_B``:
    no lift outboard of B R (Johnson, *Helicopter Theory* sec. 2.6.1: B about 0.97, or
    1 - sqrt(2 C_T)/N_b = 0.975 at the Bo-105 design C_T), with ``n_tip`` drag-only stations there
    (B = 1: no tip loss).

    Model options (the defaults are the model the shipped rotor database was identified from):
    ``aero``: ``"quasi-steady"`` (Greenberg, ``aero.section_loads``) or ``"unsteady"`` (the attached-flow
    indicial model of Leishman and Beddoes with compressibility, ``aero.section_loads_indicial``); ``inflow``:
    ``"pitt-peters"`` (3 states, ``inflow.py``), ``"peters-he"`` (``peters_he.py``, harmonics
    0..``ph_max_harmonic``, radial shapes up to the power ``ph_max_power``) or ``"uniform"`` (momentum
    lambda0 only, no first-harmonic inflow: an ablation of the Pitt–Peters model).

    Physics switches (``dynamics.py``, "Switches"): ``blade`` "elastic" | "rigid" (module docstring);
    ``wake_curvature``: the wake-curvature inflow with ``main_rotor.wake_curvature_factor`` K_R (with the
    Pitt–Peters inflow; the Peters–He option has no wake-curvature term); ``hub_rate_blades``,
    ``hub_rate_loads``: False leaves the hub angular velocity out of the blades' inertial loads in their
    equations / in the hub-load summation (ablation diagnostics, not physics)."""

    n_flap: int = 3
    n_lag: int = 2
    n_torsion: int = 1
    n_elements: int = 20
    n_aero: int = 16
    n_inboard: int = 4
    dpsi_deg: float = 5.0
    theta_ref_deg: float = 0.0
    q_limit_deflection_R: float = 0.5
    q_limit_twist_rad: float = 1.0
    tip_loss_B: float = 0.97
    n_tip: int = 3
    aero: str = "quasi-steady"
    inflow: str = "pitt-peters"
    ph_max_harmonic: int = 5
    ph_max_power: int = 6
    blade: str = "elastic"
    wake_curvature: bool = True
    hub_rate_blades: bool = True
    hub_rate_loads: bool = True


AERO_MODELS = ("quasi-steady", "unsteady")
INFLOW_MODELS = ("pitt-peters", "peters-he", "uniform")
BLADE_MODELS = ("elastic", "rigid")


class RotorModel(NamedTuple):
    """The assembled model: kernel parameters, airfoil table, modes and the main-rotor data."""

    params: KernelParams
    table: AirfoilTable
    modes: BladeModes
    options: ModelOptions
    radius: float
    omega: float
    blades: int
    solidity: float
    control_range: tuple  # ((lo, hi) collective, (lo, hi) theta1s, (lo, hi) theta1c) [rad]


def _gauss(a: float, b: float, n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (a + b) + 0.5 * (b - a) * x, 0.5 * (b - a) * w


def _gauss_split(a: float, b: float, n: int, at: float):
    """``n`` Gauss points on [a, b], split into two rules at ``at`` when it lies inside (in proportion to
    the lengths, at least 2 on each side)."""
    tol = 1e-9 * (b - a)
    if not a + tol < at < b - tol or n < 4:
        return _gauss(a, b, n)
    n1 = min(n - 2, max(2, int(round(n * (at - a) / (b - a)))))
    x1, w1 = _gauss(a, at, n1)
    x2, w2 = _gauss(at, b, n - n1)
    return np.concatenate((x1, x2)), np.concatenate((w1, w2))


def check_options(opt: ModelOptions) -> ModelOptions:
    """Validate the options; ``ValueError`` naming the option."""
    for name in ("n_flap", "n_lag", "n_torsion"):
        v = getattr(opt, name)
        if int(v) != v or v < 0:
            raise ValueError(f"rotor option {name}: must be an integer >= 0, got {v!r}")
    if opt.n_flap + opt.n_lag + opt.n_torsion < 1:
        raise ValueError("rotor options: need at least one mode")
    if int(opt.n_aero) != opt.n_aero or opt.n_aero < 15:
        raise ValueError(
            f"rotor option n_aero: need an integer >= 15 aerodynamic stations, got {opt.n_aero!r}"
        )
    if int(opt.n_inboard) != opt.n_inboard or opt.n_inboard < 1:
        raise ValueError(f"rotor option n_inboard: need an integer >= 1, got {opt.n_inboard!r}")
    d = float(opt.dpsi_deg)
    if not (math.isfinite(d) and 0.0 < d <= 30.0):
        raise ValueError(f"rotor option dpsi_deg: must be in (0, 30] deg, got {opt.dpsi_deg!r}")
    n_rev = 360.0 / d
    if abs(n_rev - round(n_rev)) > 1e-9:
        raise ValueError(f"rotor option dpsi_deg: 360 / dpsi_deg must be an integer, got {opt.dpsi_deg!r}")
    if not (math.isfinite(opt.tip_loss_B) and 0.8 <= opt.tip_loss_B <= 1.0):
        raise ValueError(f"rotor option tip_loss_B: must be in [0.8, 1], got {opt.tip_loss_B!r}")
    if int(opt.n_tip) != opt.n_tip or opt.n_tip < 1:
        raise ValueError(f"rotor option n_tip: need an integer >= 1, got {opt.n_tip!r}")
    if not math.isfinite(opt.theta_ref_deg):
        raise ValueError(f"rotor option theta_ref_deg: must be finite, got {opt.theta_ref_deg!r}")
    if opt.aero not in AERO_MODELS:
        raise ValueError(f"rotor option aero: must be one of {', '.join(AERO_MODELS)}, got {opt.aero!r}")
    for name, allowed in (("blade", BLADE_MODELS), ("inflow", INFLOW_MODELS)):
        if getattr(opt, name) not in allowed:
            raise ValueError(f"rotor option {name}: must be one of {', '.join(allowed)}, got "
                             f"{getattr(opt, name)!r}")
    for name in ("ph_max_harmonic", "ph_max_power"):
        v = getattr(opt, name)
        if int(v) != v or v < 1:
            raise ValueError(f"rotor option {name}: must be an integer >= 1, got {v!r}")
    if opt.ph_max_power < opt.ph_max_harmonic:
        raise ValueError(f"rotor option ph_max_power = {opt.ph_max_power!r} must be >= ph_max_harmonic = "
                         f"{opt.ph_max_harmonic!r}")
    for name in ("wake_curvature", "hub_rate_blades", "hub_rate_loads"):
        if not isinstance(getattr(opt, name), (bool, np.bool_)):
            raise ValueError(f"rotor option {name}: must be true or false, got {getattr(opt, name)!r}")
    return opt


def kernel_params(cfg, modes: BladeModes, opt: ModelOptions) -> KernelParams:
    """Sample the modes and the section properties at the quadrature stations (see module docstring)."""
    mr = cfg.main_rotor
    s = modes.structure
    R = s.radius
    rigid = opt.blade == "rigid"
    e = cfg.blade.clamp_offset * R if rigid else s.clamp  # the blade's mass starts here
    rc = mr.root_cutout * R
    if not e < rc < R:
        raise ValueError(
            f"{cfg.path}: main_rotor.root_cutout_r_over_R = {mr.root_cutout:g} must lie between the clamp "
            f"({e / R:g} R) and the tip"
        )
    B = float(opt.tip_loss_B)
    hinges = modes.hinges
    if hinges is None:
        x_in, w_in = _gauss(e, rc, int(opt.n_inboard))
        if B < 1.0:
            x_a, w_a = _gauss(rc, B * R, int(opt.n_aero))
            x_t, w_t = _gauss(B * R, R, int(opt.n_tip))
        else:
            x_a, w_a = _gauss(rc, R, int(opt.n_aero))
            x_t, w_t = np.zeros(0), np.zeros(0)
    else:  # the interval that holds the outboard hinge is split there (the shapes have a kink)
        kink = max(hinges.flap, hinges.lag)
        x_in, w_in = _gauss_split(e, rc, int(opt.n_inboard), kink)
        if B < 1.0:
            x_a, w_a = _gauss_split(rc, B * R, int(opt.n_aero), kink)
            x_t, w_t = _gauss(B * R, R, int(opt.n_tip))
        else:
            x_a, w_a = _gauss_split(rc, R, int(opt.n_aero), kink)
            x_t, w_t = np.zeros(0), np.zeros(0)
    xs = np.concatenate((x_in, x_a, x_t))
    wq = np.concatenate((w_in, w_a, w_t))
    aero = np.concatenate((np.zeros(x_in.size), np.ones(x_a.size + x_t.size)))
    lift_factor = np.concatenate((np.ones(x_in.size + x_a.size), np.zeros(x_t.size)))
    if rigid:
        sh, tip, G = _rigid_shapes(float(mr.flap_inertia), xs, R)
    else:
        sh = modes_at(modes, xs)
        tip = modes_at(modes, np.array([R]))
        G = foreshortening(modes, xs)
    p = properties_at(s, xs)
    if rigid:  # no bending strain energy: the hub spring is K_el
        p = p._replace(ei_flap=np.zeros_like(p.ei_flap), ei_lag=np.zeros_like(p.ei_lag))
    th_ref = modes.theta0 + s.twist * xs / R
    c, sn = np.cos(th_ref), np.sin(th_ref)
    n = modes.n_modes
    # divergence thresholds per mode (from the dominant motion)
    r_fine = np.linspace(e, R, 101)
    fine = _rigid_shapes(float(mr.flap_inertia), r_fine, R)[0] if rigid else modes_at(modes, r_fine)
    q_limit = np.empty(n)
    for i, kind in enumerate(modes.kinds):
        if kind == "torsion":
            q_limit[i] = opt.q_limit_twist_rad / max(np.max(np.abs(fine.phi[i])), 1e-12)
        else:
            amp = max(np.max(np.abs(fine.w[i])), np.max(np.abs(fine.v[i])), 1e-12)
            q_limit[i] = opt.q_limit_deflection_R * R / amp
    f64 = lambda a: np.ascontiguousarray(a, dtype=np.float64)
    i64 = lambda a: np.ascontiguousarray(a, dtype=np.int64)
    ns = xs.size
    if opt.inflow == "peters-he":
        lay = ph_layout(int(opt.ph_max_harmonic), int(opt.ph_max_power))
        shp = lay.shapes(xs / R) * aero[None, :]
        ph = dict(inflow_model=INFLOW_PETERS_HE, n_inflow=lay.n_states, ph_harm=i64(lay.harm), ph_n0=lay.n0,
                  ph_nc=lay.nc, ph_ns=lay.ns, ph_K=f64(lay.K), ph_gamma_c=f64(lay.gamma_c),
                  ph_gamma_s=f64(lay.gamma_s), ph_e1_c=i64(lay.e1_c), ph_e2_c=i64(lay.e2_c),
                  ph_c2_c=f64(lay.c2_c), ph_e1_s=i64(lay.e1_s), ph_e2_s=i64(lay.e2_s), ph_c2_s=f64(lay.c2_s),
                  ph_max_harmonic=lay.max_harmonic, ph_phi=f64(shp),
                  ph_force=f64(shp * lay.force_scale[:, None]), ph_eq_index=i64(lay.eq_index),
                  ph_eq_scale=f64(lay.eq_scale))
    else:
        z2, z2i = np.zeros((0, 0)), np.zeros((0, 0), dtype=np.int64)
        ph = dict(inflow_model=INFLOW_PITT_PETERS, n_inflow=3, ph_harm=np.zeros(0, dtype=np.int64), ph_n0=0,
                  ph_nc=0, ph_ns=0, ph_K=np.zeros(0), ph_gamma_c=z2, ph_gamma_s=z2, ph_e1_c=z2i, ph_e2_c=z2i,
                  ph_c2_c=z2, ph_e1_s=z2i, ph_e2_s=z2i, ph_c2_s=z2, ph_max_harmonic=0,
                  ph_phi=np.zeros((0, ns)), ph_force=np.zeros((0, ns)),
                  ph_eq_index=np.zeros(3, dtype=np.int64),
                  ph_eq_scale=np.ones(3))
    unsteady = opt.aero == "unsteady"
    curved = opt.wake_curvature and opt.inflow == "pitt-peters"
    k_r = float(mr.wake_curvature_factor) if curved else 0.0
    return KernelParams(
        nb=int(mr.blades),
        n=int(n),
        R=float(R),
        twist=float(s.twist),
        inflow_scale=1.0 / (B * B),
        kappa=float(mr.induced_power_factor),
        xs=f64(xs),
        wq=f64(wq),
        aero=f64(aero),
        lift_factor=f64(lift_factor),
        mass=f64(p.mass),
        kmsq=f64(p.k_m**2),
        dk2=f64(p.k_m2**2 - p.k_m1**2),
        chord=f64(np.full(xs.size, mr.chord)),
        ei_f=f64(p.ei_flap),
        ei_l=f64(p.ei_lag),
        ei_ww=f64(p.ei_flap * c * c + p.ei_lag * sn * sn),
        ei_wv=f64((p.ei_lag - p.ei_flap) * sn * c),
        ei_vv=f64(p.ei_flap * sn * sn + p.ei_lag * c * c),
        c2ref=f64(np.cos(2.0 * th_ref)),
        W=f64(sh.w),
        DW=f64(sh.dw),
        DDW=f64(sh.ddw),
        V=f64(sh.v),
        DV=f64(sh.dv),
        DDV=f64(sh.ddv),
        PHI=f64(sh.phi),
        G=f64(G),
        W_tip=f64(tip.w[:, 0]),
        V_tip=f64(tip.v[:, 0]),
        PHI_tip=f64(tip.phi[:, 0]),
        Minv=f64(np.linalg.inv(modes.M)),
        K_el=f64(modes.K_el),
        K_cf=f64(modes.K_cf),
        C=f64(modes.C),
        q_limit=f64(q_limit),
        settle_c=f64(_settle_coefficients(modes)),
        aero_model=AERO_UNSTEADY if unsteady else AERO_QUASI_STEADY,
        n_ua=(2 + INDICIAL_N_LAG) * int(mr.blades) * ns + 1 if unsteady else 0,
        **ph,
        harmonic_inflow=0.0 if opt.inflow == "uniform" else 1.0,
        wake_curvature=k_r,
        flap_arm=float(R - s.clamp),
        hub_rate_blades=1.0 if opt.hub_rate_blades else 0.0,
        hub_rate_loads=1.0 if opt.hub_rate_loads else 0.0,
    )


def _settle_coefficients(modes: BladeModes) -> np.ndarray:
    """Gains of the periodic settling force per mode (``dynamics.py``): ``2 |omega_k|``. On an articulated
    blade a mode that needs no settling gets none: one damped by its hinge damper (damping ratio of the
    modal damping above 0.2, it settles by itself) or one within 0.2/rev of a harmonic (the delayed
    feedback makes it a slow near-harmonic transient: a flap mode at 1.12/rev on a rotor of Lock number 2
    took hundreds of revolutions)."""
    c = 2.0 * np.abs(modes.freqs)
    if modes.hinges is None:
        return c
    f = np.abs(modes.freqs)
    zeta = np.diag(modes.C) / np.maximum(2.0 * f, 1e-12)
    per_rev = f / modes.omega_ref
    off = (zeta > 0.2) | (np.abs(per_rev - np.round(per_rev)) < 0.2)
    return np.where(off, 0.0, c)


def rigid_blade_modes(cfg, damping_ratio: float | None = None) -> BladeModes:
    """The single flap mode of the centre-spring rigid blade (module docstring) as a :class:`BladeModes`
    (``structure.clamp`` = 0: the hinge; mass scaled to ``I_beta``; ``dofs`` unused)."""
    from sim.rotor.aeroelastic.structure import structure_from_config

    mr = cfg.main_rotor
    s = structure_from_config(cfg)
    r = np.linspace(s.clamp, s.radius, 4001)
    J = float(np.trapezoid(properties_at(s, r).mass * r * r, r))
    ib, kb, om = float(mr.flap_inertia), float(mr.flap_spring), float(mr.omega)
    s = s._replace(clamp=0.0, mass=s.mass * (ib / J))
    zeta = s.damping_ratio if damping_ratio is None else float(damping_ratio)
    k_el = kb / ib
    freq = math.sqrt(k_el + om * om)
    one = np.ones((1, 1))
    return BladeModes(omega_ref=om, theta0=0.0, freqs=np.array([freq]), kinds=("flap",), kind_index=(1,),
                      fractions=np.array([[1.0, 0.0, 0.0]]), M=one.copy(), K_el=np.array([[k_el]]),
                      K_cf=one.copy(), C=np.array([[2.0 * zeta * freq]]), damping_ratio=zeta,
                      nodes=np.array([0.0, s.radius]), dofs=np.zeros((1, 11)), structure=s)


class _Shapes(NamedTuple):
    w: np.ndarray
    dw: np.ndarray
    ddw: np.ndarray
    v: np.ndarray
    dv: np.ndarray
    ddv: np.ndarray
    phi: np.ndarray


def _rigid_shapes(i_beta: float, xs: np.ndarray, R: float):
    """(shapes at ``xs``, shapes at the tip ``R``, foreshortening G (n_st, 1, 1)) of the rigid blade in unit
    modal mass: w = r / sqrt(I_beta), G(r) = int_0^r w'^2 = r / I_beta (hinge at the rotor centre)."""
    a = 1.0 / math.sqrt(i_beta)

    def shapes(x):
        z = np.zeros((1, x.size))
        return _Shapes(w=a * x[None, :], dw=np.full((1, x.size), a), ddw=z, v=z, dv=z, ddv=z, phi=z)

    return shapes(xs), shapes(np.array([R])), (xs / i_beta)[:, None, None]


def build_model(cfg, options: ModelOptions | None = None) -> RotorModel:
    """Assemble the aeroelastic rotor of an ``AircraftConfig`` (its first main rotor: pass
    ``AircraftConfig.for_rotor(i)`` for another). A blade rigid outboard of its hinges has exactly one flap
    and one lag mode (its hinge rotations) and no torsion: the mode counts are capped there."""
    opt = check_options(options or ModelOptions())
    hg = getattr(cfg, "hinges", None)
    if hg is not None and opt.blade == "rigid":
        raise ValueError("blade = 'rigid' is the centre-spring blade of a hingeless rotor; this rotor is "
                         "articulated (its [hinges]): its blades are rigid outboard of the hinges with "
                         "hinges.outboard = \"rigid\"")
    if hg is not None and hg.rigid:
        opt = opt._replace(n_flap=min(int(opt.n_flap), 1), n_lag=min(int(opt.n_lag), 1), n_torsion=0)
        check_options(opt)
    if opt.blade == "rigid":
        modes = rigid_blade_modes(cfg)
    else:
        modes = blade_modes(
            cfg,
            theta=math.radians(opt.theta_ref_deg),
            n_elements=int(opt.n_elements),
            n_flap=int(opt.n_flap),
            n_lag=int(opt.n_lag),
            n_torsion=int(opt.n_torsion),
        )
    mr = cfg.main_rotor
    cr = mr.control_range
    return RotorModel(
        params=kernel_params(cfg, modes, opt),
        table=build_naca23012_table(cfg.airfoil),
        modes=modes,
        options=opt,
        radius=float(mr.radius),
        omega=float(mr.omega),
        blades=int(mr.blades),
        solidity=float(mr.solidity),
        control_range=(tuple(cr.collective), tuple(cr.longitudinal_cyclic), tuple(cr.lateral_cyclic)),
    )
