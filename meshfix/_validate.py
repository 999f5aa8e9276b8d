"""Input checks at the public boundary: one place, one message style.

Messages follow point-cloud-utils: the argument, the expected shape, and what
arrived, e.g. ``F must have shape (m, 3), got (120, 4)``.
"""

from __future__ import annotations

import numpy as np

from meshfix.errors import MeshError


def _as_array(x, name: str, dtype) -> np.ndarray:
    try:
        return np.ascontiguousarray(np.asarray(x), dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"{name} must be a numeric array: {exc}") from None


def as_points(Q, name: str = "Q", *, dim: int = 3, allow_empty: bool = True) -> np.ndarray:
    """Return ``Q`` as a C-contiguous (k, dim) float64 array of finite values."""
    Q = _as_array(Q, name, np.float64)
    if Q.ndim != 2 or Q.shape[1] != dim:
        raise MeshError(f"{name} must have shape (k, {dim}), got {Q.shape}")
    if not allow_empty and len(Q) == 0:
        raise MeshError(f"{name} is empty")
    if not np.isfinite(Q).all():
        bad = int((~np.isfinite(Q)).any(axis=1).sum())
        raise MeshError(f"{name} has {bad} rows with NaN or inf coordinates")
    return Q


def as_vertices(V, name: str = "V") -> np.ndarray:
    """Return ``V`` as a non-empty (n, 3) float64 array of finite coordinates."""
    V = as_points(V, name, allow_empty=False)
    return V


def as_faces(F, n_vertices: int, name: str = "F") -> np.ndarray:
    """Return ``F`` as a non-empty (m, 3) int64 array indexing ``n_vertices`` vertices."""
    F = np.asarray(F)
    if F.ndim != 2 or F.shape[1] != 3:
        raise MeshError(f"{name} must have shape (m, 3), got {F.shape}")
    if len(F) == 0:
        raise MeshError(f"{name} is empty: the mesh has no faces")
    if not np.issubdtype(F.dtype, np.integer):
        if not np.issubdtype(F.dtype, np.floating) or not np.all(np.mod(F, 1) == 0):
            raise MeshError(f"{name} must hold integer vertex indices, got dtype {F.dtype}")
    F = np.ascontiguousarray(F, dtype=np.int64)
    if F.min() < 0:
        raise MeshError(f"{name} has negative vertex indices (min {F.min()})")
    if F.max() >= n_vertices:
        raise MeshError(
            f"{name} has out-of-range vertex indices: max {F.max()} but only {n_vertices} vertices"
        )
    return F


def as_mesh(V, F) -> tuple[np.ndarray, np.ndarray]:
    """Validate a triangle mesh and return ``(V, F)`` as float64 / int64 arrays."""
    V = as_vertices(V)
    F = as_faces(F, len(V))
    return V, F


def mesh_arrays(mesh_or_V, F=None) -> tuple[np.ndarray, np.ndarray]:
    """The ``(V, F)`` of any mesh a public function accepts, validated.

    The one place where meshfix turns the ecosystem's mesh types into arrays.

    Parameters
    ----------
    mesh_or_V : (n, 3) float64, or a mesh object, or a (V, F) pair
        A vertex array (then ``F`` is required); a :class:`meshfix.Mesh` or
        :class:`meshfix.Repair` (anything with ``V`` and ``F``); a
        ``trimesh.Trimesh`` (its ``vertices`` and ``faces``; trimesh is not imported
        here) or ``trimesh.Scene`` (its meshes with their transforms, as
        ``Scene.to_mesh()`` joins them); or a tuple ``(V, F)``.
    F : (m, 3) int64, optional
        Faces, only with a vertex array.

    Returns
    -------
    V : (n, 3) float64
    F : (m, 3) int64

    Raises
    ------
    MeshError
        For a mesh object together with ``F``, an array without ``F``, or arrays
        that fail :func:`as_mesh`.
    """
    obj = mesh_or_V
    if hasattr(obj, "geometry") and hasattr(obj, "to_mesh"):  # a trimesh.Scene: its meshes, placed
        obj = obj.to_mesh()
    if hasattr(obj, "V") and hasattr(obj, "F"):
        pair = (obj.V, obj.F)
    elif hasattr(obj, "vertices") and hasattr(obj, "faces"):  # trimesh.Trimesh, by duck type
        pair = (obj.vertices, obj.faces)
    elif isinstance(obj, tuple) and len(obj) == 2 and F is None:
        pair = obj
    else:
        if F is None:
            raise MeshError(
                f"give a mesh (meshfix.Mesh, meshfix.Repair, trimesh.Trimesh or a (V, F) pair) "
                f"or the arrays V and F; got {type(obj).__name__} without F"
            )
        return as_mesh(obj, F)
    if F is not None:
        raise MeshError(f"F was given with a {type(obj).__name__}, which has its own faces")
    return as_mesh(*pair)
