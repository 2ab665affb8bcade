"""The model order a rotor database's data ask for: every sampled condition fitted alone at several orders.

    python -m tools.order_check CONFIG [--cache DIR] [--orders 3:4,1:5] [--json]

reads the finished condition jobs of a build (its job cache, ``<output>.cache`` of the config by
default) and, for every condition and every candidate order (n_real, n_complex) of one pole set per
input, fits the condition's transfer functions alone: vector fitting for the poles (``rotor_db.fit.
vector_fit``), least squares for the residues and the feedthrough terms of the config. It prints the CIFER
cost J averaged over the condition's significant pairs (docs/identification.md). The global b-spline fit
cannot do better at a condition than its order allows there, so a candidate whose costs stay high shows a
missing pole or a pole of the wrong kind (a real one where the data have a pair) before a build spends
its half hour on the fit. Vector fitting is a local search: the cost of a candidate is what it found,
an upper bound on what the order can do.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["condition_cost", "order_table", "read_conditions", "main"]


def condition_cost(H, omega, significant, n_real: int, n_cplx: int, terms=(True, True, False),
                   iterations: int = 20) -> float:
    """Mean CIFER cost over the significant pairs of one condition fitted alone with ``n_real`` real
    poles and ``n_cplx`` complex pairs per input. ``H (n_out, n_in, n_f)`` complex, ``omega (n_in, n_f)``
    [rad/s], ``significant (n_out, n_in)`` bool; ``terms`` the feedthrough polynomial (s^0, s^1, s^2)."""
    from rotor_db.fit import residue_fit, vector_fit
    from rotor_db.metrics import cifer_cost

    H = np.asarray(H, dtype=np.complex128)
    W = np.asarray(omega, dtype=float)
    sig = np.asarray(significant, dtype=bool)
    costs = []
    for j in range(H.shape[1]):
        if not sig[:, j].any():
            continue
        s, o = vector_fit(H[:, j : j + 1], W[j : j + 1], n_real, n_cplx, terms, iterations)
        J = cifer_cost(residue_fit(H[:, j, :], W[j], s, o, n_real, terms), H[:, j, :])
        costs.extend(J[sig[:, j]])
    return float(np.mean(costs)) if costs else float("nan")


def read_conditions(cache_dir) -> list[dict]:
    """The finished condition jobs of a build's job cache: dicts with ``mu``, ``mu_z``, ``H``, ``omega``,
    ``significant``, sorted by (mu, mu_z). A condition cached by several model versions is taken from
    its newest file."""
    from tools.jobcache import JobCache

    cache = JobCache(cache_dir, readonly=True)
    if not cache.dir.is_dir():
        raise FileNotFoundError(f"{cache.dir}: no job cache here (build the database first, or give --cache)")
    found: dict = {}
    for p in cache.entries():
        r = cache.load(p.stem)
        if r is None or r.get("status") != "ok" or "H" not in r:
            continue  # trim-schedule and density entries, failed conditions
        k = (round(float(r["mu"]), 9), round(float(r["mu_z"]), 9))
        t = p.stat().st_mtime
        if k not in found or t > found[k][0]:
            found[k] = (t, {"mu": k[0], "mu_z": k[1], "H": r["H"], "omega": r["omega"],
                            "significant": r["significant"]})
    if not found:
        raise ValueError(f"{cache.dir}: no finished condition jobs in this cache")
    return [found[k][1] for k in sorted(found)]


def order_table(conditions, candidates, terms=(True, True, False)) -> dict:
    """Per condition the cost of each candidate order, and each candidate's mean and maximum."""
    rows = []
    for c in conditions:
        costs = [condition_cost(c["H"], c["omega"], c["significant"], nr, nc, terms) for nr, nc in candidates]
        rows.append({"mu": c["mu"], "mu_z": c["mu_z"], "J_ave": costs})
    J = np.array([r["J_ave"] for r in rows])
    summary = [{"n_real": nr, "n_complex": nc, "states_per_input": nr + 2 * nc,
                "J_ave_mean": float(np.nanmean(J[:, i])), "J_ave_median": float(np.nanmedian(J[:, i])),
                "J_ave_max": float(np.nanmax(J[:, i]))} for i, (nr, nc) in enumerate(candidates)]
    return {"candidates": [list(c) for c in candidates], "conditions": rows, "summary": summary}


def _orders(text: str) -> list[tuple[int, int]]:
    try:
        out = [tuple(int(v) for v in item.split(":")) for item in text.split(",")]
        if not out or any(len(o) != 2 or min(o) < 0 or sum(o) < 1 for o in out):
            raise ValueError
        return out
    except ValueError:
        raise ValueError(
            f"--orders {text!r}: give n_real:n_complex pairs separated by commas, e.g. 3:4,1:5"
        ) from None


def main(argv=None) -> int:
    from tools.buildplan import load_build_config

    p = argparse.ArgumentParser(prog="python -m tools.order_check", description=__doc__.splitlines()[0])
    p.add_argument("config", metavar="CONFIG",
                   help="build config TOML (e.g. rotor_db/data/bo105_default.toml)")
    p.add_argument("--cache", metavar="DIR",
                   help="job cache directory (default: <output>.cache of the config)")
    p.add_argument("--orders", help="candidate orders n_real:n_complex,... (default: the config's, 3:4, 1:5, "
                                    "2:5, 3:5)")
    p.add_argument("--json", action="store_true", help="print the whole table as JSON")
    a = p.parse_args(argv)
    try:
        cfg = load_build_config(a.config)
        out = Path(cfg.output_file or Path(cfg.path).with_suffix(".npz"))
        cache = Path(a.cache) if a.cache else out.with_name(out.name + ".cache")
        if a.orders:
            cands = _orders(a.orders)
        else:
            cands = [tuple(o) for o in cfg.identification["orders"]]
            cands += [c for c in ((3, 4), (1, 5), (2, 5), (3, 5)) if c not in cands]
        table = order_table(read_conditions(cache), cands, tuple(cfg.identification["terms"]))
    except (OSError, ValueError) as e:
        print(f"order_check: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(table, indent=1))
        return 0
    head = "".join(f"  {nr}r+{nc}c".rjust(10) for nr, nc in cands)
    print(f"{'mu':>6} {'mu_z':>7}{head}   (J_ave over the significant pairs, each condition fitted alone)")
    for r in table["conditions"]:
        print(f"{r['mu']:6.3f} {r['mu_z']:7.3f}" + "".join(f"{v:10.1f}" for v in r["J_ave"]))
    for key in ("J_ave_median", "J_ave_max"):
        print(f"{key[6:]:>14}" + "".join(f"{s[key]:10.1f}" for s in table["summary"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
