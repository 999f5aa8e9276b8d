"""Run batch jobs on this machine: N at a time, each in a child process of its own.

Threads only wait here; the work happens in the children that
:func:`meshfix.batch.jobs.run_isolated` starts, so a crash, a timeout or an
exhausted memory limit ends one child and the pool goes on. (A
``ProcessPoolExecutor`` would instead mark the whole pool broken after one
crash.)
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

from meshfix.batch.jobs import Job, Limits, Settings, failed_record, run_isolated


def run_local(
    jobs: Sequence[Job],
    settings: Settings,
    limits: Limits,
    *,
    workers: int,
    on_record: Callable[[dict], None],
    worker=None,
    mode: str = "warm",
) -> None:
    """Run ``jobs`` on a pool of ``workers`` child processes, calling ``on_record`` as each ends.

    ``on_record`` runs in the calling thread, in order of completion. On
    Ctrl-C (KeyboardInterrupt) every running child is killed, the jobs not
    started are dropped, and the interrupt is raised again; jobs cut short
    produce no record.
    """
    cancel = threading.Event()
    pending = list(reversed(jobs))
    with ThreadPoolExecutor(max_workers=max(1, workers), thread_name_prefix="meshfix-batch") as pool:
        running: dict = {}
        try:
            while pending or running:
                # Submit lazily so that an interrupt leaves nothing queued behind it.
                while pending and len(running) < max(1, workers):
                    job = pending.pop()
                    fut = pool.submit(run_isolated, job, settings, limits, worker=worker, cancel=cancel,
                                      mode=mode)
                    running[fut] = job
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    job = running.pop(fut)
                    try:
                        record = fut.result()
                    except OSError as exc:  # e.g. the output folder cannot be made: this file fails
                        record = failed_record(job, "write", f"{type(exc).__name__}: {exc}")
                    if record["status"] != "cancelled":
                        on_record(record)
        except BaseException:
            cancel.set()
            raise
