"""One batch job: read, repair and write one file, in a child process of its own.

Each file runs in a child process so that whatever happens to it (a segfault
in native code, an endless loop, memory running out) ends that child and that
file only. The parent waits with the timeout, kills the child when it runs
over, and turns every outcome into one record.

Three kinds of child, chosen by :func:`run_isolated` (``--isolation`` in the CLI):

* ``"warm"`` (the default): long-lived ``python -m meshfix.batch._warm``
  children that run files one after another (:mod:`meshfix.batch.warm`). A
  crash, a timeout or a memory failure still ends only that file, and its
  child is replaced; no file pays the start-up (interpreter, imports, numba
  kernels), which is most of the time of a small file. They are plain
  subprocesses, so they also work in Dask worker processes, which are
  daemonic and may not fork.
* ``"fork"``: a new child per file from a multiprocessing *forkserver* that
  has already imported meshfix.pipeline (the child still loads numba's kernels,
  about 0.3 s), and that never inherits the parent's threads (rich's refresh
  thread, a Dask client's event loop).
* ``"subprocess"``: a fresh ``python -m meshfix.batch._child`` per file
  (about a second), where forking is not allowed.

``"fresh"`` means a new process per file: ``"fork"``, or ``"subprocess"`` in
a daemonic process.

The child ignores Ctrl-C (the parent handles it once, for the whole batch),
asks the kernel to kill it if its parent dies, so a killed batch leaves no
orphans writing files, and lowers its own ``RLIMIT_AS`` to the memory limit
once its start-up (interpreter and imports; in a warm child also the numba
kernels) is done. If its address space after start-up is already at the limit,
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
import subprocess
import sys
import threading
import time
import types
import warnings
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path

from meshfix.batch.memory import limit_memory, memory_message, out_of_memory
from meshfix.errors import MeshError
from meshfix.io import DEFAULT_MAX_FACES

DEFAULT_TIMEOUT = 600.0
"""Seconds one file may take, from start of read to end of write."""

DEFAULT_MAX_MEMORY = 4 * 2**30
"""Address-space limit of one child in bytes (``RLIMIT_AS``): 4 GiB."""

STARTUP_TIMEOUT = 600.0
"""Seconds a warm child may take to start (interpreter, imports, loading or, on a first run,
compiling the numba kernels) before it is killed and its file fails with a ``timeout``. The
start-up is not counted against the per-file timeout, which covers one file's repair only."""

ISOLATION_MODES = ("warm", "fresh")
"""How batch files are isolated: ``warm`` children run one file after another and are replaced
after any crash, timeout or memory failure (no per-file start-up cost); ``fresh`` gives every
file a new process (the strictest isolation, at 0.3-1 s per file)."""

POLL_SECONDS = 0.1
"""How often a waiting parent checks for cancellation."""

STDERR_TAIL = 2000
"""Characters of a subprocess child's stderr kept to explain a crash."""

EXIT_ORPHANED = 75
"""Exit code of a child whose batch process has gone."""

_PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class Settings:
    """Everything that changes an output file; its hash decides what ``--resume`` may skip.

    Attributes
    ----------
    resolution, method, target_faces : passed to :func:`meshfix.pipeline.repair`.
    max_faces : int or None
        Inputs with more triangles are refused (``meshfix.io.read_mesh``).
    weld : bool
        Weld bit-identical vertices on reading.
    format : str
        Output format and extension.
    """

    resolution: int = 256
    method: str = "auto"  # meshfix.pipeline.DEFAULT_METHOD
    target_faces: int | None = None
    max_faces: int | None = DEFAULT_MAX_FACES
    weld: bool = True
    format: str = "ply"

    def as_dict(self) -> dict:
        from meshfix import __version__

        return {**asdict(self), "meshfix": __version__}


@dataclass(frozen=True)
class Limits:
    """What one child may use: wall time in seconds and address space in bytes (None: no limit)."""

    timeout: float | None = DEFAULT_TIMEOUT
    max_memory: int | None = DEFAULT_MAX_MEMORY


@dataclass(frozen=True)
class Job:
    """One input file and where its repaired mesh goes (both absolute paths)."""

    index: int
    input: str
    output: str
    input_sha256: str
    input_bytes: int
    settings_sha256: str


class JobError(Exception):
    """A failure inside a job, with the stage it happened in (``input``, ``repair``, ``write``)."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


def repair_file(job: Job, settings: Settings) -> dict:
    """Read, repair and atomically write one file; the default job worker.

    Returns
    -------
    dict
        Record fields: face and vertex counts in and out, ``certified``, ``write_warnings``
        (an STL write of coincident vertices, :class:`meshfix.io.TopologyLostWarning`),
        ``certificate``, ``repair`` (the rest of the repair report) and
        ``timings`` (read, repair, write and the repair's own stages, seconds).

    Raises
    ------
    JobError
        When the input cannot be read, the repair fails or the output cannot be written.
    """
    from meshfix.io import TopologyLostWarning, read_mesh, write_mesh

    t0 = time.perf_counter()
    try:
        mesh = read_mesh(job.input, weld=settings.weld, max_faces=settings.max_faces)
    except MeshError as exc:
        raise JobError("input", str(exc)) from None
    t1 = time.perf_counter()
    try:
        from meshfix.pipeline import repair

        r = repair(
            mesh.V,
            mesh.F,
            resolution=settings.resolution,
            method=settings.method,
            target_faces=settings.target_faces,
        )
    except MemoryError:
        raise
    except Exception as exc:  # any repair failure is this file's failure, not the batch's
        if out_of_memory(exc):  # e.g. a library that could not be loaded under the limit
            raise MemoryError(f"{type(exc).__name__}: {exc}") from None
        raise JobError("repair", f"{type(exc).__name__}: {exc}") from None
    t2 = time.perf_counter()
    if len(r.F) == 0:
        failed = ", ".join(r.report.get("certificate", {}).get("failed", [])) or "none"
        raise JobError("repair", f"repair produced an empty mesh (failed checks: {failed})")
    try:
        with warnings.catch_warnings(record=True) as caught:  # kept in the record, not printed
            warnings.simplefilter("always", TopologyLostWarning)
            write_mesh(job.output, (r.V, r.F), certified=r.certified)
    except (MeshError, OSError) as exc:
        raise JobError("write", f"{type(exc).__name__}: {exc}") from None
    t3 = time.perf_counter()
    report = dict(r.report)
    return {
        "input_faces": len(mesh.F),
        "input_vertices": len(mesh.V),
        "welded_vertices": mesh.welded_vertices,
        "output_faces": len(r.F),
        "output_vertices": len(r.V),
        "certified": bool(r.certified),
        "write_warnings": [str(w.message) for w in caught if issubclass(w.category, TopologyLostWarning)],
        "certificate": report.pop("certificate", None),
        "timings": {
            "read": t1 - t0,
            "repair": t2 - t1,
            "write": t3 - t2,
            "repair_stages": report.pop("timings", None),
        },
        "repair": report,
    }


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
        ``error_kind`` (``input``, ``repair``, ``write``, ``crash``,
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


def failed_record(job: Job, kind: str, error: str) -> dict:
    """The record of a job that ended before its child could report."""
    return {
        "input": job.input,
        "output": None,
        "status": "failed",
        "error": error,
        "error_kind": kind,
        "input_sha256": job.input_sha256,
        "input_bytes": job.input_bytes,
        "settings_sha256": job.settings_sha256,
        "timings": {},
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


def _fork_child(conn, worker, job, settings, max_memory) -> None:
    failure = prepare_child(max_memory, conn.fileno())  # the forkserver did the imports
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
    with _without_main():
        proc.start()
    send.close()
    deadline = None if limits.timeout is None else time.monotonic() + limits.timeout
    try:
        while True:
            wait = POLL_SECONDS if deadline is None else min(POLL_SECONDS, deadline - time.monotonic())
            ready = multiprocessing.connection.wait([recv, proc.sentinel], timeout=max(wait, 0))
            if recv in ready:
                try:
                    outcome = recv.recv()
                except EOFError:  # the child died before sending
                    proc.join()
                    return _died(proc.exitcode, limits)
                proc.join()
                return outcome
            if proc.sentinel in ready:
                proc.join()
                if recv.poll():
                    return recv.recv()
                return _died(proc.exitcode, limits)
            if cancel is not None and cancel.is_set():
                return {"status": "cancelled", "error_kind": "cancelled", "error": "batch interrupted"}
            if deadline is not None and time.monotonic() >= deadline:
                return _timed_out(limits)
    finally:
        if proc.is_alive():
            proc.kill()
            proc.join()
        recv.close()
        proc.close()


def _run_subprocess(worker, job, settings, limits, cancel) -> dict:
    payload = pickle.dumps(list(sys.path)) + pickle.dumps((worker, job, settings, limits.max_memory))
    proc = subprocess.Popen(
        [sys.executable, "-m", "meshfix.batch._child"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = None if limits.timeout is None else time.monotonic() + limits.timeout
    data = payload
    out = err = b""
    try:
        while True:
            wait = POLL_SECONDS if deadline is None else min(POLL_SECONDS, deadline - time.monotonic())
            try:
                out, err = proc.communicate(data, timeout=max(wait, 0.001))
                break
            except subprocess.TimeoutExpired:
                data = None  # communicate() keeps what it has already sent
            if cancel is not None and cancel.is_set():
                return {"status": "cancelled", "error_kind": "cancelled", "error": "batch interrupted"}
            if deadline is not None and time.monotonic() >= deadline:
                return _timed_out(limits)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    try:
        return pickle.loads(out)
    except (pickle.UnpicklingError, EOFError, ValueError):
        tail = err.decode(errors="replace").strip()[-STDERR_TAIL:]
        outcome = _died(proc.returncode, limits)
        if tail:
            outcome["stderr"] = tail
        return outcome


def _timed_out(limits: Limits) -> dict:
    return {
        "status": "failed",
        "error_kind": "timeout",
        "error": f"timed out after {limits.timeout:g} s (see --timeout)",
    }


def _died(exitcode: int | None, limits: Limits) -> dict:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        how = f"crashed ({name})"
    else:
        how = f"exited with code {exitcode} before reporting"
    hint = ""
    if limits.max_memory is not None:
        # Native code that cannot allocate often aborts instead of raising MemoryError.
        hint = f"; memory limit {limits.max_memory / 2**30:.3g} GiB"
    return {"status": "failed", "error_kind": "crash", "error": f"worker process {how}{hint}"}
