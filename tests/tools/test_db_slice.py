"""tools/db_slice: the database's response along a line of conditions, and clear errors."""

from __future__ import annotations

import json

import numpy as np

from tools import db_slice


def test_slice_is_the_databases_own_response_and_bad_input_exits_2(capsys):
    from rotor_db.store import RotorDatabase
    from sim.rotor.rom import DEFAULT_DATABASE

    assert db_slice.main(["--pair", "M/w", "--mu", "0.02,0.05", "--mu-z", "0.015", "--omega", "0.3,3"]) == 0
    d = json.loads(capsys.readouterr().out)
    db = RotorDatabase.load(DEFAULT_DATABASE)
    H = db.frequency_response(np.array([[0.05, 0.015]]), np.tile([0.3, 3.0], (9, 1)))[0][4, 2]
    assert [r["mu"] for r in d["rows"]] == [0.02, 0.05] and d["units"] == "N m per m/s"
    np.testing.assert_allclose(d["rows"][1]["abs_H"], np.abs(H), rtol=1e-12)
    assert all(v < 0 for r in d["rows"] for v in r["slowest_poles_real_1_s"])
    T, blk = db.pole_terms(np.array([[0.05, 0.015]]), np.tile([0.3, 3.0], (9, 1)))
    big = np.abs(T[0, 4][blk == 2]).max(axis=0)
    np.testing.assert_allclose(d["rows"][1]["largest_term"], big, rtol=1e-12)
    assert db_slice.main(["--pair", "M/x", "--mu", "0.02", "--mu-z", "0.0"]) == 2
    assert "expected output/input" in capsys.readouterr().err
    assert db_slice.main(["--pair", "M/w", "--mu", "0.5", "--mu-z", "0.0"]) == 2
    assert "outside the envelope" in capsys.readouterr().err
    assert db_slice.main(["--pair", "M/w", "--mu", "0.05:0.01:0.01", "--mu-z", "0.0"]) == 2
    assert "--mu '0.05:0.01:0.01': give start:stop:step" in capsys.readouterr().err
    assert db_slice.main(["no_such.npz", "--pair", "M/w", "--mu", "0.02", "--mu-z", "0.0"]) == 2
    assert "no_such.npz" in capsys.readouterr().err
