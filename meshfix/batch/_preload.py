"""Imported once by the batch forkserver and by each batch child, so that jobs start warm.

Imports only: the kernels are loaded by each child's start-up
(:func:`meshfix.batch.jobs.warm_start`), not here, because the warm-up runs
parallel kernels, whose threads a fork must not inherit.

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

with contextlib.suppress(Exception):
    # the kernel modules no longer import it (meshfix.jit): imported here once, so that a child whose
    # input reaches a kernel does not pay it again (importing starts no thread)
    import numba  # noqa: F401
