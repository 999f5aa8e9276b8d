"""The generalized winding number through libigl (Jacobson et al. 2013; Barill et al. 2018)."""

from __future__ import annotations

import threading
from contextlib import contextmanager

import numpy as np

from meshfix._validate import as_mesh, as_points
from meshfix.defaults import WINDING_METHODS
from meshfix.errors import MeshError

METHODS = WINDING_METHODS


def winding_number(V, F, Q, *, method: str = "fast") -> np.ndarray:
    """Generalized winding number of the triangle soup (V, F) at the points Q.

    All queries go to libigl in one call: its fast method rebuilds its
    tree on every call, so never call this once per point.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    Q : (k, 3) float64
    method : {"fast", "exact"}
        ``"fast"`` is ``igl.fast_winding_number`` (Barill et al. 2018, error
        about 1e-3); ``"exact"`` sums van Oosterom–Strackee solid angles
        (``igl.winding_number``; for a few points, face by face:
        :mod:`meshfix.winding.direct`).

    Returns
    -------
    W : (k,) float64
        1 inside a closed outward-oriented mesh, 0 outside; 2 where faces are
        duplicated, -1 inside an inverted mesh.

    Example
    -------
    >>> import trimesh
    >>> s = trimesh.creation.icosphere()
    >>> winding_number(s.vertices, s.faces, [[0, 0, 0], [3, 0, 0]]).round(2)   # fast: ±1e-3
    array([1., 0.])
    """
    if method not in METHODS:
        raise MeshError(f"method must be one of {METHODS}, got {method!r}")
    V, F = as_mesh(V, F)
    Q = as_points(Q)
    if len(Q) == 0:
        return np.zeros(0)
    if method == "fast":
        # libigl's fast winding number works in single precision (it returns the
        # same values for V rounded to float32), so points near the surface of a
        # mesh far from the origin land on the wrong side. w is invariant under
        # translation and uniform scaling: evaluate in a centred, unit-size frame.
        center = 0.5 * (V.min(axis=0) + V.max(axis=0))
        size = float(np.ptp(V, axis=0).max()) or 1.0
        if _trees is None:
            import igl

            return np.asarray(igl.fast_winding_number((V - center) / size, F, (Q - center) / size), dtype=np.float64)
        tree = _tree(np.ascontiguousarray((V - center) / size), np.ascontiguousarray(F))
        return np.asarray(tree.winding_number(np.ascontiguousarray((Q - center) / size)), dtype=np.float64)
    from meshfix.winding import direct

    if direct.cheaper(len(F), len(Q)):  # a few points: igl builds a hierarchy of the faces on every call
        return direct.direct_winding_number(V, F, Q)
    import igl

    return np.asarray(igl.winding_number(V, F, Q), dtype=np.float64)


TREES_KEPT = 2
"""Fast-winding trees kept within :func:`reuse_trees` (the most recent)."""

_trees: dict | None = None
"""Within :func:`reuse_trees`, the trees by a digest of their mesh's bytes; None outside."""

_lock = threading.Lock()


@contextmanager
def reuse_trees():
    """Within this block, :func:`winding_number`'s fast method builds libigl's tree once per mesh.

    ``igl.fast_winding_number(V, F, Q)`` builds its tree on every call (0.15 s on the 69k-face
    bunny); the same tree (``igl.FastWindingNumberBVH``, expansion order 2) gives bit-identical
    values (measured), so a tree kept for a mesh asked for again (the exact method's labels, then
    its thin-sheet samples, on the same arrangement) is the answer libigl would give. A mesh is
    known again by a digest of its vertices' and faces' bytes (2 ms at that size). Outside the
    block every call builds its tree, as libigl does; the trees are let go when it ends.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.icosphere(2)
    >>> with reuse_trees():
    ...     a = winding_number(V, F, [[0.0, 0.0, 0.0]])
    ...     b = winding_number(V, F, [[0.0, 0.0, 0.0]])
    >>> bool(a[0] == b[0] == winding_number(V, F, [[0.0, 0.0, 0.0]])[0])
    True
    """
    global _trees
    outer = _trees
    if outer is None:
        _trees = {}
    try:
        yield
    finally:
        if outer is None:
            _trees = None


def _tree(V, F):
    """libigl's fast winding number tree of (V, F), built once per mesh content within :func:`reuse_trees`."""
    import hashlib

    import igl

    trees = _trees if _trees is not None else {}
    h = hashlib.blake2b(digest_size=20)
    for a in (V, F):
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(memoryview(a).cast("B"))
    key = h.digest()
    with _lock:
        tree = trees.pop(key, None)
    if tree is None:
        tree = igl.FastWindingNumberBVH()
        tree.init(V, F)
    with _lock:  # threads of one process may share the trees
        trees[key] = tree  # the most recent last
        while len(trees) > TREES_KEPT:
            trees.pop(next(iter(trees)))
    return tree
