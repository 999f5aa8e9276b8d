"""Fairing of hole fills: the bi-Laplacian (umbrella) system with the loop and the ring of kept
vertices around it fixed, which makes a fill tangent-continuous with the mesh around it (Liepa
2003, "Filling holes in meshes", §3.3).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse
import scipy.sparse.linalg


def fair(V, F_kept, F_fill, interior) -> np.ndarray:
    """Bi-Laplacian (umbrella) positions of the fills' interior vertices, loop and ring fixed.

    Returns
    -------
    X : (k, 3) float64
    """
    n = len(V)
    fill_v = np.unique(F_fill)
    inner = np.zeros(n, bool)
    inner[interior] = True
    loop = fill_v[~inner[fill_v]]
    on_loop = np.zeros(n, bool)
    on_loop[loop] = True
    ring = F_kept[on_loop[F_kept].any(axis=1)]  # kept faces around the loops
    T = np.concatenate([F_fill, ring])
    E = T[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    A = scipy.sparse.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    A = ((A + A.T) > 0).astype(np.float64)
    deg = np.asarray(A.sum(axis=1)).ravel()
    rows = np.flatnonzero(inner | on_loop)
    L = (scipy.sparse.diags(1.0 / np.maximum(deg, 1)) @ A - scipy.sparse.eye(n)).tocsr()
    Lr = scipy.sparse.csr_matrix((L[rows].data, L[rows].indices, L[rows].indptr), shape=(len(rows), n))
    sel = scipy.sparse.csr_matrix((np.ones(len(rows)), (rows, np.arange(len(rows)))), shape=(n, len(rows)))
    M = (L[interior] @ sel) @ Lr  # (k, n): the bi-Laplacian rows of the interior vertices
    M = M.tocsc()
    free = np.zeros(n, bool)
    free[interior] = True
    fixed = np.flatnonzero(~free)
    Mi = M[:, interior]
    rhs = -(M[:, fixed] @ V[fixed])
    X = scipy.sparse.linalg.splu(Mi.tocsc()).solve(rhs)
    return np.asarray(X)
