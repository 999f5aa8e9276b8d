"""Imported once by the batch forkserver and by each warm child, so that jobs start warm.

A repair module that is missing or broken must not take the server down: the
child then reports the import error for its own file.
"""

import contextlib

import meshfix.batch.jobs
import meshfix.io

with contextlib.suppress(Exception):
    import trimesh  # noqa: F401 - meshfix.io imports it lazily for PLY, STL and GLB

with contextlib.suppress(Exception):
    import meshfix.pipeline  # noqa: F401

WARM_UP_RESOLUTION = 8
"""Grid of the small repair that loads the numba kernels in a warm child's start-up."""


def warm_up(settings) -> None:
    """Load what a repair with ``settings`` runs (numba kernels, lazy imports) before any job.

    numba loads (or on a first run compiles) each kernel at its first call, so
    a small repair of a synthetic holey sphere with the same method does it
    once, in the start-up, instead of in the first file's time. Any failure
    here is left for the first job to report.
    """
    with contextlib.suppress(Exception):
        from meshfix import synthetic
        from meshfix.pipeline import repair

        V, F = synthetic.with_holes(*synthetic.icosphere(1))
        repair(V, F, resolution=WARM_UP_RESOLUTION, method=settings.method)
    if settings.target_faces is not None:
        with contextlib.suppress(Exception):
            import pymeshlab  # noqa: F401 - the decimation library, imported lazily by repair
