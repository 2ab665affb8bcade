"""Re-stamping a rotor database with the current full-model version key when its numerical fingerprint
still matches (``helisim db restamp FILE``; the rules in ``sim.rotor.model_version``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sim.rotor.model_version import (
    FINGERPRINT_TOL,
    compare_fingerprints,
    fingerprint,
    legacy_byte_version,
    model_version,
)

__all__ = ["RestampError", "restamp"]


class RestampError(ValueError):
    """The database cannot be re-stamped (fingerprint differs, or nothing to check against)."""


def _aircraft_of(db, path: Path, aircraft):
    from sim.config.aircraft import load_aircraft
    from sim.rotor.rom import rotor_config_hash

    prov = db.provenance or {}
    if aircraft is None:
        name = (((prov.get("build_config") or {}).get("contents") or {}).get("aircraft") or {}).get("config")
        if name not in (None, "bo105", "default"):
            aircraft = path.parent / name
    ac = load_aircraft(aircraft)
    want = (prov.get("aircraft") or {}).get("rotor_config_sha256")
    if rotor_config_hash(ac) != want:
        raise RestampError(
            f"{path}: the aircraft {ac.path} is not the rotor configuration the database was built for "
            f"(rotor config hash {rotor_config_hash(ac)[:12]}..., provenance {str(want)[:12]}...); "
            f"give the build's aircraft with --aircraft, or rebuild")
    return ac


def _json_dump_like(doc) -> bytes:
    """``doc`` as the writers of the sidecar JSON files write it (indent 1, insertion order)."""
    return json.dumps(doc, indent=1).encode()


def _update_sidecars(path: Path, old_sha: str, new_sha: str, new_key: str, dry_run: bool) -> list[str]:
    """Point the validation and build reports beside ``path`` at the re-stamped file (only those that
    named the file's former content hash)."""
    from rotor_db.atomic import atomic_write_bytes

    done = []
    for side, where in ((path.with_name(path.name + ".validation.json"), ("database",)),
                        (path.with_name(path.stem + ".report.json"), ())):
        if not side.exists():
            continue
        doc = json.loads(side.read_text())
        node = doc
        for k in where:
            node = node.get(k, {})
        if node.get("content_sha256") != old_sha:
            continue
        node["content_sha256"] = new_sha
        if "model_version" in node:
            node["model_version"] = new_key
        if not dry_run:
            atomic_write_bytes(side, _json_dump_like(doc))
        done.append(str(side))
    return done


def restamp(path, aircraft=None, dry_run: bool = False) -> dict:
    """Check the fingerprint of the database at ``path`` against the current full model and, if it
    matches, stamp the current version key into its provenance (see the module docstring).

    Returns a JSON-able summary: ``action`` (``"restamped"``, ``"fingerprint stamped"`` for a migrated
    database, ``"up to date"``), ``from``/``to`` keys, ``max_deviation``, ``where``, ``table``, the
    content hashes and the sidecar files updated. Raises :class:`RestampError` if the fingerprint does
    not match or there is nothing to check it against (nothing is written then)."""
    from rotor_db.store import RotorDatabase

    path = Path(path)
    db = RotorDatabase.load(path)
    prov = db.provenance or {}
    with np.load(path, allow_pickle=False) as z:
        old_sha = json.loads(bytes(z["header"].astype(np.uint8)).decode())["content_sha256"]
    stored_key = prov.get("model_version")
    key = model_version()
    stored_fp = prov.get("model_fingerprint")
    if stored_fp is None:
        legacy = legacy_byte_version()
        if stored_key not in (legacy, key):
            raise RestampError(
                f"{path}: no numerical fingerprint stored and the full model's sources are not those it was "
                f"built from (provenance model_version {stored_key!r}; these sources are {legacy!r} by their "
                f"bytes, {key!r} by their syntax tree): nothing to check the physics against; rebuild it "
                f"(`helisim build-db`), or re-stamp it with the code that built it (code_version "
                f"{prov.get('code_version')!r})")
    ac = _aircraft_of(db, path, aircraft)
    options = ((prov.get("build_config") or {}).get("contents") or {}).get("model") or {}
    current_fp = fingerprint(ac, options)
    summary = {"database": str(path), "from": stored_key, "to": key, "content_sha256_before": old_sha,
               "fingerprint_mean": {n: c["mean"] for n, c in current_fp["cases"].items()}}
    if stored_fp is None:
        prov["model_fingerprint"] = current_fp
        record = {"from": stored_key, "to": key, "max_deviation": 0.0,
                  "basis": "sources byte-identical to the build's: fingerprint taken with them"}
        summary.update(action="fingerprint stamped", max_deviation=0.0, where="", table="",
                       basis=record["basis"])
    else:
        try:
            cmp = compare_fingerprints(stored_fp, current_fp)
        except ValueError as e:
            raise RestampError(f"{path}: {e}; rebuild it (`helisim build-db`)") from None
        summary.update(max_deviation=cmp.max_deviation, where=cmp.where, table=cmp.table(),
                       tolerance=FINGERPRINT_TOL)
        if not cmp.matches:
            raise RestampError(
                f"{path}: the current full model computes another fingerprint: largest deviation "
                f"{cmp.max_deviation:.3g} (tolerance {FINGERPRINT_TOL:g}) at {cmp.where}: stored "
                f"{cmp.stored:.10g}, current {cmp.current:.10g}; the physics changed: rebuild it "
                f"(`helisim build-db`)\n{cmp.table()}")
        if stored_key == key:
            summary.update(action="up to date", content_sha256_after=old_sha, sidecars=[])
            return summary
        record = {"from": stored_key, "to": key, "max_deviation": cmp.max_deviation}
    from sim import code_version

    record["code_version"] = code_version()
    prov["restamps"] = list(prov.get("restamps") or []) + [record]
    prov["model_version"] = key
    summary["action"] = summary.get("action", "restamped")
    if dry_run:
        summary.update(content_sha256_after=None, sidecars=[], dry_run=True)
        return summary
    db.provenance = prov
    db.save(path)
    with np.load(path, allow_pickle=False) as z:
        new_sha = json.loads(bytes(z["header"].astype(np.uint8)).decode())["content_sha256"]
    summary["content_sha256_after"] = new_sha
    summary["sidecars"] = _update_sidecars(path, old_sha, new_sha, key, dry_run)
    return summary
