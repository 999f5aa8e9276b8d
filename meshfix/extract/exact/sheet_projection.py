"""Hole-fill vertices onto the w = 1/2 sheet: the level set Ω ≡ 2π (mod 4π) of the input's solid angle.

:func:`sheet_boundary` builds the angle-valued winding number of the kept faces' boundary (the cone
apexes off each loop's plane, DESIGN.md §7); :func:`project_to_sheet` moves each interior vertex of a
fill along its normal onto the sheet, by a sampled search over ± half the loop's diameter and
bisection on Ω − 2π, with Newton steps along ∇Ω (Biot–Savart) where the search finds no crossing;
:func:`relax_on_sheet` flips, smooths and re-projects the vertices so the fill stays free of folds.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from meshfix.errors import MeshError
from meshfix.extract.threads import threads_for
from meshfix.geometry import vertex_normals
from meshfix.winding.angle_valued import Boundary, boundary


NEAR_SEARCH_DIVISOR = 8.0
"""The first search along each normal covers ± (search radius / this); misses get the full radius."""


SEARCH_SAMPLES = 32
"""Points along each vertex normal searched for a sign change of Ω - 2π."""


BISECTIONS = 60
"""Bisection steps on a bracketed crossing."""


SHEET_TOLERANCE = 1e-8
"""A projected vertex is on the sheet when |Ω - 2π| is below this (|w - 1/2| < 8e-10)."""


NEWTON_STEPS = 30
"""Newton steps along ∇Ω for vertices the normal search misses."""


RELAX_NEWTON_STEPS = 8
"""Newton steps along the normal that put a relaxed vertex (near the sheet already) back on it."""


RELAX_ROUNDS = 2
"""Rounds of flips, smoothing and re-projection on the sheet (:func:`relax_on_sheet`)."""


RELAX_MAX_ROUNDS = 8
"""More rounds are run, up to this many, while fills cross each other or the ring around them."""


BRANCH_TOLERANCE = 0.25
"""A projected vertex is on the w = 1/2 branch of Ω ≡ 2π when the real w there is within this of 1/2."""


APEX_OFFSET = 1.0
"""Each loop's cone apex sits this many loop radii off the loop's best-fit plane."""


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


def lift_directions(V, T, interior, group, patches) -> np.ndarray:
    """(k, 3) the direction each interior vertex is searched along for the sheet: the plane's normal
    for a planar construction (its mesh lifts as a height field, keeping its angles), else the
    patch's vertex normal."""
    N = vertex_normals(V, T)[interior]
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
    N = vertex_normals(V, T)[interior] if normals is None else np.asarray(normals, np.float64)  # (k, 3)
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
                   max_rounds: int = RELAX_MAX_ROUNDS, may_cross=None, crossings=None):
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
    the second arrangement pass trims). ``crossings`` (V, F) → (k, 2) pairs runs that test
    (:func:`~meshfix.extract.intersections.crossing_pairs` by default; the fill keeps its answers).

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

    crossings = crossing_pairs if crossings is None else crossings
    V = V.copy()
    ring = np.zeros((0, 3), np.int64) if ring is None else ring
    done = 0
    for done in range(1, max_rounds + 1):
        before = V[interior].copy()
        T = flip_patch(V, T, interior)
        moved = laplacian_smooth(V, T, None, 1, free=interior)
        V[interior] = moved[interior]
        N = vertex_normals(V, T)[interior]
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
            P = crossings(V[used], local[sub])
            if may_cross is not None and len(P):
                P = P[~np.r_[may_cross, np.zeros(len(ring), bool)][P].any(axis=1)]
            if len(P) == 0:
                break
    return V, T, done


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
