"""``helisim db inspect FILE [--json]``: summarise a rotor database file (validated on load)."""

from __future__ import annotations

import json


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="db_action", metavar="ACTION")
    sub.required = True
    p = sub.add_parser("inspect", help="validate a database file and print its summary")
    p.add_argument("file", help="rotor database (.npz)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args) -> int:
    from rotor_db.store import RotorDatabase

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
