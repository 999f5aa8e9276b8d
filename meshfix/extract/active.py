"""Sparse active cells: cells a face overlaps, plus cells a fill surface may cross.

A cell can hold part of the level set w = 1/2 only if a face of the mesh
overlaps it (w jumps there) or if the angle-valued winding number Ω mod 4π can
equal 2π inside it (a fill surface, DESIGN.md §1). The second possibility is
ruled out, coarse blocks first, by any of three certificates over the ball
around a block (DESIGN.md §3, §2):

- the area bound ``Σ_i A_i / (|x − c_i| − r_i − r)² < 2π`` on the cones, which
  is rigorous: |Ω_C| < 2π means Ω ≢ 2π (mod 4π);
- the Harnack safe radius of (Ω − 2π) mod 4π at the block's centre
  (Gillespie et al. 2024), with lower bound ``−4π·HARNACK_SAFETY``;
- a slope bound, which is rigorous: by Biot–Savart
  |∇Ω| ≤ Σ_e |m_e|·min(|e|/g², 2/g), g = d_e − r, on the ball
  (:meth:`meshfix.winding.Boundary.ball_bounds`), so Ω stays off 2π (mod 4π)
  while its distance to it exceeds r times that bound. Near ∂M it clears cells
  about 5× closer to the curve than Harnack's radius does (ρ ≈ 0.1·R there);
  the 2/g term matters next to long edges, where |e|/g² alone is far too big
  (on thingi10k 52863 at N = 256 it clears 96% of the cells |e|/g² left), and
  opposite collinear edges (T-junction cracks) cancel in it
  (:mod:`meshfix.winding.cracks`; 44k → 13k fill cells there).

With several boundary loops, every block first goes through a pass of the same
certificates on Ω known to ±ε: the clusters of loops near the block exactly, the
far ones by their dipole or quadrupole expansions with certified remainders
(:mod:`meshfix.winding.edge_tree`), at O(log L + near edges) a block. Of the
blocks it leaves, only those an exact pass could still clear (:func:`_clear_near_far`)
go through the exact pass over all edges; on spot with 50 hole centres at N = 256
that is 4k of 255k blocks, against 276k of 283k with the exact pass alone.

Cells overlapping a face are found by a triangle–box separating-axis test
(Akenine-Möller 2001) over the columns of the face's dominant axis, so a big
face costs its area in cells, never its bounding box.
"""

from __future__ import annotations

import functools

import numpy as np

from meshfix.extract.grid import Grid
from meshfix.extract.threads import threads_for
from meshfix.jit import njit, prange
from meshfix.trace.steps import harnack_fraction_3d
from meshfix.winding.edge_tree import near_far_bounds

TWO_PI = 2.0 * np.pi
FOUR_PI = 4.0 * np.pi

AREA_MARGIN = 1e-3
"""A block is fill-free by the area bound when the bound is below 2π·(1 - AREA_MARGIN)."""

SLOPE_MARGIN = 1.0 + 1e-9
"""The slope bound clears a ball when Ω's distance to 2π exceeds r·bound times this (rounding)."""

HARNACK_SAFETY = 1.0
"""k in the Harnack lower bound c = -4π·k (DESIGN.md §2); larger is more conservative."""

FAR_FIELD_REMAINDER = 0.02
"""Far clusters (or subtrees) may leave Ω uncertain by this much each in the near/far pass; the
blocks it does not clear and an exact pass still could go to the exact pass over all edges.
(Measured on spot with 50 and 100 hole centres at N = 256, one thread: 0.25 left 28k and 129k
blocks to the exact pass, 0.44 s and 2.4 s in all; 0.02 left 4k and 17k, 0.44 s and 1.9 s;
0.01 left 2k and 10k, but its near/far pass cost more than that saved, 0.47 s and 2.1 s.)"""

FAR_FIELD_MAX_NEAR = 0.3
"""The near/far pass runs on a level only if a sample of its blocks keeps fewer than this fraction
of the edges near (its cost per near edge is about 2.5 times the exact pass's per edge, whose long
loops vectorize; with clusters of single loops, spot with 100 hole centres keeps 17% near at the
finest level)."""

FAR_FIELD_SAMPLE = 256
"""Blocks sampled per level for that decision."""

BOX_INFLATE = 1e-7
"""Cells are inflated by this fraction of h in the overlap test, so round-off never drops a face."""


# --- faces ------------------------------------------------------------------


def face_cells(V, F, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Every (face, cell) pair where the triangle overlaps the closed (slightly inflated) cell.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    grid : Grid

    Returns
    -------
    face : (p,) int64
    cell : (p,) int64
        Linear cell index of each pair. Zero-area faces carry no solid angle and are skipped.
    """
    T = np.ascontiguousarray(V[F], dtype=np.float64)  # (m, 3, 3)
    shape = np.asarray(grid.shape, dtype=np.int64)
    counts = _face_cells(T, grid.origin, grid.h, shape, np.zeros(0, np.int64), np.zeros(0, np.int64), False)
    total = int(counts.sum())
    off = np.zeros(len(F) + 1, np.int64)
    np.cumsum(counts, out=off[1:])
    cell = np.empty(total, np.int64)
    _face_cells(T, grid.origin, grid.h, shape, off, cell, True)
    face = np.repeat(np.arange(len(F), dtype=np.int64), counts)
    return face, cell


@njit(cache=True, inline="always")
def _axis_test(px, py, pz, a0, a1, a2, b0, b1, b2, c0, c1, c2, e):  # pragma: no cover - compiled
    p0 = px * a0 + py * a1 + pz * a2
    p1 = px * b0 + py * b1 + pz * b2
    p2 = px * c0 + py * c1 + pz * c2
    r = e * (abs(px) + abs(py) + abs(pz))
    return not (min(p0, min(p1, p2)) > r or max(p0, max(p1, p2)) < -r)


@njit(cache=True)
def _tri_box(T, t, cx, cy, cz, e):  # pragma: no cover - compiled
    """Separating-axis test of triangle T[t] against the cube of centre c and half-size e."""
    a0, a1, a2 = T[t, 0, 0] - cx, T[t, 0, 1] - cy, T[t, 0, 2] - cz
    b0, b1, b2 = T[t, 1, 0] - cx, T[t, 1, 1] - cy, T[t, 1, 2] - cz
    c0, c1, c2 = T[t, 2, 0] - cx, T[t, 2, 1] - cy, T[t, 2, 2] - cz
    if min(a0, min(b0, c0)) > e or max(a0, max(b0, c0)) < -e:
        return False
    if min(a1, min(b1, c1)) > e or max(a1, max(b1, c1)) < -e:
        return False
    if min(a2, min(b2, c2)) > e or max(a2, max(b2, c2)) < -e:
        return False
    f00, f01, f02 = b0 - a0, b1 - a1, b2 - a2
    f10, f11, f12 = c0 - b0, c1 - b1, c2 - b2
    f20, f21, f22 = a0 - c0, a1 - c1, a2 - c2
    n0 = f01 * f12 - f02 * f11
    n1 = f02 * f10 - f00 * f12
    n2 = f00 * f11 - f01 * f10
    if abs(n0 * a0 + n1 * a1 + n2 * a2) > e * (abs(n0) + abs(n1) + abs(n2)):
        return False
    # the nine axes e_i × f_j
    for fx, fy, fz in ((f00, f01, f02), (f10, f11, f12), (f20, f21, f22)):
        if not _axis_test(0.0, -fz, fy, a0, a1, a2, b0, b1, b2, c0, c1, c2, e):
            return False
        if not _axis_test(fz, 0.0, -fx, a0, a1, a2, b0, b1, b2, c0, c1, c2, e):
            return False
        if not _axis_test(-fy, fx, 0.0, a0, a1, a2, b0, b1, b2, c0, c1, c2, e):
            return False
    return True


@njit(parallel=True, cache=True)
def _face_cells(T, origin, h, shape, off, out, write):  # pragma: no cover - compiled
    m = T.shape[0]
    counts = np.zeros(m, np.int64)
    e = 0.5 * h * (1.0 + BOX_INFLATE)
    for t in prange(m):
        u0 = T[t, 1, 0] - T[t, 0, 0]
        u1 = T[t, 1, 1] - T[t, 0, 1]
        u2 = T[t, 1, 2] - T[t, 0, 2]
        v0 = T[t, 2, 0] - T[t, 0, 0]
        v1 = T[t, 2, 1] - T[t, 0, 1]
        v2 = T[t, 2, 2] - T[t, 0, 2]
        nrm = np.array([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0])
        if nrm[0] == 0.0 and nrm[1] == 0.0 and nrm[2] == 0.0:
            continue
        lo = np.empty(3, np.int64)
        hi = np.empty(3, np.int64)
        for k in range(3):
            mn = (min(T[t, 0, k], min(T[t, 1, k], T[t, 2, k])) - origin[k]) / h
            mx = (max(T[t, 0, k], max(T[t, 1, k], T[t, 2, k])) - origin[k]) / h
            lo[k] = max(int(np.floor(mn - BOX_INFLATE)), 0)
            hi[k] = min(int(np.floor(mx + BOX_INFLATE)), shape[k] - 1)
        # walk the columns along the dominant normal axis: cost ~ area / h²
        z = np.argmax(np.abs(nrm))
        x = (z + 1) % 3
        y = (z + 2) % 3
        pos = off[t] if write else 0
        n = 0
        idx = np.empty(3, np.int64)
        for i in range(lo[x], hi[x] + 1):
            for j in range(lo[y], hi[y] + 1):
                # range of the plane over the column's square, in cells along z
                zmin, zmax = np.inf, -np.inf
                for di in range(2):
                    for dj in range(2):
                        px = origin[x] + (i + di) * h
                        py = origin[y] + (j + dj) * h
                        pz = T[t, 0, z] - (nrm[x] * (px - T[t, 0, x]) + nrm[y] * (py - T[t, 0, y])) / nrm[z]
                        zmin = min(zmin, pz)
                        zmax = max(zmax, pz)
                k0 = max(lo[z], int(np.floor((zmin - origin[z]) / h)) - 1)
                k1 = min(hi[z], int(np.floor((zmax - origin[z]) / h)) + 1)
                for k in range(k0, k1 + 1):
                    idx[x] = i
                    idx[y] = j
                    idx[z] = k
                    cx = origin[0] + (idx[0] + 0.5) * h
                    cy = origin[1] + (idx[1] + 0.5) * h
                    cz = origin[2] + (idx[2] + 0.5) * h
                    if _tri_box(T, t, cx, cy, cz, e):
                        if write:
                            out[pos + n] = idx[0] + shape[0] * (idx[1] + shape[1] * idx[2])
                        n += 1
        counts[t] = n
    return counts


# --- fills ------------------------------------------------------------------


def harnack_radius(omega, R, *, safety: float = HARNACK_SAFETY, eps=0.0) -> np.ndarray:
    """Radius of the ball around x in which (Ω − 2π) mod 4π cannot reach 0 or 4π.

    Parameters
    ----------
    omega : (k,) float64
        Ω mod 4π at the centres.
    R : (k,) float64
        A lower bound on the distance to the singular edges (where Ω is harmonic).
    safety : float
        k in the lower bound c = −4π·k.
    eps : float or (k,) float64
        A bound on the error of ``omega`` (a far field known to ±ε, :mod:`meshfix.winding.edge_tree`):
        the radius holds for every value within ε.

    Returns
    -------
    rho : (k,) float64
        ``min(ρ(a₋), ρ(a₊))`` with ``ρ(a) = (R/2)·|a + 2 − √(a² + 8a)|`` (DESIGN.md §2), for the value
        ε closer to each target; 0 where a value within ε reaches one.
    """
    val = np.mod(np.asarray(omega) - TWO_PI, FOUR_PI)
    eps = np.asarray(eps, dtype=np.float64)
    c = -FOUR_PI * safety
    a_lo = (val - eps - c) / (0.0 - c)
    a_hi = (val + eps - c) / (FOUR_PI - c)

    rho = np.minimum(R * harnack_fraction_3d(a_lo), R * harnack_fraction_3d(a_hi))
    if np.any(eps > 0):
        rho = np.where((val > eps) & (val < FOUR_PI - eps), rho, 0.0)
    return rho


def _far_field_pays(clusters, centre, radius, n_edges, stats) -> bool:
    """Whether the near/far pass evaluates few enough edges on this level to save time: measured on
    an evenly spaced sample of the blocks (dense holes leave most clusters near, and then the
    exact pass alone is faster)."""
    take = np.unique(np.linspace(0, len(centre) - 1, min(len(centre), FAR_FIELD_SAMPLE)).astype(np.int64))
    with threads_for(len(take) * n_edges):  # one thread: waking the team costs more than 256 balls
        nf = near_far_bounds(clusters, centre[take], radius[take], far_remainder=FAR_FIELD_REMAINDER)
    frac = float(nf.near_edges.mean()) / max(n_edges, 1)
    pays = frac < FAR_FIELD_MAX_NEAR
    stats["far_field_levels"] += int(pays)
    return pays


def _clear_near_far(clusters, centre, radius, safety, stats, far_remainder):
    """Blocks cleared by the area bound, or by the slope or Harnack certificate on Ω known to ±ε
    (exact near clusters, certified far expansions: :mod:`meshfix.winding.edge_tree`), and the
    blocks the exact pass could not clear either.

    The exact pass clears a ball when Ω's distance to 2π exceeds r times the exact slope bound, or
    when the Harnack radius at the exact distance reaches r. Its Ω is within ε of ω, its distance
    at most the near edges' (:attr:`NearFarBounds.near_distance`), and its slope bound sums the
    per-edge terms of every cluster, which the near clusters' part (:attr:`NearFarBounds.near_slope`)
    estimates from below. A ball that fails both tests in those best cases is *hopeless* and gets
    no exact pass (on spot with 50 hole centres at N = 256: 86,818 blocks skipped, of which the
    exact pass would have cleared 8; 4,063 blocks left to it, against 276,212 without the near/far
    pass). This is no certificate and needs none: leaving a block uncleared only keeps more fill
    cells active.

    Returns
    -------
    cleared, hopeless : (k,) bool
    """
    with threads_for(len(centre) * clusters.S.shape[1] // 4):
        nf = near_far_bounds(clusters, centre, radius, far_remainder=far_remainder)
    cleared = nf.area_bound < TWO_PI * (1.0 - AREA_MARGIN)
    stats["cleared_area_bound"] += int(cleared.sum())
    stats["near_edges"] += int(nf.near_edges.sum())
    hopeless = np.zeros(len(centre), bool)
    idx = np.flatnonzero(~cleared)
    if len(idx):
        eps = nf.eps[idx] * (1.0 + 1e-9)
        om, r = nf.omega[idx], radius[idx]
        val = np.mod(om - TWO_PI, FOUR_PI)
        gap = np.minimum(val, FOUR_PI - val)
        reach = nf.distance[idx] > r
        rho = harnack_radius(om, nf.distance[idx], safety=safety, eps=eps)
        ok = reach & ((gap - eps > r * nf.slope[idx] * SLOPE_MARGIN) | (rho >= r))
        cleared[idx[ok]] = True
        stats["cleared_far_field"] += int(ok.sum())
        R_up = nf.near_distance[idx]
        hope = (R_up > r) & (gap + eps > r * nf.near_slope[idx])
        h = np.flatnonzero(~ok & ~hope & (R_up > r))
        if len(h):
            hope[h] = _harnack_radius_upper(val[h], eps[h], R_up[h], safety) >= r[h]
        hopeless[idx[~ok & ~hope]] = True
        stats["skipped_exact"] += int(hopeless.sum())
    return cleared, hopeless


@functools.lru_cache(maxsize=8)
def _harnack_peak(safety):
    """The shifted value in (0, 4π) where :func:`harnack_radius` peaks: its two radii, towards 0 and
    towards 4π, rise and fall with the value, so the peak is where they meet (bisection)."""
    c = -FOUR_PI * safety

    step = harnack_fraction_3d
    lo, hi = 0.0, FOUR_PI
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if step((mid - c) / (0.0 - c)) < step((mid - c) / (FOUR_PI - c)):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _harnack_radius_upper(val, eps, R, safety):
    """Largest Harnack radius of :func:`harnack_radius` for a value within ε of ``val`` (mod 4π
    shifted, in [0, 4π)) at distance R: the radius is unimodal in the value, so the largest is at
    the point of [val − ε, val + ε] nearest its peak (with a little slack for rounding)."""
    v = np.clip(_harnack_peak(float(safety)), val - eps, val + eps)
    v = np.clip(v, 0.0, FOUR_PI)
    return harnack_radius(v + TWO_PI, 1.0, safety=safety) * R * (1.0 + 1e-6)


def fill_cells(boundary, grid: Grid, *, safety: float = HARNACK_SAFETY, far_field: bool = True,
               progress=None) -> tuple[np.ndarray, dict]:
    """Cells that no certificate clears of fill surfaces, found coarse to fine.

    Parameters
    ----------
    boundary : meshfix.winding.Boundary or None
        The singular edges with their cones; None or empty for a closed mesh.
    grid : Grid
    safety : float
        Harnack safety factor.
    far_field : bool
        With several loops, first try the cheap certificate on the near clusters with the far
        ones bounded (:mod:`meshfix.winding.edge_tree`); False runs the exact pass alone.

    Returns
    -------
    cells : (k,) int64
        Sorted linear indices of the uncleared cells.
    stats : dict
        Blocks tested and cleared per certificate.
    """
    stats = {"blocks_tested": 0, "cleared_area_bound": 0, "cleared_harnack": 0, "cleared_slope_bound": 0,
             "levels": 0}
    if boundary is None or boundary.n_edges == 0:
        return np.zeros(0, np.int64), stats
    shape = np.asarray(grid.shape)
    level = max(int(np.ceil(np.log2(shape.max()))) - 2, 0)
    size = 1 << level
    nb = -(-shape // size)
    blocks = np.stack(np.meshgrid(*[np.arange(n) for n in nb], indexing="ij"), -1).reshape(-1, 3)
    children = np.stack(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij"), -1).reshape(-1, 3)
    stats["levels"] = level + 1
    top = level
    # many loops: certify on the near clusters only, the far ones bounded (meshfix.winding.edge_tree)
    clusters = boundary.clusters if far_field and boundary.n_loops > 1 else None
    if clusters is not None and clusters.n_clusters == 1:
        clusters = None
    stats["clusters"] = 1 if clusters is None else clusters.n_clusters
    stats["near_edges"] = 0  # edges the near/far pass evaluated, over all blocks
    stats["cleared_far_field"] = 0
    stats["exact_blocks"] = 0
    stats["far_field_levels"] = 0
    stats["skipped_exact"] = 0
    while True:
        size = 1 << level
        lo = blocks * size
        hi = np.minimum(lo + size, shape)
        centre = grid.origin + grid.h * 0.5 * (lo + hi)
        radius = 0.5 * grid.h * np.linalg.norm(hi - lo, axis=1)
        stats["blocks_tested"] += len(blocks)
        hopeless = None
        if clusters is not None and _far_field_pays(clusters, centre, radius, boundary.n_edges, stats):
            cleared, hopeless = _clear_near_far(clusters, centre, radius, safety, stats, FAR_FIELD_REMAINDER)
        else:
            with threads_for(len(blocks) * max(boundary.n_loops, boundary.n_edges)):
                cleared = boundary.area_bound(centre, radius) < TWO_PI * (1.0 - AREA_MARGIN)
            stats["cleared_area_bound"] += int(cleared.sum())
        rest = np.flatnonzero(~cleared if hopeless is None else ~(cleared | hopeless))
        stats["exact_blocks"] += len(rest)
        if len(rest):
            with threads_for(len(rest) * boundary.n_edges):
                bb = boundary.ball_bounds(centre[rest], radius[rest])
            near = bb.distance > radius[rest]
            idx = rest[near]
            if len(idx):
                om, R, G = bb.omega[near], bb.distance[near], bb.slope[near]
                rho = harnack_radius(om, R, safety=safety)
                val = np.mod(om - TWO_PI, FOUR_PI)
                gap = np.minimum(val, FOUR_PI - val)  # how far Ω is from 2π (mod 4π)
                lip = gap > radius[idx] * G * SLOPE_MARGIN
                ok = (rho >= radius[idx]) | lip
                cleared[idx[ok]] = True
                stats["cleared_harnack"] += int((ok & ~lip).sum())
                stats["cleared_slope_bound"] += int(lip.sum())
        if progress is not None:
            progress("active cells", top - level + 1, top + 1)
        keep = blocks[~cleared]
        if level == 0:
            return np.sort(grid.cell_index(keep)), stats
        blocks = (keep[:, None, :] * 2 + children[None, :, :]).reshape(-1, 3)
        blocks = blocks[(blocks * (size // 2) < shape).all(axis=1)]
        level -= 1
