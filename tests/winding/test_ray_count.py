"""meshfix.winding.ray_count: the winding number of a closed chain by an upward ray's signed crossings."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.winding import winding_number
from meshfix.winding.ray_count import ray_winding


def _chain():
    """Two overlapping spheres, one inverted inside a third: winding numbers -1, 0, 1 and 2."""
    V1, F1 = synthetic.icosphere(2)
    parts = [(V1, F1), (V1 * 0.8 + [0.7, 0.1, 0.05], F1), (V1 * 0.3 + [-0.3, 0.2, 0.1], F1[:, ::-1])]
    V = np.vstack([p[0] for p in parts])
    F = np.vstack([p[1] + sum(len(q[0]) for q in parts[:i]) for i, p in enumerate(parts)])
    return V, F


@pytest.mark.parametrize("compiled", [False, True])
def test_ray_count_is_the_winding_number(rng, compiled):
    """Invariant: on a closed chain the signed crossing count is the exact winding number (rounded),
    in numpy and in the compiled loop, with no point unsure."""
    V, F = _chain()
    Q = rng.uniform(-1.3, 1.8, (3000, 3))
    w, unsure = ray_winding(V, F, Q, compiled=compiled)
    exact = np.rint(winding_number(V, F, Q, method="exact")).astype(int)
    assert not unsure.any() and np.array_equal(w, exact)
    assert set(np.unique(w)) >= {0, 1, 2}


def test_vertical_faces_and_grid_points(rng):
    """A box of axis-aligned faces (half of them vertical, projected to segments) and points on the
    lattice of its corners' x and y: the faces projected to a segment are never counted, and a point
    exactly over an edge is reported unsure rather than miscounted."""
    V, F = synthetic.cube()
    Q = rng.uniform(-0.7, 0.7, (2000, 3))
    Q[:50, :2] = rng.choice([-0.5, 0.5], (50, 2))  # over the box's vertical edges
    for compiled in (False, True):
        w, unsure = ray_winding(V, F, Q, compiled=compiled)
        exact = np.rint(winding_number(V, F, Q, method="exact")).astype(int)
        ok = ~unsure
        assert np.array_equal(w[ok], exact[ok]) and unsure[50:].sum() == 0 and unsure[:50].any()


def test_weights_count_multiplicity(rng):
    """A face of weight 2 counts as two copies of it."""
    V, F = synthetic.icosphere(1)
    Q = rng.uniform(-1.2, 1.2, (500, 3))
    w2, _ = ray_winding(V, F, Q, weight=np.full(len(F), 2))
    w1, _ = ray_winding(V, np.vstack([F, F]), Q)
    assert np.array_equal(w1, w2) and np.array_equal(w1 // 2, ray_winding(V, F, Q)[0])


def test_numpy_and_compiled_agree_point_for_point(rng):
    """The numpy path and the compiled loop give the same counts and the same unsure points, with
    points over edges and corners of a box among them."""
    V, F = _chain()
    VB, FB = synthetic.cube()
    V, F = np.vstack([V, VB * 3.0]), np.vstack([F, FB + len(V)])
    Q = rng.uniform(-1.6, 1.6, (4000, 3))
    Q[:40, :2] = rng.choice([-1.5, 1.5], (40, 2))
    a, b = ray_winding(V, F, Q, compiled=False), ray_winding(V, F, Q, compiled=True)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[1][:40].any()


@pytest.mark.parametrize("compiled", [False, True])
def test_points_in_a_small_box_among_faces_beyond_it(rng, compiled):
    """Faces wholly beyond the points' box on every side (right, left, above, below in xy) cover no
    cell, and the count is still the winding number: a few points near the chain's centre."""
    V, F = _chain()
    Q = rng.uniform(-0.05, 0.05, (40, 3)) + [0.3, 0.1, 0.0]
    w, unsure = ray_winding(V, F, Q, compiled=compiled)
    exact = np.rint(winding_number(V, F, Q, method="exact")).astype(int)
    assert not unsure.any() and np.array_equal(w, exact)
