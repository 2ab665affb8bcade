"""``helisim trim``: trim the whole helicopter at a speed and climb rate."""

from __future__ import annotations

import sys

from sim.commands.common import add_aircraft_argument, add_rotor_argument


def add_arguments(p):
    from sim.commands.common import add_json_arguments

    p.add_argument("--speed-kn", type=float, required=True, help="airspeed [kn]")
    p.add_argument("--climb-fpm", type=float, default=0.0, help="rate of climb [ft/min] (negative: descent)")
    p.add_argument("--turn-rate-deg-s", type=float, default=0.0, help="rate of turn [deg/s] (positive right)")
    p.add_argument("--sideslip-deg", type=float, default=0.0, help="sideslip [deg]")
    p.add_argument("--altitude-m", type=float, default=0.0, help="ISA altitude [m]")
    add_rotor_argument(p)
    add_aircraft_argument(p)
    add_json_arguments(p, "the trim")


def run(args) -> int:
    from sim.commands.common import check_out, emit_json, rotors_of
    from sim.config.aircraft import load_aircraft
    from sim.trim import FlightCondition, TrimFailure, trim_vehicle

    check_out(args)
    cfg = load_aircraft(args.config)
    rotor = rotors_of(args, cfg)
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
    d["aircraft"] = cfg.name
    emit_json(args, d)
    if not args.json:
        print(f"{cfg.name} trim at {args.speed_kn:g} kn, climb {args.climb_fpm:g} ft/min "
              f"({args.rotor} rotor)")
        for k in _printed(cfg):
            print(f"  {k:18s} {d[k]:9.3f}")
        print(f"  {'power_kw':18s} {d['power_kw']:9.1f}   (engine; shaft: main {d['power_main_kw']:.1f}, "
              f"tail {d['power_tail_kw']:.1f})")
        for k, v in (d.get("power_breakdown_kw") or {}).items():
            if v is not None and k not in ("total", "main_rotor_shaft"):
                print(f"    {k:30s} {v:9.1f}")
        print(f"  {'residual':18s} {d['residual']:9.2e}   converged: {d['converged']}")
        if code:
            print(f"error: {d['error']}", file=sys.stderr)
    return code


def _printed(cfg) -> list[str]:
    """The controls and attitudes printed: the pitches of a single-rotor aircraft; the inceptors and every
    rotor's pitches and thrust of one with several main rotors."""
    if cfg.n_rotors == 1:
        return ["theta0_deg", "theta1s_deg", "theta1c_deg", "theta0_tail_deg", "pitch_deg", "roll_deg"]
    from sim.config.aircraft import INCEPTORS

    keys = [*INCEPTORS]
    for name in cfg.rotor_names:
        keys += [f"{name}_theta0_deg", f"{name}_theta1s_deg", f"{name}_theta1c_deg", f"{name}_thrust_N"]
    return keys + ["pitch_deg", "roll_deg"]
