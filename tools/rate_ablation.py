"""Ablation of the full rotor's hub moment per body rate: which physics sets the rate damping and the
off-axis coupling of the hingeless rotor.

For each flight condition (level flight at ``--speeds-kn``) the reference is the vehicle trim of the
default full model (``sim.trim.trim_vehicle``): its hub motion (shaft-axes velocity and specific force)
and hub loads. Each variant of the rotor (a model switch or a blade property changed on its own, the
rest as the default) is trimmed at that hub motion to the same thrust and hub roll and pitch moments
(``sim.rotor.aeroelastic.trim.trim_rotor``), and the revolution-mean hub moments are differentiated with
respect to the shaft-axes hub rates p and q by central differences (+-``STEP`` rad/s, every evaluation a
periodic steady state started from the trim). Reported per variant and speed (shaft axes, hub centre):

- ``dL_dp, dM_dp, dL_dq, dM_dq`` [N m/(rad/s)] and their aerodynamic (blade air loads) and inertial
  (blade inertial loads) parts;
- ``magnitude_p_kNm`` = |(dL/dp, dM/dp)|, ``angle_p_deg`` = atan2(-dM/dp, -dL/dp) (the angle by which
  the moment per roll rate is turned from the pure damping -x towards -y), ``magnitude_q_kNm``,
  ``angle_q_deg`` = atan2(dL/dq, -dM/dq) (from -y towards +x; the same sense of rotation);
- ``dbeta_dp``, ``dbeta_dq``: (beta1c, beta1s) per rate [rad/(rad/s)] of blade 1's tip flapping.

The hover rows also carry the analytic quasi-steady centre-spring result (``sim.rotor.centre_spring``)
for the rigid Helisim blade, with uniform inflow and with the quasi-steady Pitt–Peters inflow.

Commands::

    python -m tools.rate_ablation --out docs/results/rate_ablation.json   # every variant, 0 and 80 kn
    python -m tools.rate_ablation --variant rigid_helisim --speeds-kn 0      # one row, printed

Results of earlier runs are cached per (variant, speed, code) under ``--cache`` (default
/tmp/helisim_rate_ablation) so an interrupted run resumes.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np

STEP = 0.01
"""[rad/s] central-difference half-step of the hub rates (as ``sim.linearize.DEFAULT_ROTOR_STEPS``)."""
PERIODIC_TOL = 1e-8

PUBLISHED_MASS_PER_LENGTH = 6.46
"""[kg/m] mass per length of the uniform Bo-105 blade as published by Ganguli et al. (response-surface
rotor optimisation, Table 1), which contradicts the same table's Lock number (see sim/config/bo105.toml)."""

VARIANTS = {
    "default": ("the full model as configured (elastic blade, Pitt-Peters with wake curvature)", {}, None),
    "no_wake_curvature": ("Pitt-Peters inflow without the wake-curvature term", {"wake_curvature": False},
                          None),
    "uniform_inflow": ("uniform momentum inflow (no first-harmonic inflow, no wake curvature)",
                       {"inflow": "uniform"}, None),
    "rigid_helisim": ("rigid centre-spring blade, Helisim I_beta and K_beta", {"blade": "rigid"}, None),
    "rigid_helisim_no_curvature": ("rigid centre-spring Helisim blade, Pitt-Peters without wake curvature",
                                   {"blade": "rigid", "wake_curvature": False}, None),
    "rigid_helisim_uniform": ("rigid centre-spring Helisim blade, uniform inflow (the Helisim rotor)",
                              {"blade": "rigid", "inflow": "uniform"}, None),
    "rigid_elastic_equivalent": ("rigid centre-spring blade with the elastic blade's flap inertia and "
                                 "first flap frequency", {"blade": "rigid"}, "rigid_equivalent"),
    "published_blade_mass": ("elastic blade with the published 6.46 kg/m (flap inertia 254.9 kg m^2, "
                             "Lock number 4.5)", {}, "published_mass"),
    "elastic_helisim_frequency": ("elastic blade, flap stiffness scaled to the Helisim flap frequency "
                                  "1.117/rev", {}, "helisim_frequency"),
    "no_hub_rate_blades": ("hub angular velocity left out of the blades' inertial loads (diagnostic)",
                           {"hub_rate_blades": False}, None),
    "no_hub_rate_loads": ("hub angular velocity left out of the inertial loads summed at the hub "
                          "(diagnostic)", {"hub_rate_loads": False}, None),
}
"""name -> (description, rotor options, blade-data transform)."""


def command_of(name: str, speed_kn: float) -> str:
    return f"python -m tools.rate_ablation --variant {name} --speeds-kn {speed_kn:g}"


# ---------------------------------------------------------------------------------------------------
# blade data of the variants
# ---------------------------------------------------------------------------------------------------
def elastic_flap_properties(cfg) -> tuple[float, float]:
    """(J = int m r^2 dr from the clamp [kg m^2], first flap frequency [per rev]) of the elastic blade."""
    from sim.rotor.aeroelastic.modes import blade_modes, modal_integrals

    m = blade_modes(cfg)
    f = float(m.freqs_per_rev[m.kinds.index("flap")])
    return float(modal_integrals(m).inertia), f


def _scaled(value, factor):
    return tuple(v * factor for v in value) if isinstance(value, tuple) else value * factor


def transformed_config(cfg, transform: str | None):
    """The aircraft config of a variant (``VARIANTS``)."""
    if transform is None:
        return cfg
    mr, bl = cfg.main_rotor, cfg.blade
    if transform == "rigid_equivalent":
        J, nu = elastic_flap_properties(cfg)
        kb = (nu * nu - 1.0) * J * mr.omega**2
        return dataclasses.replace(cfg, main_rotor=dataclasses.replace(mr, flap_inertia=J, flap_spring=kb))
    if transform == "published_mass":
        blade = dataclasses.replace(bl, mass_per_length=PUBLISHED_MASS_PER_LENGTH)
        return dataclasses.replace(cfg, blade=blade)
    if transform == "helisim_frequency":
        target = math.sqrt(1.0 + mr.flap_spring / (mr.flap_inertia * mr.omega**2))
        def scaled(f):
            blade = dataclasses.replace(bl, flap_stiffness=_scaled(bl.flap_stiffness, f))
            return dataclasses.replace(cfg, blade=blade)

        lo, hi = 0.05, 1.0
        for _ in range(40):  # bisection on the flap-stiffness scale
            mid = 0.5 * (lo + hi)
            if elastic_flap_properties(scaled(mid))[1] > target:
                hi = mid
            else:
                lo = mid
        return scaled(0.5 * (lo + hi))
    raise ValueError(f"unknown blade transform {transform!r}")


# ---------------------------------------------------------------------------------------------------
# reference condition and the rate response of one rotor
# ---------------------------------------------------------------------------------------------------
def reference_condition(cfg, speed_kn: float) -> dict:
    """Vehicle trim of the default full model at ``speed_kn`` (level flight): hub motion, controls,
    hub loads (shaft axes)."""
    from sim.airframe import airframe_params, hub_motion
    from sim.loop import make_rotor
    from sim.trim import FlightCondition, trim_vehicle

    cond = FlightCondition.from_user(speed_kn=speed_kn)
    ap = airframe_params(cfg)
    tr = trim_vehicle(cfg, make_rotor("full", cfg), cond, ap=ap)
    hub = hub_motion(ap, tr.state, np.zeros(tr.state.size))
    return {"speed_kn": float(speed_kn), "vel": hub.vel.tolist(), "acc": hub.acc.tolist(), "rho": hub.rho,
            "a": hub.a, "controls": [float(c) for c in tr.controls[:3]],
            "hub_loads": [float(v) for v in tr.hub_loads], "omega_b": hub.omega_b.tolist()}


def _hub(ref, omega_b=None):
    from sim.rotor.contract import HubMotion

    om = np.zeros(3) if omega_b is None else np.asarray(omega_b, float)
    return HubMotion(vel=np.array(ref["vel"]), omega_b=om, acc=np.array(ref["acc"]), alpha=np.zeros(3),
                     rho=float(ref["rho"]), a=float(ref["a"]))


def rate_response(rotor, ref: dict, step: float = STEP) -> dict:
    """Trim ``rotor`` at the reference hub motion to the reference thrust and hub moments, then the hub
    moments per unit p and q (module docstring)."""
    from sim.rotor.aeroelastic.trim import flapping, periodic_state, trim_rotor
    from sim.rotor.contract import RotorControls

    om = rotor.model.omega
    hub0 = _hub(ref, ref.get("omega_b"))
    loads = np.array(ref["hub_loads"])
    c0 = RotorControls(*ref["controls"], om)
    tr = trim_rotor(rotor, hub0, -loads[2], moments=(loads[3], loads[4]), controls0=c0, tol=1e-5)
    base = tr.state
    arm = rotor.model.params.flap_arm

    def at(omega_b):
        rotor.set_state(base)
        ps = periodic_state(rotor, _hub(ref, omega_b), tr.controls, tol=PERIODIC_TOL, per_tol=2e-5)
        rev = ps.rev
        b = flapping(rev, arm)
        return ps.mean, rev.hub_aero.mean(axis=0), np.array(b[1:]), float(rev.lam[:, 0].mean())

    o0 = np.asarray(hub0.omega_b, float)
    out = {}
    for k, axis in ((0, "p"), (1, "q")):
        e = np.zeros(3)
        e[k] = step
        tp, ap_, bp, _ = at(o0 + e)
        tm, am, bm, _ = at(o0 - e)
        d_tot = (tp - tm) / (2 * step)
        d_aero = (ap_ - am) / (2 * step)
        out[f"dL_d{axis}"] = float(d_tot[3])
        out[f"dM_d{axis}"] = float(d_tot[4])
        out[f"dL_d{axis}_aero"] = float(d_aero[3])
        out[f"dM_d{axis}_aero"] = float(d_aero[4])
        out[f"dL_d{axis}_inertial"] = float(d_tot[3] - d_aero[3])
        out[f"dM_d{axis}_inertial"] = float(d_tot[4] - d_aero[4])
        out[f"dbeta_d{axis}"] = [float(v) for v in (bp - bm) / (2 * step)]
    rotor.set_state(base)
    mean0, _, beta0, lam0 = at(o0)
    out["magnitude_p_kNm"] = math.hypot(out["dL_dp"], out["dM_dp"]) / 1e3
    out["angle_p_deg"] = math.degrees(math.atan2(-out["dM_dp"], -out["dL_dp"]))
    out["magnitude_q_kNm"] = math.hypot(out["dL_dq"], out["dM_dq"]) / 1e3
    out["angle_q_deg"] = math.degrees(math.atan2(out["dL_dq"], -out["dM_dq"]))
    out["trim_controls_deg"] = [math.degrees(v) for v in (tr.controls.theta0, tr.controls.theta1s,
                                                          tr.controls.theta1c)]
    out["lambda0"] = lam0
    out["torque_N_m"] = float(mean0[5])
    out["beta1_trim"] = [float(v) for v in beta0]
    return out


def rotor_summary(rotor) -> dict:
    """Flap inertia, first flap frequency and Lock number (a0 of the airfoil table) of a rotor's blade."""
    cfg, m = rotor.config, rotor.model
    P = m.params
    R = P.R
    sel = P.xs >= cfg.blade.clamp_offset * R - 1e-12
    J = float(np.sum(P.wq[sel] * P.mass[sel] * P.xs[sel] ** 2))
    i = m.modes.kinds.index("flap")
    nu = float(m.modes.freqs[i] / m.omega)
    gamma = 1.225 * cfg.airfoil.lift_slope * cfg.main_rotor.chord * R**4 / J
    return {"flap_inertia_kg_m2": J, "flap_frequency_per_rev": nu, "lock_number_sea_level": gamma}


def analytic_hover(cfg, ref: dict, rows_by_name: dict) -> list[dict]:
    """The analytic centre-spring rows for the rigid Helisim blade (uniform inflow, Pitt–Peters, Pitt–Peters
    with wake curvature), with lambda0 and the blade torque from the matching full-model hover rows
    (``rows_by_name``: variant name -> row)."""
    from sim.rotor.aeroelastic.params import ModelOptions
    from sim.rotor.centre_spring import CentreSpringRotor, hover_rate_response

    mr, opt = cfg.main_rotor, ModelOptions()
    rot = CentreSpringRotor(blades=mr.blades, radius=mr.radius, omega=mr.omega, chord=mr.chord,
                            flap_inertia=mr.flap_inertia, flap_spring=mr.flap_spring,
                            lift_slope=cfg.airfoil.lift_slope, root_cutout=mr.root_cutout,
                            tip_loss=opt.tip_loss_B, damping_ratio=cfg.blade.structural_damping_ratio,
                            drag_divergence_mach=cfg.airfoil.drag_divergence_mach)
    rows = []
    for name, variant, inflow, k_r in (
            ("analytic_uniform", "rigid_helisim_uniform", "uniform", 0.0),
            ("analytic_pitt_peters", "rigid_helisim_no_curvature", "pitt-peters", 0.0),
            ("analytic_pitt_peters_curvature", "rigid_helisim", "pitt-peters", mr.wake_curvature_factor)):
        row = rows_by_name.get(variant)
        if row is None:
            continue
        r = hover_rate_response(rot, ref["rho"], ref["a"], lambda0=row["lambda0"], inflow=inflow,
                                kappa=mr.induced_power_factor, wake_curvature=k_r,
                                blade_torque=row["torque_N_m"] / mr.blades)
        d = {"dL_dp": r.dmoment_dp[0], "dM_dp": r.dmoment_dp[1], "dL_dq": r.dmoment_dq[0],
             "dM_dq": r.dmoment_dq[1], "dbeta_dp": list(r.dbeta_dp), "dbeta_dq": list(r.dbeta_dq),
             "a3": r.a3, "inflow_factor": r.inflow_factor}
        d["magnitude_p_kNm"] = math.hypot(d["dL_dp"], d["dM_dp"]) / 1e3
        d["angle_p_deg"] = math.degrees(math.atan2(-d["dM_dp"], -d["dL_dp"]))
        d["magnitude_q_kNm"] = math.hypot(d["dL_dq"], d["dM_dq"]) / 1e3
        d["angle_q_deg"] = math.degrees(math.atan2(d["dL_dq"], -d["dM_dq"]))
        d.update(name=name, speed_kn=0.0, twin_of=variant,
                 description=f"analytic quasi-steady centre-spring rotor (sim.rotor.centre_spring), {inflow} "
                             f"inflow{', wake curvature' if k_r else ''}, Helisim I_beta and K_beta",
                 command=command_of(variant, 0.0))
        rows.append(d)
    return rows


# ---------------------------------------------------------------------------------------------------
def _code_key() -> str:
    """Hash of the full model's sources and the aircraft TOML (cache invalidation)."""
    import sim.rotor.aeroelastic as pkg
    from sim.config.aircraft import default_aircraft_path

    h = hashlib.sha256()
    for f in sorted(Path(pkg.__file__).parent.glob("*.py")):
        h.update(f.read_bytes())
    h.update(default_aircraft_path().read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()[:16]


def run(names, speeds_kn, cache_dir: Path | None = None, log=print) -> dict:
    from sim.config.aircraft import load_aircraft
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor

    cfg = load_aircraft()
    key = _code_key()
    cache = None
    if cache_dir is not None:
        cache_dir.mkdir(parents=True, exist_ok=True)
        cache = cache_dir / f"rate_ablation_{key}.json"
    done = json.loads(cache.read_text()) if cache is not None and cache.exists() else {}
    refs, rows = {}, []
    for v in speeds_kn:
        rk = f"ref@{v:g}"
        if rk not in done:
            log(f"reference trim at {v:g} kn ...")
            done[rk] = reference_condition(cfg, v)
            if cache is not None:
                cache.write_text(json.dumps(done))
        refs[v] = done[rk]
    for name in names:
        desc, opts, transform = VARIANTS[name]
        c = transformed_config(cfg, transform)
        rotor = None
        for v in speeds_kn:
            k = f"{name}@{v:g}"
            if k not in done:
                log(f"{name} at {v:g} kn ...")
                rotor = rotor or AeroelasticRotor(c, **opts)
                row = rate_response(rotor, refs[v])
                row.update(rotor_summary(rotor))
                done[k] = row
                if cache is not None:
                    cache.write_text(json.dumps(done))
            row = dict(done[k])
            row.update(name=name, description=desc, speed_kn=float(v), options=opts, blade_data=transform,
                       command=command_of(name, v))
            rows.append(row)
    analytic = []
    if 0.0 in refs:
        analytic = analytic_hover(cfg, refs[0.0], {r["name"]: r for r in rows if r["speed_kn"] == 0.0})
    return {"aircraft": cfg.name, "step_rad_s": STEP, "reference": refs, "rows": rows, "analytic": analytic,
            "command": "python -m tools.rate_ablation --out docs/results/rate_ablation.json"}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.rate_ablation", description=__doc__.split("\n\n")[0])
    p.add_argument("--variant", action="append", choices=sorted(VARIANTS), help="variant(s) (default: all)")
    p.add_argument("--speeds-kn", default="0,80", help="comma-separated level-flight speeds [kn]")
    p.add_argument("--out", default=None, help="write the JSON results here (atomic); default: print")
    p.add_argument("--cache", default="/tmp/helisim_rate_ablation", help="cache directory ('' for none)")
    a = p.parse_args(argv)
    try:
        speeds = [float(s) for s in a.speeds_kn.split(",") if s.strip()]
    except ValueError:
        p.error(f"--speeds-kn: expected comma-separated numbers, got {a.speeds_kn!r}")
    names = a.variant or list(VARIANTS)
    res = run(names, speeds, Path(a.cache) if a.cache else None, log=lambda s: print(s, file=sys.stderr))
    text = json.dumps(res, indent=1)
    if a.out:
        from rotor_db.atomic import atomic_write_bytes

        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(a.out, (text + "\n").encode())
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
