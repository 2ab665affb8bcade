"""The trim solver on problems with known solutions."""

import numpy as np
import pytest

from sim.solvers import newton_solve


def test_linear_system_converges_in_one_newton_step():
    A = np.array([[3.0, 1.0], [1.0, 2.0]])
    b = np.array([9.0, 8.0])
    res = newton_solve(lambda x: A @ x - b, [0.0, 0.0], steps=1e-6, tol=1e-10)
    assert res.converged and res.method == "newton"
    assert np.allclose(res.x, np.linalg.solve(A, b), atol=1e-9)


def test_rosenbrock_like_nonlinear_system():
    # roots of (x^2 + y^2 - 4, x - y^3): analytic check by substitution
    f = lambda z: np.array([z[0] ** 2 + z[1] ** 2 - 4.0, z[0] - z[1] ** 3])
    res = newton_solve(f, [1.0, 1.0], steps=1e-7, tol=1e-12)
    assert res.converged
    x, y = res.x
    assert x == pytest.approx(y**3, abs=1e-10) and x * x + y * y == pytest.approx(4.0, abs=1e-10)


def test_no_solution_reports_failure():
    # x^2 + 1 = 0 has no real root
    res = newton_solve(lambda z: np.array([z[0] ** 2 + 1.0]), [0.3], steps=1e-6, tol=1e-8, max_iter=10)
    assert not res.converged
    assert "no convergence" in res.message
    assert res.norm >= 1.0 - 1e-9


def test_bounds_respected():
    res = newton_solve(lambda z: np.array([z[0] - 5.0]), [0.0], steps=1e-6, lower=[-1.0], upper=[2.0])
    assert not res.converged and res.x[0] <= 2.0 + 1e-12
