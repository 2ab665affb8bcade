"""``helisim trim-sweep``: trim curves against speed (controls, attitudes, power).

The trims are warm-started along the sweep: each trim starts from the solution at the previous speed
(unknowns and the rotor's periodic state), which is what makes a 15-point sweep with the full rotor
affordable. A speed that does not trim is reported (``converged: false`` with the error) and the sweep
goes on from the last good solution.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from sim.commands import add_aircraft_argument

__all__ = ["parse_speeds", "trim_unknowns", "trim_sweep", "plot_trim_curves", "add_arguments", "run"]

COLUMNS = ("speed_kn", "theta0_deg", "theta1s_deg", "theta1c_deg", "theta0_tail_deg", "pitch_deg", "roll_deg",
           "power_kw", "residual", "converged")


def parse_speeds(text: str) -> list[float]:
    """``"0:140:10"`` (start:stop:step, stop included) or ``"0,40,80"`` -> speeds [kn]."""
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3:
                raise ValueError
            a, b, s = parts
            if s <= 0 or b < a:
                raise ValueError
            n = int(math.floor((b - a) / s + 1e-9))
            out = [a + i * s for i in range(n + 1)]
        else:
            out = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise ValueError(f"--speeds-kn {text!r}: expected START:STOP:STEP (STEP > 0) "
                         "or a comma list") from None
    if not out or any(not math.isfinite(v) or v < 0 for v in out):
        raise ValueError(f"--speeds-kn {text!r}: speeds must be finite and >= 0 kn")
    return out


def trim_unknowns(trim) -> np.ndarray:
    """The unknown vector of :func:`sim.trim.trim_vehicle` (its ``x0``) of a solved trim."""
    from sim.core import state as S

    if getattr(trim, "inceptors", None) is not None:  # an aircraft with several main rotors
        from sim.vehicle_trim import multi_trim_unknowns

        return multi_trim_unknowns(trim)
    return np.array([*trim.controls[:4], trim.phi, trim.theta, trim.psi - trim.condition.heading,
                     trim.state[S.I_LAM_TR]], dtype=float)


def trim_sweep(cfg, rotor, speeds_kn, *, climb_fpm: float = 0.0, altitude_m: float = 0.0, on_point=None):
    """Trim at every speed [kn], warm-started from the previous solution. Returns a list of
    ``(VehicleTrim or None, user dict)``; ``on_point(d)`` is called after each speed (progress)."""
    from sim.trim import FlightCondition, TrimFailure, trim_vehicle

    out = []
    x0 = None
    rs = None
    for v in speeds_kn:
        cond = FlightCondition.from_user(speed_kn=v, climb_fpm=climb_fpm, altitude_m=altitude_m)
        if rs is not None and hasattr(rotor, "set_state"):
            rotor.set_state(rs)
        try:
            tr = trim_vehicle(cfg, rotor, cond, x0=x0)
            d = tr.as_user_dict()
            x0, rs = trim_unknowns(tr), tr.rotor_state
        except TrimFailure as e:
            tr = getattr(e, "result", None)
            d = tr.as_user_dict() if tr is not None else {"speed_kn": v, "converged": False}
            d["error"] = str(e)
            d["converged"] = False
            tr = None
        out.append((tr, d))
        if on_point is not None:
            on_point(d)
    return out


def plot_trim_curves(points: list[dict], path, title: str = "trim curves") -> None:
    """PNG of the controls, attitudes and power against speed (matplotlib Agg, atomic write)."""
    import io
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim.io.record import atomic_write_bytes

    ok = [d for d in points if d.get("converged")]
    v = [d["speed_kn"] for d in ok]
    fig, axs = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for key, lab in (("theta0_deg", "θ0 (r=0)"), ("theta0_tail_deg", "θ0 tail")):
        axs[0, 0].plot(v, [d[key] for d in ok], "o-", label=lab)
    axs[0, 0].set_ylabel("collective [deg]")
    for key, lab in (("theta1s_deg", "θ1s"), ("theta1c_deg", "θ1c")):
        axs[0, 1].plot(v, [d[key] for d in ok], "o-", label=lab)
    axs[0, 1].set_ylabel("cyclic [deg]")
    for key, lab in (("pitch_deg", "pitch θ"), ("roll_deg", "roll φ")):
        axs[1, 0].plot(v, [d[key] for d in ok], "o-", label=lab)
    axs[1, 0].set_ylabel("attitude [deg]")
    axs[1, 1].plot(v, [d["power_kw"] for d in ok], "o-", label="total")
    axs[1, 1].plot(v, [d.get("power_tail_kw", float("nan")) for d in ok], "s--", label="tail rotor")
    axs[1, 1].set_ylabel("power [kW]")
    for ax in axs.flat:
        ax.grid(True, alpha=0.4)
        ax.legend()
    for ax in axs[1]:
        ax.set_xlabel("airspeed [kn]")
    fig.suptitle(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())


def add_arguments(p):
    p.add_argument("--speeds-kn", default="0:140:10",
                   help="START:STOP:STEP (stop included) or a list A,B,C [kn]")
    p.add_argument("--climb-fpm", type=float, default=0.0, help="rate of climb [ft/min]")
    p.add_argument("--altitude-m", type=float, default=0.0, help="ISA altitude [m]")
    p.add_argument("--rotor", choices=("full", "rom"), default="full", help="main-rotor model")
    add_aircraft_argument(p)
    p.add_argument("--json", action="store_true", help="print machine-readable JSON (a list of trims)")
    p.add_argument("--plot", default=None, metavar="FILE.png", help="write the trim curves as a PNG")


def run(args) -> int:
    from sim.config.aircraft import load_aircraft
    from sim.loop import make_rotor

    speeds = parse_speeds(args.speeds_kn)
    if args.plot is not None and not str(args.plot).lower().endswith(".png"):
        raise ValueError(f"--plot {args.plot!r}: the trim curves are written as PNG (FILE.png)")
    cfg = load_aircraft(args.config)
    if cfg.n_rotors > 1:
        return _run_multi(args, cfg, speeds)
    try:
        rotor = make_rotor(args.rotor, cfg)
    except ImportError as e:
        raise ValueError(f"--rotor {args.rotor}: the rotor model is not available ({e})") from None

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
        plot_trim_curves(pts, args.plot, title=f"{cfg.name} trim curves ({args.rotor} rotor)")
    if args.json:
        print(json.dumps(pts, indent=2))
    bad = [d["speed_kn"] for d in pts if not d.get("converged")]
    if bad:
        print(f"error: no trim at {', '.join(f'{v:g}' for v in bad)} kn", file=sys.stderr)
        return 1
    return 0


def _run_multi(args, cfg, speeds) -> int:
    """The sweep of an aircraft with several main rotors (``sim.vehicle_trim.trim_sweep_multi``)."""
    from sim.config.aircraft import INCEPTORS
    from sim.vehicle import make_rotors
    from sim.vehicle_trim import trim_curves_multi_figure, trim_sweep_multi

    cols = ("speed_kn", *INCEPTORS, "pitch_deg", "roll_deg", "power_kw", "residual", "converged")

    def progress(d):
        if not args.json:
            print(_row(d, cols), flush=True)

    if not args.json:
        print(f"{cfg.name} trim sweep ({args.rotor} rotor), climb {args.climb_fpm:g} ft/min")
        print("  ".join(f"{c:>15s}" for c in cols))
    res = trim_sweep_multi(cfg, make_rotors(cfg, args.rotor), speeds, climb_fpm=args.climb_fpm,
                           altitude_m=args.altitude_m, on_point=progress)
    pts = [d for _, d in res]
    for d in pts:
        d.update(rotor=args.rotor, aircraft=cfg.name)
    if args.plot:
        import io
        from pathlib import Path

        from sim.io.record import atomic_write_bytes

        title = f"{cfg.name} trim curves ({args.rotor} rotor)"
        fig = trim_curves_multi_figure(pts, cfg.rotor_names, title=title)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        atomic_write_bytes(Path(args.plot), buf.getvalue())
    if args.json:
        print(json.dumps(pts, indent=2))
    bad = [d["speed_kn"] for d in pts if not d.get("converged")]
    if bad:
        print(f"error: no trim at {', '.join(f'{v:g}' for v in bad)} kn", file=sys.stderr)
        return 1
    return 0


def _row(d: dict, columns=COLUMNS) -> str:
    cells = []
    for c in columns:
        v = d.get(c, float("nan"))
        if c == "converged":
            cells.append(f"{str(bool(v)):>15s}")
        elif c == "residual":
            cells.append(f"{v:15.2e}")
        else:
            cells.append(f"{v:15.3f}")
    return "  ".join(cells)

