"""``helisim fly``: fly a scenario headless (or paced in real time) and write its time history and summary.

Options for live use: ``--realtime`` paces the fixed-step loop against the wall clock; ``--mavlink [URL]``
makes the simulator a MAVLink 2 vehicle a ground station can fly; ``--rerun TARGET`` streams telemetry to
the Rerun viewer or an ``.rrd`` file.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from sim.commands.common import add_rotor_argument
from sim.rotor import DEFAULT_ROTOR


def add_arguments(p):
    from sim.io.mavlink import add_arguments as add_mavlink_arguments
    from sim.io.telemetry import add_rerun_arguments

    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario TOML (default: the aircraft's shipped hover scenario)")
    p.add_argument("--aircraft", default=None, metavar="NAME|FILE.toml",
                   help="aircraft: a shipped name (bo105, side_by_side) or a configuration file (default: "
                        "the scenario's aircraft key, else the Bo-105)")
    add_rotor_argument(p, "main-rotor model of every main rotor: rom = the aircraft's rotor database "
                          "(rotor_db/data/bo105_default.npz for the Bo-105), full = the nonlinear "
                          f"aeroelastic model (default: the scenario's rotor key, else {DEFAULT_ROTOR})",
                       default=None)
    p.add_argument("--out", default=None, help="output directory (default: runs/<scenario name>)")
    p.add_argument("--dt", type=float, default=None, help="frame length [s] (default: the scenario's, 0.005)")
    p.add_argument("--duration-s", type=float, default=None, help="fly only this long [s]")
    p.add_argument("--realtime", action="store_true", help="pace the loop against the wall clock")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_mavlink_arguments(p)
    add_rerun_arguments(p)


def run(args) -> int:
    from sim.config.aircraft import aircraft_path
    from sim.io.mavlink import endpoint_from_args
    from sim.io.rerun_geometry import geometry_from_aircraft
    from sim.io.telemetry import sink_from_args
    from sim.loop import Flight, FlightDiverged
    from sim.scenario import load_scenario, scenarios_dir

    if args.scenario:
        path = Path(args.scenario)
    else:  # the aircraft's own hover scenario (scenarios/<aircraft>_hover.toml), the Bo-105's hover.toml
        stem = aircraft_path(args.aircraft).stem if args.aircraft else "bo105"
        path = scenarios_dir() / ("hover.toml" if stem == "bo105" else f"{stem}_hover.toml")
        if not path.is_file():
            path = scenarios_dir() / "hover.toml"
    sc = load_scenario(path)
    out = Path(args.out) if args.out else Path("runs") / sc.name
    flight = Flight(sc, rotor=args.rotor, dt=args.dt, duration=args.duration_s, aircraft=args.aircraft)
    sink = sink_from_args(args, flight.schema, geometry=geometry_from_aircraft(flight.cfg))
    if sink is not None:
        flight.sinks.append(sink)
    endpoint = endpoint_from_args(args, flight.schema, flight.dt, sas_available=flight.autopilot is not None)
    if endpoint is not None:
        flight.attach_ground_station(endpoint)
    pacer = None
    if args.realtime:
        from sim.pacing import Pacer

        pacer = Pacer(flight.dt)
    try:
        res = flight.run(out_dir=out, progress=not args.no_progress and sys.stderr.isatty(), pacer=pacer)
        code = 0
    except FlightDiverged as e:
        res = e.result
        print(f"helisim fly: {e}", file=sys.stderr)
        code = 1
    finally:
        if endpoint is not None:
            endpoint.close()
    s = res.summary
    if args.json:
        print(json.dumps(s, indent=2, default=str))
    else:
        end = s["end_state"]
        print(f"flew {sc.name} ({s['aircraft']}, {s['rotor']} rotor): {s['duration_s']:.2f} s in "
              f"{s['frames']} frames, "
              f"wall {s['wall_time_s']:.2f} s, real-time factor {s['real_time_factor']:.2f}, "
              f"status {s['status']}")
        print(f"  end: alt {end['alt']:.1f} m, airspeed {end['airspeed'] / 0.514444:.1f} kn, "
              f"hub thrust {-end['hub_Z']:.0f} N (first rotor), power {end['power'] / 1e3:.1f} kW")
        if s.get("pacing"):
            pc = s["pacing"]
            ft = pc.get("frame_time_s") or {}
            p99 = ft.get("p99")
            print(f"  real time: {pc.get('overruns')} overruns in {pc.get('frames')} frames, frame-time p99 "
                  f"{p99 * 1e6 if p99 is not None else float('nan'):.0f} us")
        print(f"  written: {', '.join(str(p) for p in res.paths.values())}")
    return code
