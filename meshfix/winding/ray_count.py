"""The winding number of a closed triangle chain, counted along a vertical ray.

For a closed chain (every edge's net directed multiplicity zero, as in a closed oriented mesh),
w(q) is an integer off its faces: the signed count of the faces that the ray from q upward (+z)
passes through, +1 where a face's corners run counter-clockwise seen from above (its normal
points up: the ray leaves the inside there), −1 where they run clockwise.

The count is decided face by face with the float predicates below, and it is exact because they
are *consistent*: whether q's projection is on the left of an edge is computed once per edge, from
its two corners in the order of their vertex indices (the smaller first), the same float
expression for every face that uses the edge, whichever way it runs there. So the faces around
an edge never both claim, or both miss, a ray that passes over it (the net count is constant
across it, as for the exact chain), and the count is the winding number wherever q is off the faces
by more than the rounding of the height test (q below or above a face's plane). An edge test
that is exactly 0, or a height test that is 0, leaves the point ``unsure`` (its caller decides it
another way); on random points that does not happen in practice.

The work is the pairs of (point, face) whose boxes overlap in the xy plane: points and faces are
binned on a grid of cells over the points' xy box (a few points a cell), so a point meets the
faces above and below it (the chain's depth there), not all of them.
"""

from __future__ import annotations

import sys

import numpy as np

from meshfix.jit import njit

POINTS_PER_CELL = 4
"""The grid's cells hold about this many points."""

CHUNK = 2_000_000
"""Most (point, face) pairs tested in one numpy batch."""

NUMPY_MAX_PAIRS = 30_000
"""Up to this many (point, face) pairs the count runs in numpy; above, the compiled loop
(:func:`_count_kernel`: the same tests in the same arithmetic, 5–30 ms where numpy took 50–400 ms on
90k–630k pairs), once numba is loaded in this process ..."""

NUMPY_ALONE_PAIRS = 300_000
"""... or above this many: a small repair that loaded no kernel does not load numba for the count
alone (setting it up costs a third of a second, issue 19)."""


def ray_winding(V, F, Q, *, weight=None, compiled: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The winding number of the closed chain (V, F) at Q by the upward ray's signed crossings.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        A closed chain: every edge's net directed multiplicity (with ``weight``) is zero.
    Q : (k, 3) float64
    weight : (m,) int64, optional
        Each face's multiplicity (default 1).
    compiled : bool, optional
        The compiled loop or numpy (default: by the work, :data:`NUMPY_MAX_PAIRS`,
        :data:`NUMPY_ALONE_PAIRS`).

    Returns
    -------
    w : (k,) int64
    unsure : (k,) bool
        Points where an edge or height test was exactly zero (``w`` is then not to be trusted).

    Example
    -------
    >>> from meshfix import synthetic
    >>> w, unsure = ray_winding(*synthetic.icosphere(2), [[0.01, 0.02, 0], [0.1, 0.2, 3.0], [2, 0, 0]])
    >>> w.tolist(), bool(unsure.any())
    ([1, 0, 0], False)
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    Q = np.asarray(Q, np.float64).reshape(-1, 3)
    weight = np.ones(len(F), np.int64) if weight is None else np.asarray(weight, np.int64)
    w = np.zeros(len(Q), np.int64)
    unsure = np.zeros(len(Q), bool)
    if len(Q) == 0 or len(F) == 0:
        return w, unsure
    lo, hi = Q[:, :2].min(axis=0), Q[:, :2].max(axis=0)
    g = max(1, int(np.sqrt(len(Q) / POINTS_PER_CELL)))
    size = np.maximum(hi - lo, 1e-300) / g
    qc = np.minimum(((Q[:, :2] - lo) / size).astype(np.int64), g - 1)
    qcell = qc[:, 0] * g + qc[:, 1]
    order = np.argsort(qcell, kind="stable")
    cptr = np.searchsorted(qcell[order], np.arange(g * g + 1))
    T = V[F]
    # the cells each face's xy box covers (clipped to the points' box; faces outside it meet no point)
    c0 = np.floor((T[:, :, :2].min(axis=1) - lo) / size).astype(np.int64)
    c1 = np.floor((T[:, :, :2].max(axis=1) - lo) / size).astype(np.int64)
    c0, c1 = np.clip(c0, 0, g), np.clip(c1, -1, g - 1)  # a face beyond the points' box covers no cell
    # the pairs, from a table of points per cell summed over the cells' lower-left rectangles
    S = np.zeros((g + 1, g + 1), np.int64)
    S[1:, 1:] = np.diff(cptr).reshape(g, g).cumsum(axis=0).cumsum(axis=1)
    x0, y0, x1, y1 = c0[:, 0], c0[:, 1], np.maximum(c1[:, 0] + 1, c0[:, 0]), np.maximum(c1[:, 1] + 1, c0[:, 1])
    pairs = int((S[x1, y1] - S[x0, y1] - S[x1, y0] + S[x0, y0]).sum())
    if compiled is None:
        compiled = pairs > NUMPY_MAX_PAIRS and ("numba" in sys.modules or pairs > NUMPY_ALONE_PAIRS)
    if compiled:
        _count_kernel(Q, order, cptr, g, c0, c1, F, V, weight, w, unsure)
        return w, unsure
    nx, ny = np.maximum(c1[:, 0] - c0[:, 0] + 1, 0), np.maximum(c1[:, 1] - c0[:, 1] + 1, 0)
    ncell = nx * ny
    f_of = np.repeat(np.arange(len(F)), ncell)
    local = np.arange(int(ncell.sum())) - np.repeat(np.cumsum(ncell) - ncell, ncell)
    cell = (c0[f_of, 0] + local // ny[f_of]) * g + c0[f_of, 1] + local % ny[f_of]
    npts = cptr[cell + 1] - cptr[cell]
    # per face, one row: each edge's first corner (in index order), its direction, and whether the
    # face runs it that way (the same differences the kernel takes), then its normal and first corner
    E0, E1 = F, np.roll(F, -1, axis=1)
    fwd = E0 < E1
    A = V[np.where(fwd, E0, E1)][:, :, :2]  # (m, 3, 2)
    B = V[np.where(fwd, E1, E0)][:, :, :2]
    sgn = np.where(fwd, 1.0, -1.0)[:, :, None]
    normal = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    K = np.ascontiguousarray(np.concatenate([np.concatenate([A, B - A, sgn], axis=2).reshape(-1, 15), normal,
                                             T[:, 0]], axis=1))  # (m, 21)
    starts = np.cumsum(npts) - npts
    cuts = np.unique(np.append(np.searchsorted(starts, np.arange(0, int(npts.sum()), CHUNK)), len(npts)))
    for k0, k1 in zip(cuts[:-1], cuts[1:]):  # blocks of whole (face, cell) entries, about CHUNK pairs each
        ent = np.arange(k0, k1)
        cnt = npts[ent]
        pair_ent = np.repeat(ent, cnt)
        pos = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        pt = order[cptr[cell[pair_ent]] + pos]
        f = f_of[pair_ent]
        _count(w, unsure, Q, pt, f, K, weight)
    return w, unsure


def _count(w, unsure, Q, pt, f, K, weight):
    """Add the signed crossings of the pairs (points pt, faces f, rows K of :func:`ray_winding`) to w;
    mark the unsure points."""
    qx, qy, qz = Q[pt, 0], Q[pt, 1], Q[pt, 2]
    R = K[f]
    s0, s1, s2 = ((R[:, 5 * j + 2] * (qy - R[:, 5 * j + 1]) - R[:, 5 * j + 3] * (qx - R[:, 5 * j])) * R[:, 5 * j + 4]
                  for j in range(3))
    # (column by column: numpy's reductions along a short axis cost more than the tests)
    pos = (s0 > 0.0) & (s1 > 0.0) & (s2 > 0.0)
    neg = (s0 < 0.0) & (s1 < 0.0) & (s2 < 0.0)
    zero = (s0 == 0.0) | (s1 == 0.0) | (s2 == 0.0)
    nz = R[:, 17]
    h = R[:, 15] * (qx - R[:, 18]) + R[:, 16] * (qy - R[:, 19]) + nz * (qz - R[:, 20])
    inside = pos | neg
    above = h * nz < 0.0  # the face's plane is above q along +z
    # q on the closure of the face's projection, on an edge's line: a face projected to a segment (a
    # vertical edge gives it a side that is 0 everywhere) is not crossed, and leaves no point unsure
    edge = zero & (((s0 >= 0.0) & (s1 >= 0.0) & (s2 >= 0.0)) | ((s0 <= 0.0) & (s1 <= 0.0) & (s2 <= 0.0)))
    unsure[pt[edge | (inside & (h == 0.0))]] = True
    hit = inside & above
    w += np.rint(np.bincount(pt[hit], weights=np.where(pos[hit], 1, -1) * weight[f[hit]],
                             minlength=len(w))).astype(np.int64)


@njit(cache=True)
def _count_kernel(Q, order, cptr, g, c0, c1, F, V, weight, w, unsure):  # pragma: no cover - compiled
    """:func:`_count` over every face's cells and their points, in a loop."""
    A = np.empty((3, 2))
    B = np.empty((3, 2))
    sg = np.empty(3)
    for f in range(F.shape[0]):
        if c0[f, 0] > c1[f, 0] or c0[f, 1] > c1[f, 1]:
            continue
        for j in range(3):
            u, v = F[f, j], F[f, (j + 1) % 3]
            if u < v:
                A[j, 0], A[j, 1], B[j, 0], B[j, 1], sg[j] = V[u, 0], V[u, 1], V[v, 0], V[v, 1], 1.0
            else:
                A[j, 0], A[j, 1], B[j, 0], B[j, 1], sg[j] = V[v, 0], V[v, 1], V[u, 0], V[u, 1], -1.0
        p0, p1, p2 = F[f, 0], F[f, 1], F[f, 2]
        e1x, e1y, e1z = V[p1, 0] - V[p0, 0], V[p1, 1] - V[p0, 1], V[p1, 2] - V[p0, 2]
        e2x, e2y, e2z = V[p2, 0] - V[p0, 0], V[p2, 1] - V[p0, 1], V[p2, 2] - V[p0, 2]
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        for cx in range(c0[f, 0], c1[f, 0] + 1):
            for cy in range(c0[f, 1], c1[f, 1] + 1):
                cell = cx * g + cy
                for t in range(cptr[cell], cptr[cell + 1]):
                    p = order[t]
                    qx, qy = Q[p, 0], Q[p, 1]
                    npos = 0
                    nneg = 0
                    nzero = 0
                    for j in range(3):
                        sd = ((B[j, 0] - A[j, 0]) * (qy - A[j, 1]) - (B[j, 1] - A[j, 1]) * (qx - A[j, 0])) * sg[j]
                        if sd > 0.0:
                            npos += 1
                        elif sd < 0.0:
                            nneg += 1
                        else:
                            nzero += 1
                    if nzero > 0:
                        if npos == 0 or nneg == 0:
                            unsure[p] = True
                        continue
                    if npos != 3 and nneg != 3:
                        continue
                    h = nx * (Q[p, 0] - V[p0, 0]) + ny * (Q[p, 1] - V[p0, 1]) + nz * (Q[p, 2] - V[p0, 2])
                    if h == 0.0:
                        unsure[p] = True
                    elif h * nz < 0.0:
                        w[p] += weight[f] if npos == 3 else -weight[f]
