"""``helisim linearize``: linear model, modes and participation about trim.

Prints the reduced (Padfield 8-state) model's eigenvalues with damping, frequency and mode names, the
convergence check (relative change of the eigenvalues when the perturbations are halved) and, with
``--json``, the matrices (keys ``states``, ``inputs``, ``A``, ``B``, ``D`` (the feedthrough of the ROM's
pitch-rate loads, zero otherwise; outputs are the states), ``eigenvalues`` as [re, im] pairs, ``modes``;
``reduced`` and ``full`` for both models). ``--mat`` writes a MATLAB file (atomic);
``--plot-poles`` a pole map (PNG); ``--out FILE.json`` saves the JSON.
"""

from __future__ import annotations

from sim.commands.common import add_aircraft_argument, add_rotor_argument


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
    p.add_argument("--rotor-states", action="store_true",
                   help="keep every main rotor's own states in the full model: the ROM's identified states, "
                        "or for the full rotor its flap, lag (and torsion) modes in multi-blade coordinates "
                        "and its inflow (sim.rotor.mbc)")
    add_aircraft_argument(p)
    p.add_argument("--no-check", action="store_true", help="skip the half-step convergence check")
    add_json_arguments(p, "the linear model(s)")
    p.add_argument("--mat", default=None, metavar="FILE.mat", help="write the matrices to a MATLAB .mat file")
    p.add_argument("--plot-poles", default=None, metavar="FILE.png",
                   help="pole map of the reduced model (PNG)")


def run(args) -> int:
    from sim.commands.common import check_out, emit_json
    from sim.config.aircraft import load_aircraft
    from sim.linearize import linearize_vehicle
    from sim.trim import FlightCondition

    if args.mat is not None and not str(args.mat).lower().endswith(".mat"):
        raise ValueError(f"--mat {args.mat!r}: expected a FILE.mat")
    if args.plot_poles is not None and not str(args.plot_poles).lower().endswith(".png"):
        raise ValueError(f"--plot-poles {args.plot_poles!r}: expected a FILE.png")
    check_out(args)
    cfg = load_aircraft(args.config)
    try:
        rotor = _rotors(cfg, args)
    except ImportError as e:
        raise ValueError(f"--rotor {args.rotor}: the rotor model is not available ({e})") from None
    if args.speeds_kn is not None:
        return _sweep(args, cfg, rotor)
    cond = FlightCondition.from_user(speed_kn=args.speed_kn, climb_fpm=args.climb_fpm,
                                     altitude_m=args.altitude_m)
    if cfg.n_rotors > 1:
        from sim.linearize_multi import linearize_multi
        from sim.trim import trim_vehicle

        lm = linearize_multi(cfg, rotor, trim_vehicle(cfg, rotor, cond), rotor_states=_states(args),
                             check=not args.no_check)
    else:
        lm = linearize_vehicle(cfg, rotor, cond, rotor_states=_states(args), check=not args.no_check)
    if args.mat:
        lm.save_mat(args.mat)
    d = dict(lm.as_dict(), rotor=args.rotor)
    if args.plot_poles:
        from sim.plots import pole_map_figure, save_png

        save_png(pole_map_figure([d]), args.plot_poles)
    d["aircraft"] = cfg.name
    emit_json(args, d)
    if not args.json:
        _print_model(cfg, lm, args)
    return 0


def _states(args) -> bool:
    """Whether the rotors' own states are kept: always with the ROM, with ``--rotor-states`` for the full
    rotor."""
    return args.rotor == "rom" or bool(args.rotor_states)


def _rotors(cfg, args):
    """The main-rotor model of a single-rotor aircraft, or the ``sim.vehicle.Vehicle`` of one with several;
    the full rotor wrapped with its multi-blade linear model when its states are kept."""
    from sim.rotor.mbc import MultiBladeRotor
    from sim.vehicle import Vehicle, make_rotors

    rotors = make_rotors(cfg, args.rotor)
    if args.rotor == "full" and args.rotor_states:
        rotors = [MultiBladeRotor(r, prefix=f"{e.name}_" if cfg.n_rotors > 1 else "")
                  for r, e in zip(rotors, cfg.rotors, strict=True)]
    return rotors[0] if cfg.n_rotors == 1 else Vehicle(cfg, rotors)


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
        if cfg.n_rotors > 1:
            from sim.linearize_multi import linearize_multi

            lm = linearize_multi(cfg, rotor, tr, rotor_states=_states(args), check=not args.no_check)
        else:
            lm = linearize_at(cfg, rotor, tr, rotor_states=_states(args), check=not args.no_check)
        models.append(lm)
        if not args.json:
            _print_model(cfg, lm, args)
    docs = [dict(lm.as_dict(), rotor=args.rotor, aircraft=cfg.name) for lm in models]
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
    rotor_modes = [m for m in lm.full_modes if m.rotor is not None]
    if rotor_modes:
        print(f"  rotor modes of the full model ({lm.full.nstates} states):")
        for m in rotor_modes:
            lam = m.eigenvalue
            ev = f"{lam.real:9.2f} {'+-' if lam.imag else '  '} {abs(lam.imag):8.2f}j"
            print(f"  {m.name + ' (' + m.rotor + ')':38s} {ev:>22s} {m.damping:8.3f} {m.frequency:10.2f}")
    if lm.convergence:
        print(f"  convergence: max relative eigenvalue change with half the perturbations "
              f"{lm.convergence['max_relative_change']:.2e}")
