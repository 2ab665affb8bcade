"""Report section: flight campaigns on Dask (``helisim batch``), their scaling with workers and the cost of
the batch machinery per run (``python -m tools.bench_batch``)."""

from __future__ import annotations

from tools.report import section

_BENCH = "docs/results/bench_batch.json"


@section("campaign-scaling", "Flight campaigns: scaling and cost per run", order=95, inputs={
    "bench": (_BENCH, f"python -m tools.bench_batch --out {_BENCH}"),
})
def _campaign_scaling(r) -> str:
    camp = r.get("bench", "campaign")
    rps = r.get("bench", "runs_per_second")
    per = r.get("bench", "per_run_s")
    load = r.get("bench", "machine", {}) or {}
    r.headline("flight campaign, 2 Dask workers against 1: runs per second",
               f"{r.num(r.get('bench', 'speedup_2_over_1'), '.2f')} times")
    intro = (f"A campaign of {camp['runs']} variants of `{camp['scenario']}` ({camp['rotor']} rotor, "
             f"{r.num(camp['duration_s'], 'g')} s each, every run computed), flown {camp['repeat']} times "
             "with 1 and 2 workers interleaved so that both see the same machine load. Runs per second over "
             "the fan-out (first submit to last result); medians of the repetitions; the speed-up is the "
             "median of the per-repetition ratios.")
    rows = [("runs per second, 1 worker", r.num(rps.get("1"), ".3g")),
            ("runs per second, 2 workers", r.num(rps.get("2"), ".3g")),
            ("speed-up, 2 workers over 1", r.num(r.get("bench", "speedup_2_over_1"), ".2f")),
            ("cluster start and the rest of a campaign [s], 1 / 2 workers",
             f"{r.num(r.get('bench', 'startup_s.1'), '.1f')} / "
             f"{r.num(r.get('bench', 'startup_s.2'), '.1f')}"),
            ("one run as its own `helisim fly` process [s]", r.num(per.get("fly_process"), ".2f")),
            ("one run inside a campaign, the job alone [s]", r.num(per.get("flight"), ".2f")),
            ("one run inside a campaign, 1 worker, fan-out per run [s]",
             r.num(per.get("batch_1_worker"), ".2f")),
            ("batch machinery per run [s]", r.num(r.get("bench", "overhead_per_run_s"), ".3f")),
            ("a `helisim fly` process over a run in a campaign",
             r.num(r.get("bench", "fly_process_over_batch"), ".2f"))]
    machine = ""
    if load:
        machine = (f"\n\nMachine: {load.get('cpu', '')}, {load.get('cores', '')} cores; load average at "
                   f"the start {load.get('load_average_start', '-')}, at the end "
                   f"{load.get('load_average_end', '-')}.")
    return intro + "\n\n" + r.table(["measure", "value"], rows, align="lr") + machine
