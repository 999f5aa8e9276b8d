"""A thin sheet solidified directly: its two vertex-normal offsets joined by walls through its free edges.

The shell of thickness T around a manifold sheet patch S (V, F) is the closed mesh of

- the top copy, each vertex v moved to v + (T/2)·n_v (n_v its unit area-weighted vertex normal),
  with F's orientation;
- the bottom copy, v − (T/2)·n_v, reversed;
- a wall on each boundary edge (a, b): the quads a⁺ a b b⁺ and a a⁻ b⁻ b, each split into two
  triangles, so the sheet's free edge lies on the wall.

**Attached edges.** A boundary edge of the sheet that is an edge of the solid it is unioned with
(``attached``, :func:`attached_edges`) is not free: a flat wall through it only touches the solid
along that line, and the union keeps two shells touching there. At each vertex a of such an edge the
wall's middle vertex is a° = a + (T/2)·c_a instead of a, c_a the unit sum of the in-plane outward
co-normals (b − a) × n_f of its attached edges: the wall bulges T/2 past the edge, into the solid,
and the union overlaps it (one shell, a manifold join). Free edges keep the flat wall.

**Bound.** Each vertex of a shell face is p + (T/2)·u_p with p a corner of one face or edge of S
and |u_p| ≤ 1 (±n_p, 0, or a bulge's c_p); a point of the face is Σ λ_i (p_i + (T/2) u_i) = p + (T/2) u with
p = Σ λ_i p_i on that face or edge of S (convex) and |u| = |Σ λ_i u_i| ≤ Σ λ_i = 1. So every point of the shell's
surface is within T/2 of S, and every point p = Σ λ_i p_i of S is within T/2 of the shell (of the top
face's point Σ λ_i (p_i + (T/2) n_i)): Hausdorff both ways ≤ T/2, whatever the curvature. The offset
points are rounded to the lattice of :func:`meshfix.extract.shell_lattice.snap_step` (where the direct
shell meets the convex pieces of :mod:`meshfix.extract.thicken`, coplanar corners are then one point),
which moves them by at most √3/2 of a step: T/2 · (1 + 2·SNAP).

**What the bound does not give** is an embedded shell: where the sheet's curvature radius is below T/2
the offset folds, where two parts of the sheet come within T of each other their offsets cross, and a
non-manifold edge or vertex has no one side to offset to. So the faces of S are split:

- a face on a non-manifold edge or vertex of S, on an edge its neighbour runs the same way, or at a
  vertex whose normals cancel, is *fallback* (checked again on what is left, until it is manifold);
- the shell of the rest is built, with the good faces of S themselves, and tested with the exact
  crossing test (:func:`meshfix.extract.intersections.crossing_pairs`, filtered): at every sheet
  face whose top, bottom or wall faces cross another face (or that crosses one of them), whose
  offset triangle is flipped against it, or is of zero area, the offset of its vertices is halved
  (:data:`THIN`: the shell is thinner than T there, which the bound allows, since |Σ λ_i s_i c_i n_i|
  ≤ 1 for scales c_i ≤ 1), and built and tested again; a face whose vertices' offsets fall below
  :data:`MIN_SCALE` is fallback, and so, in the last round but one, is every face still crossing
  and the faces around it; in the last round, if anything still crosses, every face.

Measured: a fold tighter than T/2 (face_scan_open's nostrils and ears) is thinned (71 of its 25,905
vertices, to 1/4 at least); a non-manifold edge or vertex (bow-ties in MeshLab's scans), or two
sheets crossing (greek_helmet), are fallback.

What passes is a closed, consistently oriented mesh without crossings, so embedded, and the sheet,
which crosses none of its faces, inside it. The fallback faces get the convex pieces
(:func:`meshfix.extract.thicken.shell_points` with ``only``): their prisms, and the wedges and caps of
their edges and vertices, which close the gaps to the direct shell.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from meshfix.extract.shell_lattice import snap_points, snap_step

ROUNDS = 6
"""How many times the direct shell is built and tested: the last but one makes the faces still
crossing (and those around them) fallback, the last every face when any still crosses."""

THIN = 0.5
"""Where the direct shell crosses, its offset at the faces' vertices is multiplied by this ..."""

MIN_SCALE = 1 / 8
"""... down to this fraction of T/2; a face with a vertex below it is fallback."""

CANCEL = 1e-9
"""A vertex whose summed face normals are below this fraction of their summed lengths has no normal."""


@dataclass(frozen=True)
class OffsetShell:
    """Result of :func:`offset_shell`.

    Attributes
    ----------
    V : (p, 3) float64
    F : (q, 3) int64
        The direct shell of the faces that passed, closed (empty when none did).
    fallback : (m,) bool
        The sheet faces left to the convex pieces.
    report : dict
        ``faces``, ``direct_faces``, ``fallback_faces``, ``fallback_why`` (faces by first reason),
        ``rounds``, ``seconds``.
    """

    V: np.ndarray
    F: np.ndarray
    fallback: np.ndarray
    report: dict


def offset_shell(V, F, thickness: float, *, rounds: int = ROUNDS, attached=None) -> OffsetShell:
    """The direct shell of the sheet (V, F) where it is embedded, and the faces left to the pieces.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        The sheet, oriented (faces with a repeated vertex are fallback).
    thickness : float
        Absolute.
    rounds : int
    attached : (k, 2) int64, optional
        Boundary edges of the sheet (vertex pairs, either order) that are edges of the solid it is
        unioned with (:func:`attached_edges`): their walls bulge into it.

    Returns
    -------
    OffsetShell

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.wing(0.05, n=4)
    >>> s = offset_shell(V, F, 0.01)
    >>> int(s.fallback.sum()), len(s.F) == 2 * len(F) + 4 * 4 * 4
    (0, True)
    """
    from meshfix.extract.intersections import crossing_pairs

    t0 = time.perf_counter()
    V = np.ascontiguousarray(V, np.float64)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    m = len(F)
    attached = np.zeros((0, 2), np.int64) if attached is None else np.asarray(attached, np.int64).reshape(-1, 2)
    bad = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    why = {"repeated_vertex": int(bad.sum())}
    VS, FS = np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    scale = np.ones(len(V))  # (n,) each vertex's offset, over T/2
    last = None  # the last round's good faces and test vertices
    done = 0
    for done in range(1, rounds + 1):
        before = int(bad.sum())
        bad = _manifold(V, F, bad)
        why["non_manifold"] = why.get("non_manifold", 0) + int(bad.sum()) - before
        if bad.all():
            break
        good = np.flatnonzero(~bad)
        owner, VT, FT, GT = _build(V, F[good], thickness, scale, attached)
        flat = _zero_area(VT, FT)  # (q,) bool
        flip = _flipped(V, F[good], VT, FT[:2 * len(good)])  # (k,) bool: top or bottom against the face
        # the sheet's good faces go into the test with the shell: one crossing it is not inside it
        FX = np.concatenate([FT, GT])  # (q + k, 3)
        if last is not None and np.array_equal(last[0], good):
            P = crossings_near(VT, FX, np.flatnonzero((VT != last[1]).any(axis=1)))
        else:
            P = crossing_pairs(VT, FX)
        last = (good, VT)
        own = np.r_[owner, np.arange(len(good))]  # (q + k,) sheet face (into good) of each face tested
        hit = np.zeros(len(good), bool)
        hit[own[P.ravel()]] = True
        hit[owner[flat]] = True
        hit |= flip
        if not hit.any():
            VS, FS = _compact(VT, FT)
            break
        on = np.zeros(len(V), bool)
        on[F[good[hit]].ravel()] = True
        if done < rounds - 1:  # thinner there, down to MIN_SCALE, then pieces
            scale[on] *= THIN
            low = (scale[F] < MIN_SCALE).any(axis=1) & ~bad
            why["crossing"] = why.get("crossing", 0) + int(low.sum())
            bad |= low
        elif done == rounds - 1:
            why["crossing"] = why.get("crossing", 0) + int(hit.sum())
            bad[good[hit]] = True
            bad |= _ring(F, len(V), bad)
        else:
            bad[:] = True
    if bad.all():
        VS, FS = np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    thin = (scale < 1)[np.unique(F[~bad])] if (~bad).any() else np.zeros(0, bool)
    report = {"faces": m, "direct_faces": int(m - bad.sum()), "fallback_faces": int(bad.sum()),
              "fallback_why": {k: v for k, v in why.items() if v}, "rounds": done,
              "thinned_vertices": int(thin.sum()), "attached_edges": len(attached),
              "min_scale": float(scale[np.unique(F[~bad])].min()) if (~bad).any() else None,
              "seconds": time.perf_counter() - t0}
    return OffsetShell(V=VS, F=FS, fallback=bad, report=report)


def _manifold(V, F, bad) -> np.ndarray:
    """``bad`` grown until the other faces make an oriented manifold with boundary: every edge on at
    most two of them, run both ways when on two, and every vertex on one fan of them; a vertex whose
    normal cancels is taken out too (it has no side to offset to)."""
    bad = bad.copy()
    while not bad.all():
        good = np.flatnonzero(~bad)
        G = F[good]  # (k, 3)
        k = len(G)
        H = np.stack([G, np.roll(G, -1, axis=1)], axis=2).reshape(-1, 2)  # (3k, 2) half-edge u -> v
        edge, count = _edges(H)
        face = np.repeat(np.arange(k), 3)
        new = np.zeros(k, bool)
        new[face[count[edge] > 2]] = True
        two = np.flatnonzero(count[edge] == 2)
        order = two[np.argsort(edge[two], kind="stable")]
        h1, h2 = order[0::2], order[1::2]  # the two half-edges of each interior edge
        same = H[h1, 0] == H[h2, 0]
        new[face[h1[same]]] = True
        new[face[h2[same]]] = True
        h1, h2 = h1[~same], h2[~same]
        fans = vertex_fans(G, len(V), interior=(h1, h2))
        new |= (fans[G] > 1).any(axis=1)
        new |= _normals(V, G)[1][G].any(axis=1)
        if not new.any():
            return bad
        bad[good[new]] = True
    return bad


def vertex_fans(F, n: int, *, interior=None) -> np.ndarray:
    """(n,) int64: on how many fans of the faces F each vertex is, a fan being the faces around it
    joined through edges with exactly two faces that run both ways (1 on a manifold, 2 or more on a
    pinch such as a bow-tie; 0 off F).

    ``interior``, the two half-edges (3·face + slot) of each such edge, when the caller has them.

    Example
    -------
    >>> F = np.array([[0, 1, 2], [0, 3, 4]])  # two triangles on one vertex
    >>> vertex_fans(F, 5).tolist()
    [2, 1, 1, 1, 1]
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    F = np.asarray(F, np.int64).reshape(-1, 3)
    k = len(F)
    if k == 0:
        return np.zeros(n, np.int64)
    if interior is None:
        H = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)  # (3k, 2) half-edge u -> v
        edge, count = _edges(H)
        two = np.flatnonzero(count[edge] == 2)
        order = two[np.argsort(edge[two], kind="stable")]
        h1, h2 = order[0::2], order[1::2]
        other = H[h1, 0] != H[h2, 0]
        h1, h2 = h1[other], h2[other]
    else:
        h1, h2 = interior
    # corners (face, slot) = 3 * face + slot; the half-edge 3f + s runs from corner 3f + s to
    # 3f + (s + 1) % 3, and its twin the other way: two links per interior edge
    nxt = lambda h: 3 * (h // 3) + (h % 3 + 1) % 3  # noqa: E731
    a = np.r_[h1, nxt(h1)]
    b = np.r_[nxt(h2), h2]
    graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(3 * k, 3 * k))
    _, fan = connected_components(graph, directed=False)
    pairs = np.unique(F.reshape(-1) * np.int64(3 * k) + fan)  # (vertex, fan), once each
    return np.bincount(pairs // (3 * k), minlength=n)


def _edges(H) -> tuple[np.ndarray, np.ndarray]:
    """The undirected edge of each half-edge of H (h, 2), numbered, and each edge's count."""
    lo, hi = H.min(axis=1), H.max(axis=1)
    _, edge, count = np.unique(lo * (np.int64(hi.max(initial=0)) + 1) + hi, return_inverse=True, return_counts=True)
    return edge.reshape(-1), count


def _normals(V, G) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) unit area-weighted vertex normals of the faces G, and (n,) bool: the vertices of G
    whose normals cancel (:data:`CANCEL`)."""
    Nf = np.cross(V[G[:, 1]] - V[G[:, 0]], V[G[:, 2]] - V[G[:, 0]])  # (k, 3) twice the area
    N = np.zeros_like(V)
    L = np.zeros(len(V))
    length = np.linalg.norm(Nf, axis=1)
    for j in range(3):
        np.add.at(N, G[:, j], Nf)
        np.add.at(L, G[:, j], length)
    norm = np.linalg.norm(N, axis=1)
    cancel = (norm <= CANCEL * L) & (L > 0) | (np.bincount(G.ravel(), minlength=len(V)) > 0) & (norm == 0)
    return N / np.maximum(norm, 1e-300)[:, None], cancel


def _build(V, G, thickness: float, scale, attached):
    """The direct shell of the manifold faces G, and the test mesh (the shell with every sheet vertex).

    Returns
    -------
    owner : (q,) int64
        The face of G each shell face belongs to (top, bottom, then 4 per boundary edge).
    VT : (4u, 3) float64
        Top offsets, bottom offsets, the sheet's own vertices (u used vertices), then their bulges
        (those on attached edges; the others unused).
    FT : (q, 3) int64
        The shell on VT.
    GT : (k, 3) int64
        G itself on VT (its third block).
    """
    h = thickness / 2.0
    used = np.unique(G)
    u = len(used)
    local = np.full(len(V), -1, np.int64)
    local[used] = np.arange(u)
    L = local[G]  # (k, 3)
    N, _ = _normals(V, G)
    q = snap_step(thickness)
    P = V[used]
    D = (h * scale[used])[:, None] * N[used]  # (u, 3)
    H = np.stack([L, np.roll(L, -1, axis=1)], axis=2).reshape(-1, 2)  # (3k, 2) half-edges a -> b
    edge, count = _edges(H)
    border = np.flatnonzero(count[edge] == 1)
    a, b = H[border, 0], H[border, 1]
    C, on = _bulges(V, G, used, border, a, b, attached)  # (u, 3) unit or zero; (e,) bool: attached
    VT = np.concatenate([snap_points(P + D, q), snap_points(P - D, q), P,
                         snap_points(P + (h * scale[used])[:, None] * C, q)])
    ap, bp, am, bm = a, b, a + u, b + u
    a0 = np.where(on, a + 3 * u, a + 2 * u)  # an attached edge's wall through the bulges, a free one's
    b0 = np.where(on, b + 3 * u, b + 2 * u)  # through the sheet's own vertices
    walls = np.stack([np.c_[ap, a0, b0], np.c_[ap, b0, bp], np.c_[a0, am, bm], np.c_[a0, bm, b0]], axis=1)
    # where an attached edge meets a free one at v, the walls' ends v⁻ v° v⁺ and v⁺ v v⁻ leave a
    # hole: two triangles in the plane of v's normal and bulge close it (outside the sheet)
    free_out = a[~on]  # v the start of a free half-edge whose incoming one is attached ...
    free_in = b[~on]  # ... or the end of one whose outgoing one is attached
    out_v = free_out[(C[free_out] != 0).any(axis=1)]
    in_v = free_in[(C[free_in] != 0).any(axis=1)]
    gussets = np.concatenate([np.c_[out_v + 0, out_v + 3 * u, out_v + 2 * u], np.c_[out_v + 2 * u, out_v + 3 * u, out_v + u],
                              np.c_[in_v + 2 * u, in_v + u, in_v + 3 * u], np.c_[in_v + 2 * u, in_v + 3 * u, in_v + 0]])
    face_out = (border // 3)[~on][(C[free_out] != 0).any(axis=1)]
    face_in = (border // 3)[~on][(C[free_in] != 0).any(axis=1)]
    FT = np.concatenate([L, L[:, ::-1] + u, walls.reshape(-1, 3), gussets])
    owner = np.r_[np.arange(len(G)), np.arange(len(G)), np.repeat(border // 3, 4), face_out, face_out, face_in, face_in]
    return owner, VT, FT, L + 2 * u


def _bulges(V, G, used, border, a, b, attached):
    """(u, 3): at each used vertex on an attached boundary edge, the unit sum of those edges' in-plane
    outward co-normals (b − a) × n_f, zero elsewhere; and (e,) bool: which border half-edges a -> b
    (local vertices) are attached."""
    C = np.zeros((len(used), 3))
    if not len(attached) or not len(border):
        return C, np.zeros(len(border), bool)
    n = np.int64(len(V))
    lo, hi = attached.min(axis=1), attached.max(axis=1)
    ga, gb = used[a], used[b]
    on = np.isin(np.minimum(ga, gb) * n + np.maximum(ga, gb), lo * n + hi)
    if not on.any():
        return C, on
    f = G[border[on] // 3]  # (e, 3)
    nf = np.cross(V[f[:, 1]] - V[f[:, 0]], V[f[:, 2]] - V[f[:, 0]])
    co = np.cross(V[gb[on]] - V[ga[on]], nf)
    co /= np.maximum(np.linalg.norm(co, axis=1), 1e-300)[:, None]
    np.add.at(C, a[on], co)
    np.add.at(C, b[on], co)
    norm = np.linalg.norm(C, axis=1)
    C[norm > 0] /= norm[norm > 0, None]
    return C, on


def attached_edges(VS, FS, V, F) -> np.ndarray:
    """(k, 2) int64: the boundary edges of the sheet (VS, FS), as pairs of its vertices, whose two ends
    are, by coordinates, the two ends of an edge of a face of the solid (V, F).

    Example
    -------
    >>> VS = np.array([[0.0, 0, 0], [1, 0, 0], [0, 0, 1]]); FS = np.array([[0, 1, 2]])
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, -1, 0]]); F = np.array([[0, 2, 1]])
    >>> attached_edges(VS, FS, V, F).tolist()
    [[0, 1]]
    """
    FS = np.asarray(FS, np.int64).reshape(-1, 3)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    if not len(FS) or not len(F):
        return np.zeros((0, 2), np.int64)
    H = np.stack([FS, np.roll(FS, -1, axis=1)], axis=2).reshape(-1, 2)
    edge, count = _edges(H)
    E = H[count[edge] == 1]  # (e, 2) boundary half-edges
    # the solid's vertex (by exact coordinates) of each sheet vertex, or -1
    keys = {tuple(x): i for i, x in enumerate(np.asarray(V, np.float64).tolist())}
    mine = np.unique(E)
    to = np.full(len(VS), -1, np.int64)
    to[mine] = [keys.get(tuple(x), -1) for x in np.asarray(VS, np.float64)[mine].tolist()]
    A, B = to[E[:, 0]], to[E[:, 1]]
    ok = (A >= 0) & (B >= 0)
    if not ok.any():
        return np.zeros((0, 2), np.int64)
    n = np.int64(len(V))
    S = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    solid = np.unique(S[:, 0] * n + S[:, 1])
    hit = ok.copy()
    hit[ok] = np.isin(np.minimum(A[ok], B[ok]) * n + np.maximum(A[ok], B[ok]), solid)
    return E[hit]


def crossings_near(V, F, moved) -> np.ndarray:
    """The crossing pairs of (V, F) that involve a face with a vertex in ``moved``, when the others
    are known not to cross one another.

    Two faces that meet have overlapping bounding boxes, and two boxes that overlap have centres
    within the sum of their half-diagonals: the faces on a moved vertex are tested with those whose
    box's centre is that close to one of theirs (a superset of the faces that can meet them).
    """
    from scipy.spatial import cKDTree

    from meshfix.extract.intersections import crossing_pairs

    if not len(moved):
        return np.zeros((0, 2), np.int64)
    on = np.zeros(len(V), bool)
    on[moved] = True
    mine = np.flatnonzero(on[F[:, 0]] | on[F[:, 1]] | on[F[:, 2]])  # the faces on a moved vertex
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]  # (q, 3) each
    lo, hi = np.minimum(np.minimum(A, B), C), np.maximum(np.maximum(A, B), C)
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo, axis=1) / 2
    widest = float(radius[mine].max())
    gap, _ = cKDTree(centre[mine]).query(centre, distance_upper_bound=float(radius.max()) + widest)
    sub = np.union1d(mine, np.flatnonzero(gap <= radius + widest))
    pairs = crossing_pairs(V, F[sub])
    return sub[pairs] if len(pairs) else pairs


def _zero_area(V, F) -> np.ndarray:
    """(q,) bool: faces whose float cross product is zero."""
    N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return ~(np.abs(N) > 0).any(axis=1)


def _flipped(V, G, VT, FTB) -> np.ndarray:
    """(k,) bool: faces of G (of positive area) whose top or bottom offset (the first 2k rows of the
    test faces ``FTB``) faces against them."""
    k = len(G)
    n = np.cross(V[G[:, 1]] - V[G[:, 0]], V[G[:, 2]] - V[G[:, 0]])  # (k, 3)
    o = np.cross(VT[FTB[:, 1]] - VT[FTB[:, 0]], VT[FTB[:, 2]] - VT[FTB[:, 0]])  # (2k, 3)
    d = np.einsum("ij,ij->i", np.r_[n, -n], o)
    positive = (np.abs(n) > 0).any(axis=1)
    return positive & ((d[:k] <= 0) | (d[k:] <= 0))


def _ring(F, n: int, bad) -> np.ndarray:
    """(m,) bool: the faces sharing a vertex with a face of ``bad``."""
    on = np.zeros(n, bool)
    on[F[bad].ravel()] = True
    return on[F].any(axis=1)


def _compact(V, F):
    """(V, F) without unreferenced vertices."""
    used = np.bincount(F.ravel(), minlength=len(V)) > 0
    new = np.cumsum(used) - 1
    return np.ascontiguousarray(V[used]), new[F]
