"""The Biot–Savart Lipschitz step of the fill tracer (meshfix.trace.march_kernel) is certified."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.io import read_mesh
from meshfix.trace import FillSolidAngle, harnack_trace, polygon_solid_angle, trace_mesh
from meshfix.trace.baselines import brute_force_mesh, brute_force_trace
from meshfix.trace.camera import orbit_camera
from meshfix.trace.march_kernel import _edge_gradient, fill_points
from meshfix.winding import boundary, singular_edges
from tests.conftest import shared_mesh

AGREE_FRACTION = 0.995
AGREE_TOL = 1e-4  # of the scene diagonal
FOUR_PI = 4 * np.pi
BUNNY = "broken/stanford_bunny_res1_holes.obj"


def _holey_sphere_fill():
    V, F = synthetic.remove_faces(*synthetic.icosphere(3), [[1, 0, 0], [0, 0, 1]], 0.4)
    return FillSolidAngle(boundary(V, *singular_edges(F)))


def _wavy_loops():
    th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    a = np.stack([np.cos(th), np.sin(th), 0.4 * np.sin(3 * th)], 1)
    b = np.stack([0.3 * np.cos(th) + 0.2, 0.3 * np.sin(th), 0.25 + 0.1 * np.cos(2 * th)], 1)[::-1]
    return polygon_solid_angle([a, b])


FILLS = {"holey sphere": _holey_sphere_fill, "two polygon loops": _wavy_loops}


def _near_curve_points(fn, rng, k):
    """Points at distances 1e-4 .. 1 (relative to the curves' box) from random points of the curves."""
    b = fn.boundary
    e = rng.integers(0, b.n_edges, k)
    on = b.A[e] + rng.uniform(0, 1, (k, 1)) * (b.B[e] - b.A[e])
    diag = np.linalg.norm(np.ptp(fn.curve_bounds, axis=0))
    u = rng.normal(size=(k, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    return on + diag * 10 ** rng.uniform(-4, 0, (k, 1)) * u


def _ball_samples(rng, x, r, n):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    # half of the samples on the sphere, where the bound is tightest
    s = np.where(np.arange(n) < n // 2, 1.0, rng.uniform(0, 1, n) ** (1 / 3))
    return x + r * s[:, None] * u


def _segment_gradient(Y, A, B, m):
    """The tracer's Biot–Savart term of one segment A→B with multiplicity m, at points Y."""
    L = np.linalg.norm(B - A, axis=1)
    S = np.ascontiguousarray(np.concatenate([A.T, B.T, A.T, [L, 1.0 / L**2]]))  # Boundary._soa's rows
    return np.array([_edge_gradient(y[0], y[1], y[2], S, np.array([m])) for y in Y])


def test_edge_bound_covers_the_biot_savart_term():
    """For one segment, |m ∫ dl × (p−y)/|p−y|³| <= |m|·min(L/d², 2/d), d = distance to the segment.

    Points are placed with the foot of their perpendicular inside and outside the segment, near and far.
    """
    rng = np.random.default_rng(0)
    A, B = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])
    Y = np.concatenate([rng.uniform(-2, 3, (20000, 3)), rng.uniform(-0.01, 1.01, (5000, 3)) * [1, 1e-3, 1e-3]])
    u = np.clip(Y[:, 0], 0, 1)
    d = np.linalg.norm(Y - np.stack([u, 0 * u, 0 * u], 1), axis=1)
    h = np.linalg.norm(Y[:, 1:], axis=1)  # distance to the line
    # the closed form (cos α₂ − cos α₁)/h of the integral, evaluated without cancellation
    exact = np.abs((1 - Y[:, 0]) / np.linalg.norm(Y - B, axis=1) + Y[:, 0] / np.linalg.norm(Y, axis=1)) / h
    for m in (1.0, -2.0):
        G = np.linalg.norm(_segment_gradient(Y, A, B, m), axis=1)
        # the library's Biot–Savart term is that integral (up to its rounding next to the segment)
        np.testing.assert_allclose(G, abs(m) * exact, rtol=1e-6)
        bound = abs(m) * np.minimum(1.0 / d**2, 2.0 / d)
        assert (abs(m) * exact <= bound * (1 + 1e-12)).all()
        # and the bound is nearly attained somewhere (it is not vacuous)
        assert (abs(m) * exact / bound).max() > 0.9


@pytest.mark.parametrize("name", sorted(FILLS))
def test_gradient_bound_holds_on_sampled_balls(name):
    """sup of |∇Ω| sampled in B(x, fR) never exceeds G0/(1 − f)², G0 >= |∇Ω(x)|; points near and far."""
    fn = FILLS[name]()
    rng = np.random.default_rng(1)
    X = _near_curve_points(fn, rng, 300)
    _f, R = fn.value_radius(X)
    _r, G0 = fn.lipschitz_radius(X)
    # 1e-6: the gradient formula's own rounding next to the curves (see the edge test)
    assert (np.linalg.norm(fn.gradient(X), axis=1) <= G0 * (1 + 1e-6)).all()
    for f in (0.125, 0.5, 0.75, 0.9):
        Y = np.concatenate([_ball_samples(rng, x, f * r, 64) for x, r in zip(X, R)])
        G = np.linalg.norm(fn.gradient(Y), axis=1).reshape(len(X), 64).max(axis=1)
        assert (G <= G0 / (1 - f) ** 2 * (1 + 1e-6)).all()


def test_edge_hessian_bound_covers_the_biot_savart_derivative():
    """For one segment, ‖∇(Biot–Savart term)‖₂ <= 2|m|·min(L/d³, 2/d²) (finite differences), near and far."""
    rng = np.random.default_rng(5)
    A, B = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])
    Y = np.concatenate([rng.uniform(-2, 3, (400, 3)), rng.uniform(-0.01, 1.01, (200, 3)) * [1, 1e-2, 1e-2]])
    u = np.clip(Y[:, 0], 0, 1)
    d = np.linalg.norm(Y - np.stack([u, 0 * u, 0 * u], 1), axis=1)
    h = 1e-5 * d
    ratio = []
    for m in (1.0, -2.0):
        H = np.stack([(_segment_gradient(Y + h[:, None] * e, A, B, m) - _segment_gradient(Y - h[:, None] * e, A, B, m))
                      / (2 * h[:, None]) for e in np.eye(3)], axis=2)
        norm = np.linalg.norm(H, ord=2, axis=(1, 2))
        bound = 2 * abs(m) * np.minimum(1.0 / d**3, 2.0 / d**2)
        ratio.append(norm / bound)
    ratio = np.concatenate(ratio)
    assert ratio.max() <= 1 + 1e-4  # finite differences are good to ~1e-8 here
    assert ratio.max() > 0.5  # and the bound is not vacuous


@pytest.mark.parametrize("name", sorted(FILLS))
def test_hessian_bound_holds_on_sampled_balls(name):
    """‖∇²Ω‖₂ sampled in B(x, fR) (finite differences of ∇Ω) never exceeds H0/(1 − f)³."""
    fn = FILLS[name]()
    rng = np.random.default_rng(6)
    X = _near_curve_points(fn, rng, 150)
    _om, R, _r, _g, H0, _rt = fill_points(fn, X)
    for f in (0.0, 0.5, 0.9):
        Y = np.concatenate([_ball_samples(rng, x, f * r, 16) for x, r in zip(X, R)])
        h = 1e-5 * np.repeat((1 - f) * R, 16)
        H = np.stack([(fn.gradient(Y + h[:, None] * e) - fn.gradient(Y - h[:, None] * e)) / (2 * h[:, None])
                      for e in np.eye(3)], axis=2)
        norm = np.linalg.norm(H, ord=2, axis=(1, 2)).reshape(len(X), 16).max(axis=1)
        assert (norm <= H0 / (1 - f) ** 3 * (1 + 1e-4)).all()


@pytest.mark.parametrize("name", sorted(FILLS))
def test_taylor_step_crosses_no_level(name):
    """Along the certified second-order step, Ω (unwrapped from dense samples) stays strictly inside (0, 4π)."""
    fn = FILLS[name]()
    rng = np.random.default_rng(7)
    X = _near_curve_points(fn, rng, 600)
    D = rng.normal(size=X.shape)
    D /= np.linalg.norm(D, axis=1)[:, None]
    val = np.mod(fn.value(X) - 2 * np.pi, FOUR_PI)
    near = np.minimum(val, FOUR_PI - val) < np.pi  # where the tracer takes this step
    X, D, val = X[near], D[near], val[near]
    r = fn.taylor_radius(X, D)
    r_lip, _G0 = fn.lipschitz_radius(X)
    assert len(X) > 100 and (r > 0).all()
    s = np.linspace(0, 1, 400)
    Y = X[:, None] + (r[:, None] * s)[:, :, None] * D[:, None]
    vy = np.mod(fn.value(Y.reshape(-1, 3)) - 2 * np.pi, FOUR_PI).reshape(len(X), len(s))
    vy[:, 0] = val
    unwrapped = np.unwrap(vy, period=FOUR_PI, axis=1)
    assert (unwrapped > 0).all() and (unwrapped < FOUR_PI).all()
    # and it is the useful one where the ray heads for the level: longer than the Lipschitz ball
    assert np.median(r / r_lip) > 1.0


@pytest.mark.parametrize("name", sorted(FILLS))
def test_lipschitz_ball_holds_no_fill(name):
    """Ω mod 4π stays strictly between its targets (val in (0, 4π)) on the certified ball, sampled densely."""
    fn = FILLS[name]()
    rng = np.random.default_rng(2)
    X = _near_curve_points(fn, rng, 400)
    val = np.mod(fn.value(X) - 2 * np.pi, FOUR_PI)
    gap = np.minimum(val, FOUR_PI - val)
    r, _G0 = fn.lipschitz_radius(X)
    _f, R = fn.value_radius(X)
    assert (r > 0).all() and (r < R).all()
    Y = np.concatenate([_ball_samples(rng, x, rr, 128) for x, rr in zip(X, r)])
    vy = np.mod(fn.value(Y) - 2 * np.pi, FOUR_PI).reshape(len(X), 128)
    # the change of Ω on the ball is below the gap, so val never reaches 0 or 4π
    assert (np.abs(vy - val[:, None]) < gap[:, None]).all()
    # the step is useful: on average several times Harnack's 0.094·R
    assert np.median(r / R) > 0.2


@pytest.mark.parametrize("name", sorted(FILLS))
def test_traced_hits_agree_with_brute_force_and_miss_no_more(name):
    """With the Lipschitz step, >= 99.5% of rays agree with brute force, misses do not increase, steps drop."""
    fn = FILLS[name]()
    lo, hi = fn.bounds
    c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    origins, directions = orbit_camera(np.stack([c - 0.6 * r, c + 0.6 * r]), size=(32, 24), view=(35, 25)).rays()
    ref = brute_force_trace(fn, origins, directions, samples=4000)
    diag = np.linalg.norm(hi - lo)
    out = {}
    for lip in (True, False):
        h = harnack_trace(fn, origins, directions, lipschitz=lip)
        both = h.hit & ref.hit
        ok = h.hit == ref.hit
        ok[both] &= np.abs(h.t[both] - ref.t[both]) <= AGREE_TOL * diag
        out[lip] = (ok.mean(), int((ref.hit & ~h.hit).sum()), int(h.steps.sum()))
    assert ref.hit.sum() > 50
    assert out[True][0] >= AGREE_FRACTION
    assert out[True][1] <= out[False][1]
    assert out[True][2] < out[False][2]


def _mesh_agreement(V, hits, t_ref):
    diag = np.linalg.norm(V.max(axis=0) - V.min(axis=0))
    ref_hit = np.isfinite(t_ref)
    ok = hits.hit == ref_hit
    both = hits.hit & ref_hit
    ok[both] &= np.abs(hits.t[both] - t_ref[both]) <= AGREE_TOL * diag
    return ok.mean(), int((ref_hit & ~hits.hit).sum())


def _rim_rays(V, b, rng, k):
    """Rays aimed just past random points of the hole rims, from outside the mesh's box."""
    diag = np.linalg.norm(V.max(axis=0) - V.min(axis=0))
    e = rng.integers(0, b.n_edges, k)
    target = b.A[e] + rng.uniform(0, 1, (k, 1)) * (b.B[e] - b.A[e]) + rng.normal(size=(k, 3)) * 0.01 * diag
    u = rng.normal(size=(k, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    return target + diag * u, -u


def _exact_first_crossing(V, F, origins, directions, samples):
    """First crossing of w = 1/2 with libigl's *exact* w: dense samples, then 40 bisections.

    (brute_force_mesh samples the fast w and re-brackets within a few samples; on rays that
    graze a fill, w changes slowly and its 1e-3 error moves the bracket further than that.)
    """
    import igl

    diag = np.linalg.norm(V.max(axis=0) - V.min(axis=0))
    ts = np.linspace(0, 2 * diag, samples)
    X = origins[:, None] + ts[None, :, None] * directions[:, None]
    inside = np.asarray(igl.winding_number(V, F, X.reshape(-1, 3))).reshape(len(origins), samples) > 0.5
    cross = inside[:, 1:] != inside[:, :-1]
    t = np.full(len(origins), np.inf)
    rows = np.flatnonzero(cross.any(axis=1))
    j = np.argmax(cross[rows], axis=1)
    ta, tb, ina = ts[j], ts[j + 1], inside[rows, j]
    for _ in range(40):
        tm = 0.5 * (ta + tb)
        same = (np.asarray(igl.winding_number(V, F, origins[rows] + tm[:, None] * directions[rows])) > 0.5) == ina
        ta, tb = np.where(same, tm, ta), np.where(same, tb, tm)
    t[rows] = 0.5 * (ta + tb)
    return t


def test_holey_sphere_mesh_trace_agrees_with_brute_force(holey_sphere):
    """trace_mesh with the Lipschitz step matches the exact-w first crossing on rim-grazing rays, no extra misses."""
    V, F = holey_sphere
    b = boundary(V, *singular_edges(F))
    origins, directions = _rim_rays(V, b, np.random.default_rng(3), 200)
    t_ref = _exact_first_crossing(V, F, origins, directions, samples=1500)
    on = trace_mesh(V, F, origins, directions, lipschitz=True)
    off = trace_mesh(V, F, origins, directions, lipschitz=False)
    a_on, miss_on = _mesh_agreement(V, on, t_ref)
    a_off, miss_off = _mesh_agreement(V, off, t_ref)
    assert np.isfinite(t_ref).sum() > 100
    assert (on.kind == 1).sum() > 20  # fills are actually exercised
    # These rays are adversarial: many graze a fill, where gradient termination (distance to the
    # level <= ε) can stop further than 1e-4 of the diagonal from the crossing *along the ray*;
    # 2 of 200 do, with or without the Lipschitz step. So: no worse than Harnack-only, >= 98.5%.
    assert a_on >= a_off
    assert a_on >= 0.985
    assert miss_on <= miss_off
    assert on.steps.sum() < off.steps.sum()


@pytest.mark.shared
@pytest.mark.slow
def test_shared_bunny_rim_rays_agree_with_brute_force():
    """On the holey bunny, rim-grazing rays agree with brute force with the Lipschitz step, no extra misses."""
    from meshfix.winding.orient import orient

    m = read_mesh(shared_mesh(BUNNY))
    F = orient(m.V, m.F).F
    b = boundary(m.V, *singular_edges(m.F))
    origins, directions = _rim_rays(m.V, b, np.random.default_rng(4), 60)
    t_ref = brute_force_mesh(m.V, F, origins, directions, samples=600)
    on = trace_mesh(m.V, F, origins, directions, lipschitz=True)
    off = trace_mesh(m.V, F, origins, directions, lipschitz=False)
    a_on, miss_on = _mesh_agreement(m.V, on, t_ref)
    _a_off, miss_off = _mesh_agreement(m.V, off, t_ref)
    assert np.isfinite(t_ref).sum() >= 20
    assert a_on >= 1 - 1 / len(origins)  # at most one ray of 60 may differ (sampling of the reference)
    assert miss_on <= miss_off
