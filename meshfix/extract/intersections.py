"""Exact crossing test: which pairs of faces of a mesh intersect, decided in exact arithmetic.

libigl's CGAL arrangement (``igl.copyleft.cgal.remesh_self_intersections`` with
``detect_only=True``) tests every pair of faces whose boxes overlap with exact
predicates (Epeck kernel). Faces that share a vertex or an edge (by index) are
reported only when they meet beyond what they share: two faces that fold onto
each other across a shared edge, or that touch away from a shared corner.
Sliver triangles that do not cross are *not* reported (pymeshlab's filter flags
them, DESIGN.md §7 / issue 10).

The test reads the mesh as indexed: what two faces share is decided by their
vertex indices, so weld first. (Measured: two faces that touch only at a
coincident but distinct vertex or edge, not coplanar, are not reported.)

Measured (2 cores), CGAL alone: 0.03 s at 17k faces, 0.32 s at 69k faces (stanford
bunny), about 2–3 s at 450k faces (a grid output at N=256). A float filter
(:mod:`meshfix.extract.crossing_filter`) first proves most pairs apart; CGAL then tests only the
faces of the pairs left (3.9k of the bunny's 69k).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshfix._validate import as_mesh
from meshfix.topology import face_components

MAX_PAIRS = 2**31 - 1
"""CGAL's ``cutoff``: stop after this many intersecting pairs (effectively all of them)."""


def crossing_pairs(V, F, *, filtered: bool = True) -> np.ndarray:
    """Pairs of faces of (V, F) that intersect beyond their shared vertices and edges.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    filtered : bool
        Run the exact test only on the faces of the pairs that the float filter of
        :mod:`meshfix.extract.crossing_filter` cannot prove apart (the same answer: the filter
        only drops pairs that certainly do not cross), and not at all when the filter's proofs in
        exact arithmetic settle those few faces (:mod:`meshfix.extract.crossing_exact`); False
        tests every pair exactly. The filter
        runs compiled once its kernels are made in this process, else as
        :func:`~meshfix.extract.crossing_filter.undecided_faces` chooses. Below
        :data:`~meshfix.extract.crossing_filter.COMPILED_MIN_FACES` faces, once libigl is loaded (and
        scipy with it: CGAL's module is then 1.4 ms away), the exact test takes every pair: the
        filter's numpy path cost 2–20 times CGAL's whole test there (1358 faces: 0.13 s against
        0.006 s; 6930: 0.24 s against 0.03 s; load 4; a hole fill's 76–350 faces with its ring: 5 ms
        against 1 ms). Before that the numpy filter runs, which on a mesh with no crossing proves
        every pair apart without loading libigl and scipy (a small ``meshfix info``, issue 19).

    Returns
    -------
    pairs : (k, 2) int64
        Indices into F, each pair once, smaller index first, sorted.

    Example
    -------
    >>> from meshfix import synthetic
    >>> len(crossing_pairs(*synthetic.icosphere(2)))
    0
    >>> len(crossing_pairs(*synthetic.overlapping_spheres(subdivisions=1))) > 0
    True
    """
    V, F = as_mesh(V, F)
    if len(F) < 2:
        return np.zeros((0, 2), np.int64)
    how = _filter(len(F)) if filtered else None
    if how is not None:
        from meshfix.extract.crossing_exact import all_apart
        from meshfix.extract.crossing_filter import undecided_faces

        sub = undecided_faces(V, F, compiled=True if how == "compiled" else None)
        if len(sub) < 2 or all_apart(V, F, sub):  # a few faces left: their exact signs often settle them
            return np.zeros((0, 2), np.int64)
        if len(sub) < len(F):
            used = np.zeros(len(V), bool)
            used[F[sub].ravel()] = True
            new = np.cumsum(used) - 1  # renumbering the used vertices keeps which faces share an index
            pairs = crossing_pairs(V[used], new[F[sub]], filtered=False)
            return np.unique(np.sort(sub[pairs], axis=1), axis=0) if len(pairs) else pairs
    import igl.copyleft.cgal

    out = igl.copyleft.cgal.remesh_self_intersections(V, F, detect_only=True, cutoff=MAX_PAIRS)
    pairs = np.asarray(out[2], np.int64).reshape(-1, 2)
    if len(pairs) == 0:
        return pairs
    pairs = np.sort(pairs, axis=1)
    return np.unique(pairs, axis=0)


def _filter(m: int) -> str | None:
    """How the float filter runs on m faces: "compiled", "auto" (:func:`~meshfix.extract.crossing_filter.undecided_faces`
    chooses), or None for not at all (see :func:`crossing_pairs`)."""
    import sys

    from meshfix.extract import crossing_kernels
    from meshfix.extract.crossing_filter import COMPILED_MIN_FACES

    if crossing_kernels.loaded():
        return "compiled"
    if m < COMPILED_MIN_FACES and "igl" in sys.modules:  # CGAL's module is then 1.4 ms away
        return None
    return "auto"  # numpy or compiled by the mesh's size and whether numba is loaded (undecided_faces)


def count_crossings(V, F) -> int:
    """Number of intersecting face pairs of (V, F); see :func:`crossing_pairs`."""
    return len(crossing_pairs(V, F))


CHECK_MAX_FACES = None
"""The certificate's crossing check runs on every mesh (None); a number would leave it not run
above that many faces, and the certificate then not ``ok``. With the float filter in front of the
exact test it is cheap: on a 438,314-face grid output (the holed bunny at N = 256, harnack) it
took 11.9 s (10.7 s the filter, which left 6 faces to CGAL) against 430 s for the repair, on a
loaded 2-core machine."""


BOX_TESTS = 50_000_000
"""Above this many box tests (groups of unproven faces times proven faces) the check tests every pair."""


@dataclass(frozen=True)
class Disjoint:
    """Faces already shown, by the exact test, not to cross one another.

    Attributes
    ----------
    corners : (k, 3, 3) float64
        The faces' corner coordinates, in their corner order, as they were tested: every pair of
        them came out of :func:`crossing_pairs` on a welded mesh (bit-identical positions share one
        index) with no crossing.
    """

    corners: np.ndarray


def crossing_check(V, F, *, max_faces: int | None = CHECK_MAX_FACES, disjoint: Disjoint | None = None,
                   first: int = 0) -> dict:
    """The certificate's entry: ``{"ok", "crossing_pairs", ...}``, or not run above ``max_faces``.

    A check that is not run proves nothing: it is ``{"ok": False, "run": False, "reason": ...}``,
    so the certificate that holds it is not ``ok``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    max_faces : int or None
        Above this many faces the check is not run; None (the default, :data:`CHECK_MAX_FACES`)
        runs it on every mesh.
    disjoint : Disjoint, optional
        A proof that the faces ``F[first:first + k]`` (k = ``len(disjoint.corners)``) do not cross
        one another. It is used only when it holds for the mesh as written, which is checked
        here: (a) ``V[F[first:first + k]]`` equals ``disjoint.corners`` bit for bit, and (b) no two
        distinct vertices used by those faces are at the same position. Then any two of them share
        an index in (V, F) exactly when they shared one in the mesh that was tested (both are
        welded), and the exact test, which depends only on the two faces' positions and shared
        indices, gives the same answer for the pair as it did there: no crossing. So only the
        pairs with at least one other face can cross; a pair can cross only where the faces'
        bounding boxes overlap, so the exact test runs on the other faces plus the proven faces
        whose box meets the box of a connected group of the other faces (a superset of every box
        of the group), which covers every pair that could cross. Otherwise every pair is tested.
    first : int
        Where the proven faces start in F.

    Returns
    -------
    dict
        ``ok``, ``crossing_pairs`` (indices into F in ``first_pairs``), ``tested_faces``, and
        ``proven_faces`` (how many faces' mutual pairs were taken from ``disjoint``).
    """
    if max_faces is not None and len(F) > max_faces:
        return {"ok": False, "run": False, "reason": f"not run: {len(F)} faces > {max_faces}",
                "crossing_pairs": None}
    V = np.ascontiguousarray(V, np.float64).reshape(-1, 3)
    F = np.ascontiguousarray(F, np.int64).reshape(-1, 3)
    sub = _candidates(V, F, disjoint, first) if disjoint is not None else None
    if sub is None:
        pairs = crossing_pairs(V, F)
        proven, tested = 0, len(F)
    elif len(sub) < 2:
        pairs = np.zeros((0, 2), np.int64)
        proven, tested = len(disjoint.corners), len(sub)
    else:
        used = np.zeros(len(V), bool)
        used[F[sub].ravel()] = True
        new = np.cumsum(used) - 1  # renumbering the used vertices keeps which faces share an index
        pairs = crossing_pairs(V[used], new[F[sub]])
        pairs = np.sort(sub[pairs], axis=1) if len(pairs) else pairs
        proven, tested = len(disjoint.corners), len(sub)
    out = {"ok": len(pairs) == 0, "crossing_pairs": len(pairs), "tested_faces": int(tested),
           "proven_faces": int(proven)}
    if len(pairs):
        out["first_pairs"] = pairs[:5].tolist()
    return out


def _candidates(V, F, disjoint: Disjoint, first: int) -> np.ndarray | None:
    """The faces to test given a proof (see :func:`crossing_check`), or None when it does not hold."""
    k = len(disjoint.corners)
    P = F[first : first + k]
    if k == 0 or len(P) != k or not np.array_equal(V[P], disjoint.corners):
        return None
    from meshfix.extract.contacts import rows_distinct

    ids = np.flatnonzero(np.bincount(P.ravel(), minlength=len(V)))
    if not rows_distinct(V[ids]):
        return None  # split vertices: index sharing differs from the tested mesh
    proven = np.zeros(len(F), bool)
    proven[first : first + k] = True
    rest = np.flatnonzero(~proven)
    if len(rest) == 0:
        return np.zeros(0, np.int64)
    count, label = face_components(F[rest], len(V))
    if count * k > BOX_TESTS:
        return None
    T = V[F[rest]]  # (r, 3, 3)
    lo = np.full((count, 3), np.inf)
    hi = np.full((count, 3), -np.inf)
    np.minimum.at(lo, label, T.min(axis=1))
    np.maximum.at(hi, label, T.max(axis=1))
    Q = V[P]
    qlo, qhi = Q.min(axis=1), Q.max(axis=1)  # (k, 3)
    near = np.zeros(k, bool)
    for c in range(count):  # closed boxes: touching counts as meeting
        near |= np.all((qlo <= hi[c]) & (qhi >= lo[c]), axis=1)
    return np.concatenate([rest, first + np.flatnonzero(near)])
