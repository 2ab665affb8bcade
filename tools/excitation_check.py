"""Is a sampled transfer function the rotor's own linear response? The build's excitation against one input
alone, with the full model at one flight condition: prints JSON.

    python -m tools.excitation_check --mu 0.17 --mu-z -0.0225 --pairs M/r,N/v
        [--config FILE] [--db FILE] [--settle-revs N] [--amplitude-ratios 1,-1,0.5] [--workers 2]
        [--out FILE]

The build (``tools.buildjob.run_job``) excites all 9 inputs at once, each on its own lines. On a weak
cross pair what the other inputs put on its lines can be as large as the pair: their intermodulation
(odd orders survive the antisymmetric pairs) and the start of the excitation still ringing in the
analysis window. Here the condition's job is run as the config says and, for each input named in
``--pairs``, again with only that input excited (same trim, lines, amplitudes, amplitude ratios and
settling); the single-input FRF has no other input to pollute it. Per pair: the CIFER cost between the
two (``J_all_vs_single``, ``rotor_db.metrics.cifer_cost``), both FRFs' two-amplitude linearity coherence
(the first two amplitudes, ``rotor_db.metrics.amplitude_coherence``; ``null`` with one amplitude) and
every line (rad/s, magnitude, phase in degrees). ``--settle-revs`` and ``--amplitude-ratios`` override
the config's ``[excitation]`` values (e.g. one antisymmetric pair and a single half amplitude after 30
settling revolutions: ``--settle-revs 30 --amplitude-ratios 1,-1,0.5``). Vehicle-trim targets come from
the database's provenance (``trim_schedule``; ``--db``, default the shipped file). Pairs are output/input
with the database's names (X Y Z L M N / u v w p q r theta0 theta1s theta1c). Each job takes about 20 s
on the shipped config (``--workers`` processes at a time).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

OUTPUTS = ("X", "Y", "Z", "L", "M", "N")


def parse_pairs(text: str) -> list[tuple[int, int, str]]:
    """``"M/r,N/v"`` -> [(output index, input index, name), ...]; a clear error naming a bad pair."""
    from tools.buildplan import INPUT_NAMES

    out = []
    for item in text.split(","):
        name = item.strip()
        o, _, i = name.partition("/")
        if o not in OUTPUTS or i not in INPUT_NAMES:
            raise ValueError(f"--pairs: {name!r} is not output/input with output in {' '.join(OUTPUTS)} and "
                             f"input in {' '.join(INPUT_NAMES)}")
        out.append((OUTPUTS.index(o), INPUT_NAMES.index(i), name))
    if not out:
        raise ValueError("--pairs: give at least one pair, e.g. M/r")
    return out


def single_input_spec(spec: dict, j: int) -> dict:
    """The job ``spec`` with every input's amplitude but input ``j``'s set to zero (same lines)."""
    amps = [0.0] * len(spec["amplitudes"])
    amps[j] = float(spec["amplitudes"][j])
    return dict(spec, amplitudes=amps)


def _run(spec: dict) -> dict:
    """``run_job`` with numpy's division warnings off: a single-input run's FRF columns of the inputs it
    does not excite are 0/0 (never read)."""
    from tools.buildjob import run_job

    with np.errstate(divide="ignore", invalid="ignore"):
        return run_job(spec)


def _coherence(r: dict, ratios, o: int, j: int) -> float | None:
    """Smallest two-amplitude linearity coherence over the lines of pair (o, j); None with one amplitude."""
    from rotor_db.metrics import amplitude_coherence
    from tools.excitation import amplitude_estimates

    H_all = r["H_all"]
    if len(H_all) < 2:
        return None
    # the amplitude of each estimate, by the rule that made them (placeholder runs: only the keys matter)
    amps = [b for b, _ in amplitude_estimates(dict.fromkeys(ratios, 0.0), ratios)]
    return float(amplitude_coherence(H_all[0][o, j], H_all[1][o, j], amps[0], amps[1]).min())


def compare(all_run: dict, single_runs: dict, pairs, ratios) -> list[dict]:
    """Per pair (output, input, name): J between the all-input and the single-input FRF, coherences, lines."""
    from rotor_db.metrics import cifer_cost

    out = []
    for o, j, name in pairs:
        s = single_runs[j]
        Ha, Hs = all_run["H"][o, j], s["H"][o, j]
        om = all_run["omega"][j]
        out.append({
            "pair": name,
            "J_all_vs_single": float(cifer_cost(Ha[None], Hs[None])[0]),
            "coherence_min_all": _coherence(all_run, ratios, o, j),
            "coherence_min_single": _coherence(s, ratios, o, j),
            "lines": [{"omega_rad_s": float(om[k]),
                       "all": [float(abs(Ha[k])), float(np.degrees(np.angle(Ha[k])))],
                       "single": [float(abs(Hs[k])), float(np.degrees(np.angle(Hs[k])))]}
                      for k in range(om.size)],
        })
    return out


def main(argv=None) -> int:
    from rotor_db.store import RotorDatabase
    from sim.rotor.rom import DEFAULT_DATABASE
    from tools.buildjob import job_spec
    from tools.buildplan import load_build_config

    p = argparse.ArgumentParser(prog="python -m tools.excitation_check", description=__doc__.splitlines()[0])
    p.add_argument("--mu", type=float, required=True, help="in-plane advance ratio")
    p.add_argument("--mu-z", type=float, required=True,
                   help="axial velocity ratio, positive down through the disc")
    p.add_argument("--pairs", required=True, help="output/input pairs, e.g. M/r,N/v")
    p.add_argument("--config", default=None, help="build config (default the shipped one)")
    p.add_argument("--db", default=str(DEFAULT_DATABASE),
                   help="database whose trim_schedule gives the vehicle-trim targets")
    p.add_argument("--settle-revs", type=int, default=None)
    p.add_argument("--amplitude-ratios", default=None, help="comma list, e.g. 1,-1,0.5")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default=None, help="also write the JSON here")
    args = p.parse_args(argv)
    try:
        pairs = parse_pairs(args.pairs)
        if not (math.isfinite(args.mu) and math.isfinite(args.mu_z)):
            raise ValueError(f"--mu {args.mu} / --mu-z {args.mu_z}: must be finite")
        if args.workers < 1:
            raise ValueError(f"--workers {args.workers}: must be >= 1")
        config = args.config or str(Path(DEFAULT_DATABASE).with_suffix(".toml"))
        cfg = load_build_config(config)
        schedule = None
        if cfg.trim.get("targets", "fixed") == "vehicle":
            schedule = RotorDatabase.load(args.db).provenance.get("trim_schedule")
            if schedule is None:
                raise ValueError(f"{args.db}: no trim_schedule in its provenance (needed by {config}, "
                                 f"[trim] targets = 'vehicle')")
        spec = job_spec(cfg, 0, args.mu, args.mu_z, schedule)
        ex = dict(spec["excitation"])
        if args.settle_revs is not None:
            if args.settle_revs < 0:
                raise ValueError(f"--settle-revs {args.settle_revs}: must be >= 0")
            ex["settle_revs"] = int(args.settle_revs)
        if args.amplitude_ratios is not None:
            try:
                ratios = [float(v) for v in args.amplitude_ratios.split(",")]
            except ValueError:
                raise ValueError(
                    f"--amplitude-ratios {args.amplitude_ratios!r}: give a comma list of numbers") from None
            if not ratios or ratios[0] <= 0 or len(set(ratios)) != len(ratios):
                raise ValueError(f"--amplitude-ratios {ratios}: distinct values, the first positive")
            ex["amplitude_ratios"] = ratios
        spec["excitation"] = ex
    except (ValueError, OSError) as e:
        print(f"excitation_check: {e}", file=sys.stderr)
        return 2
    inputs = sorted({j for _, j, _ in pairs})
    specs = [spec] + [single_input_spec(spec, j) for j in inputs]
    with ProcessPoolExecutor(max_workers=min(args.workers, len(specs))) as pool:
        results = list(pool.map(_run, specs))
    bad = [r.get("message") for r in results if r.get("status") != "ok"]
    if bad:
        print(f"excitation_check: the full model failed at mu {args.mu}, mu_z {args.mu_z}: {bad[0]}",
              file=sys.stderr)
        return 1
    ratios = [float(v) for v in ex["amplitude_ratios"]]
    doc = {
        "condition": {"mu": args.mu, "mu_z": args.mu_z},
        "config": str(config),
        "excitation": {"settle_revs": ex["settle_revs"], "amplitude_ratios": ratios,
                       "extrapolation": results[0].get("extrapolation")},
        "pairs": compare(results[0], dict(zip(inputs, results[1:], strict=True)), pairs, ratios),
        "job_wall_s": [float(r["wall_s"]) for r in results],
    }
    text = json.dumps(doc, indent=1)
    if args.out:
        from rotor_db.atomic import atomic_write_text

        atomic_write_text(args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
