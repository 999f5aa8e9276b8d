"""Clusters of singular edges with certified far-field bounds, so fill certificates cost by the
boundary near a ball, not by all of ∂M.

Every component of the singular-edge graph has its own cone C_i (apex at its
vertex centroid, :func:`meshfix.winding.fill.boundary`), and Ω_C = Σ_i Ω_{C_i}
(mod 4π). Components whose bounding spheres touch are merged into one
*cluster* (cracks and reversed seams that cancel in the slope bound,
:mod:`meshfix.winding.cracks`, then stay in one cluster). A cluster j has a
bounding sphere (c_j, r_j) holding its cones and an unsigned cone area
A_j = Σ_e |m_e|·area(a_e, b_e, z_e). For a ball B(x, r) with
G_j = |x − c_j| − r_j − r > 0, for every y in the ball (DESIGN.md §3)

    |Ω_{C_j}(y)| ≤ A_j / G_j²,

the area bound of DESIGN.md §3. It decays too slowly to leave many clusters out,
so the far field is the cluster's **dipole**, as in Barill et al. 2018's fast
winding numbers, but with a certified remainder. With the vector area
a_j = ½ Σ_e m_e (a_e − z_e) × (b_e − z_e) (it depends on the loops only), the
kernel k(p) = (p − y)/|p − y|³ and |Dk(p)| ≤ 2/|p − y|³,

    Ω_{C_j}(x) = a_j·(c_j − x)/|c_j − x|³ + R_j,   |R_j| ≤ 2·A_j·r_j / G_j³,
    |∇Ω_{C_j}(y)| ≤ 2·A_j / (G_j − r)³  on B(x, r),

with G_j = |x − c_j| − r_j (the second is the loop bound of
:mod:`meshfix.winding.cracks`). A cluster, or a whole subtree of the
bounding-sphere tree over the clusters (median splits of their centres, sums
of areas and vector areas, spheres holding the children's), is *far* from a
ball when its remainder bound is at most ``FAR_REMAINDER`` and the ball stays
outside its sphere; then it costs O(1). The near clusters are evaluated
exactly: Ω mod 4π by the phase product, the distance to their edges, and per
cluster the smaller of the slope bound over its crack-cancelled chain and the
loop bound 2·A_j/(G_j − r)³ above (next to a small loop at distance d ~ its
radius ρ the per-edge sum ~2πρ/d² is loose by d/ρ against the loop's ~2πρ²/d³). So a ball costs
O(log L + its near edges) for L clusters and the certificates of
:mod:`meshfix.extract.active` use Ω(x) known to ±ε = Σ_far |R_j|, a distance
bound min(near distance, far G_j) and a slope bound near + far.

Nothing here changes a value that places a vertex: the extraction still uses
the exact Ω of :meth:`meshfix.winding.Boundary.solid_angle` there.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

from meshfix.winding.cracks import slope_chain
from meshfix.winding.fill import _FACTOR_MIN, PRODUCT_BLOCK

FOUR_PI = 4.0 * np.pi

FAR_REMAINDER = 0.01
"""A cluster (or subtree) is far when its dipole remainder bound 2·A·r/G³ is at most this."""

LEAF_CLUSTERS = 4
"""Clusters per leaf of the tree."""

TOUCH_SLACK = 1e-9
"""Components whose spheres are closer than this fraction of the boundary's diagonal are merged."""


@dataclass(frozen=True)
class EdgeClusters:
    """Singular edges grouped into spatial clusters, each with its own cones, and a tree over them.

    Attributes
    ----------
    S : (11, k) float64
        :attr:`Boundary._soa` rows of the edges, sorted by cluster.
    m : (k,) float64
        Their multiplicities.
    ptr : (c + 1,) int64
        Cluster j holds sorted edges ``ptr[j]:ptr[j + 1]``.
    centers, radii, areas : (c, 3), (c,), (c,) float64
        Bounding sphere of each cluster's cones and its unsigned cone area.
    vecs : (c, 3) float64
        Vector area of each cluster's cones.
    seg_ptr, segments, sl_ptr, slivers : int64 and float64 arrays
        Each cluster's slope chain (:class:`meshfix.winding.cracks.SlopeChain`), concatenated.
    node_lo, node_hi : (t,) int64
        Tree node n covers clusters ``node_lo[n]:node_hi[n]`` (clusters are in tree order).
    node_child : (t, 2) int64
        Children of a node, −1 for a leaf.
    node_center, node_radius, node_area, node_vec : (t, 3), (t,), (t,), (t, 3) float64
        A sphere holding every cone of the node, their total unsigned area and vector area.
    """

    S: np.ndarray
    m: np.ndarray
    ptr: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    areas: np.ndarray
    vecs: np.ndarray
    seg_ptr: np.ndarray
    segments: np.ndarray
    sl_ptr: np.ndarray
    slivers: np.ndarray
    node_lo: np.ndarray
    node_hi: np.ndarray
    node_child: np.ndarray
    node_center: np.ndarray
    node_radius: np.ndarray
    node_area: np.ndarray
    node_vec: np.ndarray

    @property
    def n_clusters(self) -> int:
        return len(self.radii)

    @cached_property
    def _packed(self) -> np.ndarray:
        """(c, 8) rows centre, radius, area, vector area: the kernel's layout."""
        return np.ascontiguousarray(np.column_stack([self.centers, self.radii, self.areas, self.vecs]))

    @cached_property
    def _node_packed(self) -> np.ndarray:
        return np.ascontiguousarray(np.column_stack([self.node_center, self.node_radius, self.node_area,
                                                     self.node_vec]))


@dataclass(frozen=True)
class NearFarBounds:
    """What :func:`near_far_bounds` knows about balls B(Q, r).

    Attributes
    ----------
    omega : (k,) float64
        Ω mod 4π at the centres, in [0, 4π): exact over the near clusters plus the far dipoles.
    eps : (k,) float64
        Bound on the error of ``omega`` (the far remainders; 0 when every cluster is near).
    distance : (k,) float64
        A lower bound on the distance from the centre to ∂M: exact to the near edges, G to far ones.
    slope : (k,) float64
        Bound on |∇Ω| over the ball (inf where the ball reaches a near edge).
    area_bound : (k,) float64
        Σ over all clusters of A_j/G_j² (inf where a ball touches a cluster's sphere): |Ω_C| on
        the ball is below it.
    near_edges : (k,) int64
        Edges evaluated for each ball.
    """

    omega: np.ndarray
    eps: np.ndarray
    distance: np.ndarray
    slope: np.ndarray
    area_bound: np.ndarray
    near_edges: np.ndarray


def edge_clusters(bnd) -> EdgeClusters:
    """Group the singular edges of a :class:`meshfix.winding.Boundary` into clusters with a tree.

    Parameters
    ----------
    bnd : Boundary
        With at least one edge.

    Returns
    -------
    EdgeClusters

    Example
    -------
    >>> from meshfix import synthetic
    >>> from meshfix.winding import boundary, singular_edges
    >>> V, F = synthetic.with_holes(*synthetic.icosphere(3), n_holes=3, radius=0.2)
    >>> edge_clusters(boundary(V, *singular_edges(F))).n_clusters
    3
    """
    A, B, Z, m = bnd.A, bnd.B, bnd.Z, np.asarray(bnd.m, np.float64)
    comp = bnd.component
    nc = bnd.n_loops
    P = np.concatenate([A, B])
    diag = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    # merge components whose spheres touch
    c, r = bnd.centers, bnd.radii
    gap = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=2) - r[:, None] - r[None, :] if nc <= 4096 else None
    if gap is not None:
        i, j = np.nonzero(np.triu(gap <= TOUCH_SLACK * diag, 1))
    else:  # many loops: candidate pairs from a k-d tree of the centres first
        from scipy.spatial import cKDTree

        pairs = cKDTree(c).query_pairs(2.0 * float(r.max()) + TOUCH_SLACK * diag, output_type="ndarray")
        d = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1) - r[pairs[:, 0]] - r[pairs[:, 1]]
        i, j = pairs[d <= TOUCH_SLACK * diag].T
    g = scipy.sparse.coo_matrix((np.ones(len(i)), (i, j)), shape=(nc, nc))
    n_cl, cl_of_comp = scipy.sparse.csgraph.connected_components(g, directed=False)
    cl = cl_of_comp[comp]  # (k,) cluster of each edge
    # cluster spheres and areas
    centers = np.zeros((n_cl, 3))
    radii = np.zeros(n_cl)
    areas = np.zeros(n_cl)
    cr = 0.5 * np.cross(A - Z, B - Z)  # (k, 3)
    tri_area = np.linalg.norm(cr, axis=1) * np.abs(m)  # (k,)
    tri_vec = cr * m[:, None]
    vecs = np.zeros((n_cl, 3))
    for q in range(n_cl):
        sel = cl == q
        pts = np.concatenate([A[sel], B[sel], Z[sel]])
        ctr = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        centers[q] = ctr
        radii[q] = np.linalg.norm(pts - ctr, axis=1).max() * (1 + 1e-12) + 1e-300
        areas[q] = tri_area[sel].sum()
        vecs[q] = tri_vec[sel].sum(axis=0)
    # tree order of the clusters: median splits of their centres along the widest axis
    order, lo, hi, child = _build_tree(centers)
    rank = np.empty(n_cl, np.int64)
    rank[order] = np.arange(n_cl)
    centers, radii, areas, vecs = centers[order], radii[order], areas[order], vecs[order]
    cl = rank[cl]
    eorder = np.argsort(cl, kind="stable")
    ptr = np.zeros(n_cl + 1, np.int64)
    np.cumsum(np.bincount(cl, minlength=n_cl), out=ptr[1:])
    S = np.ascontiguousarray(bnd._soa[:, eorder])
    ms = np.ascontiguousarray(m[eorder])
    segs, sls = [], []
    seg_ptr = np.zeros(n_cl + 1, np.int64)
    sl_ptr = np.zeros(n_cl + 1, np.int64)
    for q in range(n_cl):
        e = eorder[ptr[q]:ptr[q + 1]]
        ch = bnd._slope_chain if n_cl == 1 else slope_chain(A[e], B[e], m[e])
        segs.append(ch.segments)
        sls.append(ch.slivers)
        seg_ptr[q + 1] = seg_ptr[q] + ch.segments.shape[1]
        sl_ptr[q + 1] = sl_ptr[q] + ch.slivers.shape[1]
    # node spheres hold their clusters' spheres
    t = len(lo)
    ncen = np.zeros((t, 3))
    nrad = np.zeros(t)
    narea = np.zeros(t)
    nvec = np.zeros((t, 3))
    for n in range(t):
        cc, rr = centers[lo[n]:hi[n]], radii[lo[n]:hi[n]]
        bl, bh = (cc - rr[:, None]).min(axis=0), (cc + rr[:, None]).max(axis=0)
        ncen[n] = 0.5 * (bl + bh)
        nrad[n] = (np.linalg.norm(cc - ncen[n], axis=1) + rr).max() * (1 + 1e-12)
        narea[n] = areas[lo[n]:hi[n]].sum()
        nvec[n] = vecs[lo[n]:hi[n]].sum(axis=0)
    return EdgeClusters(S=S, m=ms, ptr=ptr, centers=np.ascontiguousarray(centers), radii=radii, areas=areas,
                        vecs=np.ascontiguousarray(vecs),
                        seg_ptr=seg_ptr, segments=np.ascontiguousarray(np.concatenate(segs, axis=1)),
                        sl_ptr=sl_ptr, slivers=np.ascontiguousarray(np.concatenate(sls, axis=1)),
                        node_lo=lo, node_hi=hi, node_child=child, node_center=ncen, node_radius=nrad,
                        node_area=narea, node_vec=nvec)


def _build_tree(centers):
    """Median-split tree over points: (order, lo, hi, child) with nodes in depth-first order."""
    n = len(centers)
    order = np.arange(n)
    lo, hi, child = [], [], []

    def build(a, b):
        node = len(lo)
        lo.append(a)
        hi.append(b)
        child.append([-1, -1])
        if b - a > LEAF_CLUSTERS:
            idx = order[a:b]
            ax = int(np.argmax(np.ptp(centers[idx], axis=0)))
            order[a:b] = idx[np.argsort(centers[idx, ax], kind="stable")]
            mid = (a + b) // 2
            child[node] = [build(a, mid), build(mid, b)]
        return node

    build(0, n)
    return order, np.array(lo, np.int64), np.array(hi, np.int64), np.array(child, np.int64).reshape(-1, 2)


def near_far_bounds(clusters: EdgeClusters, Q, r, *, far_remainder: float = FAR_REMAINDER) -> NearFarBounds:
    """Ω at the centres to ±ε, a distance bound and a slope bound on balls B(Q, r).

    Parameters
    ----------
    clusters : EdgeClusters
    Q : (k, 3) float64
        Ball centres.
    r : (k,) float64 or float
        Ball radii.
    far_remainder : float
        Clusters and subtrees whose dipole remainder bound exceeds this are evaluated exactly.

    Returns
    -------
    NearFarBounds
    """
    Q = np.ascontiguousarray(Q, dtype=np.float64).reshape(-1, 3)
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(r, dtype=np.float64), (len(Q),)))
    c = clusters
    out = _near_far(Q, r, c.S, c.m, c.ptr, c._packed, c.seg_ptr, c.segments, c.sl_ptr, c.slivers, c.node_lo,
                    c.node_hi, c.node_child, c._node_packed, float(far_remainder))
    return NearFarBounds(*out)


@numba.njit(cache=True, inline="always")
def _far(x0, x1, x2, rr, P, j, far_remainder, acc):  # pragma: no cover - compiled
    """Add sphere j's far field (rows of P: centre, radius, area, vector area) to
    acc = [dipole, remainder, slope, distance, area] if it is far; False if it is near."""
    d0, d1, d2 = P[j, 0] - x0, P[j, 1] - x1, P[j, 2] - x2
    d = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    G = d - P[j, 3]
    Gb = G - rr
    if not (Gb > 0.0):
        return False
    rem = 2.0 * P[j, 4] * P[j, 3] / (G * G * G)
    if rem > far_remainder:
        return False
    acc[0] += (P[j, 5] * d0 + P[j, 6] * d1 + P[j, 7] * d2) / (d * d * d)
    acc[1] += rem
    acc[2] += 2.0 * P[j, 4] / (Gb * Gb * Gb)
    acc[3] = min(acc[3], G)
    acc[4] += P[j, 4] / (Gb * Gb)
    return True


@numba.njit(cache=True)
def _near_far(Q, r, S, m, ptr, CP, seg_ptr, T, sl_ptr, SL, node_lo, node_hi, node_child, NP,
              far_remainder):  # pragma: no cover - compiled
    k = Q.shape[0]
    om = np.zeros(k)
    eps = np.zeros(k)
    dist = np.full(k, np.inf)
    slope = np.zeros(k)
    area = np.zeros(k)
    n_near = np.zeros(k, np.int64)
    stack = np.empty(128, np.int64)
    near = np.empty(CP.shape[0], np.int64)
    acc = np.zeros(5)
    ke = S.shape[1]
    U, W, d2, D, X = np.empty(ke), np.empty(ke), np.empty(ke), np.empty(ke), np.empty(ke)
    for i in range(k):
        x0, x1, x2, rr = Q[i, 0], Q[i, 1], Q[i, 2], r[i]
        acc[0] = 0.0
        acc[1] = 0.0
        acc[2] = 0.0
        acc[3] = np.inf
        acc[4] = 0.0
        nn = 0
        top = 0
        stack[0] = 0
        while top >= 0:
            nd = stack[top]
            top -= 1
            if _far(x0, x1, x2, rr, NP, nd, far_remainder, acc):
                continue
            if node_child[nd, 0] >= 0 and top + 2 < stack.shape[0]:
                top += 1
                stack[top] = node_child[nd, 1]
                top += 1
                stack[top] = node_child[nd, 0]
                continue
            for q in range(node_lo[nd], node_hi[nd]):
                if not _far(x0, x1, x2, rr, CP, q, far_remainder, acc):
                    near[nn] = q
                    nn += 1
                    d0, d1, d2_ = x0 - CP[q, 0], x1 - CP[q, 1], x2 - CP[q, 2]
                    G = np.sqrt(d0 * d0 + d1 * d1 + d2_ * d2_) - CP[q, 3] - rr
                    acc[4] += CP[q, 4] / (G * G) if G > 0.0 else np.inf
        # the near clusters' cone factors, elementwise over each one's contiguous edges
        # (fill.py, "Ω mod 4π as a phase"); edges with |m| != 1 or extreme factors take an atan2
        ne = 0
        own = 0
        for t in range(nn):
            q = near[t]
            base = ne - ptr[q]
            for e in range(ptr[q], ptr[q + 1]):
                a0, a1, a2 = S[0, e] - x0, S[1, e] - x1, S[2, e] - x2
                b0, b1, b2 = S[3, e] - x0, S[4, e] - x1, S[5, e] - x2
                c0, c1, c2 = S[6, e] - x0, S[7, e] - x1, S[8, e] - x2
                la = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
                lb = np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
                lc = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
                det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
                xr = la * lb * lc + (a0 * b0 + a1 * b1 + a2 * b2) * lc + (b0 * c0 + b1 * c1 + b2 * c2) * la \
                    + (c0 * a0 + c1 * a1 + c2 * a2) * lb
                tt = abs(xr) + abs(det)
                ok = (m[e] == 1.0 or m[e] == -1.0) and _FACTOR_MIN < tt < np.inf
                s = 1.0 / tt if ok else 0.0
                D[base + e] = det
                X[base + e] = xr
                U[base + e] = xr * s if ok else 1.0
                W[base + e] = det * m[e] * s if ok else 0.0
                own += 0 if ok else 1
                e0, e1, e2 = S[3, e] - S[0, e], S[4, e] - S[1, e], S[5, e] - S[2, e]
                u = min(1.0, max(0.0, -(a0 * e0 + a1 * e1 + a2 * e2) * S[10, e]))
                p0, p1, p2 = a0 + u * e0, a1 + u * e1, a2 + u * e2
                d2[base + e] = p0 * p0 + p1 * p1 + p2 * p2
            ne += ptr[q + 1] - ptr[q]
        extra = 0.0
        if own:
            ne2 = 0
            for t in range(nn):
                q = near[t]
                for e in range(ptr[q], ptr[q + 1]):
                    j = ne2 + e - ptr[q]
                    tt = abs(X[j]) + abs(D[j])
                    if not ((m[e] == 1.0 or m[e] == -1.0) and _FACTOR_MIN < tt < np.inf):
                        extra += m[e] * 2.0 * np.arctan2(D[j], X[j])
                ne2 += ptr[q + 1] - ptr[q]
        n_near[i] = ne
        # four independent product chains, rescaled every PRODUCT_BLOCK factors
        r0, i0, r1, i1, r2, i2, r3, i3 = 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0
        best = np.inf
        for start in range(0, ne, PRODUCT_BLOCK):
            stop = min(ne, start + PRODUCT_BLOCK)
            e = start
            while e + 4 <= stop:
                r0, i0 = r0 * U[e] - i0 * W[e], r0 * W[e] + i0 * U[e]
                r1, i1 = r1 * U[e + 1] - i1 * W[e + 1], r1 * W[e + 1] + i1 * U[e + 1]
                r2, i2 = r2 * U[e + 2] - i2 * W[e + 2], r2 * W[e + 2] + i2 * U[e + 2]
                r3, i3 = r3 * U[e + 3] - i3 * W[e + 3], r3 * W[e + 3] + i3 * U[e + 3]
                e += 4
            while e < stop:
                r0, i0 = r0 * U[e] - i0 * W[e], r0 * W[e] + i0 * U[e]
                e += 1
            s0, s1 = 1.0 / (abs(r0) + abs(i0)), 1.0 / (abs(r1) + abs(i1))
            s2, s3 = 1.0 / (abs(r2) + abs(i2)), 1.0 / (abs(r3) + abs(i3))
            r0, i0, r1, i1, r2, i2, r3, i3 = r0 * s0, i0 * s0, r1 * s1, i1 * s1, r2 * s2, i2 * s2, r3 * s3, i3 * s3
            for e in range(start, stop):
                best = min(best, d2[e])
        ar, ai = r0 * r1 - i0 * i1, r0 * i1 + i0 * r1
        br, bi = r2 * r3 - i2 * i3, r2 * i3 + i2 * r3
        sl = acc[2]
        for t in range(nn):
            q = near[t]
            sq = 0.0  # this cluster's per-edge slope bound, then the smaller of it and its loop bound
            for e in range(seg_ptr[q], seg_ptr[q + 1]):
                a0, a1, a2 = T[0, e] - x0, T[1, e] - x1, T[2, e] - x2
                e0, e1, e2 = T[3, e] - T[0, e], T[4, e] - T[1, e], T[5, e] - T[2, e]
                u = min(1.0, max(0.0, -(a0 * e0 + a1 * e1 + a2 * e2) * T[7, e]))
                p0, p1, p2 = a0 + u * e0, a1 + u * e1, a2 + u * e2
                g = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2) - rr
                tt = T[6, e] / (g * g) if T[6, e] <= 2.0 * g else 2.0 / g
                sq += T[8, e] * tt if g > 0.0 else np.inf
            for e in range(sl_ptr[q], sl_ptr[q + 1]):
                a0, a1, a2 = SL[0, e] - x0, SL[1, e] - x1, SL[2, e] - x2
                e0, e1, e2 = SL[3, e] - SL[0, e], SL[4, e] - SL[1, e], SL[5, e] - SL[2, e]
                u = min(1.0, max(0.0, -(a0 * e0 + a1 * e1 + a2 * e2) * SL[6, e]))
                p0, p1, p2 = a0 + u * e0, a1 + u * e1, a2 + u * e2
                g = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2) - SL[7, e] - rr
                sq += (SL[8, e] / g + SL[9, e]) / (g * g) if g > 0.0 else np.inf
            d0, d1, d2_ = x0 - CP[q, 0], x1 - CP[q, 1], x2 - CP[q, 2]
            G = np.sqrt(d0 * d0 + d1 * d1 + d2_ * d2_) - CP[q, 3] - rr
            if G > 0.0:
                sq = min(sq, 2.0 * CP[q, 4] / (G * G * G))
            sl += sq
        eps[i] = acc[1]
        area[i] = acc[4]
        y = (2.0 * np.arctan2(ar * bi + ai * br, ar * br - ai * bi) + extra + acc[0]) % FOUR_PI
        om[i] = 0.0 if y >= FOUR_PI else y
        dist[i] = min(np.sqrt(best), acc[3])
        slope[i] = sl
    return om, eps, dist, slope, area, n_near
