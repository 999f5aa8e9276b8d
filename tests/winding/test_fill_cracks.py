"""Cracks (opposite collinear boundary edges) cancel in the slope bound, which stays an upper bound."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.winding import boundary, singular_edges
from meshfix.winding.cracks import slope_chain


def t_junctions(V, F, n, rng, *, offset=0.0):
    """Split n faces at the midpoint of one edge each, leaving the neighbour unsplit: n T-junction cracks.

    ``offset`` moves each new vertex off its edge by that fraction of the edge length (a sliver hole).
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    picked = rng.choice(len(F), n, replace=False)
    newV, keep, add = [V], np.ones(len(F), bool), []
    used = set()
    for f in picked:
        a, b, c = F[f]
        if {a, b} & used:
            continue
        used |= {a, b}
        mid = 0.5 * (V[a] + V[b])
        if offset:
            n_ = np.cross(V[b] - V[a], V[c] - V[a])
            mid = mid + offset * np.linalg.norm(V[b] - V[a]) * n_ / np.linalg.norm(n_)
        k = len(V) + len(newV) - 1
        newV.append(mid[None])
        keep[f] = False
        add += [[a, k, c], [k, b, c]]
    return np.concatenate(newV), np.concatenate([F[keep], np.array(add, np.int64).reshape(-1, 3)])


def cracked_sphere(offset=0.0, holes=True):
    V, F = synthetic.icosphere(3)
    V, F = t_junctions(V, F, 60, np.random.default_rng(3), offset=offset)
    if holes:
        V, F = synthetic.with_holes(V, F, n_holes=2, radius=0.3)
    return V, F


def _ball_samples(rng, X, r, n):
    w = rng.normal(size=(len(X), n, 3))
    w /= np.linalg.norm(w, axis=2)[..., None]
    s = np.where(np.arange(n) < n // 2, 1.0, rng.uniform(0, 1, n) ** (1 / 3))  # half on the sphere
    return (X[:, None] + r[:, None, None] * s[None, :, None] * w).reshape(-1, 3)


def _near_edges(b, rng, k, lo, hi):
    e = rng.integers(0, b.n_edges, k)
    on = b.A[e] + rng.uniform(0, 1, (k, 1)) * (b.B[e] - b.A[e])
    u = rng.normal(size=(k, 3))
    return on + 10 ** rng.uniform(lo, hi, (k, 1)) * u / np.linalg.norm(u, axis=1)[:, None]


def _segment_distance(X, A, B):
    e = B - A
    t = np.clip(np.einsum("qki,ki->qk", X[:, None] - A[None], e) / (e * e).sum(1), 0.0, 1.0)
    return np.linalg.norm(X[:, None] - (A[None] + t[..., None] * e[None]), axis=2).min(axis=1)


def test_closed_crack_cancels():
    """a→b→c against c→a on one line: no segment is left, only three slivers of rounding width."""
    A = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.5, 0, 0]])
    B = np.array([[0.5, 0, 0], [0.0, 0, 0], [1.0, 0, 0]])
    c = slope_chain(A, B, np.ones(3))
    assert c.groups == 1 and c.segments.shape == (9, 0) and c.slivers.shape == (10, 3)
    assert (c.slivers[7] < 1e-13).all()


def test_reversed_duplicates_cancel():
    """a→c twice against c→a once (bitwise equal ends): one edge a→c of multiplicity 1 remains."""
    A = np.array([[0.0, 0, 0], [0.0, 0, 0], [2.0, 0, 0]])
    B = np.array([[2.0, 0, 0], [2.0, 0, 0], [0.0, 0, 0]])
    c = slope_chain(A, B, np.ones(3))
    assert c.segments.shape == (9, 1) and c.slivers.shape == (10, 0)
    assert c.segments[6, 0] == 2.0 and c.segments[8, 0] == 1.0


def test_partial_overlap_keeps_the_net_piece():
    """a→c against c→b (b between a and c): the piece a→b of multiplicity 1 remains."""
    A = np.array([[0.0, 0, 0], [2.0, 0, 0]])
    B = np.array([[2.0, 0, 0], [1.0, 0, 0]])
    c = slope_chain(A, B, np.ones(2))
    assert c.groups == 1 and c.segments.shape == (9, 1) and c.slivers.shape == (10, 2)
    np.testing.assert_allclose(c.segments[[0, 3, 6, 8], 0], [0.0, 1.0, 1.0, 1.0], atol=1e-15)


@pytest.mark.parametrize("offset", [0.0, 1e-9, 1e-4])
def test_slope_bound_holds_on_cracked_mesh(offset):
    """On a sphere with 2 holes and ~60 T-junction cracks (exact, or with sliver holes of width
    1e-9 or 1e-4 of the edge), sampled |∇Ω| over balls from 1e-6 to 1 away from the edges never
    exceeds ball_bounds.slope; exact cracks are grouped and cancel."""
    V, F = cracked_sphere(offset)
    b = boundary(V, *singular_edges(F))
    rng = np.random.default_rng(0)
    X = np.concatenate([_near_edges(b, rng, 300, -6, 0), rng.uniform(-1.5, 1.5, (50, 3))])
    d = _segment_distance(X, b.A, b.B)
    r = d * rng.choice([0.3, 0.7, 0.95], len(X))
    bb = b.ball_bounds(X, r)
    np.testing.assert_allclose(bb.distance, d, rtol=1e-9)
    Y = _ball_samples(rng, X, r, 48)
    G = np.linalg.norm(b.gradient(Y), axis=1).reshape(len(X), -1).max(axis=1)
    fin = np.isfinite(bb.slope)
    assert fin.mean() > 0.9
    assert (G[fin] <= bb.slope[fin] * (1 + 1e-9)).all()
    if offset <= 1e-9:
        assert b._slope_chain.groups >= 50


def test_cracks_cancel_in_the_bound():
    """Next to exact cracks, far from the holes, the bound is far below the per-edge one (4/d-like)."""
    V, F = cracked_sphere(0.0, holes=False)
    b = boundary(V, *singular_edges(F))
    rng = np.random.default_rng(1)
    X = _near_edges(b, rng, 200, -3, -2)
    d = _segment_distance(X, b.A, b.B)
    r = 0.5 * d
    L = np.linalg.norm(b.B - b.A, axis=1)
    e = b.B - b.A
    t = np.clip(np.einsum("qki,ki->qk", X[:, None] - b.A[None], e) / (e * e).sum(1), 0, 1)
    g = np.linalg.norm(X[:, None] - (b.A[None] + t[..., None] * e[None]), axis=2) - r[:, None]
    per_edge = (np.abs(b.m) * np.minimum(L / g**2, 2 / g)).sum(axis=1)
    slope = b.ball_bounds(X, r).slope
    assert np.median(slope / per_edge) < 1e-3


def test_same_direction_collinear_edges_are_kept():
    """a→b→c on one line with nothing against it cancels nothing: the edges stay as they are."""
    A = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    B = np.array([[1.0, 0, 0], [3.0, 0, 0]])
    c = slope_chain(A, B, np.ones(2))
    assert c.groups == 0 and c.segments.shape == (9, 2) and c.slivers.shape == (10, 0)
