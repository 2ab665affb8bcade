"""Export: python-control StateSpace (with the s and s^2 terms as derivative inputs) and MATLAB .mat."""

import control
import numpy as np
import pytest
import scipy.io

from rotor_db.export import to_mat, to_statespace


def test_statespace_with_derivative_inputs_reproduces_H(db):
    p = np.array([0.22, -0.04])
    w = np.geomspace(0.5, 40, 15)
    sys_ = to_statespace(db, p, derivative_inputs=True)
    assert sys_.ninputs == 27 and sys_.noutputs == 6 and sys_.nstates == 45
    assert sys_.input_labels[9] == "u0_dot" and sys_.input_labels[26] == "u8_ddot"
    G = control.frequency_response(sys_, w).complex  # (6, 27, n_w)
    s = 1j * w
    H = G[:, :9] + G[:, 9:18] * s + G[:, 18:] * s**2
    want = db.frequency_response(p[None], w)[0]
    err = np.max(np.abs(H - want)) / np.max(np.abs(want))
    print(f"\n[to_statespace] relative difference to H(s; p): {err:.2e}")
    assert err < 1e-12
    assert np.all(np.real(sys_.poles()) < 0)


def test_statespace_strictly_proper_plus_D(db):
    p = np.array([0.1, 0.0])
    sys_ = to_statespace(db, p, derivative_inputs=False)
    M = db.matrices(p)
    assert np.array_equal(sys_.D, M["A0"]) and sys_.ninputs == 9
    w = np.array([0.01])
    G = control.frequency_response(sys_, w).complex[..., 0]
    H = db.frequency_response(p[None], w)[0, :, :, 0]
    assert np.allclose(G, H, rtol=1e-3, atol=1e-3 * np.abs(H).max())  # A1 s, A2 s^2 negligible at low w


def test_statespace_refuses_outside_envelope(db):
    with pytest.raises(ValueError, match=r"outside the envelope in \['mu'\]"):
        to_statespace(db, [0.9, 0.0])


def test_mat_export(tmp_path, db):
    path = tmp_path / "rotor.mat"
    P = np.array([[0.0, 0.0], [0.2, 0.05]])
    to_mat(db, path, P)
    m = scipy.io.loadmat(path)
    assert m["A"].shape == (45, 45, 2) and m["C"].shape == (6, 45, 2)
    assert np.allclose(m["A"][:, :, 1], db.matrices(P[1])["A"])
    assert np.array_equal(m["coef_beta"], db.coefs.beta)
    assert [str(v[0]) for v in m["output_names"].ravel()][0] == "y0"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rotor.mat"]
