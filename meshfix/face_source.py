"""The map from every output face to the input face it lies on (issue 21), for attribute transfer.

:attr:`meshfix.Repair.face_source` ``[i]`` is the row of the input F (the F that
:func:`meshfix.repair` received; for a file, that of :func:`meshfix.io.read_mesh`) that output
face ``i`` is part of, or -1 for a face that lies on no input face (a hole fill; every face of
the grid methods). :attr:`meshfix.Repair.corner_bary` ``[i, j]`` holds the barycentric
coordinates of output corner ``j`` (the position ``V[F[i, j]]``) with respect to the three
corners of its source face, in that face's F order; NaN rows for faces without a source.
An attribute ``A`` per input corner, (m_in, 3, k), is carried to the output corners by
``einsum("mjc,mck->mjk", corner_bary, A[face_source])``.

The exact method carries each face's source through its steps (orientation, the arrangement,
the degenerate-face cleanup, the unions, the sheet splits, the second pass); the coordinates
are computed here at the end from the positions:

* an output corner bit-identical to a corner of its source face gets exactly 1 there and 0 at
  the others, so a kept, unsplit face's matrix is a permutation matrix and its corners copy
  their attributes bit for bit; a face turned over by the orientation gets an odd permutation
  (``det(corner_bary[i]) < 0``: its normals are to be flipped);
* any other corner (a point on an intersection curve, where the arrangement split the face)
  gets the coordinates of its position in the source face's plane, normalized to sum to 1.
  Such points lie on the plane up to their rounding to float64 (self_intersectA: 2e-17 of the
  diagonal). Steps that move a vertex leave it off the plane or outside the face, and the
  coordinates then extrapolate: a T-junction vertex is within
  :data:`meshfix.winding.tjunctions.ON_EDGE` of the edge it splits. manifold3d's union of closed
  shells merges points within its precision (thingi10k_1004825 in ../shared: 2.6e-13 of the diagonal
  off the plane); where that moves a corner more than :data:`ON_PLANE` off its plane the union is
  declined and the exact arrangement does it, and so is the union of a thin sheet's shell with the
  solid (:func:`meshfix.extract.thicken.union_with_sheets`: suzanne in ../shared, 9.7e-13). The
  degenerate-face cleanup (:mod:`meshfix.extract.exact.degenerate`) moves a corner only where the
  rounding gave one point two positions, by under 4 eps of the diagonal.
  ``report["output"]["face_source"]`` gives the largest distance off the source planes (relative
  to the input's diagonal) and the smallest coordinate.

:func:`meshfix.repair`'s exact output lists its faces in the order of their sources, each copied
face's corners in its source's order (:func:`in_source_order`): a repair that changes nothing gives
the input's faces back in their order, and so does an attribute file written from it.

A decimated output no longer lies on the input's faces in general: a decimated face keeps a
source only where its three corners still lie in one input face (:func:`contained_sources`).
"""

from __future__ import annotations

import numpy as np

ON_SOURCE = 1e-12
"""A decimated face keeps a source when its corners lie within this fraction of the input's
diagonal of the source face's plane and their barycentric coordinates are all at least
``-ON_SOURCE``."""


def untraced(m: int) -> tuple[np.ndarray, np.ndarray]:
    """``face_source`` and ``corner_bary`` of ``m`` faces with no source: -1 and NaN."""
    return np.full(m, -1, np.int64), np.full((m, 3, 3), np.nan)


def corner_barycentrics(V, F, VO, FO, face_source) -> np.ndarray:
    """The barycentric coordinates of each output corner in its source face.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m_in, 3) int64
        The input.
    VO : (p, 3) float64
    FO : (m, 3) int64
        The output.
    face_source : (m,) int64
        Rows of F, -1 for none.

    Returns
    -------
    (m, 3, 3) float64
        Row ``[i, j]``: corner j of output face i in the corners of ``F[face_source[i]]``; exactly
        0/1 where the corner is bit-identical to one of them; NaN rows where ``face_source`` is -1
        (or the source face has zero area, which no repair method gives).

    Example
    -------
    >>> V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    >>> F = np.array([[0, 1, 2]])
    >>> VO = np.array([[0, 1, 0], [0, 0, 0], [0.5, 0, 0]])
    >>> corner_barycentrics(V, F, VO, np.array([[0, 1, 2]]), np.array([0])).tolist()
    [[[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.5, 0.5, 0.0]]]
    """
    face_source = np.asarray(face_source, np.int64)
    out = np.full((len(face_source), 3, 3), np.nan)
    live = np.flatnonzero(face_source >= 0)
    for lo in range(0, len(live), CHUNK):  # the temporaries are (k, 3, 3, 3): a block at a time
        rows = live[lo : lo + CHUNK]
        X, P = V[F[face_source[rows]]], VO[FO[rows]]  # (k, 3, 3) source and output corners
        same = _same_corners(X, P)
        lam = same.astype(np.float64)
        new = np.flatnonzero(~same.any(axis=2).all(axis=1))  # faces with a corner of their own
        if len(new):
            B = _barycentrics(X[new], P[new])
            copied = same[new].any(axis=2)
            lam[new] = np.where(copied[:, :, None], lam[new], B)
        out[rows] = lam
    return out


CHUNK = 1 << 18
"""Faces per block of :func:`corner_barycentrics` and :func:`off_plane`."""


def _same_corners(X, P) -> np.ndarray:
    """(k, 3, 3) bool: output corner j (of P) is bit-identical to source corner c (of X)."""
    # per coordinate: (k, 3, 3) comparisons, 3x faster than one (k, 3, 3, 3) and a reduction
    return ((P[:, :, None, 0] == X[:, None, :, 0]) & (P[:, :, None, 1] == X[:, None, :, 1])
            & (P[:, :, None, 2] == X[:, None, :, 2]))


def _barycentrics(X, P):
    """(k, 3, 3) coordinates of the corners P (k, 3, 3) in the triangles X (k, 3, 3), in the plane."""
    A, B, C = X[:, None, 0], X[:, None, 1], X[:, None, 2]  # (k, 1, 3)
    n = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])[:, None]  # (k, 1, 3)
    nn = (n * n).sum(axis=2)  # (k, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        # signed areas of the sub-triangles opposite each corner, on the face's normal
        lam = np.stack([(np.cross(C - B, P - B) * n).sum(axis=2),
                        (np.cross(A - C, P - C) * n).sum(axis=2),
                        (np.cross(B - A, P - A) * n).sum(axis=2)], axis=2) / nn[:, :, None]  # (k, 3, 3)
        lam /= lam.sum(axis=2, keepdims=True)
    return lam


ON_PLANE = 1e-15
"""How far (a fraction of the input's diagonal) an exact output's traced corner may lie off its source
face's plane: a point computed in float64 on an intersection curve is off by its rounding only."""


def off_plane(V, F, VO, FO, face_source) -> np.ndarray:
    """(m,) the largest distance of each output face's corners from its source face's plane, in
    float64 (NaN without a source); 0 for a corner bit-identical to a corner of the source face,
    which is on it exactly."""
    face_source = np.asarray(face_source, np.int64)
    d = np.full(len(face_source), np.nan)
    live = np.flatnonzero(face_source >= 0)
    for lo in range(0, len(live), CHUNK):
        rows = live[lo : lo + CHUNK]
        X, P = V[F[face_source[rows]]], VO[FO[rows]]
        copied = _same_corners(X, P).any(axis=2)  # (k, 3)
        dist = np.zeros((len(rows), 3))
        new = np.flatnonzero(~copied.all(axis=1))
        if len(new):
            Xn = X[new]
            n = np.cross(Xn[:, 1] - Xn[:, 0], Xn[:, 2] - Xn[:, 0])
            with np.errstate(divide="ignore", invalid="ignore"):
                n /= np.linalg.norm(n, axis=1, keepdims=True)
            dist[new] = np.where(copied[new], 0.0, np.abs(np.einsum("kjx,kx->kj", P[new] - Xn[:, None, 0], n)))
        d[rows] = dist.max(axis=1)
    return d


def contained_sources(V, F, VO, FO, candidates, *, tol: float = ON_SOURCE) -> np.ndarray:
    """The source of each face of (VO, FO) that lies in one of the input faces ``candidates``.

    For a mesh that moved off the input (decimation): each output face's centroid is matched to
    its nearest candidate face, and kept there when all three corners lie in it (within ``tol``,
    :data:`ON_SOURCE`).

    Parameters
    ----------
    V : (n, 3) float64
    F : (m_in, 3) int64
    VO : (p, 3) float64
    FO : (m, 3) int64
    candidates : (c,) int64
        Rows of F.
    tol : float

    Returns
    -------
    (m,) int64
        Rows of F, -1 where the face lies in no candidate.
    """
    import igl

    source = np.full(len(FO), -1, np.int64)
    candidates = np.unique(np.asarray(candidates, np.int64))
    if len(candidates) == 0 or len(FO) == 0:
        return source
    Fc = np.ascontiguousarray(F[candidates])
    centroid = VO[FO].mean(axis=1)  # (m, 3)
    _, nearest, _ = igl.point_mesh_squared_distance(centroid, np.ascontiguousarray(V, np.float64), Fc)
    guess = candidates[np.asarray(nearest, np.int64).ravel()]
    lam = corner_barycentrics(V, F, VO, FO, guess)
    used = np.unique(F[candidates])
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
    ok = (off_plane(V, F, VO, FO, guess) <= tol * diag) & (lam.reshape(len(FO), -1).min(axis=1) >= -tol)
    source[ok] = guess[ok]
    return source


def source_report(V, F, VO, FO, face_source, corner_bary, *, reason: str | None = None) -> dict:
    """``report["output"]["face_source"]``: how many output faces trace to an input face, and how well.

    Returns
    -------
    dict
        ``attributes_carried`` (whether any face has a source), ``traced_faces``, ``added_faces``,
        ``input_faces`` (distinct sources), ``exact_corners`` (output corners that are corners of
        their source face, copied bit for bit), ``max_off_plane`` (the largest distance of a traced
        corner from its source face's plane, over the input's diagonal), ``min_barycentric`` (the
        smallest coordinate: below 0 where a corner lies outside its source face, and attributes
        are extrapolated; both None without a traced face) and ``reason`` (why no attribute is
        carried, or None).
    """
    face_source = np.asarray(face_source, np.int64)
    traced = np.flatnonzero(face_source >= 0)
    k = len(traced)
    if reason is None and k == 0:
        reason = "no output face lies on an input face"
    rel = low = None
    exact = 0
    if k:
        B = corner_bary[traced]  # (k, 3, 3)
        one = B == 1.0
        copied = (one | (B == 0.0)).all(axis=2) & (one.sum(axis=2) == 1)  # (k, 3) corners copied
        exact = int(copied.sum())
        low = float(np.nanmin(B)) if np.isfinite(B).any() else None
        rest = traced[~copied.all(axis=1)]  # faces with a corner of their own: the only ones off a plane
        d = off_plane(V, F, VO, FO[rest], face_source[rest])
        used = np.flatnonzero(np.bincount(F[face_source[traced]].ravel(), minlength=len(V)))
        diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
        rel = float(np.nanmax(d) / diag) if len(d) and diag > 0 and np.isfinite(d).any() else 0.0
    sources = np.count_nonzero(np.bincount(face_source[traced], minlength=len(F)))
    return {"attributes_carried": k > 0, "traced_faces": k, "added_faces": int(len(face_source) - k),
            "input_faces": int(sources), "exact_corners": exact, "max_off_plane": rel,
            "min_barycentric": low, "reason": reason}


def in_source_order(F, face_source, corner_bary):
    """The output faces in the order of their sources, each copied face's corners in its source's order.

    The steps of a repair renumber and reorder faces (the arrangement merges coincident faces by
    their sorted corners); attribute files list faces in order (a GLB's primitives, an OBJ's
    ``usemtl`` runs), so a repair that changes nothing should give them back as they were. Faces
    with a source come first, by source (the pieces of one split face in the order the repair gave
    them), then the others in their order. A face whose corners are its source's corners in a
    rotated order (an even permutation: ``corner_bary`` a rotation matrix) is rotated back; one
    turned over by the orientation keeps its order.

    Parameters
    ----------
    F : (m, 3) int64
    face_source : (m,) int64
    corner_bary : (m, 3, 3) float64

    Returns
    -------
    F, face_source, corner_bary
        Reordered alike; the same faces, each with the same orientation.

    Example
    -------
    >>> B = np.array([np.eye(3)[[1, 2, 0]], np.full((3, 3), np.nan)])
    >>> F, s, _ = in_source_order(np.array([[4, 5, 6], [7, 8, 9]]), np.array([3, -1]), B)
    >>> F.tolist(), s.tolist()
    ([[6, 4, 5], [7, 8, 9]], [3, -1])
    """
    F = np.asarray(F, np.int64)
    face_source = np.asarray(face_source, np.int64)
    key = np.where(face_source >= 0, face_source, np.iinfo(np.int64).max)
    order = np.argsort(key, kind="stable")
    F, face_source, B = F[order], face_source[order], np.asarray(corner_bary)[order]
    F, B = F.copy(), B.copy()
    for r in (1, 2):  # output corner j is source corner (j + r) % 3: rotate by r
        turn = [(j + r) % 3 for j in range(3)]
        rows = np.flatnonzero((B == np.eye(3)[turn]).all(axis=(1, 2)))
        back = [(j - r) % 3 for j in range(3)]
        F[rows] = F[rows][:, back]
        B[rows] = B[rows][:, back]
    return F, face_source, B


FACE_MAP_FORMATS = ("npy", "npz")
"""``.npy``: ``face_source`` alone; ``.npz``: ``face_source`` and ``corner_bary``."""


def check_face_map_path(path) -> str:
    """The format of a face-map path (``"npy"`` or ``"npz"``); a :class:`~meshfix.errors.MeshError` otherwise."""
    from pathlib import Path

    from meshfix.errors import MeshError

    fmt = Path(path).suffix.lower().lstrip(".")
    if fmt not in FACE_MAP_FORMATS:
        raise MeshError(f"{path}: a face map is written as .npy (face_source) or .npz (face_source and "
                        f"corner_bary), got {'.' + fmt if fmt else 'no extension'}")
    return fmt


def write_face_map(path, repair):
    """Write a repair's map to its input faces, atomically.

    Parameters
    ----------
    path : str or Path
        ``.npy``: ``repair.face_source``, (m,) int64 (``numpy.load`` reads it back); ``.npz``: the
        arrays ``face_source`` and ``corner_bary`` ((m, 3, 3) float64).
    repair : meshfix.Repair

    Returns
    -------
    Path

    Example
    -------
    >>> import meshfix, tempfile, os
    >>> from meshfix import synthetic
    >>> r = meshfix.repair(*synthetic.remove_faces(*synthetic.cube(), [[0, 0, -0.5]], 0.3), method="exact")
    >>> p = write_face_map(os.path.join(tempfile.mkdtemp(), "map.npy"), r)
    >>> np.load(p).tolist()  # the ten kept faces (rows of the F given), then the four fill faces
    [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, -1, -1, -1, -1]
    """
    import io
    from pathlib import Path

    from meshfix.io import atomic_write_bytes

    fmt = check_face_map_path(path)
    buf = io.BytesIO()
    if fmt == "npy":
        np.save(buf, np.asarray(repair.face_source, np.int64))
    else:
        np.savez_compressed(buf, face_source=np.asarray(repair.face_source, np.int64),
                            corner_bary=np.asarray(repair.corner_bary, np.float64))
    p = Path(path)
    atomic_write_bytes(p, buf.getvalue())
    return p
