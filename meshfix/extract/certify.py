"""The certificate: checks that an output mesh is a watertight, manifold, outward solid.

Each check is recorded with its details, so a failure names what failed. The
checks follow issue 4 §4: closed 2-manifold edges with opposite orientation,
no degenerate face, manifold3d's own validation, outward orientation with
positive volume, and the count of shells.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

DEGENERATE_AREA = 1e-14
"""A face is degenerate when its area is below this fraction of the squared bbox diagonal
(or when two of its corners are the same vertex)."""

CHECKS = ("nonempty", "edges_two_faces_opposite", "no_degenerate_faces", "manifold3d",
          "outward_positive_volume", "components")


def face_components(F, n_vertices: int) -> tuple[int, np.ndarray]:
    """Connected components of faces that share a vertex: (count, (m,) int64 label)."""
    m = len(F)
    if m == 0:
        return 0, np.zeros(0, np.int64)
    rows = np.repeat(np.arange(m), 3)
    A = scipy.sparse.coo_matrix((np.ones(3 * m), (rows, F.ravel())), shape=(m, n_vertices)).tocsr()
    _, vlabel = scipy.sparse.csgraph.connected_components(
        scipy.sparse.bmat([[None, A], [A.T, None]]), directed=False
    )
    _, face_label = np.unique(vlabel[:m], return_inverse=True)
    return int(face_label.max()) + 1, face_label.ravel().astype(np.int64)


def signed_volumes(V, F, labels, count) -> np.ndarray:
    """(count,) float64 signed volume enclosed by each labelled group of faces."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    o = V.mean(axis=0)  # origin near the mesh keeps the sum well conditioned
    det = np.einsum("ij,ij->i", a - o, np.cross(b - o, c - o)) / 6.0  # (m,)
    return np.bincount(labels, weights=det, minlength=count)


def certify(V, F) -> dict:
    """Check that (V, F) is a closed, oriented 2-manifold enclosing positive volume.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64

    Returns
    -------
    certificate : dict
        ``{"ok": bool, "failed": [names], "checks": {name: {"ok": bool, ...}}}``,
        JSON-serializable, with one entry for each of :data:`CHECKS`.

    Example
    -------
    >>> from meshfix import synthetic
    >>> certify(*synthetic.icosphere(2))["ok"]
    True
    >>> certify(*synthetic.cube())["checks"]["components"]["shells"]
    1
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    checks: dict[str, dict] = {}
    checks["nonempty"] = {"ok": bool(len(F) > 0 and len(V) > 0), "faces": len(F),
                          "vertices": len(V)}
    if not checks["nonempty"]["ok"]:
        for name in CHECKS[1:]:
            checks[name] = {"ok": False, "reason": "empty mesh"}
        return _finish(checks)

    checks["edges_two_faces_opposite"] = _edge_check(F, len(V))

    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    tiny = area <= DEGENERATE_AREA * diag * diag
    bad = repeated | tiny
    checks["no_degenerate_faces"] = {"ok": not bool(bad.any()), "degenerate": int(bad.sum()),
                                     "min_area": float(area.min()), "threshold": DEGENERATE_AREA * diag * diag}

    checks["manifold3d"] = _manifold3d_check(V, F)

    count, labels = face_components(F, len(V))
    vols = signed_volumes(V, F, labels, count)
    total = float(vols.sum())
    outer = int(np.argmax(np.abs(vols)))
    checks["outward_positive_volume"] = {
        "ok": bool(total > 0 and vols[outer] > 0),
        "volume": total,
        "negative_shells": int((vols < 0).sum()),  # cavities are allowed, an inverted hull is not
    }
    checks["components"] = {"ok": bool(count >= 1), "shells": int(count),
                            "cavities": int((vols < 0).sum())}
    return _finish(checks)


def _finish(checks: dict) -> dict:
    failed = [name for name in CHECKS if not checks[name]["ok"]]
    return {"ok": not failed, "failed": failed, "checks": checks}


def _edge_check(F, n: int) -> dict:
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
    # copies: nanobind wants writable arrays, and a Mesh's are read-only
    mesh = manifold3d.Mesh64(np.array(V, np.float64, order="C"), np.array(F, np.uint64, order="C"))
    solid = manifold3d.Manifold(mesh)
    status = solid.status()
    out = {"ok": status == manifold3d.Error.NoError, "status": status.name}
    if out["ok"]:
        out.update(volume=float(solid.volume()), genus=int(solid.genus()),
                   faces_kept=int(solid.num_tri()))
        # manifold3d may drop degenerate triangles; it must keep every face to certify ours
        out["ok"] = out["faces_kept"] == len(F)
    return out
