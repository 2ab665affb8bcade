"""The design study's parts: the central composite design, response surfaces, the GA, config errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tools.design_study import (
    DEFAULT_CONFIG,
    StudyConfigError,
    central_composite,
    fit_surface,
    load_study,
    optimise,
    predict,
    quadratic_terms,
    trimmed,
)


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_central_composite(k):
    x = central_composite(k)
    assert x.shape == (2**k + 2 * k + 1, k)
    r = np.linalg.norm(x, axis=1)
    np.testing.assert_allclose(r[: 2**k], math.sqrt(k))  # factorial corners on the sphere
    np.testing.assert_allclose(r[2**k : 2**k + 2 * k], math.sqrt(k))  # axial points at alpha = sqrt(k)
    assert r[-1] == 0.0
    if k > 1:  # for k = 1 the axial points are the factorial ones (alpha = 1)
        assert len({tuple(p) for p in x}) == x.shape[0]


def test_central_composite_is_pydoe3s_rotatable_design_for_four_variables():
    """For k = 4, alpha = sqrt(k) = (2^k)^(1/4): the rotatable CCD of pyDOE3 (one centre point)."""
    from pyDOE3 import ccdesign

    ref = ccdesign(4, center=(0, 1), alpha="r", face="ccc")
    mine = central_composite(4)
    key = lambda a: sorted(tuple(np.round(p, 12)) for p in a)  # noqa: E731
    assert key(ref) == key(mine)


def test_response_surface_recovers_a_quadratic():
    rng = np.random.default_rng(1)
    x = central_composite(3)
    X, names = quadratic_terms(x)
    beta = rng.normal(size=len(names))
    rs = fit_surface(x, X @ beta)
    assert rs["r2"] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(list(rs["coefficients"].values()), beta, atol=1e-10)
    xt = rng.uniform(-1, 1, size=(5, 3))
    np.testing.assert_allclose(predict(rs, xt), quadratic_terms(xt)[0] @ beta, atol=1e-10)
    assert len(rs["residuals"]) == x.shape[0]
    noisy = fit_surface(x, X @ beta + rng.normal(size=x.shape[0]) * 0.3)
    assert noisy["r2"] < 1.0 and noisy["r2_adj"] < noisy["r2"]


def _surface(coefs_fn, k=2):
    x = central_composite(k)
    return fit_surface(x, coefs_fn(x))


def test_ga_finds_the_constrained_optimum():
    """J = 1 + (x1 - 3)^2 + (x2 - 3)^2 with inactive fatigue constraints: the optimum is on the trust
    region sum x^2 <= 2 at (1, 1); with the exterior penalty it lies slightly outside (weight 100)."""
    rs = {
        "J": _surface(lambda x: 1 + (x[:, 0] - 3) ** 2 + (x[:, 1] - 3) ** 2),
        "J_1p": _surface(lambda x: 0.9 + 0.01 * x[:, 0]),
        "J_2p": _surface(lambda x: 0.9 + 0.01 * x[:, 1]),
    }
    base = {"J": 9.0, "J_1p": 1.0, "J_2p": 1.0}
    pen, con = optimise(rs, base, 2, 100.0, 60, 120, 3)
    np.testing.assert_allclose(con["coded"], [1.0, 1.0], atol=0.03)
    assert con["g"][2] <= 1e-6
    assert 0.0 < pen["g"][2] < 0.05  # the exterior penalty's small violation
    np.testing.assert_allclose(pen["coded"], [1.0, 1.0], atol=0.05)


def test_ga_respects_a_fatigue_constraint():
    """J falls along x1 but J_1p rises with it: the optimum stops where J_1p reaches its baseline."""
    rs = {
        "J": _surface(lambda x: 2.0 - x[:, 0]),
        "J_1p": _surface(lambda x: 1.0 + 0.5 * x[:, 0]),
        "J_2p": _surface(lambda x: 0.9 + 0.01 * x[:, 1]),
    }
    base = {"J": 2.0, "J_1p": 1.25, "J_2p": 1.0}  # J_1p <= 1.25 <=> x1 <= 0.5
    _, con = optimise(rs, base, 2, 100.0, 60, 120, 5)
    assert con["coded"][0] == pytest.approx(0.5, abs=0.02)


def test_failed_points_are_left_out():
    res = [{"status": "ok", "J": 1.0}, {"status": "failed", "message": "trim"}, {"status": "ok", "J": 2.0}]
    assert trimmed(res) == [0, 2]


def _write(tmp_path, text):
    p = tmp_path / "study.toml"
    p.write_text(text)
    return p


def test_default_config_loads():
    cfg = load_study(None)
    assert cfg["path"] == str(DEFAULT_CONFIG)
    assert set(cfg["variables"]) == {"mass", "flap", "lag", "torsion"}
    assert cfg["optimizer"]["penalty"] == 100.0


@pytest.mark.parametrize(
    "text,words",
    [
        ("[variables]\nflapp = 0.2\n", ["study.toml: variables.flapp: unknown key; did you mean flap?"]),
        ("[variables]\nflap = 0.0\n", ["study.toml: variables.flap: value 0.0", "> 0"]),
        ("[variables]\nlag = -0.1\n", ["study.toml: variables.lag: value -0.1"]),
        ("[study]\nmu = 0.3\n", ["study.toml: variables:", "[variables] is empty"]),
        ("[variables]\n", ["study.toml", "[variables] is empty"]),
        ("[study]\nmax_stage = 3\n[variables]\nflap = 0.2\n",
         ["study.toml: study.max_stage: unknown key; did you mean max_stages?"]),
        ("[optimiser]\n[variables]\nflap = 0.2\n",
         ["study.toml: optimiser: unknown key; did you mean optimizer?"]),
        ("[study]\nct_sigma = 0.5\n[variables]\nflap = 0.2\n", ["study.toml: study.ct_sigma: value 0.5"]),
        ("[variables]\nflap = 0.6\n[model]\n", None),
        ("[variables]\nflap = 0.2\ntorsion = 0.8\n",
         ["study.toml: variables.torsion: range 0.8", "zero or negative"]),
        ('[variables]\nflap = 0.2\n[model]\naero = "fast"\n', ["study.toml: model:", "aero"]),
        ('[variables]\nflap = "big"\n', ["study.toml: variables.flap: expected a number, got 'big'"]),
        ("[variables]\nflap = 0.2\n[model]\nn_flp = 2\n",
         ["study.toml: model.n_flp: unknown key; did you mean n_flap?"]),
        ("[study]\nshaft_angle_rad = 0.1\n[variables]\nflap = 0.2\n",
         ["study.toml: study.shaft_angle_rad: wrong unit", "'shaft_angle_deg'"]),
        ("[optimizer]\npopulation = 10.5\n[variables]\nflap = 0.2\n",
         ["study.toml: optimizer.population: expected an integer"]),
    ],
)
def test_bad_configs_named(tmp_path, text, words):
    p = _write(tmp_path, text)
    if words is None:
        load_study(p)  # a valid one
        return
    with pytest.raises(StudyConfigError) as e:
        load_study(p)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_unknown_keys_are_named_before_missing_ones(tmp_path):
    """Regression: a misspelt key of [model] was reported as the empty [variables] (the misspelling is the
    user's real mistake: every table's keys are checked before any value or missing entry)."""
    p = _write(tmp_path, "[variables]\n[model]\nn_flp = 2\n")
    with pytest.raises(StudyConfigError, match=r"model\.n_flp: unknown key; did you mean n_flap\?"):
        load_study(p)


def test_a_study_config_error_is_a_config_error(tmp_path):
    """One error type for every configuration file (sim.config.toml_tables.ConfigError)."""
    from sim.config.toml_tables import ConfigError

    with pytest.raises(ConfigError, match="design-study config not found"):
        load_study(tmp_path / "none.toml")
