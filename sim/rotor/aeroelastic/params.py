"""From the aircraft configuration to the kernel inputs of the aeroelastic rotor (:class:`KernelParams`).

The blade is integrated spanwise by Gauss–Legendre quadrature on three intervals: ``n_inboard`` points
from the clamp to the root cut-out (structure and inertia only), ``n_aero`` points from the root
cut-out to the tip-loss radius B R (structure, inertia and aerodynamics) and ``n_tip`` points from B R
to the tip (no lift; drag and moment only). The coupled modes come from the rotating-beam
FEM (``modes.py``) at the operating speed and a reference root pitch ``theta_ref`` (the nonlinear kernel
corrects for the actual pitch, see ``dynamics.py``).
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

__all__ = ["ModelOptions", "RotorModel", "build_model", "kernel_params", "AERO_MODELS", "INFLOW_MODELS"]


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
    ``"pitt-peters"`` (3 states, ``inflow.py``) or ``"peters-he"`` (``peters_he.py``, harmonics
    0..``ph_max_harmonic``, radial shapes up to the power ``ph_max_power``)."""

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


AERO_MODELS = ("quasi-steady", "unsteady")
INFLOW_MODELS = ("pitt-peters", "peters-he")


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
    if opt.inflow not in INFLOW_MODELS:
        raise ValueError(
            f"rotor option inflow: must be one of {', '.join(INFLOW_MODELS)}, got {opt.inflow!r}"
        )
    for name in ("ph_max_harmonic", "ph_max_power"):
        v = getattr(opt, name)
        if int(v) != v or v < 1:
            raise ValueError(f"rotor option {name}: must be an integer >= 1, got {v!r}")
    if opt.ph_max_power < opt.ph_max_harmonic:
        raise ValueError(f"rotor option ph_max_power = {opt.ph_max_power!r} must be >= ph_max_harmonic = "
                         f"{opt.ph_max_harmonic!r}")
    return opt


def kernel_params(cfg, modes: BladeModes, opt: ModelOptions) -> KernelParams:
    """Sample the modes and the section properties at the quadrature stations (see module docstring)."""
    mr = cfg.main_rotor
    s = modes.structure
    R = s.radius
    e = s.clamp
    rc = mr.root_cutout * R
    if not e < rc < R:
        raise ValueError(
            f"{cfg.path}: main_rotor.root_cutout_r_over_R = {mr.root_cutout:g} must lie between the clamp "
            f"({e / R:g} R) and the tip"
        )
    x_in, w_in = _gauss(e, rc, int(opt.n_inboard))
    B = float(opt.tip_loss_B)
    if B < 1.0:
        x_a, w_a = _gauss(rc, B * R, int(opt.n_aero))
        x_t, w_t = _gauss(B * R, R, int(opt.n_tip))
    else:
        x_a, w_a = _gauss(rc, R, int(opt.n_aero))
        x_t, w_t = np.zeros(0), np.zeros(0)
    xs = np.concatenate((x_in, x_a, x_t))
    wq = np.concatenate((w_in, w_a, w_t))
    aero = np.concatenate((np.zeros(x_in.size), np.ones(x_a.size + x_t.size)))
    lift_factor = np.concatenate((np.ones(x_in.size + x_a.size), np.zeros(x_t.size)))
    sh = modes_at(modes, xs)
    tip = modes_at(modes, np.array([R]))
    G = foreshortening(modes, xs)
    p = properties_at(s, xs)
    th_ref = modes.theta0 + s.twist * xs / R
    c, sn = np.cos(th_ref), np.sin(th_ref)
    n = modes.n_modes
    # divergence thresholds per mode (from the dominant motion)
    fine = modes_at(modes, np.linspace(e, R, 101))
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
        settle_c=f64(2.0 * np.abs(modes.freqs)),
        aero_model=AERO_UNSTEADY if unsteady else AERO_QUASI_STEADY,
        n_ua=(2 + INDICIAL_N_LAG) * int(mr.blades) * ns + 1 if unsteady else 0,
        **ph,
    )


def build_model(cfg, options: ModelOptions | None = None) -> RotorModel:
    """Assemble the aeroelastic rotor of an ``AircraftConfig``."""
    opt = check_options(options or ModelOptions())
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
