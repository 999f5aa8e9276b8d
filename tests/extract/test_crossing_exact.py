"""The exact separating planes never call a pair apart that the exact test reports."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.extract.crossing_exact import MAX_FACES, all_apart
from meshfix.extract.intersections import crossing_pairs


def _cluster(rng, k, lattice):
    """k triangles in a small box, some corners shared by index; on a coarse integer lattice (exact
    touches, coplanar pairs) or at random positions."""
    if lattice:
        P = rng.integers(0, 3, (3 * k, 3)).astype(float)
    else:
        P = rng.random((3 * k, 3))
    F = np.arange(3 * k).reshape(k, 3)
    for f in range(1, k):
        if rng.random() < 0.5:  # share one or two corners with an earlier face
            g = rng.integers(0, f)
            n = rng.integers(1, 3)
            F[f, :n] = F[g, rng.permutation(3)[:n]]
    keep = [f for f in range(k) if len(set(F[f])) == 3 and len({tuple(P[i]) for i in F[f]}) == 3]
    return P, F[keep]


@pytest.mark.parametrize("lattice", [False, True])
def test_apart_only_when_the_exact_test_reports_nothing(lattice):
    """Invariant: all_apart True implies CGAL reports no pair (clusters of 2 to 8 triangles, random or on
    a 3 x 3 x 3 lattice, with shared corners); both answers occur."""
    rng = np.random.default_rng(11 if lattice else 5)
    seen = {True: 0, False: 0}
    for _ in range(150):
        V, F = _cluster(rng, int(rng.integers(2, 9)), lattice)
        if len(F) < 2:
            continue
        apart = all_apart(V, F, np.arange(len(F)))
        exact = crossing_pairs(V, F, filtered=False)
        assert not (apart and len(exact)), (V.tolist(), F.tolist())
        seen[apart] += 1
        if not len(exact):
            seen["clean"] = seen.get("clean", 0) + apart
    assert seen[True] > 10 and seen[False] > 10
    assert seen["clean"] > 10  # it does settle faces that do not cross, not just trivially


def test_faces_that_each_cross_the_others_plane():
    """Two faces close together, sharing nothing, each straddling the other's plane but apart (the
    case the float filter left on the stanford bunny): apart; moved into each other: not."""
    V = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0],  # in z = 0
                  [1.5, 1.5, -1], [1.5, 1.5, 1], [3, 3, 0.1]], float)  # crosses z = 0 beside it
    F = np.array([[0, 1, 2], [3, 4, 5]])
    assert len(crossing_pairs(V, F, filtered=False)) == 0
    assert all_apart(V, F, np.arange(2))
    V2 = V.copy()
    V2[3:5, :2] = 0.5  # now the segment pierces the first face
    assert len(crossing_pairs(V2, F, filtered=False)) == 1
    assert not all_apart(V2, F, np.arange(2))


@pytest.mark.parametrize(("scale", "offset"), [(1.0, 0.0), (1e-7, 0.0), (1.0, 1e9)])
def test_shared_edges_and_vertices(scale, offset):
    """A flat shared edge with the third corners on opposite sides: apart; folded onto each other
    (third corners on one side, coplanar): not; a shared corner with the faces on either side of a
    plane through it: apart; scaled and far from the origin."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, -1, 0], [0.5, 0.5, 0], [-1, -1, 1e-3]])
    V = V * scale + offset
    assert all_apart(V, np.array([[0, 1, 2], [1, 0, 3]]), np.arange(2))
    folded = np.array([[0, 1, 2], [1, 0, 4]])
    assert len(crossing_pairs(V, folded, filtered=False)) == 1
    assert not all_apart(V, folded, np.arange(2))
    assert all_apart(V, np.array([[0, 1, 2], [0, 5, 3]]), np.arange(2))


def test_repeated_and_zero_area_faces_and_too_many_faces_are_left_to_the_exact_test():
    """A face repeated by index, a zero-area face, more than MAX_FACES faces: unknown (False)."""
    V, F = synthetic.icosphere(2)
    assert not all_apart(V, np.array([F[0], F[0]]), np.arange(2))
    Vz = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [5, 5, 5], [6, 5, 5], [5, 6, 5]], float)
    assert not all_apart(Vz, np.array([[0, 1, 2], [3, 4, 5]]), np.arange(2))
    assert not all_apart(V, F, np.arange(MAX_FACES + 1))


def test_crossing_pairs_is_unchanged_where_the_filter_leaves_faces():
    """Noisy spheres (nearly coplanar neighbours: faces left undecided) and overlapping spheres:
    crossing_pairs with the filter and the exact planes = every pair tested by CGAL."""
    rng = np.random.default_rng(3)
    V, F = synthetic.icosphere(4)
    V = V + rng.normal(size=V.shape) * 1e-4
    for V_, F_ in ((V, F), synthetic.overlapping_spheres(subdivisions=2)):
        assert np.array_equal(crossing_pairs(V_, F_), crossing_pairs(V_, F_, filtered=False))
