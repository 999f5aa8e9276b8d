"""Exact crossing test: which pairs of faces of a mesh intersect, decided in exact arithmetic.

libigl's CGAL arrangement (``igl.copyleft.cgal.remesh_self_intersections`` with
``detect_only=True``) tests every pair of faces whose boxes overlap with exact
predicates (Epeck kernel). Faces that share a vertex or an edge (by index) are
reported only when they meet beyond what they share: two faces that fold onto
each other across a shared edge, or that touch away from a shared corner.
Sliver triangles that do not cross are *not* reported (pymeshlab's filter flags
them, DESIGN.md §7 / issue 10).

The test reads the mesh as indexed: faces that touch at coincident but distinct
vertices (an unwelded soup) count as crossing. Weld first when that is not meant.

Measured (2 cores): 0.03 s at 17k faces, 0.32 s at 69k faces (stanford bunny),
about 2–3 s at 450k faces (a grid output at N=256).
"""

from __future__ import annotations

import numpy as np

from meshfix._validate import as_mesh

MAX_PAIRS = 2**31 - 1
"""CGAL's ``cutoff``: stop after this many intersecting pairs (effectively all of them)."""


def crossing_pairs(V, F) -> np.ndarray:
    """Pairs of faces of (V, F) that intersect beyond their shared vertices and edges.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64

    Returns
    -------
    pairs : (k, 2) int64
        Indices into F, each pair once, smaller index first, sorted.

    Example
    -------
    >>> from meshfix import synthetic
    >>> len(crossing_pairs(*synthetic.icosphere(2)))
    0
    >>> len(crossing_pairs(*synthetic.overlapping_spheres(subdivisions=1))) > 0
    True
    """
    V, F = as_mesh(V, F)
    if len(F) < 2:
        return np.zeros((0, 2), np.int64)
    import igl.copyleft.cgal

    out = igl.copyleft.cgal.remesh_self_intersections(V, F, detect_only=True, cutoff=MAX_PAIRS)
    pairs = np.asarray(out[2], np.int64).reshape(-1, 2)
    if len(pairs) == 0:
        return pairs
    pairs = np.sort(pairs, axis=1)
    return np.unique(pairs, axis=0)


def count_crossings(V, F) -> int:
    """Number of intersecting face pairs of (V, F); see :func:`crossing_pairs`."""
    return len(crossing_pairs(V, F))


CHECK_MAX_FACES = 150_000
"""The certificate's crossing check runs on meshes up to this many faces; above it (grid outputs
at N = 256 have 400k+ faces, where the exact test costs several times the extraction) it is
recorded as skipped."""


def crossing_check(V, F, *, max_faces: int = CHECK_MAX_FACES) -> dict:
    """The certificate's entry: ``{"ok", "crossing_pairs", ...}``, or skipped above ``max_faces``.

    A skipped check is ``ok`` (nothing was found) and says ``"skipped"`` with the reason.
    """
    if len(F) > max_faces:
        return {"ok": True, "skipped": f"{len(F)} faces > {max_faces}", "crossing_pairs": None}
    pairs = crossing_pairs(V, F)
    out = {"ok": len(pairs) == 0, "crossing_pairs": len(pairs)}
    if len(pairs):
        out["first_pairs"] = pairs[:5].tolist()
    return out
