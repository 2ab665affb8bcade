"""Plot the NACA 23012 section tables (cl, cd, cm over +-180 deg at several Mach numbers).

python -m tools.figures.airfoil_naca23012 --out naca23012.png [--zoom]
"""

from __future__ import annotations

import argparse

import numpy as np

from rotor_db.atomic import atomic_write


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="PNG file to write")
    ap.add_argument("--zoom", action="store_true", help="attached-flow range -25..30 deg only")
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim.config.aircraft import load_aircraft
    from sim.rotor.aeroelastic.airfoil import airfoil_coeffs, build_naca23012_table

    tab = build_naca23012_table(load_aircraft().airfoil)
    lim = (-25.0, 30.0) if args.zoom else (-180.0, 180.0)
    a_deg = np.linspace(lim[0], lim[1], 2001)
    fig, axs = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    for m in (0.0, 0.3, 0.5, 0.7, 0.8, 0.9):
        c = np.array([airfoil_coeffs(tab, np.radians(a), m) for a in a_deg])
        for k, ax in enumerate(axs):
            ax.plot(a_deg, c[:, k], label=f"M = {m:.1f}")
    for ax, name in zip(axs, ("cl", "cd", "cm (c/4)"), strict=True):
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.4)
    axs[0].legend(ncol=3, fontsize=8)
    axs[-1].set_xlabel("angle of attack [deg]")
    fig.suptitle("NACA 23012 tables (sim/rotor/aeroelastic/airfoil.py)")
    fig.tight_layout()
    atomic_write(args.out, lambda f: fig.savefig(f, format="png", dpi=90))
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
