"""Report section: the side-by-side twin-rotor UAV (``sim/config/side_by_side.toml``): its trim curves and
the poles of its 38-state linear model in hover beside those published by Mazzeo et al. (2024)."""

from __future__ import annotations

import math

from tools.report import section

SOURCE = ("F. Mazzeo, M. D. Pavel, D. Fattizzo, E. L. de Angelis, F. Giulietti, \"Numerical Modeling, Trim, "
          "and Linearization of a Side-by-Side Helicopter in Hovering Conditions\", Aerospace 11(11), 927, "
          "2024, https://doi.org/10.3390/aerospace11110927")

PUBLISHED_ROTOR_POLES = (
    # (published name, our mode names it compares with, |lambda| [rad/s], damping ratio (1 for a real
    # pole)): the table of main-rotor poles in hover of Mazzeo et al. 2024 (Appendix B)
    ("uniform inflow (w coupling)", ("inflow, uniform",), 55.7, 1.0),
    ("uniform inflow (p coupling)", ("inflow, uniform",), 57.6, 1.0),
    ("collective flap", ("collective flap",), 267.0, 0.12),
    ("regressive flap", ("regressive flap",), 37.0, 0.9),
    ("advancing flap", ("advancing flap",), 519.0, 0.07),
    ("collective lead-lag", ("collective lag",), 647.0, 0.34),
    ("regressive lead-lag", ("regressive lag", "cyclic lag"), 420.0, 0.53),
    ("advancing lead-lag", ("advancing lag", "cyclic lag"), 887.0, 0.25),
)

_LIN = "docs/results/side_by_side_linearize_hover.json"
_SWEEP = "docs/results/side_by_side_trim_sweep.json"
_DB = "rotor_db/data/side_by_side_default.npz"
_VAL = f"{_DB}.validation.json"


def _met(passed) -> str:
    return "yes" if passed else ("not computed" if passed is None else "**no**")


def _database(r) -> str:
    """The UAV database's validation (``helisim validate-db --aircraft side_by_side``): its envelope, the
    acceptance criteria with the Bo-105's thresholds, its trims against the full model's."""
    db, acc, summ = r.get("val", "database"), r.get("val", "acceptance"), r.get("val", "acceptance_summary")
    r.headline("side-by-side UAV database: acceptance criteria met",
               f"{summ['passed']} of {summ['passed'] + summ['failed']} computed")
    env = db["envelope"]
    text = (f"**Its rotor database** `{db['build_config']}` ({db['n_states']} states, one database for both "
            f"rotors, mirrored for the clockwise one): envelope mu {r.num(env['mu'][0], 'g')} to "
            f"{r.num(env['mu'][1], 'g')}, mu_z {r.num(env['mu_z'][0], 'g')} to {r.num(env['mu_z'][1], 'g')}, "
            "identified with the Bo-105's settings (one pole set per input, 24 lines per input; "
            "`rotor_db/data/side_by_side_ci.toml` is a coarse box for quick checks that builds in a "
            "minute). Acceptance criteria with the Bo-105's "
            f"thresholds ({summ['passed']} met, {summ['failed']} not met, "
            f"{summ.get('not_computed', 0)} not computed: the lateral-cyclic and descent flights are the "
            "Bo-105's):")
    rows = [(a["criterion"], a["threshold"], r.num(a["value"], ".4g"), _met(a["pass"])) for a in acc]
    table = r.table(["criterion", "threshold", "value", "met"], rows, align="llrr")
    rows = []
    for key, alt in (("trim", "0 m"), ("trim_altitude", "2000 m")):
        for p in r.get("val", f"{key}.per_speed", []):
            rows.append((alt, r.num(p["speed_kn"], "g"), r.num(p.get("max_abs_diff_deg"), ".3f")))
    trims = ("**Trim with the ROM against the full rotors** (largest difference of the six blade pitches and "
             "the attitudes):\n\n" + r.table(["altitude", "speed [kn]", "largest difference [deg]"], rows))
    return "\n\n".join([text, table, trims])


def _published_eigenvalue(f_pub, z_pub):
    """The published pole as an eigenvalue, its upper half-plane root: -zeta w + i w sqrt(1 - zeta^2)."""
    return complex(-z_pub * f_pub, f_pub * math.sqrt(max(0.0, 1.0 - z_pub * z_pub)))


def _rotor_rows(r, modes):
    """Each published pole beside the closest of ours among the modes of its kind (by the distance of the
    eigenvalues in the complex plane); within 20 %: that distance at most 0.2 |lambda published|."""
    rows, within = [], 0
    for pub, ours, f_pub, z_pub in PUBLISHED_ROTOR_POLES:
        lp = _published_eigenvalue(f_pub, z_pub)
        cand = [m for m in modes if m.get("rotor") is not None and m["name"] in ours]

        def dist(m, lp=lp):
            return abs(complex(m["eigenvalue"][0], abs(m["eigenvalue"][1])) - lp) / abs(lp)

        best = min(cand, key=dist, default=None)
        if best is None:
            rows.append((pub, r.num(f_pub, ".1f"), r.num(z_pub, ".2f"), "-", "-", "-", "-", "-"))
            continue
        d = dist(best)
        within += d <= 0.2
        rows.append((pub, r.num(f_pub, ".1f"), r.num(z_pub, ".2f"), f"{best['name']} ({best['rotor']})",
                     r.num(best["frequency_rad_s"], ".1f"), r.num(best["damping_ratio"], ".3f"),
                     r.num(best["frequency_rad_s"] / f_pub, ".2f"), r.num(d, ".2f")))
    return rows, within


def _analytic(thrust_n: float) -> dict:
    """Closed-form roots of the UAV's rotor in hover from its configuration (Appendix A): the rigid
    articulated blade's lag root (nu^2 = e S / I about the lag hinge, damper c / I; Johnson, Rotorcraft
    Aeromechanics, ch. 17) and the Pitt-Peters uniform inflow root, linearised in hover,
    -(4 lambda0 + a sigma / 4) Omega / M with M = 8 / (3 pi), and without the blade-element thrust
    feedback -4 lambda0 Omega / M (Peters and HaQuang, J. AHS 33(4), 1988) [rad/s]."""
    import numpy as np

    from sim.config.aircraft import load_aircraft

    cfg = load_aircraft("side_by_side")
    mr, hg = cfg.main_rotor, cfg.hinges
    om, R = mr.omega, mr.radius
    r = np.linspace(hg.lag_hinge_offset, R, 20001)
    m = np.interp(r / R, cfg.blade.stations, cfg.blade.mass_per_length)
    inertia = float(np.trapezoid(m * (r - hg.lag_hinge_offset) ** 2, r))
    static = float(np.trapezoid(m * (r - hg.lag_hinge_offset), r))
    nu2 = hg.lag_hinge_offset * static / inertia + hg.lag_spring / (inertia * om**2)
    c = hg.lag_damper / inertia
    roots = np.roots([1.0, c, nu2 * om**2])
    ct = thrust_n / (1.225 * math.pi * R**2 * (om * R) ** 2)
    lam0 = math.sqrt(ct / 2.0)
    M = 8.0 / (3.0 * math.pi)
    return {"nu_lag": math.sqrt(nu2), "c_over_i": c, "lag_roots": sorted(float(x.real) for x in roots),
            "inflow": (4.0 * lam0 + mr.lift_slope * mr.solidity / 4.0) * om / M,
            "inflow_no_feedback": 4.0 * lam0 * om / M, "omega": om}


def _discussion(r, trim, modes) -> str:
    a = _analytic(trim["left_thrust_N"])
    ours = [abs(m["eigenvalue"][0]) for m in modes if m["name"] == "inflow, uniform"]
    lp = _published_eigenvalue(647.0, 0.34)
    nu_pub = abs(lp) / a["omega"]
    return (
        "**The differences.** Flap: the collective and advancing flap poles are within a few per cent of the "
        "published ones; the regressive flap has the published frequency and about half its damping ratio. "
        f"Lag: Appendix A's blade (no lag spring, the lag hinge at {r.num(0.075, 'g')} m, a "
        f"{r.num(5.0, 'g')} N m s/rad damper) has a rigid lag frequency of {r.num(a['nu_lag'], '.2f')}/rev "
        f"and a damper term c / I of {r.num(a['c_over_i'], '.0f')} 1/s, far above twice the frequency: the "
        f"lag is overdamped, two real rotating roots ({r.num(a['lag_roots'][0], '.0f')} and "
        f"{r.num(a['lag_roots'][1], '.1f')} 1/s for the rigid blade in vacuum; the collective lag pair of "
        "the table) seen at ±Ω in the non-rotating frame (the cyclic lag pairs). The published lead-lag "
        f"poles are one complex rotating root, {r.num(lp.real, '.0f')} ± {r.num(lp.imag, '.0f')}i 1/s "
        "(collective 647 rad/s at 0.34, regressive and advancing at ∓Ω from it, 420 and 887 rad/s), a lag "
        f"frequency of {r.num(nu_pub, '.1f')}/rev that needs a lag stiffness Appendix A does not list; the "
        "model keeps Appendix A. Inflow: the uniform inflow root of the linearised Pitt-Peters equations in "
        f"hover with the blade-element thrust feedback is {r.num(-a['inflow'], '.0f')} 1/s at this trim "
        f"(ours {r.num(-max(ours), '.0f')} to {r.num(-min(ours), '.0f')} 1/s), without that feedback "
        f"{r.num(-a['inflow_no_feedback'], '.0f')} 1/s; "
        "the published -55.7 and -57.6 1/s are nearer the latter. The paper names its inflow model (Peters "
        "et al.) without its equations, so that cause is not settled.")


def _draw_trim_curves(data):
    from sim.trim.aircraft import trim_curves_multi_figure

    return trim_curves_multi_figure(data["points"], data["rotors"], title=data["title"])


@section("side-by-side", "The side-by-side twin-rotor UAV", order=45, inputs={
    "lin": (_LIN, "helisim linearize --aircraft side_by_side --speed-kn 0 --rotor full --rotor-states "
                  f"--json --out {_LIN}"),
    "sweep": (_SWEEP, "helisim trim-sweep --aircraft side_by_side --rotor full --speeds-kn 0:50:5 --json "
                      f"--out {_SWEEP}"),
    "val": (_VAL, "helisim validate-db --aircraft side_by_side"),
})
def _side_by_side(r) -> str:
    from sim.trim.aircraft import trim_curves_multi_figure

    lin, pts = r.json("lin"), r.json("sweep")
    full = r.get("lin", "full")
    trim = r.get("lin", "trim")
    n_states = len(full["states"])
    rows, within = _rotor_rows(r, full["modes"])
    r.headline(f"side-by-side UAV, hover ({n_states} states): rotor poles within 20 % of the published",
               f"{within} of {len(PUBLISHED_ROTOR_POLES)}")
    intro = (f"The twin-rotor UAV of {SOURCE} (Appendix A), both rotors the full aeroelastic model "
             f"(articulated rigid blades, the left rotor clockwise). Hover trim: collective "
             f"{r.num(trim['left_theta0_deg'], '.2f')} deg on each rotor, thrust "
             f"{r.num(trim['left_thrust_N'], '.1f')} N each, power {r.num(trim['power_kw'], '.2f')} kW.")
    rotor = ("**Rotor poles in hover**: the linear model keeps each rotor's flap and lag in multi-blade "
             f"coordinates and its three inflow states ({n_states} states with the rigid body). Each "
             "published pole beside the closest of ours (the rotor it belongs to, or symmetric / "
             "antisymmetric for the pair); `cyclic lag` is a pair whose rotating lag roots are real (an "
             "overdamped lag damper).\n\n"
             + r.table(["published pole", "|λ| [rad/s]", "damping", "ours", "|λ| [rad/s]", "damping",
                        "|λ| ours / published", "|λ ours − λ published| / |λ published|"], rows))
    rigid = [(m["name"], r.num(m["eigenvalue"][0], ".3f"), r.num(abs(m["eigenvalue"][1]), ".3f"),
              r.num(m["damping_ratio"], ".3f")) for m in lin["modes"]]
    body = ("**Rigid-body poles in hover** (the reduced model, the rotor states residualised):\n\n"
            + r.table(["mode", "real [1/s]", "imag [rad/s]", "damping"], rigid))
    if not isinstance(pts, list) or not pts:
        raise ValueError(f"{r.path('sweep')}: expected the list of trims of `helisim trim-sweep --json`")
    names = sorted({k[: -len("_theta0_deg")] for d in pts for k in d if k.endswith("_theta0_deg")})
    keys = sorted({k for d in pts for k in d if isinstance(d[k], (int, float, bool))} | {"rotor"})
    ok = [d for d in pts if d.get("converged")]
    fig = r.figure("trim-curves", _draw_trim_curves,
                   {"points": [{k: d.get(k) for k in keys} for d in pts], "rotors": names,
                    "title": f"side-by-side UAV trim curves ({pts[0].get('rotor', '')} rotor)"},
                   f"Trim curves of the side-by-side UAV, level flight ({len(ok)} of {len(pts)} speeds "
                   "trimmed)",
                   code=(trim_curves_multi_figure,))
    return "\n\n".join([intro, rotor, _discussion(r, trim, full["modes"]), body, fig, _database(r)])
