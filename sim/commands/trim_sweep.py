"""``helisim trim-sweep``: trim curves against speed (controls, attitudes, power).

The sweep itself is :func:`sim.sweep.trim_sweep` (warm-started from speed to speed; a speed that does not
trim is reported with ``converged: false`` and the error, and the sweep goes on); the figure is
:func:`sim.plots.trim_curves_figure`.
"""

from __future__ import annotations

import sys

from sim.commands.common import add_rotor_argument

__all__ = ["add_arguments", "run"]

COLUMNS = ("speed_kn", "theta0_deg", "theta1s_deg", "theta1c_deg", "theta0_tail_deg", "pitch_deg", "roll_deg",
           "power_kw", "residual", "converged")


def add_arguments(p):
    from sim.commands.common import add_json_arguments

    p.add_argument("--speeds-kn", default="0:140:10",
                   help="START:STOP:STEP (stop included) or a list A,B,C [kn]")
    p.add_argument("--climb-fpm", type=float, default=0.0, help="rate of climb [ft/min]")
    p.add_argument("--altitude-m", type=float, default=0.0, help="ISA altitude [m]")
    add_rotor_argument(p)
    p.add_argument("--config", default=None, help="aircraft TOML (default: the shipped Bo-105)")
    add_json_arguments(p, "the list of trims")
    p.add_argument("--plot", default=None, metavar="FILE.png", help="write the trim curves as a PNG")


def run(args) -> int:
    from sim.commands.common import check_out, emit_json, rotor_of
    from sim.config.aircraft import load_aircraft
    from sim.sweep import parse_speeds, trim_sweep

    speeds = parse_speeds(args.speeds_kn)
    if args.plot is not None and not str(args.plot).lower().endswith(".png"):
        raise ValueError(f"--plot {args.plot!r}: the trim curves are written as PNG (FILE.png)")
    check_out(args)
    cfg = load_aircraft(args.config)
    rotor = rotor_of(args, cfg)

    def progress(d):
        if not args.json:
            print(_row(d), flush=True)

    if not args.json:
        print(f"{cfg.name} trim sweep ({args.rotor} rotor), climb {args.climb_fpm:g} ft/min")
        print("  ".join(f"{c:>15s}" for c in COLUMNS))
    pts = [d for _, d in trim_sweep(cfg, rotor, speeds, climb_fpm=args.climb_fpm, altitude_m=args.altitude_m,
                                    on_point=progress)]
    for d in pts:
        d["rotor"] = args.rotor
    if args.plot:
        from sim.plots import save_png, trim_curves_figure

        save_png(trim_curves_figure(pts, title=f"{cfg.name} trim curves ({args.rotor} rotor)"), args.plot)
    emit_json(args, pts)
    bad = [d["speed_kn"] for d in pts if not d.get("converged")]
    if bad:
        print(f"error: no trim at {', '.join(f'{v:g}' for v in bad)} kn", file=sys.stderr)
        return 1
    return 0


def _row(d: dict) -> str:
    cells = []
    for c in COLUMNS:
        v = d.get(c, float("nan"))
        if c == "converged":
            cells.append(f"{str(bool(v)):>15s}")
        elif c == "residual":
            cells.append(f"{v:15.2e}")
        else:
            cells.append(f"{v:15.3f}")
    return "  ".join(cells)

