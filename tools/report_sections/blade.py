"""Report section: the rotating natural frequencies of the main-rotor blade (``helisim modes``)."""

from __future__ import annotations

from tools.report import section


@section("blade-modes", "Blade natural frequencies", order=10,
         inputs={"modes": ("docs/results/modes.json", "helisim modes --json --out docs/results/modes.json")})
def _blade_modes(r) -> str:
    d = r.json("modes")
    modes = r.get("modes", "modes")
    per_rev = {(m["kind"], m["index"]): m["freq_per_rev"] for m in modes}
    if ("flap", 1) in per_rev and ("lag", 1) in per_rev:
        r.headline("blade first flap / first lag frequency",
                   f"{r.num(per_rev[('flap', 1)], '.3f')} / {r.num(per_rev[('lag', 1)], '.3f')} per rev")
    rows = [(f"{m['kind']} {m['index']}", r.num(m["freq_per_rev"], ".3f"), r.num(m["freq_hz"], ".2f"),
             r.num(m["freq_rad_s"], ".1f")) for m in modes]
    omega = r.num(r.get("modes", "omega_rad_s"), "g")
    intro = (f"Coupled rotating modes of the {d.get('aircraft', '')} blade (rotating-beam finite elements, "
             f"{d.get('n_elements', '-')} elements) at Omega = {omega} rad/s and root pitch "
             f"{r.num(d.get('theta0_deg'), 'g')} deg.")
    return intro + "\n\n" + r.table(["mode", "per rev", "Hz", "rad/s"], rows)
