"""The modal interface used by the time-marching model: shapes, projections, modal matrices, fan plot, CLI."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.cli import main
from sim.config.aircraft import load_aircraft
from sim.rotor.aeroelastic.modes import (
    blade_modes,
    fan_plot,
    fe_quadrature,
    foreshortening,
    load_projection,
    modes_at,
    save_fan_plot,
)
from sim.rotor.aeroelastic.structure import blade_structure, properties_at, tension_per_omega2


@pytest.fixture(scope="module")
def bo105():
    return blade_modes(load_aircraft(), theta=math.radians(8.0))


@pytest.fixture(scope="module")
def tapered():
    s = blade_structure(radius=5.0, clamp=0.3, stations=[0.3, 2.0, 5.0], mass=[9.0, 7.0, 5.0],
                        ei_flap=[3e4, 2e4, 1e4], ei_lag=[2e5, 1.5e5, 1e5], gj=[2e4, 1.5e4, 1e4],
                        k_m=[0.12, 0.1, 0.08], k_m1=[0.02, 0.02, 0.01], twist=-0.14, damping_ratio=0.02)
    return blade_modes(s, omega=42.0, theta=0.2, n_elements=16)


def _integrals(md, n_gauss=5):
    """Modal matrices rebuilt from the sampled shapes (a check of modes_at against the FE assembly)."""
    s = md.structure
    r, wt = fe_quadrature(md, n_gauss)
    sh = modes_at(md, r)
    p = properties_at(s, r)
    th = md.theta0 + s.twist * r / s.radius
    c, sn = np.cos(th), np.sin(th)
    ww = p.ei_flap * c * c + p.ei_lag * sn * sn
    vv = p.ei_flap * sn * sn + p.ei_lag * c * c
    wv = (p.ei_lag - p.ei_flap) * sn * c
    g = lambda a, b, f: (a * (f * wt)) @ b.T
    M = g(sh.w, sh.w, p.mass) + g(sh.v, sh.v, p.mass) + g(sh.phi, sh.phi, p.mass * p.k_m**2)
    Kel = (g(sh.ddw, sh.ddw, ww) + g(sh.ddv, sh.ddv, vv) + g(sh.ddw, sh.ddv, wv) + g(sh.ddv, sh.ddw, wv)
           + g(sh.dphi, sh.dphi, p.gj))
    T = tension_per_omega2(s, r)
    Kcf = (g(sh.dw, sh.dw, T) + g(sh.dv, sh.dv, T) - g(sh.v, sh.v, p.mass)
           + g(sh.phi, sh.phi, p.mass * (p.k_m2**2 - p.k_m1**2) * np.cos(2 * th)))
    return M, Kel, Kcf


@pytest.mark.parametrize("name", ["bo105", "tapered"])
def test_modal_matrices_and_shapes_agree(name, request):
    md = request.getfixturevalue(name)
    n = md.n_modes
    assert md.M == pytest.approx(np.eye(n), abs=1e-10)
    K = md.K_el + md.omega_ref**2 * md.K_cf
    assert K == pytest.approx(np.diag(md.freqs**2), rel=1e-9, abs=1e-7 * md.freqs.max() ** 2)
    assert md.C == pytest.approx(np.diag(2 * md.damping_ratio * md.freqs))
    M, Kel, Kcf = _integrals(md)
    assert M == pytest.approx(md.M, abs=1e-9)
    assert Kel == pytest.approx(md.K_el, abs=1e-8 * np.abs(md.K_el).max())
    assert Kcf == pytest.approx(md.K_cf, abs=1e-8 * np.abs(md.K_cf).max())


def test_shapes_clamped_continuous_and_signed(tapered):
    md = tapered
    s = md.structure
    sh = modes_at(md, [0.0, 0.1, s.clamp])
    for f in sh[1:]:  # rigid hub segment inboard of the clamp
        assert np.all(f[:, :2] == 0.0)
    for name in ("w", "dw", "v", "dv", "phi"):  # clamped (curvature and twist rate are not zero there)
        assert np.all(getattr(sh, name)[:, 2] == 0.0)
    assert np.all(np.abs(sh.ddw[md.kinds.index("flap"), 2]) > 0.0)
    # C1 continuity of bending, C0 of torsion, at interior nodes (evaluate just either side)
    x = md.nodes[1:-1]
    eps = 1e-9
    a, b = modes_at(md, x - eps), modes_at(md, x + eps)
    for name in ("w", "dw", "v", "dv", "phi"):
        assert getattr(a, name) == pytest.approx(getattr(b, name), abs=1e-6)
    # derivatives: central differences of the sampled values
    r = np.linspace(0.5, 4.9, 23)
    h = 1e-5
    p, m, c = modes_at(md, r + h), modes_at(md, r - h), modes_at(md, r)
    assert (p.w - m.w) / (2 * h) == pytest.approx(c.dw, abs=1e-6)
    assert (p.dv - m.dv) / (2 * h) == pytest.approx(c.ddv, abs=1e-5)
    assert (p.phi - m.phi) / (2 * h) == pytest.approx(c.dphi, abs=1e-6)
    tip = modes_at(md, [s.radius])
    comp = {"flap": tip.w, "lag": tip.v, "torsion": tip.phi}
    for j, k in enumerate(md.kinds):
        assert comp[k][j, 0] > 0.0  # sign convention: dominant tip displacement positive
    with pytest.raises(ValueError, match="radii"):
        modes_at(md, [s.radius * 1.01])


def test_generalised_force_gives_static_tip_deflection():
    """Uniform load f on a non-rotating uniform cantilever: tip deflection f L⁴ / (8 EI); tip twist under a
    uniform moment mx: mx L² / (2 GJ). Through load_projection and K q = Q with the first modes."""
    L, m, ei, gj = 3.0, 4.0, 2.0e4, 1.0e4
    s = blade_structure(radius=L, clamp=0.0, stations=[0.0, L], mass=m, ei_flap=ei, ei_lag=3 * ei, gj=gj,
                        k_m=0.08)
    md = blade_modes(s, omega=0.0, n_flap=5, n_lag=1, n_torsion=5)
    n_r = 400
    edges = np.linspace(0.0, L, n_r + 1)
    r, dr = 0.5 * (edges[1:] + edges[:-1]), np.diff(edges)
    P = load_projection(md, r, dr)
    f, mx = 100.0, 30.0
    Q = P.Pw @ np.full(n_r, f) + P.Pphi @ np.full(n_r, mx)
    q = np.linalg.solve(md.K_el, Q)
    tip = modes_at(md, [L])
    assert float(tip.w[:, 0] @ q) == pytest.approx(f * L**4 / (8 * ei), rel=2e-4)
    assert float(tip.phi[:, 0] @ q) == pytest.approx(mx * L**2 / (2 * gj), rel=2e-3)
    assert abs(float(tip.v[:, 0] @ q)) < 1e-12


def test_foreshortening_matrix(tapered):
    md = tapered
    s = md.structure
    r = np.array([0.1, s.clamp, 1.0, 2.77, s.radius])
    A = foreshortening(md, r)
    assert np.all(A[:2] == 0.0)
    x = np.linspace(s.clamp, s.radius, 20001)
    sh = modes_at(md, x)
    q = np.array([0.3, -0.2, 0.1, 0.5, -0.4, 0.2])[: md.n_modes]
    slope2 = (q @ sh.dw) ** 2 + (q @ sh.dv) ** 2
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (slope2[1:] + slope2[:-1]) * np.diff(x))))
    ref = np.interp(r, x, cum, left=0.0)
    got = np.einsum("j,ijk,k->i", q, A, q)
    assert got == pytest.approx(ref, rel=1e-6, abs=1e-12)
    assert np.allclose(A, np.transpose(A, (0, 2, 1)))


@settings(max_examples=15, deadline=None)
@given(L=st.floats(0.5, 10.0), m=st.floats(0.5, 50.0), ei=st.floats(10.0, 1e6), lam=st.floats(0.0, 12.0))
def test_dimensional_analysis_of_rotating_flap(L, m, ei, lam):
    """omega / sqrt(EI/(m L⁴)) depends only on lambda = Omega sqrt(m L⁴ / EI) (zero hub offset)."""
    s = blade_structure(radius=L, clamp=0.0, stations=[0.0, L], mass=m, ei_flap=ei, ei_lag=10 * ei, gj=ei,
                        k_m=0.01 * L)
    unit = blade_structure(radius=1.0, clamp=0.0, stations=[0.0, 1.0], mass=1.0, ei_flap=1.0, ei_lag=10.0,
                           gj=1.0, k_m=0.01)
    scale = math.sqrt(ei / (m * L**4))
    a = blade_modes(s, omega=lam * scale, n_elements=8, n_flap=2, n_lag=0, n_torsion=0)
    b = blade_modes(unit, omega=lam, n_elements=8, n_flap=2, n_lag=0, n_torsion=0)
    assert a.freqs / scale == pytest.approx(b.freqs, rel=1e-8)


def test_fan_plot_data_and_png(tmp_path):
    cfg = load_aircraft()
    om = np.linspace(0.0, 1.2 * cfg.main_rotor.omega, 7)
    fan = fan_plot(cfg, om)
    assert fan["omega_rad_s"] == pytest.approx(list(om))
    by = {(mo["kind"], mo["index"]): np.array(mo["freq_rad_s"]) for mo in fan["modes"]}
    assert set(by) == {("flap", 1), ("flap", 2), ("flap", 3), ("lag", 1), ("lag", 2), ("torsion", 1)}
    for key, f in by.items():
        assert f.shape == om.shape
        assert np.all(np.diff(f) > 0), key  # centrifugal stiffening dominates
    ref = blade_modes(cfg, omega=float(om[5]))
    for k, i, f in zip(ref.kinds, ref.kind_index, ref.freqs, strict=True):
        assert by[(k, i)][5] == pytest.approx(f, rel=1e-10)
    # the first flap mode starts below 1/rev at low speed and is stiffened toward about 1.1/rev
    assert by[("flap", 1)][-1] / om[-1] < by[("flap", 1)][1] / om[1]
    out = tmp_path / "fan.png"
    save_fan_plot(fan, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["fan.png"]


def test_cli_modes_json_and_table(capsys, tmp_path):
    assert main(["modes", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["omega_rad_s"] == pytest.approx(44.4)
    kinds = [(mo["kind"], mo["index"]) for mo in doc["modes"]]
    want = [("flap", 1), ("flap", 2), ("flap", 3), ("lag", 1), ("lag", 2), ("torsion", 1)]
    assert sorted(kinds) == sorted(want)
    f1 = next(mo for mo in doc["modes"] if mo["kind"] == "flap" and mo["index"] == 1)
    assert 1.05 < f1["freq_per_rev"] < 1.2
    assert f1["freq_hz"] == pytest.approx(f1["freq_per_rev"] * 44.4 / (2 * math.pi))
    png = tmp_path / "f.png"
    assert main(["modes", "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "torsion" in text and "per rev" in text and png.exists()


def test_cli_bad_config_is_a_clear_error(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    from sim.config.aircraft import default_aircraft_path

    bad.write_text(default_aircraft_path().read_text().replace("flap_stiffness_nd = 0.0108",
                                                               "flap_stiffness_nd = -0.0108"))
    assert main(["modes", "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "flap_stiffness" in err and "bad.toml" in err


def test_modal_integrals(tapered):
    from scipy.integrate import quad_vec

    from sim.rotor.aeroelastic.modes import modal_integrals

    md = tapered
    s = md.structure
    mi = modal_integrals(md)
    n = md.n_modes
    brk = list(md.nodes[1:-1]) + list(s.stations[1:-1])

    def f(x):  # adaptive reference (scipy quad_vec), integrands stacked
        sh = modes_at(md, [x])
        p = properties_at(s, x)
        m = float(p.mass)
        A = foreshortening(md, [x])[0]
        cor = np.einsum("k,jl->kjl", m * sh.v[:, 0], A)
        return np.concatenate((m * sh.w[:, 0], m * x * sh.v[:, 0], m * float(p.k_m) ** 2 * sh.phi[:, 0],
                               [m, m * x * x], (m * x * A).ravel(), cor.ravel()))

    ref, _ = quad_vec(f, s.clamp, s.radius, points=brk, epsrel=1e-11, epsabs=1e-13)
    got = np.concatenate((mi.m_w, mi.mr_v, mi.mk2_phi, [mi.mass, mi.inertia], mi.cf_fs.ravel(),
                          mi.cor_fs.ravel()))
    assert got == pytest.approx(ref, rel=1e-8, abs=1e-10 * np.abs(ref).max())
    assert mi.cor_fs.shape == (n, n, n)
    # integration by parts: ∫ m r A dr = ∫ T̂ (w'w' + v'v') dr, the tension part of K_cf
    r, wt = fe_quadrature(md, 5)
    g = modes_at(md, r)
    T = tension_per_omega2(s, r)
    tension = (g.dw * (T * wt)) @ g.dw.T + (g.dv * (T * wt)) @ g.dv.T
    assert mi.cf_fs == pytest.approx(tension, rel=1e-9, abs=1e-9 * np.abs(tension).max())
