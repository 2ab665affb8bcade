"""The executors of the offline tools: a Dask cluster (local by default, or an existing one) or in-process.

``make_executor(workers, scheduler, setup)`` yields a ``concurrent.futures.Executor`` and a description:

- ``scheduler`` an address (``tcp://host:port``): that Dask cluster (its scheduler and workers need this
  package importable and a writable numba cache);
- ``scheduler`` None and ``workers`` >= 1: a ``dask.distributed.LocalCluster`` of ``workers`` processes, one
  thread each, no dashboard, with ``NUMBA_NUM_THREADS=1`` (and the BLAS pools at one thread) in the
  workers and this source tree on their ``PYTHONPATH``;
- ``scheduler`` "serial" or ``workers`` 0: :class:`SerialExecutor`, every task in this process.

``setup`` (optional) is called once on every worker before the executor is handed out (Dask's
``Client.run``): e.g. loading the numba cache of the kernels the tasks use (the driver compiles them first,
so the workers only read the cache). Used by ``helisim build-db`` and ``helisim batch``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import warnings
from concurrent.futures import Executor, Future
from pathlib import Path

__all__ = ["SerialExecutor", "make_executor", "ROOT"]

ROOT = Path(__file__).resolve().parent.parent


class SerialExecutor(Executor):
    """A ``concurrent.futures.Executor`` that runs each task in the calling process at submit time."""

    def submit(self, fn, /, *args, **kwargs):
        f = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as e:  # noqa: BLE001 - handed to the caller through the future
            f.set_exception(e)
        return f


def _setup(client, setup) -> None:
    """``setup()`` on every worker; a worker it fails on (e.g. lost under load) only logs a warning: it
    loads the kernels on its first task instead."""
    if setup is None:
        return
    try:
        client.run(setup)
    except Exception as e:  # noqa: BLE001 - the warm-up is an optimisation, the tasks still run
        logging.getLogger("helisim.cluster").warning("the workers' warm-up failed (%s: %s); they load the "
                                                     "kernels on their first task", type(e).__name__, e)


@contextlib.contextmanager
def make_executor(workers: int, scheduler: str | None, setup=None):
    """The executor (see the module docstring): yields ``(executor, description)``."""
    if scheduler == "serial" or (scheduler is None and workers <= 0):
        yield SerialExecutor(), "serial"
        return
    from dask.distributed import Client, LocalCluster

    for name in ("distributed", "dask"):  # after the import: distributed configures its loggers on import
        logging.getLogger(name).setLevel(logging.WARNING)

    if scheduler:
        with Client(scheduler) as client:
            _setup(client, setup)
            yield client.get_executor(pure=False), f"dask {scheduler}"
        return
    env = {
        "NUMBA_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "PYTHONPATH": os.pathsep.join(
            [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
        ),
    }
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # inherited by the spawned worker processes
    try:
        with warnings.catch_warnings():  # "Port 8787 is already in use": another cluster's, harmless here
            warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None,
                                   processes=True, silence_logs=logging.ERROR)
        with cluster, Client(cluster) as client:
            _setup(client, setup)
            yield client.get_executor(pure=False), f"dask LocalCluster({workers} workers)"
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
