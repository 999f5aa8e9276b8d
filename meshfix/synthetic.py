"""Small broken meshes made from scratch, for tests, examples and benchmarks.

Each returns ``(V, F)`` with V (n, 3) float64 and F (m, 3) int64, and each
models one defect that meshfix must repair.
"""

from __future__ import annotations

import numpy as np
import trimesh


def icosphere(subdivisions: int = 3, radius: float = 1.0, center=(0.0, 0.0, 0.0)):
    """A closed, outward-oriented sphere."""
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(s.vertices) + np.asarray(center, dtype=np.float64), np.asarray(s.faces, np.int64)


def cube(size: float = 1.0, center=(0.0, 0.0, 0.0)):
    """A closed, outward-oriented box of 12 triangles."""
    b = trimesh.creation.box(extents=(size, size, size))
    return np.asarray(b.vertices) + np.asarray(center, dtype=np.float64), np.asarray(b.faces, np.int64)


def torus(R: float = 1.0, r: float = 0.35, n_major: int = 48, n_minor: int = 24):
    """A closed, outward-oriented torus around the z axis."""
    t = trimesh.creation.torus(major_radius=R, minor_radius=r,
                               major_sections=n_major, minor_sections=n_minor)
    return np.asarray(t.vertices, np.float64), np.asarray(t.faces, np.int64)


def remove_faces(V, F, centers, radius):
    """Punch holes: drop every face whose centroid is within ``radius`` of a center."""
    C = V[F].mean(axis=1)  # (m, 3)
    keep = np.ones(len(F), bool)
    for c in np.atleast_2d(centers):
        keep &= np.linalg.norm(C - c, axis=1) > radius
    return V, F[keep]


def with_holes(V, F, n_holes: int = 3, radius: float = 0.25, rng=None):
    """Remove faces around ``n_holes`` vertices picked at random."""
    rng = np.random.default_rng(0) if rng is None else rng
    centers = V[rng.choice(len(V), n_holes, replace=False)]
    return remove_faces(V, F, centers, radius)


def soup(V, F):
    """Unweld every face: three vertices of its own per triangle."""
    return V[F].reshape(-1, 3).copy(), np.arange(3 * len(F), dtype=np.int64).reshape(-1, 3)


def flip_patch(V, F, center, radius):
    """Reverse the faces whose centroids lie within ``radius`` of ``center``."""
    F = F.copy()
    sel = np.linalg.norm(V[F].mean(axis=1) - np.asarray(center), axis=1) < radius
    F[sel] = F[sel][:, ::-1]
    return V, F


def invert(V, F):
    """Reverse every face (a globally inverted mesh: w = -1 inside)."""
    return V.copy(), F[:, ::-1].copy()


def concatenate(*meshes):
    """Put several meshes into one soup of components, with no welding."""
    Vs, Fs, off = [], [], 0
    for V, F in meshes:
        Vs.append(V)
        Fs.append(F + off)
        off += len(V)
    return np.concatenate(Vs), np.concatenate(Fs)


def overlapping_spheres(offset: float = 0.8, subdivisions: int = 3):
    """Two unit spheres that intersect; the answer is their union."""
    return concatenate(icosphere(subdivisions), icosphere(subdivisions, center=(offset, 0, 0)))


def inner_shell(subdivisions: int = 3):
    """A sphere with a smaller sphere hidden inside it (w = 2 in the inner one)."""
    return concatenate(icosphere(subdivisions), icosphere(subdivisions, radius=0.5))


def duplicated_faces(V, F, fraction: float = 1.0):
    """Append a copy of the first ``fraction`` of the faces."""
    k = round(fraction * len(F))
    return V, np.concatenate([F, F[:k]])


def torus_assembly(n_shells: int = 100, *, n_major: int = 24, n_minor: int = 9, spread: float = 4.0, rng=None):
    """``n_shells`` closed tori, randomly rotated and placed in a cube of side ``spread``, most of
    them overlapping (a CAD assembly: closed, oriented, manifold components that cross)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0) if rng is None else rng
    V0, F0 = torus(1.0, 0.35, n_major, n_minor)
    meshes = []
    for R, c in zip(Rotation.random(n_shells, random_state=rng).as_matrix(),
                    rng.uniform(-spread / 2, spread / 2, (n_shells, 3))):
        meshes.append((V0 @ R.T + c, F0))
    return concatenate(*meshes)


def subdivided_box(size: float = 1.0, subdivisions: int = 2):
    """A closed, outward box whose faces are split ``subdivisions`` times into four (192 faces for 2)."""
    b = trimesh.creation.box(extents=(size, size, size))
    for _ in range(subdivisions):
        b = b.subdivide()
    return np.asarray(b.vertices, np.float64), np.asarray(b.faces, np.int64)


def wing(camber: float = 0.0, *, span: float = 1.0, chord: float = 0.3, n: int = 20):
    """An open sheet over [-span, span] × [-chord, chord] (2n² faces), bent to z = camber·(1 − (x/span)²)."""
    u, v = np.meshgrid(np.linspace(-span, span, n + 1), np.linspace(-chord, chord, n + 1), indexing="ij")
    V = np.stack([u.ravel(), v.ravel(), camber * (1 - (u.ravel() / span) ** 2)], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return V, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)


def box_with_wing(camber: float = 0.0, *, double_sided: bool = False):
    """A unit box (192 faces) with an open 800-face wing through its middle (issue 20): the wing is a
    thin sheet, w about 0 on both of its sides outside the box. ``double_sided`` stores it twice, once
    reversed. Returns V, F and the wing's own (V, F)."""
    box = subdivided_box()
    VW, FW = wing(camber)
    parts = [box, (VW, FW)] + ([(VW.copy(), FW[:, ::-1].copy())] if double_sided else [])
    V, F = concatenate(*parts)
    return V, F, (VW, FW)
