"""``helisim rotor-trim``: trim the isolated main rotor (full aeroelastic model) at a flight condition.

Condition: steady straight level flight at ``--speed-kn`` with the shaft pitched ``--shaft-angle-deg``
nose up from the vertical (positive = disc tilted AFT relative to the flight path; forward flight
normally needs a negative, forward shaft tilt), ISA sea level unless ``--rho``/``--sound-speed`` are
given, gravity on the blades included. Targets: hub thrust ``-Z = C_T rho pi R^2 (Omega R)^2`` and zero
hub roll and pitch moments (default) or zero first-harmonic flapping (``--target flapping``).
Prints theta0 (at r = 0), theta1s, theta1c [deg], the mean hub loads on the airframe in shaft axes, their
N_b/rev amplitudes, power and inflow. For an aircraft with several main rotors ``--main-rotor NAME`` picks
the rotor (default the first: its design and sense of rotation). ``--control-phase`` adds the hub-moment
derivatives with respect to the cyclic pitches at the trim and the control phase angle
(``sim.rotor.control_phase``).
"""

from __future__ import annotations

import math
import time

from sim.commands.common import add_aircraft_argument


def add_arguments(parser) -> None:
    from sim.commands.common import add_json_arguments

    parser.add_argument("--speed-kn", type=float, required=True, help="airspeed [kn]")
    parser.add_argument(
        "--shaft-angle-deg",
        type=float,
        default=0.0,
        help="shaft angle [deg], positive nose up = disc tilted aft (default 0)",
    )
    parser.add_argument(
        "--ct",
        type=float,
        required=True,
        help="thrust coefficient -Z / (rho pi R^2 (Omega R)^2) of the hub loads",
    )
    parser.add_argument(
        "--target",
        choices=("moments", "flapping"),
        default="moments",
        help="second and third targets: zero hub L, M (default) or zero beta1c, beta1s",
    )
    parser.add_argument("--climb-m-s", type=float, default=0.0, help="climb rate [m/s] (default 0)")
    parser.add_argument("--rho", type=float, default=1.225, help="air density [kg/m^3] (default ISA SL)")
    parser.add_argument("--sound-speed", type=float, default=340.294, help="speed of sound [m/s]")
    parser.add_argument("--dpsi-deg", type=float, default=None, help="azimuth step [deg] (default 5)")
    parser.add_argument("--aero", choices=("quasi-steady", "unsteady"), default="quasi-steady",
                        help="blade-element aerodynamics (default quasi-steady; unsteady: indicial lift lag)")
    parser.add_argument("--inflow", choices=("pitt-peters", "peters-he"), default="pitt-peters",
                        help="dynamic inflow model (default pitt-peters)")
    add_aircraft_argument(parser)
    parser.add_argument("--main-rotor", default=None, metavar="NAME",
                        help="which main rotor of the aircraft (default: the first)")
    parser.add_argument("--control-phase", action="store_true",
                        help="also the hub-moment derivatives of the cyclic and the control phase angle")
    add_json_arguments(parser, "the rotor trim")


def trim_summary(
    rotor, tr, hub, speed_kn: float, shaft_angle_deg: float, ct_target: float, wall: float
) -> dict:
    """The JSON document of ``helisim rotor-trim``."""
    from sim.rotor.contract import HUB_LOAD_NAMES

    m = rotor.model
    R, om = m.radius, tr.controls.omega
    qa = hub.rho * math.pi * R * R * (om * R) ** 2
    mean = tr.periodic.mean
    lam = tr.periodic.rev.lam.mean(axis=0)  # Peters-He: the Pitt-Peters-equivalent components
    c = tr.controls
    return {
        "condition": {
            "speed_kn": speed_kn,
            "shaft_angle_deg": shaft_angle_deg,
            "ct_target": ct_target,
            "rho_kg_m3": hub.rho,
            "omega_rad_s": om,
            "mu": math.hypot(hub.vel[0], hub.vel[1]) / (om * R),
            "mu_z": -hub.vel[2] / (om * R),
        },
        "controls_deg": {
            "theta0": math.degrees(c.theta0),
            "theta1s": math.degrees(c.theta1s),
            "theta1c": math.degrees(c.theta1c),
        },
        "hub_mean": {k: float(v) for k, v in zip(HUB_LOAD_NAMES, mean, strict=False)},
        "hub_nbrev_amplitude": {k: float(v) for k, v in zip(HUB_LOAD_NAMES, tr.periodic.nbrev, strict=False)},
        "units": {"forces": "N", "moments": "N m", "power": "W"},
        "thrust_N": float(-mean[2]),
        "ct": float(-mean[2] / qa),
        "power_W": float(rotor.sense * mean[5] * om),
        "torque_N_m": float(rotor.sense * mean[5]),
        "inflow": {"lambda0": float(lam[0]), "lambda_s": float(lam[1]), "lambda_c": float(lam[2])},
        "flapping_deg": {
            "beta0": math.degrees(tr.flapping[0]),
            "beta1c": math.degrees(tr.flapping[1]),
            "beta1s": math.degrees(tr.flapping[2]),
        },
        "tip_mean": {
            "flap_m": float(tr.periodic.rev.tip[:, 0, 0].mean()),
            "lag_m": float(tr.periodic.rev.tip[:, 0, 1].mean()),
            "twist_deg": math.degrees(float(tr.periodic.rev.tip[:, 0, 2].mean())),
        },
        "iterations": tr.iterations,
        "residual": [float(v) for v in tr.residual],
        "dpsi_deg": m.options.dpsi_deg,
        "aero_model": m.options.aero,
        "inflow_model": m.options.inflow,
        "wall_s": wall,
    }


def run(args) -> int:
    import sys

    from sim.conventions import kn_to_m_s
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor, RotorDivergence
    from sim.rotor.aeroelastic.trim import TrimError, trim_rotor
    from sim.rotor.contract import steady_hub_motion

    for name in ("speed_kn", "shaft_angle_deg", "ct", "climb_m_s", "rho", "sound_speed"):
        v = getattr(args, name)
        if not math.isfinite(v):
            raise ValueError(f"--{name.replace('_', '-')} must be finite, got {v}")
    if not 0.0 < args.ct < 0.03:
        raise ValueError(f"--ct must be in (0, 0.03), got {args.ct}")
    if args.speed_kn < 0:
        raise ValueError(f"--speed-kn must be >= 0, got {args.speed_kn}")
    from sim.commands.common import check_out, emit_json

    check_out(args)
    kw = {} if args.dpsi_deg is None else {"dpsi_deg": args.dpsi_deg}
    if args.aero != "quasi-steady":
        kw["aero"] = args.aero
    if args.inflow != "pitt-peters":
        kw["inflow"] = args.inflow
    t0 = time.perf_counter()
    from sim.config.aircraft import load_aircraft

    cfg = load_aircraft(args.config)
    names = cfg.rotor_names
    which = args.main_rotor if args.main_rotor is not None else names[0]
    if which not in names:
        raise ValueError(f"--main-rotor {which!r}: {cfg.path} has the main rotors {', '.join(names)}")
    i = names.index(which)
    rotor = AeroelasticRotor(cfg.for_rotor(i), sense=cfg.rotors[i].sense, **kw)
    hub = steady_hub_motion(
        kn_to_m_s(args.speed_kn),
        math.radians(args.shaft_angle_deg),
        rho=args.rho,
        a=args.sound_speed,
        climb=args.climb_m_s,
    )
    R, om = rotor.model.radius, rotor.model.omega
    thrust = args.ct * args.rho * math.pi * R * R * (om * R) ** 2
    try:
        tr = trim_rotor(rotor, hub, thrust, target=args.target)
    except (TrimError, RotorDivergence) as e:
        print(f"helisim rotor-trim: error: {e}", file=sys.stderr)
        return 2
    out = trim_summary(rotor, tr, hub, args.speed_kn, args.shaft_angle_deg, args.ct, time.perf_counter() - t0)
    out["main_rotor"] = which
    if args.control_phase:
        from sim.rotor.control_phase import control_phase

        rotor.set_state(tr.state)
        out["control_phase"] = control_phase(rotor, hub, tr.controls, tol=1e-9, per_tol=1e-6).as_dict()
    emit_json(args, out)
    if args.json:
        return 0
    c = out["controls_deg"]
    print(
        f"{rotor.config.name} isolated rotor ({which}) trim at {args.speed_kn:g} kn, "
        f"shaft angle {args.shaft_angle_deg:g} deg "
        f"(mu = {out['condition']['mu']:.4f}), C_T = {out['ct']:.5f} ({out['iterations']} Newton iterations)"
    )
    print(
        f"  controls: theta0 = {c['theta0']:.3f} deg (r = 0), theta1s = {c['theta1s']:.3f} deg, "
        f"theta1c = {c['theta1c']:.3f} deg"
    )
    print("  hub loads on the airframe (shaft axes)      mean      N_b/rev amplitude")
    for k in ("X", "Y", "Z"):
        print(f"    {k} [N]   {out['hub_mean'][k]:14.1f} {out['hub_nbrev_amplitude'][k]:14.1f}")
    for k in ("L", "M", "N"):
        print(f"    {k} [N m] {out['hub_mean'][k]:14.1f} {out['hub_nbrev_amplitude'][k]:14.1f}")
    print(f"  power = {out['power_W'] / 1e3:.1f} kW (torque {out['torque_N_m']:.0f} N m)")
    i = out["inflow"]
    print(
        f"  inflow: lambda0 = {i['lambda0']:.5f}, lambda_s = {i['lambda_s']:.5f}, "
        f"lambda_c = {i['lambda_c']:.5f}"
    )
    f = out["flapping_deg"]
    print(
        f"  flapping: beta0 = {f['beta0']:.3f} deg, beta1c = {f['beta1c']:.3f} deg, "
        f"beta1s = {f['beta1s']:.3f} deg"
    )
    if args.control_phase:
        cp = out["control_phase"]
        d = {k: cp[f"d{k}_N_m_per_rad"] for k in ("L_dtheta1s", "L_dtheta1c", "M_dtheta1s", "M_dtheta1c")}
        print("  hub moments per cyclic [N m/rad]: " + ", ".join(f"d{k.replace('_', '/')} {v:.1f}"
                                                              for k, v in d.items()))
        print(f"  control phase angle {cp['control_phase_deg']:.2f} deg: (theta1s, theta1c) = k (cos, sin) "
              f"of it pitches the hub by {cp['pitch_moment_N_m_per_rad']:.1f} N m/rad, no roll")
    return 0
