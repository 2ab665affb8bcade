"""Shared fixtures: the synthetic parametric system and its global fit (fitted once per session)."""

import numpy as np
import pytest

from rotor_db.fit import FitConfig, blas_threads, fit_global
from rotor_db.synthetic import SyntheticSystem


@pytest.fixture(scope="session", autouse=True)
def _single_thread_blas():
    """Small dense algebra everywhere here: a threaded BLAS only spins on the shared 2-core machine."""
    with blas_threads(1):
        yield


@pytest.fixture(scope="session")
def synthetic():
    return SyntheticSystem()


@pytest.fixture(scope="session")
def synthetic_data(synthetic):
    return synthetic.data()


@pytest.fixture(scope="session")
def global_fit(synthetic_data):
    return fit_global(synthetic_data, FitConfig(orders=((1, 2),), degree=3))


@pytest.fixture(scope="session")
def db(global_fit):
    return global_fit.db


@pytest.fixture(scope="session")
def offgrid_points(synthetic):
    """The 4x4 cell midpoints of the 5x5 training grid plus a few seeded random interior points."""
    (a0, a1), (b0, b1) = synthetic.envelope
    g0, g1 = np.linspace(a0, a1, 5), np.linspace(b0, b1, 5)
    mid = [(0.5 * (g0[i] + g0[i + 1]), 0.5 * (g1[k] + g1[k + 1])) for i in range(4) for k in range(4)]
    rng = np.random.default_rng(7)
    rnd = np.column_stack([rng.uniform(a0, a1, 8), rng.uniform(b0, b1, 8)])
    return np.vstack([np.array(mid), rnd])
