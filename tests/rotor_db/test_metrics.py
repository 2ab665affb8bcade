"""CIFER cost and error metrics against the values tabulated in docs/identification.md (Tischler and
Remple 2012, Eq. 12.23)."""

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


# ------------------------------------------------------------------ linearity coherence and the gated cost
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_cplx = st.complex_numbers(min_magnitude=1e-6, max_magnitude=1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(h=_cplx, g=_cplx, a=st.floats(0.1, 10.0), r=st.floats(0.1, 0.9))
def test_amplitude_coherence_is_the_two_record_coherence(h, g, a, r):
    from rotor_db.metrics import amplitude_coherence

    b = r * a
    got = float(amplitude_coherence(h, g, a, b))
    # the textbook estimate over two records x_k = k, y_k = k H_k: |sum x* y|^2 / (sum |x|^2 sum |y|^2)
    x = np.array([a, b])
    y = np.array([a * h, b * g])
    ref = abs(np.vdot(x, y)) ** 2 / (np.vdot(x, x).real * np.vdot(y, y).real)
    assert got == pytest.approx(ref, rel=1e-9, abs=1e-12)
    assert -1e-12 <= got <= 1.0 + 1e-12
    assert float(amplitude_coherence(h, h, a, b)) == pytest.approx(1.0, rel=1e-12)


def test_amplitude_coherence_of_a_sign_flip_and_of_zeros():
    from rotor_db.metrics import amplitude_coherence

    assert float(amplitude_coherence(1.0 + 1j, -1.0 - 1j, 1.0, 0.5)) == pytest.approx(0.36, rel=1e-12)
    assert float(amplitude_coherence(0.0, 0.0, 1.0, 0.5)) == 1.0


def test_gated_cost_weights_and_leaves_out_incoherent_points():
    from rotor_db.metrics import cifer_cost_gated

    H = np.exp(1j * np.linspace(0.0, 2.0, 20)) * np.linspace(1.0, 3.0, 20)
    Hf = H * 10 ** (2.24 / 20)
    J, n = cifer_cost_gated(Hf, H, np.ones(20))
    assert n == 20 and J == pytest.approx(cifer_cost(Hf, H, weight=coherence_weight(1.0)), rel=1e-12)
    # a point with a 40 dB error but coherence 0.5 is left out: the cost is that of the others
    Hbad = Hf.copy()
    Hbad[3] *= 100.0
    g2 = np.ones(20)
    g2[3] = 0.5
    J2, n2 = cifer_cost_gated(Hbad, H, g2)
    assert n2 == 19 and J2 == pytest.approx(J, rel=1e-9)
    Jn, nn = cifer_cost_gated(Hf, H, np.zeros(20))
    assert nn == 0 and np.isnan(Jn)
