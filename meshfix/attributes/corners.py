"""From per-corner values to the indexed tables that files store, and back.

Files index attributes either per vertex (PLY, glTF: a vertex whose corners differ must be split)
or through their own tables (OBJ ``vt``/``vn``). Values are compared bit for bit, so that writing
and reading again gives every corner its value exactly (``-0.0`` stays ``-0.0``).
"""

from __future__ import annotations

import numpy as np


def unique_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of ``a`` (bit for bit) in order of first appearance, and each row's index.

    Parameters
    ----------
    a : (k, w) array

    Returns
    -------
    table : (u, w) array
    index : (k,) int64
        ``table[index] == a``, bit for bit.

    Example
    -------
    >>> table, index = unique_rows(np.array([[1.0, 2.0], [3.0, 4.0], [1.0, 2.0]]))
    >>> table.tolist(), index.tolist()
    ([[1.0, 2.0], [3.0, 4.0]], [0, 1, 0])
    """
    a = np.ascontiguousarray(a)
    if len(a) == 0:
        return a.copy(), np.zeros(0, dtype=np.int64)
    keys = a.view(np.dtype((np.void, a.dtype.itemsize * a.shape[1]))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return a[first[order]], rank[inverse.ravel()].astype(np.int64)


def split_vertices(F: np.ndarray, corner_arrays: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, list]:
    """Vertices for a per-vertex format: one per distinct (vertex, corner values).

    Parameters
    ----------
    F : (m, 3) int64
    corner_arrays : list of (m, 3, w_i) float64
        The per-corner values that the new vertices must carry.

    Returns
    -------
    origin : (k,) int64
        For each new vertex, the vertex of ``F`` it copies (positions are ``V[origin]``), in
        increasing order: without a split, the used vertices in their own order.
    F_new : (m, 3) int64
        Faces over the new vertices.
    values : list of (k, w_i)
        Each array's value at each new vertex.
    """
    m = len(F)
    cols = [np.asarray(F, dtype=np.int64).reshape(m * 3, 1).view(np.float64)]
    cols += [np.ascontiguousarray(a, dtype=np.float64).reshape(m * 3, -1) for a in corner_arrays]
    key = np.concatenate(cols, axis=1)  # (3m, 1 + sum w) float64 bits
    table, index = unique_rows(key)
    origin = np.ascontiguousarray(table[:, :1]).view(np.int64).ravel()
    # new vertices in the order of the vertices they copy, so that a mesh with no split keeps its order
    order = np.argsort(origin, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    table, origin, index = table[order], origin[order], rank[index]
    values, start = [], 1
    for a in corner_arrays:
        w = a.shape[-1]
        values.append(table[:, start:start + w])
        start += w
    return origin, index.reshape(m, 3), values


def fan(k: int) -> np.ndarray:
    """(k - 2, 3) corner numbers of the fan triangulation of a k-gon, as :func:`meshfix.io.read_mesh` does it.

    Example
    -------
    >>> fan(5).tolist()
    [[0, 1, 2], [0, 2, 3], [0, 3, 4]]
    """
    i = np.arange(1, k - 1)
    return np.stack([np.zeros(k - 2, dtype=np.int64), i, i + 1], axis=1)
