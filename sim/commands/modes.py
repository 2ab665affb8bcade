"""``helisim modes``: rotating natural frequencies of the main-rotor blade (and the fan plot).

Coupled modes of the rotating-beam FEM (:mod:`sim.rotor.aeroelastic.modes`) at the operating rotor speed
of the configuration and the given root pitch (default zero; the built-in twist is always included).
"""

from __future__ import annotations

import json
import math

import numpy as np

from sim.commands import add_aircraft_argument


def add_arguments(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    parser.add_argument("--plot", metavar="FILE.png", help="draw the fan plot (0..1.2 Omega_ref) into a PNG")
    add_aircraft_argument(parser)
    parser.add_argument("--theta0-deg", type=float, default=0.0,
                        help="root pitch at r = 0 [deg] (default 0)")
    parser.add_argument("--elements", type=int, default=20, help="number of finite elements (default 20)")
    parser.add_argument("--flap", type=int, default=3, help="flap modes (default 3)")
    parser.add_argument("--lag", type=int, default=2, help="lag modes (default 2)")
    parser.add_argument("--torsion", type=int, default=1, help="torsion modes (default 1)")


def modes_summary(cfg, theta0: float = 0.0, n_elements: int = 20, n_flap: int = 3, n_lag: int = 2,
                  n_torsion: int = 1) -> dict:
    """The JSON document of ``helisim modes`` (theta0 in rad)."""
    from sim.rotor.aeroelastic.modes import blade_modes

    m = blade_modes(cfg, theta=theta0, n_elements=n_elements, n_flap=n_flap, n_lag=n_lag, n_torsion=n_torsion)
    return {
        "omega_rad_s": m.omega_ref,
        "modes": [
            {"kind": k, "index": i, "freq_per_rev": float(f / m.omega_ref),
             "freq_hz": float(f / (2 * math.pi)), "freq_rad_s": float(f)}
            for k, i, f in zip(m.kinds, m.kind_index, m.freqs, strict=True)
        ],
    }


def run(args) -> int:
    from sim.config.aircraft import load_aircraft

    if not math.isfinite(args.theta0_deg):
        raise ValueError(f"--theta0-deg must be finite, got {args.theta0_deg}")
    cfg = load_aircraft(args.config)
    if cfg.hinges is not None and cfg.hinges.rigid:  # a rigid blade: its two hinge rotations only
        args.flap, args.lag, args.torsion = min(args.flap, 1), min(args.lag, 1), 0
    theta0 = math.radians(args.theta0_deg)
    out = modes_summary(cfg, theta0, args.elements, args.flap, args.lag, args.torsion)
    if args.plot:
        from sim.rotor.aeroelastic.modes import fan_plot, save_fan_plot

        om = np.linspace(0.0, 1.2 * cfg.main_rotor.omega, 49)
        fan = fan_plot(cfg, om, theta=theta0, n_elements=args.elements, n_flap=args.flap, n_lag=args.lag,
                       n_torsion=args.torsion)
        save_fan_plot(fan, args.plot, title=f"{cfg.name} blade fan plot (θ0 = {args.theta0_deg:g}°)")
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{cfg.name} blade, rotating modes at Omega = {out['omega_rad_s']:g} rad/s, "
          f"theta0 = {args.theta0_deg:g} deg, {args.elements} elements")
    print(f"{'kind':<8} {'index':>5} {'per rev':>8} {'Hz':>8} {'rad/s':>8}")
    for mo in out["modes"]:
        print(f"{mo['kind']:<8} {mo['index']:>5d} {mo['freq_per_rev']:>8.3f} {mo['freq_hz']:>8.2f} "
              f"{mo['freq_rad_s']:>8.1f}")
    if args.plot:
        print(f"fan plot written to {args.plot}")
    return 0
