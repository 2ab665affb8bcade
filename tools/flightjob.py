"""One flight of a campaign (``helisim batch``), as a job a Dask worker runs: trim, fly, the scenario's
``[[expect]]`` checks, the summary figures, the record to keep.

:func:`run_flight` takes a plain dict (:func:`job_of`: the run's scenario and aircraft as frozen objects,
the rotor kind, the outputs) and returns a plain dict: ``status`` (completed | stopped | failed),
``error`` (the message of a failed run: an invalid variant, no trim, a divergence, any exception: a run
never raises, so one bad variant never stops the others), the flight ``summary``, the ``figures``
(``sim.campaign.FIGURES``), ``expects`` (one dict per expectation: value(s) and passed, None when the
flight ended before its window), and the kept record (``names``, ``units``, ``rows`` decimated as the
outputs say). It writes nothing: the driver caches the result and writes the run's directory.

:func:`warm_up` flies a few frames of each rotor model so the kernels are compiled (in the driver) or
loaded from the numba cache (on each worker) before the runs fan out.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
import traceback

import numpy as np

__all__ = ["job_of", "run_flight", "warm_up", "evaluate_expectations"]


def job_of(run, outputs) -> dict:
    """The job of a ``sim.campaign.Run`` (what is sent to a worker)."""
    return {"run_id": run.run_id, "index": run.index, "scenario": run.scenario, "aircraft": run.aircraft,
            "rotor_aircraft": run.rotor_aircraft, "rotor": run.rotor, "error": run.error, "outputs": outputs}


def evaluate_expectations(scenario, names, rows) -> list[dict]:
    """Every expectation of ``scenario`` on the flown record: ``value`` (for ``range``: ``min`` and
    ``max``) and ``passed``; None for both when the record ends before the expectation's window."""
    names = list(names)
    data = np.asarray(rows, float)
    t = data[:, names.index("t")] if len(data) else np.zeros(0)
    out = []
    for e in scenario.expect:
        r = {"description": e.description, "channel": e.channel, "kind": e.kind, "passed": None}
        if e.kind == "range":
            r.update(min=None, max=None)
        else:
            r["value"] = None
        if len(t) and e.window[1] <= t[-1] + 1e-9:
            value, ok = e.check(t, data[:, names.index(e.channel)])
            if e.kind == "range":
                r.update(min=float(value[0]), max=float(value[1]))
            else:
                r["value"] = float(value)
            r["passed"] = bool(ok)
        out.append(r)
    return out


@contextlib.contextmanager
def _quiet_rotor_log():
    """The ROM's out-of-envelope warnings off during a campaign's flight (the flag is in the run's row)."""
    lg = logging.getLogger("helisim.rom")
    old = lg.level
    lg.setLevel(logging.ERROR)
    try:
        yield
    finally:
        lg.setLevel(old)


def _failed(job, message: str, t0: float) -> dict:
    return {"run_id": job["run_id"], "status": "failed", "error": message, "summary": None,
            "figures": None, "expects": None, "names": [], "units": [], "rows": np.zeros((0, 0)),
            "wall_time_s": time.perf_counter() - t0, "pid": os.getpid()}


def run_flight(job: dict, stop=None) -> dict:
    """Fly one run of a campaign (see the module docstring). ``stop`` (a :class:`sim.stopping.StopRequest`,
    in the driver's process only): once set, the flight ends at the next frame with status
    ``interrupted`` (what was flown is in the result)."""
    from sim.campaign import run_figures
    from sim.loop import Flight, FlightDiverged, make_rotor

    t0 = time.perf_counter()
    if job.get("error"):
        return _failed(job, job["error"], t0)
    sc = job["scenario"]
    with _quiet_rotor_log():
        try:
            rotor = make_rotor(job["rotor"], job["rotor_aircraft"])
            flight = Flight(sc, rotor=job["rotor"], rotor_model=rotor, aircraft=job["aircraft"])
        except (ValueError, RuntimeError) as e:  # no trim (TrimFailure), a bad database, a bad value
            return _failed(job, f"{type(e).__name__}: {e}", t0)
        except Exception as e:  # noqa: BLE001 - any other error of this variant is its row's message
            return _failed(job, f"{type(e).__name__}: {e} ({_where(e)})", t0)
        try:
            res = flight.run(stop=stop)
        except FlightDiverged as e:  # what was flown is in e.result, its summary says failed
            res = e.result
        except Exception as e:  # noqa: BLE001
            return _failed(job, f"{type(e).__name__}: {e} ({_where(e)})", t0)
    names, units = list(res.schema.names), list(res.schema.units)
    data = res.data
    summary = res.summary
    out = job["outputs"]
    keep = out.select(names)
    idx = np.arange(0, len(data), out.decimation)
    if len(data) and idx[-1] != len(data) - 1:
        idx = np.append(idx, len(data) - 1)  # always the last frame flown (the end state)
    return {
        "run_id": job["run_id"],
        "status": summary["status"],
        "error": summary.get("error"),
        "summary": summary,
        "figures": run_figures(names, data, summary),
        "expects": evaluate_expectations(sc, names, data),
        "names": [names[i] for i in keep],
        "units": [units[i] for i in keep],
        "rows": np.ascontiguousarray(data[np.ix_(idx, keep)]),
        "wall_time_s": time.perf_counter() - t0,
        "pid": os.getpid(),
    }


def _where(e: BaseException) -> str:
    """File and line where an unexpected exception was raised (the innermost frame)."""
    tb = traceback.extract_tb(e.__traceback__)
    return f"{os.path.basename(tb[-1].filename)}:{tb[-1].lineno}" if tb else "?"


def warm_up(rotors=("rom",)) -> float:
    """Fly 10 frames of the shipped hover in turbulence with each rotor model of ``rotors`` (compiles the
    flight's kernels, or loads them from the numba cache); returns the wall time [s]."""
    import dataclasses

    from sim.loop import Flight
    from sim.scenario import Turbulence, load_scenario, scenarios_dir

    t0 = time.perf_counter()
    sc = load_scenario(scenarios_dir() / "hover.toml")
    sc = dataclasses.replace(sc, turbulence=Turbulence(7.7, 0))
    with _quiet_rotor_log():
        for kind in rotors:
            Flight(sc, rotor=kind, duration=10 * sc.dt).run()
    return time.perf_counter() - t0
