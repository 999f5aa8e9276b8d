"""The linear bucketing kernels give the answers of the sorts and hash tables they replaced."""

from __future__ import annotations

import numpy as np
import pytest

from meshfix import synthetic
from meshfix.winding import net_edges as net_edges_module
from meshfix.winding.net_edges import SMALL_BUCKET, net_edges
from meshfix.winding import orient as orient_module
from meshfix.winding.orient import (
    BUCKET_MAX,
    _first_equal_faces,
    _first_of_equal_rows,
    _sorted_corners,
)
from meshfix.winding.singular import singular_edges


def _net_edges_by_sort(F):
    """The sort-based singular edges (the implementation before the counting sort)."""
    n = int(F.max()) + 1
    a, b = F.ravel(), F[:, [1, 2, 0]].ravel()
    key = np.sort((np.minimum(a, b) * n + np.maximum(a, b)) * 2 + (a < b), kind="stable")
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    run_key = key[starts]
    run_len = np.diff(np.r_[starts, len(key)])
    signed = np.where(run_key & 1, run_len, -run_len)
    edge = run_key >> 1
    first = np.flatnonzero(np.r_[True, edge[1:] != edge[:-1]])
    net = np.add.reduceat(signed, first)
    keys = edge[first]
    a, b = keys // n, keys % n
    keep = (net != 0) & (a != b)
    a, b, m = a[keep], b[keep], net[keep]
    E = np.where((m > 0)[:, None], np.stack([a, b], 1), np.stack([b, a], 1))
    return E, np.abs(m)


def _fan(k):
    """k faces around vertex 0 (a bucket far over the insertion-sort and pairwise limits), half of
    them duplicated and a few reversed."""
    ring = np.arange(1, k + 1)
    F = np.stack([np.zeros(k, np.int64), ring, np.roll(ring, -1)], 1)
    return np.concatenate([F, F[: k // 2], F[:5, ::-1]])


CASES = {
    "holey_sphere": lambda rng: synthetic.with_holes(*synthetic.icosphere(3))[1],
    "random_small_index_range": lambda rng: rng.integers(0, 12, (3000, 3)),  # repeats, twins, a→a edges
    "random_soup": lambda rng: rng.integers(0, 400, (3000, 3)),
    "fan": lambda rng: _fan(4 * max(SMALL_BUCKET, BUCKET_MAX)),
}


@pytest.mark.parametrize("path", ["kernel", "numpy"])
@pytest.mark.parametrize("name", list(CASES))
def test_singular_edges_equal_the_sort(name, path, rng, monkeypatch):
    """singular_edges (counting sort by smaller corner, or numpy's sort on small inputs) returns the
    same edges, orientations, multiplicities and order as one sort of all directed edge keys."""
    monkeypatch.setattr(net_edges_module, "NUMPY_MAX_SIDES", 0 if path == "kernel" else 10**9)
    F = np.asarray(CASES[name](rng), dtype=np.int64)
    E, m = singular_edges(F)
    E_ref, m_ref = _net_edges_by_sort(F)
    assert np.array_equal(E, E_ref) and np.array_equal(m, m_ref)
    E2, m2 = net_edges(F, int(F.max()) + 1)
    assert np.array_equal(E2, E_ref) and np.array_equal(m2, m_ref)


@pytest.mark.parametrize("name", list(CASES))
def test_first_equal_faces_equal_the_hash(name, rng, monkeypatch):
    """Bucketing faces by their smallest corner finds, for every face, the same first face on the
    same three corners as the hash table of the rows (and falls back to it for a fan's apex); numpy's
    sort (small inputs) finds the same faces and the same count of distinct rows."""
    F = np.asarray(CASES[name](rng), dtype=np.int64)
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])]
    S, _ = _sorted_corners(F)
    ref_np, n_np = _first_of_equal_rows(S)
    monkeypatch.setattr(orient_module, "NUMPY_MAX_ROWS", 0)  # the kernels from here on
    first = _first_equal_faces(S, int(F.max()) + 1)
    ref, n = _first_of_equal_rows(S)
    assert np.array_equal(first, ref)
    assert np.array_equal(ref_np, ref) and n_np == n
    if name.startswith("random_small"):
        assert (first != np.arange(len(F))).sum() > 100  # duplicates were there to find


@pytest.mark.parametrize("name", list(CASES))
def test_numpy_face_merging_equals_the_kernels(name, rng):
    """The numpy versions of welding, sorting corners and merge counts (small inputs) return the
    kernels' arrays and counts exactly, on soups with repeated corners, duplicates and twins."""
    F = np.asarray(CASES[name](rng), dtype=np.int64)
    n = int(F.max()) + 1
    rep = np.arange(n)
    rep[1::7] = rep[0::7][: len(rep[1::7])]  # some vertices welded into others
    for a, b in zip(orient_module._welded_faces(rep, F), orient_module._welded_faces_np(rep, F)):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    G, _ = orient_module._welded_faces(rep, F)
    S, even = _sorted_corners(G)
    S2, even2 = orient_module._sorted_corners_np(G)
    assert np.array_equal(S, S2) and np.array_equal(even, even2)
    first, _ = _first_of_equal_rows(S)
    keep, twins, extra = orient_module._merge_counts(first, even)
    keep2, twins2, extra2 = orient_module._merge_counts_np(first, even)
    assert np.array_equal(keep, keep2) and (twins, extra) == (twins2, extra2)
