"""Shared fixtures: generated meshes, and the real meshes in ../shared when present."""

from __future__ import annotations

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
