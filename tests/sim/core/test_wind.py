"""Dryden turbulence: deterministic given the seed, the specified variances and correlations."""

import math

import numpy as np
import pytest

from sim.core.wind import dryden_noise, dryden_params, dryden_step, milf8785c_low_altitude


def simulate(dp, V, dt, n, seed=1):
    noise = dryden_noise(seed, n)
    xt = np.zeros(5)
    out = np.empty(3)
    y = np.empty((n, 3))
    for k in range(n):
        dryden_step(xt, V, dt, noise[k], dp, out)
        y[k] = out
    return y


def numpy_twin(dp, V, dt, noise):
    """Exact discretisation by the matrix exponential and the Van Loan covariance, from scipy."""
    from scipy.linalg import cholesky, expm

    n = noise.shape[0]
    y = np.zeros((n, 3))
    Tu = dp.length[0] / V
    e = math.exp(-dt / Tu)
    xu = 0.0
    for k in range(n):
        xu = e * xu + dp.sigma[0] * math.sqrt(1 - e * e) * noise[k, 0]
        y[k, 0] = xu
    for j in (1, 2):
        Tj = dp.length[j] / V
        kk = dp.sigma[j] * math.sqrt(Tj)
        A = np.array([[-1.0, 0.0], [1.0, -1.0]]) / Tj
        B = np.array([[kk / Tj], [0.0]])
        M = np.block([[-A, B @ B.T], [np.zeros((2, 2)), A.T]]) * dt
        E = expm(M)
        Phi = E[2:, 2:].T
        Q = Phi @ E[:2, 2:]
        L = cholesky(Q, lower=True)
        x = np.zeros(2)
        for k in range(n):
            x = Phi @ x + L @ noise[k, 2 * j - 1: 2 * j + 1]
            y[k, j] = math.sqrt(3) * x[0] + (1 - math.sqrt(3)) * x[1]
    return y


def test_kernel_matches_numpy_twin():
    dp = dryden_params(1.5, 1.2, 0.9, 200.0, 150.0, 60.0)
    V, dt, n = 40.0, 0.01, 400
    y = simulate(dp, V, dt, n, seed=7)
    ref = numpy_twin(dp, V, dt, dryden_noise(7, n))
    np.testing.assert_allclose(y, ref, rtol=1e-9, atol=1e-12)


def test_deterministic_given_seed_and_different_across_seeds():
    dp = milf8785c_low_altitude(100.0, 15.0)
    a = simulate(dp, 30.0, 0.005, 500, seed=3)
    b = simulate(dp, 30.0, 0.005, 500, seed=3)
    c = simulate(dp, 30.0, 0.005, 500, seed=4)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_variances_and_u_correlation_match_dryden():
    # short scale lengths so that many correlation lengths fit in a fast test
    dp = dryden_params(2.0, 1.5, 1.0, 20.0, 20.0, 10.0)
    V, dt, n = 20.0, 0.02, 200_000
    y = simulate(dp, V, dt, n, seed=11)
    std = y.std(axis=0)
    np.testing.assert_allclose(std, [2.0, 1.5, 1.0], rtol=0.03)
    # u: R(xi) = sigma^2 exp(-xi/L); v: R(xi) = sigma^2 (1 - xi/(2L)) exp(-xi/L)
    lag = 50  # xi = V dt lag = 20 m = L
    ru = np.mean(y[:-lag, 0] * y[lag:, 0]) / std[0] ** 2
    rv = np.mean(y[:-lag, 1] * y[lag:, 1]) / std[1] ** 2
    assert ru == pytest.approx(math.exp(-1.0), abs=0.04)
    assert rv == pytest.approx(0.5 * math.exp(-1.0), abs=0.04)
    # independent axes
    assert abs(np.corrcoef(y[:, 1], y[:, 2])[0, 1]) < 0.02


def test_milf8785c_low_altitude_values():
    dp = milf8785c_low_altitude(500 * 0.3048, 30 * 0.5144)
    h = 500.0
    den = 0.177 + 0.000823 * h
    assert dp.length[2] == pytest.approx(500 * 0.3048)
    assert dp.length[0] == pytest.approx(h / den**1.2 * 0.3048)
    assert dp.sigma[2] == pytest.approx(0.1 * 30 * 0.5144)
    assert dp.sigma[0] == pytest.approx(dp.sigma[2] / den**0.4)
    with pytest.raises(ValueError, match="1000 ft"):
        milf8785c_low_altitude(400.0, 10.0)
    with pytest.raises(ValueError, match="scale lengths"):
        dryden_params(1, 1, 1, 0, 1, 1)


def test_steady_wind_from_the_north_blows_south():
    from sim.core.wind import steady_wind_ned

    np.testing.assert_allclose(steady_wind_ned(10.0, 0.0), [-10.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(steady_wind_ned(10.0, math.pi / 2, vertical=2.0), [0.0, -10.0, -2.0],
                               atol=1e-12)
    with pytest.raises(ValueError, match="steady_wind_ned"):
        steady_wind_ned(-1.0, 0.0)
