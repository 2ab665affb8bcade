"""Identification: the synthetic acceptance case (global fit vs sequential baselines), stability over the
envelope, the Kaufman Jacobian, vector fitting, pole tracking, order selection and bad input."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rotor_db.fit import (
    FitConfig,
    FRFData,
    _structure,
    _VarPro,
    cell_centres,
    fit_global,
    fit_sequential,
    make_basis,
    select_order,
    track_poles,
    vector_fit,
)
from rotor_db.metrics import cifer_cost, pole_locus_smoothness, relative_error


def _rel(Hf, Ht):
    """Relative error per parameter point over all pairs and frequencies."""
    n = Ht.shape[0]
    return np.linalg.norm((Hf - Ht).reshape(n, -1), axis=1) / np.linalg.norm(Ht.reshape(n, -1), axis=1)


def test_global_fit_reproduces_offgrid_and_beats_sequential(
    synthetic, synthetic_data, global_fit, offgrid_points
):
    db = global_fit.db
    w = synthetic_data.omega
    Ht = synthetic.frequency_response(offgrid_points, w)
    e_glob = _rel(db.frequency_response(offgrid_points, w), Ht)
    pair_glob = relative_error(db.frequency_response(offgrid_points, w), Ht)
    res = {}
    for realisation in ("balanced", "minimal", "modal"):
        seq = fit_sequential(synthetic_data, FitConfig(orders=((1, 2),), degree=3), realisation=realisation)
        res[realisation] = _rel(seq.db.frequency_response(offgrid_points, w), Ht)
    J_glob = cifer_cost(db.frequency_response(offgrid_points, w), Ht)
    print(
        f"\n[synthetic 5x5, 9 in, 6 out, 20 freq] global VarPro fit: {db.metrics['fit_time_s']:.2f} s, "
        f"nfev {db.metrics['nfev']}, train J_ave {db.metrics['J_ave']:.3g}, train rel_err_max "
        f"{db.metrics['rel_err_max']:.3g}"
    )
    print(f"  off-grid ({len(offgrid_points)} points) relative error, max over points (all pairs and freqs):")
    print(
        f"    global                       {e_glob.max():.3e}  (worst single pair {pair_glob.max():.3e}, "
        f"J_ave {J_glob.mean():.3g})"
    )
    for k, v in res.items():
        print(f"    sequential ({k:8s})        {v.max():.3e}  (ratio to global {v.max() / e_glob.max():.3g})")
    assert e_glob.max() <= 1e-3
    # the paper's sequential procedure (per-condition realisations with their own A, B, C) is far worse
    assert res["balanced"].max() >= 10.0 * e_glob.max()
    # with a unique (fixed-B) realisation the sequential route is close: the realisation is what matters
    assert res["modal"].max() <= 10.0 * e_glob.max()


def test_poles_stable_and_smooth_on_dense_grid(db, synthetic):
    (a0, a1), (b0, b1) = synthetic.envelope
    g0, g1 = np.linspace(a0, a1, 41), np.linspace(b0, b1, 41)
    P = np.array([(x, y) for x in g0 for y in g1])
    poles = db.poles(P)
    smooth = pole_locus_smoothness(poles.reshape(41, 41, -1))
    true = synthetic.poles(P)
    # match each true pole to its nearest fitted one (sorting is ambiguous: equal real parts)
    err = np.max(np.min(np.abs(poles[:, :, None] - true[:, None, :]), axis=1) / np.abs(true))
    print(
        f"\n[41x41 grid] max Re(pole) = {poles.real.max():.4g}; locus smoothness {smooth}; "
        f"max relative pole error vs truth {err:.2e}"
    )
    assert np.all(poles.real < 0.0)
    assert smooth["max_rel_d1_axis0"] < 0.05 and smooth["max_rel_d1_axis1"] < 0.05
    assert err < 1e-2


def _kaufman_vs_finite_differences(vp, lam):
    """(alpha, relative difference) of Kaufman's J and central differences of the residual at the pole
    loci ``lam`` (n_pts, n_poles) fitted on the basis, perturbed by 1 % (seed 0)."""
    beta = np.linalg.lstsq(vp.N, np.log(-lam.real), rcond=None)[0].T
    om = np.linalg.lstsq(vp.N, np.abs(lam.imag), rcond=None)[0].T
    alpha = vp.pack([beta], [om]) + 0.01 * np.random.default_rng(0).normal(size=vp.n_alpha)
    J = vp.jac(alpha)
    h = 1e-6
    Jfd = np.column_stack(
        [(vp.fun(alpha + h * e) - vp.fun(alpha - h * e)) / (2 * h) for e in np.eye(vp.n_alpha)]
    )
    return alpha, np.linalg.norm(J - Jfd) / np.linalg.norm(Jfd)


def test_kaufman_jacobian_matches_finite_differences():
    """Small problem (3x3 grid, 2 in, 2 out): Kaufman's J against central differences of the residual.

    Kaufman drops a term, so agreement is close but not exact away from the optimum; at the exact
    solution of noise-free data (zero residual) the dropped term vanishes."""
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=2, n_outputs=2, seed=3)
    d = sy.data(points=sy.grid(3, 3), omega=np.geomspace(0.5, 40, 12))
    cfg = FitConfig(orders=((1, 2),), degree=1, penalty_linear=1e-6, penalty_poles=1e-6)
    st = _structure(d, cfg)
    vp = _VarPro(d, st, make_basis(d, cfg), cfg)
    alpha, rel = _kaufman_vs_finite_differences(vp, sy.poles(d.points))
    print(f"\n[Kaufman Jacobian] relative difference to finite differences: {rel:.3e}")
    assert rel < 0.05


def test_global_fit_recovers_from_perturbed_start(synthetic_data, global_fit):
    """Perturb the pole splines by 5 %: the VarPro iteration must come back to the same cost."""
    d = synthetic_data
    cfg = FitConfig(orders=((1, 2),), degree=3)
    st = _structure(d, cfg)
    vp = _VarPro(d, st, make_basis(d, cfg), cfg)
    co = global_fit.db.coefs
    a_opt = vp.pack([co.beta], [co.omega])
    a0 = a_opt.copy()
    a0[:48] += 0.05  # beta (log of the decay rates) of the three poles
    from scipy.optimize import least_squares

    c_start = 0.5 * np.sum(vp.fun(a0) ** 2)
    sol = least_squares(vp.fun, a0, jac=vp.jac, method="lm", x_scale="jac", max_nfev=40)
    c_opt = 0.5 * np.sum(vp.fun(a_opt) ** 2)
    print(
        f"\n[perturbed start] cost {c_start:.3e} -> {sol.cost:.3e} (optimum {c_opt:.3e}) "
        f"in {sol.nfev} evaluations"
    )
    assert sol.cost <= 1.05 * c_opt


def test_vector_fit_exact_on_one_condition(synthetic):
    p = np.array([[0.13, 0.03]])
    w = np.geomspace(0.5, 40, 20)
    H = synthetic.frequency_response(p, w)[0]
    sig, om = vector_fit(H, np.broadcast_to(w, (9, 20)), 1, 2, n_iter=20)
    got = np.sort_complex(sig + 1j * om)
    want = np.sort_complex(synthetic.poles(p)[0])
    print(f"\n[VF one condition] poles {got} vs {want}")
    assert np.allclose(got, want, rtol=1e-8)


def test_track_poles_undoes_permutations(synthetic):
    P = synthetic.grid(5, 5)
    lam = synthetic.poles(P)
    sig, om = lam.real.copy(), lam.imag.copy()
    # add a second real pole, then scramble the order inside real and complex sets at random
    sig = np.column_stack([sig[:, :1], 3 * sig[:, :1], sig[:, 1:]])
    om = np.column_stack([om[:, :1], 0 * om[:, :1], om[:, 1:]])
    rng = np.random.default_rng(1)
    s2, o2 = sig.copy(), om.copy()
    for l in range(P.shape[0]):
        pr = rng.permutation(2)
        pc = 2 + rng.permutation(2)
        perm = np.concatenate([pr, pc])
        s2[l], o2[l] = sig[l, perm], om[l, perm]
    ts, to = track_poles(P, s2, o2, n_real=2)
    # tracking gives a consistent labelling: equal to the truth up to one global permutation
    ref = np.argmin(np.linalg.norm(P - P.mean(0), axis=1))
    match = [int(np.argmin(np.abs((sig[ref] + 1j * om[ref]) - z))) for z in ts[ref] + 1j * to[ref]]
    assert np.allclose(ts + 1j * to, (sig + 1j * om)[:, match])


def test_order_selection_reports_table(synthetic_data):
    rep = select_order(synthetic_data, [(1, 0), (1, 1), (1, 2), (1, 3)], holdout_every=5)
    for row in rep["table"]:
        print(f"\n[order] {row}", end="")
    print(f"\n[order] chosen {rep['chosen']}")
    Jh = [r["J_ave_holdout"] for r in rep["table"]]
    assert Jh[2] < 1e-2 * Jh[1]  # the true order fits, one pair less does not
    assert rep["chosen"] == (1, 2)


@pytest.mark.parametrize(
    "mutate, msg",
    [
        (lambda d: dataclasses.replace(d, H=d.H[:, :, :, :-1]), r"omega has shape"),
        (
            lambda d: dataclasses.replace(d, points=d.points[:-1]),
            r"H has 25 conditions but FRFData.points has 24",
        ),
        (
            lambda d: dataclasses.replace(d, points=d.points[:0], H=d.H[:0], x0=None, f0=None),
            r"grid .* is empty",
        ),
        (
            lambda d: dataclasses.replace(d, H=np.where(np.arange(20) == 7, np.nan, d.H)),
            r"FRFData.H has a non-finite "
            r"value .* at index \[0, 0, 0, 7\]",
        ),
        (lambda d: dataclasses.replace(d, x0=d.x0[:, :3]), r"x0 has shape \(25, 3\), expected \(25, 9\)"),
        (lambda d: dataclasses.replace(d, omega=-d.omega), r"omega must be > 0"),
        (lambda d: dataclasses.replace(d, input_names=("a",)), r"input_names has 1 entries, expected 9"),
    ],
)
def test_bad_input_is_named(synthetic_data, mutate, msg):
    with pytest.raises(ValueError, match=msg):
        fit_global(mutate(synthetic_data))


def test_bad_config_is_named(synthetic_data):
    with pytest.raises(ValueError, match=r"condition 0: parameter 0 = 0.0 is outside the spline envelope"):
        fit_global(synthetic_data, FitConfig(envelope=np.array([[0.1, 0.4], [-0.1, 0.1]])))
    with pytest.raises(ValueError, match=r"fewer than the .* unknowns"):
        fit_global(
            dataclasses.replace(synthetic_data, H=synthetic_data.H[..., :5], omega=synthetic_data.omega[:5]),
            FitConfig(orders=((2, 4),)),
        )
    with pytest.raises(ValueError, match=r"group 0 order"):
        fit_global(synthetic_data, FitConfig(orders=((0, 0),)))


def test_frfdata_names_default(synthetic_data):
    d = FRFData(points=synthetic_data.points, omega=synthetic_data.omega, H=synthetic_data.H)
    d.validate()
    assert d.names()[2][0] == "u0"


def test_per_input_pole_groups_and_interior_knots():
    """Per-input pole sets, non-uniform interior knots and both roughness penalties on a small system."""
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=2, n_outputs=3, seed=4)
    P = np.array([(x, y) for x in (0.0, 0.05, 0.15, 0.27, 0.4) for y in np.linspace(-0.1, 0.1, 5)])
    d = sy.data(points=P)
    cfg = FitConfig(
        orders=((1, 2),),
        groups="per-input",
        breakpoints=[[0.0, 0.1, 0.4], None],
        penalty_linear=1e-8,
        penalty_poles=1e-8,
    )
    res = fit_global(d, cfg)
    db = res.db
    assert db.structure.n_groups == 2 and db.structure.n_states == 10 and db.basis.n_total == 5 * 4
    Pt = np.array([[0.02, 0.01], [0.2, -0.07], [0.33, 0.08]])
    Ht = sy.frequency_response(Pt, d.omega)
    e = _rel(db.frequency_response(Pt, d.omega), Ht)
    print(f"\n[per-input groups, interior knot] off-grid rel err {e.max():.2e}, nfev {db.metrics['nfev']}")
    assert e.max() < 1e-3
    assert np.all(db.poles(sy.grid(21, 21)).real < 0)


def test_per_input_frequency_lines():
    """Multisine data put each input on its own lines: omega of shape (n_in, n_f)."""
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=3, n_outputs=2, seed=5)
    base = np.geomspace(0.5, 40, 20)
    W = np.stack([base * (1 + 0.01 * j) for j in range(3)])
    P = sy.grid(5, 5)
    H = np.stack([sy.frequency_response(P, W[j])[:, :, j, :] for j in range(3)], axis=2)
    x0, f0 = sy.trim(P)
    d = FRFData(points=P, omega=W, H=H, x0=x0, f0=f0)
    res = fit_global(d, FitConfig(orders=((1, 2),)))
    Pt = np.array([[0.11, 0.03], [0.29, -0.06]])
    Ht = np.stack([sy.frequency_response(Pt, W[j])[:, :, j, :] for j in range(3)], axis=2)
    e = _rel(res.db.frequency_response(Pt, W), Ht)
    print(f"\n[per-input lines] off-grid rel err {e.max():.2e}")
    assert e.max() < 1e-3
    assert np.allclose(res.db.matrices(P[7])["x0"], x0[7], atol=1e-3)


def test_damping_floor_bounds_every_pole_and_keeps_accuracy():
    """``sigma_min``: Re(pole) <= -sigma_min everywhere on a dense grid (the bound is on the b-spline
    coefficients of beta = log(-sigma), a non-negative partition of unity); a floor below the true
    poles' damping costs no accuracy, a floor above the least damped one is respected."""
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=2, n_outputs=2, seed=6)
    d = sy.data(points=sy.grid(5, 5))
    grid = sy.grid(21, 21)
    least = float(np.min(-sy.poles(grid).real))
    loose = fit_global(d, FitConfig(orders=((1, 2),), sigma_min=0.3 * least))
    Pt = np.array([[0.11, 0.03], [0.29, -0.06]])
    e = _rel(loose.db.frequency_response(Pt, d.omega), sy.frequency_response(Pt, d.omega))
    assert e.max() < 1e-3
    assert np.all(loose.db.poles(grid).real <= -0.3 * least * (1 - 1e-12))
    tight = fit_global(d, FitConfig(orders=((1, 2),), sigma_min=1.5 * least, max_nfev=15))
    assert np.all(tight.db.poles(grid).real <= -1.5 * least * (1 - 1e-12))
    with pytest.raises(ValueError, match="sigma_min"):
        fit_global(d, FitConfig(orders=((1, 2),), sigma_min=-1.0))



# ----------------------------------------------------------------------------- fixed feedthrough entries
# an "in-plane inertia" block of A1 made constant (0.5, about 25x the other A1 entries) in the synthetic
# system: A1[0,0] = A1[1,1] = 0.5, A1[0,1] = A1[1,0] = 0 over the whole envelope
_FIX_TRUE = {(1, 0, 0): 0.5, (1, 1, 1): 0.5, (1, 0, 1): 0.0, (1, 1, 0): 0.0}


def _a1_true(sy, P):
    u, v = sy._uv(P)
    A1 = sy._a1[0][None] * (1 + 0.2 * u)[:, None, None] + sy._a1[1][None] * (0.2 * v)[:, None, None]
    for (_, o, i), val in _FIX_TRUE.items():
        A1[:, o, i] = val
    return A1


def _with_fixed_block(sy, d):
    """The synthetic data with the A1 block replaced by the constant values of _FIX_TRUE."""
    u, v = sy._uv(d.points)
    A1 = sy._a1[0][None] * (1 + 0.2 * u)[:, None, None] + sy._a1[1][None] * (0.2 * v)[:, None, None]
    H = np.array(d.H, copy=True)
    s = 1j * np.asarray(d.omega)
    for (_, o, i), val in _FIX_TRUE.items():
        H[:, o, i, :] += (val - A1[:, o, i])[:, None] * s[None, :]
    return dataclasses.replace(d, H=H)


@pytest.fixture(scope="module")
def fixed_block_case(synthetic, synthetic_data):
    return synthetic, _with_fixed_block(synthetic, synthetic_data)


@pytest.mark.parametrize("groups", ["shared", "per-input"])
def test_fixed_terms_recover_the_rest_and_beat_a_wrong_value(fixed_block_case, offgrid_points, groups):
    """Fixing the A1 block at its true value: the entries are exactly that value everywhere, the other
    A1 entries and the poles are recovered, and off-grid responses are reproduced; fixing it at a wrong
    value (0 instead of 0.5) is far worse. Per-input groups check the remapping to the sub-problems."""
    from rotor_db.bspline import tensor_design

    sy, d = fixed_block_case
    w = d.omega
    Hf_true = _with_fixed_block(sy, sy.data(points=offgrid_points, omega=w)).H
    out = {}
    for name, ft in (("right", _FIX_TRUE), ("wrong", {k: 0.0 for k in _FIX_TRUE})):
        r = fit_global(d, FitConfig(orders=((1, 2),), degree=3, groups=groups, fixed_terms=ft))
        db = r.db
        N = tensor_design(db.basis, offgrid_points)
        A1 = np.einsum("oiq,lq->loi", db.coefs.A1, N)
        free = np.ones(A1.shape[1:], bool)
        for _, o, i in _FIX_TRUE:
            free[o, i] = False
        out[name] = {
            "J_train": db.metrics["J_ave"],
            "rel_offgrid": float(_rel(db.frequency_response(offgrid_points, w), Hf_true).max()),
            "A1_free_err": float(np.abs(A1 - _a1_true(sy, offgrid_points))[:, free].max()),
            "A1_fixed": A1[:, ~free],
            "config": db.provenance["config"],
        }
    print(f"\n[fixed A1 block, {groups}] " + "; ".join(
        f"{k}: train J_ave {v['J_train']:.3g}, off-grid rel err {v['rel_offgrid']:.2e}, "
        f"free A1 err {v['A1_free_err']:.2e}" for k, v in out.items()))
    right, wrong = out["right"], out["wrong"]
    np.testing.assert_allclose(right["A1_fixed"], _a1_true(sy, offgrid_points)[:, ~free], atol=1e-12)
    np.testing.assert_allclose(wrong["A1_fixed"], 0.0, atol=1e-12)
    assert right["A1_free_err"] <= 1e-4  # the free A1 entries are of order 0.02
    assert right["rel_offgrid"] <= 1e-3
    assert wrong["J_train"] >= 100.0 * right["J_train"]
    assert wrong["rel_offgrid"] >= 10.0 * right["rel_offgrid"]
    assert right["config"]["fixed_terms"] == [[1, 0, 0, 0.5], [1, 0, 1, 0.0], [1, 1, 0, 0.0], [1, 1, 1, 0.5]]


def test_fixed_terms_kaufman_jacobian_matches_finite_differences():
    """With fixed entries the outputs of an input split into designs with and without the column: the
    residual and Kaufman's J stay consistent (as in the test without fixed entries). The data are made
    consistent with the fixed values (A1[0,0] = 0.3, A0[1,0] = -0.2): Kaufman's J drops a term that grows
    with the residual, and a wrong fixed value leaves a large one (measured 0.67 relative difference)."""
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=2, n_outputs=2, seed=3)
    d = sy.data(points=sy.grid(3, 3), omega=np.geomspace(0.5, 40, 12))
    u, v = sy._uv(d.points)
    A1t = sy._a1[0][None] * (1 + 0.2 * u)[:, None, None] + sy._a1[1][None] * (0.2 * v)[:, None, None]
    A0t = sy._a0[0][None] + sy._a0[1][None] * (0.3 * np.sin(0.6 * u + 0.3 * v))[:, None, None]
    H = np.array(d.H, copy=True)
    H[:, 0, 0] += (0.3 - A1t[:, 0, 0])[:, None] * 1j * d.omega[None, :]
    H[:, 1, 0] += (-0.2 - A0t[:, 1, 0])[:, None]
    d = dataclasses.replace(d, H=H)
    cfg = FitConfig(orders=((1, 2),), degree=1, penalty_linear=1e-6, penalty_poles=1e-6,
                    fixed_terms={(1, 0, 0): 0.3, (0, 1, 0): -0.2})
    st = _structure(d, cfg)
    vp = _VarPro(d, st, make_basis(d, cfg), cfg)
    assert sorted(len(o) for _, o in vp.out_sets[0]) == [1, 1] and len(vp.out_sets[1]) == 1
    alpha, rel = _kaufman_vs_finite_differences(vp, sy.poles(d.points))
    print(f"\n[Kaufman Jacobian, fixed entries] relative difference to finite differences: {rel:.3e}")
    assert rel < 0.05
    *_, A0, A1, _A2 = vp.coefficients(alpha)
    assert np.all(A1[0, 0] == 0.3) and np.all(A0[1, 0] == -0.2)


@pytest.mark.parametrize(
    "fixed, msg",
    [
        ({(3, 0, 0): 1.0}, r"fixed_terms\[\(3, 0, 0\)\]: term 3 is not 0, 1 or 2"),
        ({(2, 0, 0): 1.0}, r"fixed_terms\[\(2, 0, 0\)\]: term A2 is not fitted"),
        ({(1, 6, 0): 1.0}, r"fixed_terms\[\(1, 6, 0\)\]: output index 6 out of range 0..5"),
        ({(1, 0, -1): 1.0}, r"fixed_terms\[\(1, 0, -1\)\]: input index -1 out of range 0..8"),
        ({(1, 0, 0): float("nan")}, r"fixed_terms\[\(1, 0, 0\)\]: value must be finite, got nan"),
        ({(1, 0, 0): "heavy"}, r"fixed_terms\[\(1, 0, 0\)\]: value 'heavy' is not a number"),
        ({(1, 0): 1.0}, r"key \(1, 0\) is not a \(term, output, input\) triple"),
        ([((1, 0, 0), 1.0)], r"fixed_terms must be a dict"),
    ],
)
def test_bad_fixed_terms_are_named(synthetic_data, fixed, msg):
    for groups in ("shared", "per-input"):
        with pytest.raises(ValueError, match=msg):
            fit_global(synthetic_data, FitConfig(terms=(True, True, False), groups=groups, fixed_terms=fixed))
    with pytest.raises(ValueError, match=r"fit_sequential: FitConfig.fixed_terms is supported by fit_global"):
        fit_sequential(synthetic_data, FitConfig(fixed_terms={(1, 0, 0): 1.0}))


def test_density_correction_fit_reproduces_a_linear_field_and_skips_failed_conditions(synthetic_data):
    """The density correction (f0_rho, A0_rho) is fitted like f0: a field linear in the flight parameters
    is reproduced exactly off the grid (the cubic spline holds it) when one condition failed (NaN row,
    left out); a partly-NaN condition is refused by name."""
    from rotor_db.bspline import tensor_design
    from rotor_db.fit import _density_coefs

    d = synthetic_data
    P = np.asarray(d.points)
    L, no = d.H.shape[:2]
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(no * 7, P.shape[1])), rng.normal(size=no * 7)
    field = lambda p: p @ a.T + b  # noqa: E731 - (n, 42): 6 of f0_rho then 36 of A0_rho
    Y = field(P)
    f0_rho, A0_rho = Y[:, :no].copy(), Y[:, no:].reshape(L, no, 6).copy()
    f0_rho[4], A0_rho[4] = np.nan, np.nan
    dd = dataclasses.replace(d, f0_rho=f0_rho, A0_rho=A0_rho)
    dd.validate()
    basis = make_basis(dd, FitConfig(degree=3))
    c = _density_coefs(dd, tensor_design(basis, P), np.zeros((0, basis.n_total)))
    q = P.min(0) + rng.uniform(size=(7, P.shape[1])) * np.ptp(P, 0)
    Nq = tensor_design(basis, q)
    np.testing.assert_allclose(Nq @ c["f0_rho"].T, field(q)[:, :no], atol=1e-9)
    np.testing.assert_allclose(np.einsum("nq,ikq->nik", Nq, c["A0_rho"]), field(q)[:, no:].reshape(-1, no, 6),
                               atol=1e-9)
    A0_rho[2, 0, 1] = np.nan
    with pytest.raises(ValueError, match=r"FRFData.A0_rho: condition 2 is partly NaN"):
        dataclasses.replace(d, f0_rho=f0_rho, A0_rho=A0_rho).validate()


def test_consistent_trim_reference_makes_the_steady_loads_at_the_sampled_trims_right(global_fit,
                                                                                   synthetic_data):
    """The trim reference fitted jointly (``_consistent_trim``): smooth fields x(p), f(p) the spline
    holds, sampled trim inputs x0_n = x(p_n) + w_n with a wiggle w from condition to condition that it
    cannot hold, and trim loads f0_n = f(p_n) + H0_n w_n consistent with them through the model's own
    steady gain H0_n (as the full model's are). Fitted each on its own, the model's steady loads at the
    sampled trims, f0(p_n) + H0_n (x0_n - x0(p_n)), miss f0_n (the spline's projection of H0 w is not H0
    times its projection of w: H0 varies over the envelope); fitted jointly the miss is under 1 % of
    that, x0(p) stays within the wiggle of the samples and the other input fields are untouched."""
    from rotor_db.bspline import tensor_design
    from rotor_db.fit import _consistent_trim, _trim_coefs

    db = global_fit.db
    d = synthetic_data
    P = np.asarray(d.points)
    L, no, ni = d.H.shape[:3]
    pitch = (6, 7, 8)
    rng = np.random.default_rng(5)
    u = (P - P.min(0)) / np.ptp(P, 0)
    x_smooth = np.zeros((L, ni))
    x_smooth[:, 6:9] = 0.2 + 0.1 * u @ rng.normal(size=(2, 3))
    wiggle = np.zeros((L, ni))
    wiggle[:, 6:9] = 0.01 * rng.choice([-1.0, 1.0], size=(L, 3))
    X0 = x_smooth + wiggle
    f_smooth = 1.0 + u @ rng.normal(size=(2, no))
    H0 = db.frequency_response(P, np.full((ni, 1), 1e-9))[..., 0].real  # (L, no, ni)
    F0 = f_smooth + np.einsum("lij,lj->li", H0, wiggle)
    dd = dataclasses.replace(d, x0=X0, f0=F0)
    N = tensor_design(db.basis, P)
    pen = np.zeros((0, N.shape[1]))

    def miss(x0c, f0c):
        return N @ f0c.T + np.einsum("lij,lj->li", H0, X0 - N @ x0c.T) - F0

    x_sep, f_sep = _trim_coefs(dd, N, pen)
    co = dataclasses.replace(db.coefs, x0=x_sep, f0=f_sep)
    weight = 1e-3 * np.abs(H0[:, :, 6:9]).max()
    x_con, f_con = _consistent_trim(dd, N, pen, db.basis, db.structure, co, pitch, weight)
    e_sep, e_con = np.abs(miss(x_sep, f_sep)).max(), np.abs(miss(x_con, f_con)).max()
    print(f"\n[consistent trim] steady-load miss at the sampled trims: separate {e_sep:.3e}, "
          f"joint {e_con:.3e}")
    # the separate fit's miss is real (measured 5 % of the wiggle's loads)
    assert e_sep > 0.01 * np.abs(np.einsum("lij,lj->li", H0, wiggle)).max()
    assert e_con < 0.01 * e_sep
    assert np.abs(N @ x_con.T - X0)[:, 6:9].max() < 0.03  # the wiggle is 0.01
    np.testing.assert_array_equal(x_con[:6], x_sep[:6])  # velocities and rates as fitted on their own


# ----------------------------------------------------------------------------- per-point (relative) weights
@settings(max_examples=40, deadline=None)
@given(
    mags=st.lists(st.floats(1e-6, 1e3), min_size=6, max_size=6),
    lam=st.floats(0.0, 10.0),
)
def test_point_weights_mix_absolute_and_relative_error(mags, lam):
    """w^2 = (1 + lambda / max(|H|, floor)^2) / mean over the pair: each pair's mean w^2 is 1, the squared
    weights of two points are in the ratio of the formula, a smaller point never weighs less; lambda 0:
    every weight 1."""
    from rotor_db.fit import POINT_WEIGHT_FLOOR, point_weights

    H = (np.array(mags) * np.exp(1j * np.arange(6))).reshape(3, 2, 1)  # L=3, F=2, one output
    H = np.concatenate([H, 2.0 * H], axis=2)  # a second output
    w = point_weights(H, lam)
    assert w.shape == H.shape
    np.testing.assert_allclose(np.mean(w**2, axis=(0, 1)), 1.0, rtol=1e-12)
    a2 = np.maximum(np.abs(H), POINT_WEIGHT_FLOOR) ** 2
    expected = (1 + lam / a2[..., 0]) / (1 + lam / a2[0, 0, 0])
    np.testing.assert_allclose(w[..., 0] ** 2 / w[0, 0, 0] ** 2, expected, rtol=1e-10)
    order = np.argsort(np.abs(H[..., 0]).ravel())
    assert np.all(np.diff(w[..., 0].ravel()[order]) <= 1e-12)
    if lam == 0.0:
        np.testing.assert_allclose(w, 1.0)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_bad_relative_weight_is_named(synthetic_data, bad):
    with pytest.raises(ValueError, match=r"FitConfig.relative_weight must be finite and >= 0"):
        fit_global(synthetic_data, FitConfig(relative_weight=bad))


def test_weighted_kaufman_jacobian_matches_finite_differences():
    """With point weights every output has its own weighted design: residual and Kaufman's J stay
    consistent (as without weights)."""
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=2, n_outputs=2, seed=3)
    d = sy.data(points=sy.grid(3, 3), omega=np.geomspace(0.5, 40, 12))
    cfg = FitConfig(orders=((1, 2),), degree=1, penalty_linear=1e-6, penalty_poles=1e-6, relative_weight=1.0)
    vp = _VarPro(d, _structure(d, cfg), make_basis(d, cfg), cfg)
    assert [o.tolist() for _, o in vp.out_sets[0]] == [[0], [1]]
    alpha, rel = _kaufman_vs_finite_differences(vp, sy.poles(d.points))
    print(f"\n[Kaufman Jacobian, point weights] relative difference to finite differences: {rel:.3e}")
    assert rel < 0.05


def test_relative_weight_trades_absolute_for_relative_error():
    """A model one pole pair short of the data cannot fit it exactly, so the weighting decides where the
    error goes: with relative_weight 1 the mean squared RELATIVE error per point (what the CIFER cost
    measures) is lower than the plain fit's, and the plain fit's absolute error (RMS-normalised per pair,
    what it minimises) is lower than the weighted fit's. The weight is recorded in the provenance."""
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=2, n_outputs=2, seed=3)
    d = sy.data(points=sy.grid(4, 4), omega=np.geomspace(0.3, 40, 24))
    H = np.asarray(d.H)
    rms = np.sqrt(np.mean(np.abs(H) ** 2, axis=(0, 3), keepdims=True))
    out = {}
    for lam in (0.0, 1.0):
        r = fit_global(d, FitConfig(orders=((1, 1),), degree=2, relative_weight=lam, max_nfev=20))
        E = r.db.frequency_response(d.points, d.omega) - H
        out[lam] = (float(np.mean(np.abs(E / H) ** 2)), float(np.mean(np.abs(E / rms) ** 2)),
                    r.db.provenance["config"].get("relative_weight"))
    print(f"\n[relative weight] mean |e/H|^2, mean |e/rms|^2: plain {out[0.0][:2]}, weighted {out[1.0][:2]}")
    assert out[1.0][0] < 0.8 * out[0.0][0]
    assert out[0.0][1] < out[1.0][1]
    assert out[0.0][2] is None and out[1.0][2] == 1.0


# ----------------------------------------------------------------------------- size penalty (ridge)
def _close_real_pair_case(ridge):
    """_VarPro on a synthetic system (2 in, 2 out) whose model has TWO real poles where the truth has one,
    fixed at the truth's real pole and 0.1 % beside it, the pairs at the truth's; with the truth's
    response plus a small double-pole term 0.05 / (s - l)^2 (which two close real poles can only
    represent by a cancelling pair of residues ~ 0.05 / delta)."""
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=2, n_outputs=2, seed=3)
    d = sy.data(points=sy.grid(4, 4), omega=np.geomspace(0.3, 40, 16))
    lam = sy.poles(d.points)  # real, pair 1, pair 2
    s = 1j * d.omega
    double = 1.0 / (s[None, None, None, :] - lam[:, 0, None, None, None]) ** 2
    H = np.asarray(d.H) + 0.05 * np.abs(d.H).mean() * double
    d = dataclasses.replace(d, H=H)
    cfg = FitConfig(orders=((2, 2),), degree=1, ridge=ridge)
    vp = _VarPro(d, _structure(d, cfg), make_basis(d, cfg), cfg)
    lam2 = np.column_stack([lam[:, 0], 1.001 * lam[:, 0], lam[:, 1], lam[:, 2]])
    beta = np.linalg.lstsq(vp.N, np.log(-lam2.real), rcond=None)[0].T
    om = np.linalg.lstsq(vp.N, np.abs(lam2.imag), rcond=None)[0].T
    return d, vp, vp.pack([beta], [om])


def test_ridge_is_tikhonov_on_the_normalised_design():
    """At fixed poles the residual with a ridge mu is [data residual; -sqrt(mu) c'] (c' the coefficients
    of the column-normalised design), so its squared norm is the data misfit plus mu ||c'||^2; a larger mu
    gives smaller coefficients and a larger data misfit (Tikhonov regularisation, monotone in mu)."""
    out = []
    for mu in (0.0, 1e-8, 1e-6, 1e-4):
        d, vp, alpha = _close_real_pair_case(mu)
        r = vp.fun(alpha)
        L, F = len(d.points), d.omega.size
        n_data = 2 * L * F  # the data rows of each output's residual, then the penalty rows
        per_out = r.reshape(-1, r.size // (vp.ni * vp.no))
        data_ss = float(np.sum(per_out[:, :n_data] ** 2))
        pen_ss = float(np.sum(per_out[:, n_data:] ** 2))
        _, _, C, _, _, _ = vp.coefficients(alpha)
        out.append((mu, data_ss, pen_ss, float(np.abs(C).max())))
        if mu == 0.0:
            assert per_out.shape[1] == n_data and pen_ss == 0.0
    print("\n[ridge] mu, data misfit, penalty, max |C|:", [tuple(f"{v:.3g}" for v in o) for o in out])
    data_ss = [o[1] for o in out]
    cmax = [o[3] for o in out]
    assert all(b >= a * (1 - 1e-9) for a, b in zip(data_ss, data_ss[1:], strict=False))
    assert all(b < a for a, b in zip(cmax, cmax[1:], strict=False))


def test_ridge_stops_a_cancelling_pair_of_close_poles():
    """Two real poles 0.1 % apart and a double-pole term in the data: the plain linear solve represents it
    by two opposite residues far larger than the response (each pole's term many times the pair's RMS);
    with ridge 1e-6 (a term of 1000x its pair's RMS would cost as much as the pair's data) every term
    stays within a few times the RMS, at a small data misfit (relative error of the fitted response)."""
    res = {}
    for mu in (0.0, 1e-6):
        d, vp, alpha = _close_real_pair_case(mu)
        _, _, C, A0, A1, A2 = vp.coefficients(alpha)
        lam = -np.exp(vp.N @ vp.unpack(alpha)[0][0].T)  # L, 4 (real parts)
        s = 1j * d.omega
        H = np.asarray(d.H)
        rms = np.sqrt(np.mean(np.abs(H) ** 2, axis=(0, 3)))  # no, ni
        worst = 0.0
        for j in range(2):
            s0 = int(vp.st.state_offset[j])
            for k in range(2):  # the two real poles of input j
                resid = np.einsum("oq,lq->lo", C[:, s0 + k], vp.N)
                term = resid[:, :, None] / (s[None, None] - lam[:, k, None, None])
                worst = max(worst, float((np.abs(term).max(axis=(0, 2)) / rms[:, j]).max()))
        r = vp.fun(alpha).reshape(vp.ni * vp.no, -1)[:, : 2 * H.shape[0] * s.size]
        misfit = float(np.sqrt(np.sum(r**2) / (vp.ni * vp.no * H.shape[0] * s.size)))  # RMS-normalised
        res[mu] = (worst, misfit)
    print(f"\n[ridge] largest real-pole term / pair RMS, RMS misfit: plain {res[0.0]}, 1e-6 {res[1e-6]}")
    assert res[0.0][0] > 30.0
    assert res[1e-6][0] < 0.2 * res[0.0][0]
    assert res[1e-6][1] < 0.05


def test_ridge_kaufman_jacobian_matches_finite_differences():
    """With the ridge rows (constant in the normalised coefficients; their change with the poles is the
    part Kaufman's approximation drops) the Jacobian still agrees with finite differences."""
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=2, n_outputs=2, seed=3)
    d = sy.data(points=sy.grid(3, 3), omega=np.geomspace(0.5, 40, 12))
    cfg = FitConfig(orders=((1, 2),), degree=1, penalty_linear=1e-6, penalty_poles=1e-6, ridge=1e-6)
    vp = _VarPro(d, _structure(d, cfg), make_basis(d, cfg), cfg)
    alpha, rel = _kaufman_vs_finite_differences(vp, sy.poles(d.points))
    print(f"\n[Kaufman Jacobian, ridge 1e-6] relative difference to finite differences: {rel:.3e}")
    assert rel < 0.05


def test_ridge_fit_keeps_the_synthetic_accuracy_and_is_recorded(synthetic_data):
    """On the well-posed synthetic case a small ridge changes little: the fitted response matches the
    data to the plain fit's order, and the value is in the provenance (absent at 0)."""
    H = np.asarray(synthetic_data.H)
    errs = {}
    for mu in (0.0, 1e-6):
        r = fit_global(synthetic_data, FitConfig(orders=((1, 2),), degree=3, ridge=mu, max_nfev=20))
        Hf = r.db.frequency_response(synthetic_data.points, synthetic_data.omega)
        errs[mu] = float(np.mean(_rel(Hf, H)))
        assert r.db.provenance["config"].get("ridge") == (None if mu == 0.0 else mu)
    print(f"\n[ridge] mean relative error on the training grid: plain {errs[0.0]:.2e}, 1e-6 {errs[1e-6]:.2e}")
    assert errs[1e-6] < max(10 * errs[0.0], 1e-3)


@pytest.mark.parametrize("bad", [-1e-6, float("nan"), float("inf")])
def test_bad_ridge_is_named(synthetic_data, bad):
    with pytest.raises(ValueError, match=r"FitConfig.ridge must be finite and >= 0"):
        fit_global(synthetic_data, FitConfig(ridge=bad))
    with pytest.raises(ValueError, match=r"fit_sequential: FitConfig.ridge is supported by fit_global only"):
        fit_sequential(synthetic_data, FitConfig(ridge=1e-6))


# ----------------------------------------------------------------------------- between-samples penalty
@given(n_mu=st.integers(2, 5), n_z=st.integers(2, 4), drop=st.integers(-1, 19))
@settings(max_examples=25, deadline=None)
def test_cell_centres_are_the_complete_cells_and_their_corner_means(n_mu, n_z, drop):
    """On an n_mu x n_z grid (shuffled, one point possibly missing) every cell whose four corners were
    sampled gives its centre and weights 1/4 on exactly those corners; a missing point removes the cells
    it is a corner of (up to four), nothing else."""
    mu, mz = np.linspace(0.0, 0.3, n_mu), np.linspace(-0.03, 0.07, n_z)
    P = np.array([(a, b) for a in mu for b in mz])
    P = P[np.random.default_rng(n_mu * 10 + n_z).permutation(len(P))]
    if 0 <= drop < len(P):
        P = np.delete(P, drop, axis=0)
    centres, M = cell_centres(P)
    assert M.shape == (centres.shape[0], P.shape[0])
    np.testing.assert_allclose(M.sum(axis=1), 1.0)
    for c, m in zip(centres, M, strict=True):
        corners = P[m > 0]
        assert corners.shape[0] == 4 and np.all(m[m > 0] == 0.25)
        np.testing.assert_allclose(corners.mean(axis=0), c, atol=1e-12)
        assert np.unique(corners[:, 0]).size == 2 and np.unique(corners[:, 1]).size == 2
    full = (n_mu - 1) * (n_z - 1)
    if P.shape[0] == n_mu * n_z:
        assert centres.shape[0] == full
    else:
        assert full - 4 <= centres.shape[0] < full


def _between_case(nu, relative_weight=0.0):
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=2, n_outputs=2, seed=3)
    d = sy.data(points=sy.grid(3, 3), omega=np.geomspace(0.5, 40, 12))
    cfg = FitConfig(orders=((1, 2),), degree=1, penalty_linear=1e-6, penalty_poles=1e-6,
                    relative_weight=relative_weight, penalty_response=nu)
    vp = _VarPro(d, _structure(d, cfg), make_basis(d, cfg), cfg)
    lam = sy.poles(d.points)
    beta = np.linalg.lstsq(vp.N, np.log(-lam.real), rcond=None)[0].T
    om = np.linalg.lstsq(vp.N, np.abs(lam.imag), rcond=None)[0].T
    return d, vp, vp.pack([beta], [om]) + 0.01 * np.random.default_rng(0).normal(size=vp.n_alpha)


def test_between_samples_rows_are_the_centre_minus_the_corner_mean():
    """At fixed poles the between-samples part of the residual is -sqrt(nu) (H(centre) - mean of H at
    the cell's corners), the identified response evaluated by rotor_db.model.frequency_response from the
    fitted coefficients and divided by the pair's RMS (the slow, plain twin of the design rows); a
    larger nu pulls the centres towards their corners' mean."""
    from rotor_db.model import ModelCoefficients
    from rotor_db.model import frequency_response as model_frf

    dev = {}
    for nu in (1e-3, 1e-1, 1e1):
        d, vp, alpha = _between_case(nu)
        beta, om, C, A0, A1, A2 = vp.coefficients(alpha)
        z = np.zeros((vp.no, vp.Q))
        co = ModelCoefficients(beta=beta, omega=om, C=C, A0=A0, A1=A1, A2=A2, f0=z,
                               x0=np.zeros((vp.ni, vp.Q)))
        centres, _, M, _, root_nu = vp.between
        Hc = model_frf(vp.basis, vp.st, co, centres, vp.S)  # V, no, ni, F
        Hs = model_frf(vp.basis, vp.st, co, d.points, vp.S)  # L, no, ni, F
        D = (Hc - np.einsum("vl,loif->voif", M, Hs)) / vp.rms[None, :, :, None]
        L, F, V = len(d.points), d.omega.size, centres.shape[0]
        r = vp.fun(alpha).reshape(vp.ni, vp.no, -1)  # per input, rows ordered (output, row)
        rb = r[:, :, 2 * L * F : 2 * L * F + 2 * V * F]
        for j in range(vp.ni):
            for o in range(vp.no):
                want = -root_nu * D[:, o, j, :].reshape(-1)
                np.testing.assert_allclose(rb[j, o, : V * F] + 1j * rb[j, o, V * F :], want,
                                           rtol=1e-8, atol=1e-10 * np.abs(want).max())
        dev[nu] = float(np.sqrt(np.mean(np.abs(D) ** 2)))
    print("\n[between samples] RMS of centre minus corner mean (RMS units) by nu:", dev)
    assert dev[1e-3] > dev[1e-1] > dev[1e1]


@pytest.mark.parametrize("relative_weight", [0.0, 1.0])
def test_between_samples_jacobian_rows_are_the_design_derivatives(relative_weight):
    """Kaufman's J is -P_perp (dA/dalpha) c; with U = 0 (no projection) it must be exactly the derivative
    of the design rows times c, the between-samples rows included: against central differences of the
    unnormalised design (point weights on and off)."""
    from rotor_db.fit import _group_columns, _linear_design, _poly_columns, _state_columns

    d, vp, alpha = _between_case(10.0, relative_weight)
    j, g = 0, 0
    cols_local, k0, k1 = _group_columns(vp.st, g)
    cplx_g = vp.cplx[k0:k1]
    _, Nv, M, Wv, root_nu = vp.between
    wgt = None if vp.W is None else vp.W[j][:, :, 0]
    wv = None if Wv is None else Wv[j][:, :, 0]

    def design(a):
        b, o = vp.unpack(a)[g]
        sl, ol, sv, ov = -np.exp(vp.N @ b.T), vp.N @ o.T, -np.exp(Nv @ b.T), Nv @ o.T
        phi = _state_columns(vp.S[j], sl, ol, cplx_g, cols_local)
        bt = (_state_columns(vp.S[j], sv, ov, cplx_g, cols_local), Nv, M, wv, root_nu)
        A, scale = _linear_design(phi, _poly_columns(vp.S[j], vp.st.terms), vp.N, vp.pen_lin, wgt, 0.0, bt)
        return A * scale, (sl, ol, sv, ov)

    A0, (sl, ol, sv, ov) = design(alpha)
    c = np.random.default_rng(1).normal(size=(A0.shape[1], 1))
    n_pen = A0.shape[0] - 2 * len(d.points) * d.omega.size
    U0 = np.zeros((A0.shape[0], 1))  # no projection
    Jk = vp._kaufman(j, g, c, U0, sl, ol, cplx_g, cols_local, n_pen, wgt, (sv, ov, wv))
    h = 1e-6
    Jfd = np.column_stack([-((design(alpha + h * e)[0] - design(alpha - h * e)[0]) @ c)[:, 0] / (2 * h)
                           for e in np.eye(Jk.shape[1])])
    rel = np.linalg.norm(Jk - Jfd) / np.linalg.norm(Jfd)
    print(f"\n[between samples] un-projected Jacobian vs central differences: {rel:.2e}")
    assert rel < 1e-6
    assert np.linalg.norm(Jfd[2 * len(d.points) * d.omega.size :]) > 0.1 * np.linalg.norm(Jfd)


@pytest.mark.parametrize("bad", [-1e-3, float("nan"), float("inf")])
def test_bad_penalty_response_is_named(synthetic_data, bad):
    with pytest.raises(ValueError, match=r"FitConfig.penalty_response must be finite and >= 0"):
        fit_global(synthetic_data, FitConfig(penalty_response=bad))
    with pytest.raises(ValueError, match=r"fit_sequential: FitConfig.penalty_response is supported by"):
        fit_sequential(synthetic_data, FitConfig(penalty_response=0.1))


def test_residue_fit_with_the_true_poles_reproduces_the_response():
    """Given the synthetic system's own poles, the residues and feedthrough terms are linear: least squares
    gives the response back to rounding, also when fitted on every other frequency only."""
    from rotor_db.fit import residue_fit
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem()
    P = np.array([[0.2, 0.03]])
    w = np.geomspace(0.3, 40.0, 30)
    H = sy.frequency_response(P, w)[0]  # (n_out, n_in, n_f)
    lam = sy.poles(P)[0]  # real pole, then the upper members of the two pairs
    mask = np.arange(w.size) % 2 == 0
    for j in (0, 4):
        Hf = residue_fit(H[:, j, :], w, lam.real, lam.imag, 1, (True, True, True), mask)
        np.testing.assert_allclose(Hf, H[:, j, :], rtol=1e-8, atol=1e-10 * np.abs(H[:, j, :]).max())
