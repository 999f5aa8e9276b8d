"""T-junctions: a vertex lying on another face's edge, which the indices do not know.

A CAD export that tiles one side of an edge with two faces and the other side with one
(t10k_59849_truchet: 28 faces, 16 such edges) is closed as a surface, but by index
every edge along the junction is a boundary edge: the faces fall into separate open
patches, which are oriented one by one as open sheets, and the winding number sees
holes that are not there. :func:`split_t_junctions` splits each face at the vertices
that lie on its boundary edges, so the edges pair up by index. No vertex is added or
moved: the split points are the junction vertices themselves.
"""

from __future__ import annotations

import numpy as np

ON_EDGE = 1e-9
"""A vertex is on an edge when its distance to the edge's segment is at most this fraction of
the edge's length, strictly between its ends (by the same fraction)."""

MAX_PASSES = 8
"""Splits per face edge happen one per pass; at most this many passes."""


def split_t_junctions(V, F, *, tol: float = ON_EDGE) -> tuple[np.ndarray, int, np.ndarray]:
    """Split faces at vertices that lie on their boundary edges.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Welded (coincident positions share an index).
    tol : float
        See :data:`ON_EDGE`.

    Returns
    -------
    F : (m', 3) int64
        The faces, each face with a junction vertex on one of its boundary edges replaced by
        the fan of faces from its opposite corner; faces without one keep their place and order.
    splits : int
        Junction vertices inserted.
    parent : (m',) int64
        The face of the input F that each face is part of.

    Example
    -------
    >>> V = np.array([[0, 0, 0], [2, 0, 0], [1, 1, 0], [1, 0, 0], [1, -1, 0]], float)
    >>> F = np.array([[0, 1, 2], [0, 4, 3], [3, 4, 1]])  # edge 0-1 above, 0-3-1 below
    >>> G, n, parent = split_t_junctions(V, F)
    >>> n, G.tolist(), parent.tolist()
    (1, [[0, 3, 2], [3, 1, 2], [0, 4, 3], [3, 4, 1]], [0, 0, 1, 2])
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    parent = np.arange(len(F), dtype=np.int64)
    total = 0
    for _ in range(MAX_PASSES):
        F, n, rows = _split_pass(V, F, tol)
        parent = parent[rows]
        total += n
        if n == 0:
            break
    return F, total, parent


def _split_pass(V, F, tol):
    """One pass: each face splits at most one edge, at the junction vertex nearest its middle.

    Returns the faces, the splits, and (m',) the row of F each face is part of."""
    m = len(F)
    sides = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2): side j of face f is row 3f + j
    lo, hi = sides.min(axis=1), sides.max(axis=1)
    key = lo * max(len(V), 1) + hi
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    lone = np.flatnonzero(cnt[inv.ravel()] == 1)  # boundary sides
    lone = lone[sides[lone, 0] != sides[lone, 1]]
    if len(lone) == 0:
        return F, 0, np.arange(m, dtype=np.int64)
    ends = np.unique(sides[lone])  # junction vertices are ends of boundary edges
    a, b = V[sides[lone, 0]], V[sides[lone, 1]]
    length = np.linalg.norm(b - a, axis=1)
    near = _in_balls(V[ends], 0.5 * (a + b), 0.5 * length * (1 + tol))
    counts = np.fromiter((len(h) for h in near), np.int64, count=len(near))
    many = np.flatnonzero(counts > 2)  # its own two ends are always in the ball
    best_v = -np.ones(len(lone), np.int64)
    if len(many):
        e = np.repeat(many, counts[many])  # (q,) candidate (edge, vertex) pairs
        p = ends[np.concatenate([near[i] for i in many])]
        other = (p != sides[lone[e], 0]) & (p != sides[lone[e], 1])
        e, p = e[other], p[other]
        d = b[e] - a[e]
        t = np.einsum("ij,ij->i", V[p] - a[e], d) / length[e] ** 2
        off = np.linalg.norm(V[p] - (a[e] + t[:, None] * d), axis=1)
        ok = (off <= tol * length[e]) & (t > tol) & (t < 1 - tol)
        e, p, t = e[ok], p[ok], t[ok]
        order = np.lexsort((np.abs(t - 0.5), e))  # per edge, the vertex nearest its middle first
        e, p = e[order], p[order]
        head = np.concatenate([[True], e[1:] != e[:-1]]) if len(e) else np.zeros(0, bool)
        best_v[e[head]] = p[head]
    hit = np.flatnonzero(best_v >= 0)
    if len(hit) == 0:
        return F, 0, np.arange(m, dtype=np.int64)
    face, side = lone[hit] // 3, lone[hit] % 3
    # one split per face per pass: the first of its sides that has one
    first = np.unique(face, return_index=True)[1]
    face, side, v = face[first], side[first], best_v[hit][first]
    x, y = F[face, side], F[face, (side + 1) % 3]
    z = F[face, (side + 2) % 3]
    keep = np.ones(m, bool)
    keep[face] = False
    new = np.concatenate([np.stack([x, v, z], 1), np.stack([v, y, z], 1)])
    # the split faces go where they were, so the order of the rest is kept
    slot = np.concatenate([face, face]).astype(np.float64) + np.repeat([0.25, 0.5], len(face))
    allF = np.concatenate([F[keep], new])
    rows = np.concatenate([np.flatnonzero(keep), face, face])
    pos = np.concatenate([np.flatnonzero(keep).astype(np.float64), slot])
    order = np.argsort(pos, kind="stable")
    return allF[order], len(face), rows[order]


BRUTE_FORCE_PAIRS = 1_000_000
"""Up to this many (point, ball) pairs :func:`_in_balls` tests them all in numpy."""


def _in_balls(P, centres, radii) -> list:
    """For each closed ball, the sorted indices of the points P (k, 3) inside it.

    What ``cKDTree(P).query_ball_point(centres, radii)`` returns (sorted, for many balls); small
    inputs test every pair in numpy instead, which spares a repair the import of scipy.spatial
    (0.1-0.3 s of a warm run)."""
    if len(P) * len(centres) > BRUTE_FORCE_PAIRS:
        from scipy.spatial import cKDTree

        return cKDTree(P).query_ball_point(centres, radii)
    d = centres[:, None, :] - P[None, :, :]  # (b, k, 3)
    inside = (d * d).sum(axis=2) <= (radii * radii)[:, None]
    return [np.flatnonzero(row) for row in inside]

