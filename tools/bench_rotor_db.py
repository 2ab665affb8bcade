"""Benchmark of rotor_db: query + exact step per call, and the synthetic global fit time (prints JSON).

    python -m tools.bench_rotor_db [--repeats 5] [--steps 20000] [--no-fit] [--out FILE]

Models: (a) the global fit of the synthetic 5x5 system (9 inputs, 6 outputs, 45 states, cubic tensor
splines in 2 parameters, 4x4 basis); (b) the same structure with 6 states per input (54 states) and
7x7 cubic basis functions per quantity (random stable coefficients; the cost depends on the 16 non-zero
basis functions per point, not on the basis size). Reported per call:

* ``kernel_us``: ``query_and_step`` inside compiled code (``rotor_db.query.simulate`` over a history
  whose parameter point moves every step), i.e. what the simulator's jitted frame pays;
* ``python_call_us``: one ``query_and_step`` call from Python (adds numba's argument unboxing).

Targets: kernel query+step <= 5 us; synthetic fit <= 60 s.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

import numpy as np


def _random_db(n_states_per_input=6, n_break=5, seed=0):
    from rotor_db.bspline import clamped_knots, make_tensor_basis
    from rotor_db.model import ModelCoefficients, ModelStructure, expected_shapes
    from rotor_db.store import RotorDatabase

    rng = np.random.default_rng(seed)
    nc = n_states_per_input // 2
    nr = n_states_per_input - 2 * nc
    st = ModelStructure.shared(9, 6, nr, nc)
    kv = [clamped_knots(np.linspace(0, 0.4, n_break), 3), clamped_knots(np.linspace(-0.1, 0.1, n_break), 3)]
    basis = make_tensor_basis(kv, [3, 3])
    shapes = expected_shapes(st, basis.n_total)
    arr = {k: rng.normal(size=s) * 0.1 for k, s in shapes.items()}
    arr["beta"] += np.log(np.geomspace(0.5, 5, st.n_poles))[:, None]
    arr["omega"] = (
        np.where(st.pole_is_complex()[:, None], np.geomspace(2, 60, st.n_poles)[:, None], 0.0)
        + 0 * arr["omega"]
    )
    return RotorDatabase(
        basis=basis,
        structure=st,
        coefs=ModelCoefficients(**arr),
        param_names=("mu", "alpha"),
        param_units=("-", "rad"),
        input_names=tuple(f"u{j}" for j in range(9)),
        input_units=("-",) * 9,
        output_names=tuple(f"y{i}" for i in range(6)),
        output_units=("-",) * 6,
    )


def _bench_query(db, repeats, n_steps):
    from rotor_db.query import make_query, query_and_step, simulate

    m, w = make_query(db)
    ni, no, ns = db.structure.n_inputs, db.structure.n_outputs, db.structure.n_states
    lo, hi = db.basis.lo, db.basis.hi
    s = np.linspace(0, 1, n_steps)
    P = lo + (hi - lo) * np.column_stack([0.5 + 0.45 * np.sin(7 * s), 0.5 + 0.45 * np.cos(5 * s)])
    rng = np.random.default_rng(1)
    X = 0.01 * rng.normal(size=(n_steps, ni))
    Xd = np.zeros_like(X)
    F = np.zeros((n_steps, no))
    r = np.zeros(ns)
    dt = 0.01
    simulate(m, w, P[:10], X[:10], Xd[:10], Xd[:10], r, dt, F[:10])  # compile / load cache
    kern = []
    for _ in range(repeats):
        r[:] = 0.0
        t0 = time.perf_counter()
        status = simulate(m, w, P, X, Xd, Xd, r, dt, F)
        kern.append((time.perf_counter() - t0) / n_steps * 1e6)
        assert status == 0, status
    f = np.zeros(no)
    x = X[0].copy()
    query_and_step(m, w, P[0], x, x, x, x, r, dt, f)
    pyc = []
    n_py = max(1000, n_steps // 10)
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(n_py):
            query_and_step(m, w, P[k], x, x, x, x, r, dt, f)
        pyc.append((time.perf_counter() - t0) / n_py * 1e6)
    return {
        "n_states": ns,
        "n_inputs": ni,
        "n_outputs": no,
        "n_basis": int(db.basis.n_total),
        "n_nonzero_basis": int(db.basis.n_nonzero),
        "degree": db.basis.degree.tolist(),
        "kernel_us": {"median": float(np.median(kern)), "min": float(np.min(kern)), "all": kern},
        "python_call_us": {"median": float(np.median(pyc)), "min": float(np.min(pyc))},
        "steps_per_repeat": n_steps,
        "repeats": repeats,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--no-fit", action="store_true", help="skip the fit timing (uses a random model for (a))")
    ap.add_argument("--out", help="also write the JSON here")
    args = ap.parse_args(argv)
    from rotor_db.fit import FitConfig, fit_global, fit_sequential
    from rotor_db.synthetic import SyntheticSystem

    out = {"benchmark": "rotor_db", "python": platform.python_version(), "machine": platform.machine()}
    if not args.no_fit:
        data = SyntheticSystem().data()
        t0 = time.perf_counter()
        res = fit_global(data, FitConfig(orders=((1, 2),), degree=3))
        t_fit = time.perf_counter() - t0
        t0 = time.perf_counter()
        fit_sequential(data, FitConfig(orders=((1, 2),), degree=3))
        t_seq = time.perf_counter() - t0
        out["fit"] = {
            "case": "synthetic 5x5 grid, 9 inputs, 6 outputs, 20 frequencies, 1 real + 2 pairs, cubic 4x4",
            "global_fit_s": t_fit,
            "init_vf_s": res.db.metrics["init_time_s"],
            "nfev": res.db.metrics["nfev"],
            "sequential_fit_s": t_seq,
            "target_s": 60.0,
            "train_J_ave": res.db.metrics["J_ave"],
            "train_rel_err_max": res.db.metrics["rel_err_max"],
        }
        db_a = res.db
    else:
        db_a = _random_db(5, 2)
    key_a = "query_step_fitted_45_states_4x4" if not args.no_fit else "query_step_random_45_states_4x4"
    out[key_a] = _bench_query(db_a, args.repeats, args.steps)
    out["query_step_54_states_7x7"] = _bench_query(_random_db(6, 5), args.repeats, args.steps)
    out["target_kernel_us"] = 5.0
    text = json.dumps(out, indent=2)
    print(text)
    if args.out:
        from rotor_db.atomic import atomic_write_text

        atomic_write_text(args.out, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
