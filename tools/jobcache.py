"""On-disk cache of finished jobs, so an interrupted build, study or campaign resumes without recomputing.

Every offline study runs its independent jobs through :func:`cached_stage` (the database build, its
trim targets and density jobs, ``helisim vibration``, ``helisim design-study``) or, for ``helisim batch``,
through the same cache and :func:`make_executor` with a loop of its own (a failed run is a row, a lost
worker is not cached): the jobs not yet in the cache fan out on :func:`make_executor` (a Dask
``LocalCluster``, an existing scheduler, or in-process), each finished job is cached the moment it is
done, with a progress bar.

A job's key is the SHA-256 of the canonical JSON of (the job spec -- condition, trim, excitation and model
options, aircraft --, the aircraft file's content hash, the model version, the job-code version), see
:func:`job_key`. The model version is the full model's version key (``sim.rotor.model_version``: from
the normalised syntax tree of its modules, so a comment or a re-wrapped line keeps the cache, a changed
coefficient does not); the job-code version a hash of ``tools/buildjob.py`` and ``tools/excitation.py``
(for a flight of a campaign, :func:`flight_code_version`, with the rotor database's content hash as the
model version): editing either invalidates the cache (a stale result is never reused).

Each entry is one ``<key>.npz`` (no pickle): the array results plus a JSON ``meta`` (uint8) with the
scalars, strings and the key's inputs. Writes are atomic (:mod:`rotor_db.atomic`): a build killed
mid-write leaves either no entry or a complete one. An unreadable entry (e.g. truncated by a full disk) is
treated as missing and recomputed.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import sys
import warnings
from concurrent.futures import Executor, Future, as_completed
from pathlib import Path

import numpy as np

from rotor_db.atomic import atomic_savez, temporary_files

log = logging.getLogger("helisim.jobcache")

__all__ = ["JobCache", "job_key", "model_version", "source_hash", "file_hash", "job_code_version",
           "density_code_version", "vehicle_trim_code_version", "flight_code_version", "aircraft_hash",
           "SerialExecutor", "make_executor", "fan_out", "cached_stage"]

_ROOT = Path(__file__).resolve().parent.parent


def source_hash(paths) -> str:
    """SHA-256 (hex) over the (repo-relative name, bytes) of the files, in sorted order."""
    h = hashlib.sha256()
    for p in sorted(Path(p) for p in paths):
        try:
            rel = p.resolve().relative_to(_ROOT)
        except ValueError:
            rel = p.name
        h.update(str(rel).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def model_version() -> str:
    """The full model's version key, ``aeroelastic-ast-<16 hex>`` (``sim.rotor.model_version``)."""
    from sim.rotor.model_version import model_version as key

    return key()


def job_code_version() -> str:
    files = [_ROOT / "tools" / "buildjob.py", _ROOT / "tools" / "excitation.py"]
    return "buildjob-" + source_hash(files)[:16]


def density_code_version() -> str:
    """Version of the density-correction job (it uses the condition job's rotor and hub motion)."""
    files = [_ROOT / "tools" / "densityjob.py", _ROOT / "tools" / "buildjob.py"]
    return "densityjob-" + source_hash(files)[:16]


def vehicle_trim_code_version() -> str:
    """Version of the vehicle-trim target job (``tools/trimtargets.py``): it trims the whole helicopter,
    so it covers the airframe, trim and solver code besides the rotor's (the model version)."""
    files = [_ROOT / "tools" / "trimtargets.py", _ROOT / "tools" / "buildjob.py",
             *sorted((_ROOT / "sim" / "trim").glob("*.py")), _ROOT / "sim" / "airframe.py",
             _ROOT / "sim" / "solvers.py",
             *sorted((_ROOT / "sim" / "core").glob("*.py"))]
    return "vehicletrim-" + source_hash(files)[:16]


def flight_code_version() -> str:
    """Version of a flight of ``helisim batch``: ``flight-<16 hex>`` over every source file a headless
    flight runs (``sim/**/*.py`` but the command-line verbs, ``rotor_db/*.py``, the pilot gains tables in
    ``sim/config``) and the job, ``tools/flightjob.py``: any change to them recomputes a campaign's runs."""
    sim = _ROOT / "sim"
    files = [p for p in sim.rglob("*.py") if p.parent.name != "commands" and p.name != "cli.py"]
    files += list((_ROOT / "rotor_db").glob("*.py")) + list((sim / "config").glob("*.npz"))
    files.append(_ROOT / "tools" / "flightjob.py")
    return "flight-" + source_hash(files)[:16]


def aircraft_hash(aircraft) -> str:
    """SHA-256 of a whole ``AircraftConfig`` (a vehicle trim depends on all of it: mass, centre of
    gravity, fuselage, empennage, tail rotor; ``sim.rotor.rom.rotor_config_hash`` covers the rotor only)."""
    from sim.rotor.rom import _canon

    return hashlib.sha256(json.dumps(_canon(aircraft), sort_keys=True).encode()).hexdigest()


def file_hash(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def job_key(spec: dict, aircraft_sha256: str, model_ver: str, code_ver: str) -> str:
    doc = {"spec": spec, "aircraft_sha256": aircraft_sha256, "model_version": model_ver, "job_code": code_ver}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _split(result: dict):
    arrays, meta = {}, {}
    for k, v in result.items():
        if isinstance(v, np.ndarray):
            arrays[k] = v
        else:
            meta[k] = v
    return arrays, meta


class JobCache:
    """A directory of finished jobs (see the module docstring)."""

    def __init__(self, directory, readonly: bool = False):
        self.dir = Path(directory)
        self.readonly = bool(readonly)
        if self.readonly:  # a reader (e.g. validate-db) must not touch the files of a build in progress
            return
        self.dir.mkdir(parents=True, exist_ok=True)
        # temporary files of a build that was killed mid-write (one build per cache directory at a time)
        for p in temporary_files(self.dir, "*.npz"):
            p.unlink(missing_ok=True)

    def path(self, key: str) -> Path:
        return self.dir / f"{key}.npz"

    def has(self, key: str) -> bool:
        return self.load(key) is not None

    def load(self, key: str, arrays: bool = True) -> dict | None:
        """The cached result of ``key`` or None (missing or unreadable); ``arrays=False``: its scalars and
        strings only (the arrays are not read)."""
        p = self.path(key)
        if not p.exists():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                data = {k: z[k] for k in (z.files if arrays else ["meta"])}
            meta = json.loads(bytes(data.pop("meta").astype(np.uint8)).decode())
        except Exception:  # noqa: BLE001 - any damage means "not cached"
            return None
        if meta.pop("_key", None) != key:
            return None
        meta.pop("_inputs", None)
        meta.update(data)
        return meta

    def save(self, key: str, result: dict, inputs: dict | None = None) -> Path:
        """Atomically store ``result`` (arrays + JSON-able scalars) under ``key``."""
        if self.readonly:
            raise PermissionError(f"{self.dir}: job cache opened read-only")
        arrays, meta = _split(result)
        meta = dict(meta, _key=key, _inputs=inputs or {})
        raw = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)
        return atomic_savez(self.path(key), meta=raw, **arrays)

    def entries(self) -> list[Path]:
        return sorted(p for p in self.dir.glob("*.npz") if len(p.stem) == 64)


# ============================================================================ fan-out
class SerialExecutor(Executor):
    """A ``concurrent.futures.Executor`` that runs each task in the calling process at submit time."""

    def submit(self, fn, /, *args, **kwargs):
        f = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as e:  # noqa: BLE001 - handed to the caller through the future
            f.set_exception(e)
        return f


def _setup_workers(client, setup) -> None:
    """``setup()`` on every worker (Dask's ``Client.run``); where it fails (e.g. a worker lost under load)
    only a warning: the worker loads the kernels on its first task instead."""
    if setup is None:
        return
    try:
        client.run(setup)
    except Exception as e:  # noqa: BLE001 - the warm-up is an optimisation, the tasks still run
        log.warning("the workers' warm-up failed (%s: %s); they load the kernels on their first task",
                    type(e).__name__, e)


@contextlib.contextmanager
def _workers_ignore_sigint():
    """While the local workers are spawned, SIGINT is ignored: they start ignoring it (a Python process
    started with SIGINT ignored installs no KeyboardInterrupt handler), so that Ctrl-C at a terminal,
    which reaches the whole process group, is handled by this process alone (it stops and shuts the
    cluster down) instead of ending every worker with a traceback."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextlib.contextmanager
def make_executor(workers: int, scheduler: str | None, setup=None):
    """The executor of a fan-out: in-process (``workers <= 0`` or ``scheduler="serial"``), an existing
    Dask scheduler at ``scheduler``, or a Dask ``LocalCluster`` of ``workers`` single-threaded processes
    (``NUMBA_NUM_THREADS=1``, this package on their path). ``setup`` (optional) runs once on every Dask
    worker before the executor is handed out, e.g. to load the numba cache of the kernels the tasks use
    (the driver compiles them first, so the workers only read the cache). Yields ``(executor,
    description)``."""
    if scheduler == "serial" or (scheduler is None and workers <= 0):
        yield SerialExecutor(), "serial"
        return
    from dask.distributed import Client, LocalCluster

    for name in ("distributed", "dask"):  # after the import: distributed configures its loggers on import
        logging.getLogger(name).setLevel(logging.WARNING)

    if scheduler:
        with Client(scheduler) as client:
            _setup_workers(client, setup)
            yield client.get_executor(pure=False), f"dask {scheduler}"
        return
    env = {
        "NUMBA_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "PYTHONPATH": os.pathsep.join(
            [str(_ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
        ),
    }
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # inherited by the spawned worker processes
    try:
        with warnings.catch_warnings(), _workers_ignore_sigint():
            # "Port 8787 is already in use": another cluster's, harmless here
            warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None,
                                   processes=True, silence_logs=logging.ERROR)
        with cluster, Client(cluster) as client:
            _setup_workers(client, setup)
            yield client.get_executor(pure=False), f"dask LocalCluster({workers} workers)"
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def fan_out(fn, specs, todo, finish, workers, scheduler) -> str:
    """Run ``fn(specs[i])`` for each i of ``todo`` on the executor of (workers, scheduler), calling
    ``finish(i, result)`` as each one ends (serially: one at a time, each cached as soon as it is done).
    Returns the engine's description."""
    with make_executor(workers, scheduler) as (ex, engine):
        if isinstance(ex, SerialExecutor):
            for i in todo:
                finish(i, ex.submit(fn, specs[i]).result())
        else:
            futs = {ex.submit(fn, specs[i]): i for i in todo}
            for f in as_completed(futs):
                finish(futs[f], f.result())
    return engine


def cached_stage(fn, specs: dict, keys: dict, cache, what: str, workers, scheduler, progress,
                  first_in_driver: bool = False) -> tuple[dict, int, int]:
    """Run ``fn`` on every spec of ``specs`` ({i: spec}) whose ``keys[i]`` is not in ``cache``, fanned out,
    each result cached as soon as it is done; a progress bar labelled ``what``. ``first_in_driver``: the
    first one to compute runs in this process first (it compiles or loads every kernel the stage uses
    before the workers read the numba cache: concurrent first-time cache writes by several workers have
    crashed numba, numba issues #4807 and #10128). Returns ({i: result}, cached, computed)."""
    done = {i: r for i in specs if (r := cache.load(keys[i])) is not None}
    todo = [i for i in specs if i not in done]
    n_cached = len(done)
    log.info("%s: %d, %d cached, %d to compute", what, len(specs), n_cached, len(todo))
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(specs), initial=n_cached, desc=what, unit="job", file=sys.stderr)

    def finish(i, r):
        cache.save(keys[i], r, inputs=specs[i])
        done[i] = r
        if bar is not None:
            bar.update(1)

    if todo and first_in_driver:
        finish(todo[0], fn(specs[todo[0]]))
        todo_rest = todo[1:]
    else:
        todo_rest = todo
    if todo_rest:
        fan_out(fn, specs, todo_rest, finish, workers, scheduler)
    if bar is not None:
        bar.close()
    return done, n_cached, len(todo)
