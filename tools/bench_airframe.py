"""Benchmark of the airframe kernels: prints JSON (never a timed test).

    python -m tools.bench_airframe [--n 20000]

Measures the cost per call from Python of one RK4 airframe step (four derivative evaluations), one
derivative evaluation, the hub-motion kernel and the actuator step, after a warm-up (compile or cache load
excluded).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np


def main(argv=None) -> int:
    ap_ = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap_.add_argument("--n", type=int, default=20000, help="calls per kernel")
    args = ap_.parse_args(argv)

    from sim.airframe import airframe_params
    from sim.config.aircraft import load_aircraft
    from sim.controls import command_pitch, control_params
    from sim.core import state as S
    from sim.core.actuators import actuator_step
    from sim.core.airframe import (
        N_DIAG,
        N_HUB_MOTION,
        airframe_derivs,
        airframe_step,
        airframe_work,
        hub_motion_kernel,
    )

    t0 = time.perf_counter()
    cfg = load_aircraft()
    ap = airframe_params(cfg)
    cp = control_params(cfg)
    x = S.new_state(vel_body=(40.0, 0.0, 1.0), lam_tr=0.05)
    hub = np.array([500.0, 0.0, -21500.0, 0.0, 0.0, 12000.0])
    z3 = np.zeros(3)
    wk = airframe_work()
    diag = np.empty(N_DIAG)
    xdot = np.empty(S.N_STATE)
    hm = np.empty(N_HUB_MOTION)
    sc = np.empty(12)
    inc = np.array([0.1, 0.0, 0.5, 0.0])
    pitch = command_pitch(cp, 0.0, 0.0, 0.5, 0.0)
    cmd = np.empty(4)
    # warm-up: compile or load from the cache
    airframe_step(x.copy(), hub, 0.15, z3, z3, 0.0, ap, 0.005, wk, diag, xdot)
    airframe_derivs(x, hub, 0.15, z3, z3, 0.0, ap, xdot, diag, sc)
    hub_motion_kernel(x, xdot, z3, z3, ap, hm)
    actuator_step(inc, pitch, 0.005, cp, cmd)
    warm = time.perf_counter() - t0

    from tools.benchlib import per_call_us

    def timeit(fn):
        return per_call_us(fn, args.n)

    xs = x.copy()
    res = {
        "benchmark": "airframe",
        "calls": args.n,
        "warmup_s": round(warm, 3),
        "airframe_step_rk4_us": round(timeit(
            lambda: airframe_step(xs, hub, 0.15, z3, z3, 0.0, ap, 0.005, wk, diag, xdot)), 3),
        "airframe_derivs_us": round(timeit(
            lambda: airframe_derivs(x, hub, 0.15, z3, z3, 0.0, ap, xdot, diag, sc)), 3),
        "hub_motion_us": round(timeit(lambda: hub_motion_kernel(x, xdot, z3, z3, ap, hm)), 3),
        "actuator_step_us": round(timeit(lambda: actuator_step(inc, pitch, 0.005, cp, cmd)), 3),
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
