"""The compiled pair loop of :mod:`meshfix.extract.crossing_filter`, and its set-up passes, for large meshes.

The filter's proofs on every candidate pair, as one numba loop over the grid cells (in parallel;
threads only ever set flags to True). The numpy path of :func:`~meshfix.extract.crossing_filter.
undecided_faces` (:mod:`meshfix.extract.crossing_numpy`) decides exactly the same pairs with the
same float operations (its tests compare the two); it needs no compile and no numba, so it serves
inputs below :data:`~meshfix.extract.crossing_filter.COMPILED_MIN_FACES` (below
:data:`~meshfix.extract.crossing_filter.COLD_COMPILED_MIN_FACES` while numba is not loaded), this
loop the larger ones, where it is about 3 times faster (on the 69k-face stanford bunny: 0.07 s
against 0.2 s, 2 cores) and much faster on hard pairs (a flat grid output: 0.12 s against 1.4 s).
Its first call compiles for about 4 s (CPU, then cached).

Each cell's faces are swept by their lowest coordinate along the axis where the boxes are
shortest (:func:`sweep_axis`, :func:`_sort_by_low`), and the axis-plane proof, which
settles most pairs of a grid output, reads the faces' boxes and is inlined: on the 348k-face grid
output of spot (N = 256) the loop went from 0.29 to 0.21 CPU s on one thread, the same faces flagged.

The set-up (face boxes, their grid cells, the (cell, face) entries sorted by cell, the plane minors)
runs compiled too on that path (:func:`face_boxes`, :func:`box_cells`, :func:`cell_entries`,
:func:`counting_sort`, :func:`face_planes`): in numpy it cost two thirds as much as the pair loop
(a 348k-face grid output of spot: 0.25 s CPU against 0.03 s).
"""

from __future__ import annotations

import numpy as np

from meshfix.jit import njit, prange

EPS = np.finfo(np.float64).eps / 2  # the unit roundoff
ERR_BOUND = 2.0 * (7.0 + 56.0 * EPS) * EPS
"""Twice Shewchuk's orient3d error bound A, relative to the permanent."""


def grid_pairs(T, F, N, M, lo, hi, c0, cell, dims, face, starts, flag, axis=0):
    """Flag both faces of every candidate pair in a common grid cell that the proofs leave undecided.

    Parameters
    ----------
    T : (m, 3, 3) float64
        Face corners.
    F : (m, 3) int64
    N, M : (m, 3) float64
        Orientation minors and their permanents (``crossing_filter._planes``).
    lo, hi : (m, 3) float64
        Face boxes.
    c0 : (m, 3) int64
        Each box's lowest grid cell.
    cell, face : (e,) int64
        (cell, face) entries grouped by cell, faces ascending within a cell.
    dims : (3,) int64
    starts : (g + 1,) int64
        Where each cell's entries start, and the end.
    flag : (m,) bool
        Set to True for the undecided faces (in place).
    axis : int
        The axis each cell's faces are swept along (:func:`sweep_axis`).
    """
    from meshfix.extract.threads import threads_for

    sweep = not np.isnan(lo[:, axis]).any()  # a NaN key would leave a cell unsorted
    if sweep:
        face = face.copy()
        _sort_by_low(face, starts, lo, axis)
    with threads_for(PAIR_WORK * len(cell)):
        _grid_pairs(T, F, N, M, lo, hi, c0, cell, dims, face, starts, flag, sweep, axis)


def sweep_axis(lo, hi) -> int:
    """The axis along which the boxes (m, 3) are shortest on average: each cell's pair loop sweeps
    along it. Faces of a triangulated outline's caps are long slivers along one axis and thin
    across it; on the butterfly of thingi10k 79741 (14.7k faces, caps long in x) sweeping along y
    instead of x meets 0.82M pairs of entries in a common cell instead of 15.2M (0.29M pairs of
    overlapping boxes)."""
    ext = np.zeros(3)
    for k in range(3):
        ext[k] = float(np.nanmean(hi[:, k] - lo[:, k])) if len(lo) else 0.0
    return int(np.argmin(np.where(np.isnan(ext), np.inf, ext)))


def loaded() -> bool:
    """Whether the compiled path's kernels are made in this process (compiled, or loaded from the
    cache, by an earlier call): then it costs nothing to set up, on any size."""
    from meshfix.jit import made

    return all(made(globals()[k]) for k in ("face_boxes", "box_cells", "cell_entries", "counting_sort",
                                            "face_planes", "_grid_pairs"))


PAIR_WORK = 8
"""Work per (cell, face) entry, in :func:`meshfix.extract.threads.threads_for` units: the pair loop
runs on every thread from about 125k entries (a 50k-face mesh) up."""


def orient_det(ux, uy, uz, vx, vy, vz, wx, wy, wz):
    """det[u, v, w] = orient(a, b, c, p) in float64 (u = b − a, v = c − a, w = p − a), expanded
    along u, and its error bound, ERR_BOUND times its permanent. Elementwise: on floats in the
    compiled loops, on numpy arrays in :mod:`meshfix.extract.crossing_filter`, with the same
    operations in the same order."""
    d = ux * (vy * wz - vz * wy) + uy * (vz * wx - vx * wz) + uz * (vx * wy - vy * wx)
    perm = (abs(ux) * (abs(vy * wz) + abs(vz * wy)) + abs(uy) * (abs(vz * wx) + abs(vx * wz))
            + abs(uz) * (abs(vx * wy) + abs(vy * wx)))
    return d, ERR_BOUND * perm


def side_det(wx, wy, wz, n0, n1, n2, m0, m1, m2):
    """w · N and its error bound, for a face's minors N and their absolute products' sums M
    (``crossing_filter._planes``) and w = p − its first corner (elementwise)."""
    return wx * n0 + wy * n1 + wz * n2, ERR_BOUND * (abs(wx) * m0 + abs(wy) * m1 + abs(wz) * m2)


def certain_sign(d, bound):
    """The sign of a determinant d computed with error at most ``bound``: -1, +1, or 0 = unknown
    (elementwise; int8 on arrays)."""
    return (d > bound) * np.int8(1) - (d < -bound) * np.int8(1)


# the plain functions serve numpy; the compiled loops inline these
_orient_det = njit(cache=True, inline="always")(orient_det)
_side_det = njit(cache=True, inline="always")(side_det)
_certain_sign = njit(cache=True, inline="always")(certain_sign)


@njit(cache=True, inline="always")
def _orient(a, b, c, p):  # pragma: no cover - compiled
    """Certain sign (-1, 0 = unknown, +1) of orient(a, b, c, p) in float64 (:func:`orient_det`)."""
    d, bound = _orient_det(b[0] - a[0], b[1] - a[1], b[2] - a[2], c[0] - a[0], c[1] - a[1], c[2] - a[2],
                           p[0] - a[0], p[1] - a[1], p[2] - a[2])
    return _certain_sign(d, bound)


@njit(cache=True, inline="always")
def _side(T, N, M, f, g, i):  # pragma: no cover - compiled
    """Certain sign (-1, 0 = unknown, +1) of orient(face f's corners, corner i of face g)."""
    d, bound = _side_det(T[g, i, 0] - T[f, 0, 0], T[g, i, 1] - T[f, 0, 1], T[g, i, 2] - T[f, 0, 2],
                         N[f, 0], N[f, 1], N[f, 2], M[f, 0], M[f, 1], M[f, 2])
    return _certain_sign(d, bound)


@njit(cache=True, inline="always")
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True, inline="always")
def _axis_plane_apart(T, F, lo, hi, a, b):  # pragma: no cover - compiled
    """Whether faces a and b are apart along an axis plane x_u = t, by exact comparisons of their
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

    The faces' boxes (lo, hi: the exact minima and maxima of their corners) say which axis has
    such a plane, so only that axis's corners are read. Inlined into the pair loop, which it
    settles most pairs of (2.0M of 2.5M on a 348k-face grid output of spot): as a call it cost half
    as much again.
    """
    for u in range(3):
        if hi[a, u] <= lo[b, u]:  # A below B along u
            t = hi[a, u]
            if t < lo[b, u]:
                return True
        elif hi[b, u] <= lo[a, u]:
            t = hi[b, u]
            if t < lo[a, u]:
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
                if T[a, i, u] == t:
                    pl = min(pl, T[a, i, w])
                    ph = max(ph, T[a, i, w])
                if T[b, i, u] == t:
                    ql = min(ql, T[b, i, w])
                    qh = max(qh, T[b, i, w])
            lo_w, hi_w = max(pl, ql), min(ph, qh)
            if lo_w > hi_w:
                empty = True
            elif lo_w < hi_w:
                point = False
            if w == 0:
                px = lo_w
            elif w == 1:
                py = lo_w
            else:
                pz = lo_w
        if empty:
            return True
        if point:  # the box is one point: apart if it is a corner of A whose index B shares
            for i in range(3):
                if T[a, i, 0] == px and T[a, i, 1] == py and T[a, i, 2] == pz:
                    for j in range(3):
                        if F[b, j] == F[a, i]:
                            return True
        if _hulls_apart(T, F, a, b, u, t):
            return True
    return False


ERR_BOUND_2D = 2.0 * (3.0 + 16.0 * EPS) * EPS
"""Twice Shewchuk's orient2d error bound A, relative to the permanent."""


def orient2_det(ax, ay, bx, by, cx, cy):
    """orient2d(a, b, c) = (b − a) × (c − a) in float64 and its error bound, ERR_BOUND_2D times its
    permanent (Shewchuk's orient2d filter; elementwise, as :func:`orient_det`)."""
    left = (bx - ax) * (cy - ay)
    right = (by - ay) * (cx - ax)
    return left - right, ERR_BOUND_2D * (abs(left) + abs(right))


_orient2_det = njit(cache=True, inline="always")(orient2_det)


@njit(cache=True, inline="always")
def _orient2(T, f, i, j, g, q, v, w):  # pragma: no cover - compiled
    """Certain sign (-1, 0 = unknown, +1) of orient2d(corner i of face f, its corner j, corner q of
    face g) in the coordinates (v, w)."""
    d, bound = _orient2_det(T[f, i, v], T[f, i, w], T[f, j, v], T[f, j, w], T[g, q, v], T[g, q, w])
    return _certain_sign(d, bound)


@njit(cache=True)
def _hulls_apart(T, F, a, b, u, t):  # pragma: no cover - compiled
    """Whether faces a and b, one on each side of the axis plane x_u = t, meet only in what their
    indices share, by a line in that plane.

    A ∩ B lies in the plane, in the hull of A's corners on it and in that of B's (a corner, an
    edge or the face). For a line through two corners x_i, x_j of one face X that are on the plane
    (an edge of X's hull there), with X's third corner strictly on one side when it is on the plane
    too: if the other face's corners on the plane, but for those that are x_i or x_j by index, are
    strictly on the other side (on one side, for an edge hull), the hulls meet only in those shared
    corners. In 2D, with Shewchuk's orient2d filter: it settles coplanar faces in an axis plane
    (the caps of an extruded outline, a CAD part's flat sides), and a face touching such a face with
    one corner (a wall's top corner on a cap: the 14.7k-face butterfly left 595 such pairs, and
    1020 faces, to the exact test).
    """
    v, w = (u + 1) % 3, (u + 2) % 3
    for side in range(2):
        X, Y = (a, b) if side == 0 else (b, a)
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            if T[X, i, u] != t or T[X, j, u] != t:
                continue
            s = 0
            if T[X, k, u] == t:
                s = -_orient2(T, X, i, j, X, k, v, w)
                if s == 0:
                    continue
            ok = True
            for q in range(3):
                if T[Y, q, u] != t or F[Y, q] == F[X, i] or F[Y, q] == F[X, j]:
                    continue
                o = _orient2(T, X, i, j, Y, q, v, w)
                if o == 0 or (s != 0 and o != s):
                    ok = False
                    break
                s = o
            if ok:
                return True
    return False


@njit(cache=True)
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


@njit(cache=True, inline="always")
def _overlap(lo, hi, a, b):  # pragma: no cover - compiled
    for k in range(3):
        if lo[a, k] > hi[b, k] or lo[b, k] > hi[a, k]:
            return False
    return True


@njit(cache=True, inline="always")
def _undecided(T, F, N, M, lo, hi, a, b):  # pragma: no cover - compiled
    """Whether no proof settles the pair (a, b): the axis planes first, being comparisons only (on
    a grid output's flat parts the pairs are coplanar and every orientation proof would be tried
    in vain), then the face planes from the minors, then the rest (:func:`_apart`)."""
    if _axis_plane_apart(T, F, lo, hi, a, b):
        return False
    if _plane_apart(T, F, N, M, a, b) or _plane_apart(T, F, N, M, b, a):
        return False
    return not _apart(T[a], T[b], F[a], F[b])


@njit(cache=True)
def _undecided_call(T, F, N, M, lo, hi, a, b):  # pragma: no cover - compiled
    """:func:`_undecided` as a call, for the big faces' loop: inlined there three times over, the
    proofs cost 30 s of compile on a cold cache."""
    return _undecided(T, F, N, M, lo, hi, a, b)


@njit(cache=True, parallel=True)
def _grid_pairs(T, F, N, M, lo, hi, c0, cell, dims, face, starts, flag, sweep, axis):  # pragma: no cover - compiled
    # cells in parallel: threads only ever set flags to True, and a pair is skipped only when both
    # of its faces are flagged already, so the flagged set does not depend on the schedule
    for r in prange(len(starts) - 1):
        s, e = starts[r], starts[r + 1]
        cid = cell[s]
        here = (cid // (dims[1] * dims[2]), (cid // dims[2]) % dims[1], cid % dims[2])
        for x in range(s, e):
            a = face[x]
            for y in range(x + 1, e):
                b = face[y]
                if sweep and lo[b, axis] > hi[a, axis]:
                    break  # the cell's faces come by their lowest coordinate (_sort_by_low): none later overlaps a
                if flag[a] and flag[b]:
                    continue
                if not _overlap(lo, hi, a, b):
                    continue
                # test the pair once: in the lowest cell the two boxes have in common
                if (max(c0[a, 0], c0[b, 0]) != here[0] or max(c0[a, 1], c0[b, 1]) != here[1]
                        or max(c0[a, 2], c0[b, 2]) != here[2]):
                    continue
                if _undecided(T, F, N, M, lo, hi, a, b):
                    flag[a] = True
                    flag[b] = True


def big_pairs(T, F, N, M, lo, hi, c0, c1, cell, dims, face, big, flag):
    """Flag both faces of every pair with a big face (one left out of the grid, its box over more
    than ``crossing_filter.MAX_CELLS`` cells) whose boxes overlap and that the proofs leave undecided.

    Each big face looks up the grid's entries in the cells its box covers: a pair (big, small) is
    tested in the lowest cell the two boxes share, once (a box over more cells than the grid has
    entries, in a sparse grid, is compared with every small face instead); the pairs of two big
    faces are tested every one against every other. ``cell``, ``face``: the grid's (cell, face) entries, sorted by
    cell (the order within a cell does not matter here). The other arrays as in :func:`grid_pairs`;
    c1 (m, 3) int64 is each box's highest cell.
    """
    if len(big) == 0:
        return
    n = int(np.prod(dims))
    dense = n <= DENSE_INDEX * len(cell) + 1024
    index = cell_index(cell, n) if dense else np.zeros(0, np.int64)
    isbig = np.zeros(len(lo), np.bool_)
    isbig[big] = True
    _big_pairs(T, F, N, M, lo, hi, c0, c1, cell, dims, face, index, dense, big, isbig, flag)


DENSE_INDEX = 4
"""A grid of at most this many cells per (cell, face) entry (plus 1024) is looked up through a
dense table of each cell's first entry; a larger one by binary search in the entries."""


@njit(cache=True)
def cell_index(cell, n):  # pragma: no cover - compiled
    """(n + 1,) int64: where each cell id's entries start in ``cell`` (sorted, ids in [0, n)), and
    the end: the entries of cell c are ``index[c]:index[c + 1]``."""
    index = np.empty(n + 1, np.int64)
    k = 0
    for c in range(n + 1):
        while k < len(cell) and cell[k] < c:
            k += 1
        index[c] = k
    return index


@njit(cache=True)
def _big_pairs(T, F, N, M, lo, hi, c0, c1, cell, dims, face, index, dense, big, isbig,
               flag):  # pragma: no cover - compiled
    # one thread: a parallel loop here cost seconds more of compile, for a few big faces
    nb = len(big)
    for t in range(nb):
        a = big[t]
        cells = (c1[a, 0] - c0[a, 0] + 1) * (c1[a, 1] - c0[a, 1] + 1) * (c1[a, 2] - c0[a, 2] + 1)
        if cells > len(cell):  # a sparse grid: fewer entries than cells to look up
            for b in range(len(lo)):
                if isbig[b] or (flag[a] and flag[b]):
                    continue
                if _overlap(lo, hi, a, b) and _undecided_call(T, F, N, M, lo, hi, a, b):
                    flag[a] = True
                    flag[b] = True
        else:
            for i in range(c0[a, 0], c1[a, 0] + 1):
                for j in range(c0[a, 1], c1[a, 1] + 1):
                    for q in range(c0[a, 2], c1[a, 2] + 1):
                        cid = (i * dims[1] + j) * dims[2] + q
                        if dense:
                            s, e = index[cid], index[cid + 1]
                        else:
                            s = np.searchsorted(cell, cid)
                            e = np.searchsorted(cell, cid + 1)
                        for x in range(s, e):
                            b = face[x]
                            if flag[a] and flag[b]:
                                continue
                            if not _overlap(lo, hi, a, b):
                                continue
                            # once: in the lowest cell both boxes cover, which is in a's range
                            if (max(c0[a, 0], c0[b, 0]) != i or max(c0[a, 1], c0[b, 1]) != j
                                    or max(c0[a, 2], c0[b, 2]) != q):
                                continue
                            if _undecided_call(T, F, N, M, lo, hi, a, b):
                                flag[a] = True
                                flag[b] = True
        for u in range(t + 1, nb):
            b = big[u]
            if flag[a] and flag[b]:
                continue
            if _overlap(lo, hi, a, b) and _undecided_call(T, F, N, M, lo, hi, a, b):
                flag[a] = True
                flag[b] = True


@njit(cache=True)
def grid_cost(c0, c1, small, big, dims, swept, limit):  # pragma: no cover - compiled
    """The work of the pair loops on a grid, in box tests: the pairs of entries in a common cell
    (:func:`_grid_pairs`) times ``swept``, the share of them its sweep is estimated to meet, the
    cells the big faces' boxes cover and the entries in them (:func:`_big_pairs`), and the pairs
    of big faces. Counting stops above ``limit`` (what is returned is then more than ``limit``).
    A dense count per cell: the grid must have few cells (:data:`DENSE_INDEX`)."""
    cnt = np.zeros(dims[0] * dims[1] * dims[2], np.int64)
    for f in small:
        for i in range(c0[f, 0], c1[f, 0] + 1):
            for j in range(c0[f, 1], c1[f, 1] + 1):
                for q in range(c0[f, 2], c1[f, 2] + 1):
                    cnt[(i * dims[1] + j) * dims[2] + q] += 1
    pairs = 0
    for c in cnt:
        pairs += c * (c - 1) // 2
    work = len(big) * (len(big) - 1) // 2 + np.int64(swept * pairs)
    for a in big:
        if work > limit:
            return work
        for i in range(c0[a, 0], c1[a, 0] + 1):
            for j in range(c0[a, 1], c1[a, 1] + 1):
                for q in range(c0[a, 2], c1[a, 2] + 1):
                    work += 1 + cnt[(i * dims[1] + j) * dims[2] + q]
    return work


@njit(cache=True)
def _sort_by_low(face, starts, lo, axis):  # pragma: no cover - compiled
    """Each cell's entries of ``face`` sorted in place by their box's lowest coordinate along
    ``axis`` (Shell sort, gaps 1, 4, 13, ...: insertion sort for the usual cell of about 16 entries,
    and not quadratic in a crowded one: the 14.7k-face butterfly's cells held 1300 faces each,
    where insertion sort took 0.03 s; numba's argsort would cost seconds of compile).

    Then the pair loop sweeps: for the entry a at x, the later entries b have lo(b) ≥ lo(a) along
    the axis, so once lo(b) > hi(a) none after b overlaps a's box either, and every pair of
    overlapping boxes in the cell is still met once (at its entry of lower lo). On the 348k-face
    grid output of spot it leaves 5.4M of the 8.2M pairs of entries in a common cell to look at.
    """
    for r in range(len(starts) - 1):
        s, e = starts[r], starts[r + 1]
        gap = 1
        while gap < (e - s) // 3:
            gap = 3 * gap + 1
        while gap >= 1:
            for i in range(s + gap, e):
                f = face[i]
                key = lo[f, axis]
                k = i - gap
                while k >= s and lo[face[k], axis] > key:
                    face[k + gap] = face[k]
                    k -= gap
                face[k + gap] = f
            gap //= 3


@njit(cache=True)
def face_boxes(T):  # pragma: no cover - compiled
    """Each face's box: lo (m, 3), hi (m, 3), and its largest extent (m,): the numpy path's
    ``T.min(axis=1)``, ``T.max(axis=1)`` and ``(hi - lo).max(axis=1)``, in one pass."""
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


@njit(cache=True)
def box_cells(lo, hi, origin, size):  # pragma: no cover - compiled
    """Each box's lowest and highest grid cell, c0 and c1 (m, 3) int64 (the numpy path's
    ``np.floor((lo - origin) / size)``, the same operations), the cells it covers (m,), and the
    highest cell index per axis (3,)."""
    m = lo.shape[0]
    c0 = np.empty((m, 3), np.int64)
    c1 = np.empty((m, 3), np.int64)
    span = np.empty(m, np.int64)
    top = np.zeros(3, np.int64)
    for f in range(m):
        n = 1
        for k in range(3):
            a = np.int64(np.floor((lo[f, k] - origin[k]) / size))
            b = np.int64(np.floor((hi[f, k] - origin[k]) / size))
            c0[f, k], c1[f, k] = a, b
            n *= b - a + 1
            if f == 0 or b > top[k]:
                top[k] = b
        span[f] = n
    return c0, c1, span, top


@njit(cache=True)
def cell_entries(c0, c1, small, dims, total):  # pragma: no cover - compiled
    """(cell, face) int64: one entry per grid cell each small box covers (``total`` in all), faces
    ascending; the numpy path's ``_entries``, in its order."""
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


@njit(cache=True)
def counting_sort(cell, face, n):  # pragma: no cover - compiled
    """(cell, face) entries stably sorted by cell id, ids in [0, n): the same order as a stable
    argsort of ``cell``, in linear time."""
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


@njit(cache=True)
def face_planes(T):  # pragma: no cover - compiled
    """``crossing_filter._planes`` in one pass: the same products and sums, so the same figures."""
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
