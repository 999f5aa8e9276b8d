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
less, or as little and with fewer such loops (``planar_fills`` in the report).

Where a loop's disk misses the sheet (the sheet there is not a disk on that
loop), two such loops whose centroids are mutual nearest neighbours get one
annulus strip between them, kept when it reaches the sheet. Loops left over
are an error for ``sheet``; ``fair`` keeps their refined disks (``off_sheet_fills``)
and fairs them from there, which is Liepa's fill. Such a fill may cross kept
faces; :func:`meshfix.extract.exact.pipeline.second_pass` then arranges the
closed result again.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from meshfix.errors import MeshError
from meshfix.extract.exact.refine import refine_patch
from meshfix.extract.exact.triangulate import min_area_triangulation, planar_triangulation
from meshfix.extract.threads import threads_for
from meshfix.geometry import face_areas as _areas
from meshfix.winding.fill import Boundary, boundary

SEARCH_SAMPLES = 32

BRANCH_TOLERANCE = 0.25
"""A projected vertex is on the w = 1/2 branch of Ω ≡ 2π when the real w there is within this of 1/2."""

NEAR_SEARCH_DIVISOR = 8.0
"""The first search along each normal covers ± (search radius / this); misses get the full radius."""
"""Points along each vertex normal searched for a sign change of Ω - 2π."""

BISECTIONS = 60
"""Bisection steps on a bracketed crossing."""

SHEET_TOLERANCE = 1e-8
"""A projected vertex is on the sheet when |Ω - 2π| is below this (|w - 1/2| < 8e-10)."""

NEWTON_STEPS = 30
"""Newton steps along ∇Ω for vertices the normal search misses."""

RELAX_NEWTON_STEPS = 8
"""Newton steps along the normal that put a relaxed vertex (near the sheet already) back on it."""

PLANAR_TOLERANCE = 1e-9
"""``fair`` leaves a loop flat (on its sheet, which is then its plane) when the loop's thickness off its
best-fit plane is below this fraction of its size: fairing a planar hole against tangent continuity
with the walls around it (a box with its bottom missing) bulges it."""

RELAX_ROUNDS = 2
"""Rounds of flips, smoothing and re-projection on the sheet (:func:`relax_on_sheet`)."""

RELAX_MAX_ROUNDS = 8
"""More rounds are run, up to this many, while fills cross each other or the ring around them."""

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

FAIR_VOLUME_SHARE = 2.5e-4
"""Faired fills may change the solid, against their fills on the sheet, by this share of the bounding
box's volume in all; fills beyond it, largest change first, stay on the sheet. The certificate's
:func:`~meshfix.extract.agreement.winding_agreement` allows 1e-3 (a fair fill on an open hemisphere
would bulge its volume by half)."""

APEX_OFFSET = 1.0
"""Each loop's cone apex sits this many loop radii off the loop's best-fit plane."""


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
        again (:func:`meshfix.extract.exact.pipeline.second_pass`): loops whose disk could not be
        put on the sheet (``fair`` only), and fills whose sheet runs on through other closed parts.
    """

    V: np.ndarray
    F: np.ndarray
    loop_of_face: np.ndarray
    interior: np.ndarray
    report: dict
    provisional: np.ndarray | None = None


def sheet_boundary(V, E, m) -> Boundary:
    """The cone construction over singular edges (E, m), with each apex off its loop's plane."""
    b = boundary(V, E, m)
    Z = b.Z.copy()
    centers = b.centers.copy()
    radii = b.radii.copy()
    areas = b.areas.copy()
    for c in range(b.n_loops):
        sel = b.component == c
        pts = np.concatenate([b.A[sel], b.B[sel]])
        mid = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - mid, full_matrices=False)
        r = max(float(np.linalg.norm(pts - mid, axis=1).max()), 1e-300)
        z = mid + APEX_OFFSET * r * vt[-1]
        Z[sel] = z
        centers[c] = z
        radii[c] = float(np.linalg.norm(pts - z, axis=1).max())
        areas[c] = float((b.m[sel] * 0.5 * np.linalg.norm(np.cross(b.A[sel] - z, b.B[sel] - z), axis=1)).sum())
    return replace(b, Z=Z, centers=centers, radii=radii, areas=areas)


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
    edges = _edge_set(F, n)
    if not loops:
        z = np.zeros((0, 3), np.int64)
        return Fills(V=V, F=z, loop_of_face=np.zeros(0, np.int64), interior=np.zeros(0, np.int64),
                     report={"loops": 0, "faces": 0, "interior_vertices": 0})
    slits = sum(bool(_loop_edges(V, loop).min() <= SLIT_TOLERANCE * _loop_edges(V, loop).max()) for loop in loops)
    if slits:  # two copies of one point (sheets, CGAL's rounding) next to each other: a fill has zero area
        raise MeshError(f"{slits} of {len(loops)} loops have an edge of zero length (a slit between "
                        "two sheets, which a fill would close with zero-area triangles)")
    first = _fill_all(V, F, loops, sheet, mode, n, edges, frozenset())
    poor = _poor_loops(first, F, loops, n)
    if not poor:
        return first
    try:
        second = _fill_all(V, F, loops, sheet, mode, n, edges, frozenset(poor))
    except MeshError:
        return first
    if _badness(second, F, loops, n) < _badness(first, F, loops, n):
        second.report.update(planar_fills=len(poor), poor_loops=len(_poor_loops(second, F, loops, n)))
        return second
    first.report.update(planar_fills=0, poor_loops=len(poor))
    return first


def _badness(fills: Fills, F_kept, loops, n) -> tuple:
    """(crossing fill faces, fill faces with an angle the loop's corners do not force, fill faces):
    of two builds, the one with the smaller tuple is kept."""
    owner = fills.loop_of_face
    corner = np.array([_corner_angles(fills.V, loop).min() for loop in loops])
    thin = _min_angles(fills.V, fills.F) < np.minimum(np.radians(MIN_FILL_ANGLE), corner[owner] - 1e-9)
    return _fill_crossings(fills, F_kept, n), int(thin.sum()), len(fills.F)


def _poor_loops(fills: Fills, F_kept, loops, n) -> set:
    """Loops whose fill crosses something (itself, another fill, the kept faces around it), has an
    angle below :data:`MIN_FILL_ANGLE` where the loop's own corners are not that sharp, or, when the
    fills have more than ``FACE_SLACK`` × the kept faces + ``MAX_FACES_PER_EDGE`` × the loop edges
    triangles in all (the output would exceed 1.3 × its faces in + 2 × its boundary edges), more
    than :data:`MAX_FACES_PER_EDGE` triangles per loop edge."""
    if len(fills.F) == 0:
        return set()
    owner = fills.loop_of_face
    P = _crossing_faces(fills.V, F_kept, fills.F, n)
    poor = set(owner[P].tolist())
    corner = np.array([_corner_angles(fills.V, loop).min() for loop in loops])
    angle = _min_angles(fills.V, fills.F)
    thin = angle < np.minimum(np.radians(MIN_FILL_ANGLE), corner[owner] - 1e-9)
    poor |= set(owner[thin].tolist())
    count = np.bincount(owner, minlength=len(loops))
    sizes = np.array([len(loop) for loop in loops])
    if len(fills.F) > FACE_SLACK * len(F_kept) + MAX_FACES_PER_EDGE * sizes.sum():
        poor |= set(np.flatnonzero(count > MAX_FACES_PER_EDGE * sizes).tolist())
    return poor


def _fill_crossings(fills: Fills, F_kept, n) -> int:
    return len(_crossing_faces(fills.V, F_kept, fills.F, n)) if len(fills.F) else 0


def _crossing_faces(V, F_kept, F_fill, n) -> np.ndarray:
    """Fill faces (indices into F_fill) that cross another fill face or a kept face around the fills."""
    from meshfix.extract.intersections import crossing_pairs

    sub = np.concatenate([F_fill, _ring(F_kept, F_fill, n)])
    used = np.unique(sub)
    local = np.zeros(len(V), np.int64)
    local[used] = np.arange(len(used))
    P = crossing_pairs(V[used], local[sub]).ravel()
    return np.unique(P[P < len(F_fill)])


def _fill_all(V, F, loops, sheet, mode, n, edges, planar_loops) -> Fills:
    """:func:`fill_loops` with one construction: loops in ``planar_loops`` by
    :func:`~meshfix.extract.exact.triangulate.planar_triangulation` where it applies, the rest by the
    least-area triangulation refined."""
    patches, chords = [], np.zeros(0, np.int64)
    for li, loop in enumerate(loops):  # loops that share vertices: no chord of one fill is used by another
        patches.append(_patch(V, n, edges, [loop], [li], planar=li in planar_loops, taken=chords))
        chords = np.union1d(chords, _chords(patches[-1], n))
    VV, FF, interior, owner, group, radius, spacing, planar = _assemble(V, patches)
    stats = {"annulus_fills": 0, "off_sheet_fills": 0}
    face_patch = np.repeat(np.arange(len(patches)), [len(p["T"]) for p in patches])
    if len(interior):
        X, st, ok = project_to_sheet(VV, FF, interior, sheet, radius, strict=False,
                                     normals=_lift_directions(VV, FF, interior, group, patches))
        # Ω ≡ 2π (mod 4π) also holds where w = −1/2 or 3/2: check the real w of the kept faces
        # (libigl's fast winding number is within ~3e-3, far below the 1/2 that tells the branches apart)
        w_kept = _fast_winding(V, F)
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
            X, st = project_to_sheet(VV, FF[on_f], interior[on_v], sheet, radius[on_v],
                                     normals=_lift_directions(VV, FF[on_f], interior[on_v], group[on_v], patches))
            VV[interior[on_v]] = X
            stats.update(st)
            through = np.array([bool(p.get("through")) for p in patches])[face_patch]
            VV, FF_on, rounds = relax_on_sheet(VV, FF[on_f], interior[on_v], sheet, RELAX_SEARCH * spacing[on_v],
                                               ring=_ring(F, FF[on_f], n), kept=w_kept, may_cross=through[on_f])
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
                back = _crossing_patches(VV, F, FF, face_patch, n)
                if back:
                    back -= _crossing_patches(start, F, FF, face_patch, n)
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


def _chords(patch, n) -> np.ndarray:
    """Sorted keys (min · n + max) of a disk's edges between two of its loop vertices that are not loop edges."""
    k = len(patch["fixed"])
    T = np.asarray(patch["T"], np.int64)
    a, b = T.ravel(), np.roll(T, -1, axis=1).ravel()
    both = (a < k) & (b < k) & (np.abs(a - b) != 1) & (np.abs(a - b) != k - 1)
    ga, gb = patch["fixed"][a[both]], patch["fixed"][b[both]]
    return np.unique(np.minimum(ga, gb) * n + np.maximum(ga, gb))


def _patch(V, n, edges, group, ids, *, planar: bool = False, taken=None) -> dict:
    """Triangulate and refine the fill of one loop (a disk) or of two loops (an annulus strip); with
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


def _crossing_patches(V, F_kept, F_fill, face_patch, n) -> set:
    """Patches whose fill faces cross another fill or a kept face around the fills (exact test)."""
    return set(face_patch[_crossing_faces(V, F_kept, F_fill, n)].tolist())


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
    for a, b in _mutual_nearest([loops[g] for g in failed], V):
        ga, gb = failed[a], failed[b]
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


def _mutual_nearest(loops, V) -> list[tuple[int, int]]:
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


def _lift_directions(V, T, interior, group, patches) -> np.ndarray:
    """(k, 3) the direction each interior vertex is searched along for the sheet: the plane's normal
    for a planar construction (its mesh lifts as a height field, keeping its angles), else the
    patch's vertex normal."""
    N = _vertex_normals(V, T)[interior]
    for g, p in enumerate(patches):
        if p.get("normal") is not None:
            N[group == g] = p["normal"]
    return N


def project_to_sheet(V, T, interior, sheet: Boundary, R, *, strict: bool = True, normals=None):
    """Move the vertices ``interior`` of the fill (V, T) along its normals onto Ω ≡ 2π.

    Parameters
    ----------
    V : (n, 3) float64
    T : (t, 3) int64
    interior : (k,) int64
    sheet : Boundary
    R : (k,) float64
        Search radius along the normal (half the diameter of the vertex's loop).
    normals : (k, 3) float64, optional
        Search directions; the vertex normals of (V, T) by default.

    Returns
    -------
    X : (k, 3) float64
        The projected positions.
    stats : dict
        ``max_sheet_error`` (max |w − 1/2| over the projected vertices), ``newton_vertices``.

    Raises
    ------
    MeshError
        When a vertex ends off the sheet.
    """
    N = _vertex_normals(V, T)[interior] if normals is None else np.asarray(normals, np.float64)  # (k, 3)
    R = np.asarray(R, np.float64)
    # (Newton along the normal from the smoothed patch stalls: Ω is far from linear there)
    # a close search first (fine samples near the patch, where the sheet is nearly always), then the
    # full radius for the vertices it misses
    out, stats = _search_to_sheet(V[interior], N, sheet, R / NEAR_SEARCH_DIVISOR, False)
    miss = np.flatnonzero(~stats["off_sheet"])
    if len(miss):
        X2, st2 = _search_to_sheet(V[interior][miss], N[miss], sheet, R[miss], strict)
        out[miss] = X2
        stats["off_sheet"][miss] = st2["off_sheet"]
        stats["newton_vertices"] = st2["newton_vertices"]
        stats["searched_twice"] = len(miss)
    err = np.abs(_omega(sheet, out) - 2 * np.pi)
    ok = stats.pop("off_sheet")  # True where the vertex is on the sheet
    stats["max_sheet_error"] = float(err[ok].max(initial=0.0) / (4 * np.pi))
    return (out, stats) if strict else (out, stats, ok)


def _search_to_sheet(X0, N, sheet: Boundary, R, strict: bool = True, *, along_gradient: bool = True):
    """Sampled search along N over ±R for a crossing of Ω ≡ 2π, regula falsi, then Newton on ∇Ω."""
    t = np.linspace(-1.0, 1.0, SEARCH_SAMPLES)
    Q = X0[:, None, :] + (R[:, None] * t[None, :])[:, :, None] * N[:, None, :]  # (k, s, 3)
    val = (_omega(sheet, Q.reshape(-1, 3)) - 2 * np.pi).reshape(len(X0), -1)  # in [-2π, 2π)
    change = (np.sign(val[:, :-1]) != np.sign(val[:, 1:])) & (np.abs(val[:, :-1]) < np.pi) & (
        np.abs(val[:, 1:]) < np.pi)
    dist = np.where(change, np.abs(0.5 * (t[:-1] + t[1:])), np.inf)
    j = np.argmin(dist, axis=1)
    found = np.isfinite(dist[np.arange(len(X0)), j])
    a = np.where(found, t[j], 0.0) * R
    b = np.where(found, t[np.minimum(j + 1, len(t) - 1)], 0.0) * R
    rows = np.arange(len(X0))
    fa = val[rows, j]
    fb = val[rows, np.minimum(j + 1, len(t) - 1)]
    x = 0.5 * (a + b)
    # Illinois regula falsi on the bracket [a, b]: superlinear, and it keeps the bracket
    live = np.flatnonzero(found)
    side = np.zeros(len(X0), np.int8)
    for _ in range(BISECTIONS):
        if len(live) == 0:
            break
        aa, bb, fA, fB = a[live], b[live], fa[live], fb[live]
        denom = fB - fA
        xm = np.where(np.abs(denom) > 0, bb - fB * (bb - aa) / np.where(denom == 0, 1, denom), 0.5 * (aa + bb))
        xm = np.clip(xm, np.minimum(aa, bb), np.maximum(aa, bb))
        fm = _omega(sheet, X0[live] + xm[:, None] * N[live]) - 2 * np.pi
        x[live] = xm
        same_a = np.sign(fm) == np.sign(fA)
        a[live] = np.where(same_a, xm, aa)
        fa[live] = np.where(same_a, fm, fA)
        b[live] = np.where(same_a, bb, xm)
        fb[live] = np.where(same_a, fB, fm)
        # Illinois: halve the value kept at the end that did not move twice in a row
        s_new = np.where(same_a, 1, -1).astype(np.int8)
        stuck = side[live] == s_new
        fb[live] = np.where(stuck & same_a, 0.5 * fb[live], fb[live])
        fa[live] = np.where(stuck & ~same_a, 0.5 * fa[live], fa[live])
        side[live] = s_new
        done = (np.abs(fm) < 0.01 * SHEET_TOLERANCE) | (np.abs(b[live] - a[live]) < 1e-15 * (1 + np.abs(xm)) * R[live])
        live = live[~done]
    X = X0 + x[:, None] * N
    miss = np.flatnonzero(~found)
    if len(miss) and along_gradient:
        # no crossing along the normal (it runs through a wrap of Ω): search along ∇Ω instead
        G = _grad(sheet, X0[miss])
        G /= np.maximum(np.linalg.norm(G, axis=1, keepdims=True), 1e-300)
        Xg, st = _search_to_sheet(X0[miss], G, sheet, R[miss], False, along_gradient=False)
        got = st["off_sheet"]
        X[miss[got]] = Xg[got]
        miss = miss[~got]
    if len(miss):
        Y = X0[miss].copy()
        for _ in range(NEWTON_STEPS):
            v = (_omega(sheet, Y) - 2 * np.pi + 2 * np.pi) % (4 * np.pi) - 2 * np.pi
            g = _grad(sheet, Y)
            d = (v / np.maximum((g * g).sum(axis=1), 1e-300))[:, None] * g
            scale = np.minimum(1.0, R[miss] / np.maximum(np.linalg.norm(d, axis=1), 1e-300))
            Y -= scale[:, None] * d  # never a step longer than the search radius
        X[miss] = Y
    err = np.abs(_omega(sheet, X) - 2 * np.pi)
    bad = err > SHEET_TOLERANCE
    if bad.any() and strict:
        raise MeshError(f"{int(bad.sum())} of {len(X)} fill vertices could not be put on the w = 1/2 sheet")
    return X, {"searched_vertices": len(X0), "newton_vertices": len(miss), "off_sheet": ~bad}


def relax_on_sheet(V, T, interior, sheet: Boundary, R, *, ring=None, kept=None, rounds: int = RELAX_ROUNDS,
                   max_rounds: int = RELAX_MAX_ROUNDS, may_cross=None):
    """Even out the fills on the sheet: Delaunay flips, a smoothing step, and a local re-projection.

    The first projection moves each vertex along its own normal, by different
    amounts; where the sheet bends away from the smoothed patch that leaves
    uneven triangles and folds. Each round flips towards Delaunay (no fold
    allowed), moves every interior vertex to the mean of its neighbours and puts
    it back on the sheet within ``R`` of there (a vertex that Newton does not settle
    there, or settles on another branch of Ω ≡ 2π by the real w of ``kept``, stays
    where it was; ``kept`` is a callable giving that w at points). After ``rounds`` rounds it goes
    on, up to ``max_rounds``, while the fills and the kept faces ``ring`` around
    them cross (the exact test of :mod:`meshfix.extract.intersections`), not counting the
    crossings of the fill triangles marked in ``may_cross`` ((t,) bool: provisional fills, which
    the second arrangement pass trims).

    Returns
    -------
    V : (n, 3) float64
    T : (t, 3) int64
        The fill triangles, possibly flipped.
    rounds : int
        Rounds run.
    """
    from meshfix.extract.exact.refine import flip_patch, laplacian_smooth
    from meshfix.extract.intersections import crossing_pairs

    V = V.copy()
    ring = np.zeros((0, 3), np.int64) if ring is None else ring
    done = 0
    for done in range(1, max_rounds + 1):
        before = V[interior].copy()
        T = flip_patch(V, T, interior)
        moved = laplacian_smooth(V, T, None, 1, free=interior)
        V[interior] = moved[interior]
        N = _vertex_normals(V, T)[interior]
        X, ok = _newton_along(V[interior], N, sheet, R, steps=RELAX_NEWTON_STEPS)
        if kept is not None:  # a Newton step may land on the w = -1/2 or 3/2 branch: not a move
            w = kept(X[ok])
            ok[np.flatnonzero(ok)[np.abs(w - 0.5) > BRANCH_TOLERANCE]] = False
        V[interior[ok]] = X[ok]
        V[interior[~ok]] = before[~ok]  # the rest stay where they were, on the sheet
        if done >= rounds:
            sub = np.concatenate([T, ring])
            used = np.unique(sub)
            local = np.zeros(len(V), np.int64)
            local[used] = np.arange(len(used))
            P = crossing_pairs(V[used], local[sub])
            if may_cross is not None and len(P):
                P = P[~np.r_[may_cross, np.zeros(len(ring), bool)][P].any(axis=1)]
            if len(P) == 0:
                break
    return V, T, done


def fair(V, F_kept, F_fill, interior) -> np.ndarray:
    """Bi-Laplacian (umbrella) positions of the fills' interior vertices, loop and ring fixed.

    Returns
    -------
    X : (k, 3) float64
    """
    n = len(V)
    fill_v = np.unique(F_fill)
    inner = np.zeros(n, bool)
    inner[interior] = True
    loop = fill_v[~inner[fill_v]]
    on_loop = np.zeros(n, bool)
    on_loop[loop] = True
    ring = F_kept[on_loop[F_kept].any(axis=1)]  # kept faces around the loops
    T = np.concatenate([F_fill, ring])
    E = T[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    A = scipy.sparse.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    A = ((A + A.T) > 0).astype(np.float64)
    deg = np.asarray(A.sum(axis=1)).ravel()
    rows = np.flatnonzero(inner | on_loop)
    L = (scipy.sparse.diags(1.0 / np.maximum(deg, 1)) @ A - scipy.sparse.eye(n)).tocsr()
    Lr = scipy.sparse.csr_matrix((L[rows].data, L[rows].indices, L[rows].indptr), shape=(len(rows), n))
    sel = scipy.sparse.csr_matrix((np.ones(len(rows)), (rows, np.arange(len(rows)))), shape=(n, len(rows)))
    M = (L[interior] @ sel) @ Lr  # (k, n): the bi-Laplacian rows of the interior vertices
    M = M.tocsc()
    free = np.zeros(n, bool)
    free[interior] = True
    fixed = np.flatnonzero(~free)
    Mi = M[:, interior]
    rhs = -(M[:, fixed] @ V[fixed])
    X = scipy.sparse.linalg.splu(Mi.tocsc()).solve(rhs)
    return np.asarray(X)


def _fast_winding(V, F):
    """w of (V, F) at points, libigl's fast winding number with its tree built once (a callable)."""
    import igl

    bvh = igl.FastWindingNumberBVH()
    bvh.init(np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64))

    def w(Q):
        Q = np.ascontiguousarray(Q, np.float64).reshape(-1, 3)
        return np.asarray(bvh.winding_number(Q)) if len(Q) else np.zeros(0)

    return w


def _omega(sheet: Boundary, Q) -> np.ndarray:
    """Ω mod 4π at Q, on one thread for small batches (:mod:`meshfix.extract.threads`)."""
    with threads_for(len(Q) * sheet.n_edges):
        return sheet.solid_angle(Q)


def _grad(sheet: Boundary, Q) -> np.ndarray:
    with threads_for(len(Q) * sheet.n_edges):
        return sheet.gradient(Q)


def _newton_along(X0, N, sheet: Boundary, R, steps: int = NEWTON_STEPS):
    """Newton on t ↦ Ω(X0 + tN) − 2π from t = 0, |t| ≤ R; returns (X, converged)."""
    t = np.zeros(len(X0))
    ok = np.zeros(len(X0), bool)
    live = np.arange(len(X0))
    for _ in range(steps):
        if len(live) == 0:
            break
        X = X0[live] + t[live, None] * N[live]
        v = (_omega(sheet, X) + 2 * np.pi) % (4 * np.pi) - 2 * np.pi  # Ω − 2π, wrapped to [−2π, 2π)
        conv = np.abs(v) < 0.01 * SHEET_TOLERANCE
        ok[live[conv]] = True
        live, v, X = live[~conv], v[~conv], X[~conv]
        if len(live) == 0:
            break
        d = (_grad(sheet, X) * N[live]).sum(axis=1)
        step = -v / np.where(np.abs(d) > 0, d, np.inf)
        t[live] = np.clip(t[live] + step, -R[live], R[live])
    return X0 + t[:, None] * N, ok


def _ring(F_kept, F_fill, n) -> np.ndarray:
    """The kept faces with a corner on a fill."""
    on = np.zeros(n, bool)
    fv = F_fill.ravel()
    on[fv[fv < n]] = True
    return F_kept[on[F_kept].any(axis=1)]


def _edge_set(F, n) -> np.ndarray:
    E = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    return np.unique(np.minimum(E[:, 0], E[:, 1]) * n + np.maximum(E[:, 0], E[:, 1]))


def _vertex_normals(V, T) -> np.ndarray:
    Nf = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])  # area-weighted
    N = np.zeros_like(V)
    for j in range(3):
        np.add.at(N, T[:, j], Nf)
    return N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)


def _min_angles(V, T) -> np.ndarray:
    """(t,) smallest corner angle of each triangle, in radians."""
    out = np.full(len(T), np.pi)
    for j in range(3):
        p, a, b = V[T[:, j]], V[T[:, (j + 1) % 3]], V[T[:, (j + 2) % 3]]
        u, v = a - p, b - p
        ang = np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), (u * v).sum(axis=1))
        out = np.minimum(out, ang)
    return out
