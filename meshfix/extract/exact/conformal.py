"""A quality triangulation of a loop over a disk that it bounds, meshed in the disk's conformal map.

Where a loop is far from planar, its projection on any plane squeezes some of its corners (spot's
cut loop: corners of 30° and more in 3D, 2.8° seen along its best-fit plane's normal), and a mesh
that is good on the plane is not once lifted. A surface the loop bounds (a first fill) has none of
that: its least-squares conformal map onto the plane (Lévy et al. 2002, "Least squares conformal
maps for automatic texture atlas generation") keeps angles, so the loop's 2D corners are its 3D
ones, up to the map's discretization. Shewchuk's Triangle meshes the mapped loop there with a bound
on the angles and no point on the loop (:func:`~meshfix.extract.exact.triangulate.quality_triangulation`),
and each new point goes back onto the disk by its barycentric coordinates in the mapped triangle
that holds it. Where the conformal map's border is not a simple polygon (it may overlap itself),
the disk's Tutte map onto a convex polygon whose corners keep the loop's edge lengths is used
instead (Floater 1997: a map onto a convex border with positive weights never folds), which is
simple by construction but keeps the angles less well.
"""

from __future__ import annotations

import numpy as np

from meshfix.extract.exact.triangulate import CHORD_ROUNDS, FLAT_SINE, quality_triangulation

SURFACE_MIN_ANGLE = 25.0
"""Smallest angle (degrees) Triangle is asked for in the mapped plane: the way back onto the disk
and then onto the sheet costs a few degrees, and Triangle terminates for bounds up to about 33°."""


def surface_triangulation(P, X, T, forbidden=None, *, min_angle: float = SURFACE_MIN_ANGLE):
    """Triangles over the loop P, with interior points on the disk (X, T) that P bounds.

    Parameters
    ----------
    P : (k, 3) float64
        The loop's corners, in order.
    X : (k + s, 3) float64
        The disk's vertices, the loop first (X[:k] is P).
    T : (t, 3) int64
        The disk's triangles (one connected disk, its border the loop).
    forbidden : (k, k) bool, optional
        Chords (i, j) that must not be used (see :func:`~meshfix.extract.exact.triangulate.quality_triangulation`).
    min_angle : float
        Triangle's angle bound in the mapped plane.

    Returns
    -------
    X2 : (k + s', 3) float64 or None
        P, then the new interior points, on the disk; None when no map gives a simple border or
        Triangle finds no mesh.
    T2 : (t', 3) int64 or None
        Triangles running the same way round as the loop.

    Example
    -------
    >>> a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    >>> P = np.stack([np.cos(a), np.sin(a), 0.3 * np.cos(3 * a)], axis=1)
    >>> X = np.concatenate([P, [[0, 0, 0]]]); T = np.stack([np.arange(24), (np.arange(24) + 1) % 24, np.full(24, 24)], 1)
    >>> X2, T2 = surface_triangulation(P, X, T)
    >>> bool(np.allclose(X2[:24], P))
    True
    """
    P = np.ascontiguousarray(P, np.float64)
    X = np.ascontiguousarray(X, np.float64)
    T = np.ascontiguousarray(T, np.int64)
    k = len(P)
    for U in (_lscm(X, T, k), _tutte(X, T, k)):
        if U is None or not np.isfinite(U).all():
            continue
        mid = U[:k].mean(axis=0)
        scale = max(float(np.linalg.norm(U[:k] - mid, axis=1).max()), 1e-300)
        U = (U - mid) / scale  # of unit size: Triangle reads its area bound in fixed point
        extra = None
        for _ in range(CHORD_ROUNDS):
            V2, T2 = quality_triangulation(U[:k], forbidden, min_angle=min_angle, extra=extra)
            if V2 is None:
                break
            X2 = np.concatenate([P, _map_back(U, X, T, V2[k:])])
            flat = _flat(X2, T2)
            if not flat.any():
                return X2, T2
            # three loop corners in a line in 3D (a flat corner) that the map bent: a point inside
            extra = np.concatenate([V2[k:], V2[T2[flat]].mean(axis=1)])
    return None, None


def _flat(X, T) -> np.ndarray:
    """(t,) triangles of (X, T) that are flat by :data:`~meshfix.extract.exact.triangulate.FLAT_SINE`."""
    a, b, c = X[T[:, 0]], X[T[:, 1]], X[T[:, 2]]
    twice = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    longest = np.max([((b - a) ** 2).sum(1), ((c - b) ** 2).sum(1), ((a - c) ** 2).sum(1)], axis=0)
    return twice <= FLAT_SINE * longest


def _lscm(X, T, k):
    """(n, 2) the least-squares conformal map of (X, T), two far-apart loop corners pinned at their 3D distance."""
    import igl

    P = X[:k]
    b = int(np.argmax(np.linalg.norm(P - P[0], axis=1)))
    if b == 0:
        return None
    d = float(np.linalg.norm(P[b] - P[0]))
    U = igl.lscm(X, T, np.array([0, b], np.int64), np.array([[0.0, 0.0], [d, 0.0]]))[0]
    return np.asarray(U, np.float64)


def _tutte(X, T, k):
    """(n, 2) Tutte's map of (X, T) (uniform weights): the loop on a circle, spaced by its edge lengths."""
    import scipy.sparse
    import scipy.sparse.linalg

    n = len(X)
    P = X[:k]
    L = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)
    a = 2.0 * np.pi * np.concatenate([[0.0], np.cumsum(L)[:-1]]) / L.sum()
    U = np.zeros((n, 2))
    U[:k] = np.stack([np.cos(a), np.sin(a)], axis=1)
    if n == k:
        return U
    E = T[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    A = scipy.sparse.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    A = ((A + A.T) > 0).astype(np.float64)
    deg = np.asarray(A.sum(axis=1)).ravel()
    Lap = (scipy.sparse.diags(deg) - A).tocsr()
    inner = np.arange(k, n)
    M = Lap[inner][:, inner].tocsc()
    rhs = -(Lap[inner][:, :k] @ U[:k])
    U[k:] = scipy.sparse.linalg.splu(M).solve(rhs)
    return U


def _map_back(U, X, T, Q, block: int = 256) -> np.ndarray:
    """(q, 3) each 2D point of Q at its barycentric place in the mapped triangle of (U, T) that holds
    it best (the one whose smallest barycentric coordinate is largest), on (X, T)."""
    out = np.zeros((len(Q), 3))
    a, b, c = U[T[:, 0]], U[T[:, 1]], U[T[:, 2]]  # (t, 2)
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    det = np.where(np.abs(det) > 0, det, np.inf)  # a triangle mapped to a segment holds no point
    for s in range(0, len(Q), block):
        d = Q[s:s + block, None, :] - a[None]  # (q, t, 2)
        l1 = (d[..., 0] * e2[:, 1] - d[..., 1] * e2[:, 0]) / det
        l2 = (e1[:, 0] * d[..., 1] - e1[:, 1] * d[..., 0]) / det
        lam = np.stack([1.0 - l1 - l2, l1, l2], axis=-1)  # (q, t, 3)
        best = np.argmax(lam.min(axis=-1), axis=1)
        w = np.clip(lam[np.arange(len(best)), best], 0.0, None)
        w /= w.sum(axis=1, keepdims=True)
        out[s:s + block] = np.einsum("qj,qjd->qd", w, X[T[best]])
    return out
