"""``helisim vibration``: N_b/rev hub loads of the isolated full rotor against speed, for each aerodynamic
and inflow model asked.

Per speed the rotor is trimmed, then its periodic response gives the measures of :mod:`sim.vibration`
(N_b/rev hub loads, the vibration index J, the 1/rev and 2/rev blade-root fatigue measures):

- default targets (``vehicle``): the whole helicopter is trimmed in level flight at the speed with the
  default full rotor (``sim.trim.trim_vehicle``, ISA sea level); the isolated rotor then sees that trim's
  hub motion (velocity, rates, specific force in shaft axes) and is trimmed to its hub thrust and hub
  roll and pitch moments (as the database build trims to vehicle targets, ``tools/trimtargets.py``).
  The targets are computed once per speed with the default model, so every aerodynamic and inflow model
  is compared at the same flight condition and the same rotor loads;
- ``--ct-sigma C --shaft-angle-deg A``: steady flight at the speed with the shaft at A (positive nose up),
  thrust C_T = C sigma, zero hub roll and pitch moments.

Both stages are independent jobs fanned out and cached by ``tools/jobcache.py`` (resumable; keys: the
job spec, the aircraft, the model version and this module's code version); a case whose trim fails is
reported in the JSON (``status``, ``message``) and left out of the plot.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

__all__ = [
    "add_arguments",
    "run",
    "sweep",
    "run_target",
    "run_case",
    "scaled_aircraft",
    "code_version",
    "DESIGN_VARIABLES",
]

ROOT = Path(__file__).resolve().parent.parent
AERO = ("quasi-steady", "unsteady")
INFLOW = ("pitt-peters", "peters-he")
DESIGN_VARIABLES = ("mass", "flap", "lag", "torsion")
"""Design variables of the blade: multiplicative factors on mass per length and on the dimensional flap,
lag and torsion stiffnesses (:func:`scaled_aircraft`)."""


def code_version() -> str:
    """``vibration-<16 hex>``: SHA-256 of the normalised syntax trees (``sim.rotor.model_version``: no
    comments, docstrings or formatting) of this module, ``sim/vibration.py`` and ``sim/trim.py``, the code
    of the vibration and design-study jobs besides the full model (whose version is in the key too)."""
    import hashlib

    from sim.rotor.model_version import normalised_source

    h = hashlib.sha256()
    for rel in ("tools/vibration_sweep.py", "sim/vibration.py", "sim/trim.py"):
        h.update(rel.encode() + b"\0" + normalised_source((ROOT / rel).read_text(), rel).encode() + b"\0")
    return "vibration-" + h.hexdigest()[:16]


def scaled_aircraft(cfg, factors: dict):
    """``cfg`` with its blade scaled by ``factors`` ({"mass", "flap", "lag", "torsion"} -> factor > 0):
    mass per length times the mass factor; the dimensional stiffnesses EI_flap, EI_lag, GJ times their
    factors (the configuration's stiffnesses are non-dimensional with the blade's own m0, so they are
    divided by the mass factor); the published Lock number follows the mass (Lock ~ 1 / m0)."""
    bad = sorted(set(factors) - set(DESIGN_VARIABLES))
    if bad:
        raise ValueError(f"blade factors: unknown design variable(s) {bad}; valid: {list(DESIGN_VARIABLES)}")
    f = {k: float(factors.get(k, 1.0)) for k in DESIGN_VARIABLES}
    for k, v in f.items():
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"blade factor {k} = {v!r} must be finite and > 0")
    b = cfg.blade

    def sc(val, x):
        return tuple(float(v) * x for v in val) if isinstance(val, (list, tuple)) else float(val) * x

    fm = f["mass"]
    nb = replace(
        b,
        mass_per_length=sc(b.mass_per_length, fm),
        flap_stiffness=sc(b.flap_stiffness, f["flap"] / fm),
        lag_stiffness=sc(b.lag_stiffness, f["lag"] / fm),
        torsion_stiffness=sc(b.torsion_stiffness, f["torsion"] / fm),
        lock_number=b.lock_number / fm,
    )
    return replace(cfg, blade=nb)


# ============================================================================ jobs
def run_target(spec: dict) -> dict:
    """Level-flight vehicle trim at ``spec["speed_kn"]`` with the default full rotor: the hub motion the
    rotor sees and its hub loads (the targets). Returns plain lists (``status`` "ok" | "failed")."""
    from sim.airframe import airframe_params, hub_motion
    from sim.config.aircraft import load_aircraft
    from sim.conventions import kn_to_m_s
    from sim.trim import FlightCondition, TrimFailure, trim_vehicle
    from tools.buildjob import _rotor

    t0 = time.perf_counter()
    out = {"speed_kn": spec["speed_kn"], "pid": os.getpid()}
    cfg = load_aircraft(spec["aircraft"])
    rotor = _rotor(spec["aircraft"], {})
    rotor.reset()
    ap = airframe_params(cfg, altitude0=0.0)
    try:
        tr = trim_vehicle(cfg, rotor, FlightCondition(speed=kn_to_m_s(spec["speed_kn"]), altitude=0.0), ap=ap)
    except (TrimFailure, RuntimeError, ValueError) as e:
        out.update(
            status="failed",
            message=f"vehicle trim at {spec['speed_kn']:g} kn: {e}",
            wall_s=time.perf_counter() - t0,
        )
        return out
    hub = hub_motion(ap, tr.state, np.zeros(len(tr.state)))
    out.update(
        status="ok",
        message="",
        hub_vel=[float(v) for v in hub.vel],
        hub_omega=[float(v) for v in hub.omega_b],
        hub_acc=[float(v) for v in hub.acc],
        rho=float(hub.rho),
        a=float(hub.a),
        thrust_N=float(-tr.hub_loads[2]),
        moments_N_m=[float(tr.hub_loads[3]), float(tr.hub_loads[4])],
        controls_rad=[float(v) for v in tr.controls[:3]],
        pitch_rad=float(tr.theta),
        wall_s=time.perf_counter() - t0,
    )
    return out


def _fixed_hub(spec, cfg):
    from sim.conventions import kn_to_m_s
    from sim.rotor.contract import steady_hub_motion

    return steady_hub_motion(kn_to_m_s(spec["speed_kn"]), math.radians(spec["shaft_angle_deg"]))


def run_case(spec: dict) -> dict:
    """One trimmed periodic solution of the isolated rotor and its vibration measures.

    ``spec``: ``aircraft``, ``model`` (``ModelOptions`` fields, incl. ``aero`` and ``inflow``),
    ``blade_factors`` (design variables, may be empty), ``speed_kn``, and either ``target`` (a
    :func:`run_target` result) or ``ct_sigma`` + ``shaft_angle_deg``; ``m0`` the reference mass per length
    [kg/m] of the non-dimensional measures. Returns plain values; ``status`` "ok" | "failed"."""
    from sim.config.aircraft import load_aircraft
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor, RotorDivergence
    from sim.rotor.aeroelastic.trim import TrimError, trim_rotor
    from sim.rotor.contract import HubMotion
    from sim.vibration import HUB_KEYS, vibration_measures

    t0 = time.perf_counter()
    cfg = scaled_aircraft(load_aircraft(spec["aircraft"]), spec.get("blade_factors", {}))
    out = {
        "speed_kn": spec["speed_kn"],
        "aero": spec["model"].get("aero", "quasi-steady"),
        "inflow": spec["model"].get("inflow", "pitt-peters"),
        "pid": os.getpid(),
    }
    try:
        rotor = AeroelasticRotor(cfg, **spec["model"])
        m = rotor.model
        R, om = m.radius, m.omega
        if "target" in spec:
            tg = spec["target"]
            hub = HubMotion(
                vel=np.array(tg["hub_vel"]),
                omega_b=np.array(tg["hub_omega"]),
                acc=np.array(tg["hub_acc"]),
                alpha=np.zeros(3),
                rho=tg["rho"],
                a=tg["a"],
            )
            thrust, moments = tg["thrust_N"], tuple(tg["moments_N_m"])
        else:
            hub = _fixed_hub(spec, cfg)
            thrust = spec["ct_sigma"] * m.solidity * hub.rho * math.pi * R * R * (om * R) ** 2
            moments = (0.0, 0.0)
        tr = trim_rotor(rotor, hub, thrust, moments=moments)
    except (TrimError, RotorDivergence, ValueError) as e:
        out.update(
            status="failed",
            message=f"{spec['speed_kn']:g} kn, {out['aero']}, {out['inflow']}: {e}",
            wall_s=time.perf_counter() - t0,
        )
        return out
    vm = vibration_measures(tr.periodic.rev, rotor.nb, om, R, spec["m0"])
    c = tr.controls
    out.update(
        status="ok",
        message="",
        mu=float(math.hypot(hub.vel[0], hub.vel[1]) / (om * R)),
        hub_nbrev={k: float(v) for k, v in zip(HUB_KEYS, vm.hub_nbrev_nd, strict=True)},
        hub_nbrev_dim={k: float(v) for k, v in zip(HUB_KEYS, vm.hub_nbrev, strict=True)},
        J=vm.J,
        root_1p=vm.root_1p,
        root_2p=vm.root_2p,
        root_1p_components=[float(v) for v in vm.root_1p_nd],
        root_2p_components=[float(v) for v in vm.root_2p_nd],
        hub_mean={k: float(v) for k, v in zip(HUB_KEYS, tr.periodic.mean, strict=True)},
        controls_deg=[math.degrees(c.theta0), math.degrees(c.theta1s), math.degrees(c.theta1c)],
        power_W=float(tr.periodic.mean[5] * om),
        thrust_N=float(-tr.periodic.mean[2]),
        iterations=int(tr.iterations),
        residual=[float(v) for v in tr.residual],
        scales={"force_N": vm.force_scale, "moment_N_m": vm.moment_scale, "m0_kg_m": spec["m0"]},
        wall_s=time.perf_counter() - t0,
    )
    return out


# ============================================================================ sweep
def sweep(
    speeds,
    aeros,
    inflows,
    aircraft=None,
    ct_sigma=None,
    shaft_angle_deg=None,
    cache_dir=None,
    workers=2,
    scheduler=None,
    progress=True,
    model=None,
) -> dict:
    """Run the sweep (module docstring); returns the JSON document (``cases`` in speed, aero, inflow
    order)."""
    from sim.config.aircraft import load_aircraft
    from sim.vibration import reference_mass_per_length
    from tools.jobcache import JobCache, aircraft_hash, cached_stage, job_key, model_version

    t0 = time.perf_counter()
    cfg = load_aircraft(aircraft)
    path = str(cfg.path)
    ah, mv, cv = aircraft_hash(cfg), model_version(), code_version()
    cache = JobCache(cache_dir or Path("runs") / "vibration.cache")
    m0 = reference_mass_per_length(cfg)
    fixed = ct_sigma is not None
    if fixed != (shaft_angle_deg is not None):
        raise ValueError(
            "--ct-sigma and --shaft-angle-deg go together (fixed targets), or neither (the vehicle trim's)"
        )
    targets = {}
    if not fixed:
        tspecs = {
            i: {"kind": "vibration target", "aircraft": path, "speed_kn": float(v)}
            for i, v in enumerate(speeds)
        }
        keys = {i: job_key(s, ah, mv, cv) for i, s in tspecs.items()}
        done, _, _ = cached_stage(
            run_target,
            tspecs,
            keys,
            cache,
            "vibration targets",
            workers,
            scheduler,
            progress,
            first_in_driver=True,
        )
        targets = {float(tspecs[i]["speed_kn"]): done[i] for i in tspecs}
    cspecs, fails = {}, []
    for v in speeds:
        for a in aeros:
            for fl in inflows:
                s = {
                    "kind": "vibration case",
                    "aircraft": path,
                    "speed_kn": float(v),
                    "model": dict(model or {}, aero=a, inflow=fl),
                    "m0": m0,
                    "blade_factors": {},
                }
                if fixed:
                    s.update(ct_sigma=float(ct_sigma), shaft_angle_deg=float(shaft_angle_deg))
                elif targets[float(v)]["status"] == "ok":
                    t = dict(targets[float(v)])
                    for k in ("pid", "wall_s"):
                        t.pop(k, None)
                    s["target"] = t
                else:
                    fails.append(
                        {
                            "speed_kn": v,
                            "aero": a,
                            "inflow": fl,
                            "status": "failed",
                            "message": targets[float(v)]["message"],
                        }
                    )
                    continue
                cspecs[len(cspecs)] = s
    keys = {i: job_key(s, ah, mv, cv) for i, s in cspecs.items()}
    done, n_cached, n_computed = cached_stage(
        run_case, cspecs, keys, cache, "vibration cases", workers, scheduler, progress, first_in_driver=True
    )
    cases = [done[i] for i in sorted(done)] + fails
    cases.sort(key=lambda c: (c["speed_kn"], AERO.index(c["aero"]), INFLOW.index(c["inflow"])))
    for c in cases:
        c.pop("pid", None)
    return {
        "what": "N_b/rev hub loads of the isolated full rotor (helisim vibration)",
        "aircraft": cfg.name,
        "targets": "fixed" if fixed else "vehicle",
        "ct_sigma": ct_sigma,
        "shaft_angle_deg": shaft_angle_deg,
        "normalisation": {"forces": "m0 Omega^2 R^2", "moments": "m0 Omega^2 R^3", "m0_kg_m": m0},
        "J": "|F_Nb| + |M_Nb| (norms of the non-dimensional force and moment amplitude vectors)",
        "root": "root_1p, root_2p: the same measure of the 1/rev, 2/rev blade-root loads (rotating frame)",
        "model_version": mv,
        "jobs": {"cached": n_cached, "computed": n_computed},
        "wall_s": time.perf_counter() - t0,
        "cases": cases,
    }


def save_plot(doc: dict, path) -> None:
    """J and each non-dimensional N_b/rev hub-load component against speed, one line per model (PNG,
    written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim.vibration import HUB_KEYS

    ok = [c for c in doc["cases"] if c.get("status") == "ok"]
    models = sorted(
        {(c["aero"], c["inflow"]) for c in ok}, key=lambda m: (AERO.index(m[0]), INFLOW.index(m[1]))
    )
    fig, axs = plt.subplots(2, 4, figsize=(15, 7), dpi=100)
    panels = [("J", "J = |F| + |M|")] + [
        (k, f"{k} ({'/ m0 Ω²R²' if k[0] == 'F' else '/ m0 Ω²R³'})") for k in HUB_KEYS
    ]
    for ax, (key, title) in zip(axs.ravel(), panels, strict=False):
        for a, fl in models:
            cs = [c for c in ok if (c["aero"], c["inflow"]) == (a, fl)]
            x = [c["speed_kn"] for c in cs]
            y = [c["J"] if key == "J" else c["hub_nbrev"][key] for c in cs]
            ax.plot(
                x,
                y,
                marker="o",
                ls="-" if a == "quasi-steady" else "--",
                color="tab:blue" if fl == "pitt-peters" else "tab:red",
                label=f"{a}, {fl}",
            )
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("speed [kn]")
        ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    axs.ravel()[-1].axis("off")
    fig.suptitle(
        f"{doc['aircraft']}: N_b/rev hub loads of the isolated rotor ({doc['targets']} trim targets)"
    )
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def save_figure(fig, path) -> None:
    """A matplotlib figure to a PNG, written atomically."""
    import io

    from rotor_db.atomic import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue())


# ============================================================================ CLI
def add_arguments(parser) -> None:
    parser.add_argument("--speeds-kn", required=True, help="START:STOP:STEP (stop included) or a list A,B,C")
    parser.add_argument(
        "--aero",
        action="append",
        choices=AERO,
        help="aerodynamic model (repeat for several; default quasi-steady)",
    )
    parser.add_argument(
        "--inflow",
        action="append",
        choices=INFLOW,
        help="inflow model (repeat for several; default pitt-peters)",
    )
    parser.add_argument("--ct-sigma", type=float, help="fixed targets: C_T / sigma (with --shaft-angle-deg)")
    parser.add_argument("--shaft-angle-deg", type=float, help="fixed targets: shaft angle [deg], nose up +")
    parser.add_argument("--config", metavar="FILE", help="aircraft TOML (default: the shipped Bo-105)")
    parser.add_argument("--workers", type=int, default=2, help="local Dask workers (0: in-process)")
    parser.add_argument("--scheduler", metavar="ADDR", help="an existing Dask scheduler")
    parser.add_argument("--cache", metavar="DIR", default="runs/vibration.cache", help="job cache directory")
    parser.add_argument("--json", action="store_true", help="print the JSON document")
    parser.add_argument("--out", metavar="FILE.json", help="also write the JSON document to FILE (atomic)")
    parser.add_argument("--plot", metavar="FILE.png", help="J and the components against speed")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from rotor_db.atomic import atomic_write_bytes
    from sim.sweep import parse_speeds

    speeds = parse_speeds(args.speeds_kn)
    if args.ct_sigma is not None and not (math.isfinite(args.ct_sigma) and 0 < args.ct_sigma < 0.3):
        raise ValueError(f"--ct-sigma must be in (0, 0.3), got {args.ct_sigma}")
    doc = sweep(
        speeds,
        tuple(args.aero or ("quasi-steady",)),
        tuple(args.inflow or ("pitt-peters",)),
        aircraft=args.config,
        ct_sigma=args.ct_sigma,
        shaft_angle_deg=args.shaft_angle_deg,
        cache_dir=args.cache,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.no_progress,
    )
    text = json.dumps(doc, indent=1)
    if args.out:
        atomic_write_bytes(args.out, (text + "\n").encode())
    if args.plot:
        save_plot(doc, args.plot)
    if args.json:
        print(text)
        return 0
    print(
        f"{doc['aircraft']}: N_b/rev hub loads, non-dimensional (forces / m0 Omega^2 R^2, moments / "
        f"m0 Omega^2 R^3), {doc['targets']} trim targets"
    )
    print(
        f"{'kn':>5} {'mu':>6} {'aero':<12} {'inflow':<11} {'J':>9} {'J_1p':>8} {'J_2p':>8}  "
        + " ".join(f"{k:>9}" for k in ("Fx", "Fy", "Fz", "Mx", "My", "Mz"))
    )
    for c in doc["cases"]:
        if c["status"] != "ok":
            print(f"{c['speed_kn']:5.0f} {'':>6} {c['aero']:<12} {c['inflow']:<11} failed: {c['message']}")
            continue
        print(
            f"{c['speed_kn']:5.0f} {c['mu']:6.3f} {c['aero']:<12} {c['inflow']:<11} {c['J']:9.5f} "
            f"{c['root_1p']:8.4f} {c['root_2p']:8.4f}  "
            + " ".join(f"{c['hub_nbrev'][k]:9.2e}" for k in ("Fx", "Fy", "Fz", "Mx", "My", "Mz"))
        )
    n_bad = sum(c["status"] != "ok" for c in doc["cases"])
    if n_bad:
        print(f"{n_bad} case(s) failed (left out of the plot)", file=sys.stderr)
    return 0
