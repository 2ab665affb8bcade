"""``helisim fly``: fly a scenario headless and write its time history and summary."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def add_arguments(p):
    p.add_argument("scenario", nargs="?", default=None,
                   help="scenario TOML (default: the shipped hover, scenarios/hover.toml)")
    p.add_argument("--rotor", choices=("full", "rom"), default=None, help="main-rotor model (default: full)")
    p.add_argument("--out", default=None, help="output directory (default: runs/<scenario name>)")
    p.add_argument("--dt", type=float, default=None, help="frame length [s] (default: the scenario's, 0.005)")
    p.add_argument("--duration-s", type=float, default=None, help="fly only this long [s]")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args) -> int:
    from sim.loop import FlightDiverged, fly
    from sim.scenario import load_scenario, scenarios_dir

    path = Path(args.scenario) if args.scenario else scenarios_dir() / "hover.toml"
    sc = load_scenario(path)
    out = Path(args.out) if args.out else Path("runs") / sc.name
    try:
        res = fly(sc, rotor=args.rotor, out_dir=out, dt=args.dt, duration=args.duration_s,
                  progress=not args.no_progress and sys.stderr.isatty())
        code = 0
    except FlightDiverged as e:
        res = e.result
        print(f"helisim fly: {e}", file=sys.stderr)
        code = 1
    s = res.summary
    if args.json:
        print(json.dumps({k: v for k, v in s.items()}, indent=2, default=str))
    else:
        end = s["end_state"]
        print(f"flew {sc.name} ({s['rotor']} rotor): {s['duration_s']:.2f} s in {s['frames']} frames, "
              f"wall {s['wall_time_s']:.2f} s, real-time factor {s['real_time_factor']:.2f}, status {s['status']}")
        print(f"  end: alt {end['alt']:.1f} m, airspeed {end['airspeed'] / 0.514444:.1f} kn, "
              f"hub thrust {-end['hub_Z']:.0f} N, power {end['power'] / 1e3:.1f} kW")
        print(f"  written: {', '.join(str(p) for p in res.paths.values())}")
    return code
