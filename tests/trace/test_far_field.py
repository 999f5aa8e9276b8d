"""The fill tracer's tree certificates (meshfix.trace.far_field) on meshes with many holes."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.trace import KIND_FILL, REASON_LEVEL, FillSolidAngle, MeshTracer
from meshfix.trace.camera import orbit_camera
from meshfix.trace.far_field import far_field_points, tree_arrays
from meshfix.trace.march_kernel import fill_points, march_fill
from meshfix.trace.harnack import clip_to_box
from meshfix.trace.steps import harnack_radius_within, lipschitz_step_far, taylor_step_far
from meshfix.winding import boundary, singular_edges

FOUR_PI = 4 * np.pi
TWO_PI = 2 * np.pi
AGREE_TOL = 1e-4  # of the diagonal


def _holey(kind):
    """A sphere with 40 holes (centres evenly spread) or a torus with 37 (random centres)."""
    if kind == "sphere":
        i = np.arange(40) + 0.5
        z = 1 - 2 * i / 40
        th = np.pi * (1 + 5**0.5) * i
        c = np.stack([np.sqrt(1 - z * z) * np.cos(th), np.sqrt(1 - z * z) * np.sin(th), z], 1)
        return synthetic.remove_faces(*synthetic.icosphere(3), c, 0.13)
    V, F = synthetic.torus(n_major=72, n_minor=24)
    return synthetic.remove_faces(V, F, V[np.random.default_rng(11).choice(len(V), 50, replace=False)], 0.09)


@pytest.fixture(scope="module", params=["sphere", "torus"])
def holey(request):
    V, F = _holey(request.param)
    b = boundary(V, *singular_edges(F))
    assert b.n_loops >= 30
    return V, F, FillSolidAngle(b)


def _points(fn, rng, k):
    """Points at distances 1e-4 .. 1 (of the curves' box) from random points of the curves, and in the box."""
    b = fn.boundary
    e = rng.integers(0, b.n_edges, k)
    on = b.A[e] + rng.uniform(0, 1, (k, 1)) * (b.B[e] - b.A[e])
    diag = np.linalg.norm(np.ptp(fn.curve_bounds, axis=0))
    u = rng.normal(size=(k, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    lo, hi = fn.curve_bounds
    return np.concatenate([on + diag * 10 ** rng.uniform(-4, 0, (k, 1)) * u, rng.uniform(lo - 0.2, hi + 0.2, (k, 3))])


def _wrap(a):
    """a mod 4π into (−2π, 2π]."""
    return a - FOUR_PI * np.round(a / FOUR_PI)


@pytest.mark.parametrize("delta", [1e-3, 0.03, 0.1])
def test_far_field_values_within_their_certified_errors(holey, delta):
    """|Ω̃ − Ω| <= ε (mod 4π), |∇̃ − ∇Ω| <= ε_g, R̃ <= dist(x, ∂M), |∇Ω| <= G0ₙ + F0; the far field is used."""
    _V, _F, fn = holey
    X = _points(fn, np.random.default_rng(0), 3000)
    ff = far_field_points(fn, X, far_remainder=delta)
    om, R, _r, _g0, _h0, _rt = fill_points(fn, X)
    G = fn.gradient(X)
    assert (np.abs(_wrap(ff.omega - om)) <= ff.eps + 1e-9).all()
    assert (np.linalg.norm(ff.gradient - G, axis=1) <= ff.eps_gradient * (1 + 1e-9) + 1e-9).all()
    assert (ff.distance <= R * (1 + 1e-12)).all()
    assert (np.linalg.norm(G, axis=1) <= (ff.g0_near + ff.f0) * (1 + 1e-9)).all()
    # the tree does its job: most points sum only a fraction of the edges, and ε stays below δ·nodes
    assert np.median(ff.near_edges) < 0.5 * fn.boundary.n_edges
    assert (ff.eps > 0).mean() > 0.5


def _ball(rng, x, r, n):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    s = np.where(np.arange(n) < n // 2, 1.0, rng.uniform(0, 1, n) ** (1 / 3))
    return x + r * s[:, None] * u


def test_far_field_ball_slope_and_curvature_bounds(holey):
    """On B(x, fR̃): |∇Ω| <= G0ₙ/(1 − f)² + F0/(1 − fq)³ and ‖∇²Ω‖ <= H0ₙ/(1 − f)³ + HF/(1 − fq)⁴ (sampled)."""
    _V, _F, fn = holey
    rng = np.random.default_rng(1)
    X = _points(fn, rng, 150)
    ff = far_field_points(fn, X, far_remainder=0.1)
    R = ff.distance
    q = np.where(np.isfinite(ff.g_far), R / ff.g_far, 0.0)
    for f in (0.25, 0.5, 0.9):
        Y = np.concatenate([_ball(rng, x, f * r, 32) for x, r in zip(X, R)])
        g = np.linalg.norm(fn.gradient(Y), axis=1).reshape(len(X), 32).max(axis=1)
        assert (g <= (ff.g0_near / (1 - f) ** 2 + ff.f0 / (1 - f * q) ** 3) * (1 + 1e-6)).all()
        h = 1e-5 * np.repeat((1 - f) * R, 32)
        H = np.stack([(fn.gradient(Y + h[:, None] * e) - fn.gradient(Y - h[:, None] * e)) / (2 * h[:, None])
                      for e in np.eye(3)], axis=2)
        norm = np.linalg.norm(H, ord=2, axis=(1, 2)).reshape(len(X), 32).max(axis=1)
        assert (norm <= (ff.h0_near / (1 - f) ** 3 + ff.hf / (1 - f * q) ** 4) * (1 + 1e-4)).all()


def test_tree_steps_cross_no_level(holey):
    """The skip ball, the Harnack and Lipschitz balls and the Taylor segment with Ω known to ±ε hold no
    level: Ω mod 4π sampled densely on them never reaches 2π (gap stays > 0); each is not vacuous."""
    _V, _F, fn = holey
    rng = np.random.default_rng(2)
    X = _points(fn, rng, 400)
    ff = far_field_points(fn, X, far_remainder=0.1)
    val = np.mod(ff.omega - TWO_PI, FOUR_PI)
    gap_lo = np.minimum(val, FOUR_PI - val) - ff.eps
    ok = gap_lo > 0
    X, ff, val, gap_lo = X[ok], type(ff)(*(a[ok] for a in ff)), val[ok], gap_lo[ok]
    R = ff.distance
    q = np.where(np.isfinite(ff.g_far), R / ff.g_far, 0.0)
    D = rng.normal(size=X.shape)
    D /= np.linalg.norm(D, axis=1)[:, None]
    s = np.einsum("ij,ij->i", ff.gradient, D)
    radii = {
        "skip": ff.skip,
        "harnack": np.array([harnack_radius_within(r, v, e, FOUR_PI) for r, v, e in zip(R, val, ff.eps)]),
        "lipschitz": np.array([lipschitz_step_far(r, g, a, b, qq) for r, g, a, b, qq in zip(R, gap_lo, ff.g0_near, ff.f0, q)]),
    }
    exact = np.mod(fn.value(X) - TWO_PI, FOUR_PI)
    for name, r in radii.items():
        live = r > 0
        assert live.mean() > 0.3, name
        Y = np.concatenate([_ball(rng, x, rr, 64) for x, rr in zip(X[live], r[live])])
        vy = np.mod(fn.value(Y) - TWO_PI, FOUR_PI).reshape(-1, 64)
        # continuous change from the centre's exact value that stays inside (0, 4π)
        dv = _wrap(vy - exact[live][:, None])
        assert ((exact[live][:, None] + dv > 0) & (exact[live][:, None] + dv < FOUR_PI)).all(), name
    near = np.minimum(val, FOUR_PI - val) < np.pi
    rt = np.array([taylor_step_far(r, v - e, FOUR_PI - v - e, sl - es, sl + es, h, hf, qq) for r, v, e, sl, es, h, hf, qq
                   in zip(R, val, ff.eps, s, ff.eps_gradient, ff.h0_near, ff.hf, q)])
    live = near & (rt > 0)
    assert live.sum() > 30
    t = np.linspace(0, 1, 300)
    Y = X[live, None] + (rt[live, None] * t)[:, :, None] * D[live, None]
    vy = np.mod(fn.value(Y.reshape(-1, 3)) - TWO_PI, FOUR_PI).reshape(live.sum(), len(t))
    vy[:, 0] = exact[live]
    un = np.unwrap(vy, period=FOUR_PI, axis=1)
    assert ((un > 0) & (un < FOUR_PI)).all()


EXACT_BAND = 0.1
"""Samples whose fast w is within this of 1/2 are evaluated with the exact w (the fast one's error
is about 1e-3, so elsewhere its side of 1/2 is the exact one's)."""


def _exact_first_crossing(V, F, origins, directions, t0, t1, samples):
    """First crossing of w = 1/2 on [t0, t1] with libigl's exact w: dense samples, then 40 bisections.

    The side of 1/2 of every sample is the exact w's: libigl's fast w decides it where it is
    farther than EXACT_BAND from 1/2, the exact w everywhere else (a tenth of the cost of the
    exact w at every sample, the same inside/outside)."""
    import igl

    ts = t0[:, None] + np.linspace(0, 1, samples)[None, :] * (t1 - t0)[:, None]  # (k, s)
    X = (origins[:, None] + ts[:, :, None] * directions[:, None]).reshape(-1, 3)
    w = np.asarray(igl.fast_winding_number(V, F, X), dtype=float).reshape(-1)
    near = np.abs(w - 0.5) <= EXACT_BAND
    w[near] = np.asarray(igl.winding_number(V, F, X[near])).reshape(-1)
    inside = (w > 0.5).reshape(len(origins), samples)
    cross = inside[:, 1:] != inside[:, :-1]
    t = np.full(len(origins), np.inf)
    rows = np.flatnonzero(cross.any(axis=1))
    j = np.argmax(cross[rows], axis=1)
    ta, tb, ina = ts[rows, j], ts[rows, j + 1], inside[rows, j]
    for _ in range(40):
        tm = 0.5 * (ta + tb)
        same = (np.asarray(igl.winding_number(V, F, origins[rows] + tm[:, None] * directions[rows])) > 0.5) == ina
        ta, tb = np.where(same, tm, ta), np.where(same, tb, tm)
    t[rows] = 0.5 * (ta + tb)
    return t


def _rays(V, b, rng):
    """Camera rays plus rays aimed just past random points of the hole rims."""
    lo, hi = V.min(axis=0), V.max(axis=0)
    diag = np.linalg.norm(hi - lo)
    o1, d1 = orbit_camera(np.stack([lo, hi]), size=(20, 15), view=(30, 20)).rays()
    k = 200
    e = rng.integers(0, b.n_edges, k)
    target = b.A[e] + rng.uniform(0, 1, (k, 1)) * (b.B[e] - b.A[e]) + rng.normal(size=(k, 3)) * 0.01 * diag
    u = rng.normal(size=(k, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    return np.concatenate([o1, target + diag * u]), np.concatenate([d1, -u])


def test_tree_hits_agree_with_exact_path_and_brute_force(holey):
    """trace_mesh with the tree (default) and with every edge summed find the same surfaces; both
    agree with libigl's exact first crossing; every fill hit passes |Ω − 2π| <= ε|∇Ω| with the exact
    Ω and ∇Ω; the tree misses no crossing (none lies before its hit) and sums far fewer edges."""
    V, F, fn = holey
    rng = np.random.default_rng(3)
    origins, directions = _rays(V, fn.boundary, rng)
    diag = np.linalg.norm(V.max(axis=0) - V.min(axis=0))
    tree = MeshTracer(V, F)
    exact = MeshTracer(V, F, far_field=False)
    ht = tree.trace(origins, directions)
    he = exact.trace(origins, directions)
    assert (ht.kind == KIND_FILL).sum() >= 30  # fills are exercised (38-54 hits; numpy 1.24's trig makes 38)
    assert (ht.kind == he.kind).mean() >= 0.99
    both = ht.hit & he.hit
    assert (np.abs(ht.t[both] - he.t[both]) <= AGREE_TOL * diag).mean() >= 0.99
    # hits lie on the level with the exact Ω and ∇Ω
    fill = (ht.kind == KIND_FILL) & (ht.reason == REASON_LEVEL)
    val = np.mod(fn.value(ht.position[fill]) - TWO_PI, FOUR_PI)
    gap = np.minimum(val, FOUR_PI - val)
    assert (gap <= tree.eps_abs * np.linalg.norm(fn.gradient(ht.position[fill]), axis=1) * (1 + 1e-9)).all()
    # against brute force (exact w) on each ray's chord of the (padded) box
    lo, hi = V.min(axis=0) - 1e-3 * diag, V.max(axis=0) + 1e-3 * diag
    t0, t1 = clip_to_box(origins, directions, lo, hi)
    t0, t1 = np.where(t1 > t0, t0, 0.0), np.where(t1 > t0, t1, 0.0)
    t_ref = _exact_first_crossing(V, F, origins, directions, t0, t1, 1200)
    ref = np.isfinite(t_ref)
    for h in (ht, he):
        ok = h.hit == ref
        bb = h.hit & ref
        ok[bb] &= np.abs(h.t[bb] - t_ref[bb]) <= AGREE_TOL * diag
        assert ok.mean() >= 0.99
    # first hit: no ray misses a crossing the sampled exact w finds, and none lies before the tree's hit
    assert (ref & ~ht.hit).sum() == 0
    bb = ht.hit & ref
    assert (t_ref[bb] >= ht.t[bb] - AGREE_TOL * diag).all()
    # and the tree does the work it should: a fraction of the edge terms
    b = tree.boundary
    kw = dict(eps=tree.eps_abs, skip_min=tree.tracer.skip_min, safety=1.0, max_steps=2000, overstep=True,
              gradient_termination=True)
    on = march_fill(tree.fill, origins, directions, t0, t1, far_field=True, **kw)
    off = march_fill(tree.fill, origins, directions, t0, t1, far_field=False, **kw)
    assert on.edge_terms.sum() < 0.5 * off.edge_terms.sum()
    assert on.exact_steps.sum() < 0.2 * off.exact_steps.sum()
    assert (np.isfinite(on.t) == np.isfinite(off.t)).mean() >= 0.99
    assert b.clusters.n_clusters >= 20


def test_tree_arrays_moments_match_the_cone_triangles(holey):
    """Each cluster row's vector area, I2 = ∫|p − c|²|dA| and M1 = ∫ν⊗(p − c) dA equal a quadrature
    over its cone triangles; a node's I2 holds the sum of its clusters' (a node's sphere holds them)."""
    _V, _F, fn = holey
    c = fn.boundary.clusters
    CP, NP = tree_arrays(c)[4:6]
    S = c.S
    rng = np.random.default_rng(4)
    for q in rng.choice(c.n_clusters, 5, replace=False):
        e = slice(c.ptr[q], c.ptr[q + 1])
        A, B, Z, m = S[0:3, e].T, S[3:6, e].T, S[6:9, e].T, c.m[e]
        # 6-point rule on each triangle is exact for quadratics
        w = np.array([0.1099517436553219] * 3 + [0.2233815896780115] * 3)
        bc = np.array([[0.8168475729804585, 0.0915762135097707, 0.0915762135097707],
                       [0.0915762135097707, 0.8168475729804585, 0.0915762135097707],
                       [0.0915762135097707, 0.0915762135097707, 0.8168475729804585],
                       [0.1081030181680702, 0.4459484909159649, 0.4459484909159649],
                       [0.4459484909159649, 0.1081030181680702, 0.4459484909159649],
                       [0.4459484909159649, 0.4459484909159649, 0.1081030181680702]])
        P = bc[None, :, 0, None] * A[:, None] + bc[None, :, 1, None] * B[:, None] + bc[None, :, 2, None] * Z[:, None]
        cr = 0.5 * np.cross(A - Z, B - Z)
        area = np.linalg.norm(cr, axis=1)
        u = P - CP[q, :3]
        i2 = (np.abs(m) * area * (w * (u * u).sum(2)).sum(1)).sum()
        m1 = np.einsum("k,ki,kj->ij", m, cr, (w[None, :, None] * u).sum(1))
        np.testing.assert_allclose(CP[q, 5:8], (cr * m[:, None]).sum(0), atol=1e-12)
        np.testing.assert_allclose(CP[q, 8], i2, rtol=1e-9)
        np.testing.assert_allclose(CP[q, 9:].reshape(3, 3), m1, atol=1e-12)
    assert (NP[0, 4] >= CP[:, 4].sum() * (1 - 1e-12))
