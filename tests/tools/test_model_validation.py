"""The model-validation page and the tools behind it: the committed page is what the committed results give,
the off-axis angle of the references, the blade-data variants of the ablation, the momentum formula of
the power budget."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_committed_page_is_rendered_from_the_committed_results():
    from tools.model_validation import main

    assert main(["--root", str(ROOT), "--check"]) == 0


def test_off_axis_angles_of_helisim_are_a_few_degrees():
    from tools.model_validation import HELISIM_HOVER as H
    from tools.model_validation import _off_axis

    ap, aq = _off_axis(H, H["ixx"], H["iyy"])
    assert 0.0 < ap < 3.0 and 0.0 < aq < 3.0
    # a moment per rate turned by 45 deg in both axes
    d = {"Lp": -1.0 / 1433, "Mp": -1.0 / 4973, "Lq": 1.0 / 1433, "Mq": -1.0 / 4973}
    assert _off_axis(d, 1433.0, 4973.0) == pytest.approx((45.0, 45.0))


def test_blade_data_variants():
    from sim.config.aircraft import load_aircraft
    from tools.rate_ablation import PUBLISHED_MASS_PER_LENGTH, elastic_flap_properties, transformed_config

    cfg = load_aircraft()
    mr = cfg.main_rotor
    J, nu = elastic_flap_properties(cfg)
    assert J == pytest.approx(mr.flap_inertia, rel=1e-3)  # the configured blade has Helisim's I_beta
    Jp, nup = elastic_flap_properties(transformed_config(cfg, "published_mass"))
    assert Jp == pytest.approx(J * PUBLISHED_MASS_PER_LENGTH / cfg.blade.mass_per_length, rel=1e-9)
    assert nup == pytest.approx(nu, rel=1e-9)  # non-dimensional stiffnesses: the frequency stays
    _, nuf = elastic_flap_properties(transformed_config(cfg, "helisim_frequency"))
    assert nuf == pytest.approx(math.sqrt(1.0 + mr.flap_spring / (mr.flap_inertia * mr.omega**2)), rel=1e-6)
    eq = transformed_config(cfg, "rigid_equivalent").main_rotor
    assert math.sqrt(1.0 + eq.flap_spring / (eq.flap_inertia * mr.omega**2)) == pytest.approx(nu, rel=1e-9)
    with pytest.raises(ValueError, match="transform"):
        transformed_config(cfg, "heavier")


def test_glauert_induced_velocity():
    from tools.power_budget import glauert_induced_velocity

    T, rho, A = 21500.0, 1.225, math.pi * 4.91**2
    assert glauert_induced_velocity(T, rho, A, 0.0, 0.0) == pytest.approx(math.sqrt(T / (2 * rho * A)))
    v = glauert_induced_velocity(T, rho, A, 50.0, 3.0)
    assert 2 * rho * A * v * math.hypot(50.0, 3.0 + v) == pytest.approx(T, rel=1e-9)
    assert v == pytest.approx(T / (2 * rho * A * 50.0), rel=0.1)  # high speed: T / (2 rho A V)
