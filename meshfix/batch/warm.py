"""Warm children: long-lived interpreters that run batch jobs one after another.

A new process per file costs time before any work: a fork from the batch
forkserver still loads numba's kernels (about 0.3 s), and a fresh
interpreter, which is all a daemonic Dask worker process may start, also
pays the imports (about a second). For the small files that fill most data
sets that is most of the time. A warm child pays it once. It is a plain
subprocess (allowed anywhere), started with the memory limit already set, and
it reads jobs from a pipe and answers each with its outcome.

Isolation stays per file where it matters:

* a crash, a timeout or a cancellation kills that child only; the job is
  recorded as failed and the next job gets a new child;
* after any failure other than a clean input, repair or write error (memory
  exhaustion, an unexpected exception) the child is retired, so no job runs
  in a process that a failure may have left in a bad state;
* a child is retired after RECYCLE_AFTER jobs, which bounds what slow leaks
  can accumulate.

The start-up (interpreter, imports and, with the default job worker, a
small repair that loads the numba kernels the batch's method uses) ends with
a "ready" answer. It is bounded by ``meshfix.batch.job.STARTUP_TIMEOUT``, not
by the per-file timeout, whose clock starts only when a job is sent. The
memory limit is set after the start-up: a child whose address space is
already over it answers with a ``memory`` failure instead (see
:func:`meshfix.batch.memory.limit_memory`), and the batch does not start
another child for that limit.

CPU time and peak memory are reported per job: the CPU time as a difference
of ``getrusage``, the peak by resetting the kernel's high-water mark
(``/proc/self/clear_refs``) at the start of each job.
"""

from __future__ import annotations

import atexit
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time

RECYCLE_AFTER = 200
"""Jobs one warm child runs before it is replaced by a fresh one."""

REUSE_AFTER = frozenset({None, "input", "repair", "write"})
"""Error kinds after which a child is kept: it handled them and is unharmed."""

_HEADER = struct.Struct("<Q")  # the length of each pickled message


def send_message(stream, obj) -> None:
    """Write one length-prefixed pickle to a binary stream and flush it."""
    data = pickle.dumps(obj)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def read_message(stream):
    """Read one message written by :func:`send_message`; None at end of stream."""
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        return None
    n = _HEADER.unpack(head)[0]
    data = stream.read(n)
    if len(data) < n:
        return None
    return pickle.loads(data)


class WarmChild:
    """One warm interpreter (``python -m meshfix.batch.warm_child``); it sets its memory limit once started.

    Parameters
    ----------
    max_memory : int or None
        Address-space limit in bytes, set by the child after its start-up.
    warm_settings : Settings or None
        With the default job worker, the batch settings: the child's start-up
        then also loads the numba kernels of a repair with them.
    """

    def __init__(self, max_memory: int | None, warm_settings=None):
        self.max_memory = max_memory
        self.jobs = 0
        self.ready = False
        self.ready_message: dict = {}
        self.startup_seconds: float | None = None
        self._err = tempfile.TemporaryFile()  # a file, not a pipe: chatty libraries never block the child
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "meshfix.batch.warm_child"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._err,
        )
        self._buf = b""
        try:
            send_message(self.proc.stdin, (list(sys.path), max_memory, warm_settings))
        except OSError:  # it died at once; start() reports how
            pass

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    def start(self, limits, cancel=None) -> dict | None:
        """Wait for the child's start-up, bounded by ``STARTUP_TIMEOUT``, not by the job's timeout.

        Returns None when the child is ready, otherwise the failure outcome
        (the limit is too low to start, a crash, or no answer in time) for
        the job that was waiting for it.
        """
        from meshfix.batch.job import STARTUP_TIMEOUT

        t0 = time.monotonic()
        answer = self._receive(t0 + STARTUP_TIMEOUT, cancel, limits, 0, timed_out={
            "status": "failed",
            "error_kind": "timeout",
            "error": f"the batch child did not start within {STARTUP_TIMEOUT:g} s (interpreter, imports, "
                     "numba kernels; meshfix.batch.job.STARTUP_TIMEOUT)",
        })
        self.startup_seconds = time.monotonic() - t0
        if answer.get("status") == "ready":
            self.ready = True
            self.ready_message = answer
            return None
        if answer.get("error_kind") == "crash":
            answer["error"] = f"while starting, {answer['error']}"
        self.close()
        return answer

    def run(self, worker, job, settings, limits, cancel) -> tuple[dict, bool]:
        """Run one job; returns ``(outcome, reusable)``.

        The outcome is what :func:`meshfix.batch.jobs.run_worker` returns in
        the child, or a crash, timeout or cancellation made up here. The job's
        timeout starts when the job is sent, after the child's start-up.
        """
        from meshfix.batch.job import timed_out

        if not self.ready:
            failure = self.start(limits, cancel)
            if failure is not None:
                return failure, False
        self.jobs += 1
        err_start = os.fstat(self._err.fileno()).st_size
        try:
            send_message(self.proc.stdin, (worker, job, settings))
        except OSError:  # the child is gone (it died while idle)
            return self._crash(limits, err_start), False
        deadline = None if limits.timeout is None else time.monotonic() + limits.timeout
        outcome = self._receive(deadline, cancel, limits, err_start, timed_out=timed_out(limits))
        if outcome.get("error_kind") in ("crash", "timeout", "cancelled"):
            return outcome, False
        return outcome, outcome.get("error_kind") in REUSE_AFTER and self.jobs < RECYCLE_AFTER

    def _receive(self, deadline, cancel, limits, err_start, *, timed_out: dict) -> dict:
        """The child's next answer; a crash, cancellation or ``timed_out`` outcome if none comes."""
        from meshfix.batch.job import POLL_SECONDS

        fd = self.proc.stdout.fileno()
        poll = select.poll()  # not select.select: a Dask worker may hold more than 1024 descriptors
        poll.register(fd, select.POLLIN)
        while True:
            wait = POLL_SECONDS if deadline is None else min(POLL_SECONDS, deadline - time.monotonic())
            if poll.poll(max(wait, 0.0) * 1000.0):  # readable, or the child hung up
                chunk = os.read(fd, 1 << 20)
                if not chunk:  # end of stream: the child died before it answered
                    return self._crash(limits, err_start)
                self._buf += chunk
                message = self._take_message()
                if message is not None:
                    return message
                continue
            if cancel is not None and cancel.is_set():
                self.close()
                return {"status": "cancelled", "error_kind": "cancelled", "error": "batch interrupted"}
            if deadline is not None and time.monotonic() >= deadline:
                self.close()
                return dict(timed_out)

    def _take_message(self):
        if len(self._buf) < _HEADER.size:
            return None
        n = _HEADER.unpack(self._buf[:_HEADER.size])[0]
        if len(self._buf) < _HEADER.size + n:
            return None
        data, self._buf = self._buf[_HEADER.size:_HEADER.size + n], self._buf[_HEADER.size + n:]
        return pickle.loads(data)

    def _crash(self, limits, err_start) -> dict:
        from meshfix.batch.job import STDERR_TAIL, died

        try:
            code = self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.close()
            code = self.proc.returncode
        outcome = died(code, limits)
        self._err.seek(err_start)
        tail = self._err.read().decode(errors="replace").strip()[-STDERR_TAIL:]
        if tail:
            outcome["stderr"] = tail
        self._err.close()
        return outcome

    def close(self) -> None:
        """Kill the child (if it still runs) and release its pipes."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                stream.close()
            except OSError:
                pass
        if not self._err.closed:
            self._err.close()


_LOCAL = threading.local()  # each thread's own children, by key
_ALL: set = set()  # every child that may still run, for close_all()
_TOO_LOW: dict = {}  # start-up memory failures, by child key: the limit is below what a child needs
_NEEDS: dict = {}  # measured start-up address space, by (warm settings, executable, sys.path)
_LOCK = threading.Lock()


def run_warm(worker, job, settings, limits, cancel) -> dict:
    """Run one job in this thread's warm child (starting one if it has none that lives).

    Children belong to the thread that started them: the kernel kills a child
    when that thread ends (``PR_SET_PDEATHSIG`` in
    :func:`~meshfix.batch.jobs.prepare_child`), so no other thread may lend
    it a job. As many children run as threads call this (a Dask worker's
    thread count). When this job had to wait for a new child's start-up, the
    outcome has ``child_start`` (seconds), and ``kernels_compiled`` when that
    start-up compiled numba kernels (a first run after install).

    A child that could not start under the memory limit is not started again
    for the same limit and settings: every later job gets the same
    ``memory`` failure at once.
    """
    from meshfix.batch.job import repair_file

    warm_settings = settings if worker in (None, repair_file) else None
    key = (limits.max_memory, warm_settings, sys.executable, tuple(sys.path))
    with _LOCK:
        too_low = _TOO_LOW.get(key)
    if too_low is not None:
        return dict(too_low)
    children = _LOCAL.__dict__.setdefault("children", {})
    child = children.pop(key, None)
    if child is not None and not child.alive:
        _retire(child)
        child = None
    started = child is None
    if child is None:
        child = WarmChild(limits.max_memory, warm_settings)
        with _LOCK:
            _ALL.add(child)
    outcome, reusable = child.run(worker, job, settings, limits, cancel)
    if started and child.startup_seconds is not None:
        outcome["child_start"] = child.startup_seconds
        if child.ready_message.get("compiled"):
            outcome["kernels_compiled"] = child.ready_message["compiled"]
        if not child.ready and outcome.get("error_kind") == "memory":
            with _LOCK:
                _TOO_LOW[key] = {k: v for k, v in outcome.items() if k != "child_start"}
    if reusable and child.alive:
        children[key] = child
    else:
        _retire(child)
    return outcome


def startup_address_space(worker=None, settings=None) -> int | None:
    """Bytes of address space a warm child for ``worker`` and ``settings`` takes once started.

    Starts one child without a memory limit, waits for its start-up (bounded
    by ``STARTUP_TIMEOUT``) and stops it; about a second with cached kernels.
    The figure is kept for the rest of the process. None when it cannot be
    measured (no /proc, or the child did not start).
    """
    from meshfix.batch.job import Limits, repair_file

    warm_settings = settings if worker in (None, repair_file) else None
    key = (warm_settings, sys.executable, tuple(sys.path))
    with _LOCK:
        if key in _NEEDS:
            return _NEEDS[key]
    child = WarmChild(None, warm_settings)
    try:
        failure = child.start(Limits(timeout=None, max_memory=None))
        need = child.ready_message.get("address_space") if failure is None else None
    finally:
        child.close()
    with _LOCK:
        _NEEDS[key] = need
    return need


def _retire(child: WarmChild) -> None:
    child.close()
    with _LOCK:
        _ALL.discard(child)


@atexit.register
def close_all() -> None:
    """Stop every warm child of this process (they also exit when it dies)."""
    with _LOCK:
        children = list(_ALL)
        _ALL.clear()
    for child in children:
        child.close()
