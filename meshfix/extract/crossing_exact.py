"""The float filter's proofs in exact arithmetic, for the few faces it leaves undecided.

The float filter (:mod:`meshfix.extract.crossing_filter`) leaves a pair to the exact test when no
orientation sign it needs is certain in float64 (faces nearly coplanar, or a corner nearly on the
other face's plane), or when none of its planes separates the faces. Often exact planes settle
them: on the stanford bunny (69k faces) the filter leaves 4 faces, two pairs of faces close
together, and a plane between each pair proves it apart. Testing them here
spares importing libigl and CGAL (0.2 s of a 1 s ``meshfix info``, issue 19).

Each float64 coordinate is an integer times a power of two, so with one common power of two every
coordinate of the faces is an integer, and orient(a, b, c, p) = det[b − a, c − a, p − a] is an
integer computed exactly (Python integers). The proofs are those of
:func:`meshfix.extract.crossing_filter.undecided_faces` (its module docstring has them), with exact
signs, and one more that the float filter lacks, for two faces that share nothing but each cross
the other's plane (the bunny's): all are a plane with one face at or below it and the other at
or above, where one face touches it only at shared corners (:func:`_apart`). The planes tried are
those of the float proofs (a face's plane; through an edge of one face across it; through a
shared vertex and an edge of each face; the axis planes) and the edge-edge planes of the
separating axis test (any two disjoint triangles have one of them between them). The axis planes,
being comparisons, are first tried on all pairs at once
(:func:`meshfix.extract.crossing_numpy.axis_plane_apart`). A pair no plane settles, a zero-area
face, or more than :data:`MAX_FACES` faces: the answer is "unknown" and the exact test (CGAL)
decides as before.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from meshfix.extract import crossing_numpy

MAX_FACES = 32
"""More undecided faces than this go to the exact test directly (at most 496 pairs are tried here)."""


def all_apart(V, F, faces) -> bool:
    """Whether every pair of ``faces`` whose boxes overlap provably meets only in what their
    indices share, in exact arithmetic (False: unknown).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    faces : (k,) int64
        Indices into F, at most :data:`MAX_FACES` of them (more: False).

    Returns
    -------
    bool
        True only when the exact test would report no pair of these faces.

    Example
    -------
    >>> import numpy as np
    >>> V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1e-30], [1, 0, 1e-30], [0, 1, 1e-30]])
    >>> all_apart(V, np.array([[0, 1, 2], [3, 4, 5]]), np.array([0, 1]))
    True
    """
    faces = np.asarray(faces, np.int64)
    if len(faces) > MAX_FACES:
        return False
    T = np.asarray(V, np.float64)[F[faces]]  # (k, 3, 3)
    P = _integers(T)
    if any(_cross(P[f][1] - P[f][0], P[f][2] - P[f][0]) == (0, 0, 0) for f in range(len(faces))):
        return False  # a zero-area face: the exact test decides
    lo, hi = T.min(axis=1), T.max(axis=1)
    pairs = [(i, j) for i, j in combinations(range(len(faces)), 2)
             if (lo[i] <= hi[j]).all() and (lo[j] <= hi[i]).all()]
    if not pairs:
        return True
    # the axis planes are exact comparisons already: all pairs at once, the integers for the rest
    a, b = np.array(pairs).T
    TC, FC = crossing_numpy.columns(T), crossing_numpy.columns(F[faces])
    left = ~crossing_numpy.axis_plane_apart(TC, FC, a, b)
    Fs = F[faces].tolist()
    return all(_apart(P[i], P[j], Fs[i], Fs[j]) for i, j in zip(a[left].tolist(), b[left].tolist()))


class _Point(tuple):
    """An integer point; differences are vectors (tuples)."""

    def __sub__(self, other):
        return (self[0] - other[0], self[1] - other[1], self[2] - other[2])


def _integers(T) -> list:
    """The corners T (k, 3, 3) as integer points, all coordinates times one power of two."""
    ratios = [[[float(x).as_integer_ratio() for x in corner] for corner in face] for face in T]
    scale = max(q for face in ratios for corner in face for _, q in corner)  # a power of two
    return [[_Point(p * (scale // q) for p, q in corner) for corner in face] for face in ratios]


def _cross(u, v):
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])


def _dot(d, p) -> int:
    return d[0] * p[0] + d[1] * p[1] + d[2] * p[2]


AXES = ((1, 0, 0), (0, 1, 0), (0, 0, 1))


def _axes(A, B):
    """Normals of the candidate separating planes: the faces' normals, the edge-edge cross products,
    each face's normal crossed with its edges (for coplanar faces), the coordinate axes."""
    ea = [A[1] - A[0], A[2] - A[1], A[0] - A[2]]
    eb = [B[1] - B[0], B[2] - B[1], B[0] - B[2]]
    na, nb = _cross(ea[0], ea[1]), _cross(eb[0], eb[1])
    yield na
    yield nb
    for e in ea:
        for f in eb:
            yield _cross(e, f)
    for n, edges in ((na, ea), (nb, eb)):
        for e in edges:
            yield _cross(n, e)
    yield from AXES


def _apart(A, B, fa, fb) -> bool:
    """Whether faces A and B (integer corners, vertex indices fa, fb) provably meet only in what
    their indices share: a plane d · x = t with A's corners at or below it and B's at or above
    (A ∩ B then lies in the plane, in the hull of A's corners on it and in that of B's), where the
    corners of A on it, or those of B, are all shared ones (A ∩ B then lies in their hull, which
    both faces contain: nothing, a shared vertex or a shared edge)."""
    sa = [v in fb for v in fa]  # corners of A that are corners of B
    sb = [v in fa for v in fb]
    if all(sa):
        return False
    v = A[sa.index(True)] if any(sa) else None
    for d in _axes(A, B):
        if d == (0, 0, 0):
            continue
        pa = [_dot(d, p) for p in A]
        pb = [_dot(d, p) for p in B]
        if v is None:
            if max(pa) < min(pb) or max(pb) < min(pa):
                return True
            continue
        t = _dot(d, v)  # every shared corner is on the plane, in both faces
        for below, above, s_below, s_above in ((pa, pb, sa, sb), (pb, pa, sb, sa)):
            if max(below) <= t <= min(above) and (
                    all(s for x, s in zip(below, s_below) if x == t)
                    or all(s for x, s in zip(above, s_above) if x == t)):
                return True
    return False
