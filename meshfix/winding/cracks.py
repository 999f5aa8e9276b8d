"""Cracks: opposite collinear boundary edges cancel in the Biot–Savart slope bound.

A T-junction crack (an edge a→c on one side, a→b→c with b on the segment ac on
the other) leaves singular edges that lie on one line in opposite directions.
Their Biot–Savart fields cancel, so Ω is smooth across the crack, but the
per-edge slope bound Σ_e |m_e|·min(L_e/d², 2/d) (:mod:`meshfix.winding.angle_valued`)
adds them up: near a crack it is ~4/d where |∇Ω| is ~0, and no fill
certificate clears the cells around it (thingi10k 52863: all 160 singular
edges are such cracks; 44k of 412k active cells at N = 256 were fill cells).

**The rewrite.** First, edges with bitwise equal ends cancel against their
reverses (their terms are exact opposites: unwelded seams, soups). Then group
edges whose ends lie within ``CRACK_TOLERANCE``·diag of
one line ℓ(s) = a₀ + s·u₀. For an edge p→q of the group let p*, q* be the
projections of p, q on ℓ. As 1-chains,

    p→q = (p→q→q*→p*→p) + (p→p*) + (p*→q*) + (q*→q),

so ∂M = (edges outside groups) + Σ_groups [Σ_e m_e·(p*→q*)] + connectors
(p→p*, q*→q) + sliver loops. On ℓ, Σ_e m_e·(p*→q*) is a piecewise-constant
multiplicity: opposite overlapping edges cancel exactly, and only the pieces
with net ≠ 0 remain (none for a closed crack). Biot–Savart is linear in the
chain, so |∇Ω| is at most the per-segment bound summed over the remaining
pieces, plus per grouped edge: its two connectors, each of length ≤ δ (the
distance of the ends from ℓ) and within δ of [p*, q*], add ≤ 2|m_e|·δ/g²; its
sliver loop bounds the two triangles (p, q, q*), (p, q*, p*) of total area
A ≤ δ(L + δ), and the field of a loop is the gradient of the solid angle of
any surface it bounds, whose kernel n·(p − y)/|p − y|³ has gradient norm
√(1 + 3cos²)/|p − y|³ ≤ 2/|p − y|³, so

    |∇Ω_loop(y)| ≤ 2·|m_e|·A / g³,   g = d(y, [p*, q*]) − δ,

the triangles lying within δ of the segment [p*, q*]. δ is inflated by a few
ulps of the coordinates to cover the rounding of p*, q*. A ball that reaches a
true edge reaches its sliver's δ-neighbourhood too, so its bound stays inf.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CRACK_TOLERANCE = 1e-9
"""Edges whose ends lie within this fraction of the boundary's diagonal of one line are grouped."""

ROUNDING_ULPS = 16.0
"""δ is inflated by this many ulps of the largest coordinate (rounding of the projections)."""


@dataclass(frozen=True)
class SlopeChain:
    """∂M rewritten for the slope bound, as rows for the compiled kernels.

    Attributes
    ----------
    segments : (9, n) float64
        Rows ax, ay, az, bx, by, bz, L, 1/L² (0 if L = 0), |m|: segments each bounded by
        |m|·min(L/d², 2/d).
    slivers : (10, s) float64
        Rows p*x, p*y, p*z, q*x, q*y, q*z, 1/|q* − p*|², δ, 2·|m|·A, 2·|m|·δ: a sliver loop and
        the edge's two connectors, bounded by 2|m|A/g³ + 2|m|δ/g², g = d − δ with d the distance
        to the segment [p*, q*].
    groups : int
        Lines on which edges cancelled.
    """

    segments: np.ndarray
    slivers: np.ndarray
    groups: int


def slope_chain(A, B, m, *, tol: float = CRACK_TOLERANCE) -> SlopeChain:
    """Rewrite singular edges a→b (multiplicity m) so that opposite collinear edges cancel.

    Parameters
    ----------
    A, B : (k, 3) float64
        Edge ends.
    m : (k,) float64
        Multiplicities.
    tol : float
        Grouping tolerance, a fraction of the bounding-box diagonal of the edges.

    Returns
    -------
    SlopeChain

    Example
    -------
    >>> A = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.5, 0, 0]])
    >>> B = np.array([[0.5, 0, 0], [0.0, 0, 0], [1.0, 0, 0]])
    >>> c = slope_chain(A, B, np.ones(3))          # a→b→c against c→a: a closed crack
    >>> c.groups, c.segments.shape[1], c.slivers.shape[1]
    (1, 0, 3)
    """
    A = np.asarray(A, dtype=np.float64).reshape(-1, 3)
    B = np.asarray(B, dtype=np.float64).reshape(-1, 3)
    m = np.asarray(m, dtype=np.float64).reshape(-1)
    A, B, m = _cancel_reversed(A, B, m)
    k = len(A)
    L = np.linalg.norm(B - A, axis=1)
    keep = np.ones(k, bool)
    seg_rows, sliver_rows = [], []
    groups = 0
    if k >= 2:
        P = np.concatenate([A, B])
        diag = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
        eps = ROUNDING_ULPS * np.finfo(float).eps * float(np.abs(P).max())
        for g in _line_groups(A, B, L, tol * diag):
            got = _cancel_on_line(A[g], B[g], m[g], L[g], 8.0 * tol * diag, eps)
            if got is None:
                continue
            pieces, slivers = got
            keep[g] = False
            groups += 1
            seg_rows.append(pieces)
            sliver_rows.append(slivers)
    own = np.concatenate([A[keep].T, B[keep].T, [L[keep], _inv_sq(L[keep]), np.abs(m[keep])]])
    segments = np.concatenate([own, *seg_rows], axis=1) if seg_rows else own
    slivers = np.concatenate(sliver_rows, axis=1) if sliver_rows else np.zeros((10, 0))
    return SlopeChain(segments=np.ascontiguousarray(segments), slivers=np.ascontiguousarray(slivers),
                      groups=groups)


def _cancel_reversed(A, B, m):
    """Sum the multiplicities of edges with bitwise equal ends (a→b counting against b→a) and drop
    those that cancel: their Biot–Savart terms are exact opposites (unwelded seams, soups)."""
    if len(A) == 0:
        return A, B, m
    first = np.argmax(A != B, axis=1)
    rows = np.arange(len(A))
    fwd = A[rows, first] < B[rows, first]  # a lexicographic order of the two ends
    key = np.where(fwd[:, None], np.concatenate([A, B], 1), np.concatenate([B, A], 1))
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    net = np.round(np.bincount(inv.reshape(-1), weights=np.where(fwd, m, -m), minlength=len(uniq)), 9)
    live = net != 0
    uniq, net = uniq[live], net[live]
    lo, hi = uniq[:, :3], uniq[:, 3:]
    return np.where((net > 0)[:, None], lo, hi), np.where((net > 0)[:, None], hi, lo), np.abs(net)


def _inv_sq(L):
    return np.divide(1.0, L * L, out=np.zeros_like(L), where=L > 0)


def _line_groups(A, B, L, tol):
    """Index arrays of >= 2 edges that may share a line: near-equal directions (up to sign) and feet."""
    ok = np.flatnonzero(L > 0)
    if len(ok) < 2 or not tol > 0:
        return []
    u = (B[ok] - A[ok]) / L[ok, None]
    big = np.argmax(np.abs(u), axis=1)
    u *= np.sign(u[np.arange(len(u)), big])[:, None]  # one orientation per line
    o = 0.5 * (A.min(axis=0) + A.max(axis=0))
    w = A[ok] - o
    foot = w - (w * u).sum(axis=1)[:, None] * u  # point of the line nearest o
    scale = float(np.linalg.norm(A.max(axis=0) - A.min(axis=0))) + tol
    feat = np.concatenate([u * scale, foot], axis=1)
    # here: scipy.spatial and scipy.sparse cost 0.1-0.3 s to import, and most paths need none
    import scipy.sparse
    import scipy.sparse.csgraph
    from scipy.spatial import cKDTree

    pairs = cKDTree(feat).query_pairs(4.0 * tol, output_type="ndarray")
    if len(pairs) == 0:
        return []
    n = len(ok)
    graph = scipy.sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    count, label = scipy.sparse.csgraph.connected_components(graph, directed=False)
    sizes = np.bincount(label, minlength=count)
    return [ok[label == c] for c in np.flatnonzero(sizes >= 2)]


def _cancel_on_line(A, B, m, L, max_dev, eps):
    """Net pieces (9, n) and slivers (10, s) of edges on one line; None if they are not collinear
    or do not cancel."""
    ref = int(np.argmax(L))
    a0 = A[ref]
    u0 = (B[ref] - A[ref]) / L[ref]
    sa, sb = (A - a0) @ u0, (B - a0) @ u0
    Pa, Pb = a0 + sa[:, None] * u0, a0 + sb[:, None] * u0  # projections on the line
    da, db = np.linalg.norm(A - Pa, axis=1), np.linalg.norm(B - Pb, axis=1)
    if max(da.max(), db.max()) > max_dev:
        return None
    # net multiplicity along the line: +m on [sa, sb] for an edge running forward, −m backward
    lo, hi = np.minimum(sa, sb), np.maximum(sa, sb)
    sigma = m * np.sign(sb - sa)
    s = np.unique(np.concatenate([lo, hi]))
    dens = np.zeros(len(s))
    np.add.at(dens, np.searchsorted(s, lo), sigma)
    np.add.at(dens, np.searchsorted(s, hi), -sigma)
    net = np.round(np.cumsum(dens)[:-1], 9)  # on [s_i, s_{i+1}]; multiplicities are integers
    rows = []
    i = 0
    while i < len(net):  # merge runs of equal net multiplicity into one segment
        j = i
        while j + 1 < len(net) and net[j + 1] == net[i]:
            j += 1
        if net[i] != 0:
            rows.append((s[i], s[j + 1], abs(net[i])))
        i = j + 1
    if sum(abs(b - a) * w for a, b, w in rows) >= (1.0 - 1e-3) * float(np.abs(m) @ L):
        return None  # nothing cancels (e.g. consecutive edges running the same way): keep the edges
    if rows:
        r = np.array(rows)
        p, q = a0 + r[:, :1] * u0, a0 + r[:, 1:2] * u0
        ln = r[:, 1] - r[:, 0]
        pieces = np.concatenate([p.T, q.T, [ln, _inv_sq(ln), r[:, 2]]])
    else:
        pieces = np.zeros((9, 0))
    delta = np.maximum(da, db) + 3.0 * eps
    ls = np.abs(sb - sa)
    area = delta * (L + delta)  # the two triangles of the sliver loop (module docstring)
    am = np.abs(m)
    # each edge's two connectors (length <= δ, within δ of [p*, q*]) go with its sliver: 2|m|δ/g²
    slivers = np.concatenate([Pa.T, Pb.T, [_inv_sq(ls), delta, 2.0 * am * area, 2.0 * am * delta]])
    return pieces, slivers
