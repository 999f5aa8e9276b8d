"""The exact arrangement of a mesh: every face split along every intersection curve.

Only the faces that the exact crossing test (:mod:`meshfix.extract.intersections`)
finds intersecting, plus every face that shares a vertex with one of them, go
through libigl's CGAL arrangement (``remesh_self_intersections``); a mesh that
crosses nowhere costs one detection pass. The neighbours are included so that a
face whose edge is cut by an intersection point is split at it too (no
T-junction). The result is welded by coordinates (new vertices are rounded to
float64 once, by CGAL), faces with a repeated corner are dropped, and
coincident faces are merged into one with a signed multiplicity (same
orientation +1, opposite −1; a net zero drops the face).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from meshfix.extract.intersections import MAX_PAIRS, crossing_pairs
from meshfix.io import weld_vertices


@dataclass(frozen=True)
class Arrangement:
    """Result of :func:`arrange`.

    Attributes
    ----------
    V : (n, 3) float64
        Welded vertices: the input's, in their order, then the new intersection points
        (unreferenced ones included).
    F : (m, 3) int64
        Merged faces, each oriented so that its multiplicity is positive.
    mult : (m,) int64
        Net multiplicity (>= 1).
    birth : (m,) int64
        The input face each face came from (the first one, for merged faces).
    report : dict
        ``crossing_pairs``, ``faces_remeshed``, ``faces_out``, ``new_vertices``,
        ``merged_faces``, ``cancelled_faces``.
    cancelled : (j, 3) int64
        One copy of each vertex set whose copies cancelled (net multiplicity 0: a double-sided
        sheet), for :func:`~meshfix.extract.exact.thin_sheets.find_sheets`.
    """

    V: np.ndarray
    F: np.ndarray
    mult: np.ndarray
    birth: np.ndarray
    report: dict
    cancelled: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))


def arrange(V, F, *, pairs=None, deadline=None) -> Arrangement:
    """Split the faces of (V, F) along their intersections, exactly, and merge coincident ones.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Welded (bit-identical positions share one index), no repeated corner.
    pairs : (k, 2) int64, optional
        :func:`meshfix.extract.intersections.crossing_pairs` of (V, F), when the caller has it.
    deadline : meshfix.extract.exact.budget.Deadline, optional
        The CGAL call runs where Ctrl-C or this deadline can end it
        (:func:`~meshfix.extract.exact.budget.run_native`), and not at all when its estimated cost
        (:func:`~meshfix.extract.exact.budget.arrangement_seconds`) exceeds the time left.

    Raises
    ------
    meshfix.extract.exact.budget.ExactTimeout

    Returns
    -------
    Arrangement

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.overlapping_spheres(subdivisions=1)
    >>> a = arrange(V, F)
    >>> len(a.F) > len(F), int(a.mult.max())
    (True, 1)
    """
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    pairs = crossing_pairs(V, F) if pairs is None else pairs
    n_faces, n_vertices = len(F), len(V)
    birth = np.arange(n_faces)
    remeshed = 0
    if len(pairs):
        import igl.copyleft.cgal

        from meshfix.extract.exact.budget import (
            QUICK_ARRANGED_FACES,
            QUICK_SECONDS,
            Deadline,
            arrangement_seconds,
            run_native,
        )

        deadline = deadline or Deadline()
        deadline.check_estimate("arrangement", arrangement_seconds(len(pairs)),
                                f"the CGAL arrangement of {len(pairs)} crossing pairs")
        touched = np.zeros(len(V), bool)
        touched[F[np.unique(pairs)].ravel()] = True
        sub = np.flatnonzero(touched[F].any(axis=1))  # crossing faces and their vertex neighbours
        rest = np.setdiff1d(birth, sub, assume_unique=True)
        VV, FF, _, J, _ = run_native(igl.copyleft.cgal.remesh_self_intersections, V, F[sub], stitch_all=True,
                                     cutoff=MAX_PAIRS, deadline=deadline, stage="arrangement",
                                     quick=(arrangement_seconds(len(pairs)) < QUICK_SECONDS
                                            or len(sub) <= QUICK_ARRANGED_FACES))
        # VV does not keep V's indexing; its copies of the input's vertices are bit-identical
        # (double -> exact -> double round-trips), so the weld below joins them back
        F = np.concatenate([F[rest], np.asarray(FF, np.int64) + len(V)])
        V = np.concatenate([V, np.asarray(VV, np.float64)])
        birth = np.concatenate([rest, sub[np.asarray(J, np.int64)]])
        remeshed = len(sub)
    Vw, Fw, _ = weld_vertices(V, F)
    ok = (Fw[:, 0] != Fw[:, 1]) & (Fw[:, 1] != Fw[:, 2]) & (Fw[:, 2] != Fw[:, 0])
    Fw, birth = Fw[ok], birth[ok]
    Fu, mult, first, n_groups = merge_coincident(Fw)
    report = {
        "crossing_pairs": len(pairs),
        "faces_remeshed": int(remeshed),
        "faces_out": len(Fu),
        "new_vertices": int(max(len(Vw) - n_vertices, 0)),
        "merged_faces": int(len(Fw) - n_groups),
        "cancelled_faces": int(n_groups - len(Fu)),
    }
    # a vertex set whose copies cancel is a group the merge dropped (a single face has net ±1)
    cancelled = _cancelled(Fw) if n_groups > len(Fu) else np.zeros((0, 3), np.int64)
    return Arrangement(V=Vw, F=Fu, mult=mult, birth=birth[first], report=report, cancelled=cancelled)


def _cancelled(F) -> np.ndarray:
    """One face of each vertex set of F whose orientations sum to zero."""
    from meshfix.extract.exact.manifold_split import cancelling_faces

    gone = np.flatnonzero(cancelling_faces(F))
    if len(gone) == 0:
        return np.zeros((0, 3), np.int64)
    _, first = np.unique(np.sort(F[gone], axis=1), axis=0, return_index=True)
    return np.ascontiguousarray(F[gone[first]])


def merge_coincident(F) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Merge faces on the same three vertices into one with a net signed multiplicity.

    Parameters
    ----------
    F : (m, 3) int64
        No repeated corner.

    Returns
    -------
    Fu : (u, 3) int64
        One face per vertex set with a nonzero net count, oriented so that it is positive.
    mult : (u,) int64
        The net count, >= 1.
    first : (u,) int64
        Index into F of the first face of each set (its orientation may have been reversed).
    groups : int
        Number of distinct vertex sets, including those whose copies cancel.
    """
    F = np.asarray(F, np.int64).reshape(-1, 3)
    if len(F) == 0:
        return F, np.zeros(0, np.int64), np.zeros(0, np.int64), 0
    S = np.sort(F, axis=1)  # (m, 3)
    r = np.argmin(F, axis=1)
    # even permutations of the sorted triple are the rotations where the minimum is followed by S1
    sign = np.where(F[np.arange(len(F)), (r + 1) % 3] == S[:, 1], 1, -1)
    n = int(S[:, 2].max()) + 1
    if n <= 2**21:
        keys = (S[:, 0] * n + S[:, 1]) * n + S[:, 2]
    else:
        keys = np.ascontiguousarray(S).view(np.dtype((np.void, 3 * S.itemsize))).ravel()
    _, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    net = np.bincount(inv.reshape(-1), weights=sign, minlength=len(first)).astype(np.int64)
    nz = np.flatnonzero(net != 0)
    base = S[first[nz]]  # (u, 3) sorted: an even permutation, sign +1
    Fu = np.where((net[nz] > 0)[:, None], base, base[:, [0, 2, 1]])
    return np.ascontiguousarray(Fu), np.abs(net[nz]), first[nz], len(first)
