"""``helisim trim``: trim the whole helicopter at a speed and climb rate."""

from __future__ import annotations

import sys

from sim.commands.common import add_rotor_argument


def add_arguments(p):
    from sim.commands.common import add_json_arguments

    p.add_argument("--speed-kn", type=float, required=True, help="airspeed [kn]")
    p.add_argument("--climb-fpm", type=float, default=0.0, help="rate of climb [ft/min] (negative: descent)")
    p.add_argument("--turn-rate-deg-s", type=float, default=0.0, help="rate of turn [deg/s] (positive right)")
    p.add_argument("--sideslip-deg", type=float, default=0.0, help="sideslip [deg]")
    p.add_argument("--altitude-m", type=float, default=0.0, help="ISA altitude [m]")
    add_rotor_argument(p)
    p.add_argument("--config", default=None, help="aircraft TOML (default: the shipped Bo-105)")
    add_json_arguments(p, "the trim")


def run(args) -> int:
    from sim.commands.common import check_out, emit_json, rotor_of
    from sim.config.aircraft import load_aircraft
    from sim.trim import FlightCondition, TrimFailure, trim_vehicle

    check_out(args)
    cfg = load_aircraft(args.config)
    rotor = rotor_of(args, cfg)
    cond = FlightCondition.from_user(speed_kn=args.speed_kn, climb_fpm=args.climb_fpm,
                                     turn_rate_deg_s=args.turn_rate_deg_s, sideslip_deg=args.sideslip_deg,
                                     altitude_m=args.altitude_m)
    try:
        tr = trim_vehicle(cfg, rotor, cond)
        d = tr.as_user_dict()
        code = 0
    except TrimFailure as e:
        if getattr(e, "result", None) is None:
            raise
        d = e.result.as_user_dict()
        d["error"] = str(e)
        code = 1
    d["rotor"] = args.rotor
    emit_json(args, d)
    if not args.json:
        print(f"{cfg.name} trim at {args.speed_kn:g} kn, climb {args.climb_fpm:g} ft/min "
              f"({args.rotor} rotor)")
        for k in ("theta0_deg", "theta1s_deg", "theta1c_deg", "theta0_tail_deg", "pitch_deg", "roll_deg"):
            print(f"  {k:18s} {d[k]:9.3f}")
        print(f"  {'power_kw':18s} {d['power_kw']:9.1f}   "
              f"(main {d['power_main_kw']:.1f}, tail {d['power_tail_kw']:.1f})")
        print(f"  {'residual':18s} {d['residual']:9.2e}   converged: {d['converged']}")
        if code:
            print(f"error: {d['error']}", file=sys.stderr)
    return code
