"""Where a solid touches itself: coincident vertices kept apart, and clean edge contacts.

Two cubes that share an edge (or a corner) bound a valid solid, but not a manifold
surface once the shared positions are one vertex: the edge then has four faces. Like
manifold3d, the output keeps the coincident vertices apart, so that every edge has two
faces; every reader that welds by position (STL has no topology at all) sees the
contact instead. This module finds and checks such contacts.

An edge used by 2k faces (k >= 2) is a *clean contact* when, going around the edge,
the faces alternate in direction (a face running a -> b, then one running b -> a, ...)
at distinct angles. With outward faces the winding number changes by one across each
face, so alternation keeps it in {0, 1} around the edge: k wedges of solid that meet
only along the edge. Two faces at the same angle (a contact along a face, or a fold) or
two neighbours in the same direction (wedges that overlap) are not clean.
"""

from __future__ import annotations

import numpy as np


def contact_edges(V, F) -> tuple[np.ndarray, np.ndarray]:
    """The edges of (V, F) used by more than two faces, and whether each is a clean contact.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Faces as indexed (weld first to see coincident vertices as one).

    Returns
    -------
    E : (k, 2) int64
        Edges (smaller index first) used by three or more faces, sorted.
    clean : (k,) bool
        The edge has an even number of faces that alternate in direction around it at
        distinct angles.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.concatenate(synthetic.cube(), synthetic.cube(center=(1, 1, 0)))
    >>> W = np.unique(V, axis=0, return_inverse=True)[1].ravel()
    >>> E, clean = contact_edges(np.unique(V, axis=0), W[F])
    >>> len(E), bool(clean.all())
    (1, True)
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    sides = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) directed
    third = F[:, [2, 0, 1]].ravel()  # (3m,) the corner off each side
    proper = sides[:, 0] != sides[:, 1]
    sides, third = sides[proper], third[proper]
    lo, hi = sides.min(axis=1), sides.max(axis=1)
    n = max(len(V), 1)
    uniq, inv, cnt = np.unique(lo * n + hi, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    multi = cnt > 2
    if not multi.any():
        return np.zeros((0, 2), np.int64), np.zeros(0, bool)
    use = np.flatnonzero(multi[inv])
    edge = inv[use]
    a, b, c = lo[use], hi[use], third[use]
    forward = sides[use, 0] == a  # (u,) runs a -> b
    axis = V[b] - V[a]
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    # a perpendicular per edge, from the coordinate axis least aligned with it
    pick = np.eye(3)[np.argmin(np.abs(axis), axis=1)]
    e1 = np.cross(axis, pick)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(axis, e1)
    r = V[c] - V[a]
    angle = np.arctan2(np.einsum("ij,ij->i", r, e2), np.einsum("ij,ij->i", r, e1))
    order = np.lexsort((angle, edge))
    edge, angle, forward = edge[order], angle[order], forward[order]
    start = np.searchsorted(edge, edge, side="left")
    count = cnt[edge]
    nxt = np.arange(len(edge)) + 1
    nxt = np.where(nxt - start >= count, start, nxt)  # cyclic successor within the edge's faces
    good = (forward != forward[nxt]) & (angle != angle[nxt])
    ids = np.flatnonzero(multi)
    bad = np.zeros(len(uniq), bool)
    bad[edge[~good]] = True
    clean = ~bad[ids] & (cnt[ids] % 2 == 0)
    E = np.stack([uniq[ids] // n, uniq[ids] % n], axis=1)
    return E, clean


def coincident_check(V, F) -> dict:
    """The certificate's ``coincident_vertices`` entry: where distinct vertices of (V, F) share
    a position, and whether the contact they make is clean.

    A property of a valid solid, not a failure: it passes unless welding the coincident
    vertices makes an edge that is not a clean contact (:func:`contact_edges`).

    Returns
    -------
    dict
        ``ok``, ``groups`` (positions held by more than one vertex), ``vertices`` (vertices at
        such positions), ``edge_contacts`` (welded edges with four or more faces),
        ``unclean_edges``, ``vertex_contacts`` (groups not on a contact edge), and ``kind``:
        ``"none"``, ``"edge"``, ``"vertex"`` or ``"edge and vertex"``.
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    used = np.flatnonzero(np.bincount(F.ravel(), minlength=len(V)))
    out = {"ok": True, "groups": 0, "vertices": 0,
           "edge_contacts": 0, "unclean_edges": 0, "vertex_contacts": 0, "kind": "none"}
    X = V[used] + 0.0  # -0.0 and 0.0 are one position
    if not _may_repeat(X):
        return out
    P, inv, cnt = position_groups(X)
    out.update(groups=int((cnt > 1).sum()), vertices=int(cnt[cnt > 1].sum()))
    if out["groups"] == 0:
        return out
    weld = np.empty(len(V), np.int64)
    weld[used] = inv
    E, clean = contact_edges(P, weld[F])
    on_edge = np.zeros(len(P), bool)
    on_edge[E.ravel()] = True
    vertex_contacts = int(((cnt > 1) & ~on_edge).sum())
    kinds = [k for k, x in (("edge", len(E)), ("vertex", vertex_contacts)) if x]
    out.update(ok=bool(clean.all()), edge_contacts=len(E), unclean_edges=int((~clean).sum()),
               vertex_contacts=vertex_contacts, kind=" and ".join(kinds) if kinds else "none")
    return out


_HASH = np.array([0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9], np.uint64)


def _may_repeat(X) -> bool:
    """False only when the rows of X (finite, no -0.0) are certainly pairwise distinct.

    Equal rows have equal bits, so equal hashes of their bits: distinct hashes prove distinct
    rows. A repeated hash (a repeated row, or a collision) returns True, and the caller groups
    the rows exactly. One sort of a (n,) uint64 key: 8 ms on 174k vertices, where grouping the
    rows by ``np.unique(axis=0)`` took 0.4 s.
    """
    if len(X) < 2:
        return False
    key = np.sort(_row_hash(X))
    return bool((key[1:] == key[:-1]).any())


def rows_distinct(X) -> bool:
    """Whether the (n, 3) float64 rows of X are pairwise distinct positions (-0.0 and 0.0 one):
    ``len(np.unique(X, axis=0)) == len(X)``, by a hash and, only if one repeats, an exact grouping."""
    X = np.asarray(X, np.float64).reshape(-1, 3) + 0.0
    return not _may_repeat(X) or len(position_groups(X)[0]) == len(X)


def position_groups(X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distinct rows of X, which row each row is, and how many times: ``np.unique(X, axis=0,
    return_inverse=True, return_counts=True)`` up to the order of the distinct rows.

    The rows are grouped by a hash of their bits (one 1-D sort), and the grouping is verified:
    every row equal to its group's first row. Only when two distinct rows share a hash (never seen)
    does it sort the rows lexicographically instead. 0.01 s on 175k rows, where ``np.unique(axis=0)``
    took 0.4 s.
    """
    X = np.ascontiguousarray(X, np.float64).reshape(-1, 3)
    if len(X) == 0:
        return X.copy(), np.zeros(0, np.int64), np.zeros(0, np.int64)
    _, first, inv, cnt = np.unique(_row_hash(X), return_index=True, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    if np.array_equal(X, X[first[inv]]):
        return X[first], inv, cnt
    order = np.lexsort((X[:, 2], X[:, 1], X[:, 0]))  # pragma: no cover - a hash collision
    S = X[order]
    new = np.empty(len(S), bool)
    new[0] = True
    np.any(S[1:] != S[:-1], axis=1, out=new[1:])
    group = np.cumsum(new) - 1
    inv = np.empty(len(X), np.int64)
    inv[order] = group
    return S[new], inv, np.bincount(group)


def _row_hash(X) -> np.ndarray:
    """(n,) uint64 hash of the bits of each row of the (n, 3) float64 X: equal rows, equal hashes."""
    bits = np.ascontiguousarray(X).view(np.uint64).reshape(-1, 3)
    return (bits[:, 0] * _HASH[0]) ^ (bits[:, 1] * _HASH[1]) ^ (bits[:, 2] * _HASH[2])  # wraps mod 2^64
