"""A bounded exact attempt: its cost estimated before the arrangement, and native calls an interrupt can end.

libigl's CGAL arrangement and manifold3d's boolean are native calls that ignore SIGINT and cannot be
stopped from Python; on 8 rotated icospheres the arrangement ran for more than 10 minutes (issue 16).
So each runs in a forked child process (:func:`run_native`) that the parent waits for in slices:
Ctrl-C in the parent, or the attempt's :class:`Deadline`, kills the child at once. The child only
runs the native call and sends its result back through a pipe.

The arrangement's cost is estimated from the exact crossing test that comes before it
(:func:`arrangement_seconds`), and the grid method's from the input's area
(:func:`grid_seconds`); ``auto`` gives the exact attempt the grid's estimated time and goes to the
grid at once when the arrangement alone would take longer.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from dataclasses import dataclass

import numpy as np

from meshfix.errors import MeshError

SECONDS_PER_PAIR = 5e-3
"""CGAL arrangement seconds per crossing pair (``remesh_self_intersections``), measured on a loaded
2-core machine: 270–4,708 pairs of overlapping tori took 4.3–6.5 ms a pair, rotated icospheres
2.9–4.4 ms, a self-crossing spindle torus 13 ms."""

GRID_SECONDS_PER_CELL = 2e-5
"""Grid (harnack) seconds per estimated active cell, ``1.5 · area / h²``: 18 µs on 100 overlapping tori
at N = 256 (31.5 s with the kernels loaded; the estimate says 35.5 s), 8 µs on 8 coincident
icospheres (19 s in issue 16; the estimate says 49 s: coincident faces share cells)."""

GRID_MIN_SECONDS = 20.0
"""The least budget an exact attempt gets, however small the grid estimate: the budget is wall time,
and on a loaded machine (load 14 on 2 cores) exact attempts of 2–5 s ran over a 5 s floor."""

POLL_SECONDS = 0.05
"""How often the parent wakes while a native call runs (the delay before Ctrl-C is seen)."""

QUICK_SECONDS = 0.1
"""A native call estimated to take less than this runs in this process (:func:`run_native`)."""

QUICK_ARRANGED_FACES = 400
"""Faces sent to the CGAL arrangement up to which it runs in this process, whatever the crossing
pairs say: the estimate (:data:`SECONDS_PER_PAIR`, measured on large arrangements) is pessimistic
here, and the fork and the way back cost 50–300 ms beside it. Measured in this process at load
6–10 on 2 cores: 28 faces 0.02 s, 42 0.06 s, 128 0.37 s, 220 0.73 s, 352 0.20 s, 399 0.86 s
(forked: 0.07, 0.14, 0.57, 0.84, 0.33, 1.11 s); so Ctrl-C or the deadline waits at most about a
second for it, a fifth of that unloaded."""

QUICK_UNION_FACES = 1500
"""Faces up to which manifold3d's union of closed shells runs in this process: 0.12 s on
rabbit_parts_overlap's 1,252 faces (forked 0.25 s), 0.05 s on 224, at load 9 on 2 cores. Above it
the union runs forked, where Ctrl-C ends it (its cost follows the crossings, found only inside it)."""

QUICK_SHEET_FACES = 100
"""Thin-sheet faces up to which their offset shell and its union with the solid run in this process:
0.03 s for 27 faces (forked 0.2 s) at load 9; 755 faces took 1.2 s."""

QUICK_FACES = 25_000
"""Faces up to which the exact method's labels and thin-sheet samples (a fast winding number tree and
a few hundred queries) count as quick: 50 ms on teapot's 6.9k arranged faces, 120 ms on camelhead's
23k, at load 7–8 on 2 cores."""


class ExactTimeout(MeshError):
    """The exact attempt ran over its budget (or would, by the estimate); the message says which."""


_COMPILING = {"depth": 0, "since": 0.0, "seconds": 0.0}
"""Wall seconds this process spent in numba compiles (outermost compiles only), for :class:`Deadline`."""


def compile_seconds() -> float:
    """Wall seconds spent compiling numba kernels in this process so far (a listener counts them).

    A first run after an install compiles the exact repair's kernels (seconds, a minute on a loaded
    machine); that time is not the attempt's, so a :class:`Deadline` does not count it: otherwise
    a first ``auto`` repair fell back to the grid, a different result (issue 19).
    """
    _listen()
    c = _COMPILING
    return c["seconds"] + (time.perf_counter() - c["since"] if c["depth"] else 0.0)


def _listen() -> None:
    """Count compiles from the moment numba is loaded (before no kernel can compile: a small repair
    that needs none does not import numba for this; :func:`meshfix.jit.call_when_loaded`)."""
    if "listener" in _COMPILING:
        return
    from meshfix.jit import call_when_loaded

    _COMPILING["listener"] = None
    call_when_loaded(_register)


def _register() -> None:
    from numba.core import event

    class _Count(event.Listener):
        def on_start(self, ev):
            if _COMPILING["depth"] == 0:
                _COMPILING["since"] = time.perf_counter()
            _COMPILING["depth"] += 1

        def on_end(self, ev):
            _COMPILING["depth"] -= 1
            if _COMPILING["depth"] == 0:
                _COMPILING["seconds"] += time.perf_counter() - _COMPILING["since"]

    _COMPILING["listener"] = _Count()
    event.register("numba:compile", _COMPILING["listener"])


@dataclass(frozen=True)
class Deadline:
    """When an exact attempt must end; time spent compiling numba kernels is not counted.

    Attributes
    ----------
    at : float or None
        ``time.perf_counter()`` time; None for no limit (``method="exact"``).
    seconds : float or None
        The budget it was made from, for messages.
    compiled : float
        :func:`compile_seconds` when it was made; later compiles push ``at`` back by their time.
    """

    at: float | None = None
    seconds: float | None = None
    compiled: float = 0.0

    @classmethod
    def after(cls, seconds: float | None) -> Deadline:
        """A deadline ``seconds`` from now (None: no limit)."""
        if seconds is None:
            return cls()
        return cls(time.perf_counter() + seconds, float(seconds), compile_seconds())

    def left(self) -> float | None:
        """Seconds left (may be negative), or None without a limit."""
        if self.at is None:
            return None
        return self.at + (compile_seconds() - self.compiled) - time.perf_counter()

    def check(self, stage: str) -> None:
        """Raise :class:`ExactTimeout` when the deadline has passed."""
        left = self.left()
        if left is not None and left <= 0:
            raise ExactTimeout(f"{stage}: the exact attempt ran over its budget of {self.seconds:.1f} s "
                               "(the grid's estimated time)")

    def check_estimate(self, stage: str, seconds: float, what: str) -> None:
        """Raise :class:`ExactTimeout` when ``seconds`` (an estimate of the next step) exceed the time left."""
        left = self.left()
        if left is not None and seconds > left:
            raise ExactTimeout(f"{stage}: estimated {seconds:.0f} s for {what}, over the {max(left, 0):.1f} s "
                               f"left of the exact attempt's budget of {self.seconds:.1f} s (the grid's estimated time)")


def arrangement_seconds(pairs: int) -> float:
    """Estimated seconds of the CGAL arrangement of ``pairs`` crossing pairs."""
    return SECONDS_PER_PAIR * int(pairs)


def grid_seconds(V, F, resolution: int) -> float:
    """Estimated seconds of the grid method (harnack) on (V, F) at ``resolution``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    resolution : int

    Example
    -------
    >>> from meshfix import synthetic
    >>> 0 < grid_seconds(*synthetic.icosphere(2), 64) < 1
    True
    """
    from meshfix.extract.budget import SPARSE_CELLS_PER_AREA
    from meshfix.geometry import face_areas

    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    if len(F) == 0:
        return 0.0
    used = V[np.unique(F)]
    h = float((used.max(axis=0) - used.min(axis=0)).max()) / resolution
    area = float(face_areas(V, F).sum())
    return GRID_SECONDS_PER_CELL * SPARSE_CELLS_PER_AREA * area / max(h * h, 1e-300)


def run_native(fn, *args, deadline: Deadline | None = None, stage: str = "native", quick: bool = False, **kwargs):
    """``fn(*args, **kwargs)`` in a forked child that Ctrl-C or ``deadline`` ends at once.

    The child ignores SIGINT (the parent handles it) and sends back the result or the exception it
    raised. Where this process may not fork (no ``fork`` start method, or a daemonic process such as
    a batch or Dask worker), ``fn`` runs here, unbounded. A ``quick`` call (the caller's estimate is
    under :data:`QUICK_SECONDS`) runs here too: the fork and the result's way back cost 20–60 ms
    (measured with the bunny's repair loaded, load 7–10), more than the call, and Ctrl-C or the
    deadline then waits at most about as long as a poll slice.

    Parameters
    ----------
    fn : callable
        Its result and exceptions must pickle.
    deadline : Deadline, optional
    stage : str
        Named in the :class:`ExactTimeout` message.

    Raises
    ------
    ExactTimeout
        When the deadline passes first; the child is killed.
    KeyboardInterrupt
        When the parent is interrupted; the child is killed first.

    Example
    -------
    >>> run_native(sum, [1, 2, 3])
    6
    """
    deadline = deadline or Deadline()
    deadline.check(stage)
    if (quick or "fork" not in multiprocessing.get_all_start_methods() or multiprocessing.current_process().daemon
            or not _fork_safe_threads()):
        return fn(*args, **kwargs)
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child, args=(send, fn, args, kwargs), daemon=True)
    child.start()
    send.close()
    try:
        while True:
            left = deadline.left()
            if recv.poll(POLL_SECONDS if left is None else max(min(POLL_SECONDS, left), 0.0)):
                try:
                    kind, value = recv.recv()
                except EOFError:
                    raise MeshError(f"{stage}: the native call's process ended without an answer "
                                    f"(exit code {child.exitcode})") from None
                if kind == "error":
                    raise value
                return value
            if not child.is_alive() and not recv.poll(0):
                child.join()
                raise MeshError(f"{stage}: the native call's process died (exit code {child.exitcode})")
            deadline.check(stage)
    finally:
        recv.close()
        if child.is_alive():
            child.kill()
        child.join()


def _fork_safe_threads() -> bool:
    """False when this process already runs numba's parallel kernels on GNU OpenMP, which aborts a
    forked child that launches one (numba was imported, and a kernel run, before ``meshfix`` set its
    fork-safe default)."""
    import sys

    numba = sys.modules.get("numba")
    if numba is None:
        return True
    try:
        return numba.threading_layer() != "omp"
    except ValueError:  # no parallel kernel has run yet: the layer is chosen later, by the config
        return numba.config.THREADING_LAYER != "omp"


def _child(send, fn, args, kwargs) -> None:  # pragma: no cover - runs in the forked child
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        try:
            out = ("ok", fn(*args, **kwargs))
        except Exception as exc:  # noqa: BLE001 - sent to the parent, which raises it
            out = ("error", exc)
        try:
            send.send(out)
        except Exception as exc:  # noqa: BLE001 - an exception that does not pickle
            send.send(("error", MeshError(f"{type(exc).__name__}: {exc}")))
    finally:
        send.close()
        os._exit(0)
