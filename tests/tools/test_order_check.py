"""tools/order_check.py: per-condition fits at several orders show the order the data ask for."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rotor_db.synthetic import SyntheticSystem
from tools import order_check
from tools.jobcache import JobCache

OMEGA = np.geomspace(0.3, 40.0, 28)


def _condition(point=(0.2, 0.0)):
    sy = SyntheticSystem()
    P = np.array([point])
    H = sy.frequency_response(P, OMEGA)[0]
    return H, np.broadcast_to(OMEGA, (H.shape[1], OMEGA.size)).copy(), np.ones(H.shape[:2], bool)


def test_the_true_order_fits_and_a_real_pole_in_place_of_a_pair_does_not():
    """The synthetic truth has one real pole and two pairs per input (5 states) with all three
    feedthrough terms: that order fits to rounding; five real poles (the same state count) cannot make
    the lightly damped resonances and leave a cost far above CIFER's 50."""
    H, W, sig = _condition()
    terms = (True, True, True)
    assert order_check.condition_cost(H, W, sig, 1, 2, terms) < 1e-3
    assert order_check.condition_cost(H, W, sig, 5, 0, terms) > 50.0
    # a pair too few is seen too
    assert order_check.condition_cost(H, W, sig, 1, 1, terms) > 10.0


def test_only_significant_pairs_are_scored():
    H, W, sig = _condition()
    sig[:] = False
    assert np.isnan(order_check.condition_cost(H, W, sig, 1, 2))
    sig[0, 0] = True
    assert np.isfinite(order_check.condition_cost(H, W, sig, 1, 2))


def _cache(tmp_path, points):
    cache = JobCache(tmp_path / "db.npz.cache")
    for i, pt in enumerate(points):
        H, W, sig = _condition(pt)
        cache.save(f"{i:064d}", {"status": "ok", "mu": pt[0], "mu_z": pt[1], "H": H, "omega": W,
                                 "significant": sig})
    cache.save("f" * 64, {"status": "ok", "mu": 0.0, "mu_z": 0.0, "steps": np.zeros(6)})  # not a condition
    cache.save("e" * 64, {"status": "failed", "mu": 0.1, "mu_z": 0.0, "message": "trim"})
    return cache.dir


def test_the_table_over_a_build_cache(tmp_path):
    d = _cache(tmp_path, [(0.3, 0.05), (0.1, -0.05)])
    conds = order_check.read_conditions(d)
    assert [(c["mu"], c["mu_z"]) for c in conds] == [(0.1, -0.05), (0.3, 0.05)]
    t = order_check.order_table(conds, [(1, 2), (5, 0)], terms=(True, True, True))
    assert [s["states_per_input"] for s in t["summary"]] == [5, 5]
    assert t["summary"][0]["J_ave_max"] < 1e-3 < 50.0 < t["summary"][1]["J_ave_median"]
    assert len(t["conditions"]) == 2 and len(t["conditions"][0]["J_ave"]) == 2


_CONFIG = "[plan]\nmu = [0.0, 0.1]\nmu_z = [0.0, 0.01]\n[identification]\ndegree_mu = 1\ndegree_mu_z = 1\n"


def test_the_command_names_what_is_wrong(tmp_path, capsys):
    cfg = tmp_path / "b.toml"
    cfg.write_text(_CONFIG + '[output]\nfile = "b.npz"\n')
    assert order_check.main([str(cfg)]) == 2
    assert "b.npz.cache: no job cache here" in capsys.readouterr().err
    (tmp_path / "b.npz.cache").mkdir()
    assert order_check.main([str(cfg)]) == 2
    assert "no finished condition jobs" in capsys.readouterr().err
    assert order_check.main([str(cfg), "--orders", "3"]) == 2
    assert "--orders '3'" in capsys.readouterr().err


def test_the_command_prints_the_table(tmp_path, capsys):
    d = _cache(tmp_path, [(0.2, 0.0)])
    cfg = tmp_path / "b.toml"
    orders = "orders = [[1, 2]]\nterms = [true, true, true]\n"
    cfg.write_text(_CONFIG.replace("degree_mu = 1", orders + "degree_mu = 1"))
    assert order_check.main([str(cfg), "--cache", str(d), "--json"]) == 0
    t = json.loads(capsys.readouterr().out)
    assert t["candidates"][0] == [1, 2] and t["summary"][0]["J_ave_max"] == pytest.approx(0.0, abs=1e-3)
