"""``helisim linearize``: linear model, modes and participation about trim.

Prints the reduced (Padfield 8-state) model's eigenvalues with damping, frequency and mode names, the
convergence check (relative change of the eigenvalues when the perturbations are halved) and, with
``--json``, the matrices (keys ``states``, ``inputs``, ``A``, ``B``, ``D`` (the feedthrough of the ROM's
pitch-rate loads, zero otherwise; outputs are the states), ``eigenvalues`` as [re, im] pairs, ``modes``;
``reduced`` and ``full`` for both models). ``--mat`` writes a MATLAB file (atomic);
``--plot-poles`` a pole map (PNG); ``--out FILE.json`` saves the JSON.
"""

from __future__ import annotations

from sim.commands.common import add_rotor_argument


def add_arguments(p):
    from sim.commands.common import add_json_arguments

    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--speed-kn", type=float, help="airspeed [kn]")
    g.add_argument("--speeds-kn", default=None,
                   help="several speeds (START:STOP:STEP or A,B,C) [kn], warm-started: a JSON list and one "
                        "pole map over speed")
    p.add_argument("--climb-fpm", type=float, default=0.0, help="rate of climb [ft/min]")
    p.add_argument("--altitude-m", type=float, default=0.0, help="ISA altitude [m]")
    add_rotor_argument(p, "main-rotor model: full (quasi-static: rotor states residualised) or rom (the full "
                          "linear model with the ROM's rotor states)")
    p.add_argument("--config", default=None, help="aircraft TOML (default: the shipped Bo-105)")
    p.add_argument("--no-check", action="store_true", help="skip the half-step convergence check")
    add_json_arguments(p, "the linear model(s)")
    p.add_argument("--mat", default=None, metavar="FILE.mat", help="write the matrices to a MATLAB .mat file")
    p.add_argument("--plot-poles", default=None, metavar="FILE.png",
                   help="pole map of the reduced model (PNG)")


def run(args) -> int:
    from sim.commands.common import check_out, emit_json, rotor_of
    from sim.config.aircraft import load_aircraft
    from sim.linearize import linearize_vehicle
    from sim.trim import FlightCondition

    if args.mat is not None and not str(args.mat).lower().endswith(".mat"):
        raise ValueError(f"--mat {args.mat!r}: expected a FILE.mat")
    if args.plot_poles is not None and not str(args.plot_poles).lower().endswith(".png"):
        raise ValueError(f"--plot-poles {args.plot_poles!r}: expected a FILE.png")
    check_out(args)
    cfg = load_aircraft(args.config)
    rotor = rotor_of(args, cfg)
    if args.speeds_kn is not None:
        return _sweep(args, cfg, rotor)
    cond = FlightCondition.from_user(speed_kn=args.speed_kn, climb_fpm=args.climb_fpm,
                                     altitude_m=args.altitude_m)
    lm = linearize_vehicle(cfg, rotor, cond, rotor_states=(args.rotor == "rom"), check=not args.no_check)
    if args.mat:
        lm.save_mat(args.mat)
    d = dict(lm.as_dict(), rotor=args.rotor)
    if args.plot_poles:
        from sim.plots import pole_map_figure, save_png

        save_png(pole_map_figure([d]), args.plot_poles)
    emit_json(args, d)
    if not args.json:
        _print_model(cfg, lm, args)
    return 0


def _sweep(args, cfg, rotor) -> int:
    from sim.commands.common import emit_json
    from sim.linearize import linearize_at
    from sim.sweep import parse_speeds, trim_unknowns
    from sim.trim import FlightCondition, trim_vehicle

    if args.mat:
        raise ValueError("--mat writes one model: use it with --speed-kn")
    models, x0 = [], None
    for v in parse_speeds(args.speeds_kn):
        cond = FlightCondition.from_user(speed_kn=v, climb_fpm=args.climb_fpm, altitude_m=args.altitude_m)
        tr = trim_vehicle(cfg, rotor, cond, x0=x0)
        x0 = trim_unknowns(tr)
        lm = linearize_at(cfg, rotor, tr, rotor_states=(args.rotor == "rom"), check=not args.no_check)
        models.append(lm)
        if not args.json:
            _print_model(cfg, lm, args)
    docs = [dict(lm.as_dict(), rotor=args.rotor) for lm in models]
    if args.plot_poles:
        from sim.plots import pole_map_figure, save_png

        save_png(pole_map_figure(docs), args.plot_poles)
    emit_json(args, docs)
    return 0


def _print_model(cfg, lm, args) -> None:
    print(f"{cfg.name} linearized at {lm.speed_kn:g} kn ({args.rotor} rotor, {lm.method}; "
          f"full model {lm.full.nstates} states, reduced {lm.reduced.nstates})")
    print(f"  {'mode':24s} {'eigenvalue [1/s]':>24s} {'damping':>8s} {'wn [rad/s]':>10s}  dominant states")
    for m in lm.modes:
        dom = sorted(m.participation.items(), key=lambda kv: -kv[1])[:3]
        lam = m.eigenvalue
        ev = f"{lam.real:9.4f} {'+-' if lam.imag else '  '} {abs(lam.imag):8.4f}j"
        print(f"  {m.name:24s} {ev:>24s} {m.damping:8.3f} {m.frequency:10.4f}  "
              + ", ".join(f"{k} {v:.2f}" for k, v in dom))
    if lm.convergence:
        print(f"  convergence: max relative eigenvalue change with half the perturbations "
              f"{lm.convergence['max_relative_change']:.2e}")
