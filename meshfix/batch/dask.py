"""Run batch jobs on an existing dask.distributed cluster.

This is the only module that imports ``distributed``. Every task runs one
file through :func:`meshfix.batch.jobs.run_isolated` on a worker, so the
timeout and memory limit hold there too and a crash ends one child, not the
worker. Inputs must be readable and OUTDIR writable at the same paths on
every worker (a shared file system).
"""

from __future__ import annotations

import uuid
from collections.abc import Callable, Sequence

from meshfix.batch.jobs import Job, Limits, Settings, failed_record, run_isolated
from meshfix.errors import MeshError

CONNECT_TIMEOUT = "20s"
"""How long to wait for the scheduler before giving up."""


def connect(address: str):
    """A ``distributed.Client`` for the scheduler at ``address`` (e.g. ``tcp://127.0.0.1:8786``).

    Raises
    ------
    MeshError
        When the scheduler cannot be reached within ``CONNECT_TIMEOUT``.
    ImportError
        When dask.distributed is not installed.
    """
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - distributed is a dependency
        raise ImportError("meshfix batch --dask-scheduler needs dask.distributed: "
                          "pip install 'dask[distributed]'") from exc
    try:
        return Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise MeshError(f"cannot connect to Dask scheduler {address}: {exc}") from None


def run_dask(
    jobs: Sequence[Job],
    settings: Settings,
    limits: Limits,
    *,
    client,
    on_record: Callable[[dict], None],
    worker=None,
    mode: str = "warm",
) -> None:
    """Submit ``jobs`` through ``client`` (from :func:`connect`); call ``on_record`` as each ends.

    Records arrive in order of completion, in the calling thread. On Ctrl-C
    the futures are cancelled and the interrupt is raised again.
    """
    from distributed import as_completed

    # Keys must be unique per batch: Dask would hand a second batch with the
    # same key the first one's result, with its output path.
    run_id = uuid.uuid4().hex[:12]
    by_key = {}
    futures = []
    for job in jobs:
        fut = client.submit(
            run_isolated,
            job,
            settings,
            limits,
            worker=worker,
            mode=mode,
            key=f"meshfix-batch-{run_id}-{job.index}",
            pure=False,
            retries=0,
        )
        by_key[fut.key] = job
        futures.append(fut)
    try:
        for fut in as_completed(futures, loop=client.loop):
            try:
                record = fut.result()
            except Exception as exc:  # e.g. KilledWorker: this file fails, the batch goes on
                error = f"Dask task failed: {type(exc).__name__}: {exc}"
                record = failed_record(by_key[fut.key], "crash", error)
            on_record(record)
    except BaseException:
        client.cancel(futures)
        raise
