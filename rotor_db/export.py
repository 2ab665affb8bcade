"""Export a database: a python-control ``StateSpace`` at any p, and MATLAB ``.mat``.

The s and s^2 terms (A1, A2) have no place in a proper state-space model. Two exact options:

* ``derivative_inputs=True`` (default): the inputs are augmented with their first and second time
  derivatives, u = [dx, dx', dx''] (3 n_in inputs named ``name``, ``name_dot``, ``name_ddot``), and
  ``D = [A0, A1, A2]``, ``B = [B, 0, 0]``. This is exactly Eq. 1 of Gori et al. when the caller supplies
  the derivatives (as the simulator does from the hub motion).
* ``derivative_inputs=False``: the strictly proper part plus the direct term, ``(A, B, C, D = A0)``;
  A1 and A2 are returned separately by :func:`statespace_parts` and the system alone is then only exact
  at low frequency (where A1 s and A2 s^2 are negligible).

The trim references f0(p), x0(p) are offsets and are not part of the linear system.
"""

from __future__ import annotations

import numpy as np
import scipy.io

from rotor_db.atomic import atomic_write
from rotor_db.store import RotorDatabase

__all__ = ["statespace_parts", "to_statespace", "to_mat"]


def statespace_parts(db: RotorDatabase, p) -> dict:
    """A, B, C, A0, A1, A2, f0, x0 at p (clamped; ``clamped`` flags which parameters were)."""
    return db.matrices(p)


def to_statespace(db: RotorDatabase, p, derivative_inputs: bool = True):
    """python-control ``StateSpace`` of H(s; p) (see the module docstring for the A1, A2 handling)."""
    import control

    M = db.matrices(p)
    if np.any(M["clamped"]):
        names = [db.param_names[d] for d in np.flatnonzero(M["clamped"])]
        raise ValueError(
            f"to_statespace: p = {np.asarray(p).tolist()} is outside the envelope in {names} "
            f"(envelope {db.envelope.tolist()}); refusing to extrapolate"
        )
    A, B, C = M["A"], M["B"], M["C"]
    ni = B.shape[1]
    inputs = list(db.input_names)
    states = [f"r{k}" for k in range(A.shape[0])]
    if derivative_inputs:
        B = np.hstack([B, np.zeros((A.shape[0], 2 * ni))])
        D = np.hstack([M["A0"], M["A1"], M["A2"]])
        inputs = inputs + [f"{n}_dot" for n in db.input_names] + [f"{n}_ddot" for n in db.input_names]
    else:
        D = M["A0"]
    return control.ss(A, B, C, D, inputs=inputs, outputs=list(db.output_names), states=states)


def to_mat(db: RotorDatabase, path, points=None) -> None:
    """Write a MATLAB .mat file (atomically): the spline definition and coefficients, names and units,
    and the evaluated matrices at ``points`` (default: the envelope corners and centre) stacked along a
    last axis (A: n x n x n_pts, ...)."""
    if points is None:
        lo, hi = db.basis.lo, db.basis.hi
        points = np.array([lo, hi, 0.5 * (lo + hi)])
    P = np.atleast_2d(np.asarray(points, dtype=np.float64))
    mats = [db.matrices(p) for p in P]
    out = {
        "param_names": np.array(db.param_names, dtype=object),
        "param_units": np.array(db.param_units, dtype=object),
        "input_names": np.array(db.input_names, dtype=object),
        "input_units": np.array(db.input_units, dtype=object),
        "output_names": np.array(db.output_names, dtype=object),
        "output_units": np.array(db.output_units, dtype=object),
        "points": P,
        "degree": db.basis.degree.astype(np.float64),
        "knots": np.array([db.basis.knot_vector(d) for d in range(db.basis.n_params)], dtype=object),
    }
    for n, a in db.coefs.as_dict().items():
        out[f"coef_{n}"] = a
    for key in ("A", "B", "C", "A0", "A1", "A2", "f0", "x0"):
        out[key] = np.stack([m[key] for m in mats], axis=-1)
    atomic_write(path, lambda f: scipy.io.savemat(f, out, do_compression=True))
