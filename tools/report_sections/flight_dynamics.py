"""Report sections: the trimmed helicopter (``helisim trim``, ``helisim trim-sweep``) and its linear models
(``helisim linearize``)."""

from __future__ import annotations

from sim import plots
from tools.report import section

_TRIM_COLUMNS = (("theta0_deg", "θ0 [deg]", ".2f"), ("theta1s_deg", "θ1s [deg]", ".2f"),
                 ("theta1c_deg", "θ1c [deg]", ".2f"), ("theta0_tail_deg", "tail θ0 [deg]", ".2f"),
                 ("pitch_deg", "pitch [deg]", ".2f"), ("roll_deg", "roll [deg]", ".2f"),
                 ("power_kw", "power [kW]", ".0f"))


def _trim_row(r, d) -> tuple:
    return (r.num(d.get("speed_kn"), "g"), *(r.num(d.get(k), f) for k, _, f in _TRIM_COLUMNS),
            r.num(d.get("residual"), ".1e"), "yes" if d.get("converged") else "no")


_TRIM_HEADER = ["speed [kn]", *(h for _, h, _ in _TRIM_COLUMNS), "residual", "converged"]


_HOVER = "docs/results/trim_hover.json"
_FWD = "docs/results/trim_80kn.json"


@section("trim", "Trim of the helicopter", order=20, inputs={
    "hover": (_HOVER, f"helisim trim --speed-kn 0 --json --out {_HOVER}"),
    "fwd": (_FWD, f"helisim trim --speed-kn 80 --json --out {_FWD}"),
})
def _trim(r) -> str:
    hover, fwd = r.json("hover"), r.json("fwd")
    theta0, power = r.get("hover", "theta0_deg"), r.get("hover", "power_kw")
    r.headline(f"hover trim ({hover.get('rotor', '')} rotor): collective θ0, power",
               f"{r.num(theta0, '.2f')} deg, {r.num(power, '.0f')} kW")
    intro = ("The whole helicopter trimmed in level flight, ISA sea level, with the "
             f"{hover.get('rotor', '')} main rotor (blade pitch θ0 referred to r = 0; θ1s < 0 is forward "
             "cyclic).")
    return intro + "\n\n" + r.table(_TRIM_HEADER, [_trim_row(r, hover), _trim_row(r, fwd)])


def _draw_trim_curves(data):
    return plots.trim_curves_figure(data["points"], title=data["title"])


@section("trim-curves", "Trim curves against speed", order=30, inputs={
    "sweep": ("docs/results/trim_sweep.json",
              "helisim trim-sweep --speeds-kn 0:140:10 --json --out docs/results/trim_sweep.json"),
})
def _trim_curves(r) -> str:
    pts = r.json("sweep")
    if not isinstance(pts, list) or not pts:
        raise ValueError(f"{r.path('sweep')}: expected the list of trims of `helisim trim-sweep --json`")
    ok = [d for d in pts if d.get("converged")]
    rotor = pts[0].get("rotor", "")
    r.headline("trim sweep (full rotor): speeds trimmed",
               f"{len(ok)} of {len(pts)}, {r.num(pts[0].get('speed_kn'), 'g')} to "
               f"{r.num(pts[-1].get('speed_kn'), 'g')} kn")
    keys = ("speed_kn", "converged", *(k for k, _, _ in _TRIM_COLUMNS), "power_tail_kw")
    fig = r.figure("controls", _draw_trim_curves,
                   {"points": [{k: d.get(k) for k in keys} for d in pts],
                    "title": f"trim curves ({rotor} rotor)"},
                   f"Controls, attitudes and power against airspeed, level flight ({rotor} rotor)",
                   code=(plots.trim_curves_figure,))
    return r.table(_TRIM_HEADER, [_trim_row(r, d) for d in pts]) + "\n\n" + fig


def _draw_poles(data):
    return plots.pole_map_figure(data["models"])


@section("linear-models", "Linear models about trim", order=40, inputs={
    "lin": ("docs/results/linearize.json",
            "helisim linearize --speeds-kn 0,40,80,120 --json --out docs/results/linearize.json"),
})
def _linear_models(r) -> str:
    models = r.json("lin")
    if isinstance(models, dict):
        models = [models]
    parts = [f"The reduced (8-state rigid-body) model of each trim, {models[0].get('method', '')}; "
             "eigenvalues with their damping ratio and natural frequency, one row per mode (complex pairs "
             "once)."]
    for lm in models:
        rows = [(m["name"], r.num(m["eigenvalue"][0], ".4f"), r.num(abs(m["eigenvalue"][1]), ".4f"),
                 r.num(m.get("damping_ratio"), ".3f"), r.num(m.get("frequency_rad_s"), ".4f"))
                for m in lm["modes"]]
        parts.append(f"**{r.num(lm['speed_kn'], 'g')} kn** ({lm.get('rotor', '')} rotor)\n\n"
                     + r.table(["mode", "real [1/s]", "imag [rad/s]", "damping", "ωn [rad/s]"], rows))
    hover = models[0]
    unstable = [m["name"] for m in hover["modes"] if m["eigenvalue"][0] > 0]
    r.headline(f"linear model at {r.num(hover['speed_kn'], 'g')} kn: unstable modes",
               ", ".join(unstable) if unstable else "none")
    data = {"models": [{"speed_kn": lm["speed_kn"],
                        "modes": [{"name": m["name"], "eigenvalue": m["eigenvalue"]} for m in lm["modes"]]}
                       for lm in models]}
    fig = r.figure("poles", _draw_poles, data, "Rigid-body poles of the reduced models over speed",
                   code=(plots.pole_map_figure,))
    return "\n\n".join(parts) + "\n\n" + fig
