"""Report sections: the shipped rotor database, its identification (``helisim build-db``) and its
validation against the full aeroelastic model (``helisim validate-db``)."""

from __future__ import annotations

from tools.report import section

_DB = "rotor_db/data/bo105_default"
_BUILD = (f"{_DB}.report.json", f"helisim build-db {_DB}.toml --workers 2")
_VALIDATION = (f"{_DB}.npz.validation.json", f"helisim validate-db {_DB}.npz")
_LOADS = ("X", "Y", "Z", "L", "M", "N")


def _draw_condition_cost(data):
    import numpy as np
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5))
    ax = fig.subplots()
    J = np.asarray(data["J"], dtype=float)
    norm = LogNorm(vmin=max(J.min(), 0.1), vmax=max(J.max(), 1.0))
    sc = ax.scatter(data["mu"], data["mu_z"], c=J, s=160, cmap="viridis", norm=norm)
    fig.colorbar(sc, ax=ax, label="J_ave over the significant pairs")
    ax.set_xlabel("advance ratio mu")
    ax.set_ylabel("axial velocity ratio mu_z (down through the disc)")
    ax.set_title("identification cost per flight condition (training)")
    ax.grid(True, alpha=0.4)
    fig.tight_layout()
    return fig


@section("rotor-database", "Rotor database: identification", order=50, inputs={"build": _BUILD})
def _identification(r) -> str:
    jobs = r.get("build", "jobs")
    js = r.get("build", "J_significant")
    lin = r.get("build", "linearity")
    poles = r.get("build", "poles")
    per = r.get("build", "per_condition")
    dens = r.get("build", "density_correction", None)
    freqs = r.get("build", "frequencies_rad_s")  # one list of lines per input
    lines = [w for per_input in freqs for w in per_input]
    excluded = r.get("build", "excluded", None) or []
    rows = [
        ("flight conditions identified",
         f"{jobs['total'] - jobs['failed'] - len(excluded)} of {jobs['total']}"),
        ("excited frequency lines per input, range [rad/s]",
         f"{len(freqs[0])}, {r.num(min(lines), 'g')} to {r.num(max(lines), 'g')}"),
        ("CIFER cost over the significant pairs: J_ave / J_max",
         f"{r.num(js['J_ave'], '.3g')} / {r.num(js['J_max'], '.4g')} ({js['n_pairs']} pairs)"),
        ("two-amplitude linearity: largest deviation", r.num(lin["two_amplitude_max"], ".3g")),
        ("coherence of the excited lines: lowest", r.num(lin["coherence_min"], ".6f")),
        (f"poles on a {poles['grid'][0]} x {poles['grid'][1]} grid: largest real part [1/s], unstable",
         f"{r.num(poles['max_real'], '.4g')}, {poles['n_unstable']}"),
    ]
    for e in excluded:
        rows.append((f"left out of the fit: mu {r.num(e['mu'], 'g')}, mu_z {r.num(e['mu_z'], 'g')}",
                     f"not a linear response (two amplitudes differ by > 5 % on "
                     f"{r.num(100 * e['linearity_frac_above_5pct'], '.0f')} % of the pairs)"))
    if dens:
        rows.append(("density correction: conditions (density ratio)",
                     f"{dens['conditions'] - len(dens.get('failed', []))} ({r.num(dens['ratio'], 'g')})"))
    fig = r.figure("condition-cost", _draw_condition_cost,
                   {"mu": [c["mu"] for c in per], "mu_z": [c["mu_z"] for c in per],
                    "J": [c["J_ave_significant"] for c in per]},
                   "Training cost J_ave of each identified flight condition over the (mu, mu_z) box")
    return ("The database is identified from harmonic responses of the full aeroelastic rotor at each flight "
            "condition of the build plan, then one global b-spline fit over all of them.\n\n"
            + r.table(["quantity", "value"], rows) + "\n\n" + fig)


def _draw_trim(data):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 6.5))
    axs = fig.subplots(2, 3, sharex=True)
    for ax, (key, label) in zip(axs.flat, data["channels"], strict=False):
        for model, style in (("full", "o-"), ("rom", "x--")):
            pts = [(p["speed_kn"], p[model][key]) for p in data["per_speed"] if p.get(model)]
            ax.plot([v for v, _ in pts], [y for _, y in pts], style, label=f"{model} rotor")
        ax.set_title(label)
        ax.grid(True, alpha=0.4)
    for ax in axs[1]:
        ax.set_xlabel("airspeed [kn]")
    axs[0, 0].legend()
    fig.suptitle("trim with the ROM and with the full rotor [deg], ISA sea level")
    fig.tight_layout()
    return fig


def _met(passed) -> str:
    return "yes" if passed else ("not computed" if passed is None else "**no**")


_TRIM_CHANNELS = (("theta0", "θ0"), ("theta1s", "θ1s"), ("theta1c", "θ1c"), ("theta0_tail", "tail θ0"),
                  ("pitch", "pitch"), ("roll", "roll"))


@section("rotor-database-validation", "Rotor database: validation against the full model", order=60,
         inputs={"val": _VALIDATION})
def _validation(r) -> str:
    acc = r.get("val", "acceptance")
    summ = r.get("val", "acceptance_summary")
    db = r.get("val", "database")
    r.headline("rotor database: acceptance criteria met",
               f"{summ['passed']} of {summ['passed'] + summ['failed'] + summ.get('not_computed', 0)}")
    r.headline("rotor database: held-out transfer functions, cost J_ave",
               r.num(r.get("val", "heldout.J_ave"), ".3g"))
    r.headline("trim with the ROM against the full rotor: largest difference",
               r.num(r.get("val", "trim_rom_vs_full_max_deg"), ".3f", " deg"))
    out = [f"Database `{db['build_config']}` ({db['aircraft']}, {db['n_states']} states, envelope mu "
           f"{r.num(db['envelope']['mu'][0], 'g')} to {r.num(db['envelope']['mu'][1], 'g')}, mu_z "
           f"{r.num(db['envelope']['mu_z'][0], 'g')} to {r.num(db['envelope']['mu_z'][1], 'g')}; full-model "
           f"version `{db['model_version']}`, content SHA-256 `{db['content_sha256'][:16]}`).",
           "**Acceptance criteria** "
           f"({summ['passed']} met, {summ['failed']} not met, {summ.get('not_computed', 0)} not computed)",
           r.table(["criterion", "threshold", "value", "met"],
                   [(a["criterion"], a["threshold"], r.num(a["value"], ".4g"), _met(a["pass"])) for a in acc],
                   align="llrr")]
    tf_rows = []
    for part, label in (("training", "training conditions"), ("heldout", "held-out conditions")):
        d = r.get("val", part)
        w = d.get("worst") or {}
        tf_rows.append((label, d["n_conditions"], r.num(d["J_ave"], ".3g"), r.num(d["J_max"], ".4g"),
                        r.num(d["rel_err"], ".3g"), f"{w.get('output', '')}/{w.get('input', '')} at "
                        f"{w.get('condition', '')}"))
    out += ["**Transfer functions against the full model** (CIFER cost J over the significant pairs)",
            r.table(["conditions", "n", "J_ave", "J_max", "relative error", "worst pair"], tf_rows,
                    align="lrrrrl")]
    td_rows = []
    for name, d in r.get("val", "time_domain").items():
        if "nrmse" not in d:
            continue
        td_rows.append((f"{d.get('scenario', name)} ({r.num(d.get('duration_s'), 'g')} s)",
                        *(r.num(d["nrmse"][k], ".3f") for k in _LOADS)))
    if td_rows:
        out += ["**Flights: hub loads of the ROM against the full rotor on the same hub motion** (NRMSE of "
                "the low-passed loads)", r.table(["flight", *_LOADS], td_rows)]
    trim_rows = []
    for key, alt in (("trim", "0 m"), ("trim_altitude", "2000 m")):
        for p in r.get("val", f"{key}.per_speed", []):
            trim_rows.append((alt, r.num(p["speed_kn"], "g"), r.num(p.get("max_abs_diff_deg"), ".3f"),
                              "yes" if p.get("in_envelope") else ("no" if p.get("in_envelope") is False
                                                                  else "not trimmed")))
    out += ["**Trim with the ROM against the full rotor** (largest difference of the controls and attitudes)",
            r.table(["altitude", "speed [kn]", "largest difference [deg]", "in the envelope"], trim_rows)]
    man = r.get("val", "manoeuvre", None)
    if man:
        out += [f"**Manoeuvre `{man['scenario']}`** ({r.num(man['duration_s'], 'g')} s, flown with both "
                "rotors): RMS / largest difference",
                r.table(["quantity", "RMS", "largest"],
                        [(k, r.num(v, ".3g"), r.num(man["max_abs_diff"].get(k), ".3g"))
                         for k, v in man["rms_diff"].items()])]
    def pick(p, model):
        return {k: p[model][k] for k, _ in _TRIM_CHANNELS} if p.get(model) else None

    per_speed = [{"speed_kn": p["speed_kn"], "full": pick(p, "full"), "rom": pick(p, "rom")}
                 for p in r.get("val", "trim.per_speed")]
    out.append(r.figure("trim", _draw_trim, {"channels": _TRIM_CHANNELS, "per_speed": per_speed},
                        "Trim with the ROM and with the full rotor against airspeed, ISA sea level"))
    return "\n\n".join(out)
