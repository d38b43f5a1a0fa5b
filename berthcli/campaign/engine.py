"""Where campaign work runs: Dask distributed (a core dependency, imported only here).

Default: a :class:`distributed.LocalCluster` of one single-threaded worker *process* per core
(``--workers N`` sizes it), with ``NUMBA_NUM_THREADS=1`` (and the BLAS thread counts 1) in the
workers so that N workers use N cores, not N x cores. ``--scheduler ADDRESS``, or the
environment variable ``DASK_SCHEDULER_ADDRESS`` when neither option is given, connects to an
existing cluster instead (``dask scheduler`` and ``dask worker ADDRESS --nthreads 1`` started by
hand or by a batch system); its workers need berth installed and should be started with
``NUMBA_NUM_THREADS=1``.

Workers share nothing but the task's inputs and return values: results come back to the
client, which alone writes files, so a remote cluster needs no shared file system.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from berthcli.errors import BerthError, ComputationError

MAX_WORKERS = 256
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1"}
CONNECT_TIMEOUT = "10s"


def recorded(trace_of: Callable[[dict[str, Any]], Any], spec: dict[str, Any]
             ) -> dict[str, Any]:
    """One case on a worker: the checked trace ``trace_of(spec)`` makes, or the error that
    stopped it (never raises: a case's failure is recorded, the others go on)."""
    start = time.perf_counter()
    try:
        return {"status": "ok", "trace": trace_of(spec), "error": "",
                "wall_s": time.perf_counter() - start}
    except (BerthError, ComputationError) as exc:
        error = str(exc)
    except Exception as exc:  # noqa: BLE001 - a case's failure is recorded, the others go on
        error = f"{type(exc).__name__}: {exc}"
    return {"status": "failed", "trace": None, "error": error,
            "wall_s": time.perf_counter() - start}


def check_workers(workers: int | None, scheduler: str | None) -> None:
    """``--workers`` and ``--scheduler`` exclude each other (one line, before any work)."""
    if workers is not None and scheduler is not None:
        raise BerthError("--workers and --scheduler: give one or the other (--workers sizes the "
                         "local cluster; an existing cluster has its own workers)")
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise BerthError(f"--workers: must be 1 to {MAX_WORKERS}, got {workers}")


def describe(workers: int | None, scheduler: str | None) -> dict[str, Any]:
    """Which cluster :func:`client` will use, for summaries."""
    address = scheduler or (None if workers is not None
                            else os.environ.get("DASK_SCHEDULER_ADDRESS") or None)
    if address:
        return {"cluster": "scheduler", "address": address}
    return {"cluster": "local", "workers": workers or os.cpu_count() or 1}


@contextmanager
def client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A connected :class:`distributed.Client`, closed (with its local cluster) on exit."""
    check_workers(workers, scheduler)
    where = describe(workers, scheduler)
    from distributed import Client, LocalCluster

    if where["cluster"] == "scheduler":
        address = where["address"]
        option = "--scheduler" if scheduler else "DASK_SCHEDULER_ADDRESS"
        try:
            c = Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise BerthError(f"{option}: cannot connect to {address}: {exc}") from None
        try:
            yield c
        finally:
            c.close()
        return
    # ":0": the scheduler's HTTP server on a free port (None still takes 8787, and a second
    # berth campaign at once printed distributed's "Port 8787 is already in use" warning)
    cluster = LocalCluster(n_workers=where["workers"], threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR, env=WORKER_ENV)
    c = Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


def run_all(c: Any, fn: Callable[[Any], Any], items: Sequence[Any],
            keys: Sequence[str]) -> Iterator[tuple[int, Any, BaseException | None]]:
    """Submit ``fn(item)`` for each item; yield (index, result, None) as each finishes, or
    (index, None, exception) for a task the cluster could not run (a worker died)."""
    from distributed import as_completed

    futures = {c.submit(fn, item, key=key, pure=False): i
               for i, (item, key) in enumerate(zip(items, keys, strict=True))}
    for future in as_completed(list(futures)):
        i = futures[future]
        try:
            yield i, future.result(), None
        except Exception as exc:  # noqa: BLE001 - recorded as the case's failure
            yield i, None, exc
        finally:
            future.release()
