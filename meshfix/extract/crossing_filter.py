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
output).

Below :data:`COMPILED_MIN_FACES` faces (or :data:`COLD_COMPILED_MIN_FACES` while numba is not
loaded) the pair loop is vectorized numpy (:mod:`meshfix.extract.crossing_numpy`: a sweep over
each cell's boxes, the plane proof, then the axis plane, in columns), with the arithmetic in the
same order as a scalar loop would do it, so nothing compiles on a first run of a small mesh and
``meshfix info`` of a 70k-face mesh loads no numba: this filter sits on the default exact path,
where numba kernels cost seconds of compile after an install. Above it the pair loop runs compiled
(:mod:`meshfix.extract.crossing_kernels`, the same proofs and the same operations, about 3 times
faster: 0.07 s against 0.2 s on the 69k-face stanford bunny, but 0.6 s to load numba and the
kernels in a fresh process). Where most pairs need the full test (a flat grid output's coplanar
neighbours: 1.4 s in numpy for 110k faces) the numpy loop hands over to the compiled one after its
first batch (:data:`HARD_SHARE`).

Degenerate faces, repeated faces and what no such plane separates stay
undecided and go to the exact test. So the filter never changes the exact test's answer: it
only removes pairs whose answer is "no crossing" with certainty.
"""

from __future__ import annotations

import sys

import numpy as np

from meshfix.extract import crossing_kernels, crossing_numpy
from meshfix.extract.crossing_kernels import certain_sign, orient_det

MAX_CELLS = 64
"""A box spanning more cells than this is tested against every other box instead."""

CELL_FACTOR = 2.0
"""Grid cells are this many times the median box extent."""

COMPILED_MIN_FACES = 10_000
"""From this many faces up the pair loop runs compiled (:mod:`meshfix.extract.crossing_kernels`,
a one-time compile of about 4 s) once numba is loaded; below it, numpy decides the same pairs in
about 0.05 s or less."""

COLD_COMPILED_MIN_FACES = 200_000
"""From this many faces up the pair loop runs compiled even when numba is not loaded yet. Loading
numba and the loop's cached kernels costs about 0.6 s of CPU in a fresh process, what the numpy loop
takes on about 200k faces (0.2 s at 69k: ``meshfix info`` of the stanford bunny imports no numba)."""

CHUNK = 1 << 20
"""Candidate pairs tested per numpy batch (about 200 MB of temporaries at most)."""


def undecided_faces(V, F, *, compiled: bool | None = None) -> np.ndarray:
    """Faces of (V, F) in some pair that the float filter cannot prove apart.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    compiled : bool or None
        Set up and test the candidate pairs in compiled loops (True) or in numpy (False): the same faces
        either way. None: compiled from :data:`COMPILED_MIN_FACES` faces up if numba is loaded
        already, else from :data:`COLD_COMPILED_MIN_FACES` up, or from :data:`COMPILED_MIN_FACES`
        up when the first candidate pairs are hard for numpy (:data:`HARD_SHARE`).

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
    auto = compiled is None
    if auto:
        compiled = m >= (COMPILED_MIN_FACES if _numba_loaded() else COLD_COMPILED_MIN_FACES)
    if compiled:  # the numpy steps below, in compiled passes (the same figures and entry order)
        lo, hi, ext = crossing_kernels.face_boxes(T)
    else:
        lo = np.minimum(np.minimum(T[:, 0], T[:, 1]), T[:, 2])  # (m, 3)
        hi = np.maximum(np.maximum(T[:, 0], T[:, 1]), T[:, 2])
        ext = (hi - lo).max(axis=1)  # (m,)
    size = float(np.median(ext)) * CELL_FACTOR
    if not np.isfinite(size) or size <= 0:
        size = float(max(ext.max(), 1e-300))
    origin = lo.min(axis=0)
    while True:  # linear cell ids must fit in int64
        if compiled:
            c0, c1, span, top = crossing_kernels.box_cells(lo, hi, origin, size)
        else:
            c0 = np.floor((lo - origin) / size).astype(np.int64)
            c1 = np.floor((hi - origin) / size).astype(np.int64)
            span, top = None, c1.max(axis=0)
        if float(np.prod(top + 1.0)) < 2.0**60:
            break
        size *= 2.0
    if span is None:
        span = (c1 - c0 + 1).prod(axis=1)
    big = span > MAX_CELLS
    small = np.flatnonzero(~big)
    dims = top + 1
    flag = np.zeros(m, np.bool_)
    if not compiled and not _numpy_pairs(T, F, lo, hi, c0, c1, small, dims, flag,
                                         hard_stop=auto and m >= COMPILED_MIN_FACES):
        compiled = True  # hard pairs (a grid output's coplanar faces): numba is worth loading
    if compiled:
        cell, face = crossing_kernels.cell_entries(c0, c1, small, dims, int(span[small].sum()))
        if float(np.prod(dims.astype(np.float64))) <= 4.0 * len(cell) + 1024:
            cell, face = crossing_kernels.counting_sort(cell, face, int(np.prod(dims)))
        else:
            order = np.argsort(cell, kind="stable")  # faces ascending within a cell: pairs come as a < b
            cell, face = cell[order], face[order]
        N, M = crossing_kernels.face_planes(T)
        starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1], True])
        crossing_kernels.grid_pairs(T, F, N, M, lo, hi, c0, cell, dims, face, starts, flag)
    for a in np.flatnonzero(big):
        b = np.flatnonzero(_overlap(lo, hi, a, slice(None)))
        b = b[b != a]
        for s in range(0, len(b), CHUNK):
            bs = b[s:s + CHUNK]
            ass = np.full(len(bs), a)
            bad = ~(_axis_plane_apart(T, F, ass, bs) | _apart(T, F, ass, bs))
            flag[bs[bad]] = True
            flag[a] |= bad.any()
    return np.flatnonzero(flag)


def _numba_loaded() -> bool:
    return "numba" in sys.modules


HARD_SHARE = 0.05
"""The numpy pair loop hands over to the compiled one (from :data:`COMPILED_MIN_FACES` faces up)
when more than this share of its first candidate pairs is left to the full test after the plane
and axis proofs: about 15% on a flat grid output (coplanar neighbours), where numpy takes 1.4 s
for 110k faces against 0.7 s for loading numba and the compiled loop; 0.6% on the bunny."""


def _numpy_pairs(T, F, lo, hi, c0, c1, small, dims, flag, *, hard_stop: bool = False) -> bool:
    """The compiled pair loop's work in numpy (:mod:`meshfix.extract.crossing_numpy`): flag both
    faces of every candidate pair among ``small`` that no proof settles. With ``hard_stop``, give
    up (return False, ``flag`` reset) when the first batch of pairs is hard (:data:`HARD_SHARE`)."""
    TC, FC = crossing_numpy.columns(T), crossing_numpy.columns(F)
    N, M = _planes(T)
    NC, MC = crossing_numpy.columns(N), crossing_numpy.columns(M)
    left, first = [], True
    for a, b in crossing_numpy.candidate_pairs(lo, hi, c0, c1, small, dims):
        k = len(a)
        keep = ~crossing_numpy.plane_apart(TC, NC, MC, a, b, crossing_numpy.shared(FC, a, b))
        a, b = a[keep], b[keep]
        keep = ~crossing_numpy.plane_apart(TC, NC, MC, b, a, crossing_numpy.shared(FC, b, a))
        a, b = a[keep], b[keep]
        keep = ~crossing_numpy.axis_plane_apart(TC, FC, a, b)
        a, b = a[keep], b[keep]
        if first and hard_stop and len(a) > HARD_SHARE * k:
            flag[:] = False
            return False
        first = False
        left.append((a, b))
    a = np.concatenate([a for a, _ in left]) if left else np.zeros(0, np.int64)
    b = np.concatenate([b for _, b in left]) if left else np.zeros(0, np.int64)
    for s in range(0, len(a), CHUNK):
        x, y = a[s:s + CHUNK], b[s:s + CHUNK]
        bad = ~_apart(T, F, x, y)
        flag[x[bad]] = True
        flag[y[bad]] = True
    return True


def _overlap(lo, hi, a, b):
    """Whether the closed boxes of faces a and b overlap (broadcast over index arrays)."""
    return ~((lo[a] > hi[b]) | (lo[b] > hi[a])).any(axis=-1)


def _orient(a, b, c, p):
    """Certain sign (-1, 0 = unknown, +1) of orient(a, b, c, p) = det[b − a, c − a, p − a] in
    float64, for (k, 3) arrays of points (:func:`meshfix.extract.crossing_kernels.orient_det`)."""
    return certain_sign(*orient_det(*(b - a).T, *(c - a).T, *(p - a).T))


def _planes(T):
    """Each face's orientation minors: N (m, 3), and M (m, 3), their absolute products' sums.

    With u = b − a, v = c − a of face (a, b, c) and w = p − a, orient(a, b, c, p) = w · N with
    N = u × v, each minor rounded as fl(fl(u_i v_j) − fl(u_j v_i)); its permanent is
    Σ_k |w_k| M_k with M_k = |fl(u_i v_j)| + |fl(u_j v_i)|. This is Shewchuk's orient3d evaluation
    (expanded along the row w instead of the row u of :func:`_orient`; the error bound is the
    same for either row), so :func:`meshfix.extract.crossing_numpy.plane_apart` is certain exactly
    where its bound says so.
    """
    ux, uy, uz = (T[:, 1] - T[:, 0]).T
    vx, vy, vz = (T[:, 2] - T[:, 0]).T
    p = np.stack([uy * vz, uz * vx, ux * vy], axis=1)
    q = np.stack([uz * vy, ux * vz, uy * vx], axis=1)
    return p - q, np.abs(p) + np.abs(q)


def _shared(F, f, g):
    """(k, 3) bool: which corners of face g are corners of face f, by index."""
    Ff, Fg = F[f], F[g]
    return (Fg[:, :, None] == Ff[:, None, :]).any(axis=2)


def _one_sided(o, skip):
    """Whether the signs o (k, 3) of the corners not marked skip (k, 3) are all nonzero and equal,
    at least one of them."""
    pos = ((o > 0) | skip).all(axis=1)
    neg = ((o < 0) | skip).all(axis=1)
    return (pos | neg) & ~skip.all(axis=1)


def _apart(T, F, a, b):
    """Whether faces a and b (index arrays) provably meet only in what their indices share."""
    out = np.zeros(len(a), np.bool_)
    if len(a) == 0:
        return out
    TA, TB = T[a], T[b]  # (k, 3, 3)
    sa, sb = _shared(F, b, a), _shared(F, a, b)  # corners of A in B, of B in A
    shared = sa.sum(axis=1)
    live = shared < 3
    # the unshared corners of one face strictly on one side of the other's plane (for a shared
    # edge: the fourth corner strictly off the other face's plane)
    oa = np.stack([_orient(TA[:, 0], TA[:, 1], TA[:, 2], TB[:, i]) for i in range(3)], axis=1)
    ob = np.stack([_orient(TB[:, 0], TB[:, 1], TB[:, 2], TA[:, i]) for i in range(3)], axis=1)
    out |= live & (_one_sided(oa, sb) | _one_sided(ob, sa))
    # nearly coplanar faces: a plane through an edge of one face, across it
    todo = live & ~out
    FA, FB = F[a], F[b]
    out[todo] = (_edge_planes(TA[todo], TB[todo], FA[todo], FB[todo])
                 | _edge_planes(TB[todo], TA[todo], FB[todo], FA[todo]))
    # one shared vertex v: a plane through v, a_i and b_j with the other corners a_k, b_l strictly on
    # opposite sides leaves A and B meeting only in [v, a_i] ∩ [v, b_j] = {v}
    todo = np.flatnonzero(live & ~out & (shared == 1))
    if len(todo):
        iv = np.argmax(sa[todo], axis=1)
        jv = np.argmax(sb[todo], axis=1)
        A, B = TA[todo], TB[todo]
        r = np.arange(len(todo))
        v = A[r, iv]
        hit = np.zeros(len(todo), np.bool_)
        for di in (1, 2):
            i, k = (iv + di) % 3, (iv + 3 - di) % 3
            for dj in (1, 2):
                j, q = (jv + dj) % 3, (jv + 3 - dj) % 3
                o1 = _orient(v, A[r, i], B[r, j], A[r, k])
                o2 = _orient(v, A[r, i], B[r, j], B[r, q])
                hit |= (o1 != 0) & (o2 != 0) & (o1 != o2)
        out[todo] = hit
    return out


def _axis_plane_apart(T, F, a, b):
    """Whether faces a and b (index arrays) are apart along an axis plane x_u = t, by exact
    comparisons of their corner coordinates: what ``crossing_kernels._axis_plane_apart`` decides
    for one pair (its docstring has the proof), for many.

    With A's corners all at x_u ≤ t and B's at x_u ≥ t, A ∩ B lies in the plane, inside the box of
    A's corners on it intersected with the box of B's: an empty box proves them apart, and so does
    a box that is one point when that point is a corner of A whose index B shares."""
    TA, TB = T[a], T[b]  # (k, 3, 3)
    k = len(a)
    out = np.zeros(k, np.bool_)
    shared = (F[a][:, :, None] == F[b][:, None, :]).any(axis=2)  # corner i of A is a corner of B
    for u in range(3):
        au, bu = TA[:, :, u], TB[:, :, u]
        amax, amin, bmax, bmin = au.max(axis=1), au.min(axis=1), bu.max(axis=1), bu.min(axis=1)
        first = amax <= bmin
        second = ~first & (bmax <= amin)
        out |= (first & (amax < bmin)) | (second & (bmax < amin))
        touch = (first & (amax == bmin)) | (second & (bmax == amin))
        t = np.where(first, amax, bmax)
        on_a, on_b = au == t[:, None], bu == t[:, None]
        empty = np.zeros(k, np.bool_)
        point = np.ones(k, np.bool_)
        P = np.empty((k, 3))
        P[:, u] = t
        for w in range(3):
            if w == u:
                continue
            lo = np.maximum(np.where(on_a, TA[:, :, w], np.inf).min(axis=1),
                            np.where(on_b, TB[:, :, w], np.inf).min(axis=1))
            hi = np.minimum(np.where(on_a, TA[:, :, w], -np.inf).max(axis=1),
                            np.where(on_b, TB[:, :, w], -np.inf).max(axis=1))
            empty |= lo > hi
            point &= ~(lo < hi)
            P[:, w] = lo
        at_corner = ((TA == P[:, None, :]).all(axis=2) & shared).any(axis=1)
        out |= touch & (empty | (point & at_corner))
    return out


def _edge_planes(TA, TB, FA, FB):
    """Whether some plane through an edge (i, j) of A and the point a_i + n_A (n_A: A's float normal)
    has A's third corner strictly on one side and every corner of B strictly on the other, except
    corners that are a_i or a_j by index. Then A touches the plane only along [a_i, a_j], and B only
    at those shared corners, so the faces meet only in what they share. (k, 3, 3) corners, (k, 3)
    indices."""
    ux, uy, uz = (TA[:, 1] - TA[:, 0]).T
    vx, vy, vz = (TA[:, 2] - TA[:, 0]).T
    n = np.stack([uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx], axis=1)
    out = np.zeros(len(TA), np.bool_)
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        r = TA[:, i] + n
        sa = _orient(TA[:, i], TA[:, j], r, TA[:, k])
        ok = sa != 0
        for q in range(3):
            skip = (FB[:, q] == FA[:, i]) | (FB[:, q] == FA[:, j])
            ok &= skip | (_orient(TA[:, i], TA[:, j], r, TB[:, q]) == -sa)
        out |= ok
    return out


def coplanar_pairs(V, F, pairs) -> np.ndarray:
    """(k,) bool: for each pair of faces, whether all corners of the second may lie in the plane of
    the first (no orientation sign is certain), i.e. whether the pair may overlap in a plane."""
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    pairs = np.ascontiguousarray(pairs, np.int64).reshape(-1, 2)
    A, B = V[F[pairs[:, 0]]], V[F[pairs[:, 1]]]  # (k, 3, 3)
    return np.all([_orient(A[:, 0], A[:, 1], A[:, 2], B[:, i]) == 0 for i in range(3)], axis=0)
