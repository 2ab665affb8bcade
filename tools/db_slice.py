"""A rotor database's frequency response along a line of flight conditions (what it holds between samples).

    python -m tools.db_slice [DB] --pair M/w --mu 0:0.05:0.005 --mu-z 0.0225 [--omega 0.3,1,3,10]

prints JSON: per mu, |H| of the pair at each frequency [output unit per input unit], the largest single
pole term of it (``largest_term``: far above |H| means poles cancel each other, which the samples do not
see and the b-splines between them do) and the three slowest poles' real parts [1/s]. Pairs are named
output/input with the database's names (X Y Z L M N / u v w p q r theta0 theta1s theta1c). A quick
look at the smoothness of the identified b-splines between the sampled conditions (``helisim
validate-db`` gives the held-out costs).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np


def _range(text: str, name: str) -> np.ndarray:
    try:
        if ":" in text:
            a, b, c = (float(v) for v in text.split(":"))
            if c <= 0 or b < a:
                raise ValueError
            return np.arange(a, b + 0.5 * c, c)
        return np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise ValueError(f"{name} {text!r}: give start:stop:step (step > 0) or a comma list") from None


def main(argv=None) -> int:
    from rotor_db.store import RotorDatabase
    from sim.rotor.rom import DEFAULT_DATABASE

    p = argparse.ArgumentParser(prog="python -m tools.db_slice", description=__doc__.splitlines()[0])
    p.add_argument("db", nargs="?", default=str(DEFAULT_DATABASE), help="rotor database file")
    p.add_argument("--pair", required=True, help="output/input, e.g. M/w")
    p.add_argument("--mu", required=True, help="advance ratios: start:stop:step or a comma list")
    p.add_argument("--mu-z", type=float, required=True, help="axial ratio (down through the disc)")
    p.add_argument("--omega", default="0.3,1,3,10", help="frequencies [rad/s], comma list")
    a = p.parse_args(argv)
    try:
        db = RotorDatabase.load(a.db)
        mus, om = _range(a.mu, "--mu"), _range(a.omega, "--omega")
    except (OSError, ValueError) as e:  # a missing or bad file (the loader names it), a bad range
        print(f"db_slice: {e}", file=sys.stderr)
        return 2
    outs, ins = list(db.output_names), list(db.input_names)
    try:
        o_name, i_name = a.pair.split("/")
        o, i = outs.index(o_name), ins.index(i_name)
    except ValueError:
        print(f"db_slice: --pair {a.pair!r}: expected output/input with outputs {outs} and inputs {ins}",
              file=sys.stderr)
        return 2
    (mu_lo, mu_hi), (mz_lo, mz_hi) = db.envelope
    rows = []
    for mu in mus:
        if not (mu_lo <= mu <= mu_hi and mz_lo <= a.mu_z <= mz_hi):
            print(f"db_slice: (mu {mu:g}, mu_z {a.mu_z:g}) is outside the envelope {db.envelope.tolist()}",
                  file=sys.stderr)
            return 2
        pt = np.array([[mu, a.mu_z]])
        H = db.frequency_response(pt, np.tile(om, (len(ins), 1)))[0][o, i]
        P = db.poles(pt)[0]
        T, blk_in = db.pole_terms(pt, np.tile(om, (len(ins), 1)))
        big = np.abs(T[0, o][blk_in == i]).max(axis=0)
        rows.append({"mu": round(float(mu), 10), "abs_H": [float(v) for v in np.abs(H)],
                     "largest_term": [float(v) for v in big],
                     "slowest_poles_real_1_s": [float(v) for v in np.sort(P.real)[::-1][:3]]})
    print(json.dumps({"database": a.db, "pair": a.pair, "mu_z": a.mu_z, "omega_rad_s": om.tolist(),
                      "units": f"{db.output_units[o]} per {db.input_units[i]}", "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
