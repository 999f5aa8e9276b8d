"""Fill solid angle (cone trick) and its Biot–Savart gradient against libigl and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.io import read_mesh
from meshfix.winding import (
    boundary,
    fill_solid_angle,
    fill_solid_angle_gradient,
    singular_edges,
    winding_number,
)
from meshfix.winding.angle_valued import PRODUCT_BLOCK
from tests.conftest import shared_mesh

FOUR_PI = 4 * np.pi


def _circular_gap(a, b):
    """|a − b| on the circle of length 4π."""
    d = np.mod(a - b, FOUR_PI)
    return np.minimum(d, FOUR_PI - d)


def _queries(V, k, rng, pad=0.3):
    lo, hi = V.min(0), V.max(0)
    ext = hi - lo
    return rng.uniform(lo - pad * ext, hi + pad * ext, (k, 3))


def _broken_meshes():
    sphere = synthetic.icosphere(3)
    holey = synthetic.remove_faces(*sphere, [[1, 0, 0], [0, 0, 1]], 0.3)
    return {
        "holey_sphere": holey,
        "open_cube": (synthetic.cube()[0], synthetic.cube()[1][2:]),
        "holey_flipped": synthetic.flip_patch(*holey, [0, 1, 0], 0.5),
        "holey_soup": synthetic.soup(*holey),
        "holey_torus": synthetic.with_holes(*synthetic.torus(n_major=24, n_minor=12), n_holes=3, radius=0.3),
        "doubled_holey": synthetic.duplicated_faces(*holey, fraction=0.6),
        "overlap_holey": synthetic.with_holes(*synthetic.overlapping_spheres(subdivisions=2), n_holes=4, radius=0.3),
    }  # fmt: skip


@pytest.mark.parametrize("name", list(_broken_meshes()))
def test_fill_equals_gwn_mod_4pi(name, rng):
    """Ω from the singular edges alone equals 4π·w mod 4π from libigl's exact sum, to 1e-6."""
    V, F = _broken_meshes()[name]
    E, m = singular_edges(F)
    assert len(E) > 0
    Q = _queries(V, 400, rng)
    omega = fill_solid_angle(V, E, m, Q)
    w = winding_number(V, F, Q, method="exact")
    assert ((omega >= 0) & (omega < FOUR_PI)).all()
    assert _circular_gap(omega, FOUR_PI * w).max() < 1e-6


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e4])
@pytest.mark.parametrize("far", [False, True])
def test_fill_at_any_scale_and_offset(scale, far, rng):
    """The identity holds for tiny, huge and far-away meshes (relative to their size)."""
    V, F = _broken_meshes()["holey_sphere"]
    V = V * scale + (1e4 * scale * np.array([1.0, -2.0, 3.0]) if far else 0.0)
    E, m = singular_edges(F)
    Q = _queries(V, 200, rng)
    gap = _circular_gap(fill_solid_angle(V, E, m, Q), FOUR_PI * winding_number(V, F, Q, method="exact"))
    assert gap.max() < 1e-6


@pytest.mark.shared
@pytest.mark.parametrize(
    "rel", ["broken/stanford_bunny_res1_holes.obj", "broken/plane_holes.obj", "broken/thingi10k_52863_holes.stl"]
)
def test_fill_equals_gwn_on_shared(rel, rng):
    """The cone identity on real meshes with holes (the bunny's 223 edges in 5 loops, ...)."""
    mesh = read_mesh(shared_mesh(rel))
    E, m = singular_edges(mesh.F)
    Q = _queries(mesh.V, 300, rng, pad=0.1)
    w = winding_number(mesh.V, mesh.F, Q, method="exact")
    assert _circular_gap(fill_solid_angle(mesh.V, E, m, Q), FOUR_PI * w).max() < 1e-6


@pytest.mark.parametrize("name", ["holey_sphere", "holey_flipped", "holey_torus", "doubled_holey"])
def test_gradient_matches_central_differences(name, rng):
    """∇Ω by Biot–Savart equals central differences of 4π·w (libigl exact) away from the mesh."""
    V, F = _broken_meshes()[name]
    E, m = singular_edges(F)
    Q = _queries(V, 400, rng)
    from scipy.spatial import cKDTree

    size = np.ptp(V, axis=0).max()
    samples = V[F].mean(axis=1)
    Q = Q[cKDTree(np.concatenate([V, samples])).query(Q)[0] > 0.1 * size][:60]
    assert len(Q) >= 20
    h = 1e-5 * size
    G = fill_solid_angle_gradient(V, E, m, Q)
    fd = np.zeros_like(G)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        plus = winding_number(V, F, Q + step, method="exact")
        minus = winding_number(V, F, Q - step, method="exact")
        fd[:, axis] = FOUR_PI * (plus - minus) / (2 * h)
    scale = np.linalg.norm(G, axis=1, keepdims=True) + 1e-3
    assert (np.abs(G - fd) / scale).max() < 1e-5


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e4])
@pytest.mark.parametrize("offset", [0.0, 1e3])
def test_gradient_of_a_circle_on_its_axis(scale, offset):
    """On the axis of a circular loop of radius a (a 4096-gon), Ω = ±2π(1 − z/√(z² + a²)) mod 4π,
    so ∇Ω = (0, 0, ∓2πa²/(z² + a²)^{3/2}), with the sign of the loop's orientation, which Ω tells.
    Checked for Boundary.gradient and fill_solid_angle_gradient, at scales 1e-3..1e4 and far
    from the origin (relative to the exact value: the polygon's error is O(1/n²))."""
    n, a = 4096, scale
    t = 2 * np.pi * np.arange(n) / n
    c = np.array([offset, -offset, 0.5 * offset])
    V = c + a * np.c_[np.cos(t), np.sin(t), np.zeros(n)]
    E = np.c_[np.arange(n), (np.arange(n) + 1) % n]
    m = np.ones(n)
    z = a * np.array([-3.0, -0.7, -0.1, 0.2, 1.0, 5.0])
    Q = c + np.c_[np.zeros_like(z), np.zeros_like(z), z]
    r = np.sqrt(z * z + a * a)
    om = boundary(V, E, m).solid_angle(Q)
    plus = np.mod(2 * np.pi * (1 - z / r), FOUR_PI)
    sign = 1.0 if _circular_gap(om, plus).max() < 1e-4 else -1.0
    assert _circular_gap(om, np.mod(sign * 2 * np.pi * (1 - z / r), FOUR_PI)).max() < 1e-4
    exact = -sign * 2 * np.pi * a * a / r**3
    for G in (boundary(V, E, m).gradient(Q), fill_solid_angle_gradient(V, E, m, Q)):
        assert np.abs(G[:, 2] / exact - 1).max() < 1e-5
        assert (np.abs(G[:, :2]) <= 1e-5 * np.abs(exact)[:, None]).all()


def test_area_bound_is_an_upper_bound(holey_sphere, rng):
    """|Ω_C| ≤ Σ A_i/(|x−c_i|−r_i)²: the bound is never below the distance of Ω from 0 on the circle."""
    V, F = holey_sphere
    E, m = singular_edges(F)
    b = boundary(V, E, m)
    Q = _queries(V, 2000, rng, pad=2.0)
    bound = b.area_bound(Q)
    omega = b.solid_angle(Q)
    assert np.isfinite(bound).any()
    assert (_circular_gap(omega, 0.0) <= bound + 1e-12).all()
    assert b.n_loops == 2 and b.n_edges == len(E)


def test_closed_mesh_fill_is_zero(sphere, rng):
    """No singular edges: Ω ≡ 0 everywhere, gradient 0."""
    V, F = sphere
    E, m = singular_edges(F)
    Q = _queries(V, 20, rng)
    assert (fill_solid_angle(V, E, m, Q) == 0).all()
    assert (fill_solid_angle_gradient(V, E, m, Q) == 0).all()


def _per_edge_solid_angle(b, Q):
    """Reference: Σ_e m_e·2·atan2(det, x) per edge (Van Oosterom–Strackee), the sum the phase kernel replaces."""
    a, c, z = b.A[None] - Q[:, None], b.B[None] - Q[:, None], b.Z[None] - Q[:, None]  # (q, k, 3)
    la, lc, lz = (np.linalg.norm(v, axis=2) for v in (a, c, z))
    det = np.einsum("qki,qki->qk", a, np.cross(c, z))
    x = la * lc * lz + (a * c).sum(2) * lz + (c * z).sum(2) * la + (z * a).sum(2) * lc
    return (b.m * 2.0 * np.arctan2(det, x)).sum(axis=1)


@pytest.mark.parametrize("name", ["holey_sphere", "doubled_holey", "holey_torus", "overlap_holey", "holey_soup"])
@pytest.mark.parametrize("scale, offset", [(1.0, 0.0), (1e-3, 0.0), (1e4, 1e8)])
def test_phase_kernel_equals_per_edge_sum(name, scale, offset, rng):
    """The complex-product kernel equals the per-edge atan2 sum to 1e-12 mod 4π, with multiplicity-2
    edges (doubled_holey), thousands of edges (holey_soup: many rescaled product blocks), tiny, huge
    and far-away meshes, and points on the mesh's own vertices."""
    V, F = _broken_meshes()[name]
    V = V * scale + offset
    E, m = singular_edges(F)
    b = boundary(V, E, m)
    Q = np.concatenate([_queries(V, 500, rng), V[:50]])
    got = b.solid_angle(Q)
    assert ((got >= 0) & (got < FOUR_PI)).all()
    assert _circular_gap(got, _per_edge_solid_angle(b, Q)).max() < 1e-12
    if name == "doubled_holey":
        assert (m > 1).any()
    if name == "holey_soup":
        assert b.n_edges > 8 * PRODUCT_BLOCK


@pytest.mark.parametrize("name", ["holey_sphere", "doubled_holey", "holey_soup"])
@pytest.mark.parametrize("scale, offset", [(1.0, 0.0), (1e4, 1e8)])
def test_numpy_phase_equals_the_kernels_bit_for_bit(name, scale, offset, rng):
    """Small batches take the numpy Ω and ∇Ω (no compile on a first run): the serial and parallel
    kernels' figures bit for bit, with multiplicity-2 edges (their own atan2), many product blocks
    and points on the edges."""
    from meshfix.winding.angle_valued import (
        _biot_savart,
        _biot_savart_numpy,
        _biot_savart_serial,
        _cone_solid_angle,
        _cone_solid_angle_numpy,
        _cone_solid_angle_serial,
        _edge_rows,
    )

    V, F = _broken_meshes()[name]
    V = V * scale + offset
    b = boundary(V, *singular_edges(F))
    Q = np.concatenate([_queries(V, 200, rng), V[:20], b.Z[:2]])
    got = _cone_solid_angle_numpy(Q, b._soa, b.m)
    assert np.array_equal(got, _cone_solid_angle_serial(Q, b._soa, b.m))
    assert np.array_equal(got, _cone_solid_angle(Q, b._soa, b.m))
    S = _edge_rows(b.A, b.B)
    grad = _biot_savart_numpy(Q, S, b.m)  # ∇Ω too
    assert np.array_equal(grad, _biot_savart_serial(Q, S, b.m))
    assert np.array_equal(grad, _biot_savart(Q, S, b.m))


def _segment_distance(Y, A, B):
    """(q, k) distance from each point to each segment, by projection."""
    e = B - A
    t = np.clip(np.einsum("qki,ki->qk", Y[:, None] - A[None], e) / (e * e).sum(1), 0.0, 1.0)
    return np.linalg.norm(Y[:, None] - (A[None] + t[..., None] * e[None]), axis=2)


@pytest.mark.parametrize("name", ["holey_sphere", "open_cube", "doubled_holey"])
def test_ball_bounds_slope_bounds_sampled_gradient(name, rng):
    """Over random balls near and far from ∂M, |∇Ω| sampled inside never exceeds ball_bounds.slope;
    omega equals solid_angle and distance equals the brute-force distance to the segments."""
    V, F = _broken_meshes()[name]
    E, m = singular_edges(F)
    b = boundary(V, E, m)
    size = np.ptp(V, axis=0).max()
    e = rng.integers(0, b.n_edges, 150)
    on = b.A[e] + rng.uniform(0, 1, (150, 1)) * (b.B[e] - b.A[e])
    u = rng.normal(size=(150, 3))
    X = np.concatenate([on + size * 10 ** rng.uniform(-3, 0, (150, 1)) * u / np.linalg.norm(u, axis=1)[:, None],
                        _queries(V, 50, rng)])
    d = _segment_distance(X, b.A, b.B).min(axis=1)
    r = d * rng.choice([0.0, 0.3, 0.7, 0.95], len(X))
    bb = b.ball_bounds(X, r)
    np.testing.assert_array_equal(bb.omega, b.solid_angle(X))
    np.testing.assert_allclose(bb.distance, d, rtol=1e-12, atol=1e-15 * size)
    n = 64
    w = rng.normal(size=(len(X), n, 3))
    w /= np.linalg.norm(w, axis=2)[..., None]
    s = np.where(np.arange(n) < n // 2, 1.0, rng.uniform(0, 1, n) ** (1 / 3))  # half on the sphere
    Y = (X[:, None] + r[:, None, None] * s[None, :, None] * w).reshape(-1, 3)
    G = np.linalg.norm(b.gradient(Y), axis=1).reshape(len(X), n).max(axis=1)
    assert np.isfinite(bb.slope).all()
    assert (G <= bb.slope * (1 + 1e-9)).all()
    # no cracks here: the bound is Σ|m|·min(L/g², 2/g) per edge, below Σ|m|·L/g², and not vacuous
    assert b._slope_chain.groups == 0
    L = np.linalg.norm(b.B - b.A, axis=1)
    loose = (np.abs(b.m) * L / (_segment_distance(X, b.A, b.B) - r[:, None]) ** 2).sum(axis=1)
    assert (bb.slope <= loose * (1 + 1e-12)).all()
    assert (G / bb.slope).max() > 0.3


def test_ball_bounds_touching_an_edge_is_inf(holey_sphere):
    """A ball that reaches ∂M gets slope = inf (no certificate)."""
    V, F = holey_sphere
    b = boundary(V, *singular_edges(F))
    x = 0.5 * (b.A[:1] + b.B[:1]) + 1e-3
    bb = b.ball_bounds(x, 1.0)
    assert bb.slope[0] == np.inf and bb.distance[0] < 1.0


def test_ball_bounds_of_closed_mesh(sphere):
    """No singular edges: Ω = 0, the curves are infinitely far and the slope bound is 0."""
    V, F = sphere
    bb = boundary(V, *singular_edges(F)).ball_bounds(V[:5], 0.5)
    assert (bb.omega == 0).all() and (bb.distance == np.inf).all() and (bb.slope == 0).all()
