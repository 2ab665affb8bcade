"""``tools.power_budget``: the textbook estimates it sets the model's power against."""

from __future__ import annotations

import math

import pytest


def test_glauert_induced_velocity():
    from tools.power_budget import glauert_induced_velocity

    T, rho, A = 21500.0, 1.225, math.pi * 4.91**2
    assert glauert_induced_velocity(T, rho, A, 0.0, 0.0) == pytest.approx(math.sqrt(T / (2 * rho * A)))
    v = glauert_induced_velocity(T, rho, A, 50.0, 3.0)
    assert 2 * rho * A * v * math.hypot(50.0, 3.0 + v) == pytest.approx(T, rel=1e-9)
    assert v == pytest.approx(T / (2 * rho * A * 50.0), rel=0.1)  # high speed: T / (2 rho A V)
