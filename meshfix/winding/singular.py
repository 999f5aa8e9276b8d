"""Singular edges: the boundary ∂M of a soup, counted with orientation."""

from __future__ import annotations

import numpy as np

from meshfix._validate import as_faces
from meshfix.winding.net_edges import net_edges


def singular_edges(F) -> tuple[np.ndarray, np.ndarray]:
    """Edges with nonzero net directed multiplicity.

    An edge a→b used ``p`` times as a→b and ``q`` times as b→a has net
    multiplicity ``p - q``. Edges where the orientations pair up (interior
    edges, and non-manifold edges with paired orientations) cancel.

    Parameters
    ----------
    F : (m, 3) int64

    Returns
    -------
    E : (k, 2) int64
        Each singular edge, oriented so that its multiplicity is positive, in
        order of (smaller vertex, larger vertex).
    multiplicity : (k,) int64
        The net multiplicity, >= 1.

    Example
    -------
    >>> E, m = singular_edges([[0, 1, 2]])
    >>> E.tolist(), m.tolist()
    ([[0, 1], [2, 0], [1, 2]], [1, 1, 1])
    """
    F = np.asarray(F)
    n = int(F.max()) + 1 if F.size else 0
    F = as_faces(F, max(n, 1))
    # a counting sort by smaller corner (meshfix.winding.net_edges): linear, where one sort of the
    # 3m directed edge keys cost 3.5 s at 4.4M faces
    return net_edges(F, n)


def edge_components(E: np.ndarray, n_vertices: int | None = None) -> tuple[int, np.ndarray]:
    """Connected components of the graph of edges ``E``.

    Parameters
    ----------
    E : (k, 2) int64

    Returns
    -------
    count : int
    labels : (k,) int64
        Component of each edge, numbered 0..count-1.
    """
    E = np.asarray(E, dtype=np.int64)
    if len(E) == 0:
        return 0, np.zeros(0, dtype=np.int64)
    import scipy.sparse  # here: scipy.sparse costs 0.1-0.3 s to import (issue 19)
    import scipy.sparse.csgraph

    n = int(E.max()) + 1 if n_vertices is None else n_vertices
    A = scipy.sparse.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    _, vlabel = scipy.sparse.csgraph.connected_components(A, directed=False)
    _, labels = np.unique(vlabel[E[:, 0]], return_inverse=True)
    return int(labels.max()) + 1, labels.ravel().astype(np.int64)
