"""Thin sheets: manifold patches whose two sides are both outside the solid (or both inside it).

A sheet (a wing, a leaf, a panel modelled as one open surface, or as two coincident copies facing
opposite ways) has w about 0 on both sides, so the straddle labels
(:mod:`~meshfix.extract.exact.patch_labels`) drop it, or, when it is cambered, keep it and the hole fill
closes it across its camber (DESIGN.md §5b). Per patch, w is sampled just in front of and just behind
several interior points of its largest faces with libigl's exact winding number, and the mid value
m = (w⁺ + w⁻)/2 is averaged over the patch, weighted by area:

- m < :data:`OUTSIDE_MID`: a sheet outside the solid (thickened or dropped: ``--sheets``);
- m > :data:`INSIDE_MID`: a sheet inside the solid, dropped (the straddle labels drop it already);
- between: a face of the solid, or a thin solid (two close sheets facing outward, m near 1/2).

Coincident faces whose copies cancel (net multiplicity 0: a double-sided panel that the arrangement
merged) have w equal on both sides; they are a double-sided sheet when that w is below 1/2, and one
copy of them is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshfix.extract.exact.patch_labels import EXACT_BUDGET
from meshfix.geometry import face_areas as _areas
from meshfix.winding.gwn import winding_number

OUTSIDE_MID = 0.25
"""A patch whose mid value (w⁺ + w⁻)/2 is below this is a sheet outside the solid."""

INSIDE_MID = 0.75
"""A patch whose mid value is above this is a sheet inside the solid."""

SAMPLE_FACES = 8
"""Largest faces of each patch whose sides are sampled."""

BARYCENTRIC = np.array([[1 / 3, 1 / 3, 1 / 3], [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]])
"""Interior points sampled on each face (away from its edges, where other faces meet it)."""

OFFSET = 1e-4
"""Samples sit this far off the face, times the face's size sqrt(2·area) ..."""

MAX_OFFSET = 1e-6
"""... and at most this fraction of the diagonal (so that a thin solid's two walls are told apart)."""

JUMP_TOLERANCE = 0.25
"""A sample is valid when w behind minus w in front is within this of the face's multiplicity."""


@dataclass(frozen=True)
class ThinSheets:
    """Result of :func:`find_sheets`.

    Attributes
    ----------
    outside : (m,) bool
        Faces of the patches that are sheets outside the solid.
    inside : (m,) bool
        Faces of the patches that are sheets inside it.
    double : (j, 3) int64
        Cancelled coincident faces (net multiplicity 0) outside the solid: one copy each, on V.
    mid : (p,) float64
        Each patch's mid value (NaN where no sample was valid).
    report : dict
        JSON-serializable: ``patches``, ``faces``, ``area``, ``double_sided_faces``,
        ``inside_patches``, ``inside_faces``, ``mid_values``.
    """

    outside: np.ndarray
    inside: np.ndarray
    double: np.ndarray
    mid: np.ndarray
    report: dict

    @property
    def found(self) -> bool:
        """Whether any sheet outside the solid was found."""
        return bool(self.outside.any() or len(self.double))


@dataclass(frozen=True)
class SheetFaces:
    """The thin sheets outside the solid that a repair left out of its faces, to thicken or drop.

    Attributes
    ----------
    V : (n, 3) float64
    F : (k, 3) int64
        The sheets' faces (cancelled double-sided ones once).
    birth : (k,) int64
        The face of the repaired input each is part of (-1 for cancelled faces).
    report : dict
        :attr:`ThinSheets.report`.
    mult : (k,) int64, optional
        How many times the repaired input has each face (0 for cancelled faces: they add nothing to
        its w); None for once each.
    """

    V: np.ndarray
    F: np.ndarray
    birth: np.ndarray
    report: dict
    mult: np.ndarray | None = None


def face_sides(V, F, mult, faces, Fw=None, *, offset: float = OFFSET, max_offset: float = MAX_OFFSET):
    """w just in front of and just behind the :data:`BARYCENTRIC` points of ``faces``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    mult : (m,) int64
        Signed multiplicities; w is that of F counted with them.
    faces : (s,) int64
        Faces to sample.
    Fw : (k, 3) int64, optional
        The faces that define w, when not F repeated by ``mult`` (the caller's, to build once).

    Returns
    -------
    front, back : (s, 4) float64
    """
    a, b, c = V[F[faces, 0]], V[F[faces, 1]], V[F[faces, 2]]
    N = np.cross(b - a, c - a)  # (s, 3)
    area2 = np.linalg.norm(N, axis=1)
    unit = N / np.maximum(area2, 1e-300)[:, None]
    used = np.unique(F)
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0))) if len(used) else 0.0
    eps = np.minimum(offset * np.sqrt(area2), max_offset * diag)[:, None, None]  # (s, 1, 1)
    X = np.einsum("kj,sjd->skd", BARYCENTRIC, np.stack([a, b, c], axis=1))  # (s, 4, 3)
    Q = np.concatenate([(X + eps * unit[:, None]).reshape(-1, 3), (X - eps * unit[:, None]).reshape(-1, 3)])
    if Fw is None:
        Fw = _counted(F, mult)
    method = "exact" if len(Fw) * len(Q) < EXACT_BUDGET else "fast"
    w = winding_number(V, Fw, Q, method=method).reshape(2, len(faces), len(BARYCENTRIC))
    return w[0], w[1]


def find_sheets(V, F, mult, patch, n_patches: int, *, cancelled=None) -> ThinSheets:
    """The sheets among the merged faces (V, F), patch by patch.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Merged faces (an arrangement's, or an oriented input's).
    mult : (m,) int64
        Their multiplicities (>= 1).
    patch : (m,) int64
        Manifold patch of each face (:func:`~meshfix.extract.exact.patch_labels.manifold_patches`).
    n_patches : int
    cancelled : (j, 3) int64, optional
        Coincident faces whose copies cancelled in the merge, one copy each.

    Returns
    -------
    ThinSheets

    Example
    -------
    >>> from meshfix import synthetic
    >>> from meshfix.extract.exact.patch_labels import manifold_patches
    >>> V, F = synthetic.cube()
    >>> Fs = np.concatenate([F, [[8, 9, 10]]])  # a triangle far off the cube
    >>> V = np.concatenate([V, [[2.0, 0, 0], [3.0, 0, 0], [2.0, 1, 0]]])
    >>> s = find_sheets(V, Fs, np.ones(13, np.int64), *manifold_patches(Fs, len(V))[::-1])
    >>> s.report["faces"], s.report["patches"]
    (1, 1)
    """
    V = np.ascontiguousarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    mult = np.asarray(mult, np.int64)
    m = len(F)
    cancelled = np.zeros((0, 3), np.int64) if cancelled is None else np.asarray(cancelled, np.int64).reshape(-1, 3)
    area = _areas(V, F)
    pick = _largest(patch, area, n_patches)  # (s,) sampled faces
    Fw = _counted(F, mult)
    mid = np.full(n_patches, np.nan)
    if len(pick):
        front, back = face_sides(V, F, mult, pick, Fw)
        valid = np.abs(back - front - mult[pick, None]) < JUMP_TOLERANCE  # (s, 4)
        wt = area[pick, None] * valid
        pp = np.repeat(patch[pick], len(BARYCENTRIC))
        num = np.bincount(pp, weights=(wt * (front + back) / 2).ravel(), minlength=n_patches)
        den = np.bincount(pp, weights=wt.ravel(), minlength=n_patches)
        mid = np.where(den > 0, num / np.maximum(den, 1e-300), np.nan)
    double = np.zeros((0, 3), np.int64)
    if len(cancelled):
        # w is the same on both sides of a cancelled face: its front sample alone says where it is
        front, _ = face_sides(V, cancelled, np.zeros(len(cancelled), np.int64), np.arange(len(cancelled)), Fw)
        double = cancelled[np.median(front, axis=1) < 0.5]
    return patch_sheets(V, F, patch, mid, double)


def patch_sheets(V, F, patch, mid, double=None) -> ThinSheets:
    """The sheets among the faces (V, F) given each patch's mid value (w⁺ + w⁻)/2.

    :func:`find_sheets` samples the mid values; an arrangement with no singular edge has them from
    its labels (:func:`~meshfix.extract.exact.patch_labels.closed_labels`: w is an integer on each
    side of a patch, so one pair of samples gives the patch's value).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    patch : (m,) int64
    mid : (p,) float64
        NaN where no sample was valid (neither sheet).
    double : (j, 3) int64, optional
        Cancelled faces outside the solid (:attr:`ThinSheets.double`).

    Returns
    -------
    ThinSheets
    """
    double = np.zeros((0, 3), np.int64) if double is None else double
    with np.errstate(invalid="ignore"):
        out_p, in_p = mid < OUTSIDE_MID, mid > INSIDE_MID
    outside, inside = out_p[patch], in_p[patch]
    report = sheet_report(V, F, outside, double, n_out=int(out_p.sum()))
    report.update(inside_patches=int(in_p.sum()), inside_faces=int(inside.sum()),
                  mid_values=[round(float(x), 4) for x in np.sort(mid[out_p])[:20]])
    return ThinSheets(outside=outside, inside=inside, double=double, mid=mid, report=report)


def find_sheet_faces(V, F) -> ThinSheets:
    """The faces of an oriented input (not arranged) that lie on a sheet outside the solid, face by face.

    Without the arrangement a sheet through a solid (a wing through a fuselage) is one patch with both
    kinds of faces, so the patches only choose where to look: every face of a patch any of whose
    samples has a mid value below :data:`OUTSIDE_MID` is sampled, and is a sheet face when its own mid
    value is. The grid methods use it (:mod:`meshfix.extract.grid_sheets`).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Oriented, merged (no two faces on one vertex set).

    Returns
    -------
    ThinSheets
        ``inside`` and ``mid`` are per face here (``mid`` NaN where not sampled).
    """
    from meshfix.extract.exact.patch_labels import manifold_patches

    V = np.ascontiguousarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    m = len(F)
    ones = np.ones(m, np.int64)
    n_p, patch = manifold_patches(F, len(V))
    area = _areas(V, F)
    pick = _largest(patch, area, n_p)
    mid_face = np.full(m, np.nan)
    if len(pick):
        mid_face[pick] = _face_mid(V, F, ones, pick, F)
        with np.errstate(invalid="ignore"):
            look = np.zeros(n_p, bool)
            look[patch[pick[mid_face[pick] < OUTSIDE_MID]]] = True
        rest = np.flatnonzero(look[patch] & (area > 0) & np.isnan(mid_face))
        if len(rest):
            mid_face[rest] = _face_mid(V, F, ones, rest, F)
    with np.errstate(invalid="ignore"):
        outside = mid_face < OUTSIDE_MID
        inside = mid_face > INSIDE_MID
    n_out = int(len(np.unique(patch[outside])))
    report = sheet_report(V, F, outside, np.zeros((0, 3), np.int64), n_out=n_out)
    report.update(inside_patches=None, inside_faces=int(inside.sum()), mid_values=None)
    return ThinSheets(outside=outside, inside=inside, double=np.zeros((0, 3), np.int64), mid=mid_face,
                      report=report)


def _face_mid(V, F, mult, faces, Fw) -> np.ndarray:
    """(s,) mean mid value of each face's valid samples (NaN when none is valid)."""
    front, back = face_sides(V, F, mult, faces, Fw)
    valid = np.abs(back - front - mult[faces, None]) < JUMP_TOLERANCE
    n = valid.sum(axis=1)
    return np.where(n > 0, ((front + back) / 2 * valid).sum(axis=1) / np.maximum(n, 1), np.nan)


def sheet_report(V, F, outside, double, *, n_out: int) -> dict:
    """``patches``, ``faces``, ``area`` and ``double_sided_faces`` of the sheets found."""
    area = float(_areas(V, F[outside]).sum()) + float(_areas(V, double).sum())
    return {"patches": n_out + (1 if len(double) else 0), "faces": int(outside.sum()) + len(double),
            "area": area, "double_sided_faces": len(double)}


def double_sided_faces(V, F_raw, F_sheet) -> int:
    """How many faces of ``F_sheet`` (on the vertices of V, welded by position) the raw input F has in
    both orientations: the orientation pass (:mod:`meshfix.winding.orient`) keeps one copy of such
    reversed twins, so a double-sided sheet reaches the labels as a one-sided one."""
    if len(F_sheet) == 0 or len(F_raw) == 0:
        return 0
    _, first, inv = np.unique(np.ascontiguousarray(V + 0.0), axis=0, return_index=True, return_inverse=True)
    rep = first[inv.reshape(-1)]  # each vertex's first bit-identical copy, as the orientation pass welds
    G = rep[np.asarray(F_raw, np.int64)]
    G = G[(G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 2] != G[:, 0])]
    S = np.sort(G, axis=1)
    r = np.argmin(G, axis=1)
    even = G[np.arange(len(G)), (r + 1) % 3] == S[:, 1]
    keys, inv = np.unique(S, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    both = (np.bincount(inv, weights=even, minlength=len(keys)) > 0) & (
        np.bincount(inv, weights=~even, minlength=len(keys)) > 0)
    twin = {tuple(k) for k in keys[both].tolist()}
    return sum(tuple(k) in twin for k in np.sort(rep[np.asarray(F_sheet, np.int64)], axis=1).tolist())


def _largest(patch, area, n_patches: int) -> np.ndarray:
    """The :data:`SAMPLE_FACES` largest faces of positive area of each patch."""
    m = len(patch)
    if m == 0:
        return np.zeros(0, np.int64)
    order = np.lexsort((-area, patch))
    starts = np.searchsorted(patch[order], np.arange(n_patches + 1))
    rank = np.arange(m) - np.repeat(starts[:-1], np.diff(starts))
    return order[(rank < SAMPLE_FACES) & (area[order] > 0)]


def _counted(F, mult) -> np.ndarray:
    """F with each face repeated by its multiplicity (the faces whose w the labels see)."""
    return np.repeat(F, mult, axis=0) if len(mult) and int(mult.max()) > 1 else F
