"""Corner labels by scanline counting along grid lines, exact where libigl's fast sum is not.

For K = floor(w − 1/2) (so w > 1/2 ⟺ K ≥ 0), walk each x-line of active
corners from outside the bounding box, where K = −1 (DESIGN.md §4, "labels
without libigl"):

- across a grid edge no certificate clears of fills, w changes by its face
  jumps plus the change of the lift L of Ω mod 4π, so
  ``ΔK = Σ s + floor(φ_a + ΔL/4π)`` with ``φ_a = (Ω_a/4π − 1/2) mod 1``;
- across any other edge, ΔK is the sum of its face jumps s = ±1;
- across inactive stretches K is constant (no faces, no fills).

At the fill corners the real value is ``w = K + 1/2 + φ``. The face jumps
are counted by lines, not by edges (:func:`meshfix.extract.line_hits.line_jumps`):
each face is tested once against each x-line its bounding box covers, with the
float64 orientation tests of :func:`meshfix.extract.level_crossings.edge_hits`, and
its sign goes to the edge holding the crossing, so the cost is the input's
faces plus the crossings, not the edges times the faces per cell. A line whose
walk touches a mesh edge or vertex, or cannot be lifted, is walked from both
ends; the corners between its bad edges, and every corner of a line that does
not return to K = −1, are labelled by ``igl.winding_number`` (exact) instead.

libigl's fast winding number is not used for labels: on open meshes it was
measured off by exactly 1 at corners 15 cells from a hole (spot, N = 256).
"""

from __future__ import annotations

import numpy as np

from meshfix.extract import level_crossings as xing
from meshfix.extract.grid import Grid
from meshfix.extract.line_hits import line_jumps
from meshfix.extract.threads import solid_angle
from meshfix.winding import winding_number

FOUR_PI = 4.0 * np.pi
TWO_PI = 2.0 * np.pi


def scanline_labels(V, F, grid: Grid, corners, GI, is_fill, bnd, edge_cells) -> tuple[np.ndarray, dict]:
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
    bnd : Boundary or None
    edge_cells : callable
        ``edge_cells(start, axis) -> (rank, all_fill)`` for edges given by the row in
        ``corners`` of their lower end (:func:`meshfix.extract.cells.edge_cells`).

    Returns
    -------
    W : (c,) float64
        ``K + 1`` at corners away from fills, the real w at fill corners; ``W > 1/2`` is the label.
    stats : dict
        ``lines``, ``edges_walked``, ``fill_edges_lifted``, ``bad_edges``, ``inconsistent_lines``,
        ``exact_corner_queries`` (corners labelled by libigl's exact sum), and the
        ``face_line_crossings`` and ``stray_crossings`` of :func:`meshfix.extract.line_hits.line_jumps`.

    Example
    -------
    >>> from meshfix import synthetic
    >>> from meshfix.extract.cells import active_corners, corner_cells, edge_cells
    >>> from meshfix.extract.grid import make_grid
    >>> V, F = synthetic.icosphere(2)
    >>> g = make_grid(V, 8)
    >>> active = np.arange(g.n_cells)  # every cell: no fill cells on a closed mesh
    >>> corners, GI = active_corners(g, active)
    >>> table, is_fill = corner_cells(GI, len(corners)), np.zeros(len(active), bool)
    >>> W, st = scanline_labels(V, F, g, corners, GI, is_fill, None,
    ...                         lambda s, a: edge_cells(g, corners, table, is_fill, s, a))
    >>> exact = winding_number(V, F, g.corner_points(corners), method="exact")
    >>> bool(np.array_equal(W > 0.5, exact > 0.5)), st["exact_corner_queries"]
    (True, 0)
    """
    c = len(corners)
    if c == 0:  # no active cell (e.g. only zero-area faces): nothing to label
        return np.zeros(0), {"method": "scanline", "lines": 0, "edges_walked": 0, "fill_edges_lifted": 0,
                             "bad_edges": 0, "inconsistent_lines": 0, "exact_corner_queries": 0,
                             "face_line_crossings": 0, "stray_crossings": 0}
    cx = int(grid.corner_shape[0])
    i_coord = corners % cx
    line = corners // cx
    nxt = np.flatnonzero((corners[1:] == corners[:-1] + 1) & (i_coord[:-1] < cx - 1))  # edge p -> p+1
    rank, fill_edge = edge_cells(nxt, np.zeros(len(nxt), np.int64))
    has = rank >= 0
    walked = np.zeros(c, bool)
    walked[nxt[has]] = True
    # face jumps by lines: each face meets the lines its shadow covers once (meshfix.extract.line_hits)
    dK, bad, broken_corner, hstats = line_jumps(V, F, grid, corners, walked)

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
            dL, ok = _lift_change(bnd, grid.corner_points(corners[p]), grid.h, om_c[p], om_c[p + 1])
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
    unknown |= broken_line[seg] | broken_corner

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
        **hstats,
    }
    return W, stats


LIFT_BLOCK = 4
"""Consecutive fill edges of an x-line whose lift one slope bound tries to certify at once."""

LIFT_MARGIN = 1e-6
"""Radians kept between a certified turn and the nearest other lift, for rounding."""


def _lift_change(bnd, P0, h, om_a, om_b):
    """ΔL of Ω mod 4π along +x edges whose end values are known, certified by a slope bound.

    A stretch of length ℓ whose wrapped change is d has the true change d + 4πk for some integer
    k; where a bound G on |∇Ω| over a ball holding it (:meth:`meshfix.winding.angle_valued.Boundary.ball_bounds`)
    gives G·ℓ < 4π − |d|, every k ≠ 0 is too far and the change is d. First one ball per
    :data:`LIFT_BLOCK` consecutive edges of a line tries each whole edge (no sample inside it);
    the others are halved at their midpoints, whose balls hold both halves, down to
    1/(FILL_SAMPLES_RETRY − 1) of the edge. An edge with a piece still uncertified there is not
    ``ok``.

    A small wrapped change alone certifies nothing: an edge passing a hair from ∂M turns Ω by
    nearly 4π over a length shorter than any sample spacing, which wraps to a small step (a
    Thingi10K golf ball at N = 256 lost a face jump that way on two lines, 42 corners off by 1).
    """
    n = len(P0)
    dL = np.zeros(n)
    ok = np.ones(n, bool)
    if n == 0:
        return dL, ok
    o0, o1 = np.asarray(om_a, dtype=np.float64), np.asarray(om_b, dtype=np.float64)
    d = _wrap(o1 - o0)
    # whole edges, a ball per block of consecutive edges on one line (the edges come sorted)
    new_line = np.ones(n, bool)
    new_line[1:] = (P0[1:, 1] != P0[:-1, 1]) | (P0[1:, 2] != P0[:-1, 2]) | (P0[1:, 0] < P0[:-1, 0])
    first = np.maximum.accumulate(np.where(new_line, np.arange(n), 0))
    block = np.floor((P0[:, 0] - P0[first, 0]) / (LIFT_BLOCK * h) + 1e-9).astype(np.int64)
    new_block = new_line.copy()
    new_block[1:] |= block[1:] != block[:-1]  # x increases along a line: a block's edges are contiguous
    bid = np.cumsum(new_block) - 1
    starts = np.flatnonzero(new_block)
    lo = P0[starts, 0]
    hi = P0[np.append(starts[1:], n) - 1, 0] + h
    C = P0[starts].copy()
    C[:, 0] = 0.5 * (lo + hi)
    # the edges lie on the ball's diameter: its radius is half the span, slightly more for rounding
    slope = bnd.ball_bounds(C, 0.5 * (hi - lo) * (1 + 1e-9)).slope
    whole = slope[bid] * h < FOUR_PI - np.abs(d) - LIFT_MARGIN
    dL[whole] = d[whole]
    edge = np.flatnonzero(~whole)  # (k,) the open intervals: their edge, ends and Ω at the ends
    levels = int(np.log2(xing.FILL_SAMPLES_RETRY - 1))
    t0, t1 = np.zeros(len(edge)), np.ones(len(edge))
    o0, o1 = o0[edge], o1[edge]
    for level in range(levels):
        if not len(edge):
            break
        tm = 0.5 * (t0 + t1)
        Q = P0[edge].copy()
        Q[:, 0] += h * tm
        half = 0.5 * h * (t1 - t0)  # the ball around tm of this radius holds both halves
        bb = bnd.ball_bounds(Q, half * (1 + 1e-9))
        om = bb.omega
        # the two halves of every interval, left then right
        e2 = np.concatenate([edge, edge])
        a, b = np.concatenate([t0, tm]), np.concatenate([tm, t1])
        oa, ob = np.concatenate([o0, om]), np.concatenate([om, o1])
        dd = _wrap(ob - oa)
        done = np.tile(bb.slope * half, 2) < FOUR_PI - np.abs(dd) - LIFT_MARGIN
        if level == levels - 1:
            ok[e2[~done]] = False
            done[:] = True
        dL += np.bincount(e2[done], weights=dd[done], minlength=n)
        keep = ~done
        edge, t0, t1, o0, o1 = e2[keep], a[keep], b[keep], oa[keep], ob[keep]
    return dL, ok


def _wrap(d):
    """Angle differences wrapped to [−2π, 2π)."""
    return d - FOUR_PI * np.floor((d + TWO_PI) / FOUR_PI)
