"""A float filter in front of the exact crossing test: face pairs that provably do not cross.

The exact test (:func:`meshfix.extract.intersections.crossing_pairs`, CGAL with
exact predicates) costs about 0.45 s on a 69k-face mesh with no crossing at
all, nearly all of it spent confirming that neighbouring faces only share what
they share. This filter proves most pairs apart in floating point, with
Shewchuk's error bound on the orientation determinant, and leaves the exact test
only the faces of the pairs it cannot decide.

**Candidate pairs.** Two faces can meet only where their bounding boxes
overlap (closed boxes, compared exactly). Boxes go into a uniform grid of cells
about twice the median box size; every overlapping pair has a common cell, and
it is tested once, in the lowest common cell. Boxes that would span more than
``MAX_CELLS`` cells are tested against every box instead.

**Proofs.** With orient(a, b, c, p) = det[b − a, c − a, p − a], computed in
float64 from the input's exact coordinates, the sign is certain when the value
exceeds ``(7 + 56ε)·ε`` times the permanent (the sum of the absolute products)
(Shewchuk 1997, "Adaptive precision floating-point arithmetic and fast robust
geometric predicates", the orient3d filter A; the margin is doubled here). A pair
is proven not to cross beyond what it shares, by index as the exact test
decides it, when:

- it shares nothing, and the three corners of one face are strictly on one side
  of the other's plane (either way round);
- it shares one vertex v, and the other two corners of one face are strictly on
  one side of the other's plane: that face meets the plane only at v; or, for
  some corners a_i of A and b_j of B, the plane through v, a_i and b_j has the
  third corners of A and B strictly on opposite sides: then the faces meet
  only in [v, a_i] ∩ [v, b_j], which is v (the plane is certain, so the three
  points are not collinear);
- it shares an edge, and the fourth corner is strictly off the plane of the
  other face: each face meets the other's plane only along the shared edge's line,
  where both are that edge.

- failing those (nearly coplanar faces), some plane through an edge (a_i, a_j)
  of one face and the point a_i + n (n its float normal, any point off the edge
  would do) has that face's third corner strictly on one side and the other
  face's corners strictly on the other, except corners that are a_i or a_j by
  index: the faces then meet only in those;
- an axis plane x_u = t with one face on each side, by exact comparisons of the coordinates
  (:func:`_axis_plane_apart`; tried first, being only comparisons): the faces then meet only
  where both touch the plane, which settles them when that is one vertex they share (or nothing).
  On the 110,588-face grid output of broken/cube_no_bottom.obj at N = 96 (flat faces: every vertex
  on a grid line, coplanar neighbours) it leaves no face to CGAL instead of 91,210 (8–10 s before),
  and none of 53,774 on casting_inverted's 353,626-face output at N = 256.

The first proof, tried on every candidate pair, reads each face's orientation minors computed
once (:func:`_planes`); the others run only on the pairs it leaves (about 15% of them on a grid
output). Measured on the 347,782-face grid output of spot with 4 holes at N = 256 (2.5M candidate
pairs, 1183 faces left to CGAL; 2 cores at load 12–17): 3.2 s before, 2.3 s after.

Degenerate faces, repeated faces and what no such plane separates stay
undecided and go to the exact test. So the filter never changes the exact test's answer: it
only removes pairs whose answer is "no crossing" with certainty.
"""

from __future__ import annotations

import numba
import numpy as np

from meshfix.extract.threads import threads_for

EPS = np.finfo(np.float64).eps / 2  # the unit roundoff
ERR_BOUND = 2.0 * (7.0 + 56.0 * EPS) * EPS
"""Twice Shewchuk's orient3d error bound A, relative to the permanent."""

MAX_CELLS = 64
"""A box spanning more cells than this is tested against every other box instead."""

CELL_FACTOR = 2.0
"""Grid cells are this many times the median box extent."""

PAIR_WORK = 8
"""Work per (cell, face) entry, in :func:`meshfix.extract.threads.threads_for` units: the pair loop
runs on every thread from about 125k entries (a 50k-face mesh) up."""


def undecided_faces(V, F) -> np.ndarray:
    """Faces of (V, F) in some pair that the float filter cannot prove apart.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64

    Returns
    -------
    faces : (k,) int64
        Sorted indices into F. Every pair of faces that the exact test would report has both
        faces here.

    Example
    -------
    >>> from meshfix import synthetic
    >>> len(undecided_faces(*synthetic.icosphere(2)))
    0
    """
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    m = len(F)
    if m < 2:
        return np.zeros(0, np.int64)
    T = V[F]  # (m, 3, 3)
    lo, hi, ext = _boxes(T)
    size = float(np.median(ext)) * CELL_FACTOR
    if not np.isfinite(size) or size <= 0:
        size = float(max(ext.max(), 1e-300))
    origin = lo.min(axis=0)
    while True:  # linear cell ids must fit in int64
        c0 = np.floor((lo - origin) / size).astype(np.int64)
        c1 = np.floor((hi - origin) / size).astype(np.int64)
        if float(np.prod(c1.max(axis=0) + 1.0)) < 2.0**60:
            break
        size *= 2.0
    span = (c1 - c0 + 1).prod(axis=1)
    big = span > MAX_CELLS
    small = np.flatnonzero(~big)
    dims = c1.max(axis=0) + 1
    # one (cell, face) entry per cell a small box covers, grouped by cell
    cell, face = _entries(c0, c1, small, dims, int(span[small].sum()))
    if float(np.prod(dims.astype(np.float64))) <= 4.0 * len(cell) + 1024:
        cell, face = _counting_sort(cell, face, int(np.prod(dims)))
    else:
        order = np.argsort(cell, kind="stable")
        cell, face = cell[order], face[order]
    starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1], True])
    flag = np.zeros(m, np.bool_)
    N, M = _planes(T)
    with threads_for(PAIR_WORK * len(cell)):
        _grid_pairs(T, F, N, M, lo, hi, c0, cell, dims, face, starts, flag)
    bigs = np.flatnonzero(big)
    if len(bigs):
        _big_pairs(T, F, lo, hi, bigs, flag)
    return np.flatnonzero(flag)


@numba.njit(cache=True)
def _boxes(T):  # pragma: no cover - compiled
    """Each face's box: lo (m, 3), hi (m, 3), and its largest extent (m,)."""
    m = T.shape[0]
    lo = np.empty((m, 3))
    hi = np.empty((m, 3))
    ext = np.empty(m)
    for f in range(m):
        e = 0.0
        for k in range(3):
            a, b = T[f, 0, k], T[f, 0, k]
            for i in (1, 2):
                a = min(a, T[f, i, k])
                b = max(b, T[f, i, k])
            lo[f, k], hi[f, k] = a, b
            e = max(e, b - a)
        ext[f] = e
    return lo, hi, ext


@numba.njit(cache=True)
def _counting_sort(cell, face, n):  # pragma: no cover - compiled
    """(cell, face) entries stably sorted by cell id, ids in [0, n)."""
    ptr = np.zeros(n + 1, np.int64)
    for c in cell:
        ptr[c + 1] += 1
    for i in range(n):
        ptr[i + 1] += ptr[i]
    oc = np.empty_like(cell)
    of = np.empty_like(face)
    for k in range(len(cell)):
        c = cell[k]
        oc[ptr[c]] = c
        of[ptr[c]] = face[k]
        ptr[c] += 1
    return oc, of


@numba.njit(cache=True)
def _entries(c0, c1, small, dims, total):  # pragma: no cover - compiled
    cell = np.empty(total, np.int64)
    face = np.empty(total, np.int64)
    k = 0
    for f in small:
        for i in range(c0[f, 0], c1[f, 0] + 1):
            for j in range(c0[f, 1], c1[f, 1] + 1):
                for q in range(c0[f, 2], c1[f, 2] + 1):
                    cell[k] = (i * dims[1] + j) * dims[2] + q
                    face[k] = f
                    k += 1
    return cell, face


@numba.njit(cache=True, inline="always")
def _orient(a, b, c, p):  # pragma: no cover - compiled
    """(det, certain sign: -1, 0 = unknown, +1) of orient(a, b, c, p) in float64."""
    ux, uy, uz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    vx, vy, vz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    wx, wy, wz = p[0] - a[0], p[1] - a[1], p[2] - a[2]
    d = ux * (vy * wz - vz * wy) + uy * (vz * wx - vx * wz) + uz * (vx * wy - vy * wx)
    perm = (abs(ux) * (abs(vy * wz) + abs(vz * wy)) + abs(uy) * (abs(vz * wx) + abs(vx * wz))
            + abs(uz) * (abs(vx * wy) + abs(vy * wx)))
    bound = ERR_BOUND * perm
    if d > bound:
        return 1
    if d < -bound:
        return -1
    return 0


@numba.njit(cache=True)
def _planes(T):  # pragma: no cover - compiled
    """Each face's orientation minors: N (m, 3), and M (m, 3), their absolute products' sums.

    With u = b − a, v = c − a of face (a, b, c) and w = p − a, orient(a, b, c, p) = w · N with
    N = u × v, each minor rounded as fl(fl(u_i v_j) − fl(u_j v_i)); its permanent is
    Σ_k |w_k| M_k with M_k = |fl(u_i v_j)| + |fl(u_j v_i)|. This is Shewchuk's orient3d evaluation
    (expanded along the row w instead of the row u of :func:`_orient`; the error bound is the
    same for either row), so :func:`_side` is certain exactly where its bound says so.
    """
    m = T.shape[0]
    N = np.empty((m, 3))
    M = np.empty((m, 3))
    for f in range(m):
        ux, uy, uz = T[f, 1, 0] - T[f, 0, 0], T[f, 1, 1] - T[f, 0, 1], T[f, 1, 2] - T[f, 0, 2]
        vx, vy, vz = T[f, 2, 0] - T[f, 0, 0], T[f, 2, 1] - T[f, 0, 1], T[f, 2, 2] - T[f, 0, 2]
        p0, q0 = uy * vz, uz * vy
        p1, q1 = uz * vx, ux * vz
        p2, q2 = ux * vy, uy * vx
        N[f, 0], N[f, 1], N[f, 2] = p0 - q0, p1 - q1, p2 - q2
        M[f, 0], M[f, 1], M[f, 2] = abs(p0) + abs(q0), abs(p1) + abs(q1), abs(p2) + abs(q2)
    return N, M


@numba.njit(cache=True, inline="always")
def _side(T, N, M, f, g, i):  # pragma: no cover - compiled
    """Certain sign (-1, 0 = unknown, +1) of orient(face f's corners, corner i of face g)."""
    wx = T[g, i, 0] - T[f, 0, 0]
    wy = T[g, i, 1] - T[f, 0, 1]
    wz = T[g, i, 2] - T[f, 0, 2]
    d = wx * N[f, 0] + wy * N[f, 1] + wz * N[f, 2]
    bound = ERR_BOUND * (abs(wx) * M[f, 0] + abs(wy) * M[f, 1] + abs(wz) * M[f, 2])
    if d > bound:
        return 1
    if d < -bound:
        return -1
    return 0


@numba.njit(cache=True, inline="always")
def _plane_apart(T, F, N, M, f, g):  # pragma: no cover - compiled
    """Whether the corners of face g not shared with face f (by index) are strictly on one side of
    f's plane, at least one of them: the first proof of :func:`_apart`, from precomputed minors."""
    s = 0
    for i in range(3):
        v = F[g, i]
        if v == F[f, 0] or v == F[f, 1] or v == F[f, 2]:
            continue
        o = _side(T, N, M, f, g, i)
        if o == 0 or (s != 0 and o != s):
            return False
        s = o
    return s != 0


@numba.njit(cache=True)
def _one_side(A, B, skip0, skip1, skip2):  # pragma: no cover - compiled
    """Whether the corners of B other than those marked skip are strictly on one side of A's plane."""
    s = 0
    for i in range(3):
        if (skip0, skip1, skip2)[i]:
            continue
        o = _orient(A[0], A[1], A[2], B[i])
        if o == 0:
            return False
        if s == 0:
            s = o
        elif o != s:
            return False
    return s != 0


@numba.njit(cache=True)
def _apart(TA, TB, fa, fb):  # pragma: no cover - compiled
    """Whether faces A and B provably meet only in what their indices share."""
    sa0 = fa[0] == fb[0] or fa[0] == fb[1] or fa[0] == fb[2]
    sa1 = fa[1] == fb[0] or fa[1] == fb[1] or fa[1] == fb[2]
    sa2 = fa[2] == fb[0] or fa[2] == fb[1] or fa[2] == fb[2]
    sb0 = fb[0] == fa[0] or fb[0] == fa[1] or fb[0] == fa[2]
    sb1 = fb[1] == fa[0] or fb[1] == fa[1] or fb[1] == fa[2]
    sb2 = fb[2] == fa[0] or fb[2] == fa[1] or fb[2] == fa[2]
    sa = (sa0, sa1, sa2)
    sb = (sb0, sb1, sb2)
    shared = int(sa0) + int(sa1) + int(sa2)
    if shared >= 3:
        return False
    # the unshared corners of one face strictly on one side of the other's plane (for a shared
    # edge: the fourth corner strictly off the other face's plane)
    if _one_side(TA, TB, sb[0], sb[1], sb[2]) or _one_side(TB, TA, sa[0], sa[1], sa[2]):
        return True
    # nearly coplanar faces: a plane through an edge of one face, across it
    if _edge_planes(TA, TB, fa, fb) or _edge_planes(TB, TA, fb, fa):
        return True
    if shared != 1:
        return False
    # one shared vertex v: a plane through v, a_i and b_j with the other corners a_k, b_l strictly on
    # opposite sides leaves A and B meeting only in [v, a_i] ∩ [v, b_j] = {v}
    iv = 0 if sa0 else (1 if sa1 else 2)
    jv = 0 if sb0 else (1 if sb1 else 2)
    v = TA[iv]
    for di in (1, 2):
        i, k = (iv + di) % 3, (iv + 3 - di) % 3
        for dj in (1, 2):
            j, q = (jv + dj) % 3, (jv + 3 - dj) % 3
            oa = _orient(v, TA[i], TB[j], TA[k])
            ob = _orient(v, TA[i], TB[j], TB[q])
            if oa != 0 and ob != 0 and oa != ob:
                return True
    return False


@numba.njit(cache=True)
def _axis_plane_apart(TA, TB, fa, fb):  # pragma: no cover - compiled
    """Whether faces A and B are apart along an axis plane x_u = t, by exact comparisons of their
    corner coordinates (no arithmetic).

    If A's corners all have x_u ≤ t and B's all x_u ≥ t, then A ∩ B lies in the plane, where A
    meets it in the convex hull of its corners with x_u = t (a face of A: a corner, an edge or A)
    and B likewise; so A ∩ B is inside the intersection of those corners' boxes. An empty box: the
    faces are apart. A box that is one point: apart when that point is a corner of both with one
    index (what they share). Otherwise this proves nothing.

    This settles pairs the plane proofs cannot: on a flat part of a grid output every vertex sits on
    a grid line, so one face's corner is often exactly on the line of another's edge, and the faces
    are coplanar up to rounding: no orientation sign is certain. Two such faces that share a vertex
    (or touch no corner at all) usually have an axis plane between them through it.
    """
    for u in range(3):
        amax = max(TA[0, u], TA[1, u], TA[2, u])
        amin = min(TA[0, u], TA[1, u], TA[2, u])
        bmax = max(TB[0, u], TB[1, u], TB[2, u])
        bmin = min(TB[0, u], TB[1, u], TB[2, u])
        if amax <= bmin:
            t = amax
            if amax < bmin:
                return True
        elif bmax <= amin:
            t = bmax
            if bmax < amin:
                return True
        else:
            continue
        point = True
        empty = False
        px, py, pz = t, t, t  # the point, when the box is one (coordinate u is t)
        for w in range(3):
            if w == u:
                continue
            pl, ph, ql, qh = np.inf, -np.inf, np.inf, -np.inf
            for i in range(3):
                if TA[i, u] == t:
                    pl = min(pl, TA[i, w])
                    ph = max(ph, TA[i, w])
                if TB[i, u] == t:
                    ql = min(ql, TB[i, w])
                    qh = max(qh, TB[i, w])
            lo, hi = max(pl, ql), min(ph, qh)
            if lo > hi:
                empty = True
            elif lo < hi:
                point = False
            if w == 0:
                px = lo
            elif w == 1:
                py = lo
            else:
                pz = lo
        if empty:
            return True
        if point:  # the box is one point: apart if it is a corner of A whose index B shares
            for i in range(3):
                if TA[i, 0] == px and TA[i, 1] == py and TA[i, 2] == pz:
                    for j in range(3):
                        if fb[j] == fa[i]:
                            return True
    return False


@numba.njit(cache=True)
def _edge_planes(TA, TB, fa, fb):  # pragma: no cover - compiled
    """Whether some plane through an edge (i, j) of A and the point a_i + n_A (n_A: A's float normal)
    has A's third corner strictly on one side and every corner of B strictly on the other, except
    corners that are a_i or a_j by index. Then A touches the plane only along [a_i, a_j], and B only
    at those shared corners, so the faces meet only in what they share."""
    ux, uy, uz = TA[1, 0] - TA[0, 0], TA[1, 1] - TA[0, 1], TA[1, 2] - TA[0, 2]
    vx, vy, vz = TA[2, 0] - TA[0, 0], TA[2, 1] - TA[0, 1], TA[2, 2] - TA[0, 2]
    n = np.empty(3)
    n[0], n[1], n[2] = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    r = np.empty(3)
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        r[0], r[1], r[2] = TA[i, 0] + n[0], TA[i, 1] + n[1], TA[i, 2] + n[2]
        sa = _orient(TA[i], TA[j], r, TA[k])
        if sa == 0:
            continue
        ok = True
        for q in range(3):
            if fb[q] == fa[i] or fb[q] == fa[j]:
                continue
            if _orient(TA[i], TA[j], r, TB[q]) != -sa:
                ok = False
                break
        if ok:
            return True
    return False


@numba.njit(cache=True, inline="always")
def _overlap(lo, hi, a, b):  # pragma: no cover - compiled
    for k in range(3):
        if lo[a, k] > hi[b, k] or lo[b, k] > hi[a, k]:
            return False
    return True


@numba.njit(cache=True, parallel=True)
def _grid_pairs(T, F, N, M, lo, hi, c0, cell, dims, face, starts, flag):  # pragma: no cover - compiled
    # cells in parallel: threads only ever set flags to True, and a pair is skipped only when both
    # of its faces are flagged already, so the flagged set does not depend on the schedule
    for r in numba.prange(len(starts) - 1):
        s, e = starts[r], starts[r + 1]
        cid = cell[s]
        here = (cid // (dims[1] * dims[2]), (cid // dims[2]) % dims[1], cid % dims[2])
        for x in range(s, e):
            a = face[x]
            for y in range(x + 1, e):
                b = face[y]
                if flag[a] and flag[b]:
                    continue
                if not _overlap(lo, hi, a, b):
                    continue
                # test the pair once: in the lowest cell the two boxes have in common
                if (max(c0[a, 0], c0[b, 0]) != here[0] or max(c0[a, 1], c0[b, 1]) != here[1]
                        or max(c0[a, 2], c0[b, 2]) != here[2]):
                    continue
                # an axis plane between them: comparisons only, so first (on a grid output's flat
                # parts the pairs are coplanar and every orientation proof would be tried in vain)
                if _axis_plane_apart(T[a], T[b], F[a], F[b]):
                    continue
                if _plane_apart(T, F, N, M, a, b) or _plane_apart(T, F, N, M, b, a):
                    continue
                if not _apart(T[a], T[b], F[a], F[b]):
                    flag[a] = True
                    flag[b] = True


@numba.njit(cache=True)
def _big_pairs(T, F, lo, hi, bigs, flag):  # pragma: no cover - compiled
    m = len(F)
    for a in bigs:
        for b in range(m):
            if b == a:
                continue
            if flag[a] and flag[b]:
                continue
            if not _overlap(lo, hi, a, b):
                continue
            if not _axis_plane_apart(T[a], T[b], F[a], F[b]) and not _apart(T[a], T[b], F[a], F[b]):
                flag[a] = True
                flag[b] = True


def coplanar_pairs(V, F, pairs) -> np.ndarray:
    """(k,) bool: for each pair of faces, whether all corners of the second may lie in the plane of
    the first (no orientation sign is certain), i.e. whether the pair may overlap in a plane."""
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    pairs = np.ascontiguousarray(pairs, np.int64).reshape(-1, 2)
    return _coplanar(V[F], pairs)


@numba.njit(cache=True)
def _coplanar(T, pairs):  # pragma: no cover - compiled
    out = np.zeros(len(pairs), np.bool_)
    for k in range(len(pairs)):
        A, B = T[pairs[k, 0]], T[pairs[k, 1]]
        out[k] = (_orient(A[0], A[1], A[2], B[0]) == 0 and _orient(A[0], A[1], A[2], B[1]) == 0
                  and _orient(A[0], A[1], A[2], B[2]) == 0)
    return out
