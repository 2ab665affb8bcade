"""``helisim db inspect FILE [--json]``: summarise a rotor database file (validated on load).

``helisim db restamp FILE [--aircraft PATH] [--dry-run] [--json]``: recompute the full model's numerical
fingerprint with the current code and, only if it matches the one stored at build time, stamp the
current version key of the full model into the database's provenance without rebuilding
(``sim.rotor.model_version``). Exit 1 when the fingerprint differs (the physics changed: rebuild).
"""

from __future__ import annotations

import json
import sys


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="db_action", metavar="ACTION")
    sub.required = True
    p = sub.add_parser("inspect", help="validate a database file and print its summary")
    p.add_argument("file", help="rotor database (.npz)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    r = sub.add_parser(
        "restamp",
        help="re-stamp a database with the current full-model version if its numerical fingerprint "
        "still matches (no rebuild)",
        description="Recompute the full model's numerical fingerprint (hover and mu 0.3: periodic hub "
        "loads and a step response) with the current code; if it matches the one stored at build time "
        "within the tolerance, stamp the current version key into the provenance. Exit 1 if it differs.",
    )
    r.add_argument("file", help="rotor database (.npz)")
    r.add_argument("--aircraft", default=None,
                   help="aircraft TOML the database was built for (default: from its build config)")
    r.add_argument("--dry-run", action="store_true", help="compare only, write nothing")
    r.add_argument("--json", action="store_true", help="print the result as JSON")


def _restamp(args) -> int:
    from sim.rotor.model_version import FINGERPRINT_TOL
    from sim.rotor.restamp import RestampError, restamp

    try:
        res = restamp(args.file, aircraft=args.aircraft, dry_run=args.dry_run)
    except RestampError as e:
        print(f"helisim db restamp: {e}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(res, indent=2, sort_keys=True))
        return 0
    print(f"{args.file}: {res['action']}{' (dry run: nothing written)' if res.get('dry_run') else ''}")
    print(f"  model version: {res['from']} -> {res['to']}")
    for name, mean in res["fingerprint_mean"].items():
        loads = ", ".join(f"{n} {v:.6g}" for n, v in zip(("X", "Y", "Z", "L", "M", "N"), mean, strict=True))
        print(f"  fingerprint {name}: mean hub loads [N, N m] {loads} (current code)")
    if res.get("basis"):
        print(f"  {res['basis']}")
    if res.get("table"):
        print(f"  fingerprint deviation (each quantity over its load scale; tolerance {FINGERPRINT_TOL:g}):")
        for line in res["table"].splitlines():
            print("    " + line)
        where = f" at {res['where']}" if res["max_deviation"] > 0 else " (bit for bit the same)"
        print(f"  largest: {res['max_deviation']:.3g}{where}")
    if res.get("content_sha256_after") and res["content_sha256_after"] != res["content_sha256_before"]:
        print(f"  content sha256: {res['content_sha256_before'][:16]}... -> "
              f"{res['content_sha256_after'][:16]}...")
    for side in res.get("sidecars", []):
        print(f"  updated {side}")
    return 0


def run(args) -> int:
    from rotor_db.store import RotorDatabase

    if args.db_action == "restamp":
        return _restamp(args)

    if args.db_action == "inspect":
        db = RotorDatabase.load(args.file)  # raises ValueError naming what is wrong
        summ = db.summary()
        if args.json:
            print(json.dumps(summ, indent=2, sort_keys=True))
            return 0
        print(f"{args.file}: {summ['format']} version {summ['version']}")
        for p in summ["parameters"]:
            lo, hi = p["envelope"]
            print(
                f"  parameter {p['name']} [{p['unit']}]: envelope [{lo:g}, {hi:g}], degree {p['degree']}, "
                f"{len(p['knots'])} knots"
            )
        print("  inputs:  " + ", ".join(f"{i['name']} [{i['unit']}]" for i in summ["inputs"]))
        print("  outputs: " + ", ".join(f"{o['name']} [{o['unit']}]" for o in summ["outputs"]))
        st = summ["structure"]
        terms = [n for n, t in zip(("A0", "A1", "A2"), st["terms"], strict=False) if t]
        print(
            f"  states: {summ['n_states']} ({summ['n_poles']} poles in {len(st['groups'])} group(s), orders "
            f"{st['orders']} (n_real, n_complex)); polynomial terms: {', '.join(terms) or 'none'}"
        )
        print(f"  spline basis functions per quantity: {summ['n_basis']}")
        for k, v in summ["metrics"].items():
            if isinstance(v, list):  # per-pair tables: their worst entry (full table with --json)
                import numpy as np

                a = np.asarray(v, dtype=float)
                print(f"  metric {k}: shape {list(a.shape)}, max {a.max():.4g}")
            else:
                print(f"  metric {k}: {v}")
        prov = summ["provenance"]
        for k in ("method", "code_version", "created_utc"):
            if k in prov:
                print(f"  {k}: {prov[k]}")
        return 0
    raise ValueError(f"db: unknown action {args.db_action!r}")
