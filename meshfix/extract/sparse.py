"""Certified sparse extraction of w = 1/2 at the resolution of a dense grid, in O(N²).

DESIGN.md §4: (1) active cells are those a face overlaps plus those no
certificate clears of fill surfaces (:mod:`meshfix.extract.active`);
(2) their corners are labelled w > 1/2 in one batched libigl call
(:mod:`meshfix.extract.corner_labels`); (3) ``igl.marching_cubes(S, GV, GI, 0.5)``
on the explicit cell list gives the topology and E2V, the grid edge of each
output vertex; (4) each vertex moves to the exact crossing of w = 1/2 along
its edge (:mod:`meshfix.extract.level_crossings`), so it lies on the input surface
where that exists, or on the fill surface Ω ≡ 2π (mod 4π) across holes;
(5) needles that crossings near grid corners make are collapsed, and caps
flipped, without moving any vertex (:mod:`meshfix.extract.needles`).

Every cell with a sign change is active, so the output is closed; nothing of
size N³ is ever allocated.
"""

from __future__ import annotations

import time

import numpy as np

from meshfix.extract import level_crossings as xing
from meshfix.extract.active import HARNACK_SAFETY, face_cells, fill_cells
from meshfix.extract.cells import active_corners, corner_cells, edge_cells
from meshfix.extract.corner_labels import scanline_labels
from meshfix.extract.grid import Grid, LevelSetEscapes, escaped_corners
from meshfix.extract.needles import remove_needles
from meshfix.extract.threads import solid_angle
from meshfix.winding import boundary, singular_edges

ISO = 0.5

T_CLAMP = 1e-3
"""Crossings are kept at least this fraction of an edge away from its corners, so that
vertices of neighbouring edges never coincide and no face degenerates."""


def extract_sparse(V, F, grid: Grid, *, safety: float = HARNACK_SAFETY, needles: bool = True, progress=None):
    """Extract the level set w = 1/2 of (V, F) on the active cells of ``grid``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Consistently and outwardly oriented.
    grid : Grid
    safety : float
        Harnack safety factor for the fill certificate (see :mod:`meshfix.extract.active`).
    needles : bool
        Collapse needles and flip caps afterwards (:func:`meshfix.extract.needles.remove_needles`);
        no vertex moves, so each still lies on its crossing.
    progress : callable, optional

    Returns
    -------
    VO : (p, 3) float64
    FO : (q, 3) int64
        Outward oriented.
    stats : dict
        Cell, corner and crossing counts, and per-stage ``timings``.

    Raises
    ------
    meshfix.extract.grid.LevelSetEscapes
        When corners on the grid's outer faces are inside: the grid is too small for the level set.

    Example
    -------
    >>> from meshfix import synthetic
    >>> from meshfix.extract.grid import make_grid
    >>> V, F = synthetic.with_holes(*synthetic.icosphere(3))
    >>> VO, FO, stats = extract_sparse(V, F, make_grid(V, 24))
    >>> from meshfix.extract.certify import certify
    >>> certify(VO, FO)["ok"], stats["ambiguous_edges"] <= 1  # 1 of 2704 keeps its MC position
    (True, True)
    """
    import igl

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    last = [t0]

    def lap(key):
        now = time.perf_counter()
        timings[key] = now - last[0]
        last[0] = now

    def tick(stage, done=1, total=1):
        if progress is not None:
            progress(stage, done, total)

    tick("active cells", 0)
    face, cell = face_cells(V, F, grid)
    lap("active.face_cells")
    E, mult = singular_edges(F)
    bnd = boundary(V, E, mult) if len(E) else None
    fills, fstats = fill_cells(bnd, grid, safety=safety, progress=progress)
    lap("active.fill_cells")
    # sorted keys everywhere below: searchsorted and bincount then walk memory in order
    order = np.argsort(cell, kind="stable")
    cell, cell_faces = cell[order], face[order]
    active = np.sort(np.concatenate([_dedupe(cell), fills]), kind="stable")
    active = _dedupe(active)
    is_fill = np.zeros(len(active), bool)
    is_fill[np.searchsorted(active, fills)] = True
    rank = np.searchsorted(active, cell)
    cell_ptr = np.zeros(len(active) + 1, np.int64)
    np.cumsum(np.bincount(rank, minlength=len(active)), out=cell_ptr[1:])
    timings["active"] = time.perf_counter() - t0
    tick("active cells")

    t = last[0] = time.perf_counter()
    tick("labels", 0)
    corners, GI = active_corners(grid, active)  # (c,) sorted corners; (a, 8) rows of them
    table = corner_cells(GI, len(corners))
    GV = grid.corner_points(corners)
    lap("labels.corners")

    def edge_cells_of(start, axis):
        return edge_cells(grid, corners, table, is_fill, start, axis)

    S, lstats = scanline_labels(V, F, grid, corners, GI, is_fill, bnd, edge_cells_of)
    escaped = escaped_corners(grid, corners, S, ISO)
    if escaped:  # marching cubes would leave the surface open at the grid's faces
        raise LevelSetEscapes(escaped, _pad(grid, V, F))
    timings["labels"] = time.perf_counter() - t
    tick("labels")

    t = last[0] = time.perf_counter()
    tick("marching cubes", 0)
    VO, FO, E2V = igl.marching_cubes(S, GV, GI, ISO)
    lap("mc.igl")
    VO = np.array(VO, dtype=np.float64)
    FO = np.ascontiguousarray(np.asarray(FO, dtype=np.int64)[:, ::-1])
    keys = np.fromiter(E2V.keys(), dtype=np.int64, count=len(E2V))
    vals = np.fromiter(E2V.values(), dtype=np.int64, count=len(E2V))
    del E2V
    ea = np.empty(len(VO), np.int64)
    eb = np.empty(len(VO), np.int64)
    i, j = keys & 0xFFFFFFFF, keys >> 32
    ea[vals], eb[vals] = np.minimum(i, j), np.maximum(i, j)  # rows are sorted by corner index
    # number output vertices in grid order, so the per-edge lookups below read memory in order
    perm = np.argsort(ea, kind="stable")
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    ea, eb, VO, FO = ea[perm], eb[perm], VO[perm], inv[FO]
    timings["marching_cubes"] = time.perf_counter() - t
    tick("marching cubes")

    t = last[0] = time.perf_counter()
    tick("crossings", 0)
    P0 = GV[ea]
    axis = np.argmax(np.abs(GV[eb] - P0), axis=1).astype(np.int64)
    rank_e, fill_edge = edge_cells_of(ea, axis)
    lap("crossings.edge_cells")
    T = np.ascontiguousarray(V[F], dtype=np.float64)  # (m, 3, 3); the labels read V and F directly
    off, tc, sc, grazing = xing.edge_hits(P0, axis, grid.h, rank_e, cell_ptr, cell_faces, T)
    lap("crossings.edge_hits")
    w0, w1 = S[ea], S[eb]
    tv = -np.ones(len(VO))
    free = np.flatnonzero(~fill_edge)
    if len(free):
        sub_off, sub_t, sub_s = _sub_csr(off, tc, sc, free)
        tv[free] = xing.face_straddle(sub_off, sub_t, sub_s, w0[free], w1[free])
    lap("crossings.face_straddle")
    fe = np.flatnonzero(fill_edge)
    n_fill_cross = 0
    if len(fe):
        sub_off, sub_t, sub_s = _sub_csr(off, tc, sc, fe)
        # coarse samples first; edges whose lift turns fast (near ∂M) are sampled again, finer
        mode, t_lo, t_hi, om_lo, lift_lo, base = _fill_brackets(
            bnd, P0[fe], axis[fe], grid.h, sub_off, sub_t, sub_s, w0[fe], w1[fe], 3, np.pi / 2)
        for ns in (xing.FILL_SAMPLES, xing.FILL_SAMPLES_RETRY):
            retry = np.flatnonzero(mode < 0)
            if not len(retry):
                break
            r_off, r_t, r_s = _sub_csr(sub_off, sub_t, sub_s, retry)
            got = _fill_brackets(bnd, P0[fe[retry]], axis[fe[retry]], grid.h, r_off, r_t, r_s,
                                 w0[fe[retry]], w1[fe[retry]], ns, xing.MAX_LIFT_STEP)
            for full, part in zip((mode, t_lo, t_hi, om_lo, lift_lo, base), got):
                full[retry] = part
        face_hit = mode == 0
        tv[fe[face_hit]] = t_lo[face_hit]
        lap("crossings.fill_brackets")
        br = np.flatnonzero(mode == 1)
        n_fill_cross = len(br)
        if len(br):
            tv[fe[br]] = xing.bisect_fill(bnd, P0[fe[br]], axis[fe[br]], grid.h, t_lo[br], t_hi[br],
                                       om_lo[br], lift_lo[br], base[br])
    lap("crossings.fill_solve")
    ambiguous = tv < 0
    # unresolved edges keep marching cubes' interpolated position
    tv[ambiguous] = np.abs(VO[ambiguous] - P0[ambiguous]).max(axis=1) / grid.h
    tv = np.clip(tv, T_CLAMP, 1.0 - T_CLAMP)
    rows = np.arange(len(VO))
    VO = P0.copy()
    VO[rows, axis] += grid.h * tv
    timings["crossings"] = time.perf_counter() - t
    tick("crossings")

    n_edges = len(VO)
    nstats = None
    if needles:
        t = time.perf_counter()
        tick("needles", 0)
        VO, FO, nstats = remove_needles(VO, FO, grid.h)
        timings["needles"] = time.perf_counter() - t
        tick("needles")

    stats = {
        "active_cells": len(active),
        "face_cells": len(_dedupe(cell)),
        "fill_cells": len(fills),
        "fill_certificate": fstats,
        "corners": len(corners),
        "labels": lstats,
        "queries": int(lstats["exact_corner_queries"]),
        "edges": n_edges,
        "face_crossings": int(n_edges - n_fill_cross - ambiguous.sum()),
        "fill_crossings": int(n_fill_cross),
        "ambiguous_edges": int(ambiguous.sum()),
        "grazing_edges": int(grazing.sum()),
        "dense_cells": int(grid.n_cells),
        "needles": nstats,
        "timings": timings,
    }
    return VO, FO, stats


def _fill_brackets(bnd, P0, axis, h, off, t, s, w0, w1, ns, max_step):
    Q = xing.fill_sample_points(P0, axis, h, off, t, ns)
    return xing.fill_brackets(off, t, s, w0, w1, ns, solid_angle(bnd, Q), max_step)


def _pad(grid: Grid, V, F) -> int:
    """The grid's padding in cells, below the input's used vertices."""
    return int(np.floor((V[F].reshape(-1, 3).min(axis=0) - grid.origin).min() / grid.h))


def _dedupe(a):
    """The distinct values of a sorted array."""
    if len(a) == 0:
        return a
    return a[np.concatenate([[True], a[1:] != a[:-1]])]


def _sub_csr(off, t, s, idx):
    """The CSR rows ``idx`` of (off, t, s)."""
    counts = off[idx + 1] - off[idx]
    sub = np.zeros(len(idx) + 1, np.int64)
    np.cumsum(counts, out=sub[1:])
    owner = np.repeat(np.arange(len(idx)), counts)
    src = off[idx][owner] + (np.arange(sub[-1]) - sub[owner])
    return sub, t[src], s[src]
