"""Minimum-area triangulation of a closed 3D polygon, by dynamic programming.

The classic O(k³) recurrence (Barequet and Sharir 1995; Liepa 2003 uses it with
a dihedral-angle weight): the best triangulation of the sub-polygon i..j is the
best over k of (i..k) + (k..j) + triangle (i, k, j). Chords that are already
edges of the mesh are forbidden, so that the fill adds no edge used by three
faces.
"""

from __future__ import annotations

import numba
import numpy as np

from meshfix.errors import MeshError

MAX_LOOP = 4000
"""Longest loop triangulated (the table is k² floats)."""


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
    T, ok = _dp(P, np.ascontiguousarray(forbidden, np.bool_))
    if not ok:
        raise MeshError(f"a loop of {k} vertices has no triangulation without a repeated edge")
    return T


@numba.njit(cache=True)
def _area(P, i, j, k):  # pragma: no cover - compiled
    u0, u1, u2 = P[j, 0] - P[i, 0], P[j, 1] - P[i, 1], P[j, 2] - P[i, 2]
    v0, v1, v2 = P[k, 0] - P[i, 0], P[k, 1] - P[i, 1], P[k, 2] - P[i, 2]
    n0 = u1 * v2 - u2 * v1
    n1 = u2 * v0 - u0 * v2
    n2 = u0 * v1 - u1 * v0
    return 0.5 * np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)


@numba.njit(cache=True)
def _dp(P, forbidden):  # pragma: no cover - compiled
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
                    c += _area(P, i, m, j)
                    if c < best:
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
