"""Corner labels by scanline counting along grid lines, exact where libigl's fast sum is not.

For K = floor(w − 1/2) (so w > 1/2 ⟺ K ≥ 0), walk each x-line of active
corners from outside the bounding box, where K = −1 (DESIGN.md §4, "labels
without libigl"):

- across a grid edge no certificate clears of fills, w changes by its face
  jumps plus the change of the lift L of Ω mod 4π, so
  ``ΔK = Σ s + floor(φ_a + ΔL/4π)`` with ``φ_a = (Ω_a/4π − 1/2) mod 1``;
- across any other edge, ΔK is the sum of its face jumps s = ±1;
- across inactive stretches K is constant (no faces, no fills).

At the fill corners the real value is ``w = K + 1/2 + φ``. Crossings are
exact float64 tests (:func:`meshfix.extract.crossings.edge_hits`). A line whose
walk touches a mesh edge or vertex, or cannot be lifted, is walked from both
ends; the corners between its bad edges, and every corner of a line that does
not return to K = −1, are labelled by ``igl.winding_number`` (exact) instead.

libigl's fast winding number is not used for labels: on open meshes it was
measured off by exactly 1 at corners 15 cells from a hole (spot, N = 256).
"""

from __future__ import annotations

import numpy as np

from meshfix.extract import crossings as xing
from meshfix.extract.grid import Grid
from meshfix.extract.threads import solid_angle
from meshfix.winding import winding_number

FOUR_PI = 4.0 * np.pi
TWO_PI = 2.0 * np.pi


def scanline_labels(V, F, grid: Grid, corners, GI, is_fill, cell_ptr, cell_faces, T, bnd,
                    edge_cells) -> tuple[np.ndarray, dict]:
    """Winding-number labels at the sorted active corners.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    grid : Grid
    corners : (c,) int64
        Sorted linear corner indices of the active cells.
    GI : (a, 8) int64
        Rows in ``corners`` of each active cell's corners; ``is_fill`` (a,) bool marks the
        cells not cleared of fills.
    cell_ptr, cell_faces : int64
        Faces overlapping each active cell (CSR).
    T : (m, 3, 3) float64
    bnd : Boundary or None
    edge_cells : callable
        ``edge_cells(start, axis) -> (rank, all_fill)`` for edges given by the row in
        ``corners`` of their lower end (:func:`meshfix.extract.cells.edge_cells`).

    Returns
    -------
    W : (c,) float64
        ``K + 1`` at corners away from fills, the real w at fill corners; ``W > 1/2`` is the label.
    stats : dict
    """
    c = len(corners)
    cx = int(grid.corner_shape[0])
    i_coord = corners % cx
    line = corners // cx
    nxt = np.flatnonzero((corners[1:] == corners[:-1] + 1) & (i_coord[:-1] < cx - 1))  # edge p -> p+1
    dK = np.zeros(c, np.int64)  # dK[p + 1]: change from corner p to p + 1
    bad = np.zeros(c, bool)
    rank, fill_edge = edge_cells(nxt, np.zeros(len(nxt), np.int64))
    P0 = grid.corner_points(corners[nxt])
    axis = np.zeros(len(nxt), np.int64)
    has = rank >= 0
    off, _t, s, grazing = xing.edge_hits(P0[has], axis[has], grid.h, rank[has], cell_ptr, cell_faces, T)
    cs = np.concatenate([[0], np.cumsum(s)])
    jumps = cs[off[1:]] - cs[off[:-1]]  # net face jumps per edge
    hidx = np.flatnonzero(has)
    dK[nxt[hidx] + 1] = jumps
    bad[nxt[hidx] + 1] = grazing

    # corners of fill cells need Ω; fill edges need the lift of Ω along them
    phi = np.zeros(c)
    fill_corner = np.zeros(c, bool)
    n_fill_edges = 0
    if bnd is not None and is_fill.any():
        fill_corner[GI[is_fill].ravel()] = True
        Qc = grid.corner_points(corners[fill_corner])
        om_c = np.zeros(c)
        om_c[fill_corner] = solid_angle(bnd, Qc)
        phi[fill_corner] = np.mod(om_c[fill_corner] / FOUR_PI - 0.5, 1.0)
        fe = np.flatnonzero(has & fill_edge)
        n_fill_edges = len(fe)
        if len(fe):
            p = nxt[fe]
            dL, ok = _lift_change(bnd, P0[fe], grid.h, om_c[p], om_c[p + 1])
            lifted = np.floor(phi[p] + dL / FOUR_PI).astype(np.int64)
            dK[p + 1] += lifted
            bad[p + 1] |= ~ok

    # walk each line from both ends
    first = np.ones(c, bool)
    first[1:] = line[1:] != line[:-1]
    starts = np.flatnonzero(first)
    seg = np.cumsum(first) - 1
    csum = np.cumsum(dK)
    K_fwd = -1 + csum - csum[starts][seg]
    ends = np.append(starts[1:], c) - 1
    K_bwd = -1 - (csum[ends][seg] - csum)
    nbad = np.cumsum(bad)  # bad edges up to and including corner p's incoming edge
    bad_before = nbad - nbad[starts][seg]
    bad_after = nbad[ends][seg] - nbad
    line_consistent = K_fwd[ends] == -1
    K = np.where(bad_before == 0, K_fwd, K_bwd)
    unknown = (bad_before > 0) & (bad_after > 0)
    broken_line = (nbad[ends] - nbad[starts] == 0) & ~line_consistent
    unknown |= broken_line[seg]

    W = K + 1.0
    W[fill_corner] = K[fill_corner] + 0.5 + phi[fill_corner]
    fb = np.flatnonzero(unknown)
    if len(fb):
        W[fb] = winding_number(V, F, grid.corner_points(corners[fb]), method="exact")
    stats = {
        "method": "scanline",
        "lines": len(starts),
        "edges_walked": len(nxt),
        "fill_edges_lifted": int(n_fill_edges),
        "bad_edges": int(bad.sum()),
        "inconsistent_lines": int(broken_line.sum()),
        "exact_corner_queries": len(fb),
    }
    return W, stats


def _lift_change(bnd, P0, h, om_a, om_b):
    """ΔL of Ω mod 4π along +x edges whose end values are known, sampled finer where it turns fast."""
    dL = np.zeros(len(P0))
    ok = np.zeros(len(P0), bool)
    todo = np.arange(len(P0))
    for ns in (3, xing.FILL_SAMPLES, xing.FILL_SAMPLES_RETRY):
        if not len(todo):
            break
        tt = np.linspace(0.0, 1.0, ns)[1:-1]
        Q = np.repeat(P0[todo], ns - 2, axis=0)
        Q[:, 0] += h * np.tile(tt, len(todo))
        om = np.empty((len(todo), ns))
        om[:, 0], om[:, -1] = om_a[todo], om_b[todo]
        om[:, 1:-1] = solid_angle(bnd, Q).reshape(len(todo), ns - 2)
        d = np.diff(om, axis=1)
        d -= FOUR_PI * np.floor((d + TWO_PI) / FOUR_PI)
        good = np.abs(d).max(axis=1) <= xing.MAX_LIFT_STEP / 2
        dL[todo[good]] = d[good].sum(axis=1)
        ok[todo[good]] = True
        if ns == xing.FILL_SAMPLES_RETRY:
            dL[todo[~good]] = d[~good].sum(axis=1)
        todo = todo[~good]
    return dL, ok
