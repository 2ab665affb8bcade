"""Query and exact step kernels against slow NumPy twins and python-control ``forced_response``."""

import os
import subprocess
import sys

import control
import numpy as np
import pytest
from scipy.linalg import expm

from rotor_db.query import (
    STATUS_BAD_DT,
    STATUS_BAD_INPUT,
    STATUS_NAN_P,
    make_query,
    query,
    query_and_step,
    simulate,
    status_message,
    step,
)


def _twin_step(A, B, r, u0, u1, dt):
    """Exact FOH step by the matrix exponential of the augmented system [[A, B, 0], [0, 0, I], [0, 0, 0]]."""
    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A
    M[:n, n : n + m] = B
    M[n : n + m, n + m :] = np.eye(m)
    E = expm(M * dt)
    return E[:n, :n] @ r + E[:n, n : n + m] @ u0 + E[:n, n + m :] @ ((u1 - u0) / dt)


@pytest.fixture(scope="module")
def qm(db):
    return make_query(db)


def test_query_matches_numpy_twin(db, qm):
    m, w = qm
    rng = np.random.default_rng(3)
    lo, hi = db.basis.lo, db.basis.hi
    worst = 0.0
    for _ in range(20):
        p = lo + rng.uniform(size=2) * (hi - lo)
        assert query(m, w, p) == 0
        M = db.matrices(p)
        for key in ("C", "A0", "A1", "A2", "f0", "x0", "sigma"):
            worst = max(worst, np.max(np.abs(getattr(w, key) - M[key])) / max(1.0, np.max(np.abs(M[key]))))
        assert np.allclose(
            np.where(db.structure.pole_is_complex(), w.omega, 0.0),
            np.where(db.structure.pole_is_complex(), M["omega"], 0.0),
            rtol=1e-13,
            atol=1e-13,
        )
    print(f"\n[query vs NumPy twin] max relative difference {worst:.2e}")
    assert worst < 1e-12


def test_query_clamps_and_flags(db, qm):
    m, w = qm
    lo, hi = db.basis.lo, db.basis.hi
    assert query(m, w, np.array([hi[0] + 1.0, 0.5 * (lo[1] + hi[1])])) == 0b01
    C_hi = w.C.copy()
    assert query(m, w, np.array([hi[0], 0.5 * (lo[1] + hi[1])])) == 0
    assert np.array_equal(C_hi, w.C)  # clamped, not extrapolated
    assert query(m, w, np.array([lo[0] - 5.0, lo[1] - 1.0])) == 0b11
    assert np.array_equal(w.p, lo)
    assert query(m, w, np.array([np.nan, 0.0])) == STATUS_NAN_P
    assert "alpha" in status_message(0b10, db.param_names)
    assert "NaN" in status_message(STATUS_NAN_P)


@pytest.mark.parametrize("dt", [1e-6, 1e-3, 0.01, 0.05, 0.5])
def test_step_matches_expm_twin(db, qm, dt):
    """Both the series (|mu dt| < 0.1) and the closed-form branches of phi1, phi2."""
    m, w = qm
    p = np.array([0.17, -0.03])
    query(m, w, p)
    M = db.matrices(p)
    rng = np.random.default_rng(int(dt * 1e6))
    r = rng.normal(size=db.structure.n_states)
    u0, u1 = rng.normal(size=9), rng.normal(size=9)
    want = _twin_step(M["A"], M["B"], r, u0, u1, dt)
    got = r.copy()
    assert step(m, w, got, u0, u1, dt) == 0
    err = np.max(np.abs(got - want)) / np.max(np.abs(want))
    print(f"\n[step dt={dt:g}] relative difference to expm twin {err:.2e}")
    assert err < 1e-10


def test_simulation_matches_forced_response(db, qm):
    """A 2 s history at fixed p: our exact-FOH stepping vs python-control (which also holds the input
    linearly between samples), outputs including A0 and the trim offsets."""
    m, w = qm
    p = np.array([0.31, 0.04])
    M = db.matrices(p)
    dt = 0.01
    t = np.arange(0, 2.0 + dt / 2, dt)
    rng = np.random.default_rng(5)
    X = M["x0"][None, :] + 0.1 * np.sin(np.outer(t, rng.uniform(1, 20, 9)) + rng.uniform(0, 6, 9))
    zeros = np.zeros_like(X)
    sys_ = control.ss(M["A"], M["B"], M["C"], M["A0"])
    resp = control.forced_response(sys_, T=t, U=(X - M["x0"]).T, X0=np.zeros(M["A"].shape[0]))
    F = np.zeros((t.size, 6))
    r = np.zeros(M["A"].shape[0])
    status = simulate(m, w, np.tile(p, (t.size, 1)), X, zeros, zeros, r, dt, F)
    assert status == 0
    want = resp.outputs.T + M["f0"][None, :]
    err = np.max(np.abs(F - want)) / np.max(np.abs(want - M["f0"]))
    print(f"\n[simulate vs control.forced_response, 201 steps] relative difference {err:.2e}")
    assert err < 1e-10


def test_query_and_step_output_terms(db, qm):
    """f = f0 + A0 dx + A1 xd + A2 xdd + C r with the state before the update."""
    m, w = qm
    p = np.array([0.05, 0.09])
    M = db.matrices(p)
    rng = np.random.default_rng(9)
    x, xn, xd, xdd = (rng.normal(size=9) for _ in range(4))
    r = rng.normal(size=db.structure.n_states)
    r0 = r.copy()
    f = np.zeros(6)
    assert query_and_step(m, w, p, x, xn, xd, xdd, r, 0.02, f) == 0
    want = M["f0"] + M["A0"] @ (x - M["x0"]) + M["A1"] @ xd + M["A2"] @ xdd + M["C"] @ r0
    assert np.allclose(f, want, rtol=1e-12, atol=1e-12)
    assert np.allclose(
        r, _twin_step(M["A"], M["B"], r0, x - M["x0"], xn - M["x0"], 0.02), rtol=1e-10, atol=1e-12
    )


def test_kernel_status_codes(qm):
    m, w = qm
    p = np.array([0.1, 0.0])
    x = np.zeros(9)
    r = np.zeros(45)
    f = np.zeros(6)
    assert query_and_step(m, w, p, x, x, x, x, r, 0.0, f) == STATUS_BAD_DT
    assert query_and_step(m, w, p, x, x, x, x, r, np.nan, f) == STATUS_BAD_DT
    bad = x.copy()
    bad[4] = np.inf
    assert query_and_step(m, w, p, bad, x, x, x, r, 0.01, f) == STATUS_BAD_INPUT
    assert query_and_step(m, w, np.array([np.nan, 0.0]), x, x, x, x, r, 0.01, f) == STATUS_NAN_P


def test_kernels_in_pure_python(tmp_path, db):
    """The same twin checks with NUMBA_DISABLE_JIT=1 so coverage sees the kernel source."""
    path = tmp_path / "db.npz"
    db.save(path)
    code = f"""
import numpy as np
from scipy.linalg import expm
from rotor_db.store import RotorDatabase
from rotor_db.query import make_query, query, step
db = RotorDatabase.load({str(path)!r}); m, w = make_query(db)
p = np.array([0.2, 0.01]); assert query(m, w, p) == 0; M = db.matrices(p)
assert np.allclose(w.C, M["C"], atol=1e-12)
r = np.ones(45); u0 = np.ones(9); u1 = 2 * u0
step(m, w, r, u0, u1, 0.01)
n = 45; Ma = np.zeros((63, 63)); Ma[:n, :n] = M["A"]; Ma[:n, n:n+9] = M["B"]; Ma[n:n+9, n+9:] = np.eye(9)
E = expm(Ma * 0.01); ref = E[:n, :n] @ np.ones(45) + E[:n, n:n+9] @ u0 + E[:n, n+9:] @ ((u1 - u0) / 0.01)
assert np.allclose(r, ref, rtol=1e-10), abs(r - ref).max()
print("ok")
"""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=os.getcwd())
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_no_allocation_per_step(tmp_path, db):
    """NRT allocation counter: a 10-step and a 1000-step ``simulate`` call allocate the same (only the
    argument boxing at entry), so ``query_and_step`` allocates nothing per frame inside compiled code."""
    path = tmp_path / "db.npz"
    db.save(path)
    code = f"""
import numpy as np
from numba.core.runtime import rtsys
from rotor_db.store import RotorDatabase
from rotor_db.query import make_query, simulate
db = RotorDatabase.load({str(path)!r}); m, w = make_query(db)
def run(n, count=True):
    P = np.tile([0.1, 0.0], (n, 1)); P[:, 0] += np.linspace(0, 0.25, n)
    X = np.zeros((n, 9)); F = np.zeros((n, 6)); r = np.zeros(45)
    a = rtsys.get_allocation_stats().alloc if count else 0
    simulate(m, w, P, X, X, X, r, 0.01, F)
    return rtsys.get_allocation_stats().alloc - a
run(3, count=False)  # the runtime (and its counters) start with the first compiled call
print(run(10), run(1000))
"""
    env = dict(os.environ, NUMBA_NRT_STATS="1", PYTHONPATH=os.getcwd())
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    n10, n1000 = map(int, out.stdout.split())
    print(f"\n[allocations] simulate(10 steps): {n10}, simulate(1000 steps): {n1000}")
    assert n10 == n1000


def test_python_wrapper_turns_status_into_errors(db):
    from rotor_db.query import RotorQuery

    q = RotorQuery(db)
    assert q.query([0.1, 0.0]) == 0
    assert q.query([0.1, 1.0]) == 0b10
    with pytest.raises(ValueError, match="p has shape \\(3,\\), expected \\(2,\\)"):
        q.query([0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="parameter point contains NaN"):
        q.query([np.nan, 0.0])
    r, f, x = np.zeros(45), np.zeros(6), np.zeros(9)
    with pytest.raises(ValueError, match="time step dt must be finite and > 0"):
        q.query_and_step([0.1, 0.0], x, x, x, x, r, -0.01, f)
    with pytest.raises(ValueError, match="state r must be a float64 array of shape \\(45,\\)"):
        q.query_and_step([0.1, 0.0], x, x, x, x, np.zeros(44), 0.01, f)
    with pytest.raises(ValueError, match="xd has shape \\(8,\\), expected \\(9,\\)"):
        q.query_and_step([0.1, 0.0], x, x, x[:8], x, r, 0.01, f)
    assert q.query_and_step([0.1, 0.0], x, x, x, x, r, 0.01, f) == 0
