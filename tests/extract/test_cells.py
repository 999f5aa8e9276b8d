"""Active corners and edge → cell lookups against sorting and binary search (the reference)."""

from __future__ import annotations

import numba
import numpy as np

from meshfix.extract.cells import active_corners, corner_cells, edge_cells
from meshfix.extract.grid import make_grid
from meshfix.extract.threads import threads_for


def _grid_and_cells(rng, fraction):
    g = make_grid(np.array([[0.0, 0, 0], [1.0, 0.7, 0.4]]), 9)
    active = np.flatnonzero(rng.random(g.n_cells) < fraction)  # sorted, includes border cells
    return g, active


def _edge_cells_reference(grid, corner, axis, active, is_fill):
    """The four neighbours of each edge by coordinates and searchsorted (the old method)."""
    ijk = grid.corner_ijk(corner)
    k = len(ijk)
    u, v = (axis + 1) % 3, (axis + 2) % 3
    rank = -np.ones(k, np.int64)
    all_fill = np.ones(k, bool)
    rows = np.arange(k)
    for du in (0, 1):
        for dv in (0, 1):
            c = ijk.copy()
            c[rows, u] -= du
            c[rows, v] -= dv
            inside = ((c >= 0) & (c < grid.shape)).all(axis=1)
            lin = grid.cell_index(np.where(inside[:, None], c, 0))
            pos = np.minimum(np.searchsorted(active, lin), len(active) - 1)
            hit = inside & (active[pos] == lin)
            take = hit & (rank < 0)
            rank[take] = pos[take]
            all_fill &= ~inside | (hit & is_fill[pos])
    return rank, all_fill


def test_active_corners_match_unique(rng):
    """The 8-way merge gives the sorted distinct corners and GI with corners[GI] equal to
    every cell's corners in igl.marching_cubes order."""
    for fraction in (0.02, 0.3, 1.0):
        g, active = _grid_and_cells(rng, fraction)
        corners, GI = active_corners(g, active)
        raw = g.cell_corners(active)  # (a, 8)
        assert np.array_equal(corners, np.unique(raw))
        assert np.array_equal(corners[GI], raw)


def test_edge_cells_match_reference(rng):
    """For every edge of the active cells along each axis: the same first adjacent active cell
    and the same all-fill flag as the coordinate search, with cells on the grid border."""
    for fraction in (0.05, 0.5, 1.0):
        g, active = _grid_and_cells(rng, fraction)
        is_fill = rng.random(len(active)) < 0.6
        corners, GI = active_corners(g, active)
        table = corner_cells(GI, len(corners))
        cx, cy, _ = g.corner_shape
        for axis in range(3):
            step = (1, cx, cx * cy)[axis]
            ijk = g.corner_ijk(corners)
            has_next = ijk[:, axis] < g.corner_shape[axis] - 1
            start = np.flatnonzero(has_next & np.isin(corners + step, corners))
            ax = np.full(len(start), axis, np.int64)
            rank, all_fill = edge_cells(g, corners, table, is_fill, start, ax)
            ref_rank, ref_fill = _edge_cells_reference(g, corners[start], ax, active, is_fill)
            assert np.array_equal(rank, ref_rank) and np.array_equal(all_fill, ref_fill)
            assert (rank >= 0).mean() > 0.5


def test_threads_for_restores_count():
    """Small work runs on one thread; the previous count is back afterwards, large work keeps it."""
    before = numba.get_num_threads()
    with threads_for(10):
        assert numba.get_num_threads() == 1
    assert numba.get_num_threads() == before
    with threads_for(10**9):
        assert numba.get_num_threads() == before
