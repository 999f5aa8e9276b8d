"""The numpy pair loop of the crossing filter flags the faces the compiled loop flags."""

from __future__ import annotations

import numpy as np

from meshfix import synthetic
from meshfix.extract import crossing_filter
from meshfix.extract.crossing_filter import undecided_faces


def test_numpy_and_compiled_filters_agree_on_a_large_noisy_mesh():
    """The numpy sweep (many grid cells, several entries per cell) and the compiled loop flag the
    same faces on a 20k-face noisy sphere with a second, overlapping one."""
    rng = np.random.default_rng(9)
    V, F = synthetic.overlapping_spheres(offset=0.3, subdivisions=4)
    V = V + rng.normal(size=V.shape) * 2e-3
    a = undecided_faces(V, F, compiled=False)
    assert len(a) > 100
    assert np.array_equal(a, undecided_faces(V, F, compiled=True))


def test_hard_pairs_hand_over_to_the_compiled_loop(monkeypatch):
    """With numba not loaded, a flat lattice sheet in the plane z = x (coplanar neighbours, corners on
    grid lines: few orientation signs certain, and no axis plane holds the sheet, where the lines of
    :func:`crossing_numpy.axis_plane_apart` would settle them) with lattice triangles around it starts
    in numpy, finds its first candidate pairs hard and hands over to the compiled loop; with a
    hand-over share of 1 numpy decides it all. The same faces either way."""
    rng = np.random.default_rng(4)
    k = 24
    ii, jj = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
    V = np.stack([ii.ravel(), jj.ravel(), ii.ravel()], axis=1).astype(float)
    q = (ii[:-1, :-1] * (k + 1) + jj[:-1, :-1]).ravel()  # each square's lowest corner
    F = np.concatenate([np.stack([q, q + k + 1, q + k + 2], 1), np.stack([q, q + k + 2, q + 1], 1)])
    extra = rng.integers(0, k, (20, 3, 3)).astype(float)
    extra[:, :, 2] = rng.integers(-1, 2, (20, 3))
    V = np.concatenate([V, extra.reshape(-1, 3)])
    F = np.concatenate([F, len(ii.ravel()) + np.arange(60).reshape(20, 3)])
    monkeypatch.setattr(crossing_filter, "COMPILED_MIN_FACES", 1000)  # as if it were a 10k-face one
    assert crossing_filter.COMPILED_MIN_FACES <= len(F) < crossing_filter.COLD_COMPILED_MIN_FACES
    compiled = undecided_faces(V, F, compiled=True)
    assert len(compiled) > 0
    calls = []
    loop = crossing_filter.crossing_kernels.grid_pairs
    monkeypatch.setattr(crossing_filter, "_numba_loaded", lambda: False)
    monkeypatch.setattr(crossing_filter.crossing_kernels, "grid_pairs", lambda *a: calls.append(1) or loop(*a))
    assert np.array_equal(undecided_faces(V, F), compiled)
    assert calls == [1]  # handed over
    monkeypatch.setattr(crossing_filter, "HARD_SHARE", 1.0)
    assert np.array_equal(undecided_faces(V, F), compiled)
    assert calls == [1]  # numpy to the end


def _soup_with_big_faces(rng, n_big):
    """A small sphere's faces (all small), a welded random soup around it, and ``n_big`` large
    triangles through it (boxes over many grid cells), some sharing a corner with the sphere."""
    V, F = synthetic.icosphere(2)
    P = rng.random((150, 1, 3)) * 2.0 - 1.0 + rng.normal(size=(150, 3, 3)) * 0.1
    soup = len(V) + np.arange(450).reshape(150, 3)
    big = rng.normal(size=(n_big, 3, 3)) * 1.5
    bigF = len(V) + 450 + np.arange(3 * n_big).reshape(n_big, 3)
    bigF[::3, 0] = rng.integers(0, len(V), len(bigF[::3]))  # a corner on the sphere, by index
    return (np.concatenate([V, P.reshape(-1, 3), big.reshape(-1, 3)]),
            np.concatenate([F, soup, bigF]))


def test_every_pair_at_once_and_the_grid_flag_the_same_faces(monkeypatch):
    """Below ALL_PAIRS_MAX pairs the numpy loop compares every pair's boxes at once instead of going
    through the grid; with many big faces (tested in one batch against every box) both flag the same
    faces as the compiled loop, and the exact test on them gives every crossing pair."""
    from meshfix.extract.intersections import crossing_pairs

    V, F = _soup_with_big_faces(np.random.default_rng(3), 30)
    assert len(F) * (len(F) - 1) // 2 <= crossing_filter.ALL_PAIRS_MAX
    at_once = undecided_faces(V, F, compiled=False)
    compiled = undecided_faces(V, F, compiled=True)
    monkeypatch.setattr(crossing_filter, "ALL_PAIRS_MAX", 0)
    grid = undecided_faces(V, F, compiled=False)
    assert np.array_equal(at_once, grid) and np.array_equal(at_once, compiled)
    exact = crossing_pairs(V, F, filtered=False)
    assert len(exact) > 50 and (exact >= len(F) - 30).any()  # big faces cross
    assert np.isin(exact.ravel(), at_once).all()
