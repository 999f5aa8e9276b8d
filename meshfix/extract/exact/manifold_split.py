"""Split kept non-manifold edges and vertices into manifold sheets.

Where the union touches itself along a curve, four (or 2k) kept faces share an
edge; where it touches at a point, two fans share a vertex. Around such an
edge the faces are sorted by angle; with every face oriented so that the solid
is behind it, the solid lies on the clockwise side (about the edge's
direction a→b) of a face that uses a→b and on the counter-clockwise side of
one that uses b→a, so the faces alternate and each pairs with the neighbour
that bounds the same solid wedge (DESIGN.md §7). Then every vertex gets one
copy per fan of faces joined across its (manifold or paired) edges.

Pairing by solid wedges keeps solids that touch along the edge apart; it fails where an empty pocket
touches the solid along the edge (a thin lens between a fill and a wall, closed at its sides): its
faces then join the two sheets around the edge's vertices, which no vertex copy separates, and the
edge keeps its faces. There the faces are paired by the empty wedges instead (the pocket becomes its
own sheet); both pairings bound the same solid.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph


def split_sheets(V, F) -> tuple[np.ndarray, np.ndarray, dict]:
    """Make an oriented, closed-or-open face set manifold by pairing faces around shared edges.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Oriented so that the solid is behind each face.

    Returns
    -------
    V : (n', 3) float64
        Vertices, with one copy per sheet at split vertices (the first copy keeps the index).
    F : (m, 3) int64
        The same faces on the new vertices.
    report : dict
        ``nonmanifold_edges``, ``split_vertices``.

    Faces around an edge that find no partner (an odd count, or two neighbours
    the same way round) keep it as a boundary edge of their sheet.
    """
    m = len(F)
    n = len(V)
    if m == 0:
        return V, F, {"nonmanifold_edges": 0, "split_vertices": 0}
    D = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) half-edges, half-edge h is corner h of its face
    lo, hi = np.minimum(D[:, 0], D[:, 1]), np.maximum(D[:, 0], D[:, 1])
    key = lo * n + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])  # each edge's run (np.unique would sort again)
    count = np.diff(np.r_[start, len(ks)])
    many = np.flatnonzero(count > 2)
    V2, F2, split = _split(V, F, D, order, start, count, np.zeros(len(many), bool))
    stuck = _stuck(F2, many, order, start, lo, hi)
    if stuck.any():  # an empty pocket against the solid: those edges paired by the empty wedges
        W2, G2, again = _split(V, F, D, order, start, count, stuck)
        if _stuck(G2, many, order, start, lo, hi).sum() < stuck.sum():
            V2, F2, split = W2, G2, again
    report = {"nonmanifold_edges": len(many), "split_vertices": split}
    return V2, F2, report


def _stuck(F2, many, order, start, lo, hi) -> np.ndarray:
    """(len(many),) bool: the edges ``many`` (by their first half-edge) still used by more than two
    faces of the split faces F2."""
    if not len(many):
        return np.zeros(0, bool)
    h = order[start[many]]
    f = h // 3
    a, b = F2[f, h % 3], F2[f, (h % 3 + 1) % 3]  # the edge's ends on the split vertices
    E = np.sort(F2[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    n2 = int(F2.max()) + 1
    k, c = np.unique(E[:, 0] * n2 + E[:, 1], return_counts=True)
    q = np.minimum(a, b) * n2 + np.maximum(a, b)
    return c[np.searchsorted(k, q)] > 2


def _split(V, F, D, order, start, count, empty):
    """:func:`split_sheets` with the edges used by more than two faces paired by their solid wedges, or
    by their empty ones where ``empty`` (one flag per such edge); (V2, F2, split vertices)."""
    m, n = len(F), len(V)
    two = start[count == 2]
    ha, hb = [order[two]], [order[two + 1]]
    many = np.flatnonzero(count > 2)
    for e, flip in zip(many, empty):
        hs = order[start[e] : start[e] + count[e]]
        pa, pb = _pair_around_edge(V, F, D, hs, empty=bool(flip))
        ha.append(pa)
        hb.append(pb)
    ha, hb = np.concatenate(ha), np.concatenate(hb)
    # half-edge h = 3f + j runs from corner j to corner j+1 of face f; the paired one runs back
    fa, ja = ha // 3, ha % 3
    fb, jb = hb // 3, hb % 3
    c_a0, c_a1 = 3 * fa + ja, 3 * fa + (ja + 1) % 3
    c_b0, c_b1 = 3 * fb + jb, 3 * fb + (jb + 1) % 3
    same_dir = D[ha, 0] == D[hb, 0]
    # corners of the same vertex: a's start with b's end when opposite (same when not)
    u1 = np.where(same_dir, c_b0, c_b1)
    u2 = np.where(same_dir, c_b1, c_b0)
    rows = np.concatenate([c_a0, c_a1])
    cols = np.concatenate([u1, u2])
    G = scipy.sparse.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(3 * m, 3 * m))
    n_cls, cls = scipy.sparse.csgraph.connected_components(G, directed=False)
    vert = F.ravel()  # (3m,) the vertex of each corner
    if n_cls == np.count_nonzero(np.bincount(vert, minlength=n)):  # one sheet at every vertex: nothing splits
        return V, np.array(F, np.int64), 0
    # each corner class is one sheet of its vertex; the first class met per vertex keeps its index
    first_corner = np.full(n_cls, -1, np.int64)
    seen_order = np.argsort(cls, kind="stable")
    cls_sorted = cls[seen_order]
    firsts = np.flatnonzero(np.r_[True, cls_sorted[1:] != cls_sorted[:-1]])
    first_corner[cls_sorted[firsts]] = seen_order[firsts]
    cls_vertex = vert[first_corner]  # (n_cls,)
    o = np.argsort(cls_vertex, kind="stable")
    is_first = np.r_[True, cls_vertex[o][1:] != cls_vertex[o][:-1]]
    new_index = np.empty(n_cls, np.int64)
    new_index[o[is_first]] = cls_vertex[o[is_first]]
    extra = o[~is_first]
    new_index[extra] = n + np.arange(len(extra))
    V2 = np.concatenate([V, V[cls_vertex[extra]]]) if len(extra) else V
    F2 = new_index[cls].reshape(m, 3)
    return V2, F2, len(extra)


def nonmanifold_edge_count(F) -> int:
    """Edges of F used by more than two faces.

    Parameters
    ----------
    F : (m, 3) int64

    Returns
    -------
    int
    """
    return int((_edge_use(F) > 2).sum())


def unpaired_edge_count(F) -> int:
    """Edges of F not used by exactly one face each way."""
    if len(F) == 0:
        return 0
    D = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) directed
    n = int(F.max()) + 1
    lo, hi = np.minimum(D[:, 0], D[:, 1]), np.maximum(D[:, 0], D[:, 1])
    key, inv = np.unique(lo * n + hi, return_inverse=True)
    inv = inv.reshape(-1)
    count = np.bincount(inv, minlength=len(key))
    forward = np.bincount(inv, weights=D[:, 0] == lo, minlength=len(key))
    return int(((count != 2) | (forward != 1)).sum())


def _edge_use(F) -> np.ndarray:
    """How many faces of F use each of its undirected edges."""
    if len(F) == 0:
        return np.zeros(0, np.int64)
    D = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)  # (3m, 2) undirected edges
    n = int(F.max()) + 1
    return np.unique(D[:, 0] * n + D[:, 1], return_counts=True)[1]


def cancelling_faces(F) -> np.ndarray:
    """Faces on one vertex set whose orientations sum to zero (a face and its reverse): they bound nothing.

    Parameters
    ----------
    F : (m, 3) int64

    Returns
    -------
    gone : (m,) bool
    """
    if len(F) == 0:
        return np.zeros(0, bool)
    S = np.sort(F, axis=1)  # (m, 3)
    r = np.argmin(F, axis=1)
    sign = np.where(F[np.arange(len(F)), (r + 1) % 3] == S[:, 1], 1, -1)  # even rotation of the sorted triple
    n = int(S[:, 2].max()) + 1
    if n <= 2**21:  # one int64 key per vertex set: a 1-D unique (np.unique(axis=0) sorts rows, 10x slower)
        _, inv = np.unique((S[:, 0] * n + S[:, 1]) * n + S[:, 2], return_inverse=True)
    else:
        _, inv = np.unique(S, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    net = np.bincount(inv, weights=sign)
    size = np.bincount(inv)
    return (net[inv] == 0) & (size[inv] > 1)


def _pair_around_edge(V, F, D, hs, *, empty: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Pair the half-edges ``hs`` on one edge by the solid wedges between their faces (or, with
    ``empty``, by the empty wedges)."""
    a = min(D[hs[0], 0], D[hs[0], 1])
    b = max(D[hs[0], 0], D[hs[0], 1])
    d = V[b] - V[a]
    d = d / np.linalg.norm(d)
    f = hs // 3
    j = hs % 3
    c = F[f, (j + 2) % 3]  # the third corner of each face
    r = V[c] - V[a]
    r = r - np.outer(r @ d, d)
    e1 = r[0] / max(np.linalg.norm(r[0]), 1e-300)
    e2 = np.cross(d, e1)
    theta = np.arctan2(r @ e2, r @ e1)
    k = len(hs)
    o = np.argsort(theta, kind="stable")
    fwd = D[hs[o], 0] == a  # uses a→b: its solid wedge is towards the previous face (clockwise)
    pa, pb = [], []
    paired = np.zeros(k, bool)
    step = 1 if empty else -1  # the solid wedge of an a→b face is towards the previous face
    for i in range(k):
        p = (i + step) % k
        if fwd[i] and not fwd[p] and not paired[p] and not paired[i]:
            pa.append(hs[o[i]])
            pb.append(hs[o[p]])
            paired[i] = paired[p] = True
    # faces left over (an odd edge: a fin, or the rim of a hole on a non-manifold edge) keep the
    # edge as a boundary of their own sheet, to be filled like any hole
    return np.asarray(pa, np.int64), np.asarray(pb, np.int64)
