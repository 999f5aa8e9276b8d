"""One thread for small compiled batches: waking the OpenMP team costs more than it saves.

The fill certificate, the corner lifts and the fill crossings call numba
``parallel=True`` kernels (:mod:`meshfix.winding.angle_valued`, :mod:`meshfix.extract.active`)
dozens of times on batches of a few thousand points. Each parallel region
waits for every worker, and on a 2-core machine shared with other processes a
worker is often descheduled: measured on spot with 4 holes at N = 256, the 24
such calls of :func:`meshfix.extract.active.fill_cells` took 0.18 s on 2
threads and 0.015 s on one. Large batches (face–cell overlaps, big boundaries)
keep every thread.
"""

from __future__ import annotations

from contextlib import contextmanager

from meshfix.winding.angle_valued import PARALLEL_MIN_WORK  # noqa: F401  below it a batch runs on one thread


@contextmanager
def threads_for(work: int):
    """Run the enclosed numba kernels on one thread when ``work`` < :data:`PARALLEL_MIN_WORK`.

    numba's thread count is thread-local and restored on exit, so nothing leaks.

    Example
    -------
    >>> import numba
    >>> with threads_for(10):
    ...     numba.get_num_threads()
    1
    """
    if work >= PARALLEL_MIN_WORK:
        yield
        return
    # numba is not imported for this: the count is set when it is loaded (now, or before the block's
    # first kernel is made: meshfix.jit), so a block that runs numpy paths only does not load it
    from meshfix.jit import call_when_loaded

    before = []

    def one_thread():
        import numba

        before.append(numba.get_num_threads())
        numba.set_num_threads(1)

    cancel = call_when_loaded(one_thread)
    try:
        yield
    finally:
        cancel()
        if before:
            import numba

            numba.set_num_threads(before[0])


def solid_angle(bnd, Q):
    """``bnd.solid_angle(Q)`` with the thread count suited to its size."""
    with threads_for(len(Q) * bnd.n_edges):
        return bnd.solid_angle(Q)
