"""The full model's version key (normalised syntax tree) and numerical fingerprint, and re-stamping a
database (sim/rotor/model_version.py, ``helisim db restamp``)."""

from __future__ import annotations

import ast
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rotor_db.store import RotorDatabase
from sim.rotor import model_version as MV
from sim.rotor import restamp as RS
from sim.rotor.rom import DEFAULT_DATABASE, RomRotor

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def model_copy(tmp_path):
    """A copy of the full model's sources under tmp_path, laid out as in the repository."""
    for p in MV.model_sources():
        dest = tmp_path / p.relative_to(ROOT)
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(p, dest)
    return tmp_path


def _edit(root: Path, rel: str, old: str, new: str, count: int = 1) -> None:
    p = root / rel
    src = p.read_text()
    assert src.count(old) >= 1, f"{rel}: {old!r} not found"
    p.write_text(src.replace(old, new, count))


def test_key_of_an_unchanged_copy_is_the_repository_key(model_copy):
    assert MV.model_version(model_copy) == MV.model_version()
    assert MV.model_version().startswith("aeroelastic-ast-") and len(MV.model_version()) == 32


def test_comments_docstrings_and_wrapping_keep_the_key(model_copy):
    key = MV.model_version(model_copy)
    rel = "sim/rotor/aeroelastic/params.py"
    _edit(model_copy, rel, "    n_flap: int = 3\n",
          "    # the flap modes kept (a comment)\n    n_flap: int = 3  # 3\n")
    _edit(model_copy, rel, '"""Discretisation options of the aeroelastic rotor.',
          '"""Discretisation options of the aeroelastic rotor (docstring reworded).')
    # a call re-wrapped over several lines, with a trailing comma
    _edit(model_copy, rel, "x, w = np.polynomial.legendre.leggauss(n)",
          "x, w = np.polynomial.legendre.leggauss(\n        n,  # points\n    )")
    # the text of an error message
    _edit(model_copy, rel, "must be an integer >= 0, got", "must be a whole number >= 0, got")
    assert MV.model_version(model_copy) == key


def test_every_model_module_reformatted_keeps_its_normalised_tree():
    """ast.unparse rewrites a whole module (quotes, parentheses, wrapping; comments gone)."""
    for p in MV.model_sources():
        src = p.read_text()
        if not src.strip():
            continue
        again = ast.unparse(ast.parse(src))
        assert again != src
        assert MV.normalised_source(again) == MV.normalised_source(src), p


def test_a_changed_coefficient_or_operator_or_default_changes_the_key(model_copy):
    key = MV.model_version(model_copy)
    rel = "sim/rotor/aeroelastic/params.py"
    _edit(model_copy, rel, "tip_loss_B: float = 0.97", "tip_loss_B: float = 0.971")
    changed = MV.model_version(model_copy)
    assert changed != key
    _edit(model_copy, rel, "tip_loss_B: float = 0.971", "tip_loss_B: float = 0.97")
    assert MV.model_version(model_copy) == key
    # a coefficient inside the airfoil model (the centre of pressure in separated flow)
    _edit(model_copy, "sim/rotor/aeroelastic/airfoil.py", "(x_cp_sep - 0.25))", "(x_cp_sep - 0.251))")
    assert MV.model_version(model_copy) != key


def test_an_operator_change_changes_the_normalised_tree():
    assert MV.normalised_source("y = a * b + c") != MV.normalised_source("y = a * (b + c)")
    assert MV.normalised_source("y = 1") != MV.normalised_source("y = 1.0")
    assert MV.normalised_source("y = 1e3") == MV.normalised_source("y = 1000.0")
    assert MV.normalised_source("def f():\n    'doc'\n    return 2\n") == MV.normalised_source(
        "def f():\n    return 2  # why\n")
    with pytest.raises(ValueError, match="not valid Python"):
        MV.normalised_source("def (:", "bad.py")


def test_legacy_key_is_the_byte_hash(model_copy):
    key = MV.legacy_byte_version(model_copy)
    assert key == MV.legacy_byte_version()
    _edit(model_copy, "sim/rotor/aeroelastic/params.py", "    n_flap: int = 3\n",
          "    n_flap: int = 3  # c\n")
    assert MV.legacy_byte_version(model_copy) != key  # what the new key is for


def test_the_shipped_database_is_accepted():
    db = RotorDatabase.load(DEFAULT_DATABASE)
    assert db.provenance["model_version"] == MV.model_version()
    RomRotor(DEFAULT_DATABASE)  # raises DatabaseMismatch if stale


@pytest.fixture(scope="module")
def shipped_fingerprint():
    db = RotorDatabase.load(DEFAULT_DATABASE)
    opts = db.provenance["build_config"]["contents"].get("model", {})
    return db.provenance["model_fingerprint"], MV.fingerprint(None, opts)


def test_fingerprint_of_the_shipped_database_matches_the_current_code(shipped_fingerprint):
    stored, current = shipped_fingerprint
    cmp = MV.compare_fingerprints(stored, current)
    assert cmp.matches, f"{cmp.max_deviation:.3g} at {cmp.where}\n{cmp.table()}"
    # not empty: a periodic state per case, hover thrust about the weight, a response over two revolutions
    for case in current["cases"].values():
        assert -case["mean"][2] > 15e3
        assert len(case["response"]) == MV.RESPONSE_REVS * MV.RESPONSE_SAMPLES_PER_REV


def test_fingerprint_comparison_sees_a_small_change(shipped_fingerprint):
    stored, current = shipped_fingerprint
    other = json.loads(json.dumps(current))
    other["cases"]["mu_0.30"]["response"][5][4] *= 1.0 + 1e-4  # pitch moment, 1e-4 relative
    cmp = MV.compare_fingerprints(stored, other)
    assert not cmp.matches and "mu_0.30, response sample 5, hub load M" in cmp.where
    other = json.loads(json.dumps(current))
    other["options"] = {"dpsi_deg": 2.5}
    with pytest.raises(ValueError, match="not comparable: options"):
        MV.compare_fingerprints(stored, other)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "sim.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=600)


@pytest.fixture
def shipped_copy(tmp_path):
    for p in DEFAULT_DATABASE.parent.glob("bo105_default.*"):
        if p.suffix in (".npz", ".json"):
            shutil.copy2(p, tmp_path / p.name)
    return tmp_path / DEFAULT_DATABASE.name


def test_restamp_of_a_changed_key_with_the_same_physics(shipped_copy):
    db = RotorDatabase.load(shipped_copy)
    db.provenance["model_version"] = "aeroelastic-ast-0000000000000000"  # as after a no-physics edit
    db.save(shipped_copy)
    sha = json.loads(bytes(np.load(shipped_copy)["header"].astype(np.uint8)))["content_sha256"]
    val = shipped_copy.with_name(shipped_copy.name + ".validation.json")
    doc = json.loads(val.read_text())
    doc["database"]["content_sha256"] = sha
    val.write_text(json.dumps(doc, indent=1))
    with pytest.raises(Exception, match="stale database"):
        RomRotor(shipped_copy)
    r = _cli("db", "restamp", str(shipped_copy))
    assert r.returncode == 0, r.stderr
    assert "restamped" in r.stdout and "aeroelastic-ast-0000000000000000 -> " + MV.model_version() in r.stdout
    RomRotor(shipped_copy)  # accepted again
    new = RotorDatabase.load(shipped_copy)
    assert new.provenance["restamps"][-1]["from"] == "aeroelastic-ast-0000000000000000"
    ref = RotorDatabase.load(DEFAULT_DATABASE)
    # the key the database was built with is kept through every re-stamp (the shipped one's own)
    assert MV.build_model_version(new.provenance) == MV.build_model_version(ref.provenance)
    for k, a in ref.coefs.as_dict().items():
        assert np.array_equal(a, new.coefs.as_dict()[k]), k
    new_sha = json.loads(bytes(np.load(shipped_copy)["header"].astype(np.uint8)))["content_sha256"]
    assert json.loads(val.read_text())["database"]["content_sha256"] == new_sha


def test_restamp_refuses_when_the_fingerprint_differs(shipped_copy):
    db = RotorDatabase.load(shipped_copy)
    db.provenance["model_version"] = "aeroelastic-ast-0000000000000000"
    db.provenance["model_fingerprint"]["cases"]["hover"]["mean"][2] += 5.0  # 5 N of thrust
    db.save(shipped_copy)
    before = shipped_copy.read_bytes()
    r = _cli("db", "restamp", str(shipped_copy))
    assert r.returncode == 1
    assert "another fingerprint" in r.stderr and "case hover, mean, hub load Z" in r.stderr, r.stderr
    assert shipped_copy.read_bytes() == before
    db.provenance.pop("model_fingerprint")
    db.save(shipped_copy)
    with pytest.raises(RS.RestampError, match="no numerical fingerprint stored"):
        RS.restamp(shipped_copy)


def test_db_restamp_help():
    r = _cli("db", "restamp", "--help")
    assert r.returncode == 0 and "fingerprint" in r.stdout
