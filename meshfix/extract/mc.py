"""The dense baseline: libigl's fast winding number on every grid corner, then marching cubes.

This is what everyone compares against (DESIGN.md §4): O(N³) queries, and since
w is a step function at the faces, linear interpolation puts vertices near the
edge midpoints, an error of up to h/2.
"""

from __future__ import annotations

import numpy as np

from meshfix.extract.grid import Grid, LevelSetEscapes
from meshfix.winding import winding_number

DENSE_MAX_BYTES = 3 * 2**30
"""The dense baseline refuses grids whose arrays would need more memory than this."""

CHUNK = 2_000_000
"""Corners per libigl call: large enough that its per-call tree build is amortized."""

ISO = 0.5


def dense_bytes(grid: Grid) -> int:
    """Estimated peak memory of the dense baseline on ``grid`` (positions + values)."""
    return grid.n_corners * (3 * 8 + 8 + 8)


def dense_winding(V, F, grid: Grid, *, progress=None) -> tuple[np.ndarray, np.ndarray]:
    """Winding number at every corner of ``grid``.

    Returns
    -------
    GV : (c, 3) float64
        Corner positions, x fastest.
    S : (c,) float64
        w at each corner.
    """
    from meshfix.errors import MeshError

    need = dense_bytes(grid)
    if need > DENSE_MAX_BYTES:
        raise MeshError(
            f"dense marching cubes at resolution {grid.resolution} needs about "
            f"{need / 2**30:.1f} GiB (limit {DENSE_MAX_BYTES / 2**30:.0f} GiB); "
            "use method='harnack' or a lower resolution"
        )
    cx, cy, cz = (int(s) for s in grid.corner_shape)
    k, j, i = np.meshgrid(np.arange(cz), np.arange(cy), np.arange(cx), indexing="ij")
    GV = grid.origin + grid.h * np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1).astype(np.float64)
    del i, j, k
    S = np.empty(len(GV))
    for s in range(0, len(GV), CHUNK):
        S[s : s + CHUNK] = winding_number(V, F, GV[s : s + CHUNK], method="fast")
        if progress is not None:
            progress("winding (dense)", min(s + CHUNK, len(GV)), len(GV))
    return GV, S


def marching_cubes_dense(V, F, grid: Grid, *, progress=None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Dense marching cubes of ``w = 1/2`` on ``grid``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Consistently, outwardly oriented (see :func:`meshfix.winding.orient.orient`).
    grid : Grid

    Returns
    -------
    VO : (p, 3) float64
    FO : (q, 3) int64
        Outward oriented (libigl emits the other orientation for w = 1 inside; it is reversed).
    stats : dict
        ``{"queries": number of winding-number queries, "cells": cells visited}``.

    Example
    -------
    >>> from meshfix import synthetic
    >>> from meshfix.extract.grid import make_grid
    >>> V, F = synthetic.icosphere(2)
    >>> VO, FO, _ = marching_cubes_dense(V, F, make_grid(V, 16))
    >>> len(FO) > 0
    True
    """
    import igl

    GV, S = dense_winding(V, F, grid, progress=progress)
    cx, cy, cz = (int(s) for s in grid.corner_shape)
    inside = np.asarray(S).reshape(cz, cy, cx) > ISO  # x fastest
    escaped = sum(int(a.sum()) for a in (inside[0], inside[-1], inside[:, 0], inside[:, -1],
                                          inside[:, :, 0], inside[:, :, -1]))  # edges counted more than once
    if escaped:  # marching cubes would leave the surface open at the grid's faces
        raise LevelSetEscapes(escaped, int(np.floor((V.min(axis=0) - grid.origin).min() / grid.h)))
    if progress is not None:
        progress("marching cubes", 0, 1)
    VO, FO, _ = igl.marching_cubes(S, GV, cx, cy, cz, ISO)
    if progress is not None:
        progress("marching cubes", 1, 1)
    FO = np.ascontiguousarray(np.asarray(FO, dtype=np.int64)[:, ::-1])
    return np.asarray(VO, dtype=np.float64), FO, {"queries": len(GV), "cells": grid.n_cells}
