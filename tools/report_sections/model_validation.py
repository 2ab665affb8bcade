"""Report sections: the full aeroelastic model against published Bo-105 data (read with
``docs/model_validation.md``, which gives the method, the causes and the conclusions).

- ``bo105-rate-damping``: rate damping and off-axis coupling of the full model's quasi-static linearisation
  (``helisim linearize --rotor full``) in hover and at 80 kn, against Helisim and NASA CR-3144;
- ``bo105-rate-ablation``: the hub moment per body rate of each variant of the rotor
  (``python -m tools.rate_ablation``) and the analytic centre-spring rotor (``sim.rotor.centre_spring``)
  against its rigid-blade twin;
- ``bo105-power-budget``: the level-flight power budget against its textbook estimates
  (``python -m tools.power_budget``);
- ``bo105-hover-trim``: the hover trim of the same sweep against the Bo-105 flight test.

Off-axis angle: the angle by which the moment per unit rate is turned from pure damping, positive in the
sense of the gyroscopic moment, atan2(-Mp Iyy, -Lp Ixx) for the roll rate and atan2(Lq Ixx, -Mq Iyy) for
the pitch rate (the convention of ``tools.rate_ablation``).
"""

from __future__ import annotations

import math

from tools.report import section

HELISIM_HOVER = {"Lp": -14.19, "Mq": -3.75, "Lq": 0.37, "Mp": -0.097, "ixx": 1433.0, "iyy": 4973.0}
"""Helisim Bo-105 hover derivatives [1/s] and the inertias they go with [kg m^2] (Padfield, *Helicopter
Flight Dynamics*, 2nd ed., 2007, App. 4B)."""
CR3144_HOVER = {"Lp": -9.24, "Mq": -3.40, "ixx": 1803.0, "iyy": 4892.0}
"""Bo-105 hover derivatives [1/s] and inertias [kg m^2] of Heffley et al., *A Compilation and Analysis of
Helicopter Handling Qualities Data*, NASA CR-3144, 1979 (2096 kg)."""
FLIGHT_TEST_HOVER = {"theta0_deg": (14.3, 1.0), "theta0_tail_deg": (10.4, 1.5), "pitch_deg": (2.7, 1.0),
                     "roll_deg": (-2.8, 0.2), "power_kw": (390.0, None)}
"""Bo-105 hover check: value and tolerance (None: soft, the weight of the test was not recorded), 2200 kg,
ISA sea level (the development flight test and NASA CR-3144 agree)."""
_FLIGHT_TEST_LABELS = {"theta0_deg": "collective θ0 [deg]", "theta0_tail_deg": "tail θ0 [deg]",
                       "pitch_deg": "pitch [deg]", "roll_deg": "roll [deg]", "power_kw": "engine power [kW]"}

_LIN = "helisim linearize --rotor full --json --speed-kn {kn} --out docs/results/{name}.json"
_HOVER = ("docs/results/linearize_hover.json", _LIN.format(kn=0, name="linearize_hover"))
_FWD = ("docs/results/linearize_80kn.json", _LIN.format(kn=80, name="linearize_80kn"))
_ABLATION = ("docs/results/rate_ablation.json",
             "python -m tools.rate_ablation --out docs/results/rate_ablation.json")
_POWER = ("docs/results/power_breakdown.json",
          "python -m tools.power_budget --out docs/results/power_breakdown.json")

_POWER_PARTS = (("main_rotor_induced", "MR induced"), ("main_rotor_profile", "MR profile"),
                ("parasite_fuselage", "fuselage"), ("parasite_hub", "hub and mast"),
                ("parasite_empennage", "empennage"), ("tail_rotor", "tail rotor"))


# ============================================================================ helpers
def derivatives(lin: dict) -> dict:
    """Lp, Mq, Lq, Mp [1/s] of a ``helisim linearize --json`` document (the reduced A matrix)."""
    A, s = lin["A"], lin["states"]

    def g(row, col):
        return A[s.index(row)][s.index(col)]

    return {"Lp": g("p", "p"), "Mq": g("q", "q"), "Lq": g("p", "q"), "Mp": g("q", "p")}


def off_axis(d: dict, ixx: float, iyy: float) -> tuple[float, float]:
    """Off-axis angles [deg] of the moment per roll and per pitch rate (module docstring) from the
    derivatives ``d`` [1/s] and the inertias [kg m^2]."""
    return (math.degrees(math.atan2(-d["Mp"] * iyy, -d["Lp"] * ixx)),
            math.degrees(math.atan2(d["Lq"] * ixx, -d["Mq"] * iyy)))


def _kw(x: float) -> str:
    """A power [kW] with one decimal, without a negative zero."""
    return f"{round(x, 1) + 0.0:.1f}"


def _inertias() -> tuple[float, float]:
    """Ixx, Iyy [kg m^2] of the shipped aircraft (what the committed linearisations were computed with)."""
    from sim.config.aircraft import load_aircraft

    v = load_aircraft().vehicle
    return v.ixx, v.iyy


# ============================================================================ rate damping
@section("bo105-rate-damping", "Full model against the Bo-105: rate damping and off-axis coupling", order=41,
         inputs={"hover": _HOVER, "fwd": _FWD})
def _rate_damping(r) -> str:
    hover, fwd = r.json("hover"), r.json("fwd")
    for key, doc in (("hover", hover), ("fwd", fwd)):
        if doc.get("rotor") != "full":
            raise ValueError(f"{r.path(key)}: rotor {doc.get('rotor')!r}, expected the full model "
                             f"(`{r.section.inputs[key][1]}`)")
    ixx, iyy = _inertias()
    h, c = HELISIM_HOVER, CR3144_HOVER
    dh, df = derivatives(hover), derivatives(fwd)
    r.headline("hover rate damping Lp, Mq: full model (Helisim)",
               f"{r.num(dh['Lp'], '.2f')}, {r.num(dh['Mq'], '.2f')} 1/s "
               f"({r.num(h['Lp'], '.2f')}, {r.num(h['Mq'], '.2f')})")
    rows = []
    def where(lm):
        return "hover" if lm["speed_kn"] == 0.0 else f"{r.num(lm['speed_kn'], 'g')} kn"

    for name, d, ix, iy in ((f"full model, {where(hover)}", dh, ixx, iyy),
                            ("Helisim, hover", h, h["ixx"], h["iyy"]),
                            ("NASA CR-3144, hover", c, c["ixx"], c["iyy"]),
                            (f"full model, {where(fwd)}", df, ixx, iyy)):
        ap, aq = off_axis(d, ix, iy) if "Lq" in d else (None, None)
        rows.append((name, r.num(d["Lp"], ".2f"), r.num(d["Mq"], ".2f"), r.num(d.get("Lq"), ".2f"),
                     r.num(d.get("Mp"), ".3f"), r.num(-d["Lp"] * ix / 1e3, ".1f"),
                     r.num(-d["Mq"] * iy / 1e3, ".1f"),
                     r.num(ap, ".0f"), r.num(aq, ".0f"), r.num(ix, ".0f"), r.num(iy, ".0f")))
    table = r.table(["model", "Lp [1/s]", "Mq [1/s]", "Lq [1/s]", "Mp [1/s]", "-Lp Ixx [kN m s]",
                     "-Mq Iyy [kN m s]", "off-axis p [deg]", "off-axis q [deg]", "Ixx [kg m^2]",
                     "Iyy [kg m^2]"], rows)
    def pct(a, b):
        return r.num(100 * (a / b - 1), "+.1f", " %")

    rel = r.table(["hover, full model against", "Lp", "Mq", "-Lp Ixx", "-Mq Iyy"],
                  [(name, pct(dh["Lp"], ref["Lp"]), pct(dh["Mq"], ref["Mq"]),
                    pct(dh["Lp"] * ixx, ref["Lp"] * ref["ixx"]), pct(dh["Mq"] * iyy, ref["Mq"] * ref["iyy"]))
                   for name, ref in (("Helisim", h), ("NASA CR-3144", c))])

    def eig(m):
        re, im = m["eigenvalue"]
        return f"{m['name']} {r.num(re, '.2f')}" + (f" ± {r.num(abs(im), '.2f')}j" if im else "")

    modes = "\n".join(f"- {where(lm)}: " + ", ".join(eig(m) for m in lm["modes"])
                      for lm in (hover, fwd))
    intro = (f"Derivatives of the full model's {hover.get('method', '')} 8-state linearisation with the "
             "inertias of the shipped aircraft, against Helisim (Padfield, *Helicopter Flight Dynamics*, "
             "2nd ed., 2007, App. 4B, with the same inertias) and NASA CR-3144 (Heffley et al. 1979, hover, "
             "2096 kg, its own inertias). \"-Lp Ixx\" and \"-Mq Iyy\" are the on-axis moments per unit rate; "
             "the off-axis angle is the angle by which the moment per rate is turned from pure damping "
             "(atan(Mp Iyy / Lp Ixx) for the roll rate, atan(-Lq Ixx / Mq Iyy) for the pitch rate, positive "
             "in the sense of the gyroscopic moment).")
    return (intro + "\n\n" + table + "\n\nRelative difference in hover:\n\n" + rel
            + "\n\nEigenvalues of the reduced 8-state model [1/s]:\n\n" + modes)


# ============================================================================ ablation
def _draw_ablation(data):
    from matplotlib.figure import Figure

    names = list(dict.fromkeys(p["name"] for p in data["variants"]))
    fig = Figure(figsize=(10, 0.42 * len(names) + 1.6))
    axs = fig.subplots(1, 2, sharey=True)
    h = 0.8 / max(len(data["speeds_kn"]), 1)
    for k, kn in enumerate(data["speeds_kn"]):
        pts = {p["name"]: p for p in data["variants"] if p["speed_kn"] == kn}
        y = [i - 0.4 + h * (k + 0.5) for i, n in enumerate(names) if n in pts]
        for ax, key in zip(axs, ("magnitude_kNm", "angle_deg"), strict=True):
            ax.barh(y, [pts[n][key] for n in names if n in pts], height=h, color=f"C{k}", label=f"{kn:g} kn")
    for key, ax in zip(("magnitude_kNm", "angle_deg"), axs, strict=True):
        an = [(names.index(a["twin_of"]), a[key]) for a in data["analytic"] if a["twin_of"] in names]
        if an:
            ax.plot([v for _, v in an], [i for i, _ in an], "kx", ms=9, mew=2,
                    label="analytic centre-spring rotor, hover")
        ax.axvline(0.0, color="k", lw=0.6)
        ax.grid(True, axis="x", alpha=0.4)
    axs[0].set_yticks(range(len(names)), names, fontsize=8)
    axs[0].invert_yaxis()  # in the order of the table
    axs[0].set_xlabel("abs M per roll rate [kN m s]")
    axs[1].set_xlabel("off-axis angle of the moment per roll rate [deg]")
    axs[1].legend(fontsize=8, loc="upper right")
    fig.suptitle("hub moment per roll rate of each variant of the rotor")
    fig.tight_layout()
    return fig


@section("bo105-rate-ablation", "Full model: what sets the hub moment per body rate (ablation)", order=42,
         inputs={"ablation": _ABLATION})
def _rate_ablation(r) -> str:
    rows_in = r.get("ablation", "rows")
    analytic = r.get("ablation", "analytic")
    rows = [(f"`{x['name']}`", r.num(x["speed_kn"], ".0f"), r.num(x["magnitude_p_kNm"], ".1f"),
             r.num(x["angle_p_deg"], ".0f"), r.num(x["magnitude_q_kNm"], ".1f"),
             r.num(x["angle_q_deg"], ".0f"),
             r.num(-x["dL_dp"] / 1e3, ".1f"), r.num(-x["dM_dq"] / 1e3, ".1f"),
             r.num(x["dL_dq_inertial"] / 1e3, ".1f"), f"`{x['command']}`") for x in rows_in]
    table = r.table(["variant", "kn", "abs M per p [kN m s]", "angle p [deg]", "abs M per q [kN m s]",
                     "angle q [deg]", "-dL/dp [kN m s]", "-dM/dq [kN m s]", "inertial dL/dq [kN m s]",
                     "command"], rows, align="lrrrrrrrrl")
    seen, vrows = set(), []
    for x in rows_in:
        if x["name"] in seen:
            continue
        seen.add(x["name"])
        vrows.append((f"`{x['name']}`", x["description"], r.num(x.get("flap_inertia_kg_m2"), ".1f"),
                      r.num(x["flap_frequency_per_rev"], ".3f"), r.num(x["lock_number_sea_level"], ".2f")))
    variants = r.table(["variant", "what is changed", "flap inertia [kg m^2]", "first flap frequency [/rev]",
                        "Lock number (sea level)"], vrows, align="llrrr")
    arows = []
    for a in analytic:
        tw = next((x for x in rows_in if x["name"] == a["twin_of"] and x["speed_kn"] == a["speed_kn"]), None)
        if tw is None:
            raise ValueError(f"{r.path('ablation')}: the analytic row {a['name']!r} is the twin of "
                             f"{a['twin_of']!r} at {a['speed_kn']} kn, which has no row")
        err = (math.hypot(tw["dL_dp"] - a["dL_dp"], tw["dM_dp"] - a["dM_dp"])
               / math.hypot(a["dL_dp"], a["dM_dp"]))
        arows.append((a["description"], r.num(a["magnitude_p_kNm"], ".2f"), r.num(a["angle_p_deg"], ".1f"),
                      f"`{a['twin_of']}`", r.num(tw["magnitude_p_kNm"], ".2f"),
                      r.num(tw["angle_p_deg"], ".1f"), r.num(100 * err, ".1f")))
    twins = r.table(["analytic centre-spring rotor", "abs M per p [kN m s]", "angle [deg]", "full-model twin",
                     "abs M per p [kN m s]", "angle [deg]", "vector difference [%]"], arows, align="lrrlrrr")
    data = {"speeds_kn": sorted({x["speed_kn"] for x in rows_in}),
            "variants": [{"name": x["name"], "speed_kn": x["speed_kn"], "magnitude_kNm": x["magnitude_p_kNm"],
                          "angle_deg": x["angle_p_deg"]} for x in rows_in],
            "analytic": [{"twin_of": a["twin_of"], "magnitude_kNm": a["magnitude_p_kNm"],
                          "angle_deg": a["angle_p_deg"]} for a in analytic if a["speed_kn"] == 0.0]}
    fig = r.figure("roll-rate", _draw_ablation, data,
                   "Magnitude and off-axis angle of the hub moment per roll rate of each variant")
    step = r.num(r.get("ablation", "step_rad_s"), "g")
    intro = ("Each variant of the rotor changes one thing against the default full model; it is trimmed at "
             "the hub motion of the default model's vehicle trim to the same thrust and hub moments, and its "
             "revolution-mean hub moments (shaft axes, hub centre) are differentiated with respect to the "
             f"hub roll and pitch rates (central differences of ±{step} rad/s, periodic steady states). "
             "\"abs M\" is the magnitude of the moment per unit rate, \"angle\" its off-axis angle, "
             "\"inertial dL/dq\" the part of dL/dq from the blades' inertial loads (the rest is their air "
             "loads).")
    return (intro + "\n\n" + table + "\n\nThe variants:\n\n" + variants
            + "\n\nThe analytic quasi-steady centre-spring rotor in hover against the rigid-blade variant of "
              "the full model:\n\n" + twins + "\n\n" + fig)


# ============================================================================ power
def _draw_power(data):
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    fig = Figure(figsize=(9, 5))
    ax = fig.subplots()
    v = data["speed_kn"]
    for k, (label, model, book) in enumerate(data["parts"]):
        ax.plot(v, model, "o-", color=f"C{k}", ms=4, label=label)
        ax.plot(v, book, "--", color=f"C{k}")
    ax.plot(v, data["engine"], "k.-", label="engine power")
    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], color="0.4", ls="-", marker="o", ms=4, label="model"),
                Line2D([], [], color="0.4", ls="--", label="textbook estimate")]
    ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_xlabel("airspeed [kn]")
    ax.set_ylabel("power [kW]")
    ax.grid(True, alpha=0.4)
    ax.set_title("level-flight power: the model's parts against their textbook estimates")
    fig.tight_layout()
    return fig


@section("bo105-power-budget", "Full model: level-flight power budget against textbook estimates", order=43,
         inputs={"power": _POWER})
def _power_budget(r) -> str:
    pts = [e for e in r.get("power", "points") if e.get("textbook_kw") is not None]
    if not pts:
        raise ValueError(f"{r.path('power')}: no point with a textbook estimate (`{_POWER[1]}`)")
    rows = []
    for e in pts:
        d, t = e["trim"], e["textbook_kw"]
        b = d["power_breakdown_kw"]
        rows.append((r.num(d["speed_kn"], ".0f"), *(f"{_kw(b[k])} / {_kw(t[k])}" for k, _ in _POWER_PARTS),
                     _kw(b["transmission_and_accessories"]), _kw(d["power_kw"]),
                     r.num(d["theta0_deg"], ".2f"), r.num(d["pitch_deg"], ".2f")))
    table = r.table(["kn", *(label for _, label in _POWER_PARTS), "drive losses", "engine power [kW]",
                     "collective [deg]", "pitch [deg]"], rows)
    data = {"speed_kn": [e["trim"]["speed_kn"] for e in pts],
            "parts": [(label, [e["trim"]["power_breakdown_kw"][k] for e in pts],
                       [e["textbook_kw"][k] for e in pts]) for k, label in _POWER_PARTS],
            "engine": [e["trim"]["power_kw"] for e in pts]}
    fig = r.figure("parts", _draw_power, data,
                   "Each part of the level-flight power against its textbook estimate")
    intro = (f"Level-flight trims of the {r.get('power', 'aircraft', '')} with the "
             f"{r.get('power', 'rotor', '')} rotor, ISA sea level. Each part of the model's power "
             "(`power_breakdown_kw` of `helisim trim --json`) against its textbook estimate from the same "
             "aircraft data (momentum theory with kappa, profile power sigma delta/8 (1 + 4.65 mu^2) with "
             "delta = delta0 + delta2 C_T^2, drag areas), model / textbook [kW]; the drive-train losses and "
             "the engine power (what flight tests measure) are the model's.")
    return intro + "\n\n" + table + "\n\n" + fig


@section("bo105-hover-trim", "Full model: hover trim against the Bo-105 flight test", order=44,
         inputs={"power": _POWER})
def _hover_trim(r) -> str:
    d = next((e["trim"] for e in r.get("power", "points") if e["trim"]["speed_kn"] == 0.0), None)
    if d is None:
        raise ValueError(f"{r.path('power')}: no hover point (speed_kn 0) (`{_POWER[1]}`)")
    rows = [(_FLIGHT_TEST_LABELS[k], r.num(d[k], ".1f" if k == "power_kw" else ".2f"),
             f"{v:g}" + (f" ± {tol:g}" if tol else " (soft)"),
             "soft" if tol is None else ("yes" if abs(d[k] - v) <= tol else "**no**"))
            for k, (v, tol) in FLIGHT_TEST_HOVER.items()]
    intro = ("The hover point of the power-budget sweep against the Bo-105 hover check (2200 kg, ISA sea "
             "level; the development flight test and NASA CR-3144 agree; the power is soft, the weight of "
             "the test was not recorded).")
    return intro + "\n\n" + r.table(["quantity", "full model", "Bo-105 flight test", "within the tolerance"],
                                    rows)
