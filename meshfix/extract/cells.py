"""The corners of the sparse active cells, and which active cells surround a grid edge.

The sparse extraction (:mod:`meshfix.extract.sparse`) works on a sorted list of
active cells. It needs (1) their distinct corners, sorted, with each cell's 8
corners as rows into that list (the GI of ``igl.marching_cubes``), and (2) for
a grid edge, an adjacent active cell (whose face list holds every face the edge
crosses) and whether all its adjacent cells are uncleared of fills.

Both come from compiled linear passes, not from sorting 8× the cells and binary
searches: for a fixed corner offset, the map cell → corner is increasing (both
are numbered x fastest), so the 8 columns of corners are sorted and one 8-way
merge numbers them; the cells around an edge are read back from the table
``corner_cells[corner, q]`` = the active cell whose corner q is ``corner``.
"""

from __future__ import annotations

import numpy as np

from meshfix.extract.grid import CELL_CORNERS, Grid
from meshfix.jit import njit

# For an edge along axis d starting at a corner, the corner slot q that corner
# takes in each of the 4 cells around the edge, in the order (du, dv) = (0, 0),
# (0, 1), (1, 0), (1, 1), stepping back by du along u = d + 1 and dv along
# v = d + 2 (mod 3); the preference order of the first adjacent active cell.
EDGE_SLOTS = np.array([[0, 4, 3, 7], [0, 1, 4, 5], [0, 3, 1, 2]], dtype=np.int64)


def active_corners(grid: Grid, active) -> tuple[np.ndarray, np.ndarray]:
    """The distinct corners of sorted cells, and each cell's corners as rows of them.

    Parameters
    ----------
    grid : Grid
    active : (a,) int64
        Sorted, distinct linear cell indices.

    Returns
    -------
    corners : (c,) int64
        Sorted linear corner indices.
    GI : (a, 8) int64
        ``corners[GI[r, q]]`` is corner q (igl.marching_cubes order) of cell ``active[r]``.

    Example
    -------
    >>> from meshfix.extract.grid import make_grid
    >>> g = make_grid(np.array([[0.0, 0, 0], [1, 1, 1]]), 4)
    >>> corners, GI = active_corners(g, np.array([0, 1]))
    >>> len(corners), GI.shape
    (12, (2, 8))
    """
    active = np.ascontiguousarray(active, dtype=np.int64)
    if len(active) == 0:
        return np.zeros(0, np.int64), np.zeros((0, 8), np.int64)
    base = grid.corner_index(grid.cell_ijk(active))  # (a,) corner 0 of each cell, increasing
    cx, cy, _ = (int(s) for s in grid.corner_shape)
    delta = CELL_CORNERS[:, 0] + cx * (CELL_CORNERS[:, 1] + cy * CELL_CORNERS[:, 2])  # (8,)
    return _merge_corners(base, delta.astype(np.int64))


@njit(cache=True)
def _merge_corners(base, delta):  # pragma: no cover - compiled
    a = base.shape[0]
    GI = np.empty((a, 8), np.int64)
    corners = np.empty(8 * a, np.int64)
    head = np.zeros(8, np.int64)
    nc = 0
    last = -1
    for _ in range(8 * a):
        best = -1
        bv = np.iinfo(np.int64).max
        for q in range(8):
            if head[q] < a:
                v = base[head[q]] + delta[q]
                if v < bv:
                    bv = v
                    best = q
        if bv != last:
            corners[nc] = bv
            nc += 1
            last = bv
        GI[head[best], best] = nc - 1
        head[best] += 1
    return corners[:nc].copy(), GI


def corner_cells(GI, n_corners: int) -> np.ndarray:
    """(c, 8) int32 or int64 table: the row of the active cell whose corner q is each corner, or −1."""
    dtype = np.int32 if len(GI) < 2**31 - 1 else np.int64
    table = np.full((n_corners, 8), -1, dtype)
    rows = np.arange(len(GI), dtype=dtype)
    for q in range(8):
        table[GI[:, q], q] = rows
    return table


def edge_cells(grid: Grid, corners, table, is_fill, start, axis) -> tuple[np.ndarray, np.ndarray]:
    """For each grid edge (start corner row, axis): an adjacent active cell, and whether every
    adjacent cell is uncleared by the fill certificate.

    Parameters
    ----------
    grid : Grid
    corners : (c,) int64
        Sorted active corners (linear indices).
    table : (c, 8) int
        :func:`corner_cells`.
    is_fill : (a,) bool
        Active cells the fill certificate did not clear.
    start : (k,) int64
        Row in ``corners`` of each edge's lower end.
    axis : (k,) int64

    Returns
    -------
    rank : (k,) int64
        Row of the first adjacent active cell (in :data:`EDGE_SLOTS` order), or −1.
    all_fill : (k,) bool
        Every adjacent cell inside the grid is active and uncleared of fills (cells
        outside the grid hold no fill; an inactive or face-only cell is cleared).
    """
    start = np.ascontiguousarray(start, dtype=np.int64)
    axis = np.ascontiguousarray(axis, dtype=np.int64)
    return _edge_cells(corners, table, is_fill, start, axis, np.asarray(grid.shape, np.int64),
                       int(grid.corner_shape[0]), int(grid.corner_shape[1]), EDGE_SLOTS, CELL_CORNERS)


@njit(cache=True)
def _edge_cells(corners, table, is_fill, start, axis, shape, cx, cy, slots, offsets):  # pragma: no cover
    k = start.shape[0]
    rank = -np.ones(k, np.int64)
    all_fill = np.ones(k, np.bool_)
    for e in range(k):
        p = start[e]
        c = corners[p]
        ijk0 = c % cx
        ijk1 = (c // cx) % cy
        ijk2 = c // (cx * cy)
        for s in range(4):
            q = slots[axis[e], s]
            r = table[p, q]
            if r >= 0:
                if rank[e] < 0:
                    rank[e] = r
                if not is_fill[r]:
                    all_fill[e] = False
            else:
                i = ijk0 - offsets[q, 0]
                j = ijk1 - offsets[q, 1]
                kk = ijk2 - offsets[q, 2]
                inside = 0 <= i < shape[0] and 0 <= j < shape[1] and 0 <= kk < shape[2]
                if inside:
                    all_fill[e] = False
    return rank, all_fill
