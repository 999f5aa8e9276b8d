"""Clusters of singular edges with certified far-field bounds, so fill certificates cost by the
boundary near a ball, not by all of ∂M.

Every component of the singular-edge graph has its own cone C_i (apex at its
vertex centroid, :func:`meshfix.winding.angle_valued.boundary`), and Ω_C = Σ_i Ω_{C_i}
(mod 4π). Components whose edges touch are merged into one *cluster* (cracks
and reversed seams that cancel in the slope bound, :mod:`meshfix.winding.cracks`,
then stay in one cluster); every other loop is a cluster of its own. A cluster j has a
bounding sphere (c_j, r_j) holding its cones and an unsigned cone area
A_j = Σ_e |m_e|·area(a_e, b_e, z_e). For a ball B(x, r) with
G_j = |x − c_j| − r_j − r > 0, for every y in the ball (DESIGN.md §3)

    |Ω_{C_j}(y)| ≤ A_j / G_j²,

the area bound of DESIGN.md §3. It decays too slowly to leave many clusters out,
so the far field is the cluster's **dipole**, as in Barill et al. 2018's fast
winding numbers, but with a certified remainder. With the vector area
a_j = ½ Σ_e m_e (a_e − z_e) × (b_e − z_e) (it depends on the loops only), the
kernel k(p) = (p − y)/|p − y|³ and |Dk(p)| ≤ 2/|p − y|³, Taylor's theorem
along [c_j, p] (whose points are at least G_j = |x − c_j| − r_j from x) gives
|k(p) − k(c_j)| ≤ 2|p − c_j|/G_j³, so

    Ω_{C_j}(x) = a_j·(c_j − x)/|c_j − x|³ + R_j,   |R_j| ≤ 2·I_j / G_j³,
    |∇Ω_{C_j}(y)| ≤ 2·A_j / (G_j − r)³  on B(x, r),

with the first moment I_j = ∫_{C_j} |p − c_j| |dA| (the second bound is the
loop bound of :mod:`meshfix.winding.cracks`). |p − c| is convex, so its mean
over a cone triangle is at most the mean of its corners' and
I_j ≤ Σ_e |m_e|·area_e·(|a_e − c_j| + |b_e − c_j| + |z_e − c_j|)/3, which is
what is stored; it is about ⅔·A_j·r_j for a round hole. One order further, as
in Barill et al.'s second-order expansion: the n-th derivative of 1/|u| along
any direction is n!·P_n(cos θ)/|u|^{n+1} with |P_n| ≤ 1, and a symmetric
tensor's norm is its largest value on one direction, so |D²k| ≤ 6/|u|⁴ and

    Ω_{C_j}(x) = a_j·u/|u|³ + tr(M_j)/|u|³ − 3·uᵀM_j u/|u|⁵ + R'_j,   |R'_j| ≤ 3·I2_j / G_j⁴,

with u = c_j − x, the quadrupole M_j = ∫ n ⊗ (p − c_j) dA = Σ_e (vector area
of e's cone triangle) ⊗ (its centroid − c_j) (exact: n is constant on a
triangle) and I2_j = ∫|p − c_j|²|dA|, exact per triangle as
(α/12)(Σ|v_i|² + |Σv_i|²) for corners v_i relative to c_j. A far cluster takes
whichever expansion has the smaller remainder bound.

A cluster, or a whole subtree of the bounding-sphere tree
over the clusters (median splits of their centres, sums of areas and vector
areas, spheres holding the children's, moments about the node's centre), is
*far* from a ball when its remainder bound is at most ``FAR_REMAINDER`` and
the ball stays outside its sphere; then it costs O(1). The near clusters are
evaluated exactly: Ω mod 4π by the phase product of
:mod:`meshfix.winding.angle_valued` (the same kernels, over each cluster's contiguous
edges), and per cluster a distance and slope bound: where the ball is more
than the cluster's radius outside its sphere (G_j − r > r_j) the loop bound
2·A_j/(G_j − r)³ and the distance G_j, which need no loop over the edges (the
loop bound is the smaller there: next to a small loop at distance d ~ its
radius ρ the per-edge sum ~2πρ/d² is loose by d/ρ against the loop's ~2πρ²/d³);
closer, the exact distance to its edges and the smaller of the slope bound
over its crack-cancelled chain and the loop bound. So a ball costs
O(log L + its near edges) for L clusters and the certificates of
:mod:`meshfix.extract.active` use Ω(x) known to ±ε = Σ_far |R_j|, a distance
bound min(near distance, far G_j) and a slope bound near + far.

Nothing here changes a value that places a vertex: the extraction still uses
the exact Ω of :meth:`meshfix.winding.Boundary.solid_angle` there.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

from meshfix.jit import njit, prange
from meshfix.winding.cracks import slope_chain
from meshfix.winding.kernels import (
    CHUNK,
    cone_factors,
    mod_4pi,
    own_angles,
    product_angle,
    segment_distances,
    slope_sum,
)

FOUR_PI = 4.0 * np.pi

FAR_REMAINDER = 0.01
"""A cluster (or subtree) is far when its remainder bound, min(2·I₁/G³, 3·I₂/G⁴), is at most this."""

LEAF_CLUSTERS = 4
"""Clusters per leaf of the tree."""

TOUCH_SLACK = 1e-9
"""Components with an edge end closer than this fraction of the boundary's diagonal to an edge of
the other are merged into one cluster."""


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
    moments, node_moments : (c, 11), (t, 11) float64, optional
        Per cluster and node, about its centre c (module docstring): I₂ = ∫|p − c|²|dA| of its
        cones, their 3 × 3 quadrupole M = ∫ n ⊗ (p − c) dA (row-major) and a bound on
        I₁ = ∫|p − c||dA|. Without them A·r² and A·r stand in for I₂ and I₁, and M = 0.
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
    moments: np.ndarray | None = None
    node_moments: np.ndarray | None = None

    @property
    def n_clusters(self) -> int:
        return len(self.radii)

    @cached_property
    def _packed(self) -> np.ndarray:
        """(c, 19) rows centre, radius, area, vector area, I₂, quadrupole, I₁: the kernel's layout."""
        mom = _crude_moments(self.areas, self.radii) if self.moments is None else self.moments
        return np.ascontiguousarray(np.column_stack([self.centers, self.radii, self.areas, self.vecs, mom]))

    @cached_property
    def _node_packed(self) -> np.ndarray:
        mom = _crude_moments(self.node_area, self.node_radius) if self.node_moments is None else self.node_moments
        return np.ascontiguousarray(np.column_stack([self.node_center, self.node_radius, self.node_area,
                                                     self.node_vec, mom]))


def _crude_moments(area, radius):
    """(n, 11) moments from the areas and radii alone: I₂ ≤ A·r², no quadrupole, I₁ ≤ A·r."""
    out = np.zeros((len(area), 11))
    out[:, 0] = area * radius * radius
    out[:, 10] = area * radius
    return out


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
    near_slope : (k,) float64
        The near clusters' part of ``slope``. It estimates from below the exact per-edge bound of
        :meth:`meshfix.winding.Boundary.ball_bounds`, which sums the same chain terms over every
        cluster (strictly below only where no cluster's loop bound stood in for its chain and no
        edges of different clusters cancel), so a ball with ``min(ω, 4π − ω) + ε ≤ r·near_slope``
        around 2π is not worth an exact pass. Not a certificate.
    near_distance : (k,) float64
        The distance from the centre to the near edges (inf if none): an *upper* bound on the
        distance to ∂M.
    """

    omega: np.ndarray
    eps: np.ndarray
    distance: np.ndarray
    slope: np.ndarray
    area_bound: np.ndarray
    near_edges: np.ndarray
    near_slope: np.ndarray | None = None
    near_distance: np.ndarray | None = None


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
    # merge components whose edges touch (reversed seams, cracks across components)
    i, j = _touching_components(A, B, comp, TOUCH_SLACK * diag)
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
    # moments about each sphere's centre, per cone triangle with corners v_i (relative to c), area α
    # and vector area α·n: ∫|p − c|² dA = (α/12)(Σ|v_i|² + |Σv_i|²) exactly (the trace of its second
    # moment), ∫ n ⊗ (p − c) dA = α·n ⊗ (centroid − c) exactly (n is constant on it), and |p − c|
    # is convex, so its mean is at most the mean of the corners' (module docstring)
    As, Bs, Zs, ta, tv = A[eorder], B[eorder], Z[eorder], tri_area[eorder], tri_vec[eorder]

    def moments(a, b, ctr):
        va, vb, vz = As[a:b] - ctr, Bs[a:b] - ctr, Zs[a:b] - ctr
        sv = va + vb + vz  # (n, 3)
        out = np.empty(11)
        out[0] = float((ta[a:b] / 12.0 * ((va * va).sum(1) + (vb * vb).sum(1) + (vz * vz).sum(1)
                                          + (sv * sv).sum(1))).sum()) * (1 + 1e-12)
        out[1:10] = np.einsum("ei,ej->ij", tv[a:b], sv / 3.0).reshape(-1)
        dist = np.linalg.norm(va, axis=1) + np.linalg.norm(vb, axis=1) + np.linalg.norm(vz, axis=1)
        out[10] = float((ta[a:b] * dist).sum()) / 3.0 * (1 + 1e-12)
        return out

    mom = np.array([moments(ptr[q], ptr[q + 1], centers[q]) for q in range(n_cl)]).reshape(-1, 11)
    nmom = np.array([moments(ptr[lo[n]], ptr[hi[n]], ncen[n]) for n in range(t)]).reshape(-1, 11)
    return EdgeClusters(S=S, m=ms, ptr=ptr, centers=np.ascontiguousarray(centers), radii=radii, areas=areas,
                        vecs=np.ascontiguousarray(vecs),
                        seg_ptr=seg_ptr, segments=np.ascontiguousarray(np.concatenate(segs, axis=1)),
                        sl_ptr=sl_ptr, slivers=np.ascontiguousarray(np.concatenate(sls, axis=1)),
                        node_lo=lo, node_hi=hi, node_child=child, node_center=ncen, node_radius=nrad,
                        node_area=narea, node_vec=nvec, moments=mom, node_moments=nmom)


def _touching_components(A, B, comp, tol):
    """Pairs (i, j) of components with an edge end within ``tol`` of an edge of the other.

    Only these can cancel in a slope chain (:mod:`meshfix.winding.cracks`: opposite collinear
    edges that overlap); loops that merely lie close stay separate clusters, which keeps the
    clusters small where holes crowd (spot with 100 hole centres: 56 loops, whose bounding
    spheres chained into clusters of up to 202 edges).
    """
    from scipy.spatial import cKDTree

    if comp.max(initial=0) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    M = 0.5 * (A + B)  # (k, 3)
    half = 0.5 * np.linalg.norm(B - A, axis=1)
    P = np.concatenate([A, B])  # (2k, 3) edge ends
    pc = np.concatenate([comp, comp])
    cand = cKDTree(M).sparse_distance_matrix(cKDTree(P), float(half.max()) + tol, output_type="ndarray")
    ej, pi = cand["i"].astype(np.int64), cand["j"].astype(np.int64)  # (p,) candidate edge, edge end
    other = comp[ej] != pc[pi]
    pi, ej = pi[other], ej[other]
    d = B[ej] - A[ej]
    L2 = np.einsum("ij,ij->i", d, d)
    u = np.clip(np.einsum("ij,ij->i", P[pi] - A[ej], d) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    gap = np.linalg.norm(P[pi] - (A[ej] + u[:, None] * d), axis=1)
    hit = gap <= tol
    return pc[pi[hit]], comp[ej[hit]]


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
        Clusters and subtrees whose expansion remainder bound (the smaller of the dipole's and the
        quadrupole's) exceeds this are evaluated exactly.

    Returns
    -------
    NearFarBounds
    """
    Q = np.ascontiguousarray(Q, dtype=np.float64).reshape(-1, 3)
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(r, dtype=np.float64), (len(Q),)))
    c = clusters
    out = _near_far(Q, r, c.S, c.m, c.ptr, c._packed, c.seg_ptr, c.segments, c.sl_ptr, c.slivers,
                    c.node_lo, c.node_hi, c.node_child, c._node_packed, float(far_remainder))
    return NearFarBounds(*out)


@njit(cache=True, inline="always")
def _far(x0, x1, x2, rr, P, j, far_remainder, acc):  # pragma: no cover - compiled
    """Add sphere j's far field (rows of P: centre, radius, area, vector area, I₂, quadrupole, I₁)
    to acc = [dipole (+ quadrupole), remainder, slope, distance, area] if it is far; False if it is
    near. The expansion with the smaller remainder bound is used."""
    d0, d1, d2 = P[j, 0] - x0, P[j, 1] - x1, P[j, 2] - x2
    d = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    G = d - P[j, 3]
    Gb = G - rr
    if not (Gb > 0.0):
        return False
    G2 = G * G
    rem = 2.0 * P[j, 18] / (G2 * G)
    rem2 = 3.0 * P[j, 8] / (G2 * G2)
    if min(rem, rem2) > far_remainder:
        return False
    d3 = d * d * d
    val = (P[j, 5] * d0 + P[j, 6] * d1 + P[j, 7] * d2) / d3
    if rem2 < rem:  # the quadrupole term too: tr(M)/|u|³ − 3·uᵀMu/|u|⁵, u = c − x
        uMu = (d0 * (P[j, 9] * d0 + P[j, 10] * d1 + P[j, 11] * d2)
               + d1 * (P[j, 12] * d0 + P[j, 13] * d1 + P[j, 14] * d2)
               + d2 * (P[j, 15] * d0 + P[j, 16] * d1 + P[j, 17] * d2))
        val += (P[j, 9] + P[j, 13] + P[j, 17]) / d3 - 3.0 * uMu / (d3 * d * d)
        rem = rem2
    acc[0] += val
    acc[1] += rem
    acc[2] += 2.0 * P[j, 4] / (Gb * Gb * Gb)
    acc[3] = min(acc[3], G)
    acc[4] += P[j, 4] / (Gb * Gb)
    return True


@njit(parallel=True, cache=True)
def _near_far(Q, r, S, m, ptr, CP, seg_ptr, T, sl_ptr, SL, node_lo, node_hi, node_child, NP,
              far_remainder):  # pragma: no cover - compiled
    k = Q.shape[0]
    om = np.zeros(k)
    eps = np.zeros(k)
    dist = np.full(k, np.inf)
    slope = np.zeros(k)
    area = np.zeros(k)
    n_near = np.zeros(k, np.int64)
    near_slope = np.zeros(k)
    near_dist = np.full(k, np.inf)
    ke = S.shape[1]
    for c in prange((k + CHUNK - 1) // CHUNK):
        stack = np.empty(CP.shape[0] + 128, np.int64)
        near = np.empty(CP.shape[0], np.int64)
        acc = np.zeros(5)
        D, X, U, W, d2 = np.empty(ke), np.empty(ke), np.empty(ke), np.empty(ke), np.empty(ke)
        Gs = np.empty(max(T.shape[1], SL.shape[1]))
        for i in range(c * CHUNK, min(k, (c + 1) * CHUNK)):
            x0, x1, x2, rr = Q[i, 0], Q[i, 1], Q[i, 2], r[i]
            nn = _near_clusters(x0, x1, x2, rr, CP, node_lo, node_hi, node_child, NP, far_remainder, stack,
                                near, acc)
            ne, extra, best, sn, far_d = _near_part(x0, x1, x2, rr, nn, near, acc[3], S, m, ptr, CP, seg_ptr,
                                                    T, sl_ptr, SL, D, X, U, W, d2, Gs)
            n_near[i] = ne
            near_slope[i] = sn
            eps[i] = acc[1]
            area[i] = acc[4]
            om[i] = mod_4pi(product_angle(U, W, ne) + extra + acc[0])
            near_dist[i] = np.sqrt(best)
            dist[i] = min(near_dist[i], far_d)
            slope[i] = acc[2] + sn
    return om, eps, dist, slope, area, n_near, near_slope, near_dist


@njit(cache=True, inline="always")
def _near_part(x0, x1, x2, rr, nn, near, far_d, S, m, ptr, CP, seg_ptr, T, sl_ptr, SL, D, X, U, W, d2,
               Gs):  # pragma: no cover - compiled
    """The near clusters at x: their cone factors into U, W (and D, X), over runs of consecutive
    clusters (tree order keeps neighbours together, :mod:`meshfix.winding.angle_valued`, "Ω mod 4π as a
    phase"); returns (edges, own angles, squared near distance, near slope bound, distance bound)."""
    ne = 0
    extra = 0.0
    best = np.inf
    sn = 0.0
    t = 0
    while t < nn:
        u = t + 1
        while u < nn and near[u] == near[u - 1] + 1:
            u += 1
        lo, hi = ptr[near[t]], ptr[near[u - 1] + 1]
        if cone_factors(x0, x1, x2, S, m, lo, hi, D, X, U, W, ne):
            extra += own_angles(D, X, m, lo, hi, ne)
        ne += hi - lo
        t = u
    for t in range(nn):
        q = near[t]
        d0, d1, d2_ = x0 - CP[q, 0], x1 - CP[q, 1], x2 - CP[q, 2]
        G = np.sqrt(d0 * d0 + d1 * d1 + d2_ * d2_) - CP[q, 3] - rr
        if G > CP[q, 3]:
            # the ball is a sphere radius away: the loop bound is the smaller (module docstring),
            # and the edges are at least G + rr from the centre
            sn += 2.0 * CP[q, 4] / (G * G * G)
            far_d = min(far_d, G + rr)
            continue
        best = min(best, segment_distances(x0, x1, x2, S, ptr[q], ptr[q + 1], d2, 0))
        # this cluster's slope bound over its crack-cancelled chain, or its loop bound
        sq = slope_sum(x0, x1, x2, rr, T, seg_ptr[q], seg_ptr[q + 1], SL, sl_ptr[q], sl_ptr[q + 1], Gs)
        if G > 0.0:
            sq = min(sq, 2.0 * CP[q, 4] / (G * G * G))
        sn += sq
    return ne, extra, best, sn, far_d


@njit(cache=True, inline="always")
def _near_clusters(x0, x1, x2, rr, CP, node_lo, node_hi, node_child, NP, far_remainder, stack, near,
                   acc):  # pragma: no cover - compiled
    """Walk the tree for the ball B(x, rr): far nodes and clusters go into acc (:func:`_far`), the
    near clusters into ``near`` (returns their count, in tree order), whose area bounds go into
    acc[4] too. (Starting each block's walk where its parent block's stopped, instead of at the
    root, saved nothing measurable on spot with 50 and 100 hole centres: the near clusters' edges
    cost the time, not the walk.)"""
    acc[0] = 0.0
    acc[1] = 0.0
    acc[2] = 0.0
    acc[3] = np.inf
    acc[4] = 0.0
    return walk_tree(_far_or_area, x0, x1, x2, rr, far_remainder, CP, NP, node_lo, node_hi, node_child, stack,
                     near, acc)


@njit(cache=True, inline="always")
def _far_or_area(x0, x1, x2, rr, P, j, far_remainder, acc, leaf):  # pragma: no cover - compiled
    """:func:`_far`; a near cluster (``leaf``) adds its area bound A/G² to acc[4] instead."""
    if _far(x0, x1, x2, rr, P, j, far_remainder, acc):
        return True
    if leaf:
        d0, d1, d2 = x0 - P[j, 0], x1 - P[j, 1], x2 - P[j, 2]
        G = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - P[j, 3] - rr
        acc[4] += P[j, 4] / (G * G) if G > 0.0 else np.inf
    return False


@njit(cache=True, inline="always")
def walk_tree(far, x0, x1, x2, rr, limit, CP, NP, node_lo, node_hi, node_child, stack, near,
              acc):  # pragma: no cover - compiled
    """The near clusters of the ball B(x, rr) in the cluster tree, in tree order; returns their count.

    Depth first from the root: a node or cluster j for which ``far(x0, x1, x2, rr, P, j, limit, acc,
    leaf)`` is True (P is NP for nodes, CP for clusters, ``leaf`` says which) is summed by ``far``
    into ``acc`` and not opened; another node opens into its two children (a node deeper than the
    stack is taken as a leaf), another cluster goes into ``near``. The one walk of the far-field
    bounds here (:func:`_far`) and of the fill march (``meshfix.trace.far_field``), which differ
    only in ``far``.
    """
    nn = 0
    top = 0
    stack[0] = 0
    while top >= 0:
        nd = stack[top]
        top -= 1
        if far(x0, x1, x2, rr, NP, nd, limit, acc, False):
            continue
        if node_child[nd, 0] >= 0 and top + 2 < stack.shape[0]:
            top += 1
            stack[top] = node_child[nd, 1]
            top += 1
            stack[top] = node_child[nd, 0]
            continue
        for q in range(node_lo[nd], node_hi[nd]):
            if not far(x0, x1, x2, rr, CP, q, limit, acc, True):
                near[nn] = q
                nn += 1
    return nn
