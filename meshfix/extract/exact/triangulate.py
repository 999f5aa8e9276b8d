"""Minimum-area triangulation of a closed 3D polygon, by dynamic programming.

The classic O(k³) recurrence (Barequet and Sharir 1995; Liepa 2003 uses it with
a dihedral-angle weight): the best triangulation of the sub-polygon i..j is the
best over k of (i..k) + (k..j) + triangle (i, k, j). Chords that are already
edges of the mesh are forbidden, so that the fill adds no edge used by three
faces.
"""

from __future__ import annotations

import numpy as np

from meshfix.errors import MeshError
from meshfix.geometry import cross, face_normal, half_norm, half_norm_jit
from meshfix.jit import njit

MAX_LOOP = 4000
"""Longest loop triangulated (the table is k² floats)."""

FLAT_SINE = 1e-10
"""A triangle whose doubled area is at most this times the square of its longest edge (the sine of
its largest angle, near 180°, or of its smallest, near 0°, below about this) is flat. Float rounding
of the cross product is a few 1e-16 of that square, so every triangle of three exactly collinear
corners is flat; the DP uses no flat triangle where the loop has a triangulation without one."""


def min_area_triangulation(P, forbidden=None) -> np.ndarray:
    """Triangles over the loop P[0] → P[1] → ... → P[k-1] → P[0] with least total area.

    Parameters
    ----------
    P : (k, 3) float64
        The loop's corners, in order.
    forbidden : (k, k) bool, optional
        Chords (i, j) that must not be used (symmetric).

    Returns
    -------
    T : (k - 2, 3) int64
        Local corner indices; each triangle (i, j, l), i < j < l, runs the same way round as the loop.
        No triangle is flat (:data:`FLAT_SINE`: three collinear corners make a zero-area triangle,
        which the least-area recurrence would otherwise take for free) unless every triangulation has one.

    Raises
    ------
    MeshError
        When every triangulation needs a forbidden chord, or the loop is too long.

    Example
    -------
    >>> P = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    >>> min_area_triangulation(P).shape
    (2, 3)
    """
    P = np.ascontiguousarray(P, np.float64)
    k = len(P)
    if k < 3:
        raise MeshError(f"a loop of {k} vertices cannot be triangulated")
    if k > MAX_LOOP:
        raise MeshError(f"a loop of {k} vertices is longer than {MAX_LOOP}")
    if forbidden is None:
        forbidden = np.zeros((k, k), np.bool_)
    forbidden = np.ascontiguousarray(forbidden, np.bool_)
    dp = _dp if k > NUMPY_MAX_LOOP else _dp_numpy
    T, ok = dp(P, forbidden, FLAT_SINE)
    if not ok:  # every triangulation has a flat triangle (or a forbidden chord): allow flat ones
        T, ok = dp(P, forbidden, -1.0)
    if not ok:
        raise MeshError(f"a loop of {k} vertices has no triangulation without a repeated edge")
    return T


NUMPY_MAX_LOOP = 100
"""Loops up to this long are triangulated by :func:`_dp_numpy` (no compile on a first run; about
k³/6 numpy elements: 0.02 s at 40 corners, 0.56 s at 200 where the kernel takes 0.03 s), longer
ones by the compiled :func:`_dp` (a one-time compile of about 1.5 s)."""


def _dp_numpy(P, forbidden, sine):
    """:func:`_dp` with each gap's (i, m) table in numpy: the same costs in the same order, and
    the same choice (the first m of least cost), so the same triangles."""
    k = P.shape[0]
    cost = np.full((k, k), np.inf)
    arg = -np.ones((k, k), np.int64)
    cost[np.arange(k - 1), np.arange(1, k)] = 0.0
    for gap in range(2, k):
        i = np.arange(k - gap)[:, None]  # (r, 1)
        j = i + gap
        m = i + np.arange(1, gap)[None, :]  # (r, gap - 1)
        u, v = P[m] - P[i], P[j] - P[i]  # (r, gap - 1, 3)
        a = half_norm(*cross(*np.moveaxis(u, -1, 0), *np.moveaxis(v, -1, 0)))
        c = (cost[i, m] + cost[m, j]) + a
        if sine >= 0.0:
            longest = np.zeros(a.shape)
            for x, y in ((P[i], P[m]), (P[m], P[j]), (P[j], P[i])):
                d = x - y
                longest = np.maximum(longest, d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])
            c = np.where(2.0 * a <= sine * longest, np.inf, c)
        best = np.argmin(c, axis=1)  # the first least: the kernel keeps a tie's earlier m
        bc = c[np.arange(len(c)), best]
        ok = bc < np.inf
        ok &= ~forbidden[i[:, 0], j[:, 0]] | ((i[:, 0] == 0) & (j[:, 0] == k - 1))
        cost[i[ok, 0], j[ok, 0]] = bc[ok]
        arg[i[ok, 0], j[ok, 0]] = m[ok, best[ok]]
    T = np.zeros((k - 2, 3), np.int64)
    if not np.isfinite(cost[0, k - 1]):
        return T, False
    stack, t = [(0, k - 1)], 0
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        m = arg[i, j]
        T[t] = i, m, j
        t += 1
        stack += [(i, m), (m, j)]
    return T, True


@njit(cache=True)
def _area(P, i, j, k):  # pragma: no cover - compiled
    n0, n1, n2 = face_normal(P, i, j, k)
    return half_norm_jit(n0, n1, n2)


@njit(cache=True)
def _flat(P, i, j, k, area, sine):  # pragma: no cover - compiled
    longest = 0.0
    for a, b in ((i, j), (j, k), (k, i)):
        d0, d1, d2 = P[a, 0] - P[b, 0], P[a, 1] - P[b, 1], P[a, 2] - P[b, 2]
        longest = max(longest, d0 * d0 + d1 * d1 + d2 * d2)
    return 2.0 * area <= sine * longest


@njit(cache=True)
def _dp(P, forbidden, sine):  # pragma: no cover - compiled
    k = P.shape[0]
    cost = np.full((k, k), np.inf)
    arg = -np.ones((k, k), np.int64)
    for i in range(k - 1):
        cost[i, i + 1] = 0.0
    for gap in range(2, k):
        for i in range(k - gap):
            j = i + gap
            if forbidden[i, j] and not (i == 0 and j == k - 1):
                continue
            best = np.inf
            bm = -1
            for m in range(i + 1, j):
                c = cost[i, m] + cost[m, j]
                if c < best:
                    a = _area(P, i, m, j)
                    c += a
                    if c < best and not (sine >= 0.0 and _flat(P, i, m, j, a, sine)):
                        best = c
                        bm = m
            cost[i, j] = best
            arg[i, j] = bm
    T = np.zeros((k - 2, 3), np.int64)
    if not np.isfinite(cost[0, k - 1]):
        return T, False
    stack = np.zeros((k, 2), np.int64)
    top = 0
    stack[0, 0] = 0
    stack[0, 1] = k - 1
    top = 1
    t = 0
    while top > 0:
        top -= 1
        i, j = stack[top, 0], stack[top, 1]
        if j - i < 2:
            continue
        m = arg[i, j]
        T[t, 0] = i
        T[t, 1] = m
        T[t, 2] = j
        t += 1
        stack[top, 0] = i
        stack[top, 1] = m
        stack[top + 1, 0] = m
        stack[top + 1, 1] = j
        top += 2
    return T, True


AREA_EDGE_RATIO = 4.0 / 3.0
"""Planar fill triangles are at most as large as an equilateral one on this times the mean loop edge
(the split ratio of :mod:`~meshfix.extract.exact.refine`), unless the hole is large."""

CHORD_ROUNDS = 4
"""Meshings tried (:func:`planar_triangulation`), each with points added where the last used a
forbidden chord or had no interior point."""

PLANAR_MIN_ANGLE = 20.0
"""Smallest angle (degrees) Shewchuk's Triangle is asked for in a planar fill (``q``): its
refinement terminates for bounds up to about 33°, and the lift onto the sheet costs a few degrees."""


def planar_triangulation(P, forbidden=None):
    """A quality triangulation of the loop P projected on its best-fit plane, when that projection is simple.

    Shewchuk's Triangle (through libigl) meshes the projected polygon with no new point on its
    edges (``Y``) and no angle below :data:`PLANAR_MIN_ANGLE` except at the loop's own sharper
    corners (``q``); its interior points are as coarse as that allows, so the mesh is graded from
    the loop inwards. A mesh with no interior point (a small loop) gets one at the centroid of its
    largest triangle and is meshed again, so that the lift puts part of it on the sheet. The interior points
    are returned on the plane; the caller lifts them.

    Parameters
    ----------
    P : (k, 3) float64
        The loop's corners, in order.
    forbidden : (k, k) bool, optional
        Chords (i, j) that must not be used (mesh edges already): one that the mesh uses gets a
        point at its middle, and the polygon is meshed again.

    Returns
    -------
    X : (k + s, 3) float64 or None
        P, then s interior points on the plane; None when the projection is not a simple polygon
        (the loop folds over itself seen along the plane's normal), or no mesh without a forbidden
        chord was found in :data:`CHORD_ROUNDS` tries.
    T : (t, 3) int64 or None
        Triangles running the same way round as the loop.
    """
    P = np.ascontiguousarray(P, np.float64)
    mid = P.mean(axis=0)
    _, _, vt = np.linalg.svd(P - mid, full_matrices=False)
    scale = max(float(np.linalg.norm(P - mid, axis=1).max()), 1e-300)
    Q = (P - mid) @ vt[:2].T / scale  # (k, 2), of unit size: Triangle reads its area bound in fixed point
    V2, T = quality_triangulation(Q, forbidden)
    if V2 is None:
        return None, None
    return np.concatenate([P, mid + scale * V2[len(P):] @ vt[:2]]), T


def quality_triangulation(Q, forbidden=None, *, min_angle: float = PLANAR_MIN_ANGLE, extra=None):
    """Triangle's quality mesh of the simple 2D polygon Q, with no new point on its edges.

    Parameters
    ----------
    Q : (k, 2) float64
        The polygon's corners, in order, of about unit size (Triangle reads its area bound in fixed point).
    forbidden : (k, k) bool, optional
        Chords (i, j) that must not be used: one that the mesh uses gets a point at its middle, and the
        polygon is meshed again (up to :data:`CHORD_ROUNDS` times).
    min_angle : float
        Triangle's bound on the smallest angle (degrees), kept except at the polygon's sharper corners.
    extra : (e, 2) float64, optional
        Points inside the polygon that the mesh must have.

    Returns
    -------
    V2 : (k + s, 2) float64 or None
        Q, then the interior points; None when Q is not simple or no mesh without a forbidden chord was found.
    T : (t, 3) int64 or None
        Triangles running the same way round as the polygon.
    """
    import igl.triangle

    Q = np.ascontiguousarray(Q, np.float64)
    k = len(Q)
    if not _simple_polygon(Q):
        return None, None
    E = np.stack([np.arange(k), (np.arange(k) + 1) % k], axis=1)
    extra = np.zeros((0, 2)) if extra is None else np.asarray(extra, np.float64).reshape(-1, 2)
    # triangles as large as an equilateral one on the loop's mean edge, or as the hole's area over k
    # where that is larger (a large hole: then about 2k triangles in all, as a graded mesh needs)
    edge = float(np.linalg.norm(Q - np.roll(Q, -1, axis=0), axis=1).mean())
    max_area = max(0.25 * np.sqrt(3.0) * (AREA_EDGE_RATIO * edge) ** 2, abs(_signed_area(Q)) / k)
    for _ in range(CHORD_ROUNDS):
        V2, T, *_ = igl.triangle.triangulate(np.concatenate([Q, extra]), E,
                                             flags=f"pq{min_angle:g}a{max_area:.12f}YQ")
        V2, T = np.asarray(V2, np.float64), np.asarray(T, np.int64)
        if len(T) == 0 or len(V2) < k or np.abs(V2[:k] - Q).max() > 0:
            return None, None  # Triangle merged or moved a loop corner
        # a chord that is already a mesh edge gets a point at its middle; a mesh with no interior point
        # (not on the sheet anywhere but at the loop) one at the centroid of its largest triangle (points in
        # every all-loop triangle would make slivers of the ears); then it is meshed again
        add = []
        if forbidden is not None:
            a, b = T.ravel(), np.roll(T, -1, axis=1).ravel()
            chord = (a < k) & (b < k) & (np.abs(a - b) != 1) & (np.abs(a - b) != k - 1)
            bad = chord.copy()
            bad[chord] = forbidden[a[chord], b[chord]]
            if bad.any():
                pairs = np.unique(np.sort(np.stack([a[bad], b[bad]], axis=1), axis=1), axis=0)
                add.append(0.5 * (Q[pairs[:, 0]] + Q[pairs[:, 1]]))
        if len(V2) == k:
            d = V2[T]
            u, v = d[:, 1] - d[:, 0], d[:, 2] - d[:, 0]
            add.append(d[np.argmax(np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]))].mean(axis=0)[None])
        if not add:
            break
        extra = np.concatenate([V2[k:], *add])
    else:
        return None, None
    ccw = _signed_area(Q) > 0
    d = V2[T]
    u, v = d[:, 1] - d[:, 0], d[:, 2] - d[:, 0]
    area = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    return V2, np.where(((area > 0) == ccw)[:, None], T, T[:, ::-1])


def _signed_area(Q) -> float:
    return 0.5 * float((Q[:, 0] * np.roll(Q[:, 1], -1) - np.roll(Q[:, 0], -1) * Q[:, 1]).sum())


def _simple_polygon(Q, block: int = 512) -> bool:
    """Whether the closed 2D polygon Q has no two non-adjacent edges that touch or cross (O(k²))."""
    k = len(Q)
    A, B = Q, np.roll(Q, -1, axis=0)
    if k < 3 or abs(_signed_area(Q)) <= 0:
        return False
    idx = np.arange(k)

    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    for s in range(0, k, block):
        i = idx[s:s + block, None]
        a, b = A[s:s + block, None], B[s:s + block, None]
        c, d = A[None], B[None]
        o1, o2 = orient(a, b, c), orient(a, b, d)
        o3, o4 = orient(c, d, a), orient(c, d, b)
        hit = (o1 * o2 <= 0) & (o3 * o4 <= 0)
        # two edges on one line (a straight side split into three or more) touch only where their
        # extents overlap on it
        line = (o1 == 0) & (o2 == 0)
        if line.any():
            lo_ab, hi_ab = np.minimum(a, b), np.maximum(a, b)
            lo_cd, hi_cd = np.minimum(c, d), np.maximum(c, d)
            overlap = ((lo_ab <= hi_cd) & (lo_cd <= hi_ab)).all(axis=-1)
            hit &= ~line | overlap
        adjacent = (i == idx[None]) | ((i + 1) % k == idx[None]) | ((idx[None] + 1) % k == i)
        if (hit & ~adjacent).any():
            return False
    return True
