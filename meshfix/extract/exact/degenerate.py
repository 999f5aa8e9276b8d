"""Degenerate faces removed by local, exact operations that move no vertex.

A face of zero area (three collinear corners: a *cap*, or a *needle* whose two
corners nearly coincide) bounds nothing, but it still joins patches across
its edges, and the certificate fails any face whose area is at most
:data:`meshfix.extract.certify.DEGENERATE_AREA` times the diagonal squared.
The standard local operations remove it without moving a vertex:

- a zero-length edge (two bit-identical corners) collapses: the later vertex is
  replaced by the earlier one in every face, and a face with a repeated corner
  is dropped (its boundary chain is zero);
- a face (a, b, v) whose corner v lies on its longest edge ab (its middle
  vertex, when the three are collinear) is removed and every other face on the
  edge ab is split at v into two. In the manifold case this is the flip of the
  edge ab; on a boundary edge the hole's loop now runs a → v → b; on a
  non-manifold edge every sheet is split. Each face keeps its orientation,
  multiplicity and the input face it came from;
- a degenerate face that is not such a cap (a needle: two corners nearly
  coincide; or a face below the certificate's area floor all round, which
  CGAL's rounding leaves where intersection curves nearly meet) loses its
  shortest edge by a half-edge collapse: its later vertex (the arrangement's
  new points come after the input's) is replaced by the earlier one, which
  keeps its coordinates, unless that turns a face over. Only exactly identical
  points merge otherwise; the report gives the longest edge collapsed.

Replacing the edge ab by the path a → v → b in every face that uses it, or one
vertex by another in every face, maps the faces' boundary chain to the same
chain up to that substitution, so the winding number off the faces is
unchanged when v is on the segment ab (the corners are exactly collinear), and
changes only within the removed face's height, or the collapsed edge's
length, otherwise. Which faces are degenerate, whether their corners are collinear and
which edge is longest are decided in exact rational arithmetic on the float
coordinates, for the few faces that the float area flags.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from meshfix.geometry import face_areas as _areas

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
        ``merged_vertices`` (bit-identical), ``repeated_corner_faces`` (dropped), ``caps_split``
        (removed by splitting the faces on their long edge, ``split_faces`` of them), of which
        ``collinear_faces`` had exactly collinear corners, ``edges_collapsed`` (needles and faces
        small all round) and the ``longest_collapsed_edge``, ``rounds``, ``left`` (degenerate faces
        no operation could remove).
    changed : bool
        Whether any face changed.
    """

    F: np.ndarray
    mult: np.ndarray
    birth: np.ndarray
    report: dict
    changed: bool


def degenerate_threshold(V, F) -> float:
    """The certificate's degenerate area for the part of V that F uses (its diagonal squared times
    :data:`~meshfix.extract.certify.DEGENERATE_AREA`); the output's diagonal is at most this one's
    where the kept faces span the output."""
    from meshfix.extract.certify import DEGENERATE_AREA

    if len(F) == 0:
        return 0.0
    used = np.flatnonzero(np.bincount(F.ravel(), minlength=len(V)))
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
    return DEGENERATE_AREA * diag * diag


def resolve_degenerate(V, F, mult=None, *, threshold: float | None = None) -> Cleanup:
    """Remove the degenerate faces of (V, F) by merges, drops and edge splits at their middle vertex.

    Parameters
    ----------
    V : (n, 3) float64
        Not changed: no vertex moves.
    F : (m, 3) int64
    mult : (m,) int64, optional
        Face multiplicities (all 1 by default).
    threshold : float, optional
        Faces of area at most this are degenerate (exactly collinear ones always are); default
        :func:`degenerate_threshold`.

    Returns
    -------
    Cleanup

    Example
    -------
    >>> V = np.array([[0, 0, 0], [2, 0, 0], [1, 0, 0], [1, -1, 0], [1, 1, 0]], float)
    >>> F = np.array([[0, 1, 2], [1, 0, 3], [1, 2, 4], [2, 0, 4]])  # a cap (0, 1, 2) on the edge 0-1
    >>> c = resolve_degenerate(V, F)
    >>> sorted(map(sorted, c.F.tolist())), c.report["collinear_faces"], c.report["split_faces"]
    ([[0, 2, 3], [0, 2, 4], [1, 2, 3], [1, 2, 4]], 1, 1)
    """
    V = np.ascontiguousarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    mult = np.ones(len(F), np.int64) if mult is None else np.asarray(mult, np.int64)
    birth = np.arange(len(F), dtype=np.int64)
    threshold = degenerate_threshold(V, F) if threshold is None else float(threshold)
    report = {"merged_vertices": 0, "repeated_corner_faces": 0, "caps_split": 0, "collinear_faces": 0,
              "split_faces": 0, "edges_collapsed": 0, "longest_collapsed_edge": 0.0, "rounds": 0, "left": 0}
    if len(F) == 0:
        return Cleanup(F=F, mult=mult, birth=birth, report=report, changed=False)
    changed = False
    for rnd in range(MAX_ROUNDS + 1):
        ok = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])
        if not ok.all():
            report["repeated_corner_faces"] += int((~ok).sum())
            F, mult, birth = F[ok], mult[ok], birth[ok]
            changed = True
        bad = np.flatnonzero(_areas(V, F) <= threshold)
        if len(bad) == 0 or rnd == MAX_ROUNDS:
            report["left"] = len(bad)
            break
        F, mult, birth, stats = _round(V, F, mult, birth, bad, threshold)
        if not any(stats[k] for k in ("merged_vertices", "caps_split", "edges_collapsed")):
            report["left"] = len(bad)  # every operation left would turn a face over
            break
        report["rounds"] = rnd + 1
        for k, x in stats.items():
            report[k] = max(report[k], x) if k == "longest_collapsed_edge" else report[k] + x
        changed = True
    return Cleanup(F=np.ascontiguousarray(F), mult=mult, birth=birth, report=report, changed=changed)


def _round(V, F, mult, birth, bad, threshold):
    """Remove an independent set of the degenerate faces ``bad``: caps by a split, the rest by a collapse.

    Operations in one round touch disjoint faces (no vertex of a face one of them changes is a
    vertex of a face another changes), so each sees the faces as they were at the start of the round.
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
    stats = {"merged_vertices": 0, "collinear_faces": 0, "caps_split": 0, "edges_collapsed": 0,
             "longest_collapsed_edge": 0.0}
    shapes = _Shapes(V, F[bad])
    for k, f in enumerate(bad.tolist()):
        if dirty[F[f]].any():
            continue
        shape = shapes[k]
        if shape.cap and not shape.zero_edge:
            j = shape.long
            a, b, v = (int(x) for x in F[f, [j, (j + 1) % 3, (j + 2) % 3]])
            on_edge = np.intersect1d(faces_of(a), faces_of(b))
            on_edge = on_edge[on_edge != f]
            if dirty[F[on_edge]].any():
                continue
            edge_at = [next(i for i in range(3) if {int(F[g, i]), int(F[g, (i + 1) % 3])} == {a, b})
                       for g in on_edge.tolist()]
            # a split that makes a sound face degenerate (v nearly on a line through its far corner too)
            # would only move the cap on: collapse the cap's short edge instead
            if shape.collinear or not _split_makes_degenerate(V, F[on_edge], edge_at, v, threshold):
                dirty[F[on_edge]] = True
                dirty[F[f]] = True
                remove.append(f)
                split_f.extend(on_edge.tolist())
                split_j.extend(edge_at)
                split_v.extend([v] * len(on_edge))
                stats["caps_split"] += 1
                stats["collinear_faces"] += shape.collinear
                continue
        j = shape.short
        p, q = int(F[f, j]), int(F[f, (j + 1) % 3])
        around = np.union1d(faces_of(p), faces_of(q))
        if dirty[F[around]].any():
            continue
        if shape.zero_edge:  # bit-identical points: the merge moves nothing
            dirty[F[around]] = True
            subst[max(p, q)] = min(p, q)
            stats["merged_vertices"] += 1
            continue
        # the later index goes (the arrangement's new points come after the input's), unless that folds a face
        for u, w in ((max(p, q), min(p, q)), (min(p, q), max(p, q))):
            if _collapse_keeps_orientation(V, F[faces_of(u)], u, w, threshold):
                dirty[F[around]] = True
                subst[u] = w
                stats["edges_collapsed"] += 1
                stats["longest_collapsed_edge"] = max(stats["longest_collapsed_edge"],
                                                      float(np.linalg.norm(V[u] - V[w])))
                break
    sf, sj = np.asarray(split_f, np.int64), np.asarray(split_j, np.int64)
    sv = np.asarray(split_v, np.int64)
    # face (x, y, z) with the edge x -> y split at v: (x, v, z) and (v, y, z), both the same way round
    x, y, z = F[sf, sj], F[sf, (sj + 1) % 3], F[sf, (sj + 2) % 3]
    new = np.concatenate([np.stack([x, sv, z], axis=1), np.stack([sv, y, z], axis=1)]).reshape(-1, 3)
    gone = np.zeros(len(F), bool)
    gone[remove] = True
    gone[sf] = True
    F = subst[np.concatenate([F[~gone], new])]
    mult = np.concatenate([mult[~gone], mult[sf], mult[sf]])
    birth = np.concatenate([birth[~gone], birth[sf], birth[sf]])
    stats["split_faces"] = len(sf)
    return F, mult, birth, stats


@dataclass(frozen=True)
class _Shape:
    long: int
    short: int
    collinear: bool
    cap: bool
    zero_edge: bool


CAP_HEIGHT = 0.25
"""A degenerate face is a cap (split its long edge at the far corner) when its height over the long
edge is at most this share of its shortest edge; otherwise (a needle, or a face that is small all
round) its shortest edge collapses."""


class _Shapes:
    """The :class:`_Shape` of each face of G (k, 3), computed in floats for all of them at once.

    Longest and shortest edge (index j: corner j to j + 1) and cap or not are choices between two
    valid operations, so floats decide them. A zero-length edge is exact in floats too (the
    difference of two floats is zero only when they are equal). Collinearity is decided exactly: a
    float cross product component above its rounding bound proves the corners are not collinear, and
    the rest (exactly collinear faces, mostly) are decided in rational arithmetic by :func:`_collinear`.
    """

    def __init__(self, V, G):
        self.V, self.G = V, G
        P0, P1, P2 = V[G[:, 0]], V[G[:, 1]], V[G[:, 2]]
        u, w = P1 - P0, P2 - P0
        cross = np.cross(u, w)  # (k, 3)
        L = np.stack([((P1 - P0) ** 2).sum(1), ((P2 - P1) ** 2).sum(1), ((P0 - P2) ** 2).sum(1)], axis=1)
        self.long = L.argmax(axis=1)
        self.short = L.argmin(axis=1)
        Ls, Ll = L[np.arange(len(G)), self.short], L[np.arange(len(G)), self.long]
        area4 = (cross**2).sum(1)  # (2 · area)²; the height over the long edge is 2 · area / |long|
        self.cap = area4 <= CAP_HEIGHT**2 * Ls * Ll
        self.zero_edge = Ls == 0
        # each component of the float cross product is within 12 eps |u| |w| of the exact one
        bound = 16 * np.finfo(np.float64).eps * np.sqrt((u**2).sum(1) * (w**2).sum(1))
        self.proven_apart = (np.abs(cross) > bound[:, None]).any(axis=1)

    def __getitem__(self, k: int) -> _Shape:
        collinear = False if self.proven_apart[k] else _collinear(self.V, self.G[k])
        return _Shape(long=int(self.long[k]), short=int(self.short[k]), collinear=collinear,
                      cap=bool(self.cap[k]) or collinear, zero_edge=bool(self.zero_edge[k]))


def _collinear(V, face) -> bool:
    """Whether the three corners are exactly collinear: the cross product in rational arithmetic on
    the float coordinates."""
    P = [[Fraction(float(c)) for c in V[i]] for i in face]
    u = [P[1][i] - P[0][i] for i in range(3)]
    w = [P[2][i] - P[0][i] for i in range(3)]
    return u[1] * w[2] == u[2] * w[1] and u[2] * w[0] == u[0] * w[2] and u[0] * w[1] == u[1] * w[0]


def _split_makes_degenerate(V, G, edge_at, v, threshold) -> bool:
    """Whether splitting a sound face of G at v, on its edge ``edge_at``, gives a degenerate part."""
    for g, j in zip(G, edge_at, strict=True):
        x, y, z = g[j], g[(j + 1) % 3], g[(j + 2) % 3]
        parts = np.array([[x, v, z], [v, y, z]])
        if _areas(V, g[None])[0] > threshold and (_areas(V, parts) <= threshold).any():
            return True
    return False


def _collapse_keeps_orientation(V, Fu, u, w, threshold) -> bool:
    """Whether moving the corner u of the faces Fu onto w turns none of them over or flat (faces that
    hold both u and w vanish; degenerate ones have no orientation to keep)."""
    Fu = Fu[~(Fu == w).any(axis=1)]
    G = np.where(Fu == u, w, Fu)
    n0 = np.cross(V[Fu[:, 1]] - V[Fu[:, 0]], V[Fu[:, 2]] - V[Fu[:, 0]])
    n1 = np.cross(V[G[:, 1]] - V[G[:, 0]], V[G[:, 2]] - V[G[:, 0]])
    real = 0.5 * np.linalg.norm(n0, axis=1) > threshold
    return bool(((n0 * n1).sum(axis=1)[real] > 0).all())

def clean_merged(V, F, mult, birth, *, threshold: float | None = None):
    """:func:`resolve_degenerate` on merged faces, merged again (a split or a collapse can land on a face
    already there: the copies' multiplicities are summed with their signs, and cancel to nothing).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        No two on one vertex set.
    mult : (m,) int64
    birth : (m,) int64
        Carried to the faces each face becomes.
    threshold : float, optional

    Returns
    -------
    F : (m', 3) int64
    mult : (m',) int64
    birth : (m',) int64
    report : dict
        :attr:`Cleanup.report`.
    """
    from meshfix.extract.exact.arrangement import merge_coincident

    c = resolve_degenerate(V, F, mult, threshold=threshold)
    if not c.changed:
        return F, mult, birth, c.report
    copies = np.repeat(np.arange(len(c.F)), c.mult)  # (sum mult,) one row per counted face
    Fu, mult, first, _ = merge_coincident(c.F[copies])
    return Fu, mult, np.asarray(birth)[c.birth[copies[first]]], c.report


def clean_arrangement(arr, birth_in=None, *, threshold: float | None = None):
    """:func:`clean_merged` on an arrangement's faces (CGAL's rounded slivers).

    Parameters
    ----------
    arr : meshfix.extract.exact.arrangement.Arrangement
    birth_in : (m_in,) int64, optional
        The input face of each face the arrangement was made from (when those were already
        cleaned), composed into ``birth``.
    threshold : float, optional
        As in :func:`resolve_degenerate`.

    Returns
    -------
    arrangement : Arrangement
        ``birth`` into the input F; ``report["degenerate"]`` says what was done.
    """
    from dataclasses import replace

    birth = arr.birth if birth_in is None else np.asarray(birth_in, np.int64)[arr.birth]
    F, mult, birth, rep = clean_merged(arr.V, arr.F, arr.mult, birth, threshold=threshold)
    return replace(arr, F=F, mult=mult, birth=birth, report=dict(arr.report, faces_out=len(F), degenerate=rep))
