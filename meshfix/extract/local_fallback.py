"""Local fallback: where the exact output fails its certificate, resample only those regions on a grid.

Issue 16 §4. The exact method (DESIGN.md §7) keeps the input's own triangles; when
its output does not certify, the faces the certificate blames (crossing pairs,
edges not used by two opposite faces, degenerate faces, unclean contacts at
coincident vertices, fills where the inside disagrees with w > 1/2) are grown by
a few rings into regions whose complement K is a surface bounded by simple closed
loops of kept edges. Each region is then replaced:

1. w of the input is computed at the corners of a small grid around the region
   (libigl's exact winding number where affordable) and marching cubes extracts
   w = 1/2 there;
2. that surface is clipped to its part farther than ``MARGIN_CELLS`` cells from K,
   whose boundary curves run along the region's loops;
3. each loop is stitched to its curve by a band of triangles (the optimal
   two-contour triangulation of Fuchs, Kedem and Uselton, 1977, by shortest
   diagonals), so the patch's boundary vertices are the loop's vertices exactly.

A patch that crosses itself or the kept faces near it, or whose grid surface does
not meet the loops as one curve each, is tried again with a larger region or finer
cells (:data:`ATTEMPTS`). The whole result is certified
(:func:`meshfix.extract.certify.certify`, with the no-crossing test and the winding
agreement on the mesh as written); when a region runs out of attempts or the result
does not certify, the caller falls back to the grid for the whole mesh.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from meshfix.extract.certify import certify, degenerate_faces
from meshfix.extract.grid import ORIGIN_JITTER
from meshfix.geometry import face_areas, vertex_normals
from meshfix.topology import face_components

ATTEMPTS = ((0, False, 0), (0, False, 1), (0, False, 2), (1, False, 1), (1, False, 3), (2, False, 2),
            (4, True, 3), (8, True, 4))
"""A region's attempts, in turn, until its patch meets the faces around it cleanly: rings of faces
grown around its failing faces; whether a kept input face that only a fill crosses is replaced too
(at first only the fill is); and k for cells of the loops' median edge length over 2^k (the patch
about as fine as the faces around it, then finer for thin parts), but not below
:data:`FINEST_CELL` of the whole mesh's grid cell."""

FINEST_CELL = 0.25
"""The local cells are at least this fraction of the whole mesh's grid cell (``resolution``)."""

MARGIN_CELLS = 1.5
"""The grid surface is kept only farther than this many cells from the kept faces."""

SMALL_LOOP_CELLS = 6.0
"""A loop at most this many cells across that no grid curve meets is closed by its least-area
triangulation (:func:`meshfix.extract.exact.triangulate.min_area_triangulation`)."""

MAX_CAP_CORNERS = 200
"""... and at most this many corners (the triangulation is cubic in them)."""

BAND_TURN = 4.0
"""A band triangle facing against the surfaces' normals costs this many mean diagonals more."""

PEELS = 3
"""Times the grid faces that a band crosses are cut away before a region's attempt gives up."""

REGION_CELLS = 16
"""A region spans at least this many cells of its grid along its longest side."""

PAD_CELLS = 3
"""Cells of the local grid around the region's bounding box."""

MAX_CORNERS = 1_500_000
"""The local grid is coarsened until it has at most this many corners."""

EXACT_WINDING_WORK = 3e9
"""Corners times input faces up to which the corners get libigl's exact winding number (the fast
one can be off by one near holes); above it, the fast one."""

MAX_REPLACED_SHARE = 0.3
"""A region may replace at most this share of the exact output's kept faces (fills do not count)."""


@dataclass(frozen=True)
class LocalRepair:
    """Result of :func:`local_fallback`.

    Attributes
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        The exact output's faces outside the regions (kept input faces first, then fills), then
        the regions' patches.
    fills_from : int
        ``F[fills_from:]`` are not input triangles (fills and patches).
    rows : (k,) int64
        ``F[:k]`` are the exact output's faces ``FO[rows]``, in order (so face maps carry over);
        the rest are the regions' patches.
    regions : list of dict
        Per region: ``faces_replaced``, ``reason`` (what failed there), ``resolution`` (cells
        along the longest side of the input's bounding box at the local cell size), ``cells``,
        ``patch_faces``, ``band_faces``, ``loops``, and the ``rings`` and ``refine`` of its attempt.
    certificate : dict
        :func:`meshfix.extract.certify.certify` of (V, F) against the input.
    report : dict
        ``{"regions", "attempts", "faces_replaced", "faces_added", "seconds"}``; ``attempts`` are the
        regions' attempts that failed before the ones used.
    """

    V: np.ndarray
    F: np.ndarray
    fills_from: int
    rows: np.ndarray
    regions: list
    certificate: dict
    report: dict


class _Unstitchable(Exception):
    """A region's grid surface does not meet its loops as one curve each."""


def local_fallback(V_in, F_in, VO, FO, fills_from: int, *, resolution: int, attempts=ATTEMPTS,
                   deadline=None) -> tuple[LocalRepair | None, list]:
    """Replace the failing regions of an exact output by certified grid patches.

    Parameters
    ----------
    V_in : (n, 3) float64
    F_in : (m, 3) int64
        The oriented input (w > 1/2 is the solid).
    VO : (p, 3) float64
    FO : (q, 3) int64
        The exact output that failed its certificate: kept input faces first, fills from
        ``fills_from`` on.
    fills_from : int
    resolution : int
        The grid resolution of the whole mesh: a region's cells are at most this fine's size.
    attempts : sequence of (int, bool, int)
        :data:`ATTEMPTS`.
    deadline : meshfix.extract.exact.budget.Deadline, optional
        No attempt starts once it has passed (``auto``: the whole-mesh grid's estimated time, so
        that trying locally never costs much more than the grid would).

    Returns
    -------
    result : LocalRepair or None
        None when no attempt certifies (or the regions would replace most of the output).
    tried : list of dict
        The attempts that failed, and why.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.icosphere(3)
    >>> local_fallback(V, F, V, F, len(F), resolution=64)  # nothing fails: nothing to replace
    (None, [])
    """
    from meshfix.extract.intersections import crossing_pairs

    t0 = time.perf_counter()
    V_in = np.ascontiguousarray(V_in, np.float64)
    F_in = np.ascontiguousarray(F_in, np.int64)
    VO = np.ascontiguousarray(VO, np.float64)
    FO = np.ascontiguousarray(FO, np.int64)
    n = len(VO)
    pairs = crossing_pairs(VO, FO)
    blamed = failing_faces(VO, FO, V_in, F_in, fills_from, pairs=pairs)
    spared = blamed.pop("crossed_by_fill") | blamed.pop("nearest_disagreement")
    bad = np.zeros(len(FO), bool)
    for mask in blamed.values():
        bad |= mask
    bad = _whole_fills(FO, n, fills_from, bad)
    if not bad.any():
        return None, []
    lo, hi = V_in[np.unique(F_in)].min(axis=0), V_in[np.unique(F_in)].max(axis=0)
    h_global = float((hi - lo).max()) / resolution
    seeds = _region_components(VO, FO, _closed_region(FO, bad))
    region = seeds >= 0
    tried, patches = [], []
    # each region on its own: its attempts go on until its patch meets the faces around it cleanly
    for c in np.unique(seeds[region]):
        seed = seeds == c
        # the kept faces that a fill of this region crosses
        partners = np.zeros(len(FO), bool)
        hit = seed[pairs].any(axis=1)
        partners[pairs[hit].ravel()] = True
        partners &= spared
        got = None
        for k, both_sides, refine in attempts:
            note = {"region": int(c), "rings": k, "kept_faces_crossed_by_fills": both_sides, "refine": refine}
            left = deadline.left() if deadline is not None else None
            if left is not None and left <= 0:
                tried.append(dict(note, failed=f"the local attempts ran over their budget of {deadline.seconds:.1f} s"))
                return None, tried
            others = region & ~seed
            mine = _closed_region(FO, _grow(FO, n, seed | (partners if both_sides else False), k) | others) & ~others
            at = np.zeros(n, bool)
            at[FO[others].ravel()] = True
            if at[FO[mine]].any():
                tried.append(dict(note, failed="the grown region meets another region"))
                continue
            lost = int(mine[:fills_from].sum())
            if lost > MAX_REPLACED_SHARE * fills_from:
                tried.append(dict(note, failed=f"the region covers {lost} of the {fills_from} kept faces"))
                continue
            Fk = FO[~(others | mine)]
            try:
                Vp, Fp, info = _patch(V_in, F_in, VO, Fk, FO[mine], h_global, n, refine)
            except _Unstitchable as exc:
                tried.append(dict(note, failed=str(exc)))
                continue
            why = sorted(r for r, m in blamed.items() if m[mine].any()) or ["grown around a failing region"]
            info.update(faces_replaced=int(mine.sum()), reason=why, rings=k, refine=refine,
                        resolution=int(np.ceil(float((hi - lo).max()) / info.pop("h"))))
            got = (mine, Vp, Fp, info)
            region = others | mine
            break
        if got is None:
            return None, tried
        patches.append(got)
    V, F, first = _assemble(VO, FO, fills_from, region, patches)
    cert = certify(V, F, reference=(V_in, F_in, first))
    if not cert["ok"]:
        tried.append({"failed": "certificate failed: " + ", ".join(cert["failed"])})
        return None, tried
    regions = [p[3] for p in patches]
    report = {"regions": regions, "attempts": tried, "faces_replaced": int(region.sum()),
              "faces_added": len(F) - (len(FO) - int(region.sum())), "seconds": time.perf_counter() - t0}
    return LocalRepair(V=V, F=F, fills_from=first, rows=np.flatnonzero(~region), regions=regions,
                       certificate=cert, report=report), tried


def _assemble(VO, FO, fills_from, region, patches):
    """(V, F, fills_from): the faces outside the regions (kept input faces first, as in FO), then
    each patch, its new vertices renumbered after those before it; unused vertices dropped."""
    n = len(VO)
    keep = ~region
    Vs, Fs = [VO], [FO[keep]]
    base = n
    for _, Vp, Fp, _ in patches:
        Fs.append(np.where(Fp >= n, Fp - n + base, Fp))
        Vs.append(Vp)
        base += len(Vp)
    V, F = np.concatenate(Vs), np.concatenate(Fs)
    used = np.bincount(F.ravel(), minlength=len(V)) > 0
    new = np.cumsum(used) - 1
    return V[used], new[F], int((np.flatnonzero(keep) < fills_from).sum())


def failing_faces(V, F, V_in, F_in, fills_from: int, *, pairs=None) -> dict[str, np.ndarray]:
    """The faces of the output (V, F) that its certificate's failures point at, by reason.

    ``pairs`` (k, 2) int64 are the crossing pairs of (V, F), when the caller has them.

    Returns
    -------
    blamed : dict of str to (m,) bool
        ``"edges"`` (on an edge not used by exactly two opposite faces), ``"degenerate"``,
        ``"crossings"`` (in a crossing pair, except a kept face crossed only by fills),
        ``"crossed_by_fill"`` (those kept faces), ``"contacts"`` (at a vertex sharing its position
        with another, when that contact is not clean), ``"winding"`` (the fill nearest to a
        point where the inside disagrees with the input's w > 1/2, or the face nearest to it when
        there is no fill), ``"nearest_disagreement"`` (the kept face nearest to such a point).
    """
    from meshfix.extract.contacts import coincident_check
    from meshfix.extract.intersections import crossing_pairs

    m = len(F)
    out = {}
    D = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) half-edges
    n = len(V)
    key = np.minimum(D[:, 0], D[:, 1]) * n + np.maximum(D[:, 0], D[:, 1])
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    fwd = np.bincount(inv, weights=D[:, 0] < D[:, 1], minlength=len(cnt))
    bad_edge = (cnt != 2) | (fwd != 1)
    out["edges"] = bad_edge[inv].reshape(m, 3).any(axis=1)
    out["degenerate"] = degenerate_faces(V, F)
    crossing = np.zeros(m, bool)
    P = crossing_pairs(V, F) if pairs is None else pairs
    crossing[P.ravel()] = True
    # a kept input face is on the w = 1/2 surface: where only fills cross it, the fills are to blame
    is_fill = np.arange(m) >= fills_from
    mixed = is_fill[P].sum(axis=1) == 1
    others = np.zeros(m, bool)
    others[P[~mixed].ravel()] = True
    spared = crossing & ~is_fill & ~others
    out["crossings"] = crossing & ~spared
    out["crossed_by_fill"] = spared
    contacts = np.zeros(m, bool)
    if not coincident_check(V, F)["ok"]:
        used = np.unique(F)
        _, vinv, vcnt = np.unique(V[used] + 0.0, axis=0, return_inverse=True, return_counts=True)
        shared = np.zeros(n, bool)
        shared[used] = vcnt[vinv.ravel()] > 1
        contacts = shared[F].any(axis=1)
    out["contacts"] = contacts
    if out["edges"].any():  # an open output has no inside to compare
        out["winding"] = out["nearest_disagreement"] = np.zeros(m, bool)
    else:
        out["winding"], out["nearest_disagreement"] = _disagreeing_faces(V, F, V_in, F_in, fills_from)
    return out


def _disagreeing_faces(V, F, V_in, F_in, fills_from) -> tuple[np.ndarray, np.ndarray]:
    """Where the closed output's inside disagrees with the input's w > 1/2
    (:func:`meshfix.extract.agreement.disagreeing_points`): the whole fills nearest to those points
    (the faces nearest to them when there is no fill), and the faces nearest to them."""
    import igl

    from meshfix.extract.agreement import disagreeing_points

    fills, nearest = np.zeros(len(F), bool), np.zeros(len(F), bool)
    Q = disagreeing_points(V, F, V_in, F_in, fills_from)
    if len(Q) == 0:
        return fills, nearest
    nearest[np.asarray(igl.point_mesh_squared_distance(Q, V, F)[1], np.int64).ravel()] = True
    if fills_from >= len(F):
        return nearest, np.zeros(len(F), bool)
    # a fill that leaves the sheet stands whole for the volume it gets wrong
    hit = np.asarray(igl.point_mesh_squared_distance(Q, V, F[fills_from:])[1], np.int64).ravel()
    _, label = face_components(F[fills_from:], len(V))
    fills[fills_from + np.flatnonzero(np.isin(label, np.unique(label[hit])))] = True
    return fills, nearest & ~fills


def _whole_fills(F, n, fills_from, faces) -> np.ndarray:
    """``faces`` (m,) bool with every fill that has a face among them added whole: a fill is one
    patch, and what is left of it would hold the grid surface away from the loops."""
    out = faces.copy()
    if fills_from >= len(F) or not faces[fills_from:].any():
        return out
    _, label = face_components(F[fills_from:], n)
    out[fills_from:] |= np.isin(label, np.unique(label[faces[fills_from:]]))
    return out


def _grow(F, n, faces, rings: int) -> np.ndarray:
    """``faces`` (m,) bool grown by ``rings`` rings of faces sharing a vertex."""
    grown = faces.copy()
    for _ in range(rings):
        at = np.zeros(n, bool)
        at[F[grown].ravel()] = True
        grown |= at[F].any(axis=1)
    return grown


def _closed_region(F, region) -> np.ndarray:
    """``region`` (m,) bool grown until the other faces are bounded by simple loops: no vertex has
    more than one boundary edge out of the kept faces (two wedges meeting at a vertex)."""
    n = int(F.max()) + 1
    region = region.copy()
    for _ in range(100):
        bnd = _boundary_edges(F[~region])
        out_deg = np.bincount(bnd[:, 0], minlength=n)
        pinched = out_deg > 1
        if not pinched.any():
            return region
        region |= pinched[F].any(axis=1)
    return region


def _boundary_edges(F) -> np.ndarray:
    """(k, 2) int64 half-edges of F whose reverse F does not have."""
    D = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    if len(D) == 0:
        return D
    n = int(D.max()) + 1
    fwd = D[:, 0] * n + D[:, 1]
    rev = D[:, 1] * n + D[:, 0]
    return D[~np.isin(fwd, rev)]


def _loops(E) -> list[np.ndarray]:
    """Vertex cycles of the half-edges E (k, 2), where each vertex has at most one out-edge."""
    nxt = dict(zip(E[:, 0].tolist(), E[:, 1].tolist(), strict=True))
    loops, seen = [], set()
    for s in E[:, 0].tolist():
        if s in seen:
            continue
        cyc, v = [], s
        while v not in seen:
            seen.add(v)
            cyc.append(v)
            v = nxt.get(v)
            if v is None:
                raise _Unstitchable("a boundary that does not close")
        if v != s:
            raise _Unstitchable("a boundary that does not close")
        loops.append(np.asarray(cyc, np.int64))
    return loops


def _region_components(V, F, region) -> np.ndarray:
    """(m,) int64 region label of each region face, -1 outside: faces sharing a vertex are one
    region, and so are regions whose bounding boxes overlap (two fills through each other are one
    region, whose grid surface may join their loops)."""
    lab = np.full(len(F), -1, np.int64)
    idx = np.flatnonzero(region)
    count, sub = face_components(F[idx], len(V))
    P = V[F[idx]]  # (r, 3, 3)
    lo = np.full((count, 3), np.inf)
    hi = np.full((count, 3), -np.inf)
    np.minimum.at(lo, sub, P.min(axis=1))
    np.maximum.at(hi, sub, P.max(axis=1))
    pad = 0.1 * (hi - lo).max(axis=1, keepdims=True)
    lo, hi = lo - pad, hi + pad
    root = np.arange(count)
    for a in range(count):
        for b in np.flatnonzero((lo[a] <= hi).all(axis=1) & (lo <= hi[a]).all(axis=1)):
            ra, rb = _root(root, a), _root(root, int(b))
            root[max(ra, rb)] = min(ra, rb)
    lab[idx] = np.asarray([_root(root, int(c)) for c in range(count)])[sub]
    return lab


def _root(root, a: int) -> int:
    while root[a] != a:
        a = root[a]
    return a


def _patch(V_in, F_in, VO, Fk, Fr, h_global, base, refine):
    """The grid patch of one region (faces ``Fr`` of the output, kept faces ``Fk`` around them).

    Returns
    -------
    Vp : (a, 3) float64
        New vertices, numbered from ``base``.
    Fp : (b, 3) int64
        The patch's faces: the clipped grid surface and the bands, whose outer boundary is the
        region's loops of kept vertices (indices into VO).
    info : dict
    """
    import igl

    from meshfix.winding import winding_number

    loops = [lp[::-1] for lp in _loops(_boundary_edges(Fk)) if np.isin(lp, Fr).all()]
    # loops in the patch's direction: a kept boundary edge a -> b is b -> a in the patch
    P = VO[np.unique(Fr)]
    lo, hi = P.min(axis=0), P.max(axis=0)
    # cells as coarse as the loops' edges (the patch as fine as the faces around it), or finer
    seg = np.concatenate([np.linalg.norm(VO[lp] - VO[np.roll(lp, -1)], axis=1) for lp in loops]) if loops else []
    edge = float(np.median(seg)) if len(seg) else h_global
    h = max(edge * 0.5**refine, FINEST_CELL * h_global)
    h = min(h, float((hi - lo).max()) / REGION_CELLS)
    while True:
        origin = lo - (PAD_CELLS + ORIGIN_JITTER) * h
        shape = np.ceil((hi - origin) / h).astype(np.int64) + PAD_CELLS
        if np.prod(shape + 1) <= MAX_CORNERS:
            break
        h *= 1.25
    cx, cy, cz = (int(s) + 1 for s in shape)
    k, j, i = np.meshgrid(np.arange(cz), np.arange(cy), np.arange(cx), indexing="ij")
    GV = origin + h * np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1).astype(np.float64)
    method = "exact" if len(GV) * len(F_in) <= EXACT_WINDING_WORK else "fast"
    S = winding_number(V_in, F_in, GV, method=method)
    VG, FG, _ = igl.marching_cubes(S, GV, cx, cy, cz, 0.5)
    VG = np.asarray(VG, np.float64)
    FG = np.ascontiguousarray(np.asarray(FG, np.int64)[:, ::-1])  # outward, as the grid methods
    if len(FG) == 0:
        raise _Unstitchable("no grid surface in a region")
    # the kept faces near the box, for the distances
    box_lo, box_hi = origin, origin + h * shape
    T = VO[Fk]
    near = ((T.max(axis=1) >= box_lo - h) & (T.min(axis=1) <= box_hi + h)).all(axis=1)
    margin = MARGIN_CELLS * h
    if near.any():
        d2 = np.asarray(igl.point_mesh_squared_distance(VG, VO, Fk[near])[0]).ravel()
    else:
        d2 = np.full(len(VG), np.inf)
    inner = (VG > box_lo + 1.5 * h).all(axis=1) & (VG < box_hi - 1.5 * h).all(axis=1)
    ok = (d2 > margin * margin) & inner
    FG = _clean_clip(FG[ok[FG].all(axis=1)])
    near_k = Fk[near]
    NO = vertex_normals(VO, near_k)  # the kept surface's normals at the loops
    for peel in range(PEELS + 1):
        if len(FG) == 0:  # no surface the grid resolves: small loops closed on their own, or nothing
            caps = _caps(VO, loops) if all(_small(VO[lp], h) for lp in loops) else None
            if caps is None or len(_patch_crossings(VO, np.zeros((0, 3)), caps, near_k)):
                raise _Unstitchable("the grid surface lies within the margin of the kept faces")
            return np.zeros((0, 3)), caps, {"h": h, "cells": shape.tolist(), "winding": method,
                                            "loops": len(loops), "patch_faces": 0, "band_faces": 0,
                                            "cap_faces": len(caps), "grid_pieces_dropped": 0, "peeled": peel,
                                            "lofted": False}
        FGk, bands, dropped = _stitch(VO, NO, loops, VG, FG, h, margin, base)
        Fp = np.concatenate([FGk + base] + bands)
        pairs = _patch_crossings(VO, VG, Fp, near_k)
        if len(pairs) == 0:
            break
        if peel == PEELS:
            lofted = _loft(VO, NO, loops, FGk, len(VG), bands, base, near_k)
            if lofted is None:
                raise _Unstitchable(f"the patch makes {len(pairs)} crossing pairs")
            return np.zeros((0, 3)), lofted, {"h": h, "cells": shape.tolist(), "winding": method,
                                              "loops": len(loops), "patch_faces": 0, "band_faces": len(lofted),
                                              "grid_pieces_dropped": dropped, "peeled": peel, "lofted": True}
        # the grid faces a band crosses, and those at the band's curve vertices, give way
        hit = np.unique(pairs[(pairs >= 0) & (pairs < len(FGk))])
        at = np.zeros(len(VG), bool)
        B = Fp[len(FGk):]
        crossed_bands = np.unique(pairs[pairs >= len(FGk)] - len(FGk))
        corners = B[crossed_bands[crossed_bands < len(B)]].ravel()
        at[corners[corners >= base] - base] = True
        gone = at[FGk].any(axis=1)
        gone[hit] = True
        keep_rows = _rows(FG, FGk[~gone])
        FG = _clean_clip(FG[keep_rows])
    info = {"h": h, "cells": shape.tolist(), "winding": method, "loops": len(loops),
            "patch_faces": len(FGk), "band_faces": int(sum(len(b) for b in bands)),
            "grid_pieces_dropped": dropped, "peeled": peel, "lofted": False}
    return VG, Fp, info


def _small(P, h) -> bool:
    """Whether the loop P is at most :data:`SMALL_LOOP_CELLS` cells across."""
    return float(np.linalg.norm(P.max(axis=0) - P.min(axis=0))) <= SMALL_LOOP_CELLS * h


def _caps(VO, loops):
    """Each loop's least-area triangulation, or None when a loop is too long for it."""
    from meshfix.errors import MeshError
    from meshfix.extract.exact.triangulate import min_area_triangulation

    if any(len(lp) > MAX_CAP_CORNERS for lp in loops):
        return None
    try:
        return np.concatenate([lp[min_area_triangulation(VO[lp])] for lp in loops])
    except MeshError:
        return None


def _loft(VO, NO, loops, FGk, n_grid, bands, base, near_k):
    """One band straight from one loop to the other, when the grid surface is a tube joining the
    region's two loops but its own bands cross (long loop edges against a fine curve): the tube's
    topology, with only the loops' vertices. None when that does not apply or crosses too."""
    if len(loops) != 2 or len(bands) != 2 or any((b < base).all() for b in bands):
        return None
    if face_components(FGk, n_grid)[0] != 1:
        return None
    try:
        F = band(VO, loops[0], VO, loops[1][::-1], 0, NO=NO, NG=NO)
    except _Unstitchable:
        return None
    if len(_patch_crossings(VO, np.zeros((0, 3)), F, near_k)):
        return None
    return F


def _rows(F, sub) -> np.ndarray:
    """(len(F),) bool: the rows of F that are rows of ``sub`` (the same corner order)."""
    n = int(max(F.max(initial=0), sub.max(initial=0))) + 1
    key = lambda X: (X[:, 0] * n + X[:, 1]) * n + X[:, 2]  # noqa: E731
    return np.isin(key(F), key(sub))


def _stitch(VO, NO, loops, VG, FG, h, margin, base):
    """The grid faces kept (those of the components that meet the loops), each loop's band (or
    its own least-area triangulation, for a loop a few cells across that no grid curve meets), and
    how many grid components were dropped."""
    from meshfix.extract.exact.triangulate import min_area_triangulation

    curves = _loops(_boundary_edges(FG))
    comp_n, comp = face_components(FG, len(VG))
    vcomp = np.full(len(VG), -1, np.int64)  # which component each boundary curve belongs to
    vcomp[FG.ravel()] = np.repeat(comp, 3)
    match = _match(VO, loops, VG, curves, h, margin)
    caps = []
    for li in sorted(set(range(len(loops))) - set(match)):
        # a loop too small for the grid to resolve (a few cells across) is closed on its own, as the
        # exact method fills a hole
        P = VO[loops[li]]
        if not _small(P, h) or len(P) > MAX_CAP_CORNERS:
            raise _Unstitchable(f"{len(loops) - len(match)} of {len(loops)} loops meet no grid surface curve")
        caps.append(loops[li][min_area_triangulation(P)])
    used_comp = {int(vcomp[curves[ci][0]]) for ci in match.values()}
    for ci, cv in enumerate(curves):  # a kept component's every curve must meet a loop
        if int(vcomp[cv[0]]) in used_comp and ci not in match.values():
            raise _Unstitchable("a grid surface curve that meets no loop")
    FGk = FG[np.isin(comp, list(used_comp))]
    NG = vertex_normals(VG, FGk)
    bands = [band(VO, loops[li], VG, curves[ci], base, NO=NO, NG=NG) for li, ci in match.items()]
    return FGk, bands + caps, comp_n - len(used_comp)


def _patch_crossings(VO, VG, Fp, near_k) -> np.ndarray:
    """Crossing pairs of the patch Fp (indices into VO then VG) with itself and with the kept faces
    ``near_k``, as rows into Fp (a kept face is -1 - its row in ``near_k``)."""
    from meshfix.extract.intersections import crossing_pairs

    P = np.concatenate([VO, VG])
    sub = np.concatenate([Fp, near_k])
    used = np.unique(sub)
    local = np.zeros(len(P), np.int64)
    local[used] = np.arange(len(used))
    pairs = crossing_pairs(P[used], local[sub])
    pairs = pairs[(pairs < len(Fp)).any(axis=1)]
    return np.where(pairs < len(Fp), pairs, -1 - (pairs - len(Fp)))


def _clean_clip(F) -> np.ndarray:
    """The clipped grid faces with pinched boundary vertices and ears cut away, so the boundary
    is simple loops that run smoothly."""
    for _ in range(50):
        if len(F) == 0:
            return F
        D = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        n = int(F.max()) + 1
        free = ~np.isin(D[:, 0] * n + D[:, 1], D[:, 1] * n + D[:, 0])  # (3m,) boundary half-edges
        pinched = np.bincount(D[free, 0], minlength=n) > 1
        ear = free.reshape(-1, 3).sum(axis=1) >= 2  # a spike of the boundary
        drop = pinched[F].any(axis=1) | ear
        if not drop.any():
            return F
        F = F[~drop]
    return F


def _match(VO, loops, VG, curves, h, margin) -> dict[int, int]:
    """Each loop's curve: of those nearest to it (mean distance within a few cells), the longest."""
    if not loops:
        raise _Unstitchable("a region with no loop of kept edges")
    best = {}
    for ci, cv in enumerate(curves):
        Q = VG[cv]
        d = [float(np.mean(_to_polyline(Q, VO[lp]))) for lp in loops]
        li = int(np.argmin(d))
        # of two curves along one loop the longer stays; the other's piece of surface is dropped
        # with it, unless it meets a loop elsewhere (then the stitch refuses it)
        if d[li] <= margin + 3 * h and (li not in best or len(cv) > len(curves[best[li][0]])):
            best[li] = (ci, d[li])
    return {li: ci for li, (ci, _) in best.items()}


def _to_polyline(Q, P) -> np.ndarray:
    """(k,) distance from each point Q to the closed polyline P."""
    A, B = P, np.roll(P, -1, axis=0)
    AB = B - A  # (s, 3)
    AQ = Q[:, None, :] - A[None, :, :]  # (k, s, 3)
    t = np.clip((AQ * AB).sum(axis=2) / np.maximum((AB * AB).sum(axis=1), 1e-300), 0.0, 1.0)
    X = A[None] + t[..., None] * AB[None]
    return np.sqrt(((Q[:, None, :] - X) ** 2).sum(axis=2).min(axis=1))


def band(VO, loop, VG, curve, base, *, NO=None, NG=None) -> np.ndarray:
    """Triangles between ``loop`` (indices into VO, the patch's direction) and ``curve`` (indices
    into VG, the clipped surface's boundary direction), by the shortest total of diagonals
    (Fuchs, Kedem, Uselton 1977): each triangle has one edge on the loop or one on the curve.

    ``NO`` (n, 3) and ``NG`` (k, 3), the surfaces' vertex normals where known, add to each
    triangle's cost its turn away from them (up to :data:`BAND_TURN` times the mean edge for a
    triangle facing backwards), so that the band does not fold over the surfaces it joins.

    Returns
    -------
    (len(loop) + len(curve), 3) int64
        Faces with loop vertices as they are and curve vertices offset by ``base``.
    """
    A, B = VO[loop], VG[curve]
    na, nb = len(A), len(B)
    start = int(np.argmin(((B - A[0]) ** 2).sum(axis=1)))
    curve = np.roll(curve, -start)
    B = np.roll(B, -start, axis=0)
    # both must wind the same way: the nearest curve vertex advances along the loop
    near = np.argmin(((A[:, None, :] - B[None, :, :]) ** 2).sum(axis=2), axis=1)
    step = np.diff(np.r_[near, near[0]])
    step = (step + nb // 2) % nb - nb // 2
    if step.sum() <= 0:
        raise _Unstitchable("a grid surface curve runs against its loop")
    Ai = np.r_[np.arange(na), 0]
    Bi = np.r_[np.arange(nb), 0]
    Ae, Be = A[Ai], B[Bi]
    D = np.sqrt(((Ae[:, None, :] - Be[None, :, :]) ** 2).sum(axis=2))  # (na+1, nb+1) diagonals
    PL = PC = np.zeros_like(D)  # the turns of the triangles that step along the loop, or the curve
    if NO is not None and NG is not None:
        scale = BAND_TURN * float(D.mean())
        R = _unit(_unit(NO[loop][Ai])[:, None, :] + _unit(NG[curve][Bi])[None, :, :])  # (na+1, nb+1, 3)
        nl = _unit(np.cross((Ae[1:] - Ae[:-1])[:, None, :], Be[None, :, :] - Ae[:-1, None, :]))
        nc = _unit(np.cross((Be[:-1] - Be[1:])[None, :, :], Ae[:, None, :] - Be[None, 1:, :]))
        PL = np.zeros_like(D)
        PC = np.zeros_like(D)
        PL[1:] = scale * (1.0 - (nl * R[1:]).sum(axis=2))
        PC[:, 1:] = scale * (1.0 - (nc * R[:, 1:]).sum(axis=2))
    cost = np.full((na + 1, nb + 1), np.inf)
    move = np.zeros((na + 1, nb + 1), np.int8)
    cost[0, 0] = D[0, 0]
    for i in range(na + 1):
        for j in range(nb + 1):
            if i == 0 and j == 0:
                continue
            ci = cost[i - 1, j] + PL[i, j] if i else np.inf
            cj = cost[i, j - 1] + PC[i, j] if j else np.inf
            if ci <= cj:
                cost[i, j], move[i, j] = ci + D[i, j], 0
            else:
                cost[i, j], move[i, j] = cj + D[i, j], 1
    faces = []
    i, j = na, nb
    la, lb = loop[Ai], curve[Bi] + base
    while i or j:
        if move[i, j] == 0:  # a loop edge l(i-1) -> l(i), apex c(j)
            faces.append((la[i - 1], la[i], lb[j]))
            i -= 1
        else:  # a curve edge used backwards c(j) -> c(j-1), apex l(i)
            faces.append((lb[j], lb[j - 1], la[i]))
            j -= 1
    return np.asarray(faces[::-1], np.int64)


def _unit(X) -> np.ndarray:
    return X / np.maximum(np.linalg.norm(X, axis=-1, keepdims=True), 1e-300)



def repair_local(V, Fo, exact, reason: str, *, resolution: int, target_faces=None, progress=None, seconds=None,
                 F_input=None):
    """``auto``'s local fallback: :func:`local_fallback` on an exact repair that did not certify.

    Parameters
    ----------
    V : (n, 3) float64
    Fo : (m, 3) int64
        The oriented input.
    exact : meshfix.result.Repair
        :func:`meshfix.extract.exact.repair.repair_exact`'s result (not decimated: an output that
        does not certify is not).
    reason : str
        Why it did not certify, for ``report["fallback"]``.
    resolution : int
    target_faces : int, optional
        Decimate the certified result, as the other methods do.
    seconds : float, optional
        The local attempts' budget (:func:`local_fallback`'s ``deadline``); None for none.
    F_input : (m0, 3) int64, optional
        The faces ``repair`` was given, which ``exact.face_source`` indexes (default ``Fo``). The
        faces outside the regions keep their source; the patches have none (-1).

    Returns
    -------
    repair : meshfix.result.Repair or None
        With ``report["fallback"] = {"from": "exact", "to": "local", "reason", "regions", ...}``;
        None when no local repair certifies.
    tried : list of dict
        The local attempts that failed, and why (for the whole-mesh fallback's report).
    """
    from meshfix.decimate import decimate_step
    from meshfix.face_source import contained_sources, corner_barycentrics, source_report
    from meshfix.progress import tick
    from meshfix.result import Repair, make_report

    n_kept = exact.report["output"].get("kept_faces")
    if n_kept is None or len(exact.F) == 0:
        return None, [{"failed": "no undecimated exact output"}]
    t = time.perf_counter()
    tick(progress, "local fallback", 0)
    from meshfix.extract.exact.budget import Deadline

    loc, tried = local_fallback(V, Fo, exact.V, exact.F, int(n_kept), resolution=resolution,
                                deadline=Deadline.after(seconds))
    tick(progress, "local fallback", 1)
    if loc is None:
        return None, tried
    timings = dict(exact.report["timings"])
    timings["local"] = time.perf_counter() - t
    F_input = Fo if F_input is None else F_input
    source = np.full(len(loc.F), -1, np.int64)
    if exact.face_source is not None:
        source[: len(loc.rows)] = exact.face_source[loc.rows]
    VO, FO, cert, decimated = decimate_step(loc.V, loc.F, loc.certificate, target_faces, timings, progress)
    if FO is not loc.F:  # decimated: a face keeps its source where it still lies in it
        source = contained_sources(V, F_input, VO, FO, source[source >= 0])
    bary = corner_barycentrics(V, F_input, VO, FO, source)
    timings["total"] = timings.get("total", 0.0) + time.perf_counter() - t
    area = face_areas(loc.V, loc.F)
    in_area = float(face_areas(V, Fo).sum())
    kept_area = float(area[: loc.fills_from].sum())
    # which input faces the replaced kept faces came from is not known here: no count rather than a stale one
    kept = dict(exact.report["kept"], faces=loc.fills_from, area=kept_area,
                share_of_input_area=kept_area / in_area if in_area > 0 else 0.0, input_faces_kept=None,
                replaced_locally=int(n_kept) - loc.fills_from)
    added = exact.report["added"]
    report = {k: v for k, v in exact.report.items()}
    report.update(
        method="auto", chosen="exact", kept=kept, certificate=cert, timings=timings,
        fallback={"from": "exact", "to": "local", "reason": reason, "regions": loc.regions,
                  "faces_replaced": loc.report["faces_replaced"], "faces_added": loc.report["faces_added"],
                  "attempts": loc.report["attempts"],
                  "seconds": loc.report["seconds"]},
        output={"faces": len(FO), "vertices": len(VO), "shells": int(cert["checks"]["components"].get("shells", 0)),
                "holes_filled": int(added["loops"]) if cert["ok"] else 0, "decimation": decimated,
                "kept_faces": loc.fills_from if decimated is None else None,
                "fill_faces": len(loc.F) - loc.fills_from if decimated is None else None,
                "face_source": source_report(V, F_input, VO, FO, source, bary)},
    )
    return Repair(V=VO, F=FO, report=make_report(**report), face_source=source, corner_bary=bary), tried
