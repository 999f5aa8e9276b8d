"""Distances between surfaces: Chamfer and Hausdorff as fractions of a bbox diagonal.

Points are sampled uniformly by area on each surface and their distance to
the *other surface* (not to its samples) is measured exactly with libigl's
AABB tree, so the figures carry no sampling-spacing bias: an exact copy gives 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshfix.geometry import face_areas

SAMPLES = 100_000
"""Points sampled on each surface."""


@dataclass(frozen=True)
class SurfaceDistance:
    """Symmetric distances between two surfaces, as fractions of ``diagonal``.

    Attributes
    ----------
    chamfer : float
        Mean of the two mean point-to-surface distances.
    hausdorff : float
        Largest point-to-surface distance either way (over the samples).
    diagonal : float
        Bounding-box diagonal of the reference surface the figures are divided by.
    """

    chamfer: float
    hausdorff: float
    diagonal: float


def sample_surface(V, F, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) float64 points uniform by area on the triangles (V, F)."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    area = face_areas(V, F)
    t = rng.choice(len(F), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    fold = u + v > 1
    u[fold], v[fold] = 1 - u[fold], 1 - v[fold]
    return a[t] + u[:, None] * (b[t] - a[t]) + v[:, None] * (c[t] - a[t])


def surface_distance(V, F, V_ref, F_ref, *, samples: int = SAMPLES, seed: int = 0) -> SurfaceDistance:
    """Chamfer and Hausdorff distance between (V, F) and the reference (V_ref, F_ref).

    Parameters
    ----------
    V, V_ref : (n, 3) float64
    F, F_ref : (m, 3) int64
    samples : int
        Points per surface.
    seed : int

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.icosphere(2)
    >>> surface_distance(V, F, V, F, samples=1000).chamfer < 1e-12
    True
    """
    import igl

    rng = np.random.default_rng(seed)
    V, V_ref = np.asarray(V, np.float64), np.asarray(V_ref, np.float64)
    F, F_ref = np.asarray(F, np.int64), np.asarray(F_ref, np.int64)
    diag = float(np.linalg.norm(V_ref.max(axis=0) - V_ref.min(axis=0)))
    P = sample_surface(V, F, samples, rng)
    P_ref = sample_surface(V_ref, F_ref, samples, rng)
    d1 = np.sqrt(igl.point_mesh_squared_distance(P, V_ref, F_ref)[0])
    d2 = np.sqrt(igl.point_mesh_squared_distance(P_ref, V, F)[0])
    chamfer = 0.5 * (d1.mean() + d2.mean()) / diag
    hausdorff = max(d1.max(), d2.max()) / diag
    return SurfaceDistance(chamfer=float(chamfer), hausdorff=float(hausdorff), diagonal=diag)
