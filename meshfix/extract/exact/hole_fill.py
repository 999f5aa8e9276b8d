"""Fill hole loops with patches on the w = 1/2 sheet (``sheet``) or faired (``fair``).

Each loop gets a patch that shares the loop's vertices (DESIGN.md §7):

1. a minimum-area triangulation (:mod:`~meshfix.extract.exact.triangulate`)
   that uses no chord already in the mesh;
2. refinement to the loop's mean edge length, Delaunay flips and Laplacian
   smoothing (:mod:`~meshfix.extract.exact.refine`); smoothing *before*
   projection is what keeps the projected patch free of folds;
3. ``sheet``: each interior vertex moves along the patch normal onto the level
   set Ω ≡ 2π (mod 4π) of the input's solid angle, i.e. w = 1/2, found by a
   sampled search over ± half the loop's diameter and bisection on Ω − 2π, with
   Newton steps along ∇Ω (Biot–Savart) where the search finds no crossing.
   The cone apexes sit *off* each loop's plane: for a planar hole with its apex
   at the centroid the sheet is the cone itself, where the kernel returns its wrap value;
4. ``fair``: from the sheet's connectivity, the interior vertices solve the
   bi-Laplacian (umbrella) system with the loop and the ring of kept vertices
   around it fixed, which makes the fill tangent-continuous with the mesh
   around it (Liepa 2003, "Filling holes in meshes", §3.3). Planar loops stay
   on the sheet (their plane), and a faired fill that crosses the ring around
   it or another fill, where its start did not, goes back to its start
   (``fair_reverted`` counts them).

A fill that crosses itself, another fill or the kept faces around it, that has an angle below
``MIN_FILL_ANGLE`` where its loop's corners allow more, or more than ``MAX_FACES_PER_EDGE``
triangles per loop edge, is built again: the loop projected on its best-fit plane, where that
projection is a simple polygon, is meshed by Shewchuk's Triangle with a bound on the angles and
graded inwards (:func:`~meshfix.extract.exact.triangulate.planar_triangulation`), and lifted onto
the sheet along the plane's normal, as a height field. The second build is kept when it crosses
less, or as little and with fewer such loops (``planar_fills`` in the report). A loop still poor
after that (its projection squeezes its corners: spot's cut loop has 30° corners in 3D and 2.8° on
its plane; or it folds on every plane) has its fill re-meshed in that fill's own conformal map
(:func:`~meshfix.extract.exact.conformal.surface_triangulation`): Triangle's quality mesh there, with
no point on the loop, its points put back on the fill and searched onto the sheet along ∇Ω; a few
rounds, each from the last one's fill, while the smallest angle of those loops rises and the fills
cross no more (``surface_fills``).

Where a loop's disk misses the sheet (the sheet there is not a disk on that
loop), two such loops whose centroids are mutual nearest neighbours get one
annulus strip between them, kept when it reaches the sheet. Loops left over
are an error for ``sheet``; ``fair`` keeps their refined disks (``off_sheet_fills``)
and fairs them from there, which is Liepa's fill. Such a fill may cross kept
faces; :func:`meshfix.extract.exact.surface.second_pass` then arranges the
closed result again.

This module is the orchestration (loops, patches, the checks that send a fill to be built again);
the parts are their own modules: :mod:`~meshfix.extract.exact.sheet_projection` (step 3),
:mod:`~meshfix.extract.exact.fairing` (step 4) and :mod:`~meshfix.extract.exact.annulus` (the strips).
"""

from __future__ import annotations

import copy
import hashlib
from dataclasses import dataclass

import numpy as np

from meshfix.errors import MeshError
from meshfix.extract.exact.annulus import annulus_triangulation, mutual_nearest
from meshfix.extract.exact.conformal import surface_triangulation
from meshfix.extract.exact.fairing import fair
from meshfix.extract.exact.refine import refine_patch
from meshfix.extract.exact.sheet_projection import (
    BRANCH_TOLERANCE,
    lift_directions,
    project_to_sheet,
    relax_on_sheet,
)
from meshfix.extract.exact.triangulate import min_area_triangulation, planar_triangulation
from meshfix.geometry import face_areas as _areas
from meshfix.winding.angle_valued import Boundary

PLANAR_TOLERANCE = 1e-9
"""``fair`` leaves a loop flat (on its sheet, which is then its plane) when the loop's thickness off its
best-fit plane is below this fraction of its size: fairing a planar hole against tangent continuity
with the walls around it (a box with its bottom missing) bulges it."""


RELAX_SEARCH = 3.0
"""The re-projection searches this many target edge lengths along the normal."""

SLIT_TOLERANCE = 1e-9
"""A loop with an edge shorter than this fraction of its longest is a slit, which no fill closes."""

MIN_FILL_ANGLE = 15.0
"""A fill with a smaller angle (degrees), where its loop's corners are not sharper, is built again
by the planar construction (:func:`fill_loops`)."""

MAX_FACES_PER_EDGE = 2.0
"""... and so is a fill with more triangles than this per loop edge (finer than its loop needs), when
the fills in all have more than ``FACE_SLACK`` × the kept faces + this × the loop edges."""

FACE_SLACK = 0.3

SURFACE_ROUNDS = 3
"""Rounds of re-meshing a poor loop's fill in its own conformal map (each round starts from the last
one's fill, on the sheet), while the fills get better (:func:`_surface_better`)."""

SURFACE_ANGLES = (25.0, 20.0, 30.0)
"""The angle bounds (degrees) Triangle is asked for in the map, one build each per round; the best is
kept. Putting the points back on the sheet costs some loops more than others, so no one bound is best
(spot's cut: 21° from 20, 8° from 30; a wavier cut of the bumpy sphere: 10° from 20, 22° from 30)."""

FAIR_VOLUME_SHARE = 2.5e-4
"""Faired fills may change the solid, against their fills on the sheet, by this share of the bounding
box's volume in all; fills beyond it, largest change first, stay on the sheet. The certificate's
:func:`~meshfix.extract.agreement.winding_agreement` allows 1e-3 (a fair fill on an open hemisphere
would bulge its volume by half)."""


@dataclass(frozen=True)
class Fills:
    """Result of :func:`fill_loops`.

    Attributes
    ----------
    V : (n + k, 3) float64
        The mesh's vertices, then the fills' interior vertices.
    F : (t, 3) int64
        The fill triangles only, on V.
    loop_of_face : (t,) int64
        Which loop each fill triangle belongs to.
    interior : (k,) int64
        Indices into V of the fills' interior vertices.
    report : dict
    provisional : (t,) bool
        Fill triangles that may cross kept faces where the result is still right once arranged
        again (:func:`meshfix.extract.exact.surface.second_pass`): loops whose disk could not be
        put on the sheet (``fair`` only), and fills whose sheet runs on through other closed parts.
    """

    V: np.ndarray
    F: np.ndarray
    loop_of_face: np.ndarray
    interior: np.ndarray
    report: dict
    provisional: np.ndarray | None = None


def fill_loops(V, F, loops, sheet: Boundary, *, mode: str = "sheet") -> Fills:
    """Fill every loop of the face set (V, F).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        The kept faces; each loop is a cycle of their singular edges.
    loops : list of (k,) int64
        From :func:`meshfix.extract.exact.holes.hole_loops`.
    sheet : Boundary
        The input's singular edges, whose Ω ≡ 2π level set the fills lie on.
    mode : {"sheet", "fair"}

    Returns
    -------
    Fills

    Raises
    ------
    MeshError
        When a loop cannot be triangulated or its vertices cannot be put on the sheet.
    """
    V = np.ascontiguousarray(V, np.float64)
    n = len(V)
    if not loops:
        z = np.zeros((0, 3), np.int64)
        return Fills(V=V, F=z, loop_of_face=np.zeros(0, np.int64), interior=np.zeros(0, np.int64),
                     report={"loops": 0, "faces": 0, "interior_vertices": 0})
    edges = _edge_set(F, n)
    slits = sum(bool(_loop_edges(V, loop).min() <= SLIT_TOLERANCE * _loop_edges(V, loop).max()) for loop in loops)
    if slits:  # two copies of one point (sheets, CGAL's rounding) next to each other: a fill has zero area
        raise MeshError(f"{slits} of {len(loops)} loops have an edge of zero length (a slit between "
                        "two sheets, which a fill would close with zero-area triangles)")
    # built once for both builds: the kept faces' w, and the disks of the loops not rebuilt planar (a
    # disk that is not planar depends only on its loop and the kept edges)
    kept_w, disks = _Lazy(lambda: _fast_winding(V, F)), {}
    crossings = _Crossings()
    first = _fill_all(V, F, loops, sheet, mode, n, edges, frozenset(), kept_w, disks, crossings)
    cross_first = _fill_crossings(first, F, n, crossings)  # once per build: both checks read it
    poor = _poor_loops(first, F, loops, n, cross_first)
    if not poor:
        return first
    best, planar = first, frozenset()
    try:
        second = _fill_all(V, F, loops, sheet, mode, n, edges, frozenset(poor), kept_w, disks, crossings)
    except MeshError:
        second = None
    if second is not None and (_badness(second, loops, _fill_crossings(second, F, n, crossings))
                               < _badness(first, loops, cross_first)):
        best, planar = second, frozenset(poor)
    best.report.update(planar_fills=len(planar), surface_fills=0)
    # the loops still poor: their fill re-meshed in its own conformal map (a loop whose projection
    # squeezes its corners, or folds, is simple and keeps its angles on a surface it bounds)
    still, surfaces = _poor_loops(best, F, loops, n, _fill_crossings(best, F, n, crossings)), {}
    for _ in range(SURFACE_ROUNDS):  # each round re-meshes the last round's fill, which is smoother
        # (not a provisional fill: it may cross, and the second arrangement pass trims it)
        settled = set(still) - set(best.loop_of_face[best.provisional].tolist())
        disks_now = {li: d for li in sorted(settled) if (d := _fill_disk(best, li, loops[li])) is not None}
        if not disks_now:
            break
        better = None
        for bound in SURFACE_ANGLES:  # the lift costs a loop more or less of the bound: the best of a few
            new = {li: (*d, bound) for li, d in disks_now.items()}
            try:
                third = _fill_all(V, F, loops, sheet, mode, n, edges, planar - set(surfaces) - set(new), kept_w,
                                  disks, crossings, {**surfaces, **new})
            except MeshError:
                continue
            if _surface_better(third, best if better is None else better[0], sorted(new), F, n, crossings):
                better = third, new
                if not _poor_loops(third, F, loops, n, _fill_crossings(third, F, n, crossings)) & set(new):
                    break  # these loops are fine now: no other bound is needed
        if better is None:
            break
        surfaces.update(better[1])
        best = better[0]
        best.report.update(planar_fills=len(planar - set(surfaces)), surface_fills=len(surfaces))
        still = _poor_loops(best, F, loops, n, _fill_crossings(best, F, n, crossings))
    best.report.update(poor_loops=len(still))
    return best


def _surface_better(fills: Fills, than: Fills, remeshed, F_kept, n, crossings) -> bool:
    """Whether ``fills``, with the loops ``remeshed`` on their own surface, is better than ``than``: no
    more crossing fill faces, and a larger smallest angle over the re-meshed loops (fewer faces alone,
    which :func:`_badness` would take, is no reason to re-mesh)."""
    if len(_fill_crossings(fills, F_kept, n, crossings)) > len(_fill_crossings(than, F_kept, n, crossings)):
        return False

    def smallest(f):
        return _min_angles(f.V, f.F[np.isin(f.loop_of_face, remeshed)]).min()

    return bool(smallest(fills) > smallest(than))


def _fill_disk(fills: Fills, li, loop):
    """The fill of one loop as its own disk (X, T), the loop's vertices first in its order; None
    where that fill is not a disk bounded by the loop alone (an annulus strip)."""
    T = fills.F[fills.loop_of_face == li]
    if len(T) == 0:
        return None
    used = np.unique(T)
    if not np.isin(loop, used).all():
        return None
    order = np.concatenate([loop, np.setdiff1d(used, loop)])
    if len(np.unique(order)) != len(order):
        return None
    local = np.full(len(fills.V), -1, np.int64)
    local[order] = np.arange(len(order))
    T = local[T]
    E = np.sort(T[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, count = np.unique(E, axis=0, return_counts=True)
    if len(order) - len(count) + len(T) != 1 or (count == 1).sum() != len(loop) or (count > 2).any():
        return None
    return fills.V[order], T


def _badness(fills: Fills, loops, crossing) -> tuple:
    """(crossing fill faces, fill faces with an angle the loop's corners do not force, fill faces):
    of two builds, the one with the smaller tuple is kept. ``crossing``: :func:`_fill_crossings`."""
    owner = fills.loop_of_face
    corner = np.array([_corner_angles(fills.V, loop).min() for loop in loops])
    thin = _min_angles(fills.V, fills.F) < np.minimum(np.radians(MIN_FILL_ANGLE), corner[owner] - 1e-9)
    return len(crossing), int(thin.sum()), len(fills.F)


def _poor_loops(fills: Fills, F_kept, loops, n, crossing) -> set:
    """Loops whose fill crosses something (itself, another fill, the kept faces around it: the fill
    faces ``crossing``, :func:`_fill_crossings`), has an
    angle below :data:`MIN_FILL_ANGLE` where the loop's own corners are not that sharp, or, when the
    fills have more than ``FACE_SLACK`` × the kept faces + ``MAX_FACES_PER_EDGE`` × the loop edges
    triangles in all (the output would exceed 1.3 × its faces in + 2 × its boundary edges), more
    than :data:`MAX_FACES_PER_EDGE` triangles per loop edge."""
    if len(fills.F) == 0:
        return set()
    owner = fills.loop_of_face
    poor = set(owner[crossing].tolist())
    corner = np.array([_corner_angles(fills.V, loop).min() for loop in loops])
    angle = _min_angles(fills.V, fills.F)
    thin = angle < np.minimum(np.radians(MIN_FILL_ANGLE), corner[owner] - 1e-9)
    poor |= set(owner[thin].tolist())
    count = np.bincount(owner, minlength=len(loops))
    sizes = np.array([len(loop) for loop in loops])
    if len(fills.F) > FACE_SLACK * len(F_kept) + MAX_FACES_PER_EDGE * sizes.sum():
        poor |= set(np.flatnonzero(count > MAX_FACES_PER_EDGE * sizes).tolist())
    return poor


def _fill_crossings(fills: Fills, F_kept, n, crossings) -> np.ndarray:
    """The fill faces that cross another fill face or a kept face around the fills (:func:`_crossing_faces`)."""
    return _crossing_faces(fills.V, F_kept, fills.F, n, crossings) if len(fills.F) else np.zeros(0, np.int64)


def _crossing_faces(V, F_kept, F_fill, n, crossings) -> np.ndarray:
    """Fill faces (indices into F_fill) that cross another fill face or a kept face around the fills
    (``crossings``: :class:`_Crossings`)."""
    sub = np.concatenate([F_fill, _ring(F_kept, F_fill, n)])
    used = np.unique(sub)
    local = np.zeros(len(V), np.int64)
    local[used] = np.arange(len(used))
    P = crossings(V[used], local[sub]).ravel()
    return np.unique(P[P < len(F_fill)])


class _Crossings:
    """:func:`meshfix.extract.intersections.crossing_pairs` (the exact test), kept by its arrays'
    content for one :func:`fill_loops`: the last check of :func:`relax_on_sheet` and the checks of
    the build it ends (:func:`_fill_crossings`, ``fair``'s start in :func:`_crossing_patches`) are
    often the same fills and ring, the same arrays."""

    def __init__(self):
        self._seen = {}

    def __call__(self, V, F):
        from meshfix.extract.intersections import crossing_pairs

        V = np.ascontiguousarray(V, np.float64)
        F = np.ascontiguousarray(F, np.int64)
        key = (V.shape, F.shape, hashlib.blake2b(V.tobytes()).digest(), hashlib.blake2b(F.tobytes()).digest())
        if key not in self._seen:
            self._seen[key] = crossing_pairs(V, F)
        return self._seen[key]


def _fill_all(V, F, loops, sheet, mode, n, edges, planar_loops, kept_w, disks, crossings, surfaces=None) -> Fills:
    """:func:`fill_loops` with one construction: loops in ``surfaces`` (by loop, a disk (X, T) it bounds
    and an angle bound) by :func:`~meshfix.extract.exact.conformal.surface_triangulation` over that disk,
    loops in ``planar_loops`` by :func:`~meshfix.extract.exact.triangulate.planar_triangulation` where it
    applies, the rest by the least-area triangulation refined. ``kept_w()`` is :func:`_fast_winding` of
    the kept faces (V, F); ``disks`` keeps, by loop, the refined disks already made (a copy of each is
    used); ``crossings``: :class:`_Crossings`."""
    patches, chords = [], np.zeros(0, np.int64)
    surfaces = surfaces or {}
    for li, loop in enumerate(loops):  # loops that share vertices: no chord of one fill is used by another
        if li in planar_loops or li in surfaces:
            patches.append(_patch(V, n, edges, [loop], [li], planar=li in planar_loops, taken=chords,
                                  surface=surfaces.get(li)))
        else:  # ``taken`` applies to planar disks only
            if li not in disks:
                disks[li] = _patch(V, n, edges, [loop], [li])
            patches.append(copy.deepcopy(disks[li]))
        chords = np.union1d(chords, _chords(patches[-1], n))
    VV, FF, interior, owner, group, radius, spacing, planar = _assemble(V, patches)
    stats = {"annulus_fills": 0, "off_sheet_fills": 0}
    face_patch = np.repeat(np.arange(len(patches)), [len(p["T"]) for p in patches])
    if len(interior):
        X, st, ok = project_to_sheet(VV, FF, interior, sheet, radius, strict=False,
                                     normals=_directions(VV, FF, interior, group, patches, sheet))
        # Ω ≡ 2π (mod 4π) also holds where w = −1/2 or 3/2: check the real w of the kept faces
        # (libigl's fast winding number is within ~3e-3, far below the 1/2 that tells the branches apart)
        w_kept = kept_w()
        wrong, inside = _wrong_branch(w_kept, X, ok)
        ok[wrong] = False
        stats["wrong_branch_vertices"] = int(wrong.sum())
        stats["vertices_inside_other_parts"] = int(inside.sum())
        for g in np.unique(group[inside]):
            patches[g]["through"] = True
        failed = np.unique(group[~ok])
        if len(failed):
            patches, n_annuli = _refill(V, n, edges, loops, patches, failed, sheet, w_kept, mode)
            stats["annulus_fills"] = n_annuli
            stats["off_sheet_fills"] = sum(bool(p.get("off_sheet")) for p in patches)
            VV, FF, interior, owner, group, radius, spacing, planar = _assemble(V, patches)
        off = np.array([bool(p.get("off_sheet")) for p in patches])
        on_v = ~off[group]  # interior vertices put on the sheet
        face_patch = np.repeat(np.arange(len(patches)), [len(p["T"]) for p in patches])
        on_f = ~off[face_patch]
        stats["fills_through_other_parts"] = sum(bool(p.get("through")) for p in patches)
        if on_v.any():
            if len(failed):  # else the projection above is this one: the same vertices, directions and radii
                X, st = project_to_sheet(VV, FF[on_f], interior[on_v], sheet, radius[on_v],
                                         normals=_directions(VV, FF[on_f], interior[on_v], group[on_v], patches,
                                                             sheet))
            VV[interior[on_v]] = X
            stats.update(st)
            through = np.array([bool(p.get("through")) for p in patches])[face_patch]
            VV, FF_on, rounds = relax_on_sheet(VV, FF[on_f], interior[on_v], sheet, RELAX_SEARCH * spacing[on_v],
                                               ring=_ring(F, FF[on_f], n), kept=w_kept, may_cross=through[on_f],
                                               crossings=crossings)
            FF = FF.copy()
            FF[on_f] = FF_on
            stats["relax_rounds"] = rounds
        else:
            stats["max_sheet_error"] = None
        if mode == "fair":
            stats["sheet_error_before_fairing"] = stats.pop("max_sheet_error")
            curved = interior[~planar]
            stats["faired_fills"] = sum(not p["planar"] for p in patches)
            stats["flat_fills"] = sum(bool(p["planar"]) for p in patches)
            if len(curved):
                start = VV.copy()
                VV[curved] = fair(VV, F, FF, curved)
                # a faired fill that crosses the ring around it, or another fill, goes back to where it started
                back = _crossing_patches(VV, F, FF, face_patch, n, crossings)
                if back:
                    back -= _crossing_patches(start, F, FF, face_patch, n, crossings)
                if back:
                    undo = interior[np.isin(group, sorted(back))]
                    VV[undo] = start[undo]
                    stats["fair_reverted"] = len(back)
                # a faired fill changes the solid by the volume between it and its start on the sheet;
                # beyond a small share of the bounding box it is not {w > 1/2} any more (a balloon)
                dev = _deviation_volumes(start, VV, FF, face_patch, len(patches))
                used = np.unique(np.concatenate([F.ravel(), FF.ravel()]))
                budget = FAIR_VOLUME_SHARE * float(np.prod(np.ptp(VV[used], axis=0)))
                order = np.argsort(dev, kind="stable")
                over = order[np.cumsum(dev[order]) > budget]
                if len(over):
                    undo = interior[np.isin(group, over)]
                    VV[undo] = start[undo]
                stats["fair_kept_on_sheet"] = int(len(over))
                stats["fair_volume_change"] = float(np.delete(dev, over).sum())
    area = _areas(VV, FF)
    per = np.bincount(np.repeat(np.arange(len(patches)), [len(p["T"]) for p in patches]), weights=area,
                      minlength=len(patches))
    big = int(np.argmax(per))
    largest = {"faces": len(patches[big]["T"]), "area": float(per[big]),
               "loop_vertices": len(patches[big]["fixed"])}
    report = {"loops": len(loops), "faces": len(FF), "interior_vertices": len(interior),
              "area": float(area.sum()), "largest": largest,
              "min_angle_deg": float(np.degrees(_min_angles(VV, FF).min())) if len(FF) else None,
              "min_loop_corner_deg": float(np.degrees(min(_corner_angles(V, loop).min() for loop in loops))),
              **stats}
    prov = np.array([bool(p.get("off_sheet") or p.get("through")) for p in patches])[face_patch]
    return Fills(V=VV, F=FF, loop_of_face=owner, interior=interior, report=report, provisional=prov)


def _directions(V, T, interior, group, patches, sheet) -> np.ndarray:
    """(k, 3) :func:`~meshfix.extract.exact.sheet_projection.lift_directions`, but ∇Ω for the vertices
    of a fill re-meshed on its own surface (:func:`~meshfix.extract.exact.conformal.surface_triangulation`):
    they lie on a fill already on the sheet, where ∇Ω is the sheet's normal; the new mesh's vertex
    normals next to a loop that turns fast can run nearly along the sheet, and the search along one
    finds the sheet far from where the point was."""
    N = lift_directions(V, T, interior, group, patches)
    on = np.isin(group, [g for g, p in enumerate(patches) if p.get("construction") == "surface"])
    if on.any():
        G = sheet.gradient(V[interior[on]])
        norm = np.linalg.norm(G, axis=1, keepdims=True)
        ok = (norm[:, 0] > 0) & np.isfinite(norm[:, 0])
        G = np.where(ok[:, None], G / np.where(ok, norm[:, 0], 1.0)[:, None], N[on])
        N[on] = np.where(((G * N[on]).sum(axis=1) < 0)[:, None], -G, G)
    return N


def _chords(patch, n) -> np.ndarray:
    """Sorted keys (min · n + max) of a disk's edges between two of its loop vertices that are not loop edges."""
    k = len(patch["fixed"])
    T = np.asarray(patch["T"], np.int64)
    a, b = T.ravel(), np.roll(T, -1, axis=1).ravel()
    both = (a < k) & (b < k) & (np.abs(a - b) != 1) & (np.abs(a - b) != k - 1)
    ga, gb = patch["fixed"][a[both]], patch["fixed"][b[both]]
    return np.unique(np.minimum(ga, gb) * n + np.maximum(ga, gb))


def _patch(V, n, edges, group, ids, *, planar: bool = False, taken=None, surface=None) -> dict:
    """Triangulate and refine the fill of one loop (a disk) or of two loops (an annulus strip); with
    ``surface`` (a disk (X, T) the loop bounds, the loop first, and an angle bound), a disk is Triangle's
    quality mesh in that disk's conformal map, its points on the disk; else (or where that fails) with
    ``planar``, a disk whose loop projects simply on its plane is Triangle's quality mesh there.
    A disk uses no chord that is a kept edge (``edges``); a planar one none in ``taken`` either (sorted
    keys, the chords of fills already made: two loops that share two vertices must not both join them;
    the least-area disk is refined, which splits every chord)."""
    if len(group) == 1:
        loop = group[0]
        k = len(loop)
        P = V[loop]
        key = np.minimum.outer(loop, loop) * n + np.maximum.outer(loop, loop)
        at = np.minimum(np.searchsorted(edges, key), len(edges) - 1)  # edges is sorted (np.unique)
        forbidden = edges[at] == key if len(edges) else np.zeros(key.shape, bool)
        np.fill_diagonal(forbidden, False)
        fixed = loop
        L = np.linalg.norm(P - np.roll(P, -1, axis=0), axis=1)
        X, T = None, None
        if surface is not None:
            X, T = surface_triangulation(P, *surface[:2], forbidden if taken is None else forbidden | np.isin(key, taken),
                                         min_angle=surface[2])
        if X is not None:  # the disk's own surface: no lift along a normal (its points are near the sheet)
            sv = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
            return {"X": X, "T": T[:, ::-1], "fixed": fixed, "ids": ids, "target": float(L.mean()),
                    "radius": 0.5 * float(np.linalg.norm(P.max(axis=0) - P.min(axis=0))),
                    "planar": bool(sv[2] <= PLANAR_TOLERANCE * sv[0]), "construction": "surface"}
        if planar:
            X, T = planar_triangulation(P, forbidden if taken is None else forbidden | np.isin(key, taken))
        if X is not None:  # a simple projection: Triangle's quality mesh, graded, lifted later
            _, sv, vt = np.linalg.svd(P - P.mean(axis=0), full_matrices=False)
            return {"X": X, "T": T[:, ::-1], "normal": vt[-1], "fixed": fixed, "ids": ids, "target": float(L.mean()),
                    "radius": 0.5 * float(np.linalg.norm(P.max(axis=0) - P.min(axis=0))),
                    "planar": bool(sv[2] <= PLANAR_TOLERANCE * sv[0]), "construction": "planar"}
        T = min_area_triangulation(P, forbidden)[:, ::-1]  # the fill uses the loop's edges backwards
    else:
        A, B = group
        fixed = np.concatenate([A, B])
        P = V[fixed]
        T = annulus_triangulation(V[A], V[B])
        L = np.concatenate([np.linalg.norm(V[A] - np.roll(V[A], -1, axis=0), axis=1),
                            np.linalg.norm(V[B] - np.roll(V[B], -1, axis=0), axis=1)])
        k = len(fixed)
    target = float(L.mean())
    X, T = refine_patch(P, T, k, target)
    sv = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    return {"X": X, "T": T, "fixed": fixed, "ids": ids, "target": target,
            "radius": 0.5 * float(np.linalg.norm(P.max(axis=0) - P.min(axis=0))),
            "planar": bool(sv[2] <= PLANAR_TOLERANCE * sv[0])}


def _assemble(V, patches):
    """The patches on one vertex array: (VV, FF, interior, owner, group, radius, spacing, planar)."""
    n = len(V)
    new_X, faces, owner, interior, group, radius, spacing, planar = [], [], [], [], [], [], [], []
    nxt = n
    for gi, p in enumerate(patches):
        k = len(p["fixed"])
        extra = len(p["X"]) - k
        glob = np.concatenate([p["fixed"], nxt + np.arange(extra)])
        new_X.append(p["X"][k:])
        faces.append(glob[p["T"]])
        owner.append(np.full(len(p["T"]), p["ids"][0]))
        interior.append(glob[k:])
        group.append(np.full(extra, gi))
        radius.append(np.full(extra, p["radius"]))
        spacing.append(np.full(extra, p["target"]))
        planar.append(np.full(extra, p["planar"]))
        nxt += extra
    cat = np.concatenate
    return (cat([V, *new_X]), cat(faces), cat(interior), cat(owner), cat(group), cat(radius),
            cat(spacing), cat(planar).astype(bool))


def _crossing_patches(V, F_kept, F_fill, face_patch, n, crossings) -> set:
    """Patches whose fill faces cross another fill or a kept face around the fills (exact test)."""
    return set(face_patch[_crossing_faces(V, F_kept, F_fill, n, crossings)].tolist())


def _deviation_volumes(X0, X1, T, face_patch, n_patches) -> np.ndarray:
    """(n_patches,) volume between each patch at X0 and at X1 (same triangles): the sum of the
    triangles' prism volumes, each taken positive."""
    a, b, c = X0[T[:, 0]], X0[T[:, 1]], X0[T[:, 2]]
    a1, b1, c1 = X1[T[:, 0]], X1[T[:, 1]], X1[T[:, 2]]

    def tet(p, q, r, s):
        return np.einsum("ij,ij->i", q - p, np.cross(r - p, s - p)) / 6.0

    prism = np.abs(tet(a, b, c, a1) + tet(b, c, a1, b1) + tet(c, a1, b1, c1))
    return np.bincount(face_patch, weights=prism, minlength=n_patches)


def _corner_angles(V, loop) -> np.ndarray:
    """(k,) the angle at each corner of a loop between its two loop edges, in radians (3D)."""
    P = V[loop]
    u, v = np.roll(P, 1, axis=0) - P, np.roll(P, -1, axis=0) - P
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), (u * v).sum(axis=1))


def _loop_edges(V, loop) -> np.ndarray:
    return np.linalg.norm(V[loop] - V[np.roll(loop, -1)], axis=1)


def _wrong_branch(w_kept, X, ok) -> tuple[np.ndarray, np.ndarray]:
    """Vertices put on Ω ≡ 2π where the kept faces' real w is not near 1/2.

    Returns
    -------
    wrong : (k,) bool
        w is near −1/2, −3/2, ...: another branch, not a place for the fill.
    inside : (k,) bool
        w is near 3/2, 5/2, ...: the sheet runs on through other closed parts (a part that pokes
        out of the hole). These stay; their fill is provisional, and the second arrangement pass
        trims it where it is inside.
    """
    wrong = np.zeros(len(X), bool)
    inside = np.zeros(len(X), bool)
    idx = np.flatnonzero(ok)
    if len(idx):
        w = w_kept(X[idx]) - 0.5
        k = np.round(w)
        on = np.abs(w - k) <= BRANCH_TOLERANCE
        wrong[idx[~on | (k < 0)]] = True
        inside[idx[on & (k > 0)]] = True
    return wrong, inside


def _refill(V, n, edges, loops, patches, failed, sheet, w_kept, mode):
    """New patches for the loops ``failed`` whose disks miss the w = 1/2 sheet.

    A loop whose disk misses the sheet may bound, with another such loop, one annulus-shaped
    hole (a lid's gap, two sides of a slit): loops whose centroids are mutual nearest neighbours
    are filled with a strip between them, kept when the strip's vertices all reach the sheet.
    The loops left over are an error for ``sheet``; for ``fair`` they keep their disks, marked
    ``off_sheet``, and :func:`fair` alone places them (Liepa's fill, from the refined disk).

    Returns
    -------
    patches : list of dict
    annuli : int
    """
    failed = [int(g) for g in failed]
    keep = [p for i, p in enumerate(patches) if i not in set(failed)]
    left = set(failed)
    annuli = 0
    for a, b in mutual_nearest([loops[g] for g in failed], V):
        ga, gb = failed[a], failed[b]
        if not _facing(V[loops[ga]], V[loops[gb]]):
            continue  # two holes side by side (in one wall): a strip between them would cover the wall
        strip = _patch(V, n, edges, [loops[ga], loops[gb]], [ga, gb])
        VV, FF, interior, _, _, radius, _, _ = _assemble(V, [strip])
        if len(interior):
            X, _, ok = project_to_sheet(VV, FF, interior, sheet, radius, strict=False)
            wrong, inside = _wrong_branch(w_kept, X, ok)
            if not ok.all() or wrong.any():
                continue
            strip["through"] = bool(inside.any())
        keep.append(strip)
        left -= {ga, gb}
        annuli += 1
    if left and mode != "fair":
        raise MeshError(f"{len(left)} of {len(loops)} loops could not be filled on the w = 1/2 sheet "
                        "(their fill vertices miss it, and they pair into no annulus)")
    for g in sorted(left):
        keep.append(dict(patches[g], off_sheet=True))
    return keep, annuli


def _facing(PA, PB) -> bool:
    """Whether two loops face each other, as the two rims of one annulus-shaped hole do (a lid's gap,
    a tube's two ends): seen along the normal of PA's best-fit plane, the centroid of one lies inside
    the other."""
    mid = PA.mean(axis=0)
    _, _, vt = np.linalg.svd(PA - mid, full_matrices=False)
    QA, QB = (PA - mid) @ vt[:2].T, (PB - mid) @ vt[:2].T
    return _inside(QA, QB.mean(axis=0)) or _inside(QB, QA.mean(axis=0))


def _inside(Q, q) -> bool:
    """Whether the 2D point q is inside the closed polygon Q (crossings of a ray along +x)."""
    A, B = Q, np.roll(Q, -1, axis=0)
    up = (A[:, 1] > q[1]) != (B[:, 1] > q[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        x = A[:, 0] + (q[1] - A[:, 1]) * (B[:, 0] - A[:, 0]) / (B[:, 1] - A[:, 1])
    return bool(np.count_nonzero(up & (x > q[0])) % 2)


class _Lazy:
    """``make()``'s value, made at the first call and kept."""

    def __init__(self, make):
        self._make, self._value = make, None

    def __call__(self):
        if self._value is None:
            self._value = self._make()
        return self._value


def _fast_winding(V, F):
    """w of (V, F) at points, libigl's fast winding number with its tree built once (a callable)."""
    import igl

    bvh = igl.FastWindingNumberBVH()
    bvh.init(np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64))

    def w(Q):
        Q = np.ascontiguousarray(Q, np.float64).reshape(-1, 3)
        return np.asarray(bvh.winding_number(Q)) if len(Q) else np.zeros(0)

    return w


def _ring(F_kept, F_fill, n) -> np.ndarray:
    """The kept faces with a corner on a fill."""
    on = np.zeros(n, bool)
    fv = F_fill.ravel()
    on[fv[fv < n]] = True
    return F_kept[on[F_kept].any(axis=1)]


def _edge_set(F, n) -> np.ndarray:
    E = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    return np.unique(np.minimum(E[:, 0], E[:, 1]) * n + np.maximum(E[:, 0], E[:, 1]))


def _min_angles(V, T) -> np.ndarray:
    """(t,) smallest corner angle of each triangle, in radians."""
    out = np.full(len(T), np.pi)
    for j in range(3):
        p, a, b = V[T[:, j]], V[T[:, (j + 1) % 3]], V[T[:, (j + 2) % 3]]
        u, v = a - p, b - p
        ang = np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), (u * v).sum(axis=1))
        out = np.minimum(out, ang)
    return out
