"""Plots of a campaign (``helisim batch --plots``), PNG files in ``DIR/plots/``:

- ``envelope_<channel>.png``: the channel of every run against time (thin lines), their band (lowest to
  highest across the runs at each time) and median, one per channel of the campaign's ``[plots] channels``;
- ``<figure>_vs_<parameter>.png``: a summary figure (``[plots] figures``) of every run against each varied
  numeric parameter; completed, stopped and failed runs in their own colours, a run that left the rotor
  database's range hollow.

Angles are shown in degrees, angular rates in deg/s, airspeed in knots, power in kW.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["write_plots"]

_DISPLAY = {"rad": (180.0 / math.pi, "deg"), "rad/s": (180.0 / math.pi, "deg/s"), "W": (1e-3, "kW")}
_STATUS_COLOURS = {"completed": "tab:blue", "stopped": "tab:orange", "failed": "tab:red"}


def _histories(out: Path, campaign, runs) -> dict:
    from sim.io.record import read_record

    got = {}
    for r in runs:
        for fmt in campaign.outputs.formats:
            p = out / "runs" / r.run_id / f"history.{fmt}"
            if p.is_file():
                got[r.run_id] = read_record(p)
                break
    return got


def _save(fig, path: Path) -> Path:
    from sim.io.record import atomic_open

    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=90)
    return path


def write_plots(out: Path, campaign, runs, rows) -> list[Path]:
    """Write the plots (module docstring); returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    pdir = out / "plots"
    paths = []
    hist = _histories(out, campaign, runs)
    for ch in campaign.plots.channels:
        recs = [(rid, h) for rid, h in hist.items() if ch in h.names]
        if not recs:
            continue
        unit = recs[0][1].unit(ch)
        k, shown = _DISPLAY.get(unit, (1.0, unit))
        if ch == "airspeed":
            k, shown = 1.0 / 0.514444, "kn"
        t_end = max(float(h["t"][-1]) for _, h in recs)
        tg = np.linspace(0.0, t_end, 600)
        ys = np.full((len(recs), len(tg)), np.nan)
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for i, (_, h) in enumerate(recs):
            t, y = h["t"], k * h[ch]
            inside = tg <= t[-1] + 1e-9
            ys[i, inside] = np.interp(tg[inside], t, y)
            ax.plot(t, y, color="0.6", lw=0.5, alpha=0.6)
        ax.fill_between(tg, np.nanmin(ys, axis=0), np.nanmax(ys, axis=0), color="tab:blue", alpha=0.25,
                        label=f"band of {len(recs)} runs")
        ax.plot(tg, np.nanmedian(ys, axis=0), color="tab:blue", lw=1.5, label="median")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{ch} [{shown}]")
        ax.set_title(f"{campaign.name}: {ch} across the runs")
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        paths.append(_save(fig, pdir / f"envelope_{ch}.png"))
        plt.close(fig)
    numeric = [p for p in campaign.varied if p != "rotor"]
    for figname in campaign.plots.figures:
        for par in numeric:
            fig, ax = plt.subplots(figsize=(6, 4))
            for status, colour in _STATUS_COLOURS.items():
                for flagged in (False, True):
                    sel = [r for r in rows if r["status"] == status and r["out_of_envelope"] == flagged]
                    if not sel:
                        continue
                    x = [r[par] for r in sel]
                    y = [r[figname] for r in sel]
                    label = status + (" (out of the database's range)" if flagged else "")
                    ax.scatter(x, y, s=28, label=label, edgecolors=colour,
                               facecolors="none" if flagged else colour)
            ax.set_xlabel(par)
            ax.set_ylabel(figname)
            ax.set_title(f"{campaign.name}: {figname} against {par}", fontsize=10)
            ax.legend(loc="best", fontsize=7)
            ax.grid(True, alpha=0.3)
            fig.tight_layout()
            paths.append(_save(fig, pdir / f"{figname}_vs_{par}.png"))
            plt.close(fig)
    return paths
