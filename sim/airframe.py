"""Assembles the Bo-105 airframe from the aircraft config: the parameters of the airframe kernel
(:mod:`sim.core.airframe`), the blade mass bookkeeping, and the hub motion for the rotor contract.

Mass bookkeeping. The main-rotor hub loads returned by a rotor include the blades' weight and inertia
(the rotor computes the blade inertial loads with the specific force and the angular motion of the hub).
The rigid body integrated by the airframe is therefore the vehicle WITHOUT the main-rotor blades:

- blade mass ``m_b = N_b * integral of m(r) dr`` from the clamp (``clamp_offset_r_over_R``) to the tip,
  with ``m(r)`` the ``[blade]`` mass distribution (uniform Bo-105 blade: 4 x 6.46 kg/m x 0.98 x 4.91 m =
  124.3 kg);
- rigid-body mass ``m_vehicle - m_b``; its CG sits at ``c = -m_b r_hub / (m_vehicle - m_b)`` from the
  vehicle CG O (so that the whole vehicle's CG stays at O with the blades' mass centred at the hub);
- the blades' rotational inertia stays in the rigid body by default (``subtract_blade_inertia=False``),
  and the flight loop gives the rotor the hub motion WITHOUT the angular acceleration (``sim/loop.py``):
  the rotor's inertial reaction to the hub angular acceleration is an added inertia that an explicit,
  one-frame-lagged coupling cannot carry when it exceeds the remaining body inertia (in roll the blades
  reflect about 780 kg m^2 against 649 kg m^2 left in the body: a growing high-frequency roll-yaw
  oscillation). With ``subtract_blade_inertia=True`` also the blades' inertia about O is removed from
  the vehicle inertia: the azimuth-averaged rotor (``N_b J`` about the shaft, ``N_b J / 2`` about the
  in-plane axes, ``J = integral of m r^2 dr``) plus the parallel-axis term
  ``m_b (|r_hub|^2 1 - r_hub r_hub^T)``. Pass ``subtract_blades=False`` for a rotor model whose loads
  exclude the blade inertia (e.g. a quasi-static actuator disc): then the rigid body is the whole
  vehicle.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sim.conventions import G0, body_to_shaft_dcm
from sim.core import state as S
from sim.core.airframe import (
    N_DIAG,
    N_HUB_MOTION,
    STATUS_OK,
    AirframeParams,
    airframe_derivs,
    hub_motion_kernel,
)
from sim.core.empennage import FIN, TAILPLANE, surface_params
from sim.core.fuselage import fuselage_params
from sim.core.rigid_body import rigid_body_params
from sim.core.tail_rotor import tail_rotor_params

__all__ = ["BladeMass", "blade_mass_properties", "airframe_params", "derivs", "hub_motion",
           "hub_motion_array", "hub_position", "cg_offset"]


class BladeMass(NamedTuple):
    """Mass properties of the main-rotor blades (clamp to tip)."""

    mass_per_blade: float
    """[kg]"""
    mass: float
    """All blades [kg]."""
    first_moment_per_blade: float
    """integral of m r dr [kg m]."""
    second_moment_per_blade: float
    """J = integral of m r^2 dr about the shaft [kg m^2]."""
    inertia_body: np.ndarray
    """(3, 3) azimuth-averaged inertia of all blades about the vehicle CG O, body axes [kg m^2]."""


def cg_offset(cfg) -> np.ndarray:
    """The CG from the reference point of the aircraft data, body axes [m]: ``(cg_offset_x, cg_offset_y,
    0)`` (``AircraftConfig.vehicle``); every position of the file is moved by minus this."""
    v = cfg.vehicle
    return np.array([getattr(v, "cg_offset_x", 0.0), getattr(v, "cg_offset_y", 0.0), 0.0])


def hub_position(cfg) -> np.ndarray:
    """Hub centre from the vehicle CG, body axes [m]: ``(-cg_ahead_of_hub, 0, -hub_above_cg)`` minus the
    CG offset (:func:`cg_offset`)."""
    return np.array([-cfg.vehicle.cg_ahead_of_hub, 0.0, -cfg.vehicle.hub_above_cg]) - cg_offset(cfg)


def blade_mass_properties(cfg, n: int = 4001) -> BladeMass:
    """Blade mass, moments and inertia from the ``[blade]`` mass distribution (trapezoid on ``n`` points,
    exact for the uniform blade's mass)."""
    R = cfg.main_rotor.radius
    nb = cfg.main_rotor.blades
    xs = np.linspace(cfg.blade.clamp_offset, 1.0, n)
    m = cfg.blade.distribution("mass_per_length", xs)
    r = xs * R
    mb = float(np.trapezoid(m, r))
    s1 = float(np.trapezoid(m * r, r))
    J = float(np.trapezoid(m * r * r, r))
    Ss = body_to_shaft_dcm(cfg.vehicle.shaft_tilt_forward)
    I_shaft = np.diag([0.5 * nb * J, 0.5 * nb * J, nb * J])
    I_b = Ss.T @ I_shaft @ Ss
    rh = hub_position(cfg)
    I_b = I_b + nb * mb * (float(rh @ rh) * np.eye(3) - np.outer(rh, rh))
    return BladeMass(mb, nb * mb, s1, J, I_b)


def airframe_params(cfg, *, subtract_blades: bool = True, subtract_blade_inertia: bool = False,
                    tail_downwash: float = 0.0, fuselage_downwash: float = 0.0, tr_dynamic: bool = True,
                    tr_spin: float = 1.0, altitude0: float = 0.0, dT: float = 0.0, g: float = G0,
                    fuselage_kw: dict | None = None, surface_kw: dict | None = None) -> AirframeParams:
    """Parameters of the airframe kernel from an ``AircraftConfig``.

    Parameters
    ----------
    cfg : AircraftConfig
    subtract_blades, subtract_blade_inertia : bool
        Mass bookkeeping (module docstring).
    tail_downwash, fuselage_downwash : float
        Main-rotor downwash factors on the tailplane and the fuselage (multiples of the mean induced
        velocity; 0 = off, the default: not Bo-105 data, an option for trim studies).
    tr_dynamic : bool
        Tail-rotor Pitt–Peters dynamic inflow (True) or quasi-steady inflow.
    tr_spin : float
        +1 when the tail rotor's top blade moves aft.
    altitude0 : float
        Altitude of the NED origin [m]; ``dT`` ISA temperature offset [K].
    """
    v = cfg.vehicle
    rh = hub_position(cfg)
    inertia = np.array([[v.ixx, 0.0, -v.ixz], [0.0, v.iyy, 0.0], [-v.ixz, 0.0, v.izz]])
    mass = v.mass
    cg = np.zeros(3)
    if subtract_blades:
        bm = blade_mass_properties(cfg)
        mass = v.mass - bm.mass
        cg = -bm.mass * rh / mass
        if subtract_blade_inertia:
            inertia = inertia - bm.inertia_body
    rb = rigid_body_params(mass, inertia[0, 0], inertia[1, 1], inertia[2, 2], -inertia[0, 2], cg=cg, g=g,
                           ixy=-inertia[0, 1], iyz=-inertia[1, 2])
    fkw = dict(fuselage_kw or {})
    fkw.setdefault("k_wash", fuselage_downwash)
    skw = dict(surface_kw or {})
    off = cg_offset(cfg)  # every position of the file is from the reference point: from the CG, minus it
    tp = surface_params(cfg.tailplane, TAILPLANE, k_wash=tail_downwash, **skw)
    fin = surface_params(cfg.fin, FIN, k_wash=0.0, **skw)
    tr = tail_rotor_params(cfg.tail_rotor, spin=tr_spin, dynamic=tr_dynamic)
    return AirframeParams(
        rb=rb,
        fus=fuselage_params(cfg.fuselage, **fkw),
        tp=tp._replace(r=tp.r - off),
        fin=fin._replace(r=fin.r - off),
        tr=tr._replace(r=tr.r - off),
        r_hub=rh,
        r_fus=-off,
        body_to_shaft=np.ascontiguousarray(body_to_shaft_dcm(v.shaft_tilt_forward)),
        mr_radius=float(cfg.main_rotor.radius),
        mr_omega=float(cfg.main_rotor.omega),
        altitude0=float(altitude0),
        dT=float(dT),
    )


def _vec3(a, name) -> np.ndarray:
    out = np.zeros(3) if a is None else np.asarray(a, dtype=float).reshape(3)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite, got {out}")
    return out


def derivs(ap: AirframeParams, x, hub_loads, theta0_tail: float, wind_ned=None, gust_body=None,
           v_i: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Python entry point of :func:`sim.core.airframe.airframe_derivs`: returns ``(xdot, diag)``.

    Raises ``ValueError`` for wrong shapes or a non-finite derivative (naming the offending input).
    """
    x = np.asarray(x, dtype=float)
    if x.shape != (S.N_STATE,):
        raise ValueError(f"derivs: state must have shape ({S.N_STATE},), got {x.shape}")
    hl = np.asarray(hub_loads, dtype=float).reshape(6)
    out = np.empty(S.N_STATE)
    diag = np.empty(N_DIAG)
    wind = _vec3(wind_ned, "wind_ned")
    gust = _vec3(gust_body, "gust_body")
    st = airframe_derivs(x, hl, float(theta0_tail), wind, gust, float(v_i), ap, out, diag, np.empty(12))
    if st != STATUS_OK:
        bad = [S.STATE_NAMES[i] for i in range(S.N_STATE) if not np.isfinite(out[i])]
        raise ValueError(f"derivs: non-finite derivative of {bad} (state {x}, hub loads {hl}, "
                         f"theta0_tail {theta0_tail})")
    return out, diag


def hub_motion_array(ap: AirframeParams, x, xdot, wind_ned=None, gust_body=None) -> np.ndarray:
    """The (14,) hub-motion vector of :func:`sim.core.airframe.hub_motion_kernel`."""
    out = np.empty(N_HUB_MOTION)
    hub_motion_kernel(np.asarray(x, dtype=float), np.asarray(xdot, dtype=float), _vec3(wind_ned, "wind_ned"),
                      _vec3(gust_body, "gust_body"), ap, out)
    return out


def hub_motion(ap: AirframeParams, x, xdot, wind_ned=None, gust_body=None):
    """The rotor contract's ``HubMotion`` (``sim.rotor.contract``) from the airframe state and derivative."""
    try:
        from sim.rotor.contract import HubMotion
    except ImportError as e:  # the contract module is built by the rotor task
        raise ImportError("hub_motion: sim.rotor.contract.HubMotion is not available yet; use "
                          "hub_motion_array") from e
    h = hub_motion_array(ap, x, xdot, wind_ned, gust_body)
    return HubMotion(vel=h[0:3].copy(), omega_b=h[3:6].copy(), acc=h[6:9].copy(), alpha=h[9:12].copy(),
                     rho=float(h[12]), a=float(h[13]))
