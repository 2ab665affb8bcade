"""The database's trim targets from the vehicle trim (``[trim] targets = "vehicle"`` of a build config).

Gori et al. (2014) trim the isolated rotor of each database condition to the thrust
and hub moments of the whole helicopter's trim there, so that the ROM is linearised about the operating
point the aircraft actually flies at. On the Bo-105 that point is far from "1 g of thrust, zero hub
moments": the hingeless hub carries the fuselage, tailplane and centre-of-gravity pitching moments (3 kN m
nose-up in hover, 15 kN m at 140 kn: several degrees of cyclic), a rolling moment against the tail
rotor's (1.7 kN m), and its thrust is the fuselage weight, not the aircraft's (the blades' weight is
carried inside the rotor).

A database condition (mu, mu_z) stands for many flight states (module doc of ``tools.buildjob``). The
targets are those of **level flight** at the same in-plane advance ratio mu, with the full aeroelastic
rotor in the vehicle trim (``sim.trim.trim_vehicle``): one vehicle trim per distinct mu of the plan, at
the airspeed whose hub-wind advance ratio is exactly that mu (the shaft is tilted, so V > mu Omega R;
found by a fixed point on V), at the ISA altitude of the build density, with the collective and cyclic
ranges widened by the build's ``collective_margin_deg`` and ``cyclic_margin_deg`` as in the database
trim itself (the box's fastest mu, 0.33, is 142.8 kn of level flight: beyond the Bo-105's collective
limit, yet the database needs its reference point there). Climb and descent at the same mu keep the
level-flight thrust and moments: the targets are scheduled on mu only (a climbing vehicle trim per
(mu, mu_z) would be the next refinement).
The moments are turned into hub-wind axes (x along the hub's in-plane velocity relative to the air), as
the database's inputs and outputs are. An aircraft with several main rotors (``[[main_rotors]]``) is
trimmed as a whole (``sim.trim.aircraft.trim_aircraft``, every rotor the full model) and the targets are
those of its first anticlockwise rotor, the reference rotor the database is built for (the clockwise ones
are its mirror images; with none, the first rotor's loads reflected).

``run_vehicle_trim(spec) -> dict`` is one job (plain dicts, like ``tools.buildjob.run_job``: the build
fans these out and caches them like its condition jobs); :func:`targets_at` reads the schedule of
finished jobs at any mu (the plan's own mu exactly; held-out conditions by monotone cubic interpolation,
``scipy.interpolate.PchipInterpolator``).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

__all__ = ["schedule_specs", "run_vehicle_trim", "schedule_of", "targets_at", "isa_altitude"]

MU_TOL = 1e-6
"""Tolerance of the fixed point on the airspeed: |mu(V) - mu| [-] (0.2 mm/s at Omega R = 218 m/s)."""

MAX_SPEED_ITER = 8


def isa_altitude(rho: float) -> float:
    """The ISA altitude [m] whose air density is ``rho`` [kg/m^3] (-1 .. 20 km, ``sim.core.atmosphere``)."""
    from scipy.optimize import brentq

    from sim.core.atmosphere import isa

    lo, hi = isa(-1000.0)[2], isa(20000.0)[2]
    if not hi <= rho <= lo:
        raise ValueError(f"trim targets: air density {rho!r} kg/m^3 is outside the ISA range "
                         f"{hi:.4f} .. {lo:.4f} kg/m^3 (-1 km .. 20 km)")
    if abs(rho - isa(0.0)[2]) < 1e-12:
        return 0.0
    return float(brentq(lambda h: isa(h)[2] - rho, -1000.0, 20000.0, xtol=1e-6))


def schedule_specs(cfg) -> list[dict]:
    """The vehicle-trim jobs of build config ``cfg`` (``tools.buildplan.BuildConfig``): one per distinct
    mu of the plan, in increasing mu."""
    mus = sorted({float(m) for m in cfg.mu})
    return [{"kind": "vehicle trim target", "aircraft": cfg.aircraft, "model": dict(cfg.model),
             "mu": m, "rho_kg_m3": float(cfg.trim["rho_kg_m3"]), "tol": 1e-6,
             "collective_margin_deg": float(cfg.trim.get("collective_margin_deg", 0.0)),
             "cyclic_margin_deg": float(cfg.trim.get("cyclic_margin_deg", 0.0))} for m in mus]


def _widened(cfg, collective_margin: float, cyclic_margin: float):
    """``cfg`` with its main-rotor pitch ranges widened by the margins [rad] on both sides."""
    from dataclasses import replace

    w = lambda r, d: (r[0] - d, r[1] + d)  # noqa: E731

    def widen(mr):
        cr = mr.control_range
        cr = replace(cr, collective=w(cr.collective, collective_margin),
                     lateral_cyclic=w(cr.lateral_cyclic, cyclic_margin),
                     longitudinal_cyclic=w(cr.longitudinal_cyclic, cyclic_margin))
        return replace(mr, control_range=cr)

    rotors = tuple(replace(e, main_rotor=widen(e.main_rotor)) for e in cfg.rotors)
    return replace(cfg, main_rotor=widen(cfg.main_rotor), rotors=rotors)


def _multi_rotor_trim(cfg, spec, alt, V, x0):
    """Level-flight trim of an aircraft with ``[[main_rotors]]`` (every rotor the full model, ranges
    widened); returns (trim, hub motion and loads of the reference rotor, reflected for a clockwise one)."""
    from sim.airframe import airframe_params
    from sim.rotor.contract import mirror_hub_motion, mirror_loads
    from sim.trim import FlightCondition
    from sim.trim.aircraft import trim_aircraft
    from sim.vehicle import make_rotors

    rotors = make_rotors(cfg, "full", **spec["model"])
    tr = trim_aircraft(cfg, rotors, FlightCondition(speed=V, altitude=alt),
                       ap=airframe_params(cfg, altitude0=alt), x0=x0, tol=spec.get("tol", 1e-6))
    ref = next((i for i, e in enumerate(cfg.rotors) if e.sense > 0), 0)
    hub, loads = tr.rotor_hubs[ref], tr.rotor_loads[ref]
    if cfg.rotors[ref].sense < 0:
        hub, loads = mirror_hub_motion(hub), mirror_loads(loads)
    return tr, hub, loads


def run_vehicle_trim(spec: dict) -> dict:
    """Level-flight vehicle trim with the full rotor at the hub-wind advance ratio ``spec["mu"]``.

    Returns ``status`` ("ok" | "failed"), ``message``; when ok: ``thrust_N`` (= -Z of the hub loads),
    ``roll_moment_N_m``, ``pitch_moment_N_m`` (hub-wind axes), ``speed_m_s``, ``mu`` reached, ``mu_z``
    (the level-flight axial ratio, down through the disc), ``wind_azimuth_rad``, ``controls_rad``
    (theta0, theta1s, theta1c, theta0_tail; shaft axes), ``attitude_rad`` (phi, theta), ``power_W``,
    ``speed_iterations``, ``wall_s``, ``pid``.
    """
    from sim.airframe import airframe_params, hub_motion
    from sim.config.aircraft import load_aircraft
    from sim.core import state as S
    from sim.rotor.rom import flight_parameters, from_wind
    from sim.trim import FlightCondition, TrimFailure, trim_vehicle
    from tools.buildjob import _rotor

    t0 = time.perf_counter()
    mu = float(spec["mu"])
    out = {"mu_target": mu, "pid": os.getpid()}
    dc, ds = (math.radians(spec.get(k, 0.0)) for k in ("collective_margin_deg", "cyclic_margin_deg"))
    cfg = _widened(load_aircraft(spec["aircraft"]), dc, ds)
    multi = cfg.n_rotors > 1
    if not multi:
        rotor = _rotor(spec["aircraft"], spec["model"], dc, ds)
        rotor.reset()
    omega_r = cfg.main_rotor.omega * cfg.main_rotor.radius
    alt = isa_altitude(spec["rho_kg_m3"])
    ap = airframe_params(cfg, altitude0=alt)
    V, x0, tr, hub, n_trims = mu * omega_r, None, None, None, 0
    try:
        for n_trims in range(1, MAX_SPEED_ITER + 1):  # noqa: B007 - reported after the loop
            if multi:
                tr, hub, ref_loads = _multi_rotor_trim(cfg, spec, alt, V, x0)
            else:
                tr = trim_vehicle(cfg, rotor, FlightCondition(speed=V, altitude=alt), ap=ap, x0=x0,
                                  tol=spec.get("tol", 1e-6))
                hub = hub_motion(ap, tr.state, np.zeros(len(tr.state)))
                ref_loads = tr.hub_loads
            mu_v, mu_z, beta = flight_parameters(hub.vel, cfg.main_rotor.omega, cfg.main_rotor.radius)
            # mu_v is 0 below the ROM's hover speed (sim.rotor.rom.HOVER_SPEED): the ROM flies that as hover
            if mu_v == 0.0 or abs(mu_v - mu) < MU_TOL:
                break
            V *= mu / mu_v  # the shaft tilt makes the in-plane speed V cos(tilt): converges in 2-3 trims
            # warm start: (theta0, theta1s, theta1c, theta0_tail | the inceptors, phi, theta, heading offset,
            # tail inflow)
            head = tr.inceptors if multi else tr.controls
            x0 = np.array([*head, tr.phi, tr.theta, tr.psi, tr.state[S.I_LAM_TR]])
        else:
            raise TrimFailure(f"airspeed for mu {mu:.4f} not found in {MAX_SPEED_ITER} trims "
                              f"(last mu {mu_v:.6f} at {V:.3f} m/s)")
    except (TrimFailure, RuntimeError, ValueError) as e:
        out.update(status="failed", message=f"vehicle trim at mu {mu:.4f} (airspeed {V:.2f} m/s, ISA "
                   f"{alt:.0f} m): {e}", wall_s=time.perf_counter() - t0)
        return out
    # the hub moments into hub-wind axes: from_wind at -beta is the inverse rotation
    Lw, Mw = (float(v) for v in from_wind(np.asarray(ref_loads, float), -beta, np.empty(6))[3:5])
    out.update(status="ok", message="", thrust_N=float(-ref_loads[2]), roll_moment_N_m=Lw,
               pitch_moment_N_m=Mw, speed_m_s=float(V), mu=float(mu_v), mu_z=float(mu_z),
               wind_azimuth_rad=float(beta),
               controls_rad=[float(v) for v in tr.controls], attitude_rad=[float(tr.phi), float(tr.theta)],
               power_W=float(tr.power), speed_iterations=n_trims, wall_s=time.perf_counter() - t0)
    return out


def schedule_of(results: list[dict]) -> dict:
    """The schedule (plain dict, stored in the database's provenance) from finished ``run_vehicle_trim``
    results in increasing mu: ``mu``, ``thrust_N``, ``roll_moment_N_m``, ``pitch_moment_N_m`` lists and
    the level-flight ``speed_m_s``, ``mu_z``. Raises ``ValueError`` naming every failed mu."""
    bad = [r for r in results if r.get("status") != "ok"]
    if bad:
        raise ValueError("trim targets: the vehicle trim failed at " + "; ".join(r["message"] for r in bad)
                         + ' (use [trim] targets = "fixed" with explicit thrust and moments instead)')
    keys = ("thrust_N", "roll_moment_N_m", "pitch_moment_N_m", "speed_m_s", "mu_z")
    out = {"mu": [r["mu_target"] for r in results]}
    out.update({k: [float(r[k]) for r in results] for k in keys})
    return out


def targets_at(schedule: dict, mu: float) -> tuple[float, float, float]:
    """(thrust [N], roll moment [N m], pitch moment [N m]) of ``schedule`` at advance ratio ``mu``: the
    sample itself at a sampled mu, else monotone cubic (PCHIP) interpolation; outside the sampled range
    it is an error (the schedule covers the plan, and held-out conditions lie inside the plan)."""
    from scipy.interpolate import PchipInterpolator

    ms = np.asarray(schedule["mu"], dtype=float)
    names = ("thrust_N", "roll_moment_N_m", "pitch_moment_N_m")
    hit = np.flatnonzero(ms == mu)
    if hit.size:
        return tuple(float(schedule[k][hit[0]]) for k in names)
    if not ms[0] <= mu <= ms[-1]:
        raise ValueError(f"trim targets: mu {mu!r} is outside the vehicle-trim schedule "
                         f"[{ms[0]:g}, {ms[-1]:g}]")
    if ms.size == 1:
        return tuple(float(schedule[k][0]) for k in names)
    return tuple(float(PchipInterpolator(ms, np.asarray(schedule[k], dtype=float))(mu)) for k in names)
