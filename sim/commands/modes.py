"""``helisim modes``: rotating natural frequencies of the main-rotor blade (and the fan plot).

Coupled modes of the rotating-beam FEM (:mod:`sim.rotor.aeroelastic.modes`, summarised by
:func:`sim.rotor.blade_modes.modes_summary`) at the operating rotor speed of the configuration and the given
root pitch (default zero; the built-in twist is always included).
"""

from __future__ import annotations

import math

import numpy as np

from sim.commands.common import add_aircraft_argument


def add_arguments(parser) -> None:
    from sim.commands.common import add_json_arguments

    add_json_arguments(parser, "the modes")
    parser.add_argument("--plot", metavar="FILE.png", help="draw the fan plot (0..1.2 Omega_ref) into a PNG")
    add_aircraft_argument(parser)
    parser.add_argument("--theta0-deg", type=float, default=0.0,
                        help="root pitch at r = 0 [deg] (default 0)")
    parser.add_argument("--elements", type=int, default=20, help="number of finite elements (default 20)")
    parser.add_argument("--flap", type=int, default=3, help="flap modes (default 3)")
    parser.add_argument("--lag", type=int, default=2, help="lag modes (default 2)")
    parser.add_argument("--torsion", type=int, default=1, help="torsion modes (default 1)")


def run(args) -> int:
    from sim.commands.common import check_out, emit_json
    from sim.config.aircraft import load_aircraft
    from sim.rotor.blade_modes import modes_summary

    if not math.isfinite(args.theta0_deg):
        raise ValueError(f"--theta0-deg must be finite, got {args.theta0_deg}")
    check_out(args)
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
    emit_json(args, out)
    if args.json:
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
