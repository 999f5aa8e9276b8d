"""Face jumps of w along the grid's x-lines: each face against the lines its shadow covers, once.

The scanline labels (:mod:`meshfix.extract.corner_labels`) need, for every x-edge
between two consecutive active corners, the net jump of w across it (the sum of
the ±1 orientation signs of the faces it crosses) and whether it touches a face's
edge or vertex. Testing every edge against every face of an adjacent cell costs
edges × faces per cell, which grows with the input's faces at a fixed grid. Here
each face instead visits the x-lines whose (y, z) point lies in the face's
bounding box (for faces smaller than a cell, usually none), computes its
crossing x with each once, and adds its sign to the edge holding x: the cost is
O(faces + crossings), whatever the faces per cell.

Every float64 operation is the one :func:`meshfix.extract.level_crossings.edge_hits`
performs for an edge on that line, in the same order, so each edge gets the same
crossings, the same parameters t ∈ [0, 1] and the same touches (an orientation
test of exactly 0, or t exactly 0 or 1) as there. A crossing that lands on no
walked edge (impossible while every face crossing an edge is listed in the cells
around it, as the inflated triangle–box test ensures) is still counted, on the
stretch that holds it, and marks it as touched, so that those corners fall back
to the exact winding number instead of being silently miscounted.
"""

from __future__ import annotations

import numpy as np

from meshfix.extract.grid import Grid
from meshfix.extract.threads import threads_for
from meshfix.jit import njit, prange

PARALLEL_WORK_PER_FACE = 4
"""Work units (of :data:`meshfix.extract.threads.PARALLEL_MIN_WORK`) per face in the parallel pass
that picks the faces whose shadow holds a line; below 250k faces it runs on one thread."""


def line_jumps(V, F, grid: Grid, corners, walked) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Net face jumps and touches of the x-edges between consecutive active corners.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Zero-area faces (an exactly zero cross product) are skipped, as
        :func:`meshfix.extract.active.face_cells` skips them. The corners are read through F:
        no (m, 3, 3) copy (320 MB and 0.2 s at 4.4M faces).
    grid : Grid
    corners : (c,) int64
        Sorted linear indices of the active corners.
    walked : (c,) bool
        ``walked[p]``: the +x edge from corner row p to row p + 1 is walked (both ends active
        and an active cell beside it).

    Returns
    -------
    dK : (c,) int64
        ``dK[p + 1]``: net jump of w over the faces crossing the edge from row p to p + 1.
    bad : (c,) bool
        ``bad[p + 1]``: that edge touches a mesh edge or vertex, crosses a face at a corner, or
        holds a crossing no walked edge took.
    broken : (c,) bool
        Corners of lines with a crossing before their first or after their last active corner
        (their walks cannot start from outside).
    stats : dict
        ``face_line_crossings`` and ``stray_crossings``.

    Example
    -------
    >>> from meshfix.extract.grid import make_grid
    >>> V = np.array([[0.0, -1, -1], [0, 1, -1], [0, 0, 1.5]])
    >>> g = make_grid(V, 4)
    >>> cx = int(g.corner_shape[0])
    >>> row = cx * (4 + int(g.corner_shape[1]) * 4)  # the x-line at (j, k) = (4, 4)
    >>> corners = row + np.arange(cx, dtype=np.int64)
    >>> dK, bad, broken, st = line_jumps(V, np.array([[0, 1, 2]]), g, corners, np.arange(cx) < cx - 1)
    >>> int(dK.sum()), int(np.flatnonzero(dK)[0]), int(bad.sum())  # leaves the inside at x = 0
    (-1, 3, 0)
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    corners = np.ascontiguousarray(corners, dtype=np.int64)
    walked = np.ascontiguousarray(walked, dtype=np.bool_)
    cs = np.asarray(grid.corner_shape, dtype=np.int64)
    origin = np.asarray(grid.origin, dtype=np.float64)
    with threads_for(len(F) * PARALLEL_WORK_PER_FACE):
        meets = _meets_a_line(V, F, origin, float(grid.h), int(cs[1]), int(cs[2]))
    faces = np.flatnonzero(meets)
    dK, bad, broken, n_hits, n_stray = _line_jumps(V, F, faces, origin, float(grid.h), int(cs[0]), int(cs[1]),
                                                    int(cs[2]), corners, walked)
    return dK, bad, broken, {"face_line_crossings": int(n_hits), "stray_crossings": int(n_stray)}


@njit(cache=True)
def _index_range(lo, hi, o, h, n):  # pragma: no cover - compiled
    """First and last i in [0, n) with lo ≤ o + h·i ≤ hi (the corner coordinates as
    :func:`meshfix.extract.grid._corner_points` rounds them); empty when first > last."""
    i0 = max(int(np.floor((lo - o) / h)) - 1, 0)
    while i0 < n and o + h * float(i0) < lo:
        i0 += 1
    i1 = min(int(np.floor((hi - o) / h)) + 1, n - 1)
    while i1 >= 0 and o + h * float(i1) > hi:
        i1 -= 1
    return i0, i1


@njit(cache=True)
def _lower_bound(a, key):  # pragma: no cover - compiled
    """The first index of sorted ``a`` whose value is ≥ key (``np.searchsorted``, which would add
    seconds to the kernel's first-run compile)."""
    lo, hi = 0, a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(parallel=True, cache=True)
def _meets_a_line(V, F, origin, h, cy, cz):  # pragma: no cover - compiled
    """(m,) bool: the face has nonzero area and its (y, z) bounding box holds an x-line's point."""
    m = F.shape[0]
    out = np.zeros(m, np.bool_)
    for f in prange(m):
        a, b, c = F[f, 0], F[f, 1], F[f, 2]
        u0 = V[b, 0] - V[a, 0]
        u1 = V[b, 1] - V[a, 1]
        u2 = V[b, 2] - V[a, 2]
        v0 = V[c, 0] - V[a, 0]
        v1 = V[c, 1] - V[a, 1]
        v2 = V[c, 2] - V[a, 2]
        if u1 * v2 - u2 * v1 == 0.0 and u2 * v0 - u0 * v2 == 0.0 and u0 * v1 - u1 * v0 == 0.0:
            continue
        j0, j1 = _index_range(min(V[a, 1], min(V[b, 1], V[c, 1])), max(V[a, 1], max(V[b, 1], V[c, 1])),
                              origin[1], h, cy)
        if j0 > j1:
            continue
        k0, k1 = _index_range(min(V[a, 2], min(V[b, 2], V[c, 2])), max(V[a, 2], max(V[b, 2], V[c, 2])),
                              origin[2], h, cz)
        out[f] = k0 <= k1
    return out


@njit(cache=True)
def _line_jumps(V, F, faces, origin, h, cx, cy, cz, corners, walked):  # pragma: no cover - compiled
    c = corners.shape[0]
    dK = np.zeros(c, np.int64)
    bad = np.zeros(c, np.bool_)
    broken = np.zeros(c, np.bool_)
    n_hits = 0
    n_stray = 0
    ox = origin[0]
    for f in faces:
        # axis d = x, u = y, w = z: the names of crossings._edge_hits for an x-edge
        ia, ib, ic = F[f, 0], F[f, 1], F[f, 2]
        au, av, ad = V[ia, 1], V[ia, 2], V[ia, 0]
        bu, bv, bd = V[ib, 1], V[ib, 2], V[ib, 0]
        cu, cv, cd = V[ic, 1], V[ic, 2], V[ic, 0]
        j0, j1 = _index_range(min(au, min(bu, cu)), max(au, max(bu, cu)), origin[1], h, cy)
        if j0 > j1:
            continue
        k0, k1 = _index_range(min(av, min(bv, cv)), max(av, max(bv, cv)), origin[2], h, cz)
        for k in range(k0, k1 + 1):
            qv = origin[2] + h * float(k)
            for j in range(j0, j1 + 1):
                qu = origin[1] + h * float(j)
                s0 = (bu - qu) * (cv - qv) - (bv - qv) * (cu - qu)
                s1 = (cu - qu) * (av - qv) - (cv - qv) * (au - qu)
                s2 = (au - qu) * (bv - qv) - (av - qv) * (bu - qu)
                tot = s0 + s1 + s2
                if tot == 0.0:
                    continue  # parallel to the line
                if (s0 < 0.0 or s1 < 0.0 or s2 < 0.0) and (s0 > 0.0 or s1 > 0.0 or s2 > 0.0):
                    continue
                x = (s0 * ad + s1 * bd + s2 * cd) / tot
                touch = s0 == 0.0 or s1 == 0.0 or s2 == 0.0
                sgn = -1 if tot > 0.0 else 1  # along +x through a face facing +x leaves the inside
                n_hits += 1
                line = j + cy * k
                i = min(max(int(np.floor((x - ox) / h)), 0), cx - 2)
                taken = False
                # the edges whose t = (x − x_i)/h lands in [0, 1], tested as edge_hits tests them
                for e in range(max(i - 1, 0), min(i + 2, cx - 1)):
                    t = (x - (ox + h * float(e))) / h
                    if t < 0.0 or t > 1.0:
                        continue
                    key = line * cx + e
                    p = _lower_bound(corners, key)
                    if p < c and corners[p] == key and walked[p]:
                        dK[p + 1] += sgn
                        if touch or t == 0.0 or t == 1.0:
                            bad[p + 1] = True
                        taken = True
                if taken:
                    continue
                n_stray += 1
                # the stretch between the active corners around x
                p = _lower_bound(corners, line * cx + i + 1) - 1
                if p >= 0 and p + 1 < c and corners[p] // cx == line and corners[p + 1] // cx == line:
                    dK[p + 1] += sgn
                    bad[p + 1] = True
                    bad[p] = True
                else:
                    lo = _lower_bound(corners, line * cx)
                    hi = _lower_bound(corners, (line + 1) * cx)
                    broken[lo:hi] = True
    return dK, bad, broken, n_hits, n_stray
