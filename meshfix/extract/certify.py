"""The certificate: checks that an output mesh is a watertight, manifold, outward solid.

Each check is recorded with its details, so a failure names what failed. The
checks follow issue 4 §4: closed 2-manifold edges with opposite orientation,
no degenerate face, manifold3d's own validation, outward orientation with
positive volume, the count of shells, no crossing pair, and where distinct vertices
share a position, that the contact they make is clean (:mod:`meshfix.extract.contacts`).

The mesh-sized passes (half-edge pairing, shells, areas and volumes) are
compiled loops over the faces, linear in their number; only a failed edge check
pays for the detailed counts.
"""

from __future__ import annotations

import numpy as np

from meshfix.errors import MeshError
from meshfix.geometry import face_measures
from meshfix.jit import njit
from meshfix.topology import face_components

__all__ = ["CHECKS", "DEGENERATE_AREA", "certify", "degenerate_faces", "face_components", "signed_volumes"]
from meshfix.winding.net_edges import heapsort

NUMPY_MAX_HALF_EDGES = 30_000
"""Half-edges up to which the edge check runs the numpy reference (:func:`_edge_counts`) alone: as fast
at that size, and no first-run compile of :func:`_half_edges_paired` (0.6 s, issue 19)."""

DEGENERATE_AREA = 1e-14
"""Faces of float area at most this fraction of the squared bbox diagonal are tested exactly for
zero area (:func:`degenerate_faces`); an exactly collinear face's float area is rounding, under
``4 eps`` of the diagonal squared, far below this."""

SMALL_BUCKET = 32
"""Half-edge buckets up to this size are insertion-sorted in place (an implementation detail)."""

CHECKS = ("nonempty", "edges_two_faces_opposite", "no_degenerate_faces", "manifold3d",
          "outward_positive_volume", "components", "no_crossings", "coincident_vertices", "winding_agreement")


def signed_volumes(V, F, labels, count) -> np.ndarray:
    """(count,) float64 signed volume enclosed by each labelled group of faces."""
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64).reshape(-1, 3)
    _, det = face_measures(V, F, V.mean(axis=0))
    return np.bincount(labels, weights=det, minlength=count)


def certify(V, F, *, disjoint=None, disjoint_first: int = 0, reference=None) -> dict:
    """Check that (V, F) is a closed, oriented 2-manifold enclosing positive volume.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    disjoint : meshfix.extract.intersections.Disjoint, optional
        The faces ``F[disjoint_first : disjoint_first + k]`` (k = ``len(disjoint.corners)``),
        already shown not to cross one another; the crossing check verifies the claim on (V, F)
        and then skips only their mutual pairs
        (:func:`~meshfix.extract.intersections.crossing_check`).
    disjoint_first : int
        Where those faces start in F.
    reference : tuple of (V_in, F_in) or (V_in, F_in, fills_from), optional
        The input the output claims to be {w > 1/2} of (and where the fill faces start in F): its
        inside is compared with that on samples
        (:func:`~meshfix.extract.agreement.winding_agreement`), once the output is closed.
        Without it the check is recorded as not run.

    Returns
    -------
    certificate : dict
        ``{"ok": bool, "failed": [names], "not_run": [names], "checks": {name: {"ok": bool, ...}}}``,
        JSON-serializable, with one entry for each of :data:`CHECKS`. ``ok`` is true only when
        every check ran and passed: a check that was not run (``{"ok": False, "run": False,
        "reason": ...}``) is in ``not_run`` and in ``failed`` too, since it proved nothing.

    Example
    -------
    >>> from meshfix import synthetic
    >>> certify(*synthetic.icosphere(2))["ok"]
    True
    >>> certify(*synthetic.cube())["checks"]["components"]["shells"]
    1
    """
    V = np.ascontiguousarray(V, dtype=np.float64).reshape(-1, 3)
    F = np.ascontiguousarray(F, dtype=np.int64).reshape(-1, 3)
    checks: dict[str, dict] = {}
    checks["nonempty"] = {"ok": bool(len(F) > 0 and len(V) > 0), "faces": len(F),
                          "vertices": len(V)}
    if not checks["nonempty"]["ok"]:
        for name in CHECKS[1:]:
            checks[name] = {"ok": False, "reason": "empty mesh"}
        return _finish(checks)
    lo, hi = int(F.min()), int(F.max())
    if lo < 0 or hi >= len(V):
        raise MeshError(f"F indexes vertices {lo}..{hi}, but V has {len(V)} rows")

    checks["edges_two_faces_opposite"] = _edge_check(F, len(V))

    area, det = face_measures(V, F, V.mean(axis=0))
    bad = degenerate_faces(V, F, area=area)
    checks["no_degenerate_faces"] = {"ok": not bool(bad.any()), "degenerate": int(bad.sum()),
                                     "min_area": float(area.min()), "test": "exact zero area"}

    checks["manifold3d"] = _manifold3d_check(V, F)

    count, labels = face_components(F, len(V))
    vols = np.bincount(labels, weights=det, minlength=count)
    total = float(vols.sum())
    outer = int(np.argmax(np.abs(vols)))
    checks["outward_positive_volume"] = {
        "ok": bool(total > 0 and vols[outer] > 0),
        "volume": total,
        "negative_shells": int((vols < 0).sum()),  # cavities are allowed, an inverted hull is not
    }
    checks["components"] = {"ok": bool(count >= 1), "shells": int(count),
                            "cavities": int((vols < 0).sum())}
    from meshfix.extract.intersections import crossing_check

    checks["no_crossings"] = crossing_check(V, F, disjoint=disjoint, first=disjoint_first)
    from meshfix.extract.contacts import coincident_check

    # a solid touching itself along an edge or at a vertex keeps its coincident vertices apart:
    # recorded (a reader that welds sees the contact), and failed only when the contact is not clean
    checks["coincident_vertices"] = coincident_check(V, F)
    checks["winding_agreement"] = _agreement(V, F, reference, checks["edges_two_faces_opposite"]["ok"])
    return _finish(checks)


def _agreement(V, F, reference, closed: bool) -> dict:
    """The winding-agreement check, or why it did not run (no input given; an open output has no inside)."""
    if reference is None:
        # the grid methods extract w > 1/2 by construction, and a decimated output is no longer
        # the exact surface: the check does not apply (it is not a check skipped)
        return {"ok": True, "applies": False, "reason": "no input given to compare with"}
    if not closed:
        return {"ok": False, "run": False, "reason": "the output is not closed, so it has no inside"}
    from meshfix.extract.agreement import winding_agreement

    return winding_agreement(V, F, *reference)


def degenerate_faces(V, F, *, area=None) -> np.ndarray:
    """(m,) bool: the faces the certificate calls degenerate: a repeated corner, or zero area, decided
    exactly on the float coordinates (:func:`meshfix.geometry.zero_area_faces`).

    A face of tiny but nonzero area is not degenerate: its orientation and its crossings are exact.
    Only faces of float area at most :data:`DEGENERATE_AREA` times the diagonal squared can have
    zero area, and only those are tested.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    area : (m,) float64, optional
        The faces' float areas, when they are at hand.

    Example
    -------
    >>> V = np.array([[0, 0, 0], [2, 0, 0], [1, 0, 0], [1, 1e-9, 0]], float)
    >>> degenerate_faces(V, np.array([[0, 1, 2], [0, 1, 3]])).tolist()
    [True, False]
    """
    from meshfix.geometry import face_areas, zero_area_faces

    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    if len(F) == 0:
        return np.zeros(0, bool)
    area = face_areas(V, F) if area is None else area
    diag = _used_diagonal(V, F)
    bad = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    small = np.flatnonzero((area <= DEGENERATE_AREA * diag * diag) & ~bad)
    bad[small] = zero_area_faces(V, F[small])
    return bad


def _used_diagonal(V, F) -> float:
    """The diagonal of the box of the vertices F uses.

    Per coordinate column: numpy's ``min(axis=0)`` over (n, 3) rows is ten times slower (0.14 s for
    the 1M corners of a 348k-face grid output, against 0.01 s); the same exact minima and maxima.
    """
    used = np.bincount(F.ravel(), minlength=len(V)) > 0
    U = V if used.all() else V[used]
    ext = [float(U[:, k].max() - U[:, k].min()) for k in range(3)]
    return float(np.linalg.norm(ext))


def _finish(checks: dict) -> dict:
    failed = [name for name in CHECKS if not checks[name]["ok"]]
    not_run = [name for name in CHECKS if checks[name].get("run") is False]
    return {"ok": not failed, "failed": failed, "not_run": not_run, "checks": checks}


def _edge_check(F, n: int) -> dict:
    """Every edge is used by exactly two faces, in opposite directions.

    The fast test (:func:`_half_edges_paired`) decides; the per-edge counts of
    :func:`_edge_counts` are computed only to explain a failure.
    """
    F = np.ascontiguousarray(F, dtype=np.int64)
    if 3 * len(F) <= NUMPY_MAX_HALF_EDGES:  # the reference decides: the same answer, nothing to compile
        return _edge_counts(F, n)
    if _half_edges_paired(F, n):
        return {"ok": True, "edges": 3 * len(F) // 2, "edges_not_two_faces": 0,
                "edges_same_direction": 0, "boundary_edges": 0}
    out = _edge_counts(F, n)
    # the two tests are equivalent (see _half_edges_paired); a failure must show in the counts
    out["ok"] = False
    return out


@njit(cache=True)
def _half_edges_paired(F, n):  # pragma: no cover - compiled
    """True iff every undirected edge carries exactly one half-edge a→b and one b→a.

    Let H be the multiset of directed half-edges (a, b) of the faces. Claim:
    (i) no half-edge has a = b, (ii) no half-edge occurs twice in H, and
    (iii) the reverse (b, a) of every half-edge is in H, hold together exactly
    when every edge {a, b} is used by exactly two faces in opposite directions.
    Proof. Fix an edge {a, b}, a ≠ b, with p copies of (a, b) and q of (b, a)
    in H, p + q ≥ 1. By (ii) p, q ≤ 1; by (iii) p ≥ 1 ⇒ q ≥ 1 and q ≥ 1 ⇒ p ≥ 1,
    so p = q = 1: two half-edges in opposite directions, from two different faces
    because a face with three distinct corners has three distinct edges. A
    half-edge (a, a) is not on any such edge, so (i) is needed too. Conversely, if
    every edge has exactly one half-edge each way, (i)–(iii) hold. ∎
    The counting method of :func:`_edge_counts` (the reference) fails a half-edge
    (a, a) as well: its edge is used once, or twice but never "once forward".

    The half-edges are bucketed by their start vertex (a counting sort, O(m)),
    each bucket sorted (O(d log d) for a vertex of degree d), then (ii) is a scan
    for equal neighbours and (iii) a binary search in the bucket of b.
    """
    m = F.shape[0]
    ptr = np.zeros(n + 1, np.int64)
    for f in range(m):
        for j in range(3):
            ptr[F[f, j] + 1] += 1
    for v in range(n):
        ptr[v + 1] += ptr[v]
    fill = ptr[:-1].copy()
    dst = np.empty(3 * m, np.int64)
    for f in range(m):
        for j in range(3):
            a = F[f, j]
            b = F[f, (j + 1) % 3]
            if a == b:
                return False  # (i)
            dst[fill[a]] = b
            fill[a] += 1
    for v in range(n):
        s, e = ptr[v], ptr[v + 1]
        if e - s > SMALL_BUCKET:  # in place, and no np.sort: its first compile costs seconds
            heapsort(dst, s, e)
        else:  # typical degrees are ~6: insertion sort in place, no allocation
            for i in range(s + 1, e):
                x = dst[i]
                k = i - 1
                while k >= s and dst[k] > x:
                    dst[k + 1] = dst[k]
                    k -= 1
                dst[k + 1] = x
        for i in range(s + 1, e):
            if dst[i] == dst[i - 1]:
                return False  # (ii)
    for a in range(n):
        for i in range(ptr[a], ptr[a + 1]):
            b = dst[i]
            lo, hi = ptr[b], ptr[b + 1]
            while lo < hi:  # first entry >= a in b's sorted bucket
                mid = (lo + hi) // 2
                if dst[mid] < a:
                    lo = mid + 1
                else:
                    hi = mid
            if lo == ptr[b + 1] or dst[lo] != a:
                return False  # (iii)
    return True


def _edge_counts(F, n: int) -> dict:
    """Per-edge face counts and directions: the reference method, and the details of a failure."""
    D = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) directed half-edges
    lo, hi = D.min(axis=1), D.max(axis=1)
    key = lo * n + hi
    fwd = (D[:, 0] < D[:, 1]).astype(np.int64)
    uniq, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    nfwd = np.bincount(inv.ravel(), weights=fwd, minlength=len(uniq))
    not_two = int((cnt != 2).sum())
    same_dir = int(((cnt == 2) & (nfwd != 1)).sum())
    return {"ok": not_two == 0 and same_dir == 0, "edges": len(uniq),
            "edges_not_two_faces": not_two, "edges_same_direction": same_dir,
            "boundary_edges": int((cnt == 1).sum())}


def _manifold3d_check(V, F) -> dict:
    try:
        import manifold3d
    except ImportError:  # pragma: no cover - a declared dependency
        return {"ok": False, "status": "manifold3d not installed (pip install manifold3d)"}
    try:
        # copies: nanobind wants writable arrays, and a Mesh's are read-only
        mesh = manifold3d.Mesh64(np.array(V, np.float64, order="C"), np.array(F, np.uint64, order="C"))
        # manifold3d 3.x returns a status; 4.x raises ManifoldError("Not manifold") instead
        solid = manifold3d.Manifold(mesh)
        status = solid.status()
        out = {"ok": status == manifold3d.Error.NoError, "status": status.name}
        if out["ok"]:
            out.update(volume=float(solid.volume()), genus=int(solid.genus()),
                       faces_kept=int(solid.num_tri()))
    except Exception as exc:  # any failure of the dependency inside the check fails the check
        return {"ok": False, "status": f"{type(exc).__name__}: {' '.join(str(exc).split())}"}
    if out["ok"]:
        # manifold3d may drop degenerate triangles; it must keep every face to certify ours
        out["ok"] = out["faces_kept"] == len(F)
    return out
