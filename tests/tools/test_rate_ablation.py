"""``tools.rate_ablation``: the blade-data variants of the ablation keep what they should and change what
they should."""

from __future__ import annotations

import math

import pytest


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
