"""The generalized winding number through libigl (Jacobson et al. 2013; Barill et al. 2018)."""

from __future__ import annotations

import numpy as np

from meshfix._validate import as_mesh, as_points
from meshfix.defaults import WINDING_METHODS
from meshfix.errors import MeshError

METHODS = WINDING_METHODS


def winding_number(V, F, Q, *, method: str = "fast") -> np.ndarray:
    """Generalized winding number of the triangle soup (V, F) at the points Q.

    All queries go to libigl in one call: its fast method rebuilds its
    tree on every call, so never call this once per point.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    Q : (k, 3) float64
    method : {"fast", "exact"}
        ``"fast"`` is ``igl.fast_winding_number`` (Barill et al. 2018, error
        about 1e-3); ``"exact"`` sums van Oosterom–Strackee solid angles
        (``igl.winding_number``).

    Returns
    -------
    W : (k,) float64
        1 inside a closed outward-oriented mesh, 0 outside; 2 where faces are
        duplicated, -1 inside an inverted mesh.

    Example
    -------
    >>> import trimesh
    >>> s = trimesh.creation.icosphere()
    >>> winding_number(s.vertices, s.faces, [[0, 0, 0], [3, 0, 0]]).round(2)   # fast: ±1e-3
    array([1., 0.])
    """
    if method not in METHODS:
        raise MeshError(f"method must be one of {METHODS}, got {method!r}")
    V, F = as_mesh(V, F)
    Q = as_points(Q)
    if len(Q) == 0:
        return np.zeros(0)
    if method == "fast":
        import igl

        # libigl's fast winding number works in single precision (it returns the
        # same values for V rounded to float32), so points near the surface of a
        # mesh far from the origin land on the wrong side. w is invariant under
        # translation and uniform scaling: evaluate in a centred, unit-size frame.
        center = 0.5 * (V.min(axis=0) + V.max(axis=0))
        size = float(np.ptp(V, axis=0).max()) or 1.0
        return np.asarray(
            igl.fast_winding_number((V - center) / size, F, (Q - center) / size), dtype=np.float64
        )
    import igl

    return np.asarray(igl.winding_number(V, F, Q), dtype=np.float64)
