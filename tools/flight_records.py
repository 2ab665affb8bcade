"""Record ROM flights and compare two recordings (e.g. two versions of the code): prints JSON.

    PYTHONPATH=OLD_TREE python -m tools.flight_records record old.npz     (run from each tree)
    PYTHONPATH=NEW_TREE python -m tools.flight_records record new.npz
    python -m tools.flight_records compare old.npz new.npz

``record`` flies, with the ROM rotor and the shipped database, 10 s of the ``hover`` scenario without and
with the pilot model and 6 s of ``lateral_cyclic_40kn`` with it, and saves every channel but
``frame_wall``. ``compare`` gives per flight whether the records are identical, the largest difference of
a vehicle channel relative to that channel's largest magnitude (and which channel), and the same over the
ROM states (relative to the largest state).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from rotor_db.atomic import atomic_savez

FLIGHTS = (("hover.toml", 10.0, False), ("hover.toml", 10.0, True), ("lateral_cyclic_40kn.toml", 6.0, True))


def record(path: str) -> None:
    from sim.loop import Flight
    from sim.scenario import load_scenario, scenarios_dir

    out = {}
    for name, duration, pilot in FLIGHTS:
        sc = load_scenario(scenarios_dir() / name)
        f = Flight(sc, rotor="rom", duration=duration)
        if not pilot:
            f.autopilot = None
        r = f.run()
        keep = [i for i, n in enumerate(r.schema.names) if n != "frame_wall"]
        key = f"{name}_pilot_{pilot}"
        out[key] = r.data[:, keep]
        out[key + "_names"] = np.array([r.schema.names[i] for i in keep])
    atomic_savez(path, **out)


def compare(path_a: str, path_b: str) -> dict:
    a, b = np.load(path_a), np.load(path_b)
    res = {}
    for k in a.files:
        if k.endswith("_names"):
            continue
        A, B = a[k], b[k]
        names = [str(n) for n in a[k + "_names"]]
        if A.shape != B.shape or names != [str(n) for n in b[k + "_names"]]:
            res[k] = {"identical": False, "error": f"shapes {A.shape} vs {B.shape} or channels differ"}
            continue
        veh = [i for i, n in enumerate(names) if not n.startswith("rom_r")]
        rom = [i for i, n in enumerate(names) if n.startswith("rom_r")]
        d = np.abs(A - B)
        rel = d[:, veh].max(0) / np.maximum(np.abs(A[:, veh]).max(0), 1e-300)
        j = int(np.argmax(rel))
        res[k] = {"identical": bool(np.array_equal(A, B)), "vehicle_max_rel": float(rel[j]),
                  "vehicle_channel": names[veh[j]],
                  "rom_states_max_rel": float(d[:, rom].max() / np.abs(A[:, rom]).max()) if rom else None}
    return res


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out")
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = p.parse_args(argv)
    if args.cmd == "record":
        record(args.out)
        print(json.dumps({"written": args.out}))
    else:
        print(json.dumps(compare(args.a, args.b), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
