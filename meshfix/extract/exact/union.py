"""Many closed shells (a CAD assembly): their union by manifold3d's batch boolean.

When every component of the oriented input is a closed, oriented 2-manifold of positive volume
that does not cross itself (the exact test, shell by shell), w is the number of shells around a
point, and w > 1/2 is their union. manifold3d (symbolic perturbation, float64 with ``Mesh64``)
computes that union from
the shells' own triangles, split along the intersection curves: every output triangle records
the input face it is part of (``face_id``), the input's vertices are kept bit for bit, and only
the points on the intersection curves are new (rounded to float64 once, as CGAL's are). On 100
overlapping tori (45k crossing pairs) it takes about a second; the CGAL arrangement's estimate
there is minutes, and issue 16's 100-shell assembly got no answer from it in 600 s
(benchmarks/results/bench_assembly.md). The caller certifies the result, crossings
included, and takes the CGAL path when it does not certify.

A shell that crosses itself is not a manifold3d input. When few of the crossing pairs are its own
(:data:`OWN_SHARE`, :data:`OWN_PAIRS_MAX`) and it has no zero-area face, libigl's exact union of that shell alone resolves it
first (the boundary of where its winding number is positive, its faces split along its own
crossing curves), provided its winding number is nowhere negative (then the union of the shells is
w > 1/2 still): on thingi10k 49884 (9 shells, 613 crossing pairs, 18 of them one shell's own) the
CGAL union of the whole took 0.42 s, this 0.04 s (load 3, 2 cores), the same volume to 1e-15.

manifold3d 3.x returns an error status where 4.x raises ``ManifoldError``; both are handled.
Each output face must lie on the input face it names, or the union is declined: manifold3d 3.0
names one triangle of a coplanar pair (a torus's planar quads) for both, 3.5 and 4.0 do not.
"""

from __future__ import annotations

import time

import numpy as np

from meshfix.extract.certify import degenerate_faces, signed_volumes
from meshfix.extract.exact.degenerate import clean_merged
from meshfix.extract.exact.surface import ExactResult, union_result
from meshfix.extract.intersections import crossing_pairs
from meshfix.face_source import ON_PLANE, off_plane
from meshfix.progress import tick as _tick
from meshfix.topology import face_components


def shells_union(V, F, *, progress=None) -> tuple[ExactResult | None, str]:
    """The union of the closed shells of (V, F) by manifold3d, or None with the reason it does not apply.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Oriented and closed (no singular edge), welded.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    result : ExactResult or None
        ``birth`` maps every output face to the input face it is part of; ``disjoint`` is None.
    reason : str
        Why the union does not apply (empty when it does).

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.overlapping_spheres(subdivisions=2)
    >>> res, _ = shells_union(V, F)
    >>> bool((res.birth >= 0).all()), res.report["arrangement"]["shells"]
    (True, 2)
    """
    t = time.perf_counter()
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    count, label = face_components(F, len(V))
    if count < 2:
        return None, "one shell"
    if (signed_volumes(V, F, label, count) <= 0).any():
        return None, "a shell of negative volume (a cavity)"
    try:
        import manifold3d
    except ImportError:
        return None, "manifold3d not installed (pip install manifold3d)"

    _tick(progress, "union", 0)
    order = np.argsort(label, kind="stable")
    starts = np.searchsorted(label[order], np.arange(count + 1))
    pieces, own = [], np.zeros(count, np.int64)
    for c in range(count):
        faces = order[starts[c]:starts[c + 1]]
        used, local = np.unique(F[faces], return_inverse=True)
        pieces.append((faces, np.ascontiguousarray(V[used]), local.reshape(-1, 3)))
        # a shell that crosses itself is not a manifold3d input: the exact test, shell by shell
        own[c] = len(crossing_pairs(pieces[c][1], pieces[c][2]))
    if own.any():
        # zero-area faces are not crossings to resolve: the degenerate-face step does them, on the
        # labelled path, and counts what it did
        crossed = int(np.flatnonzero(own)[0])
        if (own.sum() > OWN_PAIRS_MAX or any(degenerate_faces(pieces[c][1], pieces[c][2]).any()
                                             for c in np.flatnonzero(own))
                or own.sum() > OWN_SHARE * len(crossing_pairs(V, F))):
            return None, f"shell {crossed} crosses itself ({int(own[crossed])} crossing pairs)"
    shells, owner = [], {}
    first_id = int(manifold3d.Manifold.reserve_ids(count))
    for c, (faces, Vs, Fs) in enumerate(pieces):
        if own[c]:
            resolved = own_union(Vs, Fs)
            if resolved is None:
                return None, (f"shell {c} crosses itself ({int(own[c])} crossing pairs) and its winding number "
                              "is negative somewhere")
            Vs, Fs, J = resolved
            faces = faces[J]  # each resolved face's input face
        # one run per shell with its own original id, and face ids 0..k-1: each output run then names
        # its shell, and its face ids index the shell's faces (manifold3d 3.0 to 4.x alike)
        mesh = manifold3d.Mesh64(Vs, np.ascontiguousarray(Fs, np.uint64),
                                 run_index=np.array([0, 3 * len(faces)], np.uint64),
                                 run_original_id=np.array([first_id + c], np.uint32),
                                 face_id=np.arange(len(faces), dtype=np.uint64))
        solid = _checked(manifold3d, lambda: manifold3d.Manifold(mesh))
        if solid is None:
            return None, f"shell {c} is not a manifold3d manifold"
        owner[first_id + c] = faces
        shells.append(solid)
    union = _checked(manifold3d, lambda: manifold3d.Manifold.batch_boolean(shells, manifold3d.OpType.Add))
    if union is None:
        return None, "manifold3d's union failed"
    out = union.to_mesh64()
    _tick(progress, "union", 1)
    VO = np.ascontiguousarray(np.asarray(out.vert_properties, np.float64)[:, :3])
    FO = np.asarray(out.tri_verts, np.int64).reshape(-1, 3)
    birth = _births(out, owner, len(FO))
    if birth is None or not _on_birth_faces(V, F, VO, FO, birth):
        return None, "manifold3d's union lost its faces' input ids"
    # its rounded slivers where intersection curves nearly meet, as after CGAL's union
    FO, mult, birth, cleanup = clean_merged(VO, FO, np.ones(len(FO), np.int64), birth)
    # manifold3d merges points closer than its precision (1e-12 of the bounding box at the finest),
    # which moves a kept face's corner off its plane: then the exact arrangement does the union
    used = np.unique(F)
    off = float(np.nanmax(off_plane(V, F, VO, FO, birth), initial=0.0))
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
    if off > ON_PLANE * diag:
        return None, (f"manifold3d's union moved points {off / diag:.1e} of the diagonal off their faces' "
                      f"planes (over {ON_PLANE:g})")
    if int(mult.max(initial=1)) > 1:
        FO, birth = np.repeat(FO, mult, axis=0), np.repeat(birth, mult)
    arrangement = {"via": "manifold3d batch_boolean union", "shells": int(count), "crossing_pairs": None,
                   "faces_out": len(FO), "new_vertices": _new_points(V[np.unique(F)], VO)}
    return union_result(V, F, VO, FO, birth, arrangement, "union of closed shells", time.perf_counter() - t,
                        cleanup=cleanup), ""


OWN_SHARE = 0.25
"""Shells that cross themselves are resolved one by one (:func:`own_union`, two CGAL unions each)
only when their own crossing pairs are at most this share of all crossing pairs (the exact test of
the whole input runs only then): otherwise the one CGAL union of the whole input costs about as
much."""

OWN_PAIRS_MAX = 500
"""... and at most this many (about 0.5 s of CGAL): a larger arrangement is left to the caller's
path, which estimates its cost before it starts."""


def own_union(V, F) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """A closed shell that crosses itself as the boundary of where its winding number w is positive,
    or None where w < 0 somewhere.

    libigl's exact union of the shell alone (``igl.copyleft.cgal.mesh_boolean``, w > 0: the shell's
    own faces split along its crossing curves, new points rounded to float64 once); and the union of
    the reversed shell, which is where w < 0: it must be empty. Then w ≥ 0 everywhere, and with the
    other shells (w ∈ {0, 1}) a point has total winding number ≥ 1 exactly where some shell's w is
    ≥ 1: the union of the resolved shells is w > 1/2 of the input.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Closed and oriented.

    Returns
    -------
    VO : (p, 3) float64
    FO : (q, 3) int64
    J : (q,) int64
        The face of F each face of FO is part of.
    """
    import igl.copyleft.cgal

    none_V, none_F = np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    F = np.ascontiguousarray(F, np.int64)
    _, FN, _ = igl.copyleft.cgal.mesh_boolean(V, np.ascontiguousarray(F[:, ::-1]), none_V, none_F, "union")
    if len(FN):
        return None
    VO, FO, J = igl.copyleft.cgal.mesh_boolean(V, F, none_V, none_F, "union")
    J = np.asarray(J, np.int64)
    if len(FO) == 0 or (J < 0).any() or (J >= len(F)).any():
        return None
    return np.ascontiguousarray(VO, np.float64), np.asarray(FO, np.int64), J


def _births(out, owner: dict, m: int) -> np.ndarray | None:
    """The input face of each of the ``m`` output faces, from the runs of original ids and the face ids
    (each the triangle's index in its original shell); None if they do not say."""
    face_id = np.asarray(out.face_id, np.int64).reshape(-1)
    runs = np.asarray(out.run_index, np.int64).reshape(-1)
    ids = np.asarray(out.run_original_id, np.int64).reshape(-1)
    if len(face_id) != m or len(runs) != len(ids) + 1 or (len(runs) and runs[-1] // 3 != m and runs[-1] != m):
        return None
    tri = runs // 3 if len(runs) and runs[-1] == 3 * m else runs  # run_index counts corners, not triangles
    birth = np.full(m, -1, np.int64)
    for k, oid in enumerate(ids.tolist()):
        faces = owner.get(int(oid))
        lo, hi = int(tri[k]), int(tri[k + 1])
        if faces is None or (hi > lo and (face_id[lo:hi].min() < 0 or face_id[lo:hi].max() >= len(faces))):
            return None
        birth[lo:hi] = faces[face_id[lo:hi]]
    return None if (birth < 0).any() else birth


def _on_birth_faces(V, F, VO, FO, birth, tol: float = 1e-9) -> bool:
    """Whether every output face's corners lie on its input face, to ``tol`` of the diagonal.

    manifold3d 3.0 names one triangle of a coplanar group for all of them: then this is False.
    """
    A, B, C = (V[F[birth, k]] for k in range(3))  # (m, 3) each
    n = np.cross(B - A, C - A)
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    X = VO[FO]  # (m, 3, 3)
    if np.abs(np.einsum("mkj,mj->mk", X - A[:, None], n)).max() > tol * diag:
        return False
    for P, Q in ((A, B), (B, C), (C, A)):
        inward = np.cross(n, Q - P)  # (m, 3), towards the face's inside
        inward /= np.maximum(np.linalg.norm(inward, axis=1), 1e-300)[:, None]
        if np.einsum("mkj,mj->mk", X - P[:, None], inward).min() < -tol * diag:
            return False
    return True


def _checked(manifold3d, make):
    """``make()``, or None when manifold3d reports an error (a status in 3.x, ManifoldError in 4.x)."""
    error = getattr(manifold3d, "ManifoldError", None)
    try:
        solid = make()
    except Exception as exc:  # noqa: BLE001 - only manifold3d's own error is expected here
        if error is not None and isinstance(exc, error):
            return None
        raise
    return solid if solid.status() == manifold3d.Error.NoError else None


def _new_points(old, new) -> int:
    """How many rows of ``new`` (k, 3, no two the same) are not bit-identical to a row of ``old`` (j, 3)."""
    old = np.unique(old, axis=0)
    return len(np.unique(np.concatenate([old, new]), axis=0)) - len(old)
