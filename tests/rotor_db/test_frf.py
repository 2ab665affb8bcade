"""FRF extraction from time histories: design, exact projection of an analytic response, transient
removal, linearity checks and bad input."""

import numpy as np
import pytest

from rotor_db.frf import crest_factor, design_multisine, extract_frf, linearity_check, window_length

A = np.array([[1.0, 2.0, 3.0], [0.5, 4.0, 6.0]])
G = np.array([[1.0, -2.0, 3.0], [2.0, 1.0, 1.0]])


def _response(design, t, quad=0.0, transient=5.0):
    """Exact steady-state output of y_ij = g/(s + a) driven by the multisine, plus a decaying
    transient and an optional static quadratic nonlinearity on the output."""
    y = np.zeros((2, t.size))
    for i in range(2):
        for j in range(3):
            H = G[i, j] / (1j * design.omega[j] + A[i, j])
            arg = design.omega[j][:, None] * t + design.phases[j][:, None]
            y[i] += design.scale[j] * np.sum(np.real(H[:, None] * np.exp(1j * arg)), axis=0)
        y[i] += transient * np.exp(-3.0 * t) * np.cos(2.0 * t)
    return y + quad * y**2


@pytest.fixture(scope="module")
def design():
    dt = 0.01
    T = window_length(1.0, 3, rel_tol=0.05, fundamental_period=0.2, dt=dt)
    return design_multisine(
        3, np.geomspace(1.0, 30.0, 8), T, dt, amplitude=[1.0, 2.0, 0.5], fundamental_period=0.2
    )


def test_design_lines(design):
    lines = design.lines
    assert len(set(lines.ravel().tolist())) == lines.size  # no two inputs share a line
    assert np.all(lines % 3 == np.arange(3)[:, None])
    per = round(design.T / 0.2)
    assert abs(design.T / 0.2 - per) < 1e-9  # whole rotor periods
    assert np.all(lines % per != 0)  # rotor harmonics left free
    assert np.allclose(design.omega[:, 0], 1.0, rtol=0.05)
    t = np.arange(design.n_samples) * design.dt
    u = design.signal(t)
    assert np.allclose(np.max(np.abs(u), axis=1), [1.0, 2.0, 0.5])
    # whole periods of every line: the signal is periodic in T
    assert np.allclose(design.signal(t + design.T), u, atol=1e-9)
    cf = [crest_factor(x) for x in u]
    print(f"\n[multisine] T = {design.T} s, crest factors {np.round(cf, 2).tolist()}")
    assert max(cf) < 4.0


def test_extraction_is_exact_after_transient(design):
    t = np.arange(3 * design.n_samples) * design.dt
    u = design.signal(t)
    H, diag = extract_frf(design, u, _response(design, t), n_discard=1)
    Ht = G[:, :, None] / (1j * design.omega[None] + A[:, :, None])
    err = np.max(np.abs(H - Ht) / np.abs(Ht))
    print(f"\n[FRF extraction] max relative error {err:.2e}; diagnostics {diag}")
    assert err < 1e-10
    assert np.all(diag["excited_energy_fraction"] > 1 - 1e-12)
    assert np.all(diag["input_purity"] > 1 - 1e-12)
    # without discarding, the transient shows in the window-to-window spread
    _, diag0 = extract_frf(design, u, _response(design, t), n_discard=0)
    assert diag0["window_spread"] > 1e3 * diag["window_spread"]


def test_nonlinearity_is_detected(design):
    t = np.arange(2 * design.n_samples) * design.dt
    H1, d1 = extract_frf(
        design, design.signal(t), _response(design, t, quad=0.05, transient=0.0), n_discard=0
    )
    H2, d2 = extract_frf(
        design,
        2 * design.signal(t),
        2 * _response(design, t, quad=0.0, transient=0.0)
        + 0.05 * (2 * _response(design, t, transient=0.0)) ** 2,
        n_discard=0,
    )
    assert np.all(1.0 - d1["excited_energy_fraction"] > 1e-4)  # distortion energy off the excited lines
    lin = linearity_check(H1, H2, 1.0, 2.0)
    print(
        f"\n[linearity] energy fractions {d1['excited_energy_fraction']}, two-amplitude max diff "
        f"{lin['max_rel_diff']:.3g}"
    )
    assert lin["max_rel_diff"] > 0.01
    Hl, _ = extract_frf(design, design.signal(t), _response(design, t, transient=0.0), n_discard=0)
    assert linearity_check(Hl, Hl, 1.0, 2.0)["max_rel_diff"] == 0.0


def test_bad_inputs(design):
    t = np.arange(2 * design.n_samples) * design.dt
    u = design.signal(t)
    with pytest.raises(ValueError, match="u has 2 rows, the design has 3 inputs"):
        extract_frf(design, u[:2], u[:2])
    with pytest.raises(ValueError, match="need more than n_discard = 2"):
        extract_frf(design, u, u[:2], n_discard=2)
    y = u[:2].copy()
    y[1, 17] = np.nan
    with pytest.raises(ValueError, match=r"y has a non-finite value at index \[1, 17\]"):
        extract_frf(design, u, y)
    with pytest.raises(ValueError, match="not a whole number of samples"):
        design_multisine(3, [1.0, 2.0], 10.005, 0.01)
    with pytest.raises(ValueError, match="not a whole multiple of the fundamental period"):
        design_multisine(3, [1.0, 2.0], 10.0, 0.01, fundamental_period=0.3)
    with pytest.raises(ValueError, match="Nyquist"):
        design_multisine(3, [1.0, 400.0], 100.0, 0.01)


def test_round_trip_through_the_rom_kernel():
    """Excite a 2-input ROM (stepped by the real-time kernel) with a multisine, extract H, compare with
    the model's own H(i w; p). The kernel holds inputs linearly between samples, so the residual is the
    FOH error of a smooth signal, O((w dt)^2 / 12)."""
    from rotor_db.bspline import clamped_knots, make_tensor_basis
    from rotor_db.model import ModelCoefficients, ModelStructure, expected_shapes
    from rotor_db.query import make_query, simulate
    from rotor_db.store import RotorDatabase

    st = ModelStructure.shared(2, 2, 1, 1, terms=(True, False, False))
    basis = make_tensor_basis([clamped_knots([0.0, 1.0], 1)], [1])
    shp = expected_shapes(st, 2)
    rng = np.random.default_rng(2)
    co = {k: rng.normal(size=s) for k, s in shp.items()}
    co["beta"] = np.log([[1.5, 1.5], [0.8, 0.8]])
    co["omega"] = np.array([[0.0, 0.0], [6.0, 6.0]])
    co["A1"] = np.zeros(shp["A1"])
    co["A2"] = np.zeros(shp["A2"])
    db = RotorDatabase(
        basis=basis,
        structure=st,
        coefs=ModelCoefficients(**co),
        param_names=("p",),
        param_units=("-",),
        input_names=("a", "b"),
        input_units=("-", "-"),
        output_names=("y", "z"),
        output_units=("-", "-"),
    )
    dt = 2e-3
    T = window_length(2.0, 2, rel_tol=0.1, dt=dt)
    des = design_multisine(2, np.geomspace(2.0, 20.0, 8), T, dt, amplitude=0.1)
    n = 3 * des.n_samples
    t = np.arange(n) * dt
    u = des.signal(t)
    M = db.matrices([0.4])
    X = u.T + M["x0"][None, :]
    zeros = np.zeros_like(X)
    F = np.zeros((n, 2))
    m, w = make_query(db)
    assert simulate(m, w, np.full((n, 1), 0.4), X, zeros, zeros, np.zeros(st.n_states), dt, F) == 0
    H, diag = extract_frf(des, u, (F - M["f0"][None, :]).T, n_discard=1)
    Hm = db.frequency_response([[0.4]], des.omega)[0]
    err = np.max(np.abs(H - Hm) / np.abs(Hm))
    print(
        f"\n[ROM multisine round trip] T = {T:.1f} s, max relative error {err:.2e}, "
        f"excited energy fraction {diag['excited_energy_fraction']}"
    )
    assert err < 1e-3
    assert np.all(diag["excited_energy_fraction"] > 0.999)
