"""The fill tracer's certificates from the cluster tree: O(log L + near edges) per ray step.

:mod:`meshfix.trace.march_kernel` marches a ray by certified steps (area-bound
skip, Harnack, Lipschitz, Taylor); on the exact path each one sums over every
singular edge. Here the same certificates come from the bounding-sphere tree
over clusters of edges of :mod:`meshfix.winding.edge_tree`
(:attr:`meshfix.winding.Boundary.clusters`): clusters near the point x are
evaluated exactly, subtrees far from it by their dipole and quadrupole with a
certified remainder. The march then knows Ω(x) mod 4π only to ±ε, which every
certificate below absorbs. Where a step could end on the level (or at the
curves), the march evaluates Ω exactly over all edges, so a hit satisfies the
same test |Ω − level| ≤ ε_tol·|∇Ω| with the exact Ω and ∇Ω as on the exact path.

**Far field.** A tree node (or cluster) n has a sphere (c, ρ_n) holding its
cones C_n (flat triangles, so inside the sphere), their unsigned area A_n,
vector area a_n = ∫ ν dA, first moment M1 = ∫ ν ⊗ (p − c) dA and second
moment I2 = ∫ |p − c|² |dA| ≤ A_n·ρ_n² (areas with multiplicity; exact per
triangle, :func:`tree_arrays`). Write
y = c − x, d = |y| and G = d − ρ_n, the distance from x to the sphere. With
φ(u) = 1/|u|, Ω_{C_n}(x) = ∫_{C_n} ν·(p − x)/|p − x|³ dA = −∫ ν·∇φ(p − x) dA.
The k-th derivative tensor of φ obeys ‖D^k φ(u)‖ ≤ k!/|u|^{k+1}: along a unit
w, 1/|u − tw| = Σ_k t^k P_k(cos γ)/|u|^{k+1} (the Legendre generating
function) with |P_k| ≤ 1, and the norm of a symmetric k-linear form is its
sup on the diagonal (Banach 1938). Expand ∇φ(y + u), u = p − c, about y to
first order; every point of the segment from y to y + u is at least G from
the origin (p is in the sphere), so Taylor's remainder is at most
½|u|²·‖D³φ‖ ≤ 3|u|²/G⁴ per unit area. With ∂ᵢ∂ⱼφ(y) = −δᵢⱼ/d³ + 3yᵢyⱼ/d⁵:

    Ω_{C_n}(x) = a_n·y/d³ + tr(M1)/d³ − 3·yᵀM1y/d⁵ + R,    |R| ≤ 3·I2/G⁴,

the dipole of Barill et al. 2018's fast winding numbers (and of edge_tree)
plus its quadrupole correction, which makes the remainder second order (for a
flat loop ν is constant and M1 = a_n ⊗ (centroid − c) is small, so the dipole
alone is nearly second-order accurate, which a first-order bound 2A_nρ_n/G³
cannot see: measured, it was 20 to 30 times the true error). The
gradient kernel is ∇_x[−ν·∇φ(p − x)] = D²φ(p − x)ν; to first order in u, with
‖D⁴φ‖ ≤ 24/|·|⁵,

    ∇Ω_{C_n}(x) = −a_n/d³ + 3(a_n·y)y/d⁵ + 3(tr(M1)y + M1y + M1ᵀy)/d⁵
                  − 15(yᵀM1y)y/d⁷ + R_g,    |R_g| ≤ 12·I2/G⁵.

On a ball B(x, s) with s < G, every point of C_n is at least G − s away, and
|∇_x(ν·∇φ)| ≤ ‖D²φ‖ ≤ 2/|·|³, ‖∇²_x(ν·∇φ)‖ ≤ ‖D³φ‖ ≤ 6/|·|⁴, so

    |∇Ω_{C_n}| ≤ 2A_n/(G − s)³,   ‖∇²Ω_{C_n}‖ ≤ 6A_n/(G − s)⁴   on B(x, s).

A node's moments are summed over all its cone triangles about its own centre,
and its sphere holds its clusters' spheres.

A node is *far* when its value remainder 3·I2/G⁴ is at most δ; then it
costs O(1) and its children are not visited. The remainders add up to
ε = Σ_far 3·I2/G⁴ and ε_g = Σ_far 12·I2/G⁵. The near clusters' edges are
summed exactly: Ω mod 4π by :mod:`meshfix.winding.angle_valued`'s phase product (each
cluster keeps its components' cones, so Ω_C = Σ_clusters Ω_{C_j}), their
distances, the tracer's per-edge slope sums G0ₙ = Σ|m|·min(L/d², 2/d) and
H0ₙ = Σ 2|m|·min(L/d³, 2/d²) (:mod:`meshfix.trace.march_kernel`), and, where
the Taylor step needs it, the Biot–Savart gradient. The distance bound is
R̃ = min(near edges' exact distance, far G) ≤ dist(x, ∂M). δ adapts to the
ray: ``FAR_FRACTION`` times the gap of its previous evaluation, within
[``FAR_REMAINDER_MIN``, ``FAR_REMAINDER_MAX``]: far from a level a large ε
costs nothing, near one it would (and there the remainder shrinks with the
gap).

**Certificates with Ω known to ±ε.** With ṽ = (Ω̃ − 2π) mod 4π, the true
val = (Ω − 2π) mod 4π lies in [ṽ − ε, ṽ + ε] as long as ṽ − ε > 0 and
ṽ + ε < 4π (no wrap), i.e. gap_lo = min(ṽ, 4π − ṽ) − ε > 0.

- *Harnack* (DESIGN.md §2; R̃ ≤ dist(x, ∂M), so Ω lifts to a harmonic function
  on B(x, R̃), with the same lower bound c = −4πk as on the exact path): ρ(a) = (R/2)|a + 2 − √(a² + 8a)| grows with R and,
  for a₋ = (val + 4πk)/4πk ≥ 1 (target 0), with val; for a₊ = (val + 4πk)/(4π +
  4πk) < 1 (target 4π) it shrinks as val grows. So R̃, ṽ − ε in a₋ and ṽ + ε
  in a₊ give a radius no larger than the true one (the shrunk gap of
  :func:`meshfix.extract.active.harnack_radius` with ``eps``).
- *Lipschitz*: on B(x, fR̃), 0 ≤ f < 1, the near edges' slope is at most
  G0ₙ/(1 − f)² (march_kernel; every near edge has d_e(x) ≥ R̃), and a far node's at most 2A/(G − fR̃)³ ≤
  2A/(G³(1 − fq)³) with q = R̃/G_min ≤ 1 (G ≥ G_min ≥ R̃). So
  sup|∇Ω| ≤ L(f) = G0ₙ/(1 − f)² + F0/(1 − fq)³, F0 = Σ_far 2A/G³, and no level
  is in the ball while fR̃·L(f) < gap_lo. fR̃·L(f) increases with f; the step
  is fR̃ at the root of fR̃·L(f) = gap_lo, found by bisection from below.
- *Taylor* (one-sided, along the unit ray d): with s = ∇Ω(x)·d within ε_g of
  s̃ = ∇̃·d and |d²Ω/dτ²| ≤ M(f) = H0ₙ/(1 − f)³ + HF/(1 − fq)⁴,
  HF = Σ_far 6A/G⁴, on [0, fR̃],

      val(τ) ≥ (ṽ − ε) + (s̃ − ε_g)τ − M(f)τ²/2,
      4π − val(τ) ≥ (4π − ṽ − ε) − (s̃ + ε_g)τ − M(f)τ²/2,

  and the step is the first positive root of either, capped at fR̃, best of
  f = 1/8..7/8 (the exact path's step with ε = ε_g = 0 and no far field).
- *Area-bound skip* (DESIGN.md §3): a node's sphere holds its clusters'
  spheres, so Σ_{j in n} A_j/(|y − c_j| − ρ_j)² ≤ A_n/(|y − c_n| − ρ_n)². A cut
  of the tree (a node is taken whole when G > ``SKIP_OPENING``·ρ_n, clusters
  otherwise) bounds |Ω_C| on B(x, s) by Σ_cut A/(G − s)², and the skip is the
  largest s with the sum below the target, by bisection over the cut.

**Exact where a step may end.** |∇Ω(x)| ≤ 3(val + 4πk)/R (Harnack) and ≤ G0ₙ
+ F0 (above). When gap_lo exceeds ε_tol times the smaller of 3(ṽ + ε + 4πk)/R̃
and G0ₙ + F0 (or ε_tol itself for value termination), the true gap exceeds
ε_tol·|∇Ω| and the termination test cannot pass; when R̃ ≥ ε_tol, neither can
the boundary test. Everywhere else (and where gap_lo < ``EXACT_GAP_RATIO``·ε,
where the far field's error would cost more of the step than the exact sum)
the march evaluates exactly, as on the exact path. Before that, where ε itself
blocks the certificate (ε over ``REFINE_SHARE`` of the gap: many far clusters,
each within δ, can add up), the tree is evaluated again with δ reduced by
``REFINE_FACTOR``, up to ``REFINE_TRIES`` times (a cost choice: every attempt
is certified or discarded on its own).
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from meshfix.winding.edge_tree import walk_tree
from meshfix.winding.kernels import biot_savart, cone_factors, mod_4pi, phase, segment_distances
from meshfix.jit import stamp_callees

FOUR_PI = 4.0 * np.pi
TWO_PI = 2.0 * np.pi

FAR_FRACTION = 0.02
"""A node is far when its remainder bound 3·I2/G⁴ is at most this fraction of the ray's last gap
(measured on spot with 100 hole centres: fewer edge terms than 0.01 or 0.05)."""
FAR_REMAINDER_MIN = 1e-4
"""Lower limit of that per-node remainder (near a level nearly every cluster is exact)."""
FAR_REMAINDER_MAX = 0.1
"""Upper limit of that per-node remainder (also the one of a ray's first evaluation)."""
EXACT_GAP_RATIO = 4.0
"""Where the gap known to ±ε is below this many ε, the step uses the exact sum instead."""
REFINE_SHARE = 0.05
"""Where ε is more than this share of the gap and blocks the certificate, the tree is evaluated again
closer (the per-node remainder does not bound the sum over hundreds of far clusters)."""
REFINE_FACTOR = 0.1
"""Each such re-evaluation takes this times the previous per-node remainder."""
REFINE_TRIES = 2
"""Re-evaluations before the step sums every edge."""
SKIP_OPENING = 2.0
"""The area-bound skip takes a whole node when its sphere is more than this many radii away."""
EPS_MARGIN = 1.0 + 1e-6
"""ε and ε_g are inflated by this factor, a margin against the rounding of the far sums."""
STACK = 128
"""Depth of the traversal stack (a deeper node is evaluated as one leaf, as in edge_tree)."""


class FarFieldPoints(NamedTuple):
    """What one tree evaluation gives at points X (all (k,) float64 unless noted).

    ``omega`` is Ω̃ mod 4π, ``eps`` and ``eps_gradient`` bound the errors of it and of
    ``gradient`` (k, 3); ``distance`` ≤ dist(X, ∂M); ``g0_near``, ``h0_near`` are the near
    edges' slope and curvature sums; ``f0``, ``hf`` the far nodes' 2A/G³ and 6A/G⁴ sums;
    ``g_far`` the smallest far G (inf if none); ``near_edges`` (k,) int64 edges summed exactly;
    ``skip`` the tree's area-bound skip radius.
    """

    omega: np.ndarray
    eps: np.ndarray
    gradient: np.ndarray
    eps_gradient: np.ndarray
    distance: np.ndarray
    g0_near: np.ndarray
    h0_near: np.ndarray
    f0: np.ndarray
    hf: np.ndarray
    g_far: np.ndarray
    near_edges: np.ndarray
    skip: np.ndarray


def tree_arrays(clusters):
    """The kernels' arrays of an :class:`meshfix.winding.edge_tree.EdgeClusters`, as one tuple.

    Rows of clusters and nodes, (c, 18) and (t, 18): centre, radius, unsigned area A, vector
    area a, second moment I2 = ∫ |p − c|² |dA|, first moment M1 = ∫ ν ⊗ (p − c) dA (row-major),
    each about the row's own centre and summed over its cone triangles: a flat triangle with
    corners v_i (relative to c), area α and vector area m·α·ν has ∫ (p − c) dA = α·g (g the
    centroid) and ∫ |p − c|² dA = (α/12)(Σ|v_i|² + |Σv_i|²), the trace of its second moment.
    """
    c = clusters
    S, m = c.S, np.asarray(c.m, dtype=np.float64)
    A, B, Z = S[0:3].T, S[3:6].T, S[6:9].T  # (k, 3) each, edges in cluster order
    cr = 0.5 * np.cross(A - Z, B - Z)
    vec = cr * m[:, None]  # (k, 3)
    area = np.linalg.norm(cr, axis=1) * np.abs(m)  # (k,)

    def moments(lo, hi, ctr):
        a, b, z = A[lo:hi] - ctr, B[lo:hi] - ctr, Z[lo:hi] - ctr
        s = a + b + z
        i2 = (area[lo:hi] / 12.0 * ((a * a).sum(1) + (b * b).sum(1) + (z * z).sum(1) + (s * s).sum(1))).sum()
        m1 = (vec[lo:hi, :, None] * (s / 3.0)[:, None, :]).sum(0)
        return i2 * (1.0 + 1e-12), m1.reshape(9)

    ptr = c.ptr
    rows = []
    for q in range(c.n_clusters):
        i2, m1 = moments(ptr[q], ptr[q + 1], c.centers[q])
        rows.append(np.concatenate([c.centers[q], [c.radii[q], c.areas[q]], c.vecs[q], [i2], m1]))
    nodes = []
    for n in range(len(c.node_lo)):
        i2, m1 = moments(ptr[c.node_lo[n]], ptr[c.node_hi[n]], c.node_center[n])
        nodes.append(np.concatenate([c.node_center[n], [c.node_radius[n], c.node_area[n]], c.node_vec[n], [i2],
                                     m1]))
    CP = np.ascontiguousarray(np.array(rows, dtype=np.float64).reshape(-1, 18))
    NP = np.ascontiguousarray(np.array(nodes, dtype=np.float64).reshape(-1, 18))
    return (np.ascontiguousarray(S, dtype=np.float64), np.ascontiguousarray(m), np.ascontiguousarray(np.abs(m)),
            np.ascontiguousarray(ptr, dtype=np.int64), CP, NP, np.ascontiguousarray(c.node_lo, dtype=np.int64),
            np.ascontiguousarray(c.node_hi, dtype=np.int64), np.ascontiguousarray(c.node_child, dtype=np.int64))


def empty_tree_arrays():
    """Placeholders with the types of :func:`tree_arrays` (the exact path's compiled signature)."""
    f1, i1 = np.zeros(1), np.zeros(1, np.int64)
    return (np.zeros((11, 1)), f1, f1, np.zeros(2, np.int64), np.zeros((1, 18)), np.zeros((1, 18)), i1, i1,
            -np.ones((1, 2), np.int64))


@numba.njit(cache=True)
def tree_scratch(n_clusters, n_nodes, n_edges):  # pragma: no cover - compiled
    """Per-ray scratch: stack, near clusters, the skip cut (G, A), the accumulators of
    :func:`_far_node`, the near edges' factors D, X, U, W, m, squared distances, lengths, |m|, and
    the skip's sum, smallest G and cut size (:func:`tree_skip`)."""
    f = n_edges
    return (np.empty(STACK, np.int64), np.empty(n_clusters, np.int64), np.empty(n_clusters + n_nodes),
            np.empty(n_clusters + n_nodes), np.zeros(9), np.empty(f), np.empty(f), np.empty(f), np.empty(f),
            np.empty(f), np.empty(f), np.empty(f), np.empty(f), np.zeros(3))


@numba.njit(cache=True, inline="always")
def _far_node(x0, x1, x2, P, j, delta, acc):  # pragma: no cover - compiled
    """Add row j of P (:func:`tree_arrays`) to acc if its remainder 3·I2/G⁴ is <= delta.

    acc = [Ω̃ far, ∇Ω̃ far (3), ε, ε_g, F0 = Σ2A/G³, HF = Σ6A/G⁴, min G] (module docstring)."""
    y0, y1, y2 = P[j, 0] - x0, P[j, 1] - x1, P[j, 2] - x2
    dd = y0 * y0 + y1 * y1 + y2 * y2
    d = np.sqrt(dd)
    G = d - P[j, 3]
    if not (G > 0.0):
        return False
    ig = 1.0 / G
    ig2 = ig * ig
    ig4 = ig2 * ig2
    rem = 3.0 * P[j, 8] * ig4
    if rem > delta:
        return False
    A = P[j, 4]
    inv1 = 1.0 / d
    inv2 = inv1 * inv1
    inv3 = inv2 * inv1
    inv5 = inv3 * inv2
    a0, a1, a2 = P[j, 5], P[j, 6], P[j, 7]
    ay = a0 * y0 + a1 * y1 + a2 * y2
    tr = P[j, 9] + P[j, 13] + P[j, 17]
    # M1·y, M1ᵀ·y and yᵀM1y
    my0 = P[j, 9] * y0 + P[j, 10] * y1 + P[j, 11] * y2
    my1 = P[j, 12] * y0 + P[j, 13] * y1 + P[j, 14] * y2
    my2 = P[j, 15] * y0 + P[j, 16] * y1 + P[j, 17] * y2
    ty0 = P[j, 9] * y0 + P[j, 12] * y1 + P[j, 15] * y2
    ty1 = P[j, 10] * y0 + P[j, 13] * y1 + P[j, 16] * y2
    ty2 = P[j, 11] * y0 + P[j, 14] * y1 + P[j, 17] * y2
    yMy = y0 * my0 + y1 * my1 + y2 * my2
    acc[0] += ay * inv3 + tr * inv3 - 3.0 * yMy * inv5
    k5 = 3.0 * ay * inv5
    k7 = 15.0 * yMy * inv5 * inv2
    acc[1] += k5 * y0 - a0 * inv3 + 3.0 * (tr * y0 + my0 + ty0) * inv5 - k7 * y0
    acc[2] += k5 * y1 - a1 * inv3 + 3.0 * (tr * y1 + my1 + ty1) * inv5 - k7 * y1
    acc[3] += k5 * y2 - a2 * inv3 + 3.0 * (tr * y2 + my2 + ty2) * inv5 - k7 * y2
    # rounding: the bounds are inflated by EPS_MARGIN where they are used
    acc[4] += rem
    acc[5] += 4.0 * rem * ig
    acc[6] += 2.0 * A * ig2 * ig
    acc[7] += 6.0 * A * ig4
    acc[8] = min(acc[8], G)
    return True


@numba.njit(cache=True, inline="always")
def _far_node_test(x0, x1, x2, rr, P, j, delta, acc, leaf):  # pragma: no cover - compiled
    """:func:`_far_node` as the far test of :func:`meshfix.winding.edge_tree.walk_tree` (a point: rr = 0)."""
    return _far_node(x0, x1, x2, P, j, delta, acc)


@numba.njit(cache=True, inline="always")
def _skip_cut(x0, x1, x2, rr, P, j, target, acc, leaf):  # pragma: no cover - compiled
    """The far test of :func:`tree_skip`'s walk (:func:`meshfix.winding.edge_tree.walk_tree`): a node
    more than SKIP_OPENING radii away, or a cluster, joins the cut (G, A into acc's gb, ab; the sum,
    the smallest G and the cut's size into its st); a cluster that x reaches, or a sum at the target,
    fails the skip (the sum becomes inf), and after that nothing is opened."""
    gb, ab, st = acc
    if st[0] >= target:
        return True
    d0, d1, d2 = x0 - P[j, 0], x1 - P[j, 1], x2 - P[j, 2]
    g = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - P[j, 3]
    if leaf:
        if not (g > 0.0):
            st[0] = np.inf
            return True
    elif not (g > SKIP_OPENING * P[j, 3]):
        return False
    n = int(st[2])
    gb[n] = g
    ab[n] = P[j, 4]
    st[2] = n + 1
    st[0] += P[j, 4] / (g * g)
    st[1] = min(st[1], g)
    return True


@numba.njit(cache=True)
def tree_skip(x0, x1, x2, CP, NP, lo, hi, child, target, scratch):  # pragma: no cover - compiled
    """Largest s with Σ_cut A/(G − s)² < target over a cut of the tree (0 if x itself fails);
    ``scratch`` is :func:`tree_scratch`."""
    st = scratch[13]
    st[0] = 0.0
    st[1] = np.inf
    st[2] = 0.0
    walk_tree(_skip_cut, x0, x1, x2, 0.0, target, CP, NP, lo, hi, child, scratch[0], scratch[1],
              (scratch[2], scratch[3], st))
    if st[0] >= target:
        return 0.0
    return skip_radius(scratch[2], scratch[3], int(st[2]), st[1], target)


@numba.njit(cache=True, inline="always")
def skip_radius(gb, ab, n, gmin, target):  # pragma: no cover - compiled
    """Largest r in [0, gmin) with Σ_{j < n} ab_j/(gb_j − r)² < target, by bisection to 1e-3
    relative (the caller has checked r = 0): the area-bound skip (DESIGN.md §3) over spheres at
    gaps gb with cone areas ab."""
    lo_r, hi_r = 0.0, gmin
    for _ in range(40):
        r = 0.5 * (lo_r + hi_r)
        t = 0.0
        for j in range(n):
            g = gb[j] - r
            t += ab[j] / (g * g)
        if t < target:
            lo_r = r
        else:
            hi_r = r
        if hi_r - lo_r <= 1e-3 * hi_r:
            break
    return lo_r


@numba.njit(cache=True, inline="always")
def _next_run(near, t, nn):  # pragma: no cover - compiled
    """The run of consecutive clusters q0:q1 that starts at near[t] (neighbours in tree order have
    contiguous edges: one edge range), and the index after it."""
    q0 = near[t]
    q1 = q0 + 1
    t += 1
    while t < nn and near[t] == q1:
        q1 += 1
        t += 1
    return q0, q1, t


@numba.njit(cache=True)
def near_far_point(x0, x1, x2, T, delta, scratch):  # pragma: no cover - compiled
    """Ω̃ mod 4π, R̃, G0ₙ, H0ₙ and the number of near clusters and edges at x; far sums in scratch's acc.

    ``T`` is :func:`tree_arrays`; ``scratch`` is :func:`tree_scratch` (its ``near`` then lists
    the near clusters, for :func:`near_gradient`)."""
    S, m, am, ptr, CP, NP, lo, hi, child = T
    stack, near, _gb, _ab, acc, D, X, U, W, Mn, D2, Ln, Am, _st = scratch
    for j in range(8):
        acc[j] = 0.0
    acc[8] = np.inf
    nn = walk_tree(_far_node_test, x0, x1, x2, 0.0, delta, CP, NP, lo, hi, child, stack, near, acc)
    ne = 0
    own = 0
    t = 0
    while t < nn:
        q0, q1, t = _next_run(near, t, nn)
        lo_e, hi_e = ptr[q0], ptr[q1]
        own += cone_factors(x0, x1, x2, S, m, lo_e, hi_e, D, X, U, W, ne)
        segment_distances(x0, x1, x2, S, lo_e, hi_e, D2, ne)
        for e in range(lo_e, hi_e):
            Mn[ne + e - lo_e] = m[e]
            Ln[ne + e - lo_e] = S[9, e]
            Am[ne + e - lo_e] = am[e]
        ne += hi_e - lo_e
    om = phase(D[:ne], X[:ne], U[:ne], W[:ne], Mn[:ne], own)
    om = mod_4pi(om + acc[0])
    if ne == 0:
        return om, acc[8], 0.0, 0.0, nn, ne
    g0, h0, best = _near_slope_sums(D2[:ne], Ln[:ne], Am[:ne])
    return om, min(np.sqrt(best), acc[8]), g0, h0, nn, ne


@numba.njit(cache=True, inline="always")
def slope_terms(d2, L, am):  # pragma: no cover - compiled
    """One edge's terms |m|·min(L/d², 2/d) of G0 >= |∇Ω| and 2|m|·min(L/d³, 2/d²) of H0 >= ‖∇²Ω‖,
    at squared distance d2 from x (length L, |m| am; :mod:`meshfix.trace.march_kernel`'s
    docstring). Branch-free, so that the loops summing it vectorize."""
    d = np.sqrt(d2)
    g1, g2 = L / d2, 2.0 / d
    h1, h2 = 2.0 * L / (d2 * d), 4.0 / d2
    return am * (g1 if g1 < g2 else g2), am * (h1 if h1 < h2 else h2)


@numba.njit(cache=True, fastmath={"reassoc", "contract"}, error_model="numpy")
def _near_slope_sums(d2, L, am):  # pragma: no cover - compiled
    """G0ₙ, H0ₙ (:func:`slope_terms` summed) and min d² over the near edges."""
    g0 = 0.0
    h0 = 0.0
    best = np.inf
    for e in range(d2.shape[0]):
        g, h = slope_terms(d2[e], L[e], am[e])
        g0 += g
        h0 += h
        best = min(best, d2[e])
    return g0, h0, best


@numba.njit(cache=True)
def near_gradient(x0, x1, x2, T, near, nn):  # pragma: no cover - compiled
    """Biot–Savart ∇Ω over the near clusters' edges (:func:`meshfix.winding.kernels.biot_savart`)."""
    S, m, _am, ptr = T[0], T[1], T[2], T[3]
    g0 = g1 = g2 = 0.0
    t = 0
    while t < nn:
        q0, q1, t = _next_run(near, t, nn)
        g0, g1, g2 = biot_savart(x0, x1, x2, S, m, ptr[q0], ptr[q1], g0, g1, g2)
    return g0, g1, g2


def _points_py(Q, T, target, delta):  # pragma: no cover - compiled
    k = Q.shape[0]
    om, eps, epg, dist = np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k)
    g0, h0, f0, hf, gfar, skip = np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k)
    grad = np.zeros((k, 3))
    ne = np.zeros(k, np.int64)
    for i in numba.prange(k):
        sc = tree_scratch(T[4].shape[0], T[5].shape[0], T[0].shape[1])
        x0, x1, x2 = Q[i, 0], Q[i, 1], Q[i, 2]
        o, R, a, b, nn, n_e = near_far_point(x0, x1, x2, T, delta[i], sc)
        acc = sc[4]
        gx, gy, gz = near_gradient(x0, x1, x2, T, sc[1], nn)
        om[i], dist[i], g0[i], h0[i], ne[i] = o, R, a, b, n_e
        eps[i], epg[i], f0[i], hf[i], gfar[i] = acc[4], acc[5], acc[6], acc[7], acc[8]
        grad[i, 0], grad[i, 1], grad[i, 2] = gx + acc[1], gy + acc[2], gz + acc[3]
        skip[i] = tree_skip(x0, x1, x2, T[4], T[5], T[6], T[7], T[8], target, sc)
    return om, eps, grad, epg, dist, g0, h0, f0, hf, gfar, ne, skip


_points_par = numba.njit(parallel=True, cache=True)(_points_py)


def far_field_points(fn, X, *, far_remainder=FAR_REMAINDER_MAX) -> FarFieldPoints:
    """Evaluate the tree's near/far bounds of a FillSolidAngle at points X (k, 3), as the march does.

    Parameters
    ----------
    fn : FillSolidAngle
        With at least one edge.
    X : (k, 3) float64
    far_remainder : float or (k,) float64
        The per-node remainder δ (the march sets it from the ray's last gap).

    Returns
    -------
    FarFieldPoints

    Example
    -------
    >>> from meshfix import synthetic
    >>> from meshfix.trace import FillSolidAngle
    >>> from meshfix.winding import boundary, singular_edges
    >>> V, F = synthetic.remove_faces(*synthetic.icosphere(3), synthetic.icosphere(1)[0], 0.15)
    >>> fn = FillSolidAngle(boundary(V, *singular_edges(F)))
    >>> ff = far_field_points(fn, [[0.0, 0.0, 1.1]])
    >>> exact = fn.value([[0.0, 0.0, 1.1]])
    >>> bool(abs(ff.omega[0] - exact[0]) <= ff.eps[0] and ff.near_edges[0] < fn.boundary.n_edges)
    True
    """
    X = np.ascontiguousarray(X, dtype=np.float64).reshape(-1, 3)
    delta = np.ascontiguousarray(np.broadcast_to(np.asarray(far_remainder, dtype=np.float64), (len(X),)))
    T = tree_arrays(fn.boundary.clusters)
    return FarFieldPoints(*_points_par(X, T, float(fn.skip_target), delta))


stamp_callees(globals())  # their on-disk caches go stale with the kernels they call in other files
