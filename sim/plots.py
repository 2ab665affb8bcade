"""Figures of results, drawn from their plain JSON form: trim curves and pole maps (matplotlib, no pyplot).

Each ``*_figure`` function takes the data as the commands write it with ``--json`` (so the same figure is
drawn by the command's ``--plot`` and, from the saved JSON, by ``helisim report``) and returns a
``matplotlib.figure.Figure``; :func:`save_png` writes one atomically, without the matplotlib version or
a date in the file (``metadata`` adds text chunks).
"""

from __future__ import annotations

import io
from pathlib import Path

__all__ = ["trim_curves_figure", "pole_map_figure", "save_png", "png_bytes"]


def _figure(figsize):
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def trim_curves_figure(points: list[dict], title: str = "trim curves"):
    """Controls, attitudes and power against speed of trim-sweep points (the dicts of ``helisim
    trim-sweep --json``: ``speed_kn``, ``theta0_deg`` ..., ``power_kw``, ``converged``)."""
    ok = [d for d in points if d.get("converged")]
    v = [d["speed_kn"] for d in ok]
    fig = _figure((10, 7))
    axs = fig.subplots(2, 2, sharex=True)
    for key, lab in (("theta0_deg", "θ0 (r=0)"), ("theta0_tail_deg", "θ0 tail")):
        axs[0, 0].plot(v, [d[key] for d in ok], "o-", label=lab)
    axs[0, 0].set_ylabel("collective [deg]")
    for key, lab in (("theta1s_deg", "θ1s"), ("theta1c_deg", "θ1c")):
        axs[0, 1].plot(v, [d[key] for d in ok], "o-", label=lab)
    axs[0, 1].set_ylabel("cyclic [deg]")
    for key, lab in (("pitch_deg", "pitch θ"), ("roll_deg", "roll φ")):
        axs[1, 0].plot(v, [d[key] for d in ok], "o-", label=lab)
    axs[1, 0].set_ylabel("attitude [deg]")
    axs[1, 1].plot(v, [d["power_kw"] for d in ok], "o-", label="total")
    axs[1, 1].plot(v, [d.get("power_tail_kw", float("nan")) for d in ok], "s--", label="tail rotor")
    axs[1, 1].set_ylabel("power [kW]")
    for ax in axs.flat:
        ax.grid(True, alpha=0.4)
        ax.legend()
    for ax in axs[1]:
        ax.set_xlabel("airspeed [kn]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def pole_map_figure(models: list[dict], title: str | None = None):
    """Pole map of linear models (the dicts of ``helisim linearize --json``: ``speed_kn`` and ``modes``
    with ``name`` and ``eigenvalue`` [re, im]): one colour per speed, one marker per mode, and the
    region near the origin enlarged."""
    from matplotlib import colormaps

    fig = _figure((12, 5.5))
    ax, axz = fig.subplots(1, 2)
    cmap = colormaps["viridis"]
    markers: dict = {}
    marker_cycle = "osD^v<>ph*xX+"
    n = max(len(models) - 1, 1)
    for k, lm in enumerate(models):
        col = cmap(k / n)
        for md in lm["modes"]:
            mk = markers.setdefault(md["name"], marker_cycle[len(markers) % len(marker_cycle)])
            re, im = md["eigenvalue"]
            for a in (ax, axz):
                a.plot([re, re], [im, -im], mk, color=col, ms=7, mfc="none")
        ax.plot([], [], "s", color=col, label=f"{lm['speed_kn']:g} kn")
    for name, mk in markers.items():
        axz.plot([], [], mk, color="k", mfc="none", label=name)
    for a in (ax, axz):
        a.axvline(0.0, color="k", lw=0.8)
        a.axhline(0.0, color="k", lw=0.8)
        a.grid(True, alpha=0.4)
        a.set_xlabel("real [1/s]")
        a.set_ylabel("imaginary [rad/s]")
    axz.set_xlim(-1.0, 0.6)
    axz.set_ylim(-1.0, 1.0)
    axz.set_title("near the origin")
    ax.set_title(title or "rigid-body poles (quasi-static reduced model) over speed")
    ax.legend(fontsize=8)
    axz.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig


def png_bytes(fig, metadata: dict | None = None, dpi: int = 110) -> bytes:
    """The PNG of ``fig``: no ``Software`` (matplotlib version) chunk, no date; ``metadata`` (str -> str)
    as text chunks."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None, **(metadata or {})})
    return buf.getvalue()


def save_png(fig, path, metadata: dict | None = None, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically (see :func:`png_bytes`)."""
    from rotor_db.atomic import atomic_write_bytes

    path = Path(path)
    atomic_write_bytes(path, png_bytes(fig, metadata, dpi))
    return path
