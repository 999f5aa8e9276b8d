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
``MAX_CELLS`` cells are tested against every box instead, all of them in one batch (a hole fill's
faces are often all big against its median face); on the compiled path each such box looks up the
grid's cells it covers instead (:func:`meshfix.extract.crossing_kernels.big_pairs`). Up to
:data:`ALL_PAIRS_MAX` pairs of the other faces (a few hundred faces), the numpy loop compares every
pair's boxes at once instead of setting up the grid. Each cell is swept along the axis the boxes
are shortest on (:func:`meshfix.extract.crossing_kernels.sweep_axis`), and the compiled path halves
the cells while its work estimate falls (:func:`_compiled_grid`), for meshes whose box sizes spread
widely (the caps of an extruded outline as long slivers). Which faces are flagged does not depend
on the grid or the sweep.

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
  (:func:`meshfix.extract.crossing_numpy.axis_plane_apart`; tried first, being only comparisons): the faces then meet only
  where both touch the plane, which settles them when that is one vertex they share (or nothing).
  On the 110,588-face grid output of broken/cube_no_bottom.obj at N = 96 (flat faces: every vertex
  on a grid line, coplanar neighbours) it leaves no face to CGAL instead of 91,210 (8–10 s before),
  and none of 53,774 on casting_inverted's 353,626-face output at N = 256. Failing that, a line in
  the plane through two corners of one face that are on it, with the other face's corners on the
  plane strictly across (but for shared ones), by Shewchuk's orient2d filter
  (``crossing_kernels._hulls_apart``): it settles coplanar faces in an axis plane and a wall's corner
  touching a cap there (thingi10k 79741's butterfly: no face left to CGAL instead of 1020;
  adis16480: none instead of 438).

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
    origin = np.array([lo[:, k].min() for k in range(3)])  # per column: min(axis=0) is slow on (m, 3)
    axis = crossing_kernels.sweep_axis(lo, hi)
    if compiled:
        c0, c1, span, top = _compiled_grid(lo, hi, origin, size, axis)
    else:
        c0, c1, span, top = _grid(lo, hi, origin, size)
    big = span > MAX_CELLS
    small = np.flatnonzero(~big)
    dims = top + 1
    flag = np.zeros(m, np.bool_)
    if not compiled and not _numpy_pairs(T, F, lo, hi, c0, c1, small, dims, flag, axis=axis,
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
        crossing_kernels.grid_pairs(T, F, N, M, lo, hi, c0, cell, dims, face, starts, flag, axis)
        crossing_kernels.big_pairs(T, F, N, M, lo, hi, c0, c1, cell, dims, face, np.flatnonzero(big), flag)
    else:
        _big_pairs(T, F, lo, hi, np.flatnonzero(big), flag)
    return np.flatnonzero(flag)


def _grid(lo, hi, origin, size):
    """Each box's lowest and highest cell c0, c1 (m, 3) int64, the cells it covers (m,) and the
    highest cell per axis (3,), on a grid of cells of ``size`` from ``origin`` (doubled until the
    linear cell ids fit in int64)."""
    while True:
        c0 = np.floor((lo - origin) / size).astype(np.int64)
        c1 = np.floor((hi - origin) / size).astype(np.int64)
        top = c1.max(axis=0)
        if float(np.prod(top + 1.0)) < 2.0**60:
            return c0, c1, (c1 - c0 + 1).prod(axis=1), top
        size *= 2.0


def _compiled_grid(lo, hi, origin, size, axis):
    """:func:`_grid` in compiled passes, with the cell size chosen by the pair loops' work.

    Cells of twice the median box are right for a mesh whose faces are alike (a scan, a grid
    output: about 16 entries per cell). Where the boxes' sizes spread widely (long slivers of a
    triangulated outline next to short walls: the 14.7k-face butterfly of thingi10k 79741), such
    cells hold a thousand faces each (there the sweep along the short axis leaves 0.82M pairs of
    entries for 0.29M pairs of overlapping boxes). Then the cells are halved while the work estimate
    (:func:`meshfix.extract.crossing_kernels.grid_cost`: pairs of entries per cell, and the big
    faces' lookups) falls, up to :data:`HALVINGS` times, and the cheapest grid is kept. Any grid
    gives the same flagged faces (every pair of overlapping boxes is tested once, whatever the cells).
    """
    best, best_work = None, np.inf
    mean = float(np.nanmean(hi[:, axis] - lo[:, axis]))  # the boxes' mean length along the sweep
    for _ in range(HALVINGS + 1):
        while True:  # linear cell ids must fit in int64
            c0, c1, span, top = crossing_kernels.box_cells(lo, hi, origin, size)
            if float(np.prod(top + 1.0)) < 2.0**60:
                break
            size *= 2.0
        big = span > MAX_CELLS
        small = np.flatnonzero(~big)
        entries = int(span[small].sum())
        if float(np.prod(top + 1.0)) > crossing_kernels.DENSE_INDEX * entries + 1024:
            break  # a sparse grid: no dense count per cell; finer cells would be sparser still
        limit = best_work if np.isfinite(best_work) else np.iinfo(np.int64).max // 2
        # a cell's entries spread over about size + mean along the sweep; two of them overlap there
        # when their starts are closer than about twice the mean
        swept = min(1.0, 2.0 * mean / (size + mean)) if np.isfinite(mean) else 1.0
        work = entries + crossing_kernels.grid_cost(c0, c1, small, np.flatnonzero(big), top + 1, swept,
                                                    int(limit))
        if work >= best_work:
            break
        best, best_work = (c0, c1, span, top), work
        if work <= GOOD_WORK * len(lo):
            break
        size /= 2.0
    return best if best is not None else (c0, c1, span, top)


HALVINGS = 6
"""At most this many halvings of the cell size, by :func:`_compiled_grid`."""

GOOD_WORK = 32
"""A grid whose work estimate is at most this many box tests per face is kept as it is."""


def _big_pairs(T, F, lo, hi, big, flag):
    """Flag both faces of every pair (a, b), a in ``big``, b any other face whose box overlaps a's,
    that the proofs leave undecided (:func:`_undecided_pairs`), all big faces' pairs in one batch:
    a mesh's hole fills are often all big against its median face (a hundred of them on 350 faces,
    where one batch per big face took 0.3 s)."""
    if len(big) == 0:
        return
    per = max(1, CHUNK // max(len(lo), 1))  # big faces whose overlaps are found at once
    A, B = [], []
    for s in range(0, len(big), per):
        g = big[s:s + per]
        i, b = np.nonzero(_overlap(lo, hi, g[:, None], np.arange(len(lo))[None, :]))
        a = g[i]
        A.append(a[b != a])
        B.append(b[b != a])
    a, b = np.concatenate(A), np.concatenate(B)
    if len(a):
        cols = _columns(T, F)
        for s in range(0, len(a), CHUNK):
            x, y = _undecided_pairs(T, F, cols, a[s:s + CHUNK], b[s:s + CHUNK])
            flag[x] = True
            flag[y] = True


def _numba_loaded() -> bool:
    return "numba" in sys.modules


HARD_SHARE = 0.05
"""The numpy pair loop hands over to the compiled one (from :data:`COMPILED_MIN_FACES` faces up)
when more than this share of its first candidate pairs is left to the full test after the plane
and axis proofs: about 15% on a flat grid output (coplanar neighbours), where numpy takes 1.4 s
for 110k faces against 0.7 s for loading numba and the compiled loop; 0.6% on the bunny."""

ALL_PAIRS_MAX = 1 << 17
"""Up to this many pairs of small faces (about 510 faces), the numpy loop tests every pair's boxes
at once instead of going through the grid, whose set-up costs several ms of numpy calls: the
same pairs (those whose boxes overlap, each once, a < b)."""


def _columns(T, F):
    """The columns :func:`_undecided_pairs` reads: corners, indices, plane minors and permanents."""
    N, M = _planes(T)
    return (crossing_numpy.columns(T), crossing_numpy.columns(F), crossing_numpy.columns(N),
            crossing_numpy.columns(M))


def _cheap_undecided(cols, a, b):
    """The pairs (a, b) that the plane proofs from the face minors (either way round) and the axis
    planes leave undecided."""
    TC, FC, NC, MC = cols
    keep = ~crossing_numpy.plane_apart(TC, NC, MC, a, b, crossing_numpy.shared(FC, a, b))
    a, b = a[keep], b[keep]
    keep = ~crossing_numpy.plane_apart(TC, NC, MC, b, a, crossing_numpy.shared(FC, b, a))
    a, b = a[keep], b[keep]
    keep = ~crossing_numpy.axis_plane_apart(TC, FC, a, b)
    return a[keep], b[keep]


def _undecided_pairs(T, F, cols, a, b):
    """The pairs (a, b) that no proof settles: :func:`_cheap_undecided`, then :func:`_apart`."""
    a, b = _cheap_undecided(cols, a, b)
    bad = ~_apart(T, F, a, b)
    return a[bad], b[bad]


def _numpy_pairs(T, F, lo, hi, c0, c1, small, dims, flag, *, axis: int = 0, hard_stop: bool = False) -> bool:
    """The compiled pair loop's work in numpy (:mod:`meshfix.extract.crossing_numpy`): flag both
    faces of every candidate pair among ``small`` that no proof settles. With ``hard_stop``, give
    up (return False, ``flag`` reset) when the first batch of pairs is hard (:data:`HARD_SHARE`)."""
    cols = _columns(T, F)
    left, first = [], True
    if len(small) * (len(small) - 1) // 2 <= ALL_PAIRS_MAX:
        batches = [_all_pairs(lo, hi, small)]
    else:
        batches = crossing_numpy.candidate_pairs(lo, hi, c0, c1, small, dims, axis)
    for a, b in batches:
        k = len(a)
        a, b = _cheap_undecided(cols, a, b)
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


def _all_pairs(lo, hi, small):
    """(a, b): the pairs of faces in ``small`` (ascending) whose closed boxes overlap, each once,
    a < b (the box of every pair compared at once, axis by axis)."""
    L, H = lo[small], hi[small]
    ok = np.triu(np.ones((len(small), len(small)), np.bool_), 1)
    for q in range(3):  # as _overlap: a NaN coordinate overlaps, and no proof settles its pairs
        ok &= ~(L[:, q, None] > H[None, :, q])
        ok &= ~(L[None, :, q] > H[:, q, None])
    i, j = np.nonzero(ok)
    return small[i], small[j]


def _overlap(lo, hi, a, b):
    """Whether the closed boxes of faces a and b overlap (broadcast over index arrays)."""
    return ~((lo[a] > hi[b]) | (lo[b] > hi[a])).any(axis=-1)


def _orient(a, b, c, p):
    """Certain sign (-1, 0 = unknown, +1) of orient(a, b, c, p) = det[b − a, c − a, p − a] in
    float64, for (..., 3) arrays of points (:func:`meshfix.extract.crossing_kernels.orient_det`).
    The arrays broadcast; many orientations go in one call (numpy's cost here is per call: a pair
    set of a few hundred takes as long as one of ten thousand)."""
    def axes(x):
        return np.moveaxis(x, -1, 0)

    return certain_sign(*orient_det(*axes(b - a), *axes(c - a), *axes(p - a)))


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
    # edge: the fourth corner strictly off the other face's plane); oa[:, i]: B's corner i against
    # A's plane, ob[:, i]: A's corner i against B's, in one call
    X = np.stack([TA, TB])  # (2, k, 3, 3): each face's corners
    Y = np.stack([TB, TA])  # the other face's
    o = _orient(X[:, :, None, 0], X[:, :, None, 1], X[:, :, None, 2], Y)  # (2, k, 3)
    out |= live & (_one_sided(o[0], sb) | _one_sided(o[1], sa))
    # nearly coplanar faces: a plane through an edge of one face, across it
    todo = np.flatnonzero(live & ~out)
    if len(todo):
        out[todo] = _edge_planes(TA[todo], TB[todo], F[a[todo]], F[b[todo]])
    # one shared vertex v: a plane through v, a_i and b_j with the other corners a_k, b_l strictly on
    # opposite sides leaves A and B meeting only in [v, a_i] ∩ [v, b_j] = {v}
    todo = np.flatnonzero(live & ~out & (shared == 1))
    if len(todo):
        iv = np.argmax(sa[todo], axis=1)
        jv = np.argmax(sb[todo], axis=1)
        A, B = TA[todo], TB[todo]
        r = np.arange(len(todo))
        v = A[r, iv]
        # the four (a_i, b_j) choices, and for each the two orientations (of a_k and of b_l)
        cases = [((iv + di) % 3, (iv + 3 - di) % 3, (jv + dj) % 3, (jv + 3 - dj) % 3)
                 for di in (1, 2) for dj in (1, 2)]
        Ai = np.stack([A[r, i] for i, _, _, _ in cases])  # (4, t, 3)
        Bj = np.stack([B[r, j] for _, _, j, _ in cases])
        P = np.stack([np.stack([A[r, k], B[r, q]]) for _, k, _, q in cases], axis=1)  # (2, 4, t, 3)
        o = _orient(v, Ai, Bj, P)  # (2, 4, t)
        out[todo] = ((o[0] != 0) & (o[1] != 0) & (o[0] != o[1])).any(axis=0)
    return out


def _edge_planes(TA, TB, FA, FB):
    """Whether some plane through an edge (i, j) of one face and the point a_i + n (n: that face's
    float normal) has its third corner strictly on one side and every corner of the other face
    strictly on the other, except corners that are a_i or a_j by index, either face first. Then
    the first face touches the plane only along [a_i, a_j], and the other only at those shared
    corners, so the faces meet only in what they share. (k, 3, 3) corners, (k, 3) indices."""
    X, Y = np.stack([TA, TB]), np.stack([TB, TA])  # (2, k, 3, 3): the face with the edge, the other
    FX, FY = np.stack([FA, FB]), np.stack([FB, FA])
    ux, uy, uz = np.moveaxis(X[:, :, 1] - X[:, :, 0], -1, 0)
    vx, vy, vz = np.moveaxis(X[:, :, 2] - X[:, :, 0], -1, 0)
    n = np.stack([uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx], axis=-1)  # (2, k, 3)
    i, j, k = np.arange(3), (np.arange(3) + 1) % 3, (np.arange(3) + 2) % 3
    P0, P1 = X[:, :, i], X[:, :, j]  # (2, k, 3 edges, 3)
    R = P0 + n[:, :, None, :]
    Q = np.concatenate([X[:, :, k, None], np.broadcast_to(Y[:, :, None], Y.shape[:2] + (3, 3, 3))],
                       axis=3)  # (2, k, 3 edges, 4 points: the third corner, the other's corners)
    o = _orient(P0[:, :, :, None], P1[:, :, :, None], R[:, :, :, None], Q)  # (2, k, 3, 4)
    sa = o[..., 0]
    skip = (FY[:, :, None, :] == FX[:, :, i, None]) | (FY[:, :, None, :] == FX[:, :, j, None])  # (2, k, 3, 3)
    ok = (sa != 0) & (skip | (o[..., 1:] == -sa[..., None])).all(axis=-1)  # (2, k, 3)
    return ok.any(axis=(0, 2))


def coplanar_pairs(V, F, pairs) -> np.ndarray:
    """(k,) bool: for each pair of faces, whether all corners of the second may lie in the plane of
    the first (no orientation sign is certain), i.e. whether the pair may overlap in a plane."""
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    pairs = np.ascontiguousarray(pairs, np.int64).reshape(-1, 2)
    A, B = V[F[pairs[:, 0]]], V[F[pairs[:, 1]]]  # (k, 3, 3)
    return np.all([_orient(A[:, 0], A[:, 1], A[:, 2], B[:, i]) == 0 for i in range(3)], axis=0)
