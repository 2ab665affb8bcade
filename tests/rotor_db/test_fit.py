"""Identification: the synthetic acceptance case (global fit vs sequential baselines), stability over the
envelope, the Kaufman Jacobian, vector fitting, pole tracking, order selection and bad input."""

import dataclasses

import numpy as np
import pytest

from rotor_db.fit import (
    FitConfig,
    FRFData,
    _structure,
    _VarPro,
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


def test_kaufman_jacobian_matches_finite_differences(synthetic):
    """Small problem (3x3 grid, 2 in, 2 out): Kaufman's J against central differences of the residual.

    Kaufman drops a term, so agreement is close but not exact away from the optimum; at the exact
    solution of noise-free data (zero residual) the dropped term vanishes."""
    from rotor_db.synthetic import SyntheticSystem

    sy = SyntheticSystem(n_inputs=2, n_outputs=2, seed=3)
    d = sy.data(points=sy.grid(3, 3), omega=np.geomspace(0.5, 40, 12))
    cfg = FitConfig(orders=((1, 2),), degree=1, penalty_linear=1e-6, penalty_poles=1e-6)
    st = _structure(d, cfg)
    vp = _VarPro(d, st, make_basis(d, cfg), cfg)
    rng = np.random.default_rng(0)
    loci = [(synthetic.poles(d.points) * 0 + sy.poles(d.points)).copy()]
    lam = loci[0]
    beta = np.linalg.lstsq(vp.N, np.log(-lam.real), rcond=None)[0].T
    om = np.linalg.lstsq(vp.N, np.abs(lam.imag), rcond=None)[0].T
    alpha = vp.pack([beta], [om]) + 0.01 * rng.normal(size=vp.n_alpha)
    J = vp.jac(alpha)
    h = 1e-6
    Jfd = np.column_stack(
        [(vp.fun(alpha + h * e) - vp.fun(alpha - h * e)) / (2 * h) for e in np.eye(vp.n_alpha)]
    )
    rel = np.linalg.norm(J - Jfd) / np.linalg.norm(Jfd)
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

