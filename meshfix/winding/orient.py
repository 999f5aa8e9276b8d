"""Orientation pre-pass: consistent, outward faces before the winding number is evaluated.

The generalized winding number assumes consistently oriented faces; with one
patch flipped, marching cubes of w = 1/2 was measured 0.099 of the bbox
diagonal off (DESIGN.md §5). This pass

1. welds bit-identical vertex positions for the topology (a soup becomes a mesh),
2. drops faces with a repeated corner, keeps one copy of exactly duplicated
   faces and merges reversed twins (a double-sided sheet has w = 0 everywhere),
3. orients each manifold patch consistently by a breadth-first walk across its
   edges,
4. orients each patch outward: closed patches by the sign of their volume,
   open ones by the sign of their own winding number on their surface (the
   principal value is +1/2 on an outward closed surface, −1/2 on an inverted one).

Nested shells and overlaps are all oriented outward, so that w > 1/2 is their union.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse

from meshfix._validate import as_mesh
from meshfix.winding.gwn import winding_number

OPEN_SCORE = 0.2
"""An open patch is flipped when its mean own winding number on its surface is below
-OPEN_SCORE/2; between ±OPEN_SCORE/2 (a flat sheet) its orientation is kept and
reported as ambiguous."""

SAMPLES_PER_PATCH = 64
"""Faces sampled per open patch for the winding-number sign."""

LARGE_PATCH = 200_000
"""Open patches with more faces than this get their winding score from their boundary alone."""

CLOSED_VOLUME_FRACTION = 0.25
"""A large open patch closed up by cones over its holes counts as closed (its volume's sign decides)
when that volume is at least this fraction of a sphere's of the same area."""

MAX_OPEN_PATCHES = 2000
"""Only the largest open patches are tested (each costs one libigl call); the rest keep theirs."""


@dataclass(frozen=True)
class Orientation:
    """Result of :func:`orient`.

    Attributes
    ----------
    F : (m', 3) int64
        Faces on the same V: consistently oriented, outward, with duplicates and
        reversed twins merged and faces with a repeated corner dropped.
    report : dict
        JSON-serializable counts: ``input_faces``, ``faces``, ``welded_vertices``,
        ``degenerate_dropped``, ``duplicates_removed``, ``merged_twins``, ``patches``,
        ``closed_patches``, ``flipped_faces``, ``flipped_patches``, ``non_orientable_patches``,
        ``ambiguous_patches``, ``inverted``.
    """

    F: np.ndarray
    report: dict


def orient(V, F) -> Orientation:
    """Orient a triangle soup consistently and outward.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64

    Returns
    -------
    Orientation

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.invert(*synthetic.icosphere(2))
    >>> o = orient(V, F)
    >>> o.report["inverted"], o.report["flipped_faces"] == len(F)
    (True, True)
    """
    V, F = as_mesh(V, F)
    m_in = len(F)
    # 1. weld by exact position: the first vertex of each coincident group represents it
    rep, n_unique = _first_of_equal_rows((V + 0.0).view(np.uint64))  # + 0.0: -0.0 welds with 0.0
    welded = int(len(V) - n_unique)
    G = rep[F]  # (m, 3)

    # 2. drop repeated corners, merge duplicates and reversed twins
    ok = (G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 2] != G[:, 0])
    src = np.flatnonzero(ok)  # input face of each kept face
    G = G[ok]
    S = np.sort(G, axis=1)
    u_first, u_inv = _unique_rows(S)
    parity = _even_permutation(G, S)  # (m,) bool: same cyclic order as sorted
    n_even = np.bincount(u_inv, weights=parity, minlength=len(u_first))
    n_all = np.bincount(u_inv, minlength=len(u_first))
    twins = int(((n_even > 0) & (n_even < n_all)).sum())
    dupes = int((n_all - 1).sum()) - twins
    keep = np.sort(u_first)
    G, src = G[keep], src[keep]

    # 3. consistent orientation per manifold patch
    flip, patch, n_patches, conflicts, closed, open_face = _orient_patches(G, len(V))
    G = np.where(flip[:, None], G[:, ::-1], G)

    # 4. outward per patch
    out_flip = np.zeros(n_patches, bool)
    area = 0.5 * np.linalg.norm(np.cross(V[G[:, 1]] - V[G[:, 0]], V[G[:, 2]] - V[G[:, 0]]), axis=1)
    det = np.einsum("ij,ij->i", V[G[:, 0]] - V.mean(0), np.cross(V[G[:, 1]] - V.mean(0), V[G[:, 2]] - V.mean(0)))
    vol = np.bincount(patch, weights=det, minlength=n_patches) / 6.0
    out_flip[closed] = vol[closed] < 0
    ambiguous = 0
    open_ids = np.flatnonzero(~closed)
    if len(open_ids):
        size = np.bincount(patch, minlength=n_patches)[open_ids]
        open_ids = open_ids[np.argsort(-size, kind="stable")][:MAX_OPEN_PATCHES]
        order = np.argsort(patch, kind="stable")
        starts = np.searchsorted(patch[order], np.arange(n_patches + 1))
        for p in open_ids:
            faces = order[starts[p] : starts[p + 1]]
            score = _own_winding_score(V, G[faces], area[faces], det[faces], V.mean(0), open_face[faces])
            if score < -OPEN_SCORE / 2:
                out_flip[p] = True
            elif score <= OPEN_SCORE / 2:
                ambiguous += 1
    G = np.where(out_flip[patch][:, None], G[:, ::-1], G)
    final_flip = flip ^ out_flip[patch]
    flipped_area = float(area[final_flip].sum())
    report = {
        "input_faces": int(m_in),
        "faces": len(G),
        "welded_vertices": welded,
        "degenerate_dropped": int(m_in - ok.sum()),
        "duplicates_removed": dupes,
        "merged_twins": twins,
        "patches": int(n_patches),
        "closed_patches": int(closed.sum()),
        "flipped_faces": int(final_flip.sum()),
        "flipped_patches": int(out_flip.sum()),
        "non_orientable_patches": int(conflicts),
        "ambiguous_patches": int(ambiguous),
        "inverted": bool(flipped_area > 0.5 * area.sum()),
    }
    return Orientation(F=np.ascontiguousarray(G, dtype=np.int64), report=report)


def _row_groups(K):
    """Sort the rows of K (k, 3) with lexsort; returns the order and a mask of group starts in it."""
    order = np.lexsort((K[:, 2], K[:, 1], K[:, 0]))
    Ks = K[order]
    new = np.ones(len(K), bool)
    new[1:] = (Ks[1:] != Ks[:-1]).any(axis=1)
    return order, new


def _first_of_equal_rows(K):
    """(k,) int64 index of the first row equal to each row of K, and the number of distinct rows.

    One lexsort of the three columns: ``np.unique(axis=0)`` sorts structured rows and measured 3×
    slower (1.1M-face bunny)."""
    if len(K) == 0:
        return np.zeros(0, np.int64), 0
    order, new = _row_groups(K)
    starts = np.flatnonzero(new)
    first = np.minimum.reduceat(order, starts)  # lexsort is stable, but be explicit
    rep = np.empty(len(K), np.int64)
    rep[order] = first[np.cumsum(new) - 1]
    return rep, len(starts)


def _unique_rows(K):
    """``np.unique(K, axis=0, return_index=True, return_inverse=True)[1:]`` for (k, 3) int64 rows."""
    if len(K) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    order, new = _row_groups(K)
    starts = np.flatnonzero(new)
    inv = np.empty(len(K), np.int64)
    inv[order] = np.cumsum(new) - 1
    return np.minimum.reduceat(order, starts), inv


def _even_permutation(G, S) -> np.ndarray:
    """True where face G is a cyclic rotation of its sorted corners S."""
    return (G[:, 0] == S[:, 0]) & (G[:, 1] == S[:, 1]) | (G[:, 0] == S[:, 1]) & (G[:, 1] == S[:, 2]) | (
        (G[:, 0] == S[:, 2]) & (G[:, 1] == S[:, 0])
    )


def _orient_patches(G, n):
    """Breadth-first orientation across manifold edges (edges with exactly two faces).

    Returns per-face flip flags, patch labels, the patch count, how many patches
    are non-orientable, which patches are closed, and which faces have an edge that is not a
    manifold edge.
    """
    m = len(G)
    D = G[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) half-edges
    face = np.repeat(np.arange(m), 3)
    key = D.min(axis=1) * n + D.max(axis=1)
    fwd = D[:, 0] < D[:, 1]
    order = np.argsort(key, kind="stable")
    k_sorted = key[order]
    # runs of equal keys in the sorted array (np.unique would sort them again)
    start = np.flatnonzero(np.concatenate([[True], k_sorted[1:] != k_sorted[:-1]])) if m else np.zeros(0, np.int64)
    count = np.diff(np.append(start, len(k_sorted)))
    two = start[count == 2]
    a, b = order[two], order[two + 1]  # the two half-edges of each manifold edge
    rel = (fwd[a] == fwd[b]).astype(np.int8)  # 1: the neighbour must be flipped relative to us
    fa, fb = face[a], face[b]
    A = scipy.sparse.coo_matrix(
        (np.concatenate([rel, rel]) + 1, (np.concatenate([fa, fb]), np.concatenate([fb, fa]))),
        shape=(m, m),
    ).tocsr()
    flip, patch, conflict = _bfs_parity(A.indptr, A.indices, A.data.astype(np.int8) - 1, m)
    n_patches = int(patch.max()) + 1 if m else 0
    # a patch is closed when every half-edge of it lies on a manifold edge
    per_half = np.zeros(3 * m, bool)
    per_half[order[start[count == 2]]] = True
    per_half[order[start[count == 2] + 1]] = True
    open_face = ~per_half.reshape(m, 3).all(axis=1)
    closed = np.bincount(patch, weights=open_face, minlength=n_patches) == 0
    return flip.astype(bool), patch, n_patches, int(conflict.sum()), closed, open_face


@numba.njit(cache=True)
def _bfs_parity(indptr, indices, rel, m):  # pragma: no cover - compiled
    flip = np.zeros(m, np.int8)
    patch = -np.ones(m, np.int64)
    queue = np.empty(m, np.int64)
    conflict = np.zeros(m, np.int8)
    p = 0
    for s in range(m):
        if patch[s] >= 0:
            continue
        patch[s] = p
        head, tail = 0, 1
        queue[0] = s
        while head < tail:
            f = queue[head]
            head += 1
            for e in range(indptr[f], indptr[f + 1]):
                g = indices[e]
                want = flip[f] ^ rel[e]
                if patch[g] < 0:
                    patch[g] = p
                    flip[g] = want
                    queue[tail] = g
                    tail += 1
                elif flip[g] != want:
                    conflict[p] = 1
        p += 1
    return flip, patch, conflict[:p]


def _own_winding_score(V, Fp, area, det=None, origin=None, open_face=None) -> float:
    """Mean of w_p(x + εn) + w_p(x − εn) over sampled faces of patch p (about 2·w_p on it).

    ``det`` (6× the signed volumes of the faces' tetrahedra with ``origin``) and ``open_face``
    (faces with an edge that is not a manifold edge) spare a large patch a pass over all its faces."""
    k = min(SAMPLES_PER_PATCH, len(Fp))
    idx = np.unique(np.linspace(0, len(Fp) - 1, k).round().astype(np.int64))
    idx = idx[area[idx] > 0]
    if len(idx) == 0:
        return 0.0
    a, b, c = V[Fp[idx, 0]], V[Fp[idx, 1]], V[Fp[idx, 2]]
    x = (a + b + c) / 3.0
    nrm = np.cross(b - a, c - a)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    eps = (0.01 * np.sqrt(area[idx]))[:, None]
    if len(Fp) > LARGE_PATCH:
        score = _boundary_score(V, Fp, area, x + eps * nrm, det, origin, open_face)
        if score is not None:
            return score
    Q = np.concatenate([x + eps * nrm, x - eps * nrm])
    method = "exact" if len(Fp) * len(Q) < 5_000_000 else "fast"
    w = winding_number(V, Fp, Q, method=method)
    return float((w[: len(idx)] + w[len(idx) :]).mean())


def _boundary_score(V, Fp, area, front, det=None, origin=None, open_face=None):
    """The score of a large open patch from its boundary alone, or None if it has none.

    Closed up by the cones over its boundary loops (:mod:`meshfix.winding.fill`), a nearly closed
    patch encloses a volume whose sign is its orientation: the score is then ±1. Otherwise (a sheet
    enclosing little volume, where |w| on it stays well below 1/2) the sum w(x + εn) + w(x − εn) =
    2·w(x + εn) + 1 is recovered from Ω mod 4π at x + εn alone (it lies in (−1, 1)), at O(|∂p|) per
    sample instead of a fast-winding-number tree over the whole patch (2–3 s at 1.1M faces)."""
    from meshfix.winding.fill import boundary
    from meshfix.winding.singular import singular_edges

    # edges used twice in a patch are used in opposite directions (it is consistently oriented),
    # so its singular edges are those of its faces off manifold edges, minus their manifold edges
    sub = Fp if open_face is None else Fp[open_face]
    E, m = singular_edges(sub)
    if open_face is not None and len(E):
        mark = np.zeros(len(V), bool)
        mark[sub.ravel()] = True
        near = Fp[mark[Fp].any(axis=1)]  # every face on an edge of ``sub``
        D = near[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        key = np.sort(np.minimum(D[:, 0], D[:, 1]) * np.int64(len(V)) + np.maximum(D[:, 0], D[:, 1]))
        kE = np.minimum(E[:, 0], E[:, 1]) * np.int64(len(V)) + np.maximum(E[:, 0], E[:, 1])
        lo, hi = np.searchsorted(key, kE, "left"), np.searchsorted(key, kE, "right")
        live = (hi - lo) != 2  # an edge of two faces of the patch cancels
        E, m = E[live], m[live]
    if len(E) == 0:
        return None
    b = boundary(V, E, m)
    if det is None or origin is None:
        origin = V[Fp[0, 0]]
        det = np.einsum("ij,ij->i", V[Fp[:, 0]] - origin, np.cross(V[Fp[:, 1]] - origin, V[Fp[:, 2]] - origin))
    o = origin
    cone = np.einsum("ij,ij->i", b.A - o, np.cross(b.B - o, b.Z - o)) * b.m
    vol = (det.sum() - cone.sum()) / 6.0
    ball = float(area.sum()) ** 1.5 / (6.0 * np.sqrt(np.pi))  # volume of a sphere of that area
    if abs(vol) >= CLOSED_VOLUME_FRACTION * ball:
        return 1.0 if vol > 0 else -1.0
    t = np.mod(b.solid_angle(front) / (2.0 * np.pi) + 1.0, 2.0)  # (k,) in [0, 2)
    return float(np.where(t < 1.0, t, t - 2.0).mean())
