"""Benchmark of ``helisim batch``: scaling with Dask workers and the per-run cost of the batch machinery
against a plain ``helisim fly`` of the same scenario. Writes JSON; asserts nothing.

    python -m tools.bench_batch [--runs 8] [--duration-s 10] [--repeat 3]
                                [--out docs/results/bench_batch.json]

The campaign: the shipped hover (``scenarios/hover.toml``, ROM rotor, pilot model on) shortened to
``--duration-s``, ``--runs`` variants of the gross mass (2150 .. 2250 kg), every run computed (a fresh
output directory each time: nothing from the cache). Measured, ``--repeat`` times, the worker counts
interleaved (1, 2, 1, 2, ...) so that both see the same machine load:

``runs_per_second``
    ``{"1": ..., "2": ...}``: runs computed over the fan-out's wall time (from the first submit to the
    last result: without the cluster's start and the warm-up), median over the repetitions;
    ``speedup_2_over_1`` the median of the per-repetition ratios (the two runs of one repetition back to
    back).
``startup_s``
    The rest of a campaign's wall time (cluster start, the workers' numba cache loaded, the table),
    median per worker count.
``per_run_s``
    ``fly_process``: a ``python -m sim.cli fly`` of one variant in a fresh process (what a shell loop
    around ``helisim fly`` costs per run: interpreter, imports, numba cache, aircraft, database, trim,
    flight, files), median of ``--repeat``; ``flight``: the job alone on a worker (trim, flight,
    expectations, figures: ``wall_time_s`` of the table), median over all runs with 1 worker;
    ``batch_1_worker``: the fan-out's wall time per run with 1 worker.
``overhead_per_run_s``
    ``batch_1_worker - flight``: what the machinery adds to each run (submitting, moving the result, the
    cache entry, the run's directory), median over the repetitions; ``fly_process_over_batch``: how many
    times a run costs more as its own ``helisim fly`` process than inside a campaign.

Also ``machine`` (CPU, cores, load averages at the start and the end) and the ``command``.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _campaign(d: Path, runs: int, duration: float) -> Path:
    masses = np.linspace(2150.0, 2250.0, runs)
    text = (f'description = "benchmark: {runs} hovers of {duration:g} s"\n'
            f'scenario = "{(ROOT / "scenarios" / "hover.toml").as_posix()}"\n'
            f"duration_s = {duration!r}\n[grid]\nmass_kg = [{', '.join(repr(float(m)) for m in masses)}]\n"
            '[outputs]\nformats = ["npz"]\n')
    p = d / "bench_campaign.toml"
    p.write_text(text)
    return p


def main(argv=None) -> int:
    from rotor_db.atomic import atomic_write_json
    from tools.batch import run_campaign
    from tools.benchlib import load_average, machine_info

    ap = argparse.ArgumentParser(prog="python -m tools.bench_batch", description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=8, help="runs per campaign (default 8)")
    ap.add_argument("--duration-s", type=float, default=10.0, help="simulated seconds per run (default 10)")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions (default 3)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "bench_batch.json"),
                    help="the JSON written (default docs/results/bench_batch.json)")
    args = ap.parse_args(argv)
    machine = machine_info()
    rps: dict[str, list[float]] = {"1": [], "2": []}
    startup: dict[str, list[float]] = {"1": [], "2": []}
    ratios, per_run_1, flights = [], [], []
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        tmp = Path(tmp)
        camp = _campaign(tmp, args.runs, args.duration_s)
        for rep in range(args.repeat):
            this = {}
            for w in (1, 2):
                out = tmp / f"out_{rep}_{w}"
                s = run_campaign(camp, out, workers=w, progress=False)
                assert s["computed"] == args.runs and s["failed"] == 0, s["failed_runs"]
                this[w] = s["runs_per_second"]
                rps[str(w)].append(s["runs_per_second"])
                startup[str(w)].append(s["wall_time_s"] - s["fan_out_s"])
                if w == 1:
                    per_run_1.append(s["fan_out_s"] / args.runs)
                    flights += [r["wall_time_s"] for r in s.rows]
                shutil.rmtree(out)
            ratios.append(this[2] / this[1])
        fly = []
        for _ in range(args.repeat):
            out = tmp / "fly"
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "sim.cli", "fly", str(ROOT / "scenarios" / "hover.toml"),
                            "--rotor", "rom", "--duration-s", repr(args.duration_s), "--out", str(out),
                            "--no-progress"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
            fly.append(time.perf_counter() - t0)
    med = statistics.median
    flight = med(flights)
    batch1 = med(per_run_1)
    result = {
        "campaign": {"scenario": "scenarios/hover.toml", "rotor": "rom", "runs": args.runs,
                     "duration_s": args.duration_s, "repeat": args.repeat},
        "runs_per_second": {k: round(med(v), 3) for k, v in rps.items()},
        "runs_per_second_all": {k: [round(x, 3) for x in v] for k, v in rps.items()},
        "speedup_2_over_1": round(med(ratios), 3),
        "speedup_2_over_1_all": [round(x, 3) for x in ratios],
        "startup_s": {k: round(med(v), 2) for k, v in startup.items()},
        "per_run_s": {"fly_process": round(med(fly), 3), "flight": round(flight, 3),
                      "batch_1_worker": round(batch1, 3)},
        "overhead_per_run_s": round(batch1 - flight, 3),
        "fly_process_over_batch": round(med(fly) / batch1, 2),
        "machine": dict(machine, load_average_end=load_average()),
        "command": "python -m tools.bench_batch " + " ".join(argv if argv is not None else sys.argv[1:]),
    }
    atomic_write_json(args.out, result)
    import json

    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
