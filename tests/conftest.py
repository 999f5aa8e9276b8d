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
    compiled anyway, and on a warm cache it only loads them. Returns meshfix.kernels.warmup's figures
    for the groups this process ran.

    Under pytest-xdist (``-n 2``) every worker collects the whole selection, so each asks for the
    same groups. They share them out (:func:`_warmup_shares`, about equal estimated compile time,
    one share per worker up to WARMUP_PROCESSES): each worker compiles its own share, then waits
    for the others' (a lock and a done-file per share in the run's shared temporary folder; a
    share whose worker has not taken it yet, or died, is run by the first worker that finds it
    undone). No worker starts its tests before every share is in numba's cache, so a test that
    reaches another worker's kernels only loads them; nothing is compiled twice, and no worker
    runs a workload again just to load it.
    """
    from meshfix.kernels import warmup

    groups = _warmup_groups(request.session.items)
    if not groups:
        return {}
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker is None:
        return warmup(groups, processes=_warmup_processes())
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    shares = _warmup_shares(groups, max(1, min(workers, _warmup_processes())))
    mine = int(worker.removeprefix("gw")) % len(shares)
    shared = tmp_path_factory.getbasetemp().parent  # the run's folder, above each worker's own
    figures: dict = {}
    for j in [mine, *(j for j in range(len(shares)) if j != mine)]:
        with open(shared / f"meshfix-warmup-{j}.lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released by the kernel if its holder dies
            try:
                done = shared / f"meshfix-warmup-{j}.done"
                if not done.exists():
                    figures.update(warmup(shares[j]))
                    done.touch()
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)
    return figures


def _warmup_shares(groups: list[str], k: int) -> list[list[str]]:
    """``groups`` in at most ``k`` non-empty shares of about equal estimated compile time."""
    from meshfix.kernels import _shares

    return [share for share in _shares(groups, min(k, len(groups))) if share]


def _warmup_processes() -> int:
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # macOS
        cores = os.cpu_count() or 1
    return max(1, min(WARMUP_PROCESSES, cores))
