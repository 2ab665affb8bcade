"""Tensor b-splines: against scipy's BSpline, partition of unity, knot handling, clamping (hypothesis)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from rotor_db.bspline import (
    basis_funs,
    basis_matrix,
    clamp_points,
    clamped_knots,
    find_span,
    make_tensor_basis,
    second_difference_penalty,
    tensor_design,
    validate_knots,
)


@st.composite
def knot_case(draw):
    degree = draw(st.integers(0, 5))
    n_int = draw(st.integers(0, 6))
    lo = draw(st.floats(-100, 100))
    width = draw(st.floats(1e-3, 100))
    fr = sorted(set(draw(st.lists(st.floats(0.01, 0.99), min_size=n_int, max_size=n_int))))
    bp = [lo] + [lo + f * width for f in fr] + [lo + width]
    bp = np.unique(bp)
    return degree, clamped_knots(bp, degree), bp


@settings(max_examples=60, deadline=None)
@given(knot_case(), st.lists(st.floats(0, 1), min_size=1, max_size=20))
def test_partition_of_unity_and_scipy(case, fr):
    degree, t, bp = case
    x = bp[0] + np.asarray(fr) * (bp[-1] - bp[0])
    M = basis_matrix(t, degree, x)
    assert np.allclose(M.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(M >= -1e-14)
    ref = BSpline.design_matrix(np.clip(x, t[degree], t[-degree - 1]), t, degree).toarray()
    assert np.allclose(M, ref, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(knot_case(), st.floats(0, 1))
def test_derivatives_match_scipy(case, f):
    degree, t, bp = case
    x = np.array([bp[0] + f * (bp[-1] - bp[0])])
    c = np.linspace(-1, 2, t.size - degree - 1) ** 2
    spl = BSpline(t, c, degree)
    for d in range(1, degree + 1):
        got = basis_matrix(t, degree, x, deriv=d) @ c
        want = spl.derivative(d)(x)
        h = np.min(np.diff(np.unique(t)))
        scale = np.abs(c).max() * (2.0 * degree / h) ** d  # size of a d-th derivative on this mesh
        assert np.allclose(got, want, rtol=1e-9, atol=1e-11 * scale), (d, got, want)
    assert np.all(basis_matrix(t, degree, x, deriv=degree + 1) == 0.0)


@settings(max_examples=40, deadline=None)
@given(knot_case(), st.floats(1e-6, 1e3))
def test_clamping_never_extrapolates(case, beyond):
    degree, t, bp = case
    lo, hi = bp[0], bp[-1]
    below, above = basis_matrix(t, degree, [lo - beyond]), basis_matrix(t, degree, [hi + beyond])
    assert np.array_equal(below, basis_matrix(t, degree, [lo]))
    assert np.array_equal(above, basis_matrix(t, degree, [hi]))
    # clamped ends take the end coefficients
    assert below[0, 0] == pytest.approx(1.0) and above[0, -1] == pytest.approx(1.0)
    tb = make_tensor_basis([t], [degree])
    pc, mask = clamp_points(tb, [[lo - beyond], [0.5 * (lo + hi)], [hi + beyond]])
    assert mask[:, 0].tolist() == [True, False, True]
    assert pc[0, 0] == lo and pc[2, 0] == hi


@settings(max_examples=40, deadline=None)
@given(knot_case(), st.floats(0, 1))
def test_kernel_span_and_values(case, f):
    """The jitted span search and A2.2 values against the dense (A2.3) path."""
    degree, t, bp = case
    x = bp[0] + f * (bp[-1] - bp[0])
    span = find_span(t, degree, x)
    assert t[span] <= x <= t[span + 1]
    assert t[span] < t[span + 1]
    out = np.zeros(degree + 1)
    basis_funs(t, degree, span, x, np.zeros(degree + 1), np.zeros(degree + 1), out)
    dense = basis_matrix(t, degree, [x])[0]
    assert np.allclose(out, dense[span - degree : span + 1], atol=1e-13)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 3), st.integers(0, 3), st.lists(st.floats(0, 1), min_size=2, max_size=2))
def test_tensor_partition_and_ordering(d0, d1, f):
    t0 = clamped_knots([0.0, 0.2, 1.0], d0)
    t1 = clamped_knots([-1.0, 0.5, 1.0, 2.0], d1)
    tb = make_tensor_basis([t0, t1], [d0, d1])
    p = np.array([[f[0], -1.0 + 3.0 * f[1]]])
    M = tensor_design(tb, p)
    assert M.shape == (1, tb.n_total)
    assert M.sum() == pytest.approx(1.0, abs=1e-12)
    # C order: last parameter fastest
    m0 = basis_matrix(t0, d0, p[:, 0])[0]
    m1 = basis_matrix(t1, d1, p[:, 1])[0]
    assert np.allclose(M[0], np.kron(m0, m1))
    assert np.count_nonzero(M) <= tb.n_nonzero


def test_penalty_annihilates_linear_functions():
    t = clamped_knots([0.0, 0.3, 0.6, 1.0], 3)
    tb = make_tensor_basis([t, t], [3, 3])
    D = second_difference_penalty(tb)
    # coefficients linear in the index along each parameter have zero second differences ...
    i = np.arange(t.size - 4, dtype=float)
    c = np.add.outer(2.0 * i, -3.0 * i).ravel() + 1.0
    assert np.allclose(D @ c, 0.0, atol=1e-12)
    # ... a curved one does not
    assert np.max(np.abs(D @ np.add.outer(i**2, 0 * i).ravel())) == pytest.approx(2.0)
    assert D.shape[0] > 0


@pytest.mark.parametrize(
    "bad, msg",
    [
        (([0.0, 1.0, 1.0], 1), "strictly increasing"),
        (([0.0], 3), "at least 2"),
        (([0.0, np.nan], 3), "finite"),
    ],
)
def test_bad_breakpoints(bad, msg):
    with pytest.raises(ValueError, match=msg):
        clamped_knots(*bad)


def test_bad_knot_vectors_are_named():
    with pytest.raises(ValueError, match=r"knots\[1\].*clamped"):
        make_tensor_basis([clamped_knots([0, 1], 2), np.array([0, 0, 0.5, 1, 1, 1.0])], [2, 2])
    with pytest.raises(ValueError, match="non-decreasing"):
        validate_knots([0, 0, 1, 0.5, 1, 1], 1)
    with pytest.raises(ValueError, match="multiplicity"):
        validate_knots([0, 0, 0.5, 0.5, 1, 1], 1)
