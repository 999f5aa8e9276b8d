"""Shared fixtures: generated meshes, and the real meshes in ../shared when present."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

import numpy as np
import pytest

from meshfix import synthetic

SHARED_MESHES = Path(__file__).resolve().parents[1].parent / "shared" / "meshes"


def shared_mesh(relpath: str) -> Path:
    """Path of a file in ../shared/meshes; skips the test when it is absent."""
    p = SHARED_MESHES / relpath
    if not p.exists():
        pytest.skip(f"{p} not available")
    return p


def shared_files(kind: str) -> list[str]:
    """Relative names of ../shared/meshes/<kind>/*, or [] when absent (for parametrize)."""
    d = SHARED_MESHES / kind
    return sorted(f"{kind}/{p.name}" for p in d.iterdir()) if d.is_dir() else []


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def sphere():
    return synthetic.icosphere(3)


@pytest.fixture
def cube():
    return synthetic.cube()


@pytest.fixture
def open_cube():
    V, F = synthetic.cube()
    return V, F[2:]  # one side (two triangles) removed


@pytest.fixture
def holey_sphere():
    V, F = synthetic.icosphere(3)
    return synthetic.remove_faces(V, F, [[1, 0, 0], [0, 0, 1]], 0.3)


@pytest.fixture
def sphere_soup():
    return synthetic.soup(*synthetic.icosphere(3))


@pytest.fixture
def overlapping_spheres():
    return synthetic.overlapping_spheres()


@pytest.fixture
def inner_shell():
    return synthetic.inner_shell()


@pytest.fixture
def flipped_patch():
    V, F = synthetic.icosphere(3)
    return synthetic.flip_patch(V, F, [0, 0, 1], 0.5)


@pytest.fixture
def inverted_sphere():
    return synthetic.invert(*synthetic.icosphere(3))


@pytest.fixture
def doubled_sphere():
    return synthetic.duplicated_faces(*synthetic.icosphere(3))


WARMUP_BY_FOLDER = {
    "winding": ("exact",),
    "extract": ("exact", "grid"),
    "batch": ("exact", "grid"),
    "trace": ("exact", "tracer", "render"),
    "cli": None,  # every group: the commands reach all of them
}
"""Kernel groups (meshfix.kernels.GROUPS) that the tests of each folder run; tests/*.py run
("exact", "grid"). A test module sets ``WARMUP_GROUPS`` to say otherwise (``()``: none)."""


def _warmup_groups(items) -> list[str]:
    from meshfix.kernels import GROUP_NAMES

    need: set[str] = set()
    for item in items:
        module = getattr(item, "module", None)
        groups = getattr(module, "WARMUP_GROUPS", "folder")
        if groups == "folder":
            folder = Path(str(item.fspath)).parent.name
            groups = WARMUP_BY_FOLDER.get(folder, ("exact", "grid"))
        need.update(GROUP_NAMES if groups is None else groups)
    return [g for g in GROUP_NAMES if g in need]


WARMUP_PROCESSES = 2
"""Processes the session's warm-up compiles in side by side (:func:`meshfix.kernels.warmup`),
when this process may use that many cores: on a first run that about halves its wall time."""


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels(request, tmp_path_factory):
    """Compile (first run) or load the numba kernels the selected tests use, once per session.

    No test then pays a first compile inside its own time (a batch test's --timeout, a
    subprocess's wait): the session pays it once up front, for kernels its tests would have
    compiled anyway, and on a warm cache it only loads them. Returns meshfix.kernels.warmup's figures.

    Under pytest-xdist (``-n 2``) every worker collects the whole selection, so each asks for the
    same groups; a lock in the run's shared temporary folder lets the first compile them (in
    WARMUP_PROCESSES processes) while the others wait, then load them from numba's cache.
    """
    from meshfix.kernels import warmup

    groups = _warmup_groups(request.session.items)
    if not groups:
        return {}
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker is None:
        return warmup(groups, processes=_warmup_processes())
    shared = tmp_path_factory.getbasetemp().parent  # the run's folder, above each worker's own
    with open(shared / "meshfix-warmup.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            done = shared / "meshfix-warmup.done"
            # after the first worker's warm-up the cache is warm: a worker of its own would only load
            figures = warmup(groups, processes=1 if done.exists() else _warmup_processes())
            done.touch()
            return figures
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _warmup_processes() -> int:
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # macOS
        cores = os.cpu_count() or 1
    return max(1, min(WARMUP_PROCESSES, cores))
