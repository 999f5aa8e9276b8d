"""An annulus strip between two hole loops, for loops whose own disks miss the w = 1/2 sheet.

Two loops whose centroids are mutual nearest neighbours (:func:`mutual_nearest`) get one strip
between them (:func:`annulus_triangulation`), kept by the hole fill when it reaches the sheet.
"""

from __future__ import annotations

import numpy as np


def mutual_nearest(loops, V) -> list[tuple[int, int]]:
    """Pairs of loops whose centroids are mutual nearest neighbours."""
    if len(loops) < 2:
        return []
    C = np.array([V[loop].mean(axis=0) for loop in loops])
    D = np.linalg.norm(C[:, None] - C[None], axis=2)
    np.fill_diagonal(D, np.inf)
    near = np.argmin(D, axis=1)
    return [(i, int(j)) for i, j in enumerate(near) if i < j and near[j] == i]


def annulus_triangulation(PA, PB) -> np.ndarray:
    """A strip of least area between two loops that bound one annulus-shaped hole.

    Parameters
    ----------
    PA : (a, 3) float64
    PB : (b, 3) float64
        The two loops in the direction the kept faces use them.

    Returns
    -------
    T : (a + b, 3) int64
        Local indices (A's corners 0..a-1, then B's a..a+b-1), each loop's edges used backwards.

    Notes
    -----
    The fill runs along A backwards and, as the other side of an annulus, along B forwards; each
    step adds a triangle on the next edge of one of them (the lofting DP of Fuchs, Kedem and
    Uselton 1977, with area as the cost), starting from the closest pair of corners.
    """
    a, b = len(PA), len(PB)
    ia = np.arange(a)[::-1]  # A backwards
    j0 = int(np.argmin(np.linalg.norm(PB - PA[ia[0]], axis=1)))
    ib = (j0 + np.arange(b)) % b  # B forwards from the corner closest to A's start
    QA, QB = PA[np.r_[ia, ia[0]]], PB[np.r_[ib, ib[0]]]

    # the area of each step, all at once: along A (i-1 -> i, at B's j) and along B (j-1 -> j, at A's i)
    along_a = 0.5 * np.linalg.norm(np.cross((QA[1:] - QA[:-1])[:, None], QB[None] - QA[:-1, None]), axis=2)
    along_b = 0.5 * np.linalg.norm(np.cross((QB[:-1] - QB[1:])[None], QA[:, None] - QB[None, 1:]), axis=2)
    cost = np.full((a + 1, b + 1), np.inf)
    step = np.zeros((a + 1, b + 1), np.int8)
    cost[0, 0] = 0.0
    for i in range(a + 1):
        for j in range(b + 1):
            if i and cost[i - 1, j] + along_a[i - 1, j] < cost[i, j]:
                cost[i, j] = cost[i - 1, j] + along_a[i - 1, j]
                step[i, j] = 1
            if j and cost[i, j - 1] + along_b[i, j - 1] < cost[i, j]:
                cost[i, j] = cost[i, j - 1] + along_b[i, j - 1]
                step[i, j] = 2
    la = np.r_[ia, ia[0]]
    lb = a + np.r_[ib, ib[0]]
    T = []
    i, j = a, b
    while i or j:
        if step[i, j] == 1:
            T.append((la[i - 1], la[i], lb[j]))
            i -= 1
        else:
            T.append((lb[j], lb[j - 1], la[i]))
            j -= 1
    return np.asarray(T[::-1], np.int64)
