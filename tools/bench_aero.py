"""Benchmark of the aerodynamic kernels (airfoil lookup, section loads, Pitt–Peters derivatives).

    python -m tools.bench_aero [--n 1000000]

Prints JSON: nanoseconds per call inside a compiled loop (compile excluded) and the compile/cache-load
time of the first call.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from rotor_db.jit import njit


@njit
def _loop_coeffs(tab, alphas, mach):
    s = 0.0
    for a in alphas:
        cl, cd, cm = _coeffs(tab, a, mach)
        s += cl + cd + cm
    return s


@njit
def _loop_loads(tab, uts, up):
    s = 0.0
    for ut in uts:
        fx, fy, fz, mx, al, ma = _loads(tab, 1.225, 340.0, 0.27, ut, up, 3.0, 0.15, 0.5, 10.0, 5.0)
        s += fz + fy + mx
    return s


@njit
def _loop_inflow(lam, n, out):
    s = 0.0
    for i in range(n):
        _pp(lam, 0.005, -1e-4, 2e-4, 0.1 + 1e-9 * i, 0.02, 0.01, out)
        s += out[0]
    return s


from sim.rotor.aeroelastic.aero import section_loads as _loads  # noqa: E402
from sim.rotor.aeroelastic.airfoil import airfoil_coeffs as _coeffs  # noqa: E402
from sim.rotor.aeroelastic.inflow import pitt_peters_derivs as _pp  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    args = ap.parse_args(argv)
    from sim.config.aircraft import load_aircraft
    from sim.rotor.aeroelastic.airfoil import build_naca23012_table

    t0 = time.perf_counter()
    tab = build_naca23012_table(load_aircraft().airfoil)
    t_table = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    alphas = rng.uniform(-np.pi, np.pi, args.n)
    uts = rng.uniform(-50.0, 220.0, args.n)
    lam = np.array([0.04, 0.003, -0.002])
    out = np.empty(3)
    res = {"n": args.n, "table_build_s": round(t_table, 4)}
    for name, fn, fargs in (
        ("airfoil_coeffs", _loop_coeffs, (tab, alphas, 0.4)),
        ("section_loads", _loop_loads, (tab, uts, 8.0)),
        ("pitt_peters_derivs", _loop_inflow, (lam, args.n, out)),
    ):
        t0 = time.perf_counter()
        fn(*fargs)
        t_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        fn(*fargs)
        dt = time.perf_counter() - t0
        res[name] = {"ns_per_call": round(1e9 * dt / args.n, 2), "first_call_s": round(t_first, 3)}
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
