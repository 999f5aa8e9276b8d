"""Degenerate faces removed by local, exact operations that move no vertex.

A face of zero area (a repeated corner, or three collinear corners: a *cap*, or a *needle* whose
middle corner is near one end) bounds nothing, but it still joins patches across its edges, and
the certificate fails it. The standard local operations remove it without moving a vertex:

- a zero-length edge (two bit-identical corners) merges: the later vertex is replaced by the
  earlier one in every face, and a face with a repeated corner is dropped (its boundary chain is
  zero). Identical points are the only ones that merge;
- a face (a, b, v) whose corners are collinear, with v between a and b, is removed and every other
  face on the edge ab is split at v into two. In the manifold case this is the flip of the edge ab;
  on a boundary edge the hole's loop now runs a → v → b; on a non-manifold edge every sheet is
  split. Each face keeps its orientation, multiplicity and the input face it came from;
- where the arrangement's rounding to floats gave one point two positions, or put a point on a
  segment just off it, the same operations apply within :data:`ROUNDING_MERGE` (4 eps) of the
  diagonal: two points that close merge like identical ones (unless that turns a face over; they
  would leave a slit no fill closes and a contact the certificate fails), and a face whose height
  over its long edge is that small is split like a collinear one. A corner then moves, or a split
  face's new corner lies off its plane, by less than that (``longest_rounding_merge`` says how
  far), within issue 21's 1e-15 of the diagonal off the source planes.

Replacing the edge ab by the path a → v → b in every face that uses it maps the faces' boundary
chain to the same chain, so the winding number off the faces is unchanged, and a split face's
parts lie in its plane: v is on the segment ab exactly. Which faces have zero area and which corner
is the middle one are decided exactly on the float coordinates (:func:`meshfix.geometry.zero_area_faces`,
and comparisons of coordinates). A face of tiny but nonzero area (CGAL's rounded slivers where
intersection curves nearly meet) is kept as it is: its orientation is exact, and collapsing its
short edge would move a corner off its source face's plane (issue 21). Where the arrangement's
rounding to floats makes a face exactly collinear, the same split on the rounded coordinates
removes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshfix.geometry import zero_area_faces

ROUNDING_MERGE = 4 * float(np.finfo(np.float64).eps)
"""Distinct vertices closer than this fraction of the diagonal are one point rounded twice, and merge;
a face that flat (its height over its long edge) is split as a collinear one."""

MAX_ROUNDS = 64
"""Rounds of independent operations; a chain of degenerate neighbours takes one round per link."""


@dataclass(frozen=True)
class Cleanup:
    """Result of :func:`resolve_degenerate`.

    Attributes
    ----------
    F : (m', 3) int64
        Faces on the same vertex array (identical points merged into their first index).
    mult : (m',) int64
        Multiplicity of each face, carried from its parent.
    birth : (m',) int64
        Index of the face of the input F that each face is part of.
    report : dict
        ``merged_vertices`` (bit-identical), ``rounding_merges`` (closer than :data:`ROUNDING_MERGE`
        of the diagonal; ``longest_rounding_merge``, over the diagonal), ``repeated_corner_faces`` (dropped), ``caps_split``
        (collinear faces removed by splitting the faces on their long edge, ``split_faces`` of
        them), ``rounds``, ``left`` (zero-area faces no operation could remove) and
        ``small_faces`` (faces left of nonzero area at most the certificate's old floor,
        :data:`~meshfix.extract.certify.DEGENERATE_AREA` times the diagonal squared: kept).
    changed : bool
        Whether any face changed.
    settled : bool
        Whether the last round found no face to operate on (none of zero area, that flat, or with
        corners that close), rather than stopping at faces no operation could remove.
    """

    F: np.ndarray
    mult: np.ndarray
    birth: np.ndarray
    report: dict
    changed: bool
    settled: bool = False


_NOTHING_DONE = {"merged_vertices": 0, "rounding_merges": 0, "longest_rounding_merge": 0.0,
                 "repeated_corner_faces": 0, "caps_split": 0, "split_faces": 0, "rounds": 0, "left": 0,
                 "small_faces": 0}
""":attr:`Cleanup.report` before any round."""


def resolve_degenerate(V, F, mult=None) -> Cleanup:
    """Remove the zero-area faces of (V, F) by merges of identical points, drops and edge splits at
    their middle vertex.

    Parameters
    ----------
    V : (n, 3) float64
        Not changed: no vertex moves.
    F : (m, 3) int64
    mult : (m,) int64, optional
        Face multiplicities (all 1 by default).

    Returns
    -------
    Cleanup

    Example
    -------
    >>> V = np.array([[0, 0, 0], [2, 0, 0], [1, 0, 0], [1, -1, 0], [1, 1, 0]], float)
    >>> F = np.array([[0, 1, 2], [1, 0, 3], [1, 2, 4], [2, 0, 4]])  # a cap (0, 1, 2) on the edge 0-1
    >>> c = resolve_degenerate(V, F)
    >>> sorted(map(sorted, c.F.tolist())), c.report["caps_split"], c.report["split_faces"]
    ([[0, 2, 3], [0, 2, 4], [1, 2, 3], [1, 2, 4]], 1, 1)
    """
    V = np.ascontiguousarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    mult = np.ones(len(F), np.int64) if mult is None else np.asarray(mult, np.int64)
    birth = np.arange(len(F), dtype=np.int64)
    report = dict(_NOTHING_DONE)
    if len(F) == 0:
        return Cleanup(F=F, mult=mult, birth=birth, report=report, changed=False, settled=True)
    changed = settled = False
    used = np.flatnonzero(np.bincount(F.ravel(), minlength=len(V)))
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
    tests = _face_tests(V, F)  # (zero, short, height) of each face, carried where its corners stay
    for rnd in range(MAX_ROUNDS + 1):
        ok = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])
        if not ok.all():
            report["repeated_corner_faces"] += int((~ok).sum())
            F, mult, birth = F[ok], mult[ok], birth[ok]
            tests = tuple(t[ok] for t in tests)
            changed = True
        zero, short, height = tests
        flat = zero | (height <= ROUNDING_MERGE * diag)
        bad = np.flatnonzero(flat | (short <= ROUNDING_MERGE * diag))
        if len(bad) == 0 or rnd == MAX_ROUNDS:
            report["left"] = int(zero.sum())
            settled = len(bad) == 0
            break
        F, mult, birth, stats, kept, same = _round(V, F, mult, birth, bad, flat[bad], diag)
        tests = _carried_tests(V, F, tests, kept, same)
        if not stats["merged_vertices"] + stats["rounding_merges"] + stats["caps_split"]:
            report["left"] = int(zero.sum())  # every merge left would turn a face over
            break
        report["rounds"] = rnd + 1
        for k, x in stats.items():
            report[k] = max(report[k], x) if k == "longest_rounding_merge" else report[k] + x
        changed = True
    report["small_faces"] = _small_faces(V, F)
    return Cleanup(F=np.ascontiguousarray(F), mult=mult, birth=birth, report=report, changed=changed,
                   settled=settled)


def _small_faces(V, F) -> int:
    """Faces of area at most the certificate's old floor (kept: their area is not zero)."""
    from meshfix.extract.certify import DEGENERATE_AREA
    from meshfix.geometry import face_areas

    if len(F) == 0:
        return 0
    used = np.flatnonzero(np.bincount(F.ravel(), minlength=len(V)))
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
    return int((face_areas(V, F) <= DEGENERATE_AREA * diag * diag).sum())


def _face_tests(V, F):
    """(m,) bool, (m,), (m,): each face's zero area, shortest edge and height over its longest edge
    (each read from the face's own corner positions alone)."""
    return (zero_area_faces(V, F), *_shortest_edges_and_heights(V, F))


def _carried_tests(V, F, tests, kept, same):
    """:func:`_face_tests` of F after a round, whose first ``len(kept)`` faces are the faces ``kept``
    of the round's input, ``same`` of them with unchanged corners: theirs are carried, the others'
    computed."""
    out = tuple(np.empty(len(F), t.dtype) for t in tests)
    redo = np.concatenate([np.flatnonzero(~same), np.arange(len(kept), len(F))])
    for o, t, r in zip(out, tests, _face_tests(V, F[redo]), strict=True):
        o[: len(kept)] = t[kept]
        o[redo] = r
    return out


def _shortest_edges_and_heights(V, F):
    """(m,) the length of each face's shortest edge, and (m,) its height over its longest edge."""
    P = V[F]  # (m, 3, 3)
    L = np.sqrt(((P[:, [1, 2, 0]] - P) ** 2).sum(axis=2))  # (m, 3) edge j: corner j to j + 1
    twice_area = np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        height = np.where(L.max(axis=1) > 0, twice_area / L.max(axis=1), 0.0)
    return L.min(axis=1), height


def _round(V, F, mult, birth, bad, flat, diag):
    """Remove an independent set of the faces ``bad`` (``flat``: of zero area, or of height within
    :data:`ROUNDING_MERGE` of ``diag``; the rest have two corners that close): merges at a
    zero-length edge, merges of points the rounding separated, and splits at the middle corner of
    the flat rest.

    Operations in one round touch disjoint faces (no vertex of a face one of them changes is a
    vertex of a face another changes), so each sees the faces as they were at the start of the round.

    Returns F, mult, birth, the round's stats, ``kept`` (the faces of F that stay: the new F's first
    ``len(kept)``) and ``same`` (which of them keep their corners).
    """
    n = len(V)
    corner_vertex = F.ravel()
    by_vertex = np.argsort(corner_vertex, kind="stable")
    start = np.searchsorted(corner_vertex[by_vertex], np.arange(n + 1))

    def faces_of(x):
        return by_vertex[start[x] : start[x + 1]] // 3

    dirty = np.zeros(n, bool)
    subst = np.arange(n, dtype=np.int64)
    remove, split_f, split_j, split_v = [], [], [], []
    stats = {"merged_vertices": 0, "caps_split": 0, "rounding_merges": 0, "longest_rounding_merge": 0.0}
    # what each face's test reads of its own corners, for all of ``bad`` at once
    P_bad = V[F[bad]]  # (k, 3, 3)
    same_at = (P_bad == P_bad[:, [1, 2, 0]]).all(axis=2)  # (k, 3) edge j: corner j equals j + 1
    first_same = np.where(same_at.any(axis=1), np.argmax(same_at, axis=1), -1)
    shortest = np.argmin(((P_bad[:, [1, 2, 0]] - P_bad) ** 2).sum(axis=2), axis=1)
    for i, (f, is_flat) in enumerate(zip(bad.tolist(), flat.tolist(), strict=True)):
        if dirty[F[f]].any():
            continue
        j = int(first_same[i])
        if j >= 0:  # bit-identical points: the merge moves nothing
            p, q = int(F[f, j]), int(F[f, (j + 1) % 3])
            around = F[np.concatenate([faces_of(p), faces_of(q)])]
            if dirty[around].any():
                continue
            dirty[around] = True
            subst[max(p, q)] = min(p, q)
            stats["merged_vertices"] += 1
            continue
        j = int(shortest[i])
        p, q = int(F[f, j]), int(F[f, (j + 1) % 3])
        if np.linalg.norm(V[p] - V[q]) <= ROUNDING_MERGE * diag:
            # two positions of one rounded point: the later index goes, unless a face turns over
            around = F[np.concatenate([faces_of(p), faces_of(q)])]
            if dirty[around].any():
                continue
            merged = False
            for u, w in ((max(p, q), min(p, q)), (min(p, q), max(p, q))):
                if _merge_keeps_orientation(V, F[faces_of(u)], u, w):
                    dirty[around] = True
                    subst[u] = w
                    stats["rounding_merges"] += 1
                    stats["longest_rounding_merge"] = max(stats["longest_rounding_merge"],
                                                          float(np.linalg.norm(V[u] - V[w])) / diag)
                    merged = True
                    break
            if merged or not is_flat:
                continue
        j = _long_edge(P_bad[i])
        a, b, v = (int(x) for x in F[f, [j, (j + 1) % 3, (j + 2) % 3]])
        # faces_of lists a vertex's faces in increasing order, each once (no face repeats a corner)
        on_edge = np.intersect1d(faces_of(a), faces_of(b), assume_unique=True)
        on_edge = on_edge[on_edge != f]
        if dirty[F[on_edge]].any():
            continue
        G = F[on_edge]
        # the corner j of each face on the edge where the edge a-b starts (either way round)
        H = G[:, [1, 2, 0]]
        edge_at = np.argmax(((G == a) & (H == b)) | ((G == b) & (H == a)), axis=1)
        dirty[G] = True
        dirty[F[f]] = True
        remove.append(f)
        split_f.extend(on_edge.tolist())
        split_j.extend(edge_at.tolist())
        split_v.extend([v] * len(on_edge))
        stats["caps_split"] += 1
    sf, sj = np.asarray(split_f, np.int64), np.asarray(split_j, np.int64)
    sv = np.asarray(split_v, np.int64)
    # face (x, y, z) with the edge x -> y split at v: (x, v, z) and (v, y, z), both the same way round
    x, y, z = F[sf, sj], F[sf, (sj + 1) % 3], F[sf, (sj + 2) % 3]
    new = np.concatenate([np.stack([x, sv, z], axis=1), np.stack([sv, y, z], axis=1)]).reshape(-1, 3)
    gone = np.zeros(len(F), bool)
    gone[remove] = True
    gone[sf] = True
    kept = np.flatnonzero(~gone)
    same = (subst[F[kept]] == F[kept]).all(axis=1)
    F = subst[np.concatenate([F[kept], new])]
    mult = np.concatenate([mult[kept], mult[sf], mult[sf]])
    birth = np.concatenate([birth[kept], birth[sf], birth[sf]])
    stats["split_faces"] = len(sf)
    return F, mult, birth, stats, kept, same


def _merge_keeps_orientation(V, Fu, u, w) -> bool:
    """Whether moving the corner u of the faces Fu onto w turns none of them over or flat (faces that
    hold both u and w vanish), by the sign of the float normals where they are certain."""
    Fu = Fu[~(Fu == w).any(axis=1)]
    G = np.where(Fu == u, w, Fu)
    n0 = _cross(V[Fu[:, 1]] - V[Fu[:, 0]], V[Fu[:, 2]] - V[Fu[:, 0]])
    n1 = _cross(V[G[:, 1]] - V[G[:, 0]], V[G[:, 2]] - V[G[:, 0]])
    return bool(((n0 * n1).sum(axis=1) > 0).all())


def _cross(a, b):
    """np.cross of rows of 3-vectors, its products and differences in its order (the same floats),
    without its overhead on a few rows."""
    return a[:, [1, 2, 0]] * b[:, [2, 0, 1]] - a[:, [2, 0, 1]] * b[:, [1, 2, 0]]


def _long_edge(P) -> int:
    """The edge j (corner j to j + 1) of three distinct collinear points P (3, 3) that spans the
    other two: the middle corner j + 2 lies between its ends.

    Decided exactly: along the axis where the points spread most, the middle corner's coordinate is
    between the others' (points distinct and on one line differ along every axis the line is not
    perpendicular to, in the same order).
    """
    axis = int(np.argmax(P.max(axis=0) - P.min(axis=0)))
    middle = int(np.argsort(P[:, axis], kind="stable")[1])
    return (middle + 1) % 3


def clean_merged(V, F, mult, birth):
    """:func:`resolve_degenerate` on merged faces, merged again (a split or a merge can land on a face
    already there: the copies' multiplicities are summed with their signs, and cancel to nothing).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        No two on one vertex set.
    mult : (m,) int64
    birth : (m,) int64
        Carried to the faces each face becomes.

    Returns
    -------
    F : (m', 3) int64
    mult : (m',) int64
    birth : (m',) int64
    report : dict
        :attr:`Cleanup.report`.
    """
    from meshfix.extract.exact.arrangement import merge_coincident

    c = resolve_degenerate(V, F, mult)
    if not c.changed:
        return F, mult, birth, c.report
    copies = np.repeat(np.arange(len(c.F)), c.mult)  # (sum mult,) one row per counted face
    Fu, mult, first, _ = merge_coincident(c.F[copies])
    return Fu, mult, np.asarray(birth)[c.birth[copies[first]]], c.report


def clean_arrangement(arr, birth_in=None, *, settled: bool = False, small_faces: int | None = None):
    """:func:`clean_merged` on an arrangement's faces (those CGAL's rounding makes collinear).

    Parameters
    ----------
    arr : meshfix.extract.exact.arrangement.Arrangement
    birth_in : (m_in,) int64, optional
        The input face of each face the arrangement was made from (when those were already
        cleaned), composed into ``birth``.
    settled : bool
        The faces the arrangement was made from are a :class:`Cleanup` that settled. When the
        arrangement remeshed none of them, its faces are those faces welded (bit-identical
        positions) and merged: each has the corner positions of one of them, and every test of
        :func:`resolve_degenerate` reads only a face's corner positions, so it would find nothing to do;
        it is not run again (its report is the one it would give).
    small_faces : int, optional
        ``report["small_faces"]`` of that cleanup: the count, when the arrangement also merged and
        cancelled none of the faces (then its faces are those faces, on the same positions).

    Returns
    -------
    arrangement : Arrangement
        ``birth`` into the input F; ``report["degenerate"]`` says what was done.
    """
    from dataclasses import replace

    birth = arr.birth if birth_in is None else np.asarray(birth_in, np.int64)[arr.birth]
    if settled and arr.report["faces_remeshed"] == 0:
        same = small_faces is not None and arr.report["merged_faces"] == 0 and arr.report["cancelled_faces"] == 0
        rep = dict(_NOTHING_DONE, small_faces=small_faces if same else _small_faces(arr.V, arr.F))
        return replace(arr, birth=birth, report=dict(arr.report, faces_out=len(arr.F), degenerate=rep))
    F, mult, birth, rep = clean_merged(arr.V, arr.F, arr.mult, birth)
    return replace(arr, F=F, mult=mult, birth=birth, report=dict(arr.report, faces_out=len(F), degenerate=rep))
