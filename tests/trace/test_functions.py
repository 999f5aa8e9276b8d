"""Harmonic functions: values, gradients, ball radii and lower bounds against direct references."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from meshfix import synthetic
from meshfix.errors import MeshError
from meshfix.trace import (
    DipoleSum,
    FillSolidAngle,
    Gyroid,
    SphericalHarmonic,
    polygon_solid_angle,
    read_loops,
)
from meshfix.winding import boundary, singular_edges, winding_number


def _holey():
    return synthetic.remove_faces(*synthetic.icosphere(3), [[1, 0, 0], [0, 0, 1]], 0.4)


def _fd_gradient(f, X, h=1e-6):
    G = np.empty_like(X)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        G[:, i] = (f(X + e) - f(X - e)) / (2 * h)
    return G


def _segment_distance(X, A, B):
    AB = B - A
    u = np.clip(np.einsum("ijk,jk->ij", X[:, None] - A[None], AB) / np.einsum("ij,ij->i", AB, AB), 0, 1)
    P = A[None] + u[..., None] * AB[None]
    return np.linalg.norm(X[:, None] - P, axis=2).min(axis=1)


def test_fill_solid_angle_is_winding_number_mod_4pi(rng):
    """Ω mod 4π of the singular edges equals 4π·w mod 4π of the whole soup (exact libigl)."""
    V, F = _holey()
    fn = FillSolidAngle(boundary(V, *singular_edges(F)))
    X = rng.uniform(-1.5, 1.5, (300, 3))
    w = winding_number(V, F, X, method="exact")
    d = np.mod(fn.value(X) - 4 * np.pi * w + 2 * np.pi, 4 * np.pi) - 2 * np.pi
    assert np.abs(d).max() < 1e-9


def test_fill_gradient_and_radius(rng):
    """∇Ω matches central differences; R is the exact distance to the singular edges."""
    V, F = _holey()
    fn = FillSolidAngle(boundary(V, *singular_edges(F)))
    X = rng.uniform(-1.5, 1.5, (200, 3))
    R = fn.radius(X)
    X = X[R > 0.05]
    G = fn.gradient(X)
    h = 1e-6
    Gfd = np.empty_like(X)
    for i, e in enumerate(np.eye(3) * h):
        d = fn.value(X + e) - fn.value(X - e)
        Gfd[:, i] = (np.mod(d + 2 * np.pi, 4 * np.pi) - 2 * np.pi) / (2 * h)  # across the 0/4π wrap
    np.testing.assert_allclose(G, Gfd, rtol=1e-5, atol=1e-5)
    b = fn.boundary
    np.testing.assert_allclose(fn.radius(X), _segment_distance(X, b.A, b.B), rtol=1e-12, atol=1e-14)
    f, G2, _R = fn.evaluate(X)
    np.testing.assert_allclose(G2, G)
    np.testing.assert_allclose(f, fn.value(X))


def test_area_skip_radius_certifies_no_fill(rng):
    """Inside the skip ball |Ω_C| < 2π, so Ω mod 4π never equals 2π there."""
    V, F = _holey()
    fn = FillSolidAngle(boundary(V, *singular_edges(F)))
    X = rng.uniform(-3, 3, (400, 3))
    r = fn.skip_radius(X)
    assert (r > 0).sum() > 100
    b = fn.boundary
    for x, rad in zip(X[r > 0][:60], r[r > 0][:60]):
        d = rng.normal(size=(50, 3))
        Y = x + rad * rng.uniform(0, 1, (50, 1)) * d / np.linalg.norm(d, axis=1)[:, None]
        assert (b.area_bound(Y) < 2 * np.pi).all()
        val = np.mod(fn.value(Y) - 2 * np.pi, 4 * np.pi)
        assert (np.minimum(val, 4 * np.pi - val) > 0).all()


def test_empty_boundary_has_no_fills():
    """A closed mesh has no singular edges: Ω ≡ 0, infinite radius, infinite skip."""
    V, F = synthetic.icosphere(2)
    fn = FillSolidAngle(boundary(V, *singular_edges(F)))
    X = np.zeros((3, 3))
    assert (fn.value(X) == 0).all() and np.isinf(fn.radius(X)).all() and np.isinf(fn.skip_radius(X)).all()


def test_polygon_solid_angle_of_a_planar_square():
    """A flat unit square seen from its centre at height h subtends 4·atan(1/(2h·√(2+4h²)))... checked numerically."""
    sq = [[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]]
    fn = polygon_solid_angle([sq])
    h = np.array([0.1, 0.5, 2.0])
    X = np.stack([np.zeros(3), np.zeros(3), h], 1)
    # solid angle of a rectangle a×b at distance h over its centre: 4·atan(ab / (2h·sqrt(4h² + a² + b²)))
    ref = 4 * np.arctan(1 / (2 * h * np.sqrt(4 * h**2 + 2)))
    got = fn.value(X)
    d = np.mod(got - ref + 2 * np.pi, 4 * np.pi) - 2 * np.pi  # orientation decides the sign
    d2 = np.mod(got + ref + 2 * np.pi, 4 * np.pi) - 2 * np.pi
    assert min(np.abs(d).max(), np.abs(d2).max()) < 1e-12


def test_read_loops_obj_and_text(tmp_path):
    """OBJ faces and text blocks give the same closed curves; an open network is refused."""
    (tmp_path / "sq.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0.2\nv 0 1 0\nf 1 2 3 4\n")
    (tmp_path / "sq.txt").write_text("# one loop\n0 0 0\n1 0 0\n1 1 0.2\n0 1 0\n")
    P1, E1 = read_loops(tmp_path / "sq.obj")
    P2, E2 = read_loops(tmp_path / "sq.txt")
    np.testing.assert_array_equal(P1, P2)
    np.testing.assert_array_equal(E1, E2)
    X = np.array([[0.5, 0.5, 1.0], [0.3, 0.6, -0.4]])
    np.testing.assert_allclose(polygon_solid_angle((P1, E1)).value(X), polygon_solid_angle([P2]).value(X))
    (tmp_path / "open.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nl 1 2 3\n")
    with pytest.raises(MeshError, match="not closed"):
        polygon_solid_angle(read_loops(tmp_path / "open.obj"))
    (tmp_path / "bad.txt").write_text("0 0\n")
    with pytest.raises(MeshError, match=r"bad\.txt:1"):
        read_loops(tmp_path / "bad.txt")


@pytest.mark.parametrize("degree,order", [(0, 0), (1, 0), (2, 1), (3, -2), (4, 4)])
def test_spherical_harmonics_are_harmonic_and_bounded(degree, order, rng):
    """r^l Y_lm has zero Laplacian, is homogeneous of degree l, and stays above c on each ball."""
    fn = SphericalHarmonic(degree, order)
    X = rng.uniform(-0.6, 0.6, (50, 3))
    h = 1e-3
    lap = sum(fn.value(X + h * e) + fn.value(X - h * e) - 2 * fn.value(X) for e in np.eye(3)) / h**2
    assert np.abs(lap).max() < 1e-4
    np.testing.assert_allclose(fn.value(2 * X), 2**degree * fn.value(X), rtol=1e-9, atol=1e-12)
    R = fn.radius(X)
    c = fn.lower_bound(X, R)
    for x, r, cc in zip(X[:10], R[:10], c[:10]):
        d = rng.normal(size=(500, 3))
        Y = x + r * rng.uniform(0, 1, (500, 1)) ** (1 / 3) * d / np.linalg.norm(d, axis=1)[:, None]
        assert fn.value(Y).min() > cc
    np.testing.assert_allclose(fn.gradient(X), _fd_gradient(fn.value, X, 1e-5), rtol=1e-5, atol=1e-7)


def test_spherical_harmonic_l1_is_z():
    """Y_10 = sqrt(3/4π)·z/r, so r·Y_10 = sqrt(3/4π)·z."""
    fn = SphericalHarmonic(1, 0)
    X = np.array([[0.1, 0.2, 0.3], [-0.5, 0.1, -0.2]])
    np.testing.assert_allclose(fn.value(X), np.sqrt(3 / (4 * np.pi)) * X[:, 2], rtol=1e-12)


def test_dipole_sum_is_the_point_winding_number(rng):
    """A sphere's face dipoles give w ≈ 1 inside and ≈ 0 outside; the gradient and lower bound hold."""
    s = trimesh.creation.icosphere(3)
    fn = DipoleSum(s.triangles_center, s.face_normals, s.area_faces)
    np.testing.assert_allclose(fn.value([[0, 0, 0], [0.2, 0.1, 0], [3, 0, 0]]), [1, 1, 0], atol=5e-3)
    X = rng.uniform(-2, 2, (40, 3))
    X = X[fn.radius(X) > 0.01]
    np.testing.assert_allclose(fn.gradient(X), _fd_gradient(fn.value, X, 1e-6), rtol=1e-4, atol=1e-6)
    R = fn.radius(X)
    c = fn.lower_bound(X, R)
    for x, r, cc in zip(X[:10], R[:10], c[:10]):
        d = rng.normal(size=(300, 3))
        Y = x + r * d / np.linalg.norm(d, axis=1)[:, None]
        assert fn.value(Y).min() > cc


def test_gyroid_is_a_slice_of_a_4d_harmonic_function(rng):
    """g(x)·cosh(√2 w) has zero 4D Laplacian; |g| <= 1.5; the gradient is exact."""
    fn = Gyroid(frequency=1.3)
    X = rng.uniform(-3, 3, (40, 3))
    h = 1e-3
    k = fn.k
    def F4(Y, w):
        return fn.value(Y) * np.cosh(np.sqrt(2) * k * w)
    lap = sum(F4(X + h * e, 0) + F4(X - h * e, 0) - 2 * F4(X, 0) for e in np.eye(3))
    lap += F4(X, h) + F4(X, -h) - 2 * F4(X, 0)
    assert np.abs(lap / h**2).max() < 1e-4
    assert np.abs(fn.value(rng.uniform(-10, 10, (20000, 3)))).max() <= 1.5
    np.testing.assert_allclose(fn.gradient(X), _fd_gradient(fn.value, X), rtol=1e-6, atol=1e-8)


def test_bad_function_arguments():
    """Invalid parameters raise MeshError with a one-line message."""
    with pytest.raises(MeshError, match="l >= 0"):
        SphericalHarmonic(2, 3)
    with pytest.raises(MeshError, match="empty"):
        Gyroid(level=2.0)
    with pytest.raises(MeshError, match=r"N must have shape"):
        DipoleSum(np.zeros((3, 3)), np.ones((2, 3)))
    with pytest.raises(MeshError, match="at least 3"):
        polygon_solid_angle([[[0, 0, 0], [1, 0, 0]]])
    with pytest.raises(MeshError, match="Boundary"):
        FillSolidAngle("nope")


@pytest.mark.parametrize("degree,order", [(2, -1), (5, 3), (8, -6)])
def test_spherical_harmonic_polynomial_form_matches_scipy(degree, order, rng):
    """The fitted monomial form of r^l·Y_lm equals scipy.special.sph_harm_y to rounding."""
    fn = SphericalHarmonic(degree, order)
    X = rng.uniform(-1, 1, (500, 3))
    np.testing.assert_allclose(fn.value(X), fn.value_scipy(X), atol=1e-12)


def test_spherical_harmonic_degree_limit_and_bounded_memory():
    """Degrees above SPH_MAX_DEGREE are refused at once; at the limit, 100k evaluations peak under 60 MB."""
    import tracemalloc

    from meshfix.trace.functions import SPH_MAX_DEGREE

    with pytest.raises(MeshError, match="limit"):
        SphericalHarmonic(100, 0)
    fn = SphericalHarmonic(SPH_MAX_DEGREE, 3)
    X = np.random.default_rng(1).uniform(-0.5, 0.5, (100_000, 3))
    tracemalloc.start()
    try:
        v, G = fn.value(X), fn.gradient(X)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert v.shape == (100_000,) and G.shape == (100_000, 3)
    # unchunked, each (monomials, points) temporary alone is 153 × 100k × 8 B = 122 MB
    assert peak < 60e6
    np.testing.assert_allclose(v[:500], fn.value_scipy(X[:500]), atol=1e-10)
