"""The open-output certificate: an oriented 2-manifold with boundary, open exactly where asked.

When a repair leaves holes open on purpose (issue 22), the closed-solid certificate
(:func:`meshfix.extract.certify.certify`) cannot pass. This one checks instead that

* every edge has one or two faces, and a two-face edge is used in opposite directions;
* every vertex has one fan of faces (a disk inside, a half-disk on the boundary);
* the boundary loops are exactly the holes left open: each runs through the same corner
  positions in the same cyclic order as in the input (either direction, since the input's
  orientation is the repair's to choose), and there is no other;
* no face is degenerate (zero area: :func:`meshfix.extract.certify.degenerate_faces`), and no two faces cross.

It is never weaker than the closed certificate on the mesh's interior: what it drops is only the
requirement of no boundary, manifold3d's (closed-only) validation and the volume's sign.
"""

from __future__ import annotations

import numpy as np

from meshfix.errors import MeshError
from meshfix.extract.certify import degenerate_faces
from meshfix.topology import face_components

CHECKS = ("nonempty", "edges_one_or_two_faces_opposite", "vertices_one_fan", "boundary_is_open_holes",
          "no_degenerate_faces", "components", "no_crossings")


def certify_open(V, F, holes, *, disjoint=None, disjoint_first: int = 0) -> dict:
    """Check that (V, F) is an oriented manifold whose boundary is exactly ``holes``.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    holes : list of (int, (k, 3) float64)
        (id, corner positions in order) of each hole that must be left open, as in the input.
    disjoint : meshfix.extract.intersections.Disjoint, optional
        As for :func:`meshfix.extract.certify.certify`.
    disjoint_first : int

    Returns
    -------
    certificate : dict
        ``{"ok", "failed", "checks", "kind": "open", "open_holes": [ids]}``, JSON-serializable.

    Example
    -------
    >>> from meshfix import synthetic
    >>> from meshfix.extract.exact.holes import hole_loops
    >>> V, F = synthetic.cube()
    >>> loop = hole_loops(F[2:])[0]
    >>> certify_open(V, F[2:], [(0, V[loop])])["ok"]
    True
    >>> certify_open(V, F[2:], [])["failed"]
    ['boundary_is_open_holes']
    """
    V = np.ascontiguousarray(V, dtype=np.float64).reshape(-1, 3)
    F = np.ascontiguousarray(F, dtype=np.int64).reshape(-1, 3)
    checks: dict[str, dict] = {}
    checks["nonempty"] = {"ok": bool(len(F) > 0 and len(V) > 0), "faces": len(F), "vertices": len(V)}
    if not checks["nonempty"]["ok"]:
        for name in CHECKS[1:]:
            checks[name] = {"ok": False, "reason": "empty mesh"}
        return _finish(checks, holes)
    lo, hi = int(F.min()), int(F.max())
    if lo < 0 or hi >= len(V):
        raise MeshError(f"F indexes vertices {lo}..{hi}, but V has {len(V)} rows")

    edges = _edge_check(F, len(V))
    checks["edges_one_or_two_faces_opposite"] = edges
    checks["vertices_one_fan"] = _fan_check(F, len(V)) if edges["ok"] else {"ok": False, "reason": "edges failed"}
    checks["boundary_is_open_holes"] = (_boundary_check(V, F, holes) if edges["ok"]
                                        else {"ok": False, "reason": "edges failed"})

    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    bad = degenerate_faces(V, F, area=area)
    checks["no_degenerate_faces"] = {"ok": not bool(bad.any()), "degenerate": int(bad.sum()),
                                     "min_area": float(area.min()), "test": "exact zero area"}
    count, _ = face_components(F, len(V))
    checks["components"] = {"ok": bool(count >= 1), "shells": int(count)}
    from meshfix.extract.intersections import crossing_check

    checks["no_crossings"] = crossing_check(V, F, disjoint=disjoint, first=disjoint_first)
    return _finish(checks, holes)


def _finish(checks: dict, holes) -> dict:
    failed = [name for name in CHECKS if not checks[name]["ok"]]
    return {"ok": not failed, "failed": failed, "checks": checks, "kind": "open",
            "open_holes": sorted(int(i) for i, _ in holes)}


def _edge_check(F, n: int) -> dict:
    """No half-edge twice (so no edge has three faces, and a two-face edge runs both ways), none a → a."""
    D = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) directed half-edges
    loops = int((D[:, 0] == D[:, 1]).sum())
    _, dup = np.unique(D[:, 0] * n + D[:, 1], return_counts=True)
    key = np.minimum(D[:, 0], D[:, 1]) * n + np.maximum(D[:, 0], D[:, 1])
    _, cnt = np.unique(key, return_counts=True)
    repeated = int((dup > 1).sum())
    return {"ok": loops == 0 and repeated == 0, "edges": len(cnt), "boundary_edges": int((cnt == 1).sum()),
            "edges_more_than_two_faces": int((cnt > 2).sum()), "half_edges_repeated": repeated,
            "self_edges": loops}


def _fan_check(F, n: int) -> dict:
    """Each vertex's faces are one fan: its corners, joined across the edges they share, are connected.

    Corner (f, j) is node 3f + j. For each edge {a, b} with two faces f, g, the corners of a in f and
    g are joined, and those of b. With manifold edges, a vertex's corners form one component exactly
    when its faces are one fan (a disk or, on the boundary, a half-disk).
    """
    import scipy.sparse
    from scipy.sparse.csgraph import connected_components

    m = len(F)
    D = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    corner_a = np.arange(3 * m)  # the half-edge f, j starts at corner 3f + j ...
    corner_b = (corner_a // 3) * 3 + (corner_a % 3 + 1) % 3  # ... and ends at corner 3f + j + 1
    key = np.minimum(D[:, 0], D[:, 1]) * n + np.maximum(D[:, 0], D[:, 1])
    order = np.argsort(key, kind="stable")
    ks = key[order]
    pair = np.flatnonzero(ks[1:] == ks[:-1])  # two half-edges of one edge (at most two: edges passed)
    h1, h2 = order[pair], order[pair + 1]
    # h1 runs a -> b, h2 runs b -> a: a's corners are h1's start and h2's end
    rows = np.concatenate([corner_a[h1], corner_b[h1]])
    cols = np.concatenate([corner_b[h2], corner_a[h2]])
    G = scipy.sparse.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(3 * m, 3 * m))
    n_comp, _ = connected_components(G, directed=False)
    used = len(np.unique(F))
    return {"ok": bool(n_comp == used), "vertices": int(used), "fans": int(n_comp),
            "vertices_with_several_fans": int(n_comp - used)}


def _boundary_check(V, F, holes) -> dict:
    """The boundary loops of F are exactly ``holes``, each with its corner sequence."""
    from meshfix.extract.exact.holes import hole_loops

    try:
        loops = hole_loops(F)
    except MeshError as exc:
        return {"ok": False, "reason": str(exc)}
    wanted = {_cyclic_key(np.asarray(P, np.float64)): int(i) for i, P in holes}
    found, extra = [], 0
    for loop in loops:
        i = wanted.get(_cyclic_key(V[loop]))
        if i is None:
            extra += 1
        else:
            found.append(i)
    missing = sorted(set(wanted.values()) - set(found))
    repeated = len(found) - len(set(found))
    return {"ok": extra == 0 and not missing and repeated == 0, "loops": len(loops),
            "open_holes_found": sorted(set(found)), "missing": missing, "other_loops": extra}


def _cyclic_key(P) -> tuple:
    """The loop's corner positions from its smallest, in the direction whose next corner is smaller:
    equal for two loops exactly when they are the same cycle, up to rotation and direction."""
    rows = [tuple(x) for x in P.tolist()]
    k = len(rows)
    s = min(range(k), key=rows.__getitem__)
    fwd = rows[s:] + rows[:s]
    bwd = [fwd[0], *fwd[:0:-1]]
    return tuple(min(fwd, bwd))
