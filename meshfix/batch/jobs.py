"""Run one batch job in a child process of its own: the fresh runners and the dispatch to the warm one.

The job's types and the default worker are in :mod:`meshfix.batch.job`; this module re-exports them.

Each file runs in a child process so that whatever happens to it (a segfault
in native code, an endless loop, memory running out) ends that child and that
file only. The parent waits with the timeout, kills the child when it runs
over, and turns every outcome into one record.

Three kinds of child, chosen by :func:`run_isolated` (``--isolation`` in the CLI):

* ``"warm"`` (the default): long-lived ``python -m meshfix.batch.warm_child``
  children that run files one after another (:mod:`meshfix.batch.warm`). A
  crash, a timeout or a memory failure still ends only that file, and its
  child is replaced; no file pays the start-up (interpreter, imports, numba
  kernels), which is most of the time of a small file. They are plain
  subprocesses, so they also work in Dask worker processes, which are
  daemonic and may not fork.
* ``"fork"``: a new child per file from a multiprocessing *forkserver* that
  has already imported meshfix.pipeline (the child still loads numba's kernels
  in its start-up, :func:`warm_start`), and that never inherits the parent's
  threads (rich's refresh thread, a Dask client's event loop).
* ``"subprocess"``: a fresh ``python -m meshfix.batch._child`` per file
  (about a second), where forking is not allowed.

``"fresh"`` means a new process per file: ``"fork"``, or ``"subprocess"`` in
a daemonic process.

The child ignores Ctrl-C (the parent handles it once, for the whole batch),
asks the kernel to kill it if its parent dies, so a killed batch leaves no
orphans writing files, and lowers its own ``RLIMIT_AS`` to the memory limit
once its start-up (interpreter, imports and, with the default worker, the
numba kernels) is done; the job's timeout starts after it, in every mode. If its address space after start-up is already at the limit,
the limit is too low for it to start: it runs nothing and answers with a
``memory`` failure that says so. Under a limit, a failure to load a shared
library or a ``MemoryError`` during a job is a ``memory`` failure too, never a
``repair`` one.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import multiprocessing.connection
import os
import pickle
import resource
import select
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import types
from datetime import datetime, timezone
from pathlib import Path

from meshfix.batch.job import (
    DEFAULT_MAX_MEMORY,
    DEFAULT_TIMEOUT,
    EXIT_ORPHANED,
    ISOLATION_MODES,
    POLL_SECONDS,
    STARTUP_TIMEOUT,
    STDERR_TAIL,
    Job,
    JobError,
    Limits,
    Settings,
    died,
    failed_record,
    repair_file,
    timed_out,
)
from meshfix.batch.memory import limit_memory, memory_message, out_of_memory

__all__ = ["DEFAULT_MAX_MEMORY", "DEFAULT_TIMEOUT", "EXIT_ORPHANED", "ISOLATION_MODES", "POLL_SECONDS",
           "STARTUP_TIMEOUT", "STDERR_TAIL", "Job", "JobError", "Limits", "Settings", "failed_record",
           "prepare_child", "remove_temp_files", "repair_file", "run_isolated", "run_worker"]

_PR_SET_PDEATHSIG = 1


def run_isolated(
    job: Job,
    settings: Settings,
    limits: Limits,
    *,
    worker=None,
    cancel: threading.Event | None = None,
    mode: str = "warm",
) -> dict:
    """Run one job in a child process and return its record; never raises for the job's sake.

    Parameters
    ----------
    job : Job
    settings : Settings
    limits : Limits
    worker : callable or None
        ``worker(job, settings) -> dict`` run in the child (default
        :func:`repair_file`). It must be importable by name (picklable).
    cancel : threading.Event or None
        When set, the child is killed and the record has status ``"cancelled"``.
    mode : {"warm", "fresh", "fork", "subprocess"}
        How to run the child (see ISOLATION_MODES): ``"warm"`` reuses this
        thread's warm child (:mod:`meshfix.batch.warm`); ``"fresh"`` starts
        a new process for this file, by the forkserver unless this process is
        daemonic (a Dask worker process), which may not fork children: then as
        a fresh interpreter.

    Returns
    -------
    dict
        ``status`` (``"ok"``, ``"failed"`` or ``"cancelled"``), ``error`` and
        ``error_kind`` (``input``, ``repair``, ``certificate``, ``write``, ``crash``,
        ``timeout``, ``memory`` or ``error``), the job's paths and hashes, the
        worker's fields, ``resources`` (``cpu_s``, ``peak_rss_mib`` of the
        child, when it finished) and ``timings["total"]`` (seconds, wall time
        in the parent, not counting a warm child's start-up, which is
        ``timings["child_start"]`` when this job had to wait for one).

    Example
    -------
    >>> rec = run_isolated(job, Settings(method="mc"), Limits(timeout=60))  # doctest: +SKIP
    >>> rec["status"], rec["output_faces"]  # doctest: +SKIP
    ('ok', 5120)
    """
    worker = worker or repair_file
    if mode == "fresh":
        mode = "subprocess" if multiprocessing.current_process().daemon else "fork"
    if mode not in ("fork", "warm", "subprocess"):
        raise ValueError(f"mode must be one of {', '.join(ISOLATION_MODES)}, fork or subprocess, got {mode!r}")
    Path(job.output).parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if mode == "warm":
        from meshfix.batch.warm import run_warm as run
    else:
        run = _run_forkserver if mode == "fork" else _run_subprocess
    outcome = run(worker, job, settings, limits, cancel)
    if outcome["status"] != "ok":
        remove_temp_files(Path(job.output))
    child_start = outcome.pop("child_start", None)
    timings = dict(outcome.pop("timings", None) or {})
    timings["total"] = time.perf_counter() - t0 - (child_start or 0.0)
    if child_start is not None:
        timings["child_start"] = child_start
    return {
        "input": job.input,
        "output": job.output if outcome["status"] == "ok" else None,
        "status": outcome.pop("status"),
        "error": outcome.pop("error", None),
        "error_kind": outcome.pop("error_kind", None),
        "input_sha256": job.input_sha256,
        "input_bytes": job.input_bytes,
        "settings_sha256": job.settings_sha256,
        **outcome,
        "timings": timings,
        "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def remove_temp_files(output: Path) -> int:
    """Delete the temporary files ``meshfix.io`` leaves beside ``output`` when a writer dies."""
    n = 0
    for tmp in output.parent.glob(f".{output.name}.*.tmp"):
        try:
            tmp.unlink()
            n += 1
        except FileNotFoundError:
            pass
    return n


# --- inside the child -------------------------------------------------------


def prepare_child(max_memory: int | None, result_fd: int | None = None, *, startup=None) -> dict | None:
    """Set up a fresh child: die with the batch, ignore Ctrl-C, start up, then cap the address space.

    ``result_fd`` is the write end of the pipe to the batch process. A
    forkserver child's parent is the forkserver, which outlives a killed
    batch while children run, so the child watches that pipe instead: when
    the batch dies, its read end closes and the child exits before it can
    write an output that no record will mention.

    ``startup()`` (imports, kernels) runs before the limit is set, so that
    what the child needs to start is measured rather than failed on.

    Returns
    -------
    dict or None
        None when the child is ready; otherwise the ``memory`` failure to
        answer with, because ``max_memory`` is below what it already uses.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if result_fd is not None:
        threading.Thread(target=_exit_when_reader_gone, args=(result_fd,), daemon=True).start()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):  # best effort; the parent still kills on timeout
            pass
    if startup is not None:
        startup()
    return limit_memory(max_memory)


def _exit_when_reader_gone(fd: int) -> None:
    poll = select.poll()
    poll.register(fd, 0)  # POLLERR and POLLHUP are always reported
    while True:
        for _, events in poll.poll():
            if events & (select.POLLERR | select.POLLHUP | select.POLLNVAL):
                os._exit(EXIT_ORPHANED)


def run_worker(worker, job: Job, settings: Settings, max_memory: int | None, *, per_job: bool = False) -> dict:
    """Call the worker and turn its result or exception into an outcome dict.

    ``per_job``: the child runs many jobs (:mod:`meshfix.batch.warm`), so its
    resources are measured from the start of this one.
    """
    start = _job_start() if per_job else None
    try:
        fields = worker(job, settings)
    except JobError as exc:
        return {"status": "failed", "error_kind": exc.kind, "error": str(exc)}
    except Exception as exc:  # reported in the record; the batch goes on
        if out_of_memory(exc):
            return {"status": "failed", "error_kind": "memory", "error": memory_message(exc, max_memory)}
        return {"status": "failed", "error_kind": "error", "error": f"{type(exc).__name__}: {exc}"}
    return {"status": "ok", **fields, "resources": _resources(start)}


def _job_start() -> tuple[float, bool]:
    """CPU seconds so far, and whether the kernel's peak-RSS mark could be reset for a new job."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    try:
        with open("/proc/self/clear_refs", "w") as f:  # "5": reset the peak resident set size
            f.write("5")
        reset = True
    except OSError:
        reset = False
    return ru.ru_utime + ru.ru_stime, reset


def _peak_rss_kib() -> float | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def _resources(start: tuple[float, bool] | None = None) -> dict:
    """CPU seconds and peak resident memory of this child (both start afresh at fork), or of this job.

    For a job in a long-lived child (``start`` from :func:`_job_start`) the
    CPU time is the difference, and the peak is the one since the reset (the
    child's whole-life peak where the reset is not available).
    """
    ru = resource.getrusage(resource.RUSAGE_SELF)
    cpu, peak = ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024
    if start is not None:
        cpu -= start[0]
        hwm = _peak_rss_kib() if start[1] else None
        if hwm is not None:
            peak = hwm / 1024
    return {"cpu_s": cpu, "peak_rss_mib": peak}


WARM_GROUPS = ("exact", "grid")
"""Kernel groups (:data:`meshfix.kernels.GROUPS`) that every repair method may run: auto runs
exact, then the grid when exact fails, and every method certifies."""


def warm_up(settings) -> int:
    """Load, or on a first run after install compile, what a repair with ``settings`` runs.

    Called in a child's start-up, before it says it is ready and before the
    clock of its first file starts, so that a file's timeout never covers a
    compile: :func:`meshfix.kernels.warmup` of :data:`WARM_GROUPS` (numba
    loads each kernel at its first call). Not in the forkserver: the warm-up runs parallel kernels, whose
    threads a fork must not inherit.

    Returns
    -------
    int
        Kernels compiled (0 when all came from numba's on-disk cache, the
        usual case). Any failure here is left for the first job to report.
    """
    compiled = 0
    with contextlib.suppress(Exception):
        from meshfix.kernels import warmup

        compiled = sum(r["compiled"] for r in warmup(WARM_GROUPS).values())
    # pymeshlab (decimation) is left to the first file that needs it: under --max-memory, a library
    # that cannot be mapped must fail that file as "memory", which it cannot do in the start-up
    return compiled


def warm_start(worker, settings) -> Callable[[dict], None] | None:
    """The start-up of a fresh child for ``worker``, run before the job's clock starts.

    With the default worker, :func:`warm_up`, which records ``ready["compiled"] = N``;
    a worker of its own may bring one as its ``startup`` attribute (``startup()``,
    e.g. to load its own back end). None: no start-up.
    """
    if worker not in (None, repair_file):
        own = getattr(worker, "startup", None)
        return None if own is None else (lambda ready: own())

    def startup(ready: dict) -> None:
        ready["compiled"] = warm_up(settings)

    return startup


def _fork_child(conn, worker, job, settings, max_memory) -> None:
    # the forkserver did the imports; the kernels load (or compile) here, before "ready",
    # so that the job's timeout counts from its own work
    ready = {"status": "ready", "compiled": 0}
    warm = warm_start(worker, settings)
    failure = prepare_child(max_memory, conn.fileno(), startup=warm and (lambda: warm(ready)))
    if failure is None:
        conn.send(ready)
    conn.send(failure or run_worker(worker, job, settings, max_memory))
    conn.close()


# --- in the parent ----------------------------------------------------------

_CTX = None
_CTX_LOCK = threading.Lock()
_MAIN_LOCK = threading.Lock()


def _context():
    global _CTX
    with _CTX_LOCK:
        if _CTX is None:
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(["meshfix.batch._preload"])
            _CTX = ctx
        return _CTX


@contextlib.contextmanager
def _without_main():
    """Hide the caller's ``__main__`` while a child is launched.

    multiprocessing would otherwise re-run the caller's main script in the
    forkserver (a script without an ``if __name__ == "__main__"`` guard would
    start its batch again, and code read from stdin cannot be re-run at all).
    The children need only importable workers, never ``__main__``.
    """
    with _MAIN_LOCK:
        saved = sys.modules.get("__main__")
        sys.modules["__main__"] = types.ModuleType("__main__")
        try:
            yield
        finally:
            sys.modules["__main__"] = saved


def _run_forkserver(worker, job, settings, limits, cancel) -> dict:
    ctx = _context()
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(
        target=_fork_child,
        args=(send, worker, job, settings, limits.max_memory),
        name=f"meshfix-batch-{job.index}",
        daemon=True,
    )
    # the start-up (the forkserver on first use, the kernels) has its own bound; the job's
    # timeout starts at the child's "ready"
    t_start = time.monotonic()
    with _without_main():
        proc.start()
    send.close()
    deadline, started = t_start + STARTUP_TIMEOUT, None
    try:
        while True:
            wait = POLL_SECONDS if deadline is None else min(POLL_SECONDS, deadline - time.monotonic())
            ready = multiprocessing.connection.wait([recv, proc.sentinel], timeout=max(wait, 0))
            if recv in ready:
                try:
                    outcome = recv.recv()
                except EOFError:  # the child died before sending
                    proc.join()
                    return died(proc.exitcode, limits)
                if started is None and outcome.get("status") == "ready":
                    started = outcome
                    now = time.monotonic()
                    deadline = None if limits.timeout is None else now + limits.timeout
                    started["seconds"] = now - t_start
                    continue
                proc.join()
                return _with_start(outcome, started)
            if proc.sentinel in ready:
                proc.join()
                while recv.poll():
                    outcome = recv.recv()
                    if outcome.get("status") != "ready":
                        return _with_start(outcome, started)
                return _with_start(died(proc.exitcode, limits), started)
            if cancel is not None and cancel.is_set():
                return {"status": "cancelled", "error_kind": "cancelled", "error": "batch interrupted"}
            if deadline is not None and time.monotonic() >= deadline:
                return _with_start(timed_out(limits) if started else _startup_timed_out(), started)
    finally:
        if proc.is_alive():
            proc.kill()
            proc.join()
        recv.close()
        proc.close()


def _run_subprocess(worker, job, settings, limits, cancel) -> dict:
    payload = pickle.dumps(list(sys.path)) + pickle.dumps((worker, job, settings, limits.max_memory))
    err = tempfile.TemporaryFile()  # a file, not a pipe: a chatty library never blocks the child
    proc = subprocess.Popen(
        [sys.executable, "-m", "meshfix.batch._child"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=err,
    )
    out = bytearray()
    ready_at: list[float] = []
    done = threading.Event()

    def read() -> None:  # the child writes READY_BYTE after its start-up, then the sized outcome
        try:
            while chunk := proc.stdout.read1(1 << 16):
                if not out and not ready_at and chunk[:1] == READY_BYTE:
                    ready_at.append(time.monotonic())
                    chunk = chunk[1:]
                out.extend(chunk)
                if len(out) >= _SIZE.size and len(out) >= _SIZE.size + _SIZE.unpack_from(out)[0]:
                    break  # the whole outcome: the job is over, whatever the exit takes
        finally:
            done.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    t_start = time.monotonic()
    try:
        try:
            proc.stdin.write(payload)
            proc.stdin.close()
        except OSError:  # it died at once; its exit code says how
            pass
        while not done.wait(POLL_SECONDS):
            if cancel is not None and cancel.is_set():
                return {"status": "cancelled", "error_kind": "cancelled", "error": "batch interrupted"}
            now = time.monotonic()
            if not ready_at:
                if now - t_start >= STARTUP_TIMEOUT:
                    return _startup_timed_out()
            elif limits.timeout is not None and now - ready_at[0] >= limits.timeout:
                return _with_start(timed_out(limits), {"seconds": ready_at[0] - t_start})
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=POLL_SECONDS)  # its exit, not counted; a child that lingers is killed
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        reader.join(timeout=10)
        proc.stdout.close()
    started = {"seconds": ready_at[0] - t_start} if ready_at else None
    try:
        if len(out) < _SIZE.size:
            raise EOFError
        outcome = pickle.loads(bytes(out[_SIZE.size:_SIZE.size + _SIZE.unpack_from(out)[0]]))
    except (pickle.UnpicklingError, EOFError, ValueError):
        err.seek(0)
        tail = err.read().decode(errors="replace").strip()[-STDERR_TAIL:]
        outcome = died(proc.returncode, limits)
        if tail:
            outcome["stderr"] = tail
    finally:
        err.close()
    if started is not None and isinstance(outcome, dict):
        started["compiled"] = outcome.pop("kernels_compiled", 0)
    return _with_start(outcome, started)


READY_BYTE = b"\x06"
"""What a subprocess child writes to its outcome pipe when its start-up is done."""

_SIZE = struct.Struct("<Q")  # the length of a subprocess child's pickled outcome, before it


def _with_start(outcome: dict, started: dict | None) -> dict:
    """``outcome`` with the child's start-up (``child_start`` seconds, ``kernels_compiled``)."""
    if started is not None:
        outcome["child_start"] = started.get("seconds", 0.0)
        if started.get("compiled"):
            outcome["kernels_compiled"] = started["compiled"]
    return outcome


def _startup_timed_out() -> dict:
    return {
        "status": "failed",
        "error_kind": "timeout",
        "error": f"the batch child did not start within {STARTUP_TIMEOUT:g} s (interpreter, imports, "
                 "numba kernels; meshfix.batch.jobs.STARTUP_TIMEOUT)",
    }
