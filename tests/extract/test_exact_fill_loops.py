"""Hole loops whose own shape trips the fill: collinear corners, chords another fill already uses."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix.extract.exact.hole_fill import _chords, _patch
from meshfix.extract.exact.triangulate import FLAT_SINE, min_area_triangulation
from meshfix.pipeline import repair
from tests.conftest import shared_mesh


def _areas(P, T):
    return 0.5 * np.linalg.norm(np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), axis=1)


def _flat(P, T):
    longest = np.max([np.sum((P[T[:, i]] - P[T[:, (i + 1) % 3]]) ** 2, axis=1) for i in range(3)], axis=0)
    return 2.0 * _areas(P, T) <= FLAT_SINE * longest


def _subdivided(C, sub):
    """The closed polygon C with every edge cut into ``sub`` equal pieces (collinear corners)."""
    return np.concatenate([[C[i] + (C[(i + 1) % len(C)] - C[i]) * t / sub for t in range(sub)] for i in range(len(C))])


@pytest.mark.parametrize("shift", range(10))
def test_least_area_fill_of_collinear_corners_has_no_flat_triangle(shift):
    """A 3 × 2 rectangle whose sides carry midpoints: three consecutive corners are collinear, a
    triangle on them has zero area and so costs nothing in the least-area recurrence (at 2 of 10
    starting corners it took three of them). The triangulation has none, and still the rectangle's area."""
    P = np.roll(_subdivided(np.array([[0, 0, 0], [3, 0, 0], [3, 2, 0], [0, 2, 0]], float), 3)[[0, 1, 2, 3, 4, 6, 7, 8, 9, 10]],
                shift, axis=0)
    T = min_area_triangulation(P)
    assert len(T) == len(P) - 2
    assert not _flat(P, T).any()
    assert _areas(P, T).sum() == pytest.approx(6.0, rel=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_least_area_fill_of_a_skew_loop_with_straight_runs(seed):
    """A random non-planar quadrilateral (or hexagon) with each side cut in 2 to 4 pieces: no flat
    triangle, k - 2 triangles, every loop edge used exactly once."""
    rng = np.random.default_rng(seed)
    m = 4 + 2 * (seed % 2)
    th = np.sort(rng.uniform(0, 2 * np.pi, m))
    C = np.c_[np.cos(th), np.sin(th), rng.uniform(-0.4, 0.4, m)]
    P = _subdivided(C, 2 + seed % 3)
    T = min_area_triangulation(P)
    k = len(P)
    assert len(T) == k - 2 and not _flat(P, T).any()
    E = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    loop = {(i, i + 1) for i in range(k - 1)} | {(0, k - 1)}
    used = [tuple(e) for e in E.tolist() if tuple(e) in loop]
    assert sorted(used) == sorted(loop)


@pytest.mark.parametrize("seed", range(4))
def test_numpy_and_compiled_recurrences_give_the_same_triangles(seed):
    """Short loops take the numpy recurrence (no compile on a first run), long ones the compiled one:
    the same triangles, or the same failure, on skew loops with straight runs (ties between flat and
    equal-cost choices) and forbidden chords, with flat triangles refused and allowed."""
    from meshfix.extract.exact.triangulate import _dp, _dp_numpy

    rng = np.random.default_rng(seed)
    th = np.sort(rng.uniform(0, 2 * np.pi, 5))
    P = _subdivided(np.c_[np.cos(th), np.sin(th), rng.uniform(-0.4, 0.4, 5)], 2 + seed)
    pick = rng.random((len(P), len(P))) < 0.15 * (seed % 2)
    forbidden = pick | pick.T
    for sine in (FLAT_SINE, -1.0):
        (A, ok_a), (B, ok_b) = _dp(P, forbidden, sine), _dp_numpy(P, forbidden, sine)
        assert ok_a == ok_b and np.array_equal(A, B)


def test_flat_triangle_only_where_every_triangulation_has_one():
    """Three collinear corners have one triangulation, flat: it is returned (and the certificate, not
    the DP, then judges it), not an error."""
    P = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    assert min_area_triangulation(P).tolist() == [[0, 1, 2]]


@pytest.mark.parametrize("shape", [(1.0, 0.4, 0.05), (1.0, 0.2, 0.1)])
def test_planar_fill_avoids_chords_another_fill_uses(shape):
    """Two loops through the same vertices (they share a non-manifold stretch of border) must not
    both join two of them: the second planar fill uses none of the first's chords. The first uses
    some (else the test would not test anything)."""
    th = np.linspace(0, 2 * np.pi, 17)[:-1]
    P = np.c_[shape[0] * np.cos(th), shape[1] * np.sin(th), shape[2] * np.cos(3 * th)]
    loop, n, none = np.arange(16), 16, np.zeros(0, np.int64)
    first = _patch(P, n, none, [loop], [0], planar=True)
    taken = _chords(first, n)
    assert first.get("construction") == "planar" and len(taken)
    second = _patch(P, n, none, [loop], [1], planar=True, taken=taken)
    assert second.get("construction") == "planar"
    assert not np.isin(_chords(second, n), taken).any()


@pytest.mark.shared
@pytest.mark.parametrize("rel", ["wild/t10k_130976_fokker_triplane_holes_nmv.stl"])
def test_real_loops_with_flat_corners_fill_exactly(rel):
    """The Fokker triplane (a loop corner of 0°, collinear runs): its fills crossed each other
    (no_crossings) at e8dc8c4, and later the CGAL slivers the no-move cleanup keeps crossed the
    second pass's rounded union; the pass now takes the union again while it crosses: exact and
    certified, all of the input's faces kept."""
    from meshfix.io import read_mesh

    m = read_mesh(shared_mesh(rel))
    r = repair(m.V, m.F, method="exact")
    assert r.certified, r.report["certificate"]["failed"]
    assert r.report["certificate"]["checks"]["no_crossings"]["crossing_pairs"] == 0
    assert r.report["kept"]["input_faces_kept"] == r.report["input"]["faces"]
