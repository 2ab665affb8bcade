"""The database file: round trip, validation of corrupt/truncated/wrong-version files, atomic writes,
and ``helisim db inspect``."""

import json
import os
import zipfile

import numpy as np
import pytest

from rotor_db.store import RotorDatabase
from sim.cli import main as cli_main


def _rewrite(src, dst, edit_header=None, edit_arrays=None):
    """Copy a database file changing its header dict and/or arrays (no hash update: a tampered file)."""
    with np.load(src, allow_pickle=False) as z:
        c = {k: z[k] for k in z.files}
    hdr = json.loads(bytes(c.pop("header")).decode())
    if edit_header:
        edit_header(hdr)
    if edit_arrays:
        edit_arrays(c)
    np.savez(dst, header=np.frombuffer(json.dumps(hdr).encode(), dtype=np.uint8), **c)


@pytest.fixture
def saved(tmp_path, db):
    return db.save(tmp_path / "rotor.npz")


def test_round_trip_is_exact(saved, db):
    back = RotorDatabase.load(saved)
    for n, a in db.coefs.as_dict().items():
        assert np.array_equal(getattr(back.coefs, n), a), n
    assert back.param_names == db.param_names and back.output_units == db.output_units
    assert np.array_equal(back.basis.knots, db.basis.knots)
    assert back.structure == db.structure
    assert back.provenance["code_version"].startswith("rotor_db")
    with np.load(saved, allow_pickle=False) as z:
        hdr = json.loads(bytes(z["header"]).decode())
    assert hdr["format"] == "rotor_db" and hdr["version"] == 1 and len(hdr["content_sha256"]) == 64
    assert hdr["parameters"][0]["name"] == "mu" and hdr["parameters"][1]["unit"] == "rad"
    p = np.array([[0.21, 0.03]])
    assert np.array_equal(back.frequency_response(p, [1.0, 5.0]), db.frequency_response(p, [1.0, 5.0]))


def test_tampered_array_fails_the_hash(saved, tmp_path):
    bad = tmp_path / "tampered.npz"
    _rewrite(saved, bad, edit_arrays=lambda c: c["C"].__setitem__((0, 0, 0), c["C"][0, 0, 0] + 1e-9))
    with pytest.raises(ValueError, match=r"tampered.npz: content hash mismatch"):
        RotorDatabase.load(bad)


def test_wrong_version_and_format(saved, tmp_path):
    bad = tmp_path / "v2.npz"
    _rewrite(saved, bad, edit_header=lambda h: h.__setitem__("version", 2))
    with pytest.raises(ValueError, match=r"v2.npz: header 'version' is 2; this code reads version 1"):
        RotorDatabase.load(bad)
    bad2 = tmp_path / "fmt.npz"
    _rewrite(saved, bad2, edit_header=lambda h: h.__setitem__("format", "something"))
    with pytest.raises(ValueError, match=r"fmt.npz: header 'format' is 'something'"):
        RotorDatabase.load(bad2)


def test_truncated_and_garbage_files(saved, tmp_path):
    raw = saved.read_bytes()
    for frac in (0.1, 0.5, 0.99):
        t = tmp_path / f"trunc{frac}.npz"
        t.write_bytes(raw[: int(len(raw) * frac)])
        with pytest.raises(ValueError, match=rf"trunc{frac}.npz: "):
            RotorDatabase.load(t)
    g = tmp_path / "garbage.npz"
    g.write_bytes(b"not a database at all")
    with pytest.raises(ValueError, match=r"garbage.npz: not a rotor database: not a .npz"):
        RotorDatabase.load(g)
    # a byte flipped inside the compressed-free payload of the C array
    flipped = bytearray(raw)
    i = raw.find(b"C.npy")
    flipped[i + 300] ^= 0xFF
    f = tmp_path / "flipped.npz"
    f.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match=r"flipped.npz: "):
        RotorDatabase.load(f)
    with pytest.raises(FileNotFoundError, match="no such rotor database"):
        RotorDatabase.load(tmp_path / "missing.npz")


def test_shape_and_missing_arrays(saved, tmp_path):
    bad = tmp_path / "shape.npz"
    _rewrite(saved, bad, edit_arrays=lambda c: c.__setitem__("A1", c["A1"][:, :4]))
    with pytest.raises(ValueError, match=r"shape.npz: array 'A1' has shape \(6, 4, 16\)"):
        RotorDatabase.load(bad)
    miss = tmp_path / "missing_x0.npz"
    _rewrite(saved, miss, edit_arrays=lambda c: c.pop("x0"))
    with pytest.raises(ValueError, match=r"missing_x0.npz: arrays missing \['x0'\]"):
        RotorDatabase.load(miss)
    nohdr = tmp_path / "nohdr.npz"
    with np.load(saved, allow_pickle=False) as z:
        np.savez(nohdr, **{k: z[k] for k in z.files if k != "header"})
    with pytest.raises(ValueError, match=r"nohdr.npz: missing the 'header' array"):
        RotorDatabase.load(nohdr)


def test_in_memory_validation_names_the_array(db):
    import dataclasses

    co = dataclasses.replace(db.coefs, A0=db.coefs.A0[:, :, :3])
    with pytest.raises(ValueError, match=r"array 'A0' has shape \(6, 9, 3\), expected \(6, 9, 16\)"):
        dataclasses.replace(db, coefs=co)
    a = db.coefs.f0.copy()
    a[2, 5] = np.nan
    with pytest.raises(ValueError, match=r"array 'f0' has a non-finite value at index \[2, 5\]"):
        dataclasses.replace(db, coefs=dataclasses.replace(db.coefs, f0=a))


def test_failed_write_leaves_nothing_behind(tmp_path, db, monkeypatch):
    """The write fails midway (fsync raises, as on a full disk): no partial file, no temp file, and an
    existing database at the destination is untouched."""
    dest = tmp_path / "rotor.npz"
    db.save(dest)
    before = dest.read_bytes()

    def boom(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError, match="No space left"):
        db.save(dest)
    with pytest.raises(OSError):
        db.save(tmp_path / "new.npz")
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rotor.npz"]
    assert dest.read_bytes() == before
    assert zipfile.is_zipfile(dest)


def test_failed_serialisation_midway(tmp_path, saved):
    """The writer dies after half of a real archive went out: nothing is left at the destination."""
    from rotor_db.atomic import atomic_write

    raw = saved.read_bytes()

    def half_then_die(f):
        f.write(raw[: len(raw) // 2])
        raise RuntimeError("killed midway")

    dest = tmp_path / "x.npz"
    with pytest.raises(RuntimeError, match="killed midway"):
        atomic_write(dest, half_then_die)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rotor.npz"]


def test_cli_inspect(saved, tmp_path, capsys):
    assert cli_main(["db", "inspect", str(saved)]) == 0
    out = capsys.readouterr().out
    assert "parameter mu [-]: envelope [0, 0.4], degree 3" in out and "states: 45" in out
    assert cli_main(["db", "inspect", str(saved), "--json"]) == 0
    summ = json.loads(capsys.readouterr().out)
    assert summ["n_states"] == 45 and summ["outputs"][5]["name"] == "y5"
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"xx")
    assert cli_main(["db", "inspect", str(bad)]) == 2
    assert "bad.npz: not a rotor database" in capsys.readouterr().err


def test_file_without_the_density_correction_reads_it_as_zeros(saved, tmp_path, db):
    """A file written before the density correction existed (no ``f0_rho``/``A0_rho`` arrays, a header
    and hash of its own) loads, with the correction zero; a shape error in a present one is named."""
    from rotor_db.store import content_hash

    old = tmp_path / "old.npz"
    with np.load(saved, allow_pickle=False) as z:
        c = {k: z[k] for k in z.files if k not in ("f0_rho", "A0_rho")}
    hdr = json.loads(bytes(c.pop("header")).decode())
    for n in ("f0_rho", "A0_rho"):
        del hdr["arrays"][n]
    hdr.pop("content_sha256")
    hdr["content_sha256"] = content_hash(hdr, c)
    np.savez(old, header=np.frombuffer(json.dumps(hdr).encode(), dtype=np.uint8), **c)
    back = RotorDatabase.load(old)
    assert np.all(back.coefs.f0_rho == 0.0) and np.all(back.coefs.A0_rho == 0.0)
    assert back.coefs.A0_rho.shape == (6, 6, db.basis.n_total)
    np.testing.assert_array_equal(back.coefs.C, db.coefs.C)
    bad = tmp_path / "bad_rho.npz"
    _rewrite(saved, bad, edit_arrays=lambda c: c.__setitem__("A0_rho", c["A0_rho"][:, :2]))
    with pytest.raises(ValueError, match=r"bad_rho.npz: array 'A0_rho' has shape"):
        RotorDatabase.load(bad)


def test_pole_terms_add_up_to_the_frequency_response(db):
    """Each block's term (one real pole or one pair) plus the feedthrough A0 + A1 s + A2 s^2 of its input
    is H, at off-grid points and per-input frequency lines; the per-block input labels follow
    ``structure.blocks()``."""
    rng = np.random.default_rng(4)
    lo, hi = db.basis.lo, db.basis.hi
    pts = lo + (hi - lo) * rng.random((5, 2))
    om = np.geomspace(0.2, 50.0, 7) * (1 + 0.01 * np.arange(db.structure.n_inputs))[:, None]
    H = db.frequency_response(pts, om)
    T, blk_in = db.pole_terms(pts, om)
    assert T.shape == (5, db.structure.n_outputs, len(db.structure.blocks()), om.shape[1])
    np.testing.assert_array_equal(blk_in, db.structure.blocks()[:, 0])
    N = db.basis  # the feedthrough at each point, straight from the coefficients
    from rotor_db.bspline import tensor_design

    Nd = tensor_design(N, pts)
    s = 1j * om
    poly = sum(np.einsum("oiq,lq->loi", a, Nd)[..., None] * s[None, None] ** d
               for d, a in enumerate((db.coefs.A0, db.coefs.A1, db.coefs.A2)))
    for j in range(db.structure.n_inputs):
        np.testing.assert_allclose(T[:, :, blk_in == j].sum(axis=2) + poly[:, :, j], H[:, :, j],
                                   rtol=1e-12, atol=1e-12 * np.abs(H).max())
