"""CIFER cost and error metrics against the values tabulated in reference/rotor-models.md §2."""

import numpy as np
import pytest

from rotor_db.metrics import cifer_cost, coherence_weight, max_error, relative_error


def test_cifer_cost_table_values():
    H = np.exp(1j * np.linspace(0, 3, 20)) * np.linspace(1, 5, 20)
    assert cifer_cost(H * 10 ** (2.24 / 20), H) == pytest.approx(100.35, rel=1e-3)  # 2.24 dB uniform
    assert cifer_cost(H * np.exp(1j * np.radians(16.9)), H) == pytest.approx(99.7, rel=2e-3)  # 16.9 deg
    both = H * 10 ** (1 / 20) * np.exp(1j * np.radians(5))
    assert cifer_cost(both, H) == pytest.approx(28.7, rel=2e-3)
    assert cifer_cost(H, H) == pytest.approx(0.0, abs=1e-20)
    # phase differences wrap: 350 deg is -10 deg
    assert cifer_cost(H * np.exp(1j * np.radians(350)), H) == pytest.approx(20 * 0.01745 * 100, rel=1e-9)


def test_coherence_weight():
    assert coherence_weight(1.0) == pytest.approx(0.998, abs=1e-3)
    assert coherence_weight(0.6) == pytest.approx(0.51, abs=5e-3)


def test_relative_and_max_error():
    a = np.array([[3.0, 4.0]])
    assert relative_error(a * 1.1, a)[0] == pytest.approx(0.1)
    assert max_error(a + [0.0, 0.4], a)[0] == pytest.approx(0.1)
