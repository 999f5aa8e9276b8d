"""Connectivity of face lists: face components and compaction of unreferenced vertices.

Pure index arithmetic on ``F`` (no geometry), shared by the certificate, the crossing test,
the orientation and every repair method, so it sits at the bottom of the package.
"""

from __future__ import annotations

import numpy as np

from meshfix.jit import njit


def face_components(F, n_vertices: int) -> tuple[int, np.ndarray]:
    """Connected components of faces that share a vertex.

    Parameters
    ----------
    F : (m, 3) int
    n_vertices : int
        Every index of F is below it.

    Returns
    -------
    count : int
    label : (m,) int64
        Components numbered in the order of their first face.

    Example
    -------
    >>> from meshfix import synthetic
    >>> V, F = synthetic.concatenate(synthetic.icosphere(1), synthetic.icosphere(1, center=(3, 0, 0)))
    >>> face_components(F, len(V))[0]
    2
    """
    F = np.ascontiguousarray(F, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0:
        return 0, np.zeros(0, np.int64)
    if len(F) <= NUMPY_MAX_FACES:
        return _face_components_numpy(F, int(n_vertices))
    count, label = _face_components(F, int(n_vertices))
    return int(count), label


NUMPY_MAX_FACES = 10_000
"""Faces up to which :func:`face_components` runs in numpy (:func:`vertex_components`: the same labels, as
fast at that size, and no first-run compile of the union-find kernel: 0.9 s, issue 19)."""


def _face_components_numpy(F, n: int) -> tuple[int, np.ndarray]:
    """:func:`face_components` by :func:`vertex_components` of the vertices, renumbered by first face."""
    comp = vertex_components(np.stack([np.repeat(F[:, 0], 2), F[:, 1:].ravel()], axis=1), n)[F[:, 0]]
    _, first, inv = np.unique(comp, return_index=True, return_inverse=True)
    rank = np.empty(len(first), np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    return len(first), rank[inv.ravel()]


@njit(cache=True)
def _find(parent, x):  # pragma: no cover - compiled
    while parent[x] != x:
        parent[x] = parent[parent[x]]  # path halving keeps the trees shallow
        x = parent[x]
    return x


@njit(cache=True)
def _face_components(F, n):  # pragma: no cover - compiled
    # union-find on the n vertices (faces join their three corners), not on the
    # (m + n)-node face-vertex graph
    parent = np.arange(n)
    for f in range(F.shape[0]):
        r0 = _find(parent, F[f, 0])
        for j in (1, 2):
            r = _find(parent, F[f, j])
            if r != r0:
                lo, hi = min(r, r0), max(r, r0)
                parent[hi] = lo
                r0 = lo
    root_label = -np.ones(n, np.int64)
    label = np.empty(F.shape[0], np.int64)
    count = 0
    for f in range(F.shape[0]):
        r = _find(parent, F[f, 0])
        if root_label[r] < 0:
            root_label[r] = count
            count += 1
        label[f] = root_label[r]
    return count, label


def vertex_components(E, n_vertices: int) -> np.ndarray:
    """Connected components of the graph of edges ``E`` on ``n_vertices`` vertices, in numpy.

    Parameters
    ----------
    E : (k, 2) int
    n_vertices : int
        Every index of E is below it.

    Returns
    -------
    label : (n_vertices,) int64
        The smallest vertex of each vertex's component (a vertex on no edge is its own).

    The same components as scipy's ``connected_components``, without importing scipy (a quarter
    of a second of ``meshfix info``, issue 19): every component's root is hooked to the smallest
    root next to it and the trees are flattened, until no edge joins two roots (0.02 s for the fans
    of the 208k corners of the 69k-face holey bunny, 0.03 s for a shuffled 200k-vertex path).

    Example
    -------
    >>> vertex_components([[3, 1], [1, 4], [0, 2]], 6).tolist()
    [0, 1, 0, 1, 1, 5]
    """
    E = np.asarray(E, np.int64).reshape(-1, 2)
    parent = np.arange(int(n_vertices), dtype=np.int64)  # parent[x] <= x: a forest
    a, b = E[:, 0], E[:, 1]
    while len(a):
        ra, rb = parent[a], parent[b]  # roots: the trees are flat here
        join = ra != rb
        a, b, ra, rb = a[join], b[join], ra[join], rb[join]  # an edge inside a tree stays inside
        if not len(a):
            break
        np.minimum.at(parent, np.maximum(ra, rb), np.minimum(ra, rb))
        while True:  # flatten: every vertex to its root
            up = parent[parent]
            if np.array_equal(up, parent):
                break
            parent = up
    return parent


def used_vertices(F, n: int) -> np.ndarray:
    """(u,) int64 sorted indices of the vertices that F references.

    ``np.unique(F)`` by a count, not a sort (which took 2.4 s at 4.4M faces).
    """
    return np.flatnonzero(np.bincount(F.ravel(), minlength=n))


def compact(V, F) -> tuple[np.ndarray, np.ndarray]:
    """Drop unreferenced vertices, keeping the order of the rest.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int

    Returns
    -------
    V : (n', 3) float64
    F : (m, 3) int64
        The same faces, indexing the kept vertices.

    Example
    -------
    >>> import numpy as np
    >>> V, F = compact(np.eye(4, 3), np.array([[1, 2, 3]]))
    >>> len(V), F.tolist()
    (3, [[0, 1, 2]])
    """
    F = np.asarray(F, np.int64).reshape(-1, 3)
    if len(F) == 0:
        return np.zeros((0, 3)), F
    V = np.ascontiguousarray(V, np.float64)
    # a count and a prefix sum, not a sort: the new index of a used vertex is its rank among them
    used = np.bincount(F.ravel(), minlength=len(V)) > 0  # (n,) bool
    if used.all():
        return V, np.ascontiguousarray(F)
    new = np.cumsum(used) - 1
    return V[used], new[F]
