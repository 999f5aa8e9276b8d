"""Run batch jobs on an existing dask.distributed cluster.

This is the only module that imports ``distributed``. Every task runs one
file through :func:`meshfix.batch.jobs.run_isolated` on a worker, so the
timeout and memory limit hold there too and a crash ends one child, not the
worker. Inputs must be readable and OUTDIR writable at the same paths on
every worker (a shared file system).
"""

from __future__ import annotations

import gc
import socket
import uuid
from collections.abc import Callable, Sequence

from meshfix.batch.jobs import Job, Limits, Settings, failed_record, run_isolated
from meshfix.errors import MeshError

CONNECT_TIMEOUT = "20s"
"""How long to wait for a scheduler that accepts the connection to answer as one."""

PROBE_TIMEOUT = 5.0
"""Seconds to wait for a TCP connection to the scheduler's port before any Dask client is made."""

_PROBED_SCHEMES = ("tcp", "tls", "ws", "wss")


def connect(address: str):
    """A ``distributed.Client`` for the scheduler at ``address`` (e.g. ``tcp://127.0.0.1:8786``).

    The address is parsed and, for TCP-based schemes, its port probed with a
    plain socket first: a malformed address, an unknown host or a closed port
    fails at once (within ``PROBE_TIMEOUT`` for a host that does not answer),
    with no client left behind to time out later.

    Raises
    ------
    MeshError
        When the address is malformed or the scheduler cannot be reached
        (within ``CONNECT_TIMEOUT`` once its port accepts connections).
    ImportError
        When dask.distributed is not installed.
    """
    try:
        from distributed import Client
        from distributed.comm.addressing import parse_address, parse_host_port
    except ImportError as exc:  # pragma: no cover - distributed is a dependency
        raise ImportError("meshfix batch --dask-scheduler needs dask.distributed: "
                          "pip install 'dask[distributed]'") from exc
    error = None
    try:
        scheme, location = parse_address(address)
        if scheme in _PROBED_SCHEMES:
            host, port = parse_host_port(location)
            _probe(host, port)
    except (OSError, ValueError, TypeError) as exc:
        error = _reason(exc)
    if error is None:
        try:
            return Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            error = _reason(exc)
        # A client that failed in its constructor can be held by the traceback's reference cycles;
        # closed only at interpreter exit, when its event loop is gone, it hangs for twice the
        # timeout and prints "Exception ignored in Client.__del__". Collect it while its loop runs.
        gc.collect()
    raise MeshError(f"cannot connect to Dask scheduler {address}: {error}")


def _probe(host: str, port: int) -> None:
    if not 0 < port < 65536:
        raise ValueError(f"port {port} is out of range 1..65535")
    try:
        with socket.create_connection((host or "127.0.0.1", port), timeout=PROBE_TIMEOUT):
            pass
    except ConnectionRefusedError:
        raise OSError(f"nothing listens on port {port} of {host}") from None
    except socket.gaierror as exc:
        raise OSError(f"unknown host {host!r} ({exc.strerror})") from None
    except TimeoutError:
        raise OSError(f"no answer from {host}:{port} within {PROBE_TIMEOUT:g} s") from None


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, ValueError):
        text += " (expected an address like tcp://HOST:PORT)"
    return text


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
