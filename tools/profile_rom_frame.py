"""Where the time of the ROM physics frame goes: prints JSON (never a timed test).

    python -m tools.profile_rom_frame [--n 20000] [--rom-db FILE]

On the flight of ``tools.bench`` (the shipped ``hover`` scenario, ROM rotor, 200 Hz), after a warm-up,
each figure the median over ``--n`` calls [us]:

``frame_wall``
    The loop's own ``frame_wall`` channel over 10 s of the hover without the pilot model flown one frame
    per kernel call (2000 frames: what ``helisim bench`` reports as ``rom_frame_us``); the other figures
    start from its end state.
``frame_resume``
    One resume of the compiled flight kernel (``sim.core.flight.flight_frames``) flying one frame, pilot
    model off (what a paced loop does per frame, less the record's hand-over to the sinks).
``frame_resume_pilot``
    The same with the pilot model on.
``frame_in_block``
    Per frame of one resume flying 200 frames (what a headless flight does), pilot model on.
``pilot_law_compiled``, ``record_row_compiled``
    ``sim.core.pilot_law.pilot_step`` / ``sim.core.flight.record_row`` alone in one compiled loop at the
    flight's end state.
``unbox_us``
    Per argument group: an empty compiled function of that one argument (``ap``, ``m``, ``w``, ``s``,
    one array, one float, no argument), each typed once: what a call that is not a resume would pay.
``query_step_compiled``, ``airframe_frame_compiled``
    ``rotor_db.query.query_and_step`` / ``sim.core.airframe.airframe_frame`` in one compiled loop, at the
    flight's last query point ``query_point`` (mu, mu_z) and inputs, the state reset every call.
``query_parts``
    The pieces of ``query_and_step`` at that point, each in one compiled loop: ``tensor_weights`` (the
    b-spline basis at p), ``query`` (those weights and the AXPY of every tabulated value, sigma made
    negative), ``discretise`` (each pole's exponential and FOH gains), ``advance`` (the state update),
    ``output`` (f = f0 + A0 dx + A1 xd + A2 xdd + C r).
``actuators_step``
    ``sim.controls.Actuators.step`` from Python (what the loop called per frame before the actuators were
    folded into the compiled frame).
``rom_step_compiled``
    ``sim.core.rom_step.rom_step`` alone in one compiled loop at the flight's last hub motion (the state
    reset every call).

All in one process, one after the other: on a shared machine compare figures of the same run.
"""

from __future__ import annotations

import argparse
import json
import time

import numba
import numpy as np

from rotor_db.jit import njit
from tools.benchlib import machine_info, percentiles

DT = 0.005


@njit
def _empty0():
    return 0


@njit
def _empty1(a):
    return 0


@njit
def _loop_pilot(n, tb, ps, x, dt, sched):
    for _ in range(n):
        __pilot_step(tb, ps, x, 1.0, dt, sched)
    return 0


@njit
def _loop_record(n, row, x, xdot, diag, inc, rs, roms, hm, ap, rec, pitch):
    for _ in range(n):
        __record_row(row, 1.0, x, xdot, diag, inc, rs, roms, None, hm, ap, rec, pitch)
    return 0


@njit
def _loop_query(n, m, w, p, x, xd, xdd, r0, r, dt, f):
    st = 0
    for _ in range(n):
        for i in range(r0.shape[0]):
            r[i] = r0[i]
        st = __query_and_step(m, w, p, x, x, xd, xdd, r, dt, f)
    return st


# One loop per kernel rather than one loop taking the kernel as an argument: a kernel passed in is called,
# not inlined (``inline="always"`` applies to static calls), and the call would add the by-value passing
# of the QueryModel/QueryWork arrays that the frame does not pay (rotor_db/query.py).
@njit
def _loop_tensor_weights(n, m, w, p):
    st = 0
    for _ in range(n):
        st += __tensor_weights(m, w, p)
    return st


@njit
def _loop_query_only(n, m, w, p):
    st = 0
    for _ in range(n):
        st += __query(m, w, p)
    return st


@njit
def _loop_discretise(n, m, w, dt):
    for _ in range(n):
        __discretise(m, w, dt)
    return 0


@njit
def _loop_advance(n, m, w, r):
    for _ in range(n):
        __advance(m, w, r)
    return 0


@njit
def _loop_output(n, m, w, r, x, f):
    for _ in range(n):
        __output(m, w, r, x, x, x, f)
    return 0


@njit
def _loop_airframe(n, x0, x, loads, th, wind, gust, ap, dt, wk, diag, xdot, z3, hm):
    st = (0, 0)
    for _ in range(n):
        for i in range(x.shape[0]):
            x[i] = x0[i]
        st = __airframe_frame(x, loads, th, wind, gust, 0.0, ap, dt, wk, diag, xdot, z3, hm)
    return st


@njit
def _loop_rom(n, m, w, s, hm, pitch, r0, omega, dt, radius, tau, a2, loads):
    st = 0
    for _ in range(n):
        for i in range(r0.shape[0]):
            s.r[i] = r0[i]
        st = __rom_step(m, w, s, hm, pitch[0], pitch[1], pitch[2], omega, dt, radius, tau, a2, loads)
    return st


from rotor_db.query import _tensor_weights as __tensor_weights  # noqa: E402
from rotor_db.query import advance as __advance  # noqa: E402
from rotor_db.query import discretise as __discretise  # noqa: E402
from rotor_db.query import output as __output  # noqa: E402
from rotor_db.query import query as __query  # noqa: E402
from rotor_db.query import query_and_step as __query_and_step  # noqa: E402
from sim.core.airframe import airframe_frame as __airframe_frame  # noqa: E402
from sim.core.flight import record_row as __record_row  # noqa: E402
from sim.core.pilot_law import pilot_step as __pilot_step  # noqa: E402
from sim.core.rom_step import rom_step as __rom_step  # noqa: E402


def _time(fn, n: int) -> dict:
    clock = time.perf_counter_ns
    for _ in range(min(200, n)):
        fn()
    t = np.empty(n)
    for k in range(n):
        t0 = clock()
        fn()
        t[k] = clock() - t0
    return percentiles(t, 1e-3)


def _inner(fn, n: int, reps: int = 7) -> float:
    """Median over ``reps`` of (wall time of one call doing n iterations) / n [us]."""
    fn(1)
    out = []
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        fn(n)
        out.append((time.perf_counter_ns() - t0) / n * 1e-3)
    return round(float(np.median(out)), 3)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=20000)
    p.add_argument("--rom-db", default=None)
    args = p.parse_args(argv)
    from sim.core import flight as F
    from sim.scenario import load_scenario, scenarios_dir
    from tools.bench import SCENARIO, Bench, make_rom, rom_database

    n = args.n
    sc = load_scenario(scenarios_dir() / SCENARIO)
    path, _ = rom_database(args.rom_db)
    from sim.config.aircraft import load_aircraft

    rotor, info = make_rom(load_aircraft(sc.aircraft), path)
    bench = Bench(sc, "rom", rotor_model=rotor)
    out = {"database": info, "n": n, "machine": machine_info()}
    bench.fly(0.05, False)
    res = bench.fly(10.0, False)  # as tools.bench: 10 s of hover, 2000 frames
    out["frame_wall"] = percentiles(res.channel("frame_wall")[1:], 1e6)
    f = bench.flight
    k_ = f._kernel()
    ctl = k_.ctl
    n_plan = len(f.times) - 1

    def frames(count):  # fly count frames, from frame 0 again when the plan is used up
        if ctl[F.C_K] + count > n_plan:
            ctl[F.C_K] = 0
        ctl[F.C_END] = ctl[F.C_K] + count
        k_.fly()

    out["frame_resume"] = _time(lambda: frames(1), n)
    f.autopilot = bench.autopilot
    kp = f._kernel()
    ctl, k_ = kp.ctl, kp
    out["frame_resume_pilot"] = _time(lambda: frames(1), n)
    out["frame_in_block"] = _inner(lambda k: [frames(200) for _ in range(max(1, k // 200))], n)
    out["frame_in_block"] = round(out["frame_in_block"] * 200 / 200, 3)
    args = kp.args
    tb, ps, fv, act, rec, rs = args[10], args[11], args[4], args[2], args[12], args[7]
    sched = np.zeros(4)
    out["pilot_law_compiled"] = _inner(lambda k: _loop_pilot(k, tb, ps, fv.x, DT, sched), n)
    row = rec.rows[1].copy()
    out["record_row_compiled"] = _inner(lambda k: _loop_record(k, row, fv.x, fv.xdot, fv.diag, act.inc, rs,
                                                               args[8], fv.hm_rec, f.ap, rec, act.out), n)
    rot = f.rotor
    m, w, s = rot._m, rot._w, rot._s
    ap = f.ap
    a = np.zeros(3)

    def one(v):
        fn = _empty1.compile((numba.typeof(v),))
        return _time(lambda: fn(v), n)["p50"]

    out["unbox_us"] = {"none": _time(_empty0.compile(()), n)["p50"], "one_array": one(a),
                       "one_float": one(0.5), "ap": one(ap), "query_model": one(m), "query_work": one(w),
                       "rom_state": one(s)}
    pp = rot._s.p_s.copy()  # the point the flight queried last
    x9 = rot._s.x.copy()
    r0 = rot._s.r.copy()
    r = r0.copy()
    f6 = np.zeros(6)
    out["query_step_compiled"] = _inner(
        lambda k: _loop_query(k, m, w, pp, x9, rot._s.xd, rot._s.xdd, r0, r, DT, f6), n)
    out["query_point"] = pp.tolist()
    __query(m, w, pp)  # the matrices at that point for the parts below
    rz = np.zeros_like(r0)
    out["query_parts"] = {
        "tensor_weights": _inner(lambda k: _loop_tensor_weights(k, m, w, pp), n),
        "query": _inner(lambda k: _loop_query_only(k, m, w, pp), n),
        "discretise": _inner(lambda k: _loop_discretise(k, m, w, DT), n),
        "advance": _inner(lambda k: _loop_advance(k, m, w, rz), n),
        "output": _inner(lambda k: _loop_output(k, m, w, r0, np.zeros(9), f6), n),
    }
    from sim.core import state as S
    from sim.core.airframe import N_DIAG, airframe_work

    x0 = f.trim.state.copy()
    x = x0.copy()
    loads = np.asarray(f.trim.hub_loads, float).copy()
    wk = airframe_work()
    diag = np.zeros(N_DIAG)
    xdot = np.zeros(S.N_STATE)
    hm = np.zeros(14)
    z3 = np.zeros(3)
    th = float(f.trim.controls[3])
    out["airframe_frame_compiled"] = _inner(
        lambda k: _loop_airframe(k, x0, x, loads, th, f.wind, z3, ap, DT, wk, diag, xdot, z3, hm), n)
    hm0, pitch0 = rs.hm[0].copy(), act.out.copy()
    r0 = rot._s.r.copy()
    out["rom_step_compiled"] = _inner(
        lambda k: _loop_rom(k, m, w, s, hm0, pitch0, r0, float(f.cfg.main_rotor.omega), DT, rot.radius,
                            rot.param_time_constant, rot.has_a2, np.zeros(6)), n)
    from sim.controls import Actuators

    act = Actuators(f.cp, pitch=f.trim.controls)
    inc = f.trim_inceptors
    out["actuators_step"] = _time(lambda: act.step(inc[0], inc[1], inc[2], inc[3], DT, t=0.0), n)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
