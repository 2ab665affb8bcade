"""``helisim batch CAMPAIGN.toml``: fly every run of a campaign headless, on Dask, resumable, in one table.

Pipeline: the campaign file (``sim/campaign.py``: the base scenario and what varies -> one run per
variant) -> each run's cache key -> the runs not in the cache fan out as jobs (``tools/flightjob.py``:
trim, fly, expectations, summary figures) on ``--workers N`` local Dask workers (default 2) or an existing
cluster (``--scheduler tcp://host:port``), or in this process (``--workers 0``); each worker's numba cache
is loaded before the fan-out (``tools.jobcache.make_executor``). Outputs in ``--out DIR`` (default
``runs/<campaign name>``):

- ``runs.parquet``: one row per run (:func:`table_rows`): run id, every varied parameter, the rotor,
  status (completed, stopped, failed), the error message, the summary figures, every expectation's value
  and result, the rotor database's envelope flags, wall time, cache key;
- ``runs/<id>/``: that run's history (the campaign's ``[outputs]``) and ``summary.json``;
- ``campaign.json``: its ``status`` (``completed``: every run has a result; ``interrupted``: SIGINT or
  SIGTERM, with the ``reason``), counts (``runs``, ``completed``, ``stopped``, ``failed``,
  ``interrupted``, ``cached``, ``computed``, ``out_of_envelope``), per-expectation pass counts, wall time,
  runs per second, engine, versions;
- with ``--plots``: ``plots/`` (a channel's envelope across runs against time, a summary figure against
  each varied parameter).

Resumable and isolated: a finished run (failed ones too: deterministic) is cached in ``DIR/cache/``
(``tools/jobcache.py``) under the SHA-256 of its scenario and aircraft as flown, the rotor kind, the
recorded outputs, the rotor database's content hash (ROM) or the full model's version, the flight code
version (``jobcache.flight_code_version``) and the numerical libraries' versions, written atomically as
soon as it is done: a killed campaign resumes and recomputes nothing that finished, a second run of a
finished campaign reports every run cached. A worker lost mid-run gives a failed row that is not cached.
One campaign writes a directory at a time (a lock file).

SIGINT (Ctrl-C) or SIGTERM: no new run starts; in this process (``--workers 0``) the run in flight ends at
its next frame (its history and a summary with status ``interrupted`` in ``runs/<id>/``, not cached), on
Dask the runs still in flight are cancelled; the table and ``campaign.json`` are written with the runs not
finished as ``interrupted`` rows, and the command exits with 130 / 143. The same command resumes: what
finished is in the cache. A second signal ends it at once (what finished is still in the cache).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

log = logging.getLogger("helisim.batch")

__all__ = ["add_arguments", "run", "run_campaign", "table_rows", "run_key", "CampaignResult"]


def add_arguments(parser) -> None:
    parser.add_argument("campaign", metavar="CAMPAIGN.toml", help="campaign file (see docs/campaigns.md)")
    parser.add_argument("--out", metavar="DIR", help="output directory (default runs/<campaign name>)")
    parser.add_argument("--workers", type=int, default=2, metavar="N",
                        help="local Dask workers (default 2; 0 = in this process, no Dask)")
    parser.add_argument("--scheduler", metavar="ADDR",
                        help="address of an existing Dask scheduler (tcp://host:port), instead of local "
                             "workers")
    parser.add_argument("--rotor", choices=("rom", "full"), default=None,
                        help="main-rotor model of the runs that do not vary it (default: the campaign's, "
                             "else the scenario's, else rom)")
    parser.add_argument("--plots", action="store_true",
                        help="write plots/ (envelopes, figures against parameters)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="print campaign.json")


# ============================================================================ keys
def _libraries() -> dict:
    import numba
    import scipy

    return {"numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__}


class _Versions:
    """The key's parts shared by every run (computed once per campaign)."""

    def __init__(self):
        from tools.jobcache import flight_code_version

        self.code = flight_code_version()
        self.libraries = _libraries()
        self._db = None
        self._full = None

    def model(self, rotor: str) -> str:
        if rotor == "rom":
            if self._db is None:
                from sim.rotor.rom import DEFAULT_DATABASE
                from tools.jobcache import file_hash

                self._db = "rom:" + file_hash(DEFAULT_DATABASE)
            return self._db
        if self._full is None:
            from tools.jobcache import model_version

            self._full = model_version()
        return self._full


def run_key(run, outputs, versions: _Versions) -> str:
    """The cache key of a run (module docstring)."""
    from sim.campaign import canonical_json
    from tools.jobcache import job_key

    spec = run.key_spec(outputs)
    spec["libraries"] = versions.libraries
    ac = hashlib.sha256(canonical_json(spec["aircraft"]).encode()).hexdigest()
    return job_key(spec, ac, versions.model(run.rotor), versions.code)


# ============================================================================ the table
def table_rows(campaign, runs, results: dict, keys: dict) -> list[dict]:
    """One dict per run (the columns of ``runs.parquet``), in campaign order."""
    from sim.campaign import FIGURES

    n_expect = len(runs[0].scenario.expect) if runs else 0
    out = []
    for r in runs:
        res = results.get(r.index) or {}
        row = {"run_id": r.run_id, "run_index": r.index}
        for name in campaign.varied:
            row[name] = r.values[name]
        row["rotor"] = r.rotor
        row["status"] = res.get("status", "failed")  # no result at all: a lost run
        row["error"] = res.get("error") or ""
        fig = res.get("figures") or {}
        row["out_of_envelope"] = bool(fig.get("out_of_envelope_s", 0.0) > 0.0)
        row["envelope_limits"] = fig.get("envelope_limits", "")
        for name in FIGURES:
            v = fig.get(name, math.nan)
            row[name] = math.nan if v is None else float(v)
        ex = res.get("expects") or [None] * n_expect
        for k in range(n_expect):
            e = ex[k] if k < len(ex) else None
            if r.scenario.expect[k].kind == "range":
                row[f"expect{k}_min"] = _f(e, "min")
                row[f"expect{k}_max"] = _f(e, "max")
            else:
                row[f"expect{k}_value"] = _f(e, "value")
            row[f"expect{k}_passed"] = None if e is None else e["passed"]
        passed = [e["passed"] for e in ex if e is not None and e["passed"] is not None]
        row["expects_passed"] = int(sum(passed))
        row["expects_failed"] = int(len(passed) - sum(passed))
        row["wall_time_s"] = float(res.get("wall_time_s", math.nan))
        row["cache_key"] = keys[r.index]
        out.append(row)
    return out


def _f(e, k):
    return math.nan if e is None or e.get(k) is None else float(e[k])


def _write_parquet(path: Path, rows: list[dict], meta: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from rotor_db.atomic import atomic_open

    table = pa.Table.from_pylist(rows)
    table = table.replace_schema_metadata({b"helisim": json.dumps(meta).encode()})
    with atomic_open(path, "wb") as f:
        pq.write_table(table, f)


# ============================================================================ the campaign
class CampaignResult(dict):
    """``campaign.json`` as a dict, with the per-run table rows in ``rows`` (not written to the JSON)."""


@contextlib.contextmanager
def _lock(out: Path):
    import fcntl

    out.mkdir(parents=True, exist_ok=True)
    fh = open(out / ".batch.lock", "w")  # noqa: SIM115 - held for the whole campaign
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(f"{out}: another helisim batch is writing this directory") from None
        yield
    finally:
        fh.close()


def _run_dir_current(d: Path, key: str) -> bool:
    try:
        with open(d / "summary.json", encoding="utf-8") as f:
            return json.load(f).get("campaign", {}).get("cache_key") == key
    except (OSError, ValueError):
        return False


def _write_run_dir(out: Path, run, key: str, res: dict, outputs) -> None:
    """``runs/<id>/``: the history files (when anything was flown) and ``summary.json`` (last)."""
    from sim.io.record import write_run, write_summary

    d = out / "runs" / run.run_id
    summary = dict(res.get("summary") or {"scenario": run.scenario.name, "status": "failed",
                                          "error": res.get("error")})
    summary["campaign"] = {"run_id": run.run_id, "values": run.values, "rotor": run.rotor, "cache_key": key,
                           "figures": res.get("figures"), "expects": res.get("expects")}
    rows = res.get("rows")
    if rows is not None and np.size(rows):
        write_run(d, res["names"], res["units"], rows, summary, formats=outputs.formats)
    else:
        d.mkdir(parents=True, exist_ok=True)
        write_summary(d / "summary.json", summary)


def run_campaign(path, out=None, workers: int = 2, scheduler: str | None = None, rotor: str | None = None,
                 plots: bool = False, progress: bool = True) -> CampaignResult:
    """Fly a campaign (module docstring); returns the contents of ``campaign.json`` (and the table rows)."""
    from sim.stopping import stop_on_signals

    with stop_on_signals() as stop:
        return _run_campaign(path, out, workers, scheduler, rotor, plots, progress, stop)


def _run_campaign(path, out, workers, scheduler, rotor, plots, progress, stop) -> CampaignResult:
    from concurrent.futures import FIRST_COMPLETED, wait

    from sim.campaign import FIGURES, PARAMETERS, campaign_sha256, load_campaign
    from tools.flightjob import job_of, run_flight, warm_up
    from tools.jobcache import JobCache, SerialExecutor, make_executor

    t_start = time.perf_counter()
    camp = load_campaign(path)
    out = Path(out) if out else Path("runs") / camp.name
    runs = camp.runs(rotor)
    versions = _Versions()
    keys = {r.index: run_key(r, camp.outputs, versions) for r in runs}
    with _lock(out):
        cache = JobCache(out / "cache")
        results: dict[int, dict] = {}  # the results without their records (the table needs none)
        for r in runs:
            got = cache.load(keys[r.index], arrays=False)
            if got is not None:
                results[r.index] = got
        for r in runs:  # a run directory missing or of another version (e.g. killed before it was written)
            if r.index in results and not _run_dir_current(out / "runs" / r.run_id, keys[r.index]):
                full = cache.load(keys[r.index])
                if full is None:  # its record unreadable: fly it again
                    del results[r.index]
                else:
                    _write_run_dir(out, r, keys[r.index], full, camp.outputs)
        cached = set(results)
        todo = [r for r in runs if r.index not in cached]
        log.info("batch %s: %d runs, %d cached, %d to fly", camp.name, len(runs), len(cached), len(todo))
        bar = None
        if progress and todo:
            from tqdm import tqdm

            bar = tqdm(total=len(runs), initial=len(cached), desc=f"batch {camp.name}", unit="run",
                       file=sys.stderr)

        def finish(r, res, cacheable=True):
            if cacheable:
                cache.save(keys[r.index], res, inputs={"run_id": r.run_id, "values": r.values})
            _write_run_dir(out, r, keys[r.index], res, camp.outputs)
            results[r.index] = {k: v for k, v in res.items() if k != "rows"}
            if bar is not None:
                bar.update(1)

        engine, t_warm, t_fan, t_fan0 = "none (every run cached)", 0.0, 0.0, time.perf_counter()
        lost = 0
        if todo:
            kinds = tuple(sorted({r.rotor for r in todo if not r.error}))
            t_warm = warm_up(kinds) if kinds else 0.0  # compiles into the numba cache the workers read

            def setup():
                warm_up(kinds)

            with make_executor(workers, scheduler, setup if kinds else None) as (ex, engine):
                t_fan0 = time.perf_counter()
                if isinstance(ex, SerialExecutor):  # in this process: a stop ends the run in flight too
                    for r in todo:
                        if stop:
                            break
                        res = run_flight(job_of(r, camp.outputs), stop=stop)
                        finish(r, res, cacheable=res["status"] != "interrupted")
                else:
                    futs = {ex.submit(run_flight, job_of(r, camp.outputs)): r for r in todo}
                    pending = set(futs)
                    while pending and not stop:
                        done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                        for f in done:
                            r = futs[f]
                            try:
                                finish(r, f.result())
                            except Exception as e:  # noqa: BLE001 - a worker lost: a failed row, not cached
                                if stop:  # a Ctrl-C reached the workers too: not a failure of the run
                                    continue
                                lost += 1
                                finish(r, {"status": "failed", "error": f"worker: {type(e).__name__}: {e}",
                                           "wall_time_s": math.nan}, cacheable=False)
                    for f in pending:
                        f.cancel()
                t_fan = time.perf_counter() - t_fan0
        interrupted = bool(stop)
        if interrupted:  # the runs without a result: interrupted rows (flown again on the next run)
            for r in runs:
                results.setdefault(r.index, {"status": "interrupted", "error": f"not flown: {stop.reason}",
                                             "wall_time_s": math.nan})
        if bar is not None:
            bar.close()
        rows = table_rows(camp, runs, results, keys)
        expects = []
        for k, e in enumerate(runs[0].scenario.expect if runs else ()):
            col = [row[f"expect{k}_passed"] for row in rows]
            expects.append({"index": k, "description": e.description, "channel": e.channel, "kind": e.kind,
                            "passed": col.count(True), "failed": col.count(False),
                            "not_evaluated": sum(c is None for c in col)})
        status = [row["status"] for row in rows]
        computed = sum(results.get(r.index, {}).get("status") != "interrupted" for r in todo)  # finished now
        from sim.rotor.rom import DEFAULT_DATABASE

        summary = CampaignResult({
            "campaign": camp.name,
            "status": "interrupted" if interrupted else "completed",
            "reason": stop.reason if interrupted else None,
            "description": camp.description,
            "file": str(camp.path),
            "file_sha256": campaign_sha256(camp.path),
            "scenario": str(camp.scenario.path),
            "out": str(out),
            "runs": len(runs),
            "completed": status.count("completed"),
            "stopped": status.count("stopped"),
            "failed": status.count("failed"),
            "interrupted": status.count("interrupted"),
            "cached": len(cached),
            "computed": computed,
            "workers_lost": lost,
            "out_of_envelope": sum(row["out_of_envelope"] for row in rows),
            "out_of_envelope_runs": [row["run_id"] for row in rows if row["out_of_envelope"]],
            "failed_runs": {row["run_id"]: row["error"] for row in rows if row["status"] == "failed"},
            "expects": expects,
            "varied": {n: PARAMETERS[n].description for n in camp.varied},
            "figures": FIGURES,
            "engine": engine,
            "workers": None if scheduler else workers,
            "wall_time_s": time.perf_counter() - t_start,
            "warm_up_s": t_warm,
            "fan_out_s": t_fan,
            "runs_per_second": computed / t_fan if computed and t_fan > 0 else None,
            "rotor_database": {"path": str(DEFAULT_DATABASE), "sha256": versions.model("rom")[4:]}
            if any(r.rotor == "rom" for r in runs) else None,
            "code_version": versions.code,
            "libraries": versions.libraries,
            "table": "runs.parquet",
        })
        _write_parquet(out / "runs.parquet", rows, {k: summary[k] for k in (
            "campaign", "file", "file_sha256", "varied", "figures", "expects", "code_version")})
        if plots and not interrupted:
            from tools.batch_plots import write_plots

            summary["plots"] = [str(p) for p in write_plots(out, camp, runs, rows)]
        summary["wall_time_s"] = time.perf_counter() - t_start
        from rotor_db.atomic import atomic_write_bytes
        from sim.io.record import _jsonable

        atomic_write_bytes(out / "campaign.json",
                           (json.dumps(_jsonable(dict(summary)), indent=1, allow_nan=False) + "\n").encode())
        summary.rows = rows
        summary.exit_code = stop.exit_code if interrupted else 0
        return summary


# ============================================================================ CLI
def run(args) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    for name in ("distributed", "dask"):
        logging.getLogger(name).setLevel(logging.WARNING)
    s = run_campaign(args.campaign, args.out, args.workers, args.scheduler, args.rotor, plots=args.plots,
                     progress=not args.no_progress and sys.stderr.isatty())
    if args.json:
        from sim.io.record import _jsonable

        print(json.dumps(_jsonable(dict(s)), indent=1))
        return s.exit_code
    rps = s["runs_per_second"]
    print(f"campaign {s['campaign']}: {s['runs']} runs ({s['completed']} completed, {s['stopped']} stopped, "
          f"{s['failed']} failed" + (f", {s['interrupted']} interrupted" if s["interrupted"] else "") +
          f"; {s['cached']} from the cache, {s['computed']} flown"
          + (f", {rps:.2f} runs/s on {s['engine']}" if rps else "") + f"); wall {s['wall_time_s']:.1f} s")
    if s["out_of_envelope"]:
        ids = s["out_of_envelope_runs"]
        print(f"  {s['out_of_envelope']} run(s) left the rotor database's range: {', '.join(ids[:8])}"
              + (" ..." if len(ids) > 8 else ""))
    for rid, msg in list(s["failed_runs"].items())[:5]:
        print(f"  failed {rid}: {msg}")
    for e in s["expects"]:
        print(f"  expect {e['index']} ({e['description']}): {e['passed']} passed, {e['failed']} failed"
              + (f", {e['not_evaluated']} not evaluated" if e["not_evaluated"] else ""))
    print(f"  table: {Path(s['out']) / 'runs.parquet'}; runs: {Path(s['out']) / 'runs'}/<id>/")
    if s["status"] == "interrupted":
        print(f"helisim batch: {s['reason']}: {s['interrupted']} run(s) not finished (status interrupted); "
              f"what finished is cached, the same command resumes from there", file=sys.stderr)
    return s.exit_code


if __name__ == "__main__":  # pragma: no cover
    import argparse

    p = argparse.ArgumentParser(prog="batch")
    add_arguments(p)
    sys.exit(run(p.parse_args()))
