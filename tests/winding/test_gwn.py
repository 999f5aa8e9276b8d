"""winding_number: inside/outside at every scale and offset, soups, duplicates, inversion."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.errors import MeshError
from meshfix.winding import winding_number

TOL = {"exact": 1e-9, "fast": 1e-2}  # fast: Barill et al.'s far-field expansion, error ~1e-3


def _near_surface(V, F, eps):
    """Face centroids moved by eps along each face's outward normal: (inside, outside) points."""
    C = V[F].mean(axis=1)  # (m, 3)
    N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    return C - eps * N, C + eps * N


@pytest.mark.parametrize("method", ["exact", "fast"])
@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e4])
@pytest.mark.parametrize("offset", ["origin", "far_relative", "far_absolute"])
def test_inside_one_outside_zero(method, scale, offset):
    """w ≈ 1 at ε inside along the normals and ≈ 0 at ε outside, for any scale and position."""
    V, F = synthetic.icosphere(2)
    shift = {
        "origin": np.zeros(3),
        "far_relative": 1e4 * scale * np.array([1.0, -2.0, 3.0]),  # 10^4 sizes away
        "far_absolute": np.array([1e5, -3e4, 2e4]),
    }[offset]
    V = V * scale + shift
    inside, outside = _near_surface(V, F, 1e-3 * scale)
    W_in = winding_number(V, F, inside, method=method)
    W_out = winding_number(V, F, outside, method=method)
    np.testing.assert_allclose(W_in, 1.0, atol=TOL[method])
    np.testing.assert_allclose(W_out, 0.0, atol=TOL[method])


@pytest.mark.parametrize("method", ["exact", "fast"])
def test_soup_equals_welded(sphere, sphere_soup, rng, method):
    """Unwelding every face changes nothing: w depends on the triangles, not on connectivity."""
    Q = rng.uniform(-1.5, 1.5, (300, 3))
    np.testing.assert_allclose(
        winding_number(*sphere_soup, Q, method=method),
        winding_number(*sphere, Q, method=method),
        atol=1e-12 if method == "exact" else 1e-3,
    )


@pytest.mark.parametrize("method", ["exact", "fast"])
def test_duplicated_faces_give_two(doubled_sphere, method):
    """Every face twice: w = 2 inside, 0 outside."""
    W = winding_number(*doubled_sphere, [[0, 0, 0], [0.3, -0.2, 0.1], [3, 0, 0]], method=method)
    np.testing.assert_allclose(W, [2, 2, 0], atol=2 * TOL[method])


@pytest.mark.parametrize("method", ["exact", "fast"])
def test_inverted_gives_minus_one(inverted_sphere, method):
    """Every face reversed: w = −1 inside."""
    W = winding_number(*inverted_sphere, [[0, 0, 0], [0.5, 0.5, 0], [0, 0, 4]], method=method)
    np.testing.assert_allclose(W, [-1, -1, 0], atol=TOL[method])


def test_inner_shell_and_overlap(inner_shell, overlapping_spheres):
    """Nested shells add (2 in the inner one, 1 between); overlapping spheres give 2 in the lens."""
    W = winding_number(*inner_shell, [[0, 0, 0], [0.75, 0, 0], [2, 0, 0]], method="exact")
    np.testing.assert_allclose(W, [2, 1, 0], atol=1e-9)
    W = winding_number(*overlapping_spheres, [[0.4, 0, 0], [-0.5, 0, 0], [1.3, 0, 0]], method="exact")
    np.testing.assert_allclose(W, [2, 1, 1], atol=1e-9)


def test_open_mesh_is_between(open_cube):
    """With one side missing, w at the centre is strictly between 0 and 1 (exactly 5/6 by symmetry)."""
    W = winding_number(*open_cube, [[0, 0, 0]], method="exact")
    assert W[0] == pytest.approx(5 / 6, abs=1e-12)


def test_fast_matches_exact_away_from_surface(sphere, rng):
    """The fast method agrees with the exact one to its documented accuracy."""
    Q = rng.uniform(-2, 2, (500, 3))
    np.testing.assert_allclose(
        winding_number(*sphere, Q, method="fast"), winding_number(*sphere, Q, method="exact"), atol=1e-2
    )


def test_bad_arguments(sphere):
    """Bad method, bad query shape and bad faces are MeshErrors; no queries give an empty result."""
    V, F = sphere
    with pytest.raises(MeshError, match="method must be one of"):
        winding_number(V, F, [[0, 0, 0]], method="slow")
    with pytest.raises(MeshError, match=r"Q must have shape \(k, 3\), got \(2,\)"):
        winding_number(V, F, [0, 0])
    with pytest.raises(MeshError, match="out-of-range"):
        winding_number(V, F + len(V), [[0, 0, 0]])
    with pytest.raises(MeshError, match="NaN or inf"):
        winding_number(V, F, [[np.nan, 0, 0]])
    assert winding_number(V, F, np.zeros((0, 3))).shape == (0,)


def test_reuse_trees_builds_one_tree_per_mesh_with_libigls_values(monkeypatch):
    """Within reuse_trees the fast method builds libigl's tree once per mesh (by content: a copy of
    the arrays is the same mesh) and gives igl.fast_winding_number's values bit for bit; outside it
    every call builds its own, and the trees are let go."""
    import igl

    from meshfix.winding import gwn

    V, F = synthetic.icosphere(3)
    Q = np.random.default_rng(0).uniform(-1.5, 1.5, (200, 3))
    plain = winding_number(V, F, Q)
    built = []
    real = igl.FastWindingNumberBVH

    def counting():
        built.append(1)
        return real()

    monkeypatch.setattr(igl, "FastWindingNumberBVH", counting)
    with gwn.reuse_trees():
        a = winding_number(V, F, Q)
        b = winding_number(V.copy(), F.copy(), Q[:7])
        c = winding_number(V, F[:-4], Q)  # another mesh: its own tree
    assert len(built) == 2
    assert np.array_equal(a, plain) and np.array_equal(b, plain[:7])
    assert np.array_equal(c, winding_number(V, F[:-4], Q))
    assert gwn._trees is None
