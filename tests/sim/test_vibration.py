"""N/rev measures of a periodic solution against hand-made signals with known harmonics."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.vibration import harmonic_amplitudes, reference_mass_per_length, vibration_measures


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 8), st.floats(-5, 5), st.floats(-5, 5), st.floats(-3, 3))
def test_harmonic_amplitude(k, a, b, c0):
    psi = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    x = c0 + a * np.cos(k * psi) + b * np.sin(k * psi) + 0.7 * np.cos((k + 1) * psi)
    assert harmonic_amplitudes(x, k) == pytest.approx(math.hypot(a, b), abs=1e-10)


def test_harmonic_amplitude_rejects_unresolved():
    with pytest.raises(ValueError, match="harmonic 36"):
        harmonic_amplitudes(np.zeros(72), 36)


def test_measures_of_known_loads():
    nb, om, R, m0 = 4, 44.4, 4.91, 6.46
    fs, ms = m0 * om**2 * R**2, m0 * om**2 * R**3
    psi = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    amp4 = np.array([3.0, 4.0, 12.0, 1.0, 2.0, 2.0]) * np.array([fs, fs, fs, ms, ms, ms]) * 1e-4
    hub = 100.0 + amp4[None, :] * np.cos(4 * psi + 0.3)[:, None] + 50.0 * np.cos(8 * psi)[:, None]
    root = np.zeros((72, nb, 6))
    root[:, 0, 2] = 0.02 * fs * np.sin(psi) + 0.01 * fs * np.cos(2 * psi)
    root[:, 0, 4] = 0.004 * ms * np.cos(psi)
    vm = vibration_measures(SimpleNamespace(hub=hub, root=root), nb, om, R, m0)
    np.testing.assert_allclose(vm.hub_nbrev_nd, amp4 / np.array([fs, fs, fs, ms, ms, ms]), rtol=1e-10)
    assert vm.J == pytest.approx(1e-4 * (13.0 + 3.0), rel=1e-10)  # |(3,4,12)| + |(1,2,2)|
    assert vm.root_1p == pytest.approx(0.02 + 0.004, rel=1e-10)
    assert vm.root_2p == pytest.approx(0.01, rel=1e-10)


def test_reference_mass_is_the_uniform_blades():
    """m0 of the uniform Bo-105 blade is its configured mass per length ([blade] mass_per_length_kg_m)."""
    import tomllib

    from sim.config.aircraft import default_aircraft_path, load_aircraft

    m = tomllib.loads(default_aircraft_path().read_text())["blade"]["mass_per_length_kg_m"]
    assert reference_mass_per_length(load_aircraft()) == pytest.approx(m, rel=1e-12)
