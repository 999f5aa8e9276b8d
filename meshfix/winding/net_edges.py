"""Net directed multiplicity of every edge of a face list, in one linear compiled pass.

:func:`meshfix.winding.singular.singular_edges` needs, for each undirected edge
{lo, hi}, the count of lo→hi minus the count of hi→lo. Sorting the 3m directed
edge keys costs O(m log m) (3.5 s at 4.4M faces, run twice per repair); here the
directed edges are bucketed by their smaller corner (a counting sort over the
vertices) and sorted by their larger corner within each bucket, which is linear
for meshes (a vertex has a few edges) and gives the same (lo, hi) order.

Small face lists (up to :data:`NUMPY_MAX_SIDES` face sides) take one numpy sort instead: the same
edges in the same order, as fast at that size, and no first-run compile of the kernel (1.7 s of the
first exact repair, issue 19).
"""

from __future__ import annotations

import numpy as np

from meshfix.jit import njit

SMALL_BUCKET = 32
"""Buckets up to this size are insertion-sorted; larger ones (a fan's apex) are heap-sorted
(O(k log k); np.sort inside the kernel would add 6 s to its first-run compile)."""


NUMPY_MAX_SIDES = 30_000
"""Face sides (3 per face) up to which :func:`net_edges` sorts with numpy rather than the kernel."""


def net_edges(F, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The edges with nonzero net directed multiplicity, sorted by (smaller, larger) corner.

    Parameters
    ----------
    F : (m, 3) int64
        Corner indices below ``n``.
    n : int
        Number of vertices.

    Returns
    -------
    E : (k, 2) int64
        Each edge oriented so that its net multiplicity is positive.
    multiplicity : (k,) int64
        The net multiplicity, >= 1. Degenerate edges a→a are left out.

    Example
    -------
    >>> E, m = net_edges(np.array([[0, 1, 2], [0, 2, 3]]), 4)
    >>> E.tolist(), m.tolist()
    ([[0, 1], [3, 0], [1, 2], [2, 3]], [1, 1, 1, 1])
    """
    F = np.ascontiguousarray(F, dtype=np.int64).reshape(-1, 3)
    if 3 * len(F) <= NUMPY_MAX_SIDES and int(n) < 2**31:
        return _net_edges_sorted(F, int(n))
    return _net_edges(F, int(n), SMALL_BUCKET)


def _net_edges_sorted(F, n: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`net_edges` by one sort of the undirected edge keys (n < 2³¹ keeps lo·n + hi in int64)."""
    a, b = F.ravel(), F[:, [1, 2, 0]].ravel()  # (3m,) directed sides a -> b
    proper = a != b
    a, b = a[proper], b[proper]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keys, inv = np.unique(lo * n + hi, return_inverse=True)
    net = np.bincount(inv.ravel(), weights=np.where(a < b, 1.0, -1.0), minlength=len(keys))
    net = net.astype(np.int64)  # exact: counts far below 2^53
    keep = net != 0
    lo, hi, net = keys[keep] // n, keys[keep] % n, net[keep]
    E = np.where((net > 0)[:, None], np.stack([lo, hi], 1), np.stack([hi, lo], 1))
    return np.ascontiguousarray(E, np.int64), np.abs(net)


@njit(cache=True)
def heapsort(a, lo, hi):  # pragma: no cover - compiled
    """Sort a[lo:hi] in place, ascending: O(k log k), no allocation, and a cheap first compile
    (np.sort in a kernel compiles numba's quicksort and its slice checks, seconds)."""
    n = hi - lo
    for start in range(n // 2 - 1, -1, -1):
        _sift(a, lo, start, n)
    for end in range(n - 1, 0, -1):
        a[lo], a[lo + end] = a[lo + end], a[lo]
        _sift(a, lo, 0, end)


@njit(cache=True)
def _sift(a, lo, root, n):  # pragma: no cover - compiled
    while True:
        child = 2 * root + 1
        if child >= n:
            return
        if child + 1 < n and a[lo + child] < a[lo + child + 1]:
            child += 1
        if a[lo + root] >= a[lo + child]:
            return
        a[lo + root], a[lo + child] = a[lo + child], a[lo + root]
        root = child


@njit(cache=True)
def _net_edges(F, n, small):  # pragma: no cover - compiled
    m = F.shape[0]
    start = np.zeros(n + 1, np.int64)
    for f in range(m):
        for c in range(3):
            a, b = F[f, c], F[f, (c + 1) % 3]
            if a != b:
                start[min(a, b) + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    key = np.empty(start[n], np.int64)  # 2·larger corner + 1 if the edge runs smaller → larger
    for f in range(m):
        for c in range(3):
            a, b = F[f, c], F[f, (c + 1) % 3]
            if a != b:
                lo = min(a, b)
                key[fill[lo]] = 2 * max(a, b) + (1 if a < b else 0)
                fill[lo] += 1
    E = np.empty((start[n], 2), np.int64)
    mult = np.empty(start[n], np.int64)
    k = 0
    for v in range(n):
        s0, s1 = start[v], start[v + 1]
        if s1 - s0 > small:
            heapsort(key, s0, s1)
        else:
            for i in range(s0 + 1, s1):
                x = key[i]
                q = i
                while q > s0 and key[q - 1] > x:
                    key[q] = key[q - 1]
                    q -= 1
                key[q] = x
        i = s0
        while i < s1:
            hi = key[i] >> 1
            net = 0
            j = i
            while j < s1 and (key[j] >> 1) == hi:
                net += 1 if key[j] & 1 else -1
                j += 1
            if net > 0:
                E[k, 0], E[k, 1], mult[k] = v, hi, net
                k += 1
            elif net < 0:
                E[k, 0], E[k, 1], mult[k] = hi, v, -net
                k += 1
            i = j
    return E[:k].copy(), mult[:k].copy()
