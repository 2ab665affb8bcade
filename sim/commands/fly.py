"""``helisim fly``: fly a scenario headless (or paced in real time) and write its time history and summary.

Options for live use: ``--realtime`` paces the fixed-step loop against the wall clock; ``--mavlink [URL]``
makes the simulator a MAVLink 2 vehicle a ground station can fly; ``--rerun TARGET`` streams telemetry to
the Rerun viewer or an ``.rrd`` file. The record streams to ``history.arrows`` as it flies (memory does not
grow with the duration); SIGINT (Ctrl-C) and SIGTERM end the flight at the next frame, write what was
flown (status ``interrupted``) and exit with 130 / 143.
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
                   help="scenario TOML (default: the shipped hover scenario)")
    add_rotor_argument(p, "main-rotor model: rom = the shipped rotor database "
                          "(rotor_db/data/bo105_default.npz), full = the nonlinear aeroelastic model "
                          f"(default: the scenario's rotor key, else {DEFAULT_ROTOR})", default=None)
    p.add_argument("--out", default=None, help="output directory (default: runs/<scenario name>)")
    p.add_argument("--dt", type=float, default=None, help="frame length [s] (default: the scenario's, 0.005)")
    p.add_argument("--duration-s", type=_duration, default=None,
                   help="fly this long [s] (default: the scenario's; 'inf' flies until stopped with Ctrl-C "
                        "or SIGTERM; with --realtime and a ground station (--mavlink) the default is inf)")
    p.add_argument("--realtime", action="store_true", help="pace the loop against the wall clock")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_mavlink_arguments(p)
    add_rerun_arguments(p)


FOOTER_MAX_S = 600.0
"""[s] Flights longer than this (or endless) write their ``.rrd`` files without the footer (its chunk
manifest would grow in memory with the flight); ``rerun rrd optimize`` adds it afterwards."""


def _duration(text: str) -> float:
    import argparse
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--duration-s {text!r}: a number of seconds or 'inf'") from None
    if math.isnan(v) or v < 0:
        raise argparse.ArgumentTypeError(f"--duration-s {text!r}: must be >= 0 (or inf)")
    return v


def run(args) -> int:
    from sim.io.mavlink import endpoint_from_args
    from sim.io.telemetry import sink_from_args
    from sim.loop import STREAM_WINDOW, Flight, FlightDiverged
    from sim.scenario import load_scenario, scenarios_dir
    from sim.stopping import stop_on_signals

    path = Path(args.scenario) if args.scenario else scenarios_dir() / "hover.toml"
    sc = load_scenario(path)
    out = Path(args.out) if args.out else Path("runs") / sc.name
    duration = args.duration_s
    if duration is None and args.realtime and args.mavlink is not None:
        duration = float("inf")  # a ground-station session ends when the user stops it
    flight = Flight(sc, rotor=args.rotor, dt=args.dt, duration=duration,
                    window_frames=STREAM_WINDOW)
    # the .rrd footer's chunk manifest stays in memory until the end: not for sessions of more than 10 min
    sink = sink_from_args(args, flight.schema, file_footer=flight.duration <= FOOTER_MAX_S)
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
        with stop_on_signals() as stop:
            res = flight.run(out_dir=out, progress=not args.no_progress and sys.stderr.isatty(), pacer=pacer,
                             stop=stop)
        code = stop.exit_code if stop else 0
    except FlightDiverged as e:
        res = e.result
        print(f"helisim fly: {e}", file=sys.stderr)
        code = 1
    except OSError as e:  # the output directory cannot be written: said before anything is flown
        print(f"helisim fly: error: {e}", file=sys.stderr)
        return 2
    finally:
        if endpoint is not None:
            endpoint.close()
    s = res.summary
    for ev in res.events:
        if ev.get("kind") == "record":  # the record could not be written where asked: say where it is
            print(f"helisim fly: {ev['event']}", file=sys.stderr)
            code = code or 1
    if s["status"] == "interrupted":
        print(f"helisim fly: {s['reason']}: stopped at t = {s['duration_s']:.2f} s, what was flown is "
              f"written", file=sys.stderr)
    if args.json:
        print(json.dumps(s, indent=2, default=str))
    else:
        end = s["end_state"]
        print(f"flew {sc.name} ({s['rotor']} rotor): {s['duration_s']:.2f} s in {s['frames']} frames, "
              f"wall {s['wall_time_s']:.2f} s, real-time factor {s['real_time_factor']:.2f}, "
              f"status {s['status']}")
        print(f"  end: alt {end['alt']:.1f} m, airspeed {end['airspeed'] / 0.514444:.1f} kn, "
              f"hub thrust {-end['hub_Z']:.0f} N, power {end['power'] / 1e3:.1f} kW")
        if s.get("pacing"):
            pc = s["pacing"]
            ft = pc.get("frame_time_s") or {}
            p99 = ft.get("p99")
            print(f"  real time: {pc.get('overruns')} overruns in {pc.get('frames')} frames, frame-time p99 "
                  f"{p99 * 1e6 if p99 is not None else float('nan'):.0f} us")
        print(f"  written: {', '.join(str(p) for p in res.paths.values())}")
    return code
