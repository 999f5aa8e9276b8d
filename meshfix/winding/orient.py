"""Orientation pre-pass: consistent, outward faces before the winding number is evaluated.

The generalized winding number assumes consistently oriented faces; with one
patch flipped, marching cubes of w = 1/2 was measured 0.099 of the bbox
diagonal off (DESIGN.md §5). This pass

1. welds bit-identical vertex positions for the topology (a soup becomes a mesh),
2. drops faces with a repeated corner, keeps one copy of exactly duplicated
   faces and merges reversed twins (a double-sided sheet has w = 0 everywhere), or
   drops both copies where they are a partition inside a solid (w unchanged),
   and, when step 3 finds open patches, splits faces at T-junctions (vertices lying on
   another face's boundary edge, :mod:`meshfix.winding.tjunctions`) so that the edges
   pair up by index, and walks again,
3. orients each manifold patch consistently by a breadth-first walk across its
   edges,
4. orients each patch outward: closed patches by nesting (the outermost by the sign
   of their volume, a nested one flipped only together with the shell around it, so a
   cavity stays a cavity: :mod:`meshfix.winding.nesting`), open ones by the sign of
   their own winding number on their surface (the principal value is +1/2 on an
   outward closed surface, −1/2 on an inverted one).

Overlapping shells and inner parts oriented like their parent come out so that w > 1/2 is
their union; a shell nested against its parent's orientation stays a cavity.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from meshfix._validate import as_mesh
from meshfix.errors import MeshError
from meshfix.geometry import cross, cross_jit, face_normal, half_norm, half_norm_jit
from meshfix.jit import njit
from meshfix.progress import tick
from meshfix.topology import vertex_components
from meshfix.winding.gwn import winding_number
from meshfix.winding.singular import edge_components, singular_edges
from meshfix.winding.nesting import nested_flips
from meshfix.winding.tjunctions import split_t_junctions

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
        reversed twins merged (both copies dropped where they partition a solid) and faces with
        a repeated corner dropped.
    report : dict
        JSON-serializable counts: ``input_faces``, ``faces``, ``welded_vertices``,
        ``degenerate_dropped``, ``duplicates_removed``, ``merged_twins``, ``cancelled_twins`` (groups of
        reversed twins dropped as partitions), ``t_junctions_split``, ``patches``,
        ``closed_patches``, ``flipped_faces``, ``flipped_patches``, ``non_orientable_patches``,
        ``ambiguous_patches``, ``inverted``.
    source : (m',) int64
        The face of the input F that each face of ``F`` is (or, split at a T-junction, is part of):
        the first of merged duplicates and twins; ``F[i]`` is ``F_in[source[i]]`` on welded
        indices, reversed where the face was flipped.
    """

    F: np.ndarray
    report: dict
    source: np.ndarray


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

    # 2. drop repeated corners, merge duplicates and reversed twins
    small = len(F) <= NUMPY_MAX_ROWS  # numpy on small inputs: the same arrays, nothing to compile
    G, src = (_welded_faces_np if small else _welded_faces)(rep, F)  # src: input face of each kept face
    n_ok = len(G)
    # parity: G is a cyclic rotation of its sorted corners S
    S, parity = (_sorted_corners_np if small else _sorted_corners)(G)
    first = _first_equal_faces(S, len(V))  # each face's first face on the same corners
    # keep: the first of each, in face order
    keep, twins, dupes = (_merge_counts_np if small else _merge_counts)(first, parity)
    cancelled = 0
    if twins:  # reversed twins that partition a solid cancel, both copies (w unchanged)
        keep, cancelled = _without_partitions(G, keep, first, parity, len(V))
        twins -= cancelled
    if len(keep) < len(G):  # the gathers cost 0.2 s at 4.4M faces when nothing is merged
        G, src = G[keep], src[keep]

    # 3. consistent orientation per manifold patch
    flip, patch, n_patches, conflicts, closed, open_face = _orient_patches(G, len(V))
    junctions = 0
    if open_face.any():  # a vertex on a boundary edge of another face: split there, then walk again
        G, junctions, parent = split_t_junctions(V, G)
        src = src[parent]
        if junctions:
            flip, patch, n_patches, conflicts, closed, open_face = _orient_patches(G, len(V))
    G = _reversed_where(G, flip)

    # 4. outward per patch
    out_flip = np.zeros(n_patches, bool)
    centre = V.mean(0)
    area, det = (_area_and_det if len(G) >= COMPILED_MIN_FACES else _area_and_det_numpy)(V, G, centre)
    vol = np.bincount(patch, weights=det, minlength=n_patches) / 6.0
    shells = np.flatnonzero(closed)
    if len(shells):  # outermost shells outward, nested ones with their parent (cavities stay)
        rank = np.full(n_patches, -1, np.int64)
        rank[shells] = np.arange(len(shells))
        on = closed[patch]
        out_flip[shells] = nested_flips(V, G[on], rank[patch[on]], vol[shells])[0]
    ambiguous = 0
    open_ids = np.flatnonzero(~closed)
    if len(open_ids):
        size = np.bincount(patch, minlength=n_patches)[open_ids]
        open_ids = open_ids[np.argsort(-size, kind="stable")][:MAX_OPEN_PATCHES]
        if n_patches > 1:
            order = np.argsort(patch, kind="stable")
            starts = np.searchsorted(patch[order], np.arange(n_patches + 1))
        for p in open_ids:
            if n_patches == 1:  # its faces are all of them, in order: no gathers (0.3 s at 4.4M faces)
                score = _own_winding_score(V, G, area, det, centre, open_face)
            else:
                faces = order[starts[p] : starts[p + 1]]
                score = _own_winding_score(V, G[faces], area[faces], det[faces], centre, open_face[faces])
            if score < -OPEN_SCORE / 2:
                out_flip[p] = True
            elif score <= OPEN_SCORE / 2:
                ambiguous += 1
    final_flip = flip
    if out_flip.any():
        final_flip = flip ^ out_flip[patch]
        G = _reversed_where(G, out_flip[patch])
    flipped_area = float(area[final_flip].sum())
    report = {
        "input_faces": int(m_in),
        "faces": len(G),
        "welded_vertices": welded,
        "degenerate_dropped": int(m_in - n_ok),
        "duplicates_removed": int(dupes),
        "merged_twins": int(twins),
        "cancelled_twins": int(cancelled),
        "t_junctions_split": int(junctions),
        "patches": int(n_patches),
        "closed_patches": int(closed.sum()),
        "flipped_faces": int(final_flip.sum()),
        "flipped_patches": int(out_flip.sum()),
        "non_orientable_patches": int(conflicts),
        "ambiguous_patches": int(ambiguous),
        "inverted": bool(flipped_area > 0.5 * area.sum()),
    }
    return Orientation(F=np.ascontiguousarray(G, dtype=np.int64), report=report,
                       source=np.ascontiguousarray(src, dtype=np.int64))


def _without_partitions(G, keep, first, even, n):
    """``keep`` without the reversed twins that partition a solid, and how many groups those are.

    A group of faces on the same corners with as many copies in each orientation adds nothing to
    w, so dropping all of its copies keeps w as it is, where keeping one (a double-sided sheet
    reduced to one side) adds a jump of 1 across it. A connected region of such groups is a
    partition (the wall between two closed cells given by each cell: rooms of a building, two
    tetrahedra glued at a face) when every edge on its rim is also used by an even, nonzero number
    of other faces: without it those edges pair up, with one copy they would not. Otherwise (a
    free rim: a sheet; or one other face: a copy stuck on a surface) one copy is kept, as before.
    """
    import scipy.sparse
    import scipy.sparse.csgraph

    m = len(G)
    n_all = np.bincount(first, minlength=m)
    n_even = np.bincount(first[even], minlength=m)
    cand = (2 * n_even[keep] == n_all[keep]) & (n_all[keep] > 1)  # over keep: net multiplicity zero
    if not cand.any():
        return keep, 0
    K = G[keep]
    E = np.sort(K[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)  # (3k, 2) edges of the kept faces
    key = E[:, 0] * n + E[:, 1]
    u, inv = np.unique(key, return_inverse=True)
    inv = inv.reshape(-1)
    on_twin = np.repeat(cand, 3)
    t_use = np.bincount(inv[on_twin], minlength=len(u))
    o_use = np.bincount(inv[~on_twin], minlength=len(u))
    # the twin faces, joined across the edges they share
    tf = np.flatnonzero(cand)
    te = inv.reshape(-1, 3)[tf]  # (t, 3) edge ids
    rows = np.repeat(np.arange(len(tf)), 3)
    A = scipy.sparse.coo_matrix((np.ones(len(rows)), (rows, te.ravel())), shape=(len(tf), len(u))).tocsr()
    count, label = scipy.sparse.csgraph.connected_components(A @ A.T, directed=False)
    rim = (t_use[te] == 1)  # (t, 3) an edge of one twin face only: on its region's rim
    good = (o_use[te] > 0) & (o_use[te] % 2 == 0)
    has_rim = np.bincount(label, weights=rim.any(axis=1), minlength=count) > 0
    bad_rim = np.bincount(label, weights=(rim & ~good).any(axis=1), minlength=count) > 0
    drop = np.zeros(len(keep), bool)
    drop[tf] = (has_rim & ~bad_rim)[label]
    return keep[~drop], int(drop.sum())


def _reversed_where(G, flip):
    """``np.where(flip[:, None], G[:, ::-1], G)``, and G itself when nothing flips (0.4 s at 4.4M faces)."""
    if not flip.any():
        return G
    return np.where(flip[:, None], G[:, ::-1], G)


def _first_of_equal_rows(K):
    """(k,) int64 index of the first row equal to each row of K (k, 3), and the number of distinct rows.

    K is compared bit for bit (pass ``(V + 0.0).view(np.uint64)`` or int64 rows viewed as uint64).
    One pass over a hash table (:func:`_first_equal_kernel`): two lexsorts of the three columns
    cost 2.5 s on the 4.4M-face bunny, ``np.unique(axis=0)`` 3× more."""
    if len(K) == 0:
        return np.zeros(0, np.int64), 0
    K = np.ascontiguousarray(K).view(np.uint64).reshape(len(K), -1)
    if len(K) <= NUMPY_MAX_ROWS:  # one numpy sort: as fast here, and nothing to compile on a first run
        # a stable lexsort puts each value's first row first in its run (np.unique(axis=0), the
        # same answer, sorts a structured view: 3x slower)
        order = np.lexsort(K.T[::-1])  # (k,)
        Ks = K[order]
        new = np.r_[True, (Ks[1:] != Ks[:-1]).any(axis=1)]
        firsts = order[new]
        rep = np.empty(len(K), np.int64)
        rep[order] = firsts[np.cumsum(new) - 1]
        return rep, len(firsts)
    rep, n = _first_equal_kernel(K)
    return rep, int(n)


NUMPY_MAX_ROWS = 10_000
"""Rows up to which :func:`_first_of_equal_rows` and :func:`_first_equal_faces` use numpy's sort (the
first row of each distinct value, the same answer) instead of their kernels, whose first compile costs
about 1.3 s of a first exact repair (issue 19)."""


BUCKET_MAX = 64
"""Faces sharing a smallest corner are compared pairwise up to this many; a vertex that is the smallest
corner of more faces (a fan's apex) sends the whole face list to the hash table instead."""


def _first_equal_faces(S, n):
    """(m,) int64 index of the first face on the same corners as each face of S (m, 3), sorted rows.

    The faces are bucketed by their smallest corner (a counting sort over the n vertices), in face
    order, and compared pairwise within each bucket: half the time of the hash table of
    :func:`_first_of_equal_rows` on the 4.4M-face bunny, whose answer it equals."""
    if len(S) <= NUMPY_MAX_ROWS:
        return _first_of_equal_rows(S)[0]
    first = _first_equal_kernel_buckets(np.ascontiguousarray(S, dtype=np.int64), int(n), BUCKET_MAX)
    if len(first) != len(S):
        first, _ = _first_of_equal_rows(S)
    return first


@njit(cache=True)
def _first_equal_kernel_buckets(S, n, big):  # pragma: no cover - compiled
    """Empty when a bucket holds more than ``big`` faces."""
    m = S.shape[0]
    start = np.zeros(n + 1, np.int64)
    for f in range(m):
        start[S[f, 0] + 1] += 1
    for v in range(n):
        if start[v + 1] > big:
            return np.empty(0, np.int64)
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    order = np.empty(m, np.int64)
    for f in range(m):
        order[fill[S[f, 0]]] = f
        fill[S[f, 0]] += 1
    first = np.empty(m, np.int64)
    for v in range(n):
        s0, s1 = start[v], start[v + 1]
        for i in range(s0, s1):
            f = order[i]
            first[f] = f
            b, c = S[f, 1], S[f, 2]
            for q in range(s0, i):  # the bucket is in face order: the first match is the first face
                g = order[q]
                if S[g, 1] == b and S[g, 2] == c:
                    first[f] = g
                    break
    return first


_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31 = np.uint64(30), np.uint64(27), np.uint64(31)


@njit(cache=True)
def _mix(x):  # pragma: no cover - compiled
    """splitmix64's finalizer: every input bit reaches the high and the low bits."""
    x = (x ^ (x >> _S30)) * _M1
    x = (x ^ (x >> _S27)) * _M2
    return x ^ (x >> _S31)


@njit(cache=True)
def _first_equal_kernel(K):  # pragma: no cover - compiled
    """Linear-probing hash table of row indices; rows are met in order, so a row's first equal
    row is the one already in the table."""
    k, d = K.shape
    size = 1
    while size < 2 * k:
        size *= 2
    mask = np.uint64(size - 1)
    table = -np.ones(size, np.int64)
    rep = np.empty(k, np.int64)
    n = 0
    for i in range(k):
        h = np.uint64(0)
        for c in range(d):
            h = _mix(h ^ K[i, c])
        slot = h & mask
        while True:
            j = table[slot]
            if j < 0:
                table[slot] = i
                rep[i] = i
                n += 1
                break
            same = True
            for c in range(d):
                if K[j, c] != K[i, c]:
                    same = False
                    break
            if same:
                rep[i] = j
                break
            slot = (slot + np.uint64(1)) & mask
    return rep, n


def _welded_faces_np(rep, F):
    """:func:`_welded_faces` in numpy (small inputs)."""
    G = rep[F]
    ok = (G[:, 0] != G[:, 1]) & (G[:, 1] != G[:, 2]) & (G[:, 2] != G[:, 0])
    return np.ascontiguousarray(G[ok], np.int64), np.flatnonzero(ok).astype(np.int64)


def _merge_counts_np(first, even):
    """:func:`_merge_counts` in numpy (small inputs)."""
    m = len(first)
    n_all = np.bincount(first, minlength=m)
    n_even = np.bincount(first[even], minlength=m)
    keep = np.flatnonzero(first == np.arange(m)).astype(np.int64)
    extra = int((n_all[keep] - 1).sum())
    twins = int(((n_even[keep] > 0) & (n_even[keep] < n_all[keep])).sum())
    return keep, twins, extra - twins


def _sorted_corners_np(G):
    """:func:`_sorted_corners` in numpy (small inputs)."""
    a, b, c = G[:, 0], G[:, 1], G[:, 2]
    first_a = (a <= b) & (a <= c)
    first_b = ~first_a & (b <= c)
    x = np.where(first_a, a, np.where(first_b, b, c))
    y = np.where(first_a, b, np.where(first_b, c, a))
    z = np.where(first_a, c, np.where(first_b, a, b))
    even = y <= z
    S = np.stack([x, np.minimum(y, z), np.maximum(y, z)], 1).astype(np.int64)
    return S, even


@njit(cache=True)
def _welded_faces(rep, F):  # pragma: no cover - compiled
    """``rep[F]`` without the faces that have a repeated corner, and the input index of each."""
    m = F.shape[0]
    G = np.empty((m, 3), np.int64)
    src = np.empty(m, np.int64)
    k = 0
    for f in range(m):
        a, b, c = rep[F[f, 0]], rep[F[f, 1]], rep[F[f, 2]]
        if a != b and b != c and c != a:
            G[k, 0], G[k, 1], G[k, 2] = a, b, c
            src[k] = f
            k += 1
    return G[:k].copy(), src[:k].copy()


@njit(cache=True)
def _merge_counts(first, even):  # pragma: no cover - compiled
    """The faces to keep (the first of each group on the same corners, in face order), the
    groups holding both orientations (reversed twins, merged) and the other extra copies
    (duplicates) from each face's group ``first`` and orientation ``even``."""
    m = first.shape[0]
    n_all = np.zeros(m, np.int64)
    n_even = np.zeros(m, np.int64)
    for f in range(m):
        n_all[first[f]] += 1
        if even[f]:
            n_even[first[f]] += 1
    keep = np.empty(m, np.int64)
    k = twins = extra = 0
    for f in range(m):
        if first[f] == f:
            keep[k] = f
            k += 1
            extra += n_all[f] - 1
            if 0 < n_even[f] < n_all[f]:
                twins += 1
    return keep[:k], twins, extra - twins


@njit(cache=True)
def _sorted_corners(G):  # pragma: no cover - compiled
    """(m, 3) corners of each face in increasing order, and (m,) whether the face is a cyclic
    rotation of them. The corners must be distinct."""
    m = G.shape[0]
    S = np.empty((m, 3), np.int64)
    even = np.empty(m, np.bool_)
    for f in range(m):
        a, b, c = G[f, 0], G[f, 1], G[f, 2]
        # the smallest corner first keeps the cyclic order; then the parity is b < c
        if a <= b and a <= c:
            x, y, z = a, b, c
        elif b <= c:
            x, y, z = b, c, a
        else:
            x, y, z = c, a, b
        even[f] = y <= z
        if y <= z:
            S[f, 0], S[f, 1], S[f, 2] = x, y, z
        else:
            S[f, 0], S[f, 1], S[f, 2] = x, z, y
    return S, even


@njit(cache=True)
def _area_and_det(V, G, o):  # pragma: no cover - compiled
    """(m,) face areas and (m,) 6× the signed volumes of the tetrahedra (o, a, b, c).

    The same operations in the same order as ``0.5 * norm(cross(b - a, c - a))`` and
    ``einsum("ij,ij->i", a - o, cross(b - o, c - o))`` (no fused multiply-adds; einsum's SIMD loop
    adds the middle product last): the numpy values bit for bit where measured, without numpy's
    (m, 3) temporaries (3 s on the 4.4M-face bunny)."""
    m = G.shape[0]
    area = np.empty(m)
    det = np.empty(m)
    for f in range(m):
        i, j, k = G[f, 0], G[f, 1], G[f, 2]
        n0, n1, n2 = face_normal(V, i, j, k)
        area[f] = half_norm_jit(n0, n1, n2)
        c0, c1, c2 = cross_jit(V[j, 0] - o[0], V[j, 1] - o[1], V[j, 2] - o[2],
                               V[k, 0] - o[0], V[k, 1] - o[1], V[k, 2] - o[2])
        det[f] = _einsum_dot_jit(V[i, 0] - o[0], V[i, 1] - o[1], V[i, 2] - o[2], c0, c1, c2)
    return area, det


def _orient_patches(G, n, *, compiled: bool | None = None):
    """Breadth-first orientation across manifold edges (edges with exactly two faces).

    Returns per-face flip flags, patch labels, the patch count, how many patches
    are non-orientable, which patches are closed, and which faces have an edge that is not a
    manifold edge.

    Pairing, adjacency and the walk are one compiled pass (:func:`_pair_and_walk`), linear in
    the faces; below :data:`COMPILED_MIN_FACES` faces, numpy pairs and Python walks
    (:func:`_pair_and_walk_small`, the same result), so a small input compiles nothing. The walk visits patches in face order and each face's neighbours in increasing
    face order, as the sparse-matrix walk it replaced did, so the flips and patch labels are
    the same (7.5 s of numpy on the 4.4M-face bunny before).
    """
    m = len(G)
    G = np.ascontiguousarray(G, dtype=np.int64)
    # int32 half-edge and neighbour tables where they fit: a quarter less time at 4.4M faces
    small = 3 * m < 2**31 - 1 and n < 2**31 - 1
    if compiled is None:
        compiled = m >= COMPILED_MIN_FACES
    if compiled:
        flip, patch, conflict, open_face = _pair_and_walk(G, n, np.zeros(0, np.int32 if small else np.int64))
    else:
        flip, patch, conflict, open_face = _pair_and_walk_small(G, n)
    n_patches = int(patch.max()) + 1 if m else 0
    closed = np.bincount(patch, weights=open_face, minlength=n_patches) == 0
    return flip.astype(bool), patch, n_patches, int(conflict.sum()), closed, open_face


COMPILED_MIN_FACES = 10_000
"""From this many faces up the orientation walk and the face measures run compiled (a one-time
compile of about 3 s); below it numpy and a Python walk give the same figures in at most ~0.05 s."""


def _area_and_det_numpy(V, G, o):
    """:func:`_area_and_det` in numpy: the same operations in the same order (no compile)."""
    a, b, c = V[G[:, 0]], V[G[:, 1]], V[G[:, 2]]
    area = half_norm(*cross(*(b - a).T, *(c - a).T))
    return area, _einsum_dot(*(a - o).T, *cross(*(b - o).T, *(c - o).T))


def _einsum_dot(a0, a1, a2, c0, c1, c2):
    """a · c in the order ``np.einsum("ij,ij->i", a, c)`` sums in (its SIMD loop adds the middle
    product last; measured), elementwise: the compiled loop's and numpy's volumes bit for bit."""
    return (a0 * c0 + a2 * c2) + a1 * c1


_einsum_dot_jit = njit(cache=True, inline="always")(_einsum_dot)


def _pair_and_walk_small(G, n):
    """:func:`_pair_and_walk` for small inputs: the half-edges paired by a sort of their edge keys
    (numpy), then the same breadth-first walk in Python (seeds in face order, neighbours in
    increasing face order), so the flips, patches and conflicts are the kernel's."""
    m = len(G)
    D = G[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # (3m, 2) half-edge 3f + c
    key = D.min(axis=1) * max(n, 1) + D.max(axis=1)
    order = np.argsort(key, kind="stable")
    k = key[order]
    start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    count = np.diff(np.r_[start, len(k)])
    a, b = order[start[count == 2]], order[start[count == 2] + 1]  # the two halves of each manifold edge
    fwd = D[:, 0] < D[:, 1]
    r = (fwd[a] == fwd[b]).astype(np.int8)  # 1: the neighbour must be flipped relative to us
    nbr = np.full(3 * m, -1, np.int64)
    rel = np.zeros(3 * m, np.int8)
    nbr[a], rel[a] = b // 3, r
    nbr[b], rel[b] = a // 3, r
    nbr, rel = nbr.reshape(m, 3), rel.reshape(m, 3)
    open_face = (nbr < 0).any(axis=1)
    if not r.any():
        # every manifold edge already consistent (a clean input): nothing flips and no patch conflicts,
        # and the walk's patches are the components of the manifold-edge adjacency, numbered by their
        # first face as its seeds are (a Python walk over every face costs 0.05-0.1 s at 5-10k faces)
        root = vertex_components(np.stack([a // 3, b // 3], axis=1), m)  # (m,) smallest face of its patch
        seeds = np.flatnonzero(root == np.arange(m))
        patch = np.searchsorted(seeds, root)
        return np.zeros(m, np.int8), patch.astype(np.int64), np.zeros(len(seeds), np.int8), open_face
    # each face's neighbours in increasing face order (missing ones, -1, first: skipped)
    by = np.argsort(nbr, axis=1, kind="stable")
    nbrs = np.take_along_axis(nbr, by, axis=1).tolist()
    rels = np.take_along_axis(rel, by, axis=1).tolist()
    flip = [0] * m
    patch = [-1] * m
    conflict = []
    for s in range(m):
        if patch[s] >= 0:
            continue
        p = len(conflict)
        conflict.append(0)
        patch[s] = p
        queue = [s]
        for f in queue:  # grows while it is walked: breadth first
            for g, r_ in zip(nbrs[f], rels[f]):
                if g < 0:
                    continue
                want = flip[f] ^ r_
                if patch[g] < 0:
                    patch[g] = p
                    flip[g] = want
                    queue.append(g)
                elif flip[g] != want:
                    conflict[p] = 1
    return (np.array(flip, np.int8), np.array(patch, np.int64), np.array(conflict, np.int8),
            open_face)


@njit(cache=True)
def _pair_and_walk(G, n, index):  # pragma: no cover - compiled
    """Pair the half-edges of manifold edges (edges of exactly two half-edges), then walk each
    patch breadth-first, seeds in face order, neighbours in increasing face order.

    The half-edges are bucketed by their smaller corner (a counting sort over the n vertices)
    and matched by their larger one within each bucket: linear in the faces, where one sort of
    the 3m edge keys cost 1.5 s at 4.4M faces. Two distinct faces share at most one edge here
    (faces on the same three corners were merged before), so each face has at most three
    neighbours, one per edge. The tables of half-edges, neighbours and the queue take the integer
    type of ``index`` (an empty array)."""
    m = G.shape[0]
    start = np.zeros(n + 1, np.int64)
    for f in range(m):
        for c in range(3):
            start[min(G[f, c], G[f, (c + 1) % 3]) + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    half = np.empty(3 * m, index.dtype)  # half-edge ids 3f + c, by smaller corner
    other = np.empty(3 * m, index.dtype)  # their larger corner
    for f in range(m):
        for c in range(3):
            a, b = G[f, c], G[f, (c + 1) % 3]
            lo = min(a, b)
            half[fill[lo]] = 3 * f + c
            other[fill[lo]] = max(a, b)
            fill[lo] += 1
    nbr = np.full((m, 3), -1, index.dtype)
    rel = np.zeros((m, 3), np.int8)
    for v in range(n):
        s0, s1 = start[v], start[v + 1]
        if s1 - s0 < 2:
            continue
        # sort the bucket by larger corner: a Shell sort (gaps 3k + 1), an insertion sort on a
        # vertex's few edges; np.argsort here would cost seconds of first-run compile
        gap = 1
        while gap < (s1 - s0) // 3:
            gap = 3 * gap + 1
        while gap > 0:
            for i in range(s0 + gap, s1):
                h, o = half[i], other[i]
                q = i
                while q >= s0 + gap and other[q - gap] > o:
                    half[q], other[q] = half[q - gap], other[q - gap]
                    q -= gap
                half[q], other[q] = h, o
            gap //= 3
        i = s0
        while i < s1:
            j = i + 1
            while j < s1 and other[j] == other[i]:
                j += 1
            if j - i == 2:
                a, b = half[i], half[i + 1]
                fa, ca, fb, cb = a // 3, a % 3, b // 3, b % 3
                fwd_a = G[fa, ca] < G[fa, (ca + 1) % 3]
                fwd_b = G[fb, cb] < G[fb, (cb + 1) % 3]
                r = 1 if fwd_a == fwd_b else 0  # 1: the neighbour must be flipped relative to us
                nbr[fa, ca], rel[fa, ca] = fb, r
                nbr[fb, cb], rel[fb, cb] = fa, r
            i = j
    open_face = np.zeros(m, np.bool_)
    for f in range(m):
        open_face[f] = nbr[f, 0] < 0 or nbr[f, 1] < 0 or nbr[f, 2] < 0
    flip = np.zeros(m, np.int8)
    patch = -np.ones(m, np.int64)
    queue = np.empty(m, index.dtype)
    conflict = np.zeros(m, np.int8)
    gs = np.empty(3, np.int64)
    rs = np.empty(3, np.int8)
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
            c = 0
            for e in range(3):  # the neighbours, in increasing face order (insertion sort of ≤ 3)
                g = nbr[f, e]
                if g < 0:
                    continue
                q = c
                while q > 0 and gs[q - 1] > g:
                    gs[q], rs[q] = gs[q - 1], rs[q - 1]
                    q -= 1
                gs[q], rs[q] = g, rel[f, e]
                c += 1
            for q in range(c):
                g = gs[q]
                want = flip[f] ^ rs[q]
                if patch[g] < 0:
                    patch[g] = p
                    flip[g] = want
                    queue[tail] = g
                    tail += 1
                elif flip[g] != want:
                    conflict[p] = 1
        p += 1
    return flip, patch, conflict[:p], open_face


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

    Closed up by the cones over its boundary loops (:mod:`meshfix.winding.angle_valued`), a nearly closed
    patch encloses a volume whose sign is its orientation: the score is then ±1. Otherwise (a sheet
    enclosing little volume, where |w| on it stays well below 1/2) the sum w(x + εn) + w(x − εn) =
    2·w(x + εn) + 1 is recovered from Ω mod 4π at x + εn alone (it lies in (−1, 1)), at O(|∂p|) per
    sample instead of a fast-winding-number tree over the whole patch (2–3 s at 1.1M faces)."""
    from meshfix.winding.angle_valued import boundary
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


def orient_input(V, F, *, progress=None):
    """The first step of every repair method: orient (V, F) and describe the input.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    o : Orientation
        ``o.F`` is the oriented faces.
    report_input : dict
        ``faces``, ``vertices``, ``boundary_edges``, ``holes`` (boundary loops after orienting).
    seconds : float
        Time spent orienting.
    """
    t = time.perf_counter()
    tick(progress, "orient", 0)
    o = orient(V, F)
    tick(progress, "orient", 1)
    seconds = time.perf_counter() - t
    if len(o.F) == 0:
        raise MeshError(f"nothing to repair: all {len(F)} faces are degenerate (a repeated corner)")
    E, _ = singular_edges(o.F)
    n_loops, _ = edge_components(E)
    report_input = {"faces": len(F), "vertices": len(V), "boundary_edges": len(E), "holes": int(n_loops)}
    return o, report_input, seconds
