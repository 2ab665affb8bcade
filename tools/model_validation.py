"""``docs/model_validation.md``: the full model against the Bo-105, rendered from committed results only.

Inputs (each written by the command next to it; rerun the command, then this renderer):

- ``docs/results/linearize_hover.json``, ``docs/results/linearize_80kn.json``: ``python -m sim.cli
  linearize --speed-kn 0 --rotor full --json > docs/results/linearize_hover.json`` (and ``--speed-kn 80``);
- ``docs/results/rate_ablation.json``: ``python -m tools.rate_ablation --out
  docs/results/rate_ablation.json``;
- ``docs/results/power_breakdown.json``: ``python -m tools.power_budget --out
  docs/results/power_breakdown.json``.

Command: ``python -m tools.model_validation [--root .] [--check]`` (``--check``: exit 1 if the committed
page differs from what the results give).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

PAGE = Path("docs/model_validation.md")
_LIN = "python -m sim.cli linearize --rotor full --json --speed-kn "
INPUTS = {
    "hover": ("docs/results/linearize_hover.json", _LIN + "0 > docs/results/linearize_hover.json"),
    "fwd": ("docs/results/linearize_80kn.json", _LIN + "80 > docs/results/linearize_80kn.json"),
    "ablation": ("docs/results/rate_ablation.json",
                 "python -m tools.rate_ablation --out docs/results/rate_ablation.json"),
    "power": ("docs/results/power_breakdown.json",
              "python -m tools.power_budget --out docs/results/power_breakdown.json"),
}

HELISIM_HOVER = {"Lp": -14.19, "Mq": -3.75, "Lq": 0.37, "Mp": -0.097, "ixx": 1433.0, "iyy": 4973.0}
"""Helisim Bo-105 hover derivatives [1/s] and the inertias they go with [kg m^2] (Padfield, *Helicopter
Flight Dynamics*, 2nd ed., 2007, App. 4B)."""
CR3144_HOVER = {"Lp": -9.24, "Mq": -3.40, "ixx": 1803.0, "iyy": 4892.0}
"""Bo-105 hover derivatives of Heffley et al., *A Compilation and Analysis of Helicopter Handling Qualities
Data*, NASA CR-3144, 1979 (2096 kg) and their inertias."""
FLIGHT_TEST_HOVER = {"theta0_deg": (14.3, 1.0), "theta0_tail_deg": (10.4, 1.5), "pitch_deg": (2.7, 1.0),
                     "roll_deg": (-2.8, 0.2), "power_kw": (390.0, None)}
"""Bo-105 hover development check, 2200 kg, ISA sea level (flight test and NASA CR-3144 agree; the
power is soft: the weight of the test was not recorded)."""


def _load(root: Path, key: str) -> dict:
    path = root / INPUTS[key][0]
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise SystemExit(f"{path}: missing; write it with: {INPUTS[key][1]}") from None


def _derivs(lin: dict) -> dict:
    A, s = lin["A"], lin["states"]
    g = lambda r, c: A[s.index(r)][s.index(c)]
    return {"Lp": g("p", "p"), "Mq": g("q", "q"), "Lq": g("p", "q"), "Mp": g("q", "p")}


def _off_axis(d: dict, ixx: float, iyy: float) -> tuple[float, float]:
    """Off-axis angles [deg] of the moment per roll and per pitch rate (the angle by which the moment is
    turned from pure damping, positive in the sense of the gyroscopic moment)."""
    return (math.degrees(math.atan2(-d["Mp"] * iyy, -d["Lp"] * ixx)),
            math.degrees(math.atan2(d["Lq"] * ixx, -d["Mq"] * iyy)))


def _kw(x: float) -> str:
    """A power [kW] with one decimal, without a negative zero."""
    return f"{round(x, 1) + 0.0:.1f}"


def _table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def derivative_section(hover: dict, fwd: dict, ixx: float, iyy: float) -> str:
    def fmt(d, k, f=".2f"):
        return format(d[k], f) if k in d else "-"

    rows = []
    h, c = HELISIM_HOVER, CR3144_HOVER
    for name, d, ix, iy in (("full model, hover", _derivs(hover), ixx, iyy),
                            ("Helisim, hover", h, h["ixx"], h["iyy"]),
                            ("NASA CR-3144, hover", c, c["ixx"], c["iyy"]),
                            ("full model, 80 kn", _derivs(fwd), ixx, iyy)):
        ap, aq = _off_axis(d, ix, iy) if "Lq" in d else (None, None)
        rows.append((name, fmt(d, "Lp"), fmt(d, "Mq"), fmt(d, "Lq"), fmt(d, "Mp", ".3f"),
                     f"{-d['Lp'] * ix / 1e3:.1f}", f"{-d['Mq'] * iy / 1e3:.1f}",
                     "-" if ap is None else f"{ap:.0f}", "-" if aq is None else f"{aq:.0f}"))
    t = _table(("model", "Lp [1/s]", "Mq [1/s]", "Lq [1/s]", "Mp [1/s]", "-Lp Ixx [kN m s]",
                "-Mq Iyy [kN m s]", "off-axis p [deg]", "off-axis q [deg]"), rows)

    def eig(m):
        re, im = m["eigenvalue"]
        return f"{m['name']} {re:.2f}" + (f" ± {abs(im):.2f}j" if im else "")

    def modes(lin):
        return ", ".join(eig(m) for m in lin["modes"])
    return (t + "\n\nEigenvalues of the reduced 8-state model [1/s]:\n\n"
            f"- hover: {modes(hover)}\n- 80 kn: {modes(fwd)}\n")


def ablation_section(ab: dict) -> str:
    rows = []
    for r in ab["rows"]:
        rows.append((f"`{r['name']}`", f"{r['speed_kn']:.0f}", r["description"],
                     f"{r['magnitude_p_kNm']:.1f}", f"{r['angle_p_deg']:.0f}",
                     f"{r['magnitude_q_kNm']:.1f}", f"{r['angle_q_deg']:.0f}",
                     f"{-r['dL_dp'] / 1e3:.1f}", f"{-r['dM_dq'] / 1e3:.1f}",
                     f"{r['dL_dq_inertial'] / 1e3:.1f}", f"{r['flap_frequency_per_rev']:.3f}",
                     f"{r['lock_number_sea_level']:.2f}", f"`{r['command']}`"))
    t = _table(("variant", "kn", "what is changed", "abs M per p [kN m s]", "angle p [deg]",
                "abs M per q [kN m s]", "angle q [deg]", "-dL/dp [kN m s]", "-dM/dq [kN m s]",
                "inertial dL/dq [kN m s]", "flap freq [/rev]", "Lock number", "command"), rows)
    arows = []
    for r in ab["analytic"]:
        tw = next(x for x in ab["rows"] if x["name"] == r["twin_of"] and x["speed_kn"] == 0.0)
        err = (math.hypot(tw["dL_dp"] - r["dL_dp"], tw["dM_dp"] - r["dM_dp"])
               / math.hypot(r["dL_dp"], r["dM_dp"]))
        arows.append((r["description"], f"{r['magnitude_p_kNm']:.2f}", f"{r['angle_p_deg']:.1f}",
                      f"`{r['twin_of']}`", f"{tw['magnitude_p_kNm']:.2f}", f"{tw['angle_p_deg']:.1f}",
                      f"{100 * err:.1f}"))
    ta = _table(("analytic (hover)", "abs M per p [kN m s]", "angle [deg]", "full-model twin",
                 "abs M per p [kN m s]", "angle [deg]", "vector difference [%]"), arows)
    return (t + "\n\nThe analytic centre-spring rotor against the rigid-blade variant of the full model:\n\n"
            + ta + "\n")


def power_section(pw: dict) -> str:
    parts = ("main_rotor_induced", "main_rotor_profile", "parasite_fuselage", "parasite_hub",
             "parasite_empennage", "tail_rotor")
    rows = []
    for e in pw["points"]:
        d, t = e["trim"], e.get("textbook_kw")
        if t is None:
            continue
        b = d["power_breakdown_kw"]
        cells = [f"{d['speed_kn']:.0f}"] + [f"{_kw(b[k])} / {_kw(t[k])}" for k in parts]
        cells += [_kw(b["transmission_and_accessories"]), _kw(d["power_kw"]),
                  f"{d['theta0_deg']:.2f}", f"{d['pitch_deg']:.2f}"]
        rows.append(cells)
    return _table(("kn", "MR induced", "MR profile", "fuselage", "hub and mast", "empennage", "tail rotor",
                   "drive losses", "engine power [kW]", "collective [deg]", "pitch [deg]"), rows) + "\n"


def hover_trim_section(pw: dict) -> str:
    d = next(e["trim"] for e in pw["points"] if e["trim"]["speed_kn"] == 0.0)
    rows = []
    for k, (v, tol) in FLIGHT_TEST_HOVER.items():
        rows.append((k, f"{d[k]:.2f}", f"{v:g}" + (f" ± {tol:g}" if tol else " (soft)")))
    return _table(("quantity", "full model", "Bo-105 flight test"), rows) + "\n"


TEXT = Path(__file__).with_name("model_validation.md.in")


def render(root: Path) -> str:
    from sim.config.aircraft import load_aircraft

    cfg = load_aircraft()
    hover, fwd, ab, pw = (_load(root, k) for k in ("hover", "fwd", "ablation", "power"))
    parts = {"DERIVATIVES": derivative_section(hover, fwd, cfg.vehicle.ixx, cfg.vehicle.iyy),
             "ABLATION": ablation_section(ab), "POWER": power_section(pw),
             "HOVER_TRIM": hover_trim_section(pw),
             "INPUTS": "\n".join(f"- `{p}`: `{c}`" for p, c in INPUTS.values())}
    text = TEXT.read_text()
    for k, v in parts.items():
        text = text.replace("{{" + k + "}}", v.rstrip("\n"))
    return text


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.model_validation",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--root", default=".", help="checkout to read the results from and write the page to")
    p.add_argument("--check", action="store_true", help="only compare with the committed page")
    a = p.parse_args(argv)
    root = Path(a.root)
    text = render(root)
    out = root / PAGE
    if a.check:
        if not out.exists() or out.read_text() != text:
            print(f"{out}: differs from what the results give; run python -m tools.model_validation")
            return 1
        return 0
    from rotor_db.atomic import atomic_write_bytes

    atomic_write_bytes(out, text.encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
