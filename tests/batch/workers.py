"""Stand-in job workers injected through ``run_batch(_worker=...)`` in tests.

They run in the batch's child processes, so they must be importable by name.
Each picks its behaviour from the input's file name, so one batch can mix
files that crash, hang, exhaust memory and succeed.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from meshfix.io import read_mesh, write_mesh

HOG_BYTES = 3 * 2**30
"""What the memory hog asks for; tests cap the child well below it."""


def copy_worker(job, settings):
    """Read and write the mesh unchanged (no repair), or misbehave on request by name."""
    name = Path(job.input).name
    if "abort" in name:
        os.abort()  # like a segfault in native code: the process dies without a word
    if "hang" in name:
        time.sleep(600)
    if "hog" in name:
        a = np.ones(HOG_BYTES // 8)
        return {"hog": float(a[-1])}
    mesh = read_mesh(job.input, weld=settings.weld, max_faces=settings.max_faces)
    write_mesh(job.output, (mesh.V, mesh.F))
    return {"input_faces": len(mesh.F), "output_faces": len(mesh.F), "timings": {}}


def slow_worker(job, settings):
    """Leave a half-written temp file beside the output, wait, then write the output."""
    out = Path(job.output)
    (out.parent / f".{out.name}.partial.tmp").write_bytes(b"half")
    time.sleep(float(os.environ.get("MESHFIX_TEST_DELAY", "0.6")))
    result = copy_worker(job, settings)
    (out.parent / f".{out.name}.partial.tmp").unlink()
    return result


def noop_worker(job, settings):
    """Do nothing: measures the cost of a child alone."""
    import sys

    return {"modules": len(sys.modules), "trimesh": "trimesh" in sys.modules, "repair": "meshfix.pipeline" in sys.modules}


def pid_worker(job, settings):
    """Report the child's process id, and burn CPU for a while if the name asks for it."""
    if "spin" in Path(job.input).name:
        t = time.process_time()
        while time.process_time() - t < 0.5:
            pass
    return {"pid": os.getpid()}




def tight_repair_worker(job, settings):
    """Repair once, so the kernels are loaded; then lower the child's limit to MESHFIX_TEST_MARGIN_MIB
    above what it uses, and repair the job. A decimating repair (``target_faces``) must then fail
    to load pymeshlab's shared libraries for lack of address space."""
    import resource

    from meshfix import synthetic
    from meshfix.batch.jobs import repair_file
    from meshfix.batch.memory import address_space
    from meshfix.pipeline import repair

    repair(*synthetic.cube(), resolution=settings.resolution, method=settings.method)
    margin = int(float(os.environ.get("MESHFIX_TEST_MARGIN_MIB", "64")) * 2**20)
    _soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (address_space() + margin, hard))
    return repair_file(job, settings)


STARTUP_SECONDS = 2.0
"""How long slow_start_worker's start-up sleeps: longer than the timeout its tests give."""


def _slow_startup():
    time.sleep(STARTUP_SECONDS)


def slow_start_worker(job, settings):
    """Copy the mesh; its child's start-up (like a first compile of the kernels) takes STARTUP_SECONDS."""
    return copy_worker(job, settings)


slow_start_worker.startup = _slow_startup
