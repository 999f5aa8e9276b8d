"""Imported once by the batch forkserver so that each forked child starts warm.

A repair module that is missing or broken must not take the server down: the
child then reports the import error for its own file.
"""

import contextlib

import meshfix.batch.jobs
import meshfix.io

with contextlib.suppress(Exception):
    import trimesh  # noqa: F401 - meshfix.io imports it lazily for PLY, STL and GLB

with contextlib.suppress(Exception):
    import meshfix.repair  # noqa: F401
