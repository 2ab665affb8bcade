"""Power budget of the Bo-105 in level flight against its textbook estimates.

A trim sweep (``sim.commands.trim_sweep.trim_sweep``, warm-started) with the full rotor; at every speed the
model's ``power_breakdown_kw`` (``sim.power``) and, part by part, the textbook estimate from the same
aircraft data (Padfield, *Helicopter Flight Dynamics*, 2nd ed., 2007, sec. 3.2.1; Leishman, *Principles of
Helicopter Aerodynamics*, 2nd ed., 2006, ch. 5):

- main-rotor induced ``kappa_P T v_i``: Glauert's momentum inflow of the aerodynamic thrust T on the whole
  disc, ``v_i = T / (2 rho A sqrt(V_x^2 + (V_z + v_i)^2))`` (V_x, V_z the hub velocity in and normal to the
  disc), with Padfield's factor including the tip loss, ``kappa_P = kappa / B``;
- main-rotor profile ``sigma delta / 8 (1 + 4.65 mu^2) rho A (Omega R)^3`` with
  ``delta = delta0 + delta2 C_T^2``: delta0 the airfoil's ``cd_min``, delta2 = k (6 / (sigma a0))^2 from the
  airfoil table's drag polar cd_min + k alpha^2 at the mean blade incidence 6 C_T / (sigma a0);
- parasite ``1/2 rho V^3 f`` with the drag area ``f`` of each part at zero incidence: the fuselage
  polynomial's ``-X(0) / q_ref``, the hub and mast area, the empennage's profile drag times its areas;
- tail rotor: the same momentum and profile estimates with the tail rotor's data and thrust.

Command (writes the JSON atomically)::

    python -m tools.power_budget --out docs/results/power_breakdown.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

PROFILE_K = 4.65
"""Profile-power advance-ratio factor K of (1 + K mu^2) (Stepniewski & Keys; Leishman 2006, ch. 5)."""


def glauert_induced_velocity(T: float, rho: float, area: float, v_par: float, v_norm: float) -> float:
    """Momentum-theory induced velocity [m/s] (down) of a disc of ``area`` with thrust ``T`` [N] in a flow
    with components ``v_par`` (in the disc) and ``v_norm`` (through the disc, down positive) [m/s]."""
    from scipy.optimize import brentq

    if T <= 0.0:
        return 0.0
    f = lambda v: 2.0 * rho * area * v * math.hypot(v_par, v_norm + v) - T
    return brentq(f, 0.0, math.sqrt(T / (2 * rho * area)) + abs(v_norm) + 10.0, xtol=1e-12)


def textbook(cfg, rotor, trim) -> dict:
    """Textbook estimates [kW] of the parts of the power budget at a converged trim (module docstring)."""
    from sim.airframe import airframe_params, derivs, hub_motion
    from sim.core.airframe import D_RHO, D_TR, D_VAIR
    from sim.rotor.aeroelastic.airfoil import DRAG_QUAD
    from sim.rotor.aeroelastic.trim import periodic_state
    from sim.rotor.contract import RotorControls

    mr, tr, af = cfg.main_rotor, cfg.tail_rotor, cfg.airfoil
    ap = airframe_params(cfg)
    hub = hub_motion(ap, trim.state, np.zeros(trim.state.size))
    c = RotorControls(*trim.controls[:3], mr.omega)
    ps = periodic_state(rotor, hub, c, tol=1e-7, per_tol=2e-5)
    T = float(-ps.rev.hub_aero[:, 2].mean())
    _, diag = derivs(ap, trim.state, trim.hub_loads, trim.controls[3])
    rho = float(diag[D_RHO])
    V = float(np.linalg.norm(diag[D_VAIR:D_VAIR + 3]))
    R, om = mr.radius, mr.omega
    A = math.pi * R * R
    B = rotor.model.options.tip_loss_B
    v_par, v_norm = math.hypot(hub.vel[0], hub.vel[1]), -hub.vel[2]
    vi = glauert_induced_velocity(T, rho, A, v_par, v_norm)
    mu = v_par / (om * R)
    ct = T / (rho * A * (om * R) ** 2)
    sigma, a0 = mr.solidity, af.lift_slope
    delta2 = DRAG_QUAD * (6.0 / (sigma * a0)) ** 2
    delta = af.cd_min + delta2 * ct * ct
    profile = sigma * delta / 8.0 * (1.0 + PROFILE_K * mu * mu) * rho * A * (om * R) ** 3
    q = 0.5 * rho * V * V
    fus = cfg.fuselage
    f_fus = -fus.x_coeffs[0] / (0.5 * 1.225 * fus.reference_speed**2)
    f_emp = cfg.tailplane.profile_drag * cfg.tailplane.area + cfg.fin.profile_drag * cfg.fin.area
    # tail rotor: its thrust from the airframe (side force), in-plane flow the flight speed
    T_tr = abs(float(diag[D_TR + 1]))
    A_tr = math.pi * tr.radius**2
    vi_tr = glauert_induced_velocity(T_tr, rho, A_tr, V, 0.0)
    mu_tr = V / (tr.omega * tr.radius)
    p_tr = (tr.induced_power_factor * T_tr * vi_tr
            + tr.solidity * tr.profile_drag / 8.0 * (1.0 + PROFILE_K * mu_tr**2) * rho * A_tr
            * (tr.omega * tr.radius) ** 3)
    kw = 1e-3
    return {"main_rotor_induced": kw * mr.induced_power_factor / B * T * vi,
            "main_rotor_profile": kw * profile,
            "parasite_fuselage": kw * q * V * f_fus,
            "parasite_hub": kw * q * V * fus.hub_drag_area,
            "parasite_empennage": kw * q * V * f_emp,
            "tail_rotor": kw * p_tr,
            "thrust_N": T, "ct": ct, "mu": mu, "delta": delta, "delta2": delta2, "induced_velocity_m_s": vi,
            "drag_area_m2": {"fuselage": f_fus, "hub": fus.hub_drag_area, "empennage": f_emp}}


def run(speeds_kn, log=print) -> dict:
    from sim.sweep import trim_sweep
    from sim.config.aircraft import load_aircraft
    from sim.loop import make_rotor

    cfg = load_aircraft()
    rotor = make_rotor("full", cfg)
    points = []

    def progress(d):
        log(f"{d['speed_kn']:5.1f} kn: {d.get('power_kw', float('nan')):7.1f} kW")

    for tr, d in trim_sweep(cfg, rotor, speeds_kn, on_point=progress):
        entry = {"trim": d}
        if tr is not None:
            rotor.set_state(tr.rotor_state)  # the periodic state of this trim
            entry["textbook_kw"] = textbook(cfg, rotor, tr)
        points.append(entry)
    return {"aircraft": cfg.name, "rotor": "full", "points": points,
            "command": "python -m tools.power_budget --out docs/results/power_breakdown.json"}


def main(argv=None) -> int:
    from sim.sweep import parse_speeds

    p = argparse.ArgumentParser(prog="python -m tools.power_budget", description=__doc__.split("\n\n")[0])
    p.add_argument("--speeds-kn", default="0:100:10", help="START:STOP:STEP or a list [kn]")
    p.add_argument("--out", default=None, help="write the JSON here (atomic); default: print")
    a = p.parse_args(argv)
    try:
        speeds = parse_speeds(a.speeds_kn)
    except ValueError as e:
        p.error(str(e))
    res = run(speeds, log=lambda s: print(s, file=sys.stderr))
    text = json.dumps(res, indent=1)
    if a.out:
        from pathlib import Path

        from rotor_db.atomic import atomic_write_bytes

        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(a.out, (text + "\n").encode())
    else:
        print(text)
    bad = [e["trim"]["speed_kn"] for e in res["points"] if not e["trim"].get("converged")]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
